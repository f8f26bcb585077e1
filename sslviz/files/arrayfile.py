"""Array files, recording sidecars and the shipped array presets.

A recording is ``NAME.wav`` plus an optional sidecar ``NAME.toml``; an array file is the same
TOML without the recording-specific tables. The accepted form (more keys are fine)::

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

    [engine]               # optional: overrides for EngineConfig.from_dict(table, base)
    [recording]            # optional free-form metadata (device, sample rate, ...) kept as a dict

Every malformed or inconsistent file raises :class:`SslvizError` with a one-line message that
starts with the file's path and names the problem.
"""

from __future__ import annotations

import datetime as _dt
import math
import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sslviz.engine.config import EngineConfig
from sslviz.errors import SslvizError
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.localization import wrap_deg

PRESETS_DIR: Path = Path(__file__).resolve().parents[1] / "presets"
DEFAULT_PRESET = "triangle-20cm"

_KNOWN_TABLES = ("array", "truth", "engine", "recording")
_CONVENTION_COMMENT = (
    "# one row per microphone, metres; x forward, y left, z up; "
    "azimuth 0 deg = +x, counter-clockwise positive"
)


def list_presets() -> list[str]:
    """Names of the array presets shipped in ``sslviz/presets/`` (file stems), sorted."""
    return sorted(p.stem for p in PRESETS_DIR.glob("*.toml"))


def _presets_hint() -> str:
    names = list_presets()
    return "available presets: " + (", ".join(names) if names else "(none found)")


# --------------------------------------------------------------------------------------------
# Ground truth
# --------------------------------------------------------------------------------------------


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


