"""All checks of one recording: :func:`run_checks`."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sslviz.analysis.check import order as order_mod
from sslviz.analysis.check.channels import ChannelSignal, channel_checks, measure_channels
from sslviz.analysis.check.delays import (
    LIMIT_WARN_SHARE,
    beyond_limit_share,
    check_delay_limit,
    measure_delays,
)
from sslviz.analysis.check.offset import ORDER_MARGIN_SAMPLES, ORDER_RATIO, channel_offset
from sslviz.analysis.check.offset_steered import SCALES as TRUTH_SCALES
from sslviz.analysis.check.offset_steered import TruthReadings, truth_readings
from sslviz.analysis.check.orientation import (
    ORIENTATION_FAIL_DEG,
    ORIENTATION_TOL_DEG,
    orientation_fit,
    oriented_positions,
)
from sslviz.analysis.check.report import (
    ArrayFix,
    CheckReport,
    CheckResult,
    DelayStats,
    OrderFit,
    Status,
)
from sslviz.analysis.check.steered import (
    block_azimuths,
    permuted_correlation,
    scale_profile,
)
from sslviz.analysis.evaluation import TruthFn
from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.localization import wrap_deg
from sslviz.engine.resample import StreamingResampler

# Spacing: the scale the delays imply. A source above or below the array's plane shortens
# the delays by cos(elevation) (0.87 at 30 deg), so a small scale is less sure than a large
# one, which no direction gives.
SCALE_HIGH_WARN, SCALE_HIGH_FAIL = 1.12, 1.25
# Small arrays (the ReSpeaker's 32 mm radius) at 3 m, RT60 0.6 s measure down to x0.65; a
# spacing twice the true one measures x0.5.
SCALE_LOW_WARN, SCALE_LOW_FAIL = 0.62, 0.58
# Common mistakes, snapped to when the measured scale is within SNAP of one (the fix is then
# exact): radius for diameter, cm for m, mm for m.
SCALE_SNAPS = (0.001, 0.01, 0.1, 0.5, 2.0, 10.0)
# The peaks' scale is trusted alone only this far out (units: mm or cm written as m), where no
# room comes near; between, near a wall the peaks' scale measured x0.14 to x2.2 on clean
# tuning rooms (reflections' cross terms beyond the limit, and a small array's delays shrunk
# towards 0 by the reverberant field), as far out as a x2 or x0.5 fault.
UNITS_LOW, UNITS_HIGH = 0.05, 20.0
# Between, the scale is the one whose steered power (summed over the pairs at one direction's
# delays, as the engine localizes) is highest, and it names a fault only when it is a fault's
# size (x2 or x0.5 give 1.0 octave; a quarter octave of the scale grid below that) and beats
# the declared scale's power by GAIN: on the 90 clean tuning rooms the best scale beat it by
# up to 1.34 (a triangle against a wall); x2 faults of the 4-mic arrays by 1.23-1.50.
STEERED_SCALES = 2.0 ** (np.arange(-8, 9) / 4)
FAULT_OCTAVES = 0.75
GAIN_WARN, GAIN_FAIL = 1.25, 1.4
# With a known direction, the steered power there (no search over directions, so a
# reflection elsewhere does not count) at each scale: a fault-sized scale with this much
# more than the declared one's, and more than any other order or orientation, fails. On the
# tuning rooms x2 faults gave 1.14-2.02 (5 of 6 above 1.5), clean rooms at most 1.43 (a
# small scale: near 0 lag a reverberant room's correlations are broad); order faults up to
# 1.74, always below their own order's or orientation's power.
TRUTH_GAIN_FAIL = 1.5
# When the peaks fit no order at the known direction (near walls, reflections move them),
# the order with this much more steered power there than the declared one is the fix, unless
# a rotation or mirror image has clearly more (1/ORDER_VS_TURN). On the tuning rooms the best
# other order had up to 1.13 times the declared one's power on clean rooms, 1.1-2.4 on order
# faults (the right order in 13 of 15).
ORDER_GAIN_AT_TRUTH = 1.1
ORDER_VS_TURN = 0.97
SNAP = 0.15
STANDARD_RATES_HZ = (8000, 11025, 16000, 22050, 24000, 32000, 44100, 48000, 96000)
RATE_MATCH = 0.03
# Assignments within this of the best fit are the same fit (the array's symmetries).
NEAR_SAMPLES = 0.25
# With a known direction, an assignment fits when its residual there is within this.
TRUTH_FIT_SAMPLES = 1.2


def run_checks(
    audio: np.ndarray,
    sample_rate_hz: int,
    geometry: ArrayGeometry,
    *,
    truth_deg: TruthFn | None = None,
    speed_of_sound_m_s: float = 343.0,
    expected_rate_hz: int | None = None,
) -> CheckReport:
    """Check a recording against its array.

    ``audio`` ``(n, n_channels)`` float, every WAV channel, at ``sample_rate_hz``; the mics are
    the columns ``geometry.channels``. ``truth_deg`` maps ``(F,)`` times (s) to the talker's
    azimuth (deg), when known. ``expected_rate_hz``: the rate the array file or device says.
    """
    channels = geometry.channels
    mics = np.asarray(audio, dtype=np.float64)[:, list(channels)]
    fs16 = EngineConfig().sample_rate_hz
    mics16 = _resample(mics, sample_rate_hz, fs16)
    enough = mics16.shape[0] >= EngineConfig().frame_samples * 8
    delays = measure_delays(mics16, geometry, speed_of_sound_m_s) if enough else None
    signal = ChannelSignal(mics, float(sample_rate_hz))
    stats = measure_channels(mics, float(sample_rate_hz), channels, delays, signal)
    results, unusable = channel_checks(mics, float(sample_rate_hz), stats, delays, signal)
    fit: OrderFit | None = None
    fix: ArrayFix | None = None
    n_conf = 0
    if delays is not None:
        results.append(check_delay_limit(delays, channels))
        geo, fit, fix, n_conf = _geometry_checks(
            delays, geometry, unusable, truth_deg, speed_of_sound_m_s, sample_rate_hz,
            expected_rate_hz,
        )  # fmt: skip
        results.extend(geo)
    else:
        for name in ("delay_limit", "channel_offset", "spacing", "rate", "channel_order",
                     "orientation"):  # fmt: skip
            results.append(CheckResult(name, "ok", (), None, None, "", "recording too short"))
    return CheckReport(
        results=tuple(results),
        fix=fix,
        channels=stats,
        delays=delays,
        order=fit,
        duration_s=mics.shape[0] / sample_rate_hz,
        n_confident_frames=n_conf,
    )


def _resample(mics: np.ndarray, rate_in: int, rate_out: int) -> np.ndarray:
    resampler = StreamingResampler(int(rate_in), rate_out, mics.shape[1])
    if resampler.is_identity:
        return mics
    return np.concatenate([resampler.push(mics), resampler.flush()])


def _geometry_checks(
    delays: DelayStats,
    geometry: ArrayGeometry,
    unusable: set[int],
    truth_deg: TruthFn | None,
    c: float,
    sample_rate_hz: int,
    expected_rate_hz: int | None,
) -> tuple[list[CheckResult], OrderFit | None, ArrayFix | None, int]:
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
    if n_conf < order_mod.MIN_BLOCKS:
        msg = "too few confident frames to test the geometry (speak louder or longer)"
        for name in ("channel_offset", "spacing", "rate", "channel_order", "orientation"):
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
    verdict_scale, gain = _steered_scale(delays, keep, grid, scale, shift)
    spacing = _spacing(verdict_scale, gain)
    if spacing.status != "fail" and shift is None and truth is not None:
        at_truth = _truth_scale(readings)
        if at_truth is not None:
            verdict_scale, gain = at_truth
            spacing = _spacing(verdict_scale, gain, " at the known direction")
    spacing_at = len(results)
    results.append(spacing)
    if spacing.is_problem:
        scale = verdict_scale
    results.append(_rate(scale if spacing.is_problem else 1.0, sample_rate_hz, expected_rate_hz))
    grid_s = grid * scale_used
    declared_cost = next(cost for perm, cost in costs if perm == identity)
    best_perm, best_cost = costs[0]
    near = [perm for perm, cost in costs if cost <= best_cost + NEAR_SAMPLES]

    chosen: tuple[int, ...] = identity
    by_steered_order = False
    orient = None
    if truth is not None:
        truth_k = truth[keep]
        truth_idx = np.round(wrap_deg(truth_k) - order_mod.AZIMUTH_GRID_DEG[0]).astype(int) % 360
        scored = []
        for perm in dict.fromkeys([identity, *near]):
            d, m = order_mod.permuted(tau[keep], mask[keep], pairs, perm)
            err = np.where(m, d - grid_s[truth_idx], 0.0)
            rms = np.sqrt((err**2).sum(axis=1) / np.maximum(m.sum(axis=1), 1))
            scored.append((float(np.median(rms)), perm))
        # A direction on one of the array's symmetry axes fits an assignment and its mirror
        # image alike: of the ones that fit about as well as the best, the fewest moved.
        lowest = min(cost for cost, _ in scored)
        tied = [(cost, perm) for cost, perm in scored if cost <= lowest + NEAR_SAMPLES]
        truth_cost, perm = min(tied, key=lambda item: (_n_moved(item[1]), item[0]))
        if truth_cost <= max(TRUTH_FIT_SAMPLES, best_cost + NEAR_SAMPLES):
            chosen = perm
        elif (
            steered := _steered_order(
                delays,
                keep,
                mask,
                grid * (scale if spacing.status == "fail" else 1.0),
                truth_k,
                geometry,
                shift,
                None if spacing.status == "fail" else readings,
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
                reread, gain = _steered_scale(reordered, keep, grid, peaks)
                spacing = results[spacing_at] = _spacing(reread, gain)
                scale = reread if spacing.is_problem else scale
                results[spacing_at + 1] = _rate(
                    scale if spacing.is_problem else 1.0, sample_rate_hz, expected_rate_hz
                )
        else:
            chosen = identity if declared_cost <= best_cost + ORDER_MARGIN_SAMPLES else best_perm
            d, m = order_mod.permuted(tau[keep], mask[keep], pairs, chosen)
            if delays.correlation is not None and delays.lags_samples is not None:
                # The direction from all pairs at once: one pair's reflection peak does not
                # turn it (near a wall the peaks' best fit was 13-47 deg off on clean rooms).
                corr = permuted_correlation(delays.correlation[keep], pairs, chosen)
                at = grid * (scale if spacing.status == "fail" else 1.0)
                if shift is not None and chosen == identity:
                    at = at + shift[None, :]
                az_idx = block_azimuths(corr, delays.lags_samples, at)
            else:
                _, az_idx = order_mod.block_fit(d, m, grid_s)
            orient = orientation_fit(order_mod.AZIMUTH_GRID_DEG[az_idx], truth_k)
    elif _beats(best_cost, declared_cost):
        # The near-best closest to the declared order (fewest channels moved).
        chosen = min(near, key=_n_moved)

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
    results.append(_order_result(chosen, fit, geometry, truth is not None))
    results.append(_orientation_result(chosen, orient, symmetric, geometry, truth is not None))

    positions = geometry.positions_m
    # A warning's scale is a fault's size too (x2, x0.5): the fix applies it, unless the
    # peaks fit no order at the known direction (the order is the steered power's): then
    # they are the room's reflections (the true array's read x1.4-2.8 in tuning corners),
    # and a fix that rescales a right array ruins it.
    spacing_bad = spacing.status == "fail" or (spacing.is_problem and not by_steered_order)
    if spacing_bad:
        positions = (positions - geometry.centroid_m) * _snap(scale) + geometry.centroid_m
    # A grey-zone turn (a warning) is not fixed: it may be the room's.
    oriented = orient is not None and (abs(orient[0]) > ORIENTATION_FAIL_DEG or orient[1])
    if oriented and orient is not None:
        positions = oriented_positions(positions, orient[0], orient[1])
    fix = None
    if chosen != identity or spacing_bad or oriented:
        fix = ArrayFix(channels=tuple(ch[chosen[m]] for m in range(n)), mics_m=positions)
    return results, fit, fix, n_conf


def _snap(scale: float) -> float:
    for s in SCALE_SNAPS:
        if abs(scale / s - 1.0) <= SNAP:
            return s
    return scale


def _steered_scale(
    delays: DelayStats,
    keep: np.ndarray,
    grid: np.ndarray,
    peak_scale: float,
    shift: np.ndarray | None = None,
) -> tuple[float, float]:
    """The array scale the delays imply and how much better it explains them than the declared
    one (1: no better). Out at the units' scale the peaks' own estimate; else the scale of
    :data:`STEERED_SCALES` with the most steered power over the confident blocks, and its power
    against the declared scale's."""
    if math.isfinite(peak_scale) and not UNITS_LOW < peak_scale < UNITS_HIGH:
        return peak_scale, math.inf
    if delays.correlation is None or delays.lags_samples is None or not keep.any():
        return peak_scale, 1.0
    power, _ = scale_profile(
        delays.correlation[keep], delays.lags_samples, grid, STEERED_SCALES, shift
    )
    total = power.sum(axis=1)
    k = int(np.argmax(total))
    one = total[int(np.argmin(np.abs(STEERED_SCALES - 1.0)))]
    gain = float(total[k] / one) if one > 0 else 1.0
    share = beyond_limit_share(delays)
    beyond = bool(np.all(share >= LIMIT_WARN_SHARE)) if np.isfinite(share).all() else False
    larger = peak_scale >= 2.0 ** (FAULT_OCTAVES - 1e-9) and STEERED_SCALES[k] > 1.0
    if larger or (beyond and peak_scale >= 2.0**0.5):
        # An array declared too small puts the true delays beyond the declared ones' reach,
        # where the steered power of a clean room's reflections lies too: the readings
        # agreeing on a larger array (or every pair's delays beyond the limit, which one
        # delayed channel does not do) is a warning, no more.
        return max(float(STEERED_SCALES[k]), peak_scale), max(gain, GAIN_WARN)
    return float(STEERED_SCALES[k]), gain


