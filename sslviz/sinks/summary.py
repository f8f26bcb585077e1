"""The few per-frame columns a command's summary and status line need, kept as frames pass."""

from __future__ import annotations

import math

import numpy as np

from sslviz.engine.result import FrameBatch


class SummarySink:
    """Keeps time, azimuth and activity of every frame, and the latest estimate.

    Memory: 17 bytes a frame (about 1 kB a second of audio), and 12 more per track slot with
    ``max_sources`` > 1; ``keep_columns=False`` keeps only the count and the latest estimate,
    for sessions of unbounded length.
    """

    def __init__(self, keep_columns: bool = True) -> None:
        self.keep_columns = keep_columns
        self.n_frames = 0
        self.azimuth_deg = math.nan  # of the latest frame
        self.confidence = 0.0
        self._time_s: list[np.ndarray] = []
        self._azimuth: list[np.ndarray] = []
        self._active: list[np.ndarray] = []
        self._track_azimuth: list[np.ndarray] = []
        self._track_id: list[np.ndarray] = []

    def write(self, batch: FrameBatch) -> None:
        if not len(batch):
            return
        self.n_frames += len(batch)
        self.azimuth_deg = float(batch.azimuth_deg[-1])
        self.confidence = float(batch.confidence[-1])
        if self.keep_columns:
            self._time_s.append(batch.center_time_s)
            self._azimuth.append(batch.azimuth_deg)
            self._active.append(batch.active)
            if batch.max_sources > 1:
                self._track_azimuth.append(batch.track_azimuth_deg)
                self._track_id.append(batch.track_id)

    def close(self) -> None:
        pass

    def columns(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(time_s, azimuth_deg, active)``, each ``(n_frames,)``."""
        if not self._time_s:
            return np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool)
        return (np.concatenate(self._time_s), np.concatenate(self._azimuth),
                np.concatenate(self._active))  # fmt: skip

    def track_columns(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(track_azimuth_deg, track_id)``, each ``(n_frames, K)``; None unless K > 1."""
        if not self._track_azimuth:
            return None
        return np.concatenate(self._track_azimuth), np.concatenate(self._track_id)