@dataclass(frozen=True)
class Truth:
    """Ground-truth source direction: either a static azimuth or a track.

    ``azimuth_deg`` is the static azimuth in degrees (any finite value; reported wrapped).
    ``track`` is a tuple of ``(time_s, azimuth_deg)`` points with strictly increasing times;
    between points the azimuth moves linearly along the shortest angular path, and it is held
    constant before the first and after the last point. Exactly one of the two is set.
    """

    azimuth_deg: float | None = None
    track: tuple[tuple[float, float], ...] | None = None
    # Optional (start_s, end_s) spans where the source speaks; accuracy is scored on them.
    speech_s: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self) -> None:
        if self.speech_s is not None:
            spans = []
            for k, span in enumerate(self.speech_s):
                if (
                    isinstance(span, str | bytes)
                    or not isinstance(span, Sequence)
                    or len(span) != 2
                    or not all(_is_number(v) for v in span)
                    or not float(span[0]) < float(span[1])
                ):
                    raise SslvizError(
                        f"[truth] speech_s span {k} must be [start_s, end_s] with start < end, "
                        f"got {span!r}"
                    )
                spans.append((float(span[0]), float(span[1])))
            object.__setattr__(self, "speech_s", tuple(spans))
        if (self.azimuth_deg is None) == (self.track is None):
            raise SslvizError("[truth] needs exactly one of azimuth_deg (static) or track (moving)")
        if self.azimuth_deg is not None:
            if not _is_number(self.azimuth_deg) or not math.isfinite(self.azimuth_deg):
                raise SslvizError(
                    f"[truth] azimuth_deg must be a finite number, got {self.azimuth_deg!r}"
                )
            object.__setattr__(self, "azimuth_deg", float(self.azimuth_deg))
            return
        points = self.track
        if isinstance(points, str | bytes) or not isinstance(points, Sequence) or not points:
            raise SslvizError(
                "[truth] track must be a non-empty list of [time_s, azimuth_deg] pairs, "
                f"got {points!r}"
            )
        clean: list[tuple[float, float]] = []
        for k, point in enumerate(points):
            if (
                isinstance(point, str | bytes)
                or not isinstance(point, Sequence)
                or len(point) != 2
                or not all(_is_number(v) for v in point)
            ):
                raise SslvizError(
                    f"[truth] track point {k} must be a [time_s, azimuth_deg] pair of numbers, "
                    f"got {point!r}"
                )
            t, az = float(point[0]), float(point[1])
            if not (math.isfinite(t) and math.isfinite(az)):
                raise SslvizError(f"[truth] track point {k} must be finite, got {list(point)!r}")
            if clean and t <= clean[-1][0]:
                raise SslvizError(
                    f"[truth] track times must be strictly increasing: point {k} at {t:g} s "
                    f"follows {clean[-1][0]:g} s"
                )
            clean.append((t, az))
        object.__setattr__(self, "track", tuple(clean))

    @classmethod
    def static(cls, azimuth_deg: float) -> Truth:
        """A source that stays at ``azimuth_deg`` degrees."""
        return cls(azimuth_deg=azimuth_deg)

    @classmethod
    def moving(cls, points: Sequence[Sequence[float]]) -> Truth:
        """A source following ``points``, each ``(time_s, azimuth_deg)``."""
        return cls(track=tuple(tuple(p) for p in points))  # type: ignore[arg-type]

    @classmethod
    def from_table(cls, table: Any) -> Truth:
        """Build from a ``[truth]`` TOML table; raises SslvizError (without a file prefix)."""
        if not isinstance(table, dict):
            raise SslvizError(f"[truth] must be a table, got {type(table).__name__}")
        has_az, has_track = "azimuth_deg" in table, "track" in table
        if has_az and has_track:
            raise SslvizError("[truth] has both azimuth_deg and track; give only one")
        if not (has_az or has_track):
            raise SslvizError("[truth] needs azimuth_deg (static) or track (moving)")
        speech = table.get("speech_s")
        if speech is not None and not isinstance(speech, list):
            raise SslvizError(
                f"[truth] speech_s must be a list of [start_s, end_s], got {speech!r}"
            )
        speech = tuple(speech) if speech is not None else None
        if has_az:
            return cls(azimuth_deg=table["azimuth_deg"], speech_s=speech)
        track = table["track"]
        if not isinstance(track, list):
            raise SslvizError(
                f"[truth] track must be a list of [time_s, azimuth_deg] pairs, got {track!r}"
            )
        return cls(track=tuple(track), speech_s=speech)

    def speech_at(self, time_s: np.ndarray) -> np.ndarray | None:
        """Bool array: ``time_s`` falls in a speech span; None when the spans are not known."""
        if self.speech_s is None:
            return None
        t = np.asarray(time_s, dtype=np.float64)
        inside = np.zeros(t.shape, dtype=bool)
        for start, end in self.speech_s:
            inside |= (t >= start) & (t <= end)
        return inside

    @property
    def is_static(self) -> bool:
        return self.track is None

    def azimuth_at(self, time_s: np.ndarray | float) -> np.ndarray:
        """True azimuth in degrees, wrapped to (-180, 180], at ``time_s`` (any shape, seconds)."""
        t = np.asarray(time_s, dtype=np.float64)
        if self.track is None:
            return wrap_deg(np.full(t.shape, self.azimuth_deg, dtype=np.float64))
        times = np.array([p[0] for p in self.track])
        az = np.array([p[1] for p in self.track])
        # Unwrap: each step takes the shortest way round (a step of exactly 180 goes CCW).
        steps = wrap_deg(np.diff(az))
        unwrapped = np.concatenate([az[:1], az[0] + np.cumsum(steps)])
        return wrap_deg(np.interp(t, times, unwrapped))

    def describe(self) -> str:
        """One line, e.g. ``static at 30.0 deg`` or ``track of 2 points: -70.0 deg at 0 s ...``."""
        if self.track is None:
            return f"static at {float(wrap_deg(self.azimuth_deg)):.1f} deg"
        (t0, a0), (t1, a1) = self.track[0], self.track[-1]
        n = len(self.track)
        start = f"{float(wrap_deg(a0)):.1f} deg at {t0:g} s"
        end = f"{float(wrap_deg(a1)):.1f} deg at {t1:g} s"
        return f"track of {n} point{'s' if n != 1 else ''}: {start} -> {end}"

    def to_toml(self) -> str:
        """The ``[truth]`` table as TOML text (reads back to an equal Truth)."""
        speech = ""
        if self.speech_s is not None:
            spans = ", ".join(f"[{_toml_float(a)}, {_toml_float(b)}]" for a, b in self.speech_s)
            speech = f"# (start_s, end_s) spans of speech, for scoring\nspeech_s = [{spans}]\n"
        if self.track is None:
            return f"[truth]\nazimuth_deg = {_toml_float(self.azimuth_deg)}\n{speech}"
        points = ", ".join(f"[{_toml_float(t)}, {_toml_float(a)}]" for t, a in self.track)
        return (
            f"[truth]\n# (time_s, azimuth_deg) points, linear in between\ntrack = [{points}]\n"
            + speech
        )


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RecordingMeta:
    """What a sidecar or array file says.

    ``array``: the geometry from ``[array]`` (None when the file has no such table);
    ``truth``: ground truth from ``[truth]`` or None; ``engine``: the raw ``[engine]`` table
    (already checked against :class:`EngineConfig`) or None; ``recording``: the free-form
    ``[recording]`` table ({} when absent); ``path``: the file read, or None.
    """

    array: ArrayGeometry | None = None
    truth: Truth | None = None
    engine: dict[str, Any] | None = None
    recording: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    def engine_config(self, base: EngineConfig | None = None) -> EngineConfig:
        """``base`` (default ``EngineConfig.best()``) overlaid with this file's ``[engine]``."""
        if self.engine is None:
            return base or EngineConfig.best()
        return _engine_from_table(self.engine, base, self.path)


