"""The lines ``sslviz live`` prints when a session ends."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class LiveReport:
    """What a finished session reports. ``latency_ms`` ``(F,)`` per frame; ``batch_ms`` the
    staging interval the latencies include; ``checks`` the live checks' line (None: off)."""

    end_reason: str
    audio_s: float
    wall_s: float
    device: str
    rate_hz: int
    n_frames: int
    overflows: int
    dropped_blocks: int
    gap_samples: int
    latency_ms: np.ndarray
    batch_hops: int
    batch_ms: float
    checks: str | None = None
    wav_path: Path | None = None
    csv: Path | None = None
    tracks_csv: Path | None = None
    rrd: Path | None = None
    served: bool = False


def summary_lines(r: LiveReport) -> list[str]:
    """The summary, a line per fact, unescaped (the caller makes them printable)."""
    lines = [
        f"live: {r.end_reason or 'stopped'}",
        f"duration: {r.audio_s:.2f} s of audio in {r.wall_s:.2f} s from {r.device} "
        f"at {r.rate_hz} Hz",
        f"frames: {r.n_frames}",
        f"overflows: {r.overflows} input overflow(s), {r.dropped_blocks} dropped block(s) "
        f"({r.gap_samples} samples zero-filled)",
    ]
    lat = r.latency_ms
    if lat.size:
        p50, p99 = np.percentile(lat, [50, 99])
        lines.append(
            f"latency: p50 {p50:.1f} ms, p99 {p99:.1f} ms, max {lat.max():.1f} ms "
            f"(block arrival -> sinks; includes batching of {r.batch_hops} hops = "
            f"{r.batch_ms:.0f} ms)"
        )
    else:
        lines.append("latency: no frames")
    if r.checks is not None:
        lines.append(r.checks)
    if r.wav_path is not None:
        lines.append(f"wav: {r.wav_path}")
        lines.append(f"sidecar: {r.wav_path.with_suffix('.toml')}")
    if r.csv is not None:
        lines.append(f"csv: {r.csv}")
    if r.tracks_csv is not None:
        lines.append(f"tracks csv: {r.tracks_csv}")
    if r.rrd is not None:
        lines.append(
            f"rrd: {r.rrd} (no Rerun footer, so memory stayed flat; `rerun rrd optimize` adds one)"
        )
    if r.served:  # live serves while it captures, not after
        again = ""
        if r.wav_path is not None:
            again = f"; `sslviz replay {r.wav_path} --serve` serves it again"
        lines.append(
            "serve: the server stops with the session (a connected viewer keeps what "
            f"it received{again})"
        )
    return lines
