"""The engine: audio blocks in, one result record per frame out. Pure numpy/scipy, no I/O.

Stages, in the order a frame meets them: :mod:`framing` -> :mod:`activity` ->
:mod:`correlation` (eq. 5) -> :mod:`bayes` (eq. 3-6) -> :mod:`consistency` (post-filter) ->
:mod:`localization` (eq. 7) -> :mod:`tracker`; :mod:`engine` runs them, :mod:`result` holds
what they give, :mod:`config` every knob. Conventions are in :mod:`geometry`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sslviz.engine.config import EngineConfig
    from sslviz.engine.engine import Engine
    from sslviz.engine.geometry import ArrayGeometry
    from sslviz.engine.result import FrameBatch, FrameResult

# Loaded on first use: importing any engine module (``sslviz.engine.geometry`` for the array
# files, ``config`` for the command line) runs this file first, and an eager ``Engine`` import
# here brought scipy.fft and every stage with it (0.6-0.8 s of ``sslviz --help``).
_EXPORTS = {
    "ArrayGeometry": "sslviz.engine.geometry",
    "Engine": "sslviz.engine.engine",
    "EngineConfig": "sslviz.engine.config",
    "FrameBatch": "sslviz.engine.result",
    "FrameResult": "sslviz.engine.result",
}
__all__ = ["ArrayGeometry", "Engine", "EngineConfig", "FrameBatch", "FrameResult"]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'sslviz.engine' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])
