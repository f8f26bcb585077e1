"""Benchmark of ``sslviz check``: setup faults named, fixed, and false alarms on clean rooms.

Run: ``nice -n 10 python benchmarks/bench_check.py [--quick] [--split tune|held-out|extra]
[--clean-only] [--kinds swap,rotated,...] [--cache DIR] [--json OUT]``.

Every recording is a fresh simulated room (pyroomacoustics + espeak-ng, 6 s). The held-out
split (the default, what the README reports) is on seeds >= 900000 that no test and no tuning
uses; ``--split tune`` draws 96 faulty and 90 clean rooms of the same world on disjoint seeds
700000-769999, for choosing thresholds; ``--split extra`` 12 of each fault and 30 clean rooms
on seeds 770000-789999 (more cases to diagnose, never reported). Rooms from 3.5 x 3 m to 10 x 8
m, the array in the middle, near a wall or in a corner with a random yaw, a talker 1-3 m away
(a quarter of them walking at 20-50 deg/s for 3 s and back), RT60 0.2-0.8 s, white or diffuse
noise (babble and pink point sources) at 8-25 dB SNR, peak level -12..-3 dBFS; the 20 cm
triangle and the two 4-mic presets (square-4mic-10cm, respeaker-usb-v2 with its 6 channels:
mics on 1-4, a beam on 0, silence on 5), in turn. Faulty recordings get one fault each from
:mod:`sslviz.simulate.faults` (its own room: no two faults share a recording); clean recordings
are rooms of their own.

Each recording is checked twice: with the true direction known (the static azimuth or the
moving track, as a calibration recording would have it) and without. Figures:

- detected: some check warns or fails; named: a check the fault expects reports it on exactly
  its WAV channels (a copy: a non-empty subset of the two); other checks that fire too are
  counted separately (``also``);
- fixed (order and orientation faults, truth known): the report's fix replays, with
  ``sslviz.localize`` in best mode, within 3 points of the accuracy (+-15 deg, speech frames)
  of the true array;
- hidden: a rotation or mirror image of the array that this talker's direction does not
  reveal (the declared and true delays at the true azimuths differ by <= 1 sample RMS, e.g. a
  mirror about the axis the talker stands on); such faults are counted apart, not scored;
- false alarms on the clean rooms: any warn or fail, and any fail;
- speed: recording duration / wall time of ``run_checks`` (range over recordings).

Rooms are cached on disk (``~/.cache/sslviz-bench/check`` or ``--cache``), keyed by every
parameter and a hash of the simulator's sources; ``--quick`` runs a subset (one fault of each
kind, 6 clean rooms). On the shared 2-core machine the full run took about 15 min cold (12 min
simulating) and 3 min warm; ``--simulate-only`` fills the cache.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree's sslviz

from sslviz.analysis.check import CheckReport
from sslviz.analysis.check.run import run_checks
from sslviz.analysis.evaluation import score_frames
from sslviz.api import localize
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.localization import wrap_deg
from sslviz.simulate import faults as F
from sslviz.simulate.cache import code_hash as sim_code_hash
from sslviz.simulate.cache import save_npz
from sslviz.simulate.phrases import speech_phrases
from sslviz.simulate.room import simulate
from sslviz.simulate.scenarios import geometry as preset_geometry

FS = 16000
DURATION_S = 6.0
ARRAYS = ("triangle", "square-4mic-10cm", "respeaker-usb-v2")
CLEAN_SEED0 = 900_000
FAULT_SEED0 = 910_000
FAULTS_PER_KIND = 12  # 16 kinds x 12 = 192 faulty rooms, 4 per kind and array
N_CLEAN = 60


@dataclass(frozen=True)
class Split:
    """Seeds of one split: clean rooms from ``clean_seed0``, faulty ones from
    ``fault_seed0`` (their faults' own seeds 50000 above)."""

    clean_seed0: int
    fault_seed0: int
    faults_per_kind: int
    n_clean: int


# The held-out split is what the README reports; the tuning split (same world, disjoint seeds
# 700000-769999, below bench_multi's 800000+) is the one thresholds are chosen on.
SPLITS = {
    "held-out": Split(CLEAN_SEED0, FAULT_SEED0, FAULTS_PER_KIND, N_CLEAN),
    "tune": Split(700_000, 710_000, 6, 90),
    # More rooms of the same world for diagnosis (seeds 770000-789999: disjoint from both
    # splits and from bench_multi's 800000+); never reported as a result.
    "extra": Split(785_000, 770_000, 12, 30),
}
FIX_MARGIN = 0.03  # the fix's replay accuracy must be within 3 points of the true array's
DEFAULT_CACHE = (
    Path(os.environ.get("SSLVIZ_BENCH_CACHE", "~/.cache/sslviz-bench")).expanduser() / "check"
)
CACHE_VERSION = 1
MOVING_BLOCK_S = 0.1  # a moving talker's RIR changes every 0.1 s (2-5 deg at 20-50 deg/s)
# The simulator's modules: a change to any of them re-simulates (faults/ is applied after).
Track = tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class BenchRoom:
    """One simulated recording. ``azimuth_deg`` (or the track's) is in the array's frame."""

    seed: int
    array: str
    placement: str  # "middle", "wall" or "corner"
    room_m: tuple[float, float, float]
    centre_m: tuple[float, float, float]
    yaw_deg: float  # the array's x axis in the room, counter-clockwise from the room's x
    distance_m: float
    azimuth_deg: float | Track
    rt60_s: float
    snr_db: float
    noise: str
    peak_dbfs: float
    duration_s: float = DURATION_S

    @property
    def moving(self) -> bool:
        return not isinstance(self.azimuth_deg, int | float)

    def describe(self) -> str:
        az = (
            f"{self.azimuth_deg:+.0f} deg"
            if isinstance(self.azimuth_deg, int | float)
            else "->".join(f"{a:+.0f}" for _, a in self.azimuth_deg) + " deg"
        )
        return (
            f"s{self.seed} {self.array} {self.room_m[0]:.1f}x{self.room_m[1]:.1f} m "
            f"{self.placement} {self.distance_m:.1f} m {az} rt{self.rt60_s:.2f} "
            f"{self.noise} {self.snr_db:.0f} dB"
        )


def _source_fits(room: np.ndarray, ref: np.ndarray, distance: float, az_room: np.ndarray) -> bool:
    rad = np.deg2rad(az_room)
    xy = ref[:2] + distance * np.stack([np.cos(rad), np.sin(rad)], axis=-1)
    margin = 0.45  # the simulator's 0.3 m, and some room to spare
    return bool(np.all(xy >= margin) and np.all(xy <= room[:2] - margin))


def draw_room(seed: int, array: str) -> BenchRoom:
    """A random room for ``seed``: size, array placement and yaw, talker, acoustics, noise."""
    rng = np.random.default_rng(seed)

    def near() -> float:  # an array's distance from a wall it stands near, metres
        return float(rng.uniform(0.2, 0.5))

    for _ in range(200):
        width = rng.uniform(3.5, 10.0)
        room = np.array([width, rng.uniform(3.0, min(8.0, width)), rng.uniform(2.5, 3.2)])
        placement = str(rng.choice(["middle", "wall", "corner"], p=[0.4, 0.35, 0.25]))
        centre = np.array([rng.uniform(0.3, 0.7) * room[0], rng.uniform(0.3, 0.7) * room[1], 0.0])
        if placement in ("wall", "corner"):
            axis = int(rng.integers(2))
            centre[axis] = near() if rng.random() < 0.5 else room[axis] - near()
            if placement == "corner":
                other = 1 - axis
                centre[other] = near() if rng.random() < 0.5 else room[other] - near()
        centre[2] = rng.uniform(0.8, 1.5)
        yaw = float(rng.uniform(-180.0, 180.0))
        moving = rng.random() < 0.25
        talker = _draw_talker(rng, room, centre, yaw, moving)
        if talker is None:
            continue
        distance, azimuth = talker
        return BenchRoom(
            seed=seed,
            array=array,
            placement=placement,
            room_m=(float(room[0]), float(room[1]), float(room[2])),
            centre_m=(float(centre[0]), float(centre[1]), float(centre[2])),
            yaw_deg=yaw,
            distance_m=distance,
            azimuth_deg=azimuth,
            rt60_s=float(rng.uniform(0.2, 0.8)),
            snr_db=float(rng.uniform(8.0, 25.0)),
            noise=str(rng.choice(["white", "diffuse"])),
            peak_dbfs=float(rng.uniform(-12.0, -3.0)),
        )
    raise RuntimeError(f"seed {seed}: no room fits a talker")


def _draw_talker(
    rng: np.random.Generator, room: np.ndarray, centre: np.ndarray, yaw: float, moving: bool
) -> tuple[float, float | Track] | None:
    """(distance, azimuth or track in the array's frame) of a talker that stays in the room.

    A moving talker walks at 20-50 deg/s for half the recording and comes back.
    """
    for _ in range(100):
        distance = float(rng.uniform(1.0, 3.0))
        az0 = float(rng.uniform(-180.0, 180.0))
        if moving:
            speed = float(rng.choice([-1.0, 1.0]) * rng.uniform(20.0, 50.0))
            half = DURATION_S / 2
            track: Track = ((0.0, az0), (half, az0 + speed * half), (DURATION_S, az0))
            az_room = np.linspace(az0, az0 + speed * half, 31) + yaw
            if _source_fits(room, centre, distance, az_room):
                return distance, track
        elif _source_fits(room, centre, distance, np.array([az0 + yaw])):
            return distance, az0
    return None


@dataclass
class Recording:
    """A simulated room as the device delivers it: ``audio`` ``(n, n_input_channels)``, and
    per sample the true azimuth in the array's frame and the clean-source speech activity."""

    room: BenchRoom
    geometry: ArrayGeometry
    audio: np.ndarray
    truth_deg: np.ndarray
    speech: np.ndarray


def _rotation_z(deg: float) -> np.ndarray:
    r = math.radians(deg)
    return np.array([[math.cos(r), -math.sin(r), 0.0], [math.sin(r), math.cos(r), 0.0], [0, 0, 1]])


def load_recording(room: BenchRoom, cache: Path | None, code_hash: str) -> Recording:
    """Simulate ``room`` (or read it from ``cache``)."""
    geom = preset_geometry(room.array)
    key = json.dumps(
        [CACHE_VERSION, code_hash, MOVING_BLOCK_S, dataclasses.asdict(room)], sort_keys=True
    )
    path = None
    if cache is not None:
        path = cache / f"{hashlib.sha256(key.encode()).hexdigest()[:20]}.npz"
        if path.exists():
            with np.load(path) as z:
                return Recording(room, geom, z["audio"], z["truth"], z["speech"])
    signal, mask = speech_phrases(FS, room.duration_s, seed=room.seed)
    mics = (geom.positions_m - geom.centroid_m) @ _rotation_z(room.yaw_deg).T
    az = room.azimuth_deg
    az_room = (
        az + room.yaw_deg if isinstance(az, int | float) else [[t, a + room.yaw_deg] for t, a in az]
    )
    sim = simulate(
        mics,
        signal,
        FS,
        az_room,
        room.distance_m,
        room.rt60_s,
        room.snr_db,
        room_dim_m=room.room_m,
        array_center_m=room.centre_m,
        noise=room.noise,  # type: ignore[arg-type]
        seed=room.seed,
        source_mask=mask,
        block_s=MOVING_BLOCK_S,
    )
    peak = float(np.max(np.abs(sim.audio)))
    mic_audio = sim.audio * (10.0 ** (room.peak_dbfs / 20.0) / peak)
    audio = F.device_layout(mic_audio, geom).astype(np.float32)
    truth = wrap_deg(sim.truth_azimuth_deg - room.yaw_deg).astype(np.float32)
    if path is not None:
        save_npz(path, audio=audio, truth=truth, speech=sim.mask)
    return Recording(room, geom, audio, truth, sim.mask)


def truth_for_check(rec: Recording) -> Callable[[np.ndarray], np.ndarray]:
    """The known direction as ``run_checks`` takes it: azimuth (deg) at ``(F,)`` times (s),
    the simulation's own per-sample truth at the mics (static, or the moving track)."""
    truth = rec.truth_deg.astype(np.float64)

    def at(time_s: np.ndarray) -> np.ndarray:
        k = np.clip(np.round(np.asarray(time_s) * FS).astype(np.int64), 0, truth.size - 1)
        return truth[k]

    return at


def accuracy(audio: np.ndarray, array: ArrayGeometry, rec: Recording) -> float:
    """Best-mode replay accuracy of ``audio`` with ``array``: share of speech frames within
    +-15 deg of the truth (a frame with no estimate misses)."""
    frames = localize(audio, array=array, fs=FS)
    err, _, _ = score_frames(frames.center_sample, frames.azimuth_deg, rec.truth_deg, rec.speech)
    return float(np.mean(err <= 15.0)) if err.size else float("nan")


def fix_array(report: CheckReport, declared: ArrayGeometry) -> ArrayGeometry | None:
    if report.fix is None:
        return None
    return ArrayGeometry(
        np.asarray(report.fix.mics_m, dtype=np.float64),
        name=f"{declared.name} (fixed)",
        channels=tuple(report.fix.channels),
        n_input_channels=declared.n_input_channels,
    )


@dataclass
class Outcome:
    """One recording checked with and without the truth."""

    kind: str  # a fault kind, or "clean"
    room: str
    description: str
    problems: list[str]  # "check:status:channels" with the truth known
    problems_no_truth: list[str]
    detected: bool = False
    named: bool = False
    also: bool = False  # a check the fault does not expect fails too
    named_no_truth: bool | None = None  # None: the fault needs a known direction
    any_fail: bool = False
    any_fail_no_truth: bool = False
    fixed: bool | None = None  # None: not an order/orientation fault
    accuracy_true: float | None = None
    accuracy_declared: float | None = None
    accuracy_fix: float | None = None
    speed_x: list[float] = field(default_factory=list)  # wall clock, per check
    speed_cpu_x: list[float] = field(default_factory=list)  # CPU time, per check
    observable: bool = True  # False: a symmetry of the array this talker's direction hides
    conditions: dict[str, str] = field(default_factory=dict)  # array, placement, RT60, ...


def run_check(
    audio: np.ndarray, declared: ArrayGeometry, truth: Any
) -> tuple[CheckReport, tuple[float, float]]:
    """The report, and its speed as (audio duration / wall time, / CPU time of this process)."""
    t0, c0 = time.perf_counter(), time.process_time()
    report: CheckReport = run_checks(audio, FS, declared, truth_deg=truth)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    duration = audio.shape[0] / FS
    return report, (duration / max(wall, 1e-9), duration / max(cpu, 1e-9))


def _problems(report: CheckReport) -> list[str]:
    return [f"{r.check}:{r.status}:{list(r.channels)}" for r in report.problems]


def _named(report: CheckReport, expected: F.Expected) -> bool:
    return any(expected.names(r.check, r.channels) for r in report.problems)


OBSERVABLE_SAMPLES = 1.0
"""A fault only a known direction can tell (a rotation or mirror image) is observable on a
recording when, at the talker's azimuths, the declared array's delays differ from the true
ones by more than this, RMS over channel pairs and speech (samples at 16 kHz)."""


def delay_gap_samples(fault: F.Fault, rec: Recording, c_m_s: float = 343.0) -> float:
    """RMS difference, over WAV channel pairs and speech samples, between the far-field
    delays the declared array and the true one give at the true azimuth, samples."""
    declared = dict(zip(fault.declared.channels, fault.declared.positions_m, strict=True))
    true = dict(zip(fault.true_array.channels, fault.true_array.positions_m, strict=True))
    chans = sorted(set(declared) & set(true))
    az = np.deg2rad(rec.truth_deg[rec.speech][::160].astype(np.float64))
    if az.size == 0:
        return 0.0
    u = np.stack([np.cos(az), np.sin(az), np.zeros_like(az)], axis=1)
    gaps = []
    for k, a in enumerate(chans):
        for b in chans[k + 1 :]:
            t_decl = -(u @ (declared[a] - declared[b])) / c_m_s * FS
            t_true = -(u @ (true[a] - true[b])) / c_m_s * FS
            gaps.append(t_decl - t_true)
    return float(np.sqrt(np.mean(np.square(gaps))))


def evaluate_fault(rec: Recording, kind: str, fault_seed: int) -> Outcome:
    fault = F.draw(
        kind, rec.audio.astype(np.float64), rec.geometry, np.random.default_rng(fault_seed)
    )
    exp = fault.expected
    report, speed = run_check(fault.audio, fault.declared, truth_for_check(rec))
    report_nt, speed_nt = run_check(fault.audio, fault.declared, None)
    out = Outcome(
        kind,
        rec.room.describe(),
        fault.description,
        _problems(report),
        _problems(report_nt),
        detected=not report.ok,
        named=_named(report, exp),
        also=any(r.status == "fail" and r.check not in exp.checks for r in report.problems),
        named_no_truth=None if exp.needs_truth else _named(report_nt, exp),
        any_fail=any(r.status == "fail" for r in report.results),
        any_fail_no_truth=any(r.status == "fail" for r in report_nt.results),
        speed_x=[speed[0], speed_nt[0]],
        speed_cpu_x=[speed[1], speed_nt[1]],
        observable=not exp.needs_truth or delay_gap_samples(fault, rec) > OBSERVABLE_SAMPLES,
    )
    if exp.resolvable:
        out.accuracy_true = accuracy(fault.audio, fault.true_array, rec)
        out.accuracy_declared = accuracy(fault.audio, fault.declared, rec)
        fixed = fix_array(report, fault.declared)
        if fixed is not None:
            out.accuracy_fix = accuracy(fault.audio, fixed, rec)
        out.fixed = (
            out.accuracy_fix is not None and out.accuracy_fix >= out.accuracy_true - FIX_MARGIN
        )
    return out


def conditions(room: BenchRoom) -> dict[str, str]:
    """The room's conditions, binned, for the false-alarm breakdown."""
    rt = "0.2-0.4 s" if room.rt60_s < 0.4 else "0.4-0.6 s" if room.rt60_s < 0.6 else "0.6-0.8 s"
    dist = "1-2 m" if room.distance_m < 2.0 else "2-3 m"
    return {
        "array": room.array,
        "placement": room.placement,
        "RT60": rt,
        "distance": dist,
        "noise": room.noise,
        "talker": "moving" if room.moving else "static",
    }


def evaluate_clean(rec: Recording) -> Outcome:
    audio = rec.audio.astype(np.float64)
    report, speed = run_check(audio, rec.geometry, truth_for_check(rec))
    report_nt, speed_nt = run_check(audio, rec.geometry, None)
    return Outcome(
        "clean",
        rec.room.describe(),
        "clean",
        _problems(report),
        _problems(report_nt),
        detected=not report.ok,
        named_no_truth=None,
        any_fail=any(r.status == "fail" for r in report.results),
        any_fail_no_truth=any(r.status == "fail" for r in report_nt.results),
        speed_x=[speed[0], speed_nt[0]],
        speed_cpu_x=[speed[1], speed_nt[1]],
        conditions=conditions(rec.room),
    )


def plan(
    quick: bool, split: Split = SPLITS["held-out"]
) -> tuple[list[tuple[BenchRoom, str, int]], list[BenchRoom]]:
    """(faulty rooms with their kind and fault seed, clean rooms), arrays in turn."""
    per_kind = 1 if quick else split.faults_per_kind
    faulty = []
    for k, kind in enumerate(F.FAULT_KINDS):
        for r in range(per_kind):
            seed = split.fault_seed0 + 100 * k + r
            array = ARRAYS[(k + r) % len(ARRAYS)]
            faulty.append((draw_room(seed, array), kind, seed + 50_000))
    n_clean = 6 if quick else split.n_clean
    clean = [draw_room(split.clean_seed0 + i, ARRAYS[i % len(ARRAYS)]) for i in range(n_clean)]
    return faulty, clean


def _pct(num: int, den: int) -> str:
    return f"{num}/{den} ({100 * num / den:.0f} %)" if den else "-"


def table(outcomes: Sequence[Outcome]) -> list[str]:
    lines = [
        "| fault | n | hidden | detected | named (truth known) | named (no truth) "
        "| other fail too | fixed (order/orientation) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    faults = [o for o in outcomes if o.kind != "clean"]
    for kind in [*F.FAULT_KINDS, "all faults"]:
        every = faults if kind == "all faults" else [o for o in faults if o.kind == kind]
        rows = [o for o in every if o.observable]
        if not every:
            continue
        nt = [o for o in rows if o.named_no_truth is not None]
        fx = [o for o in rows if o.fixed is not None]
        cells = [
            kind,
            str(len(rows)),
            str(len(every) - len(rows)),
            _pct(sum(o.detected for o in rows), len(rows)),
            _pct(sum(o.named for o in rows), len(rows)),
            _pct(sum(bool(o.named_no_truth) for o in nt), len(nt)),
            _pct(sum(o.also for o in rows), len(rows)),
            _pct(sum(bool(o.fixed) for o in fx), len(fx)),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    clean = [o for o in outcomes if o.kind == "clean"]
    if clean:
        n = len(clean)
        nt_warn = sum(bool(o.problems_no_truth) for o in clean)
        lines += [
            "",
            "| clean rooms | n | any warn or fail | any fail |",
            "|---|---:|---:|---:|",
            f"| truth known | {n} | {_pct(sum(o.detected for o in clean), n)} "
            f"| {_pct(sum(o.any_fail for o in clean), n)} |",
            f"| no truth | {n} | {_pct(nt_warn, n)} "
            f"| {_pct(sum(o.any_fail_no_truth for o in clean), n)} |",
        ]
        lines += ["", "| clean rooms with a fail (truth known) | by condition |", "|---|---|"]
        for key in clean[0].conditions:
            values = sorted({o.conditions[key] for o in clean})
            cells = []
            for v in values:
                group = [o for o in clean if o.conditions[key] == v]
                cells.append(f"{v} {sum(o.any_fail for o in group)}/{len(group)}")
            lines.append(f"| {key} | {', '.join(cells)} |")
        failing: dict[str, int] = {}
        for o in clean:
            for name in {p.split(":")[0] for p in o.problems if ":fail:" in p}:
                failing[name] = failing.get(name, 0) + 1
        ranked = sorted(failing.items(), key=lambda kv: -kv[1])
        lines.append(
            "| checks failing | " + ", ".join(f"{k} {v}" for k, v in ranked) + " |"
            if ranked
            else "| checks failing | none |"
        )
    speeds = np.array([s for o in outcomes for s in o.speed_x])
    cpu = np.array([s for o in outcomes for s in o.speed_cpu_x])
    if speeds.size:
        lines += [
            "",
            f"check speed over {speeds.size} checks of {DURATION_S:g}-s recordings: "
            f"{speeds.min():.0f}-{speeds.max():.0f}x real time by the wall clock "
            f"(median {np.median(speeds):.0f}x), {cpu.min():.0f}-{cpu.max():.0f}x by CPU time "
            f"(median {np.median(cpu):.0f}x)",
        ]
    return lines


def misses(outcomes: Sequence[Outcome], limit: int) -> list[str]:
    out = []
    for o in outcomes:
        bad = (o.kind == "clean" and (o.problems or o.problems_no_truth)) or (
            o.kind != "clean"
            and o.observable
            and (not o.named or o.fixed is False or o.named_no_truth is False)
        )
        if bad:
            acc = (
                f" acc true/declared/fix {o.accuracy_true:.2f}/{o.accuracy_declared:.2f}/"
                f"{'-' if o.accuracy_fix is None else f'{o.accuracy_fix:.2f}'}"
                if o.accuracy_true is not None and o.accuracy_declared is not None
                else ""
            )
            out.append(
                f"  {o.kind:14s} {o.description}: [{', '.join(o.problems) or 'ok'}] "
                f"no truth [{', '.join(o.problems_no_truth) or 'ok'}]{acc}  ({o.room})"
            )
    return out[:limit] + ([f"  ... and {len(out) - limit} more"] if len(out) > limit else [])


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one fault of each kind, 6 clean rooms")
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="cache folder")
    ap.add_argument("--no-cache", action="store_true", help="simulate everything afresh")
    ap.add_argument("--json", type=Path, help="write every recording's outcome here")
    ap.add_argument("--misses", type=int, default=40, help="list at most this many misses")
    ap.add_argument("--simulate-only", action="store_true", help="only fill the cache")
    ap.add_argument(
        "--split",
        choices=sorted(SPLITS),
        default="held-out",
        help="held-out (seeds >= 900000, what the README reports) or tune (seeds 700000+, "
        "for choosing thresholds)",
    )
    ap.add_argument("--clean-only", action="store_true", help="only the clean rooms")
    ap.add_argument("--kinds", help="only these fault kinds (comma-separated)")
    args = ap.parse_args(argv)
    cache = None if args.no_cache else args.cache
    code_hash = sim_code_hash()
    split = SPLITS[args.split]
    faulty, clean = plan(args.quick, split)
    if args.clean_only:
        faulty = []
    if args.kinds:
        kinds = set(args.kinds.split(","))
        faulty = [f for f in faulty if f[1] in kinds]
    if args.simulate_only:
        rooms = [room for room, _, _ in faulty] + clean
        t0 = time.perf_counter()
        for k, room in enumerate(rooms):
            load_recording(room, cache, code_hash)
            print(f"\r{k + 1}/{len(rooms)} rooms", end="", file=sys.stderr, flush=True)
        print(f"\nsimulated {len(rooms)} rooms in {time.perf_counter() - t0:.0f} s")
        return 0
    t0 = time.perf_counter()
    outcomes: list[Outcome] = []
    total = len(faulty) + len(clean)
    for k, (room, kind, fault_seed) in enumerate(faulty):
        outcomes.append(evaluate_fault(load_recording(room, cache, code_hash), kind, fault_seed))
        print(f"\r{k + 1}/{total} rooms", end="", file=sys.stderr, flush=True)
    for k, room in enumerate(clean):
        outcomes.append(evaluate_clean(load_recording(room, cache, code_hash)))
        print(f"\r{len(faulty) + k + 1}/{total} rooms", end="", file=sys.stderr, flush=True)
    elapsed = time.perf_counter() - t0
    print(file=sys.stderr)
    load = os.getloadavg()
    print(
        f"sslviz check benchmark: {len(faulty)} faulty + {len(clean)} clean simulated rooms "
        f"({args.split} split, seeds >= {split.clean_seed0}), {elapsed:.0f} s; load average at "
        f"the end {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} on {os.cpu_count()} cores\n"
    )
    print("\n".join(table(outcomes)))
    missed = misses(outcomes, args.misses)
    if missed:
        print("\nnot named, not fixed, or a false alarm (problems with truth; without):")
        print("\n".join(missed))
    if args.json:
        args.json.write_text(json.dumps([dataclasses.asdict(o) for o in outcomes], indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
