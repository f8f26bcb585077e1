"""Speed of the room simulator: 10 s of a source in diffuse noise, static and moving.

    python benchmarks/bench_simulate.py [--seconds 10] [--repeat 3]

The rooms of tests/test_simulate.py's ten-second test (20 cm triangle, 2 m, RT60 0.6 s with the
default image-order cap, 15 dB SNR, 4 diffuse noise sources); prints the best wall time of
``--repeat`` runs and its multiple of real time. That test used to assert under 10 s each.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree's sslviz

from sslviz.simulate import simulate  # noqa: E402

FS = 16000
TRIANGLE_M = np.array([[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="audio length, s")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    args = parser.parse_args(argv)
    n = int(round(args.seconds * FS))
    src = 0.3 * np.random.default_rng(123).standard_normal(n)
    cases: dict[str, float | list[tuple[float, float]]] = {
        "static at 30 deg": 30.0,
        "moving -70 -> +60 deg": [(0.0, -70.0), (args.seconds, 60.0)],
    }
    print(f"| {args.seconds:g} s, diffuse noise, RT60 0.6 s | wall s (best of {args.repeat}) "
          "| x real time |")  # fmt: skip
    print("|---|---:|---:|")
    for label, azimuth in cases.items():
        best = float("inf")
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            simulate(TRIANGLE_M, src, FS, azimuth, 2.0, 0.6, 15.0, noise="diffuse", seed=1)
            best = min(best, time.perf_counter() - t0)
        print(f"| {label} | {best:.2f} | {args.seconds / best:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
