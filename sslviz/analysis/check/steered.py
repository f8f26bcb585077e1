"""Steered fits: the array's delays read off every pair's correlation at once.

A pair's correlation peak is a poor witness near a wall: the cross term of one mic's direct
path with the other's reflection can peak higher than the direct path, beyond the physical
limit. Summed over pairs at the delays one direction gives (steered response power, as the
engine localizes), such peaks do not agree and the direct path wins. The scale and the
direction of a block are read here from that sum, not from the peaks.
"""

from __future__ import annotations

import numpy as np


def steered_power(corr: np.ndarray, lags: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """``(F, P, D)`` correlations at ``(D,)`` evenly spaced lags, ``(A, P)`` delays (samples)
    -> ``(F, A)`` mean over pairs of |correlation| at those delays (linear interpolation; 0
    beyond the lags searched)."""
    step = float(lags[1] - lags[0])
    pos = (grid - lags[0]) / step
    inside = (pos >= 0) & (pos <= lags.size - 1)
    lo = np.clip(np.floor(pos).astype(np.int64), 0, lags.size - 2)
    frac = np.clip(pos - lo, 0.0, 1.0)
    mag = np.abs(corr)
    out = np.zeros((corr.shape[0], grid.shape[0]))
    for p in range(grid.shape[1]):
        c = mag[:, p, :]
        v = c[:, lo[:, p]] * (1.0 - frac[:, p]) + c[:, lo[:, p] + 1] * frac[:, p]
        out += np.where(inside[:, p], v, 0.0)
    return out / grid.shape[1]


def scale_profile(
    corr: np.ndarray, lags: np.ndarray, grid: np.ndarray, scales: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(S, F)`` each block's best steered power with the array scaled by each of ``(S,)``
    ``scales``, and ``(S, F)`` the grid index of that direction."""
    power = np.empty((scales.size, corr.shape[0]))
    where = np.empty((scales.size, corr.shape[0]), dtype=np.int64)
    for k, s in enumerate(scales):
        srp = steered_power(corr, lags, grid * s)
        where[k] = np.argmax(srp, axis=1)
        power[k] = srp[np.arange(srp.shape[0]), where[k]]
    return power, where


def permuted_correlation(
    corr: np.ndarray, pairs: tuple[tuple[int, int], ...], perm: tuple[int, ...]
) -> np.ndarray:
    """``(F, P, D)`` slot-pair correlations -> the mic-pair ones under ``perm`` (mic m on slot
    ``perm[m]``); a pair whose slots come in the other order reads its lags reversed (the
    lags are symmetric about 0)."""
    index = {pair: k for k, pair in enumerate(pairs)}
    out = np.empty_like(corr)
    for p, (i, j) in enumerate(pairs):
        a, b = perm[i], perm[j]
        c = corr[:, index[(min(a, b), max(a, b))], :]
        out[:, p, :] = c if a < b else c[:, ::-1]
    return out


def block_azimuths(corr: np.ndarray, lags: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """``(F,)`` grid index of each block's steered-power maximum."""
    return np.argmax(steered_power(corr, lags, grid), axis=1)
