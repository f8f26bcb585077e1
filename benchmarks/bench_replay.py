"""Replay with full Rerun logging (``sslviz replay --save``), K = 1 and K = 2, tree against tree.

The bundled two-talker recording (8 s) tiled ``--tile`` times (64 s by default), with its
sidecar, replayed in a fresh process per run as a user runs it, the trees taking turns
(A B A B ...) so that load on the machine falls on all of them alike. The imports are not
timed (they are the same for any length; ``bench_startup.py`` has them). Per tree and K:
multiples of real time, median [min-max] over ``--repeat`` runs, of wall time, of the
process's CPU time (Rerun's encoder threads included) and of the main thread's CPU time
(what a user waits for on an idle multi-core machine), and the engine's share of the main
thread (``Engine.process``, timed in the same run).

    python benchmarks/bench_replay.py [--tree /work/main --tree .] [--repeat 5] [--tile 8]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import soundfile as sf

HERE = Path(__file__).resolve().parents[1]
RECORDING = HERE / "recordings" / "two-talkers" / "two-talkers-60deg.wav"

# Imports first (untimed), then the command; Engine.process is wrapped to time the engine.
_SNIPPET = """
import sys, time
import sslviz.sinks.rerun.session, sslviz.sinks.rerun.sink, sslviz.sources.wav, sslviz.app.replay
import sslviz.engine.engine as ee
from sslviz.cli import main
spent = [0.0]
process = ee.Engine.process
def timed(self, block):
    t = time.thread_time()
    try:
        return process(self, block)
    finally:
        spent[0] += time.thread_time() - t
ee.Engine.process = timed
c0, w0, t0 = time.process_time(), time.perf_counter(), time.thread_time()
code = main(["replay", sys.argv[1], "--save", sys.argv[2], "--sources", sys.argv[3], "--quiet"])
print(time.process_time() - c0, time.perf_counter() - w0, time.thread_time() - t0, spent[0], code)
"""


def one_replay(tree: Path, wav: Path, rrd: Path, k: int) -> tuple[float, float, float, float]:
    """(process CPU, wall, main-thread CPU, engine CPU) seconds of one fresh replay."""
    rrd.unlink(missing_ok=True)
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run(
        [sys.executable, "-c", _SNIPPET, str(wav), str(rrd), str(k)],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
    )
    fields = out.stdout.split()[-5:]
    if out.returncode != 0 or len(fields) != 5 or fields[-1] != "0":
        raise SystemExit(f"{tree}: replay failed: {out.stderr.strip()[-400:]}")
    cpu, wall, main, engine = (float(x) for x in fields[:4])
    return cpu, wall, main, engine


def cell(audio_s: float, seconds: list[float]) -> str:
    rates = [audio_s / s for s in seconds]
    return f"{statistics.median(rates):.0f} [{min(rates):.0f}-{max(rates):.0f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--tree", type=Path, action="append", help="an sslviz checkout (default: this one)"
    )
    parser.add_argument("--repeat", type=int, default=5, help="runs per tree and K")
    parser.add_argument("--tile", type=int, default=8, help="copies of the 8-s recording")
    parser.add_argument("--sources", type=int, nargs="+", default=[1, 2], help="K values")
    args = parser.parse_args()
    trees = [t.resolve() for t in (args.tree or [HERE])]

    with tempfile.TemporaryDirectory() as tmp:
        wav = Path(tmp) / "two-talkers-tiled.wav"
        audio, fs = sf.read(RECORDING, dtype="int16", always_2d=True)
        sf.write(wav, np.tile(audio, (args.tile, 1)), fs, subtype="PCM_16")
        shutil.copy(RECORDING.with_suffix(".toml"), wav.with_suffix(".toml"))
        audio_s = args.tile * audio.shape[0] / fs
        rrd = Path(tmp) / "out.rrd"
        print(
            f"sslviz replay --save, {audio_s:g} s ({RECORDING.name} x{args.tile}); "
            f"x real time, median [min-max] of {args.repeat} fresh processes; trees alternate"
        )
        header = f"{'tree':<28} {'K':>2} {'wall':>14} {'CPU':>14} {'main thread':>14}"
        print(header + f" {'engine share':>13}")
        for k in args.sources:
            runs: dict[Path, list[tuple[float, float, float, float]]] = {t: [] for t in trees}
            for _ in range(args.repeat):
                for tree in trees:
                    runs[tree].append(one_replay(tree, wav, rrd, k))
            for tree, rows in runs.items():
                cpu, wall, main_s, engine = (list(col) for col in zip(*rows, strict=True))
                share = [e / m for e, m in zip(engine, main_s, strict=True)]
                print(
                    f"{str(tree):<28} {k:>2} {cell(audio_s, wall):>14} {cell(audio_s, cpu):>14} "
                    f"{cell(audio_s, main_s):>14} "
                    f"{100 * statistics.median(share):>5.0f} % [{100 * min(share):.0f}-"
                    f"{100 * max(share):.0f}]",
                    flush=True,
                )


if __name__ == "__main__":
    main()
