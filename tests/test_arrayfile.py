"""Array files, sidecars, presets and ground truth (sslviz.files.arrayfile)."""

from __future__ import annotations

import itertools
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.localization import angular_error_deg
from sslviz.errors import SslvizError
from sslviz.files.arrayfile import (
    DEFAULT_PRESET,
    PRESETS_DIR,
    RecordingMeta,
    Truth,
    list_presets,
    load_array,
    load_sidecar,
    read_toml,
    write_sidecar,
)

CONVENTION = (
    "# one row per microphone, metres; x forward, y left, z up; "
    "azimuth 0 deg = +x, counter-clockwise positive"
)
SPEC_EXAMPLE = f"""\
[array]
name = "triangle-20cm"
{CONVENTION}
mics = [[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]]
channels = [0, 1, 2]     # optional: the WAV channel of each mic, default 0..N-1

[truth]                  # optional ground truth
azimuth_deg = 30.0       # a static source; or, for a moving one:
# track = [[0.0, -70.0], [6.5, 60.0]]   # (time_s, azimuth_deg) points, linear in between
"""

GOOD_ARRAY = """\
[array]
mics = [[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0], [0.0, 0.1, 0.0]]
"""

EXPECTED_PRESETS = {
    "triangle-20cm",
    "square-4mic-10cm",
    "respeaker-usb-v2",
    "respeaker-6mic",
    "minidsp-uma8",
}


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _azimuth_deg(xy: np.ndarray) -> float:
    return math.degrees(math.atan2(float(xy[1]), float(xy[0])))


def _assert_same_direction(actual_deg: float, expected_deg: float, tol: float = 1e-3) -> None:
    assert angular_error_deg(actual_deg, expected_deg) < tol, (actual_deg, expected_deg)


# ------------------------------------------------------------------------------------------
# Presets
# ------------------------------------------------------------------------------------------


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
    path = _write(tmp_path, "rec.toml", SPEC_EXAMPLE)
    g = load_array(path)
    assert g.name == "triangle-20cm"
    assert g.n_mics == 3
    np.testing.assert_allclose(g.positions_m[1], [-0.05774, 0.1, 0.0])


def test_presets_are_reachable_through_the_installed_package():
    import importlib.resources

    root = importlib.resources.files("sslviz") / "presets"
    names = {p.name for p in root.iterdir() if p.name.endswith(".toml")}
    assert {f"{n}.toml" for n in EXPECTED_PRESETS} <= names


# ------------------------------------------------------------------------------------------
# Reading the documented form
# ------------------------------------------------------------------------------------------


def test_reads_the_documented_example(tmp_path):
    path = _write(tmp_path, "example.toml", SPEC_EXAMPLE)
    meta = read_toml(path)
    assert isinstance(meta, RecordingMeta)
    assert meta.path == path
    assert meta.array is not None
    np.testing.assert_array_equal(
        meta.array.positions_m,
        [[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]],
    )
    assert meta.array.channels == (0, 1, 2)
    assert meta.array.n_input_channels == 3
    assert meta.truth == Truth.static(30.0)
    assert meta.engine is None
    assert meta.recording == {}


def test_reads_the_documented_example_with_a_track(tmp_path):
    text = SPEC_EXAMPLE.replace("azimuth_deg = 30.0", "# azimuth_deg = 30.0").replace(
        "# track = ", "track = "
    )
    meta = read_toml(_write(tmp_path, "moving.toml", text))
    assert meta.truth == Truth.moving([(0.0, -70.0), (6.5, 60.0)])
    assert not meta.truth.is_static


def test_defaults_name_channels_and_channel_count(tmp_path):
    meta = read_toml(_write(tmp_path, "plain.toml", GOOD_ARRAY))
    assert meta.array.name == "plain"
    assert meta.array.channels == (0, 1, 2)
    assert meta.array.n_input_channels == 3
    assert meta.truth is None


def test_channels_and_n_channels_and_extra_keys(tmp_path):
    text = """\
[array]
name = "odd"
description = "two mics on channels 3 and 1 of 6"
mics = [[0, 0, 0], [0.1, 0, 0]]
channels = [3, 1]
n_channels = 6
colour = "blue"

[extra]
anything = 1
"""
    g = read_toml(_write(tmp_path, "odd.toml", text)).array
    assert g.channels == (3, 1)
    assert g.n_input_channels == 6
    assert g.description == "two mics on channels 3 and 1 of 6"
    np.testing.assert_array_equal(g.positions_m, [[0, 0, 0], [0.1, 0, 0]])


