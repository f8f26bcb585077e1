"""Seeded simulated rooms for tests and benchmarks: a :class:`Scenario` and its :class:`Room`.

A :class:`Scenario` is one room: an array, a speech source at some distance and azimuth (or a
track), an RT60, an SNR and a noise kind. :func:`load` simulates it with
:func:`sslviz.simulate.simulate` (pyroomacoustics + espeak-ng speech) and can cache the result on
disk, keyed by every parameter plus a hash of the :mod:`sslviz.simulate` sources and the
pyroomacoustics version, so re-runs (tuning) skip the simulation. Everything is seeded: the same
scenario gives the same audio.

Scoring (:mod:`sslviz.analysis.evaluation`) uses the speech activity of the *clean* source, as
shifted to the mics by the simulator, never the engine's own activity gate.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sslviz.analysis.evaluation import frame_truth
from sslviz.engine.geometry import ArrayGeometry
from sslviz.files.presets import load_array
from sslviz.simulate.cache import code_hash
from sslviz.simulate.phrases import speech_phrases
from sslviz.simulate.placement import wall_distance_m
from sslviz.simulate.room import simulate

FS = 16000
TRIANGLE_M = ((0.11547, 0.0, 0.0), (-0.05774, 0.1, 0.0), (-0.05774, -0.1, 0.0))
CACHE_VERSION = 1

Track = tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class Scenario:
    """One simulated room. ``azimuth_deg`` is a fixed azimuth or a track ``((t_s, az), ...)``."""

    group: str  # a label: the benchmark column ("1m", "diffuse", "moving", ...) or "test"
    array: str  # "triangle" or an sslviz preset name
    distance_m: float
    azimuth_deg: float | Track
    rt60_s: float
    seed: int
    snr_db: float = 14.0
    noise: str = "white"  # "white" (independent per mic) or "diffuse" (point sources in the room)
    n_noise_sources: int = 4
    duration_s: float = 5.0
    # Where robots stand (:mod:`sslviz.simulate.layouts`); the defaults are the original rooms.
    room_dim_m: tuple[float, float, float] | None = None  # None: drawn from the seed (room())
    array_center_m: tuple[float, float, float] | None = None  # with room_dim_m
    array_yaw_deg: float = 0.0
    source_height_m: float = 0.0  # the talker's mouth above the array plane
    distance_track: Track | None = None  # ((t_s, horizontal distance_m), ...): walking past
    noise_kinds: tuple[str, ...] | None = None  # point-source kinds; None: simulate()'s default
    max_order: int | None = None  # image-source order; None: simulate()'s capped default
    tags: tuple[str, ...] = ()  # labels for breakdowns ("corner", "tv", "walk-past", ...)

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

        Sized so that a source 3 m away at any azimuth keeps >= 0.5 m from the walls. A scenario
        with its own ``room_dim_m`` and ``array_center_m`` returns those.
        """
        if self.room_dim_m is not None and self.array_center_m is not None:
            return self.room_dim_m, self.array_center_m
        rng = np.random.default_rng(10_000 + self.seed)
        dim = (rng.uniform(7.6, 9.0), rng.uniform(7.4, 8.2), rng.uniform(2.7, 3.3))
        centre = (
            dim[0] / 2 + rng.uniform(-0.15, 0.15),
            dim[1] / 2 + rng.uniform(-0.15, 0.15),
            rng.uniform(1.0, 1.3),
        )
        return dim, centre

    @property
    def wall_distance_m(self) -> float:
        """Horizontal distance from the array centre to the nearest wall, metres."""
        dim, centre = self.room()
        return wall_distance_m(dim, centre)


@dataclass
class Room:
    """A simulated recording: ``audio`` ``(n, mics)``, ``truth_deg`` and ``speech`` ``(n,)``."""

    scenario: Scenario
    geometry: ArrayGeometry
    audio: np.ndarray
    truth_deg: np.ndarray
    speech: np.ndarray
    rt60_measured_s: float | None

    def frame_truth(self, center_sample: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(truth_deg, speech)`` ``(F,)`` for frames centred at ``center_sample``."""
        return frame_truth(self.truth_deg, self.speech, center_sample)


def geometry(array: str) -> ArrayGeometry:
    """The 20 cm ``"triangle"``, or the sslviz preset (or array file) ``array``."""
    if array == "triangle":
        return ArrayGeometry(np.array(TRIANGLE_M), name="triangle-20cm")
    return load_array(array)


def cache_key(scenario: Scenario) -> str:
    """Name of ``scenario``'s cache file: every parameter, the simulator's code, its version."""
    payload = json.dumps(
        [CACHE_VERSION, code_hash("scenarios.py"), asdict(scenario)], sort_keys=True
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:20]


def _world_arguments(scenario: Scenario) -> dict[str, Any]:
    """simulate()'s keyword arguments for the fields a scenario sets (none for the defaults)."""
    out: dict[str, Any] = {}
    if scenario.array_yaw_deg != 0.0:
        out["array_yaw_deg"] = scenario.array_yaw_deg
    if scenario.source_height_m != 0.0:
        out["source_height_m"] = scenario.source_height_m
    if scenario.distance_track is not None:
        out["distance_track_m"] = [list(p) for p in scenario.distance_track]
    if scenario.noise_kinds is not None:
        out["noise_kinds"] = scenario.noise_kinds
    if scenario.max_order is not None:
        out["max_order"] = scenario.max_order
    return out


def load(scenario: Scenario, cache_dir: Path | None = None) -> Room:
    """Simulate ``scenario`` (or read it from ``cache_dir``; None: no cache)."""
    geom = geometry(scenario.array)
    path = None if cache_dir is None else Path(cache_dir) / f"{cache_key(scenario)}.npz"
    if path is not None and path.exists():
        with np.load(path) as z:
            cached_rt60 = float(z["rt60"])
            return Room(
                scenario,
                geom,
                z["audio"].astype(np.float64),
                z["truth"].astype(np.float64),
                z["speech"],
                None if math.isnan(cached_rt60) else cached_rt60,
            )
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
        **_world_arguments(scenario),
    )
    # Stored as float32 (half the disk); always round-tripped, so cached and fresh runs agree.
    audio = sim.audio.astype(np.float32)
    rt60: float | None = sim.metadata.get("rt60_measured_s")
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
