"""Births, confirmations and deaths of tracks (:class:`TrackTable`: the tracks and their ids).

- Birth: only the frame's strongest candidate, away from every track (``birth_clearance_deg``),
  in a frame of weight at least ``birth_min_weight`` (clearly above the noise floor: at 2 m a
  wall reflection can be the strongest direction in the quiet tail of a phrase), starts a
  *tentative* track.
- Confirmation: a tentative track is confirmed (gets the next id, counted from 0) when its
  evidence reaches ``confirm`` (a handful of frames in which it was the strongest direction),
  or ``lead_confirm`` where the single-source estimate points. Ids are given at confirmation
  so that a candidate that never confirms costs no id; at most ``max_tracks`` tracks are
  confirmed at a time.
- Beside a confirmed track, a tentative one needs ``beside_confirm`` (a few frames more),
  unless the single-source estimate pointed at it in the last ``lead_memory_s``: a tracked
  talker's early reflections and sidelobes are the strongest direction for 100-150 ms at a
  phrase's onset or tail, and most false tracks on the tune split were born so. At least
  ``far_deg`` from every confirmed track, ``far_confirm`` is enough (measured: a second
  talker 60-120 deg away was started 0.2-3 s late, and no false track came back).
- With every slot taken, a tentative track ``replace_margin`` surer than the weakest confirmed
  one takes its slot (the weaker dies): else a track born on a reflection before the second
  talker spoke would keep that talker out for seconds.
- Seed: with no confirmed track, the single-source estimate confirms one at once where it
  points (see ``MultiTrackerParams.lead_seed``).
- Death: evidence below ``drop``, or ``max_idle_s`` without an observation; of two confirmed
  tracks closer than ``merge_deg`` the younger dies (one source, two tracks).
"""

from __future__ import annotations

import math

from sslviz.engine.multi.params import MultiTrackerParams
from sslviz.engine.multi.track import Track, TrackEvents, wrap


