"""bench_accuracy's tables for best() and the interferer-background variants of branch tv.

    PYTHONPATH=. nice -n 10 python3 benchmarks/tv_rows.py --split tune --no-pra [--final]

Reuses bench_accuracy's main() (its rooms, scoring and tables) with its ``--rows track`` list
replaced: paper mode, best() and the variants below (``--final``: paper, best and best before
with the step as branch tv measured it, for the last table).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_accuracy

from sslviz.engine.config import EngineConfig

# No loudness by direction: best() as it is (the lead left the step off after the held-out run).
BEFORE: dict[str, Any] = {
    "tracker_direction_ramp_db": 0.0,
    "tracker_direction_min_weight": 0.0,
    "tracker_direction_feeds_loudness": False,
}
FEED: dict[str, Any] = {"tracker_direction_feeds_loudness": True}
TV: dict[str, Any] = {"tracker_direction_ramp_db": 2.0, "tracker_direction_min_weight": 0.2} | FEED
VARIANTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("best, direction loudness 3 + 3 dB", {"tracker_direction_ramp_db": 3.0}),
    (
        "best, direction loudness 3 + 3 dB, feeds the loudness weight",
        {"tracker_direction_ramp_db": 3.0} | FEED,
    ),
    (
        "best, direction loudness 3 + 2 dB, feeds the loudness weight",
        {"tracker_direction_ramp_db": 2.0} | FEED,
    ),
    (
        "best, direction loudness 3 + 1.5 dB, feeds the loudness weight",
        {"tracker_direction_ramp_db": 1.5} | FEED,
    ),
    (
        "best, direction loudness 4 + 2 dB, feeds the loudness weight",
        {"tracker_direction_ramp_db": 2.0, "tracker_direction_free_db": 4.0} | FEED,
    ),
    (
        "best, direction loudness 3 + 2 dB, at least 0.2, feeds the loudness weight",
        {"tracker_direction_ramp_db": 2.0, "tracker_direction_min_weight": 0.2} | FEED,
    ),
    (
        "best, direction loudness 3 + 2 dB over 20 deg, feeds the loudness weight",
        {"tracker_direction_ramp_db": 2.0, "tracker_direction_width_deg": 20.0} | FEED,
    ),
)


def rows(final: bool) -> list[tuple[str, EngineConfig]]:
    out = [
        ("+ post-filter (paper mode)", EngineConfig.paper()),
        ("**best (sslviz default)**", EngineConfig.best()),
    ]
    if final:
        return out + [("best with loudness by direction (tv's candidate)", EngineConfig.best(**TV))]
    return out + [(label, EngineConfig.best(**(BEFORE | step))) for label, step in VARIANTS]


def main() -> int:
    final = "--final" in sys.argv
    argv = [a for a in sys.argv[1:] if a != "--final"]
    bench_accuracy.track_rows = lambda: rows(final)  # type: ignore[assignment]
    return bench_accuracy.main([*argv, "--rows", "track"])


if __name__ == "__main__":
    raise SystemExit(main())
