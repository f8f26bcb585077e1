"""Multi-target azimuth tracker: tracks with stable ids, births, deaths and "no source".

Each frame brings up to C candidate directions with strengths (:mod:`.candidates`) and an
evidence weight w in [0, 1] (the activity gate's soft weight: 0 in silence). The tracker is
split by job: a track's state (:mod:`.track`), one frame's association and updates
(:mod:`.association`), births, confirmations and deaths (:mod:`.lifecycle`), the knobs
(:mod:`.params`). This module steps through the frames and fills the output slots.

Silence (w = 0) changes nothing but the tracks' variance: a track coasts through pauses, and
only the idle limit can end one. "No source" is a frame with no confirmed track. There is no
per-device energy threshold: the weight comes from the activity gate, relative to the tracked
noise floor.

Output state per confirmed track: ``ACTIVE`` if observed within ``active_s``, else
``COASTING``. Confidence is the evidence. The loop is per frame in Python (a few tracks); the
per-frame rates are computed for all frames at once, the outputs are flat lists, and a frame
that confirms, merges and drops nothing is found in one pass: on bench_multi's tune rooms it
measured 13-14 us a frame against 19-28 before (best of 8, interleaved, loaded 2-core Xeon),
with the same output.
"""

from __future__ import annotations

import math

import numpy as np

from sslviz.engine.multi.association import associate
from sslviz.engine.multi.lifecycle import TrackTable
from sslviz.engine.multi.params import MultiTrackerParams
from sslviz.engine.multi.track import ACTIVE, COASTING, Track, TrackEvents, fit_velocity, wrap

