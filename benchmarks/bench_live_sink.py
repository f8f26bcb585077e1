"""The Rerun sink as ``sslviz live --save`` drives it, on real engine batches, tree against tree.

The engine runs first (untimed) on a recording fed in live's batches (8 hops of audio per
call, ~8 frames); then a live session's Rerun sink (file sink without footer, the rolling
heatmap images, ``log_live``'s latency/overflow/level series after each batch) logs those
batches as fast as it can. Prints, per tree, the CPU that logging costs in % of one core at
real time (CPU seconds / audio seconds), median [min-max] over ``--repeat`` fresh
processes, trees taking turns: the main thread's (what competes with the engine and the
capture) and the whole process's (Rerun's encoder threads included, flushed at the end).
No device, no pacing: this isolates logging from the capture path (bench_live.py has it all).

    python benchmarks/bench_live_sink.py [--tree /work/main --tree .] [--repeat 5]
        [--wav recordings/tirot-1m-az030.wav] [--sources 1] [--seconds 30] [--hold N]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
DEFAULT_WAV = HERE / "recordings" / "tirot-1m-az030.wav"
BATCH_HOPS = 8  # sslviz.app.live.BATCH_FRAMES

# Runs in the tree under test (its sslviz on PYTHONPATH); prints main and process CPU seconds.
_CHILD = """
import sys, time, dataclasses
import numpy as np
from pathlib import Path
from sslviz.engine.config import EngineConfig
from sslviz.files.presets import load_array
from sslviz.pipeline import Pipeline
from sslviz.sinks.rerun.options import RerunOptions
from sslviz.sinks.rerun.session import open_session
import soundfile as sf

wav, out, k, seconds = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
from sslviz.app import live_files
# As sslviz live opens it (a tree from before hold_batches has no such argument).
hold = int(sys.argv[5]) if sys.argv[5] != "-" else getattr(live_files, "LIVE_HOLD_BATCHES", 1)
extra = {"hold_batches": hold} if hold != 1 else {}
geometry = load_array("triangle-20cm")
config = dataclasses.replace(EngineConfig.best(), max_sources=k)
audio, fs = sf.read(wav, dtype="float64", always_2d=True)
n_total = int(seconds * fs)
reps = -(-n_total // audio.shape[0])
audio = np.tile(audio, (reps, 1))[:n_total]
pipe = Pipeline(geometry, config, fs)
step = {hops} * config.hop_samples
batches = [pipe.feed(audio[i : i + step]) for i in range(0, audio.shape[0], step)]
batches = [b for b in batches if len(b)]
options = RerunOptions(save=Path(out))
t0, c0 = time.thread_time(), time.process_time()
rec, sink = open_session(
    options, geometry, config, recording_name="bench", source_path=wav,
    live_heatmap_every=live_files.LIVE_HEATMAP_EVERY, live=True, **extra,
)
levels = np.full(audio.shape[1], -30.0)
for b in batches:
    sink.write(b)
    sink.log_live(
        b.frame_index, b.center_sample, np.full(len(b), 60.0),
        overflows=0, dropped_blocks=0, level_dbfs=levels,
    )
main_s = time.thread_time() - t0
sink.close()
rec.flush(timeout_sec=60.0)
rec.disconnect()
print(main_s, time.process_time() - c0, n_total / fs)
""".replace("{hops}", str(BATCH_HOPS))


def one_run(
    tree: Path, wav: Path, out: Path, k: int, seconds: float, hold: str
) -> tuple[float, float, float]:
    """(main-thread CPU, process CPU, audio) seconds of one fresh process in ``tree``."""
    out.unlink(missing_ok=True)
    env = dict(os.environ, PYTHONPATH=str(tree))
    r = subprocess.run(
        [sys.executable, "-c", _CHILD, str(wav), str(out), str(k), str(seconds), hold],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
    )
    fields = r.stdout.split()[-3:]
    if r.returncode != 0 or len(fields) != 3:
        raise SystemExit(f"{tree}: failed: {r.stderr.strip()[-600:]}")
    main_s, cpu_s, audio_s = (float(x) for x in fields)
    return main_s, cpu_s, audio_s


def cell(values: list[float]) -> str:
    return f"{statistics.median(values):5.1f} [{min(values):.1f}-{max(values):.1f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", type=Path, action="append", help="sslviz checkout (default .)")
    parser.add_argument("--repeat", type=int, default=5, help="runs per tree")
    parser.add_argument("--wav", type=Path, default=DEFAULT_WAV, help="a triangle recording")
    parser.add_argument("--sources", type=int, default=1, help="K (max_sources)")
    parser.add_argument("--seconds", type=float, default=30.0, help="audio (the WAV tiled)")
    parser.add_argument(
        "--hold", default="-", help="batches held per send (default: the tree's live setting)"
    )
    args = parser.parse_args()
    trees = [t.resolve() for t in (args.tree or [HERE])]
    runs: dict[Path, list[tuple[float, float, float]]] = {t: [] for t in trees}
    with tempfile.TemporaryDirectory() as tmp:
        print(
            f"live Rerun sink, {args.seconds:g} s of {args.wav.name} in {BATCH_HOPS}-hop "
            f"batches, K = {args.sources}; % of one core at real time, median [min-max] of "
            f"{args.repeat} fresh processes, trees alternating"
        )
        for _ in range(args.repeat):
            for tree in trees:
                out = Path(tmp) / f"live{trees.index(tree)}.rrd"
                runs[tree].append(
                    one_run(tree, args.wav, out, args.sources, args.seconds, args.hold)
                )
                size = out.stat().st_size / 1e6
                print(f"  {tree}: {runs[tree][-1][:2]} ({size:.1f} MB)", flush=True)
        # Each tree's last .rrd against the first tree's: the same rows (chunking aside)?
        warnings.filterwarnings("ignore", message="RRD file has no footer")  # live writes none
        sys.path.insert(0, str(HERE / "scripts"))
        from rrd_digest import digest

        first = digest(str(Path(tmp) / "live0.rrd"))
        for i, tree in enumerate(trees[1:], 1):
            same = digest(str(Path(tmp) / f"live{i}.rrd")) == first
            print(f"rrd contents of {tree} vs {trees[0]}: {'identical' if same else 'DIFFER'}")
    print(f"{'tree':<28} {'main thread %':>18} {'process %':>18}")
    for tree, rows in runs.items():
        main_pct = [100 * m / a for m, _, a in rows]
        cpu_pct = [100 * c / a for _, c, a in rows]
        print(f"{str(tree):<28} {cell(main_pct):>18} {cell(cpu_pct):>18}")


if __name__ == "__main__":
    main()
