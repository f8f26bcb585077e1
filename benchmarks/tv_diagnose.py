"""Point-noise rooms frame by frame: where best mode follows the TV (or fan) and why.

For each room of the ``point`` group (tune split unless told otherwise): the talker's and the
interferer's true azimuths (the interferer's position redrawn as the simulator draws it), and
over the talker's speech frames and the others: frame levels, how often L(theta) peaks at the
talker or at the interferer, the closure test of the raw peaks, the tracker weight and the
estimate. A diagnostic may use the truth; the engine never does.

    PYTHONPATH=. python3 benchmarks/tv_diagnose.py [--kind tv] [--split tune] [--seeds 9011]
        [--set field=value ...] [-v]
"""

from __future__ import annotations

import argparse
import ast
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from scenarios import DEFAULT_CACHE, SPLITS, scenarios

from sslviz.analysis.evaluation import TOLERANCE_DEG, frame_truth
from sslviz.engine.config import EngineConfig
from sslviz.engine.engine import Engine
from sslviz.engine.geometry import angular_error_deg
from sslviz.simulate import room as sim_room
from sslviz.simulate.scenarios import Scenario, load


class _Stop(Exception):
    pass


def interferer_azimuth_deg(s: Scenario) -> float:
    """The point noise source's azimuth in the array's frame, as the simulator places it."""
    import sslviz.simulate.scenarios as sc

    got: dict[str, Any] = {}

    def fake_render(room_dim: Any, fs: Any, mics: Any, positions: Any, *a: Any) -> Any:
        got["mics"] = np.asarray(mics)
        got["pos"] = np.asarray(positions)
        raise _Stop

    real = sim_room.render_room
    sim_room.render_room = fake_render  # type: ignore[assignment]
    try:
        orig_path = sc.load
        orig_path(s, None)
    except _Stop:
        pass
    finally:
        sim_room.render_room = real  # type: ignore[assignment]
    ref = got["mics"].mean(axis=0)
    noise = got["pos"][-1]
    az = math.degrees(math.atan2(noise[1] - ref[1], noise[0] - ref[0])) - s.array_yaw_deg
    return (az + 180.0) % 360.0 - 180.0


def near(grid_deg: np.ndarray, idx: np.ndarray, az: float, tol: float = TOLERANCE_DEG) -> Any:
    return np.abs(angular_error_deg(grid_deg[idx], np.full(idx.shape, az))) <= tol


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--kind", default="tv")
    ap.add_argument("--split", default="tune")
    ap.add_argument("--seeds", type=int, nargs="*")
    ap.add_argument("--set", nargs="*", default=[])
    ap.add_argument("-v", action="store_true")
    args = ap.parse_args()
    over = {k: ast.literal_eval(v) for k, v in (x.split("=", 1) for x in args.set)}
    config = EngineConfig.best(**over)
    for s in scenarios(False, SPLITS[args.split]):
        if s.group != "point" or args.kind not in s.tags:
            continue
        if args.seeds and s.seed not in args.seeds:
            continue
        room = load(s, DEFAULT_CACHE)
        tv_az = interferer_azimuth_deg(s)
        talker = float(s.azimuth_deg)  # type: ignore[arg-type]
        eng = Engine(room.geometry, config)
        b = eng.process(room.audio)
        truth, speech = frame_truth(room.truth_deg, room.speech, b.center_sample)
        grid = b.azimuth_grid_deg
        peak = np.argmax(b.localization_likelihood, axis=1)
        err = np.nan_to_num(angular_error_deg(b.azimuth_deg, truth), nan=180.0)
        ok = err <= TOLERANCE_DEG
        closure = eng.post_filter.closure_residuals(b.xcorr_argmax_samples).max(axis=1)
        raw_ok = closure <= config.closure_tolerance_samples
        at_t = near(grid, peak, talker)
        at_n = near(grid, peak, tv_az)
        est_n = np.abs(angular_error_deg(b.azimuth_deg, np.full(truth.shape, tv_az))) <= 15
        sp, ns = speech, ~speech & b.active
        lv = b.level_db
        it = int(round((talker - grid[0]) / (grid[1] - grid[0]))) % grid.size
        iv = int(round((tv_az - grid[0]) / (grid[1] - grid[0]))) % grid.size
        loc = b.localization_likelihood
        print(
            f"s{s.seed} {','.join(s.tags):28s} snr {s.snr_db:4.1f} rt {s.rt60_s:.2f} "
            f"talker {talker:7.1f} tv {tv_az:7.1f} "
            f"(sep {abs(angular_error_deg(talker, tv_az)):5.1f}) "
            f"acc {100 * ok[sp].mean():5.1f} est-at-tv {est_n[sp].mean():.2f}"
        )
        wt = b.tracker_weight
        for name, m in (("speech", sp), ("no-sp", ns)):
            if not m.any():
                continue
            print(
                f"   {name:6s} n {m.sum():4d} level {np.median(lv[m]):6.1f} dB "
                f"(p10 {np.percentile(lv[m], 10):6.1f} p90 {np.percentile(lv[m], 90):6.1f}) "
                f"peak@talker {at_t[m].mean():.2f} peak@tv {at_n[m].mean():.2f} "
                f"rawok {raw_ok[m].mean():.2f} rawok&@t {(raw_ok & at_t)[m].mean():.2f} "
                f"rawok&@tv {(raw_ok & at_n)[m].mean():.2f} L(t)>L(tv) "
                f"{(loc[m, it] > loc[m, iv]).mean():.2f} weight {wt[m].mean():.2f}"
            )
        if args.v:
            for f in range(0, len(lv)):
                print(
                    f"    {f:4d} {'S' if sp[f] else '.'} lv {lv[f]:6.1f} w {wt[f]:4.2f} "
                    f"pk {grid[peak[f]]:6.0f} {'T' if at_t[f] else ('N' if at_n[f] else ' ')} "
                    f"{'ok' if raw_ok[f] else '--'} L(t) {loc[f, it]:5.2f} L(n) {loc[f, iv]:5.2f}"
                    f" est {b.azimuth_deg[f]:7.1f} {'+' if ok[f] else ('N' if est_n[f] else 'x')}"
                )


if __name__ == "__main__":
    main()
