"""Coherence weighting: a bin of a mic pair counts by how coherent the two mics are there.

A point source (the talker's direct sound) is coherent across a pair: ``|E[X_i X_j*]|^2 =
E|X_i|^2 E|X_j|^2``. A diffuse field (babble and fans far away, the reverberant tail) is not:
across a 20 cm pair its coherence falls below 1/2 above about 400 Hz, to 0 at 860 Hz. So each
in-band bin of each pair is weighted by its magnitude-squared coherence, estimated from cross-
and auto-spectra averaged recursively over frames (decay ``a`` per frame; a single frame's four
overlapping sub-windows are too few looks, the coherence of two spectra from one look is 1).
The averages are carried across calls: any block split gives the same weights.

At an onset the averages still hold the frames before it (the noise, or silence), so the
coherence there describes them and not the talker: with ``onset > 0`` a bin's weight is raised
towards 1 by ``onset`` times the share of the pair's power in it that is new this frame, ``1 -
(averaged power before the frame) / (power now)``, clipped to [0, 1]. New power is the direct
sound (the precedence effect: it arrives before its reflections and the tail), the place where
a stale coherence estimate costs most.

Across a small pair (the ReSpeaker's 45 mm: up to about 3.8 kHz) a diffuse field is coherent
too, so the magnitude-squared coherence cannot tell it from the direct sound. With a diffuse
model (``diffuse`` ``(P, b)``: the coherence of a spherically isotropic field, ``sinc(2 f d /
c)``) the weight is instead the share of the bin's power that is coherent (a direct path) rather
than diffuse, from the coherent-to-diffuse power ratio (CDR) that explains the measured complex
coherence (:func:`coherent_share`), squared, so that where the model's diffuse coherence is 0
it is the magnitude-squared coherence again.
"""

from __future__ import annotations

import numpy as np

from sslviz.engine.correlation.onset import smooth_recursive
from sslviz.engine.correlation.plan import SharePlan


def mic_power(power: np.ndarray, plan: SharePlan) -> np.ndarray:
    """``(mics, U, b)`` float32 power of the spectra -> ``(F, mics, b)``, mean over each
    frame's K sub-windows."""
    n_k = plan.rows.shape[1]
    total = plan.take(power, 0, 1).copy()
    for k in range(1, n_k):
        total += plan.take(power, k, 1)
    total /= n_k
    return np.ascontiguousarray(total.transpose(1, 0, 2))


def diffuse_coherence(spacing_m: np.ndarray, freqs_hz: np.ndarray, c_m_s: float) -> np.ndarray:
    """``(P,)`` pair spacings and ``(b,)`` frequencies -> ``(P, b)`` float32 coherence of a
    spherically isotropic (diffuse) field, ``sin(k d) / (k d)``."""
    return np.sinc(2.0 * freqs_hz[None, :] * spacing_m[:, None] / c_m_s).astype(np.float32)


def coherent_share(coherence: np.ndarray, diffuse: np.ndarray) -> np.ndarray:
    """``(..., b)`` complex measured coherence and its ``(b,)``-broadcast diffuse model ->
    ``(..., b)`` coherent share of the power, ``CDR / (1 + CDR)`` in [0, 1].

    A direct sound of coherence ``e^{j phi}`` (|.| = 1) plus a diffuse field of real coherence
    ``g`` in power ratio ``CDR : 1`` measure ``G = (CDR e^{j phi} + g) / (CDR + 1)``. Whatever
    ``phi``, ``|G (CDR + 1) - g| = CDR``: a quadratic in CDR with one root >= 0 (``|G| < 1``).
    ``g = 0`` gives ``|G|``; ``G = g`` (the field's own coherence) gives 0.
    """
    power = coherence.real * coherence.real + coherence.imag * coherence.imag
    power = np.minimum(power, 1.0 - 1e-6)
    cross = diffuse * coherence.real
    # (|G|^2 - 1) c^2 + 2 (|G|^2 - g Re G) c + |G - g|^2 = 0; a < 0 <= cc, so one root >= 0.
    a = power - 1.0
    b = 2.0 * (power - cross)
    cc = np.maximum(power - 2.0 * cross + diffuse * diffuse, 0.0)
    cdr = (b + np.sqrt(np.maximum(b * b - 4.0 * a * cc, 0.0))) / (-2.0 * a)
    cdr = np.maximum(cdr, 0.0)
    return cdr / (1.0 + cdr)


def box_sum(values: np.ndarray, half: int) -> np.ndarray:
    """``(..., b)`` -> ``(..., b)``: each bin's sum over bins ``k - half .. k + half`` (those
    that exist)."""
    n_bins = values.shape[-1]
    total = np.zeros((*values.shape[:-1], n_bins + 1), dtype=values.dtype)
    np.cumsum(values, axis=-1, out=total[..., 1:])
    k = np.arange(n_bins)
    return total[..., np.minimum(k + half + 1, n_bins)] - total[..., np.maximum(k - half, 0)]