def test_channel_count_defaults_to_max_channel_plus_one(tmp_path):
    text = GOOD_ARRAY + "channels = [4, 0, 2]\n"
    assert read_toml(_write(tmp_path, "c.toml", text)).array.n_input_channels == 5


def test_engine_table_is_kept_and_overlays_a_base(tmp_path):
    text = GOOD_ARRAY + '\n[engine]\nhop_samples = 128\nweighting = "phat"\n'
    meta = read_toml(_write(tmp_path, "eng.toml", text))
    assert meta.engine == {"hop_samples": 128, "weighting": "phat"}
    config = meta.engine_config(EngineConfig.paper())
    assert config.hop_samples == 128
    assert config.weighting == "phat"
    assert config.likelihood == EngineConfig.paper().likelihood
    # without [engine] the base comes back unchanged
    plain = read_toml(_write(tmp_path, "plain.toml", GOOD_ARRAY))
    assert plain.engine_config(EngineConfig.paper()) == EngineConfig.paper()


def test_recording_table_is_kept_as_a_dict(tmp_path):
    text = GOOD_ARRAY + '\n[recording]\ndevice = "ReSpeaker 4 Mic Array"\nsample_rate_hz = 16000\n'
    meta = read_toml(_write(tmp_path, "live.toml", text))
    assert meta.recording == {"device": "ReSpeaker 4 Mic Array", "sample_rate_hz": 16000}


def test_sidecar_without_array_table_is_read_with_array_none(tmp_path):
    meta = read_toml(_write(tmp_path, "truth-only.toml", "[truth]\nazimuth_deg = -45\n"))
    assert meta.array is None
    assert meta.truth == Truth.static(-45.0)


def test_load_sidecar_is_none_without_a_toml(tmp_path):
    wav = tmp_path / "quiet.wav"
    wav.write_bytes(b"")
    assert load_sidecar(wav) is None


# ------------------------------------------------------------------------------------------
# Writing: round trip
# ------------------------------------------------------------------------------------------


def test_sidecar_round_trip_static_truth(tmp_path):
    geometry = ArrayGeometry(
        positions_m=np.array([[0.1, 0.2, 0.0], [-0.3, 1e-5, 0.05], [1 / 3, -2 / 7, 0.0]]),
        name='my "odd" array',
        channels=(5, 0, 2),
        n_input_channels=8,
        description="line 1\nline 2 with \\ and \t",
    )
    truth = Truth.static(-123.456)
    recording = {
        "device": "USB Audio #2 \u00e9",
        "sample_rate_hz": 48000,
        "gain_db": -3.5,
        "clipped": False,
        "levels": [1, 2.5, -3],
        "started": "2024-05-01T12:00:00",
        "device info": {"hostapi": "ALSA", "index": 3},
        "numpy_rate": np.float64(44100.0),
    }
    wav = tmp_path / "take1.wav"
    write_sidecar(tmp_path / "take1.toml", geometry, truth, recording)
    meta = load_sidecar(wav)
    assert meta is not None
    assert meta.path == tmp_path / "take1.toml"
    np.testing.assert_array_equal(meta.array.positions_m, geometry.positions_m)
    assert meta.array.channels == (5, 0, 2)
    assert meta.array.n_input_channels == 8
    assert meta.array.name == geometry.name
    assert meta.array.description == geometry.description
    assert meta.truth == truth
    expected = dict(recording, numpy_rate=44100.0)
    assert meta.recording == expected


def test_sidecar_round_trip_track_and_no_truth(tmp_path):
    geometry = load_array("respeaker-6mic")
    track = Truth.moving([(0.0, -70.0), (1.25, 179.5), (6.5, 60.0)])
    write_sidecar(tmp_path / "a.toml", geometry, track)
    meta = load_sidecar(tmp_path / "a.wav")
    assert meta.truth == track
    np.testing.assert_array_equal(meta.array.positions_m, geometry.positions_m)
    assert meta.array.channels == geometry.channels
    assert meta.array.n_input_channels == 8

    write_sidecar(tmp_path / "b.toml", geometry)
    meta = load_sidecar(tmp_path / "b.wav")
    assert meta.truth is None
    assert meta.recording == {}


def test_written_sidecar_uses_the_documented_keys(tmp_path):
    g = load_array(DEFAULT_PRESET)
    path = tmp_path / "doc.toml"
    write_sidecar(path, g, Truth.static(30.0), {"device": "x"})
    data = tomllib.loads(path.read_text())
    assert set(data) == {"array", "truth", "recording"}
    assert set(data["array"]) == {"name", "description", "mics", "channels", "n_channels"}
    assert data["array"]["mics"] == g.positions_m.tolist()
    assert data["truth"] == {"azimuth_deg": 30.0}


