"""``sslviz live``'s array checks as it captures: one warning line on stderr per problem the
:class:`~sslviz.analysis.check.streaming.StreamingChecker` finds (and one when it clears),
the same lines on the Live tab, and a line for the session summary.

A window's checks (every 2 s, tens of ms at 48 kHz, more on a busy machine) run on a worker
thread, so the main loop keeps feeding the engine meanwhile: run on the main thread, they
doubled live's p99 latency (160 -> 310 ms at 48 kHz on the busy test machine). numpy and
scipy release the GIL in the heavy parts. The results are taken in window order, so the
problems are those of the synchronous checker, only reported up to a window later.
"""

from __future__ import annotations

import sys
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TYPE_CHECKING

import numpy as np

from sslviz.analysis.check.streaming import Found, LiveProblem, StreamingChecker, Window
from sslviz.app.progress import StatusLine
from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.result import FrameBatch
from sslviz.errors import printable

if TYPE_CHECKING:
    from sslviz.sinks.rerun.sink import RerunSink


class LiveChecks:
    """Feeds the checker from live's engine calls and reports what it finds."""

    def __init__(
        self,
        geometry: ArrayGeometry,
        config: EngineConfig,
        input_rate_hz: int,
        status: StatusLine,
        rerun_sink: RerunSink | None,
    ) -> None:
        self.checker = StreamingChecker(geometry, config, input_rate_hz)
        self.status = status
        self.sink = rerun_sink
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sslviz-checks")
        self._pending: deque[tuple[Window, Future[Found]]] = deque()

    def feed(self, audio: np.ndarray, batch: FrameBatch) -> None:
        """``audio`` ``(n, n_input_channels)`` float (full scale 1) that made ``batch``."""
        self.checker.push_audio(audio)
        for window in self.checker.take_windows(batch):
            self._pending.append((window, self._pool.submit(self.checker.find, window)))
        self._collect(wait=False)

    def close(self) -> None:
        """Wait for the windows still being checked, report them, stop the worker."""
        try:
            self._collect(wait=True)
        finally:
            self._pool.shutdown(wait=True, cancel_futures=True)

    def _collect(self, wait: bool) -> None:
        while self._pending and (wait or self._pending[0][1].done()):
            window, future = self._pending.popleft()
            for problem in self.checker.update(window, future.result()):
                self._report(problem)

    def _report(self, p: LiveProblem) -> None:
        line = p.line()
        # Off the status line first, so the warning is a line of its own; the status line is
        # redrawn below it at the next tick.
        self.status.end()
        prefix = "sslviz: " if p.cleared else "sslviz: warning: "
        print(printable(prefix + line), file=sys.stderr, flush=True)
        if self.sink is not None:
            from sslviz.sinks.rerun.live_checks import log_check

            log_check(
                self.sink.rec,
                self.sink.paths,
                self.sink.config.sample_rate_hz,
                p.frame_index,
                p.center_sample,
                line,
                cleared=p.cleared,
            )

    def summary(self) -> str:
        """``checks: ...`` for the session summary: the problems still open at the end."""
        seen = sum(not p.cleared for p in self.checker.history)
        open_now = list(self.checker.reported.values())
        checked = self.checker.checked_s
        if not checked:
            return "checks: none ran (the session was shorter than a window)"
        if not seen:
            return f"checks: no problem found in {checked:.1f} s checked (per channel, delay_limit)"
        text = "; ".join(f"{p.check}: {p.message}" for p in open_now) or "none still open"
        return f"checks: {seen} problem(s) found; at the end: {text}"
