"""The K = 2 tracker's gate for weaker peaks (synthetic candidates, no audio): while a track's
source is silent, a weaker peak of the other talker (a sidelobe or a reflection) just inside the
main gate must not drag it; one close to it still moves it. Also the weighted velocity fit."""

from __future__ import annotations

import dataclasses

import numpy as np

from sslviz.engine.multi import MultiTracker, MultiTrackerParams
from sslviz.engine.multi.track import fit_velocity

FRAME_S = 0.016
NAN = float("nan")


def turns(n: int) -> tuple[np.ndarray, ...]:
    """A at 0 deg and B at 90 deg take turns as the strongest peak, the other second."""
    az = np.full((n, 3), NAN)
    st = np.zeros((n, 3))
    lead = np.empty(n)
    for f in range(n):
        first, second = (0.0, 90.0) if (f // 30) % 2 == 0 else (90.0, 0.0)
        az[f, :2] = first, second
        st[f, :2] = 1.0, 0.9
        lead[f] = first
    return az, st, np.ones(n), lead


def a_with_weak_peak(n: int, weak_deg: float) -> tuple[np.ndarray, ...]:
    """B silent: A at 0 deg is the strongest, a weaker peak at ``weak_deg``."""
    az = np.full((n, 3), NAN)
    st = np.zeros((n, 3))
    az[:, 0], st[:, 0] = 0.0, 1.0
    az[:, 1], st[:, 1] = weak_deg, 0.8
    return az, st, np.ones(n), np.zeros(n)


def b_track_after(params: MultiTrackerParams, weak_deg: float) -> float:
    """Where B's track (the confirmed one near 90 deg) ends after 1 s of A with a weak peak."""
    tracker = MultiTracker(2, FRAME_S, params)
    ids, az, _, _, _ = tracker.run(*turns(180))
    assert set(ids[-1].tolist()) == {0, 1}  # both tracks confirmed before B falls silent
    ids, az, _, _, _ = tracker.run(*a_with_weak_peak(60, weak_deg))
    row = az[-1]
    assert not np.isnan(row).any()  # B's track lives on through the silence
    return float(row[np.argmax(np.abs(row))])


def test_a_weak_peak_beyond_the_secondary_gate_leaves_a_track_alone() -> None:
    p = MultiTrackerParams()
    assert p.secondary_gate_deg < 14.0 < p.gate_deg
    assert abs(b_track_after(p, 76.0) - 90.0) < 1.0
    # with the gate as wide as the main one, the same weak peak drags the track
    wide = dataclasses.replace(p, secondary_gate_deg=p.gate_deg)
    assert b_track_after(wide, 76.0) < 84.0


def test_a_weak_peak_inside_the_secondary_gate_still_moves_a_track() -> None:
    assert b_track_after(MultiTrackerParams(), 85.0) < 88.0


def test_fit_velocity_weights_leave_out_a_weightless_point() -> None:
    h = [(f, 0.5 * f) for f in range(20)] + [(20, 60.0)]
    w = [1.0] * 20 + [0.0]
    plain = fit_velocity(h, 10)
    weighted = fit_velocity(h, 10, w)
    assert abs(plain - 0.5) > 0.1  # the stray last point bends the unweighted line
    assert abs(weighted - 0.5) < 1e-9
    assert fit_velocity(h, 10, [0.0] * 21) == 0.0
