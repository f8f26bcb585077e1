"""The check's faster paths give the same bits as the direct computations they replace."""

from __future__ import annotations

import math

import numpy as np
import scipy.fft
import scipy.sparse

from sslviz.analysis.check.channels import CLIP_LEVEL, _clipping_rows
from sslviz.analysis.check.delays_fast import block_phat
from sslviz.analysis.check.steered import _steered_t, scale_profile

FS = 16000.0


def test_clipping_share_is_the_abs_definition() -> None:
    rng = np.random.default_rng(1)
    rows = rng.standard_normal((4, 5000))
    rows[0, :40] = -rows[0].max() * 2  # a flat negative top
    rows[1, ::7] = np.abs(rows[1]).max()  # a flat positive top
    rows[2] = 0.0  # silence: no peak, nothing clipped
    rows[3, 10] = -1e-300  # a tiny negative peak among zeros
    rows[3, 11:] = 0.0
    rows[3, :10] = 0.0
    mag = np.abs(rows)
    peak = mag.max(axis=1)
    at_peak = (mag >= (CLIP_LEVEL * peak)[:, None]) & (peak > 0)[:, None]
    expected = 100.0 * (np.count_nonzero(at_peak, axis=1) / rows.shape[1])
    np.testing.assert_array_equal(_clipping_rows(rows), expected)
    assert _clipping_rows(rows)[0] >= 100.0 * 40 / 5000 and _clipping_rows(rows)[2] == 0.0


def _block_phat_by_index(
    mics: np.ndarray, starts: np.ndarray, span: int, pairs: tuple[tuple[int, int], ...],
    max_lag: int, band_hz: tuple[float, float],
) -> np.ndarray:  # fmt: skip
    """The whitened correlation as first written: blocks gathered by a clipped index."""
    nfft = 1 << int(math.ceil(math.log2(span + max_lag + 1)))
    index = np.minimum(starts[:, None] + np.arange(span)[None, :], mics.shape[0] - 1)
    blocks = np.asarray(mics.T[:, index], dtype=np.float32) * np.hanning(span).astype(np.float32)
    lo = int(math.ceil(band_hz[0] * nfft / FS))
    hi = min(int(math.floor(band_hz[1] * nfft / FS)) + 1, nfft // 2 + 1)
    band = scipy.fft.rfft(blocks, n=nfft, axis=-1)[..., lo:hi]
    band /= np.maximum(np.abs(band), np.float32(1e-30))
    rows = np.zeros((len(pairs), starts.size, nfft // 2 + 1), dtype=np.complex64)
    first, second = [p[0] for p in pairs], [p[1] for p in pairs]
    np.multiply(band[first], np.conj(band[second]), out=rows[..., lo:hi])
    inverse = scipy.fft.irfft(rows, n=nfft, axis=-1)
    k = np.arange(-max_lag, max_lag + 1) % nfft
    return inverse[..., k].transpose(1, 0, 2) * (nfft / (2 * (hi - lo)))


def test_whitened_blocks_match_the_indexed_blocks_to_the_bit() -> None:
    rng = np.random.default_rng(2)
    mics = rng.standard_normal((9000, 3))
    # The last block runs 500 samples past the end: its tail repeats the last sample.
    starts = np.array([0, 512, 3000, 9000 - 780])
    pairs = ((0, 1), (0, 2), (1, 2))
    corr, lags = block_phat(mics, starts, 1280, pairs, 12, FS, (300.0, 6000.0))
    expected = _block_phat_by_index(mics, starts, 1280, pairs, 12, (300.0, 6000.0))
    assert corr.dtype == expected.dtype and lags.size == 25
    np.testing.assert_array_equal(corr, expected)
    # Channel-major (F-ordered) audio, as run_checks passes it, reads the same.
    corr_f, _ = block_phat(np.asfortranarray(mics), starts, 1280, pairs, 12, FS, (300.0, 6000.0))
    np.testing.assert_array_equal(corr_f, expected)


def _steered_with_every_weight(corr: np.ndarray, lags: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """The steered power with the zero weights kept in the sparse matrix, as first written."""
    n_blocks, n_pairs, n_lags = corr.shape
    mag = np.ascontiguousarray(np.abs(corr).transpose(1, 2, 0)).reshape(n_pairs * n_lags, -1)
    pos = (grid - lags[0]) / float(lags[1] - lags[0])
    inside = (pos >= 0) & (pos <= n_lags - 1)
    lo = np.clip(np.floor(pos).astype(np.int64), 0, n_lags - 2)
    frac = np.clip(pos - lo, 0.0, 1.0)
    first = np.arange(n_pairs) * n_lags
    cols = np.stack([lo + first, lo + 1 + first], axis=2).reshape(grid.shape[0], -1)
    weights = np.stack(
        [np.where(inside, 1.0 - frac, 0.0), np.where(inside, frac, 0.0)], axis=2
    ).reshape(grid.shape[0], -1)
    matrix = scipy.sparse.csr_matrix(
        (weights.ravel(), cols.ravel(), np.arange(0, weights.size + 1, cols.shape[1])),
        shape=(grid.shape[0], n_pairs * n_lags),
    )
    return np.asarray(matrix @ mag) / n_pairs


def test_steered_power_without_zero_weights_changes_no_bit() -> None:
    rng = np.random.default_rng(3)
    lags = np.arange(-20.0, 21.0)
    corr = rng.uniform(-1.0, 1.0, (30, 3, lags.size))
    # Whole-sample delays (a zero second tap), fractional ones, and some beyond the lags.
    grid = np.concatenate([np.round(rng.uniform(-15, 15, (50, 3))), rng.uniform(-30, 30, (200, 3))])
    expected = _steered_with_every_weight(corr, lags, grid)
    assert np.count_nonzero(expected == 0.0) < expected.size  # not a vacuous comparison
    np.testing.assert_array_equal(_steered_t(corr, lags, grid), expected)
    # Read twice (the matrix comes from the cache the second time): the same.
    np.testing.assert_array_equal(_steered_t(corr * 0.5, lags, grid), expected * 0.5)
    scales = np.array([0.5, 1.0, 3.0])
    power, where = scale_profile(corr, lags, grid[:40], scales)
    direct = _steered_with_every_weight(corr, lags, np.concatenate([grid[:40] * s for s in scales]))
    direct = direct.reshape(3, 40, -1)
    np.testing.assert_array_equal(power, direct.max(axis=1))
    np.testing.assert_array_equal(where, direct.argmax(axis=1))
