"""``channel_order``: which channel order it names (the peaks' best assignment, or, with a
known direction, the one that fits there, by the peaks, else by steered power) and its line."""

from __future__ import annotations

import math

import numpy as np

from sslviz.analysis.check import order as order_mod
from sslviz.analysis.check.offset import ORDER_MARGIN_SAMPLES, ORDER_RATIO
from sslviz.analysis.check.offset_steered import (
    ROTATION_STEP_DEG,
    TruthReadings,
    order_powers,
    power_at,
    truth_readings,
)
from sslviz.analysis.check.report import CheckResult, DelayStats, OrderFit
from sslviz.analysis.check.steered import block_azimuths, permuted_correlation
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.localization import wrap_deg

Perm = tuple[int, ...]

# When the peaks fit no order at the known direction (near walls, reflections move them),
# the order with this much more steered power there than the declared one is the fix, unless
# a rotation or mirror image has clearly more (1/ORDER_VS_TURN). On the tuning rooms the best
# other order had up to 1.13 times the declared one's power on clean rooms, 1.1-2.4 on order
# faults (the right order in 13 of 15).
ORDER_GAIN_AT_TRUTH = 1.1
ORDER_VS_TURN = 0.97
# An order that is a rotation or mirror image of the array (every order of a triangle) turns
# the talker's apparent direction by that turn, so the loudest turn of its handedness must
# lie within this of it (the orientation check's fault size: a smaller turn is the room's).
# The 27 such orders named on faults of the tune and extra splits were 0-9 deg from it; a
# clean triangle 3 m from its talker in white noise (its blocks' directions all over the
# circle) had a 120-deg rotation within 2 % of the loudest turn's power, 78 deg from it.
ORDER_TURN_TOL_DEG = 30.0
# Assignments within this of the best fit are the same fit (the array's symmetries).
NEAR_SAMPLES = 0.25
# With a known direction, an assignment fits when its residual there is within this.
TRUTH_FIT_SAMPLES = 1.2
# Of the other assignments whose peaks tie at the known direction (the declared one not
# among them), the ones within 1/this of the loudest one's steered power there: on the small
# arrays the right order of a tuning fault was the loudest by 1.3-2 %, its mirror images
# fitting the peaks as well.
TIE_POWER_RATIO = 1.01


def truth_index(truth_deg: np.ndarray) -> np.ndarray:
    """``(F,)`` index of each true azimuth on :data:`order.AZIMUTH_GRID_DEG`."""
    return np.round(wrap_deg(truth_deg) - order_mod.AZIMUTH_GRID_DEG[0]).astype(int) % 360


