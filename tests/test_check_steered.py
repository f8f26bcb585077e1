"""The steered fits of ``sslviz check`` (sslviz.analysis.check.steered) on synthetic
correlations: a scale and a direction read from all pairs at once, which one pair's
reflection peak does not move."""

from __future__ import annotations

import numpy as np
import pytest

from sslviz.analysis.check import order as order_mod
from sslviz.analysis.check.offset_steered import SCALES as OFFSET_SCALES
from sslviz.analysis.check.offset_steered import mic_signs, steered_offset, truth_readings
from sslviz.analysis.check.steered import (
    block_azimuths,
    permuted_correlation,
    scale_profile,
    steered_power,
)
from sslviz.engine.geometry import ArrayGeometry

FS, C = 16000.0, 343.0
LAGS = np.arange(-30.0, 31.0)
SCALES = 2.0 ** (np.arange(-8, 9) / 4)
GRID_DEG = order_mod.AZIMUTH_GRID_DEG


def square() -> ArrayGeometry:
    a = 0.05
    return ArrayGeometry(np.array([[a, a, 0], [-a, a, 0], [-a, -a, 0], [a, -a, 0]], float))


def bumps(delays: np.ndarray, width: float = 0.8) -> np.ndarray:
    """``(F, P)`` delays -> ``(F, P, D)`` correlations peaking (1) at each delay."""
    return np.exp(-0.5 * ((LAGS[None, None, :] - delays[..., None]) / width) ** 2)


def off_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs((a - b + 180.0) % 360.0 - 180.0)


def grid_index(azimuth_deg: float) -> int:
    return int(np.argmin(np.abs(GRID_DEG - azimuth_deg)))


@pytest.mark.parametrize("true_scale", [0.5, 1.0, 2.0])
def test_the_scale_with_the_most_steered_power_is_the_true_one(true_scale: float) -> None:
    g = square()
    grid = g.delay_grid_samples(GRID_DEG, FS, C)
    az = [grid_index(a) for a in (-140.0, 20.0, 75.0)]
    corr = bumps(true_scale * grid[az])
    power, where = scale_profile(corr, LAGS, grid, SCALES)
    best = SCALES[int(np.argmax(power.sum(axis=1)))]
    assert best == pytest.approx(true_scale)
    # ... and at it, each block's direction (a 10-cm square at x0.5 resolves it to ~10 deg)
    k = int(np.argmin(np.abs(SCALES - true_scale)))
    assert np.all(off_deg(GRID_DEG[where[k]], GRID_DEG[az]) <= 10.0)


def test_one_pairs_reflection_peak_does_not_turn_the_direction() -> None:
    g = square()
    grid = g.delay_grid_samples(GRID_DEG, FS, C)
    k = grid_index(30.0)
    delays = grid[[k]]
    corr = 0.6 * bumps(delays)
    # Pair 0's highest peak is a cross term beyond the limit, twice the direct path's.
    corr[0, 0] += 1.2 * np.exp(-0.5 * ((LAGS - 25.0) / 0.8) ** 2)
    assert int(np.argmax(np.abs(corr[0, 0]))) == int(np.argmin(np.abs(LAGS - 25.0)))
    assert off_deg(GRID_DEG[block_azimuths(corr, LAGS, grid)], GRID_DEG[[k]])[0] <= 3.0


def test_permuted_correlations_peak_at_the_permuted_delays() -> None:
    g = square()
    grid = g.delay_grid_samples(GRID_DEG, FS, C)
    delays = np.round(grid[[grid_index(-60.0), grid_index(110.0)]])
    corr = bumps(delays)
    perm = (2, 0, 3, 1)
    moved, _ = order_mod.permuted(delays, np.ones_like(delays, dtype=bool), g.pairs, perm)
    peaks = LAGS[np.argmax(permuted_correlation(corr, g.pairs, perm), axis=-1)]
    np.testing.assert_allclose(peaks, moved)


def test_delays_beyond_the_lags_searched_add_no_power() -> None:
    g = square()
    grid = g.delay_grid_samples(GRID_DEG, FS, C)
    corr = np.ones((1, g.n_pairs, LAGS.size))
    assert steered_power(corr, LAGS, grid)[0].min() == pytest.approx(1.0)
    assert steered_power(corr, LAGS, grid * 1000.0)[0].max() < 1.0


