"""Two talkers in one simulated room, for the multi-source tests (cached on disk).

Built by summing two :func:`sslviz.simulate.simulate` outputs of the same room (same room
dimensions, array centre and seed): talker A with the room's noise at ``snr_db``, talker B
without noise. Each talker speaks its own phrases (B starts on another phrase, after another
lead), so their speech overlaps most of the time but does not move in step.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from sslviz.engine.geometry import ArrayGeometry
from sslviz.simulate import PHRASES, simulate, speech_phrases
from sslviz.simulate.scenarios import FS, Scenario, geometry

CACHE_DIR = Path(os.environ.get("SSLVIZ_TEST_CACHE", "~/.cache/sslviz-test-multi")).expanduser()
CACHE_VERSION = 1


@dataclass(frozen=True)
class TwoTalkers:
    """Talker A at ``azimuth_a_deg``, B at ``azimuth_b_deg`` (None: A alone), ``distance_m``."""

    azimuth_a_deg: float
    azimuth_b_deg: float | None
    distance_m: float = 1.5
    rt60_s: float = 0.3
    seed: int = 500000
    snr_db: float = 14.0
    duration_s: float = 4.0
    array: str = "triangle"


@dataclass
class TwoTalkerRoom:
    """``audio`` ``(n, mics)``; per talker ``speech`` ``(n,)`` bool activity at the mics."""

    spec: TwoTalkers
    geometry: ArrayGeometry
    audio: np.ndarray
    speech_a: np.ndarray
    speech_b: np.ndarray

    def frame_speech(self, center_sample: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(F,)`` bool activity of A and B at frame centres."""
        c = np.clip(center_sample, 0, self.audio.shape[0] - 1)
        return self.speech_a[c], self.speech_b[c]


def _key(spec: TwoTalkers) -> str:
    here = Path(__file__).read_bytes()
    payload = json.dumps([CACHE_VERSION, asdict(spec)], sort_keys=True).encode() + here
    return hashlib.sha256(payload).hexdigest()[:20]


def load(spec: TwoTalkers, cache_dir: Path | None = CACHE_DIR) -> TwoTalkerRoom:
    """Simulate ``spec`` (or read it from ``cache_dir``)."""
    geom = geometry(spec.array)
    path = None if cache_dir is None else Path(cache_dir) / f"{_key(spec)}.npz"
    if path is not None and path.exists():
        with np.load(path) as z:
            return TwoTalkerRoom(spec, geom, z["audio"].astype(np.float64), z["a"], z["b"])
    dim, centre = Scenario("multi", spec.array, spec.distance_m, 0.0, spec.rt60_s, spec.seed).room()
    mics = geom.positions_m - geom.centroid_m

    def talker(az: float, seed: int, phrases: tuple[str, ...], lead: float, snr: float):
        signal, mask = speech_phrases(FS, spec.duration_s, seed=seed, phrases=phrases, lead_s=lead)
        return simulate(
            mics,
            signal,
            FS,
            az,
            spec.distance_m,
            spec.rt60_s,
            snr,
            room_dim_m=dim,
            array_center_m=centre,
            seed=spec.seed,
            source_mask=mask,
        )

    a = talker(spec.azimuth_a_deg, spec.seed, PHRASES, 0.3, spec.snr_db)
    audio, speech_b = a.audio, np.zeros_like(a.mask)
    if spec.azimuth_b_deg is not None:
        b = talker(spec.azimuth_b_deg, spec.seed + 1, PHRASES[3:] + PHRASES[:3], 0.5, math.inf)
        audio, speech_b = a.audio + b.audio, b.mask
    audio32 = audio.astype(np.float32)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez_compressed(tmp, audio=audio32, a=a.mask, b=speech_b)
        tmp.replace(path)
    return TwoTalkerRoom(spec, geom, audio32.astype(np.float64), a.mask, speech_b)
