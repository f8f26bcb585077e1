"""The end-of-session summary of ``sslviz live`` (sslviz.app.live_report)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sslviz.app.live_report import LiveReport, summary_lines


def report(latency_ms: np.ndarray, **outputs: object) -> LiveReport:
    """A 3-s session that dropped one block, with the given latencies and outputs."""
    return LiveReport(
        end_reason="duration reached",
        audio_s=3.0,
        wall_s=3.25,
        device="virtual mic (hw:9)",
        rate_hz=16000,
        n_frames=186,
        overflows=0,
        dropped_blocks=1,
        gap_samples=1024,
        latency_ms=latency_ms,
        batch_hops=8,
        batch_ms=128.0,
        **outputs,  # type: ignore[arg-type]
    )


def test_a_bare_session_says_what_happened_and_that_no_frame_came() -> None:
    lines = summary_lines(report(np.zeros(0)))
    assert lines == [
        "live: duration reached",
        "duration: 3.00 s of audio in 3.25 s from virtual mic (hw:9) at 16000 Hz",
        "frames: 186",
        "overflows: 0 input overflow(s), 1 dropped block(s) (1024 samples zero-filled)",
        "latency: no frames",
    ]


def test_every_output_gets_its_line_in_order() -> None:
    wav = Path("rec/live-1.wav")
    session = report(
        np.array([100.0, 120.0, 140.0]),
        checks="checks: no problem found in 3.0 s",
        wav_path=wav,
        csv=Path("o.csv"),
        tracks_csv=Path("t.csv"),
        rrd=Path("o.rrd"),
        served=True,
    )
    lines = summary_lines(session)
    assert lines[4] == (
        "latency: p50 120.0 ms, p99 139.6 ms, max 140.0 ms "
        "(block arrival -> sinks; includes batching of 8 hops = 128 ms)"
    )
    assert lines[5:] == [
        "checks: no problem found in 3.0 s",
        "wav: rec/live-1.wav",
        "sidecar: rec/live-1.toml",
        "csv: o.csv",
        "tracks csv: t.csv",
        "rrd: o.rrd (no Rerun footer, so memory stayed flat; `rerun rrd optimize` adds one)",
        "serve: the server stops with the session (a connected viewer keeps what it received; "
        "`sslviz replay rec/live-1.wav --serve` serves it again)",
    ]