def _steered_order(
    delays: DelayStats,
    keep: np.ndarray,
    mask: np.ndarray,
    grid: np.ndarray,
    truth_k: np.ndarray,
    geometry: ArrayGeometry,
    shift: np.ndarray | None,
    readings: TruthReadings | None,
) -> tuple[int, ...] | None:
    """With a known direction, when the peaks fit no order there: the channel order whose
    steered power at that direction beats the declared order's by :data:`ORDER_GAIN_AT_TRUTH`
    and is within :data:`ORDER_VS_TURN` of any rotation's or mirror image's (else the array is
    turned, which the orientation check reads); None when there is none. ``readings``: the
    steered powers at ``grid`` when already scored."""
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
    return r.best_perm


def _truth_scale(r: TruthReadings | None) -> tuple[float, float] | None:
    """With a known direction (``r``, the readings' steered power there): the array scale
    whose power beats the declared scale's by :data:`TRUTH_GAIN_FAIL` and every other channel
    order, rotation and mirror image (which a wrong order or front also lets a scale do), when
    it is a fault's size; else None. ``(scale, gain)``."""
    if r is None:
        return None
    k = int(np.argmax(r.scales))
    scale, power = float(TRUTH_SCALES[k]), float(r.scales[k])
    fault_sized = abs(math.log2(scale)) >= FAULT_OCTAVES - 1e-9
    if not fault_sized or r.declared <= 0 or power < TRUTH_GAIN_FAIL * r.declared:
        return None
    if power <= max(r.best_order, r.best_turn):
        return None
    return scale, power / r.declared