def fit_at_truth(
    tau: np.ndarray,
    mask: np.ndarray,
    pairs: tuple[tuple[int, int], ...],
    candidates: list[Perm],
    grid: np.ndarray,
    truth_deg: np.ndarray,
    steered: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[float, Perm]:
    """Of ``candidates`` (the declared order first), the one whose ``(F, P)`` delays fit
    ``grid`` at the ``(F,)`` known directions best: ``(median block RMS residual, perm)``.

    A direction on one of the array's symmetry axes fits an assignment and its mirror image
    alike: of the ones within :data:`NEAR_SAMPLES` of the best, the fewest channels moved.
    ``steered``: ``(correlation (B, P, D), the (B,) blocks kept (the F above), lags (D,),
    steering grid (A, P), pairs used (P,))``; then, when the declared order is not among the
    ties, only the ones within :data:`TIE_POWER_RATIO` of the loudest at the known directions
    count: a small array's peaks tie orders whose steered power there does not.
    """
    truth_idx = truth_index(truth_deg)
    scored = []
    for perm in dict.fromkeys(candidates):
        d, m = order_mod.permuted(tau, mask, pairs, perm)
        err = np.where(m, d - grid[truth_idx], 0.0)
        rms = np.sqrt((err**2).sum(axis=1) / np.maximum(m.sum(axis=1), 1))
        scored.append((float(np.median(rms)), perm))
    lowest = min(cost for cost, _ in scored)
    tied = [(cost, perm) for cost, perm in scored if cost <= lowest + NEAR_SAMPLES]
    if steered is not None and len(tied) > 1 and all(n_moved(perm) > 0 for _, perm in tied):
        corr, keep, lags, steer_grid, use = steered
        powers = dict(
            order_powers(
                np.abs(corr[keep]), lags, steer_grid[truth_idx], pairs, len(tied[0][1]), use,
                [perm for _, perm in tied],
            )
        )  # fmt: skip
        loudest = max(powers.values())
        if loudest > 0:
            tied = [item for item in tied if powers[item[1]] >= loudest / TIE_POWER_RATIO]
    cost, perm = min(tied, key=lambda item: (n_moved(item[1]), item[0]))
    return cost, perm


def steered_order(
    delays: DelayStats,
    keep: np.ndarray,
    mask: np.ndarray,
    grid: np.ndarray,
    truth_k: np.ndarray,
    geometry: ArrayGeometry,
    shift: np.ndarray | None,
    readings: TruthReadings | None,
    symmetric: list[Perm],
) -> Perm | None:
    """With a known direction, when the peaks fit no order there: the channel order whose
    steered power at that direction beats the declared order's by :data:`ORDER_GAIN_AT_TRUTH`
    and is within :data:`ORDER_VS_TURN` of any rotation's or mirror image's (else the array is
    turned, which the orientation check reads), and, when it is itself one of the array's
    ``symmetric`` orders, near the loudest turn (:func:`turn_peaks_at_order`); None when there
    is none. ``readings``: the steered powers at ``grid`` when already scored."""
    if delays.correlation is None or delays.lags_samples is None or shift is not None:
        return None
    r = readings or truth_readings(
        np.abs(delays.correlation[keep]), delays.lags_samples, grid, truth_k,
        geometry.pairs, geometry.n_mics, mask[keep].any(axis=0),
    )  # fmt: skip
    if r.declared <= 0 or r.best_order < ORDER_GAIN_AT_TRUTH * r.declared:
        return None
    if r.best_order < ORDER_VS_TURN * r.best_turn:
        return None
    if r.best_perm in symmetric and not turn_peaks_at_order(
        np.abs(delays.correlation[keep]), delays.lags_samples, grid, truth_k, geometry.pairs,
        r.best_perm, mask[keep].any(axis=0),
    ):  # fmt: skip
        return None
    return r.best_perm


def turn_peaks_at_order(
    mag: np.ndarray,
    lags: np.ndarray,
    grid: np.ndarray,
    truth_k: np.ndarray,
    pairs: tuple[tuple[int, int], ...],
    perm: Perm,
    use: np.ndarray,
) -> bool:
    """The order ``perm``, a rotation or mirror image of the array, is within
    :data:`ORDER_TURN_TOL_DEG` of the loudest turn of the same handedness at the known
    directions: the turns' steered power peaks where the order puts the talker. ``mag``
    ``(F, P, D)`` |correlation| of the kept blocks, ``grid`` ``(A, P)``, ``truth_k`` ``(F,)``
    deg, ``use`` ``(P,)`` pairs that count."""
    base = np.round(wrap_deg(truth_k) - order_mod.AZIMUTH_GRID_DEG[0]).astype(int)
    phis = np.arange(-180, 180, ROTATION_STEP_DEG)
    where, sign = order_mod.pair_map(pairs, perm)
    ordered = np.empty((truth_k.size, len(pairs)))
    ordered[:, where] = grid[truth_index(truth_k)] * sign  # what the order expects, per slot
    best: tuple[float, np.ndarray, int] | None = None
    for turns in ((base[None] - phis[:, None]) % 360, (phis[:, None] - base[None] + 358) % 360):
        expected = grid[turns]  # (R, F, P): every turn of one handedness
        gap = np.abs(expected - ordered[None]).max(axis=(1, 2))
        own = int(np.argmin(gap))
        if best is None or gap[own] < best[0]:
            best = (float(gap[own]), expected, own)
    assert best is not None
    _, expected, own = best
    loudest = int(np.argmax(power_at(mag, lags, expected, use)))
    return bool(abs(wrap_deg(float(phis[loudest] - phis[own]))) <= ORDER_TURN_TOL_DEG)


def louder_at_truth(
    delays: DelayStats,
    keep: np.ndarray,
    mask: np.ndarray,
    grid: np.ndarray,
    truth_k: np.ndarray,
    perm: Perm,
) -> bool:
    """The order ``perm`` has more steered power at the known directions than the declared
    one (True when the correlations were not kept). The peaks' best order, at the truth or
    not, is named only then: near a wall the peaks of clean tuning rooms fitted another order
    best with 0.67-0.89 times the declared order's power there, where every order fault the
    peaks named had 1.06-1.91 times."""
    if delays.correlation is None or delays.lags_samples is None:
        return True
    identity = tuple(range(len(perm)))
    powers = dict(
        order_powers(
            np.abs(delays.correlation[keep]), delays.lags_samples, grid[truth_index(truth_k)],
            delays.pairs, len(perm), mask[keep].any(axis=0), [identity, perm],
        )
    )  # fmt: skip
    return powers[perm] > powers[identity]


def block_directions(
    delays: DelayStats,
    keep: np.ndarray,
    tau_k: np.ndarray,
    mask_k: np.ndarray,
    chosen: Perm,
    steer_grid: np.ndarray,
    peak_grid: np.ndarray,
) -> np.ndarray:
    """``(F,)`` grid index of each kept block's direction under the order ``chosen``: from the
    steered power of all pairs at once on ``steer_grid`` (one pair's reflection peak does not
    turn it: near a wall the peaks' best fit was 13-47 deg off on clean rooms), or the peaks'
    best fit on ``peak_grid`` when the correlations were not kept."""
    if delays.correlation is not None and delays.lags_samples is not None:
        corr = permuted_correlation(delays.correlation[keep], delays.pairs, chosen)
        return block_azimuths(corr, delays.lags_samples, steer_grid)
    d, m = order_mod.permuted(tau_k, mask_k, delays.pairs, chosen)
    _, az_idx = order_mod.block_fit(d, m, peak_grid)
    return az_idx


def whitened_directions(
    delays: DelayStats, keep: np.ndarray, chosen: Perm, steer_grid: np.ndarray
) -> np.ndarray | None:
    """``(F,)`` grid index of each kept block's direction under the order ``chosen`` from
    the whitened (GCC-PHAT) correlations' steered power on ``steer_grid`` ``(A, P)``: their
    peaks are the direct path's, not the broad low-frequency lobe about lag 0 that a far
    talker's reverberation gives the plain ones. None when they were not measured."""
    if delays.whitened is None or delays.whitened_lags_samples is None:
        return None
    corr = permuted_correlation(delays.whitened[keep], delays.pairs, chosen)
    return block_azimuths(corr, delays.whitened_lags_samples, steer_grid)


def beats(best: float, declared: float) -> bool:
    """The best assignment clearly fits better than the declared one."""
    return declared > best + ORDER_MARGIN_SAMPLES and best < ORDER_RATIO * declared


def n_moved(perm: Perm) -> int:
    return sum(a != b for a, b in enumerate(perm))


def moved_text(perm: Perm, ch: tuple[int, ...]) -> str:
    moved = [m for m in range(len(perm)) if perm[m] != m]
    return ", ".join(f"mic {m}: channel {ch[m]} -> {ch[perm[m]]}" for m in moved)


def order_result(
    chosen: Perm, fit: OrderFit, geometry: ArrayGeometry, has_truth: bool
) -> CheckResult:
    """``channel_order``: the order ``chosen`` (mic m on the declared mic ``chosen[m]``'s
    channel) against the declared one, with the fits behind it."""
    ch, n = geometry.channels, geometry.n_mics
    figure = (
        f"declared fit {fit.declared_residual_samples:.2f} samples RMS, best "
        f"{fit.best_residual_samples:.2f}"
    )
    if chosen == tuple(range(n)):
        note = ""
        if fit.indistinguishable > 1 and not has_truth:
            note = (
                f"; {fit.indistinguishable} of {math.factorial(n)} assignments are rotations or "
                "mirror images of this array and fit any recording equally: give --truth to "
                "tell them apart"
            )
        return CheckResult(
            "channel_order", "ok", (), fit.declared_residual_samples, ORDER_MARGIN_SAMPLES,
            "samples", f"the declared channel order fits ({figure}){note}",
        )  # fmt: skip
    concerned = tuple(sorted({ch[m] for m in range(n) if chosen[m] != m}))
    corrected = [ch[chosen[m]] for m in range(n)]
    if not has_truth and fit.indistinguishable > 1:
        figure += (
            f"; up to the {fit.indistinguishable} rotations and mirror images of the array, "
            "which fit alike: give --truth to pin the front"
        )
    return CheckResult(
        "channel_order", "fail", concerned, fit.declared_residual_samples, ORDER_MARGIN_SAMPLES,
        "samples", f"channels {', '.join(map(str, concerned))} look swapped "
        f"({moved_text(chosen, ch)}; {figure}): set channels = {corrected} in the array file",
    )  # fmt: skip
