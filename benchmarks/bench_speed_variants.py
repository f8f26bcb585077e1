"""Engine speed of best() and some of its variants side by side, in one process on one core.

The engine-only rows of ``bench_speed.py`` (same audio, same timing), for configurations that
differ from best(): by default PHAT and the SNR-weighted PHAT rows of ``bench_accuracy.py``.
The variants take turns, ``--rounds`` times, and each row gives the range of its best-of-
``--repeat`` figures over the rounds (this machine's speed wanders from minute to minute).

    python benchmarks/bench_speed_variants.py [--seconds 60] [--repeat 3] [--rounds 3]
"""

from __future__ import annotations

import os

# One thread, as bench_speed.py sets it: before numpy loads its BLAS.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from typing import Any  # noqa: E402

import bench_speed  # noqa: E402
from bench_accuracy import VARIANTS  # noqa: E402

from sslviz.engine.config import EngineConfig  # noqa: E402
from sslviz.engine.geometry import ArrayGeometry  # noqa: E402


def configs() -> list[tuple[str, EngineConfig]]:
    """best(), then the VARIANTS rows with PHAT in their label."""
    chosen: list[tuple[str, dict[str, Any]]] = [v for v in VARIANTS if "PHAT" in v[0]]
    return [("best", EngineConfig.best())] + [(name, EngineConfig.best(**o)) for name, o in chosen]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--repeat", type=int, default=3, help="best of this many runs per round")
    parser.add_argument("--rounds", type=int, default=3, help="turns of every variant")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    audio = bench_speed.room_audio(bench_speed.TRIANGLE_M, args.seconds)
    triangle = ArrayGeometry(bench_speed.TRIANGLE_M, name="triangle-20cm")
    seconds = audio.shape[0] / bench_speed.FS
    rows = configs()
    figures: dict[str, list[float]] = {label: [] for label, _ in rows}
    for r in range(args.rounds):
        for label, config in rows:
            cpu, _ = bench_speed.timed(
                lambda c=config: bench_speed.engine_only(triangle, c, audio), args.repeat
            )
            figures[label].append(seconds / cpu)
            print(f"  round {r + 1}: {label}: {seconds / cpu:.0f}x (CPU)", flush=True)
    print(f"\n| engine, 3 mics, {seconds:.0f} s | x real time (CPU), min-max over rounds |")
    print("|---|---:|")
    for label, values in figures.items():
        print(f"| {label} | {min(values):.0f}-{max(values):.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
