"""``spacing``: the array scale the delays imply, against the declared one.

Out at the units' scale (mm or cm written as m) the peaks' own scale says it; between, the
scale whose steered power (summed over the pairs at one direction's delays, as the engine
localizes) is highest, and with a known direction the steered power there.
"""

from __future__ import annotations

import math

import numpy as np

from sslviz.analysis.check.delays import (
    LIMIT_FAIL_SHARE,
    LIMIT_TOLERANCE_SAMPLES,
    LIMIT_WARN_SHARE,
    MIN_CONFIDENT,
    beyond_limit_share,
)
from sslviz.analysis.check.offset_steered import SCALES as TRUTH_SCALES
from sslviz.analysis.check.offset_steered import TruthReadings
from sslviz.analysis.check.report import CheckResult, DelayStats, Status
from sslviz.analysis.check.steered import scale_profile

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
SNAP = 0.15
# The whitened correlation's steered power (every bin of the band alike: a narrow peak, less
# pulled towards lag 0 by the room) at each scale, against the declared scale's. On the 90
# clean tuning rooms its best scale beat the declared one by at most 1.15 (a triangle
# against a wall); x0.5 spacings by 1.00-1.61, x2 by 1.02-1.94.
WHITENED_GAIN_WARN, WHITENED_GAIN_FAIL = 1.25, 1.4


def snap(scale: float) -> float:
    """``scale``, or the common mistake (:data:`SCALE_SNAPS`) within :data:`SNAP` of it."""
    for s in SCALE_SNAPS:
        if abs(scale / s - 1.0) <= SNAP:
            return s
    return scale


def steered_scale(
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


def whitened_scale(
    delays: DelayStats, keep: np.ndarray, mask: np.ndarray, grid: np.ndarray
) -> tuple[float, float]:
    """The scale of :data:`STEERED_SCALES` with the most steered power of the whitened
    correlation over the ``(F,)`` blocks ``keep`` (the pairs with a confident block in
    ``(F, P)`` ``mask``: a dead mic's or a copy's do not count), and its power against the
    declared scale's (1: none better, or not measured). ``grid`` ``(A, P)`` the declared
    delays."""
    corr, lags = delays.whitened, delays.whitened_lags_samples
    if corr is None or lags is None or not keep.any():
        return 1.0, 1.0
    pairs: np.ndarray = np.asarray(mask.any(axis=0), dtype=np.float64)
    power, _ = scale_profile(corr[keep] * pairs[None, :, None], lags, grid, STEERED_SCALES)
    total = power.sum(axis=1)
    k = int(np.argmax(total))
    one = total[int(np.argmin(np.abs(STEERED_SCALES - 1.0)))]
    return float(STEERED_SCALES[k]), float(total[k] / one) if one > 0 else 1.0


def whitened_result(scale: float, gain: float) -> CheckResult | None:
    """``spacing`` from :func:`whitened_scale` when it names a fault-sized scale with
    :data:`WHITENED_GAIN_WARN` (warn) or :data:`WHITENED_GAIN_FAIL` (fail) times the declared
    scale's power; else None."""
    fault_sized = abs(math.log2(scale)) >= FAULT_OCTAVES - 1e-9
    if not fault_sized or gain < WHITENED_GAIN_WARN:
        return None
    return spacing_result(
        scale, gain, " of the whitened correlations",
        warn_gain=WHITENED_GAIN_WARN, fail_gain=WHITENED_GAIN_FAIL,
    )  # fmt: skip


def truth_scale(r: TruthReadings | None) -> tuple[float, float] | None:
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


def spacing_result(
    scale: float,
    gain: float,
    where: str = "",
    *,
    warn_gain: float = GAIN_WARN,
    fail_gain: float = GAIN_FAIL,
) -> CheckResult:
    """``spacing`` for a measured ``scale`` whose steered power is ``gain`` times the declared
    scale's (inf: the units' scale, read off the peaks); ``where`` qualifies the power; a
    fault-sized scale warns at ``warn_gain`` and fails at ``fail_gain``."""
    if not math.isfinite(scale):
        return CheckResult("spacing", "ok", (), None, None, "x", "too few frames to measure")
    # (the grid's own 2**0.75 must count: a rounding error is no evidence)
    fault_sized = abs(math.log2(scale)) >= FAULT_OCTAVES - 1e-9 if scale > 0 else True
    status: Status = (
        "ok" if not fault_sized
        else "fail" if gain >= fail_gain
        else "warn" if gain >= warn_gain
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
    snapped = snap(scale)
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


def beyond_limit_scale(
    tau: np.ndarray, mask: np.ndarray, limit_samples: np.ndarray
) -> tuple[float, list[int]]:
    """``(F, P)`` delays and the confident ones, ``(P,)`` the declared array's limits ->
    the scale the pairs whose delays lie beyond the limit need (the largest median |delay|
    over limit among them; NaN when there is none) and those pairs. A pair counts with at
    least :data:`LIMIT_FAIL_SHARE` of its confident delays beyond the limit (plus
    :data:`LIMIT_TOLERANCE_SAMPLES`), as ``delay_limit`` fails: no clean tuning room came
    near (at most 80 % against a wall)."""
    pairs, needed = [], math.nan
    for p in range(tau.shape[1]):
        d = np.abs(tau[mask[:, p], p])
        if d.size < MIN_CONFIDENT or limit_samples[p] <= 0:
            continue
        if np.mean(d > limit_samples[p] + LIMIT_TOLERANCE_SAMPLES) >= LIMIT_FAIL_SHARE:
            pairs.append(p)
            ratio = float(np.median(d) / limit_samples[p])
            needed = ratio if math.isnan(needed) else max(needed, ratio)
    return needed, pairs


def beyond_limit_result(scale: float, n_pairs: int) -> CheckResult:
    """``spacing`` warning when ``n_pairs`` pairs' delays lie beyond the declared array's
    physical limit and no channel offset explains them: the array is ``scale`` times larger
    than declared (their delays say; the steered power did not decide it)."""
    snapped = snap(scale)
    hint = (
        "a diameter given where a radius belongs, or positions twice too large"
        if snapped == 2.0
        else "the positions are out of scale"
    )
    threshold = 2.0**FAULT_OCTAVES
    return CheckResult(
        "spacing", "warn", (), scale, threshold, "x",
        f"{n_pairs} pair(s) put their confident delays beyond the declared array's physical "
        f"limit and no channel offset explains it: the array looks x{scale:.3g} the declared "
        f"size by those delays ({hint}); multiply the mic positions by {snapped:g} if the "
        "array file's spacing is in doubt",
    )  # fmt: skip
