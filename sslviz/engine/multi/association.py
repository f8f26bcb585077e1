"""One frame's candidates to tracks: gated nearest-neighbour pairing, then each track's update.

- Pairing: candidates and tracks are paired greedily by angular distance within ``gate_deg``
  (``tentative_gate_deg`` for a tentative track), nearest first, one candidate per track. The
  gate is 2.5 sigma of a frame's measurement: a wider one let a track sit between two talkers
  30 deg apart and take both. A weaker peak (not the frame's strongest) pairs only within
  ``secondary_gate_deg``: while a talker is silent, the other talker's sidelobe 12-16 deg from
  its track dragged the track off (a false track on the tune split).
- Azimuth: a Kalman update on the circle. A weaker peak moves a track less (its measurement
  variance is ``secondary_variance_factor`` times larger): on the 20 cm triangle one talker's
  sidelobes fall near the other talker when they are about 120 deg apart, and would pull its
  track.
- Evidence: an observed track moves its evidence towards the candidate's value at rate
  ``w / tau_hit``, the value being 1 for the frame's strongest candidate and
  ``secondary_gain * strength`` for the others; an unobserved one decays at rate
  ``w / tau_miss`` (``tau_miss_tentative`` before confirmation). A tentative track gains only
  from frames where it is the strongest direction (of weight at least ``birth_min_weight``):
  an array's sidelobes and a talker's reflections are second peaks, often and at a steady
  offset, but rarely the first for long; a second talker is the first in the frames it
  dominates.
"""

from __future__ import annotations

from sslviz.engine.multi.params import MultiTrackerParams
from sslviz.engine.multi.track import Track


def associate(
    tracks: list[Track],
    cands: list[tuple[float, float, bool]],
    w: float,
    rates: tuple[float, float, float, float],
    now: int,
    p: MultiTrackerParams,
    close: bool = False,
) -> list[bool]:
    """Pair ``cands`` (azimuth deg, strength, counts as a strongest direction) with ``tracks``
    and update both kinds of track in place; ``rates`` are the frame's (hit rate, measurement
    variance, decay of a confirmed track, decay of a tentative one). Returns, per candidate,
    whether a track took it. ``close``: two confirmed tracks are near enough each other to
    share a candidate (see ``MultiTrackerParams.share_gate_deg``)."""
    hit_rate, r, decay, decay_tentative = rates
    n_tracks = len(tracks)
    gained = [False] * n_tracks  # tracks whose evidence a candidate updated
    taken = [False] * len(cands)
    if cands and tracks:
        gate = p.gate_deg
        pairs = []
        for ci, (a, _, _) in enumerate(cands):
            for ti, t in enumerate(tracks):
                d = abs((a - t.azimuth_deg + 180.0) % 360.0 - 180.0)
                if d <= gate:
                    pairs.append((d, ci, ti))
        share = p.share_gate_deg
        if close and share > 0.0 and pairs:
            pairs = _share(tracks, cands, pairs, share, taken, gained, now)
        if pairs:
            pairs.sort()
            seen = [False] * n_tracks  # tracks a candidate went to
            r2 = r * p.secondary_variance_factor
            tentative_gate, confirm_w = p.tentative_gate_deg, w >= p.birth_min_weight
            secondary_gate = p.secondary_gate_deg
            hold = p.tentative_hold
            own_history = p.velocity_from == "candidates"
            contention_gate = p.contention_gate_deg
            for d, ci, ti in pairs:
                if taken[ci] or seen[ti]:
                    continue
                t = tracks[ti]
                if d > tentative_gate and t.track_id < 0:
                    continue
                if d > secondary_gate and not cands[ci][2]:
                    continue
                if d > contention_gate and t.contending:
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
                elif hold:
                    gained[ti] = True
                t.last_seen = now
                t.hits += 1
                if t.history is not None and own_history:
                    t.remember(now, a, w)
                if t.probation and first:
                    t.probation -= 1
    for ti, t in enumerate(tracks):
        if not gained[ti]:
            t.evidence *= decay if t.track_id >= 0 else decay_tentative
    return taken


def _share(
    tracks: list[Track],
    cands: list[tuple[float, float, bool]],
    pairs: list[tuple[float, int, int]],
    share: float,
    taken: list[bool],
    gained: list[bool],
    now: int,
) -> list[tuple[float, int, int]]:
    """Candidates within ``share`` deg of two confirmed tracks are shared: marked taken, both
    tracks observed with their evidence held (``gained``), and out of ``pairs``, returned."""
    near: dict[int, list[int]] = {}
    for d, ci, ti in pairs:
        if d <= share and tracks[ti].track_id >= 0:
            near.setdefault(ci, []).append(ti)
    shared = {ci for ci, tis in near.items() if len(tis) > 1}
    if not shared:
        return pairs
    for ci in shared:
        taken[ci] = True
        for ti in near[ci]:
            tracks[ti].last_seen = now
            gained[ti] = True
    return [pair for pair in pairs if pair[1] not in shared]
