"""Steered fits: the array's delays read off every pair's correlation at once.

A pair's correlation peak is a poor witness near a wall: the cross term of one mic's direct
path with the other's reflection can peak higher than the direct path, beyond the physical
limit. Summed over pairs at the delays one direction gives (steered response power, as the
engine localizes), such peaks do not agree and the direct path wins. The scale and the
direction of a block are read here from that sum, not from the peaks.
"""

from __future__ import annotations

import functools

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
    if n_blocks == 0:
        return np.zeros((grid.shape[0], 0))
    mag = np.empty((n_pairs, n_lags, n_blocks))
    np.abs(corr.transpose(1, 2, 0), out=mag)
    matrix = _interpolation(lags, grid)
    return np.asarray(matrix @ mag.reshape(n_pairs * n_lags, n_blocks)) / n_pairs


def _interpolation(lags: np.ndarray, grid: np.ndarray) -> scipy.sparse.csr_matrix:
    """The ``(A, P D)`` interpolation weights of :func:`_steered_t` (a check reads the same
    lags and grid several times: the plain and whitened correlations, with and without a
    known direction)."""
    lags = np.ascontiguousarray(lags, dtype=np.float64)
    grid = np.ascontiguousarray(grid, dtype=np.float64)
    return _interpolation_cached(lags.tobytes(), grid.shape, grid.tobytes())


@functools.lru_cache(maxsize=8)
def _interpolation_cached(
    lags_bytes: bytes, shape: tuple[int, ...], grid_bytes: bytes
) -> scipy.sparse.csr_matrix:
    lags = np.frombuffer(lags_bytes)
    grid = np.frombuffer(grid_bytes).reshape(shape)
    n_dirs, n_pairs = shape
    n_lags = lags.size
    step = float(lags[1] - lags[0])
    pos = (grid - lags[0]) / step
    inside = (pos >= 0) & (pos <= n_lags - 1)
    lo = np.clip(np.floor(pos).astype(np.int64), 0, n_lags - 2)
    frac = np.clip(pos - lo, 0.0, 1.0)
    first = np.arange(n_pairs) * n_lags  # pair p's lags start here in ``mag``
    cols = np.stack([lo + first, lo + 1 + first], axis=2).reshape(n_dirs, -1)
    weights = np.stack(
        [np.where(inside, 1.0 - frac, 0.0), np.where(inside, frac, 0.0)], axis=2
    ).reshape(n_dirs, -1)
    # Zero weights are left out: adding 0 x |c| to a sum of non-negative terms changes no bit,
    # and beyond the lags searched (large scales) whole pairs' taps are zero.
    kept = weights != 0.0
    indptr = np.concatenate([[0], np.cumsum(kept.sum(axis=1))])
    return scipy.sparse.csr_matrix(
        (weights[kept], cols[kept], indptr), shape=(n_dirs, n_pairs * n_lags)
    )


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
