"""Typed records of a run, built once at the edge from the command line.

A *request* says what the user asked for (flags, as values); the app resolves it into a
*setup* (the array, the engine config, the truth, the opened source) before anything runs.
Nothing below the app layer sees an ``argparse.Namespace``.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sslviz.engine.budget import check_budget
from sslviz.engine.config import MAX_SOURCES, EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.errors import SslvizError
from sslviz.files.presets import DEFAULT_PRESET, load_array
from sslviz.files.sidecar import RecordingMeta, read_toml
from sslviz.sinks.rerun.options import RerunOptions
from sslviz.sources.wav import WavInfo, check_content


@dataclass(frozen=True)
class EngineRequest:
    """``--array --mode --stages --config --sources``: ``array`` is a file path or a preset
    name; ``sources`` None keeps the config's ``max_sources``."""

    array: str | None = None
    mode: str = "best"
    stages: str | None = None
    config_path: Path | None = None
    sources: int | None = None


@dataclass(frozen=True)
class Outputs:
    """Where frame results go: a CSV file, a tracks CSV and/or Rerun (``rerun``: its flags)."""

    csv: Path | None = None
    rerun: RerunOptions = field(default_factory=RerunOptions)
    tracks_csv: Path | None = None

    @property
    def to_rerun(self) -> bool:
        """Rerun flags that name a sink log to Rerun; ``--csv`` or ``--tracks-csv`` alone is the
        scripting path; no flag spawns a viewer. ``--headless`` alone logs nothing: a disabled
        recording would make Rerun print a warning on every log call."""
        if self.rerun.has_sink:
            return True
        return not self.rerun.any_flag and self.csv is None and self.tracks_csv is None


@dataclass(frozen=True)
class ReplayRequest:
    """``sslviz replay``."""

    recording: Path
    engine: EngineRequest = field(default_factory=EngineRequest)
    outputs: Outputs = field(default_factory=Outputs)
    compare_stages: bool = False
    quiet: bool = False


@dataclass(frozen=True)
class LiveRequest:
    """``sslviz live``: ``device`` is an index or part of a name (None: pick one)."""

    device: str | None = None
    engine: EngineRequest = field(default_factory=EngineRequest)
    outputs: Outputs = field(default_factory=Outputs)
    rate_hz: int | None = None
    duration_s: float | None = None
    record_dir: Path | None = Path("recordings")  # None: do not record the session
    block_samples: int = 256
    latency: str = "high"
    check: bool = True  # run the per-channel checks and delay_limit as it captures


def check_recording(info: WavInfo, geometry: ArrayGeometry, config: EngineConfig) -> WavInfo:
    """The recording has the array's channels, at least one frame, and sound on its mics.

    Returns the info to read it with (a level far outside [-1, 1] gets a gain there)."""
    if info.n_channels < geometry.n_input_channels:
        raise SslvizError(
            f"{info.name}: has {info.n_channels} channel(s) but array {geometry.name!r} needs "
            f"{geometry.n_input_channels} (mic channels {list(geometry.channels)})"
        )
    engine_samples = info.n_samples * config.sample_rate_hz / info.sample_rate_hz
    if engine_samples < config.frame_samples:
        raise SslvizError(
            f"{info.name}: {info.duration_s * 1000:.1f} ms of audio is shorter than one frame "
            f"({config.frame_samples / config.sample_rate_hz * 1000:.0f} ms)"
        )
    return check_content(info, geometry.channels)


# A mic array on a robot spans centimetres; one whose engine is refused as too large while
# its mics are this far apart was most likely written in mm or cm.
UNIT_HINT_SPAN_M = 2.0


def check_size(geometry: ArrayGeometry, config: EngineConfig) -> None:
    """:func:`check_budget`, with a hint on the unit when the array spans metres."""
    try:
        check_budget(geometry, config)
    except SslvizError as exc:
        span = float(np.max(geometry.pair_spacing_m))
        if span <= UNIT_HINT_SPAN_M:
            raise
        raise SslvizError(
            f"{exc}; its mics are up to {span:.4g} m apart: mic positions are in metres "
            "(mm or cm written as m?)"
        ) from None


def resolve_array(request: EngineRequest, meta: RecordingMeta | None) -> ArrayGeometry:
    """``--array``, else the sidecar's ``[array]``, else the default preset (said on stderr)."""
    if request.array:
        return load_array(request.array)
    if meta is not None and meta.array is not None:
        return meta.array
    print(f"sslviz: no --array and no sidecar: using preset {DEFAULT_PRESET}", file=sys.stderr)
    return load_array(DEFAULT_PRESET)


def resolve_config(request: EngineRequest, meta: RecordingMeta | None) -> EngineConfig:
    """Config layers, last wins: the mode, the sidecar's [engine], --config's [engine], --stages,
    --sources."""
    config = EngineConfig.for_mode(request.mode)
    if meta is not None and meta.engine:
        config = meta.engine_config(config)
    if request.config_path:
        config_meta = read_toml(request.config_path)
        if not config_meta.engine:
            raise SslvizError(f"{request.config_path}: no [engine] table")
        config = config_meta.engine_config(config)
    if request.stages:
        config = config.with_stages(request.stages)
    if request.sources is not None:
        if not 1 <= request.sources <= MAX_SOURCES:
            raise SslvizError(f"--sources {request.sources}: must be 1..{MAX_SOURCES}")
        config = dataclasses.replace(config, max_sources=request.sources)
    return config
