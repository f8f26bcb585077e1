"""Why a frame was mislocalized: one line per frame naming the stage(s) that went wrong.

Pure functions of a :class:`FrameBatch` and the truth (no I/O); the Rerun sink logs their
texts in its events view. A frame is mislocalized when its estimate is more than
``TOLERANCE_DEG`` from the truth.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sslviz.analysis.evaluation import TOLERANCE_DEG
from sslviz.engine import result as res
from sslviz.engine.localization import angular_error_deg, wrap_deg
from sslviz.engine.result import FrameBatch

REJECTED = (res.PostFilterReason.REJECT_CLOSURE, res.PostFilterReason.REJECT_GRID)

# A cross-correlation peak "competes" with the highest when it is at least this share of its
# height (issue 12: "a second peak of almost equal height"). Measured on the bundled recordings
# (both modes), a second peak this high is common in right frames too (42 % of pairs in best
# mode, 25 % in paper mode), so it is named only with the pattern that makes it the cause: the
# posterior at one peak, the truth at the other. Of the mislocalized pairs with that pattern,
# 30 % (best) and 42 % (paper) have their two peaks within this ratio, a near tie that the Bayes
# filter can take either way; a truth peak at half the height is a weak direct path, which the
# per-pair text already shows as a wrong xcorr peak.
COMPETING_PEAK_RATIO = 0.8


@dataclass(frozen=True)
class PreviousFrame:
    """The delays of the frame before a batch (its last frame), to tell jumps from stuck peaks."""

    xcorr_argmax_samples: np.ndarray  # (P,)
    posterior_argmax_samples: np.ndarray  # (P,)


def last_frame(batch: FrameBatch) -> PreviousFrame:
    """The :class:`PreviousFrame` for the batch after ``batch`` (non-empty)."""
    return PreviousFrame(
        np.array(batch.xcorr_argmax_samples[-1], dtype=np.float64),
        np.array(batch.posterior_argmax_samples[-1], dtype=np.float64),
    )


def mislocalized(
    azimuth_deg: np.ndarray, truth_deg: np.ndarray, tolerance_deg: float = TOLERANCE_DEG
) -> tuple[np.ndarray, np.ndarray]:
    """``(F,)`` signed error (estimate - truth, wrapped, deg) and ``(F,)`` bool: |error| >
    ``tolerance_deg`` (False where either is NaN)."""
    err = wrap_deg(np.asarray(azimuth_deg, dtype=np.float64) - truth_deg)
    return err, np.isfinite(err) & (np.abs(err) > tolerance_deg)


def pair_state(reason: res.PostFilterReason, blamed: bool) -> str:
    """A pair's post-filter state for the frame's decision ``reason`` (``"rejected:closure"``
    when the failing check blames the pair, ``"held:closure"`` when it failed elsewhere, ...)."""
    if reason in REJECTED:
        return ("rejected:" if blamed else "held:") + reason.label
    if reason == res.PostFilterReason.HELD_INACTIVE:
        return "held:inactive"
    return reason.label


def swapped_source(
    azimuth_deg: np.ndarray,
    sources_deg: np.ndarray,
    scored: int = 0,
    tolerance_deg: float = TOLERANCE_DEG,
) -> np.ndarray:
    """``(F,)`` index of the other real source an estimate points at, -1 for none.

    ``azimuth_deg`` (F,) estimates and ``sources_deg`` (F, S) every source's truth, deg (NaN:
    unknown). A frame is a swap when its estimate is more than ``tolerance_deg`` from source
    ``scored``'s truth but within it of another source's (the nearest such source is given).
    """
    az = np.asarray(azimuth_deg, dtype=np.float64)
    truths = np.asarray(sources_deg, dtype=np.float64)
    err = angular_error_deg(az[:, None], truths)  # (F, S), NaN where unknown
    wrong = np.isfinite(err[:, scored]) & (err[:, scored] > tolerance_deg)
    err = np.where(np.isfinite(err), err, np.inf)
    err[:, scored] = np.inf
    nearest = np.argmin(err, axis=1) if err.size else np.zeros(len(az), dtype=np.intp)
    near = err[np.arange(len(az)), nearest] <= tolerance_deg if err.size else wrong
    return np.where(wrong & near, nearest, -1)


@dataclass(frozen=True)
class CompetingPeaks:
    """Per frame and pair ``(n, P)``: where a competing cross-correlation peak explains a wrong
    posterior (``found``), the peak the posterior chose and the one at the truth (samples),
    and the lower of their heights over the higher."""

    found: np.ndarray  # (n, P) bool
    chosen_samples: np.ndarray  # (n, P)
    truth_samples: np.ndarray  # (n, P)
    ratio: np.ndarray  # (n, P) in [min_ratio, 1]


def competing_peaks(
    xcorr: np.ndarray,
    lags_samples: np.ndarray,
    chosen_samples: np.ndarray,
    truth_samples: np.ndarray,
    *,
    tolerance_samples: float,
    min_ratio: float = COMPETING_PEAK_RATIO,
) -> CompetingPeaks:
    """Which posteriors went to a competing cross-correlation peak instead of the truth's.

    ``xcorr`` (n, P, D) over ``lags_samples`` (D,); ``chosen_samples`` (n, P) the posterior's
    delays and ``truth_samples`` (n, P) the true ones. A peak is an interior local maximum
    above 0 (an end of the lag range is the slope of a peak outside it); it competes when it
    is at least ``min_ratio`` of the highest peak. Found where the chosen delay and the true
    delay are each within ``tolerance_samples`` of a different competing peak, the two peaks
    more than twice that apart (closer ones are the ripple of one lobe, not two paths).
    """
    x = np.asarray(xcorr, dtype=np.float64)
    lags = np.asarray(lags_samples, dtype=np.float64)
    chosen = np.asarray(chosen_samples, dtype=np.float64)
    truth = np.asarray(truth_samples, dtype=np.float64)
    peak = np.zeros(x.shape, dtype=bool)
    mid = x[..., 1:-1]
    peak[..., 1:-1] = (mid > x[..., :-2]) & (mid >= x[..., 2:]) & (mid > 0)
    heights = np.where(peak, x, -np.inf)
    top = heights.max(axis=-1, initial=-np.inf)  # (n, P)
    # A row without peaks has top -inf: nothing competes there (and no inf * 0).
    floor = min_ratio * np.where(np.isfinite(top), top, 0.0)
    competing = peak & (x >= floor[..., None])

    def nearest(delay: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dist = np.where(
            competing, np.abs(lags - np.nan_to_num(delay, nan=np.inf)[..., None]), np.inf
        )
        at = np.argmin(dist, axis=-1) if dist.size else np.zeros(delay.shape, dtype=np.intp)
        ok = np.take_along_axis(dist, at[..., None], axis=-1)[..., 0] <= tolerance_samples
        return at, ok & np.isfinite(delay)

    at_c, ok_c = nearest(chosen)
    at_t, ok_t = nearest(truth)
    apart = np.abs(lags[at_c] - lags[at_t]) > 2.0 * tolerance_samples
    found = ok_c & ok_t & apart
    h_c = np.take_along_axis(x, at_c[..., None], axis=-1)[..., 0]
    h_t = np.take_along_axis(x, at_t[..., None], axis=-1)[..., 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(found, np.minimum(h_c, h_t) / np.maximum(h_c, h_t), np.nan)
    return CompetingPeaks(
        found, np.where(found, lags[at_c], np.nan), np.where(found, lags[at_t], np.nan), ratio
    )


def reflection_text(
    label: str, chosen: float, truth: float, ratio: float, other_source: str | None = None
) -> str:
    """The competing-peak sentence of pair ``label`` (delays in samples); ``other_source``:
    the source whose delay the chosen peak is (then it is that source, not a reflection)."""
    low, high = sorted((chosen, truth))
    head = (
        f"pair {label}: two xcorr peaks at {low:+.2f} and {high:+.2f} samples ({ratio:.2f} "
        f"ratio); the posterior chose {chosen:+.2f}"
    )
    if other_source is not None:
        return f"{head} ({other_source}'s delay), the truth is {truth:+.2f}: {other_source} won"
    return f"{head}, the truth is {truth:+.2f}: a reflection likely won"


def peak_source(
    chosen_samples: np.ndarray, sources_delay_samples: np.ndarray, tolerance_samples: float
) -> np.ndarray:
    """``(n, P)`` index of the other source (not the first) whose true delay is within
    ``tolerance_samples`` of each chosen peak, -1 for none; ``sources_delay_samples``
    (n, P, S) every source's true delays, samples (NaN: unknown)."""
    dist = np.abs(np.asarray(sources_delay_samples)[..., 1:] - chosen_samples[..., None])
    dist = np.where(np.isfinite(dist), dist, np.inf)
    if dist.shape[-1] == 0:
        return np.full(np.shape(chosen_samples), -1)
    k = np.argmin(dist, axis=-1)
    near = np.take_along_axis(dist, k[..., None], axis=-1)[..., 0] <= tolerance_samples
    return np.where(near, k + 1, -1)


