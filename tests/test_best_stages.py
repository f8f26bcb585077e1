"""The steps best mode adds beyond the paper, each on exact synthetic input."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import delayed_noise

from sslviz.engine.activity import WARMUP_MARGIN_DB, ActivityGate
from sslviz.engine.config import EngineConfig
from sslviz.engine.correlation import SubwindowCorrelator, lag_states
from sslviz.engine.framing import Framer
from sslviz.engine.localization import angular_error_deg, wrap_deg
from sslviz.engine.tracker import AzimuthTracker, speed_transition


@pytest.mark.parametrize("onset", [0.0, 0.7])
@pytest.mark.parametrize("beta", [0.5, 0.7, 1.0])
@pytest.mark.parametrize("delay", [-6, 0, 4])
def test_phat_beta_peaks_at_the_delay_with_height_one(beta: float, delay: int, onset: float):
    # A pure delay: every bin has the same phase slope, so the partly whitened correlation is 1
    # at the delay whatever beta (and whatever onset weights), and the argmax is exact.
    x = delayed_noise(np.array([delay, 0.0]) + 20, 4096, seed=delay + 70)
    config = EngineConfig(
        weighting="phat", phat_beta=beta, subwindow_combine="average", onset_alpha=onset
    )
    lags = lag_states(10, 1.0)
    frames, _ = Framer(512, 256, 2).push(x)
    corr = SubwindowCorrelator(config, ((0, 1),), lags).correlate(frames)[:, 0, 0]
    assert np.all(lags[np.argmax(corr, axis=1)] == delay)
    # Circular delays of a stationary signal are not exactly linear within a sub-window.
    np.testing.assert_allclose(corr.max(axis=1), 1.0, atol=0.1)


def test_phat_beta_weights_strong_bins_more() -> None:
    # Mic pair hears a loud low tone at delay +3 and weak broadband noise at delay -5: full
    # whitening lets the many weak noise bins win, partial whitening the loud tone's bins.
    rng = np.random.default_rng(3)
    n = 8192
    t = np.arange(n + 40)
    tone = np.sin(2 * np.pi * 700 * t / 16000) + np.sin(2 * np.pi * 1100 * t / 16000)
    noise = 0.02 * rng.standard_normal(n + 40)
    x = np.stack([tone[23 : 23 + n] + noise[15 : 15 + n], tone[20 : 20 + n] + noise[20 : 20 + n]])
    frames, _ = Framer(512, 256, 2).push(x.T)
    lags = lag_states(10, 1.0)
    peak = {}
    for beta in (1.0, 0.5):
        config = EngineConfig(weighting="phat", phat_beta=beta, subwindow_combine="average")
        corr = SubwindowCorrelator(config, ((0, 1),), lags).correlate(frames)[:, 0, 0]
        at = {d: corr[:, lags == d].mean() for d in (-3, 5)}
        peak[beta] = at[-3] - at[5]
    assert peak[0.5] > peak[1.0]


def test_noise_floor_is_a_sliding_minimum_and_split_invariant() -> None:
    rng = np.random.default_rng(4)
    level = -40 + rng.standard_normal(500)
    level[200:240] += 25  # speech shorter than the window
    level[300:420] += 25  # a loud stretch longer than the window becomes the new floor
    gate = ActivityGate(6.0, window_frames=50, ramp_db=10.0)
    active, weight, floor = gate.process(level)
    # Warm-up: the lowest level so far, a little lower, until a whole window was seen.
    np.testing.assert_array_equal(floor[:49], np.minimum.accumulate(level[:49]) - WARMUP_MARGIN_DB)
    for f in range(49, 500):
        assert floor[f] == level[f - 49 : f + 1].min()
    assert np.all(active[200:240] & (weight[200:240] > 0.5))
    assert active[300:349].all() and not active[380:420].any()
    assert active[49:200].mean() < 0.01
    assert np.all((weight >= 0) & (weight <= 1))
    gate.reset()
    parts = [gate.process(level[a:b]) for a, b in ((0, 1), (1, 77), (77, 77), (77, 500))]
    np.testing.assert_array_equal(np.concatenate([p[2] for p in parts]), floor)


def _bump(center_deg: np.ndarray, width_deg: float = 8.0) -> np.ndarray:
    """``(F, 360)`` log evidence: a Gaussian bump (height 1) at each frame's azimuth."""
    grid = 180.0 - np.arange(360)[::-1]
    d = wrap_deg(grid[None, :] - np.asarray(center_deg)[:, None])
    return np.exp(-0.5 * (d / width_deg) ** 2)


