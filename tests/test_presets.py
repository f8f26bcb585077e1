"""The shipped array presets and load_array (sslviz.files.presets)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from sidecar_files import SPEC_EXAMPLE, expect_error, write_toml

from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.localization import angular_error_deg
from sslviz.errors import SslvizError
from sslviz.files.presets import DEFAULT_PRESET, PRESETS_DIR, list_presets, load_array

EXPECTED_PRESETS = {
    "triangle-20cm",
    "square-4mic-10cm",
    "respeaker-usb-v2",
    "respeaker-6mic",
    "minidsp-uma8",
}


def _azimuth_deg(xy: np.ndarray) -> float:
    return math.degrees(math.atan2(float(xy[1]), float(xy[0])))


def _assert_same_direction(actual_deg: float, expected_deg: float, tol: float = 1e-3) -> None:
    assert angular_error_deg(actual_deg, expected_deg) < tol, (actual_deg, expected_deg)


def test_presets_are_listed_and_default_is_one_of_them():
    names = list_presets()
    assert set(names) >= EXPECTED_PRESETS
    assert DEFAULT_PRESET == "triangle-20cm"
    assert DEFAULT_PRESET in names
    assert names == sorted(names)
    assert PRESETS_DIR.is_dir()


@pytest.mark.parametrize("name", sorted(EXPECTED_PRESETS))
def test_every_preset_loads_and_its_channel_map_fits(name):
    geometry = load_array(name)
    assert isinstance(geometry, ArrayGeometry)
    assert geometry.name == name
    assert geometry.description
    assert geometry.positions_m.shape == (geometry.n_mics, 3)
    assert len(geometry.channels) == geometry.n_mics
    assert len(set(geometry.channels)) == geometry.n_mics
    assert min(geometry.channels) >= 0
    assert max(geometry.channels) < geometry.n_input_channels
    # The file states where it comes from and how mic 1 is oriented.
    text = (PRESETS_DIR / f"{name}.toml").read_text()
    assert "Orientation" in text
    # Loading by path gives the same geometry.
    by_path = load_array(PRESETS_DIR / f"{name}.toml")
    np.testing.assert_array_equal(by_path.positions_m, geometry.positions_m)
    assert by_path.channels == geometry.channels


def test_every_preset_file_is_found_by_list_presets():
    on_disk = {p.stem for p in PRESETS_DIR.glob("*.toml")}
    assert on_disk == set(list_presets())
    for name in on_disk:
        assert load_array(name).name == name


def test_default_triangle_has_20cm_sides_and_mic0_forward():
    g = load_array(DEFAULT_PRESET)
    assert g.n_mics == 3
    for i, j in itertools.combinations(range(3), 2):
        assert np.linalg.norm(g.positions_m[i] - g.positions_m[j]) == pytest.approx(0.2, abs=1e-6)
    np.testing.assert_allclose(g.centroid_m, 0.0, atol=1e-7)
    assert g.positions_m[0, 0] > 0
    assert g.positions_m[0, 1] == 0.0
    assert g.channels == (0, 1, 2)
    assert g.n_input_channels == 3
    # counter-clockwise order: mic 1 at +120 deg, mic 2 at -120 deg
    assert _azimuth_deg(g.positions_m[1]) == pytest.approx(120.0, abs=1e-4)
    assert _azimuth_deg(g.positions_m[2]) == pytest.approx(-120.0, abs=1e-4)


def test_square_preset_has_six_pairs_of_10cm_sides_and_diagonals():
    g = load_array("square-4mic-10cm")
    assert g.n_pairs == 6
    spacing = sorted(g.pair_spacing_m)
    np.testing.assert_allclose(spacing[:4], 0.1, atol=1e-9)
    np.testing.assert_allclose(spacing[4:], 0.1 * math.sqrt(2), atol=1e-9)


def test_respeaker_usb_v2_geometry():
    g = load_array("respeaker-usb-v2")
    assert g.n_mics == 4
    # channel 0 = processed output, 1..4 = raw mics, 5 = playback
    assert g.channels == (1, 2, 3, 4)
    assert g.n_input_channels == 6
    np.testing.assert_allclose(np.linalg.norm(g.positions_m, axis=1), 0.032, atol=1e-9)
    np.testing.assert_allclose(g.positions_m[:, 2], 0.0)
    assert _azimuth_deg(g.positions_m[0]) == pytest.approx(0.0)
    # 64 mm between opposite mics
    assert np.linalg.norm(g.positions_m[0] - g.positions_m[2]) == pytest.approx(0.064)
    for m, az in enumerate([0.0, 90.0, 180.0, -90.0]):  # counter-clockwise
        _assert_same_direction(_azimuth_deg(g.positions_m[m]), az, tol=1e-9)


def test_respeaker_6mic_geometry():
    g = load_array("respeaker-6mic")
    assert g.n_mics == 6
    assert g.channels == (0, 1, 2, 3, 4, 5)
    assert g.n_input_channels == 8  # 2 playback loopback channels
    np.testing.assert_allclose(np.linalg.norm(g.positions_m, axis=1), 0.0463, atol=5e-6)
    for m in range(6):  # mic 1 on +x, then counter-clockwise in 60 deg steps
        _assert_same_direction(_azimuth_deg(g.positions_m[m]), 60.0 * m)


def test_minidsp_uma8_geometry():
    g = load_array("minidsp-uma8")
    assert g.n_mics == 7
    assert g.channels == (0, 1, 2, 3, 4, 5, 6)
    assert g.n_input_channels == 8
    np.testing.assert_array_equal(g.positions_m[0], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(np.linalg.norm(g.positions_m[1:], axis=1), 0.043, atol=5e-6)
    # ring mic 1 on +x, then clockwise in 60 deg steps
    for k in range(6):
        _assert_same_direction(_azimuth_deg(g.positions_m[1 + k]), -60.0 * k)


def test_unknown_preset_lists_available_presets():
    with pytest.raises(SslvizError) as info:
        load_array("no-such-array")
    message = str(info.value)
    assert "no-such-array" in message
    for name in EXPECTED_PRESETS:
        assert name in message


def test_missing_array_file_names_the_file_and_lists_presets(tmp_path):
    missing = tmp_path / "nowhere.toml"
    for spec in (missing, str(missing)):
        with pytest.raises(SslvizError) as info:
            load_array(spec)
        message = str(info.value)
        assert "nowhere.toml" in message
        assert DEFAULT_PRESET in message
        assert "\n" not in message


def test_load_array_from_a_sidecar_uses_its_array_table(tmp_path):
    path = write_toml(tmp_path, "rec.toml", SPEC_EXAMPLE)
    g = load_array(path)
    assert g.name == "triangle-20cm"
    assert g.n_mics == 3
    np.testing.assert_allclose(g.positions_m[1], [-0.05774, 0.1, 0.0])


def test_presets_are_reachable_through_the_installed_package():
    import importlib.resources

    root = importlib.resources.files("sslviz") / "presets"
    names = {p.name for p in root.iterdir() if p.name.endswith(".toml")}
    assert {f"{n}.toml" for n in EXPECTED_PRESETS} <= names


def test_error_missing_array_table_for_load_array(tmp_path):
    expect_error(
        tmp_path, "noarray.toml", "[truth]\nazimuth_deg = 3.0\n", "[array]", loader=load_array
    )
