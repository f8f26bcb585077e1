"""``sslviz check`` with a known direction: a turned array whose plain correlations' blocks
scatter (broad peaks; a far talker's reverberant low frequencies) is read from the whitened
ones when those fit a turn; and a scale read with the array as declared does not
stand once the turn explains the correlations at the declared scale."""

from __future__ import annotations

import numpy as np

from sslviz.analysis.check import order as order_mod
from sslviz.analysis.check.geometry_checks import geometry_checks, turn_explains_scale
from sslviz.analysis.check.report import DelayStats
from sslviz.engine.geometry import ArrayGeometry

FS, C = 16000, 343.0
LAGS = np.arange(-20.0, 21.0)
TRUTH_DEG = 30.0
TURN_DEG = 90.0  # the array's front is 90 deg from the declared one: truth = est + 90
N_BLOCKS = 24


def _triangle() -> ArrayGeometry:
    r = 0.2 / np.sqrt(3.0)
    a = np.deg2rad([0.0, 120.0, 240.0])
    return ArrayGeometry(np.stack([r * np.cos(a), r * np.sin(a), np.zeros(3)], axis=1))


def _grid(geometry: ArrayGeometry) -> np.ndarray:
    return geometry.delay_grid_samples(order_mod.AZIMUTH_GRID_DEG, FS, C)


def _at(grid: np.ndarray, azimuth_deg: np.ndarray) -> np.ndarray:
    """``(F, P)`` the declared array's delays from each of ``(F,)`` azimuths."""
    return grid[np.round(azimuth_deg - order_mod.AZIMUTH_GRID_DEG[0]).astype(int) % 360]


def _peaks(delays: np.ndarray, width: float = 0.8) -> np.ndarray:
    return np.exp(-0.5 * ((LAGS[None, None, :] - delays[..., None]) / width) ** 2)


def test_a_turn_the_plain_blocks_scatter_about_is_read_from_the_whitened_ones() -> None:
    geometry = _triangle()
    grid = _grid(geometry)
    seen = np.full(N_BLOCKS, TRUTH_DEG - TURN_DEG)  # where the declared frame hears the talker
    tau = _at(grid, seen)
    # The plain correlations peak at the talker's direction in one block of three, and
    # anywhere on the circle in the others.
    scatter = np.where(np.arange(N_BLOCKS) % 3 == 0, seen, np.linspace(-170, 170, N_BLOCKS))
    plain = _peaks(_at(grid, scatter), 2.0)
    whitened = _peaks(tau, 0.5)
    n_pairs = len(geometry.pairs)
    stats = DelayStats(
        float(FS), geometry.pairs, np.arange(N_BLOCKS) * 0.1, tau, np.ones_like(tau),
        np.ones((N_BLOCKS, n_pairs), dtype=bool), np.full(n_pairs, 9.33), 20.0, plain, LAGS,
        whitened, LAGS,
    )  # fmt: skip
    results, _, fix, _ = geometry_checks(
        stats, geometry, set(), lambda t: np.full(np.shape(t), TRUTH_DEG), C, FS, None
    )
    orientation = next(r for r in results if r.check == "orientation")
    assert orientation.status == "fail"
    assert orientation.value is not None and abs(orientation.value - TURN_DEG) <= 3.0
    assert fix is not None
    # Without the whitened correlations the scattered plain blocks only warn.
    plain_only = DelayStats(*[getattr(stats, f) for f in ("sample_rate_hz", "pairs",
        "frame_time_s", "delay_samples", "peak", "confident", "limit_samples",
        "search_samples", "correlation", "lags_samples")])  # fmt: skip
    results, _, _, _ = geometry_checks(
        plain_only, geometry, set(), lambda t: np.full(np.shape(t), TRUTH_DEG), C, FS, None
    )
    assert next(r for r in results if r.check == "orientation").status == "warn"


def test_a_scale_read_with_the_array_as_declared_is_dropped_when_the_turn_explains_it() -> None:
    geometry = _triangle()
    grid = _grid(geometry)
    truth = np.full(N_BLOCKS, TRUTH_DEG)
    use = np.ones(3, dtype=bool)
    identity = (0, 1, 2)
    turned = _peaks(_at(grid, truth - TURN_DEG))
    assert turn_explains_scale(
        turned, LAGS, grid, truth, geometry.pairs, use, identity, TURN_DEG, False, 2.83
    )
    # A turned array that is also twice the declared size keeps its scale.
    bigger = _peaks(_at(grid, truth - TURN_DEG) * 2.0)
    assert not turn_explains_scale(
        bigger, LAGS, grid, truth, geometry.pairs, use, identity, TURN_DEG, False, 2.0
    )
    # The units' scales (read off the peaks) are never dropped here.
    assert not turn_explains_scale(
        turned, LAGS, grid, truth, geometry.pairs, use, identity, TURN_DEG, False, 0.001
    )
