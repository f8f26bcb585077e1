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
``COASTING``. Confidence is h. The loop is per frame in Python (a few tracks); the per-frame
rates are computed for all frames at once, the outputs are flat lists, and a frame that
confirms, merges and drops nothing is found in one pass: on bench_multi's tune rooms it
measured 13-14 us a frame against 19-28 before (best of 8, interleaved, loaded 2-core Xeon),
with the same output.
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
        self._ready_at = min(p.confirm, p.lead_confirm)  # a tentative track may confirm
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
        w_arr = np.asarray(weight, dtype=np.float64)
        w_rows, lead_rows = w_arr.tolist(), lead_deg.tolist()
        p = self.params
        # Per-frame rates, for all frames at once: (hit rate, measurement variance, decay of
        # a confirmed track, decay of a tentative one).
        rates = list(
            zip(
                np.minimum(w_arr / p.tau_hit_frames, 1.0).tolist(),
                (self._r / np.maximum(w_arr, 1e-3)).tolist(),
                (1.0 - np.minimum(w_arr / p.tau_miss_frames, 1.0)).tolist(),
                (1.0 - np.minimum(w_arr / p.tau_miss_tentative_frames, 1.0)).tolist(),
                strict=True,
            )
        )
        q, max_idle = self._q, self._max_idle
        # The (F, K) outputs, row after row, as flat Python lists (setting numpy elements one
        # by one costs more than the tracking).
        ids: list[int] = []
        az: list[float] = []
        conf: list[float] = []
        state: list[int] = []
        empty = [-1] * k, [math.nan] * k, [0.0] * k, [0] * k
        for f in range(n_frames):
            w = w_rows[f]
            if w > 0:
                self._step(az_rows[f], st_rows[f], w, rates[f], lead_rows[f], events)
            elif self.tracks:
                # Silence: the tracks coast (only their variance grows); only the idle limit
                # can end one.
                now, idle = self.frame, False
                for t in self.tracks:
                    t.variance += q
                    if now - t.last_seen > max_idle:
                        idle = True
                if idle:
                    self._confirm_and_prune(events)
            if not (self.tracks and self._emit(lead_rows[f], ids, az, conf, state)):
                ids += empty[0]
                az += empty[1]
                conf += empty[2]
                state += empty[3]
            self.frame += 1
        shape = (n_frames, k)
        return (
            np.array(ids, dtype=np.int32).reshape(shape),
            np.array(az, dtype=np.float64).reshape(shape),
            np.array(conf, dtype=np.float64).reshape(shape),
            np.array(state, dtype=np.uint8).reshape(shape),
            events,
        )

    def _step(
        self,
        azimuths: list[float],
        strengths: list[float],
        w: float,
        rates: tuple[float, float, float, float],
        lead: float,
        events: TrackEvents,
    ) -> None:
        """One frame of evidence (``w > 0``): association, evidence, birth, confirmation."""
        hit_rate, r, decay, decay_tentative = rates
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
        n_tracks = len(tracks)
        gained = [False] * n_tracks  # tracks whose evidence a candidate updated
        first_taken = False
        if cands and tracks:
            gate = p.gate_deg
            pairs = []
            for ci, (a, _, _) in enumerate(cands):
                for ti, t in enumerate(tracks):
                    d = abs((a - t.azimuth_deg + 180.0) % 360.0 - 180.0)
                    if d <= gate:
                        pairs.append((d, ci, ti))
            if pairs:
                pairs.sort()
                taken = [False] * len(cands)
                seen = [False] * n_tracks  # tracks a candidate went to
                r2 = r * p.secondary_variance_factor
                tentative_gate, confirm_w = p.tentative_gate_deg, w >= p.birth_min_weight
                for d, ci, ti in pairs:
                    if taken[ci] or seen[ti]:
                        continue
                    t = tracks[ti]
                    if d > tentative_gate and t.track_id < 0:
                        continue
                    taken[ci] = seen[ti] = True
                    a, s, first = cands[ci]
                    var = t.variance
                    gain = var / (var + (r if first else r2))
                    x = t.azimuth_deg
                    x += gain * (180.0 - (180.0 - (a - x)) % 360.0)
                    t.azimuth_deg = 180.0 - (180.0 - x) % 360.0
                    t.variance = var * (1.0 - gain)
                    if t.track_id >= 0 or (first and confirm_w):
                        value = 1.0 if first else p.secondary_gain * s
                        t.evidence += (value - t.evidence) * hit_rate
                        gained[ti] = True
                    t.last_seen = now
                    t.hits += 1
                    if t.probation and first:
                        t.probation -= 1
                first_taken = taken[0]
        for ti, t in enumerate(tracks):
            if not gained[ti]:
                t.evidence *= decay if t.track_id >= 0 else decay_tentative
        # Birth: the strongest candidate, if no track took it and none is near it.
        if cands and cands[0][2] and not first_taken and w >= p.birth_min_weight:
            a = cands[0][0]
            clear = p.birth_clearance_deg
            for t in tracks:
                if abs((a - t.azimuth_deg + 180.0) % 360.0 - 180.0) <= clear:
                    break
            else:
                tracks.append(_Track(a, p.measurement_sigma_deg**2, hit_rate, now, now, hits=1))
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
        drop, ready_at = p.drop, self._ready_at
        first_confirmed: _Track | None = None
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
                        ready = True  # a merge to do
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
        self,
        lead: float,
        ids: list[int],
        az: list[float],
        conf: list[float],
        state: list[int],
    ) -> bool:
        """Append this frame's K slots (the confirmed tracks, the one ``lead`` agrees with
        first) to the output lists; False (nothing appended) with no confirmed track."""
        confirmed = [t for t in self.tracks if t.track_id >= 0]
        n = len(confirmed)
        if not n:
            return False
        if n > 1:
            if n == 2:
                if confirmed[1].evidence > confirmed[0].evidence:
                    confirmed.reverse()
            else:
                confirmed.sort(key=lambda t: -t.evidence)
            if lead == lead:
                gaps = [abs((t.azimuth_deg - lead + 180.0) % 360.0 - 180.0) for t in confirmed]
                best = gaps.index(min(gaps))
                if best and gaps[best] <= self.params.gate_deg:
                    confirmed.insert(0, confirmed.pop(best))
        k, now, active = self.max_tracks, self.frame, self._active
        if n > k:
            del confirmed[k:]
            n = k
        for t in confirmed:
            ids.append(t.track_id)
            az.append(t.azimuth_deg)
            conf.append(min(max(t.evidence, 0.0), 1.0))
            state.append(ACTIVE if now - t.last_seen <= active else COASTING)
        if n < k:
            pad = k - n
            ids += [-1] * pad
            az += [math.nan] * pad
            conf += [0.0] * pad
            state += [0] * pad
        return True
