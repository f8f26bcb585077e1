"""Accuracy benchmark on simulated rooms: sslviz stage by stage, and pyroomacoustics' own DOA.

Run: ``python benchmarks/bench_accuracy.py [--quick] [--jobs 2] [--cache DIR] [--no-pra]``.
The full run (144 rooms, 12 min of audio) took 10.5 min the first time on 2 cores (mostly
pyroomacoustics' DOA, which runs frame by frame) and about a minute once the rooms and the DOA
estimates are cached; ``--quick`` (52 rooms) takes about 4 min, then about 20 s.

Rooms (listed in :mod:`scenarios`, simulated by :mod:`sslviz.simulate.scenarios`; all with
espeak-ng speech, 14 dB SNR, RT60 0.3 and 0.6 s): the 20 cm triangle at 1, 2 and 3 m over the
full circle (every 30 deg); the triangle at 2 m in diffuse noise from 4 point sources (2 babble,
2 pink) plus sensor noise; the square-4mic-10cm and the respeaker-usb-v2 presets at 2 m; the
triangle at 2 m with a source moving at 25..50 deg/s.
Rooms and estimates are cached on disk (``~/.cache/sslviz-bench`` or ``--cache``), keyed by
every parameter and a hash of the simulator, so re-runs for tuning only run the engine.
``--seed-offset N`` gives a held-out set (other speech, rooms and noise).

Score (:mod:`sslviz.analysis.evaluation`): the share of speech frames (clean-source activity,
not the engine's gate) whose estimate lies within +-15 deg of the truth; a frame with no
estimate is a miss. For the moving source the lag is the time shift of the truth track that
best fits the estimates (positive: estimate late).
pyroomacoustics' SRP-PHAT and NormMUSIC get one 2048-sample (128 ms) Hann-windowed snapshot
centred on each sslviz frame centre (300..3500 Hz, 1 deg grid); to keep the first run short they
are evaluated on every ``--pra-stride``-th frame (2 by default).
"""

from __future__ import annotations

import argparse
import dataclasses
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

# This tree's sslviz first (not whichever checkout an editable install points at), then the
# shared scenarios next to this file.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from scenarios import DEFAULT_CACHE, scenarios

from sslviz.analysis.evaluation import TOLERANCE_DEG, GroupScore
from sslviz.engine.config import EngineConfig
from sslviz.engine.engine import Engine
from sslviz.engine.localization import wrap_deg
from sslviz.simulate.scenarios import Room, Scenario, cache_key, load

GROUPS = ("1m", "2m", "3m", "diffuse", "4mic", "respeaker", "moving")
PRA_NFFT = 2048
PRA_BAND_HZ = (300.0, 3500.0)
PRA_METHODS = ("SRP", "NormMUSIC")

# Cumulative ablation: each row adds one step to the one above, from the paper to best().
# (label, overrides relative to EngineConfig.paper()).
ABLATION: tuple[tuple[str, dict[str, Any]], ...] = (
    ("+ averaged sub-windows (Welch)", {"subwindow_combine": "average"}),
    ("+ half-lag states", {"lag_step_samples": 0.5}),
    ("+ band 300-4000 Hz", {"band_hz": (300.0, 4000.0)}),
    ("+ tempered likelihood", {"likelihood": "exp", "likelihood_temperature": 0.1}),
    ("+ activity gate (noise floor)", {"activity_gate_db": 6.0}),
    (
        "+ posterior-fed L(theta), far field",
        {"localize_from": "posterior", "source_distance_m": None},
    ),
    (
        "+ azimuth tracker on L(theta) of the correlations",
        {
            "localize_from": "xcorr",
            "tracker": True,
            "tracker_temperature": 1.0,
            "tracker_speed_step_dps": 20.0,
            "tracker_predict_every": 16,
            "activity_gate_db": 0.0,
            "activity_ramp_db": 12.0,
        },
    ),
    ("+ onset weighting (direct-path emphasis)", {"onset_alpha": 0.7}),
    ("+ speed drift in the tracker", {"tracker_drift_prob": 0.05, "tracker_drift_away": 0.8}),
    ("+ frames failing the closure test count 1/5", {"tracker_reject_weight": 0.2}),
)

