"""The tracker's optional inputs: the spatial background of L(theta) and the loudness weight."""

from __future__ import annotations

import numpy as np
import pytest

from sslviz.engine.activity import LoudnessWeight
from sslviz.engine.background import SpatialFloor
from sslviz.engine.config import EngineConfig
from sslviz.engine.engine import Engine
from sslviz.engine.geometry import ArrayGeometry

TRIANGLE_M = np.array([[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]])


def _steady_and_intermittent(n_frames: int = 400, n_az: int = 36) -> np.ndarray:
    """``(F, A)``: azimuth 5 at 0.5 in every frame, azimuth 20 at 0.8 in bursts (40 on, 40 off)."""
    rng = np.random.default_rng(3)
    loc = 0.02 * rng.standard_normal((n_frames, n_az))
    loc[:, 5] += 0.5
    on = (np.arange(n_frames) // 40) % 2 == 1
    loc[on, 20] += 0.8
    return loc


def test_spatial_floor_takes_out_the_steady_source_and_keeps_the_intermittent_one() -> None:
    loc = _steady_and_intermittent()
    floor = SpatialFloor(loc.shape[1], sub_frames=8, n_sub=12).process(loc)
    late = slice(200, None)
    # The steady direction's floor is its level; the bursts' direction falls back in each pause.
    assert floor[late, 5].min() > 0.4
    assert floor[late, 20].max() < 0.1
    on = (np.arange(loc.shape[0]) // 40) % 2 == 1
    cleaned = loc - floor
    assert np.all(np.argmax(cleaned[late][on[late]], axis=1) == 20)
    # Without it, the steady source wins some burst frames' runner-up and all the pauses.
    assert np.all(np.argmax(loc[late][~on[late]], axis=1) == 5)


def test_spatial_floor_is_causal_and_zero_before_the_first_sub_block() -> None:
    loc = _steady_and_intermittent()
    floor = SpatialFloor(loc.shape[1], sub_frames=8, n_sub=4).process(loc)
    assert np.all(floor[:8] == 0.0)
    assert np.all(floor >= 0.0)
    # A frame's floor depends on earlier frames only.
    changed = loc.copy()
    changed[100:] += 5.0
    again = SpatialFloor(loc.shape[1], sub_frames=8, n_sub=4).process(changed)
    np.testing.assert_array_equal(again[:104], floor[:104])


@pytest.mark.parametrize("sizes", [(1, 7, 300, 92), (37, 363), (8, 8, 384)])
def test_spatial_floor_same_for_any_block_split(sizes: tuple[int, ...]) -> None:
    loc = _steady_and_intermittent()
    whole = SpatialFloor(loc.shape[1], 8, 5).process(loc)
    split = SpatialFloor(loc.shape[1], 8, 5)
    edges = np.cumsum((0, *sizes))
    parts = [split.process(loc[a:b]) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    np.testing.assert_array_equal(np.concatenate(parts), whole)


def test_loudness_weight_ramps_below_the_recent_peak() -> None:
    lw = LoudnessWeight(window_frames=10, free_db=6.0, ramp_db=12.0, min_weight=0.1)
    levels = np.array([-20.0, -20.0, -26.0, -32.0, -50.0, -14.0, -20.0])
    w = lw.process(levels)
    np.testing.assert_allclose(w, [1.0, 1.0, 1.0, 0.5, 0.1, 1.0, 1.0])
    # The peak is forgotten after the window: 10 frames later -20 dB is the loudest again.
    w = lw.process(np.full(12, -20.0))
    assert w[0] == pytest.approx(1.0) and w[-1] == 1.0
    lw2 = LoudnessWeight(window_frames=10, free_db=0.0, ramp_db=12.0)
    assert lw2.process(np.array([-8.0, -20.0]))[1] == pytest.approx(0.0)


def test_loudness_weight_same_for_any_block_split() -> None:
    levels = np.random.default_rng(1).uniform(-40, -10, 500)
    whole = LoudnessWeight(50, 6.0, 12.0).process(levels)
    lw = LoudnessWeight(50, 6.0, 12.0)
    parts = [lw.process(levels[a : a + 33]) for a in range(0, 500, 33)]
    np.testing.assert_array_equal(np.concatenate(parts), whole)


def test_engine_with_the_new_inputs_any_split_and_paper_unchanged() -> None:
    rng = np.random.default_rng(0)
    audio = 0.01 * rng.standard_normal((16000, 3))
    burst = rng.standard_normal((8000, 1)) * np.array([1.0, 0.9, 1.1])
    audio[4000:12000] += burst * np.where(np.arange(8000) < 4000, 0.2, 0.05)[:, None]
    geom = ArrayGeometry(TRIANGLE_M)
    cfg = EngineConfig.best(tracker_background_scale=1.0, tracker_loudness_ramp_db=12.0)
    whole = Engine(geom, cfg).process(audio)
    e = Engine(geom, cfg)
    parts = [e.process(audio[a : a + 1500]) for a in range(0, audio.shape[0], 1500)]
    np.testing.assert_array_equal(np.concatenate([p.azimuth_deg for p in parts]), whole.azimuth_deg)
    np.testing.assert_array_equal(
        np.concatenate([p.tracker_weight for p in parts]), whole.tracker_weight
    )
    plain = Engine(geom, EngineConfig.best()).process(audio)
    assert not np.array_equal(plain.tracker_weight, whole.tracker_weight)
    # Paper mode's config holds none of the new fields' effects, and writes none of them.
    assert not any(k.startswith("tracker_background") for k in EngineConfig.paper().to_dict())


def test_a_best_config_written_before_the_new_fields_reads_back_as_it_ran() -> None:
    before = EngineConfig.best(
        tracker_loudness_ramp_db=0.0,
        tracker_loudness_free_db=6.0,
        tracker_loudness_max_weight=1.0,
        tracker_background_scale=0.0,
        tracker_reject_weight=0.2,
    )
    table = {
        k: v
        for k, v in before.to_dict().items()
        if not k.startswith(("tracker_loudness", "tracker_background"))
    }
    assert EngineConfig.from_dict(table) == before
    assert EngineConfig.from_dict(table) != EngineConfig.best()
    # best() itself round-trips, new fields included.
    assert EngineConfig.from_dict(EngineConfig.best().to_dict()) == EngineConfig.best()


def test_spatial_floor_same_for_any_memory_layout_of_its_input() -> None:
    # The engine's L(theta) may come in Fortran order (a transposed product): the sub-block
    # sums must not change their rounding with it.
    loc = np.random.default_rng(1).standard_normal((400, 360))
    c_order = SpatialFloor(360, 8, 12).process(loc)
    f_order = SpatialFloor(360, 8, 12).process(np.asfortranarray(loc))
    np.testing.assert_array_equal(c_order, f_order)
