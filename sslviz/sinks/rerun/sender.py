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

from sslviz.sinks.rerun.arrow import Lazy, LazyColumn, RawColumn, RawTime


class Sender:
    """Sends columns to ``recording``, at once (``hold`` <= 1) or every ``hold`` batches.

    The caller marks the end of each batch with :meth:`end_batch`; :meth:`flush` sends what
    is held (the session's end, or a stalled stream: :attr:`held_since` says since when).
    ``log`` (static or not) always goes straight through. Held columns keep references to
    the caller's arrays: they must not change until sent (a FrameBatch's never do).
    """

    def __init__(self, recording: rr.RecordingStream, hold: int = 1) -> None:
        self.rec = recording
        self.hold = int(hold)
        self._held: dict[str, list[tuple[list[Any], list[Any]]]] = {}  # entity -> its sends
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
        self._held.setdefault(entity, []).append((list(indexes), list(columns)))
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
        joined: dict[tuple[int, ...], pa.Array] = {}  # the batches' shared time columns
        for entity, parts in held.items():
            if len(parts) == 1 or not _alike(parts):
                for times, cols in parts:  # never so in sslviz's sinks; sent as they came
                    self.rec.send_columns(entity, times, cols)
                continue
            first_times, first_cols = parts[0]
            times = [
                RawTime(t.timeline_name(), _join([p[0][i] for p in parts], joined))
                for i, t in enumerate(first_times)
            ]
            cols = [
                RawColumn(c.component_descriptor(), _join([p[1][i] for p in parts], None))
                for i, c in enumerate(first_cols)
            ]
            self.rec.send_columns(entity, times, cols)


def _alike(parts: list[tuple[list[Any], list[Any]]]) -> bool:
    """The sends have the same timelines and components, in the same order: joinable."""

    def shape(times: list[Any], cols: list[Any]) -> tuple[list[str], list[Any]]:
        return [t.timeline_name() for t in times], [c.component_descriptor() for c in cols]

    first = shape(*parts[0])
    return all(shape(*p) == first for p in parts[1:])


def _join(columns: list[Any], cache: dict[tuple[int, ...], pa.Array] | None) -> pa.Array:
    """The rows of ``columns`` (time or component columns) end to end, as one Arrow array.

    Columns kept as numpy (:class:`~.arrow.Lazy`) are joined as numpy and built once. With
    ``cache``, the same list of column objects (the time columns every entity of a batch
    shares; alive in the held lists, so their ids are not reused meanwhile) is joined once.
    """
    if len(columns) == 1:
        return columns[0].as_arrow_array()
    key = tuple(id(c) for c in columns)
    if cache is not None and key in cache:
        return cache[key]
    lazy = [c.lazy if isinstance(c, LazyColumn) else c for c in columns]
    first = lazy[0]
    if all(isinstance(c, Lazy) and c.build is first.build for c in lazy):
        out = first.joined(lazy[1:])
    else:
        out = pa.concat_arrays([c.as_arrow_array() for c in columns])
    if cache is not None:
        cache[key] = out
    return out
