"""The one exception type the CLI turns into a one-line error and exit status 2, and the
helpers that keep such a line one line."""

from __future__ import annotations

import os
import unicodedata


class SslvizError(Exception):
    """Bad input at an edge: a file, a geometry, a device or a flag.

    The message is one line that names the thing and the problem.
    """


def one_line(exc: BaseException) -> str:
    """``exc``'s message on one line (whitespace runs collapsed), or its type name if empty."""
    return " ".join(str(exc).split()) or type(exc).__name__


def printable(text: str | os.PathLike[str]) -> str:
    """``text`` (or a path) for a terminal line: bytes that are not UTF-8 as ``\\xNN``,
    control and other unprintable characters as Python escapes, so no file name, device name
    or sidecar string can break or recolour a line. Printable text comes back unchanged."""
    out = []
    for ch in os.fsdecode(text):
        if 0xDC80 <= ord(ch) <= 0xDCFF:  # a byte os.fsdecode could not decode
            out.append(f"\\x{ord(ch) - 0xDC00:02x}")
        elif ch.isprintable() or unicodedata.category(ch) == "Zs":
            out.append(ch)
        else:
            out.append(repr(ch)[1:-1])
    return "".join(out)
