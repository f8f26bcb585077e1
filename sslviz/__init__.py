"""sslviz: probabilistic sound-source localization with every stage on Rerun timelines.

The public API (see the README's "Python API")::

    sslviz.localize(path_or_samples, array=..., fs=..., config=...) -> FrameBatch
    sslviz.Engine(geometry, config).process(block) -> FrameBatch     # streaming
    sslviz.load_array(preset_or_file) -> ArrayGeometry
    sslviz.EngineConfig.best() / .paper() / .from_dict(table)
    sslviz.log_to_rerun(frames, array, config, save="out.rrd")

Layers, lowest first: ``engine`` (pure numpy stages) <- ``analysis`` <- ``pipeline`` <-
``files`` | ``sources`` | ``sinks`` <- ``app`` <- ``cli``. Conventions are in
:mod:`sslviz.engine.geometry`. Names load on first use, so ``import sslviz`` stays cheap.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:
    from sslviz.api import localize, log_to_rerun
    from sslviz.engine.config import EngineConfig
    from sslviz.engine.engine import Engine
    from sslviz.engine.geometry import ArrayGeometry
    from sslviz.engine.result import FrameBatch, FrameResult
    from sslviz.errors import SslvizError
    from sslviz.files.presets import load_array

_PUBLIC = {
    "localize": "sslviz.api",
    "log_to_rerun": "sslviz.api",
    "Engine": "sslviz.engine.engine",
    "EngineConfig": "sslviz.engine.config",
    "ArrayGeometry": "sslviz.engine.geometry",
    "FrameBatch": "sslviz.engine.result",
    "FrameResult": "sslviz.engine.result",
    "SslvizError": "sslviz.errors",
    "load_array": "sslviz.files.presets",
}
__all__ = [
    "ArrayGeometry",
    "Engine",
    "EngineConfig",
    "FrameBatch",
    "FrameResult",
    "SslvizError",
    "load_array",
    "localize",
    "log_to_rerun",
]


def __getattr__(name: str) -> Any:
    if name in _PUBLIC:
        return getattr(importlib.import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module 'sslviz' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_PUBLIC])