__all__ = ["MultiTracker", "MultiTrackerParams", "TrackEvents"]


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
        self.table = TrackTable(
            max_tracks, p, self._r, self._max_idle, int(round(p.lead_memory_s / frame_dt_s))
        )
        if p.contention_deg > 0.0:
            self.table.history_frames = max(int(round(p.velocity_window_s / frame_dt_s)), 2)
            self.table.cross_speed = p.cross_speed_deg_s * frame_dt_s
        self._close_deg = max(p.contention_deg, 2.0 * p.share_gate_deg)
        self._min_span = int(round(p.velocity_min_span_s / frame_dt_s))
        self._min_speed = p.always_min_speed_deg_s * frame_dt_s
        self.reset()

    def reset(self) -> None:
        self.table.reset()
        self.frame = 0

    @property
    def tracks(self) -> list[Track]:
        """The live tracks, tentative ones included."""
        return self.table.tracks

    def run(
        self,
        azimuth_deg: np.ndarray,
        strength: np.ndarray,
        weight: np.ndarray,
        lead_deg: np.ndarray,
        velocity_deg: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, TrackEvents]:
        """Step through F frames of ``(F, C)`` candidates and ``(F,)`` weights.

        ``lead_deg`` ``(F,)``: the single-source estimate (NaN: none); the track within the gate
        of it goes to slot 0, the others follow by evidence. ``velocity_deg`` ``(F, V)``: the
        velocity measurements (NaN: none), needed with ``velocity_from = "posterior"``.
        Returns ``(F, K)`` id, azimuth, confidence and state (K = ``max_tracks``) and the
        call's births and deaths.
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
        v_rows: list[list[float]] | None = None
        if p.velocity_from != "candidates" and p.contention_deg > 0.0:
            if velocity_deg is None:
                raise ValueError(f"velocity_from={p.velocity_from!r} needs velocity_deg")
            v_rows = np.asarray(velocity_deg, dtype=np.float64).tolist()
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
        q, max_idle, table = self._q, self._max_idle, self.table
        # The (F, K) outputs, row after row, as flat Python lists (setting numpy elements one
        # by one costs more than the tracking).
        ids: list[int] = []
        az: list[float] = []
        conf: list[float] = []
        state: list[int] = []
        empty = [-1] * k, [math.nan] * k, [0.0] * k, [0] * k
        contention = p.contention_deg > 0.0 or p.share_gate_deg > 0.0
        for f in range(n_frames):
            w = w_rows[f]
            close = contention and bool(table.tracks) and self._contend()
            if w > 0:
                self._step(az_rows[f], st_rows[f], w, rates[f], lead_rows[f], events, close)
                if v_rows is not None and w >= p.velocity_min_weight:
                    self._velocity_points(v_rows[f], w)
            elif table.tracks:
                # Silence: the tracks coast (only their variance grows); only the idle limit
                # can end one.
                now, idle = self.frame, False
                for t in table.tracks:
                    t.variance += q
                    if now - t.last_seen > max_idle:
                        idle = True
                if idle:
                    table.confirm_and_prune(now, events)
            if not (table.tracks and self._emit(lead_rows[f], ids, az, conf, state)):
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

    def _contend(self) -> bool:
        """Confirmed tracks within ``contention_deg`` of another coast at their fitted
        velocity (fitted as they come within it, held until they part). Returns whether two
        confirmed tracks are within ``max(contention_deg, 2 share_gate_deg)``: only then may a
        candidate be shared."""
        p = self.params
        confirmed = [t for t in self.table.tracks if t.track_id >= 0]
        any_close = False
        if len(confirmed) == 2:  # the usual case at K = 2: no pair loop
            a, b = confirmed
            d = abs(180.0 - (180.0 - (a.azimuth_deg - b.azimuth_deg)) % 360.0)
            a.contending = b.contending = d < p.contention_deg
            any_close = d < self._close_deg
        else:
            for t in confirmed:
                t.contending = False
            for i, a in enumerate(confirmed):
                for b in confirmed[i + 1 :]:
                    d = abs(wrap(a.azimuth_deg - b.azimuth_deg))
                    if d < p.contention_deg:
                        a.contending = b.contending = True
                    any_close = any_close or d < self._close_deg
        always = p.velocity_always
        for t in confirmed:
            if always or t.contending:
                self._coast(t)
            elif t.velocity is not None or t.velocity_unfitted:
                t.velocity = None
                t.velocity_unfitted = False
        return any_close

    def _velocity_points(self, azimuths: list[float], w: float) -> None:
        """Each confirmed track's velocity measurement of this frame: the nearest of
        ``azimuths`` within ``velocity_gate_deg``, unless it is within that of another
        confirmed track too (the two talkers' merged peak)."""
        confirmed = [t for t in self.table.tracks if t.history is not None]
        if not confirmed:
            return
        gate, now = self.params.velocity_gate_deg, self.frame
        hit_only = self.params.velocity_needs_hit
        for t in confirmed:
            if hit_only and t.last_seen != now:
                continue
            best, best_d = math.nan, gate
            x = t.azimuth_deg
            for a in azimuths:
                d = abs((a - x + 180.0) % 360.0 - 180.0)
                if d <= best_d:  # False for NaN
                    best, best_d = a, d
            if best != best:
                continue
            if any(
                o is not t and abs((best - o.azimuth_deg + 180.0) % 360.0 - 180.0) <= gate
                for o in confirmed
            ):
                continue
            t.remember(now, best, w)
            t.velocity_fresh = True

    def _coast(self, t: Track) -> None:
        """One frame of ``t``'s contention: its velocity (fitted now if it has none), applied."""
        v = t.velocity
        if t.velocity_fresh and (self.params.contention_refit or self.params.velocity_always):
            t.velocity_fresh = False
            v = None
        if v is None or t.velocity_unfitted:
            # Held while in contention: refitted every 8 frames on the measurements that
            # come, it measured more id switches on the tune split (the merged lobe's peaks
            # lie between the sources). A track too young to fit one when contention began
            # (a walker's, born near the other talker) is fitted once it has the points.
            h = t.history
            n_min = self.params.velocity_min_points
            v = t.velocity = fit_velocity(h, n_min, t.history_weight) if h else 0.0
            young = not h or len(h) < n_min or h[-1][0] - h[0][0] < self._min_span
            if young and self.params.young_refit:
                # too few points, or too short a span to fit a speed on: 0 until it has them
                v = t.velocity = 0.0
            t.velocity_unfitted = self.params.young_refit and young
        if v and (t.contending or abs(v) >= self._min_speed):
            t.azimuth_deg = wrap(t.azimuth_deg + v)

    def _step(
        self,
        azimuths: list[float],
        strengths: list[float],
        w: float,
        rates: tuple[float, float, float, float],
        lead: float,
        events: TrackEvents,
        close: bool = False,
    ) -> None:
        """One frame of evidence (``w > 0``): association, evidence, birth, confirmation."""
        p, table, now = self.params, self.table, self.frame
        q = self._q
        for t in table.tracks:
            t.variance += q
        table.remember_lead(lead, now)
        # (azimuth, strength, counts as the frame's strongest); NaN: dropped as too weak.
        strong = p.strong_strength
        cands = [
            (a, strengths[c], c == 0 or strengths[c] >= strong)
            for c, a in enumerate(azimuths)
            if a == a
        ]
        taken = associate(table.tracks, cands, w, rates, now, p, close)
        # Birth: a strongest candidate, if no track took it and none is near it.
        if w >= p.birth_min_weight:
            for ci, (a, _, first) in enumerate(cands):
                if first and not taken[ci]:
                    table.birth(a, rates[0], now)
        if p.lead_seed and lead == lead:
            table.seed(lead, now, events)
        table.confirm_and_prune(now, events)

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
        confirmed = [t for t in self.table.tracks if t.track_id >= 0]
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
