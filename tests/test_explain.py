"""Mislocalization explanations: pure functions of a FrameBatch, tested without Rerun."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from sslviz.analysis.evaluation import TOLERANCE_DEG
from sslviz.analysis.explain import (
    PreviousFrame,
    competing_peaks,
    delay_tolerance,
    explain_frames,
    jump_text,
    last_frame,
    mislocalized,
    pair_state,
    peak_source,
    reflected,
    reflection_peaks,
    swapped_source,
)
from sslviz.engine import result as res
from sslviz.engine.result import FrameBatch

LABELS = ["0-1", "0-2", "1-2"]
LAGS = np.arange(-4.0, 4.5, 1.0)  # step 1 sample
GRID = np.arange(-180.0, 180.0, 10.0)  # 36 azimuths


def batch(
    *,
    xcorr_argmax: list[list[float]],
    posterior_argmax: list[list[float]],
    selected: list[list[float]],
    reason: list[res.PostFilterReason],
    azimuth: list[float],
    blamed: list[list[bool]] | None = None,
    peak_deg: list[float] | None = None,
    confidence: list[float] | None = None,
) -> FrameBatch:
    """F frames of 3 pairs with only the columns the explanations read set; L(theta) peaks at
    ``peak_deg`` (default: at the estimate)."""
    n, p, d, a = len(reason), len(LABELS), LAGS.size, GRID.size
    peaks = azimuth if peak_deg is None else peak_deg
    like = np.zeros((n, a))
    like[np.arange(n), [int(np.argmin(np.abs(GRID - pk))) for pk in peaks]] = 1.0
    frame = np.arange(100, 100 + n)
    return FrameBatch(
        frame_index=frame,
        center_sample=frame * 256 + 512,
        center_time_s=(frame * 256 + 512) / 16_000.0,
        lags_samples=LAGS,
        xcorr=np.zeros((n, p, d)),
        likelihood=np.zeros((n, p, d)),
        prior=np.zeros((n, p, d)),
        posterior=np.zeros((n, p, d)),
        xcorr_argmax_samples=np.array(xcorr_argmax, dtype=float),
        posterior_argmax_samples=np.array(posterior_argmax, dtype=float),
        posterior_std_samples=np.ones((n, p)),
        selected_delay_samples=np.array(selected, dtype=float),
        accepted=np.array([r == res.PostFilterReason.ACCEPTED for r in reason]),
        reason=np.array(reason, dtype=np.uint8),
        pair_rejected=np.array(blamed if blamed is not None else [[False] * p] * n),
        closure_residual_samples=np.zeros(n),
        grid_residual_samples=np.zeros(n),
        active=np.array([r != res.PostFilterReason.HELD_INACTIVE for r in reason]),
        level_db=np.full(n, -30.0),
        azimuth_grid_deg=GRID,
        localization_likelihood=like,
        tracker_posterior=np.zeros((n, a)),
        azimuth_deg=np.array(azimuth, dtype=float),
        confidence=np.array(confidence if confidence is not None else [0.5] * n),
    )


EXPECTED = [[1.0, -1.0, -2.0]]  # delays at the true azimuth, one frame
TRUTH = np.array([30.0])


def test_tolerance_is_the_evaluation_s() -> None:
    assert TOLERANCE_DEG == 15.0
    err, bad = mislocalized(
        np.array([50.0, 44.0, np.nan, -170.0]), np.array([30.0, 30.0, 30.0, 170.0])
    )
    assert np.allclose(err[[0, 1, 3]], [20.0, 14.0, 20.0]) and np.isnan(err[2])
    assert bad.tolist() == [True, False, False, True]


def test_pair_states_and_jump_texts() -> None:
    assert pair_state(res.PostFilterReason.ACCEPTED, True) == "accepted"
    assert pair_state(res.PostFilterReason.REJECT_CLOSURE, True) == "rejected:closure"
    assert pair_state(res.PostFilterReason.REJECT_GRID, False) == "held:grid"
    assert pair_state(res.PostFilterReason.HELD_INACTIVE, False) == "held:inactive"
    assert pair_state(res.PostFilterReason.NOT_CHECKED, False) == "off"
    assert jump_text(float("nan"), 1.0) == ""
    assert jump_text(0.2, 1.0) == ""
    assert jump_text(-1.0, 1.0) == " jumped 1 lag (-1.00)"
    assert jump_text(3.0, 1.5) == " jumped 2 lags (+3.00)"


def test_paper_mode_blames_the_localization_when_the_delays_are_right() -> None:
    b = batch(
        xcorr_argmax=[[1.0, -1.0, -2.0]],
        posterior_argmax=[[1.0, -1.0, -2.0]],
        selected=[[1.0, -1.0, -2.0]],
        reason=[res.PostFilterReason.ACCEPTED],
        azimuth=[-90.0],
        confidence=[0.25],
    )
    texts = explain_frames(b, np.array([0]), TRUTH, EXPECTED, pair_labels=LABELS, tracker=False)
    assert texts == [
        "t=1.632s frame 100: |error| 120° (estimate -90°, truth 30°) [localization]: "
        "post-filter accepted; selected delays all within ±1 of truth, so the L(θ) peak is off "
        "(confidence 0.25)"
    ]


def test_best_mode_tracker_held_on_while_l_theta_was_right() -> None:
    b = batch(
        xcorr_argmax=[[1.0, -1.0, -2.0]],
        posterior_argmax=[[1.0, -1.0, -2.0]],
        selected=[[1.0, -1.0, -2.0]],
        reason=[res.PostFilterReason.ACCEPTED],
        azimuth=[-90.0],
        peak_deg=[40.0],  # 10 deg from the truth: within the tolerance
        confidence=[0.75],
    )
    texts = explain_frames(b, np.array([0]), TRUTH, EXPECTED, pair_labels=LABELS, tracker=True)
    assert texts == [
        "t=1.632s frame 100: |error| 120° (estimate -90°, truth 30°) [tracker]: "
        "post-filter accepted; this frame's L(θ) peaks at 40°, near the truth, but the tracker "
        "holds -90° (confidence 0.75)"
    ]


def test_best_mode_tracker_followed_a_wrong_l_theta_and_a_wrong_accepted_set() -> None:
    b = batch(
        xcorr_argmax=[[1.0, -1.0, -2.0]],
        posterior_argmax=[[1.0, 2.0, -2.0]],  # pair 0-2 posterior 3 lags off
        selected=[[1.0, 2.0, -2.0]],
        reason=[res.PostFilterReason.ACCEPTED],
        azimuth=[-90.0],
    )
    prev = PreviousFrame(np.array([1.0, -1.0, -2.0]), np.array([1.0, -1.0, -2.0]))
    texts = explain_frames(
        b, np.array([0]), TRUTH, EXPECTED, pair_labels=LABELS, tracker=True, previous=prev
    )
    assert texts == [
        "t=1.632s frame 100: |error| 120° (estimate -90°, truth 30°) "
        "[bayes → post-filter passed it → L(θ) → tracker]: "
        "pair 0-2 posterior peak jumped 3 lags (+3.00) (expected -1.00); "
        "post-filter accepted a wrong set; "
        "this frame's L(θ) peaks at -90° too, and the tracker followed (confidence 0.50)"
    ]


def test_post_filter_rejected_and_held_a_wrong_set() -> None:
    # Frame 1: pair 0-1's xcorr and posterior jump and the closure check rejects (0-1 blamed);
    # the held set is wrong on 0-2 (posterior stuck off) and 1-2 (posterior right again).
    b = batch(
        xcorr_argmax=[[1.0, -1.0, -2.0], [3.0, -1.0, -2.0]],
        posterior_argmax=[[1.0, 1.0, 0.0], [3.0, 1.0, -2.0]],
        selected=[[1.0, 1.0, 0.0], [1.0, 1.0, 0.0]],
        reason=[res.PostFilterReason.ACCEPTED, res.PostFilterReason.REJECT_CLOSURE],
        blamed=[[False, False, False], [True, False, False]],
        azimuth=[30.0, 60.0],
    )
    truth = np.array([30.0, 30.0])
    expected = np.array([[1.0, -1.0, -2.0], [1.0, -1.0, -2.0]])
    texts = explain_frames(b, np.array([1]), truth, expected, pair_labels=LABELS, tracker=False)
    # Worst pairs first (0-2 and 1-2 two samples off, in pair order), then 0-1.
    assert texts == [
        "t=1.648s frame 101: |error| 30° (estimate 60°, truth 30°) "
        "[xcorr → bayes → held set wrong]: "
        "pair 0-2 posterior peak stuck at +1.00 (expected -1.00); "
        "pair 1-2 selected +0.00 (held) (expected -2.00); "
        "pair 0-1 xcorr peak +3.00 jumped 2 lags (+2.00), posterior peak jumped 2 lags (+2.00) "
        "(expected +1.00); "
        "post-filter rejected (closure, blamed 0-1); held previous set"
    ]


def test_inactive_frame_without_delays_yet_and_xcorr_alone_wrong() -> None:
    nan = float("nan")
    b = batch(
        xcorr_argmax=[[4.0, -1.0, -2.0]],
        posterior_argmax=[[1.0, -1.0, -2.0]],
        selected=[[1.0, nan, -2.0]],
        reason=[res.PostFilterReason.HELD_INACTIVE],
        azimuth=[100.0],
    )
    texts = explain_frames(b, np.array([0]), TRUTH, EXPECTED, pair_labels=LABELS, tracker=False)
    # No previous frame: no jump is claimed. The pair without a delay comes first (worst).
    assert texts == [
        "t=1.632s frame 100: |error| 70° (estimate 100°, truth 30°) [xcorr → held set wrong]: "
        "pair 0-2 has no delay yet; "
        "pair 0-1 xcorr peak +4.00, posterior still right (expected +1.00); "
        "activity gate: inactive frame; held previous set"
    ]


def test_post_filter_off_and_last_frame() -> None:
    b = batch(
        xcorr_argmax=[[1.0, -1.0, -2.0]],
        posterior_argmax=[[1.0, -1.0, -2.0]],
        selected=[[1.0, -1.0, -2.0]],
        reason=[res.PostFilterReason.NOT_CHECKED],
        azimuth=[-150.0],
    )
    texts = explain_frames(b, np.array([0]), TRUTH, EXPECTED, pair_labels=LABELS, tracker=False)
    assert texts[0].endswith(
        "[localization]: post-filter off; selected delays all within ±1 of truth, so the L(θ) "
        "peak is off (confidence 0.50)"
    )
    assert "|error| 180°" in texts[0]
    prev = last_frame(b)
    assert prev.posterior_argmax_samples.tolist() == [1.0, -1.0, -2.0]


def test_explain_imports_no_rerun() -> None:
    code = "import sys, sslviz.analysis.explain; assert 'rerun' not in sys.modules"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


# ----------------------------------------------------------------------------------------------
# Several sources: a swap to another real source is not a failure


def test_swapped_source_is_the_other_source_the_estimate_points_at() -> None:
    sources = np.array(
        [
            [30.0, 90.0, -100.0],  # estimate 95: source 1, 5 deg off
            [30.0, 90.0, -100.0],  # estimate 35: right for source 0, no swap
            [30.0, 90.0, -100.0],  # estimate 180: near none
            [30.0, 90.0, -170.0],  # estimate 178: source 2 across +-180
            [30.0, np.nan, 100.0],  # estimate 95: source 1 unknown, source 2 within 5
            [np.nan, 90.0, -100.0],  # estimate 90: source 0 unknown, so not wrong for it
            [30.0, 90.0, -100.0],  # no estimate
        ]
    )
    az = np.array([95.0, 35.0, 180.0, 178.0, 95.0, 90.0, np.nan])
    assert swapped_source(az, sources).tolist() == [1, -1, -1, 2, 2, -1, -1]
    # The tolerance decides: 20 deg off source 1 is no swap at 15, one at 25.
    far = np.array([110.0])
    assert swapped_source(far, sources[:1]).tolist() == [-1]
    assert swapped_source(far, sources[:1], tolerance_deg=25.0).tolist() == [1]
    # Another source scored: an estimate at source 0 is then the swap.
    assert swapped_source(np.array([31.0]), sources[:1], scored=1).tolist() == [0]


def test_a_swap_is_said_and_nothing_is_blamed() -> None:
    b = batch(
        xcorr_argmax=[[1.0, -1.0, -2.0], [4.0, 3.0, -2.0]],
        posterior_argmax=[[1.0, -1.0, -2.0], [4.0, 3.0, -2.0]],
        selected=[[1.0, -1.0, -2.0], [4.0, 3.0, -2.0]],
        reason=[res.PostFilterReason.ACCEPTED] * 2,
        azimuth=[97.0, -150.0],
    )
    truth = np.array([30.0, 30.0])
    expected = np.array(EXPECTED * 2)
    sources = np.array([[30.0, 95.0], [30.0, 95.0]])
    texts = explain_frames(
        b,
        np.array([0, 1]),
        truth,
        expected,
        pair_labels=LABELS,
        tracker=True,
        sources_deg=sources,
        source_labels=["talker A", "source 2"],
    )
    assert texts[0] == (
        "t=1.632s frame 100: |error| 67° (estimate 97°, truth 30° (talker A)) [swap]: "
        "the estimate points at source 2 (truth 95°, 2° off), another real source: a swap, "
        "not a failure of the filter"
    )
    # Frame 101 points at neither source: the stages are blamed as without sources.
    assert texts[1].startswith(
        "t=1.648s frame 101: |error| 180° (estimate -150°, truth 30° (talker A)) [xcorr → bayes"
    )
    assert "swap" not in texts[1]
    alone = explain_frames(b, np.array([1]), truth, expected, pair_labels=LABELS, tracker=True)
    assert texts[1] == alone[0].replace("truth 30°)", "truth 30° (talker A))")


# ----------------------------------------------------------------------------------------------
# A competing cross-correlation peak: a reflection likely won

FINE_LAGS = np.arange(-10.0, 10.25, 0.5)


def two_peaks(first: float, second: float, height: float, width: float = 0.8) -> np.ndarray:
    """A cross-correlation over FINE_LAGS: peaks of 1 at ``first`` and ``height`` at ``second``."""
    return np.maximum(
        np.exp(-0.5 * ((FINE_LAGS - first) / width) ** 2),
        height * np.exp(-0.5 * ((FINE_LAGS - second) / width) ** 2),
    )


def test_competing_peaks_need_two_peaks_of_near_height_at_the_choice_and_the_truth() -> None:
    curves = np.stack(
        [
            two_peaks(-3.0, 2.0, 0.93),  # chose the higher (-3), truth at the other: found
            two_peaks(2.0, -3.0, 0.85),  # chose the lower (-3), truth at the higher: found
            two_peaks(-3.0, 2.0, 0.6),  # the truth's peak too low: not found
            two_peaks(-3.0, 2.0, 0.93),  # the posterior at neither peak: not found
            two_peaks(-3.0, -1.5, 0.95),  # the two only 1.5 apart (one lobe): not found
            two_peaks(-3.0, 2.0, 0.93),  # the posterior is at the truth: not found
        ]
    )[:, None, :]  # (6 frames, 1 pair, D)
    chosen = np.array([[-3.0], [-3.0], [-3.0], [-6.5], [-3.0], [2.0]])
    truth = np.array([[2.2], [2.0], [2.0], [2.0], [-1.5], [2.0]])
    found = competing_peaks(curves, FINE_LAGS, chosen, truth, tolerance_samples=1.0)
    assert found.found[:, 0].tolist() == [True, True, False, False, False, False]
    assert found.chosen_samples[:2, 0].tolist() == [-3.0, -3.0]
    assert found.truth_samples[:2, 0].tolist() == [2.0, 2.0]
    assert found.ratio[:2, 0] == pytest.approx([0.93, 0.85], abs=1e-3)
    assert np.all(np.isnan(found.ratio[2:, 0]))
    # The ratio threshold is the knob: 0.6 passes at 0.5.
    low = competing_peaks(curves[2:3], FINE_LAGS, chosen[2:3], truth[2:3], tolerance_samples=1.0)
    assert not low.found[0, 0]
    low = competing_peaks(
        curves[2:3], FINE_LAGS, chosen[2:3], truth[2:3], tolerance_samples=1.0, min_ratio=0.5
    )
    assert low.found[0, 0] and low.ratio[0, 0] == pytest.approx(0.6, abs=1e-3)


def test_a_rising_edge_of_the_lag_range_is_no_peak() -> None:
    edge = np.linspace(0.0, 1.0, FINE_LAGS.size)  # max at the last lag: a slope, not a peak
    curve = np.maximum(edge, 0.9 * np.exp(-0.5 * ((FINE_LAGS + 3.0) / 0.8) ** 2))
    found = competing_peaks(
        curve[None, None, :],
        FINE_LAGS,
        np.array([[10.0]]),
        np.array([[-3.0]]),
        tolerance_samples=1.0,
    )
    assert not found.found[0, 0]
    # Interior peaks only: the one at -3 is then the highest, and nothing competes with it.
    assert np.isnan(found.ratio[0, 0])


def reflection_batch() -> FrameBatch:
    """One frame on FINE_LAGS whose pair 0-1 posterior went to an xcorr peak at -3, the truth's
    at +2 (0.9 of it); the others right."""
    b = batch(
        xcorr_argmax=[[-3.0, -1.0, -2.0]],
        posterior_argmax=[[-3.0, -1.0, -2.0]],
        selected=[[-3.0, -1.0, -2.0]],
        reason=[res.PostFilterReason.ACCEPTED],
        azimuth=[-60.0],
    )
    xcorr = np.stack(
        [two_peaks(-3.0, 2.0, 0.9), two_peaks(-1.0, -1.0, 1.0), two_peaks(-2.0, -2.0, 1.0)]
    )
    n, p, d = 1, 3, FINE_LAGS.size
    return dataclasses.replace(
        b, lags_samples=FINE_LAGS, xcorr=xcorr[None], **{k: np.zeros((n, p, d)) for k in CURVES}
    )


CURVES = ("likelihood", "prior", "posterior")


def test_a_reflection_is_named_with_its_two_peaks() -> None:
    b = reflection_batch()
    expected = np.array([[2.0, -1.0, -2.0]])
    texts = explain_frames(b, np.array([0]), TRUTH, expected, pair_labels=LABELS, tracker=False)
    assert texts == [
        "t=1.632s frame 100: |error| 90° (estimate -60°, truth 30°) "
        "[reflection → xcorr → bayes → post-filter passed it]: "
        "pair 0-1 xcorr peak -3.00, posterior peak stuck at -3.00 (expected +2.00); "
        "pair 0-1: two xcorr peaks at -3.00 and +2.00 samples (0.90 ratio); the posterior "
        "chose -3.00, the truth is +2.00: a reflection likely won; "
        "post-filter accepted a wrong set"
    ]
    peaks = reflection_peaks(b, np.array([0]), expected)
    assert peaks.found.tolist() == [[True, False, False]]
    assert reflected(peaks).tolist() == [True]


def test_a_competing_peak_at_another_source_s_delay_is_that_source() -> None:
    b = reflection_batch()
    expected = np.array([[2.0, -1.0, -2.0]])
    # Source 2's delays: pair 0-1 at -3.4, within the tolerance of the chosen peak.
    delays = np.stack([expected, np.array([[-3.4, 5.0, 5.0]])], axis=2)  # (F, P, S)
    assert peak_source(np.array([[-3.0, np.nan, 4.0]]), delays, 1.0).tolist() == [[1, -1, 1]]
    texts = explain_frames(
        b,
        np.array([0]),
        TRUTH,
        expected,
        pair_labels=LABELS,
        tracker=False,
        sources_deg=np.array([[30.0, 150.0]]),
        source_labels=["talker A", "talker B"],
        sources_delay_samples=delays,
    )
    assert "(talker B's delay), the truth is +2.00: talker B won" in texts[0]
    assert "reflection" not in texts[0]
    peaks = reflection_peaks(b, np.array([0]), expected)
    assert reflected(peaks, delays, 1.0).tolist() == [False]
    assert delay_tolerance(b) == 1.0 and delay_tolerance(b, 0.25) == 0.5
