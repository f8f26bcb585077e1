"""``--tracks-csv``: one row per frame and track.

Columns: ``time_s`` (frame centre), ``frame``, ``track_id`` (stable over the run, from 0),
``azimuth_deg`` (in (-180, 180]), ``confidence`` (in [0, 1]) and ``state`` (``active`` or
``coasting``, :class:`~sslviz.engine.result.TrackState`). Rows run frame by frame, and within
a frame by slot (the strongest track first); a frame without a track has no row. Written as
:class:`~sslviz.sinks.csv.CsvSink` writes (a column at a time, to a temporary file renamed
onto the path at the end).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sslviz.engine.result import FrameBatch, state_labels
from sslviz.sinks.csv import LINE_END, CsvSink, _azimuth_column, _column

HEADER = ("time_s", "frame", "track_id", "azimuth_deg", "confidence", "state")


class TracksCsvSink(CsvSink):
    """Writes ``path`` as frames arrive; closing, aborting and errors as :class:`CsvSink`."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._truth = None
        self._open(HEADER)

    def write(self, batch: FrameBatch) -> None:
        if self._file is None or not len(batch):
            return
        text = format_track_rows(batch)
        if text:
            self._put(text)


def format_track_rows(batch: FrameBatch) -> str:
    """The tracks CSV lines of ``batch`` (``\\r\\n`` after each); ``""`` if it has no track."""
    frame, slot = np.nonzero(batch.track_id >= 0)  # row-major: by frame, then slot
    if not frame.size:
        return ""
    states = state_labels(batch.track_state[frame, slot]).tolist()
    columns = [
        _column("%.6f", batch.center_time_s[frame]),
        _column("%d", batch.frame_index[frame]),
        _column("%d", batch.track_id[frame, slot].astype(np.int64)),
        _azimuth_column(batch.track_azimuth_deg[frame, slot]),
        _column("%.4f", batch.track_confidence[frame, slot]),
        states,
    ]
    return LINE_END.join(map(",".join, zip(*columns, strict=True))) + LINE_END
