"""Arrays by name: the presets shipped in ``sslviz/presets/``, and :func:`load_array`."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from sslviz.errors import SslvizError
from sslviz.files.toml import fail

if TYPE_CHECKING:
    from sslviz.engine.geometry import ArrayGeometry

PRESETS_DIR: Path = Path(__file__).resolve().parents[1] / "presets"
DEFAULT_PRESET = "triangle-20cm"


def list_presets() -> list[str]:
    """Names of the array presets shipped in ``sslviz/presets/`` (file stems), sorted."""
    return sorted(p.stem for p in PRESETS_DIR.glob("*.toml"))


def _presets_hint() -> str:
    names = list_presets()
    return "available presets: " + (", ".join(names) if names else "(none found)")


def _looks_like_path(spec: str) -> bool:
    return spec.endswith(".toml") or "/" in spec or "\\" in spec or spec.startswith(".")


def load_array(spec: str | Path) -> ArrayGeometry:
    """The geometry named by ``spec``: a path to a .toml file (its [array] table) or a preset name.

    The whole file is checked, not only its [array] table. Unknown presets and missing files
    raise SslvizError listing the available presets.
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
        if not path.exists():  # anything else there: read_toml says what it is
            raise fail(path, f"no such array file; {_presets_hint()}")
    # here: the sidecar reader brings the [truth] and [engine] parsers, which ``sslviz --help``
    # (for DEFAULT_PRESET) does not need
    from sslviz.files.sidecar import read_toml

    meta = read_toml(path)
    if meta.array is None:
        raise fail(path, "missing [array] table (with mics = [[x, y, z], ...] in metres)")
    return meta.array
