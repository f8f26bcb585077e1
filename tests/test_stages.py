"""Each engine stage on exact synthetic input."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import delayed_noise

from sslviz.engine.bayes import DelayBayesFilter, gaussian_transition
from sslviz.engine.config import EngineConfig
from sslviz.engine.consistency import ConsistencyFilter
from sslviz.engine.correlation import SubwindowCorrelator, lag_states, likelihood_from_correlation
from sslviz.engine.framing import Framer
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.localization import GridLocalizer, angular_error_deg, wrap_deg
from sslviz.engine.result import PostFilterReason

FS = 16000


def test_framer_frames_cover_their_samples_exactly() -> None:
    x = np.arange(2000, dtype=float)[:, None] * np.array([[1.0, -1.0]])
    framer = Framer(512, 256, 2)
    frames, first = framer.push(x)
    assert first == 0
    assert frames.shape == ((2000 - 512) // 256 + 1, 2, 512)
    for k in range(frames.shape[0]):
        np.testing.assert_array_equal(frames[k, 0], x[k * 256 : k * 256 + 512, 0])
        np.testing.assert_array_equal(frames[k, 1], x[k * 256 : k * 256 + 512, 1])
    np.testing.assert_array_equal(framer.center_sample(np.array([0, 3])), [256, 1024])


def test_framer_is_independent_of_block_sizes() -> None:
    x = np.random.default_rng(1).standard_normal((5000, 3))
    whole, _ = Framer(512, 256, 3).push(x)
    framer = Framer(512, 256, 3)
    parts, start = [], 0
    for size in [1, 7, 300, 511, 512, 1000, 2669]:
        frames, first = framer.push(x[start : start + size])
        assert first == sum(len(p) for p in parts)
        parts.append(frames.copy())  # a view, valid until the next push
        start += size
    np.testing.assert_array_equal(np.concatenate(parts), whole)


def test_subwindow_offsets_spread_over_the_frame() -> None:
    assert EngineConfig(n_subwindows=3).subwindow_offsets_samples == (0, 128, 256)
    assert EngineConfig(n_subwindows=4).subwindow_offsets_samples == (0, 85, 171, 256)
    assert EngineConfig(n_subwindows=6).subwindow_offsets_samples[-1] == 256


@pytest.mark.parametrize("weighting", ["none", "phat"])
@pytest.mark.parametrize("delay", [-7, -1, 0, 3, 9])
def test_correlation_argmax_is_the_exact_integer_delay(weighting: str, delay: int) -> None:
    # Mic 0 hears the sound `delay` samples after mic 1: t_01 = a_0 - a_1 = delay.
    arrivals = np.array([delay, 0.0]) + 20
    x = delayed_noise(arrivals, 4096, seed=delay + 50)
    config = EngineConfig(weighting=weighting)
    lags = lag_states(12, 1.0)
    correlator = SubwindowCorrelator(config, ((0, 1),), lags)
    frames, _ = Framer(512, 256, 2).push(x)
    corr = correlator.correlate(frames)  # (F, 1, K, D)
    assert corr.shape == (frames.shape[0], 1, 4, lags.size)
    best = lags[np.argmax(corr, axis=-1)]
    assert np.all(best == delay)
    assert np.all(corr <= 1.0) and np.all(corr >= -1.0)


def test_plain_correlation_is_normalized_eq5() -> None:
    # Identical channels: the zero-lag correlation is exactly 1 (eq. 5's normalization).
    x = np.repeat(np.random.default_rng(3).standard_normal((1024, 1)), 2, axis=1)
    lags = lag_states(5, 1.0)
    correlator = SubwindowCorrelator(EngineConfig(), ((0, 1),), lags)
    frames, _ = Framer(512, 256, 2).push(x)
    corr = correlator.correlate(frames)
    np.testing.assert_allclose(corr[..., lags == 0], 1.0, atol=1e-5)  # float32 spectra
    direct = np.dot(frames[0, 0, 3:256], frames[0, 1, :253]) / np.dot(
        frames[0, 0, :256], frames[0, 0, :256]
    )
    np.testing.assert_allclose(corr[0, 0, 0, lags == 3], direct, atol=1e-5)


def test_interpolated_lags_find_a_fractional_delay() -> None:
    arrivals = np.array([2.25, 0.0]) + 20
    x = delayed_noise(arrivals, 4096, seed=4)
    config = EngineConfig.best(band_hz=None)
    lags = lag_states(8, 0.25)
    # A 20 cm pair (best mode's coherence weights model its diffuse field).
    correlator = SubwindowCorrelator(config, ((0, 1),), lags, np.array([0.2]))
    frames, _ = Framer(512, 256, 2).push(x)
    corr = correlator.correlate(frames)
    assert np.all(lags[np.argmax(corr, axis=-1)] == 2.25)


@pytest.mark.parametrize("mapping", ["clip", "exp"])
def test_likelihood_is_nonnegative_normalized_and_zero_off_valid(mapping: str) -> None:
    corr = np.random.default_rng(5).uniform(-1, 1, size=(6, 2, 4, 11))
    valid = np.ones((2, 11), dtype=bool)
    valid[1, :2] = False
    like = likelihood_from_correlation(corr, valid, EngineConfig(likelihood=mapping))
    assert like.shape == (6, 2, 11)
    assert np.all(like >= 0)
    np.testing.assert_allclose(like.sum(axis=2), 1.0)
    assert np.all(like[:, 1, :2] == 0)
    # Monotone in the summed evidence: the best state under the mapping is the best correlation.
    if mapping == "exp":
        np.testing.assert_array_equal(
            np.argmax(like[:, 0], axis=1), np.argmax(corr[:, 0].sum(axis=1), axis=1)
        )


def test_gaussian_transition_rows_are_normalized_gaussians() -> None:
    lags = lag_states(10, 1.0)
    t = gaussian_transition(lags, 2.0)
    np.testing.assert_allclose(t.sum(axis=1), 1.0)
    mid = 10
    ratio = t[mid, mid + 2] / t[mid, mid]
    np.testing.assert_allclose(ratio, np.exp(-0.5), rtol=1e-12)


def test_bayes_step_is_prediction_times_likelihood() -> None:
    lags = lag_states(4, 1.0)
    valid = np.ones((1, lags.size), dtype=bool)
    bf = DelayBayesFilter(lags, valid, sigma_samples=1.0)
    start = np.zeros((1, lags.size))
    start[0, 6] = 1.0
    bf.posterior = start
    like = np.random.default_rng(6).uniform(0.1, 1.0, size=(1, 1, lags.size))
    prior, post = bf.run(like, np.array([True]))
    expected_prior = start @ gaussian_transition(lags, 1.0)
    np.testing.assert_allclose(prior[0], expected_prior)
    expected_post = expected_prior * like[0]
    np.testing.assert_allclose(post[0], expected_post / expected_post.sum())


def test_bayes_inactive_frame_holds_the_posterior() -> None:
    lags = lag_states(4, 1.0)
    bf = DelayBayesFilter(lags, np.ones((2, lags.size), dtype=bool), sigma_samples=1.0)
    like = np.random.default_rng(7).uniform(0.1, 1.0, size=(3, 2, lags.size))
    _, post = bf.run(like, np.array([True, False, True]))
    np.testing.assert_array_equal(post[1], post[0])
    assert not np.array_equal(post[2], post[1])


def test_bayes_converges_to_a_steady_delay_and_resists_one_outlier() -> None:
    lags = lag_states(10, 1.0)
    bf = DelayBayesFilter(lags, np.ones((1, lags.size), dtype=bool), sigma_samples=1.0)
    like = np.full((20, 1, lags.size), 0.2)
    like[:, 0, 13] = 1.0  # lag 3
    like[15, 0, :] = 0.2
    like[15, 0, 2] = 1.0  # one frame says lag -8
    _, post = bf.run(like, np.ones(20, dtype=bool))
    assert np.all(lags[np.argmax(post[5:, 0], axis=1)] == 3)


def _consistency(geometry: ArrayGeometry) -> ConsistencyFilter:
    return ConsistencyFilter(geometry, FS, 343.0, 1.5, 1.5)


def test_post_filter_accepts_every_grid_direction(triangle: ArrayGeometry) -> None:
    az = np.arange(-179.0, 181.0, 7.0)
    delays = triangle.delay_grid_samples(az, FS, 343.0)
    check = _consistency(triangle).check(np.round(delays))
    assert np.all(check.accepted)
    assert set(check.reason) == {PostFilterReason.ACCEPTED}


def test_post_filter_rejects_broken_closure_and_blames_its_pairs(triangle) -> None:
    good = triangle.delay_grid_samples(np.array([30.0]), FS, 343.0)[0]
    bad = good.copy()
    bad[1] += 6.0  # pair (0, 2)
    check = _consistency(triangle).check(np.stack([good, bad]))
    assert check.accepted.tolist() == [True, False]
    assert check.reason[1] == PostFilterReason.REJECT_CLOSURE
    np.testing.assert_allclose(check.closure_residual_samples[1], 6.0, atol=1e-9)
    assert check.pair_rejected[1].all()  # the triangle's three pairs


def test_post_filter_rejects_delays_no_direction_produces(square: ArrayGeometry) -> None:
    # Closure holds (all triangles consistent) but the set is twice as long as any direction's.
    delays = square.delay_grid_samples(np.array([10.0]), FS, 343.0) * 2.0
    check = _consistency(square).check(delays)
    assert not check.accepted[0]
    assert check.reason[0] == PostFilterReason.REJECT_GRID
    assert check.pair_rejected[0].any()
    assert check.grid_residual_samples[0] > 1.5


def test_post_filter_accepts_elevated_sources(triangle: ArrayGeometry) -> None:
    # A source 50 deg above the plane gives shorter delays: still producible.
    delays = triangle.delay_grid_samples(np.array([100.0]), FS, 343.0) * np.cos(np.deg2rad(50))
    assert _consistency(triangle).check(delays).accepted[0]


@pytest.mark.parametrize("spread_m", [0.1, 0.004])  # a triangle, and one nearly on a line
def test_post_filter_nearest_producible_set_matches_brute_force(spread_m: float) -> None:
    geometry = ArrayGeometry(np.array([[0.1, 0.0, 0.0], [-0.1, spread_m, 0.0], [0.0, -0.08, 0.0]]))
    post_filter = _consistency(geometry)
    rng = np.random.default_rng(3)
    delays = rng.normal(0.0, 12.0, size=(50, 3))
    nearest = post_filter.nearest_producible(delays)
    # Every direction of the plane, at every length up to 1 (all elevations project there).
    phi = np.linspace(0.0, 2.0 * np.pi, 4001)
    radius = np.linspace(0.0, 1.0, 101)
    u = (radius[:, None, None] * np.stack([np.cos(phi), np.sin(phi)], axis=1)[None]).reshape(-1, 2)
    i, j = np.array(geometry.pairs).T
    a = (geometry.positions_m[j] - geometry.positions_m[i])[:, :2] * FS / 343.0  # (P, 2)
    candidates = u @ a.T  # (n, P)
    for d, got in zip(delays, nearest, strict=True):
        best = np.min(np.sum((candidates - d) ** 2, axis=1))
        assert np.sum((got - d) ** 2) <= best + 1e-6
        # ... and it is producible itself: A u with |u| <= 1.
        u_got = np.linalg.lstsq(a, got, rcond=None)[0]
        np.testing.assert_allclose(a @ u_got, got, atol=1e-9)
        assert np.linalg.norm(u_got) <= 1.0 + 1e-9


@pytest.mark.parametrize("azimuth", [-150.0, -90.0, 0.0, 37.0, 90.0, 179.0])
@pytest.mark.parametrize("distance", [None, 2.0])
def test_grid_localizer_inverts_the_grid(triangle, azimuth: float, distance) -> None:
    lags = lag_states(12, 0.25)
    loc = GridLocalizer(triangle, FS, 343.0, 1.0, distance, lags)
    delays = triangle.delay_grid_samples(np.array([azimuth]), FS, 343.0, distance)
    az, conf = loc.peak(loc.from_delays(delays))
    assert angular_error_deg(az, azimuth)[0] < 0.5
    assert conf[0] > 0.5
    # A posterior that is a delta at the nearest state of each pair points the same way.
    post = np.zeros((1, 3, lags.size))
    for p in range(3):
        post[0, p, np.argmin(np.abs(lags - delays[0, p]))] = 1.0
    az2, _ = loc.peak(loc.from_posteriors(post))
    assert angular_error_deg(az2, azimuth)[0] < 3.0


def test_eq7_is_inverse_squared_error(triangle) -> None:
    lags = lag_states(12, 1.0)
    loc = GridLocalizer(triangle, FS, 343.0, 1.0, None, lags)
    d = np.array([[1.0, -2.0, 3.0]])
    expected = 1.0 / (np.sum((loc.grid_delays_samples - d) ** 2, axis=1) + loc.epsilon)
    np.testing.assert_allclose(loc.from_delays(d)[0], expected)


def test_confidence_is_zero_for_a_mirror_ambiguity() -> None:
    pair = ArrayGeometry(np.array([[0.0, 0.1, 0.0], [0.0, -0.1, 0.0]]), name="line")
    lags = lag_states(12, 1.0)
    loc = GridLocalizer(pair, FS, 343.0, 1.0, None, lags)
    delays = pair.delay_grid_samples(np.array([40.0]), FS, 343.0)
    _, conf = loc.peak(loc.from_delays(delays))
    assert conf[0] < 0.05


def test_wrap_deg_range() -> None:
    np.testing.assert_allclose(
        wrap_deg(np.array([-180.0, 180.0, 540.0, -190.0])), [180, 180, 180, 170]
    )
    assert angular_error_deg(np.array([179.0]), np.array([-179.0]))[0] == pytest.approx(2.0)


def test_geometry_sign_convention(triangle: ArrayGeometry) -> None:
    # A source straight ahead (+x) reaches mic 0 (at +x) first: t_0j < 0 for j = 1, 2.
    t = triangle.delay_grid_samples(np.array([0.0]), FS, 343.0)[0]
    assert t[0] < 0 and t[1] < 0
    assert t[2] == pytest.approx(0.0, abs=1e-9)
    assert triangle.pairs == ((0, 1), (0, 2), (1, 2))


def test_bayes_matches_step_by_step_normalization_and_never_underflows() -> None:
    # The evidence jumps between the two ends of the lag range, 1e-100 elsewhere: each frame
    # shrinks the unnormalized mass by about 1e-100, so without rescaling it underflows.
    lags = lag_states(6, 1.0)
    valid = np.ones((2, lags.size), dtype=bool)
    like = np.full((40, 2, lags.size), 1e-100)
    like[0::2, :, 0] = 1.0
    like[1::2, :, -1] = 1.0
    like[:, 1] *= np.random.default_rng(11).uniform(0.5, 1.0, size=(40, lags.size))
    active = np.ones(40, dtype=bool)
    active[[5, 17, 18]] = False
    _, post = DelayBayesFilter(lags, valid, sigma_samples=0.5).run(like, active)
    transition = gaussian_transition(lags, 0.5)
    expected = np.full((2, lags.size), 1.0 / lags.size)
    for f in range(40):
        if active[f]:
            expected = (expected @ transition) * like[f]
            expected /= expected.sum(axis=1, keepdims=True)
        np.testing.assert_allclose(post[f], expected, rtol=1e-9, atol=1e-300)
