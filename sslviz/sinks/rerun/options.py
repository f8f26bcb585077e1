"""Rerun's standard command-line flags and the options they give, without importing rerun.

Importing rerun takes ~0.4 s; ``sslviz replay --csv``, ``presets`` and ``devices`` never log to
Rerun, so parsing their command line must not pay for it (a test checks rerun stays unloaded).
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol


@dataclass(frozen=True)
class RerunOptions:
    """Where a recording goes: the values of Rerun's own flags (see :func:`add_rerun_args`).

    ``save``: .rrd file; ``connect``/``url``: stream to a viewer (``url`` implies connect);
    ``serve``: host a gRPC server and web viewer; ``headless``: no GUI; ``stdout``: pipe the
    stream to a viewer.
    """

    save: Path | None = None
    connect: bool = False
    url: str | None = None
    serve: bool = False
    headless: bool = False
    stdout: bool = False

    @property
    def has_sink(self) -> bool:
        """Some flag names a place to log to (``--headless`` alone names none)."""
        return bool(self.save or self.connect or self.url or self.serve or self.stdout)

    @property
    def any_flag(self) -> bool:
        """Some Rerun sink flag was given (else replay with --csv alone logs nothing to Rerun)."""
        return self.has_sink or self.headless


class ArgumentAdder(Protocol):
    """What :func:`add_rerun_args` needs: an ``argparse`` parser or argument group."""

    def add_argument(self, *args: Any, **kwargs: Any) -> Any: ...


def add_rerun_args(parser: ArgumentAdder) -> None:
    """``--headless --connect --serve --url --save --stdout``, exactly as Rerun's own
    ``rr.script_add_args`` declares them (a test compares the two)."""
    parser.add_argument("--headless", action="store_true", help="Don't show GUI")
    parser.add_argument(
        "--connect", dest="connect", action="store_true", help="Connect to an external viewer"
    )
    parser.add_argument(
        "--serve",
        dest="serve",
        action="store_true",
        help="Host a GRPC & web server and open a web viewer connecting to it.",
    )
    parser.add_argument("--url", type=str, default=None, help="Connect to this Rerun URL")
    parser.add_argument(
        "--save", type=str, default=None, help="Save data to a .rrd file at this path"
    )
    parser.add_argument(
        "--stdout",
        dest="stdout",
        action="store_true",
        help="Log data to standard output, to be piped into a Rerun Viewer",
    )


def has_display() -> bool:
    """True when a native viewer window can open ($DISPLAY/$WAYLAND_DISPLAY, or macOS/Windows)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