class TrackTable:
    """The live tracks (tentative and confirmed) and the id counter of one run."""

    def __init__(
        self, max_tracks: int, params: MultiTrackerParams, r: float, max_idle: int, lead_memory: int
    ) -> None:
        self.max_tracks = max_tracks
        self.params = params
        self._r = r  # a fresh track's variance (deg^2)
        self._max_idle = max_idle  # frames
        self._lead_memory = lead_memory  # frames
        self._ready_at = min(params.confirm, params.lead_confirm)  # a tentative track may confirm
        # Frames of measurements a confirmed track keeps for its velocity (0: none kept).
        self.history_frames = 0
        self.cross_speed = math.inf  # deg/frame; set by the tracker
        self.reset()

    def reset(self) -> None:
        self.tracks: list[Track] = []
        self._leads: list[tuple[int, float]] = []  # (frame, single-source azimuth), oldest first
        self.next_id = 0
        self._lead = math.nan

    def remember_lead(self, lead: float, now: int) -> None:
        """This frame's single-source estimate (NaN: none), for the confirmations."""
        self._lead = lead
        if self._lead_memory:
            leads = self._leads
            if lead == lead:
                leads.append((now, lead))
            while leads and leads[0][0] < now - self._lead_memory:
                del leads[0]  # at most one a frame, of ~125 entries

    def birth(self, a: float, hit_rate: float, now: int) -> None:
        """A tentative track at ``a`` (the frame's strongest candidate, which no track took),
        unless a track lies within the birth clearance."""
        clear = self.params.birth_clearance_deg
        for t in self.tracks:
            if abs((a - t.azimuth_deg + 180.0) % 360.0 - 180.0) <= clear:
                return
        self.tracks.append(
            Track(a, self.params.measurement_sigma_deg**2, hit_rate, now, now, hits=1)
        )

    def seed(self, lead: float, now: int, events: TrackEvents) -> None:
        """With no confirmed track, confirm one at the single-source estimate ``lead`` now;
        while on probation it follows ``lead`` (see ``MultiTrackerParams.lead_seed``)."""
        p = self.params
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
            if t.history and self.params.reseed_clears_history:
                # Its measurements were of the wrong direction: kept, they would give it a
                # velocity towards where it was (on the tune split a static talker's track
                # coasted at 15 deg/s into a walker).
                t.history.clear()
                if t.history_weight is not None:
                    t.history_weight.clear()
            # A tentative track where it moves is the same source (else it could confirm
            # beside it and be merged away at once: two id switches in paper mode's
            # two-talker recording).
            self.tracks = [
                o
                for o in self.tracks
                if o.track_id >= 0
                or abs((lead - o.azimuth_deg + 180.0) % 360.0 - 180.0) > p.gate_deg
            ]
            return
        if any_confirmed:
            return
        near = [
            t
            for t in self.tracks
            if abs((lead - t.azimuth_deg + 180.0) % 360.0 - 180.0) <= p.tentative_gate_deg
        ]
        if near:
            t = min(near, key=lambda t: abs(wrap(lead - t.azimuth_deg)))
        else:
            t = Track(lead, self._r, 0.0, now, now, hits=1)
            self.tracks.append(t)
        t.evidence = max(t.evidence, p.lead_seed_evidence)
        t.last_seen = now
        t.probation = p.lead_probation_hits
        self._confirm(t)
        events.births.append((now, t.track_id))

    def _confirm(self, t: Track) -> None:
        """Give tentative ``t`` the next id (and a measurement history, if kept)."""
        t.track_id = self.next_id
        self.next_id += 1
        if self.history_frames:
            t.history = []
            t.history_max = self.history_frames
            if self.params.velocity_weighted:
                t.history_weight = []

    def confirm_and_prune(self, now: int, events: TrackEvents) -> None:
        """Deaths (evidence, idle limit, merges), then confirmations, at frame ``now``."""
        p, idle = self.params, self._max_idle
        alive = self.tracks
        # The usual frame changes nothing: found in one pass, without building lists.
        dying = ready = False
        drop, ready_at = p.drop, self._ready_at
        first_confirmed: Track | None = None
        n_confirmed = 0
        for t in alive:
            if t.evidence < drop or now - t.last_seen > idle:
                dying = True
            if t.track_id >= 0:
                n_confirmed += 1
                if first_confirmed is None:
                    first_confirmed = t
                elif n_confirmed == 2:
                    x = first_confirmed.azimuth_deg - t.azimuth_deg
                    if abs(180.0 - (180.0 - x) % 360.0) < p.merge_deg:
                        ready = True  # a merge to do (or two tracks crossing)
            elif t.evidence >= ready_at:
                ready = True
        if not (dying or ready or n_confirmed > 2):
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
                    close = abs(wrap(a.azimuth_deg - b.azimuth_deg)) < p.merge_deg
                    if close and self._crossing(a, b):
                        close = False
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
            candidates = [t for t in candidates if self._may_confirm_beside(t, confirmed)]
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
            self._confirm(t)
            n_confirmed += 1
            events.births.append((now, t.track_id))
        self.tracks = alive

    def _may_confirm_beside(self, t: Track, confirmed: list[Track]) -> bool:
        """Whether tentative ``t`` may confirm beside the ``confirmed`` tracks (see the
        params)."""
        p = self.params
        if t.evidence >= p.beside_confirm:
            return True
        gate, az = p.gate_deg, t.azimuth_deg
        if t.evidence >= p.far_confirm and all(
            abs((o.azimuth_deg - az + 180.0) % 360.0 - 180.0) >= p.far_deg for o in confirmed
        ):
            return True
        return any(abs((a - az + 180.0) % 360.0 - 180.0) <= gate for _, a in self._leads)

    def _crossing(self, a: Track, b: Track) -> bool:
        """Whether ``a`` and ``b`` are two sources passing each other (see the params)."""
        if a.velocity is None or b.velocity is None:
            return False
        return abs(a.velocity - b.velocity) >= self.cross_speed
