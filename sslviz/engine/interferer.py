"""Loudness by direction: a frame is as loud as the loudest recent frame from its direction.

The tracker follows the dominant source, the talker: intermittent and louder. An interferer
that plays on through the talker's pauses (a TV 0-10 dB below the talker) fills those pauses
with frames quieter than the talker's, and one frame's level tells little (the talker's soft
phonemes are as quiet as the TV's loud ones). A direction's loudest frame tells more: every
frame from the talker's direction shares the talker's loud moments, and no frame from the TV's
direction is ever louder than the TV. So a frame's direction level is the loudest level among
it and the frames of the last ``window`` whose L(theta) peaked within ``width`` of its own
peak, and its factor is ``clip(1 - (top - direction level - free_db) / ramp_db, min_weight,
1)``, ``top`` the loudest frame of the last ``level_window`` (the loudness weight's peak). A
talker's soft frames keep their weight; a TV's frames, from a direction never as loud as the
talker, lose it. Causal, the same for any split of the stream. Shapes: F frames, A azimuths.
"""

from __future__ import annotations

import numpy as np

from sslviz.engine.activity import SILENCE_DB
from sslviz.engine.sliding import running_extreme


class DirectionLoudness:
    """``(F, A)`` L(theta), levels and activity -> ``(F,)`` tracker weight factors."""

    def __init__(
        self,
        n_azimuths: int,
        level_window: int,
        window: int,
        width_bins: int,
        free_db: float,
        ramp_db: float,
        min_weight: float = 0.0,
    ) -> None:
        self.n_azimuths = n_azimuths
        self.level_window = max(int(level_window), 1)
        self.window = max(int(window), 1)
        self.width_bins = int(width_bins)
        self.free_db = free_db
        self.ramp_db = max(ramp_db, 1e-9)
        self.min_weight = min_weight
        # (A, A) bool: bins within width_bins of each other on the circle (one gather per
        # frame pair instead of a distance computed each time).
        bins = np.arange(n_azimuths)
        gap = np.abs(bins[:, None] - bins[None, :])
        self._near = np.minimum(gap, n_azimuths - gap) <= self.width_bins
        self.reset()

    def reset(self) -> None:
        self._levels = np.zeros(0)
        # The last `window` frames: their L(theta) peak bins and levels (inactive: silence).
        self._peaks = np.zeros(0, dtype=np.int64)
        self._heard = np.zeros(0)

    def direction_level_db(
        self, loc: np.ndarray, level_db: np.ndarray, active: np.ndarray
    ) -> np.ndarray:
        """``(F,)`` direction level of each frame (advances the state)."""
        n_frames, w = loc.shape[0], self.window
        peaks = np.argmax(loc, axis=1)
        heard = np.where(active, level_db, SILENCE_DB)
        all_peaks = np.concatenate([self._peaks, peaks])
        all_heard = np.concatenate([self._heard, heard])
        n_hist = self._peaks.size
        # (F, w): the w frames before frame f (fewer at the stream's start).
        # Frames before the stream's start are padded as silent (they lend no level).
        pad = max(w - n_hist, 0)
        if pad:
            all_peaks = np.concatenate([np.zeros(pad, dtype=np.int64), all_peaks])
            all_heard = np.concatenate([np.full(pad, SILENCE_DB), all_heard])
        start = all_peaks.size - n_frames - w  # frame f's window: [start + f, start + f + w)
        idx = np.arange(n_frames)[:, None] + start + np.arange(w)[None, :]
        near = self._near[peaks[:, None], all_peaks[idx]]
        past = np.max(np.where(near, all_heard[idx], SILENCE_DB), axis=1)
        self._peaks = all_peaks[-w:].copy()
        self._heard = all_heard[-w:].copy()
        return np.maximum(heard, past)

    def process(
        self, loc: np.ndarray, level_db: np.ndarray, active: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(F, A)`` L(theta), ``(F,)`` levels (dB) and ``(F,)`` bool active -> ``(F,)``
        factors in [min_weight, 1] and ``(F,)`` direction levels, dB."""
        if not loc.shape[0]:
            return np.ones(0), np.zeros(0)
        level_db = np.asarray(level_db, dtype=np.float64)
        top, self._levels = running_extreme(self._levels, level_db, self.level_window, np.maximum)
        direction_db = self.direction_level_db(loc, level_db, active)
        below = top - direction_db - self.free_db
        return np.clip(1.0 - below / self.ramp_db, self.min_weight, 1.0), direction_db