def _spacing(scale: float, gain: float, where: str = "") -> CheckResult:
    if not math.isfinite(scale):
        return CheckResult("spacing", "ok", (), None, None, "x", "too few frames to measure")
    # (the grid's own 2**0.75 must count: a rounding error is no evidence)
    fault_sized = abs(math.log2(scale)) >= FAULT_OCTAVES - 1e-9 if scale > 0 else True
    status: Status = (
        "ok" if not fault_sized
        else "fail" if gain >= GAIN_FAIL
        else "warn" if gain >= GAIN_WARN
        else "ok"
    )  # fmt: skip
    threshold = 2.0**FAULT_OCTAVES if scale >= 1 else 2.0**-FAULT_OCTAVES
    units = math.isinf(gain)
    explains = "" if units else f" ({gain:.2f} times the declared scale's steered power{where})"
    if status == "ok":
        why = (
            "the delays fit the declared spacing"
            if not fault_sized
            else "no scale explains the delays clearly better than the declared one "
            f"(best x{scale:.2f}{explains})"
        )
        return CheckResult("spacing", "ok", (), scale, threshold, "x", f"{why}")
    snapped = _snap(scale)
    hint = {
        0.001: "the positions look like millimetres written as metres",
        0.01: "the positions look like centimetres written as metres",
        0.1: "the positions are 10 times too large",
        0.5: "a diameter given where a radius belongs, or positions twice too large",
        2.0: "a radius given where a diameter belongs, or positions half the true size",
        10.0: "the positions are 10 times too small",
    }.get(snapped, "the positions are out of scale")
    above = " (a source above the array also shortens the delays)" if scale < 1 else ""
    return CheckResult(
        "spacing", status, (), scale, threshold, "x",
        f"the delays imply the array is x{scale:.3g} the declared size{explains}{above}: "
        f"{hint}; multiply the mic positions by {snapped:g}",
    )  # fmt: skip


