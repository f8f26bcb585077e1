"""``channel_offset``: one mic whose pairs are all shifted by the same number of samples.

An offset is one reading of the residuals among others: a swapped channel, a rotated or
mirrored array, or the room. Each reading is scored by the same measure (:func:`block_left`,
the median over blocks of the RMS residual), and each may take off a room-sized bias of one
mic (up to :data:`OFFSET_MIN_SAMPLES`): reflections bias the pairs' medians that much in a
clean room. The offset reading is the one with a free delay, so it must fit clearly better.
With a known direction the pairs' correlations must agree (:mod:`.offset_steered`): near a
wall one pair's reflection peak moves the peaks' residuals, not the steered power of all of a
mic's pairs at once; and a shift that the steered power alone clearly prefers is an offset
even where reflections hide it from the peaks.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Collection

import numpy as np

from sslviz.analysis.check import order as order_mod
from sslviz.analysis.check.offset_steered import (
    MAX_SHIFT_SAMPLES,
    SteeredOffset,
    TruthReadings,
    mic_signs,
    steered_offset,
)
from sslviz.analysis.check.report import CheckResult, Status
from sslviz.engine.localization import wrap_deg

Pairs = tuple[tuple[int, int], ...]

# A channel offset of at least this (samples) that explains the residuals is a fault. In the
# bundled 2-3 m recordings (RT60 0.3-0.6 s) reflections bias single pairs' medians by up to
# 1.5 samples, so a 1-sample offset is not told from the room there.
OFFSET_MIN_SAMPLES = 1.6
OFFSET_EXPLAINED = 0.3  # the residual left after the offset, as a share of it
# An assignment beats the declared one when it fits at least this much better (RMS samples):
# the half-lag grid and reflections leave about half a sample in clean rooms.
ORDER_MARGIN_SAMPLES = 0.5
ORDER_RATIO = 0.6
# With a known direction the offset reading must leave this much less than the best other
# reading: its delay is free, a reordering's room bias is capped at OFFSET_MIN_SAMPLES.
# Measured on the bundled recordings: with no bias allowed, swapped channels of the 2-3 m
# ones left an offset reading (2.6-13 samples) 0.2-0.9 samples below the true swap at the
# known direction (the room shortens their delays); with the bias none did. With one channel
# delayed 2-5 samples, 23 of 63 were named as an offset (27 with no bias), the rest by
# delay_limit, spacing or orientation; a cap of 1.0-1.2 named 24, 0.8 let a swap read as an
# offset.
OFFSET_WORSE_SAMPLES = 0.2
ROTATION_STEP_DEG = 3
# With a known direction the peaks' offset must agree with the steered one (mic, and shift
# within this), which must have at least the power of any other reading. On the clean tuning
# rooms 4 of the 5 offsets the peaks read (4-12 samples, triangles near a wall) were of
# another mic or shift, or below another reading; the 3 delayed channels they named agreed.
STEERED_AGREE_SAMPLES = 1.5
STEERED_AGREE_VS_OTHER = 1.0
# The steered reading alone names an offset at this much more power than the declared array
# and than any other reading (tuning: delayed channels x1.28-1.70 and x0.99-1.37; clean rooms
# at most x1.12 the other readings, and then at a shift beyond MAX_SHIFT_SAMPLES).
STEERED_GAIN = 1.25
STEERED_VS_OTHER = 1.1


@dataclasses.dataclass
class Offset:
    result: CheckResult
    shift: np.ndarray  # (P,) samples to take off each pair's delays


def pair_residuals(t: np.ndarray, m: np.ndarray, expected: np.ndarray) -> np.ndarray:
    """``(P,)`` median over confident blocks of ``t - expected`` per pair, samples."""
    return np.array(
        [np.median((t - expected)[m[:, p], p]) if m[:, p].any() else 0.0 for p in range(t.shape[1])]
    )  # fmt: skip


def best_mic_offset(resid: np.ndarray, pairs: Pairs, n: int) -> tuple[int, float, float]:
    """The mic whose single delay best explains the ``(P,)`` pair residuals: ``(k, delta,
    RMS left)``."""
    best = (-1, 0.0, math.inf)
    for k in range(n):
        sign = mic_signs(pairs, k)
        on = sign != 0
        delta = float(np.mean(resid[on] * sign[on]))
        left = float(np.sqrt(np.mean((resid - delta * sign) ** 2)))
        if left < best[2]:
            best = (k, delta, left)
    return best


def block_left(t: np.ndarray, m: np.ndarray, expected: np.ndarray) -> float:
    """Median over blocks of the RMS residual ``t - expected`` over each block's confident
    pairs, samples: how well an explanation fits block by block (a moving talker too)."""
    return float(blocks_left(t, m, expected[None])[0])


def blocks_left(t: np.ndarray, m: np.ndarray, expected: np.ndarray) -> np.ndarray:
    """:func:`block_left` of each of ``(R, F, P)`` expected delays at once (``t`` and ``m``
    ``(F, P)`` or ``(R, F, P)``), ``(R,)``."""
    err = np.where(m, t - expected, 0.0)
    count = np.maximum(np.broadcast_to(m, expected.shape).sum(axis=-1), 1)
    rms = np.sqrt((err**2).sum(axis=-1) / count)
    if not rms.shape[-1]:
        return np.full(expected.shape[0], math.inf)
    return np.median(rms, axis=-1)


def _biases(resid: np.ndarray, pairs: Pairs, n: int, limit: float) -> np.ndarray:
    """``(n + 1, P)``: no bias, then each mic's delay (at most ``limit``) that fits the pairs'
    ``(P,)`` median residuals best, as it enters each pair."""
    out = np.zeros((n + 1, len(pairs)))
    for k in range(n):
        sign = mic_signs(pairs, k)
        on = sign != 0
        out[k + 1] = float(np.clip(np.mean(resid[on] * sign[on]), -limit, limit)) * sign
    return out


def biased_left(
    t: np.ndarray, m: np.ndarray, expected: np.ndarray, pairs: Pairs, n: int, limit: float
) -> float:
    """:func:`block_left` after taking off the one-mic delay (at most ``limit`` samples) that
    fits the pairs' median residuals best: a reading allowed a room-sized bias."""
    resid = pair_residuals(t, m, expected)
    shifted = expected[None] + _biases(resid, pairs, n, limit)[:, None, :]
    shifted[0] = expected
    return float(blocks_left(t, m, shifted).min())


