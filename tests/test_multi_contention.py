"""The K = 2 tracker where two tracks contend for one peak (synthetic candidates, no audio):
a candidate between two confirmed tracks moves neither, and a track closing on another coasts
at its fitted velocity when its own peak merges into the other's."""

from __future__ import annotations

import dataclasses

import numpy as np

from sslviz.engine.multi import MultiTracker, MultiTrackerParams
from sslviz.engine.multi.track import fit_velocity

FRAME_S = 0.016
NAN = float("nan")


def two_sources(path_a: np.ndarray, path_b: np.ndarray) -> tuple[np.ndarray, ...]:
    """Frames where the two sources take turns as the strongest peak, the other second."""
    n = len(path_a)
    az = np.full((n, 3), NAN)
    st = np.zeros((n, 3))
    lead = np.empty(n)
    for f in range(n):
        first, second = (path_a[f], path_b[f]) if (f // 30) % 2 == 0 else (path_b[f], path_a[f])
        az[f, :2] = first, second
        st[f, :2] = 1.0, 0.9
        lead[f] = first
    return az, st, np.ones(n), lead


def one_peak(at_deg: np.ndarray) -> tuple[np.ndarray, ...]:
    n = len(at_deg)
    az = np.full((n, 3), NAN)
    st = np.zeros((n, 3))
    az[:, 0], st[:, 0] = at_deg, 1.0
    return az, st, np.ones(n), at_deg.astype(np.float64)


def run(params: MultiTrackerParams, *phases: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    tracker = MultiTracker(2, FRAME_S, params)
    outs = [tracker.run(*phase)[:2] for phase in phases]
    return np.concatenate([o[0] for o in outs]), np.concatenate([o[1] for o in outs])


def test_fit_velocity_is_the_slope_across_the_wrap() -> None:
    h = [(f, ((170.0 + 0.5 * f + 180.0) % 360.0) - 180.0) for f in range(40)]
    assert abs(fit_velocity(h, 10) - 0.5) < 1e-9
    assert fit_velocity([(0, 1.0), (1, 2.0)], 10) == 0.0  # too few: no motion


def test_a_peak_between_two_tracks_moves_neither() -> None:
    n = 120
    warm = two_sources(np.zeros(n), np.full(n, 30.0))
    between = one_peak(np.full(60, 15.0))
    shared = MultiTrackerParams()
    assert shared.share_gate_deg > 0.0
    ids, az = run(shared, warm, between)
    before, after = set(ids[n - 1].tolist()), set(ids[-1].tolist())
    assert -1 not in before and before == after
    np.testing.assert_allclose(np.sort(az[-1]), [0.0, 30.0], atol=2.0)
    # Paired one-to-one, the same peak pulls one of them onto it.
    ids, az = run(dataclasses.replace(shared, share_gate_deg=0.0), warm, between)
    assert np.min(np.abs(az[-1][ids[-1] >= 0] - 15.0)) < 5.0


def test_a_track_closing_on_another_coasts_through_the_merged_peak() -> None:
    speed = 0.3  # deg/frame: ~19 deg/s
    n = 100
    walker = -60.0 + speed * np.arange(n)
    warm = two_sources(walker, np.zeros(n))
    merged = one_peak(np.zeros(40))
    ids, az = run(MultiTrackerParams(), warm, merged)
    moving = ids[n - 1][np.argmin(np.abs(az[n - 1] - walker[-1]))]
    expected = walker[-1] + speed * 40
    row = az[-1][ids[-1] == moving]
    assert row.size == 1 and abs(row[0] - expected) < 4.0
    # Without contention it stays about where its peak was last seen.
    ids, az = run(MultiTrackerParams(contention_deg=0.0), warm, merged)
    row = az[-1][ids[-1] == moving]
    assert row.size == 1 and abs(row[0] - walker[-1]) < 5.0 and abs(row[0] - expected) > 10.0


def test_the_velocity_comes_from_the_measurements_it_is_told_to() -> None:
    """A walker at 0.3 deg/frame whose candidates lag (0.1 deg/frame, as the intensity map's
    did) beside a static talker: fitted on the candidates the velocity is the lagging one; on
    the separate velocity measurements (``velocity_from = "posterior"``) it is the walker's."""
    n = 90
    frames = np.arange(n)
    walker, lagging = -60.0 + 0.3 * frames, -60.0 + 0.1 * frames
    az, st, w, lead = two_sources(np.zeros(n), lagging)
    velocity = np.full((n, 3), NAN)
    velocity[:, 0], velocity[:, 1] = 0.0, walker
    fitted = {}
    for source in ("candidates", "posterior"):
        params = dataclasses.replace(MultiTrackerParams(), velocity_from=source)
        tracker = MultiTracker(2, FRAME_S, params)
        tracker.run(az, st, w, lead, velocity)
        moving = [t for t in tracker.tracks if t.history and abs(t.azimuth_deg) > 5.0]
        assert len(moving) == 1
        fitted[source] = fit_velocity(moving[0].history or [], 10)
    assert abs(fitted["candidates"] - 0.1) < 0.03
    assert abs(fitted["posterior"] - 0.3) < 0.03
