"""Simulated rooms: delays, SNR, moving truth, determinism (sslviz.simulate)."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest
from scipy.signal import correlate, correlation_lags

pytest.importorskip("pyroomacoustics")

from sslviz.engine.geometry import ArrayGeometry  # noqa: E402
from sslviz.errors import SslvizError  # noqa: E402
from sslviz.simulate import activity_mask, simulate, speech, speech_phrases  # noqa: E402

FS = 16000
C = 343.0
TRIANGLE = np.array([[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]])
needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="needs espeak-ng")


def xcorr_delays(audio: np.ndarray, pairs: tuple[tuple[int, int], ...], max_lag: int) -> np.ndarray:
    """Plain cross-correlation argmax: tau maximizing sum_t x_i(t) x_j(t - tau), per pair."""
    n = audio.shape[0]
    lags = correlation_lags(n, n)
    keep = np.abs(lags) <= max_lag
    out = []
    for i, j in pairs:
        r = correlate(audio[:, i], audio[:, j], mode="full", method="fft")
        out.append(lags[keep][np.argmax(r[keep])])
    return np.array(out)


def white_source(n: int, seed: int = 123) -> np.ndarray:
    return 0.3 * np.random.default_rng(seed).standard_normal(n)


def test_xcorr_helper_sign() -> None:
    # Mic 1 hears the same signal 3 samples after mic 0 -> t_01 = arrival0 - arrival1 = -3.
    x = white_source(4000)
    audio = np.stack([x, np.concatenate([np.zeros(3), x[:-3]])], axis=1)
    assert xcorr_delays(audio, ((0, 1),), 10).tolist() == [-3]


@pytest.mark.parametrize("az", [0.0, 40.0, 135.0, -100.0, 180.0])
@pytest.mark.parametrize("distance", [1.0, 2.5])
def test_anechoic_delays_match_geometry(az: float, distance: float) -> None:
    geom = ArrayGeometry(TRIANGLE)
    res = simulate(TRIANGLE, white_source(FS // 2), FS, az, distance, rt60_s=0.0, snr_db=math.inf)
    measured = xcorr_delays(res.audio, geom.pairs, 15)
    near = geom.delay_grid_samples(np.array([az]), FS, C, source_distance_m=distance)[0]
    far = geom.delay_grid_samples(np.array([az]), FS, C)[0]
    assert np.all(np.abs(measured - near) <= 1.0), (measured, near)
    assert np.all(np.abs(measured - far) <= 1.0), (measured, far)
    assert res.metadata["max_order"] == 0
    np.testing.assert_allclose(res.truth_azimuth_deg, az if az != 180.0 else 180.0)


def test_direct_path_arrival_time() -> None:
    # An impulse from 2 m arrives at the centroid ~2/343 s later (fractional-delay offset removed).
    src = np.zeros(2000)
    src[100] = 1.0
    res = simulate(TRIANGLE, src, FS, 0.0, 2.0, 0.0, math.inf, source_mask=np.ones(2000, bool))
    expected = 100 + np.linalg.norm(TRIANGLE - [2.0, 0.0, 0.0], axis=1) / C * FS
    peaks = np.argmax(np.abs(res.audio), axis=0)
    assert np.all(np.abs(peaks - expected) <= 1.0), (peaks, expected)
    assert res.metadata["propagation_delay_samples"] == round(2.0 / C * FS)


def test_reverberant_delay_still_found() -> None:
    geom = ArrayGeometry(TRIANGLE)
    res = simulate(TRIANGLE, white_source(FS), FS, 60.0, 1.5, rt60_s=0.3, snr_db=20.0, seed=3)
    measured = xcorr_delays(res.audio, geom.pairs, 15)
    near = geom.delay_grid_samples(np.array([60.0]), FS, C, source_distance_m=1.5)[0]
    assert np.all(np.abs(measured - near) <= 1.0), (measured, near)
    assert res.metadata["max_order"] > 0


@pytest.mark.parametrize("noise", ["white", "diffuse"])
@pytest.mark.parametrize("snr", [0.0, 13.0, 25.0])
def test_snr_scaling(noise: str, snr: float) -> None:
    src = white_source(FS)
    src[: FS // 4] = 0.0  # a silent lead so the active mask matters
    mask = np.zeros(FS, bool)
    mask[FS // 4 :] = True
    kw = dict(rt60_s=0.3, room_dim_m=(6.0, 5.0, 3.0), noise=noise, seed=5, source_mask=mask)
    clean = simulate(TRIANGLE, src, FS, 20.0, 1.5, snr_db=math.inf, **kw)
    noisy = simulate(TRIANGLE, src, FS, 20.0, 1.5, snr_db=snr, **kw)
    np.testing.assert_allclose(noisy.speech, clean.speech)
    noise_part = noisy.audio - clean.audio
    p_s = np.mean(clean.audio[noisy.mask, 0] ** 2)
    p_n = np.mean(noise_part[:, 0] ** 2)
    assert abs(10 * np.log10(p_s / p_n) - snr) < 0.5
    # The speech-active mask excludes the silent lead (shifted by the propagation delay).
    delay = round(1.5 / C * FS)
    assert noisy.metadata["propagation_delay_samples"] == delay
    assert not noisy.mask[: FS // 4 + delay].any() and noisy.mask[FS // 4 + delay :].all()


def test_white_vs_diffuse_noise_correlation() -> None:
    src = white_source(FS)
    kw = dict(rt60_s=0.4, snr_db=0.0, seed=1)
    white = simulate(TRIANGLE, src, FS, 0.0, 2.0, noise="white", **kw).noise
    diffuse = simulate(TRIANGLE, src, FS, 0.0, 2.0, noise="diffuse", **kw).noise
    assert abs(np.corrcoef(white[:, 0], white[:, 1])[0, 1]) < 0.05
    assert np.corrcoef(diffuse[:, 1], diffuse[:, 2])[0, 1] > 0.2


def test_moving_truth_follows_track() -> None:
    geom = ArrayGeometry(TRIANGLE)
    n = 3 * FS
    track = [(0.0, -70.0), (3.0, 60.0)]
    res = simulate(TRIANGLE, white_source(n), FS, track, 2.0, 0.0, math.inf)
    delay = res.metadata["propagation_delay_samples"]
    t = np.maximum(np.arange(n) - delay, 0) / FS
    np.testing.assert_allclose(res.truth_azimuth_deg, np.interp(t, [0.0, 3.0], [-70.0, 60.0]))
    assert res.track == track
    # The audio follows the truth: delays on 0.25 s windows match the geometry at their centre.
    win = FS // 4
    for start in (0, FS, 2 * FS + FS // 2):
        seg = res.audio[start + 2 * delay : start + 2 * delay + win]
        az_mid = res.truth_azimuth_deg[start + 2 * delay + win // 2]
        expected = geom.delay_grid_samples(np.array([az_mid]), FS, C, source_distance_m=2.0)[0]
        measured = xcorr_delays(seg, geom.pairs, 15)
        assert np.all(np.abs(measured - expected) <= 1.0), (start, measured, expected)


def test_moving_callable_and_no_clicks() -> None:
    n = 2 * FS
    src = 0.3 * np.sin(2 * np.pi * 300 * np.arange(n) / FS)
    res = simulate(TRIANGLE, src, FS, lambda t: 30.0 * t, 2.0, 0.0, math.inf, block_s=0.05)
    assert res.metadata["moving"] and res.track is None
    assert abs(res.truth_azimuth_deg[-1] - 30.0 * (n - 1 - 93) / FS) < 0.1
    # Overlap-added blocks of a sine: the envelope stays smooth (no gaps or spikes at block edges).
    y = res.audio[FS // 4 : -FS // 4, 0]
    assert np.max(np.abs(np.diff(y))) < 1.2 * 2 * np.pi * 300 / FS * np.max(np.abs(y))


def test_determinism() -> None:
    src = white_source(FS // 2)
    kw = dict(rt60_s=0.3, snr_db=10.0, noise="diffuse", n_noise_sources=2)
    a = simulate(TRIANGLE, src, FS, 45.0, 2.0, seed=7, **kw)
    b = simulate(TRIANGLE, src, FS, 45.0, 2.0, seed=7, **kw)
    c = simulate(TRIANGLE, src, FS, 45.0, 2.0, seed=8, **kw)
    np.testing.assert_array_equal(a.audio, b.audio)
    assert not np.allclose(a.audio, c.audio)
    np.testing.assert_array_equal(a.speech, c.speech)


def test_source_must_fit_in_room() -> None:
    with pytest.raises(SslvizError, match="outside"):
        simulate(TRIANGLE, white_source(1000), FS, 90.0, 3.0, 0.0, math.inf)
    with pytest.raises(SslvizError, match="outside"):
        simulate(TRIANGLE, white_source(FS), FS, [(0.0, 0.0), (1.0, 90.0)], 3.0, 0.0, math.inf)
    # Only the part of the track the signal covers must fit: 0.1 s reaches 9 deg.
    simulate(TRIANGLE, white_source(FS // 10), FS, [(0.0, 0.0), (1.0, 90.0)], 3.0, 0.0, math.inf)


def test_activity_mask() -> None:
    x = np.zeros(8000)
    x[2000:5000] = white_source(3000)
    m = activity_mask(x)
    assert m.shape == (8000,) and m.dtype == bool
    assert not m[:1400].any() and m[2100:4900].all() and not m[5600:].any()


@needs_espeak
def test_speech_and_phrases() -> None:
    a = speech("Come on, Tirot. Come here.", fs=FS)
    assert a.ndim == 1 and 1.0 * FS < a.shape[0] < 4.0 * FS
    assert abs(np.abs(a).max() - 0.5) < 1e-9
    a[:] = 0.0  # callers get copies; the cache stays intact
    assert np.abs(speech("Come on, Tirot. Come here.", fs=FS)).max() > 0.4
    assert not np.array_equal(speech("Hello", seed=1), speech("Hello", seed=2))  # seeded pitch
    x, m = speech_phrases(FS, 6.0, seed=2)
    y, n = speech_phrases(FS, 6.0, seed=2)
    z, _ = speech_phrases(FS, 6.0, seed=3)
    assert x.shape == m.shape == (6 * FS,)
    np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(m, n)
    assert not np.array_equal(x, z)
    assert not m[: int(0.25 * FS)].any()  # the silent lead
    assert 0.4 < m.mean() < 0.95
    with pytest.raises(SslvizError, match="espeak-ng"):
        speech("hi", voice="nosuchvoicexyz")


def test_diffuse_noise_placement_and_kinds() -> None:
    res = simulate(
        TRIANGLE, white_source(FS // 4), FS, 0.0, 1.0, 0.2, 10.0, noise="diffuse", seed=4
    )
    pos = np.array(res.metadata["noise_positions_m"])
    centroid = np.mean(res.metadata["mic_positions_abs_m"], axis=0)
    assert pos.shape == (4, 3)
    assert np.all(np.linalg.norm(pos - centroid, axis=1) >= 2.0)
    assert res.metadata["noise_kinds"] == ["babble", "pink", "babble", "pink"]
    with pytest.raises(SslvizError, match="noise_kinds"):
        simulate(
            TRIANGLE,
            white_source(1000),
            FS,
            0.0,
            1.0,
            0.2,
            10.0,
            noise="diffuse",
            noise_kinds=("brown",),
        )  # type: ignore[arg-type]


@pytest.mark.slow
def test_ten_seconds_in_diffuse_noise_static_and_moving() -> None:
    # How long this takes is a figure of benchmarks/bench_simulate.py, not a test.
    src = white_source(10 * FS)
    for azimuth in (30.0, [(0.0, -70.0), (10.0, 60.0)]):
        res = simulate(TRIANGLE, src, FS, azimuth, 2.0, 0.6, 15.0, noise="diffuse", seed=1)
        assert res.audio.shape == (10 * FS, 3)
        assert np.all(np.isfinite(res.audio))
        assert res.metadata["n_noise_sources"] == 4
        assert res.metadata["moving"] == (not isinstance(azimuth, float))
