"""Multi-target azimuth tracker: tracks with stable ids, births, deaths and "no source".

Each frame brings up to C candidate directions with strengths (:mod:`.candidates`) and an
evidence weight w in [0, 1] (the activity gate's soft weight: 0 in silence). A track is an
azimuth with a variance (a random-walk Kalman filter on the circle), an evidence level h in
[0, 1] and the frame it was last observed on:

- association: candidates and tracks are paired greedily by angular distance within
  ``gate_deg`` (``tentative_gate_deg`` for a tentative track), nearest first, one candidate
  per track. The gate is 2.5 sigma of a frame's measurement: a wider one let a track sit
  between two talkers 30 deg apart and take both;
- evidence: an observed track moves h towards the candidate's value at rate ``w / tau_hit``,
  the value being 1 for the frame's strongest candidate and ``secondary_gain * strength``
  for the others; an unobserved one decays at rate ``w / tau_miss`` (``tau_miss_tentative``
  before confirmation). Silence (w = 0) changes nothing: a track coasts through pauses;
- a weaker peak also moves a track's azimuth less (its measurement variance is
  ``secondary_variance_factor`` times larger): on the 20 cm triangle one talker's sidelobes
  fall near the other talker when they are about 120 deg apart, and would pull its track;
- a tentative track gains only from frames where it is the strongest direction: an array's
  sidelobes and a talker's reflections are second peaks, often and at a steady offset, but
  rarely the first for long; a second talker is the first in the frames it dominates;
- birth: only the frame's strongest candidate, away from every track, in a frame of weight
  at least ``birth_min_weight`` (clearly above the noise floor: at 2 m a wall reflection
  can be the strongest direction in the quiet tail of a phrase), starts a *tentative*
  track; it is confirmed (gets the next id, counted from 0) when h reaches ``confirm`` —
  a handful of frames in which it was the strongest direction — and dropped unseen when it
  decays below ``drop``. Ids are given at confirmation so that a candidate that never
  confirms costs no id; at most ``max_tracks`` tracks are confirmed at a time;
- a tentative track the single-source estimate points at confirms sooner (``lead_confirm``);
- beside a confirmed track, a tentative one needs ``beside_confirm`` (a few frames more), unless
  the single-source estimate pointed at it in the last ``lead_memory_s``: a tracked talker's
  early reflections and sidelobes are the strongest direction for 100-150 ms at a phrase's
  onset or tail, and most false tracks on the tune split were born so;
- with every slot taken, a tentative track ``replace_margin`` surer than the weakest confirmed
  one takes its slot (the weaker dies): else a track born on a reflection before the second
  talker spoke would keep that talker out for seconds;
- death: h below ``drop``, or ``max_idle_s`` without an observation; of two confirmed
  tracks closer than ``merge_deg`` the younger dies (one source, two tracks);
- "no source": no confirmed track. There is no per-device energy threshold: the weight comes
  from the activity gate, relative to the tracked noise floor.

Output state per confirmed track: ``ACTIVE`` if observed within ``active_s``, else
``COASTING``. Confidence is h. The loop is per frame in Python (a few tracks): it measured
about 15 us a frame, small beside the engine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sslviz.engine.result import TrackState

ACTIVE, COASTING = int(TrackState.ACTIVE), int(TrackState.COASTING)


@dataclass(frozen=True)
class MultiTrackerParams:
    """The tracker's knobs (tuned on seeds 500000+, then on bench_multi's tune split, seeds
    700000+; ``benchmarks/multi_diagnose.py`` lists what makes its false tracks and switches)."""

    gate_deg: float = 15.0
    tentative_gate_deg: float = 10.0  # a candidate must repeat its direction to confirm
    measurement_sigma_deg: float = 6.0
    walk_sigma_deg: float = 1.0  # azimuth random walk per frame
    tau_hit_frames: float = 15.0
    tau_miss_frames: float = 80.0
    tau_miss_tentative_frames: float = 10.0
    secondary_gain: float = 0.5
    # A weaker peak moves a track this many times less surely (it may be another source's
    # sidelobe near this one).
    secondary_variance_factor: float = 4.0
    min_strength: float = 0.5  # candidates weaker than this (relative to the top) are ignored
    confirm: float = 0.3
    birth_min_weight: float = 0.9  # frames weighed less neither start nor confirm a track
    drop: float = 0.04
    birth_clearance_deg: float = 25.0
    merge_deg: float = 12.0
    max_idle_s: float = 3.0
    active_s: float = 0.3
    # With every slot taken, a tentative track this much surer than the weakest confirmed one
    # takes its place (inf: never).
    replace_margin: float = 0.2
    # Beside a confirmed track, a tentative one confirms only at this evidence (a few more
    # frames as the strongest direction): an early reflection or a sidelobe of a tracked
    # talker can be the strongest direction for 100-150 ms at a phrase's onset or tail, a
    # second talker for longer. Unless the single-source estimate pointed at it (within
    # ``gate_deg``) in the last ``lead_memory_s``: that estimate is smoothed over time, so a
    # reflection's brief lead rarely moves it, where a second talker's turns do.
    beside_confirm: float = 0.4
    lead_memory_s: float = 2.0
    # A tentative track the single-source estimate points at (within ``tentative_gate_deg``)
    # confirms at this evidence (2-3 frames): that path has already weighed the direction.
    lead_confirm: float = 0.15
    # With no confirmed track, the single-source estimate confirms one at once, where it
    # points (K = 1 reports that estimate from a phrase's first frame; waiting for a
    # tentative track to confirm lost the first ~6 frames of every talker's speech). The
    # seeded track is on probation for ``lead_probation_hits`` frames as the strongest
    # direction: until then, if the estimate moves beyond ``gate_deg`` of every track, the
    # seed moves with it (a phrase's first frame is often a reflection). Seeding beside a
    # confirmed track too (a slot free) measured more id switches on the tune split.
    lead_seed: bool = True
    lead_seed_evidence: float = 0.3
    lead_probation_hits: int = 5


@dataclass(eq=False)  # compared by identity: two tracks may hold equal values
class _Track:
    azimuth_deg: float
    variance: float
    evidence: float
    last_seen: int
    born: int
    track_id: int = -1  # -1: tentative
    hits: int = 0
    probation: int = 0  # hits still needed before a seeded track stops following the lead


@dataclass
class TrackEvents:
    """What happened in one call: ``(frame, track_id)`` pairs of births and deaths."""

    births: list[tuple[int, int]] = field(default_factory=list)
    deaths: list[tuple[int, int]] = field(default_factory=list)


def _wrap(a: float) -> float:
    return 180.0 - (180.0 - a) % 360.0


class MultiTracker:
    """Tracks up to ``max_tracks`` sources over frames of candidates (see the module docstring)."""

    def __init__(
        self, max_tracks: int, frame_dt_s: float, params: MultiTrackerParams | None = None
    ) -> None:
        self.max_tracks = max_tracks
        self.params = p = params or MultiTrackerParams()
        self._r = p.measurement_sigma_deg**2
        self._q = p.walk_sigma_deg**2
        self._max_idle = int(round(p.max_idle_s / frame_dt_s))
        self._active = int(round(p.active_s / frame_dt_s))
        self._lead_memory = int(round(p.lead_memory_s / frame_dt_s))
        self.reset()

    def reset(self) -> None:
        self.tracks: list[_Track] = []
        self._leads: list[tuple[int, float]] = []  # (frame, single-source azimuth), oldest first
        self.next_id = 0
        self.frame = 0
        self._lead = math.nan

    def run(
        self,
        azimuth_deg: np.ndarray,
        strength: np.ndarray,
        weight: np.ndarray,
        lead_deg: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, TrackEvents]:
        """Step through F frames of ``(F, C)`` candidates and ``(F,)`` weights.

        ``lead_deg`` ``(F,)``: the single-source estimate (NaN: none); the track within the gate
        of it goes to slot 0, the others follow by evidence. Returns ``(F, K)`` id, azimuth,
        confidence and state (K = ``max_tracks``) and the call's births and deaths.
        """
        n_frames, k = azimuth_deg.shape[0], self.max_tracks
        events = TrackEvents()
        # Candidates too weak to count are dropped here, for all frames at once.
        weak = ~(np.asarray(strength) >= self.params.min_strength)
        az_rows = np.where(weak, np.nan, azimuth_deg).tolist()
        st_rows = np.asarray(strength, dtype=np.float64).tolist()
        w_rows, lead_rows = np.asarray(weight, dtype=np.float64).tolist(), lead_deg.tolist()
        q = self._q
        # One (id, azimuth, confidence, state) row of K slots per frame, as Python lists
        # (setting numpy elements one by one costs more than the tracking).
        empty = [-1] * k, [math.nan] * k, [0.0] * k, [0] * k
        rows = []
        for f in range(n_frames):
            w = w_rows[f]
            if w > 0:
                self._step(az_rows[f], st_rows[f], w, lead_rows[f], events)
            else:
                # Silence: the tracks coast (only their variance grows); only the idle limit
                # can end one.
                for t in self.tracks:
                    t.variance += q
                if any(self.frame - t.last_seen > self._max_idle for t in self.tracks):
                    self._confirm_and_prune(events)
            rows.append(self._emit(lead_rows[f], empty) if self.tracks else empty)
            self.frame += 1
        ids = np.array([r[0] for r in rows], dtype=np.int32).reshape(n_frames, k)
        az_out = np.array([r[1] for r in rows], dtype=np.float64).reshape(n_frames, k)
        conf = np.array([r[2] for r in rows], dtype=np.float64).reshape(n_frames, k)
        state = np.array([r[3] for r in rows], dtype=np.uint8).reshape(n_frames, k)
        return ids, az_out, conf, state, events

    def _step(
        self,
        azimuths: list[float],
        strengths: list[float],
        w: float,
        lead: float,
        events: TrackEvents,
    ) -> None:
        """One frame of evidence (``w > 0``): association, evidence, birth, confirmation."""
        p, tracks, now = self.params, self.tracks, self.frame
        q = self._q
        for t in tracks:
            t.variance += q
        self._lead = lead
        if self._lead_memory:
            leads = self._leads
            if lead == lead:
                leads.append((now, lead))
            while leads and leads[0][0] < now - self._lead_memory:
                del leads[0]  # at most one a frame, of ~125 entries
        # (azimuth, strength, is the frame's strongest); NaN: dropped as too weak.
        cands = [(a, strengths[c], c == 0) for c, a in enumerate(azimuths) if a == a]
        taken: set[int] = set()
        seen: set[int] = set()  # tracks a candidate went to
        gained: set[int] = set()  # ... whose evidence it updated
        if cands and tracks:
            gate = p.gate_deg
            pairs = []
            for ci, (a, _, _) in enumerate(cands):
                for ti, t in enumerate(tracks):
                    d = abs((a - t.azimuth_deg + 180.0) % 360.0 - 180.0)
                    if d <= gate:
                        pairs.append((d, ci, ti))
            pairs.sort()
            hit_rate = min(w / p.tau_hit_frames, 1.0)
            r = self._r / max(w, 1e-3)
            for d, ci, ti in pairs:
                if ci in taken or ti in seen:
                    continue
                t = tracks[ti]
                if d > p.tentative_gate_deg and t.track_id < 0:
                    continue
                taken.add(ci)
                seen.add(ti)
                a, s, first = cands[ci]
                gain = t.variance / (t.variance + (r if first else r * p.secondary_variance_factor))
                t.azimuth_deg = _wrap(t.azimuth_deg + gain * _wrap(a - t.azimuth_deg))
                t.variance *= 1.0 - gain
                if t.track_id >= 0 or (first and w >= p.birth_min_weight):
                    value = 1.0 if first else p.secondary_gain * s
                    t.evidence += (value - t.evidence) * hit_rate
                    gained.add(ti)
                t.last_seen = now
                t.hits += 1
                if t.probation and first:
                    t.probation -= 1
        decay = 1.0 - min(w / p.tau_miss_frames, 1.0)
        decay_tentative = 1.0 - min(w / p.tau_miss_tentative_frames, 1.0)
        for ti, t in enumerate(tracks):
            if ti not in gained:
                t.evidence *= decay if t.track_id >= 0 else decay_tentative
        # Birth: the strongest candidate, if no track took it and none is near it.
        if cands and cands[0][2] and 0 not in taken and w >= p.birth_min_weight:
            a = cands[0][0]
            clear = p.birth_clearance_deg
            if all(abs((a - t.azimuth_deg + 180.0) % 360.0 - 180.0) > clear for t in tracks):
                e = min(w / p.tau_hit_frames, 1.0)
                tracks.append(_Track(a, p.measurement_sigma_deg**2, e, now, now, hits=1))
        if p.lead_seed and lead == lead:
            self._seed(lead, events)
        self._confirm_and_prune(events)

    def _seed(self, lead: float, events: TrackEvents) -> None:
        """With no confirmed track, confirm one at the single-source estimate ``lead`` now;
        while on probation it follows ``lead`` (see ``MultiTrackerParams.lead_seed``)."""
        p, now = self.params, self.frame
        provisional = None
        any_confirmed = False
        for t in self.tracks:
            if t.track_id >= 0:
                if abs((lead - t.azimuth_deg + 180.0) % 360.0 - 180.0) <= p.gate_deg:
                    return
                any_confirmed = True
                if t.probation:
                    provisional = t
        if provisional is not None:
            # The lead moved away from it: the seed was the onset's wrong first frame.
            t = provisional
            t.azimuth_deg, t.variance, t.last_seen = lead, self._r, now
            t.probation = p.lead_probation_hits
            return
        if any_confirmed:
            return
        near = [
            t
            for t in self.tracks
            if abs((lead - t.azimuth_deg + 180.0) % 360.0 - 180.0) <= p.tentative_gate_deg
        ]
        if near:
            t = min(near, key=lambda t: abs(_wrap(lead - t.azimuth_deg)))
        else:
            t = _Track(lead, self._r, 0.0, now, now, hits=1)
            self.tracks.append(t)
        t.evidence = max(t.evidence, p.lead_seed_evidence)
        t.last_seen = now
        t.probation = p.lead_probation_hits
        t.track_id = self.next_id
        self.next_id += 1
        events.births.append((now, t.track_id))

    def _confirm_and_prune(self, events: TrackEvents) -> None:
        """Deaths (evidence, idle limit, merges), then confirmations, at this frame."""
        p, now, idle = self.params, self.frame, self._max_idle
        alive = self.tracks
        # The usual frame changes nothing: found in one pass, without building lists.
        dying = ready = False
        n_confirmed = 0
        for t in alive:
            if t.evidence < p.drop or now - t.last_seen > idle:
                dying = True
            if t.track_id >= 0:
                n_confirmed += 1
            elif t.evidence >= min(p.confirm, p.lead_confirm):
                ready = True
        if not (dying or ready or n_confirmed > 1):
            return
        if dying:
            for t in alive:
                if t.track_id >= 0 and (t.evidence < p.drop or now - t.last_seen > idle):
                    events.deaths.append((now, t.track_id))
            alive = [t for t in alive if t.evidence >= p.drop and now - t.last_seen <= idle]
        confirmed = [t for t in alive if t.track_id >= 0]
        if len(confirmed) > 1:
            # Two confirmed tracks on one source: the younger goes.
            gone: set[int] = set()
            for i, a in enumerate(confirmed):
                for b in confirmed[i + 1 :]:
                    close = abs(_wrap(a.azimuth_deg - b.azimuth_deg)) < p.merge_deg
                    if close and a.track_id not in gone and b.track_id not in gone:
                        young = a if a.born > b.born else b
                        gone.add(young.track_id)
                        events.deaths.append((now, young.track_id))
            if gone:
                alive = [t for t in alive if t.track_id not in gone]
                confirmed = [t for t in confirmed if t.track_id not in gone]
        n_confirmed = len(confirmed)
        lead = self._lead
        candidates = [
            t
            for t in alive
            if t.track_id < 0
            and (
                t.evidence >= p.confirm
                or (
                    t.evidence >= p.lead_confirm
                    and lead == lead
                    and abs((lead - t.azimuth_deg + 180.0) % 360.0 - 180.0) <= p.tentative_gate_deg
                )
            )
        ]
        if candidates and confirmed and p.beside_confirm > p.confirm:
            candidates = [t for t in candidates if self._may_confirm_beside(t)]
        for t in sorted(candidates, key=lambda t: -t.evidence):
            if n_confirmed >= self.max_tracks:
                weakest = min(confirmed, key=lambda c: c.evidence)
                if t.evidence < weakest.evidence + p.replace_margin:
                    break
                events.deaths.append((now, weakest.track_id))
                alive = [c for c in alive if c is not weakest]
                confirmed = [c for c in confirmed if c is not weakest]
                n_confirmed -= 1
            confirmed.append(t)
            t.track_id = self.next_id
            self.next_id += 1
            n_confirmed += 1
            events.births.append((now, t.track_id))
        self.tracks = alive

    def _may_confirm_beside(self, t: _Track) -> bool:
        """Whether tentative ``t`` may confirm beside a confirmed track (see the params)."""
        if t.evidence >= self.params.beside_confirm:
            return True
        gate, az = self.params.gate_deg, t.azimuth_deg
        return any(abs((a - az + 180.0) % 360.0 - 180.0) <= gate for _, a in self._leads)

    def _emit(
        self, lead: float, empty: tuple[list[int], list[float], list[float], list[int]]
    ) -> tuple[list[int], list[float], list[float], list[int]]:
        """This frame's slots: the confirmed tracks, the one ``lead`` agrees with first."""
        confirmed = [t for t in self.tracks if t.track_id >= 0]
        if not confirmed:
            return empty
        if len(confirmed) == 2:
            if confirmed[1].evidence > confirmed[0].evidence:
                confirmed.reverse()
        elif len(confirmed) > 2:
            confirmed.sort(key=lambda t: -t.evidence)
        if lead == lead:
            gaps = [abs((t.azimuth_deg - lead + 180.0) % 360.0 - 180.0) for t in confirmed]
            best = gaps.index(min(gaps))
            if best and gaps[best] <= self.params.gate_deg:
                confirmed.insert(0, confirmed.pop(best))
        k, now, active = self.max_tracks, self.frame, self._active
        shown = confirmed[:k]
        pad = k - len(shown)
        return (
            [t.track_id for t in shown] + [-1] * pad,
            [t.azimuth_deg for t in shown] + [math.nan] * pad,
            [min(max(t.evidence, 0.0), 1.0) for t in shown] + [0.0] * pad,
            [ACTIVE if now - t.last_seen <= active else COASTING for t in shown] + [0] * pad,
        )
