"""The coherent-to-diffuse coherence weights (correlation/coherence.py), the frequency-summed
coherence, and the cubic reading of L(theta) (localization.py)."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from sslviz.engine.config import EngineConfig
from sslviz.engine.correlation import SubwindowCorrelator, lag_states
from sslviz.engine.correlation.coherence import (
    CoherenceWeights,
    box_sum,
    coherent_share,
    diffuse_coherence,
)
from sslviz.engine.engine import Engine
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.localization import GridLocalizer, reading_weights
from sslviz.errors import SslvizError

SMALL_SQUARE_M = np.array([[0.032, 0, 0], [0, 0.032, 0], [-0.032, 0, 0], [0, -0.032, 0]])


def test_the_coherent_share_inverts_a_direct_plus_diffuse_mix() -> None:
    rng = np.random.default_rng(1)
    cdr = rng.uniform(0.0, 20.0, 500)
    phase = rng.uniform(-np.pi, np.pi, 500)
    diffuse = rng.uniform(-0.2, 0.99, 500)
    measured = (cdr * np.exp(1j * phase) + diffuse) / (cdr + 1.0)
    share = coherent_share(measured, diffuse)
    assert np.allclose(share, cdr / (1.0 + cdr), atol=1e-3)
    # No diffuse coherence: the share is |G|; the diffuse field's own coherence: nothing.
    g = 0.3 * np.exp(1j * phase)
    assert np.allclose(coherent_share(g, np.zeros(500)), 0.3, atol=1e-6)
    assert np.allclose(coherent_share(diffuse + 0j, diffuse), 0.0, atol=1e-6)


def _pair_spectra(coherence: np.ndarray, rng: np.random.Generator, n: int = 300) -> tuple:
    """(F, 1, b) cross-spectra and (F, 2, b) powers of two mics whose coherence is the real
    ``coherence`` (b,) (a diffuse field's), random spectra."""
    shape = (n, coherence.size)
    a = rng.standard_normal(shape) + 1j * rng.standard_normal(shape)
    b = rng.standard_normal(shape) + 1j * rng.standard_normal(shape)
    x1, x2 = a, coherence * a + np.sqrt(1.0 - coherence**2) * b
    cross = (x1 * np.conj(x2))[:, None, :].astype(np.complex64)
    power = np.stack([np.abs(x1) ** 2, np.abs(x2) ** 2], axis=1).astype(np.float32)
    return cross, power


def test_a_diffuse_field_across_a_small_pair_weighs_little_against_its_model() -> None:
    # A 45 mm pair: a diffuse field is 60-99 % coherent below 2 kHz, so its magnitude-squared
    # coherence is high; against the diffuse model it is no direct sound.
    rng = np.random.default_rng(2)
    freqs_hz = np.linspace(300.0, 2000.0, 24)
    model = diffuse_coherence(np.array([0.045]), freqs_hz, 343.0)
    assert np.all(model > 0.6)
    cross, power = _pair_spectra(model[0].astype(np.float64), rng)
    pair = np.array([0]), np.array([1])
    msc = CoherenceWeights(0.65, *pair)(cross, power)
    cdr = CoherenceWeights(0.65, *pair, diffuse=model)(cross, power)
    assert msc[20:].mean() > 0.6
    assert cdr[20:].mean() < 0.35 * msc[20:].mean()
    # A plane wave (one mic the other delayed) is direct sound either way.
    delayed = cross.copy()
    delayed[:] = (power[:, 0] * np.exp(-0.3j * np.arange(24)))[:, None, :]
    plane = np.stack([power[:, 0], power[:, 0]], axis=1)
    assert CoherenceWeights(0.65, *pair, diffuse=model)(delayed, plane)[5:].min() > 0.98


def test_summed_over_bins_a_reflection_weighs_less_and_any_split_gives_the_same() -> None:
    # Mic 2 hears the direct sound delayed by 2 samples and a reflection 40 samples later at
    # 0.8: the cross terms turn by 2 pi 40 / 256 a bin and cancel in sums over 5 bins.
    rng = np.random.default_rng(3)
    k = np.arange(60)
    omega = 2 * np.pi * k / 256
    s = rng.standard_normal((200, 60)) + 1j * rng.standard_normal((200, 60))
    x1 = s * (1 + 0.8 * np.exp(-1j * omega * 40))
    x2 = s * np.exp(-1j * omega * 2)
    cross = (x1 * np.conj(x2))[:, None].astype(np.complex64)
    power = np.stack([np.abs(x1) ** 2, np.abs(x2) ** 2], axis=1).astype(np.float32)
    pair = np.array([0]), np.array([1])
    alone = CoherenceWeights(0.65, *pair)(cross, power)
    summed = CoherenceWeights(0.65, *pair, smooth_bins=2)(cross, power)
    assert alone[10:].mean() > 0.99  # one source: fully coherent bin by bin
    assert summed[10:].mean() < 0.8
    split = CoherenceWeights(0.65, *pair, smooth_bins=2)
    parts = [split(cross[a:b], power[a:b]) for a, b in itertools.pairwise([0, 1, 1, 77, 200])]
    assert np.array_equal(np.concatenate(parts), summed)
    assert np.array_equal(box_sum(np.ones(5), 1), [2.0, 3.0, 3.0, 3.0, 2.0])


def test_cubic_weights_reproduce_a_cubic_and_linear_ones_a_line() -> None:
    u = np.linspace(0.0, 0.999, 37)
    taps, w = reading_weights(u, "cubic")
    poly = np.poly1d([0.3, -1.2, 0.5, 2.0])
    assert np.allclose(np.sum(w * poly(taps[:, None]), axis=0), poly(u), atol=1e-12)
    taps, w = reading_weights(u, "linear")
    assert np.allclose(np.sum(w * (3 * taps[:, None] - 1), axis=0), 3 * u - 1)


def test_a_cubic_reading_of_a_small_arrays_correlation_has_less_azimuth_bias() -> None:
    # Each pair's "correlation": a smooth peak at its true delay, at half-lag states. The
    # linear reading pulls the L(theta) peak towards azimuths whose delays sit on a state.
    small = ArrayGeometry(SMALL_SQUARE_M, name="small")
    lags = lag_states(5, 0.5)
    errors = {}
    for method in ("linear", "cubic"):
        loc = GridLocalizer(small, 16000, 343.0, 1.0, None, lags, method)
        worst = 0.0
        for truth in np.arange(-177.0, 180.0, 7.3):
            k = np.argmin(np.abs(loc.azimuth_grid_deg - truth))
            true = loc.grid_delays_samples[k]
            corr = np.exp(-0.5 * ((lags[None, :] - true[:, None]) / 1.5) ** 2)
            est, _ = loc.peak(loc.from_posteriors(corr[None]))
            worst = max(worst, abs(float(est[0]) - loc.azimuth_grid_deg[k]))
        errors[method] = worst
    assert errors["cubic"] <= 0.6 < errors["linear"], errors
    with pytest.raises(ValueError, match="interpolation"):
        GridLocalizer(small, 16000, 343.0, 1.0, None, lags, "quadratic")


@pytest.mark.parametrize(
    "overrides",
    [
        {"coherence_model": "cdr", "localize_interpolation": "cubic"},
        {"coherence_model": "cdr", "coherence_bins": 2},
    ],
)
def test_the_engine_with_them_gives_the_same_frames_for_any_block_split(
    overrides: dict[str, object],
) -> None:
    small = ArrayGeometry(SMALL_SQUARE_M, name="small")
    config = EngineConfig.best(**overrides)
    rng = np.random.default_rng(6)
    n = 16000 * 2
    speechy = rng.standard_normal(n) * (np.sin(np.arange(n) / 1600.0) > 0)
    heard = np.stack([np.roll(speechy, d) for d in (0, 1, 2, 1)], 1)
    x = 0.05 * rng.standard_normal((n, 4)) + heard
    whole = Engine(small, config).process(x)
    engine = Engine(small, config)
    cuts = [0, 1, 700, 700, 9000, 9001, n]
    parts = [engine.process(x[a:b]) for a, b in itertools.pairwise(cuts)]
    assert np.array_equal(np.concatenate([p.xcorr for p in parts]), whole.xcorr)
    azimuth = np.concatenate([p.azimuth_deg for p in parts])
    assert np.array_equal(azimuth, whole.azimuth_deg, equal_nan=True)
    # On: the output differs from the same config with the defaults.
    plain = dataclasses.replace(
        config, coherence_model="msc", coherence_bins=0, localize_interpolation="linear"
    )
    off = Engine(small, plain).process(x)
    assert not np.allclose(off.localization_likelihood, whole.localization_likelihood, atol=1e-4)


def test_the_settings_are_checked_and_left_out_of_paper_configs() -> None:
    for name, bad in (
        ("coherence_model", "magnitude"),
        ("localize_interpolation", "spline"),
        ("coherence_bins", 17),
    ):
        with pytest.raises(SslvizError, match=name):
            EngineConfig.from_dict({name: bad})
    written = EngineConfig.paper().to_dict()
    for name in ("coherence_model", "localize_interpolation", "coherence_bins"):
        assert name not in written
    on = dataclasses.replace(EngineConfig.paper(), localize_interpolation="cubic")
    assert EngineConfig.from_dict(on.to_dict(), EngineConfig.paper()) == on
    # The CDR model needs the spacings (the engine passes them).
    config = EngineConfig.best(coherence_model="cdr")
    with pytest.raises(ValueError, match="spacings"):
        SubwindowCorrelator(config, ((0, 1),), lag_states(5, 0.5))
