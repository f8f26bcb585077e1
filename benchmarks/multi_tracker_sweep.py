"""Tune the K = 2 tracker fast: bench_multi's tune rooms, the tracker alone, one knob at a time.

Run: ``nice -n 10 python benchmarks/multi_tracker_sweep.py [--set gate_deg=12,18 ...]
[--candidates posterior,hybrid] [--decay 0.95] [--kinds overlap,walk] [--quick] [-v]``.

What feeds the tracker (L(theta) read from the posteriors, each pair's frame likelihoods
that the intensity map is made of, the frame weights, the single-source estimate) does not
depend on :class:`MultiTrackerParams`, so the engine runs
once per room and its tracker inputs are cached (``multi-inputs/`` in bench_multi's cache,
keyed by the room and a hash of every ``sslviz/engine`` source but the multi-source modules
that do not shape them); each
setting then re-runs only the candidate maps, the peak picker and the tracker.
``--candidates`` lists the candidate maps to try (``CANDIDATE_MAPS`` of
:mod:`sslviz.engine.multi`), each with every setting.
Tune split only (seeds 700000+): the held-out rooms are for bench_multi's final figures.

Each ``--set NAME=V1,V2`` tries every value alone against the defaults; each
``--combo "NAME=V;NAME=V"`` one setting of several knobs together. Per setting it prints
bench_multi's pooled figures: over the multi-source rooms the share of active frames with a
track (both sources), false tracks and id switches per minute; on the single-talker rooms the
share with a track within 15 deg at K = 2 (K = 1's in the header), false tracks and switches;
``-v`` adds every room group.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import itertools
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_multi import FS, SPLITS, group_of, load_room, run_sslviz, scenes, singles
from scenarios import DEFAULT_CACHE

from sslviz.analysis.multi_evaluation import MultiScore, frame_sources, score_tracks
from sslviz.engine.config import EngineConfig
from sslviz.engine.engine import Engine
from sslviz.engine.localization import GridLocalizer
from sslviz.engine.multi import (
    CHECK_SHARE,
    EXCLUSION_DEG,
    INTENSITY_DECAY,
    MultiTracker,
    MultiTrackerParams,
    PairIntensity,
    PeakPicker,
)
from sslviz.engine.multi.candidates import compose
from sslviz.simulate import multi_scenes
from sslviz.simulate import scenarios as single_scenarios
from sslviz.simulate.cache import save_npz
from sslviz.simulate.multi_scenes import Scene

ENGINE = Path(__file__).resolve().parents[1] / "sslviz" / "engine"
# The multi-source modules the cached inputs do not depend on: the tracker's, and the
# candidate maps' (this script re-runs those itself). The gate in ``multi/__init__.py`` is
# paper mode's only, and these inputs are best mode's.
TRACKER_MODULES = {
    "tracker.py",
    "association.py",
    "lifecycle.py",
    "track.py",
    "params.py",
    "candidates.py",
    "intensity.py",
    "__init__.py",
}


def engine_hash() -> str:
    """12 hex digits over the engine's sources that shape the tracker's inputs."""
    digest = hashlib.sha256(b"multi-inputs-v2")
    for path in sorted(ENGINE.rglob("*.py")):
        if not (path.parent.name == "multi" and path.name in TRACKER_MODULES):
            digest.update(str(path.relative_to(ENGINE)).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:12]


def tracker_inputs(spec: Any, cache: Path, code: str) -> dict[str, Any]:
    """One room's tracker inputs, frame truth and K = 1 tracks (cached)."""
    is_scene = isinstance(spec, Scene)
    key = multi_scenes.cache_key(spec) if is_scene else single_scenarios.cache_key(spec)
    path = cache / "multi-inputs" / f"{key}-{code}.npz"
    if path.exists():
        with np.load(path) as z:
            return {name: z[name] for name in z.files}
    loaded = load_room(spec, cache)
    room, truth, active = loaded.room, loaded.truth_deg, loaded.active
    engine = Engine(room.geometry, EngineConfig.best(max_sources=2))
    multi = engine.multi
    assert multi is not None
    maps: list[np.ndarray] = []
    pair_like: list[np.ndarray] = []
    rows: list[tuple[np.ndarray, np.ndarray]] = []
    candidates, run = multi.candidates, multi.tracker.run

    def record_candidates(
        posterior: np.ndarray, weight: np.ndarray, likelihood: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        maps.append(np.asarray(engine.localizer.from_posteriors(posterior), dtype=np.float32))
        assert likelihood is not None
        pair_like.append(np.array(likelihood, dtype=np.float64))
        return candidates(posterior, weight, likelihood)

    def record_run(az: np.ndarray, st: np.ndarray, w: np.ndarray, lead: np.ndarray) -> Any:
        rows.append((np.array(w, dtype=np.float64), np.array(lead, dtype=np.float64)))
        return run(az, st, w, lead)

    multi.candidates = record_candidates  # type: ignore[method-assign]
    multi.tracker.run = record_run  # type: ignore[method-assign]
    batch = engine.process(room.audio)
    k1 = run_sslviz(room.audio, room.geometry, 1)
    ftruth, factive = frame_sources(truth, active, batch.center_sample)
    out = {
        "likelihood": np.concatenate(maps),
        "pair_likelihood": np.concatenate(pair_like),
        "weight": np.concatenate([r[0] for r in rows]),
        "lead": np.concatenate([r[1] for r in rows]),
        "center": batch.center_sample,
        "truth": ftruth,
        "active": factive,
        "k1_azimuth": k1.azimuth_deg,
        "k1_id": k1.ids,
        "grid": engine.localizer.azimuth_grid_deg,
        "step": np.float64(engine.localizer.step_deg),
        "frame_dt": np.float64(engine.config.hop_samples / engine.config.sample_rate_hz),
    }
    save_npz(path, **out)
    return out


def score(room: dict[str, Any], az: np.ndarray, ids: np.ndarray) -> MultiScore:
    frame_s = float(np.median(np.diff(room["center"]))) / FS
    n_src = room["truth"].shape[0]
    labels = ("talker",) if n_src == 1 else ("A", "B")
    return score_tracks(az, room["truth"], room["active"], frame_s, labels, ids)


def pick_candidates(
    room: dict[str, Any], mode: str, decay: float, check: float, localizer: GridLocalizer
) -> tuple[np.ndarray, np.ndarray]:
    """One room's ``(F, C)`` candidates from the map ``mode`` (as ``MultiSource``)."""
    picker = PeakPicker(room["grid"], float(room["step"]), 3, EXCLUSION_DEG)
    post = room["likelihood"].astype(np.float64)
    if mode == "posterior":
        return picker.pick(post)
    spread = PairIntensity(decay).process(room["pair_likelihood"], room["weight"])
    return compose(mode, picker, post, localizer.from_posteriors(spread), check)


def evaluate(
    rooms: list[tuple[str, dict[str, Any]]], params: MultiTrackerParams, mode: str
) -> dict:
    """``{group: MultiScore}`` of the tracker with ``params`` on every room, candidates from
    the map ``mode``."""
    groups: dict[str, MultiScore] = {}
    for group, room in rooms:
        cands, strength = room["candidates"][mode]
        # The posterior's candidates, as velocity measurements (``velocity_from``)
        velocity = room["candidates"]["posterior"][0]
        ids, az, _, _, _ = MultiTracker(2, float(room["frame_dt"]), params).run(
            cands, strength, room["weight"], room["lead"], velocity
        )
        groups.setdefault(group, MultiScore()).add(score(room, az, ids))
    return groups


def line(groups: dict[str, MultiScore]) -> str:
    multi = MultiScore()
    for g, s in groups.items():
        if g != "single":
            multi.add(s)
    parts = []
    if multi.frames:
        parts.append(
            f"multi: {100 * multi.detection_of(list(multi.frames)):.1f} % tracked, "
            f"{multi.false_per_min:.2f} false/min, {multi.switches_per_min:.2f} switches/min"
        )
    if "single" in groups:
        s = groups["single"]
        parts.append(
            f"single: {100 * s.detection('talker'):.2f} %, {s.false_per_min:.2f} false/min, "
            f"{s.switches_per_min:.2f} switches/min"
        )
    return "; ".join(parts)


def parse_sets(items: Sequence[str]) -> list[tuple[str, Any]]:
    """``NAME=V1,V2`` -> ``[(NAME, V1), (NAME, V2)]``, each value of the field's type."""
    fields = {f.name: f for f in dataclasses.fields(MultiTrackerParams)}
    defaults = MultiTrackerParams()
    out: list[tuple[str, Any]] = []
    for item in items:
        name, _, values = item.partition("=")
        if name not in fields:
            raise SystemExit(f"multi_tracker_sweep: no tracker parameter {name!r}")
        kind = type(getattr(defaults, name))
        for v in values.split(","):
            out.append((name, v.lower() in ("1", "true", "yes") if kind is bool else kind(v)))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", action="append", default=[], help="NAME=V1,V2 (repeatable)")
    ap.add_argument(
        "--combo", action="append", default=[], help="NAME=V;NAME=V: knobs set together"
    )
    ap.add_argument("--kinds", default="overlap,alternate,walk,fan,tv,single")
    ap.add_argument("--candidates", default="posterior", help="maps, comma-separated")
    ap.add_argument("--decay", type=float, default=INTENSITY_DECAY, help="intensity decay")
    ap.add_argument("--check", type=float, default=CHECK_SHARE, help="checked: share")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    ap.add_argument("-v", "--verbose", action="store_true", help="every room group")
    args = ap.parse_args(argv)
    settings: list[tuple[str, Any]] = [(n, {n: v}) for n, v in parse_sets(args.set)]
    for combo in args.combo:
        knobs = dict(parse_sets(combo.split(";")))
        settings.append((combo, knobs))
    kinds = set(args.kinds.split(","))
    seed0 = SPLITS["tune"]
    specs: list[Any] = [s for s in scenes(args.quick, seed0) if s.kind in kinds]
    if "single" in kinds:
        specs += singles(args.quick, seed0)
    code = engine_hash()
    rooms = []
    k1 = MultiScore()
    modes = args.candidates.split(",")
    localizer: GridLocalizer | None = None
    for spec in specs:
        room = tracker_inputs(spec, args.cache, code)
        if localizer is None:
            geometry = load_room(spec, args.cache).room.geometry
            localizer = Engine(geometry, EngineConfig.best(max_sources=2)).localizer
        room["candidates"] = {
            m: pick_candidates(room, m, args.decay, args.check, localizer)
            for m in {*modes, "posterior"}
        }
        if isinstance(spec, Scene):
            rooms.append((group_of(spec), room))
        else:
            rooms.append(("single", room))
            k1.add(score(room, room["k1_azimuth"], room["k1_id"]))
    print(f"{len(rooms)} tune rooms", end="")
    if k1.frames:
        print(f"; single talker at K = 1: {100 * k1.detection('talker'):.2f} % tracked", end="")
    print()
    base = MultiTrackerParams()
    for mode, (name, knobs) in itertools.product(modes, [("defaults", None), *settings]):
        params = base if knobs is None else dataclasses.replace(base, **knobs)
        groups = evaluate(rooms, params, mode)
        label = name if knobs is None or name not in knobs else f"{name}={knobs[name]}"
        print(f"[{mode}] {label}: {line(groups)}")
        if args.verbose:
            for g, s in sorted(groups.items()):
                det = " / ".join(f"{100 * s.detection(lab):.1f}" for lab in s.frames)
                print(
                    f"    {g:22s} {det} %, {s.false_per_min:.1f} false/min, "
                    f"{s.switches_per_min:.1f} switches/min"
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
