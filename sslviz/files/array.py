"""The ``[array]`` table: its TOML values to an :class:`ArrayGeometry`, and back.

The geometry checks its own invariants (mic count, finite and distinct positions, the channel
map); this module only turns TOML types into Python values and puts the file's name on errors.
"""

from __future__ import annotations

import unicodedata
from pathlib import Path
from typing import Any

import numpy as np

from sslviz.engine.geometry import ArrayGeometry
from sslviz.errors import SslvizError
from sslviz.files.toml import fail, is_number, unknown_keys

# Every key an [array] table may have (presets and sidecars use all of them).
KEYS = ("name", "description", "mics", "channels", "n_channels")

# Unicode categories a name may not hold: controls (newline, ESC), format characters (bidi
# overrides), line and paragraph separators, lone surrogates.
_UNPRINTABLE = ("Cc", "Cf", "Zl", "Zp", "Cs")

# Far above any array the engine can run (its 256 MB budget refuses 32 mics on a 27 cm
# circle): the geometry's pairwise checks on a list of thousands would run for minutes.
MAX_MICS = 256

# What the keys of a written [array] table mean, as comments above it.
NOTES = (
    "mics: one row per microphone, metres; x forward, y left, z up; "
    "azimuth 0 deg = +x, counter-clockwise positive",
    "channels: the WAV channel of each mic; n_channels: the channels the WAV has at least",
)


def parse_array(table: Any, path: Path) -> ArrayGeometry:
    """The geometry of an ``[array]`` table read from ``path`` (its stem is the default name).

    Raises SslvizError ``PATH: problem``, the geometry's own complaints included.
    """
    if not isinstance(table, dict):
        raise fail(path, f"[array] must be a table, got {type(table).__name__}")
    problem = unknown_keys(table, KEYS, "[array] ")
    if problem:
        raise fail(path, problem)
    name = table.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise fail(path, f"[array] name must be a non-empty string, got {name!r}")
    if any(unicodedata.category(c) in _UNPRINTABLE for c in name):
        # The name is printed in banners and summaries: no newlines or terminal escapes.
        raise fail(path, f"[array] name must be printable (no control characters), got {name!r}")
    description = table.get("description", "")
    if not isinstance(description, str):
        raise fail(path, f"[array] description must be a string, got {description!r}")

    if "mics" not in table:
        raise fail(path, "[array] has no mics (a list of [x, y, z] rows in metres)")
    mics = table["mics"]
    if not isinstance(mics, list):
        raise fail(path, f"[array] mics must be a list of [x, y, z] rows in metres, got {mics!r}")
    if len(mics) > MAX_MICS:
        raise fail(path, f"[array] has {len(mics)} mics; sslviz takes at most {MAX_MICS}")
    for i, row in enumerate(mics):
        if not isinstance(row, list) or len(row) != 3:
            raise fail(path, f"[array] mics row {i} must be 3 numbers [x, y, z], got {row!r}")
        for value in row:
            if not is_number(value):
                raise fail(path, f"[array] mics row {i} has a non-numeric value {value!r}")

    # ArrayGeometry reads 0 channels and an empty channel map as "the default", so a file that
    # says so explicitly is refused here rather than silently given the default.
    n_channels = table.get("n_channels")
    if n_channels is not None and (
        not isinstance(n_channels, int) or isinstance(n_channels, bool) or n_channels < 1
    ):
        raise fail(path, f"[array] n_channels must be a positive whole number, got {n_channels!r}")
    channels = table.get("channels", [])
    if "channels" in table:
        if not isinstance(channels, list):
            raise fail(
                path, f"[array] channels must be a list of channel indices, got {channels!r}"
            )
        for c in channels:
            if not isinstance(c, int) or isinstance(c, bool):
                raise fail(path, f"[array] channels must be whole numbers, got {c!r}")
        if not channels:
            raise fail(path, f"[array] channels has 0 entries for {len(mics)} mics")

    try:
        return ArrayGeometry(
            positions_m=np.array(mics, dtype=np.float64).reshape(-1, 3),
            name=name,
            channels=tuple(channels),
            n_input_channels=n_channels or 0,
            description=description,
        )
    except SslvizError as exc:
        raise fail(path, str(exc)) from None


def array_table(geometry: ArrayGeometry) -> dict[str, Any]:
    """The ``[array]`` table of ``geometry`` (reads back to equal positions and channel map)."""
    table: dict[str, Any] = {"name": geometry.name}
    if geometry.description:
        table["description"] = geometry.description
    table["mics"] = geometry.positions_m.tolist()
    table["channels"] = list(geometry.channels)
    table["n_channels"] = geometry.n_input_channels
    return table
