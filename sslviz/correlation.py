"""Sub-window cross-correlation (paper eq. 5) and its mapping to a measurement likelihood."""

from __future__ import annotations

import numpy as np
import scipy.fft
import scipy.signal

from sslviz.config import EngineConfig

# Half-length of the windowed-sinc kernel that interpolates fractional lags, in whole lags.
INTERP_TAPS = 8


def lag_states(max_lag_samples: int, lag_step_samples: float) -> np.ndarray:
    """``(D,)`` delay states ``-L, -L + step, ..., L`` in samples."""
    n_side = int(round(max_lag_samples / lag_step_samples))
    return np.arange(-n_side, n_side + 1) * lag_step_samples


class SubwindowCorrelator:
    """Normalized cross-correlation of every mic pair over K sub-windows of each frame.

    Each channel's FFT is taken once per sub-window and reused by all its pairs. With
    ``lag_step_samples = 1/R`` the correlation is interpolated onto a grid R times finer.
    """

    def __init__(
        self,
        config: EngineConfig,
        pairs: tuple[tuple[int, int], ...],
        lags_samples: np.ndarray,
    ) -> None:
        self.offsets = np.asarray(config.subwindow_offsets_samples)
        self.n_sub = config.subwindow_samples
        max_lag = int(np.ceil(np.abs(lags_samples).max()))
        # Linear (not circular) correlation over |lag| <= max_lag + taps needs that many more
        # points than the sub-window.
        self.nfft = scipy.fft.next_fast_len(self.n_sub + max_lag + INTERP_TAPS + 1, real=True)
        self.upsample = int(round(1.0 / config.lag_step_samples))
        self.n_states = lags_samples.size
        self.pair_i = np.array([p[0] for p in pairs])
        self.pair_j = np.array([p[1] for p in pairs])
        if self.upsample == 1:
            self._coarse_index = np.round(lags_samples).astype(np.int64) % self.nfft
        else:
            # Whole lags -H..H, H = max_lag + taps, feed the interpolator.
            half = max_lag + INTERP_TAPS
            self._coarse_index = np.arange(-half, half + 1) % self.nfft
            # Windowed-sinc weights from the whole lags to each fine state, as one dense matrix.
            whole = np.arange(-half, half + 1)
            x = lags_samples[None, :] - whole[:, None]  # (2H + 1, D)
            taper = np.interp(
                x, np.arange(-INTERP_TAPS, INTERP_TAPS + 1), np.kaiser(2 * INTERP_TAPS + 1, 8.0)
            )
            self._interp = np.sinc(x) * taper * (np.abs(x) < INTERP_TAPS)
        n_bins = self.nfft // 2 + 1
        freqs_hz = np.arange(n_bins) * config.sample_rate_hz / self.nfft
        if config.band_hz is None:
            band = np.ones(n_bins)
        else:
            band = ((freqs_hz >= config.band_hz[0]) & (freqs_hz <= config.band_hz[1])).astype(float)
        self.band = band.astype(np.float32)
        self._band_limited = bool(np.any(band == 0))
        self.phat = config.weighting == "phat"
        # After whitening, a pure delay peaks at (full-spectrum bins in band) / nfft; scale it to 1.
        in_band = 2.0 * band.sum() - band[0] - band[-1]
        self._phat_weight = band.astype(np.float32)  # float64 would upcast the spectra
        self._scale = self.nfft / max(in_band, 1.0) if self.phat else 1.0
        # PHAT-beta: divide by |cross|^beta, beta < 1 whitens only partly, so strong bins (where
        # the speech is) still count more than weak ones (where the noise is).
        self.beta = float(config.phat_beta)
        # Each rfft bin stands for itself and its negative-frequency twin, except DC and Nyquist.
        twin = np.full(n_bins, 2.0, dtype=np.float32)
        twin[0] = 1.0
        if self.nfft % 2 == 0:
            twin[-1] = 1.0
        self._twin_band = twin * self._phat_weight
        # Onset weighting (direct-path emphasis): a bin counts in proportion to how much of its
        # power is new, 1 - alpha * (recent power) / (power now). Reverberation is old power, so
        # this keeps the direct sound at onsets and drops the tails, where the diffuse field's
        # zero-lag coherence pulls the delays towards 0.
        self.onset_alpha = config.onset_alpha
        self.onset_decay = config.onset_decay
        self.average = config.subwindow_combine == "average"
        self.reset()

    def reset(self) -> None:
        """Forget the recent power (the onset weighting's only state)."""
        self._recent: np.ndarray | None = None

    def correlate(self, frames: np.ndarray) -> np.ndarray:
        """``(F, mics, frame)`` frames -> ``(F, P, K, D)`` normalized correlation in [-1, 1].

        With ``subwindow_combine = "average"`` the K axis has length 1: the sub-window
        cross-spectra are averaged first (a Welch estimate), then whitened or normalized.

        Plain mode is eq. 5: ``sum x_i(t) x_j(t - tau) / sqrt(sum x_i^2 sum x_j^2)``. PHAT mode
        whitens the cross-spectrum first (GCC-PHAT, or partly with ``phat_beta < 1``); its peak
        is then 1 for a pure delay. With ``onset_alpha > 0`` each bin is also weighted by its
        onset weight (:meth:`_onset_weights`): after whitening in PHAT mode (the peak stays 1),
        as is in plain mode (frames of reverberant tail give less evidence).
        """
        # Time last, so every FFT runs over contiguous memory.
        n_frames, n_pairs, n_k = frames.shape[0], self.pair_i.size, self.offsets.size
        # float32 spectra: twice the FFT speed, and 1e-7 relative error is far below the noise.
        padded = np.zeros((n_frames, frames.shape[1], n_k, self.nfft), dtype=np.float32)
        sub = padded[..., : self.n_sub]  # (F, mics, K, n_sub), zero padded to nfft
        for k, offset in enumerate(self.offsets):
            sub[:, :, k] = frames[:, :, offset : offset + self.n_sub]
        spectra = scipy.fft.rfft(padded, axis=-1)  # (F, mics, K, bins)
        cross = np.empty((n_frames, n_pairs, n_k, spectra.shape[-1]), dtype=spectra.dtype)
        for p in range(n_pairs):
            np.multiply(
                spectra[:, self.pair_i[p]], np.conj(spectra[:, self.pair_j[p]]), cross[:, p]
            )
        if not self.phat and self.average:
            # Normalize each sub-window (eq. 5) and average them in one pass over the spectra.
            energy = np.einsum("fmkn,fmkn->fmk", sub, sub)  # (F, mics, K)
            norm = np.sqrt(energy[:, self.pair_i] * energy[:, self.pair_j])
            # Silent sub-windows have no correlation at all: 0, not 0/0.
            inv = (np.where(norm > 0, 1.0 / np.where(norm > 0, norm, 1.0), 0.0) / n_k).astype(
                np.float32
            )
            mean = cross[:, :, 0] * inv[:, :, 0, None]
            for k in range(1, n_k):
                mean += cross[:, :, k] * inv[:, :, k, None]
            cross = mean[:, :, None]
        elif not self.phat:
            energy = np.sum(sub * sub, axis=-1)  # (F, mics, K)
            norm = np.sqrt(energy[:, self.pair_i] * energy[:, self.pair_j])
            # Silent sub-windows have no correlation at all: 0, not 0/0.
            cross /= np.where(norm > 0, norm, np.inf)[..., None]
        elif self.average:
            cross = cross.sum(axis=2, keepdims=True) / n_k
        scale = self._scale
        onset = self._onset_weights(spectra) if self.onset_alpha else None  # (F, bins) or None
        if not self.phat:
            if onset is not None:
                # Not renormalized: a frame that is mostly reverberant tail gives less evidence.
                if self._band_limited:
                    onset *= self.band  # one pass over the cross-spectra for both weights
                cross *= onset[:, None, None, :]
            elif self._band_limited:
                cross *= self.band
        elif self.beta == 1.0 and onset is None:
            power = cross.real * cross.real + cross.imag * cross.imag
            # Bins with no energy carry no phase information: weight them zero, not 1/eps.
            cross *= np.where(power > 1e-30, 1.0 / np.sqrt(np.maximum(power, 1e-30)), 0.0)
            cross *= self._phat_weight
        else:
            power = cross.real * cross.real + cross.imag * cross.imag
            live = power > 1e-30
            power = np.maximum(power, 1e-30)
            # Whiten (wholly or partly), then weight the bins by band (and onset).
            weight = self._phat_weight if onset is None else onset[:, None, None, :] * self.band
            cross *= np.where(live, power ** (-0.5 * self.beta), 0.0) * weight
            # What is left of each bin's magnitude, |cross|^(1 - beta), times its onset weight:
            # their sum over the whole spectrum is the peak of a pure delay, so dividing by it
            # scales that peak to 1.
            left = np.where(live, power ** (0.5 - 0.5 * self.beta), 0.0)
            if onset is not None:
                left *= onset[:, None, None, :]
            total = np.einsum("...b,b->...", left, self._twin_band)
            scale = self.nfft / np.maximum(total, 1e-30)[..., None].astype(np.float64)
        corr = scipy.fft.irfft(cross, axis=-1, n=self.nfft)[..., self._coarse_index].astype(
            np.float64
        )
        if self.upsample > 1:
            # Windowed-sinc interpolation onto the fine lag grid; at the whole lags it returns
            # the coarse values exactly. Cheaper than a zero-padded inverse FFT R times longer.
            corr = self._interpolate(corr)
        corr *= scale
        return np.clip(corr, -1.0, 1.0, out=corr)

    def _onset_weights(self, spectra: np.ndarray) -> np.ndarray:
        """``(F, mics, K, bins)`` spectra -> ``(F, bins)`` onset weights in [0, 1].

        ``recent`` is the power of the previous frames, smoothed with ``decay`` per frame; it is
        carried across calls, so the weights do not depend on how the stream was split.
        """
        power = spectra.real * spectra.real
        power += spectra.imag * spectra.imag
        power = power.sum(axis=(1, 2), dtype=np.float64) / (spectra.shape[1] * spectra.shape[2])
        a = self.onset_decay
        prev = np.zeros(power.shape[1]) if self._recent is None else self._recent
        # smoothed[f] = a * smoothed[f - 1] + (1 - a) * power[f], as a first-order IIR filter whose
        # state carries over between calls (same arithmetic whatever the split).
        smoothed, _ = scipy.signal.lfilter([1.0 - a], [1.0, -a], power, axis=0, zi=a * prev[None])
        recent = np.concatenate([prev[None], smoothed[:-1]])  # the power before each frame
        if power.shape[0]:
            self._recent = smoothed[-1]
        # A bin with no power now has no onset (weight 0, never 0/0).
        weight = 1.0 - self.onset_alpha * recent / np.maximum(power, 1e-30)
        return np.clip(weight, 0.0, 1.0, out=weight).astype(np.float32)

    def _interpolate(self, coarse: np.ndarray) -> np.ndarray:
        """``(..., 2H + 1)`` values at whole lags -> ``(..., D)`` at the fine lag states."""
        # einsum, not matmul: BLAS rounding depends on the batch shape, einsum's does not,
        # and results must not depend on how the stream was split into blocks.
        return np.einsum("...n,nd->...d", coarse, self._interp)


