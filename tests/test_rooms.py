"""The engine in simulated rooms (pyroomacoustics + espeak-ng speech), with stated tolerances.

The rooms are :mod:`sslviz.simulate.scenarios` rooms, as the accuracy benchmark's, but with seeds
of their own, so these are not the rooms the defaults were tuned on. Scoring is
:mod:`sslviz.analysis.evaluation`'s: the speech frames of the clean source; a frame without an
estimate is a miss.

Tolerances (best mode unless said): 2 m, RT60 0.3 s, 14 dB SNR, 4 azimuths: >= 95 % within 15 deg
and median error <= 3 deg; paper mode >= 75 % and median <= 5 deg; the raw cross-correlation
stage does not reach the best-mode bound (the room is hard enough to tell methods apart). 3 m at
RT60 0.6 s: >= 90 %. Diffuse noise: >= 90 %. A 4-mic square: >= 95 %. A source moving at 40 deg/s:
>= 90 % and a lag of at most 60 ms. A few seconds in all.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

pytest.importorskip("pyroomacoustics")
if shutil.which("espeak-ng") is None:  # pragma: no cover - depends on the environment
    pytest.skip("needs espeak-ng", allow_module_level=True)

from sslviz.analysis.evaluation import GroupScore  # noqa: E402
from sslviz.engine.config import EngineConfig  # noqa: E402
from sslviz.engine.engine import Engine  # noqa: E402
from sslviz.simulate.scenarios import Room, Scenario, load  # noqa: E402

pytestmark = pytest.mark.slow

SEED = 90_000  # not a benchmark seed
AZIMUTHS = (-135.0, -30.0, 60.0, 150.0)
_ROOMS: dict[Scenario, Room] = {}


def room(scenario: Scenario) -> Room:
    """Simulate once per test session (no disk cache: tests must not depend on one)."""
    if scenario not in _ROOMS:
        _ROOMS[scenario] = load(scenario, cache_dir=None)
    return _ROOMS[scenario]


def static(distance: float, rt60: float, azimuths=AZIMUTHS, **kw) -> list[Scenario]:
    array = kw.pop("array", "triangle")
    return [
        Scenario("test", array, distance, az, rt60, SEED + int(az) % 360, duration_s=4.0, **kw)
        for az in azimuths
    ]


def scored(config: EngineConfig, scenarios: list[Scenario]) -> GroupScore:
    g = GroupScore()
    for s in scenarios:
        r = room(s)
        batch = Engine(r.geometry, config).process(r.audio)
        g.add(batch.center_sample, batch.azimuth_deg, r.truth_deg, r.speech, s.moving)
    return g


def test_best_mode_at_2m() -> None:
    g = scored(EngineConfig.best(), static(2.0, 0.3))
    assert g.all_errors().size > 500
    assert g.accuracy >= 0.95, g.accuracy
    assert np.median(g.all_errors()) <= 3.0


def test_paper_mode_at_2m() -> None:
    g = scored(EngineConfig.paper(), static(2.0, 0.3))
    assert g.accuracy >= 0.75, g.accuracy
    assert np.median(g.all_errors()) <= 5.0


def test_raw_cross_correlation_does_not_reach_the_best_mode_bound() -> None:
    # The same rooms are hard enough that the paper's first stage alone fails the bound above.
    raw = scored(EngineConfig.paper().with_stages("xcorr"), static(2.0, 0.3))
    best = scored(EngineConfig.best(), static(2.0, 0.3))
    assert raw.accuracy < 0.95
    assert best.accuracy > raw.accuracy + 0.1


def test_best_mode_at_3m_in_a_reverberant_room() -> None:
    g = scored(EngineConfig.best(), static(3.0, 0.6, azimuths=(-100.0, 20.0, 130.0)))
    assert g.accuracy >= 0.90, g.accuracy


def test_best_mode_in_diffuse_noise() -> None:
    g = scored(EngineConfig.best(), static(2.0, 0.4, azimuths=(-60.0, 100.0), noise="diffuse"))
    assert g.accuracy >= 0.90, g.accuracy


def test_best_mode_on_a_four_mic_square() -> None:
    scenarios = static(2.0, 0.3, azimuths=(-160.0, 45.0), array="square-4mic-10cm")
    g = scored(EngineConfig.best(), scenarios)
    assert g.accuracy >= 0.95, g.accuracy
    assert np.median(g.all_errors()) <= 3.0


def test_best_mode_follows_a_moving_source() -> None:
    track = ((0.0, -80.0), (5.0, 120.0))  # 40 deg/s
    s = Scenario("test", "triangle", 2.0, track, 0.3, SEED + 7, duration_s=5.0)
    g = scored(EngineConfig.best(), [s])
    assert g.accuracy >= 0.90, g.accuracy
    assert abs(g.lag_ms()) <= 60.0, g.lag_ms()
