"""``sslviz check`` with a known direction: peaks that tie several channel orders leave the
choice to the steered power there, and a scale read under a wrong order does not stand once
the named order explains the correlations at the declared scale."""

from __future__ import annotations

import numpy as np

from sslviz.analysis.check import order as order_mod
from sslviz.analysis.check.geometry_checks import order_explains_scale
from sslviz.analysis.check.order_choice import fit_at_truth

FS, C = 16000.0, 343.0
LAGS = np.arange(-20.0, 21.0)
TRUTH_DEG = 30.0


def _triangle_grid() -> tuple[tuple[tuple[int, int], ...], np.ndarray]:
    from sslviz.engine.geometry import ArrayGeometry

    r = 0.2 / np.sqrt(3.0)
    a = np.deg2rad([0.0, 120.0, 240.0])
    g = ArrayGeometry(np.stack([r * np.cos(a), r * np.sin(a), np.zeros(3)], axis=1))
    return g.pairs, g.delay_grid_samples(order_mod.AZIMUTH_GRID_DEG, FS, C)


def _at_truth(grid: np.ndarray, n_blocks: int) -> np.ndarray:
    idx = int(round(TRUTH_DEG - order_mod.AZIMUTH_GRID_DEG[0])) % 360
    return np.repeat(grid[idx][None], n_blocks, axis=0)


def _as_recorded(pairs: tuple[tuple[int, int], ...], delays: np.ndarray, perm: tuple[int, ...]):
    """The slot-pair delays a recording whose channels are in the order ``perm`` gives."""
    where, sign = order_mod.pair_map(pairs, perm)
    out = np.empty_like(delays)
    out[:, where] = delays * sign
    return out


def _correlation(delays: np.ndarray) -> np.ndarray:
    return np.exp(-0.5 * ((LAGS[None, None, :] - delays[..., None]) / 0.8) ** 2)


def test_peaks_that_tie_leave_the_order_to_the_steered_power_at_the_truth() -> None:
    pairs, grid = _triangle_grid()
    n = 12
    truth = np.full(n, TRUTH_DEG)
    swap = (1, 0, 2)
    # Peaks at lag 0 on every pair fit every order alike (a tiny array's peaks, roughly).
    tau, mask = np.zeros((n, 3)), np.ones((n, 3), dtype=bool)
    use = np.ones(3, dtype=bool)
    others = [(0, 2, 1), swap]  # the declared order fits worse (not among the ties)
    swapped = _correlation(_as_recorded(pairs, _at_truth(grid, n), swap))
    steer = (swapped, np.ones(n, dtype=bool), LAGS, grid, use)
    assert fit_at_truth(tau, mask, pairs, others, grid, truth)[1] == (0, 2, 1)
    assert fit_at_truth(tau, mask, pairs, others, grid, truth, steer)[1] == swap
    # When the declared order ties too, it stays (fewest channels moved), whatever the power.
    everything = [(0, 1, 2), *others]
    assert fit_at_truth(tau, mask, pairs, everything, grid, truth, steer)[1] == (0, 1, 2)


def test_a_scale_read_under_a_wrong_order_is_dropped_only_when_the_order_explains_it() -> None:
    pairs, grid = _triangle_grid()
    n = 12
    truth = np.full(n, TRUTH_DEG)
    use = np.ones(3, dtype=bool)
    swap = (1, 0, 2)
    swapped = _correlation(_as_recorded(pairs, _at_truth(grid, n), swap))
    assert order_explains_scale(swapped, LAGS, grid, truth, pairs, use, swap, 0.25)
    # A true x0.25 spacing: the correlations peak at a quarter of the declared delays.
    small = _correlation(_as_recorded(pairs, _at_truth(grid, n) * 0.25, swap))
    assert not order_explains_scale(small, LAGS, grid, truth, pairs, use, swap, 0.25)
    # The units' scales (read off the peaks) are never dropped here.
    assert not order_explains_scale(swapped, LAGS, grid, truth, pairs, use, swap, 0.001)
