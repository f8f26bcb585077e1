"""A one-line progress bar on stderr, shown only on a terminal."""

from __future__ import annotations

import sys
import time


class Progress:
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
