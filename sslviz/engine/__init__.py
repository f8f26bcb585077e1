"""The engine: audio blocks in, one result record per frame out. Pure numpy/scipy, no I/O.

Stages, in the order a frame meets them: :mod:`framing` -> :mod:`activity` ->
:mod:`correlation` (eq. 5) -> :mod:`bayes` (eq. 3-6) -> :mod:`consistency` (post-filter) ->
:mod:`localization` (eq. 7) -> :mod:`tracker`; :mod:`engine` runs them, :mod:`result` holds
what they give, :mod:`config` every knob. Conventions are in :mod:`geometry`.
"""

from sslviz.engine.config import EngineConfig
from sslviz.engine.engine import Engine
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.result import FrameBatch, FrameResult

__all__ = ["ArrayGeometry", "Engine", "EngineConfig", "FrameBatch", "FrameResult"]
