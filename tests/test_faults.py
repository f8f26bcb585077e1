"""Fault injection for ``sslviz check`` (sslviz.simulate.faults): each fault does what it says."""

from __future__ import annotations

import numpy as np
import pytest

from sslviz.engine.geometry import ArrayGeometry
from sslviz.errors import SslvizError
from sslviz.simulate import faults as F
from sslviz.simulate.scenarios import geometry as scenario_geometry

ARRAYS = ("triangle", "square-4mic-10cm", "respeaker-usb-v2")


def clean(geom: ArrayGeometry, n: int = 4000, seed: int = 1) -> np.ndarray:
    """``(n, n_input_channels)`` distinct random signals, in the device's layout."""
    rng = np.random.default_rng(seed)
    return F.device_layout(0.1 * rng.standard_normal((n, geom.n_mics)), geom)


def mic_signals(audio: np.ndarray, geom: ArrayGeometry) -> np.ndarray:
    return audio[:, list(geom.channels)]


@pytest.fixture(params=ARRAYS)
def setup(request: pytest.FixtureRequest) -> tuple[np.ndarray, ArrayGeometry]:
    geom = scenario_geometry(request.param)
    return clean(geom), geom


def untouched(before: np.ndarray, after: np.ndarray, changed: set[int]) -> None:
    keep = [c for c in range(before.shape[1]) if c not in changed]
    np.testing.assert_array_equal(after[:, keep], before[:, keep])


def test_device_layout_puts_each_mic_on_its_channel_and_a_beam_on_the_first_unused() -> None:
    geom = scenario_geometry("respeaker-usb-v2")  # mics on 1..4 of 6
    mics = np.random.default_rng(0).standard_normal((100, 4))
    out = F.device_layout(mics, geom)
    assert out.shape == (100, 6)
    np.testing.assert_array_equal(out[:, 1:5], mics)
    np.testing.assert_allclose(out[:, 0], mics.mean(axis=1))
    assert not out[:, 5].any()
    tri = scenario_geometry("triangle")
    np.testing.assert_array_equal(F.device_layout(mics[:, :3], tri), mics[:, :3])


def test_order_faults_move_audio_and_the_true_array_reads_it_back(setup) -> None:
    audio, geom = setup
    original = audio.copy()
    n = geom.n_mics
    faults = [F.swap_channels(audio, geom, 0, n - 1), F.reverse_channels(audio, geom)]
    faults += [F.shift_channels(audio, geom, k) for k in range(1, n)]
    for fault in faults:
        np.testing.assert_array_equal(audio, original)  # the input is not modified
        assert fault.declared is geom
        # The true array reads every mic's original signal from the faulty file.
        np.testing.assert_array_equal(
            mic_signals(fault.audio, fault.true_array), mic_signals(audio, geom)
        )
        moved = {
            c for c in range(audio.shape[1]) if not np.array_equal(fault.audio[:, c], audio[:, c])
        }
        assert set(fault.expected.channels) == moved, fault.description
        untouched(audio, fault.audio, moved)
        assert fault.expected.resolvable and fault.expected.checks == F.ORDER_CHECKS


def test_swap_exchanges_exactly_two_channels() -> None:
    geom = scenario_geometry("respeaker-usb-v2")
    audio = clean(geom)
    fault = F.swap_channels(audio, geom, 1, 3)  # mics 1 and 3: WAV channels 2 and 4
    np.testing.assert_array_equal(fault.audio[:, 2], audio[:, 4])
    np.testing.assert_array_equal(fault.audio[:, 4], audio[:, 2])
    assert fault.expected.channels == (2, 4)
    assert fault.true_array.channels == (1, 4, 3, 2)
    np.testing.assert_array_equal(fault.true_array.positions_m, geom.positions_m)


def test_cyclic_shift_moves_every_channel_by_k() -> None:
    geom = scenario_geometry("square-4mic-10cm")
    audio = clean(geom)
    fault = F.shift_channels(audio, geom, 1)
    for m in range(4):
        np.testing.assert_array_equal(fault.audio[:, (m + 1) % 4], audio[:, m])
    assert fault.expected.channels == (0, 1, 2, 3)
    with pytest.raises(ValueError):
        F.shift_channels(audio, geom, 4)


def test_which_faults_only_a_known_direction_can_tell() -> None:
    tri = scenario_geometry("triangle")
    sq = scenario_geometry("square-4mic-10cm")
    a_tri, a_sq = clean(tri), clean(sq)
    # Every permutation of an equilateral triangle is a rotation or a mirror image.
    assert F.swap_channels(a_tri, tri, 0, 1).expected.needs_truth
    assert F.shift_channels(a_tri, tri, 1).expected.needs_truth
    # On a square, swapping neighbours is not; swapping a diagonal is a mirror; a shift rotates.
    assert not F.swap_channels(a_sq, sq, 0, 1).expected.needs_truth
    assert F.swap_channels(a_sq, sq, 0, 2).expected.needs_truth
    assert F.shift_channels(a_sq, sq, 1).expected.needs_truth
    assert not F.scale_spacing(a_sq, sq, 2.0).expected.needs_truth
    for geom, audio in ((tri, a_tri), (sq, a_sq)):
        assert F.mirror_geometry(audio, geom).expected.needs_truth
        assert F.rotate_front(audio, geom, 90.0).expected.needs_truth


