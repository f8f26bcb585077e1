"""The geometry checks of one recording, in the order they depend on each other:
``channel_offset`` (a delayed channel would read as a wrong order), ``spacing`` and ``rate``,
``channel_order``, ``orientation``; and the corrected array they imply."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sslviz.analysis.check import order as order_mod
from sslviz.analysis.check.offset import ORDER_MARGIN_SAMPLES, channel_offset
from sslviz.analysis.check.offset_steered import (
    SCALES,
    TruthReadings,
    power_at,
    truth_index,
    truth_readings,
)
from sslviz.analysis.check.order_choice import (
    NEAR_SAMPLES,
    TRUTH_FIT_SAMPLES,
    beats,
    block_directions,
    fit_at_truth,
    louder_at_truth,
    n_moved,
    order_result,
    steered_order,
    whitened_directions,
)
from sslviz.analysis.check.orientation import (
    ORIENTATION_TOL_DEG,
    SPREAD_FIT_DEG,
    orientation_fit,
    orientation_result,
    oriented_positions,
)
from sslviz.analysis.check.rate import rate_result
from sslviz.analysis.check.report import ArrayFix, CheckResult, DelayStats, OrderFit
from sslviz.analysis.check.spacing import (
    GAIN_WARN,
    SCALE_HIGH_FAIL,
    SCALE_LOW_FAIL,
    beyond_limit_result,
    beyond_limit_scale,
    snap,
    spacing_result,
    steered_scale,
    truth_scale,
    whitened_result,
    whitened_scale,
)
from sslviz.analysis.check.steered import permuted_correlation
from sslviz.analysis.evaluation import TruthFn
from sslviz.engine.geometry import ArrayGeometry

GEOMETRY_CHECKS = ("channel_offset", "spacing", "rate", "channel_order", "orientation")


def geometry_checks(
    delays: DelayStats,
    geometry: ArrayGeometry,
    unusable: set[int],
    truth_deg: TruthFn | None,
    c: float,
    sample_rate_hz: int,
    expected_rate_hz: int | None,
) -> tuple[list[CheckResult], OrderFit | None, ArrayFix | None, int]:
    """The results of :data:`GEOMETRY_CHECKS` (in that order), the order fit, the fix (None
    when nothing is to change) and the number of usable blocks. ``unusable``: mics whose pairs
    do not count (dead, copies); ``c`` m/s; the rates in Hz."""
    pairs, n, ch = geometry.pairs, geometry.n_mics, geometry.channels
    fs = delays.sample_rate_hz
    mask = delays.confident.copy()
    for p, (i, j) in enumerate(pairs):
        if i in unusable or j in unusable:
            mask[:, p] = False
    tau = np.nan_to_num(delays.delay_samples)
    grid = geometry.delay_grid_samples(order_mod.AZIMUTH_GRID_DEG, fs, c)
    truth = truth_deg(delays.frame_time_s) if truth_deg is not None else None
    n_conf = int(order_mod.usable(mask).sum())
    results: list[CheckResult] = []
    n_pairs_left = sum(1 for i, j in pairs if i not in unusable and j not in unusable)
    if n_pairs_left < order_mod.MIN_PAIRS_PER_BLOCK or n_conf < order_mod.MIN_BLOCKS:
        if n_pairs_left < order_mod.MIN_PAIRS_PER_BLOCK:
            # One delay fits some direction of any array: louder speech would not help.
            msg = (
                f"the geometry cannot be tested with {n_pairs_left} usable mic pair(s): "
                f"it needs {order_mod.MIN_PAIRS_PER_BLOCK} (3 working mics)"
            )
        else:
            msg = "too few confident frames to test the geometry (speak louder or longer)"
        for name in GEOMETRY_CHECKS:
            results.append(CheckResult(name, "ok", (), None, None, "", msg))
        return results, None, None, n_conf

    # Offsets first: a delayed channel would otherwise read as a wrong order.
    scale = order_mod.estimate_scale(tau, mask, grid)
    scale_used = scale if math.isfinite(scale) else 1.0
    # A delayed channel biases the scale too: the offset is sought at the declared scale,
    # then at the measured one.
    # An offset must explain the delays better than a wrong scale (and a rotation) would.
    scaled = grid * scale_used
    # A rotation that also needs the scale changed is only the likelier reading when the
    # scale is clearly off anyway (a spacing fault).
    scale_off = not SCALE_LOW_FAIL < scale_used < SCALE_HIGH_FAIL
    symmetric = order_mod.symmetries(geometry)
    block_corr, lags = delays.correlation, delays.lags_samples
    keep = order_mod.usable(mask)
    readings: TruthReadings | None = None  # every reading's steered power at the truth
    if truth is not None and block_corr is not None and lags is not None:
        readings = truth_readings(
            np.abs(block_corr[keep]), lags, grid, truth[keep], pairs, n, mask[keep].any(axis=0)
        )
    offset = channel_offset(
        tau, mask, pairs, n, grid, scaled, truth, ch, scale_off, symmetric, block_corr, lags,
        readings,
    )  # fmt: skip
    if not offset.result.is_problem and abs(scale_used - 1.0) > 0.05:
        at_scale = channel_offset(
            tau, mask, pairs, n, scaled, scaled, truth, ch, scale_off, symmetric, block_corr, lags
        )
        if at_scale.result.is_problem:
            offset = at_scale
    results.append(offset.result)
    tau = tau - offset.shift[None, :]
    if offset.result.is_problem:
        scale = order_mod.estimate_scale(tau, mask, grid)
        scale_used = scale if math.isfinite(scale) else 1.0
    costs = order_mod.assignment_costs(tau, mask, pairs, grid * scale_used, n)
    identity = tuple(range(n))
    if costs[0][0] != identity:
        # A wrong order also misleads the scale: measure it again under the best order.
        d, m = order_mod.permuted(tau, mask, pairs, costs[0][0])
        rescaled = order_mod.estimate_scale(d, m, grid)
        if math.isfinite(rescaled):
            costs2 = order_mod.assignment_costs(tau, mask, pairs, grid * rescaled, n)
            if costs2[0][1] < costs[0][1]:
                costs, scale, scale_used = costs2, rescaled, rescaled
    # A named offset is taken off the correlations too (their lags moved by it).
    shift = offset.shift if offset.result.is_problem else None
    verdict_scale, gain = steered_scale(delays, keep, grid, scale, shift)
    spacing = spacing_result(verdict_scale, gain)
    if spacing.status != "fail" and shift is None and truth is not None:
        at_truth = truth_scale(readings)
        if at_truth is not None:
            verdict_scale, gain = at_truth
            spacing = spacing_result(verdict_scale, gain, " at the known direction")
    if spacing.status == "ok" and shift is None:
        # The whitened correlations' peaks are narrow and less pulled towards lag 0: a
        # spacing half the true one shows there when the plain peaks hardly move.
        whitened = whitened_result(*whitened_scale(delays, keep, mask, grid))
        if whitened is not None:
            spacing = whitened
            verdict_scale = float(spacing.value) if spacing.value is not None else scale
    if spacing.status == "ok" and shift is None:
        # Delays beyond the physical limit that no offset explains: no right array gives
        # them (a x0.5 spacing of the triangle whose steered power read x1.68 at 1.17).
        needed, beyond = beyond_limit_scale(tau, mask, delays.limit_samples)
        if beyond and needed > 1.0:
            verdict_scale = needed
            spacing = beyond_limit_result(needed, len(beyond))
    spacing_at = len(results)
    results.append(spacing)
    peaks_scale = scale
    if spacing.is_problem:
        scale = verdict_scale
    results.append(
        rate_result(scale if spacing.is_problem else 1.0, sample_rate_hz, expected_rate_hz)
    )
    grid_s = grid * scale_used
    declared_cost = next(cost for perm, cost in costs if perm == identity)
    best_perm, best_cost = costs[0]
    near = [perm for perm, cost in costs if cost <= best_cost + NEAR_SAMPLES]

    chosen: tuple[int, ...] = identity
    by_steered_order = False
    orient = None
    read_turn = False  # the blocks' directions are read for the orientation
    if truth is not None:
        truth_k = truth[keep]
        tie_steer = None
        if block_corr is not None and lags is not None and shift is None and not unusable:
            tie_steer = (
                block_corr, keep, lags, grid * (scale if spacing.status == "fail" else 1.0),
                mask[keep].any(axis=0),
            )  # fmt: skip
        truth_cost, perm = fit_at_truth(
            tau[keep], mask[keep], pairs, [identity, *near], grid_s, truth_k, tie_steer
        )
        if truth_cost <= max(TRUTH_FIT_SAMPLES, best_cost + NEAR_SAMPLES):
            chosen = perm
        elif (
            steered := steered_order(
                delays,
                keep,
                mask,
                grid * (scale if spacing.status == "fail" else 1.0),
                truth_k,
                geometry,
                shift,
                None if spacing.status == "fail" else readings,
                symmetric,
            )
        ) is not None:
            chosen, by_steered_order = steered, True
            if spacing.status == "warn" and delays.correlation is not None:
                # A wrong order misleads the steered scale too: read it again under the order.
                reordered = dataclasses.replace(
                    delays, correlation=permuted_correlation(delays.correlation, pairs, chosen)
                )
                d, m = order_mod.permuted(tau, mask, pairs, chosen)
                peaks = order_mod.estimate_scale(d, m, grid)
                reread, gain = steered_scale(reordered, keep, grid, peaks)
                spacing = results[spacing_at] = spacing_result(reread, gain)
                scale = reread if spacing.is_problem else scale
                results[spacing_at + 1] = rate_result(
                    scale if spacing.is_problem else 1.0, sample_rate_hz, expected_rate_hz
                )
        else:
            chosen = identity if declared_cost <= best_cost + ORDER_MARGIN_SAMPLES else best_perm
            read_turn = True
        at = grid * (scale if spacing.status == "fail" else 1.0)
        if (
            chosen != identity
            and not by_steered_order
            and shift is None
            and not louder_at_truth(delays, keep, mask, at, truth_k, chosen)
        ):
            # The peaks' order is not the correlations' at the known direction: the room's.
            chosen, read_turn = identity, True
        if (
            chosen != identity
            and spacing.is_problem
            and shift is None
            and readings is not None
            and block_corr is not None
            and lags is not None
            and order_explains_scale(
                block_corr[keep], lags, grid, truth_k, pairs, mask[keep].any(axis=0), chosen,
                verdict_scale,
            )
        ):  # fmt: skip
            # The scale was read under the wrong order: under the named one it says nothing.
            spacing = results[spacing_at] = spacing_result(1.0, 1.0, " under the named order")
            scale = peaks_scale
            results[spacing_at + 1] = rate_result(1.0, sample_rate_hz, expected_rate_hz)
            at = grid
        if read_turn:
            if shift is not None and chosen == identity:
                at = at + shift[None, :]
            az_idx = block_directions(delays, keep, tau[keep], mask[keep], chosen, at, grid_s)
            orient = orientation_fit(order_mod.AZIMUTH_GRID_DEG[az_idx], truth_k)
            if (
                orient[2] > SPREAD_FIT_DEG
                and (abs(orient[0]) > ORIENTATION_TOL_DEG or orient[1])
                and spacing.status != "fail"
                and shift is None
                and not unusable
                and (w_idx := whitened_directions(delays, keep, chosen, at)) is not None
            ):
                # The plain blocks scatter about a turn (a far talker's reverberant low
                # frequencies broaden every peak about lag 0); the whitened ones, when they
                # fit a turn, read it from the direct path.
                sharp = orientation_fit(order_mod.AZIMUTH_GRID_DEG[w_idx], truth_k)
                if sharp[2] <= SPREAD_FIT_DEG:
                    orient = sharp
    elif beats(best_cost, declared_cost):
        # The near-best closest to the declared order (fewest channels moved).
        chosen = min(near, key=n_moved)

    fit = OrderFit(
        declared_residual_samples=declared_cost,
        best_residual_samples=best_cost,
        best_channels=tuple(ch[best_perm[m]] for m in range(n)),
        candidates=tuple(
            (tuple(ch[s] for s in perm), cost) for perm, cost in costs[: order_mod.CANDIDATES_KEPT]
        ),
        indistinguishable=len(symmetric),
        n_assignments=math.factorial(n) if n <= order_mod.EXHAUSTIVE_MAX_MICS else len(costs),
        scale=scale,
    )  # fmt: skip
    results.append(order_result(chosen, fit, geometry, truth is not None))
    orientation = orientation_result(chosen, orient, symmetric, geometry, truth is not None)
    results.append(orientation)
    if (
        orient is not None
        and orientation.status == "fail"
        and spacing.status == "warn"
        and truth is not None
        and shift is None
        and block_corr is not None
        and lags is not None
        and turn_explains_scale(
            block_corr[keep], lags, grid, truth[keep], pairs, mask[keep].any(axis=0), chosen,
            orient[0], orient[1], verdict_scale,
        )
    ):  # fmt: skip
        # The scale was read with the array as declared: turned, it says nothing.
        spacing = results[spacing_at] = spacing_result(1.0, 1.0, " with the array turned")
        scale = peaks_scale
        results[spacing_at + 1] = rate_result(1.0, sample_rate_hz, expected_rate_hz)
    # A warning's scale is a fault's size too (x2, x0.5): the fix applies it, unless the
    # peaks fit no order at the known direction (the order is the steered power's): then
    # they are the room's reflections (the true array's read x1.4-2.8 in tuning corners),
    # and a fix that rescales a right array ruins it.
    spacing_bad = spacing.status == "fail" or (spacing.is_problem and not by_steered_order)
    turn = orient if orient is not None and orientation.status == "fail" else None
    fix = array_fix(geometry, chosen, scale if spacing_bad else None, turn)
    return results, fit, fix, n_conf


def array_fix(
    geometry: ArrayGeometry,
    chosen: tuple[int, ...],
    scale: float | None,
    orient: tuple[float, bool, float, bool] | None,
) -> ArrayFix | None:
    """The corrected array: mic m on the channel of declared mic ``chosen[m]``, positions
    rescaled about the centroid by ``scale`` (snapped to a common mistake; None: kept), then
    turned by ``orient`` (a failing orientation's; a warning's turn may be the room's);
    None when nothing changes."""
    positions = geometry.positions_m
    if scale is not None:
        positions = (positions - geometry.centroid_m) * snap(scale) + geometry.centroid_m
    oriented = orient is not None
    if orient is not None:
        positions = oriented_positions(positions, orient[0], orient[1])
    if chosen == tuple(range(geometry.n_mics)) and scale is None and not oriented:
        return None
    ch = geometry.channels
    return ArrayFix(channels=tuple(ch[chosen[m]] for m in range(geometry.n_mics)), mics_m=positions)


def order_explains_scale(
    corr_k: np.ndarray,
    lags: np.ndarray,
    grid: np.ndarray,
    truth_k: np.ndarray,
    pairs: tuple[tuple[int, int], ...],
    use: np.ndarray,
    chosen: tuple[int, ...],
    scale: float,
) -> bool:
    """Under the order ``chosen``, the scale ``scale`` has less than :data:`GAIN_WARN` times
    the declared scale's steered power at the known directions: a wrong order lets a wrong
    scale read louder, and the scale was read under the declared one. ``corr_k`` ``(F, P,
    D)`` the kept blocks' correlations, ``grid`` ``(A, P)``. False for a scale beyond
    :data:`SCALES` (the units' checks, read off the peaks)."""
    if not (SCALES[0] * 0.99 <= scale <= SCALES[-1] * 1.01):
        return False
    k = int(np.argmin(np.abs(np.log2(SCALES) - math.log2(scale))))
    mag = np.abs(permuted_correlation(corr_k, pairs, chosen))
    expected = grid[truth_index(truth_k)]
    power = power_at(mag, lags, expected[None] * SCALES[[k, SCALES.size // 2], None, None], use)
    return bool(power[0] < GAIN_WARN * power[1])


def turn_explains_scale(
    corr_k: np.ndarray,
    lags: np.ndarray,
    grid: np.ndarray,
    truth_k: np.ndarray,
    pairs: tuple[tuple[int, int], ...],
    use: np.ndarray,
    chosen: tuple[int, ...],
    phi_deg: float,
    mirror: bool,
    scale: float,
) -> bool:
    """With the array turned by ``phi_deg`` (after a mirror if ``mirror``: the orientation
    check's reading, truth = (+-est) + phi) and the channels in the order ``chosen``, the
    scale ``scale`` has less than :data:`GAIN_WARN` times the declared scale's steered power
    at the known directions: the scale was read with the array as declared, and a turned array
    lets a wrong scale read louder, as a wrong order does. ``corr_k`` ``(F, P, D)``, ``grid``
    ``(A, P)``. False for a scale beyond :data:`SCALES`."""
    seen = truth_k - phi_deg
    est = -seen if mirror else seen  # the direction the declared frame sees the talker at
    return order_explains_scale(corr_k, lags, grid, est, pairs, use, chosen, scale)
