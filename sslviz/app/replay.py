"""``sslviz replay``: localize a recording, to Rerun and/or a CSV, and print a summary."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sslviz.analysis.evaluation import TOLERANCE_DEG, TruthFn, score
from sslviz.analysis.multi_evaluation import score_tracks
from sslviz.app.outputs import check_replay_outputs, quiet_on_closed_pipe, rerun_on_stdout
from sslviz.app.progress import Progress
from sslviz.app.setup import (
    Outputs,
    ReplayRequest,
    check_recording,
    check_size,
    resolve_array,
    resolve_config,
)
from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.errors import SslvizError, one_line, printable
from sslviz.files.sidecar import load_sidecar
from sslviz.files.truth import Truth, source_labels
from sslviz.pipeline import Pipeline, Sink
from sslviz.sinks.rerun.options import RerunOptions
from sslviz.sinks.summary import SummarySink
from sslviz.sources.wav import WavInfo, open_wav, read_blocks, read_int16

REPLAY_BLOCK_S = 2.0
# Replay sends ~48 s of frames per call: each send_columns costs ~0.1 ms whatever its length,
# ~6 ms a flush (1000 -> 3000 frames: 10 min replayed 266x -> 297x). The pending curves,
# float32, take ~10 MB.
REPLAY_BUFFER_FRAMES = 3000
STAGE_VARIANTS = ("stages/xcorr", "stages/bayes", "stages/full")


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
    sources: tuple[Truth, ...] = ()  # every source of the sidecar's truth (truth is the first)


def resolve_replay(request: ReplayRequest) -> ReplaySetup:
    """Open the recording and its sidecar, pick array and config, and check they fit."""
    path = request.recording
    info = open_wav(path)
    meta = load_sidecar(path)
    geometry = resolve_array(request.engine, meta)
    config = resolve_config(request.engine, meta)
    info = check_recording(info, geometry, config)
    check_size(geometry, config)  # before any output is opened
    return ReplaySetup(
        source=info,
        geometry=geometry,
        config=config,
        truth=meta.truth if meta is not None else None,
        outputs=request.outputs,
        compare_stages=request.compare_stages,
        quiet=request.quiet,
        sources=meta.sources if meta is not None else (),
    )


def run_replay(request: ReplayRequest) -> int:
    """``sslviz replay``: returns the exit status (errors raise :class:`SslvizError`)."""
    return quiet_on_closed_pipe(lambda: _replay(request))


def _replay(request: ReplayRequest) -> int:
    setup = resolve_replay(request)  # reads only: the input's own errors come first
    check_replay_outputs(request)  # before anything is opened for writing
    info, geometry, config = setup.source, setup.geometry, setup.config
    truth_fn = setup.truth.azimuth_at if setup.truth is not None else None

    summary = SummarySink()
    sinks: list[Sink] = [summary]
    # The CSV and the .rrd are temporary files until the end: discarded on any failure.
    discard: list[Callable[[], None]] = []
    saved = rec = None
    pipelines: list[Pipeline] = []
    try:
        if setup.outputs.csv:
            from sslviz.sinks.csv import CsvSink

            csv_sink = CsvSink(setup.outputs.csv, geometry.pair_labels, truth_fn)
            discard.append(csv_sink.abort)
            sinks.append(csv_sink)
        if setup.outputs.tracks_csv:
            from sslviz.sinks.tracks_csv import TracksCsvSink

            tracks_sink = TracksCsvSink(setup.outputs.tracks_csv)
            discard.append(tracks_sink.abort)
            sinks.append(tracks_sink)
        if setup.outputs.to_rerun:
            from sslviz.sinks.rerun.session import SavedRrd

            saved = SavedRrd(setup.outputs.rerun)
            discard.append(saved.discard)
            rec, pipelines = _rerun_pipelines(setup, truth_fn, sinks, saved.options)
        else:
            pipelines = [Pipeline(geometry, config, info.sample_rate_hz, sinks)]

        if not setup.quiet:
            banner = (
                f"sslviz: {info.file_name}: {info.duration_s:.1f} s, {info.n_channels} ch at "
                f"{info.sample_rate_hz} Hz; array {geometry.describe()}; mode {config.mode}, "
                f"stages {config.stages}"
            )
            print(printable(banner), file=sys.stderr)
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
        except BaseException:
            _discard(discard)  # before the sinks close: closing would rename the CSV
            raise
        finally:
            progress.close()
            for pipeline in pipelines:
                pipeline.close()  # the CSV renamed onto its path
        elapsed = time.perf_counter() - t0
        if saved is not None and rec is not None:
            saved.commit(rec)
    except BaseException:
        _discard(discard)
        raise
    # Flushed: a script waiting on --serve below has the results already. Beside a Rerun
    # stream on stdout (--stdout, --save /dev/stdout) it would corrupt the stream: stderr.
    lines = _summary_lines(setup, summary, elapsed)
    out = sys.stderr if rerun_on_stdout(setup.outputs) else sys.stdout
    print("\n".join(printable(line) for line in lines), file=out, flush=True)
    if rec is not None:
        from sslviz.sinks.rerun.session import serves

        if serves(setup.outputs.rerun):
            _keep_serving(rec)
    return 0


def _keep_serving(rec: Any) -> None:
    """``--serve``: serve until Ctrl+C or SIGTERM, as Rerun's examples do
    (``rr.script_teardown``), so that a viewer can still connect; then stop the server."""
    from sslviz.app.stop import StopSignal

    try:
        rec.flush()  # every frame in the server's buffer before we say it is served
    except RuntimeError as exc:
        raise SslvizError(f"--serve: Rerun could not serve: {one_line(exc)}") from None
    stop = StopSignal()
    stop.install()  # before the line below: a script may signal as soon as it reads it
    try:
        print(
            "sslviz: replay done; still serving Rerun until Ctrl+C (or SIGTERM)",
            file=sys.stderr,
            flush=True,
        )
        while stop.reason is None:
            time.sleep(0.1)
    finally:
        stop.restore()
    rec.disconnect()
    print(f"sslviz: stopped serving: {stop.reason}", file=sys.stderr)


def _discard(discard: list[Callable[[], None]]) -> None:
    for fn in discard:
        fn()


def _track_lines(
    setup: ReplaySetup, summary: SummarySink, time_s: np.ndarray, active: np.ndarray
) -> list[str]:
    """With K > 1: per source, the share of its speech frames a track covers (within 15 deg)."""
    tracks = summary.track_columns()
    if tracks is None or not setup.sources:
        return []
    track_azimuth, track_id = tracks
    labels = [t.label or f"source {k + 1}" for k, t in enumerate(setup.sources)]
    truth = np.stack([t.azimuth_at(time_s) for t in setup.sources])
    speech = np.stack(
        [s if (s := t.speech_at(time_s)) is not None else active for t in setup.sources]
    )
    frame_s = setup.config.hop_samples / setup.config.sample_rate_hz
    result = score_tracks(track_azimuth, truth, speech, frame_s, labels, track_id)
    lines = [
        f"tracks: {label}: a track within +-{TOLERANCE_DEG:g} deg on "
        f"{100 * result.detection(label):.1f} % of its {result.frames[label]} speech frames"
        for label in labels
    ]
    lines.append(
        f"tracks: {result.false_per_min:.1f} false tracks/min, "
        f"{result.switches_per_min or 0.0:.1f} id switches/min"
    )
    return lines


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
        lines += _track_lines(setup, summary, time_s, active)
    if setup.outputs.csv:
        lines.append(f"csv: {setup.outputs.csv}")
    if setup.outputs.tracks_csv:
        lines.append(f"tracks csv: {setup.outputs.tracks_csv}")
    if setup.outputs.rerun.save:
        lines.append(f"rrd: {setup.outputs.rerun.save}")
    return lines


def _rerun_pipelines(
    setup: ReplaySetup, truth_fn: TruthFn | None, sinks: list[Sink], options: RerunOptions
) -> tuple[Any, list[Pipeline]]:
    """The recording stream, the main pipeline logging to it (and to ``sinks``), plus one per
    stage variant. ``options``: Rerun's flags (``save`` a temporary file)."""
    from sslviz.sinks.rerun.session import open_session, serve_hint, serves
    from sslviz.sinks.rerun.sink import RerunSink
    from sslviz.sinks.rerun.truths import SourceTruth

    info, geometry, config = setup.source, setup.geometry, setup.config
    variants = list(STAGE_VARIANTS) if setup.compare_stages else []
    sources = [
        SourceTruth(label, truth.azimuth_at)
        for label, truth in zip(source_labels(setup.sources), setup.sources, strict=True)
    ]
    rec, main_sink = open_session(
        options,
        geometry,
        config,
        recording_name=info.stem,
        source_path=info.name,
        truth=truth_fn,
        sources=sources,
        stage_variants=variants,
        buffer_frames=REPLAY_BUFFER_FRAMES,
    )
    if serves(options):
        print(serve_hint(options.headless), file=sys.stderr)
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
            sources=sources,
            buffer_frames=REPLAY_BUFFER_FRAMES,
        )
        sink.log_static()
        pipelines.append(Pipeline(geometry, variant, info.sample_rate_hz, [sink]))
    return rec, pipelines
