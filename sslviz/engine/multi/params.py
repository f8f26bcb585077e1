"""The multi-target tracker's knobs (:class:`MultiTrackerParams`); what each one does is told in
the modules that use it (:mod:`.association`, :mod:`.lifecycle`, :mod:`.tracker`)."""

from __future__ import annotations

import math
from dataclasses import dataclass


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
    # A weaker peak is paired with a track only within this (deg): beyond, it is more often a
    # sidelobe or a reflection of the other talker than this track's source. On the tune split a
    # silent talker's track was dragged 16 deg onto the other's sidelobe at 15 (a false track);
    # at 8-10 source A of alternate 30 deg 3 m lost 3-4 points.
    secondary_gate_deg: float = 12.0
    # A tentative track that takes a weaker peak holds its evidence (else it decays).
    tentative_hold: bool = False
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
    # ... but at ``far_confirm`` where it lies at least ``far_deg`` from every confirmed track
    # (inf: never; 0.3 = ``confirm``). Tune split: a second talker 120 deg away at 1-2 m
    # 80 -> 94 % covered, 60 deg 90 -> 95 % (it was started 0.2-3 s late), and no more false
    # tracks or switches for far_deg 40-100; at 30 a walker's track starts beside the other
    # talker and is lost at the crossing (2 more switches, 1 false track).
    far_confirm: float = 0.3
    far_deg: float = 50.0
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
    # A candidate at least this strong (relative to the frame's highest peak) counts as a
    # strongest direction: full evidence, and it may start a track. Above 1: only the highest
    # does. For candidates from the intensity map (:mod:`.intensity`), where a second talker's
    # peak stands steadily beside the first talker's and rarely above it.
    strong_strength: float = 2.0
    # Two confirmed tracks closing on each other (a talker walking past another): within
    # ``contention_deg`` of each other (0: never) each coasts at the velocity of a line fitted
    # to its last ``velocity_window_s`` worth of frames' measurements (that many measurements,
    # however far apart they came), fitted as they come within it and held until they part;
    # L(theta) has one peak for both when they are within ~30 deg, and a
    # track that takes no measurement would stop where it was last seen.
    contention_deg: float = 35.0
    velocity_window_s: float = 1.0
    velocity_min_points: int = 10
    # A track with fewer points when contention begins is fitted once it has them (else it
    # is frozen where it is until the pair parts).
    young_refit: bool = False
    # ... and spanning at least this (frames at 16 ms: 10 points over 0.15 s fitted 60 deg/s).
    velocity_min_span_s: float = 0.0
    # Each measurement weighs in the fit by its frame's weight w (in a phrase's quiet tail the
    # intensity map's peak lags a walker).
    velocity_weighted: bool = False
    # A seeded track the estimate moves (on probation) forgets its measurements: they were of
    # the wrong direction, and would give it a velocity towards it.
    reseed_clears_history: bool = False
    # A candidate within ``share_gate_deg`` of two confirmed tracks (0: never) is shared: it
    # moves neither (both coast), and both count as observed, their evidence held. Paired
    # one-to-one, the merged peak pulled one track onto the other source and left the other.
    share_gate_deg: float = 15.0
    # Two tracks in contention whose fitted velocities differ by this much (deg/s) are two
    # sources crossing, not one source with two tracks: they are not merged.
    cross_speed_deg_s: float = math.inf
    # Where a confirmed track's velocity measurements come from: "candidates" (the tracker's
    # own, the intensity map's peaks, which lag a walker: 5-7 deg/s fitted for its 20), or
    # "posterior" (the peaks of L(theta) read from the Bayes posteriors, given to
    # :meth:`MultiTracker.run` as ``velocity_deg``; used for the velocity only). A track keeps
    # the nearest within ``velocity_gate_deg`` that is no other confirmed track's within it.
    velocity_from: str = "candidates"
    velocity_gate_deg: float = 10.0
    # Only a track that took a candidate this frame gets one (a silent talker's track, near
    # the other's sidelobe, fed itself a velocity away from its talker).
    velocity_needs_hit: bool = True
    velocity_min_weight: float = 0.5  # frames weighed less give no velocity measurement
    # In contention, refit the velocity whenever such a measurement comes (they stop once
    # the two peaks merge; the intensity's merged peaks are not in them).
    contention_refit: bool = False
    # Every confirmed track moves at its velocity, refitted as measurements come, not only in
    # contention (a walker's track lagged out of its gate before it came within 35 deg).
    velocity_always: bool = False
    always_min_speed_deg_s: float = 0.0  # ... outside contention, only this fast or faster
    # In contention a track pairs only with candidates within this (deg; inf: the usual gates).
    contention_gate_deg: float = math.inf
