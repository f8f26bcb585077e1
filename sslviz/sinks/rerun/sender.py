"""``send_columns``, optionally held back over a few batches and sent as one chunk per entity.

Rerun writes each ``send_columns`` call as a chunk of its own (its batcher only merges
``log`` rows), and a call costs about the same whatever its length: ~0.1 ms in the native
call plus its encoding on Rerun's threads on a 2.0 GHz Xeon. A live session sends ~40
entities every 128 ms batch, mostly 8-row columns, so the count of calls, not the data, is
the cost. :class:`Sender` with ``hold`` > 1 keeps each entity's columns for ``hold``
batches and then sends their rows joined: the same rows, in fewer, larger chunks.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import Any

import pyarrow as pa
import rerun as rr

from sslviz.sinks.rerun.arrow import RawColumn, RawTime

# (entity, timeline names, component descriptors): the rows that can be joined.
_Key = tuple[str, tuple[str, ...], tuple[Any, ...]]


class Sender:
    """Sends columns to ``recording``, at once (``hold`` <= 1) or every ``hold`` batches.

    The caller marks the end of each batch with :meth:`end_batch`; :meth:`flush` sends what
    is held (the session's end, or a stalled stream: :attr:`held_since` says since when).
    ``log`` (static or not) always goes straight through.
    """

    def __init__(self, recording: rr.RecordingStream, hold: int = 1) -> None:
        self.rec = recording
        self.hold = int(hold)
        self._held: dict[_Key, list[tuple[list[pa.Array], list[pa.Array]]]] = {}
        self._batches = 0
        self.held_since: float | None = None  # time.monotonic() of the oldest held columns

    def log(self, entity: str, entity_data: Any, *, static: bool = False) -> None:
        self.rec.log(entity, entity_data, static=static)

    def send_columns(self, entity: str, indexes: Iterable[Any], columns: Iterable[Any]) -> None:
        """As ``rr.RecordingStream.send_columns`` (``indexes``: TimeColumn-like,
        ``columns``: ComponentColumn-like)."""
        if self.hold <= 1:
            self.rec.send_columns(entity, indexes, columns)
            return
        times = list(indexes)
        cols = list(columns)
        key = (
            entity,
            tuple(t.timeline_name() for t in times),
            tuple(c.component_descriptor() for c in cols),
        )
        parts = ([t.as_arrow_array() for t in times], [c.as_arrow_array() for c in cols])
        self._held.setdefault(key, []).append(parts)
        if self.held_since is None:
            self.held_since = time.monotonic()

    def end_batch(self) -> None:
        """One batch logged: every ``hold`` batches, send what is held."""
        self._batches += 1
        if self._batches >= self.hold:
            self.flush()

    def flush(self) -> None:
        """Send every held entity's rows, one call each, in the order they first came."""
        held, self._held = self._held, {}
        self._batches = 0
        self.held_since = None
        joined: dict[tuple[int, ...], pa.Array] = {}  # the batches' shared time arrays, joined once
        for (entity, timelines, descriptors), parts in held.items():
            times = [
                RawTime(name, _join([p[0][i] for p in parts], joined))
                for i, name in enumerate(timelines)
            ]
            cols = [
                RawColumn(d, _join([p[1][i] for p in parts], joined))
                for i, d in enumerate(descriptors)
            ]
            self.rec.send_columns(entity, times, cols)


def _join(arrays: list[pa.Array], cache: dict[tuple[int, ...], pa.Array]) -> pa.Array:
    """``arrays`` end to end; the same list of array objects is joined only once (they are
    alive in the held lists, so their ids are not reused meanwhile)."""
    if len(arrays) == 1:
        return arrays[0]
    key = tuple(id(a) for a in arrays)
    out = cache.get(key)
    if out is None:
        out = cache[key] = pa.concat_arrays(arrays)
    return out