def test_mirrored_geometry_negates_y_and_keeps_the_audio() -> None:
    tri = scenario_geometry("triangle")
    audio = clean(tri)
    fault = F.mirror_geometry(audio, tri)
    np.testing.assert_array_equal(fault.audio, audio)
    np.testing.assert_allclose(fault.declared.positions_m[:, 1], -tri.positions_m[:, 1])
    np.testing.assert_allclose(fault.declared.positions_m[:, [0, 2]], tri.positions_m[:, [0, 2]])
    assert fault.true_array is tri
    # Mic 0 lies on the x axis: only channels 1 and 2 are declared where the other one is.
    assert fault.expected.channels == (1, 2)
    np.testing.assert_allclose(fault.declared.positions_m[1], tri.positions_m[2], atol=1e-9)
    resp = scenario_geometry("respeaker-usb-v2")
    assert F.mirror_geometry(clean(resp), resp).expected.channels == (2, 4)


def test_rotated_front_turns_the_declared_array_counter_clockwise() -> None:
    sq = scenario_geometry("square-4mic-10cm")
    fault = F.rotate_front(clean(sq), sq, 90.0)
    az = np.rad2deg(np.arctan2(fault.declared.positions_m[:, 1], fault.declared.positions_m[:, 0]))
    np.testing.assert_allclose(az, [135.0, -135.0, -45.0, 45.0], atol=1e-9)
    assert fault.expected.channels == (0, 1, 2, 3) and fault.expected.resolvable
    tri = scenario_geometry("triangle")
    rot = F.rotate_front(clean(tri), tri, -90.0)
    np.testing.assert_allclose(rot.declared.centroid_m, tri.centroid_m, atol=1e-12)
    np.testing.assert_allclose(
        np.linalg.norm(rot.declared.positions_m - rot.declared.centroid_m, axis=1),
        np.linalg.norm(tri.positions_m - tri.centroid_m, axis=1),
    )


@pytest.mark.parametrize(
    ("factor", "kind"), [(2.0, "spacing_x2"), (0.5, "spacing_x0.5"), (1000.0, "mm_as_m")]
)
def test_spacing_faults_scale_the_declared_positions(setup, factor: float, kind: str) -> None:
    audio, geom = setup
    fault = F.scale_spacing(audio, geom, factor)
    assert fault.kind == kind
    np.testing.assert_allclose(fault.declared.positions_m, geom.positions_m * factor)
    np.testing.assert_allclose(fault.declared.pair_spacing_m, geom.pair_spacing_m * factor)
    np.testing.assert_array_equal(fault.audio, audio)
    assert fault.expected.checks == ("spacing",) and not fault.expected.resolvable
    assert fault.expected.channels == tuple(sorted(geom.channels))


def test_metres_taken_for_millimetres_is_refused_before_any_check(setup) -> None:
    audio, geom = setup
    with pytest.raises(SslvizError, match="coincident"):
        F.scale_spacing(audio, geom, 0.001)


def test_dead_channel_is_silent_or_noise_far_below(setup) -> None:
    audio, geom = setup
    mic = geom.n_mics - 1
    c = geom.channels[mic]
    fault = F.dead_channel(audio, geom, mic)
    assert not fault.audio[:, c].any()
    untouched(audio, fault.audio, {c})
    assert fault.expected == F.Expected(("dead",), (c,))
    noisy = F.dead_channel(audio, geom, mic, below_db=40.0, seed=3)
    rms = np.sqrt(np.mean(mic_signals(audio, geom) ** 2, axis=0))
    level = 20 * np.log10(np.sqrt(np.mean(noisy.audio[:, c] ** 2)) / np.median(rms))
    assert level == pytest.approx(-40.0, abs=0.5)
    # Noise, not a scaled copy of the mic.
    assert abs(np.corrcoef(noisy.audio[:, c], audio[:, c])[0, 1]) < 0.1


def test_clipped_channel_holds_the_requested_share_at_full_scale(setup) -> None:
    audio, geom = setup
    c = geom.channels[0]
    fault = F.clip_channel(audio, geom, 0, 0.05)
    x = fault.audio[:, c]
    assert np.max(np.abs(x)) == F.FULL_SCALE
    share = np.mean(np.abs(x) == F.FULL_SCALE)
    assert share == pytest.approx(0.05, abs=2.0 / x.size)
    untouched(audio, fault.audio, {c})
    assert fault.expected.checks == ("clipping",) and fault.expected.channels == (c,)


