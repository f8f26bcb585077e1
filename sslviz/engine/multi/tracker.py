"""Multi-target azimuth tracker: tracks with stable ids, births, deaths and "no source".

Each frame brings up to C candidate directions with strengths (:mod:`.candidates`) and an
evidence weight w in [0, 1] (the activity gate's soft weight: 0 in silence). A track is an
azimuth with a variance (a random-walk Kalman filter on the circle), an evidence level h in
[0, 1] and the frame it was last observed on:

- association: candidates and tracks are paired greedily by angular distance within
  ``gate_deg``, nearest first, one candidate per track;
- evidence: an observed track moves h towards the candidate's value at rate ``w / tau_hit``,
  the value being 1 for the frame's strongest candidate and ``secondary_gain * strength``
  for the others (an array's sidelobes and reflections are never the strongest direction
  for long; a second talker is, in the frames it dominates); an unobserved one decays at
  rate ``w / tau_miss``. Silence (w = 0) changes nothing: a track coasts through pauses;
- birth: only the frame's strongest candidate, away from every track, starts a *tentative*
  track; it is confirmed (gets the next id, counted from 0) when h reaches ``confirm`` —
  a handful of frames in which it was the strongest direction — and dropped unseen when it
  decays below ``drop``. Ids are given at confirmation so that a candidate that never
  confirms costs no id; at most ``max_tracks`` tracks are confirmed at a time;
- death: h below ``drop``, or ``max_idle_s`` without an observation; of two confirmed
  tracks closer than ``merge_deg`` the younger dies (one source, two tracks);
- "no source": no confirmed track. There is no per-device energy threshold: the weight comes
  from the activity gate, relative to the tracked noise floor.

Output state per confirmed track: ``ACTIVE`` if observed within ``active_s``, else
``COASTING``. Confidence is h. The loop is per frame in Python (a few tracks): it measured
about 15 us a frame, small beside the engine.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sslviz.engine.result import TrackState


@dataclass(frozen=True)
class MultiTrackerParams:
    """The tracker's knobs (tuned on seeds 500000+, see tests/test_multi_tracks.py)."""

    gate_deg: float = 20.0
    measurement_sigma_deg: float = 6.0
    walk_sigma_deg: float = 1.0  # azimuth random walk per frame
    tau_hit_frames: float = 15.0
    tau_miss_frames: float = 80.0
    secondary_gain: float = 0.5
    min_strength: float = 0.4  # candidates weaker than this (relative to the top) are ignored
    confirm: float = 0.3
    drop: float = 0.04
    birth_clearance_deg: float = 25.0
    merge_deg: float = 12.0
    max_idle_s: float = 3.0
    active_s: float = 0.3


