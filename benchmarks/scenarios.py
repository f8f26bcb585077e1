"""Simulated-room scenarios shared by the accuracy benchmark and the room tests.

A :class:`Scenario` is one room: an array, a speech source at some distance and azimuth (or a
track), an RT60, an SNR and a noise kind. :func:`load` simulates it with
:func:`sslviz.simulate.simulate` (pyroomacoustics + espeak-ng speech) and caches the result on
disk, keyed by every parameter plus a hash of ``sslviz/simulate.py`` and the pyroomacoustics
version, so re-runs (tuning) skip the simulation. Everything is seeded: the same scenario gives
the same audio.

Scoring frames (:func:`frame_truth`) use the speech activity of the *clean* source, as shifted to
the mics by the simulator, never the engine's own activity gate.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from sslviz.files.presets import load_array
from sslviz.engine.geometry import ArrayGeometry

FS = 16000
TRIANGLE_M = ((0.11547, 0.0, 0.0), (-0.05774, 0.1, 0.0), (-0.05774, -0.1, 0.0))
CACHE_VERSION = 1
DEFAULT_CACHE = Path(os.environ.get("SSLVIZ_BENCH_CACHE", "~/.cache/sslviz-bench")).expanduser()
# A frame is scored when at least this share of its samples is speech (clean-source mask).
SPEECH_SHARE = 0.5

Track = tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class Scenario:
    """One simulated room. ``azimuth_deg`` is a fixed azimuth or a track ``((t_s, az), ...)``."""

    group: str  # benchmark column: "1m", "2m", "3m", "diffuse", "4mic", "respeaker", "moving"
    array: str  # "triangle" or an sslviz preset name
    distance_m: float
    azimuth_deg: float | Track
    rt60_s: float
    seed: int
    snr_db: float = 14.0
    noise: str = "white"  # "white" (independent per mic) or "diffuse" (point sources in the room)
    n_noise_sources: int = 4
    duration_s: float = 5.0

    @property
    def name(self) -> str:
        az = (
            f"az{self.azimuth_deg:+04.0f}"
            if isinstance(self.azimuth_deg, int | float)
            else f"track{self.azimuth_deg[0][1]:+04.0f}to{self.azimuth_deg[-1][1]:+04.0f}"
        )
        return f"{self.group}-{self.array}-{self.distance_m:g}m-{az}-rt{self.rt60_s:g}-s{self.seed}"

    @property
    def moving(self) -> bool:
        return not isinstance(self.azimuth_deg, int | float)

    def room(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(room dimensions, array centre), metres, drawn from the seed: rooms differ a little.

        Sized so that a source 3 m away at any azimuth keeps >= 0.5 m from the walls.
        """
        rng = np.random.default_rng(10_000 + self.seed)
        dim = (rng.uniform(7.6, 9.0), rng.uniform(7.4, 8.2), rng.uniform(2.7, 3.3))
        centre = (
            dim[0] / 2 + rng.uniform(-0.15, 0.15),
            dim[1] / 2 + rng.uniform(-0.15, 0.15),
            rng.uniform(1.0, 1.3),
        )
        return dim, centre


@dataclass
class Room:
    """A simulated recording: ``audio`` ``(n, mics)``, ``truth_deg`` and ``speech`` ``(n,)``."""

    scenario: Scenario
    geometry: ArrayGeometry
    audio: np.ndarray
    truth_deg: np.ndarray
    speech: np.ndarray
    rt60_measured_s: float | None


def geometry(array: str) -> ArrayGeometry:
    if array == "triangle":
        return ArrayGeometry(np.array(TRIANGLE_M), name="triangle-20cm")
    return load_array(array)


def _code_hash() -> str:
    import pyroomacoustics

    import sslviz.simulate

    src = Path(sslviz.simulate.__file__).read_bytes()
    return hashlib.sha256(src + pyroomacoustics.__version__.encode()).hexdigest()[:12]


