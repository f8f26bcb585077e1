"""Tracks of a multi-source run (``--sources`` > 1): per track id an arrow on the polar view
and a series on the azimuth plots, each in its own colour and labelled ``track N``; births,
deaths and id switches as lines of a text log on the timeline.

An id switch here is what the tracks alone can tell: a track born within ``SWITCH_DEG`` of
where another died less than ``SWITCH_S`` before (likely the same source under a new id).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import rerun as rr

from sslviz.engine.result import FrameBatch
from sslviz.sinks.rerun.arrow import LazyTime, arrows_column, scalars_column, time_columns
from sslviz.sinks.rerun.paths import Paths
from sslviz.sinks.rerun.sender import Sender
from sslviz.sinks.rerun.style import track_color

SWITCH_DEG = 25.0
SWITCH_S = 1.5


@dataclass
class _Alive:
    azimuth_deg: float
    frame: int


@dataclass
class TrackLogger:
    """Logs the track slots of batches below ``paths`` (arrows ``length`` m long)."""

    rec: Sender
    paths: Paths
    length: float
    radius: float
    _styled: set[int] = field(default_factory=set)
    _alive: dict[int, _Alive] = field(default_factory=dict)  # at the end of the last batch
    _deaths: list[tuple[float, int, float]] = field(default_factory=list)  # (time_s, id, az)

    def log(self, batch: FrameBatch, times: list[LazyTime], ns: np.ndarray) -> None:
        ids, az = batch.track_id, batch.track_azimuth_deg
        present = {int(i) for i in np.unique(ids[ids >= 0])}
        texts: list[tuple[int, str, str]] = []  # (row, level, text)
        for tid in sorted(present | set(self._alive)):
            self._style(tid)
            mine = ids == tid
            rows = mine.any(axis=1)
            track_az = np.where(mine, az, 0.0).sum(axis=1)
            rad = np.deg2rad(track_az[rows])
            vec = np.stack([np.cos(rad), np.sin(rad)], axis=1) * self.length
            self.rec.send_columns(
                self.paths.polar_track(tid),
                times,
                arrows_column(vec, rows),
            )
            if rows.any():
                self.rec.send_columns(
                    self.paths.azimuth_track(tid),
                    time_columns(batch.frame_index[rows], ns[rows]),
                    scalars_column(track_az[rows]),
                )
            texts += self._births_deaths(batch, tid, rows, track_az)
        if texts:
            texts.sort()
            at = np.array([r for r, _, _ in texts])
            self.rec.send_columns(
                self.paths.track_events,
                time_columns(batch.frame_index[at], ns[at]),
                rr.TextLog.columns(text=[t for _, _, t in texts], level=[lv for _, lv, _ in texts]),
            )

    def _births_deaths(
        self, batch: FrameBatch, tid: int, rows: np.ndarray, track_az: np.ndarray
    ) -> list[tuple[int, str, str]]:
        out: list[tuple[int, str, str]] = []
        where = np.flatnonzero(rows)
        time_s = batch.center_time_s
        if tid not in self._alive and where.size:
            first = int(where[0])
            a, t = float(track_az[first]), float(time_s[first])
            out.append((first, "INFO", f"track {tid} born at {a:.0f}°"))
            for t_dead, old, a_dead in self._deaths:
                near = abs((a - a_dead + 180.0) % 360.0 - 180.0) <= SWITCH_DEG
                if old != tid and near and 0 <= t - t_dead <= SWITCH_S:
                    out.append((first, "WARN", f"id switch: track {tid} takes over from {old}"))
        end = len(rows)
        if where.size and int(where[-1]) == end - 1:
            self._alive[tid] = _Alive(float(track_az[-1]), int(batch.frame_index[-1]))
            return out
        # Gone: the first frame after its last one in this batch (or frame 0 if absent).
        gone = int(where[-1]) + 1 if where.size else 0
        a_last = float(track_az[gone - 1]) if where.size else self._alive[tid].azimuth_deg
        out.append((gone, "INFO", f"track {tid} ended at {a_last:.0f}°"))
        self._deaths = [d for d in self._deaths if time_s[gone] - d[0] <= SWITCH_S]
        self._deaths.append((float(time_s[gone]), tid, a_last))
        self._alive.pop(tid, None)
        return out

    def _style(self, tid: int) -> None:
        if tid in self._styled:
            return
        self._styled.add(tid)
        color = [track_color(tid)]
        label = f"track {tid}"
        self.rec.log(
            self.paths.polar_track(tid),
            rr.Arrows2D.from_fields(
                colors=color, radii=0.04 * self.radius, labels=[label], show_labels=True
            ),
            static=True,
        )
        self.rec.log(
            self.paths.azimuth_track(tid),
            rr.SeriesLines(colors=color, names=label, widths=2.0),
            static=True,
        )
