"""Seeded multi-source rooms for tests and benchmarks: a :class:`Scene` and its disk cache.

A scene is talker A at ``azimuth_deg`` and a second source (talker B, a fan or a TV) at
``azimuth_deg + separation_deg``, in a room drawn from the seed (as
:meth:`sslviz.simulate.scenarios.Scenario.room` does). Kinds:

- ``overlap``: A and B both talk all along (own voices, own phrase orders, B starts later);
- ``alternate``: they take turns of 1.2-2.4 s, 0.1-0.4 s apart;
- ``walk``: A static, B talks while walking past A on an arc at ``distance_b_m``, from
  ``separation_deg`` on one side of A to the same on the other, over the whole scene;
- ``fan`` / ``tv``: A talks all along; a fan or a TV (babble) at B's place, ``level_b_db``
  relative to A at the array.

:func:`load` renders a scene with :func:`sslviz.simulate.multi.render` or reads it from a
cache keyed by every field, the simulator's sources and pyroomacoustics' version.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.localization import wrap_deg
from sslviz.simulate.cache import code_hash
from sslviz.simulate.multi import (
    MultiResult,
    Source,
    alternating_turns,
    noise_source,
    render,
    talker_speech,
)
from sslviz.simulate.scenarios import FS, Scenario, geometry

SceneKind = Literal["overlap", "alternate", "walk", "fan", "tv"]
CACHE_VERSION = 1


@dataclass(frozen=True)
class Scene:
    """One multi-source room (see the module docstring). Angles deg, distances m, RT60 s."""

    group: str
    kind: SceneKind
    azimuth_deg: float
    separation_deg: float
    distance_m: float
    rt60_s: float
    seed: int
    distance_b_m: float | None = None  # None: the same as A's
    level_b_db: float = 0.0
    snr_db: float = 14.0
    duration_s: float = 6.0
    array: str = "triangle"
    max_order: int | None = None  # None: simulate()'s capped order

    @property
    def name(self) -> str:
        return (
            f"{self.group}-{self.kind}-{self.distance_m:g}m-az{self.azimuth_deg:+04.0f}"
            f"-sep{self.separation_deg:g}-rt{self.rt60_s:g}-s{self.seed}"
        )

    def sources(self) -> list[Source]:
        """A, then B (a talker, a fan or a TV), with their signals and placements."""
        n = int(round(self.duration_s * FS))
        rng = np.random.default_rng(self.seed)
        voice_a, voice_b = rng.choice(5, size=2, replace=False)
        dist_b = self.distance_m if self.distance_b_m is None else self.distance_b_m
        az_b = float(wrap_deg(self.azimuth_deg + self.separation_deg))
        full = [(0.3, self.duration_s)]
        if self.kind == "alternate":
            turns_a, turns_b = alternating_turns(self.duration_s, rng)
        else:
            turns_a, turns_b = full, [(float(rng.uniform(0.6, 1.2)), self.duration_s)]
        sig_a, mask_a = talker_speech(FS, self.duration_s, int(voice_a), turns_a, self.seed)
        a = Source("talker A", "talker", sig_a, mask_a, float(self.azimuth_deg), self.distance_m)
        if self.kind in ("fan", "tv"):
            sig, mask = noise_source(self.kind, n, FS, self.seed + 1)
            label = "fan" if self.kind == "fan" else "TV"
            return [a, Source(label, self.kind, sig, mask, az_b, dist_b, self.level_b_db)]
        sig_b, mask_b = talker_speech(FS, self.duration_s, int(voice_b), turns_b, self.seed + 1)
        az: float | tuple[tuple[float, float], ...] = az_b
        if self.kind == "walk":
            start = self.azimuth_deg - self.separation_deg
            az = ((0.0, start), (self.duration_s, start + 2 * self.separation_deg))
        return [a, Source("talker B", "talker", sig_b, mask_b, az, dist_b, self.level_b_db)]

    def room(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(room dimensions, array centre), metres: the draw of a single-source room."""
        return Scenario("multi", self.array, self.distance_m, 0.0, self.rt60_s, self.seed).room()


@dataclass
class MultiRoom:
    """A loaded scene: ``audio`` ``(n, M)``; ``truth_deg`` and ``active`` ``(S, n)``."""

    scene: Scene
    geometry: ArrayGeometry
    audio: np.ndarray
    truth_deg: np.ndarray
    active: np.ndarray
    labels: tuple[str, ...]
    kinds: tuple[str, ...]


def cache_key(scene: Scene) -> str:
    payload = json.dumps(
        [CACHE_VERSION, code_hash("scenarios.py", "multi.py", "multi_scenes.py"), asdict(scene)],
        sort_keys=True,
    )
    return "multi-" + hashlib.sha256(payload.encode()).hexdigest()[:20]


def build(scene: Scene) -> MultiResult:
    """Render ``scene`` (no cache)."""
    geom = geometry(scene.array)
    dim, centre = scene.room()
    return render(
        geom.positions_m - geom.centroid_m,
        scene.sources(),
        FS,
        scene.rt60_s,
        scene.snr_db,
        room_dim_m=dim,
        array_center_m=centre,
        seed=scene.seed,
        max_order=scene.max_order,
    )


def load(scene: Scene, cache_dir: Path | None = None) -> MultiRoom:
    """Render ``scene`` or read it from ``cache_dir`` (None: no cache); audio as float32."""
    geom = geometry(scene.array)
    path = None if cache_dir is None else Path(cache_dir) / f"{cache_key(scene)}.npz"
    if path is not None and path.exists():
        with np.load(path) as z:
            return MultiRoom(
                scene,
                geom,
                z["audio"].astype(np.float64),
                z["truth"].astype(np.float64),
                z["active"],
                tuple(str(v) for v in z["labels"]),
                tuple(str(v) for v in z["kinds"]),
            )
    res = build(scene)
    audio = res.audio.astype(np.float32)
    truth = res.truth_deg.astype(np.float32)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez_compressed(
            tmp,
            audio=audio,
            truth=truth,
            active=res.active,
            labels=np.array(res.labels),
            kinds=np.array(res.kinds),
        )
        tmp.replace(path)
    return MultiRoom(
        scene,
        geom,
        audio.astype(np.float64),
        truth.astype(np.float64),
        res.active,
        res.labels,
        res.kinds,
    )