@dataclass(eq=False)  # compared by identity: two tracks may hold equal values
class _Track:
    azimuth_deg: float
    variance: float
    evidence: float
    last_seen: int
    born: int
    track_id: int = -1  # -1: tentative
    hits: int = 0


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
        self.reset()

    def reset(self) -> None:
        self.tracks: list[_Track] = []
        self.next_id = 0
        self.frame = 0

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
        ids = np.full((n_frames, k), -1, dtype=np.int32)
        az_out = np.full((n_frames, k), np.nan)
        conf = np.zeros((n_frames, k))
        state = np.zeros((n_frames, k), dtype=np.uint8)
        events = TrackEvents()
        az_rows, st_rows = azimuth_deg.tolist(), strength.tolist()
        w_rows, lead_rows = np.asarray(weight, dtype=np.float64).tolist(), lead_deg.tolist()
        for f in range(n_frames):
            self._step(az_rows[f], st_rows[f], w_rows[f], events)
            self._emit(f, lead_rows[f], ids, az_out, conf, state)
            self.frame += 1
        return ids, az_out, conf, state, events

    def _step(
        self, azimuths: list[float], strengths: list[float], w: float, events: TrackEvents
    ) -> None:
        p, tracks, now = self.params, self.tracks, self.frame
        for t in tracks:
            t.variance += self._q
        cands = [
            (a, s, c == 0)
            for c, (a, s) in enumerate(zip(azimuths, strengths, strict=True))
            if s >= p.min_strength and a == a
        ]
        taken: set[int] = set()
        seen: set[int] = set()
        if w > 0 and cands and tracks:
            pairs = sorted(
                (abs(_wrap(a - t.azimuth_deg)), ci, ti)
                for ci, (a, _, _) in enumerate(cands)
                for ti, t in enumerate(tracks)
            )
            for d, ci, ti in pairs:
                if d > p.gate_deg:
                    break
                if ci in taken or ti in seen:
                    continue
                taken.add(ci)
                seen.add(ti)
                a, s, first = cands[ci]
                t = tracks[ti]
                gain = t.variance / (t.variance + self._r / max(w, 1e-3))
                t.azimuth_deg = _wrap(t.azimuth_deg + gain * _wrap(a - t.azimuth_deg))
                t.variance *= 1.0 - gain
                value = 1.0 if first else p.secondary_gain * s
                t.evidence += (value - t.evidence) * min(w / p.tau_hit_frames, 1.0)
                t.last_seen = now
                t.hits += 1
        if w > 0:
            decay = 1.0 - min(w / p.tau_miss_frames, 1.0)
            for ti, t in enumerate(tracks):
                if ti not in seen:
                    t.evidence *= decay
        # Birth: the strongest candidate, if no track took it and none is near it.
        if w > 0 and cands and cands[0][2] and 0 not in taken:
            a = cands[0][0]
            if all(abs(_wrap(a - t.azimuth_deg)) > p.birth_clearance_deg for t in tracks):
                e = min(w / p.tau_hit_frames, 1.0)
                tracks.append(_Track(a, p.measurement_sigma_deg**2, e, now, now, hits=1))
        self._confirm_and_prune(events)

    def _confirm_and_prune(self, events: TrackEvents) -> None:
        p, now = self.params, self.frame
        alive: list[_Track] = []
        for t in self.tracks:
            dead = t.evidence < p.drop or now - t.last_seen > self._max_idle
            if dead:
                if t.track_id >= 0:
                    events.deaths.append((now, t.track_id))
                continue
            alive.append(t)
        # Two confirmed tracks on one source: the younger goes.
        confirmed = [t for t in alive if t.track_id >= 0]
        for i, a in enumerate(confirmed):
            for b in confirmed[i + 1 :]:
                close = abs(_wrap(a.azimuth_deg - b.azimuth_deg)) < p.merge_deg
                if close and a in alive and b in alive:
                    young = a if a.born > b.born else b
                    alive.remove(young)
                    events.deaths.append((now, young.track_id))
        n_confirmed = sum(t.track_id >= 0 for t in alive)
        for t in sorted(alive, key=lambda t: -t.evidence):
            if t.track_id < 0 and t.evidence >= p.confirm and n_confirmed < self.max_tracks:
                t.track_id = self.next_id
                self.next_id += 1
                n_confirmed += 1
                events.births.append((now, t.track_id))
        self.tracks = alive

    def _emit(
        self,
        f: int,
        lead: float,
        ids: np.ndarray,
        az_out: np.ndarray,
        conf: np.ndarray,
        state: np.ndarray,
    ) -> None:
        confirmed = [t for t in self.tracks if t.track_id >= 0]
        if not confirmed:
            return
        confirmed.sort(key=lambda t: -t.evidence)
        if lead == lead:
            near = min(confirmed, key=lambda t: abs(_wrap(t.azimuth_deg - lead)))
            if abs(_wrap(near.azimuth_deg - lead)) <= self.params.gate_deg:
                confirmed.remove(near)
                confirmed.insert(0, near)
        for slot, t in enumerate(confirmed[: self.max_tracks]):
            ids[f, slot] = t.track_id
            az_out[f, slot] = t.azimuth_deg
            conf[f, slot] = min(max(t.evidence, 0.0), 1.0)
            recent = self.frame - t.last_seen <= self._active
            state[f, slot] = TrackState.ACTIVE if recent else TrackState.COASTING