def _rate(scale: float, rate_hz: int, expected_hz: int | None) -> CheckResult:
    """``rate``: the file's rate against the expected one; and, when the delays are out of
    scale (``scale`` != 1), whether another standard rate would explain them."""
    if expected_hz is not None and expected_hz != rate_hz:
        return CheckResult(
            "rate", "fail", (), float(rate_hz), float(expected_hz), "Hz",
            f"the recording is at {rate_hz} Hz but the array file or device says "
            f"{expected_hz} Hz: capture at {expected_hz} Hz or fix the file",
        )  # fmt: skip
    if math.isfinite(scale) and not any(abs(scale / s - 1.0) <= SNAP for s in SCALE_SNAPS):
        for true_rate in STANDARD_RATES_HZ:
            ratio = true_rate / rate_hz
            if true_rate != rate_hz and abs(scale / ratio - 1.0) <= RATE_MATCH:
                return CheckResult(
                    "rate", "warn", (), float(rate_hz), float(true_rate), "Hz",
                    f"the delays fit the geometry at {true_rate} Hz, not the file's {rate_hz} "
                    "Hz: the header's rate may be wrong",
                )  # fmt: skip
    return CheckResult("rate", "ok", (), float(rate_hz), None, "Hz", f"{rate_hz} Hz")


