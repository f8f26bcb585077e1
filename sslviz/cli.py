"""The ``sslviz`` command: replay, live, devices, presets, view."""

from __future__ import annotations

import argparse
import ctypes
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sslviz import __version__
from sslviz.files.arrayfile import (
    DEFAULT_PRESET,
    RecordingMeta,
    list_presets,
    load_array,
    load_sidecar,
    read_toml,
)
from sslviz.engine.config import MODES, STAGES, EngineConfig
from sslviz.errors import SslvizError
from sslviz.analysis.evaluation import score
from sslviz.engine.geometry import ArrayGeometry
from sslviz.pipeline import Pipeline, Sink
from sslviz.app.progress import Progress
from sslviz.engine.result import FrameBatch

if TYPE_CHECKING:
    from sslviz.sinks.rerun.options import RerunOptions

RERUN_FLAGS = ("save", "connect", "url", "serve", "headless", "stdout")
REPLAY_BLOCK_S = 2.0
REPLAY_BUFFER_FRAMES = 3000


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sslviz",
        description="Probabilistic sound-source localization with every stage on Rerun.",
    )
    parser.add_argument("--version", action="version", version=f"sslviz {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    replay = sub.add_parser("replay", help="localize a recording (WAV + optional sidecar TOML)")
    replay.add_argument("recording", type=Path, help="the recording, NAME.wav")
    _add_engine_args(replay)
    replay.add_argument("--csv", type=Path, metavar="OUT.csv", help="write one row per frame")
    replay.add_argument(
        "--compare-stages",
        action="store_true",
        help="also log runs with stages switched off (xcorr, bayes, full) side by side",
    )
    replay.add_argument("--quiet", action="store_true", help="print only the summary")
    _add_rerun_args(replay)

    live = sub.add_parser("live", help="localize a USB mic array live, recording as it goes")
    live.add_argument("--device", help="input device: index or part of its name")
    _add_engine_args(live)
    live.add_argument("--rate", type=int, help="capture rate in Hz (default: the device's own)")
    live.add_argument("--duration", type=float, metavar="SECONDS", help="stop after this long")
    live.add_argument("--record-dir", type=Path, default=Path("recordings"))
    live.add_argument("--no-record", action="store_true", help="do not write the session WAV")
    live.add_argument("--csv", type=Path, metavar="OUT.csv", help="write one row per frame")
    live.add_argument("--block", type=int, default=256, help="capture block, samples")
    live.add_argument(
        "--latency",
        default="high",
        metavar="low|high|SECONDS",
        help="PortAudio input latency (driver buffer): low, high (default, most robust) or seconds",
    )
    _add_rerun_args(live)

    sub.add_parser("devices", help="list audio input devices")
    sub.add_parser("presets", help="list the array presets shipped with sslviz")
    view = sub.add_parser("view", help="open a saved .rrd in the Rerun viewer")
    view.add_argument("rrd", type=Path)
    return parser


def _add_engine_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--array",
        metavar="FILE|PRESET",
        help=f"array file or preset name (default: the sidecar, else {DEFAULT_PRESET})",
    )
    parser.add_argument(
        "--mode",
        choices=MODES,
        default="best",
        help="paper: the method exactly as published; best (default): with the steps in the README",
    )
    parser.add_argument(
        "--stages",
        choices=STAGES,
        help="xcorr: raw cross-correlation; bayes: + Bayes filter; full: + post-filter "
        "(default: full, or as the config says)",
    )
    parser.add_argument("--config", type=Path, metavar="FILE", help="TOML with an [engine] table")


