"""SNR weighting of the correlator's bins (sslviz/engine/correlation/snr.py): the noise floor, the
weights, the correlator against the reference, and the same bits whatever the block split."""

from __future__ import annotations

import dataclasses
import itertools
from typing import Any

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from reference_correlation import reference_correlation
from test_correlation_reference import (
    ATOL,
    IRREGULAR,
    SHARED_EVERY_HOP,
    Shape,
    correlate_blocks,
    make_audio,
    make_config,
    shapes,
)

from sslviz.engine.config import EngineConfig
from sslviz.engine.correlation import SubwindowCorrelator, lag_states
from sslviz.engine.correlation.snr import FLOOR_BIAS, SnrWeights
from sslviz.engine.engine import Engine
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.sliding import sliding_min
from sslviz.errors import SslvizError


@settings(max_examples=60, deadline=None, database=None)
@given(
    data=st.data(),
    window=st.integers(1, 12),
    n_rows=st.integers(0, 40),
    cuts=st.lists(st.integers(0, 40), max_size=6),
)
def test_sliding_min_is_the_direct_minimum_for_any_split(
    data: st.DataObject, window: int, n_rows: int, cuts: list[int]
) -> None:
    values = np.array(
        data.draw(st.lists(st.floats(-1e3, 1e3), min_size=3 * n_rows, max_size=3 * n_rows))
    ).reshape(n_rows, 3)
    direct = np.array([values[max(0, f - window + 1) : f + 1].min(axis=0) for f in range(n_rows)])
    history = np.zeros((0, 3))
    parts = []
    bounds = [0, *sorted(min(c, n_rows) for c in cuts), n_rows]
    for a, b in itertools.pairwise(bounds):
        parts.append(sliding_min(history, values[a:b], window))
        joined = np.concatenate([history, values[a:b]])
        history = joined[max(joined.shape[0] - window + 1, 0) :]
    assert np.array_equal(np.concatenate(parts).reshape(-1, 3), direct.reshape(-1, 3))


def test_the_floor_of_stationary_noise_is_its_mean_power() -> None:
    # White noise of power 2 per bin, 12 independent looks a frame (about what 3 mics and 4
    # overlapping sub-windows give): the floor sits near the mean, within the bias's spread.
    rng = np.random.default_rng(3)
    looks = rng.exponential(2.0, size=(2000, 12, 40)).mean(axis=1)
    weights = SnrWeights("wiener", 3.0, 94)
    floor = weights.floor(looks)[200:]
    ratio_db = 10 * np.log10(np.median(floor, axis=0) / 2.0)
    assert np.all(np.abs(ratio_db) < 1.5), ratio_db
    assert 1.0 < FLOOR_BIAS < 2.5


@pytest.mark.parametrize("kind", ["wiener", "mask"])
def test_bins_above_the_noise_count_and_noise_bins_do_not(kind: str) -> None:
    rng = np.random.default_rng(4)
    power = rng.exponential(1.0, size=(400, 12, 30)).mean(axis=1)
    power[300:, :10] *= 100.0  # 20 dB of signal in ten bins from frame 300
    weights = SnrWeights(kind, 3.0, 94)(power)
    assert weights.dtype == np.float32 and np.all((weights >= 0) & (weights <= 1))
    assert weights[300:390, :10].mean() > 0.95
    # A whole window later the floor has risen to it: a steady tone is noise, as for the gate.
    assert weights[394:, :10].mean() < 0.2
    noise_only = weights[150:, 10:]
    # Stationary noise: the Wiener weight stays low; the mask lets almost nothing through.
    assert noise_only.mean() < (0.2 if kind == "wiener" else 0.01)
    assert not np.any(SnrWeights(kind, 3.0, 94)(np.zeros((5, 30))))  # silence weighs 0


@pytest.mark.parametrize(
    ("combine", "weighting", "kind", "rescale"),
    [
        (c, w, "wiener", r)
        for c, w, r in itertools.product(("product", "average"), ("none", "phat"), (True, False))
        if w == "phat" or r
    ],
)
@settings(max_examples=4, deadline=None, database=None)
@given(
    shape=shapes(),
    seed=st.integers(0, 2**32 - 1),
    cuts=st.lists(st.integers(0, 400), max_size=5),
    window=st.integers(1, 5),
    onset_on=st.booleans(),
    beta=st.sampled_from([1.0, 0.7]),
    floor_db=st.sampled_from([0.0, 3.0]),
)
@example(IRREGULAR, 1, [0, 17, 80], 2, True, 1.0, 0.0)
@example(SHARED_EVERY_HOP, 5, [40, 41], 3, False, 0.7, 3.0)
def test_snr_weighted_correlator_equals_the_reference_for_any_block_split(
    combine: str,
    weighting: str,
    kind: str,
    rescale: bool,
    shape: Shape,
    seed: int,
    cuts: list[int],
    window: int,
    onset_on: bool,
    beta: float,
    floor_db: float,
) -> None:
    check_against_reference(
        shape, combine, weighting, kind, rescale, seed, cuts, window, onset_on, beta, floor_db
    )


@pytest.mark.parametrize("weighting", ["none", "phat"])
@pytest.mark.parametrize("rescale", [True, False])
def test_masked_correlator_equals_the_reference_for_any_block_split(
    weighting: str, rescale: bool
) -> None:
    # A hard threshold: fixed cases (float32 against float64 could flip a bin at the edge).
    for shape, seed, window, floor_db in ((IRREGULAR, 7, 2, 0.0), (SHARED_EVERY_HOP, 8, 4, 3.0)):
        check_against_reference(
            shape, "average", weighting, "mask", rescale, seed, [3, 40], window, True, 1.0, floor_db
        )


