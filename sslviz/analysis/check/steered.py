"""Steered fits: the array's delays read off every pair's correlation at once.

A pair's correlation peak is a poor witness near a wall: the cross term of one mic's direct
path with the other's reflection can peak higher than the direct path, beyond the physical
limit. Summed over pairs at the delays one direction gives (steered response power, as the
engine localizes), such peaks do not agree and the direct path wins. The scale and the
direction of a block are read here from that sum, not from the peaks.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse


def _steered_t(corr: np.ndarray, lags: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """``(F, P, D)`` correlations at ``(D,)`` evenly spaced lags, ``(A, P)`` delays (samples)
    -> ``(A, F)`` mean over pairs of |correlation| at those delays (linear interpolation; 0
    beyond the lags searched).

    One sparse product: each direction's row holds the two interpolation weights of every
    pair, so the work is 2 P values per direction and block, not a dense (A, P D) product.
    """
    n_blocks, n_pairs, n_lags = corr.shape
    mag = np.ascontiguousarray(np.abs(corr).transpose(1, 2, 0)).reshape(n_pairs * n_lags, -1)
    step = float(lags[1] - lags[0])
    pos = (grid - lags[0]) / step
    inside = (pos >= 0) & (pos <= n_lags - 1)
    lo = np.clip(np.floor(pos).astype(np.int64), 0, n_lags - 2)
    frac = np.clip(pos - lo, 0.0, 1.0)
    first = np.arange(n_pairs) * n_lags  # pair p's lags start here in ``mag``
    cols = np.stack([lo + first, lo + 1 + first], axis=2).reshape(grid.shape[0], -1)
    weights = np.stack(
        [np.where(inside, 1.0 - frac, 0.0), np.where(inside, frac, 0.0)], axis=2
    ).reshape(grid.shape[0], -1)
    matrix = scipy.sparse.csr_matrix(
        (weights.ravel(), cols.ravel(), np.arange(0, weights.size + 1, cols.shape[1])),
        shape=(grid.shape[0], n_pairs * n_lags),
    )
    if n_blocks == 0:
        return np.zeros((grid.shape[0], 0))
    return np.asarray(matrix @ mag) / n_pairs


def steered_power(corr: np.ndarray, lags: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """``(F, P, D)`` correlations at ``(D,)`` evenly spaced lags, ``(A, P)`` delays (samples)
    -> ``(F, A)`` mean over pairs of |correlation| at those delays (linear interpolation; 0
    beyond the lags searched)."""
    return _steered_t(corr, lags, grid).T


def scale_profile(
    corr: np.ndarray,
    lags: np.ndarray,
    grid: np.ndarray,
    scales: np.ndarray,
    shift: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``(S, F)`` each block's best steered power with the array scaled by each of ``(S,)``
    ``scales``, and ``(S, F)`` the grid index of that direction. ``shift`` ``(P,)``: samples
    added to every pair's delays (a delayed channel's offset), whatever the scale."""
    # Every scale's grid in one product.
    grids = [grid * s for s in scales]
    if shift is not None:
        grids = [g + shift[None, :] for g in grids]
    srp = _steered_t(corr, lags, np.concatenate(grids))
    srp = srp.reshape(scales.size, grid.shape[0], -1)
    where = np.argmax(srp, axis=1)
    power = np.take_along_axis(srp, where[:, None, :], axis=1)[:, 0, :]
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
    return np.argmax(_steered_t(corr, lags, grid), axis=0)