def _add_rerun_args(parser: argparse.ArgumentParser) -> None:
    from sslviz.sinks.rerun.options import add_rerun_args

    group = parser.add_argument_group("Rerun (as Rerun's own tools)")
    add_rerun_args(group)  # type: ignore[arg-type]


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = _show_warning
            if args.command == "replay":
                return replay(args)
            if args.command == "live":
                from sslviz.app.live import run_live

                return run_live(args)
            if args.command == "devices":
                from sslviz.sources.device import print_devices

                return print_devices()
            if args.command == "presets":
                return print_presets()
            if args.command == "view":
                return view(args.rrd)
    except SslvizError as exc:
        print(f"sslviz: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sslviz: interrupted", file=sys.stderr)
        return 130
    parser.error(f"unknown command {args.command!r}")
    return 2


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    print(f"sslviz: warning: {message}", file=sys.stderr)


def print_presets() -> int:
    for name in list_presets():
        geometry = load_array(name)
        about = geometry.description.splitlines()[0] if geometry.description else ""
        print(f"{name:20s} {geometry.n_mics} mics, {geometry.n_input_channels} channels  {about}")
    return 0


def view(rrd: Path) -> int:
    """Open ``rrd`` in the native viewer that ships with rerun-sdk (as ``rerun out.rrd`` does)."""
    import subprocess

    from sslviz.sinks.rerun.options import has_display

    if not rrd.is_file():
        raise SslvizError(f"{rrd}: no such file")
    if not has_display():
        raise SslvizError(f"{rrd}: no display to open a viewer on; copy it to a machine with one")
    return subprocess.call([sys.executable, "-m", "rerun", str(rrd)])


def resolve_engine(
    args: argparse.Namespace, meta: RecordingMeta | None
) -> tuple[ArrayGeometry, EngineConfig]:
    """The array (flag, else sidecar, else default preset) and the engine config.

    Config layers, last wins: the mode, the sidecar's [engine], --config's [engine], --stages.
    """
    if args.array:
        geometry = load_array(args.array)
    elif meta is not None and meta.array is not None:
        geometry = meta.array
    else:
        geometry = load_array(DEFAULT_PRESET)
        print(f"sslviz: no --array and no sidecar: using preset {DEFAULT_PRESET}", file=sys.stderr)
    config = EngineConfig.for_mode(args.mode)
    if meta is not None and meta.engine:
        config = meta.engine_config(config)
    if args.config:
        config_meta = read_toml(args.config)
        if not config_meta.engine:
            raise SslvizError(f"{args.config}: no [engine] table")
        config = config_meta.engine_config(config)
    if args.stages:
        config = config.with_stages(args.stages)
    return geometry, config


def wants_rerun(args: argparse.Namespace) -> bool:
    """Rerun flags log to Rerun; --csv alone is the scripting path; no flag spawns a viewer."""
    if any(getattr(args, flag, None) for flag in RERUN_FLAGS):
        return True
    return not getattr(args, "csv", None)


def rerun_options(args: argparse.Namespace) -> RerunOptions:
    """The Rerun flags of ``args`` (stopgap until the app layer builds its setup record)."""
    from sslviz.sinks.rerun.options import RerunOptions

    save = getattr(args, "save", None)
    return RerunOptions(
        save=Path(save) if save else None,
        connect=bool(getattr(args, "connect", False)),
        url=getattr(args, "url", None),
        serve=bool(getattr(args, "serve", False)),
        headless=bool(getattr(args, "headless", False)),
        stdout=bool(getattr(args, "stdout", False)),
    )


class _Collector:
    """Keeps the few per-frame columns the summary needs."""

    def __init__(self) -> None:
        self.time_s: list[np.ndarray] = []
        self.azimuth: list[np.ndarray] = []
        self.active: list[np.ndarray] = []

    def write(self, batch: FrameBatch) -> None:
        self.time_s.append(batch.center_time_s)
        self.azimuth.append(batch.azimuth_deg)
        self.active.append(batch.active)

    def close(self) -> None:
        pass

    def columns(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not self.time_s:
            return np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool)
        return (np.concatenate(self.time_s), np.concatenate(self.azimuth),
                np.concatenate(self.active))  # fmt: skip


