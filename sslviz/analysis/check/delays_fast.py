"""Whitened (GCC-PHAT) correlation of whole blocks: one rfft per channel per block.

The plain correlation's speech peaks are dominated by low frequencies, whose lobe is wider than
a small array's whole lag range, and the reverberant field pulls them towards lag 0: a spacing
half the true one hardly moves them. Whitening makes every bin of the band count alike, so the
peak is as narrow as the band allows. It is read on the blocks the plain correlation found
confident only (a few dozen per recording), so it costs little.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import scipy.fft


def block_phat(
    mics: np.ndarray,
    starts: np.ndarray,
    span: int,
    pairs: tuple[tuple[int, int], ...],
    max_lag: int,
    fs: float,
    band_hz: tuple[float, float],
    upsample: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """``(n, mics)`` audio, ``(B,)`` block start samples, ``span`` samples per block ->
    ``(B, P, D)`` PHAT correlation at ``(D,)`` lags (``-max_lag..max_lag`` in steps of
    ``1/upsample`` samples), peak 1 for a pure delay; the lags."""
    n_blocks, n_pairs = starts.size, len(pairs)
    nfft = 1 << int(math.ceil(math.log2(span + max_lag + 1)))
    lags = np.arange(-max_lag * upsample, max_lag * upsample + 1) / upsample
    if n_blocks == 0:
        return np.zeros((0, n_pairs, lags.size)), lags
    # Mic-major (mics, B, span), contiguous along time for the FFTs: each block is a window
    # of the float32 channel rows (the last sample repeated past the end, as a clipped index
    # would read it).
    rows = np.ascontiguousarray(np.asarray(mics).T, dtype=np.float32)
    short = int(starts.max()) + span - rows.shape[1]
    if short > 0:
        rows = np.pad(rows, ((0, 0), (0, short)), mode="edge")
    blocks = np.lib.stride_tricks.sliding_window_view(rows, span, axis=1)[:, starts]
    blocks *= _window(span)
    lo = int(math.ceil(band_hz[0] * nfft / fs))
    hi = min(int(math.floor(band_hz[1] * nfft / fs)) + 1, nfft // 2 + 1)
    band = scipy.fft.rfft(blocks, n=nfft, axis=-1)[..., lo:hi]  # (mics, B, b) complex64
    # |X_i conj X_j| = |X_i| |X_j|: whitening each channel once whitens every pair (a bin
    # with no power stays 0).
    band /= np.maximum(np.abs(band), np.float32(1e-30))
    n_out = nfft * upsample
    rows_out = np.zeros((n_pairs, n_blocks, n_out // 2 + 1), dtype=np.complex64)
    conj = np.conj(band)
    for p, (i, j) in enumerate(pairs):  # (no (P, B, b) copies of the pairs' two sides)
        np.multiply(band[i], conj[j], out=rows_out[p, :, lo:hi])
    # Scaled so that a pure delay peaks at 1: the band's bins counted on both sides.
    inverse = scipy.fft.irfft(rows_out, n=n_out, axis=-1)  # (P, B, n_out)
    k = np.rint(lags * upsample).astype(np.int64) % n_out
    scale = n_out / (2 * max(hi - lo, 1))
    # X_i conj(X_j) peaks at t_ij, the engine's delay convention.
    return inverse[..., k].transpose(1, 0, 2) * scale, lags


@functools.cache
def _window(n: int) -> np.ndarray:
    return np.hanning(n).astype(np.float32)