def check_against_reference(
    shape: Shape,
    combine: str,
    weighting: str,
    kind: str,
    rescale: bool,
    seed: int,
    cuts: list[int],
    window: int,
    onset_on: bool,
    beta: float,
    floor_db: float,
) -> None:
    base = make_config(shape, combine, weighting, (0.7, 0.6) if onset_on else None, None, 1.0, beta)
    # A noise window of `window` frames, so that the minimum slides within the few frames here.
    window_s = window * base.hop_samples / base.sample_rate_hz
    config = dataclasses.replace(
        base,
        snr_weighting=kind,
        snr_rescale=rescale,
        noise_window_s=window_s,
        snr_mask_db=0.0,
        snr_floor_db=floor_db,
    ).validate()
    lags = lag_states(shape[6], 1.0)
    pairs = tuple(itertools.combinations(range(shape[5]), 2))
    # Noise, and a louder stretch: some bins stand above the floor, some do not.
    x = make_audio(shape, seed, 0.3, False)
    x[x.shape[0] // 2 :] *= 4.0
    correlator = SubwindowCorrelator(config, pairs, lags)
    whole = correlate_blocks(correlator, x, [], shape)
    expected = reference_correlation(x, config, pairs, lags)
    np.testing.assert_allclose(whole, expected, rtol=0, atol=ATOL)
    cuts = [min(c, x.shape[0]) for c in cuts]
    assert np.array_equal(correlate_blocks(correlator, x, cuts, shape), whole)


def test_snr_weighting_changes_the_correlation_only_when_on() -> None:
    shape = IRREGULAR
    base = make_config(shape, "average", "phat", (0.7, 0.7), None, 1.0, 1.0)
    x = make_audio(shape, 2, 0.3, False)
    x[x.shape[0] // 2 :] *= 4.0
    pairs, lags = ((0, 1), (0, 2), (1, 2)), lag_states(3, 1.0)
    off = correlate_blocks(SubwindowCorrelator(base, pairs, lags), x, [], shape)
    on_config = dataclasses.replace(base, snr_weighting="wiener", noise_window_s=0.002)
    on = correlate_blocks(SubwindowCorrelator(on_config, pairs, lags), x, [], shape)
    assert not np.allclose(on, off, atol=1e-3)


@pytest.mark.parametrize(
    "overrides",
    [
        {"weighting": "phat", "snr_weighting": "wiener"},
        {"weighting": "phat", "phat_beta": 0.7, "snr_weighting": "mask", "snr_rescale": False},
        {"snr_weighting": "wiener"},
    ],
)
def test_the_engine_gives_the_same_frames_for_any_block_split(
    triangle: ArrayGeometry, overrides: dict[str, Any]
) -> None:
    # The SNR state (smoothed power, the window's history) over many engine chunks and calls.
    geometry = triangle
    config = EngineConfig.best(**overrides)
    rng = np.random.default_rng(5)
    n = 16000 * 3
    speechy = rng.standard_normal(n) * (np.sin(np.arange(n) / 1600.0) > 0)  # bursts and pauses
    x = 0.05 * rng.standard_normal((n, 3)) + np.stack([np.roll(speechy, d) for d in (0, 3, 6)], 1)
    whole = Engine(geometry, config).process(x)
    engine = Engine(geometry, config)
    cuts = [0, 1, 700, 700, 9000, 9001, 30000, n]
    parts = [engine.process(x[a:b]) for a, b in itertools.pairwise(cuts)]
    azimuth = np.concatenate([p.azimuth_deg for p in parts])
    assert azimuth.size == whole.azimuth_deg.size > 100
    assert np.array_equal(azimuth, whole.azimuth_deg, equal_nan=True)
    corr = np.concatenate([p.xcorr for p in parts])
    assert np.array_equal(corr, whole.xcorr)


def test_snr_weighting_is_off_in_paper_mode_and_left_out_of_its_written_config() -> None:
    paper = EngineConfig.paper()
    assert paper.snr_weighting == "off" and not paper.coherence_weighting
    assert not any(name.startswith(("snr_", "coherence_")) for name in paper.to_dict())
    best = EngineConfig.best()
    assert (best.weighting, best.snr_weighting, best.snr_noise_quantile) == ("phat", "wiener", 0.5)
    assert best.coherence_weighting and not best.snr_rescale
    written = best.to_dict()
    assert written["snr_weighting"] == "wiener" and written["coherence_weighting"] is True
    assert EngineConfig.from_dict(written) == best
    for mode in ("paper", "best"):
        config = EngineConfig.for_mode(mode)
        on = dataclasses.replace(config, snr_weighting="mask", snr_mask_db=6.0)
        written = on.to_dict()
        assert written["snr_weighting"] == "mask" and written["snr_mask_db"] == 6.0
        assert EngineConfig.from_dict(written, EngineConfig.for_mode(mode)) == on


def test_the_budget_counts_the_per_bin_noise_window(triangle: ArrayGeometry) -> None:
    # 50 min of minimum-statistics floor per bin is about 1 GB: refused in one line before
    # anything is built; the gate's own window of that length (a few MB) is not, nor best
    # mode's running-median floor (one row per bin).
    long = EngineConfig.best(noise_window_s=3000.0)
    Engine(triangle, long)
    Engine(triangle, dataclasses.replace(long, snr_weighting="off"))
    with pytest.raises(SslvizError, match="noise window .* bins"):
        Engine(triangle, dataclasses.replace(long, snr_noise_quantile=0.0))
