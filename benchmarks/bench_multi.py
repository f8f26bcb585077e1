"""Several sources on simulated rooms: sslviz K = 2 and K = 1, pyroomacoustics num_src = 2.

Run: ``nice -n 10 python benchmarks/bench_multi.py [--split tune] [--quick] [--kinds walk,single]
[--jobs 2] [--cache DIR] [--no-pra]``.

Two splits of the same rooms on disjoint seeds: ``held-out`` (the default, seeds >= 800000, which
no tuning looks at) and ``tune`` (seeds 700000-751203, the only one tuning may look at;
``benchmarks/multi_diagnose.py`` classifies its false tracks and id switches).
Rooms (:mod:`sslviz.simulate.multi_scenes` renders them, one :func:`sslviz.simulate.simulate`
call per source in the same room), 6 s each, the 20 cm triangle, white noise at 14 dB SNR
against talker A, RT60 0.3 and 0.6 s (quick: 0.3), azimuth of A drawn from the seed, B on a
random side:

- ``overlap``: two static talkers (own voices) talking at once most of the time, 30/60/120 deg
  apart, both at 1, 2 or 3 m (quick: 1 and 2 m), equal level at the array;
- ``alternate``: the same, taking turns;
- ``walk``: A static at 1.5 m, B at 2.5 m walking past A along an arc (from 60 deg on one side to
  60 deg on the other in 6 s, 20 deg/s), both talking;
- ``fan`` / ``tv``: A talking at 1.5 m, a fan (pink noise + 90 Hz hum) or a TV (3-voice babble)
  at 2.5 m, 60-120 deg away, 6 dB below A at the array;
- ``single``: one talker (:class:`sslviz.simulate.scenarios.Scenario`), at 1, 2, 3 m, for K = 2
  against K = 1.

Scores (:mod:`sslviz.analysis.multi_evaluation`): per source, the share of its active frames
(its own clean-source activity) with a track within +-15 deg (one track per source); false
tracks per minute (a run of >= 0.5 s of one track near no present source; a source is present
until 3 s after its activity); id switches per minute. pyroomacoustics' SRP-PHAT and NormMUSIC
get ``num_src=2`` and, for every second sslviz frame, the STFTs of the 7 sslviz frames (512
samples, Hann, hop 256) centred on it (128 ms, as the single-source benchmark's snapshot),
300-3500 Hz, 1 deg grid; each returned direction is a slot (they have no ids: no id switches).
sslviz K = 1's single track has the single-source estimate's id (0 whenever it has one).
Rooms and pyroomacoustics' estimates are cached (``~/.cache/sslviz-bench`` or ``--cache``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from scenarios import DEFAULT_CACHE

from sslviz.analysis.evaluation import TOLERANCE_DEG, GroupScore
from sslviz.analysis.multi_evaluation import MultiScore, frame_sources, score_tracks
from sslviz.engine.config import EngineConfig
from sslviz.engine.engine import Engine
from sslviz.engine.localization import wrap_deg
from sslviz.simulate import multi_scenes
from sslviz.simulate import scenarios as single_scenarios
from sslviz.simulate.cache import save_npz
from sslviz.simulate.multi_scenes import Scene
from sslviz.simulate.scenarios import Scenario

FS = 16000
HOP = 256
SEED0 = 800_000  # held out: no tuning looks at these rooms
SPLITS = {"tune": 700_000, "held-out": SEED0}
PRA_METHODS = ("SRP", "NormMUSIC")
PRA_NFFT = 512
PRA_SNAPSHOTS = 7
PRA_BAND_HZ = (300.0, 3500.0)
PRA_STRIDE = 2
METHODS = ("sslviz K=2", "sslviz K=1", "SRP-PHAT num_src=2", "NormMUSIC num_src=2")


# ------------------------------------------------------------------------------------ rooms


def scenes(quick: bool, seed0: int = SEED0) -> list[Scene]:
    """The multi-source rooms (see the module docstring), seeds from ``seed0``."""
    rt60s = (0.3,) if quick else (0.3, 0.6)
    dists = (1.0, 2.0) if quick else (1.0, 2.0, 3.0)
    out: list[Scene] = []
    seed = seed0
    for r, rt60 in enumerate(rt60s):
        for kind in ("overlap", "alternate"):
            for sep in (30.0, 60.0, 120.0):
                for dist in dists:
                    seed = (
                        seed0
                        + 1000 * r
                        + 100 * (kind == "alternate")
                        + int(sep) // 10
                        + int(10 * dist)
                    )
                    rng = np.random.default_rng(seed)
                    az = float(rng.uniform(-180, 180))
                    side = 1.0 if rng.random() < 0.5 else -1.0
                    out.append(
                        Scene(f"{kind}", kind, az, side * sep, dist, rt60, seed)  # type: ignore[arg-type]
                    )
        walks = 1 if quick else 2
        for k in range(walks):
            seed = seed0 + 1000 * r + 300 + k
            az = float(np.random.default_rng(seed).uniform(-180, 180))
            out.append(Scene("walk", "walk", az, 60.0 if k == 0 else -60.0, 1.5, rt60, seed, 2.5))
        for kind in ("fan", "tv"):
            for k in range(1 if quick else 2):
                seed = seed0 + 1000 * r + 400 + 10 * (kind == "tv") + k
                rng = np.random.default_rng(seed)
                az = float(rng.uniform(-180, 180))
                sep = float(rng.uniform(60, 120)) * (1.0 if rng.random() < 0.5 else -1.0)
                out.append(Scene(kind, kind, az, sep, 1.5, rt60, seed, 2.5, level_b_db=-6.0))  # type: ignore[arg-type]
    return out


def singles(quick: bool, seed0: int = SEED0) -> list[Scenario]:
    """Single-talker rooms for K = 2 against K = 1 (seeds from ``seed0 + 50000``)."""
    rt60s = (0.3,) if quick else (0.3, 0.6)
    out = []
    for r, rt60 in enumerate(rt60s):
        for d, dist in enumerate((1.0, 2.0, 3.0)):
            for k in range(2 if quick else 4):
                seed = seed0 + 50_000 + 1000 * r + 100 * d + k
                az = float(np.random.default_rng(seed).uniform(-180, 180))
                out.append(Scenario("single", "triangle", dist, round(az, 1), rt60, seed))
    return out


# ---------------------------------------------------------------------------------- methods


@dataclass
class Tracks:
    """One method's tracks on one room: ``azimuth_deg`` ``(F, K)``, ``ids`` or None."""

    center_sample: np.ndarray
    azimuth_deg: np.ndarray
    ids: np.ndarray | None
    single_deg: np.ndarray | None = None  # sslviz: the single-source azimuth_deg column
    seconds: float = 0.0


