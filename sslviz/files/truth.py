"""Ground truth: each source's direction, static or moving, and when it is active.

One source is a ``[truth]`` table; several are ``[[truth.source]]`` tables (the same keys, plus an
optional ``label``), read by :func:`sources_from_table` and written by :func:`sources_table`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, cast

import numpy as np

from sslviz.engine.geometry import wrap_deg
from sslviz.errors import SslvizError
from sslviz.files.toml import is_number, unknown_keys

KEYS = ("azimuth_deg", "track", "speech_s")
SOURCE_KEYS = (*KEYS, "label")
"""Keys of a ``[[truth.source]]`` table: those of ``[truth]`` and a name for the source."""

# What the keys of a written [truth] table mean, as comments above it.
KEY_NOTES = {
    "track": "track: (time_s, azimuth_deg) points, linear in between",
    "speech_s": "speech_s: (start_s, end_s) spans of speech, for scoring",
}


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
    # Optional name of the source ("talker A", "fan"); only a [[truth.source]] table has one.
    label: str | None = None

    def __post_init__(self) -> None:
        if self.label is not None and (not isinstance(self.label, str) or not self.label.strip()):
            raise SslvizError(f"[truth] label must be a non-empty string, got {self.label!r}")
        if self.speech_s is not None:
            spans = []
            for k, span in enumerate(self.speech_s):
                if (
                    isinstance(span, str | bytes)
                    or not isinstance(span, Sequence)
                    or len(span) != 2
                    or not all(is_number(v) and math.isfinite(v) for v in span)
                    or not float(span[0]) < float(span[1])
                ):
                    raise SslvizError(
                        f"[truth] speech_s span {k} must be finite [start_s, end_s] with "
                        f"start < end, got {span!r}"
                    )
                spans.append((float(span[0]), float(span[1])))
            object.__setattr__(self, "speech_s", tuple(spans))
        if (self.azimuth_deg is None) == (self.track is None):
            raise SslvizError("[truth] needs exactly one of azimuth_deg (static) or track (moving)")
        if self.azimuth_deg is not None:
            if not is_number(self.azimuth_deg) or not math.isfinite(self.azimuth_deg):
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
                or not all(is_number(v) for v in point)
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
        # Pairs are checked in __post_init__, with a message naming the bad point.
        track = cast(tuple[tuple[float, float], ...], tuple(tuple(p) for p in points))
        return cls(track=track)

    @classmethod
    def from_table(cls, table: Any) -> Truth:
        """Build from a ``[truth]`` TOML table; raises SslvizError (without a file prefix)."""
        if not isinstance(table, dict):
            raise SslvizError(f"[truth] must be a table, got {type(table).__name__}")
        problem = unknown_keys(table, KEYS, "[truth] ")
        if problem:
            raise SslvizError(problem)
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
        """One line, e.g. ``static at 30.0 deg`` or ``track of 2 points: -70.0 deg at 0 s ...``
        (``talker A: static at 30.0 deg`` with a label)."""
        if self.label is not None:
            return f"{self.label}: {replace(self, label=None).describe()}"
        if self.azimuth_deg is not None:
            return f"static at {float(wrap_deg(self.azimuth_deg)):.1f} deg"
        assert self.track is not None
        (t0, a0), (t1, a1) = self.track[0], self.track[-1]
        n = len(self.track)
        start = f"{float(wrap_deg(a0)):.1f} deg at {t0:g} s"
        end = f"{float(wrap_deg(a1)):.1f} deg at {t1:g} s"
        return f"track of {n} point{'s' if n != 1 else ''}: {start} -> {end}"

    def to_table(self) -> dict[str, Any]:
        """The ``[truth]`` table as TOML-ready values (reads back to an equal Truth)."""
        table: dict[str, Any] = {}
        if self.track is None:
            table["azimuth_deg"] = self.azimuth_deg
        else:
            table["track"] = [list(point) for point in self.track]
        if self.speech_s is not None:
            table["speech_s"] = [list(span) for span in self.speech_s]
        if self.label is not None:
            table["label"] = self.label
        return table


def sources_from_table(table: Any) -> tuple[Truth, ...]:
    """Every source of a ``[truth]`` table: itself, or its ``[[truth.source]]`` tables in order.

    A ``[truth]`` table holds either one source's keys (:data:`KEYS`) or only ``source``, a
    non-empty list of tables with :data:`SOURCE_KEYS`. Raises SslvizError (without a file
    prefix) naming the source, one-based, and its problem.
    """
    if not isinstance(table, dict) or "source" not in table:
        return (Truth.from_table(table),)
    others = [key for key in table if key != "source"]
    if others:
        raise SslvizError(
            f"[truth] has [[truth.source]] tables and the key(s) {', '.join(others)}; give "
            "one source's keys in [truth] or several [[truth.source]] tables, not both"
        )
    listed = table["source"]
    if not isinstance(listed, list) or not listed:
        raise SslvizError(
            f"[[truth.source]] must be one or more tables, got {type(listed).__name__}"
        )
    out = []
    for k, item in enumerate(listed, start=1):
        where = f"[[truth.source]] {k} of {len(listed)}"
        if not isinstance(item, dict):
            raise SslvizError(f"{where} must be a table, got {type(item).__name__}")
        problem = unknown_keys(item, SOURCE_KEYS, f"{where}: ")
        if problem:
            raise SslvizError(problem)
        try:
            out.append(Truth.from_table({key: v for key, v in item.items() if key != "label"}))
            if "label" in item:
                out[-1] = replace(out[-1], label=item["label"])
        except SslvizError as exc:
            message = str(exc).removeprefix("[truth] ")
            raise SslvizError(f"{where}: {message}") from None
    # The summary, the Rerun entities and the scores are keyed by label: two sources with one
    # label would be scored as one (the second's figure printed for both).
    labels = source_labels(out)
    for k, label in enumerate(labels):
        if label in labels[:k]:
            first = labels.index(label) + 1
            raise SslvizError(
                f"[[truth.source]] {k + 1} of {len(out)}: its label {label!r} is also source "
                f"{first}'s; give each source its own label"
            )
    return tuple(out)


def sources_table(sources: Sequence[Truth]) -> dict[str, Any]:
    """The ``[truth]`` table of ``sources`` as TOML-ready values: one source without a label is
    written as ``[truth]`` keys, anything else as ``[[truth.source]]`` tables (both read back
    to equal sources through :func:`sources_from_table`)."""
    if not sources:
        raise SslvizError("[truth] needs at least one source")
    if len(sources) == 1 and sources[0].label is None:
        return sources[0].to_table()
    return {"source": [truth.to_table() for truth in sources]}


def source_labels(sources: Sequence[Truth]) -> list[str]:
    """A name per source: its ``label``, else ``source N`` (N from 1, in the file's order)."""
    return [truth.label or f"source {k}" for k, truth in enumerate(sources, start=1)]
