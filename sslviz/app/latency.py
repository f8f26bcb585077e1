"""Live latency: when each frame's last input sample arrived, and how long ago that was."""

from __future__ import annotations

import collections

import numpy as np

RECENT_BLOCKS = 512  # arrivals kept: seconds of audio, far more than a batch waits


class ArrivalLog:
    """``(end sample, arrival time)`` of recent input blocks, to date engine frames.

    ``input_rate_hz``: the device's rate; ``engine_rate_hz`` and ``frame_samples``: the
    engine's, in which frames count their centre samples.
    """

    def __init__(self, input_rate_hz: int, engine_rate_hz: int, frame_samples: int) -> None:
        self.rate = int(input_rate_hz)
        self.fs = int(engine_rate_hz)
        self.half_frame = int(frame_samples) // 2
        self._blocks: collections.deque[tuple[int, float]] = collections.deque(maxlen=RECENT_BLOCKS)

    def add(self, end_sample: int, arrival_s: float) -> None:
        """A block ending at input sample ``end_sample`` (exclusive) arrived at ``arrival_s``."""
        self._blocks.append((end_sample, arrival_s))

    def latency_ms(self, center_sample: np.ndarray, now_s: float) -> np.ndarray:
        """``(F,)`` ms from the arrival of the block holding each frame's last sample to
        ``now_s``; ``center_sample`` ``(F,)`` at the engine rate."""
        n = len(self._blocks)
        ends = np.fromiter((b[0] for b in self._blocks), dtype=np.int64, count=n)
        arrivals = np.fromiter((b[1] for b in self._blocks), dtype=np.float64, count=n)
        last_engine = np.asarray(center_sample, dtype=np.int64) + self.half_frame
        # Input samples needed: ceil(last_engine * rate / fs) (the resampler's sub-millisecond
        # look-ahead is left out; it can only make a frame wait for the next block).
        need = -((-last_engine * self.rate) // self.fs)
        k = np.clip(np.searchsorted(ends, need, side="left"), 0, n - 1)
        return (now_s - arrivals[k]) * 1000.0
