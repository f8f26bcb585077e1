"""Sub-window spectra: the distinct sub-windows of a call, zero padded, their FFTs, the band.

The band is one run of rfft bins ``lo:hi``; outside it every weight is 0, so the cross-spectra
and onset weights there are never computed (their product would be 0), and the rows handed to
the inverse FFT keep zeros there.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import scipy.fft

from sslviz.engine.config import EngineConfig
from sslviz.engine.correlation.plan import KEEP_ROWS, Scratch, SharePlan


class SubwindowSpectra:
    """``(F, mics, frame)`` frames -> ``(mics, U, bins)`` float32-precision spectra of the
    distinct sub-windows (rows ``U`` of a :class:`SharePlan`), and the band of bins they use.
    """

    def __init__(self, config: EngineConfig, nfft: int, n_pairs: int) -> None:
        self.offsets = np.asarray(config.subwindow_offsets_samples)
        self.n_sub = config.subwindow_samples
        self.nfft = nfft
        self.n_bins = n_bins = nfft // 2 + 1
        self.n_pairs = n_pairs
        freqs_hz = np.arange(n_bins) * config.sample_rate_hz / nfft
        if config.band_hz is None:
            band = np.ones(n_bins)
        else:
            band = ((freqs_hz >= config.band_hz[0]) & (freqs_hz <= config.band_hz[1])).astype(float)
        if config.band_tilt != 0.0 and np.any(band[1:] > 0):
            # Bins weighted by frequency ** tilt, mean 1 over the band: on a small array a high
            # bin's phase turns faster with azimuth, so it tells the direction better.
            # The DC bin carries no delay and, under a negative tilt, would take most of the
            # weight (99.8 % at -2 over the whole band): it is left out.
            tilt = np.where(
                (band > 0) & (freqs_hz > 0), np.maximum(freqs_hz, 1.0) ** config.band_tilt, 0.0
            )
            band = band * tilt / tilt[tilt > 0].mean()
        self.band64 = band  # (bins,) 0 or 1 (or the tilt's weights)
        self.band = band.astype(np.float32)  # float64 would upcast the spectra
        self.band_limited = bool(np.any(band == 0))
        in_band_bins = np.flatnonzero(band)
        self.lo = int(in_band_bins[0]) if in_band_bins.size else 0
        self.hi = int(in_band_bins[-1]) + 1 if in_band_bins.size else 0
        # Zero-padded float32 sub-windows (mics, rows, nfft), reused: only [:n_sub] is written.
        self._padded = np.zeros((0, 0, nfft), dtype=np.float32)
        # Band-limited cross-spectra to invert (rows, bins), reused: bins outside stay 0.
        self._spectrum_rows = np.zeros((0, n_bins), dtype=np.complex64)
        self._scratch = Scratch()

    def load(self, frames: np.ndarray, plan: SharePlan) -> np.ndarray:
        """``(F, mics, frame)`` -> ``(mics, U, nfft)`` float32 distinct sub-windows, zero padded.

        Mic-major, so each mic's spectra are one contiguous block for the pair products.
        """
        n_mics = frames.shape[1]
        if self._padded.shape[1] < plan.n_rows or self._padded.shape[0] != n_mics:
            padded = np.zeros((n_mics, max(plan.n_rows, 4 * 64 + 1), self.nfft), np.float32)
            if plan.n_rows <= KEEP_ROWS:  # a huge call keeps no huge buffer
                self._padded = padded
        else:
            padded = self._padded
        padded = padded[:, : plan.n_rows]
        sub = padded[..., : self.n_sub]
        for k, frame_sel, row_sel in plan.fill:
            offset = int(self.offsets[k])
            sub[:, row_sel] = frames[frame_sel, :, offset : offset + self.n_sub].transpose(1, 0, 2)
        return padded

    @staticmethod
    def transform(padded: np.ndarray) -> np.ndarray:
        """``(mics, U, nfft)`` -> ``(mics, U, bins)`` complex64 spectra."""
        # float32 spectra: twice the FFT speed, and 1e-7 relative error is far below the noise.
        return scipy.fft.rfft(padded, axis=-1)

    def in_band(self, spectra: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """``(mics, U, bins)`` spectra -> their band and its conjugate, ``(mics, U, band bins)``.

        Band-limited: both C-contiguous copies (one strided pass), so everything after runs
        over contiguous memory; scratch arrays, valid until the next call. Otherwise the spectra
        themselves, and no conjugate yet.
        """
        if not self.band_limited:
            return spectra, None
        shape = (*spectra.shape[:-1], self.hi - self.lo)
        conj = np.conjugate(
            spectra[..., self.lo : self.hi], out=self._scratch("conj", shape, spectra.dtype)
        )
        band = np.conjugate(conj, out=self._scratch("band", shape, spectra.dtype))
        return band, conj  # conj(conj(x)) is x exactly

    def rows(self, n_rows: int) -> np.ndarray:
        """``(n_rows, bins)`` complex64 scratch; only the band is ever written, the rest stays 0."""
        if self._spectrum_rows.shape[0] >= n_rows:
            return self._spectrum_rows[:n_rows]
        rows = np.zeros((max(n_rows, 4 * 64 * self.n_pairs), self.n_bins), np.complex64)
        if n_rows <= KEEP_ROWS * self.n_pairs:  # a huge call keeps no huge buffer
            self._spectrum_rows = rows
        return rows[:n_rows]


class PairProducts:
    """Cross-spectra ``X_i conj(X_j)`` of the mic pairs ``(i, j)``."""

    def __init__(self, pairs: tuple[tuple[int, int], ...]) -> None:
        self.first = np.array([p[0] for p in pairs])
        self.second = np.array([p[1] for p in pairs])
        self.n_pairs = self.first.size
        self._second_mics = sorted({int(j) for j in self.second})
        self._scratch = Scratch()

    def cross(self, band: np.ndarray, conj: np.ndarray | None) -> np.ndarray:
        """``(mics, U, b)`` spectra (and conjugates, if at hand) -> ``(P, U, b)`` cross-spectra,
        a scratch array valid until the next call."""
        cross = self._scratch("cross", (self.n_pairs, *band.shape[1:]), band.dtype)
        # Mic j -> its conjugate spectra (rows of ``conj``, or computed once per second mic).
        second: Mapping[int, np.ndarray] | np.ndarray = (
            {
                j: np.conjugate(band[j], out=self._scratch(f"conj{j}", band.shape[1:], band.dtype))
                for j in self._second_mics
            }
            if conj is None
            else conj
        )
        for p in range(self.n_pairs):
            # With out= (never a temporary the multiply could reuse in place) numpy takes its
            # SIMD complex multiply, whose rounding (fused) every call here shares.
            np.multiply(band[self.first[p]], second[int(self.second[p])], out=cross[p])
        return cross