def reflected(
    peaks: CompetingPeaks,
    sources_delay_samples: np.ndarray | None = None,
    tolerance_samples: float = 1.0,
) -> np.ndarray:
    """``(n,)`` bool: some pair's posterior went to a competing peak that is no other source's
    delay (``sources_delay_samples`` (n, P, S), as :func:`peak_source`): a reflection."""
    found = peaks.found
    if sources_delay_samples is not None:
        found = found & (
            peak_source(peaks.chosen_samples, sources_delay_samples, tolerance_samples) < 0
        )
    return np.asarray(found.any(axis=1), dtype=bool)


def delay_tolerance(batch: FrameBatch, delay_tolerance_samples: float = 1.0) -> float:
    """How far a delay may be off before it counts as wrong: the tolerance or a lag step."""
    lags = np.asarray(batch.lags_samples, dtype=np.float64)
    step = float(lags[1] - lags[0]) if lags.size > 1 else 1.0
    return max(float(delay_tolerance_samples), step)


def reflection_peaks(
    batch: FrameBatch,
    frames: np.ndarray,
    expected_delay_samples: np.ndarray,
    delay_tolerance_samples: float = 1.0,
) -> CompetingPeaks:
    """:func:`competing_peaks` of the rows ``frames`` of ``batch``: the posterior's argmax
    against ``expected_delay_samples`` (F, P), the delays at the truth, samples."""
    return competing_peaks(
        np.asarray(batch.xcorr)[frames],
        batch.lags_samples,
        np.asarray(batch.posterior_argmax_samples)[frames],
        np.asarray(expected_delay_samples)[frames],
        tolerance_samples=delay_tolerance(batch, delay_tolerance_samples),
    )