def likelihood_from_correlation(
    corr: np.ndarray, valid: np.ndarray, config: EngineConfig
) -> np.ndarray:
    """``(F, P, K, D)`` correlations -> ``(F, P, D)`` likelihood, summing to 1 over valid states.

    A correlation is not a probability: it can be negative. Two mappings:

    - ``clip`` (paper mode): ``max(rho, 0) + floor``. The paper uses rho itself as the likelihood;
      a negative value (anti-phase) is no evidence for that delay, and the small floor keeps one
      bad sub-window from zeroing a state for good.
    - ``exp``: ``exp((rho - max rho) / T)``, a tempered likelihood. It is positive everywhere and
      monotone in rho, and T sets how much one frame may move the posterior, so reverberant
      frames with several near-equal peaks do not overrule the prior.

    With ``subwindow_combine = "product"`` (paper mode) the K sub-windows are K observations of
    one delay (the motion model holds it constant within a frame), so their likelihoods multiply.
    With ``"average"`` the correlator already averaged them into one observation (K axis of 1).
    """
    if config.likelihood == "clip":
        log_like = np.log(np.maximum(corr, 0.0) + config.likelihood_floor)
    else:
        log_like = corr / config.likelihood_temperature
    log_like = np.sum(log_like, axis=2)  # (F, P, D)
    log_like = np.where(valid[None], log_like, -np.inf)
    log_like -= log_like.max(axis=2, keepdims=True)
    like = np.exp(log_like)
    return like / like.sum(axis=2, keepdims=True)