def _at_truth(g: ArrayGeometry, azimuths_deg: np.ndarray) -> np.ndarray:
    grid = g.delay_grid_samples(GRID_DEG, FS, C)
    return grid[[grid_index(a) for a in azimuths_deg]]


@pytest.mark.parametrize(("mic", "shift"), [(1, 3.0), (3, -4.0)])
def test_a_one_mic_shift_is_read_off_all_its_pairs(mic: int, shift: float) -> None:
    g = square()
    truth = np.array([20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0])
    delays = _at_truth(g, truth) + shift * mic_signs(g.pairs, mic)[None, :]
    grid = g.delay_grid_samples(GRID_DEG, FS, C)
    use = np.ones(g.n_pairs, dtype=bool)
    found = steered_offset(bumps(delays), LAGS, grid, truth, g.pairs, g.n_mics, use, 0.0)
    assert (found.mic, found.shift_samples) == (mic, shift)
    # Only that mic's pairs are off: no order, rotation, mirror or scale lines them all up.
    assert found.gain > 1.5 and found.versus_other > 1.2


def test_no_shift_beats_an_array_as_declared() -> None:
    g = square()
    truth = np.linspace(-60.0, 60.0, 12)
    grid = g.delay_grid_samples(GRID_DEG, FS, C)
    use = np.ones(g.n_pairs, dtype=bool)
    corr = bumps(_at_truth(g, truth))
    found = steered_offset(corr, LAGS, grid, truth, g.pairs, g.n_mics, use, 0.0)
    assert found.gain < 1.0 and found.versus_other < 1.0


def test_a_shift_of_the_correlations_is_taken_off_the_scale_profile() -> None:
    g = square()
    k = grid_index(70.0)
    grid = g.delay_grid_samples(GRID_DEG, FS, C)
    shift = 4.0 * mic_signs(g.pairs, 2)
    corr = bumps(grid[[k]] + shift[None, :])
    plain, _ = scale_profile(corr, LAGS, grid, SCALES)
    taken_off, where = scale_profile(corr, LAGS, grid, SCALES, shift)
    one = int(np.argmin(np.abs(SCALES - 1.0)))
    # (linear interpolation of a narrow peak between whole lags reads below its top)
    assert taken_off[one, 0] == pytest.approx(steered_power(corr, LAGS, grid + shift)[0, k])
    assert taken_off[one, 0] > plain[one, 0] + 0.1
    assert off_deg(GRID_DEG[where[one]], GRID_DEG[[k]])[0] <= 1.0


def test_at_the_known_direction_a_half_size_array_reads_as_scale_one_half() -> None:
    g = square()
    truth = np.linspace(-40.0, 40.0, 9)
    grid = g.delay_grid_samples(GRID_DEG, FS, C)
    use = np.ones(g.n_pairs, dtype=bool)
    corr = bumps(0.5 * _at_truth(g, truth), width=0.4)
    r = truth_readings(np.abs(corr), LAGS, grid, truth, g.pairs, g.n_mics, use)
    assert OFFSET_SCALES[int(np.argmax(r.scales))] == 0.5
    assert r.scales.max() > 1.5 * r.declared
    assert r.scales.max() > max(r.best_order, r.best_turn)


def test_at_the_known_direction_the_swapped_order_has_the_most_power() -> None:
    g = square()
    truth = np.linspace(10.0, 60.0, 11)
    perm = (0, 2, 1, 3)  # mic 1 on slot 2 and mic 2 on slot 1
    grid = g.delay_grid_samples(GRID_DEG, FS, C)
    use = np.ones(g.n_pairs, dtype=bool)
    # What the slots hear: slot perm[m] carries mic m.
    true_delays = _at_truth(g, truth)
    where, sign = order_mod.pair_map(g.pairs, perm)
    slots = np.empty_like(true_delays)
    slots[:, where] = true_delays * sign
    r = truth_readings(np.abs(bumps(slots)), LAGS, grid, truth, g.pairs, g.n_mics, use)
    assert r.best_perm == perm
    assert r.best_order > 1.5 * r.declared
