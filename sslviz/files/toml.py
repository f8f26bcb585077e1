"""TOML in and out for sslviz's files: reading a file, writing tables by tomli-w, and the
one-line ``PATH: problem`` errors both raise."""

from __future__ import annotations

import datetime as dt
import os
import stat
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import tomli_w

from sslviz.engine.rules import did_you_mean
from sslviz.errors import SslvizError

# Far above any array, sidecar or config (an hour's truth track at 100 points a second is
# ~10 MB); tomllib holds a file's text and its values in memory at once.
MAX_TOML_BYTES = 64 << 20
# What a path that is not a regular file is; reading one blocks (a FIFO) or never ends.
_KINDS = {
    stat.S_ISFIFO: "is a FIFO (named pipe), not a regular file",
    stat.S_ISCHR: "is a character device, not a regular file",
    stat.S_ISBLK: "is a block device, not a regular file",
    stat.S_ISSOCK: "is a socket, not a regular file",
}


def fail(path: Path | str, message: str) -> SslvizError:
    """``SslvizError("PATH: message")``, the message folded onto one line."""
    one_line = " ".join(str(message).split())
    return SslvizError(f"{path}: {one_line}")


def is_number(value: Any) -> bool:
    """True for a TOML integer or float (booleans are not numbers)."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def unknown_keys(
    table: Mapping[str, Any], known: Iterable[str], where: str, template: str = "{}"
) -> str | None:
    """``"WHERE: unknown key(s) k (did you mean x?); known: ..."`` for the keys of ``table``
    that are not in ``known`` (``template`` writes a key), or None when there are none."""
    known = list(known)
    unknown = [key for key in table if key not in known]
    if not unknown:
        return None
    listed = ", ".join(
        f"{template.format(key)}{did_you_mean(key, known, template)}" for key in unknown
    )
    allowed = ", ".join(template.format(key) for key in known)
    noun = "key" if template == "{}" else "table"
    plural = "s" if len(unknown) > 1 else ""
    return f"{where}unknown {noun}{plural} {listed}; known: {allowed}"


def read_file(path: Path) -> dict[str, Any]:
    """The TOML document in ``path``; unreadable or malformed files raise ``PATH: problem``.

    Only a regular file of at most :data:`MAX_TOML_BYTES` is read: a FIFO would block until a
    writer comes, ``/dev/zero`` would fill the memory.
    """
    try:
        st = os.stat(path)
        if stat.S_ISDIR(st.st_mode):
            raise IsADirectoryError
        for test, what in _KINDS.items():
            if test(st.st_mode):
                raise fail(path, what)
        if st.st_size > MAX_TOML_BYTES:
            raise fail(
                path,
                f"is {st.st_size / 2**20:.1f} MB; sslviz reads TOML files of at most "
                f"{MAX_TOML_BYTES >> 20} MB",
            )
        with open(path, "rb") as f:
            data = f.read(MAX_TOML_BYTES + 1)
        if len(data) > MAX_TOML_BYTES:
            raise fail(path, f"holds more than {MAX_TOML_BYTES >> 20} MB; not a TOML file")
        # A byte-order mark (Notepad writes one) is not TOML syntax: tomllib would refuse the
        # first line as an "invalid statement".
        return tomllib.loads(data.decode("utf-8").removeprefix("\ufeff"))
    except FileNotFoundError:
        raise fail(path, "no such file") from None
    except NotADirectoryError:
        raise fail(path, "no such file (a part of the path is not a folder)") from None
    except IsADirectoryError:
        raise fail(path, "is a directory, not a TOML file") from None
    except OSError as exc:
        raise fail(path, f"cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise fail(path, f"not UTF-8 text: {exc.reason} at byte {exc.start}") from None
    except tomllib.TOMLDecodeError as exc:
        raise fail(path, f"TOML syntax error: {exc}") from None
    except RecursionError:  # tomllib parses nested arrays and inline tables recursively
        raise fail(path, "arrays or inline tables nested too deeply to be an sslviz file") from None


def write_file(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` as UTF-8; failures raise ``PATH: cannot write: ...``."""
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise fail(path, f"cannot write: {exc.strerror or exc}") from None


def _plain(value: Any, where: str) -> Any:
    """``value`` in the types tomli-w writes: numpy values, tuples and paths converted; None
    (which TOML cannot hold) dropped from tables and an error elsewhere."""
    import numpy as np  # here: ``sslviz --help`` reads presets.DEFAULT_PRESET via this module

    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, bool | int | float | str | dt.date | dt.time):
        return value
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, list | tuple):
        return [_plain(v, where) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _plain(v, where) for k, v in value.items() if v is not None}
    raise SslvizError(f"{where}: cannot write a value of type {type(value).__name__} to TOML")


def table_text(
    name: str, table: Mapping[str, Any], where: str, comments: Iterable[str] = ()
) -> str:
    """The table ``[name]`` as TOML text, written by tomli-w after ``# comment`` lines.

    A key whose value is None is written as the comment ``# key = (none)``, since TOML has no
    null: it reads back absent. ``where`` starts the message of a value that cannot be written.
    """
    lines = [f"# {comment}" for comment in comments]
    body: dict[str, Any] = {}
    for key, value in table.items():
        if not isinstance(key, str):
            raise SslvizError(f"{where}: [{name}] keys must be strings, got {key!r}")
        if value is None:
            lines.append(f"# {key} = (none)")
        else:
            body[key] = _plain(value, f"{where}: [{name}] {key}")
    try:
        text = tomli_w.dumps({name: body})
    except (TypeError, ValueError) as exc:
        raise SslvizError(f"{where}: [{name}]: {exc}") from None
    return "".join(f"{line}\n" for line in lines) + text