class CoherenceWeights:
    """``(F, P, b)`` cross-spectra and ``(F, mics, b)`` power -> ``(F, P, b)`` coherence in
    [0, 1], frame after frame."""

    def __init__(
        self,
        decay: float,
        first: np.ndarray,
        second: np.ndarray,
        diffuse: np.ndarray | None = None,
        smooth_bins: int = 0,
        onset: float = 0.0,
        noise_scale: float = 0.0,
    ) -> None:
        self.decay = float(decay)
        self.onset = float(onset)
        self.noise_scale = float(noise_scale)
        # Half-width of the sums over neighbouring bins the coherence is taken from (0: none).
        self.smooth_bins = int(smooth_bins)
        self.first = first  # (P,) mic i of each pair
        self.second = second  # (P,) mic j
        self.diffuse = diffuse  # (P, b) diffuse-field coherence, or None: magnitude-squared
        # How far the onset raise may go per pair and bin: 1 - g^2 (g the diffuse model's
        # coherence), so not where a diffuse tail would look coherent too (a small pair's low
        # band), where new power is no sign of a direct sound.
        self._raise_room = (
            None if diffuse is None else (1.0 - diffuse.astype(np.float32) ** 2)[None]
        )
        self.reset()

    def reset(self) -> None:
        """Forget the averaged spectra."""
        self._state: np.ndarray | None = None  # (2 P b + mics b,) float32 after the last frame

    def __call__(
        self, cross: np.ndarray, power: np.ndarray, noise: np.ndarray | None = None
    ) -> np.ndarray:
        a = self.decay
        n, n_pairs, n_bins = cross.shape
        if n == 0:
            return np.zeros(cross.shape, dtype=np.float32)
        # avg[f] = a * avg[f - 1] + (1 - a) * value[f], from the stream's first frame's value.
        # The cross-spectra as float32 (re, im) pairs beside the powers, in one recursion: half
        # the per-frame calls of two (the weights a third faster, measured). A complex times the
        # real decay is its parts times it, up to the sign of a zero, which |avg|^2 ignores.
        split = 2 * n_pairs * n_bins
        fresh = np.empty((n, split + power.shape[1] * n_bins), dtype=np.float32)
        np.multiply(
            cross, np.float32(1.0 - a), out=fresh[:, :split].view(np.complex64).reshape(cross.shape)
        )
        np.multiply(power, np.float32(1.0 - a), out=fresh[:, split:].reshape(power.shape))
        prev = self._state
        if prev is None:
            prev = np.concatenate([cross[0].view(np.float32).ravel(), power[0].ravel()])
        mean = np.empty_like(fresh)
        smooth_recursive(fresh, a, prev, mean)
        self._state = mean[n - 1].copy()
        mean_cross = mean[:, :split].view(np.complex64).reshape(cross.shape)
        mean_power = mean[:, split:].reshape(power.shape)
        new = self._new_share(power, mean_power, prev[split:]) if self.onset > 0 else None
        if noise is not None and self.noise_scale > 0:
            # Steady incoherent noise only adds to the auto-spectra: take its floor out, and
            # keep at least a thousandth of the power (a bin of noise alone: coherence ~1, its
            # SNR weight ~0).
            floor = (self.noise_scale * noise).astype(np.float32)[:, None, :]
            mean_power = np.maximum(mean_power - floor, np.float32(1e-3) * mean_power)
        if self.smooth_bins:
            # Coherence over a few neighbouring bins: the direct sound's cross-spectrum turns
            # slowly from bin to bin (by 2 pi tau / nfft, tau a few samples), a reflection's
            # cross terms by 2 pi (tau + its extra path) / nfft, so they cancel in the sum and
            # a bin where a reflection interferes counts less.
            mean_cross = box_sum(mean_cross, self.smooth_bins)
            mean_power = box_sum(mean_power, self.smooth_bins)
        both = mean_power[:, self.first] * mean_power[:, self.second]  # (F, P, b)
        if self.diffuse is not None:
            live = both > 1e-30
            norm = np.where(live, 1.0 / np.sqrt(np.where(live, both, 1.0)), 0.0)
            share = coherent_share(mean_cross * norm, self.diffuse[None])
            share *= share
            return self._raise(np.where(live, share, 0.0).astype(np.float32), new)
        coherent = mean_cross.real * mean_cross.real + mean_cross.imag * mean_cross.imag
        live = both > 1e-30
        msc = np.where(live, coherent / np.where(live, both, 1.0), 0.0)
        return self._raise(np.clip(msc, 0.0, 1.0).astype(np.float32), new)

    def _new_share(self, power: np.ndarray, mean_power: np.ndarray, prev: np.ndarray) -> np.ndarray:
        """``(F, mics, b)`` power now and averaged, ``prev`` the average before the first frame
        (flat) -> ``(F, P, b)`` share of each pair's power that is new, in [0, 1]."""
        before = np.concatenate([prev.reshape(1, *power.shape[1:]), mean_power[:-1]])
        now = power[:, self.first] + power[:, self.second]
        old = before[:, self.first] + before[:, self.second]
        fresh = 1.0 - old / np.maximum(now, 1e-30)
        return np.clip(fresh, 0.0, 1.0, out=fresh)

    def _raise(self, weights: np.ndarray, new: np.ndarray | None) -> np.ndarray:
        """``(F, P, b)`` weights raised towards 1 by ``onset * new`` (None: as they are)."""
        if new is None:
            return weights
        if self._raise_room is not None:
            new = new * self._raise_room
        return (weights + self.onset * new * (1.0 - weights)).astype(np.float32)
