"""The whole engine on synthetic signals: accuracy, stage switches and stream parity."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from conftest import delayed_noise, far_field_arrivals

from sslviz.analysis.evaluation import TOLERANCE_DEG
from sslviz.engine.config import EngineConfig
from sslviz.engine.engine import CollinearArrayWarning, Engine, hold_last_accepted
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.localization import angular_error_deg
from sslviz.engine.result import FrameBatch, FrameResult, reason_labels
from sslviz.engine.result import PostFilterReason as R
from sslviz.errors import SslvizError


def bursts(x: np.ndarray, fs: int = 16000) -> np.ndarray:
    """Gate ``x`` on and off every 0.5 s, like phrases with pauses (for the activity gate)."""
    t = np.arange(x.shape[0]) / fs
    on = (np.floor(t / 0.5) % 2 == 0).astype(float)
    rng = np.random.default_rng(9)
    return x * on[:, None] + 1e-4 * rng.standard_normal(x.shape)


@pytest.mark.parametrize("mode", ["paper", "best"])
@pytest.mark.parametrize("azimuth", [-120.0, 0.0, 30.0, 95.0, 180.0])
def test_plane_wave_in_noise_is_localized(triangle, mode: str, azimuth: float) -> None:
    x = delayed_noise(
        far_field_arrivals(triangle, azimuth) + 30, 16000 * 2, seed=int(azimuth) + 200
    )
    x = bursts(x)
    config = EngineConfig.for_mode(mode)
    batch = Engine(triangle, config).process(x)
    # Score frames that lie wholly inside a burst (paper mode has no activity gate). In best
    # mode not the first: a steady sound from the very first frame is not known to be more than
    # noise until the level drops (the gate's warm-up), so it gives no estimate.
    start_s = batch.frame_index * 256 / 16000
    burst = np.floor(start_s / 0.5)
    inside = (burst == np.floor((start_s + 0.032) / 0.5)) & (burst % 2 == 0)
    if mode == "best":
        inside &= burst > 0
    est = batch.azimuth_deg[inside]
    assert est.size > 20
    err = angular_error_deg(est, azimuth)
    # Paper mode works on whole lags with a 1 m grid: a few degrees; best mode: about 1 degree.
    tolerance = 6.0 if mode == "paper" else 2.0
    assert np.median(err) < tolerance
    assert np.mean(err < TOLERANCE_DEG) > 0.95


def test_result_record_shapes(triangle) -> None:
    x = delayed_noise(far_field_arrivals(triangle, 45.0) + 30, 8000)
    # No gate: steady noise from the first frame would be gated out (an estimate is checked).
    engine = Engine(triangle, EngineConfig.best(activity_gate_db=None))
    batch = engine.process(x)
    n_frames = (8000 - 512) // 256 + 1
    n_lags, n_az = engine.lags_samples.size, 360
    assert len(batch) == n_frames
    assert batch.posterior.shape == (n_frames, 3, n_lags)
    assert batch.localization_likelihood.shape == (n_frames, n_az)
    frame = batch[3]
    assert isinstance(frame, FrameResult)
    assert frame.frame_index == 3
    assert frame.center_sample == 3 * 256 + 256
    assert frame.center_time_s == pytest.approx((3 * 256 + 256) / 16000)
    np.testing.assert_allclose(frame.posterior.sum(axis=1), 1.0)
    np.testing.assert_allclose(frame.prior.sum(axis=1), 1.0)
    assert -180.0 < frame.azimuth_deg <= 180.0
    assert 0.0 <= frame.confidence <= 1.0
    assert type(frame.reason) is R
    assert [f.frame_index for f in batch] == list(range(n_frames))


def test_blocks_of_any_size_give_identical_results(triangle) -> None:
    x = bursts(delayed_noise(far_field_arrivals(triangle, -60.0) + 30, 16000 * 3, seed=11))
    config = EngineConfig.best()
    whole = Engine(triangle, config).process(x)
    rng = np.random.default_rng(12)
    for sizes in ([1] * 700 + [47000], list(rng.integers(1, 3000, size=200))):
        engine = Engine(triangle, config)
        batches, start = [], 0
        for size in sizes:
            batches.append(engine.process(x[start : start + size]))
            start += size
            if start >= len(x):
                break
        batches.append(engine.process(x[start:]))
        parts = FrameBatch.concatenate(batches)
        for field in dataclasses.fields(FrameBatch):
            a, b = getattr(whole, field.name), getattr(parts, field.name)
            assert a.shape == b.shape, field.name
            np.testing.assert_array_equal(a, b, err_msg=field.name)


def test_paper_mode_parity_too(triangle) -> None:
    x = delayed_noise(far_field_arrivals(triangle, 10.0) + 30, 16000, seed=13)
    config = EngineConfig.paper()
    whole = Engine(triangle, config).process(x)
    engine = Engine(triangle, config)
    parts = FrameBatch.concatenate([engine.process(x[k : k + 333]) for k in range(0, len(x), 333)])
    np.testing.assert_array_equal(whole.posterior, parts.posterior)
    np.testing.assert_array_equal(whole.azimuth_deg, parts.azimuth_deg)


def test_stage_switches(triangle) -> None:
    x = delayed_noise(far_field_arrivals(triangle, 30.0) + 30, 16000, seed=14)
    base = EngineConfig.paper()
    engine = Engine(triangle, base.with_stages("xcorr"))
    raw = engine.process(x)
    # Raw cross-correlation only: a flat prior and a posterior equal to the likelihood.
    flat = engine.valid / engine.valid.sum(axis=1, keepdims=True)
    np.testing.assert_array_equal(raw.prior, np.broadcast_to(flat, raw.prior.shape))
    np.testing.assert_array_equal(raw.posterior, raw.likelihood)
    assert set(reason_labels(raw.reason)) == {"off"}
    bayes = Engine(triangle, base.with_stages("bayes")).process(x)
    assert not np.array_equal(bayes.posterior, bayes.likelihood)
    assert set(reason_labels(bayes.reason)) == {"off"}
    full = Engine(triangle, base.with_stages("full")).process(x)
    assert set(reason_labels(full.reason)) <= {"accepted", "closure", "grid"}
    np.testing.assert_array_equal(full.posterior, bayes.posterior)


def test_rejected_set_holds_the_last_accepted(triangle) -> None:
    x = delayed_noise(far_field_arrivals(triangle, 30.0) + 30, 16000, seed=15)
    # Break pair (0, 2) for 10 frames by swapping in unrelated noise on mic 2.
    x = x.copy()
    x[5000:8000, 2] = np.random.default_rng(16).standard_normal(3000) * 0.1
    batch = Engine(triangle, EngineConfig.paper(motion_sigma_samples=8.0)).process(x)
    rejected = np.flatnonzero(~batch.accepted)
    assert rejected.size > 0
    for k in rejected[rejected > 0]:
        previous = k - 1
        while not batch.accepted[previous]:
            previous -= 1
        np.testing.assert_array_equal(
            batch.selected_delay_samples[k], batch.posterior_argmax_samples[previous]
        )
        assert batch[k].reason in (R.REJECT_CLOSURE, R.REJECT_GRID)
        assert batch.pair_rejected[k].any()


def test_four_mic_array_has_six_pairs(square) -> None:
    x = delayed_noise(far_field_arrivals(square, 135.0) + 30, 16000, seed=17)
    batch = Engine(square, EngineConfig.best(activity_gate_db=None)).process(x)
    assert batch.posterior.shape[1] == 6
    assert np.median(angular_error_deg(batch.azimuth_deg, 135.0)) < 2.0


def test_two_mics_work_and_warn_about_front_back() -> None:
    pair = ArrayGeometry(np.array([[0.0, 0.1, 0.0], [0.0, -0.1, 0.0]]), name="pair")
    with pytest.warns(CollinearArrayWarning, match="front and back"):
        engine = Engine(pair, EngineConfig.best(activity_gate_db=None))
    x = delayed_noise(far_field_arrivals(pair, 60.0) + 30, 16000, seed=18)
    batch = engine.process(x)
    err = np.minimum(
        angular_error_deg(batch.azimuth_deg, 60.0), angular_error_deg(batch.azimuth_deg, 120.0)
    )
    assert np.median(err) < 3.0


def test_triangle_does_not_warn(triangle) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Engine(triangle)


def test_coincident_mics_are_rejected() -> None:
    with pytest.raises(SslvizError, match="coincident"):
        ArrayGeometry(np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.0, 0.0005]]))


def test_speed_of_sound_sets_the_lag_range(triangle) -> None:
    slow = Engine(triangle, EngineConfig.paper(speed_of_sound_m_s=200.0))
    fast = Engine(triangle, EngineConfig.paper())
    spacing = triangle.pair_spacing_m.max()
    assert slow.lags_samples.max() == np.ceil(spacing / 200.0 * 16000) + 2
    assert fast.lags_samples.max() == np.ceil(spacing / 343.0 * 16000) + 2


def test_silence_gives_no_estimate(triangle) -> None:
    batch = Engine(triangle, EngineConfig.best()).process(np.zeros((8000, 3)))
    assert np.all(np.isnan(batch.azimuth_deg))
    assert np.all(batch.confidence == 0)
    assert not batch.active.any()


def test_post_filter_reasons_keep_their_labels() -> None:
    # The CSV writes these labels; they must not change.
    labels = {r: r.label for r in R}
    assert labels == {
        R.ACCEPTED: "accepted",
        R.REJECT_CLOSURE: "closure",
        R.REJECT_GRID: "grid",
        R.HELD_INACTIVE: "inactive",
        R.NOT_CHECKED: "off",
    }
    codes = np.array([R.NOT_CHECKED, R.ACCEPTED, R.REJECT_GRID], dtype=np.uint8)
    assert reason_labels(codes).tolist() == ["off", "accepted", "grid"]


def test_batches_carry_reasons_as_small_ints(triangle) -> None:
    x = delayed_noise(far_field_arrivals(triangle, 30.0) + 30, 8000, seed=18)
    batch = Engine(triangle, EngineConfig.paper()).process(x)
    assert batch.reason.dtype == np.uint8
    assert set(batch.reason.tolist()) <= {int(r) for r in R}


def test_hold_last_accepted_carries_the_held_set_across_calls() -> None:
    delays = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [7.0, 8.0]])
    posterior = delays[:, :, None] * np.array([1.0, 10.0])  # (F, P, D) = (4, 2, 2)
    held_delays, held_post = np.array([-1.0, -2.0]), np.full((2, 2), -3.0)
    accepted = np.array([False, True, False, False])
    selected, post = hold_last_accepted(accepted, delays, posterior, held_delays, held_post)
    # Frame 0 keeps what an earlier call held; frames 2 and 3 hold frame 1's set.
    np.testing.assert_array_equal(selected, [[-1.0, -2.0], [3.0, 4.0], [3.0, 4.0], [3.0, 4.0]])
    np.testing.assert_array_equal(post, [held_post, posterior[1], posterior[1], posterior[1]])
    # All accepted: this call's own sets, unchanged.
    same, same_post = hold_last_accepted(
        np.ones(4, dtype=bool), delays, posterior, held_delays, held_post
    )
    assert same is delays and same_post is posterior


def test_engine_holds_the_last_accepted_set_from_an_earlier_call(triangle) -> None:
    x = delayed_noise(far_field_arrivals(triangle, 30.0) + 30, 16000, seed=15)
    x = x.copy()
    x[5000:8000, 2] = np.random.default_rng(16).standard_normal(3000) * 0.1
    config = EngineConfig.paper(motion_sigma_samples=8.0)
    whole = Engine(triangle, config).process(x)
    first_rejected = int(np.flatnonzero(~whole.accepted)[0])
    # Split the stream just before the first rejected frame: the next call must hold the set
    # the previous call accepted last.
    engine = Engine(triangle, config)
    split = (first_rejected - 1) * 256 + 512
    head = engine.process(x[:split])
    tail = engine.process(x[split:])
    assert tail.frame_index[0] == first_rejected and not tail.accepted[0]
    np.testing.assert_array_equal(tail.selected_delay_samples[0], head.posterior_argmax_samples[-1])