def _fail(path: Path | str, message: str) -> SslvizError:
    one_line = " ".join(str(message).split())
    return SslvizError(f"{path}: {one_line}")


def _engine_from_table(
    table: dict[str, Any], base: EngineConfig | None, path: Path | str | None
) -> EngineConfig:
    try:
        return EngineConfig.from_dict(table, base)
    except (SslvizError, TypeError, ValueError) as exc:
        message = str(exc)
        if not message.startswith("engine config"):
            message = f"engine config: {message}"
        message = message.replace("engine config:", "[engine]", 1)
        if path is None:
            raise SslvizError(message) from None
        raise _fail(path, message) from None


def _parse_array(table: Any, path: Path) -> ArrayGeometry:
    if not isinstance(table, dict):
        raise _fail(path, f"[array] must be a table, got {type(table).__name__}")
    name = table.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise _fail(path, f"[array] name must be a non-empty string, got {name!r}")
    description = table.get("description", "")
    if not isinstance(description, str):
        raise _fail(path, f"[array] description must be a string, got {description!r}")

    if "mics" not in table:
        raise _fail(path, "[array] has no mics (a list of [x, y, z] rows in metres)")
    mics = table["mics"]
    if not isinstance(mics, list):
        raise _fail(path, f"[array] mics must be a list of [x, y, z] rows in metres, got {mics!r}")
    for i, row in enumerate(mics):
        if not isinstance(row, list) or len(row) != 3:
            raise _fail(path, f"[array] mics row {i} must be 3 numbers [x, y, z], got {row!r}")
        for value in row:
            if not _is_number(value):
                raise _fail(path, f"[array] mics row {i} has a non-numeric value {value!r}")
    n_mics = len(mics)
    if n_mics < 2:
        raise _fail(path, f"[array] mics needs at least 2 mics, got {n_mics}")

    n_channels = table.get("n_channels")
    if n_channels is not None and (
        not isinstance(n_channels, int) or isinstance(n_channels, bool) or n_channels < 1
    ):
        raise _fail(path, f"[array] n_channels must be a positive whole number, got {n_channels!r}")

    channels = table.get("channels")
    if channels is None:
        channels = list(range(n_mics))
    else:
        if not isinstance(channels, list):
            raise _fail(
                path, f"[array] channels must be a list of channel indices, got {channels!r}"
            )
        for c in channels:
            if not isinstance(c, int) or isinstance(c, bool):
                raise _fail(path, f"[array] channels must be whole numbers, got {c!r}")
        if len(channels) != n_mics:
            raise _fail(path, f"[array] channels has {len(channels)} entries for {n_mics} mics")
        if min(channels) < 0:
            raise _fail(path, f"[array] channels must be non-negative, got {channels}")
        if len(set(channels)) != len(channels):
            raise _fail(path, f"[array] channels has duplicates: {channels}")
    if n_channels is not None and max(channels) >= n_channels:
        raise _fail(
            path,
            f"[array] channel {max(channels)} is out of range for n_channels = {n_channels} "
            f"(channels are 0..{n_channels - 1})",
        )

    try:
        return ArrayGeometry(
            positions_m=np.array(mics, dtype=np.float64),
            name=name,
            channels=tuple(channels),
            n_input_channels=n_channels or 0,
            description=description,
        )
    except SslvizError as exc:
        raise _fail(path, str(exc)) from None


