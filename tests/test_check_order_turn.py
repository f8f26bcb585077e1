"""``sslviz check`` with a known direction: a channel order read off the steered power alone
that is itself a rotation of the array (every order of a triangle is one) must put the
talker where the loudest turn of the array does; blocks that arrive from two directions about
equally (a reflection as loud as the direct path) name no order."""

from __future__ import annotations

import numpy as np

from sslviz.analysis.check import order as order_mod
from sslviz.analysis.check.order_choice import steered_order, turn_peaks_at_order
from sslviz.analysis.check.report import DelayStats
from sslviz.engine.geometry import ArrayGeometry

FS, C = 16000.0, 343.0
LAGS = np.arange(-20.0, 21.0)
TRUTH_DEG = 30.0
N_BLOCKS = 12


def _triangle() -> ArrayGeometry:
    r = 0.2 / np.sqrt(3.0)
    a = np.deg2rad([0.0, 120.0, 240.0])
    return ArrayGeometry(np.stack([r * np.cos(a), r * np.sin(a), np.zeros(3)], axis=1))


def _delays_at(grid: np.ndarray, azimuth_deg: float) -> np.ndarray:
    """``(P,)`` the declared array's delays from ``azimuth_deg``."""
    return grid[int(round(azimuth_deg - order_mod.AZIMUTH_GRID_DEG[0])) % 360]


def _as_recorded(pairs: tuple[tuple[int, int], ...], delays: np.ndarray, perm: tuple[int, ...]):
    """The slot-pair delays a recording whose channels are in the order ``perm`` gives."""
    where, sign = order_mod.pair_map(pairs, perm)
    out = np.empty_like(delays)
    out[..., where] = delays * sign
    return out


def _correlation(delays: np.ndarray, height: float = 1.0) -> np.ndarray:
    return height * np.exp(-0.5 * ((LAGS[None, None, :] - delays[..., None]) / 0.8) ** 2)


def _stats(pairs: tuple[tuple[int, int], ...], corr: np.ndarray) -> DelayStats:
    n, p = corr.shape[:2]
    zeros = np.zeros((n, p))
    return DelayStats(
        FS, pairs, np.arange(n) * 0.1, zeros, zeros, np.ones((n, p), dtype=bool),
        np.full(p, 9.3), 20.0, corr, LAGS,
    )  # fmt: skip


def _order(geometry: ArrayGeometry, corr: np.ndarray) -> tuple[int, ...] | None:
    grid = geometry.delay_grid_samples(order_mod.AZIMUTH_GRID_DEG, FS, C)
    n = corr.shape[0]
    keep, mask = np.ones(n, dtype=bool), np.ones((n, 3), dtype=bool)
    truth = np.full(n, TRUTH_DEG)
    symmetric = order_mod.symmetries(geometry)
    return steered_order(
        _stats(geometry.pairs, corr), keep, mask, grid, truth, geometry, None, None, symmetric
    )


def test_a_rotated_triangle_is_named_by_the_steered_power_at_the_truth() -> None:
    geometry = _triangle()
    grid = geometry.delay_grid_samples(order_mod.AZIMUTH_GRID_DEG, FS, C)
    cycle = (1, 2, 0)  # a 120-deg rotation of the triangle
    at_truth = np.repeat(_delays_at(grid, TRUTH_DEG)[None], N_BLOCKS, axis=0)
    corr = _correlation(_as_recorded(geometry.pairs, at_truth, cycle))
    assert _order(geometry, corr) == cycle
    use = np.ones(3, dtype=bool)
    truth = np.full(N_BLOCKS, TRUTH_DEG)
    assert turn_peaks_at_order(corr, LAGS, grid, truth, geometry.pairs, cycle, use)


def test_two_directions_about_as_loud_name_no_order() -> None:
    geometry = _triangle()
    grid = geometry.delay_grid_samples(order_mod.AZIMUTH_GRID_DEG, FS, C)
    cycle = (1, 2, 0)
    at_truth = np.repeat(_delays_at(grid, TRUTH_DEG)[None], N_BLOCKS // 2, axis=0)
    rotated = _correlation(_as_recorded(geometry.pairs, at_truth, cycle))
    # The other half of the blocks arrive from 130 deg away, as loud; on every pair a broad
    # lobe at lag 0 (a far talker's reverberant low frequencies) makes every turn of the
    # array about as loud: the 120-deg rotation is within 2 % of the loudest turn, which is
    # not near it.
    elsewhere = np.repeat(_delays_at(grid, TRUTH_DEG - 130.0)[None], N_BLOCKS // 2, axis=0)
    lobe = np.exp(-0.5 * (LAGS / 6.0) ** 2)[None, None, :]
    corr = 0.5 * np.concatenate([rotated, _correlation(elsewhere)]) + lobe
    use = np.ones(3, dtype=bool)
    truth = np.full(N_BLOCKS, TRUTH_DEG)
    assert not turn_peaks_at_order(corr, LAGS, grid, truth, geometry.pairs, cycle, use)
    assert _order(geometry, corr) is None