def test_truth_to_toml_reads_back():
    for truth in (Truth.static(30.0), Truth.moving([(0, 10), (2.5, -170)])):
        table = tomllib.loads(truth.to_toml())["truth"]
        assert Truth.from_table(table) == truth


# ------------------------------------------------------------------------------------------
# Truth
# ------------------------------------------------------------------------------------------


def test_static_truth_is_constant_and_wrapped():
    t = np.array([0.0, 1.0, 100.0])
    np.testing.assert_array_equal(Truth.static(30.0).azimuth_at(t), [30.0, 30.0, 30.0])
    np.testing.assert_array_equal(Truth.static(200.0).azimuth_at(t), [-160.0] * 3)
    np.testing.assert_array_equal(Truth.static(-180.0).azimuth_at(t), [180.0] * 3)
    np.testing.assert_array_equal(Truth.static(540.0).azimuth_at(t), [180.0] * 3)
    np.testing.assert_array_equal(Truth.static(-90.0).azimuth_at(t), [-90.0] * 3)
    assert Truth.static(30.0).azimuth_at(np.zeros((2, 3))).shape == (2, 3)


def test_track_is_linear_between_points_and_held_at_the_ends():
    truth = Truth.moving([(0.0, -70.0), (6.5, 60.0)])
    t = np.array([-5.0, 0.0, 3.25, 6.5, 100.0])
    np.testing.assert_allclose(truth.azimuth_at(t), [-70.0, -70.0, -5.0, 60.0, 60.0], atol=1e-12)
    # 1 s is 20 deg along the 130 deg / 6.5 s path
    assert truth.azimuth_at(np.array([1.0]))[0] == pytest.approx(-50.0)


def test_track_takes_the_short_way_across_180():
    truth = Truth.moving([(0.0, 170.0), (2.0, -170.0)])
    t = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 3.0])
    np.testing.assert_allclose(
        truth.azimuth_at(t), [170.0, 175.0, 180.0, -175.0, -170.0, -170.0], atol=1e-12
    )
    back = Truth.moving([(0.0, -170.0), (2.0, 170.0)])
    np.testing.assert_allclose(
        back.azimuth_at(t), [-170.0, -175.0, 180.0, 175.0, 170.0, 170.0], atol=1e-12
    )


def test_track_with_several_wraps():
    # 90 -> -150 is +120 the short way (through 180); -150 -> 150 is -60 (back through 180).
    truth = Truth.moving([(0.0, 90.0), (1.0, -150.0), (2.0, 150.0)])
    t = np.array([0.5, 1.0, 1.5, 1.75])
    np.testing.assert_allclose(truth.azimuth_at(t), [150.0, -150.0, 180.0, 165.0], atol=1e-12)


def test_track_values_are_always_in_the_half_open_interval():
    truth = Truth.moving([(0.0, 0.0), (1.0, 179.0), (2.0, -2.0), (3.0, 178.0)])
    az = truth.azimuth_at(np.linspace(-1, 4, 2001))
    assert np.all(az > -180.0)
    assert np.all(az <= 180.0)


def test_single_point_track_is_constant():
    truth = Truth.moving([(1.0, 45.0)])
    np.testing.assert_array_equal(truth.azimuth_at(np.array([0.0, 1.0, 5.0])), [45.0] * 3)


def test_truth_describe():
    assert "30.0" in Truth.static(30.0).describe()
    text = Truth.moving([(0.0, -70.0), (6.5, 60.0)]).describe()
    assert "-70.0" in text and "60.0" in text and "6.5" in text and "2 points" in text


def test_truth_rejects_both_or_neither():
    with pytest.raises(SslvizError):
        Truth(azimuth_deg=1.0, track=((0.0, 1.0),))
    with pytest.raises(SslvizError):
        Truth()
    with pytest.raises(SslvizError):
        Truth.moving([(1.0, 0.0), (0.5, 0.0)])


# ------------------------------------------------------------------------------------------
# Malformed files: one SslvizError each, one line, naming the file
# ------------------------------------------------------------------------------------------


def _expect_error(tmp_path, name, text, *fragments, loader=read_toml, raw: bytes | None = None):
    path = tmp_path / name
    if raw is not None:
        path.write_bytes(raw)
    else:
        path.write_text(text, encoding="utf-8")
    with pytest.raises(SslvizError) as info:
        loader(path)
    message = str(info.value)
    assert name in message, message
    assert message.startswith(str(path)), message
    assert "\n" not in message, message
    problem = message[len(str(path)) :]  # the tmp folder is named after the test: skip it
    for fragment in fragments:
        assert fragment in problem, message
    return problem


