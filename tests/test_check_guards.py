"""Guards of ``sslviz check`` against readings the room makes: a clipping channel's level is
no second fault, polarity is read within the physical limit, delays beyond it need a scale,
a turn the blocks do not agree on does not fail, a channel order named by the peaks must have
the correlations' support at the known direction; and the batched order fits equal the
one-by-one fit."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from sslviz.analysis.check import order as order_mod
from sslviz.analysis.check.channels import (
    ChannelSignal,
    channel_checks,
    measure_channels,
    polarity_signs,
)
from sslviz.analysis.check.order_choice import louder_at_truth
from sslviz.analysis.check.orientation import SPREAD_FIT_DEG, orientation_result
from sslviz.analysis.check.report import DelayStats
from sslviz.analysis.check.spacing import beyond_limit_scale
from sslviz.engine.geometry import ArrayGeometry

FS, C = 16000.0, 343.0
LAGS = np.arange(-20.0, 21.0)


def triangle() -> ArrayGeometry:
    r = 0.2 / np.sqrt(3.0)
    a = np.deg2rad([0.0, 120.0, 240.0])
    return ArrayGeometry(np.stack([r * np.cos(a), r * np.sin(a), np.zeros(3)], axis=1))


def test_a_clipping_channel_fails_clipping_not_gain_too() -> None:
    rng = np.random.default_rng(1)
    n = 16000 * 3
    speech = rng.standard_normal(n) * np.repeat(rng.uniform(0.02, 0.1, n // 800), 800)
    mics = np.stack([speech + 0.002 * rng.standard_normal(n) for _ in range(3)], axis=1)
    loud = mics.copy()
    loud[:, 1] = np.clip(mics[:, 1] * 40.0, -1.0, 1.0)  # 32 dB too loud, clipped
    quiet = mics.copy()
    quiet[:, 1] = mics[:, 1] * 10.0 ** (-12 / 20)  # too quiet: no clipping, gain fails
    for audio, clipping, gain in ((loud, "fail", "ok"), (quiet, "ok", "fail")):
        signal = ChannelSignal(audio, FS)
        stats = measure_channels(audio, FS, (0, 1, 2), None, signal)
        results = {r.check: r for r in channel_checks(audio, FS, stats, None, signal)[0]}
        assert results["clipping"].status == clipping
        assert results["gain"].status == gain


def test_a_mirror_the_blocks_scatter_about_is_a_warning_not_a_fail() -> None:
    g = triangle()
    identity, symmetric = (0, 1, 2), order_mod.symmetries(g)
    tight = orientation_result(identity, (-7.0, True, 3.0, False), symmetric, g, True)
    loose = (-7.0, True, SPREAD_FIT_DEG + 40.0, False)
    scattered = orientation_result(identity, loose, symmetric, g, True)
    assert tight.status == "fail"
    assert scattered.status == "warn"
    assert "scatter" in scattered.message


def _delays_at(g: ArrayGeometry, expected: np.ndarray) -> DelayStats:
    """Blocks whose correlations peak (1) at ``(F, P)`` delays."""
    f, p = expected.shape
    corr = np.exp(-0.5 * ((LAGS[None, None, :] - expected[..., None]) / 0.8) ** 2)
    return DelayStats(
        sample_rate_hz=FS, pairs=g.pairs, frame_time_s=np.arange(f) * 0.04,
        delay_samples=expected, peak=np.ones((f, p)), confident=np.ones((f, p), dtype=bool),
        limit_samples=g.max_delay_samples(FS, C), search_samples=20.0, correlation=corr,
        lags_samples=LAGS,
    )  # fmt: skip


def test_a_named_order_needs_more_steered_power_at_the_truth_than_the_declared_one() -> None:
    g = triangle()
    grid = g.delay_grid_samples(order_mod.AZIMUTH_GRID_DEG, FS, C)
    truth = np.full(12, 30.0)
    at_truth = grid[np.round(truth - order_mod.AZIMUTH_GRID_DEG[0]).astype(int) % 360]
    swap = (1, 0, 2)
    declared_right = _delays_at(g, at_truth)
    # the recording of the swapped array: mic pair p's delay lies on the slot pair it maps to
    where, sign = order_mod.pair_map(g.pairs, swap)
    swapped = np.empty_like(at_truth)
    swapped[:, where] = at_truth * sign
    swapped_right = _delays_at(g, swapped)
    keep = np.ones(12, dtype=bool)
    mask = np.ones((12, 3), dtype=bool)
    assert not louder_at_truth(declared_right, keep, mask, grid, truth, swap)
    assert louder_at_truth(swapped_right, keep, mask, grid, truth, swap)


def test_the_batched_order_fits_equal_the_fit_of_each_order() -> None:
    rng = np.random.default_rng(3)
    g = ArrayGeometry(np.array([[0.05, 0.05, 0], [-0.05, 0.05, 0], [-0.05, -0.05, 0],
                                [0.05, -0.05, 0]], float))  # fmt: skip
    grid = g.delay_grid_samples(order_mod.AZIMUTH_GRID_DEG, FS, C)
    tau = grid[rng.integers(0, 360, 30)] + rng.normal(0.0, 0.7, (30, g.n_pairs))
    mask = rng.random((30, g.n_pairs)) > 0.2
    costs = dict(order_mod.assignment_costs(tau, mask, g.pairs, grid, g.n_mics))
    for perm in itertools.permutations(range(4)):
        d, m = order_mod.permuted(tau, mask, g.pairs, perm)
        assert abs(costs[perm] - order_mod.fit_residual(d, m, grid)) < 1e-9


def test_delays_beyond_the_limit_on_most_blocks_give_the_scale_they_need() -> None:
    g = triangle()
    limit = g.max_delay_samples(FS, C)
    rng = np.random.default_rng(5)
    tau = rng.normal(0.0, 1.0, (40, 3))
    tau[:, 0] = 1.9 * limit[0] + rng.normal(0.0, 0.3, 40)  # an end-fire pair of a x2 array
    mask = np.ones_like(tau, dtype=bool)
    needed, pairs = beyond_limit_scale(tau, mask, limit)
    assert pairs == [0]
    assert 1.8 < needed < 2.0
    tau[:10, 0] = 0.0  # a quarter within the limit: what a wall's reflections do
    assert beyond_limit_scale(tau, mask, limit)[1] == []


def test_an_inverted_mic_is_read_within_the_physical_limit() -> None:
    g = triangle()
    grid = g.delay_grid_samples(order_mod.AZIMUTH_GRID_DEG, FS, C)
    expected = grid[np.full(12, 200)]
    stats = _delays_at(g, expected)
    corr = stats.correlation
    assert corr is not None
    sign = np.array([-1.0 if 2 in pair else 1.0 for pair in g.pairs])  # mic 2 inverted
    # ... and each of its pairs has a larger positive lobe (a reflection) beyond the limit
    beyond = np.exp(-0.5 * ((LAGS - 18.0) / 0.8) ** 2)
    lobe = np.where(sign[None, :, None] < 0, 1.3 * beyond[None, None, :], 0.0)
    flipped = corr * sign[None, :, None] + lobe
    peak = np.take_along_axis(flipped, np.abs(flipped).argmax(axis=2)[..., None], 2)[..., 0]
    kept = dataclasses.replace(stats, correlation=flipped, peak=peak)
    peaks_only = dataclasses.replace(kept, correlation=None, lags_samples=None)
    assert list(polarity_signs(kept, 3)[1]) == [False, False, True]
    assert not polarity_signs(peaks_only, 3)[1].any()  # the largest peaks are all positive
