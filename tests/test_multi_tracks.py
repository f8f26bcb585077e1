"""More than one voice: the multi-source tracker on two-talker rooms, and K = 1 identity.

Rooms are simulated once and cached (tests/multi_rooms.py); seeds 600000+ were not used to
tune the tracker (tuning used 500000+).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from multi_rooms import TwoTalkerRoom, TwoTalkers, load

from sslviz.engine.config import EngineConfig
from sslviz.engine.engine import Engine
from sslviz.engine.localization import angular_error_deg
from sslviz.engine.multi import MultiTracker, MultiTrackerParams
from sslviz.engine.result import FrameBatch, TrackState, single_source_tracks

pytest.importorskip("pyroomacoustics")

TOLERANCE_DEG = 15.0
WARMUP_S = 1.0  # a track is confirmed from a few frames of evidence; scoring starts after
TRACK_FIELDS = {"track_id", "track_azimuth_deg", "track_confidence", "track_state"}


def run(room: TwoTalkerRoom, mode: str = "best", k: int = 2) -> FrameBatch:
    return Engine(room.geometry, EngineConfig.for_mode(mode, max_sources=k)).process(room.audio)


def nearest_track(batch: FrameBatch, truth_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """``(F,)`` id and error of the track nearest ``truth_deg`` (-1 and inf without a track)."""
    err = np.where(
        batch.track_id >= 0, angular_error_deg(batch.track_azimuth_deg, truth_deg), np.inf
    )
    slot = np.argmin(err, axis=1)
    rows = np.arange(len(batch))
    return np.where(np.isfinite(err[rows, slot]), batch.track_id[rows, slot], -1), err[rows, slot]


@pytest.fixture(scope="module", params=[(60.0, 1.5, 600060), (120.0, 2.0, 600120)])
def two_talkers(request: pytest.FixtureRequest) -> tuple[TwoTalkerRoom, FrameBatch]:
    separation, distance, seed = request.param
    a = float(np.random.default_rng(seed).uniform(-180, 180))
    b = a + separation - 360.0 * (a + separation > 180)
    room = load(TwoTalkers(a, b, distance_m=distance, seed=seed, duration_s=5.0))
    return room, run(room)


def test_two_talkers_give_two_tracks_with_stable_ids(two_talkers) -> None:
    room, batch = two_talkers
    speech_a, speech_b = room.frame_speech(batch.center_sample)
    scored = batch.center_time_s >= WARMUP_S
    ids = []
    for truth, speech in ((room.spec.azimuth_a_deg, speech_a), (room.spec.azimuth_b_deg, speech_b)):
        assert truth is not None
        track, err = nearest_track(batch, truth)
        on = scored & speech
        share = np.mean(err[on] <= TOLERANCE_DEG)
        assert share >= 0.8, (truth, share)
        # One id on each talker the whole time: no switch.
        held = np.unique(track[on & (err <= TOLERANCE_DEG)])
        assert held.size == 1, (truth, held)
        ids.append(int(held[0]))
    assert ids[0] != ids[1]
    # Two talkers, two tracks: no third id was ever reported.
    assert set(np.unique(batch.track_id[batch.track_id >= 0]).tolist()) == set(ids)


def test_strongest_track_is_slot_zero(two_talkers) -> None:
    """Slot 0 holds the track the single-source estimate agrees with, when one does."""
    _, batch = two_talkers
    has = batch.track_id >= 0
    err = np.where(
        has, angular_error_deg(batch.track_azimuth_deg, batch.azimuth_deg[:, None]), np.inf
    )
    # "Agrees": within the tracker's gate, as the slot order reads it (a lead 15-20 deg from
    # the nearest track reorders nothing).
    agrees = (err <= MultiTrackerParams().gate_deg).any(axis=1)
    assert agrees.mean() > 0.5
    assert np.all(np.argmin(err[agrees], axis=1) == 0)
    # Slots fill from 0: an empty slot is never followed by a track.
    assert not np.any(~has[:, 0] & has[:, 1])


@pytest.mark.parametrize("mode", ["best", "paper"])
def test_single_talker_gives_no_persistent_false_track(mode: str) -> None:
    room = load(TwoTalkers(-40.0, None, distance_m=1.5, seed=600001, duration_s=5.0))
    batch = run(room, mode)
    fps = 1.0 / (batch.center_time_s[1] - batch.center_time_s[0])
    far = (batch.track_id >= 0) & (
        angular_error_deg(batch.track_azimuth_deg, -40.0) > TOLERANCE_DEG
    )
    for tid in np.unique(batch.track_id[far]):
        frames = np.sum(far & (batch.track_id == tid))
        assert frames < 0.5 * fps, (tid, frames)
    # ... and the talker itself has its track.
    speech, _ = room.frame_speech(batch.center_sample)
    _, err = nearest_track(batch, -40.0)
    on = speech & (batch.center_time_s >= WARMUP_S)
    assert np.mean(err[on] <= TOLERANCE_DEG) >= 0.8


@pytest.mark.parametrize("mode", ["best", "paper"])
def test_k1_output_is_the_default_and_k2_leaves_it_alone(mode: str) -> None:
    """K = 1 is the default path; K = 2 changes no existing field, bit for bit."""
    room = load(TwoTalkers(20.0, 110.0, distance_m=1.5, seed=600002, duration_s=3.0))
    default = Engine(room.geometry, EngineConfig.for_mode(mode)).process(room.audio)
    one = run(room, mode, k=1)
    two = run(room, mode, k=2)
    assert EngineConfig.for_mode(mode).max_sources == 1
    for f in dataclasses.fields(FrameBatch):
        np.testing.assert_array_equal(getattr(default, f.name), getattr(one, f.name), f.name)
        if f.name not in TRACK_FIELDS:
            np.testing.assert_array_equal(getattr(default, f.name), getattr(two, f.name), f.name)
    # K = 1 slots are the single-source estimate.
    for name, column in zip(
        ("track_id", "track_azimuth_deg", "track_confidence", "track_state"),
        single_source_tracks(default.azimuth_deg, default.confidence, default.active),
        strict=True,
    ):
        np.testing.assert_array_equal(getattr(one, name), column, name)
    assert one.track_id.shape == (len(one), 1) and two.track_id.shape == (len(two), 2)
    assert two.track_id.dtype == np.int32 and two.track_state.dtype == np.uint8


def test_track_slots_are_consistent(two_talkers) -> None:
    _, batch = two_talkers
    empty = batch.track_id < 0
    assert np.all(np.isnan(batch.track_azimuth_deg[empty]))
    assert np.all(batch.track_confidence[empty] == 0.0)
    assert np.all(batch.track_state[empty] == TrackState.NONE)
    full = ~empty
    assert np.all(np.isin(batch.track_state[full], [TrackState.ACTIVE, TrackState.COASTING]))
    assert np.all((batch.track_confidence[full] > 0) & (batch.track_confidence[full] <= 1))
    az = batch.track_azimuth_deg[full]
    assert np.all((az > -180.0) & (az <= 180.0))
    # An id is in at most one slot per frame.
    for row in batch.track_id:
        ids = row[row >= 0]
        assert ids.size == np.unique(ids).size


def test_any_block_split_gives_the_same_tracks(two_talkers) -> None:
    room, whole = two_talkers
    engine = Engine(room.geometry, EngineConfig.best(max_sources=2))
    x = room.audio[: 16000 * 2]
    parts = FrameBatch.concatenate(
        [engine.process(x[k : k + 1234]) for k in range(0, len(x), 1234)]
    )
    n = len(parts)
    for name in sorted(TRACK_FIELDS):
        np.testing.assert_array_equal(getattr(whole, name)[:n], getattr(parts, name), name)


# ------------------------------------------------------------------ the tracker on its own

FRAME_S = 256 / 16000


def feed(tracker: MultiTracker, azimuths: list[float | None], n: int, weight: float = 1.0):
    """``n`` frames whose candidates are ``azimuths`` (the first the strongest); None: none."""
    c = len(azimuths)
    az = np.array([[np.nan if a is None else a for a in azimuths]] * n).reshape(n, c)
    strength = np.where(np.isnan(az), 0.0, np.linspace(1.0, 0.8, c)[None, :])
    return tracker.run(az, strength, np.full(n, weight), np.full(n, np.nan))


def test_births_deaths_and_ids_counted_from_zero() -> None:
    tracker = MultiTracker(2, FRAME_S)
    ids, az, conf, state, events = feed(tracker, [30.0], 60)
    assert events.births and events.births[0][1] == 0 and not events.deaths
    born = events.births[0][0]
    assert 0 < born < 20  # a handful of frames of evidence, not the first one
    assert np.all(ids[:born, 0] == -1) and np.all(state[:born] == TrackState.NONE)
    assert np.all(ids[born:, 0] == 0) and np.all(np.abs(az[born:, 0] - 30.0) < 1.0)
    # A second source: a second id; the first keeps its own.
    ids, az, _, _, events = feed_alternating(tracker)
    assert [b[1] for b in events.births] == [1]
    assert set(ids[-1].tolist()) == {0, 1}
    # Both fall silent in speech (no candidate, weight 1): coasting, then death.
    ids, _, _, state, events = feed(tracker, [None], 400)
    assert np.any(state == TrackState.COASTING)
    assert sorted(d[1] for d in events.deaths) == [0, 1]
    assert np.all(ids[-1] == -1) and np.all(state[-1] == TrackState.NONE)
    # A new source later gets a new id, never a reused one.
    _, _, _, _, events = feed(tracker, [150.0], 60)
    assert [b[1] for b in events.births] == [2]


def feed_alternating(tracker: MultiTracker):
    """Two sources taking turns being the strongest, 10 frames each, 120 frames."""
    out = [
        feed(tracker, [30.0, -100.0] if (k // 10) % 2 else [-100.0, 30.0], 10) for k in range(12)
    ]
    ids = np.concatenate([o[0] for o in out])
    az = np.concatenate([o[1] for o in out])
    events = out[0][4]
    for o in out[1:]:
        events.births += o[4].births
        events.deaths += o[4].deaths
    return ids, az, None, None, events


def test_silence_keeps_tracks_and_scattered_noise_starts_none() -> None:
    tracker = MultiTracker(2, FRAME_S)
    feed(tracker, [45.0], 60)
    # Silence (weight 0): nothing changes, however long (below the idle limit).
    ids, _, conf, _, events = feed(tracker, [170.0], 100, weight=0.0)
    assert np.all(ids[:, 0] == 0) and not events.births and not events.deaths
    assert np.ptp(conf[:, 0]) == 0.0
    # Candidates that never repeat a direction start no track.
    fresh = MultiTracker(2, FRAME_S)
    rng = np.random.default_rng(3)
    az = rng.uniform(-180, 180, (400, 3))
    ids, _, _, _, events = fresh.run(az, np.ones((400, 3)), np.ones(400), np.full(400, np.nan))
    assert not events.births and np.all(ids == -1)


def test_at_most_k_tracks() -> None:
    tracker = MultiTracker(2, FRAME_S)
    three = [10.0, 130.0, -110.0]
    # Three sources taking turns being the strongest.
    out = [feed(tracker, three[k % 3 :] + three[: k % 3], 10)[0] for k in range(30)]
    assert all(o.shape[1] == 2 for o in out)
    assert len({int(i) for o in out for i in o[o >= 0]}) >= 2


def test_frame_records_carry_their_slots(two_talkers) -> None:
    _, batch = two_talkers
    for k in (0, len(batch) // 2, len(batch) - 1):
        record = batch[k]
        np.testing.assert_array_equal(record.track_id, batch.track_id[k])
        np.testing.assert_array_equal(record.track_azimuth_deg, batch.track_azimuth_deg[k])
        np.testing.assert_array_equal(record.track_state, batch.track_state[k])
    assert batch.max_sources == 2


def test_max_sources_in_the_written_config() -> None:
    """At 1 the written [engine] table is as before the field existed; at 2 it reads back."""
    import tomllib

    from sslviz.errors import SslvizError
    from sslviz.files.engine_table import engine_from_table, engine_toml

    assert "max_sources" not in EngineConfig.best().to_dict()
    two = EngineConfig.best(max_sources=2)
    text = engine_toml(two)
    assert "max_sources = 2" in text
    assert engine_from_table(tomllib.loads(text)["engine"], None, None).max_sources == 2
    with pytest.raises(SslvizError, match="max_sources"):
        EngineConfig.best(max_sources=5).validate()


def feed_lead(tracker: MultiTracker, azimuths: list[float], n: int, lead: float):
    """As :func:`feed`, with the single-source estimate at ``lead`` (NaN: none)."""
    az = np.array([azimuths] * n, dtype=np.float64)
    strength = np.broadcast_to(np.linspace(1.0, 0.8, len(azimuths)), az.shape)
    return tracker.run(az, strength, np.ones(n), np.full(n, lead))


def test_a_brief_strongest_direction_beside_a_track_is_no_second_source() -> None:
    """A reflection that leads for ~100 ms beside a tracked talker (45 deg away) confirms no
    track, unless the single-source estimate points at it (then it is a second talker taking
    a turn)."""
    for lead_on_it, born in ((False, False), (True, True)):
        tracker = MultiTracker(2, FRAME_S)
        feed_lead(tracker, [30.0], 60, 30.0)
        _, _, _, _, events = feed_lead(tracker, [75.0, 30.0], 7, 75.0 if lead_on_it else 30.0)
        feed_lead(tracker, [30.0], 30, 30.0)
        assert bool(events.births) == born, lead_on_it
    # The same burst with no extra evidence asked beside a track confirms one.
    loose = MultiTracker(2, FRAME_S, dataclasses.replace(MultiTrackerParams(), beside_confirm=0.0))
    feed_lead(loose, [30.0], 60, 30.0)
    _, _, _, _, events = feed_lead(loose, [75.0, 30.0], 7, 30.0)
    assert events.births


def test_a_brief_strongest_direction_far_from_every_track_confirms() -> None:
    """The same burst ``far_deg`` or more from every confirmed track (90 deg here) confirms a
    track with the evidence a first track needs; with ``far_confirm`` off it does not."""
    for far_confirm, born in ((MultiTrackerParams().far_confirm, True), (float("inf"), False)):
        params = dataclasses.replace(MultiTrackerParams(), far_confirm=far_confirm)
        tracker = MultiTracker(2, FRAME_S, params)
        feed_lead(tracker, [30.0], 60, 30.0)
        _, _, _, _, events = feed_lead(tracker, [-60.0, 30.0], 7, 30.0)
        assert bool(events.births) == born, far_confirm
        assert MultiTrackerParams().far_deg <= 90.0


def test_a_surer_newcomer_takes_the_slot_of_a_fading_track() -> None:
    """Both slots taken, a third direction that keeps leading replaces the weaker track long
    before that one would fade out on its own."""
    tracker = MultiTracker(2, FRAME_S)
    feed_alternating(tracker)  # ids 0 (at -100) and 1 (at 30)
    ids, az, _, _, events = feed(tracker, [150.0, 30.0], 80)
    assert [b[1] for b in events.births] == [2]
    gone = {d[1] for d in events.deaths}
    assert len(gone) == 1
    kept = ({0, 1} - gone).pop()
    assert set(ids[-1].tolist()) == {2, kept}
    # Without replacement the slot stays with the fading track.
    fixed = MultiTracker(
        2, FRAME_S, dataclasses.replace(MultiTrackerParams(), replace_margin=float("inf"))
    )
    feed_alternating(fixed)
    _, _, _, _, events = feed(fixed, [150.0, 30.0], 80)
    assert not events.births


def test_the_single_source_estimate_starts_the_first_track_at_once() -> None:
    """K = 1 reports the single-source estimate from a phrase's first frame; with no track
    yet, K = 2 confirms one there at once instead of waiting for evidence."""
    tracker = MultiTracker(2, FRAME_S)
    ids, az, _, state, events = feed_lead(tracker, [30.0], 10, 30.0)
    assert events.births == [(0, 0)]
    assert np.all(ids[:, 0] == 0) and np.all(np.abs(az[:, 0] - 30.0) < 1.0)
    assert np.all(state[:, 0] == TrackState.ACTIVE)
    waiting = MultiTracker(2, FRAME_S, dataclasses.replace(MultiTrackerParams(), lead_seed=False))
    ids, _, _, _, _ = feed_lead(waiting, [30.0], 10, 30.0)
    assert ids[0, 0] == -1 and ids[-1, 0] == 0


def test_a_seed_on_a_wrong_first_frame_moves_to_the_estimate() -> None:
    """A phrase's first frame is often a reflection: the seeded track follows the estimate
    while on probation (one id, no false track left behind), and not after it."""
    tracker = MultiTracker(2, FRAME_S)
    feed_lead(tracker, [-150.0], 1, -150.0)
    ids, az, _, _, events = feed_lead(tracker, [30.0], 20, 30.0)
    assert not events.births and not events.deaths
    assert np.all(ids[:, 0] == 0) and np.all(ids[:, 1] == -1)
    assert np.all(np.abs(az[:, 0] - 30.0) < 1.0)
    # On probation no more: a one-frame jump of the estimate leaves the track where it is.
    ids, az, _, _, events = feed_lead(tracker, [-100.0, 30.0], 1, -100.0)
    assert not events.births and ids[0, 0] == 0 and abs(az[0, 0] - 30.0) < 1.0
