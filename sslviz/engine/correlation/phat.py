"""PHAT weighting (GCC-PHAT): the cross-spectrum whitened, divided by ``|cross|^beta``.

``beta < 1`` (PHAT-beta) whitens only partly, so strong bins (where the speech is) still count
more than weak ones (where the noise is). The result is scaled so that a pure delay peaks at 1;
onset weights apply after whitening (the peak stays 1). Coherence weights (:mod:`.coherence`),
when on, apply after whitening too and scale the peak down to their mean.
"""

from __future__ import annotations

import numpy as np
import scipy.fft

from sslviz.engine.correlation.coherence import CoherenceWeights, mic_power
from sslviz.engine.correlation.interpolation import LagReadout
from sslviz.engine.correlation.onset import band_power
from sslviz.engine.correlation.plan import SharePlan
from sslviz.engine.correlation.spectra import PairProducts, SubwindowSpectra


class PhatCorrelation:
    """``(mics, U, bins)`` spectra -> ``(F, P, K, D)`` whitened correlation (K = 1 averaged)."""

    def __init__(
        self,
        beta: float,
        average: bool,
        spectra: SubwindowSpectra,
        pairs: PairProducts,
        readout: LagReadout,
        coherence: CoherenceWeights | None = None,
    ) -> None:
        self.beta = float(beta)
        self.coherence = coherence
        self.average = average
        self.spectra = spectra
        self.pairs = pairs
        self.readout = readout
        nfft, band = spectra.nfft, spectra.band64
        # After whitening, a pure delay peaks at (full-spectrum bins in band) / nfft; scale it to 1.
        in_band = 2.0 * band.sum() - band[0] - band[-1]
        self._scale = nfft / max(in_band, 1.0)
        # Each rfft bin stands for itself and its negative-frequency twin, except DC and Nyquist.
        twin = np.full(spectra.n_bins, 2.0, dtype=np.float32)
        twin[0] = 1.0
        if nfft % 2 == 0:
            twin[-1] = 1.0
        self._twin_band = twin * spectra.band

    def __call__(
        self,
        spectra: np.ndarray,
        plan: SharePlan,
        onset_in_band: np.ndarray | None,
        unscaled_in_band: np.ndarray | None = None,
        power_in_band: np.ndarray | None = None,
        noise_in_band: np.ndarray | None = None,
    ) -> np.ndarray:
        """``spectra`` ``(mics, U, bins)``, ``onset_in_band`` ``(F, band bins)`` or None: bin
        weights the pure-delay peak is scaled back to 1 after; ``unscaled_in_band`` likewise,
        bin weights that scale the peak down (a peak of their mean over the bins);
        ``power_in_band`` ``(mics, U, band bins)``, the spectra's :func:`.band_power` if at
        hand (the coherence weights need it); ``noise_in_band`` ``(F, band bins)`` the SNR
        weighting's noise floor, which the coherence weights may take out of the auto-spectra."""
        n_frames, n_k = plan.rows.shape
        shared = self.pairs.cross(spectra, None)  # (P, U, bins)
        if self.average:
            # What stacking the K sub-windows and summing over them gives (np.sum adds them to
            # 0 in order k = 0, 1, ...), without the (F, P, K, bins) stack: 30 % less time for
            # this step, measured.
            cross = np.zeros((n_frames, shared.shape[0], 1, shared.shape[-1]), shared.dtype)
            for k in range(n_k):
                cross[:, :, 0] += plan.take(shared, k, 1).transpose(1, 0, 2)
            cross /= n_k
        else:
            cross = np.stack(
                [plan.take(shared, k, 1).transpose(1, 0, 2) for k in range(n_k)], axis=2
            )  # (F, P, K, bins)
        band = self.spectra.band
        onset = None
        if onset_in_band is not None:
            onset = np.zeros((n_frames, spectra.shape[-1]), dtype=np.float32)
            onset[:, self.spectra.lo : self.spectra.hi] = onset_in_band
        unscaled = None
        if unscaled_in_band is not None:
            unscaled = np.zeros((n_frames, spectra.shape[-1]), dtype=np.float32)
            unscaled[:, self.spectra.lo : self.spectra.hi] = unscaled_in_band
        # (F, P, 1, bins) or None
        coherent = self._coherence(spectra, plan, cross, power_in_band, noise_in_band)
        scale: float | np.ndarray = self._scale
        if self.beta == 1.0 and onset is None and unscaled is None and coherent is None:
            power = cross.real * cross.real + cross.imag * cross.imag
            # Bins with no energy carry no phase information: weight them zero, not 1/eps.
            cross *= np.where(power > 1e-30, 1.0 / np.sqrt(np.maximum(power, 1e-30)), 0.0)
            cross *= band
        else:
            power = cross.real * cross.real + cross.imag * cross.imag
            live = power > 1e-30
            power = np.maximum(power, 1e-30)
            # Whiten (wholly or partly), then weight the bins by band (and onset).
            weight = band if onset is None else onset[:, None, None, :] * band
            if unscaled is not None:
                weight = weight * unscaled[:, None, None, :]
            if coherent is not None:
                weight = weight * coherent
            cross *= np.where(live, power ** (-0.5 * self.beta), 0.0) * weight
            # What is left of each bin's magnitude, |cross|^(1 - beta), times its onset weight:
            # their sum over the whole spectrum is the peak of a pure delay, so dividing by it
            # scales that peak to 1.
            left = np.where(live, power ** (0.5 - 0.5 * self.beta), 0.0)
            if onset is not None:
                left *= onset[:, None, None, :]
            total = np.einsum("...b,b->...", left, self._twin_band)
            scale = self.readout.nfft / np.maximum(total, 1e-30)[..., None].astype(np.float64)
        inverse = scipy.fft.irfft(cross, axis=-1, n=self.readout.nfft)
        return self.readout.finish(inverse.reshape(-1, self.readout.nfft), cross.shape[:3], scale)

    def _coherence(
        self,
        spectra: np.ndarray,
        plan: SharePlan,
        cross: np.ndarray,
        power_in_band: np.ndarray | None,
        noise_in_band: np.ndarray | None = None,
    ) -> np.ndarray | None:
        """``(F, P, 1, bins)`` coherence of each pair's bins (0 outside the band), or None."""
        if self.coherence is None:
            return None
        lo, hi = self.spectra.lo, self.spectra.hi
        band_cross = cross[..., lo:hi]
        mean_cross = band_cross[:, :, 0] if self.average else band_cross.mean(axis=2)
        if power_in_band is None:
            power_in_band = band_power(spectra[..., lo:hi])
        weights = self.coherence(mean_cross, mic_power(power_in_band, plan), noise_in_band)
        out = np.zeros((*cross.shape[:2], 1, cross.shape[-1]), dtype=np.float32)
        out[:, :, 0, lo:hi] = weights
        return out
