"""A Rerun recording as the flags ask for it, with its blueprint and its main sink."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import rerun as rr

from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.sinks.blueprint import default_blueprint
from sslviz.sinks.rerun_args import RerunOptions
from sslviz.sinks.rerun_sink import RerunSink, recording_from_args


def open_session(
    options: RerunOptions,
    geometry: ArrayGeometry,
    config: EngineConfig,
    *,
    recording_name: str,
    source_path: str | None = None,
    truth: Callable[[np.ndarray], np.ndarray] | None = None,
    stage_variants: Sequence[str] = (),
    live: bool = False,
    live_heatmap_every: int | None = None,
    buffer_frames: int = 0,
) -> tuple[rr.RecordingStream, RerunSink]:
    """The recording (default blueprint) and its main sink, statics logged.

    Shared by replay and live so both honour ``--save --connect --url --serve --headless
    --stdout`` the same way. ``live``: the blueprint gets the Live tab and ``--save`` writes
    no RRD footer (its per-chunk metadata would grow in memory for the whole session).
    """
    # The live-only keywords are passed only for live, so replay does not depend on them.
    live_kw: dict[str, Any] = {"live": True} if live else {}
    blueprint = default_blueprint(
        geometry,
        with_truth=truth is not None,
        stage_variants=list(stage_variants),
        with_tracker=config.tracker,
        **live_kw,
    )
    footer_kw: dict[str, Any] = {"write_footer": False} if live else {}
    rec = recording_from_args(options, blueprint, recording_name=recording_name, **footer_kw)  # type: ignore[arg-type]
    sink = RerunSink(
        rec,
        geometry,
        config,
        truth=truth,
        source_path=source_path,
        live_heatmap_every=live_heatmap_every,
        buffer_frames=buffer_frames,
    )
    sink.log_static()
    return rec, sink
