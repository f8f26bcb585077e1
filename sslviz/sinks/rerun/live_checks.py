"""``sslviz live``'s array checks on the timeline: one ``TextLog`` line per problem found or
cleared, at ``live/checks``, shown on the Live tab
(:mod:`.blueprint`)."""

from __future__ import annotations

import numpy as np
import rerun as rr

from sslviz.sinks.rerun.arrow import sample_to_ns, time_columns
from sslviz.sinks.rerun.paths import Paths


def checks_path(paths: Paths) -> str:
    """The entity of the live check lines."""
    return paths.live_checks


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
    ns = sample_to_ns(np.array([center_sample]), sample_rate_hz)
    rec.send_columns(
        checks_path(paths),
        time_columns(np.array([frame_index]), ns),
        rr.TextLog.columns(text=[text], level=["INFO" if cleared else "WARN"]),
    )
