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
    peak_list: list[float] = []
    peak_near_list: list[bool] = []
    if tracker:
        # Best mode: the tracker, fed by each frame's L(theta), gives the azimuth.
        like = np.asarray(batch.localization_likelihood)[frames]
        grid = np.asarray(batch.azimuth_grid_deg, dtype=np.float64)
        peaks = grid[np.argmax(like, axis=1)] if like.size else np.zeros(0)
        peak_list = peaks.tolist()
        peak_near_list = (angular_error_deg(peaks, truth[frames]) <= tolerance_deg).tolist()

    texts = []
    for i in range(len(f_list)):
        xa, pxa, pa_, ppa = xa_rows[i], prev_xa_rows[i], pa_rows[i], prev_pa_rows[i]
        sel, exp, reason = sel_rows[i], exp_rows[i], reasons[i]
        az, tr = az_list[i], truth_list[i]
        head = (
            f"t={t_list[i]:.3f}s frame {f_list[i]}: |error| {abs_err_list[i]:.0f}° "
            f"(estimate {az:.0f}°, truth {tr:.0f}°)"
        )
        parts: list[str] = []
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
        stages = (["xcorr"] if any_x else []) + (["bayes"] if any_post else [])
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
