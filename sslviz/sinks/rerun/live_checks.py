"""``sslviz live``'s array checks on the timeline: one ``TextLog`` line per problem found or
cleared, at ``live/checks``, shown on the Live tab (:mod:`.blueprint`)."""

from __future__ import annotations

import rerun as rr

from sslviz.sinks.rerun.live import log_line
from sslviz.sinks.rerun.paths import Paths


def log_check(
    rec: rr.RecordingStream,
    paths: Paths,
    sample_rate_hz: int,
    frame_index: int,
    center_sample: int,
    text: str,
    *,
    cleared: bool,
) -> None:
    """One line at that frame (``center_sample`` at ``sample_rate_hz``): WARN for a problem,
    INFO when it cleared."""
    level = "INFO" if cleared else "WARN"
    log_line(rec, paths.live_checks, sample_rate_hz, frame_index, center_sample, text, level)