def truth_index(truth_deg: np.ndarray) -> np.ndarray:
    """``(F,)`` grid index of each block's true azimuth."""
    return np.round(wrap_deg(truth_deg) - order_mod.AZIMUTH_GRID_DEG[0]).astype(int) % 360


def other_readings_left(
    t: np.ndarray, m: np.ndarray, pairs: Pairs, n: int, grids: list[np.ndarray],
    truth_deg: np.ndarray, symmetric: Collection[tuple[int, ...]],
) -> float:  # fmt: skip
    """The least residual (:func:`block_left`) of the readings other than an offset, at the
    known direction: every other channel order (up to :data:`order.EXHAUSTIVE_MAX_MICS` mics)
    and every rotation and mirror of the array, on each of ``grids`` (the declared scale, and
    the measured one when a spacing fault is the likelier reading). The orders in
    ``symmetric`` (the array's rotations and mirror images, which fit as well as the declared
    order) may take off a room-sized bias (:func:`biased_left`), as the declared order's own
    residual does before an offset is called one; other orders may not (on a square, 16 of 24
    orders, they could explain a delayed channel away)."""
    best = math.inf
    idx = truth_index(truth_deg)
    base = np.round(wrap_deg(truth_deg) - order_mod.AZIMUTH_GRID_DEG[0]).astype(int)
    # Every rotation, then its mirror image, at each block's direction: (R, F) grid indices.
    phis = np.arange(-180, 180, ROTATION_STEP_DEG)[:, None]
    turns = np.stack([(base - phis) % 360, (phis - base + 358) % 360], axis=1)
    turns = turns.reshape(-1, base.size)
    for grid in grids:
        if n <= order_mod.EXHAUSTIVE_MAX_MICS:
            for perm in itertools.permutations(range(n)):
                if perm == tuple(range(n)):
                    continue  # the declared order's bias is what an offset is measured by
                d, mm = order_mod.permuted(t, m, pairs, perm)
                bias = OFFSET_MIN_SAMPLES if perm in symmetric else 0.0
                best = min(best, biased_left(d, mm, grid[idx], pairs, n, bias))
        best = min(best, float(blocks_left(t, m, grid[turns]).min()))
    return best