# Variants of best(): what was tried and not kept, or what one step is worth in the final system.
VARIANTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("best with PHAT", {"weighting": "phat"}),
    ("best with PHAT-beta 0.7", {"weighting": "phat", "phat_beta": 0.7}),
    ("best without onset weighting", {"onset_alpha": 0.0}),
    ("best, tracker without speed states", {"tracker_max_speed_dps": 0.0}),
    ("best, speed drift without the pull to 0", {"tracker_drift_away": 1.0}),
    ("best, tracker fed by the per-pair posteriors", {"localize_from": "posterior"}),
    ("best, hard activity gate (6 dB)", {"activity_gate_db": 6.0, "activity_ramp_db": 0.0}),
    ("best with quarter-lag states", {"lag_step_samples": 0.25}),
    ("best, tracker predicting every 8 frames", {"tracker_predict_every": 8}),
)


def engine_rows(variants: bool = True) -> list[tuple[str, EngineConfig]]:
    """The sslviz rows of the table: paper stages, the cumulative ablation, best(), variants."""
    paper = EngineConfig.paper()
    rows = [
        ("raw cross-correlation (paper, xcorr)", paper.with_stages("xcorr")),
        ("+ Bayes filter (paper, bayes)", paper.with_stages("bayes")),
        ("+ post-filter (paper mode)", paper),
    ]
    overrides: dict[str, Any] = {}
    for label, step in ABLATION:
        overrides |= step
        rows.append((label, EngineConfig.paper(**overrides)))
    best = EngineConfig.best()
    if rows[-1][1] != best:
        diff = {
            f.name: getattr(best, f.name)
            for f in dataclasses.fields(best)
            if f.compare and getattr(best, f.name) != getattr(rows[-1][1], f.name)
        }
        raise AssertionError(f"the ablation does not end at best(); missing {diff}")
    rows.append(("**best (sslviz default)**", best))
    if variants:
        rows += [(label, EngineConfig.best(**step)) for label, step in VARIANTS]
    return rows


# ------------------------------------------------------------------------------ evaluation


@dataclass
class Estimates:
    """Per-frame estimates of one method on one room."""

    center_sample: np.ndarray  # (F,)
    azimuth_deg: np.ndarray  # (F,), NaN = no estimate
    seconds: float = 0.0  # CPU time spent (engine only / DOA only)