def _tracker(**kw: float) -> AzimuthTracker:
    args = dict(sigma_deg=0.5, max_speed_dps=60.0, speed_step_dps=20.0, switch_prob=0.002)
    args.update(kw)
    return AzimuthTracker(360, 1.0, 256 / 16000, floor=1e-4, **args)


def test_tracker_settles_on_a_static_source_and_ignores_one_outlier() -> None:
    centre = np.full(200, 40.0)
    centre[120] = -100.0  # one frame of strong evidence elsewhere
    post, seen = _tracker().run(3.0 * _bump(centre), np.ones(200))
    grid = 180.0 - np.arange(360)[::-1]
    est = grid[np.argmax(post, axis=1)]
    assert seen.all()
    np.testing.assert_allclose(post.sum(axis=1), 1.0)
    assert np.all(angular_error_deg(est[10:], 40.0) <= 1.0)


@pytest.mark.parametrize("speed", [-45.0, 30.0])
def test_tracker_follows_a_constant_speed_without_lag(speed: float) -> None:
    t = np.arange(400) * 256 / 16000
    truth = wrap_deg(-20.0 + speed * t)
    post, _ = _tracker().run(3.0 * _bump(truth), np.ones(400))
    grid = 180.0 - np.arange(360)[::-1]
    est = grid[np.argmax(post, axis=1)]
    signed = wrap_deg(est[100:] - truth[100:])
    # A random walk would trail by a few degrees at this speed; the speed states do not.
    assert abs(np.mean(signed)) < 1.0
    assert np.all(np.abs(signed) <= 2.0)


def test_tracker_predicts_through_silence_and_waits_for_evidence() -> None:
    tracker = _tracker()
    post, seen = tracker.run(np.zeros((5, 360)), np.zeros(5))
    assert not seen.any()
    np.testing.assert_allclose(post, 1.0 / 360)
    t = np.arange(200) * 256 / 16000
    truth = wrap_deg(10.0 + 40.0 * t)
    weight = np.ones(200)
    weight[120:160] = 0.0  # a pause: prediction only
    post, seen = tracker.run(3.0 * _bump(truth), weight)
    assert seen.all()
    grid = 180.0 - np.arange(360)[::-1]
    est = grid[np.argmax(post, axis=1)]
    # Through the pause the estimate keeps moving with the source.
    assert np.all(angular_error_deg(est[100:], truth[100:]) <= 3.0)


def test_onset_weights_keep_onsets_and_drop_decaying_tails() -> None:
    # White noise that starts at sample 4000 and then decays like a reverberant tail.
    rng = np.random.default_rng(8)
    n = 16000
    env = np.where(np.arange(n) >= 4000, np.exp(-(np.arange(n) - 4000) / 1600.0), 0.0)
    x = (rng.standard_normal(n) * env + 1e-4 * rng.standard_normal(n))[:, None].repeat(2, axis=1)
    config = EngineConfig(weighting="phat", subwindow_combine="average", onset_alpha=1.0)
    correlator = SubwindowCorrelator(config, ((0, 1),), lag_states(5, 1.0))
    assert correlator.onset is not None
    frames, _ = Framer(512, 256, 2).push(x)
    spectra = np.fft.rfft(frames[:, :, None, :256], n=correlator.nfft, axis=-1)
    # Mean power over mics and sub-windows (no band: every bin counts), as the correlator feeds it.
    power = (np.abs(spectra.astype(np.complex64)) ** 2).mean(axis=(1, 2), dtype=np.float64)
    weight = correlator.onset(power)
    onset = 4000 // 256  # first frame whose (first) sub-window reaches into the burst
    assert weight[onset : onset + 2].mean() > 0.8
    assert weight[onset + 8 :].mean() < 0.1  # the tail: its power is all old
    # Split invariance: the recent power is carried across calls.
    correlator.reset()
    parts = [correlator.onset(power[a:b]) for a, b in ((0, 7), (7, 30), (30, None))]
    np.testing.assert_array_equal(np.concatenate(parts), weight)


