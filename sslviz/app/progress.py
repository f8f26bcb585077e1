"""One rewritten line on stderr: replay's progress bar and live's status line."""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass
from typing import TextIO

import numpy as np

DEAD_DBFS = -80.0  # a channel below this level is shown as dead in the status line


class Progress:
    """``replay [#####     ] 42.0 %  eta 3 s`` on stderr, for ``total`` input samples; shown
    only on a terminal, at most ten times a second."""

    def __init__(self, total: int, enabled: bool = True, label: str = "replay") -> None:
        self.total = max(total, 1)
        self.done = 0
        self.label = label
        self.enabled = enabled and sys.stderr.isatty()
        self._t0 = time.perf_counter()
        self._last = 0.0

    def update(self, n: int) -> None:
        self.done += n
        now = time.perf_counter()
        if not self.enabled or now - self._last < 0.1:
            return
        self._last = now
        share = min(self.done / self.total, 1.0)
        bar = "#" * int(30 * share)
        rate = self.done / max(now - self._t0, 1e-9)
        eta = (self.total - self.done) / max(rate, 1e-9)
        sys.stderr.write(f"\r{self.label} [{bar:<30s}] {100 * share:5.1f} %  eta {eta:4.0f} s")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\r" + " " * 70 + "\r")
            sys.stderr.flush()


@dataclass
class Status:
    """What the status line shows."""

    elapsed_s: float = 0.0
    azimuth_deg: float = math.nan
    confidence: float = 0.0
    level_dbfs: np.ndarray | None = None  # (n_channels,)
    mic_channels: tuple[int, ...] = ()
    overflows: int = 0
    dropped: int = 0
    latency_ms: float = math.nan


def format_status(s: Status) -> str:
    """One line: ``12.3 s  az +45°  conf 0.82  in dBFS -32 -31 -99! ...  ovf 0  drop 0  lat 95 ms``.

    Mic channels below :data:`DEAD_DBFS` get a ``!`` (a dead or unplugged mic shows at once);
    channels the array does not use are shown in parentheses.
    """
    az = f"{s.azimuth_deg:+4.0f}°" if math.isfinite(s.azimuth_deg) else "  --"
    levels = ""
    if s.level_dbfs is not None:
        parts = []
        for c, v in enumerate(np.asarray(s.level_dbfs, dtype=np.float64)):
            text = f"{max(v, -99.0):.0f}" if math.isfinite(v) else "-99"
            if c in s.mic_channels:
                parts.append(text + ("!" if not v > DEAD_DBFS else ""))
            else:
                parts.append(f"({text})")
        levels = "  in dBFS " + " ".join(parts)
    lat = f"{s.latency_ms:.0f} ms" if math.isfinite(s.latency_ms) else "--"
    return (
        f"{s.elapsed_s:7.1f} s  az {az}  conf {s.confidence:.2f}{levels}"
        f"  ovf {s.overflows}  drop {s.dropped}  lat {lat}"
    )


class StatusLine:
    """Rewrites one line of ``stream`` with ``\\r``; on a TTY only, or with SSLVIZ_STATUS=1."""

    def __init__(self, stream: TextIO = sys.stderr, enabled: bool | None = None) -> None:
        self.stream = stream
        if enabled is None:
            forced = os.environ.get("SSLVIZ_STATUS", "")
            try:
                tty = stream.isatty()
            except (AttributeError, ValueError):
                tty = False
            enabled = tty or forced not in ("", "0")
        self.enabled = enabled
        self._tty = enabled and stream.isatty()
        self._shown = False

    def show(self, status: Status) -> None:
        if not self.enabled:
            return
        line = format_status(status)
        # \033[K clears what a longer previous line left behind (terminals only).
        self.stream.write("\r" + line + ("\033[K" if self._tty else ""))
        self.stream.flush()
        self._shown = True

    def end(self) -> None:
        """Move off the status line so following output starts on a fresh line."""
        if self._shown:
            self.stream.write("\n")
            self.stream.flush()
            self._shown = False