def test_level_faults_dc_polarity_gain(setup) -> None:
    audio, geom = setup
    c = geom.channels[1]
    dc = F.dc_offset(audio, geom, 1, -0.1)
    np.testing.assert_allclose(dc.audio[:, c] - audio[:, c], -0.1)
    inv = F.invert_channel(audio, geom, 1)
    np.testing.assert_array_equal(inv.audio[:, c], -audio[:, c])
    quiet = F.attenuate_channel(audio, geom, 1, -12.0)
    np.testing.assert_allclose(quiet.audio[:, c], audio[:, c] * 10 ** (-12 / 20))
    for fault, check in ((dc, "dc_offset"), (inv, "polarity"), (quiet, "gain")):
        untouched(audio, fault.audio, {c})
        assert fault.expected == F.Expected((check,), (c,))
        assert fault.true_array is geom and fault.declared is geom


@pytest.mark.parametrize("samples", [1, 3, 5])
def test_delayed_channel_is_shifted_by_whole_samples(setup, samples: int) -> None:
    audio, geom = setup
    c = geom.channels[2]
    fault = F.delay_channel(audio, geom, 2, samples)
    np.testing.assert_array_equal(fault.audio[samples:, c], audio[:-samples, c])
    assert not fault.audio[:samples, c].any()
    untouched(audio, fault.audio, {c})
    assert fault.expected == F.Expected(("channel_offset",), (c,))


def test_duplicate_and_mean_of_others(setup) -> None:
    audio, geom = setup
    cs, cc = geom.channels[0], geom.channels[1]
    dup = F.duplicate_channel(audio, geom, 0, 1)
    np.testing.assert_array_equal(dup.audio[:, cc], audio[:, cs])
    untouched(audio, dup.audio, {cc})
    # Which of the two is the copy cannot be told: either one, or both, names it.
    assert dup.expected.names("duplicate", [cc]) and dup.expected.names("duplicate", [cs])
    assert dup.expected.names("duplicate", [cs, cc])
    others = [ch for ch in geom.channels if ch != cc]
    assert not dup.expected.names("duplicate", [others[-1]] if others[-1] != cs else [99])
    mean = F.mean_of_others(audio, geom, 1)
    np.testing.assert_allclose(mean.audio[:, cc], audio[:, others].mean(axis=1))
    untouched(audio, mean.audio, {cc})
    assert mean.expected.names("duplicate", [cc]) and not mean.expected.names("duplicate", [cs])


def test_expected_names_needs_the_check_and_the_exact_channels() -> None:
    exp = F.Expected(F.ORDER_CHECKS, (1, 2), resolvable=True)
    assert exp.names("channel_order", (2, 1)) and exp.names("orientation", [1, 2])
    assert not exp.names("channel_order", [1])
    assert not exp.names("channel_order", [0, 1, 2])
    assert not exp.names("spacing", [1, 2])
    assert not exp.names("channel_order", [])


def test_a_geometry_fault_may_be_named_array_wide() -> None:
    tri = scenario_geometry("triangle")
    mirrored = F.mirror_geometry(clean(tri), tri).expected
    assert mirrored.array_wide and mirrored.channels == (1, 2)
    for channels in ([], [1, 2], [0, 1, 2]):
        assert mirrored.names("orientation", channels)
    assert not mirrored.names("orientation", [0]) and not mirrored.names("spacing", [])
    spacing = F.scale_spacing(clean(tri), tri, 2.0).expected
    assert spacing.names("spacing", []) and not spacing.names("spacing", [0])
    # A channel order fault must name its channels.
    assert not F.swap_channels(clean(tri), tri, 1, 2).expected.names("orientation", [])


@pytest.mark.parametrize("kind", F.FAULT_KINDS)
def test_draw_makes_every_kind_on_every_array(kind: str) -> None:
    for name in ARRAYS:
        geom = scenario_geometry(name)
        audio = clean(geom)
        original = audio.copy()
        fault = F.draw(kind, audio, geom, np.random.default_rng(5))
        np.testing.assert_array_equal(audio, original)
        assert fault.kind == kind
        assert fault.audio.shape == audio.shape and np.all(np.isfinite(fault.audio))
        assert fault.expected.channels and set(fault.expected.channels) <= set(geom.channels)
        changed = not np.array_equal(fault.audio, audio)
        declared_changed = fault.declared is not geom
        assert changed != declared_changed, (
            f"{kind}: exactly one of the audio or the array is faulty"
        )
    with pytest.raises(ValueError, match="unknown fault"):
        F.draw("nope", audio, geom, np.random.default_rng(0))
