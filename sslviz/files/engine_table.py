"""The ``[engine]`` table: overrides read onto an :class:`EngineConfig`, and a config written."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sslviz.engine.config import RULES, EngineConfig
from sslviz.errors import SslvizError
from sslviz.files.toml import fail, table_text


def engine_from_table(
    table: dict[str, Any], base: EngineConfig | None, path: Path | str | None
) -> EngineConfig:
    """``base`` (default ``EngineConfig.best()``) overlaid with ``table``.

    Raises SslvizError ``PATH: [engine] problem`` (without ``PATH:`` when ``path`` is None).
    """
    try:
        return EngineConfig.from_dict(table, base)
    except (SslvizError, TypeError, ValueError) as exc:
        message = str(exc)
        if not message.startswith("engine config"):
            message = f"engine config: {message}"
        message = message.replace("engine config:", "[engine]", 1)
        if path is None:
            raise SslvizError(message) from None
        raise fail(path, message) from None


def engine_toml(config: EngineConfig) -> str:
    """``config`` as an ``[engine]`` TOML table (what was used, for the record), every field
    written, so that it reads back equal over any base.

    TOML has no null: a field that is None (no band limit, far field, no activity gate) is
    written ``false``, which reads back as None. (Files written before this held such a field
    as a ``# key = (none)`` comment; it reads as absent, i.e. the base's value, as it did.)
    """
    table = {
        name: False if value is None and RULES[name].none else value
        for name, value in config.to_dict().items()
    }
    return table_text("engine", table, where="engine config")
