"""Which per-frame peaks follow a walker: the slope of a line fitted to each map's peaks near
the walker, against its true 20 deg/s, in bench_multi's walk-past rooms (tune split).

Run: ``nice -n 10 python benchmarks/multi_velocity.py``. Tune split only (seeds 700000+).

For each room, in the walker's frames (its speech, gate weight >= 0.5) where it is more than
40 deg from the static talker (its own peak, not merged with the other's): per map, the share
of those frames with a candidate within 15 deg of the walker, the share where that candidate
is the frame's highest, the median signed error along the walk (negative: behind), and the
slope (deg/s) of a least-squares line through the candidates nearest the walker in the last
1 s before the talkers come within 40 deg and the first 1 s after they part. Maps: L(theta)
read from the Bayes posteriors (``post``) and from each pair's intensity at decay 0 (one
frame's likelihoods), 0.3, 0.5 and 0.7 (the tracker's candidates).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_multi import SPLITS, load_room, scenes
from multi_tracker_sweep import engine_hash, tracker_inputs
from scenarios import DEFAULT_CACHE

from sslviz.engine.config import EngineConfig
from sslviz.engine.engine import Engine
from sslviz.engine.localization import GridLocalizer
from sslviz.engine.multi import EXCLUSION_DEG, PairIntensity, PeakPicker

DECAYS = (0.0, 0.3, 0.5, 0.7)
APART_DEG = 40.0
NEAR_DEG = 15.0
WINDOW_FRAMES = 62  # 1 s of 16 ms frames


def _wrap(x: np.ndarray) -> np.ndarray:
    return (x + 180.0) % 360.0 - 180.0


def room_lines(room: dict, localizer: GridLocalizer) -> list[str]:
    """The report of one walk-past room (see the module docstring)."""
    picker = PeakPicker(room["grid"], float(room["step"]), 3, EXCLUSION_DEG)
    weight, truth, active = room["weight"], room["truth"], room["active"]
    maps = {"post": room["likelihood"].astype(np.float64)}
    for decay in DECAYS:
        spread = PairIntensity(decay).process(room["pair_likelihood"], weight)
        maps[f"int {decay}"] = localizer.from_posteriors(spread)
    n = len(weight)
    dt = float(room["frame_dt"])
    apart = np.abs(_wrap(truth[1] - truth[0])) > APART_DEG
    sel = (active[1] > 0) & (weight >= 0.5) & apart
    rows = np.arange(n)
    sign = float(np.sign(_wrap(truth[1][-1] - truth[1][0])))
    out = [f"  walker frames {int(sel.sum())}"]
    for name, m in maps.items():
        az, _ = picker.pick(m)
        err = _wrap(az - truth[1][:, None])
        err = np.where(np.isnan(err), np.inf, err)
        best = np.argmin(np.abs(err), axis=1)
        e = err[rows, best]
        ok = sel & (np.abs(e) <= NEAR_DEG)
        frames = np.flatnonzero(ok)
        slopes = []
        for before in (True, False):
            side = frames[frames < n // 2] if before else frames[frames >= n // 2]
            window = side[-WINDOW_FRAMES:] if before else side[:WINDOW_FRAMES]
            slope = "-"
            if len(window) > 10:
                u = np.degrees(np.unwrap(np.radians(az[window, best[window]])))
                slope = f"{np.polyfit(window * dt, u, 1)[0]:+.1f}"
            slopes.append(slope)
        total = max(int(sel.sum()), 1)
        lag = float(np.median(e[ok] * sign)) if ok.any() else float("nan")
        highest = (ok & (best == 0)).sum() / total
        out.append(
            f"  {name:8s} near {ok.sum() / total:.2f}  highest {highest:.2f}  error along the"
            f" walk {lag:+.1f} deg  slope before {slopes[0]}, after {slopes[1]} deg/s"
        )
    return out


def main() -> int:
    code = engine_hash()
    localizer: GridLocalizer | None = None
    for spec in scenes(False, SPLITS["tune"]):
        if spec.kind != "walk":
            continue
        room = tracker_inputs(spec, DEFAULT_CACHE, code)
        if localizer is None:
            geometry = load_room(spec, DEFAULT_CACHE).room.geometry
            localizer = Engine(geometry, EngineConfig.best(max_sources=2)).localizer
        true_slope = 20.0 * np.sign(spec.separation_deg)
        print(f"walk seed {spec.seed} (walker's true slope {true_slope:+.0f} deg/s)")
        for line in room_lines(room, localizer):
            print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
