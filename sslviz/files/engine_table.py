"""The ``[engine]`` table: overrides read onto an :class:`EngineConfig`, and a config written."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sslviz.engine.config import EngineConfig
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
    """``config`` as an ``[engine]`` TOML table (what was used, for the record).

    Fields that are None (no band limit, far field, no activity gate) are ``# key = (none)``
    comments, since TOML has no null; they read back as the base config's value.
    """
    return table_text("engine", config.to_dict(), where="engine config")
