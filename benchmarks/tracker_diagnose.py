"""Where best mode's tracker goes wrong, room by room (tune split only unless told otherwise).

For each room of the chosen groups: accuracy, median error, and the wrong speech frames split
by what they point at. The interferer's direction of a point-noise room is estimated from the
room's own audio, as the L(theta) peak most frequent over the frames without the talker's speech
(the benchmark's clean-source mask: a diagnostic may use it, the engine never does); a wrong
frame within 15 deg of it "points at the noise". Runs of wrong frames are listed with times.

    PYTHONPATH=. python3 benchmarks/tracker_diagnose.py [--groups point moving] [--split tune]
        [--set field=value ...]
"""

from __future__ import annotations

import argparse
import ast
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
from sslviz.simulate.scenarios import load


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[(start, stop), ...]`` of the True runs of a ``(F,)`` bool mask."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def diagnose(config: EngineConfig, groups: list[str], split: str, verbose: bool) -> None:
    total_wrong = total = 0
    for s in scenarios(False, SPLITS[split]):
        if s.group not in groups:
            continue
        room = load(s, DEFAULT_CACHE)
        batch = Engine(room.geometry, config).process(room.audio)
        truth, speech = frame_truth(room.truth_deg, room.speech, batch.center_sample)
        err = np.nan_to_num(angular_error_deg(batch.azimuth_deg, truth), nan=180.0)
        wrong = speech & (err > TOLERANCE_DEG)
        grid = batch.azimuth_grid_deg
        peak = grid[np.argmax(batch.localization_likelihood, axis=1)]
        # The interferer: the modal L(theta) peak over loud frames without the talker.
        quiet = ~speech & batch.active
        noise_dir = np.nan
        if quiet.sum() > 10:
            peaks = np.argmax(batch.localization_likelihood[quiet], axis=1)
            hist = np.bincount(peaks, minlength=grid.size)
            kernel = np.ones(11)
            smooth = np.convolve(np.concatenate([hist[-5:], hist, hist[:5]]), kernel, "valid")
            noise_dir = float(grid[np.argmax(smooth)])
        off_noise = angular_error_deg(batch.azimuth_deg, np.full_like(truth, noise_dir))
        at_noise = wrong & (off_noise <= TOLERANCE_DEG)
        n_sp = int(speech.sum())
        total += n_sp
        total_wrong += int(wrong.sum())
        talk = float(np.nanmedian(truth[speech])) if not s.moving else np.nan
        tag = ",".join(t for t in s.tags)
        print(
            f"{s.group:8s} s{s.seed} {tag:18s} snr {s.snr_db:5.1f} rt {s.rt60_s:.2f} "
            f"acc {100 * (1 - wrong.sum() / max(n_sp, 1)):5.1f} med {np.median(err[speech]):4.1f} "
            f"wrong {int(wrong.sum()):3d}/{n_sp} at-noise {int(at_noise.sum()):3d} "
            f"talker {talk:7.1f} noise {noise_dir:7.1f} "
            f"peak-at-talker {np.mean(angular_error_deg(peak[speech], truth[speech]) <= 15):.2f}"
        )
        if verbose:
            t = batch.center_time_s
            for a, b in runs(wrong):
                if b - a < 3:
                    continue
                seg = batch.azimuth_deg[a:b]
                est = float(np.nanmedian(seg)) if np.isfinite(seg).any() else np.nan
                print(
                    f"    wrong {t[a]:5.2f}-{t[b - 1]:5.2f} s  est {est:7.1f}  truth "
                    f"{np.median(truth[a:b]):7.1f}"
                )
    print(f"all: {100 * (1 - total_wrong / max(total, 1)):.1f} % of {total} speech frames")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--groups", nargs="+", default=["point"])
    ap.add_argument("--split", choices=tuple(SPLITS), default="tune")
    ap.add_argument("--set", nargs="*", default=[], help="best() overrides, field=value")
    ap.add_argument("-v", "--verbose", action="store_true", help="list the runs of wrong frames")
    args = ap.parse_args()
    overrides: dict[str, Any] = {}
    for item in args.set:
        name, value = item.split("=", 1)
        try:
            overrides[name] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            overrides[name] = value
    diagnose(EngineConfig.best(**overrides), args.groups, args.split, args.verbose)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