def frame_centers(n_samples: int, frame: int = 512, hop: int = 256) -> np.ndarray:
    return np.arange(0, (n_samples - frame) // hop + 1) * hop + frame // 2


def run_engine(config: EngineConfig, room: Room) -> Estimates:
    engine = Engine(room.geometry, config)
    t0 = time.process_time()
    batch = engine.process(room.audio)
    return Estimates(batch.center_sample, batch.azimuth_deg, time.process_time() - t0)


def _pra_key(scenario: Scenario, method: str, stride: int) -> str:
    payload = json.dumps(
        [cache_key(scenario), method, PRA_NFFT, PRA_BAND_HZ, stride, "hann-centred-v1"]
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:20]


def run_pra(method: str, room: Room, stride: int, cache_dir: Path | None) -> Estimates:
    """pyroomacoustics ``method`` on one 128-ms snapshot per (every ``stride``-th) frame centre."""
    path = None
    if cache_dir is not None:
        path = Path(cache_dir) / "pra" / f"{_pra_key(room.scenario, method, stride)}.npz"
        if path.exists():
            with np.load(path) as z:
                return Estimates(z["center"], z["azimuth"], float(z["seconds"]))
    import pyroomacoustics as pra
    from scipy.signal import get_window

    centers = frame_centers(room.audio.shape[0])[::stride]
    pos = room.geometry.positions_m - room.geometry.centroid_m
    doa = pra.doa.algorithms[method](
        pos[:, :2].T,
        16000,
        PRA_NFFT,
        c=343.0,
        num_src=1,
        azimuth=np.deg2rad(np.arange(360.0)),
    )
    half = PRA_NFFT // 2
    padded = np.pad(room.audio, ((half, half), (0, 0)))
    win = get_window("hann", PRA_NFFT)[:, None]
    out = np.empty(centers.size)
    t0 = time.process_time()
    for k, c in enumerate(centers):
        spec = np.fft.rfft(padded[c : c + PRA_NFFT] * win, axis=0)  # (bins, M); c is centre - half
        doa.locate_sources(spec.T[:, :, None], freq_range=list(PRA_BAND_HZ))
        out[k] = np.rad2deg(doa.azimuth_recon[0])
    seconds = time.process_time() - t0
    out = wrap_deg(out)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez(tmp, center=centers, azimuth=out, seconds=np.float64(seconds))
        tmp.replace(path)
    return Estimates(centers, out, seconds)


_ROOMS: dict[str, Room] = {}


def _room(scenario: Scenario, cache_dir: Path | None) -> Room:
    key = scenario.name
    if key not in _ROOMS:
        _ROOMS.clear()  # one room at a time per worker: bounded memory
        _ROOMS[key] = load(scenario, cache_dir)
    return _ROOMS[key]


def _work(task: tuple[Scenario, list[Any], int, Path | None]) -> list[Estimates]:
    scenario, methods, stride, cache_dir = task
    room = _room(scenario, cache_dir)
    out = []
    for method in methods:
        if isinstance(method, str):
            out.append(run_pra(method, room, stride, cache_dir))
        else:
            out.append(run_engine(method, room))
    return out


def evaluate(
    methods: Sequence[EngineConfig | str],
    rooms: Sequence[Scenario],
    jobs: int = 2,
    pra_stride: int = 2,
    cache_dir: Path | None = DEFAULT_CACHE,
) -> list[dict[str, GroupScore]]:
    """Score each method (an EngineConfig, or a pyroomacoustics method name) on ``rooms``.

    Returns, per method, a dict group -> :class:`GroupScore`.
    """
    tasks = [(s, list(methods), pra_stride, cache_dir) for s in rooms]
    if jobs > 1:
        with multiprocessing.get_context("fork").Pool(jobs) as pool:
            results = pool.map(_work, tasks, chunksize=1)
    else:
        results = [_work(t) for t in tasks]
    scores: list[dict[str, GroupScore]] = [{} for _ in methods]
    for scenario, per_method in zip(rooms, results, strict=True):
        room = None
        for m, est in enumerate(per_method):
            g = scores[m].setdefault(scenario.group, GroupScore())
            if room is None:
                room = load(scenario, cache_dir)
            g.add(est.center_sample, est.azimuth_deg, room.truth_deg, room.speech, scenario.moving)
            g.seconds += est.seconds
            g.audio_s += room.audio.shape[0] / 16000
    return scores


# --------------------------------------------------------------------------------- report


def table(labels: Sequence[str], scores: Sequence[dict[str, GroupScore]]) -> str:
    head = (
        "| method | 1 m | 2 m | 3 m | diffuse | 4-mic square | ReSpeaker 4-mic | moving (lag) "
        "| median err |"
    )
    lines = [head, "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for label, per in zip(labels, scores, strict=True):
        cells = []
        for g in GROUPS:
            s = per.get(g)
            if s is None:
                cells.append("–")
                continue
            acc = f"{100 * s.accuracy:.1f} %"
            if g == "moving":
                acc += f" ({s.lag_ms():+.0f} ms)"
            cells.append(acc)
        pooled = np.concatenate([s.all_errors() for s in per.values()])
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {np.median(pooled):.1f}° |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a subset of rooms (a few minutes)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="cache folder")
    ap.add_argument("--no-cache", action="store_true", help="simulate everything afresh")
    ap.add_argument("--no-pra", action="store_true", help="skip the pyroomacoustics rows")
    ap.add_argument(
        "--seed-offset", type=int, default=0, help="held-out rooms: shift every seed by this"
    )
    ap.add_argument("--pra-stride", type=int, default=2, help="pyroomacoustics on every n-th frame")
    args = ap.parse_args(argv)
    cache = None if args.no_cache else args.cache
    t_start = time.perf_counter()
    rooms = scenarios(quick=args.quick, seed_offset=args.seed_offset)
    rows = engine_rows()
    labels = [label for label, _ in rows]
    methods: list[EngineConfig | str] = [config for _, config in rows]
    if not args.no_pra:
        labels += [f"pyroomacoustics {m} (128 ms)" for m in PRA_METHODS]
        methods += list(PRA_METHODS)
    scores = evaluate(methods, rooms, args.jobs, args.pra_stride, cache)
    audio_s = sum(s.duration_s for s in rooms)
    counts = {g: sum(r.group == g for r in rooms) for g in GROUPS}
    n_frames = {g: scores[0][g].all_errors().size for g in GROUPS if g in scores[0]}
    print(
        f"{len(rooms)} rooms, {audio_s:.0f} s of audio "
        + ", ".join(f"{g}: {counts[g]} rooms / {n_frames.get(g, 0)} speech frames" for g in GROUPS)
    )
    print(f"speech frames within +-{TOLERANCE_DEG:g} deg (moving: lag of the estimate, ms)\n")
    print(table(labels, scores))
    print("\nCPU time per method (engine only / DOA only), times real time:")
    for label, per in zip(labels, scores, strict=True):
        sec = sum(s.seconds for s in per.values())
        dur = sum(s.audio_s for s in per.values())
        print(f"  {label}: {sec:.1f} s, {dur / max(sec, 1e-9):.0f}x")
    print(f"\ntotal wall time {time.perf_counter() - t_start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
