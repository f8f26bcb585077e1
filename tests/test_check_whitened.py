"""The whitened (GCC-PHAT) block correlation of ``sslviz check`` (analysis/check/delays_fast.py)
and the spacing verdict read from it, on synthetic signals: a pure delay peaks at 1 at the
engine's delay convention, and a far-field source heard by an array declared at half its size
is a spacing fault there."""

from __future__ import annotations

import numpy as np

from sslviz.analysis.check import order as order_mod
from sslviz.analysis.check.delays import measure_delays
from sslviz.analysis.check.delays_fast import block_phat
from sslviz.analysis.check.spacing import (
    WHITENED_GAIN_FAIL,
    WHITENED_GAIN_WARN,
    whitened_result,
    whitened_scale,
)
from sslviz.engine.geometry import ArrayGeometry

FS, C = 16000.0, 343.0


def delayed_noise(delays: list[int], n: int = 32000, seed: int = 1) -> np.ndarray:
    """``(n, len(delays))`` one white noise in bursts, channel k delayed by ``delays[k]``
    samples."""
    x = bursts(np.random.default_rng(seed).standard_normal(n + 128))
    return np.stack([x[64 - d : 64 - d + n] for d in delays], axis=1)


def bursts(x: np.ndarray) -> np.ndarray:
    """``x`` on for 0.3 s, 30 dB down for 0.2 s, in turn: the check measures loud blocks only."""
    on = (np.arange(x.size) % 8000) < 4800
    return x * np.where(on, 1.0, 0.03)


def square(a: float) -> ArrayGeometry:
    return ArrayGeometry(np.array([[a, a, 0], [-a, a, 0], [-a, -a, 0], [a, -a, 0]], float))


def far_field(geometry: ArrayGeometry, azimuth_deg: float, n: int = 48000) -> np.ndarray:
    """``(n, mics)`` a white noise from far away at ``azimuth_deg`` (fractional delays by
    the FFT's phase), in the array's plane."""
    rng = np.random.default_rng(3)
    spectrum = np.fft.rfft(bursts(rng.standard_normal(n)))
    freqs = np.fft.rfftfreq(n, 1.0 / FS)
    u = np.array([np.cos(np.deg2rad(azimuth_deg)), np.sin(np.deg2rad(azimuth_deg)), 0.0])
    arrival_s = -(geometry.positions_m @ u) / C  # nearer the source: earlier
    return np.stack(
        [np.fft.irfft(spectrum * np.exp(-2j * np.pi * freqs * t), n) for t in arrival_s], axis=1
    )


def test_pure_delay_peaks_at_one_with_the_engines_sign() -> None:
    audio = delayed_noise([0, 3, -2])
    pairs = ((0, 1), (0, 2), (1, 2))
    starts = np.arange(0, 30000, 2000)
    corr, lags = block_phat(audio, starts, 1280, pairs, 12, FS, (300.0, 6000.0))
    assert corr.shape == (starts.size, 3, lags.size)
    peak_lag = lags[np.argmax(corr, axis=-1)]
    # The plain correlation of the check reads the same pairs' delays with the same sign.
    geometry = ArrayGeometry(np.array([[0.0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]]))
    stats = measure_delays(audio, geometry, C)
    plain = [np.median(stats.delay_samples[stats.confident[:, p], p]) for p in range(3)]
    np.testing.assert_allclose(np.median(peak_lag, axis=0), np.round(plain), atol=0)
    assert set(np.abs(np.median(peak_lag, axis=0))) == {3.0, 2.0, 5.0}
    # Hann-windowed blocks of a shifted noise: the overlap is most of the block.
    assert np.all(np.max(corr, axis=-1) > 0.85)
    assert np.all(np.max(corr, axis=-1) <= 1.0 + 1e-6)


def test_no_blocks() -> None:
    corr, lags = block_phat(
        np.zeros((4000, 2)), np.zeros(0, int), 1280, ((0, 1),), 5, FS, (300, 6000)
    )
    assert corr.shape == (0, 1, 11) and lags.size == 11


def test_silent_channel_gives_zero_not_nan() -> None:
    audio = delayed_noise([0, 1])
    audio[:, 1] = 0.0
    corr, _ = block_phat(audio, np.array([0, 5000]), 1280, ((0, 1),), 5, FS, (300.0, 6000.0))
    assert np.all(np.isfinite(corr)) and np.all(corr == 0.0)


def test_half_declared_spacing_is_named_by_the_whitened_scale() -> None:
    true = square(0.1)
    audio = far_field(true, 30.0)
    declared = square(0.05)
    for geometry, faulty in ((true, False), (declared, True)):
        stats = measure_delays(audio, geometry, C)
        keep = order_mod.usable(stats.confident)
        assert keep.sum() > 10
        grid = geometry.delay_grid_samples(order_mod.AZIMUTH_GRID_DEG, FS, C)
        scale, gain = whitened_scale(stats, keep, stats.confident, grid)
        result = whitened_result(scale, gain)
        if faulty:
            assert scale == 2.0 and gain >= WHITENED_GAIN_FAIL
            assert result is not None and result.status == "fail"
            assert "whitened" in result.message and "multiply the mic positions by 2" in (
                result.message
            )
        else:
            assert scale == 1.0 and gain == 1.0 and result is None


def test_whitened_result_needs_a_fault_sized_scale_and_the_gain() -> None:
    assert whitened_result(1.41, 3.0) is None  # half an octave: not a fault's size
    assert whitened_result(2.0, WHITENED_GAIN_WARN - 0.01) is None
    warn = whitened_result(2.0, WHITENED_GAIN_WARN + 0.01)
    assert warn is not None and warn.status == "warn"
    fail = whitened_result(0.5, WHITENED_GAIN_FAIL)
    assert (
        fail is not None
        and fail.status == "fail"
        and f"({WHITENED_GAIN_FAIL:.2f} times" in (fail.message)
    )
