"""Frame by frame, what the K = 2 tracker does in bench_multi's tune rooms: truths, tracks
(with the velocity each coasts at), the intensity candidates and the posterior's peaks.

Run: ``nice -n 10 python benchmarks/multi_trace.py [--set "NAME=V;NAME=V"] [--kinds walk]
[--seed 700300] [--every 6] [--events-only]``. Tune split only (seeds 700000+), from
``multi_tracker_sweep.py``'s cached inputs. Per room: births, deaths, the switches and false
tracks as ``multi_diagnose.py`` classes them, then every ``--every``-th frame: time, gate weight,
which sources talk (``*``), both truths, each slot's ``id: azimuth (velocity deg/s)``, the
candidates and the posterior's peaks.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_multi import FS, SPLITS, load_room, scenes
from multi_diagnose import classify
from multi_tracker_sweep import engine_hash, parse_sets, pick_candidates, tracker_inputs
from scenarios import DEFAULT_CACHE

from sslviz.engine.config import EngineConfig
from sslviz.engine.engine import Engine
from sslviz.engine.localization import GridLocalizer
from sslviz.engine.multi import MultiTracker, MultiTrackerParams
from sslviz.engine.multi.track import Track


def trace(room: dict[str, Any], params: MultiTrackerParams, localizer: GridLocalizer) -> Any:
    """Run the tracker on one room; returns its outputs, events and {(frame, id): deg/frame}."""
    cands, strength = pick_candidates(room, "intensity", 0.7, 0.5, localizer)
    peaks, _ = pick_candidates(room, "posterior", 0.7, 0.5, localizer)
    tracker = MultiTracker(2, float(room["frame_dt"]), params)
    velocity: dict[tuple[int, int], float] = {}
    coast = tracker._coast

    def recorded(t: Track) -> None:
        coast(t)
        if t.velocity is not None:
            velocity[(tracker.frame, t.track_id)] = t.velocity

    tracker._coast = recorded  # type: ignore[method-assign]
    out = tracker.run(cands, strength, room["weight"], room["lead"], peaks)
    return out, cands, peaks, velocity


def _slot(tid: int, az: float, v: float | None, dt: float) -> str:
    if tid < 0:
        return " -1:    nan         "
    speed = f"({v / dt:+5.1f})" if v is not None else "       "
    return f"{tid:3d}:{az:7.1f}{speed} "


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", default="", help="NAME=V;NAME=V: tracker knobs")
    ap.add_argument("--kinds", default="walk")
    ap.add_argument("--seed", type=int, default=None, help="one room only")
    ap.add_argument("--every", type=int, default=6, help="print every N-th frame")
    ap.add_argument("--events-only", action="store_true")
    args = ap.parse_args(argv)
    knobs = dict(parse_sets(args.set.split(";"))) if args.set else {}
    params = dataclasses.replace(MultiTrackerParams(), **knobs)
    kinds = set(args.kinds.split(","))
    code = engine_hash()
    localizer: GridLocalizer | None = None
    for spec in scenes(False, SPLITS["tune"]):
        if spec.kind not in kinds or (args.seed is not None and spec.seed != args.seed):
            continue
        room = tracker_inputs(spec, DEFAULT_CACHE, code)
        if localizer is None:
            geometry = load_room(spec, DEFAULT_CACHE).room.geometry
            localizer = Engine(geometry, EngineConfig.best(max_sources=2)).localizer
        (ids, az, _, _, events), cands, peaks, velocity = trace(room, params, localizer)
        dt = float(room["frame_dt"])
        frame_s = float(np.median(np.diff(room["center"]))) / FS
        print(f"== {spec.kind} seed {spec.seed}: births {events.births} deaths {events.deaths}")
        for _, kind, cls, detail in classify(
            spec.kind, az, ids, room["truth"], room["active"], frame_s
        ):
            print(f"   {kind} {cls}: {detail}")
        if args.events_only:
            continue
        truth, active, weight = room["truth"], room["active"], room["weight"]
        for f in range(0, len(ids), args.every):
            talking = "".join("*" if active[s, f] else "." for s in range(truth.shape[0]))
            slots = "".join(
                _slot(int(ids[f, k]), float(az[f, k]), velocity.get((f, int(ids[f, k]))), dt)
                for k in range(ids.shape[1])
            )
            c = " ".join(f"{x:5.0f}" for x in cands[f] if x == x)
            p = " ".join(f"{x:5.0f}" for x in peaks[f] if x == x)
            truths = " ".join(f"{x:7.1f}" for x in truth[:, f])
            print(
                f"{f * dt:5.2f} w={weight[f]:.2f} {talking} {truths} |{slots}| int {c} | post {p}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
