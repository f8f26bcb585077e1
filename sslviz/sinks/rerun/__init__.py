"""The Rerun sink: the only package that imports rerun (rerun-sdk 0.41).

Modules: :mod:`.options` (flags and :class:`RerunOptions`, no rerun import), :mod:`.session`
(recording and main sink), :mod:`.sink` (:class:`RerunSink`), :mod:`.paths` (entity paths),
:mod:`.blueprint` (viewer layout), :mod:`.static`, :mod:`.heatmap`, :mod:`.arrow` (columns built
for 0.41's layout) and :mod:`.style`.

The names below are loaded on first use: importing the package (as ``from
sslviz.sinks.rerun.options import ...`` does) must not import rerun (~0.4 s).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sslviz.sinks.rerun.blueprint import default_blueprint
    from sslviz.sinks.rerun.options import RerunOptions, add_rerun_args, has_display
    from sslviz.sinks.rerun.paths import Paths
    from sslviz.sinks.rerun.session import make_recording, open_recording, open_session
    from sslviz.sinks.rerun.sink import RerunSink

_WHERE = {
    "RerunOptions": "options",
    "add_rerun_args": "options",
    "has_display": "options",
    "Paths": "paths",
    "default_blueprint": "blueprint",
    "make_recording": "session",
    "open_recording": "session",
    "open_session": "session",
    "RerunSink": "sink",
}

__all__ = [
    "Paths",
    "RerunOptions",
    "RerunSink",
    "add_rerun_args",
    "default_blueprint",
    "has_display",
    "make_recording",
    "open_recording",
    "open_session",
]


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)
