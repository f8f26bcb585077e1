"""L(theta) with pairs weighted by their spacing (localization.py) and the band tilt
(correlation/spectra.py)."""

from __future__ import annotations

import numpy as np
import pytest

from sslviz.engine.config import EngineConfig
from sslviz.engine.correlation import SubwindowCorrelator, lag_states
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.localization import GridLocalizer
from sslviz.errors import SslvizError

SMALL_SQUARE_M = np.array([[0.032, 0, 0], [0, 0.032, 0], [-0.032, 0, 0], [0, -0.032, 0]])
H = np.sqrt(3.0) / 2.0
TRIANGLE_M = 0.1 * np.array([[1.0, 0, 0], [-0.5, H, 0], [-0.5, -H, 0]])


def _localizer(geometry: ArrayGeometry, power: float) -> GridLocalizer:
    return GridLocalizer(geometry, 16000, 343.0, 1.0, None, lag_states(5, 0.5), "cubic", power)


def test_pairs_count_by_spacing_to_the_power() -> None:
    square = ArrayGeometry(SMALL_SQUARE_M, name="small")
    spacing = square.pair_spacing_m
    assert spacing.max() / spacing.min() == pytest.approx(np.sqrt(2.0))
    rng = np.random.default_rng(3)
    corr = rng.uniform(-1.0, 1.0, (2, square.n_pairs, lag_states(5, 0.5).size))
    equal = _localizer(square, 0.0).from_posteriors(corr)
    for power in (1.0, 2.0):
        weighted = _localizer(square, power).from_posteriors(corr)
        # L(theta) is linear in each pair's correlation: one pair alone shows its weight.
        w = spacing**power / np.sum(spacing**power)
        for p in range(square.n_pairs):
            alone = np.zeros_like(corr)
            alone[:, p] = corr[:, p]
            got = _localizer(square, power).from_posteriors(alone)
            want = _localizer(square, 0.0).from_posteriors(alone) * square.n_pairs * w[p]
            assert np.allclose(got, want, atol=1e-12)
        assert not np.allclose(weighted, equal)
    # Equal spacings: any power is the plain mean, bit for bit.
    triangle = ArrayGeometry(TRIANGLE_M, name="triangle")
    corr3 = rng.uniform(-1.0, 1.0, (2, triangle.n_pairs, lag_states(5, 0.5).size))
    assert np.array_equal(
        _localizer(triangle, 2.0).from_posteriors(corr3),
        _localizer(triangle, 0.0).from_posteriors(corr3),
    )


def test_best_weights_pairs_by_spacing_squared_and_paper_does_not() -> None:
    assert EngineConfig.best().pair_weight_power == 2.0
    assert EngineConfig.paper().pair_weight_power == 0.0
    assert "pair_weight_power" not in EngineConfig.paper().to_dict()
    with pytest.raises(SslvizError, match="pair_weight_power"):
        EngineConfig.best(pair_weight_power=-1.0).validate()
    with pytest.raises(SslvizError, match="band_tilt"):
        EngineConfig.best(band_tilt=9.0).validate()


def test_a_band_tilt_keeps_a_pure_delays_peak_at_its_delay() -> None:
    # Two mics, one a delayed copy of the other: the tilted correlation still peaks at the delay
    # with the peak scaled to the mean weight, as the flat one does.
    geometry = ArrayGeometry(np.array([[0.05, 0, 0], [-0.05, 0, 0]]), name="pair")
    lags = lag_states(6, 0.5)
    rng = np.random.default_rng(4)
    x = rng.standard_normal(16000)
    delay = 2
    frames = np.stack([x[delay : delay + 512 * 20], x[: 512 * 20]])
    frames = frames.reshape(2, 20, 512).transpose(1, 0, 2).copy()
    peaks = {}
    for tilt in (0.0, 1.0):
        config = EngineConfig.best(band_tilt=tilt, snr_weighting="off", onset_alpha=0.0)
        corr = SubwindowCorrelator(config, geometry.pairs, lags, geometry.pair_spacing_m)
        out = corr.correlate(frames)[:, 0, 0]  # (F, D)
        best = lags[np.argmax(out, axis=1)]
        assert np.all(np.abs(np.abs(best) - delay) <= 0.5), (tilt, best)
        peaks[tilt] = out.max(axis=1)
    assert not np.allclose(peaks[0.0], peaks[1.0])


def test_a_negative_band_tilt_leaves_the_dc_bin_out() -> None:
    # With no band (paper mode's default), a negative tilt once gave the DC bin nearly all of
    # the weight; DC carries no delay.
    from sslviz.engine.correlation.spectra import SubwindowSpectra

    spectra = SubwindowSpectra(EngineConfig.paper(band_tilt=-2.0), nfft=512, n_pairs=1)
    assert spectra.band64[0] == 0.0
    in_band = spectra.band64[spectra.band64 > 0]
    assert np.isclose(in_band.mean(), 1.0)
    assert np.all(np.diff(spectra.band64[1:]) < 0)  # falling with frequency from bin 1 on
