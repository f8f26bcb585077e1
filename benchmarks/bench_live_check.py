"""Benchmark of ``sslviz live``'s checks (:class:`StreamingChecker`): faults named as the
stream goes, how soon, false alarms on clean rooms, and the checker's CPU.

Run: ``nice -n 10 python benchmarks/bench_live_check.py [--quick] [--cache DIR]``.

The recordings are ``bench_check.py``'s simulated rooms (seeds >= 900000, 6 s, the triangle
and the two 4-mic presets; its cache is shared), streamed at 16 kHz through the engine (best
mode) in 2048-sample blocks with the checker beside it, as ``sslviz live`` runs it. Faults are
the kinds the live checks cover (per channel, and ``delay_limit``: a delayed channel, spacing
x0.5), each from the start of the recording, so the first report can come after two windows
(4.1 s). Figures:

- detected: some problem reported; named: a reported problem of a check the fault expects,
  on exactly its WAV channels (as ``bench_check``: a copy, a subset of the two), or for a
  delayed channel a ``delay_limit`` report on one of its pairs (for spacing x0.5, on any
  pair); reported at: the audio time of the first naming report (range);
- false alarms: clean rooms with any report, and the checks that fired;
- CPU: the checker's process time (push_audio + push_frames) against the audio's duration,
  beside the engine's, per recording (range).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree's sslviz
sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_check as bc  # noqa: E402

from sslviz.analysis.check.streaming import LiveProblem, StreamingChecker  # noqa: E402
from sslviz.engine.config import EngineConfig  # noqa: E402
from sslviz.engine.geometry import ArrayGeometry  # noqa: E402
from sslviz.pipeline import Pipeline  # noqa: E402
from sslviz.simulate import faults as F  # noqa: E402

LIVE_KINDS = (
    "dead",
    "clipped",
    "dc_offset",
    "inverted",
    "gain",
    "duplicate",
    "mean_of_others",
    "delayed",
    "spacing_x0.5",
)
BLOCK = 2048


def live_names(kind: str, expected: F.Expected, p: LiveProblem) -> bool:
    """``p`` names the fault: as ``bench_check`` counts it, or, for the delay faults, which
    ``sslviz check`` names with ``channel_offset`` and ``spacing`` (not live checks), a
    ``delay_limit`` report on a pair of the delayed channel (any pair, for a spacing)."""
    if expected.names(p.check, p.channels):
        return True
    if p.check != "delay_limit":
        return False
    return kind == "spacing_x0.5" or set(expected.channels) <= set(p.channels)


def stream(audio: np.ndarray, geometry: ArrayGeometry) -> tuple[list[LiveProblem], float, float]:
    """Reports, and the checker's and the engine's process time (s), on ``audio`` at 16 kHz."""
    config = EngineConfig.best()
    pipe = Pipeline(geometry, config, bc.FS, [])
    checker = StreamingChecker(geometry, config, bc.FS)
    t_check = t_engine = 0.0
    out: list[LiveProblem] = []
    for k in range(0, audio.shape[0], BLOCK):
        block = audio[k : k + BLOCK]
        t0 = time.process_time()
        checker.push_audio(block)
        t1 = time.process_time()
        batch = pipe.feed(block)
        t2 = time.process_time()
        out += checker.push_frames(batch)
        t3 = time.process_time()
        t_check += (t1 - t0) + (t3 - t2)
        t_engine += t2 - t1
    return out, t_check, t_engine


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one room per fault kind, 6 clean")
    ap.add_argument("--cache", type=Path, default=bc.DEFAULT_CACHE, help="rooms cache folder")
    args = ap.parse_args()
    code_hash = bc.sim_code_hash()
    faulty, clean = bc.plan(args.quick)
    rows: dict[str, list[tuple[bool, bool, float]]] = defaultdict(list)
    cpu: list[tuple[float, float]] = []
    for room, kind, fault_seed in faulty:
        if kind not in LIVE_KINDS:
            continue
        rec = bc.load_recording(room, args.cache, code_hash)
        fault = F.draw(
            kind, rec.audio.astype(np.float64), rec.geometry, np.random.default_rng(fault_seed)
        )
        reports, t_check, t_engine = stream(fault.audio, fault.declared)
        duration = fault.audio.shape[0] / bc.FS
        cpu.append((t_check / duration, t_engine / duration))
        named = [p for p in reports if live_names(kind, fault.expected, p)]
        rows[kind].append((bool(reports), bool(named), named[0].time_s if named else np.nan))
        if not named:
            got = ", ".join(f"{p.check} {list(p.channels)}" for p in reports) or "nothing"
            print(f"  missed {kind}: {room.describe()}: {fault.description}: got {got}")
    alarms: Counter[str] = Counter()
    n_alarm = 0
    for room in clean:
        rec = bc.load_recording(room, args.cache, code_hash)
        reports, t_check, t_engine = stream(rec.audio.astype(np.float64), rec.geometry)
        duration = rec.audio.shape[0] / bc.FS
        cpu.append((t_check / duration, t_engine / duration))
        n_alarm += bool(reports)
        alarms.update(p.check for p in reports)
        for p in reports:
            print(f"  false alarm: {room.describe()}: {p.line()}")
    print(f"\n{'fault':16s} {'rooms':>5s} {'detected':>9s} {'named':>6s}  reported at (s)")
    for kind in LIVE_KINDS:
        r = rows.get(kind, [])
        if not r:
            continue
        times = [t for *_, t in r if np.isfinite(t)]
        span = f"{min(times):.1f}-{max(times):.1f}" if times else "-"
        print(
            f"{kind:16s} {len(r):5d} {sum(d for d, _, _ in r):9d} {sum(n for _, n, _ in r):6d}"
            f"  {span}"
        )
    print(f"clean rooms: {len(clean)}, with a report: {n_alarm} ({dict(alarms)})")
    c = np.array(cpu)
    print(
        f"CPU, share of real time per recording: checker {100 * c[:, 0].min():.1f}-"
        f"{100 * c[:, 0].max():.1f} % (median {100 * np.median(c[:, 0]):.1f} %), engine "
        f"{100 * c[:, 1].min():.1f}-{100 * c[:, 1].max():.1f} % (median "
        f"{100 * np.median(c[:, 1]):.1f} %)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