def run_sslviz(audio: np.ndarray, geometry: Any, k: int) -> Tracks:
    engine = Engine(geometry, EngineConfig.best(max_sources=k))
    t0 = time.process_time()
    b = engine.process(audio)
    seconds = time.process_time() - t0
    return Tracks(b.center_sample, b.track_azimuth_deg, b.track_id, b.azimuth_deg, seconds)


def _pra_key(room_key: str, method: str) -> str:
    payload = json.dumps(
        [room_key, method, PRA_NFFT, PRA_SNAPSHOTS, PRA_BAND_HZ, PRA_STRIDE, "num_src2-v1"]
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:20]


def run_pra(
    method: str, audio: np.ndarray, geometry: Any, room_key: str, cache: Path | None
) -> Tracks:
    """pyroomacoustics ``method``, num_src=2, on the sslviz frames around every 2nd frame."""
    path = None if cache is None else cache / "pra-multi" / f"{_pra_key(room_key, method)}.npz"
    if path is not None and path.exists():
        with np.load(path) as z:
            return Tracks(z["center"], z["azimuth"], None, None, float(z["seconds"]))
    import pyroomacoustics as pra
    from scipy.signal import get_window

    n_frames = (audio.shape[0] - PRA_NFFT) // HOP + 1
    centers = (np.arange(n_frames) * HOP + PRA_NFFT // 2)[::PRA_STRIDE]
    pos = geometry.positions_m - geometry.centroid_m
    doa = pra.doa.algorithms[method](
        pos[:, :2].T, FS, PRA_NFFT, c=343.0, num_src=2, azimuth=np.deg2rad(np.arange(360.0))
    )
    win = get_window("hann", PRA_NFFT)[:, None]
    half = PRA_SNAPSHOTS // 2
    pad = half * HOP + PRA_NFFT // 2
    padded = np.pad(audio, ((pad, pad), (0, 0)))
    out = np.full((centers.size, 2), np.nan)
    t0 = time.process_time()
    for i, c in enumerate(centers):
        starts = c + pad - PRA_NFFT // 2 + HOP * np.arange(-half, half + 1)
        spec = np.stack([np.fft.rfft(padded[s : s + PRA_NFFT] * win, axis=0) for s in starts])
        doa.locate_sources(spec.transpose(2, 1, 0), freq_range=list(PRA_BAND_HZ))  # (M, bins, S)
        found = np.rad2deg(np.atleast_1d(doa.azimuth_recon))[:2]
        out[i, : found.size] = found
    seconds = time.process_time() - t0
    out = wrap_deg(out)
    if path is not None:
        save_npz(path, compressed=False, center=centers, azimuth=out, seconds=np.float64(seconds))
    return Tracks(centers, out, None, None, seconds)


# ------------------------------------------------------------------------------- evaluation


@dataclass(frozen=True)
class LoadedRoom:
    """A benchmark room with its per-source truth: ``(S, n)`` azimuths and activity."""

    room: Any  # multi_scenes.MultiRoom or scenarios.Room: .audio, .geometry
    truth_deg: np.ndarray
    active: np.ndarray
    labels: tuple[str, ...]
    key: str


def load_room(spec: Any, cache: Path | None) -> LoadedRoom:
    """A two-source scene or a single-talker room (one source, "talker"), from the cache."""
    if isinstance(spec, Scene):
        room = multi_scenes.load(spec, cache)
        return LoadedRoom(
            room, room.truth_deg, room.active, room.labels, multi_scenes.cache_key(spec)
        )
    sroom = single_scenarios.load(spec, cache)
    return LoadedRoom(
        sroom,
        sroom.truth_deg[None],
        sroom.speech[None],
        ("talker",),
        single_scenarios.cache_key(spec),
    )


def _work(task: tuple[Any, bool, Path | None]) -> tuple[Any, dict[str, Any]]:
    """Score every method on one room; returns (room, {method: MultiScore or extra})."""
    room_spec, with_pra, cache = task
    out: dict[str, Any] = {}
    loaded = load_room(room_spec, cache)
    room, truth, active, labels, key = (
        loaded.room,
        loaded.truth_deg,
        loaded.active,
        loaded.labels,
        loaded.key,
    )
    runs: dict[str, Tracks] = {
        "sslviz K=2": run_sslviz(room.audio, room.geometry, 2),
        "sslviz K=1": run_sslviz(room.audio, room.geometry, 1),
    }
    if with_pra and isinstance(room_spec, Scene):
        for method, name in zip(PRA_METHODS, METHODS[2:], strict=True):
            runs[name] = run_pra(method, room.audio, room.geometry, key, cache)
    for name, tr in runs.items():
        ftruth, factive = frame_sources(truth, active, tr.center_sample)
        frame_s = float(np.median(np.diff(tr.center_sample))) / FS
        out[name] = score_tracks(tr.azimuth_deg, ftruth, factive, frame_s, labels, tr.ids)
        out[name + " seconds"] = tr.seconds
        if tr.single_deg is not None and not isinstance(room_spec, Scene):
            g = GroupScore()
            g.add(tr.center_sample, tr.single_deg, truth[0], active[0])
            out[name + " azimuth"] = g.all_errors()
    out["audio_s"] = room.audio.shape[0] / FS
    return room_spec, out


def group_of(spec: Any) -> str:
    if isinstance(spec, Scenario):
        return "single"
    if spec.kind in ("overlap", "alternate"):
        where = "3 m" if spec.distance_m >= 3.0 else "1-2 m"
        return f"{spec.kind} {abs(spec.separation_deg):g}° {where}"
    return {"walk": "walk past", "fan": "talker + fan", "tv": "talker + TV"}[spec.kind]


def rates(s: MultiScore) -> str:
    sw = s.switches_per_min
    return (
        f"{s.false_per_min:.1f}, {'–' if sw is None else f'{sw:.1f}'}, "
        f"{fmt_pct(s.unmatched_share)} %"
    )


GROUP_ORDER = [
    *(
        f"{kind} {sep}° {where}"
        for kind in ("overlap", "alternate")
        for where in ("1-2 m", "3 m")
        for sep in (30, 60, 120)
    ),
    "walk past",
    "talker + fan",
    "talker + TV",
]


def fmt_pct(x: float) -> str:
    return "–" if np.isnan(x) else f"{100 * x:.1f}"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a subset (about a third of the rooms)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="cache folder")
    ap.add_argument("--no-cache", action="store_true", help="simulate everything afresh")
    ap.add_argument("--no-pra", action="store_true", help="skip pyroomacoustics")
    ap.add_argument(
        "--split",
        choices=sorted(SPLITS),
        default="held-out",
        help="rooms: tune (seeds 700000+, for tuning) or held-out (800000+, default)",
    )
    ap.add_argument(
        "--kinds",
        default="overlap,alternate,walk,fan,tv,single",
        help="comma-separated room kinds to run (default all)",
    )
    args = ap.parse_args(argv)
    cache = None if args.no_cache else args.cache
    t_start = time.perf_counter()
    seed0 = SPLITS[args.split]
    split_seeds = [
        {r.seed for r in (*scenes(False, s0), *singles(False, s0))} for s0 in SPLITS.values()
    ]
    if split_seeds[0] & split_seeds[1]:
        raise SystemExit("bench_multi: the tune and held-out splits share seeds")
    kinds = set(args.kinds.split(","))
    rooms: list[Any] = [s for s in scenes(args.quick, seed0) if s.kind in kinds]
    if "single" in kinds:
        rooms += singles(args.quick, seed0)
    tasks = [(r, not args.no_pra, cache) for r in rooms]
    if args.jobs > 1:
        with multiprocessing.get_context("fork").Pool(args.jobs) as pool:
            results = pool.map(_work, tasks, chunksize=1)
    else:
        results = [_work(t) for t in tasks]

    groups: dict[str, dict[str, MultiScore]] = {}
    single_err: dict[str, list[np.ndarray]] = {}
    seconds: dict[str, float] = {}
    audio_s: dict[str, float] = {}
    counts: dict[str, int] = {}
    for spec, out in results:
        g = group_of(spec)
        counts[g] = counts.get(g, 0) + 1
        for name in METHODS:
            if name not in out:
                continue
            groups.setdefault(g, {}).setdefault(name, MultiScore()).add(out[name])
            seconds[name] = seconds.get(name, 0.0) + out[name + " seconds"]
            audio_s[name] = audio_s.get(name, 0.0) + out["audio_s"]
            if name + " azimuth" in out:
                single_err.setdefault(name, []).append(out[name + " azimuth"])
    methods = [m for m in METHODS if any(m in per for per in groups.values())]
    order = [g for g in GROUP_ORDER if g in groups]
    total = sum(r.duration_s for r in rooms)
    print(f"{len(rooms)} rooms, {total:.0f} s of audio, {args.split} split (seeds >= {seed0})")
    print(
        f"per source: share of its active frames with a track within +-{TOLERANCE_DEG:g} deg "
        "(A / B; talker / noise source); false tracks / id switches per minute\n"
    )
    print("| rooms | n | " + " | ".join(methods) + " |")
    print("|---|---:|" + "---:|" * len(methods))
    for g in order:
        cells = []
        for name in methods:
            s = groups[g].get(name)
            if s is None:
                cells.append("–")
                continue
            labels = list(s.frames)
            cells.append(" / ".join(fmt_pct(s.detection(lab)) for lab in labels) + " %")
        print(f"| {g} | {counts[g]} | " + " | ".join(cells) + " |")
    print(
        "\nfalse tracks/min, id switches/min, unmatched share of (frame, track) reports"
        " (near no present source)\n"
    )
    print("| rooms | " + " | ".join(methods) + " |")
    print("|---|" + "---:|" * len(methods))
    pooled: dict[str, MultiScore] = {}
    for g in order:
        cells = []
        for name in methods:
            s = groups[g].get(name)
            if s is None:
                cells.append("–")
                continue
            pooled.setdefault(name, MultiScore()).add(s)
            cells.append(rates(s))
        print(f"| {g} | " + " | ".join(cells) + " |")
    if pooled:
        cells = [rates(pooled[name]) for name in methods if name in pooled]
        print("| all multi-source rooms | " + " | ".join(cells) + " |")

    if "single" in groups:
        print(f"\nsingle talker ({counts['single']} rooms, 1-3 m): K=2 against K=1")
        print(
            "| | azimuth_deg within 15° | a track within 15° | false/min | switches/min "
            "| unmatched |"
        )
        print("|---|---:|---:|---:|---:|---:|")
        for name in ("sslviz K=1", "sslviz K=2"):
            s = groups["single"][name]
            err = np.concatenate(single_err[name])
            sw = s.switches_per_min
            print(
                f"| {name} | {100 * np.mean(err <= TOLERANCE_DEG):.1f} % | "
                f"{fmt_pct(s.detection('talker'))} % | {s.false_per_min:.2f} | "
                f"{'–' if sw is None else f'{sw:.2f}'} | {fmt_pct(s.unmatched_share)} % |"
            )
    print("\nCPU time (engine only / DOA only), times real time:")
    for name in methods:
        print(f"  {name}: {seconds[name]:.1f} s, {audio_s[name] / max(seconds[name], 1e-9):.0f}x")
    print(f"\ntotal wall time {time.perf_counter() - t_start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
