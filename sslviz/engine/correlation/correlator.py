"""The sub-window correlator: spectra over a share plan, then one weighting, onset optional."""

from __future__ import annotations

import numpy as np

from sslviz.engine.budget import noise_window_frames
from sslviz.engine.config import EngineConfig
from sslviz.engine.correlation.coherence import CoherenceWeights, diffuse_coherence
from sslviz.engine.correlation.interpolation import INTERP_TAPS, LagReadout
from sslviz.engine.correlation.onset import OnsetWeights, band_power, mean_power
from sslviz.engine.correlation.phat import PhatCorrelation
from sslviz.engine.correlation.plain import plain_average, plain_product
from sslviz.engine.correlation.plan import LagGrid, PlanCache
from sslviz.engine.correlation.snr import SnrWeights
from sslviz.engine.correlation.spectra import PairProducts, SubwindowSpectra


class SubwindowCorrelator:
    """Normalized cross-correlation of every mic pair over K sub-windows of each frame.

    Each channel's FFT is taken once per distinct sub-window and reused by all its pairs: with
    hop 256 and offsets 0, 85, 171, 256, a frame's last sub-window is the next frame's first,
    so a call of F frames takes 3F + 1 FFTs, not 4F (:mod:`.plan`). With
    ``lag_step_samples = 1/R`` the correlation is interpolated onto a grid R times finer
    (:mod:`.interpolation`).

    Every shortcut here gives bit-identical results to the direct computation: the same
    floating-point operations on the same values, only fewer of them (repeats and exact zeros
    skipped). ``tests/reference_correlation.py`` is that direct computation.
    """

    def __init__(
        self,
        config: EngineConfig,
        pairs: tuple[tuple[int, int], ...],
        lags_samples: np.ndarray,
        pair_spacing_m: np.ndarray | None = None,
    ) -> None:
        """``pair_spacing_m`` ``(P,)``: the pairs' spacings, which ``coherence_model = "cdr"``
        needs (its diffuse-field model)."""
        self.upsample = int(round(1.0 / config.lag_step_samples))
        grid = LagGrid.for_states(
            lags_samples, config.subwindow_samples, self.upsample, INTERP_TAPS
        )
        self.nfft = grid.nfft
        self.n_states = lags_samples.size
        self.average = config.subwindow_combine == "average"
        self.pairs = PairProducts(pairs)
        self.spectra = SubwindowSpectra(config, grid.nfft, self.pairs.n_pairs)
        self.readout = LagReadout(lags_samples, self.upsample, grid)
        self.plans = PlanCache(self.spectra.offsets)
        self.onset = (
            OnsetWeights(config.onset_alpha, config.onset_decay) if config.onset_alpha else None
        )
        self.snr = (
            SnrWeights(
                config.snr_weighting,
                config.snr_mask_db,
                noise_window_frames(config),
                config.snr_floor_db,
                config.snr_knee_db,
                config.snr_noise_quantile,
                config.snr_quantile_step_db,
            )
            if config.snr_weighting != "off"
            else None
        )
        self.snr_rescale = config.snr_rescale
        self.noise_scale = config.coherence_noise_scale
        coherence = None
        if config.coherence_weighting:
            diffuse = None
            if config.coherence_model == "cdr":
                if pair_spacing_m is None:
                    raise ValueError('coherence_model = "cdr" needs the pair spacings')
                lo, hi = self.spectra.lo, self.spectra.hi
                freqs_hz = np.arange(lo, hi) * config.sample_rate_hz / self.nfft
                diffuse = diffuse_coherence(
                    np.asarray(pair_spacing_m, dtype=np.float64),
                    freqs_hz,
                    config.speed_of_sound_m_s,
                )
            coherence = CoherenceWeights(
                config.coherence_decay,
                self.pairs.first,
                self.pairs.second,
                diffuse,
                config.coherence_bins,
                config.coherence_onset,
                config.coherence_noise_scale,
            )
        self.phat = (
            PhatCorrelation(
                config.phat_beta, self.average, self.spectra, self.pairs, self.readout, coherence
            )
            if config.weighting == "phat"
            else None
        )

    def reset(self) -> None:
        """Forget the recent power (the onset, SNR and coherence weightings' state)."""
        if self.onset is not None:
            self.onset.reset()
        if self.snr is not None:
            self.snr.reset()
        if self.phat is not None and self.phat.coherence is not None:
            self.phat.coherence.reset()

    def correlate(self, frames: np.ndarray) -> np.ndarray:
        """``(F, mics, frame)`` frames -> ``(F, P, K, D)`` normalized correlation in [-1, 1].

        With ``subwindow_combine = "average"`` the K axis has length 1: the sub-window
        cross-spectra are averaged first (a Welch estimate), then whitened or normalized.

        Plain mode is eq. 5: ``sum x_i(t) x_j(t - tau) / sqrt(sum x_i^2 sum x_j^2)``. PHAT mode
        whitens the cross-spectrum first (GCC-PHAT, or partly with ``phat_beta < 1``); its peak
        is then 1 for a pure delay. With ``onset_alpha > 0`` each bin is also weighted by its
        onset weight (:mod:`.onset`): after whitening in PHAT mode (the peak stays 1), as is
        in plain mode (frames of reverberant tail give less evidence). SNR weights
        (:mod:`.snr`) multiply the onset weights; in PHAT mode they count in the peak's scale
        unless ``snr_rescale`` is false. Coherence weights (:mod:`.coherence`, PHAT mode only)
        multiply them too, outside the peak's scale.
        """
        n_frames, n_k = frames.shape[0], self.spectra.offsets.size
        if n_frames == 0:
            k_out = 1 if self.average else n_k
            return np.zeros((0, self.pairs.n_pairs, k_out, self.n_states))
        plan = self.plans(frames)
        padded = self.spectra.load(frames, plan)  # (mics, U, nfft)
        spectra = self.spectra.transform(padded)  # (mics, U, bins)
        if self.phat is not None and self.onset is None and self.snr is None:
            return self.phat(spectra, plan, None)
        band, conj = self.spectra.in_band(spectra)  # (mics, U, hi - lo)
        onset = unscaled = power = None
        if self.onset is not None or self.snr is not None:
            # The band's power once, for the onset and SNR weights and the coherence weights.
            power = band_power(band)  # (mics, U, hi - lo) float32
            mean = mean_power(power, plan)  # (F, hi - lo) float64
            if self.snr is None:
                assert self.onset is not None
                onset = self.onset(mean)
            else:
                onset, unscaled = self._with_snr(mean)
        if self.phat is not None:
            noise = None
            if self.noise_scale > 0 and self.snr is not None:
                noise = self.snr.last_floor
            return self.phat(spectra, plan, onset, unscaled, power, noise)
        if unscaled is not None:
            onset = unscaled if onset is None else onset * unscaled
        cross = self.pairs.cross(band, conj)  # (P, U, hi - lo)
        combine = plain_average if self.average else plain_product
        return combine(padded, cross, plan, onset, self.spectra, self.pairs, self.readout)

    def _with_snr(self, power: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        """``(F, b)`` power -> (weights in PHAT's peak scale, weights outside it), ``(F, b)``."""
        assert self.snr is not None
        snr = self.snr(power)
        onset = self.onset(power) if self.onset is not None else None
        if not self.snr_rescale:
            return onset, snr
        return (snr if onset is None else onset * snr), None
