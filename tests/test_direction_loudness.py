"""Loudness by direction: a talker's soft frames keep their weight, a quieter TV's lose it."""

from __future__ import annotations

import numpy as np
import pytest

from sslviz.engine.config import EngineConfig
from sslviz.engine.engine import Engine
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.interferer import DirectionLoudness

TRIANGLE_M = np.array([[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]])
N_AZ = 72  # 5 deg bins


def _scene(n_frames: int = 600) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(F, A)`` L(theta), ``(F,)`` levels and talker mask: a talker at bin 10 speaking in
    bursts of 40 frames (levels -10 dB, every fourth frame a soft -22 dB phoneme), a TV at bin
    40 at -20 dB in every pause."""
    rng = np.random.default_rng(5)
    loc = 0.02 * rng.standard_normal((n_frames, N_AZ))
    talker = (np.arange(n_frames) // 40) % 2 == 1
    loc[talker, 10] += 1.0
    loc[~talker, 40] += 1.0
    level = np.where(talker, -10.0, -20.0)
    level[talker & (np.arange(n_frames) % 4 == 0)] = -22.0
    return loc, level, talker


def _make() -> DirectionLoudness:
    return DirectionLoudness(
        N_AZ, level_window=190, window=190, width_bins=2, free_db=3.0, ramp_db=2.0
    )


def test_soft_talker_frames_keep_their_weight_and_the_tv_loses_it() -> None:
    loc, level, talker = _scene()
    factor, direction_db = _make().process(loc, level, np.ones(level.size, dtype=bool))
    late = np.arange(level.size) >= 120  # after the talker's first burst
    soft = talker & (level < -20.0) & late
    # A soft phoneme from the talker's direction reads at the talker's level...
    np.testing.assert_allclose(direction_db[soft & (np.arange(level.size) % 40 > 0)], -10.0)
    assert factor[soft].min() == pytest.approx(1.0)
    # ... the TV's frames, 10 dB below the talker, at their own: no weight.
    assert factor[~talker & late].max() == pytest.approx(0.0)
    # Judged by its own level (a plain loudness weight), the soft phoneme would go too.
    plain = np.clip(1.0 - (-10.0 - level[soft] - 3.0) / 2.0, 0.0, 1.0)
    assert plain.max() == 0.0


def test_a_new_direction_is_judged_by_its_own_level_and_inactive_frames_lend_none() -> None:
    loc, level, _ = _scene(100)
    dl = _make()
    active = np.ones(100, dtype=bool)
    active[40:80] = False  # the talker's burst below the gate: it lends no level
    _, direction_db = dl.process(loc, level, active)
    np.testing.assert_array_equal(direction_db[:40], level[:40])
    assert np.all(direction_db[40:80] == -200.0)
    # Before the talker's first active frame the TV is the loudest there is: full weight.
    factor, _ = _make().process(loc[:40], level[:40], active[:40])
    assert factor.min() == 1.0


@pytest.mark.parametrize("sizes", [(1, 7, 300, 292), (37, 563), (190, 190, 220)])
def test_direction_loudness_same_for_any_block_split(sizes: tuple[int, ...]) -> None:
    loc, level, _ = _scene()
    active = np.random.default_rng(2).random(level.size) > 0.1
    whole = _make().process(loc, level, active)
    dl = _make()
    edges = np.cumsum((0, *sizes))
    parts = [
        dl.process(loc[a:b], level[a:b], active[a:b])
        for a, b in zip(edges[:-1], edges[1:], strict=True)
    ]
    for k in range(2):
        np.testing.assert_array_equal(np.concatenate([p[k] for p in parts]), whole[k])


def test_engine_with_direction_loudness_any_split_and_off_in_paper() -> None:
    rng = np.random.default_rng(0)
    audio = 0.01 * rng.standard_normal((16000, 3))
    burst = rng.standard_normal((8000, 1)) * np.array([1.0, 0.9, 1.1])
    audio[4000:12000] += burst * np.where(np.arange(8000) < 4000, 0.2, 0.05)[:, None]
    geom = ArrayGeometry(TRIANGLE_M)
    # Off in best() (held-out: no gain on fan/TV, movers -0.8): switched on as tv measured it.
    cfg = EngineConfig.best(
        tracker_direction_ramp_db=2.0,
        tracker_direction_min_weight=0.2,
        tracker_direction_feeds_loudness=True,
    )
    whole = Engine(geom, cfg).process(audio)
    e = Engine(geom, cfg)
    parts = [e.process(audio[a : a + 1500]) for a in range(0, audio.shape[0], 1500)]
    np.testing.assert_array_equal(
        np.concatenate([p.tracker_weight for p in parts]), whole.tracker_weight
    )
    off = Engine(geom, EngineConfig.best()).process(audio)
    assert not np.array_equal(off.tracker_weight, whole.tracker_weight)
    assert Engine(geom, EngineConfig.paper()).direction is None
    assert not any(k.startswith("tracker_direction") for k in EngineConfig.paper().to_dict())
