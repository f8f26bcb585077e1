"""``sslviz live``'s own series: latency, input overflows and dropped blocks, input levels, and
its event lines, on the engine's timelines (``frame``, ``audio_time``)."""

from __future__ import annotations

import numpy as np
import rerun as rr

from sslviz.sinks.rerun.arrow import sample_to_ns, scalars_column, time_columns
from sslviz.sinks.rerun.paths import Paths
from sslviz.sinks.rerun.sender import Sender


def log_live(
    rec: rr.RecordingStream | Sender,
    paths: Paths,
    sample_rate_hz: int,
    frame_index: np.ndarray,
    center_sample: np.ndarray,
    latency_ms: np.ndarray,
    *,
    overflows: int,
    dropped_blocks: int,
    level_dbfs: np.ndarray,
) -> None:
    """``latency_ms`` (F,) per frame (``frame_index`` and ``center_sample`` (F,) at the engine's
    ``sample_rate_hz``, as in a FrameBatch); the input overflow and dropped-block totals and
    ``level_dbfs`` (C,) per input channel at the last frame."""
    ns = sample_to_ns(np.asarray(center_sample), sample_rate_hz)
    frames = np.asarray(frame_index)
    rec.send_columns(
        paths.live_latency_ms,
        time_columns(frames, ns),
        scalars_column(np.asarray(latency_ms, dtype=np.float64)),
    )
    last = time_columns(frames[-1:], ns[-1:])
    for path, value in (
        (paths.live_overflows, overflows),
        (paths.live_dropped_blocks, dropped_blocks),
    ):
        rec.send_columns(path, last, scalars_column(np.array([value], dtype=np.float64)))
    for ch, level in enumerate(np.asarray(level_dbfs, dtype=np.float64)):
        rec.send_columns(
            paths.live_level_dbfs_channel(ch),
            last,
            scalars_column(np.array([level])),
        )


def log_event(
    rec: rr.RecordingStream | Sender,
    paths: Paths,
    sample_rate_hz: int,
    frame_index: int,
    center_sample: int,
    text: str,
    level: str = "INFO",
) -> None:
    """One ``TextLog`` line at ``paths.events`` at that frame (:func:`log_line`)."""
    log_line(rec, paths.events, sample_rate_hz, frame_index, center_sample, text, level)


def log_line(
    rec: rr.RecordingStream | Sender,
    entity: str,
    sample_rate_hz: int,
    frame_index: int,
    center_sample: int,
    text: str,
    level: str,
) -> None:
    """One ``TextLog`` line at ``entity`` at that frame (``center_sample`` at
    ``sample_rate_hz``)."""
    ns = sample_to_ns(np.array([center_sample]), sample_rate_hz)
    rec.send_columns(
        entity,
        time_columns(np.array([frame_index]), ns),
        rr.TextLog.columns(text=[text], level=[level]),
    )