@pytest.mark.parametrize("every", [1, 3, 4])
def test_tracker_gives_the_same_result_for_any_block_split(every: int) -> None:
    rng = np.random.default_rng(9)
    evidence = 3.0 * _bump(wrap_deg(30.0 + 40.0 * np.arange(300) * 0.016)) + rng.random((300, 360))
    weight = rng.random(300) * (rng.random(300) > 0.2)
    whole, seen = _tracker(predict_every=every).run(evidence, weight)
    tracker = _tracker(predict_every=every)
    parts, start = [], 0
    for size in (1, 2, 5, 64, 3, 100, 125):
        parts.append(tracker.run(evidence[start : start + size], weight[start : start + size])[0])
        start += size
    np.testing.assert_array_equal(np.concatenate(parts), whole)


def test_speed_transition_is_stochastic_and_pulls_towards_standstill() -> None:
    m = speed_transition(7, p_switch=0.01, p_drift=0.2, away=0.8)
    np.testing.assert_allclose(m.sum(axis=1), 1.0)
    assert np.all(m >= 0)
    mid = 3
    # From +20 deg/s (index 4): towards 0 more likely than towards +40.
    assert m[mid + 1, mid] > m[mid + 1, mid + 2]
    assert m[mid - 1, mid] > m[mid - 1, mid - 2]
    np.testing.assert_allclose(m[mid, mid - 1], m[mid, mid + 1])
    np.testing.assert_allclose(m, m[::-1, ::-1])  # symmetric in the sign of the speed


def test_speed_drift_follows_a_speed_between_the_grid_speeds() -> None:
    t = np.arange(400) * 256 / 16000
    truth = wrap_deg(-20.0 + 30.0 * t)  # halfway between the 20 and 40 deg/s hypotheses
    errors = {}
    for drift in (0.0, 0.05):
        tracker = _tracker(drift_prob=drift, predict_every=4)
        post, _ = tracker.run(1.0 * _bump(truth, width_deg=20.0), np.ones(400))
        grid = 180.0 - np.arange(360)[::-1]
        errors[drift] = abs(np.mean(wrap_deg(grid[np.argmax(post, axis=1)][100:] - truth[100:])))
    assert errors[0.05] < 0.5 * errors[0.0]


def test_frames_whose_raw_peaks_do_not_close_count_less(triangle) -> None:
    from conftest import far_field_arrivals

    from sslviz.engine.engine import Engine

    x = delayed_noise(far_field_arrivals(triangle, 30.0) + 30, 16000, seed=21).copy()
    x[3000:12000, 2] = np.random.default_rng(22).standard_normal(9000) * 0.1  # mic 2 unrelated
    engine = Engine(triangle, EngineConfig.best())
    batch = engine.process(x)
    closure = engine.post_filter.closure_residuals(batch.xcorr_argmax_samples).max(axis=1)
    broken = closure > engine.config.closure_tolerance_samples
    assert broken.sum() >= 5 and (~broken).sum() >= 20
    assert engine.config.tracker_reject_weight < 1.0
    off = Engine(triangle, EngineConfig.best(tracker_reject_weight=1.0)).process(x)
    live = off.tracker_weight > 0
    np.testing.assert_allclose(
        batch.tracker_weight[broken & live],
        engine.config.tracker_reject_weight * off.tracker_weight[broken & live],
    )
    np.testing.assert_array_equal(batch.tracker_weight[~broken], off.tracker_weight[~broken])
