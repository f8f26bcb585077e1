"""A slow, obvious eq. 5: frame by frame, pair by pair, sub-window by sub-window, in float64.

Written from the paper and the meaning of :class:`EngineConfig`'s knobs, with no sharing, no
caching and no scratch buffers, to check :class:`SubwindowCorrelator` against.

For sub-window k of frame f (samples ``f * hop + offset_k ...`` of each mic, ``n_sub`` long) and
pair (i, j), with ``X`` the spectrum of a sub-window zero padded to ``nfft`` points:

- plain weighting (eq. 5): ``r(tau) = sum_t x_i(t) x_j(t - tau) / sqrt(sum x_i^2 sum x_j^2)``,
  a linear correlation (0 for a silent sub-window). With a band or onset weights the
  normalized cross-spectrum ``X_i conj(X_j) / norm`` is weighted bin by bin, then inverted.
- PHAT weighting: ``G = X_i conj(X_j)`` divided by ``|G|^beta`` (bins with ``|G|^2 <= 1e-30``
  weigh 0), weighted by band and onset, inverted, and scaled so that a pure delay peaks at 1:
  by ``nfft / sum`` over the full spectrum of what is left of each bin, ``|G|^(1-beta)`` times
  its band and onset weights.
- ``subwindow_combine="average"``: one observation per frame, the mean over k of the
  (normalized, for plain) cross-spectra; ``"product"``: K of them.
- onset weights: ``w = clip(1 - alpha * recent / power, 0, 1)`` per bin, ``power`` the mean over
  mics and sub-windows of ``|X|^2`` in this frame, ``recent`` the power smoothed over the past
  frames, ``recent <- decay * recent + (1 - decay) * power``, starting from 0.
- SNR weights (``snr_weighting``): ``P`` the same mean power, ``smoothed <- 0.7 * smoothed +
  0.3 * P`` (from ``P`` at the first frame), ``N`` 1.55 times the lowest ``smoothed`` of the
  last ``round(noise_window_s * fs / hop)`` frames (this one included), raised by
  ``snr_floor_db``, ``S = max(P - N, 0)``;
  ``"wiener"``: ``S / (S + N)``, ``"mask"``: 1 where ``S / N > 10^(snr_mask_db / 10)``, else 0.
  They multiply the onset weights; in PHAT with ``snr_rescale = false`` they are left out of the
  peak's sum.
- fractional lag states (``lag_step = 1/R``): the values at whole lags ``-H..H``,
  ``H = ceil(max |lag|) + 8``, interpolated by a windowed sinc: a state tau gets
  ``sum_n r(n) sinc(tau - n) taper(tau - n)``, taper the Kaiser window (17 points, beta 8)
  interpolated linearly, over ``|tau - n| < 8``.
- band: bin ``b`` is at ``b * fs / nfft`` Hz and counts if inside ``band_hz`` (edges included).

Everything is clipped to [-1, 1] at the end. ``nfft`` is the engine's FFT length: the band and
the whitening are defined on its bins.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.fft

from sslviz.engine.config import EngineConfig

TAPS = 8  # half-length of the interpolation kernel, in whole lags


def reference_nfft(n_sub: int, lags_samples: np.ndarray) -> int:
    """FFT length: room for the linear correlation at every whole lag the kernel reads."""
    max_lag = math.ceil(float(np.max(np.abs(lags_samples))))
    return scipy.fft.next_fast_len(n_sub + max_lag + TAPS + 1, real=True)


def kernel(x: np.ndarray) -> np.ndarray:
    """Windowed-sinc weight of a whole lag ``x`` lags away from a fractional state."""
    taper = np.interp(x, np.arange(-TAPS, TAPS + 1), np.kaiser(2 * TAPS + 1, 8.0))
    return np.where(np.abs(x) < TAPS, np.sinc(x) * taper, 0.0)


def direct_correlation(xi: np.ndarray, xj: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """``sum_t xi(t) xj(t - tau)`` at each whole lag tau, by direct sums (zero outside)."""
    n = xi.size
    out = np.zeros(lags.size)
    for d, tau in enumerate(lags):
        tau = int(tau)
        if tau >= 0:
            out[d] = np.dot(xi[tau:], xj[: n - tau]) if tau < n else 0.0
        else:
            out[d] = np.dot(xi[: n + tau], xj[-tau:]) if -tau < n else 0.0
    return out


def reference_correlation(
    audio: np.ndarray,
    config: EngineConfig,
    pairs: tuple[tuple[int, int], ...],
    lags_samples: np.ndarray,
) -> np.ndarray:
    """``(n_samples, mics)`` audio -> ``(F, P, K or 1, D)`` correlation of every whole frame."""
    x = np.asarray(audio, dtype=np.float64)
    frame, hop, n_sub = config.frame_samples, config.hop_samples, config.subwindow_samples
    offsets = config.subwindow_offsets_samples
    n_k = len(offsets)
    n_frames = max(0, (x.shape[0] - frame) // hop + 1)
    nfft = reference_nfft(n_sub, lags_samples)
    n_bins = nfft // 2 + 1
    upsample = round(1.0 / config.lag_step_samples)
    if upsample == 1:
        whole = np.round(lags_samples).astype(int)
    else:
        half = math.ceil(float(np.max(np.abs(lags_samples)))) + TAPS
        whole = np.arange(-half, half + 1)
    freqs_hz = np.arange(n_bins) * config.sample_rate_hz / nfft
    if config.band_hz is None:
        band = np.ones(n_bins)
    else:
        band = ((freqs_hz >= config.band_hz[0]) & (freqs_hz <= config.band_hz[1])) * 1.0
    # Full-spectrum multiplicity of each rfft bin: DC (and Nyquist, nfft even) once, others twice.
    twin = np.full(n_bins, 2.0)
    twin[0] = 1.0
    if nfft % 2 == 0:
        twin[-1] = 1.0
    average = config.subwindow_combine == "average"
    onset_on = config.onset_alpha > 0
    snr_on = config.snr_weighting != "off"
    window = max(round(config.noise_window_s * config.sample_rate_hz / hop), 1)
    past: list[np.ndarray] = []  # smoothed power of every frame so far
    direct = config.weighting == "none" and config.band_hz is None and not onset_on and not snr_on

    def at_whole_lags(spectrum: np.ndarray) -> np.ndarray:
        return np.fft.irfft(spectrum, n=nfft)[whole % nfft]

    # Row d: the weights of the whole lags for state d (the identity for whole-lag states).
    weights = kernel(lags_samples[:, None] - whole[None, :]) if upsample > 1 else None

    def to_states(values: np.ndarray) -> np.ndarray:
        return values if weights is None else np.sum(weights * values, axis=1)

    out = np.zeros((n_frames, len(pairs), 1 if average else n_k, lags_samples.size))
    recent = np.zeros(n_bins)
    for f in range(n_frames):
        start = f * hop
        subs = [x[start + o : start + o + n_sub].T for o in offsets]  # K x (mics, n_sub)
        spectra = [np.fft.rfft(s, n=nfft, axis=-1) for s in subs]  # K x (mics, bins)
        weight = band.copy()
        if onset_on:
            power = np.mean([np.abs(s) ** 2 for s in spectra], axis=(0, 1))
            onset = np.clip(1.0 - config.onset_alpha * recent / np.maximum(power, 1e-30), 0, 1)
            weight *= onset
            recent = config.onset_decay * recent + (1.0 - config.onset_decay) * power
        snr = np.ones(n_bins)
        if snr_on:
            power = np.mean([np.abs(s) ** 2 for s in spectra], axis=(0, 1))
            past.append(power if not past else 0.7 * past[-1] + 0.3 * power)
            noise = 1.55 * 10 ** (config.snr_floor_db / 10) * np.min(past[-window:], axis=0)
            signal = np.maximum(power - noise, 0.0)
            if config.snr_weighting == "wiener":
                snr = np.where(power > 0, signal / np.where(power > 0, power, 1.0), 0.0)
            else:
                snr = ((signal > noise * 10 ** (config.snr_mask_db / 10)) & (power > 0)) * 1.0
        in_peak = weight * snr if config.snr_rescale or config.weighting == "none" else weight
        weight = weight * snr
        for p, (i, j) in enumerate(pairs):
            if config.weighting == "none":
                per_k = []
                for k in range(n_k):
                    norm = math.sqrt(np.sum(subs[k][i] ** 2) * np.sum(subs[k][j] ** 2))
                    if norm == 0:
                        per_k.append(np.zeros(whole.size))
                    elif direct:
                        per_k.append(direct_correlation(subs[k][i], subs[k][j], whole) / norm)
                    else:
                        cross = spectra[k][i] * np.conj(spectra[k][j]) / norm
                        per_k.append(at_whole_lags(cross * weight))
                values = [np.mean(per_k, axis=0)] if average else per_k
            else:
                crosses = [spectra[k][i] * np.conj(spectra[k][j]) for k in range(n_k)]
                values = []
                for cross in [np.mean(crosses, axis=0)] if average else crosses:
                    power = np.abs(cross) ** 2
                    live = power > 1e-30
                    magnitude = np.sqrt(np.where(live, power, 1.0))
                    whitened = np.where(live, cross / magnitude**config.phat_beta, 0.0)
                    left = np.where(live, magnitude ** (1.0 - config.phat_beta), 0.0)
                    peak = np.sum(twin * left * in_peak)
                    if config.phat_beta == 1.0 and not onset_on and not snr_on:
                        # As the engine has it: with full whitening and no onset weights it
                        # counts the band's bins as 2 * sum - first - last, whatever nfft's
                        # parity (odd nfft has no Nyquist bin) and whether they hold energy.
                        peak = max(2.0 * band.sum() - band[0] - band[-1], 1.0)
                    values.append(at_whole_lags(whitened * weight) * nfft / max(peak, 1e-30))
            for k, value in enumerate(values):
                out[f, p, k] = np.clip(to_states(value), -1.0, 1.0)
    return out
