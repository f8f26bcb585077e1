"""Engine speed of best() step by step since main 962e2d3, side by side, on one core.

The engine-only rows of ``bench_speed.py`` (same audio and timing, one core, one thread), on the
triangle and on the ReSpeaker preset: best() as it was at 962e2d3, with the correlation-side
steps of issue 12 (coherent-to-diffuse coherence, the 6 kHz band, the cubic reading of L(theta)
at 1.5 m), and with the tracker inputs too (today's best). The configurations take turns
``--rounds`` times and each row gives the range of its best-of-``--repeat`` figures.

    python benchmarks/bench_speed_steps.py [--seconds 30] [--repeat 3] [--rounds 3]
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from typing import Any  # noqa: E402

import bench_speed  # noqa: E402
from bench_accuracy import TRACK_BEFORE  # noqa: E402

from sslviz.engine.config import EngineConfig  # noqa: E402
from sslviz.engine.geometry import ArrayGeometry  # noqa: E402
from sslviz.files.presets import load_array  # noqa: E402

# best() before the correlation-side steps (the fields they added at their defaults).
CORRELATION_BEFORE: dict[str, Any] = {
    "coherence_model": "msc",
    "localize_interpolation": "linear",
    "band_hz": (300.0, 4000.0),
    "source_distance_m": None,
}
ROWS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("best at 962e2d3", CORRELATION_BEFORE | TRACK_BEFORE),
    ("+ CDR coherence, 6 kHz band, cubic L(theta) at 1.5 m", TRACK_BEFORE),
    ("+ loudness weight, spatial background, closure 1/2 (best)", {}),
)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--repeat", type=int, default=3, help="best of this many runs per round")
    parser.add_argument("--rounds", type=int, default=3, help="turns of every row")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    arrays = [
        ("triangle", ArrayGeometry(bench_speed.TRIANGLE_M, name="triangle-20cm")),
        ("respeaker", load_array("respeaker-usb-v2")),
    ]
    figures: dict[tuple[str, str], list[float]] = {}
    for name, geometry in arrays:
        audio = bench_speed.room_audio(geometry.positions_m - geometry.centroid_m, args.seconds)
        seconds = audio.shape[0] / bench_speed.FS
        for r in range(args.rounds):
            for label, step in ROWS:
                config = EngineConfig.best(**step)
                cpu, _ = bench_speed.timed(
                    lambda c=config, g=geometry, a=audio: bench_speed.engine_only(g, c, a),
                    args.repeat,
                )
                figures.setdefault((name, label), []).append(seconds / cpu)
                print(f"  {name} round {r + 1}: {label}: {seconds / cpu:.0f}x (CPU)", flush=True)
    print("\n| engine, best of runs | triangle, x real time (CPU) | ReSpeaker |")
    print("|---|---:|---:|")
    for label, _ in ROWS:
        cells = []
        for name, _ in arrays:
            v = figures[(name, label)]
            cells.append(f"{min(v):.0f}-{max(v):.0f}")
        print(f"| {label} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
