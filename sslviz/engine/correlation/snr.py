"""SNR weighting: a bin counts by how far its power stands above that bin's noise floor.

PHAT gives every bin the same weight, so in diffuse noise the bins where noise dominates steer
the correlation as much as those where the talker does. Here each bin of each frame gets a weight
from its SNR: ``S / (S + N)`` (``"wiener"``) or ``S / N > threshold`` (``"mask"``), with ``P`` the
frame's mean power in the bin (over mics and sub-windows), ``N`` the bin's noise floor and
``S = max(P - N, 0)``. ``N`` is minimum statistics per bin, as the activity gate's level floor
is per frame: the lowest smoothed power over the past ``window_frames`` frames, times
:data:`FLOOR_BIAS` (the minimum of a noisy power lies below its mean), raised by ``floor_db``.
The smoothing state and the window's history are carried across calls: any block split gives
the same weights.
"""

from __future__ import annotations

import numpy as np

from sslviz.engine.correlation.onset import smooth_recursive
from sslviz.engine.sliding import sliding_min

# Recursive smoothing of each bin's power before its minimum is taken, per frame (about 6
# frames, 100 ms: speech pauses are longer, so the minimum still reaches the noise).
SMOOTHING = 0.7
# Mean over min of the smoothed power of stationary noise, over a 94-frame window (1.5 s), in
# the default framing (3 mics, 4 sub-windows of 256 samples, hop 256): 1.49-1.66 for white
# noise independent across mics, 1.9-2.2 for noise 90 % coherent across them (30 s of each).
# The lower one: a floor too low only lets some noise through, as PHAT does anyway.
FLOOR_BIAS = 1.55


def track_quantile(
    level_db: np.ndarray, quantile: float, step_db: float, prev: np.ndarray, out: np.ndarray
) -> None:
    """``(F, b)`` levels, dB -> ``out`` ``(F, b)``: each bin's running ``quantile``, from ``prev``
    ``(b,)``. Each frame the estimate rises by ``quantile * step_db`` where the level is above
    it and falls by ``(1 - quantile) * step_db`` where it is not, so it settles where a share
    ``quantile`` of the levels lies below it (stochastic approximation of the quantile)."""
    up, down = quantile * step_db, (1.0 - quantile) * step_db
    # Each frame's steps taken from (-down, up) with the comparison as 0/1 indices, rows iterated
    # rather than indexed: a fifth less time than np.where(above, up, -down), measured.
    steps = np.array([-down, up])
    last = prev
    for level, row in zip(level_db, out, strict=False):
        np.add(last, steps.take((level > last).view(np.uint8)), out=row)
        last = row


class SnrWeights:
    """``(F, b)`` power per frame -> ``(F, b)`` SNR weights in [0, 1], frame after frame."""

    def __init__(
        self,
        kind: str,
        mask_db: float,
        window_frames: int,
        floor_db: float = 0.0,
        knee_db: float = 0.0,
        quantile: float = 0.0,
        quantile_step_db: float = 0.5,
    ) -> None:
        if kind not in ("wiener", "mask"):
            raise ValueError(f"SNR weighting {kind!r}")
        self.kind = kind
        self.mask_ratio = 10.0 ** (mask_db / 10.0)  # S / N above this: weight 1
        # Wiener weight S / (S + knee N): the SNR at which a bin weighs 1/2 (0 dB: S / (S + N)).
        self.knee = 10.0 ** (knee_db / 10.0)
        self.window = max(int(window_frames), 1)
        # Over-subtraction: the floor raised by floor_db, so that noise a little above its
        # mean (babble, a TV) still weighs little.
        self.bias = FLOOR_BIAS * 10.0 ** (floor_db / 10.0)
        # quantile > 0: the floor is that running quantile of each bin's smoothed level
        # instead of the window's minimum (a TV or babble, loud most of the time, is then
        # noise), raised by floor_db; no bias, the quantile of a steady noise is near its mean.
        self.quantile = float(quantile)
        self.quantile_step_db = float(quantile_step_db)
        self.raise_db = float(floor_db)
        self.reset()

    def reset(self) -> None:
        """Forget the smoothed power and the window's history."""
        self._smoothed: np.ndarray | None = None  # (b,) after the last frame
        self._history = np.zeros((0, 0))  # (<= window - 1, b) smoothed power of the last frames
        self._level_db: np.ndarray | None = None  # (b,) running quantile after the last frame
        self.last_floor: np.ndarray | None = None  # (F, b) noise floor of the last call

    def floor(self, power: np.ndarray) -> np.ndarray:
        """``(F, b)`` float64 power -> ``(F, b)`` noise floor ``N``; advances the state."""
        n, n_bins = power.shape
        smoothed = np.empty_like(power)
        if n:
            # smoothed[f] = a * smoothed[f - 1] + (1 - a) * power[f], from power[0] at the
            # stream's first frame (not from 0, which would hold the floor at 0 a whole window).
            prev = power[0] if self._smoothed is None else self._smoothed
            smooth_recursive(power * (1.0 - SMOOTHING), SMOOTHING, prev, smoothed)
            self._smoothed = smoothed[n - 1].copy()
        if self.quantile > 0:
            return self._quantile_floor(smoothed)
        history = self._history if self._history.shape[1] == n_bins else np.zeros((0, n_bins))
        low = sliding_min(history, smoothed, self.window)
        keep = self.window - 1
        self._history = np.concatenate([history, smoothed])[max(history.shape[0] + n - keep, 0) :]
        return low * self.bias

    def _quantile_floor(self, smoothed: np.ndarray) -> np.ndarray:
        """``(F, b)`` smoothed power -> ``(F, b)`` floor: the running quantile, raised."""
        level_db = 10.0 * np.log10(np.maximum(smoothed, 1e-30))
        out = np.empty_like(level_db)
        if level_db.shape[0]:
            prev = level_db[0] if self._level_db is None else self._level_db
            track_quantile(level_db, self.quantile, self.quantile_step_db, prev, out)
            self._level_db = out[-1].copy()
        return 10.0 ** ((out + self.raise_db) / 10.0)

    def __call__(self, power: np.ndarray) -> np.ndarray:
        """``(F, b)`` float64 mean power -> ``(F, b)`` float32 weights (0 where P is 0)."""
        if not power.shape[1]:
            return np.zeros(power.shape, dtype=np.float32)
        noise = self.floor(power)
        self.last_floor = noise  # (F, b): the coherence weights may read it
        if self.kind == "wiener" and self.knee != 1.0:
            # S / (S + knee N) with S = max(P - N, 0): above the knee a bin's weight grows
            # slowly, below it in proportion to its SNR.
            signal = np.maximum(power - noise, 0.0)
            weight = signal / np.maximum(signal + self.knee * noise, 1e-30)
            weight[power <= 0] = 0.0
        elif self.kind == "wiener":
            # S / (S + N) = (P - N) / P where P > N, else 0.
            weight = 1.0 - noise / np.maximum(power, 1e-30)
            np.clip(weight, 0.0, 1.0, out=weight)
            weight[power <= 0] = 0.0  # no power, no signal (never 0 / 0)
        else:
            # S / N > ratio, i.e. P > N (1 + ratio); silence (P = 0) never passes.
            weight = (power > noise * (1.0 + self.mask_ratio)) & (power > 0)
        return weight.astype(np.float32)