def _beats(best: float, declared: float) -> bool:
    """The best assignment clearly fits better than the declared one."""
    return declared > best + ORDER_MARGIN_SAMPLES and best < ORDER_RATIO * declared


def _n_moved(perm: tuple[int, ...]) -> int:
    return sum(a != b for a, b in enumerate(perm))


def _moved(perm: tuple[int, ...], ch: tuple[int, ...]) -> str:
    moved = [m for m in range(len(perm)) if perm[m] != m]
    return ", ".join(f"mic {m}: channel {ch[m]} -> {ch[perm[m]]}" for m in moved)


def _order_result(
    chosen: tuple[int, ...], fit: OrderFit, geometry: ArrayGeometry, has_truth: bool
) -> CheckResult:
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
        "samples", f"channels {', '.join(map(str, concerned))} look swapped ({_moved(chosen, ch)}; "
        f"{figure}): set channels = {corrected} in the array file",
    )  # fmt: skip


def _orientation_result(
    chosen: tuple[int, ...],
    orient: tuple[float, bool, float, bool] | None,
    symmetric: list[tuple[int, ...]],
    geometry: ArrayGeometry,
    has_truth: bool,
) -> CheckResult:
    n = geometry.n_mics
    if not has_truth:
        return CheckResult(
            "orientation", "ok", (), None, ORIENTATION_TOL_DEG, "deg",
            "no known direction (sidecar truth or --truth AZ): the front and the handedness "
            f"cannot be told; {len(symmetric)} of {math.factorial(n)} channel orders are rotations "
            "or mirror images of the array",
        )  # fmt: skip
    if orient is None and chosen in symmetric and chosen != tuple(range(n)):
        angle, mirror = order_mod.isometry(geometry, chosen)
        turned = f" and rotated by {angle:.0f} deg" if abs(angle) > 1 else ""
        what = "mirrored" + turned if mirror else f"rotated by {angle:.0f} deg"
        return CheckResult(
            "orientation", "fail", tuple(sorted(geometry.channels)), angle, ORIENTATION_TOL_DEG,
            "deg", f"against the known direction the array is {what}; for this array that is the "
            "channel reordering channel_order gives (the fix)",
        )  # fmt: skip
    if orient is None:
        return CheckResult(
            "orientation", "ok", (), 0.0, ORIENTATION_TOL_DEG, "deg",
            "the declared front and handedness fit the known direction",
        )  # fmt: skip
    phi, mirror, spread, decided = orient
    if abs(phi) <= ORIENTATION_TOL_DEG and not mirror:
        return CheckResult(
            "orientation", "ok", (), phi, ORIENTATION_TOL_DEG, "deg",
            f"the declared front fits the known direction within {abs(phi):.0f} deg",
        )  # fmt: skip
    caveat = "" if decided else (
        "; from one direction a rotation and a mirror fit equally (a second direction or a "
        "moving talker tells them apart), the fix is right for this one"
    )  # fmt: skip
    turned = f", then rotated by {phi:.0f} deg" if abs(phi) > ORIENTATION_TOL_DEG else ""
    what = "mirrored (numbered clockwise)" + turned if mirror else f"rotated by {phi:.0f} deg"
    status: Status = "fail" if mirror or abs(phi) > ORIENTATION_FAIL_DEG else "warn"
    if status == "warn":
        caveat += (
            f"; up to {ORIENTATION_FAIL_DEG:.0f} deg a reflection near the array turns the "
            "measured direction too: check where the talker stood"
        )
    return CheckResult(
        "orientation", status, (), phi,
        ORIENTATION_FAIL_DEG if status == "fail" else ORIENTATION_TOL_DEG, "deg",
        f"against the known direction the array is {what} (median spread {spread:.0f} deg)"
        f"{caveat}; use the corrected mic positions (--fix)",
    )  # fmt: skip
