"""Plain weighting, eq. 5: ``sum x_i(t) x_j(t - tau) / sqrt(sum x_i^2 sum x_j^2)`` per
sub-window, its cross-spectrum normalized by the sub-windows' energies, then inverted.

With onset weights the normalized cross-spectrum is weighted bin by bin, not renormalized: a
frame that is mostly reverberant tail gives less evidence.
"""

from __future__ import annotations

import numpy as np
import scipy.fft

from sslviz.engine.correlation.interpolation import LagReadout
from sslviz.engine.correlation.plan import SharePlan
from sslviz.engine.correlation.spectra import PairProducts, SubwindowSpectra


def plain_average(
    padded: np.ndarray,
    cross: np.ndarray,
    plan: SharePlan,
    onset: np.ndarray | None,
    spectra: SubwindowSpectra,
    pairs: PairProducts,
    readout: LagReadout,
) -> np.ndarray:
    """Mean over the K sub-windows of the normalized cross-spectra -> ``(F, P, 1, D)``.

    ``padded`` ``(mics, U, nfft)`` sub-windows, ``cross`` ``(P, U, band bins)`` their
    cross-spectra, ``onset`` ``(F, band bins)`` weights or None.
    """
    n_frames, n_k = plan.rows.shape
    n_pairs = pairs.n_pairs
    sub = padded[..., : spectra.n_sub]
    cross_re = cross.view(np.float32)  # (P, U, 2 (hi - lo)): re, im interleaved
    # Normalize each sub-window (eq. 5) and average them in one pass over the spectra.
    energy = np.einsum("mun,mun->mu", sub, sub)  # (mics, U)
    norm = np.sqrt(energy[pairs.first] * energy[pairs.second])
    # Silent sub-windows have no correlation at all: 0, not 0/0.
    inv = (np.where(norm > 0, 1.0 / np.where(norm > 0, norm, 1.0), 0.0) / n_k).astype(
        np.float32
    )  # (P, U)
    # Scaling re and im by a real factor is exactly the complex product by (factor + 0j).
    # einsum sums over k in order, a product then an add each, as a loop over k would.
    cross_k, inv_k = plan.subwindows(cross_re, 1), plan.subwindows(inv, 1)
    if cross_k is not None and inv_k is not None:
        mean = np.einsum("pkfb,pkf->fpb", cross_k, inv_k)  # (F, P, 2 (hi - lo))
    else:
        mean = (plan.take(cross_re, 0, 1) * plan.take(inv, 0, 1)[..., None]).transpose(1, 0, 2)
        for k in range(1, n_k):
            term = plan.take(cross_re, k, 1) * plan.take(inv, k, 1)[..., None]
            mean += term.transpose(1, 0, 2)
    rows = spectra.rows(n_frames * n_pairs)
    lo, hi = spectra.lo, spectra.hi
    target = rows.view(np.float32).reshape(n_frames, n_pairs, -1)[..., 2 * lo : 2 * hi]
    if onset is not None:
        # (In the band, onset * band is onset itself.)
        np.multiply(mean, np.repeat(onset, 2, axis=1)[:, None, :], out=target)
    else:
        target[...] = mean
    inverse = scipy.fft.irfft(rows, axis=-1, n=spectra.nfft)  # (F * P, nfft)
    return readout.finish(inverse, (n_frames, n_pairs, 1), 1.0)


def plain_product(
    padded: np.ndarray,
    cross: np.ndarray,
    plan: SharePlan,
    onset: np.ndarray | None,
    spectra: SubwindowSpectra,
    pairs: PairProducts,
    readout: LagReadout,
) -> np.ndarray:
    """Each sub-window's normalized correlation -> ``(F, P, K, D)``. Arguments as
    :func:`plain_average`."""
    n_frames, n_k = plan.rows.shape
    n_pairs = pairs.n_pairs
    cross_re = cross.view(np.float32)  # (P, U, 2 (hi - lo)): re, im interleaved
    # np.sum(sub * sub): squares of whole padded rows (the zeros too: one contiguous pass),
    # then the same pairwise sum over each row's n_sub samples.
    energy = np.add.reduce((padded * padded)[..., : spectra.n_sub], axis=-1)  # (mics, U)
    norm = np.sqrt(energy[pairs.first] * energy[pairs.second])
    # Silent sub-windows have no correlation at all: 0, not 0/0. numpy divides a complex
    # by (norm + 0j) as re * (1 / norm), im * (1 / norm); so does this (einsum: one
    # product per element, with less overhead per row than a broadcast multiply).
    recip = np.float32(1.0) / np.where(norm > 0, norm, np.inf)  # (P, U)
    cross = np.einsum("pub,pu->pub", cross_re, recip).view(np.complex64)
    if onset is not None:
        # Onset weights differ per frame: each frame's sub-windows are weighted apart.
        rows = spectra.rows(n_frames * n_pairs * n_k)
        target = rows.reshape(n_frames, n_pairs, n_k, -1)[..., spectra.lo : spectra.hi]
        for k in range(n_k):
            cross_k = plan.take(cross, k, 1).transpose(1, 0, 2)  # (F, P, hi - lo)
            np.multiply(cross_k, onset[:, None, :], out=target[:, :, k])
        inverse = scipy.fft.irfft(rows, axis=-1, n=spectra.nfft)
        return readout.finish(inverse, (n_frames, n_pairs, n_k), 1.0)
    # Every frame's sub-window k is an inverse FFT shared by its other occurrences.
    if spectra.band_limited:
        rows = spectra.rows(n_pairs * plan.n_rows)
        rows.reshape(n_pairs, plan.n_rows, -1)[..., spectra.lo : spectra.hi] = cross
    else:
        rows = cross.reshape(n_pairs * plan.n_rows, -1)
    inverse = scipy.fft.irfft(rows, axis=-1, n=spectra.nfft)  # (P * U, nfft)
    lags = readout.coarse(inverse).reshape(n_pairs, plan.n_rows, -1)
    if readout.upsample == 1:
        np.clip(lags, -1.0, 1.0, out=lags)  # before the float64 copy: same values
        # numpy sums over K (the likelihood, the engine's mean) in order, unless K is the
        # innermost axis and K >= 8 (pairwise then). The direct gather gave lag-major
        # memory, K innermost; keep it when it matters, else C order (faster sums).
        if n_k >= 8:
            shape = (readout.n_states, n_frames, n_pairs, n_k)
            corr = np.empty(shape).transpose(1, 2, 3, 0)
        else:
            corr = np.empty((n_frames, n_pairs, n_k, readout.n_states))
        for k in range(n_k):
            corr[:, :, k] = plan.take(lags, k, 1).transpose(1, 0, 2)
        return corr
    coarse = np.empty((n_frames, n_pairs, n_k, lags.shape[-1]))
    for k in range(n_k):
        coarse[:, :, k] = plan.take(lags, k, 1).transpose(1, 0, 2)
    return np.clip(readout.interpolate(coarse), -1.0, 1.0)
