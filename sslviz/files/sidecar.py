"""Recording sidecars and array files: what they say, read and written.

A recording is ``NAME.wav`` plus an optional sidecar ``NAME.toml``; an array file is the same
TOML without the recording-specific tables. The accepted form (any other table, or another
key in ``[array]``, ``[truth]`` or ``[engine]``, is an error naming the closest known one)::

    [array]
    name = "triangle-20cm"
    # one row per microphone, metres; x forward, y left, z up; azimuth 0 deg = +x, CCW positive
    mics = [[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]]
    channels = [0, 1, 2]   # optional: the WAV/device channel of each mic, default 0..N-1
    n_channels = 3         # optional: channels the device/file delivers, default max(channels)+1
    description = "..."    # optional

    [truth]                # optional ground truth: a static source ...
    azimuth_deg = 30.0
    # ... or a moving one: (time_s, azimuth_deg) points, linear in between
    # track = [[0.0, -70.0], [6.5, 60.0]]
    # speech_s = [[0.3, 1.9]]   # optional (start_s, end_s) spans where it is active

    # ... or several sources, each a table with the [truth] keys and an optional label:
    # [[truth.source]]
    # label = "talker A"
    # azimuth_deg = -30.0
    # [[truth.source]]
    # track = [[0.0, 90.0], [6.0, -60.0]]

    [engine]               # optional: overrides for EngineConfig.from_dict(table, base);
    # mode = "paper"       # ... a mode key starts from that mode's config, then the others
    [recording]            # optional free-form metadata (device, sample rate, ...) kept as a dict;
                           # sslviz never reads it, so its keys are not checked

Every malformed or inconsistent file raises :class:`SslvizError` with a one-line message that
starts with the file's path and names the problem.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.errors import SslvizError
from sslviz.files.array import NOTES as ARRAY_NOTES
from sslviz.files.array import array_table, parse_array
from sslviz.files.engine_table import engine_from_table, engine_toml
from sslviz.files.toml import fail, read_file, table_text, unknown_keys, write_file
from sslviz.files.truth import KEY_NOTES as TRUTH_NOTES
from sslviz.files.truth import Truth, sources_from_table, sources_table

_KNOWN_TABLES = ("array", "truth", "engine", "recording")
_HEADER = (
    "# sslviz recording sidecar: the array, and optionally the ground truth, of the WAV file\n"
    "# of the same name.\n"
)


@dataclass(frozen=True)
class RecordingMeta:
    """What a sidecar or array file says.

    ``array``: the geometry from ``[array]`` (None when the file has no such table);
    ``truth``: ground truth from ``[truth]`` or None (with ``[[truth.source]]`` tables, the first
    source); ``sources``: every source, in the file's order (``(truth,)`` for a single
    ``[truth]``, ``()`` without truth); ``engine``: the raw ``[engine]`` table
    (already checked against :class:`EngineConfig`) or None; ``recording``: the free-form
    ``[recording]`` table ({} when absent); ``path``: the file read, or None.
    """

    array: ArrayGeometry | None = None
    truth: Truth | None = None
    engine: dict[str, Any] | None = None
    recording: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None
    sources: tuple[Truth, ...] = ()

    def __post_init__(self) -> None:
        # Either field may be given: the other follows, so the two always agree.
        if not self.sources and self.truth is not None:
            object.__setattr__(self, "sources", (self.truth,))
        elif self.sources and self.truth is None:
            object.__setattr__(self, "truth", self.sources[0])
        elif self.sources and self.truth != self.sources[0]:
            raise SslvizError("RecordingMeta: truth must be the first of sources")

    def engine_config(self, base: EngineConfig | None = None) -> EngineConfig:
        """``base`` (default ``EngineConfig.best()``) overlaid with this file's ``[engine]``."""
        if self.engine is None:
            return base or EngineConfig.best()
        return engine_from_table(self.engine, base, self.path)


