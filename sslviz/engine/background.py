"""Spatial background of L(theta): a slow per-azimuth floor of the tracker's evidence.

The spatial analogue of the per-bin noise floor. A source that is there all the time (a fan,
a TV, an air vent) keeps its direction's L(theta) up through the talker's pauses, while a
talker's direction falls back in every pause: so the floor of each azimuth's L(theta) over
a few seconds (minimum statistics, as the activity gate's level floor) is the steady part,
and what rises above it is new. The tracker reads L(theta) minus ``scale`` times that floor.

L(theta) is first averaged over sub-blocks of ``sub_frames`` frames (a single frame's L is
noisy and would drag every minimum down), and the floor of a frame is the minimum over the
last ``n_sub`` completed sub-blocks, clipped at 0 (a direction that correlates negatively is
not a background source). Before the first sub-block is complete the floor is 0. Causal and
exact for any split of the stream into blocks. Shapes: F frames, A azimuths.
"""

from __future__ import annotations

import numpy as np


class SpatialFloor:
    """Per-azimuth minimum over the last ``n_sub`` sub-block means of ``(F, A)`` L(theta)."""

    def __init__(self, n_azimuths: int, sub_frames: int, n_sub: int) -> None:
        self.n_azimuths = n_azimuths
        self.sub_frames = max(int(sub_frames), 1)
        self.n_sub = max(int(n_sub), 1)
        self.reset()

    def reset(self) -> None:
        self._means = np.full((self.n_sub, self.n_azimuths), np.inf)  # ring of sub-block means
        self._next = 0  # ring slot the next completed sub-block goes to
        self._partial = np.zeros(self.n_azimuths)  # sum over the current sub-block so far
        self._count = 0  # frames in it
        self._floor = np.zeros(self.n_azimuths)  # floor of the frames in the current sub-block

    def process(self, loc: np.ndarray) -> np.ndarray:
        """``(F, A)`` L(theta) of consecutive frames -> ``(F, A)`` floor each is read against."""
        n_frames = loc.shape[0]
        out = np.empty_like(loc)
        f = 0
        while f < n_frames:
            take = min(self.sub_frames - self._count, n_frames - f)
            out[f : f + take] = self._floor
            # A running sum (np.cumsum is sequential): the same rounding for any block split.
            self._partial = np.cumsum(np.vstack([self._partial, loc[f : f + take]]), axis=0)[-1]
            self._count += take
            f += take
            if self._count == self.sub_frames:
                self._means[self._next] = self._partial / self.sub_frames
                self._next = (self._next + 1) % self.n_sub
                self._partial = np.zeros(self.n_azimuths)
                self._count = 0
                self._floor = np.maximum(self._means.min(axis=0), 0.0)
        return out