def channel_offset(
    tau: np.ndarray, mask: np.ndarray, pairs: Pairs, n: int, grid: np.ndarray,
    scaled: np.ndarray, truth: np.ndarray | None, ch: tuple[int, ...], scale_is_off: bool,
    symmetric: Collection[tuple[int, ...]], corr: np.ndarray | None = None,
    lags: np.ndarray | None = None, readings: TruthReadings | None = None,
) -> Offset:  # fmt: skip
    """``channel_offset`` at ``grid``; ``scaled``: the grid at the measured scale, the other
    explanation the offset must beat (with a known direction only when ``scale_is_off``).
    ``corr`` ``(F, P, D)`` at ``lags``: the blocks' correlations, for the steered reading
    (:mod:`.offset_steered`) with a known direction; ``readings``: the other readings' steered
    power there at ``grid``, when already scored."""
    keep = order_mod.usable(mask)
    t, m = tau[keep], mask[keep]
    steered: SteeredOffset | None = None
    if truth is not None and corr is not None and lags is not None and keep.any():
        args = (corr[keep], lags, grid, truth[keep], pairs, n, m.any(axis=0))
        # (the other readings are scored only when the shift alone could name an offset)
        steered = steered_offset(*args, STEERED_GAIN, readings)
    none = np.zeros(len(pairs))
    if truth is not None:
        expected = grid[truth_index(truth[keep])]
    else:
        _, best = order_mod.block_fit(t, m, grid)
        expected = grid[best]
    resid = pair_residuals(t, m, expected)
    best_k, best_delta, best_left = best_mic_offset(resid, pairs, n)
    size = abs(best_delta) >= OFFSET_MIN_SAMPLES
    explained = size and best_left <= OFFSET_EXPLAINED * abs(best_delta)
    sign = mic_signs(pairs, best_k)
    why = f"below the {OFFSET_MIN_SAMPLES:g}-sample threshold"
    if size and not explained:
        why = "the pairs' residuals do not share it"
    if explained:
        if truth is None:
            # Without a direction a shifted block may still fit another direction: confirm
            # that taking the offset off makes the delays fit the array clearly better.
            before = min(order_mod.fit_residual(t, m, grid), order_mod.fit_residual(t, m, scaled))
            after = order_mod.fit_residual(t - best_delta * sign, m, grid)
            explained = after < ORDER_RATIO * before and before - after >= ORDER_MARGIN_SAMPLES
            why = "taking it off does not make the delays fit the array clearly better"
        else:
            # The same measure for every reading; a swap, rotation or mirror may also take
            # off a room-sized bias, the offset a delay of any size.
            grids = [grid, scaled] if scale_is_off else [grid]
            other = other_readings_left(t, m, pairs, n, grids, truth[keep], symmetric)
            offset_left = block_left(t, m, expected + best_delta * sign)
            explained = offset_left < other - OFFSET_WORSE_SAMPLES
            # Still the best reading, by less than the margin: the correlations may decide.
            close = not explained and offset_left < other
            why = (
                f"a channel order or orientation reading fits as well ({other:.2f} samples "
                f"RMS left against the offset's {offset_left:.2f})"
            )
            if (explained or close) and steered is not None and not steered.versus_other:
                steered = steered_offset(*args, 0.0, readings)
            if close and steered is not None:
                explained = _agrees(steered, best_k, best_delta) and steered.gain >= STEERED_GAIN
            elif explained and steered is not None and not _agrees(steered, best_k, best_delta):
                explained = False
                why = (
                    "the pairs' correlations at the known direction do not peak with it "
                    f"(steered: mic {steered.mic} {steered.shift_samples:+.1f} samples, "
                    f"x{steered.versus_other:.2f} the best other reading's power)"
                )
    via_steered = ""
    if not explained and steered is not None and _steered_alone(steered):
        # Every pair of one mic lines up at one shift, as no other reading lines them up.
        explained = True
        best_k, best_delta = steered.mic, steered.shift_samples
        sign = mic_signs(pairs, best_k)
        via_steered = (
            f" (their correlations at the known direction: x{steered.gain:.2f} the declared "
            f"array's steered power, x{steered.versus_other:.2f} any other reading's)"
        )
    if not explained:
        return Offset(
            CheckResult(
                "channel_offset", "ok", (), abs(best_delta), OFFSET_MIN_SAMPLES, "samples",
                f"no channel offset: the likeliest, mic {best_k} (channel {ch[best_k]}) "
                f"{best_delta:+.2f} samples, is not one ({why})",
            ),
            none,
        )  # fmt: skip
    status: Status = "fail" if truth is not None else "warn"
    late = "late" if best_delta > 0 else "early"
    return Offset(
        CheckResult(
            "channel_offset", status, (ch[best_k],), abs(best_delta), OFFSET_MIN_SAMPLES,
            "samples",
            f"mic {best_k} (channel {ch[best_k]}) is {abs(best_delta):.1f} samples {late} on "
            f"all its pairs{via_steered}: buffering in the driver; align the channel (or capture "
            "all mics on one device clock)" + ("" if truth is not None else
            "; without a known direction this is the likeliest reading, give --truth to confirm"),
        ),
        best_delta * sign,
    )  # fmt: skip


def _agrees(steered: SteeredOffset, mic: int, delta: float) -> bool:
    """The steered reading names the same mic and shift, and no other reading beats it."""
    return (
        steered.mic == mic
        and abs(steered.shift_samples - delta) <= STEERED_AGREE_SAMPLES
        and steered.versus_other >= STEERED_AGREE_VS_OTHER
    )


def _steered_alone(steered: SteeredOffset) -> bool:
    """The steered reading is an offset by itself: clearly more power than the declared array
    and every other reading, at a shift a driver gives."""
    return (
        steered.gain >= STEERED_GAIN
        and steered.versus_other >= STEERED_VS_OTHER
        and abs(steered.shift_samples) <= MAX_SHIFT_SAMPLES
    )
