"""Scoring several tracks against several sources (sslviz.analysis.multi_evaluation)."""

from __future__ import annotations

import numpy as np
import pytest

from sslviz.analysis.multi_evaluation import (
    FALSE_MIN_S,
    HOLD_S,
    MultiScore,
    assign,
    frame_sources,
    present,
    score_tracks,
)

FRAME_S = 0.016
F = 600  # 9.6 s
LABELS = ("A", "B")


def scene(a_deg: float = 0.0, b_deg: float = 60.0) -> tuple[np.ndarray, np.ndarray]:
    truth = np.stack([np.full(F, a_deg), np.full(F, b_deg)])
    active = np.ones((2, F), dtype=bool)
    return truth, active


def test_two_tracks_on_two_sources_score_full_and_nothing_false():
    truth, active = scene()
    az = np.stack([np.full(F, 3.0), np.full(F, 55.0)], axis=1)
    ids = np.tile([0, 1], (F, 1))
    s = score_tracks(az, truth, active, FRAME_S, LABELS, ids)
    assert s.detection("A") == 1.0 and s.detection("B") == 1.0
    assert s.false_tracks == 0 and s.id_switches == 0
    assert s.duration_s == pytest.approx(F * FRAME_S)


def test_one_track_between_two_close_sources_hits_only_one():
    truth, active = scene(0.0, 20.0)
    az = np.full((F, 1), 10.0)  # within 15 deg of both: assigned to one only
    s = score_tracks(az, truth, active, FRAME_S, LABELS, np.zeros((F, 1), int))
    assert s.detection("A") + s.detection("B") == pytest.approx(1.0)


def test_assignment_prefers_the_nearer_pairing():
    truth = np.array([[0.0], [20.0]])
    active = np.ones((2, 1), dtype=bool)
    az = np.array([[12.0, 1.0]])  # slot 1 is nearest to A, so slot 0 goes to B
    np.testing.assert_array_equal(assign(az, truth, active), [[1, 0]])


def test_inactive_source_is_not_scored_and_not_assigned():
    truth, active = scene()
    active[1, : F // 2] = False
    az = np.stack([np.full(F, 0.0), np.full(F, 60.0)], axis=1)
    s = score_tracks(az, truth, active, FRAME_S, LABELS, np.tile([0, 1], (F, 1)))
    assert s.frames["B"] == F // 2
    assert s.detection("B") == 1.0
    # the track at B before B ever spoke is a false track (B is not present yet)
    assert s.false_tracks == 1


def test_false_track_needs_a_long_enough_run_and_counts_each_run():
    truth, active = scene()
    active[1] = False  # B silent all along: only A is present
    az = np.full((F, 2), np.nan)
    az[:, 0] = 0.0
    n_min = int(round(FALSE_MIN_S / FRAME_S))
    az[10 : 10 + n_min - 1, 1] = -120.0  # one frame short of a false track
    az[100 : 100 + n_min, 1] = -120.0  # exactly long enough
    az[200 : 200 + 3 * n_min, 1] = 150.0  # a long run: still one
    ids = np.where(np.isnan(az), -1, np.array([0, 1]))
    s = score_tracks(az, truth, active, FRAME_S, LABELS, ids)
    assert s.false_tracks == 2
    assert s.reports == F + (n_min - 1) + n_min + 3 * n_min
    assert s.unmatched == (n_min - 1) + n_min + 3 * n_min  # every stray frame, short runs too
    assert s.unmatched_share == pytest.approx(s.unmatched / s.reports)
    assert s.false_per_min == pytest.approx(2 * 60 / (F * FRAME_S))


def test_a_track_holding_on_a_paused_source_is_not_false_until_the_hold_ends():
    truth, active = scene()
    active[1, 100:] = False  # B stops talking at frame 100
    az = np.stack([np.full(F, 0.0), np.full(F, 60.0)], axis=1)
    ids = np.tile([0, 1], (F, 1))
    s = score_tracks(az, truth, active, FRAME_S, LABELS, ids)
    assert s.false_tracks == 1  # kept far past HOLD_S: then it counts
    hold_frames = int(HOLD_S / FRAME_S)
    az[100 + hold_frames :, 1] = np.nan  # dropped within the hold: fine
    assert score_tracks(az, truth, active, FRAME_S, LABELS, ids).false_tracks == 0


def test_present_runs_from_first_activity_to_the_hold():
    active = np.zeros((1, 20), dtype=bool)
    active[0, [5, 6]] = True
    np.testing.assert_array_equal(np.flatnonzero(present(active, 1.0, 3.0)[0]), range(5, 10))


def test_id_switches_count_changes_of_the_assigned_id():
    truth, active = scene()
    az = np.stack([np.full(F, 0.0), np.full(F, 60.0)], axis=1)
    ids = np.tile([0, 1], (F, 1))
    ids[200:] = [2, 1]  # A's track changes id once
    ids[400:] = [1, 2]  # ... and the two swap: A 2 -> 1 and B 1 -> 2
    az[300:310, 0] = np.nan  # a gap does not reset the last id
    s = score_tracks(az, truth, active, FRAME_S, LABELS, ids)
    assert s.id_switches == 3
    assert s.switches_per_min == pytest.approx(3 * 60 / (F * FRAME_S))


def test_without_ids_slots_are_tracks_and_switches_are_undefined():
    truth, active = scene()
    az = np.stack([np.full(F, 60.0), np.full(F, 0.0)], axis=1)
    s = score_tracks(az, truth, active, FRAME_S, LABELS)
    assert s.id_switches is None and s.switches_per_min is None
    assert s.detection("A") == 1.0 and s.false_tracks == 0
    s1 = score_tracks(az[:, 0], truth, active, FRAME_S, LABELS)  # (F,) is one slot
    assert s1.detection("B") == 1.0
    assert s1.detection("A") == 0.0


def test_pooling_adds_counts_and_durations():
    truth, active = scene()
    az = np.stack([np.full(F, 0.0), np.full(F, -100.0)], axis=1)
    one = score_tracks(az, truth, active, FRAME_S, LABELS, np.tile([0, 1], (F, 1)))
    pooled = MultiScore()
    pooled.add(one)
    pooled.add(score_tracks(az, truth, active, FRAME_S, LABELS))
    assert pooled.frames == {"A": 2 * F, "B": 2 * F}
    assert pooled.detection_of(["A", "B"]) == pytest.approx(0.5)
    assert pooled.false_tracks == 2 and pooled.id_switches is None
    assert pooled.reports == 4 * F and pooled.unmatched_share == pytest.approx(0.5)
    assert pooled.duration_s == pytest.approx(2 * F * FRAME_S)


def test_frame_sources_takes_each_source_on_its_own():
    n = 16000
    truth = np.stack([np.full(n, 10.0), np.linspace(-90, 90, n)])
    active = np.zeros((2, n), dtype=bool)
    active[0, :8000] = True
    active[1, 8000:] = True
    centers = np.array([256, 4000, 12000])
    t, a = frame_sources(truth, active, centers)
    np.testing.assert_array_equal(a, [[1, 1, 0], [0, 0, 1]])
    np.testing.assert_allclose(t[1], truth[1, centers])


def test_shapes_must_agree():
    truth, active = scene()
    with pytest.raises(ValueError):
        score_tracks(np.zeros((F - 1, 2)), truth, active, FRAME_S, LABELS)
    with pytest.raises(ValueError):
        score_tracks(np.zeros((F, 2)), truth, active, FRAME_S, ("A",))