def test_error_toml_syntax(tmp_path):
    message = _expect_error(tmp_path, "syntax.toml", "[array\nmics = [[0, 0, 0]]\n", "TOML")
    assert "line 1" in message  # tomllib's own message is carried along


def test_error_toml_syntax_in_a_value(tmp_path):
    _expect_error(tmp_path, "syntax2.toml", "[array]\nmics = [[0, 0, 0], [1, 0\n", "TOML")


def test_error_not_utf8(tmp_path):
    _expect_error(tmp_path, "binary.toml", "", "UTF-8", raw=b'[array]\nname = "\xff\xfe"\n')


def test_error_missing_array_table_for_load_array(tmp_path):
    _expect_error(
        tmp_path, "noarray.toml", "[truth]\nazimuth_deg = 3.0\n", "[array]", loader=load_array
    )


def test_error_missing_array_table_in_an_empty_file(tmp_path):
    _expect_error(tmp_path, "empty.toml", "# nothing here\n", "[array]")


def test_error_misspelled_array_table(tmp_path):
    _expect_error(tmp_path, "typo.toml", "[arrray]\nmics = [[0, 0, 0], [1, 0, 0]]\n", "[array]")


def test_error_array_not_a_table(tmp_path):
    _expect_error(tmp_path, "scalar.toml", "array = 3\n", "[array]", "table")


def test_error_missing_mics(tmp_path):
    _expect_error(tmp_path, "nomics.toml", '[array]\nname = "x"\n', "mics")


def test_error_mics_not_a_list(tmp_path):
    _expect_error(tmp_path, "micsstr.toml", '[array]\nmics = "three"\n', "mics", "list")


def test_error_mics_rows_of_two(tmp_path):
    _expect_error(
        tmp_path, "rows2.toml", "[array]\nmics = [[0, 0], [1, 0]]\n", "row 0", "3 numbers"
    )


def test_error_mics_row_of_four(tmp_path):
    _expect_error(
        tmp_path, "rows4.toml", "[array]\nmics = [[0, 0, 0], [1, 0, 0, 0]]\n", "row 1", "3 numbers"
    )


def test_error_mics_row_not_a_list(tmp_path):
    _expect_error(tmp_path, "rowscalar.toml", "[array]\nmics = [1, 2, 3]\n", "row 0")


def test_error_fewer_than_two_mics(tmp_path):
    _expect_error(tmp_path, "one.toml", "[array]\nmics = [[0, 0, 0]]\n", "at least 2")


def test_error_no_mics_at_all(tmp_path):
    _expect_error(tmp_path, "zero.toml", "[array]\nmics = []\n", "at least 2")


def test_error_non_numeric_position(tmp_path):
    _expect_error(
        tmp_path,
        "nonnum.toml",
        '[array]\nmics = [[0, 0, "0.1"], [1, 0, 0]]\n',
        "non-numeric",
        "row 0",
    )


def test_error_boolean_position_is_non_numeric(tmp_path):
    _expect_error(
        tmp_path, "bool.toml", "[array]\nmics = [[0, 0, true], [1, 0, 0]]\n", "non-numeric"
    )


def test_error_non_finite_position(tmp_path):
    _expect_error(tmp_path, "nan.toml", "[array]\nmics = [[0, 0, nan], [1, 0, 0]]\n", "finite")


def test_error_coincident_mics_from_geometry_are_prefixed(tmp_path):
    _expect_error(
        tmp_path,
        "same.toml",
        "[array]\nmics = [[0, 0, 0], [0.1, 0, 0], [0.1, 0.0001, 0]]\n",
        "coincident",
    )


def test_error_channels_wrong_length(tmp_path):
    _expect_error(
        tmp_path, "chlen.toml", GOOD_ARRAY + "channels = [0, 1]\n", "channels", "2", "3 mics"
    )


def test_error_channels_empty(tmp_path):
    _expect_error(tmp_path, "chempty.toml", GOOD_ARRAY + "channels = []\n", "channels")


def test_error_channels_duplicates(tmp_path):
    _expect_error(tmp_path, "chdup.toml", GOOD_ARRAY + "channels = [0, 1, 1]\n", "duplicate")


