"""A delayed channel read off every pair's correlation at once, with a known direction.

A channel delayed by a few samples shifts each of its mic's pairs' correlation by that much
(with the sign the mic enters the pair), and no other pair. At the known direction the
steered power (the mean over pairs of |correlation| at the delays the direction gives, as
:mod:`.steered` reads the scale) then grows when that one mic's delays are shifted back; a
reflection near a wall moves single pairs' peaks, which a one-mic shift does not line up.
The shift must also beat every other reading of the same correlations: every other channel
order, every rotation and mirror image of the array, every array scale (a swap or a wrong
spacing raises the power of some one-mic shift too).
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from sslviz.analysis.check.order import AZIMUTH_GRID_DEG, pair_map
from sslviz.engine.localization import wrap_deg

Pairs = tuple[tuple[int, int], ...]

# One-mic shifts tried, samples: a driver's buffering of 1-5 samples and some margin. A shift
# at the edge of the range is no peak (on clean tuning rooms the best shifts at +-7-8 samples
# were reflections).
SHIFTS_SAMPLES = np.array([s for s in np.arange(-8.0, 8.01, 0.5) if s != 0.0])
MAX_SHIFT_SAMPLES = 6.5
SCALES = 2.0 ** (np.arange(-8, 9) / 4)
ROTATION_STEP_DEG = 3


@dataclasses.dataclass(frozen=True)
class SteeredOffset:
    """The best one-mic shift at the known direction: mic, shift (samples, the delay of the
    mic's channel), its steered power against the declared array's (``gain``) and against the
    best other reading's (``versus_other``, or the declared one's when that is higher)."""

    mic: int
    shift_samples: float
    gain: float
    versus_other: float


def mic_signs(pairs: Pairs, k: int) -> np.ndarray:
    """``(P,)`` how a delay of mic ``k`` enters each pair: +1 as its first mic, -1 second."""
    return np.array([1.0 if i == k else -1.0 if j == k else 0.0 for i, j in pairs])


def power_at(
    mag: np.ndarray, lags: np.ndarray, expected: np.ndarray, use: np.ndarray
) -> np.ndarray:
    """``(F, P, D)`` |correlation| at ``(D,)`` whole-sample lags, ``(H, F, P)`` delays ->
    ``(H,)`` steered power summed over blocks (mean over the ``use`` pairs; linear
    interpolation, 0 beyond the lags)."""
    n_blocks, n_pairs, n_lags = mag.shape
    pos = expected - lags[0]
    inside = (pos >= 0) & (pos <= n_lags - 1) & use
    lo = np.clip(np.floor(pos).astype(np.int64), 0, n_lags - 2)
    frac = np.clip(pos - lo, 0.0, 1.0)
    # Flat indices into ``mag``: one gather for every hypothesis, block and pair.
    row = (np.arange(n_blocks)[:, None] * n_pairs + np.arange(n_pairs)[None, :]) * n_lags
    at = row[None] + lo
    flat = mag.reshape(-1)
    value = np.take(flat, at) * (1.0 - frac) + np.take(flat, at + 1) * frac
    value = np.where(inside, value, 0.0)
    return value.reshape(value.shape[0], -1).sum(axis=1) / max(int(use.sum()), 1)


@dataclasses.dataclass(frozen=True)
class TruthReadings:
    """Steered power at the known direction (summed over blocks) of the array as declared,
    of the best other channel order (``best_perm``), of the best rotation or mirror image, and
    ``(S,)`` of the array at each of :data:`SCALES`."""

    declared: float
    best_order: float
    best_turn: float
    scales: np.ndarray
    best_perm: tuple[int, ...]


def truth_readings(
    mag: np.ndarray,
    lags: np.ndarray,
    grid: np.ndarray,
    truth_deg: np.ndarray,
    pairs: Pairs,
    n_mics: int,
    use: np.ndarray,
) -> TruthReadings:
    """``(F, P, D)`` |correlation| of the blocks, ``(A, P)`` delay grid on
    :data:`AZIMUTH_GRID_DEG`, ``(F,)`` true azimuths, ``(P,)`` pairs to use."""
    idx = truth_index(truth_deg)
    expected = grid[idx]  # (F, P)
    declared = float(power_at(mag, lags, expected[None], use)[0])
    others = order_powers(mag, lags, expected, pairs, n_mics, use)[1:]
    declared_order = (tuple(range(n_mics)), 0.0)
    best_perm, best_order = max(others, key=lambda item: item[1], default=declared_order)
    base = np.round(wrap_deg(truth_deg) - AZIMUTH_GRID_DEG[0]).astype(int)
    phis = np.arange(-180, 180, ROTATION_STEP_DEG)[:, None]
    turns = np.concatenate([(base - phis) % 360, (phis - base + 358) % 360])
    turns = turns[~np.all(turns == idx[None], axis=1)]  # not the declared array itself
    best_turn = float(power_at(mag, lags, grid[turns], use).max()) if turns.size else 0.0
    scales = power_at(mag, lags, expected[None] * SCALES[:, None, None], use)
    return TruthReadings(declared, best_order, best_turn, scales, best_perm)


def order_powers(
    mag: np.ndarray,
    lags: np.ndarray,
    expected: np.ndarray,
    pairs: Pairs,
    n_mics: int,
    use: np.ndarray,
    perms: list[tuple[int, ...]] | None = None,
) -> list[tuple[tuple[int, ...], float]]:
    """Steered power at ``(F, P)`` expected delays under every channel order (mic m on slot
    ``perm[m]``), the declared one first; or under ``perms`` only."""
    # Another order reads mic pair p off slot pair where[p], its lags reversed when the
    # slots come in the other order: the delays it expects, in slot pairs.
    if perms is None:
        perms = list(itertools.permutations(range(n_mics)))
    hypotheses = []
    for perm in perms:
        where, sign = pair_map(pairs, perm)
        slots = np.empty_like(expected)
        slots[:, where] = expected * sign
        hypotheses.append(slots)
    power = power_at(mag, lags, np.stack(hypotheses), use)
    return [(perm, float(p)) for perm, p in zip(perms, power, strict=True)]


def truth_index(truth_deg: np.ndarray) -> np.ndarray:
    """``(F,)`` index of each true azimuth on :data:`AZIMUTH_GRID_DEG`."""
    return np.round(wrap_deg(truth_deg) - AZIMUTH_GRID_DEG[0]).astype(int) % 360


def steered_offset(
    corr: np.ndarray,
    lags: np.ndarray,
    grid: np.ndarray,
    truth_deg: np.ndarray,
    pairs: Pairs,
    n_mics: int,
    use: np.ndarray,
    min_gain: float,
    readings: TruthReadings | None = None,
) -> SteeredOffset:
    """``(F, P, D)`` correlations of the blocks, ``(A, P)`` delay grid on
    :data:`AZIMUTH_GRID_DEG`, ``(F,)`` true azimuths, ``(P,)`` pairs to use. The other
    readings are scored only when the shift's gain reaches ``min_gain`` (else
    ``versus_other`` is 0); ``readings``: theirs, when already scored on these blocks."""
    mag = np.abs(corr)
    expected = grid[truth_index(truth_deg)]  # (F, P)
    declared = float(power_at(mag, lags, expected[None], use)[0])
    shifts = np.array(
        [[s * mic_signs(pairs, k) for s in SHIFTS_SAMPLES] for k in range(n_mics)]
    )  # (n, S, P)
    power = power_at(mag, lags, expected[None] + shifts.reshape(-1, 1, len(pairs)), use)
    k, s = np.unravel_index(int(np.argmax(power)), (n_mics, SHIFTS_SAMPLES.size))
    best = float(power.max())
    gain = best / declared if declared > 0 else 1.0
    if gain < min_gain:
        return SteeredOffset(int(k), float(SHIFTS_SAMPLES[s]), gain, 0.0)
    r = readings or truth_readings(mag, lags, grid, truth_deg, pairs, n_mics, use)
    other = max(declared, r.best_order, r.best_turn, float(r.scales[SCALES != 1.0].max()))
    return SteeredOffset(int(k), float(SHIFTS_SAMPLES[s]), gain, best / other)