def read_toml(path: str | Path) -> RecordingMeta:
    """Read an array file or recording sidecar. Missing tables are None (``recording``: {}).

    Raises SslvizError, prefixed with the path, for unreadable or malformed files, and for a
    file with none of the tables [array], [truth], [engine], [recording].
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise _fail(path, "no such file") from None
    except IsADirectoryError:
        raise _fail(path, "is a directory, not a TOML file") from None
    except OSError as exc:
        raise _fail(path, f"cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise _fail(path, f"not UTF-8 text: {exc.reason} at byte {exc.start}") from None
    except tomllib.TOMLDecodeError as exc:
        raise _fail(path, f"TOML syntax error: {exc}") from None

    if not any(key in data for key in _KNOWN_TABLES):
        raise _fail(path, "missing [array] table (and no [truth], [engine] or [recording] either)")

    array = _parse_array(data["array"], path) if "array" in data else None

    truth = None
    if "truth" in data:
        try:
            truth = Truth.from_table(data["truth"])
        except SslvizError as exc:
            raise _fail(path, str(exc)) from None

    engine = None
    if "engine" in data:
        engine = data["engine"]
        if not isinstance(engine, dict):
            raise _fail(path, f"[engine] must be a table, got {type(engine).__name__}")
        _engine_from_table(engine, None, path)  # check it now, so errors name this file

    recording = data.get("recording", {})
    if not isinstance(recording, dict):
        raise _fail(path, f"[recording] must be a table, got {type(recording).__name__}")

    return RecordingMeta(array=array, truth=truth, engine=engine, recording=recording, path=path)


def _looks_like_path(spec: str) -> bool:
    return spec.endswith(".toml") or "/" in spec or "\\" in spec or spec.startswith(".")


def load_array(spec: str | Path) -> ArrayGeometry:
    """The geometry named by ``spec``: a path to a .toml file (its [array] table) or a preset name.

    Unknown presets and missing files raise SslvizError listing the available presets.
    """
    if isinstance(spec, str) and not _looks_like_path(spec):
        preset = PRESETS_DIR / f"{spec}.toml"
        if preset.is_file():
            path = preset
        elif Path(spec).is_file():
            path = Path(spec)
        else:
            raise SslvizError(
                f"unknown array preset {spec!r}; {_presets_hint()} (or give a path to a .toml file)"
            )
    else:
        path = Path(spec)
        if not path.is_file():
            raise _fail(path, f"no such array file; {_presets_hint()}")
    meta = read_toml(path)
    if meta.array is None:
        raise _fail(path, "missing [array] table (with mics = [[x, y, z], ...] in metres)")
    return meta.array


def sidecar_path(wav_path: str | Path) -> Path:
    """``NAME.toml`` next to ``NAME.wav``."""
    return Path(wav_path).with_suffix(".toml")


def load_sidecar(wav_path: str | Path) -> RecordingMeta | None:
    """The sidecar ``NAME.toml`` next to ``NAME.wav``, or None if there is none."""
    toml_path = sidecar_path(wav_path)
    if not toml_path.exists():
        return None
    return read_toml(toml_path)


# --------------------------------------------------------------------------------------------
# Writing (by hand: tomllib only reads)
# --------------------------------------------------------------------------------------------

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")
_ESCAPES = {
    '"': '\\"',
    "\\": "\\\\",
    "\b": "\\b",
    "\t": "\\t",
    "\n": "\\n",
    "\f": "\\f",
    "\r": "\\r",
}


def _toml_string(text: str) -> str:
    out = []
    for ch in text:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.match(key) else _toml_string(key)


def _toml_float(value: float) -> str:
    value = float(value)
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return repr(value)  # shortest form that reads back exactly; always has '.', 'e' or both


def _toml_value(value: Any, where: str) -> str:
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return _toml_float(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, Path):
        return _toml_string(str(value))
    if isinstance(value, _dt.datetime | _dt.date | _dt.time):
        return value.isoformat()
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v, where) for v in value) + "]"
    if isinstance(value, dict):
        items = ", ".join(
            f"{_toml_key(str(k))} = {_toml_value(v, where)}"
            for k, v in value.items()
            if v is not None
        )
        return "{ " + items + " }" if items else "{}"
    raise SslvizError(f"{where}: cannot write a value of type {type(value).__name__} to TOML")


def _array_toml(geometry: ArrayGeometry) -> str:
    lines = ["[array]", f"name = {_toml_string(geometry.name)}"]
    if geometry.description:
        lines.append(f"description = {_toml_string(geometry.description)}")
    lines.append(_CONVENTION_COMMENT)
    lines.append("mics = [")
    for row in geometry.positions_m:
        lines.append("    [" + ", ".join(_toml_float(v) for v in row) + "],")
    lines.append("]")
    lines.append(
        "channels = [" + ", ".join(str(c) for c in geometry.channels) + "]"
        "  # the WAV channel of each mic"
    )
    lines.append(f"n_channels = {geometry.n_input_channels}")
    return "\n".join(lines) + "\n"


def _recording_toml(recording: dict[str, Any], toml_path: Path) -> str:
    lines = ["[recording]"]
    for key, value in recording.items():
        if not isinstance(key, str):
            raise SslvizError(f"{toml_path}: [recording] keys must be strings, got {key!r}")
        if value is None:
            lines.append(f"# {key} = (none)")
            continue
        lines.append(f"{_toml_key(key)} = {_toml_value(value, f'{toml_path}: [recording] {key}')}")
    return "\n".join(lines) + "\n"


def write_sidecar(
    toml_path: Path,
    geometry: ArrayGeometry,
    truth: Truth | None = None,
    recording: dict | None = None,
) -> None:
    """Write ``[array]`` (+ ``[truth]``, ``[recording]``) to ``toml_path`` in the documented form.

    The file reads back through :func:`load_sidecar` / :func:`read_toml` to equal positions,
    channels, channel count, truth and recording (``None`` values in ``recording`` are skipped).
    """
    toml_path = Path(toml_path)
    parts = [
        "# sslviz recording sidecar: the array, and optionally the ground truth, of the WAV file\n"
        "# of the same name.\n",
        _array_toml(geometry),
    ]
    if truth is not None:
        parts.append(truth.to_toml())
    if recording:
        parts.append(_recording_toml(recording, toml_path))
    text = "\n".join(parts)
    try:
        toml_path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise _fail(toml_path, f"cannot write: {exc.strerror or exc}") from None