def read_toml(path: str | Path) -> RecordingMeta:
    """Read an array file or recording sidecar. Missing tables are None (``recording``: {}).

    Raises SslvizError, prefixed with the path, for unreadable or malformed files, and for a
    file with none of the tables [array], [truth], [engine], [recording].
    """
    path = Path(path)
    data = read_file(path)
    problem = unknown_keys(data, _KNOWN_TABLES, "", template="[{}]")
    if problem:
        raise fail(path, problem)
    if not any(key in data for key in _KNOWN_TABLES):
        raise fail(path, "missing [array] table (and no [truth], [engine] or [recording] either)")

    array = parse_array(data["array"], path) if "array" in data else None

    sources: tuple[Truth, ...] = ()
    if "truth" in data:
        try:
            sources = sources_from_table(data["truth"])
        except SslvizError as exc:
            raise fail(path, str(exc)) from None

    engine = None
    if "engine" in data:
        engine = data["engine"]
        if not isinstance(engine, dict):
            raise fail(path, f"[engine] must be a table, got {type(engine).__name__}")
        engine_from_table(engine, None, path)  # check it now, so errors name this file

    recording = data.get("recording", {})
    if not isinstance(recording, dict):
        raise fail(path, f"[recording] must be a table, got {type(recording).__name__}")

    return RecordingMeta(
        array=array, engine=engine, recording=recording, path=path, sources=sources
    )


def sidecar_path(wav_path: str | Path) -> Path:
    """``NAME.toml`` next to ``NAME.wav``."""
    return Path(wav_path).with_suffix(".toml")


def load_sidecar(wav_path: str | Path) -> RecordingMeta | None:
    """The sidecar ``NAME.toml`` next to ``NAME.wav``, or None if there is none."""
    toml_path = sidecar_path(wav_path)
    if not toml_path.is_symlink() and not toml_path.exists():
        return None
    # A link was meant as a sidecar: dangling or looping, it is refused, not taken for none.
    try:
        os.stat(toml_path)
    except FileNotFoundError:
        raise fail(
            toml_path, f"is a link to {os.readlink(toml_path)}, which does not exist"
        ) from None
    except OSError:
        pass  # read_toml says what (e.g. too many levels of symbolic links)
    return read_toml(toml_path)


def write_sidecar(
    toml_path: Path,
    geometry: ArrayGeometry,
    truth: Truth | None = None,
    recording: dict[str, Any] | None = None,
    engine: EngineConfig | None = None,
    sources: Sequence[Truth] | None = None,
) -> None:
    """Write ``[array]`` (+ ``[truth]``, ``[engine]``, ``[recording]``) to ``toml_path``.

    ``sources`` (instead of ``truth``) writes several sources as ``[[truth.source]]`` tables
    (one source without a label is written as ``[truth]``); they read back as
    ``RecordingMeta.sources``.

    The file reads back through :func:`load_sidecar` / :func:`read_toml` to equal positions,
    channels, channel count, truth and recording (``None`` values in ``recording`` are left out,
    as TOML has no null); ``engine`` reads back equal over a base with the same None fields,
    e.g. ``EngineConfig.for_mode(engine.mode)``.
    """
    toml_path = Path(toml_path)
    where = str(toml_path)
    parts = [_HEADER, table_text("array", array_table(geometry), where, ARRAY_NOTES)]
    if truth is not None and sources is not None:
        raise SslvizError(f"{where}: give truth or sources, not both")
    if truth is not None:
        table = truth.to_table()
        notes = [TRUTH_NOTES[key] for key in table if key in TRUTH_NOTES]
        parts.append(table_text("truth", table, where, notes))
    elif sources is not None:
        table = sources_table(sources)
        keys = {key for source in table.get("source", [table]) for key in source}
        notes = [TRUTH_NOTES[key] for key in TRUTH_NOTES if key in keys]
        parts.append(table_text("truth", table, where, notes))
    if engine is not None:
        parts.append(engine_toml(engine))
    if recording:
        parts.append(table_text("recording", recording, where))
    write_file(toml_path, "\n".join(parts))
