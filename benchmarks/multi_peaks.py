"""Where a talker is lost before the tracker: is it a candidate of L(theta), and is its delay a
mode of each pair's distribution? bench_multi's tune rooms, the per-pair maps side by side.

Run: ``nice -n 10 python benchmarks/multi_peaks.py [--kinds overlap] [--seps 120] [--quick]``.

Tune split only (the held-out rooms are for bench_multi's final figures). Each room runs the
K = 2 engine once; its per-pair likelihoods ``(F, P, D)`` (this frame's tempered correlation),
Bayes posteriors and correlations are recorded, and the other per-pair filters below are run
offline on the same likelihoods. For each map, over the frames where a source is active (its
own clean speech activity) and the gate's weight is at least 0.9:

- ``cand``: a candidate of :class:`~sslviz.engine.multi.candidates.PeakPicker` (3 peaks,
  20 deg suppression, strength >= the tracker's ``min_strength``) lies within 15 deg of it;
- ``first``: the highest peak does;
- ``pair``: per pair, the map has a local maximum within 1 sample of the source's delay at
  >= half the pair's highest value (mean over the 3 pairs);
- ``tie``: share of those frames where some pair's delays of the two sources are within 1
  sample of each other (one mode serves both there).

Per-pair maps: ``posterior`` (the engine's Bayes filter: the product of every frame's
likelihood, one motion model), ``likelihood`` (this frame's alone), ``xcorr``, and, run
offline on the likelihoods, ``mix e`` (the Bayes filter with ``e`` of the prior's mass spread
over all states each frame) and ``sum a`` (an intensity: the recursive mean of the
likelihoods, decay ``a`` a frame, blurred by the motion model; each source keeps mass in
proportion to how often it is heard, not to whether it won the last frames).
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_multi import SPLITS, group_of, load_room, scenes
from scenarios import DEFAULT_CACHE

from sslviz.analysis.multi_evaluation import frame_sources
from sslviz.engine.config import EngineConfig
from sslviz.engine.engine import Engine
from sslviz.engine.localization import angular_error_deg
from sslviz.engine.multi import EXCLUSION_DEG, MultiTrackerParams, PeakPicker

MIN_WEIGHT = 0.9
TOLERANCE_DEG = 15.0


def mix_filter(like: np.ndarray, weight: np.ndarray, transition: np.ndarray, eps: float):
    """``(F, P, D)`` likelihoods -> posteriors of a Bayes filter whose prior keeps ``eps`` of
    its mass uniform (only frames of weight > 0 count, as the engine's gate)."""
    n_f, n_p, n_d = like.shape
    post = np.full((n_p, n_d), 1.0 / n_d)
    out = np.empty_like(like)
    for f in range(n_f):
        if weight[f] > 0:
            prior = post @ transition
            prior = (1 - eps) * prior + eps / n_d
            post = prior * like[f]
            post /= post.sum(axis=1, keepdims=True)
        out[f] = post
    return out


def sum_filter(
    like: np.ndarray, weight: np.ndarray, transition: np.ndarray | None, decay: float
) -> np.ndarray:
    """``(F, P, D)`` likelihoods -> a recursive mean of them (each frame's weight w counts,
    ``decay`` per full-weight frame), blurred by the motion model each frame."""
    n_f, n_p, n_d = like.shape
    state = np.full((n_p, n_d), 1.0 / n_d)
    out = np.empty_like(like)
    for f in range(n_f):
        w = weight[f]
        if w > 0:
            a = 1.0 - (1.0 - decay) * w
            blurred = state if transition is None else state @ transition
            state = a * blurred + (1.0 - a) * like[f]
        out[f] = state
    return out


def record(spec: Any, cache: Path) -> dict[str, Any]:
    loaded = load_room(spec, cache)
    room = loaded.room
    engine = Engine(room.geometry, EngineConfig.best(max_sources=2))
    seen: list[Any] = []
    delays = engine._delays

    def hook(frames: np.ndarray, active: np.ndarray) -> Any:
        d = delays(frames, active)
        seen.append(d)
        return d

    engine._delays = hook  # type: ignore[method-assign]
    weights: list[np.ndarray] = []
    process = engine.multi.process  # type: ignore[union-attr]

    def mhook(posterior, level_db, weight, lead, likelihood=None):  # type: ignore[no-untyped-def]
        weights.append(np.array(weight, dtype=np.float64))
        return process(posterior, level_db, weight, lead, likelihood)

    engine.multi.process = mhook  # type: ignore[union-attr,method-assign]
    batch = engine.process(room.audio)
    ftruth, factive = frame_sources(loaded.truth_deg, loaded.active, batch.center_sample)
    return {
        "engine": engine,
        "like": np.concatenate([d.likelihood for d in seen]),
        "posterior": np.concatenate([d.posterior for d in seen]),
        "xcorr": np.concatenate([d.xcorr for d in seen]),
        "weight": np.concatenate(weights),
        "truth": ftruth,
        "active": factive,
    }


def score_map(
    pair_map: np.ndarray, rec: dict[str, Any], picker: PeakPicker, min_strength: float
) -> dict[str, np.ndarray]:
    """Per source ``(S,)`` counts of cand/first/pair hits and frames, for one per-pair map."""
    engine = rec["engine"]
    loc = engine.localizer
    lmap = loc.from_posteriors(np.maximum(pair_map, 0.0))
    az, st = picker.pick(lmap)
    az = np.where(st >= min_strength, az, np.nan)
    truth, active = rec["truth"], rec["active"]
    ok = rec["weight"] >= MIN_WEIGHT
    lags = engine.lags_samples
    n_src = truth.shape[0]
    out = {k: np.zeros(n_src) for k in ("cand", "first", "pair", "tie", "n")}
    grid = loc.azimuth_grid_deg
    # local maxima of each pair's map, at >= half its max
    m = pair_map
    left = np.concatenate([m[:, :, :1], m[:, :, :-1]], axis=2)
    right = np.concatenate([m[:, :, 1:], m[:, :, -1:]], axis=2)
    is_mode = (m >= left) & (m >= right) & (m >= 0.5 * m.max(axis=2, keepdims=True))
    delay_of = np.full((n_src, truth.shape[1], loc.grid_delays_samples.shape[1]), np.nan)
    for s in range(n_src):
        idx = np.argmin(angular_error_deg(grid[None, :], np.nan_to_num(truth[s])[:, None]), axis=1)
        delay_of[s] = loc.grid_delays_samples[idx]  # (F, P)
    tie = np.any(np.abs(delay_of[0] - delay_of[-1]) <= 1.0, axis=1) if n_src > 1 else None
    for s in range(n_src):
        frames = np.flatnonzero(active[s] & ok)
        if not frames.size:
            continue
        err = angular_error_deg(az[frames], truth[s, frames, None])
        err = np.where(np.isnan(err), np.inf, err)
        out["cand"][s] = np.sum(err.min(axis=1) <= TOLERANCE_DEG)
        out["first"][s] = np.sum(err[:, 0] <= TOLERANCE_DEG)
        near = np.abs(lags[None, None, :] - delay_of[s, frames][:, :, None]) <= 1.0  # (f, P, D)
        out["pair"][s] = np.sum(np.mean(np.any(near & is_mode[frames], axis=2), axis=1))
        if tie is not None:
            out["tie"][s] = np.sum(tie[frames])
        out["n"][s] = frames.size
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", default="overlap")
    ap.add_argument("--seps", default="30,60,120")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    ap.add_argument("--mix", default="0.01,0.05")
    ap.add_argument("--sum", default="0.9,0.95")
    ap.add_argument("-v", "--verbose", action="store_true", help="every room")
    args = ap.parse_args(argv)
    kinds, seps = set(args.kinds.split(",")), {float(s) for s in args.seps.split(",")}
    specs = [
        s
        for s in scenes(args.quick, SPLITS["tune"])
        if s.kind in kinds
        and (s.kind not in ("overlap", "alternate") or abs(s.separation_deg) in seps)
    ]
    min_strength = MultiTrackerParams().min_strength
    totals: dict[tuple[str, str], dict[str, np.ndarray]] = defaultdict(dict)
    for spec in specs:
        rec = record(spec, args.cache)
        eng = rec["engine"]
        grid, step = eng.localizer.azimuth_grid_deg, eng.localizer.step_deg
        picker = PeakPicker(grid, step, 3, EXCLUSION_DEG)
        maps = {"posterior": rec["posterior"], "likelihood": rec["like"], "xcorr": rec["xcorr"]}
        transition = eng.bayes.transition
        for e in (float(x) for x in args.mix.split(",") if x):
            maps[f"mix {e:g}"] = mix_filter(rec["like"], rec["weight"], transition, e)
        for a in (float(x) for x in args.sum.split(",") if x):
            maps[f"sum {a:g}"] = sum_filter(rec["like"], rec["weight"], transition, a)
            maps[f"ema {a:g}"] = sum_filter(rec["like"], rec["weight"], None, a)
            xc = np.maximum(rec["xcorr"], 0.0)
            maps[f"xsum {a:g}"] = sum_filter(xc, rec["weight"], transition, a)
        group = group_of(spec)
        for name, m in maps.items():
            sc = score_map(m, rec, picker, min_strength)
            tot = totals[(group, name)]
            for k, v in sc.items():
                tot[k] = tot.get(k, 0) + v
            if args.verbose:
                n = np.maximum(sc["n"], 1)
                print(
                    f"{spec.kind} {spec.separation_deg:+.0f} {spec.distance_m:g} m "
                    f"rt{spec.rt60_s:g} seed {spec.seed} {name:11s} cand "
                    + " / ".join(f"{100 * c:.0f}" for c in sc["cand"] / n)
                    + " first "
                    + " / ".join(f"{100 * c:.0f}" for c in sc["first"] / n)
                    + " pair "
                    + " / ".join(f"{100 * c:.0f}" for c in sc["pair"] / n)
                    + " tie "
                    + " / ".join(f"{100 * c:.0f}" for c in sc["tie"] / n)
                )
    print(f"{len(specs)} tune rooms; per source A / B, % of active frames (weight >= {MIN_WEIGHT})")
    print(f"{'group':24s} {'map':11s} {'cand':>13s} {'first':>13s} {'pair':>13s} {'tie':>9s}")
    for (group, name), t in sorted(totals.items()):
        n = np.maximum(t["n"], 1)

        def fmt(v: np.ndarray, n: np.ndarray = n) -> str:
            return " / ".join(f"{100 * x:5.1f}" for x in v / n)

        print(
            f"{group:24s} {name:11s} {fmt(t['cand']):>13s} {fmt(t['first']):>13s} "
            f"{fmt(t['pair']):>13s} {100 * t['tie'][-1] / n[-1]:8.1f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