def swap_text(
    label: str, source_deg: float, estimate_deg: float, off_deg: float | None = None
) -> str:
    """The sentence of a frame whose estimate points at another real source. ``off_deg``:
    their angular error, when the caller has it (:func:`explain_frames` computes all at once:
    one numpy call a frame was a third of its time on a two-talker recording)."""
    off = off_deg
    if off is None:
        off = float(angular_error_deg(np.array(estimate_deg), np.array(source_deg)))
    return (
        f"the estimate points at {label} (truth {source_deg:.0f}°, {off:.0f}° off), another "
        "real source: a swap, not a failure of the filter"
    )


def jump_text(delta: float, step: float) -> str:
    """`` jumped N lags (+d)`` for a change of ``delta`` samples ('' if none or unknown)."""
    if delta != delta:  # NaN: no previous frame
        return ""
    lags = int(round(delta / step))
    if lags == 0:
        return ""
    return f" jumped {abs(lags)} lag{'s' if abs(lags) != 1 else ''} ({delta:+.2f})"


def explain_frames(
    batch: FrameBatch,
    frames: np.ndarray,
    truth_deg: np.ndarray,
    expected_delay_samples: np.ndarray,
    *,
    pair_labels: Sequence[str],
    tracker: bool,
    previous: PreviousFrame | None = None,
    delay_tolerance_samples: float = 1.0,
    tolerance_deg: float = TOLERANCE_DEG,
    sources_deg: np.ndarray | None = None,
    source_labels: Sequence[str] = (),
    sources_delay_samples: np.ndarray | None = None,
    peaks: CompetingPeaks | None = None,
) -> list[str]:
    """One line per frame ``frames`` (row indices into ``batch``) naming the stage(s) that moved.

    Compares each pair's xcorr argmax, posterior argmax and selected delay with the delays
    expected at the true azimuth (``expected_delay_samples`` (F, P), samples; ``truth_deg``
    (F,) deg) and with the previous frame (row ``k - 1``, or for ``k = 0`` ``previous``, the
    last frame of the batch before). A delay is wrong when it is more than
    ``max(delay_tolerance_samples, lag step)`` off. ``tracker`` (best mode): says whether this
    frame's L(θ) peak was within ``tolerance_deg`` of the truth while the tracker held another
    azimuth, or pointed off too; without it (paper mode, eq. 7) a right delay set means the
    L(θ) peak is off.

    A pair whose posterior went to a competing cross-correlation peak while the truth's delay
    is at the other (``peaks``, :func:`reflection_peaks` of ``frames`` by default) says so:
    a reflection likely won. ``sources_deg`` (F, S) every source's truth (the first is
    ``truth_deg``), named by ``source_labels``: a frame whose estimate points at another
    source (:func:`swapped_source`) is called a swap, and no stage is blamed; with
    ``sources_delay_samples`` (F, P, S) their delays, a competing peak at another source's
    delay is named as that source, not a reflection.
    """
    lags = np.asarray(batch.lags_samples, dtype=np.float64)
    step = float(lags[1] - lags[0]) if lags.size > 1 else 1.0
    tol = max(float(delay_tolerance_samples), step)
    expected = np.asarray(expected_delay_samples, dtype=np.float64)
    truth = np.asarray(truth_deg, dtype=np.float64)
    n_pairs = expected.shape[1]
    nan_row = np.full((1, n_pairs), np.nan)

    def with_prev(column: np.ndarray, last: np.ndarray | None) -> tuple[list, list]:
        cur = np.asarray(column, dtype=np.float64)
        first = nan_row if last is None else last[None, :]
        prev = np.concatenate([first, cur[:-1]], axis=0)
        return cur[frames].tolist(), prev[frames].tolist()

    prev_xa = previous.xcorr_argmax_samples if previous is not None else None
    prev_pa = previous.posterior_argmax_samples if previous is not None else None
    xa_rows, prev_xa_rows = with_prev(batch.xcorr_argmax_samples, prev_xa)
    pa_rows, prev_pa_rows = with_prev(batch.posterior_argmax_samples, prev_pa)
    sel_rows = np.asarray(batch.selected_delay_samples, dtype=np.float64)[frames].tolist()
    exp_rows = expected[frames].tolist()
    blamed_rows = np.asarray(batch.pair_rejected, dtype=bool)[frames].tolist()
    reasons = [res.PostFilterReason(code) for code in batch.reason[frames].tolist()]
    az_arr = np.asarray(batch.azimuth_deg, dtype=np.float64)[frames]
    az_list = az_arr.tolist()
    truth_list = truth[frames].tolist()
    abs_err_list = angular_error_deg(az_arr, truth[frames]).tolist()
    t_list = np.asarray(batch.center_time_s, dtype=np.float64)[frames].tolist()
    f_list = np.asarray(batch.frame_index)[frames].tolist()
    conf_list = np.asarray(batch.confidence, dtype=np.float64)[frames].tolist()
    labels = list(pair_labels)
    if peaks is None:
        peaks = reflection_peaks(batch, frames, expected, delay_tolerance_samples)
    found_rows = peaks.found.tolist()
    chosen_rows, truth_peak_rows = peaks.chosen_samples.tolist(), peaks.truth_samples.tolist()
    ratio_rows = peaks.ratio.tolist()
    peak_source_rows = np.full(peaks.found.shape, -1).tolist()
    if sources_delay_samples is not None:
        peak_source_rows = peak_source(
            peaks.chosen_samples, np.asarray(sources_delay_samples)[frames], tol
        ).tolist()
    swap_list: list[int] = [-1] * len(f_list)
    sources_list: list[list[float]] = []
    swap_off_list: list[float] = []
    if sources_deg is not None:
        sources = np.asarray(sources_deg, dtype=np.float64)[frames]
        swap = swapped_source(az_arr, sources, 0, tolerance_deg)
        swap_list = swap.tolist()
        sources_list = sources.tolist()
        # The estimate's error against the source it swapped to (frames without a swap: unused).
        swapped_to = sources[np.arange(swap.size), np.maximum(swap, 0)]
        swap_off_list = angular_error_deg(az_arr, swapped_to).tolist()
    peak_list: list[float] = []
    peak_near_list: list[bool] = []
    if tracker:
        # Best mode: the tracker, fed by each frame's L(theta), gives the azimuth.
        like = np.asarray(batch.localization_likelihood)[frames]
        grid = np.asarray(batch.azimuth_grid_deg, dtype=np.float64)
        l_peaks = grid[np.argmax(like, axis=1)] if like.size else np.zeros(0)
        peak_list = l_peaks.tolist()
        peak_near_list = (angular_error_deg(l_peaks, truth[frames]) <= tolerance_deg).tolist()

    texts = []
    for i in range(len(f_list)):
        xa, pxa, pa_, ppa = xa_rows[i], prev_xa_rows[i], pa_rows[i], prev_pa_rows[i]
        sel, exp, reason = sel_rows[i], exp_rows[i], reasons[i]
        az, tr = az_list[i], truth_list[i]
        of = f" ({source_labels[0]})" if sources_list else ""
        head = (
            f"t={t_list[i]:.3f}s frame {f_list[i]}: |error| {abs_err_list[i]:.0f}° "
            f"(estimate {az:.0f}°, truth {tr:.0f}°{of})"
        )
        if swap_list[i] >= 0:
            other = swap_list[i]
            texts.append(
                f"{head} [swap]: "
                + swap_text(source_labels[other], sources_list[i][other], az, swap_off_list[i])
            )
            continue
        parts: list[str] = []
        reflected = False
        wrong_sel = any_x = any_post = False
        # Worst pair first (NaN, i.e. no delay yet, counts as worst).
        dist = [abs(sel[p] - exp[p]) if sel[p] == sel[p] else 1e9 for p in range(n_pairs)]
        order = sorted(range(n_pairs), key=lambda p: -dist[p])
        for p in order:
            if sel[p] != sel[p]:  # NaN: nothing accepted yet
                wrong_sel = True
                parts.append(f"pair {labels[p]} has no delay yet")
                continue
            bits = []
            x_wrong = abs(xa[p] - exp[p]) > tol
            any_x |= x_wrong
            if x_wrong:
                bits.append(f"xcorr peak {xa[p]:+.2f}{jump_text(xa[p] - pxa[p], step)}")
            if abs(pa_[p] - exp[p]) > tol:
                any_post = True
                if abs(pa_[p] - ppa[p]) >= step / 2:
                    bits.append(f"posterior peak{jump_text(pa_[p] - ppa[p], step)}")
                else:
                    bits.append(f"posterior peak stuck at {pa_[p]:+.2f}")
            elif x_wrong:
                bits.append("posterior still right")
            if abs(sel[p] - exp[p]) > tol:
                wrong_sel = True
                if sel[p] != pa_[p]:
                    bits.append(f"selected {sel[p]:+.2f} (held)")
            if bits:
                parts.append(f"pair {labels[p]} {', '.join(bits)} (expected {exp[p]:+.2f})")
            if found_rows[i][p]:
                k = peak_source_rows[i][p]
                reflected |= k < 0
                winner = source_labels[k] if k >= 0 else None
                parts.append(
                    reflection_text(
                        labels[p],
                        chosen_rows[i][p],
                        truth_peak_rows[i][p],
                        ratio_rows[i][p],
                        winner,
                    )
                )
        stages = (["reflection"] if reflected else []) + (["xcorr"] if any_x else [])
        stages += ["bayes"] if any_post else []
        if reason == res.PostFilterReason.ACCEPTED:
            parts.append(
                "post-filter accepted a wrong set" if wrong_sel else "post-filter accepted"
            )
            if wrong_sel:
                stages.append("post-filter passed it")
        elif reason in REJECTED:
            blamed = [labels[p] for p in range(n_pairs) if blamed_rows[i][p]]
            who = f", blamed {'/'.join(blamed)}" if blamed else ""
            parts.append(f"post-filter rejected ({reason.label}{who}); held previous set")
            if wrong_sel:
                stages.append("held set wrong")
        elif reason == res.PostFilterReason.HELD_INACTIVE:
            parts.append("activity gate: inactive frame; held previous set")
            if wrong_sel:
                stages.append("held set wrong")
        else:
            parts.append("post-filter off")
        if tracker:
            peak = peak_list[i]
            if peak_near_list[i]:
                stages.append("tracker")
                parts.append(
                    f"this frame's L(θ) peaks at {peak:.0f}°, near the truth, but the "
                    f"tracker holds {az:.0f}° (confidence {conf_list[i]:.2f})"
                )
            else:
                stages += ["L(θ)", "tracker"]
                parts.append(
                    f"this frame's L(θ) peaks at {peak:.0f}° too, and the tracker "
                    f"followed (confidence {conf_list[i]:.2f})"
                )
        elif not wrong_sel:
            stages.append("localization")
            parts.append(
                f"selected delays all within ±{tol:g} of truth, so the L(θ) peak is off "
                f"(confidence {conf_list[i]:.2f})"
            )
        head += f" [{' → '.join(stages)}]"
        texts.append(head + ": " + "; ".join(parts))
    return texts
