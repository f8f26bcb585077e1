"""Mislocalization explanations: pure functions of a FrameBatch, tested without Rerun."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from sslviz.analysis.evaluation import TOLERANCE_DEG
from sslviz.analysis.explain import (
    PreviousFrame,
    explain_frames,
    jump_text,
    last_frame,
    mislocalized,
    pair_state,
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
