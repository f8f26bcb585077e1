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

from collections.abc import Callable

import numpy as np

from sslviz.engine.sliding import sliding_min


class SpatialFloor:
    """Per-azimuth minimum over the last ``n_sub`` sub-block means of ``(F, A)`` L(theta)."""

    def __init__(self, n_azimuths: int, sub_frames: int, n_sub: int) -> None:
        self.n_azimuths = n_azimuths
        self.sub_frames = max(int(sub_frames), 1)
        self.n_sub = max(int(n_sub), 1)
        self.reset()

    def reset(self) -> None:
        # The last n_sub - 1 completed sub-block means (inf before there are that many), the
        # frames of the sub-block under way, and the floor its frames are read against.
        self._means = np.full((self.n_sub - 1, self.n_azimuths), np.inf)
        self._pending = np.zeros((0, self.n_azimuths))
        self._floor = np.zeros(self.n_azimuths)

    def process(self, loc: np.ndarray) -> np.ndarray:
        """``(F, A)`` L(theta) of consecutive frames -> ``(F, A)`` floor each is read against."""

        def fill(rows: np.ndarray, level: np.ndarray, out: np.ndarray) -> None:
            out[...] = level

        return self._apply(loc, fill)

    def remove(self, loc: np.ndarray, scale: float) -> np.ndarray:
        """``(F, A)`` L(theta) minus ``scale`` times :meth:`process`'s floor (a new array)."""

        def subtract(rows: np.ndarray, level: np.ndarray, out: np.ndarray) -> None:
            np.subtract(rows, scale * level, out=out)

        return self._apply(loc, subtract)

    def _apply(
        self, loc: np.ndarray, op: Callable[[np.ndarray, np.ndarray, np.ndarray], None]
    ) -> np.ndarray:
        """Advance over ``loc``; ``op(frames, floor, out)`` writes the result of each run of
        frames read against one floor (no (F, A) floor array is made: this runs on every chunk)."""
        n_frames, n_az, sub = loc.shape[0], self.n_azimuths, self.sub_frames
        n_pending = self._pending.shape[0]
        out = np.empty_like(loc)
        if n_pending + n_frames < sub:  # no sub-block completes
            op(loc, self._floor, out)
            self._pending = np.concatenate([self._pending, loc])
            return out
        head = sub - n_pending  # frames that complete the sub-block under way
        n_more = (n_frames - head) // sub
        body_end = head + n_more * sub
        # Each sub-block's mean from its own frames, added one frame after the other: the same
        # rounding for any split of the stream and any memory layout of ``loc`` (np.sum picks
        # pairwise or sequential addition by layout).
        first = np.concatenate([self._pending, loc[:head]]).reshape(1, sub, n_az)
        body = loc[head:body_end].reshape(n_more, sub, n_az)
        means = np.empty((1 + n_more, n_az))  # (n_done, A)
        for blocks, total in ((first, means[:1]), (body, means[1:])):
            total[...] = blocks[:, 0]
            for j in range(1, sub):
                total += blocks[:, j]
        means /= sub
        # Floor after each completed sub-block: the minimum over it and the n_sub - 1 before.
        floors = np.maximum(sliding_min(self._means, means, self.n_sub), 0.0)  # (n_done, A)
        history = np.concatenate([self._means, means])  # (n_sub - 1 + n_done, A)
        # The head is read against the floor from before; body sub-block k against the floor
        # after the sub-block before it; the tail (the next sub-block's start) the newest.
        op(loc[:head], self._floor, out[:head])
        op(body, floors[:n_more, None, :], out[head:body_end].reshape(n_more, sub, n_az))
        op(loc[body_end:], floors[-1], out[body_end:])
        self._means = history[history.shape[0] - (self.n_sub - 1) :].copy()
        self._pending = loc[body_end:].copy()
        self._floor = floors[-1].copy()
        return out