def test_error_channels_negative(tmp_path):
    _expect_error(tmp_path, "chneg.toml", GOOD_ARRAY + "channels = [0, -1, 2]\n", "non-negative")


def test_error_channels_out_of_range(tmp_path):
    _expect_error(
        tmp_path,
        "chrange.toml",
        GOOD_ARRAY + "channels = [0, 1, 6]\nn_channels = 6\n",
        "channel 6",
        "n_channels = 6",
    )


def test_error_default_channels_out_of_range(tmp_path):
    _expect_error(tmp_path, "chrange2.toml", GOOD_ARRAY + "n_channels = 2\n", "out of range")


def test_error_channels_not_whole_numbers(tmp_path):
    _expect_error(tmp_path, "chfloat.toml", GOOD_ARRAY + "channels = [0, 1.5, 2]\n", "whole")


def test_error_channels_not_a_list(tmp_path):
    _expect_error(tmp_path, "chscalar.toml", GOOD_ARRAY + "channels = 3\n", "channels")


def test_error_bad_n_channels(tmp_path):
    _expect_error(tmp_path, "nch0.toml", GOOD_ARRAY + "n_channels = 0\n", "n_channels")
    _expect_error(tmp_path, "nchstr.toml", GOOD_ARRAY + 'n_channels = "6"\n', "n_channels")


def test_error_name_not_a_string(tmp_path):
    _expect_error(tmp_path, "name.toml", "[array]\nname = 5\nmics = [[0,0,0],[1,0,0]]\n", "name")


def test_error_truth_with_both_azimuth_and_track(tmp_path):
    text = GOOD_ARRAY + "\n[truth]\nazimuth_deg = 30.0\ntrack = [[0.0, 1.0], [1.0, 2.0]]\n"
    _expect_error(tmp_path, "both.toml", text, "azimuth_deg", "track")


def test_error_truth_with_neither(tmp_path):
    _expect_error(tmp_path, "neither.toml", GOOD_ARRAY + "\n[truth]\n", "[truth]")


def test_error_truth_azimuth_not_a_number(tmp_path):
    text = GOOD_ARRAY + '\n[truth]\nazimuth_deg = "north"\n'
    _expect_error(tmp_path, "aznum.toml", text, "azimuth_deg")


def test_error_truth_not_a_table(tmp_path):
    _expect_error(tmp_path, "truthscalar.toml", "truth = 30\n" + GOOD_ARRAY, "[truth]")


@pytest.mark.parametrize(
    ("label", "track"),
    [
        ("scalar", "5"),
        ("flat", "[0.0, 1.0]"),
        ("triple", "[[0.0, 1.0, 2.0]]"),
        ("text", '[[0.0, "east"]]'),
        ("empty", "[]"),
    ],
)
def test_error_track_not_pairs(tmp_path, label, track):
    text = GOOD_ARRAY + f"\n[truth]\ntrack = {track}\n"
    _expect_error(tmp_path, f"track-{label}.toml", text, "track")


@pytest.mark.parametrize(
    ("label", "track"),
    [("equal", "[[1.0, 0.0], [1.0, 10.0]]"), ("backwards", "[[2.0, 0.0], [1.0, 10.0]]")],
)
def test_error_track_times_not_increasing(tmp_path, label, track):
    text = GOOD_ARRAY + f"\n[truth]\ntrack = {track}\n"
    _expect_error(tmp_path, f"times-{label}.toml", text, "increasing")


def test_error_engine_unknown_key(tmp_path):
    text = GOOD_ARRAY + "\n[engine]\nwarp_factor = 9\n"
    _expect_error(tmp_path, "engkey.toml", text, "[engine]", "warp_factor")


def test_error_engine_bad_value(tmp_path):
    text = GOOD_ARRAY + '\n[engine]\nband_hz = ["low", "high"]\n'
    _expect_error(tmp_path, "engval.toml", text, "[engine]")


def test_error_recording_not_a_table(tmp_path):
    _expect_error(tmp_path, "recscalar.toml", 'recording = "live"\n' + GOOD_ARRAY, "[recording]")


def test_error_path_is_a_directory(tmp_path):
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    with pytest.raises(SslvizError) as info:
        read_toml(folder)
    assert "folder.toml" in str(info.value)


def test_error_sidecar_problems_name_the_sidecar(tmp_path):
    wav = tmp_path / "broken.wav"
    wav.write_bytes(b"")
    (tmp_path / "broken.toml").write_text("[array]\nmics = [[0, 0, 0]]\n")
    with pytest.raises(SslvizError) as info:
        load_sidecar(wav)
    assert "broken.toml" in str(info.value)