def cache_key(scenario: Scenario) -> str:
    payload = json.dumps([CACHE_VERSION, _code_hash(), asdict(scenario)], sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()[:20]


def load(scenario: Scenario, cache_dir: Path | None = DEFAULT_CACHE) -> Room:
    """Simulate ``scenario`` (or read it from ``cache_dir``; None disables the cache)."""
    geom = geometry(scenario.array)
    path = None if cache_dir is None else Path(cache_dir) / f"{cache_key(scenario)}.npz"
    if path is not None and path.exists():
        with np.load(path) as z:
            rt60 = float(z["rt60"])
            return Room(
                scenario,
                geom,
                z["audio"].astype(np.float64),
                z["truth"].astype(np.float64),
                z["speech"],
                None if math.isnan(rt60) else rt60,
            )
    from sslviz.simulate import simulate, speech_phrases

    signal, mask = speech_phrases(FS, scenario.duration_s, seed=scenario.seed)
    dim, centre = scenario.room()
    az = scenario.azimuth_deg
    sim = simulate(
        geom.positions_m - geom.centroid_m,
        signal,
        FS,
        az if isinstance(az, int | float) else [list(p) for p in az],
        scenario.distance_m,
        scenario.rt60_s,
        scenario.snr_db,
        room_dim_m=dim,
        array_center_m=centre,
        noise=scenario.noise,  # type: ignore[arg-type]
        n_noise_sources=scenario.n_noise_sources,
        seed=scenario.seed,
        source_mask=mask,
    )
    # Stored as float32 (half the disk); always round-tripped, so cached and fresh runs agree.
    audio = sim.audio.astype(np.float32)
    rt60 = sim.metadata.get("rt60_measured_s")
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez_compressed(
            tmp,
            audio=audio,
            truth=sim.truth_azimuth_deg.astype(np.float32),
            speech=sim.mask,
            rt60=np.float64(np.nan if rt60 is None else rt60),
        )
        tmp.replace(path)
    return Room(
        scenario,
        geom,
        audio.astype(np.float64),
        sim.truth_azimuth_deg.astype(np.float32).astype(np.float64),
        sim.mask,
        rt60,
    )


def frame_truth(room: Room, center_sample: np.ndarray, frame_samples: int = 512) -> tuple:
    """``(truth_deg, speech)`` ``(F,)`` each, for frames centred at ``center_sample``.

    ``speech`` marks frames with at least :data:`SPEECH_SHARE` of their samples in the clean
    source's activity mask; ``truth_deg`` is the azimuth heard at the frame centre.
    """
    c = np.asarray(center_sample, dtype=np.int64)
    n = room.speech.shape[0]
    csum = np.concatenate([[0], np.cumsum(room.speech.astype(np.int64))])
    lo = np.clip(c - frame_samples // 2, 0, n)
    hi = np.clip(c + frame_samples // 2, 0, n)
    share = (csum[hi] - csum[lo]) / frame_samples
    truth = room.truth_deg[np.clip(c, 0, n - 1)]
    return truth, share >= SPEECH_SHARE


# ------------------------------------------------------------------------------ scenario sets

RT60S = (0.3, 0.6)


def _static(group: str, array: str, distance: float, azimuths, noise: str, seed0: int) -> list:
    out = []
    for r, rt60 in enumerate(RT60S):
        for az in azimuths:
            # Seeded by the azimuth, not its index, so quick rooms are a subset of the full set.
            seed = seed0 + 400 * r + int(az)
            out.append(Scenario(group, array, distance, float(az), rt60, seed, noise=noise))
    return out


def _track(start: float, speed: float, duration: float) -> Track:
    return ((0.0, start), (duration, start + speed * duration))


# (start azimuth deg, speed deg/s) of the moving-source tracks, 6 s each: 20..50 deg/s, both ways.
MOVING_TRACKS = ((-70.0, 25.0), (100.0, -35.0), (-160.0, 45.0), (20.0, -50.0))


def scenarios(quick: bool = False, seed_offset: int = 0) -> list[Scenario]:
    """All benchmark rooms (``quick``: a subset with every column, for a few-minute run).

    - ``1m``/``2m``/``3m``: the 20 cm triangle, azimuths every 30 deg (quick: every 90), RT60 0.3
      and 0.6 s, white noise at 14 dB SNR;
    - ``diffuse``: triangle at 2 m, every 45 deg (quick: 90), both RT60s, 4 noise point sources
      (2 babble + 2 pink) plus sensor noise, 14 dB SNR;
    - ``4mic``: the square-4mic-10cm preset at 2 m, every 30 deg (quick: 90), both RT60s, white;
    - ``respeaker``: the same with the respeaker-usb-v2 preset (4 mics on a 32 mm radius);
    - ``moving``: triangle at 2 m, 4 tracks at 25..50 deg/s, 2 each way (quick: 1 each way),
      both RT60s, white.

    ``seed_offset`` shifts every seed (other speech, rooms and noise): a held-out set to check
    that settings tuned on the default set carry over.
    """
    step = 90 if quick else 30
    out: list[Scenario] = []
    for d, dist in enumerate((1.0, 2.0, 3.0)):
        seed0 = 1000 * (d + 1) + seed_offset
        out += _static(f"{dist:g}m", "triangle", dist, range(0, 360, step), "white", seed0)
    out += _static("diffuse", "triangle", 2.0, range(0, 360, 90 if quick else 45), "diffuse", 5000)
    out += _static(
        "4mic", "square-4mic-10cm", 2.0, range(0, 360, step), "white", 6000 + seed_offset
    )
    out += _static(
        "respeaker", "respeaker-usb-v2", 2.0, range(0, 360, step), "white", 8000 + seed_offset
    )
    for r, rt60 in enumerate(RT60S):
        for k, (start, speed) in enumerate(MOVING_TRACKS):
            if quick and k >= 2:  # one track each way, so an angle bias does not read as lag
                continue
            out.append(
                Scenario(
                    "moving",
                    "triangle",
                    2.0,
                    _track(start, speed, 6.0),
                    rt60,
                    7000 + 100 * r + k + seed_offset,
                    duration_s=6.0,
                )
            )
    return out
