"""Onset weighting (direct-path emphasis): a bin counts in proportion to how much of its power
is new, ``1 - alpha * (recent power) / (power now)``.

Reverberation is old power, so this keeps the direct sound at onsets and drops the tails, where
the diffuse field's zero-lag coherence pulls the delays towards 0. The recent power is the only
state of the correlator, carried across calls.
"""

from __future__ import annotations

import numpy as np

from sslviz.engine.correlation.plan import SharePlan


def band_power(band: np.ndarray) -> np.ndarray:
    """``(mics, U, b)`` complex64 spectra (or conjugates), last axis contiguous -> ``(mics, U,
    b)`` float32 power ``re * re + im * im``."""
    values = band.view(np.float32)
    squares = values * values  # re^2, im^2 interleaved
    # (re^2 + i im^2) * (1 - i) has real part re^2 + im^2, rounded once whether or not the
    # multiply is fused (the products by 1 are exact): the float32 re * re + im * im, in
    # one contiguous pass instead of two strided ones.
    mixed = squares.view(np.complex64) * np.complex64(1 - 1j)
    return mixed.real


def mean_power(band_power: np.ndarray, plan: SharePlan) -> np.ndarray:
    """``(mics, U, b)`` float32 power (:func:`band_power`) -> ``(F, b)`` float64 power, mean
    over mics and the K sub-windows of each frame."""
    power = band_power.astype(np.float64)  # (mics, U, b), C-contiguous
    n_mics, n_k = band_power.shape[0], plan.rows.shape[1]
    # Summed mic by mic, sub-window by sub-window: np.sum's order over (mics, K). einsum
    # keeps that order when the mic axis has the largest stride and k its own (k_step > 0).
    terms = plan.subwindows(power, 1) if plan.k_step else None  # (mics, K, F, b)
    if terms is not None:
        total = np.einsum("mkfb->fb", terms)
    else:
        total = plan.take(power[0], 0).copy()
        for m in range(n_mics):
            for k in range(1 if m == 0 else 0, n_k):
                total += plan.take(power[m], k)
    total /= n_mics * n_k
    return total


def smooth_recursive(fresh: np.ndarray, decay: float, prev: np.ndarray, out: np.ndarray) -> None:
    """``out[f] = decay * out[f - 1] + fresh[f]`` over the ``(F, b)`` rows, ``out[-1]`` being
    ``prev`` ``(b,)``. A loop over frames, each a vector over bins: the same products and sums
    as scipy.signal.lfilter([1], [1, -decay], ...), without importing scipy.signal (half a
    second at every start). ``decay`` is cast to the rows' dtype once, not at every frame, and
    the rows are iterated rather than indexed (a quarter less time per frame, measured)."""
    scale = out.dtype.type(decay)
    last = prev
    for row, new in zip(out, fresh, strict=False):
        np.multiply(last, scale, out=row)
        np.add(row, new, out=row)
        last = row


class OnsetWeights:
    """``(F, b)`` power per frame -> ``(F, b)`` onset weights in [0, 1], frame after frame."""

    def __init__(self, alpha: float, decay: float) -> None:
        self.alpha = alpha
        self.decay = decay
        self.reset()

    def reset(self) -> None:
        """Forget the recent power."""
        self._recent: np.ndarray | None = None

    def __call__(self, power: np.ndarray) -> np.ndarray:
        """``(F, band bins)`` float64 mean power -> ``(F, band bins)`` float32 onset weights."""
        if not power.shape[1]:
            return np.zeros(power.shape, dtype=np.float32)  # an empty band: nothing to weigh
        a = self.decay
        prev = np.zeros(power.shape[1]) if self._recent is None else self._recent
        # smoothed[f] = a * smoothed[f - 1] + (1 - a) * power[f], its state carried over between
        # calls (the same arithmetic whatever the split); recent[f] is smoothed[f - 1], the
        # power before frame f.
        fresh = power * (1.0 - a)
        n = power.shape[0]
        recent = np.empty_like(power)
        if n:
            recent[0] = prev
            smooth_recursive(fresh[: n - 1], a, prev, recent[1:])
            self._recent = recent[n - 1] * a + fresh[n - 1]
        # A bin with no power now has no onset (weight 0, never 0/0).
        # 1 - alpha * recent / max(power, 1e-30), in that order, in place.
        recent *= self.alpha
        recent /= np.maximum(power, 1e-30)
        weight = np.subtract(1.0, recent, out=recent)
        return np.clip(weight, 0.0, 1.0, out=weight).astype(np.float32)
