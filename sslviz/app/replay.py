"""``sslviz replay``: localize a recording, to Rerun and/or a CSV, and print a summary."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sslviz.analysis.evaluation import score
from sslviz.app.progress import Progress
from sslviz.app.setup import Outputs, ReplayRequest, resolve_array, resolve_config
from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.errors import SslvizError
from sslviz.files.sidecar import load_sidecar
from sslviz.files.truth import Truth
from sslviz.pipeline import Pipeline, Sink
from sslviz.sinks.summary import SummarySink
from sslviz.sources.wav import WavInfo, check_content, open_wav, read_blocks, read_int16

REPLAY_BLOCK_S = 2.0
# Replay sends ~48 s of frames per call: each send_columns costs ~0.1 ms whatever its length,
# ~6 ms a flush (1000 -> 3000 frames: 10 min replayed 266x -> 297x). The pending curves,
# float32, take ~10 MB.
REPLAY_BUFFER_FRAMES = 3000
STAGE_VARIANTS = ("stages/xcorr", "stages/bayes", "stages/full")

TruthFn = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class ReplaySetup:
    """Everything decided before the first block is read."""

    source: WavInfo
    geometry: ArrayGeometry
    config: EngineConfig
    truth: Truth | None
    outputs: Outputs
    compare_stages: bool = False
    quiet: bool = False


def resolve_replay(request: ReplayRequest) -> ReplaySetup:
    """Open the recording and its sidecar, pick array and config, and check they fit."""
    path = request.recording
    info = open_wav(path)
    meta = load_sidecar(path)
    geometry = resolve_array(request.engine, meta)
    config = resolve_config(request.engine, meta)
    if info.n_channels < geometry.n_input_channels:
        raise SslvizError(
            f"{path}: has {info.n_channels} channel(s) but array {geometry.name!r} needs "
            f"{geometry.n_input_channels} (mic channels {list(geometry.channels)})"
        )
    engine_samples = info.n_samples * config.sample_rate_hz / info.sample_rate_hz
    if engine_samples < config.frame_samples:
        raise SslvizError(
            f"{path}: {info.duration_s * 1000:.1f} ms of audio is shorter than one frame "
            f"({config.frame_samples / config.sample_rate_hz * 1000:.0f} ms)"
        )
    info = check_content(info, geometry.channels)
    return ReplaySetup(
        source=info,
        geometry=geometry,
        config=config,
        truth=meta.truth if meta is not None else None,
        outputs=request.outputs,
        compare_stages=request.compare_stages,
        quiet=request.quiet,
    )


def run_replay(request: ReplayRequest) -> int:
    """``sslviz replay``: returns the exit status (errors raise :class:`SslvizError`)."""
    setup = resolve_replay(request)
    info, geometry, config = setup.source, setup.geometry, setup.config
    truth_fn = setup.truth.azimuth_at if setup.truth is not None else None

    summary = SummarySink()
    sinks: list[Sink] = [summary]
    if setup.outputs.csv:
        from sslviz.sinks.csv import CsvSink

        sinks.append(CsvSink(setup.outputs.csv, geometry.pair_labels, truth_fn))
    if setup.outputs.to_rerun:
        pipelines = _rerun_pipelines(setup, truth_fn, sinks)
    else:
        pipelines = [Pipeline(geometry, config, info.sample_rate_hz, sinks)]

    if not setup.quiet:
        print(
            f"sslviz: {info.file_name}: {info.duration_s:.1f} s, {info.n_channels} ch at "
            f"{info.sample_rate_hz} Hz; array {geometry.describe()}; mode {config.mode}, "
            f"stages {config.stages}",
            file=sys.stderr,
        )
    progress = Progress(info.n_samples, enabled=not setup.quiet and info.duration_s > 20)
    block = max(1, int(info.sample_rate_hz * REPLAY_BLOCK_S))
    t0 = time.perf_counter()
    try:
        for raw in read_blocks(info, block):
            for pipeline in pipelines:
                pipeline.feed(raw)
            progress.update(raw.shape[0])
        for pipeline in pipelines:
            pipeline.finish()
    finally:
        progress.close()
        for pipeline in pipelines:
            pipeline.close()
    elapsed = time.perf_counter() - t0
    print("\n".join(_summary_lines(setup, summary, elapsed)))
    return 0


def _summary_lines(setup: ReplaySetup, summary: SummarySink, elapsed_s: float) -> list[str]:
    info, truth = setup.source, setup.truth
    time_s, azimuth, active = summary.columns()
    lines = [
        f"frames: {len(time_s)} ({info.duration_s:.2f} s of audio) in {elapsed_s:.2f} s, "
        f"{info.duration_s / max(elapsed_s, 1e-9):.0f}x real time"
    ]
    if truth is not None:
        speech = truth.speech_at(time_s)
        basis = "speech spans from the sidecar"
        if speech is None:
            speech, basis = active, "frames the activity gate passed"
            if setup.config.activity_gate_db is None:
                speech, basis = np.ones_like(active), "all frames"
        result = score(azimuth, truth.azimuth_at(time_s), speech)
        lines.append(f"truth: {truth.describe()}; scored on {basis}")
        lines.append(result.describe())
    if setup.outputs.csv:
        lines.append(f"csv: {setup.outputs.csv}")
    if setup.outputs.rerun.save:
        lines.append(f"rrd: {setup.outputs.rerun.save}")
    return lines


def _rerun_pipelines(
    setup: ReplaySetup, truth_fn: TruthFn | None, sinks: list[Sink]
) -> list[Pipeline]:
    """The main pipeline logging to Rerun (and ``sinks``), plus one per stage variant."""
    from sslviz.sinks.rerun.session import open_session
    from sslviz.sinks.rerun.sink import RerunSink

    info, geometry, config = setup.source, setup.geometry, setup.config
    variants = list(STAGE_VARIANTS) if setup.compare_stages else []
    rec, main_sink = open_session(
        setup.outputs.rerun,
        geometry,
        config,
        recording_name=info.stem,
        source_path=info.name,
        truth=truth_fn,
        stage_variants=variants,
        buffer_frames=REPLAY_BUFFER_FRAMES,
    )
    main_sink.log_audio(read_int16(info, geometry.channels[0]), info.sample_rate_hz)
    pipelines = [Pipeline(geometry, config, info.sample_rate_hz, [*sinks, main_sink])]
    for prefix in variants:
        variant = config.with_stages(prefix.split("/")[-1])
        sink = RerunSink(
            rec,
            geometry,
            variant,
            prefix=prefix,
            truth=truth_fn,
            buffer_frames=REPLAY_BUFFER_FRAMES,
        )
        sink.log_static()
        pipelines.append(Pipeline(geometry, variant, info.sample_rate_hz, [sink]))
    return pipelines