def keep_freed_memory() -> bool:
    """glibc: serve allocations up to 32 MB from the heap and keep freed memory for reuse.

    Replay allocates and frees the same few-MB arrays for every block; by default glibc hands
    them back to the kernel (unmap, heap trim) and takes them again, page-faulting every time.
    Measured on a 60-s replay: 43k -> 24k page faults, the engine's 21k -> 3.5k. Memory is
    used as before; it is returned at exit. False where there is no glibc ``mallopt``.
    """
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3  # <malloc.h>
    return bool(mallopt(m_mmap_threshold, 32 << 20)) and bool(mallopt(m_trim_threshold, 1 << 30))


def replay(args: argparse.Namespace) -> int:
    from sslviz.sources.wav import check_content, open_wav, read_blocks

    keep_freed_memory()

    path: Path = args.recording
    info = open_wav(path)
    meta = load_sidecar(path)
    geometry, config = resolve_engine(args, meta)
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
    check_content(info, geometry.channels)
    truth = meta.truth if meta is not None else None
    truth_fn = truth.azimuth_at if truth is not None else None

    sinks: list[Sink] = []
    collector = _Collector()
    sinks.append(collector)
    if args.csv:
        from sslviz.sinks.csv import CsvSink

        sinks.append(CsvSink(args.csv, geometry.pair_labels, truth_fn))
    pipelines = []
    if wants_rerun(args):
        pipelines = _rerun_pipelines(args, info, geometry, config, truth_fn, sinks)
    else:
        pipelines = [Pipeline(geometry, config, info.sample_rate_hz, sinks)]

    if not args.quiet:
        print(
            f"sslviz: {path.name}: {info.duration_s:.1f} s, {info.n_channels} ch at "
            f"{info.sample_rate_hz} Hz; array {geometry.describe()}; mode {config.mode}, "
            f"stages {config.stages}",
            file=sys.stderr,
        )
    progress = Progress(info.n_samples, enabled=not args.quiet and info.duration_s > 20)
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

    time_s, azimuth, active = collector.columns()
    lines = [
        f"frames: {len(time_s)} ({info.duration_s:.2f} s of audio) in {elapsed:.2f} s, "
        f"{info.duration_s / max(elapsed, 1e-9):.0f}x real time"
    ]
    if truth is not None:
        speech = truth.speech_at(time_s)
        basis = "speech spans from the sidecar"
        if speech is None:
            speech, basis = active, "frames the activity gate passed"
            if config.activity_gate_db is None:
                speech, basis = np.ones_like(active), "all frames"
        result = score(azimuth, truth.azimuth_at(time_s), speech)
        lines.append(f"truth: {truth.describe()}; scored on {basis}")
        lines.append(result.describe())
    if args.csv:
        lines.append(f"csv: {args.csv}")
    if getattr(args, "save", None):
        lines.append(f"rrd: {args.save}")
    print("\n".join(lines))
    return 0


def _rerun_pipelines(
    args: argparse.Namespace,
    info,  # noqa: ANN001
    geometry: ArrayGeometry,
    config: EngineConfig,
    truth_fn,  # noqa: ANN001
    sinks: list[Sink],
) -> list[Pipeline]:
    from sslviz.sinks.rerun.session import open_session
    from sslviz.sinks.rerun.sink import RerunSink
    from sslviz.sources.wav import read_int16

    variants = ["stages/xcorr", "stages/bayes", "stages/full"] if args.compare_stages else []
    rec, main_sink = open_session(
        rerun_options(args),
        geometry,
        config,
        recording_name=info.path.stem,
        source_path=str(info.path),
        truth=truth_fn,
        stage_variants=variants,
        # Replay sends ~48 s of frames per call: each send_columns costs ~0.1 ms whatever its
        # length, ~6 ms a flush (1000 -> 3000 frames: 10 min replayed 266x -> 297x). The
        # pending curves, float32, take ~10 MB.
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


if __name__ == "__main__":
    sys.exit(main())
