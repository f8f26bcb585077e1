"""A clean stop on SIGINT/SIGTERM/SIGHUP for a long-running command."""

from __future__ import annotations

import contextlib
import signal
from typing import Any


class StopSignal:
    """SIGINT/SIGTERM/SIGHUP ask for a clean stop; a second SIGINT interrupts at once."""

    def __init__(self) -> None:
        self.reason: str | None = None
        self._saved: dict[int, Any] = {}

    def install(self) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            # Not the main thread (ValueError): rely on --duration / KeyboardInterrupt.
            with contextlib.suppress(ValueError):
                self._saved[sig] = signal.signal(sig, self._handle)

    def restore(self) -> None:
        for sig, handler in self._saved.items():
            signal.signal(sig, handler)
        self._saved.clear()

    def _handle(self, signum: int, frame: Any) -> None:
        if self.reason is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.reason = (
            "interrupted (Ctrl+C)"
            if signum == signal.SIGINT
            else f"terminated ({signal.Signals(signum).name})"
        )
