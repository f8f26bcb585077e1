"""Whitened (GCC-PHAT) correlation of whole blocks: one rfft per channel per block.

The plain correlation's speech peaks are dominated by low frequencies, whose lobe is wider than
a small array's whole lag range, and the reverberant field pulls them towards lag 0: a spacing
half the true one hardly moves them. Whitening makes every bin of the band count alike, so the
peak is as narrow as the band allows. It is read on the blocks the plain correlation found
confident only (a few dozen per recording), so it costs little.
"""

from __future__ import annotations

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
    nfft = int(2 ** np.ceil(np.log2(span + max_lag + 1)))
    step = 1.0 / upsample
    lags = np.arange(-max_lag * upsample, max_lag * upsample + 1) * step
    if n_blocks == 0:
        return np.zeros((0, n_pairs, lags.size)), lags
    index = starts[:, None] + np.arange(span)[None, :]
    index = np.clip(index, 0, mics.shape[0] - 1)
    blocks = mics[index].transpose(0, 2, 1) * np.hanning(span)  # (B, mics, span)
    spectra = scipy.fft.rfft(blocks, n=nfft, axis=-1)
    freqs = np.arange(spectra.shape[-1]) * fs / nfft
    band = (freqs >= band_hz[0]) & (freqs <= band_hz[1])
    first = np.array([p[0] for p in pairs])
    second = np.array([p[1] for p in pairs])
    cross = spectra[:, first] * np.conj(spectra[:, second])  # (B, P, bins)
    mag = np.abs(cross)
    cross = np.where(band & (mag > 0), cross / np.where(mag > 0, mag, 1.0), 0.0)
    cross /= max(int(band.sum()), 1)
    n_out = nfft * upsample
    inverse = scipy.fft.irfft(cross, n=n_out, axis=-1) * n_out  # peak 1 for a pure delay
    k = np.rint(lags * upsample).astype(np.int64) % n_out
    # t_ij: the engine's sign (a positive lag: the sound reached mic j first).
    return inverse[..., k] / 2.0, lags
