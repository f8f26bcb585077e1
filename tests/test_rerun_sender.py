"""Held-back sends (live's ``hold_batches``): the same rows as sending each batch, fewer chunks."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from test_rerun_sink import (
    _slice,
    make_batch,
    read_rrd,
    square_geometry,
    temporal_rows,
    triangle_geometry,
    write_rrd,
)

from sslviz.engine.config import EngineConfig
from sslviz.sinks.rerun import arrow
from sslviz.sinks.rerun.paths import Paths
from sslviz.sinks.rerun.sender import Sender
from sslviz.sinks.rerun.session import make_recording
from sslviz.sinks.rerun.sink import RerunSink

# Row ids and the start time differ on every run; the log_* timelines are off.
_SKIPPED = ("rerun.controls.RowId", "log_time", "log_tick", "RecordingInfo:start_time")


def digest(path: str) -> dict[tuple[str, str], list[tuple[tuple[int, ...], str]]]:
    """(entity, column) -> its rows as (index values, value) sorted: the recorded contents,
    whatever the chunking (row ids left out: they differ on every run)."""
    rows: dict[tuple[str, str], list[tuple[tuple[int, ...], str]]] = {}
    for entity, batches in read_rrd(Path(path)).items():
        for rb in batches:
            index = [n for n in ("audio_time", "frame") if n in rb.schema.names]
            keys = (
                list(zip(*[rb.column(n).cast(pa.int64()).to_pylist() for n in index], strict=True))
                or [()] * rb.num_rows
            )
            for name in rb.schema.names:
                if name in index or name in _SKIPPED:
                    continue
                values = rb.column(name).to_pylist()
                rows.setdefault((entity, name), []).extend(
                    (k, repr(v)) for k, v in zip(keys, values, strict=True)
                )
    return {k: sorted(v) for k, v in rows.items()}


def _live_rrd(path: Path, hold: int, config: EngineConfig, geometry, parts) -> RerunSink:
    """The parts written as live does: each batch, then its live series."""
    rec = make_recording()
    rec.save(path)
    sink = RerunSink(
        rec, geometry, config, live_heatmap_every=32, live_heatmap_window=50, hold_batches=hold
    )
    sink.log_static()
    for b in parts:
        sink.write(b)
        sink.log_live(
            b.frame_index,
            b.center_sample,
            np.arange(len(b), dtype=np.float64),
            overflows=int(b.frame_index[0]),
            dropped_blocks=0,
            level_dbfs=np.array([-20.0, -30.0, -40.0]),
        )
    sink.log_event(int(parts[-1].frame_index[-1]), int(parts[-1].center_sample[-1]), "end")
    sink.close()
    rec.flush()
    rec.disconnect()
    return sink


def test_held_sends_record_the_same_rows_in_fewer_chunks(tmp_path: Path) -> None:
    geometry, config = triangle_geometry(), EngineConfig.best()
    full = make_batch(geometry, config, 100)
    parts = [_slice(full, k, k + 8) for k in range(0, 100, 8)]  # 13 batches, the last short
    one, three = tmp_path / "one.rrd", tmp_path / "three.rrd"
    _live_rrd(one, 1, config, geometry, parts)
    _live_rrd(three, 3, config, geometry, parts)
    a, b = digest(str(one)), digest(str(three))
    assert a == b
    assert len(a) > 40  # every entity of a live session, not an empty pair of files
    store1, store3 = read_rrd(one), read_rrd(three)
    entity = "/pairs/0-1/curves/posterior"
    n1 = sum("frame" in rb.schema.names for rb in store1[entity])
    n3 = sum("frame" in rb.schema.names for rb in store3[entity])
    assert (n1, n3) == (13, 5)  # 13 batches; held by threes: 4 sends, and the rest at close
    frames, _, lat = temporal_rows(store3, Paths("").live_latency_ms, "Scalars:scalars")
    assert np.array_equal(frames, full.frame_index)


def test_held_sends_of_several_tracks_equal_sending_each_batch(tmp_path: Path) -> None:
    """K > 1: tracks born and ended across batch boundaries give the same rows and texts."""
    geometry = square_geometry()
    config = EngineConfig.best(max_sources=2)
    full = make_batch(geometry, config, 90)
    n = len(full)
    f = np.arange(n)
    # Track 0 all along; track 1 on frames 21-44, track 2 on 47-74 (where 1 ended: an id switch).
    second = np.where((f > 20) & (f < 45), 1, np.where((f > 46) & (f < 75), 2, -1))
    ids = np.stack([np.zeros(n), second], axis=1).astype(np.int32)
    az = np.stack([np.nan_to_num(full.azimuth_deg), np.where(second >= 0, 90.0, np.nan)], 1)
    full = dataclasses.replace(
        full,
        track_id=ids,
        track_azimuth_deg=az,
        track_confidence=np.where(ids >= 0, 0.5, 0.0),
        track_state=np.where(ids >= 0, 2, 0).astype(np.uint8),
    )
    parts = [_slice(full, k, k + 8) for k in range(0, 90, 8)]
    one, three = tmp_path / "one.rrd", tmp_path / "three.rrd"
    write_rrd(one, geometry, config, parts)
    write_rrd(three, geometry, config, parts, hold_batches=3)
    a = digest(str(one))
    assert a == digest(str(three))
    texts = [v for _, v in a[(Paths("").track_events, "TextLog:text")]]
    assert len(texts) >= 4 and any("id switch" in t for t in texts)  # births, deaths, a switch


def test_flush_held_sends_what_waits(tmp_path: Path) -> None:
    path = tmp_path / "held.rrd"
    rec = make_recording()
    rec.save(path)
    out = Sender(rec, hold=4)
    times = arrow.time_columns(np.array([0, 1]), np.array([0, 62_500]))
    out.send_columns("a", times, arrow.scalars_column(np.array([1.0, 2.0])))
    out.end_batch()
    assert out.held_since is not None
    out.flush()
    assert out.held_since is None
    rec.flush()
    rec.disconnect()
    frames, ns, values = temporal_rows(read_rrd(path), "/a", "Scalars:scalars")
    assert list(frames) == [0, 1] and list(ns) == [0, 62_500] and values == [[1.0], [2.0]]


def test_scalar_measurement_and_arrow_columns_equal_rerun_s() -> None:
    rng = np.random.default_rng(3)
    v, var = rng.random(9), rng.random(9)
    ours = arrow.scalars_column(v)
    theirs = list(rr.Scalars.columns(scalars=v))
    assert [c.component_descriptor() for c in ours] == [c.component_descriptor() for c in theirs]
    assert ours[0].as_arrow_array().equals(theirs[0].as_arrow_array())
    ours = arrow.measurements_column(v, var)
    theirs = list(rr.Measurements.columns(values=v, variances=var))
    assert [c.component_descriptor() for c in ours] == [c.component_descriptor() for c in theirs]
    for a, b in zip(ours, theirs, strict=True):
        assert a.as_arrow_array().equals(b.as_arrow_array())
    defined = rng.random(9) > 0.4
    vec = rng.random((int(defined.sum()), 2)).astype(np.float32)
    ours = arrow.arrows_column(vec, defined)
    theirs = list(rr.Arrows2D.columns(vectors=vec).partition(defined.astype(np.int32)))
    assert ours[0].component_descriptor() == theirs[0].component_descriptor()
    assert ours[0].as_arrow_array().type == theirs[0].as_arrow_array().type
    assert ours[0].as_arrow_array().equals(theirs[0].as_arrow_array())


def test_time_columns_equal_rerun_s() -> None:
    frames, ns = np.array([3, 4, 9]), np.array([10, 20, 62_500_000_000])
    ours = arrow.time_columns(frames, ns)
    theirs = [
        rr.TimeColumn("audio_time", duration=ns.astype("m8[ns]")),
        rr.TimeColumn("frame", sequence=frames),
    ]
    for a, b in zip(ours, theirs, strict=True):
        assert a.timeline_name() == b.timeline_name()
        assert a.as_arrow_array().type == b.as_arrow_array().type
        assert a.as_arrow_array().equals(b.as_arrow_array())
    assert ours[0].as_arrow_array().type == pa.duration("ns")


def test_state_columns_equal_rerun_s() -> None:
    states = ["accepted", "rejected: closure", "accepted"]
    ours = arrow.states_column(states)
    theirs = list(rr.StateChange.columns(state=states))
    assert ours[0].component_descriptor() == theirs[0].component_descriptor()
    assert ours[0].as_arrow_array().equals(theirs[0].as_arrow_array())


def test_unlike_sends_to_one_entity_go_out_as_they_came(tmp_path: Path) -> None:
    """Sends whose components differ are not joined (sslviz never makes them; kept correct)."""
    path = tmp_path / "unlike.rrd"
    rec = make_recording()
    rec.save(path)
    out = Sender(rec, hold=3)
    out.send_columns(
        "a", arrow.time_columns(np.array([0]), np.array([0])), arrow.scalars_column(np.ones(1))
    )
    out.send_columns(
        "a",
        arrow.time_columns(np.array([1]), np.array([62_500])),
        rr.TextLog.columns(text=["x"], level=["INFO"]),
    )
    out.send_columns(
        "a", arrow.time_columns(np.array([2]), np.array([125_000])), arrow.scalars_column([2.0])
    )
    out.end_batch()
    out.end_batch()
    out.end_batch()  # the third batch: sent
    assert out.held_since is None
    rec.flush()
    rec.disconnect()
    store = read_rrd(path)
    frames, _, values = temporal_rows(store, "/a", "Scalars:scalars")
    assert list(frames) == [0, 2] and values == [[1.0], [2.0]]
    frames, _, text = temporal_rows(store, "/a", "TextLog:text")
    assert list(frames) == [1] and text == [["x"]]


@pytest.mark.filterwarnings("ignore:RRD file has no footer")  # read while still open
def test_flush_held_waits_for_its_age(tmp_path: Path) -> None:
    """A stalled live stream: what the sink holds goes out once older than asked."""
    geometry, config = triangle_geometry(), EngineConfig.best()
    path = tmp_path / "stall.rrd"
    rec = make_recording()
    rec.save(path)
    sink = RerunSink(rec, geometry, config, hold_batches=3)
    sink.log_static()
    sink.write(make_batch(geometry, config, 8))
    sink.flush_held(older_than_s=3600.0)
    assert sink._out.held_since is not None  # too young: still held
    sink.flush_held(older_than_s=0.0)
    assert sink._out.held_since is None
    rec.flush()
    frames, _, _ = temporal_rows(read_rrd(path), "/confidence", "Scalars:scalars")
    assert list(frames) == list(range(8))  # sent before close
    sink.close()
    rec.disconnect()
