"""Scoring several tracks against several sources: detection per source, false tracks, id switches.

Inputs are per frame: ``track_azimuth_deg`` ``(F, K)`` (NaN for an empty slot) and optionally
``track_id`` ``(F, K)`` (-1 empty; without ids, a slot is its own track); per source, truth
``(S, F)`` deg and activity ``(S, F)`` bool (:func:`frame_sources` makes them from per-sample
truth, as :func:`sslviz.analysis.evaluation.frame_truth` does for one source).

Definitions (one frame lasts ``frame_s``):

- **Assignment**: in each frame, the sources active in it are matched one to one with the
  tracks present, greedily by the smallest angular error, a pair only within
  :data:`~sslviz.analysis.evaluation.TOLERANCE_DEG` (+-15 deg). One track cannot hit two sources.
- **Detection** of a source: the share of its active frames in which a track is assigned to it.
- **Present**: a source is present from its first active frame until :data:`HOLD_S` after its
  latest active frame (a talker pausing between turns is still there).
- **False track**: a run of at least :data:`FALSE_MIN_S` consecutive frames in which one track
  (one id) is present, is assigned to no source, and lies within +-15 deg of no present source.
  Each such run counts once (a track that wanders off twice counts twice).
- **Unmatched share**: of all (frame, track) reports, the share that is assigned to no source
  and lies within +-15 deg of no present source (the false-track test frame by frame, without
  the run length; it also counts a per-frame method's scattered directions).
- **Id switch**: for each source, over its frames with an assigned track, each change of the
  assigned id from the one assigned before (gaps in between do not reset it). Not defined
  without ids.

Rates are per minute of the scored audio (``F * frame_s``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from sslviz.analysis.evaluation import TOLERANCE_DEG, frame_truth
from sslviz.engine.localization import angular_error_deg

HOLD_S = 3.0
"""A source counts as present this long after its activity ends, seconds."""

FALSE_MIN_S = 0.5
"""Shortest run of unexplained frames that counts as a false track, seconds."""


def frame_sources(
    truth_deg: np.ndarray, active: np.ndarray, center_sample: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(truth (S, F), active (S, F))`` from per-sample ``(S, n)`` truth and activity, for
    frames centred at ``center_sample`` ``(F,)`` (each source as :func:`frame_truth`)."""
    pairs = [frame_truth(t, a, center_sample) for t, a in zip(truth_deg, active, strict=True)]
    return np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])


def assign(track_azimuth_deg: np.ndarray, truth_deg: np.ndarray, active: np.ndarray) -> np.ndarray:
    """``(F, S)`` int: the slot assigned to each active source in each frame, -1 for none.

    Shapes: ``track_azimuth_deg`` ``(F, K)``, ``truth_deg`` and ``active`` ``(S, F)``.
    """
    n_frames = track_azimuth_deg.shape[0]
    n_src = truth_deg.shape[0]
    out = np.full((n_frames, n_src), -1, dtype=np.int64)
    # err[f, s, k], NaN (no track) as infinite
    err = angular_error_deg(track_azimuth_deg[:, None, :], truth_deg.T[:, :, None])
    err = np.where(np.isnan(err), np.inf, err)
    err[~active.T] = np.inf
    err[err > TOLERANCE_DEG] = np.inf
    for f in np.flatnonzero(np.isfinite(err).any(axis=(1, 2))):
        e = err[f].copy()
        while True:
            s, k = np.unravel_index(int(np.argmin(e)), e.shape)
            if not np.isfinite(e[s, k]):
                break
            out[f, s] = k
            e[s, :] = np.inf
            e[:, k] = np.inf
    return out


def present(active: np.ndarray, frame_s: float, hold_s: float = HOLD_S) -> np.ndarray:
    """``(S, F)`` bool: from each source's first active frame to ``hold_s`` after its latest."""
    n_frames = active.shape[1]
    idx = np.arange(n_frames)
    last = np.where(active, idx, -1)
    last = np.maximum.accumulate(last, axis=1)
    return (last >= 0) & ((idx - last) * frame_s <= hold_s)


@dataclass
class MultiScore:
    """Scores of one method on one or more rooms (pooled by :meth:`add`).

    ``hits``/``frames``: per source label, assigned frames and active frames;
    ``false_tracks`` and ``id_switches`` counts (``id_switches`` None without ids);
    ``duration_s`` the audio scored; ``reports``/``unmatched``: (frame, track) reports, and
    those near no present source.
    """

    hits: dict[str, int] = field(default_factory=dict)
    frames: dict[str, int] = field(default_factory=dict)
    false_tracks: int = 0
    id_switches: int | None = 0
    duration_s: float = 0.0
    reports: int = 0
    unmatched: int = 0

    def add(self, other: MultiScore) -> None:
        for key, n in other.frames.items():
            self.frames[key] = self.frames.get(key, 0) + n
            self.hits[key] = self.hits.get(key, 0) + other.hits.get(key, 0)
        self.false_tracks += other.false_tracks
        if self.id_switches is None or other.id_switches is None:
            self.id_switches = None
        else:
            self.id_switches += other.id_switches
        self.duration_s += other.duration_s
        self.reports += other.reports
        self.unmatched += other.unmatched

    def detection(self, label: str) -> float:
        """Share of ``label``'s active frames with a track assigned to it (NaN if none)."""
        n = self.frames.get(label, 0)
        return self.hits.get(label, 0) / n if n else float("nan")

    def detection_of(self, labels: Sequence[str]) -> float:
        """Detection pooled over the sources ``labels``."""
        n = sum(self.frames.get(key, 0) for key in labels)
        return sum(self.hits.get(key, 0) for key in labels) / n if n else float("nan")

    @property
    def unmatched_share(self) -> float:
        """Share of (frame, track) reports near no present source (NaN without reports)."""
        return self.unmatched / self.reports if self.reports else float("nan")

    @property
    def false_per_min(self) -> float:
        return 60.0 * self.false_tracks / self.duration_s if self.duration_s else float("nan")

    @property
    def switches_per_min(self) -> float | None:
        if self.id_switches is None:
            return None
        return 60.0 * self.id_switches / self.duration_s if self.duration_s else float("nan")


def false_track_starts(
    ids: np.ndarray, unexplained: np.ndarray, min_frames: int
) -> list[tuple[int, int]]:
    """``(frame, slot)`` where a run of ``min_frames`` frames in which one id is unexplained
    completes: one per false track. ``(F, K)`` inputs."""
    starts: list[tuple[int, int]] = []
    run: dict[int, int] = {}
    for f in range(ids.shape[0]):
        now: dict[int, int] = {}
        for k in range(ids.shape[1]):
            tid = int(ids[f, k])
            if tid >= 0 and unexplained[f, k]:
                now[tid] = run.get(tid, 0) + 1
                if now[tid] == min_frames:
                    starts.append((f, k))
        run = now
    return starts


def explained(
    az: np.ndarray,
    slot: np.ndarray,
    truth: np.ndarray,
    active: np.ndarray,
    frame_s: float,
    hold_s: float = HOLD_S,
) -> tuple[np.ndarray, np.ndarray]:
    """``(assigned, unexplained)``, each ``(F, K)`` bool: the reports of ``az`` ``(F, K)``
    assigned to a source (``slot`` from :func:`assign`), and those assigned to none and within
    +-15 deg of no present source; ``truth`` and ``active`` ``(S, F)``."""
    assigned = np.zeros(az.shape, dtype=bool)
    f_idx, s_idx = np.nonzero(slot >= 0)
    assigned[f_idx, slot[f_idx, s_idx]] = True
    near = angular_error_deg(az[:, None, :], truth.T[:, :, None]) <= TOLERANCE_DEG  # (F, S, K)
    near &= present(active, frame_s, hold_s).T[:, :, None]
    return assigned, ~np.isnan(az) & ~assigned & ~near.any(axis=1)


def score_tracks(
    track_azimuth_deg: np.ndarray,
    truth_deg: np.ndarray,
    active: np.ndarray,
    frame_s: float,
    labels: Sequence[str],
    track_id: np.ndarray | None = None,
    hold_s: float = HOLD_S,
    false_min_s: float = FALSE_MIN_S,
) -> MultiScore:
    """Score ``(F, K)`` tracks against ``(S, F)`` truth and activity (see the module docstring).

    ``labels`` names the S sources; ``track_id`` ``(F, K)`` (None: each slot is a track, and
    id switches are not counted).
    """
    az = np.asarray(track_azimuth_deg, dtype=np.float64)
    if az.ndim == 1:
        az = az[:, None]
    truth = np.asarray(truth_deg, dtype=np.float64)
    act = np.asarray(active, dtype=bool)
    if truth.shape != act.shape or truth.shape[1] != az.shape[0] or len(labels) != truth.shape[0]:
        raise ValueError(
            f"score_tracks: tracks {az.shape}, truth {truth.shape}, active {act.shape} and "
            f"{len(labels)} labels do not agree"
        )
    has = ~np.isnan(az)
    if track_id is None:
        ids = np.where(has, np.arange(az.shape[1])[None, :], -1)
    else:
        ids = np.where(has, np.asarray(track_id, dtype=np.int64), -1)
    slot = assign(az, truth, act)
    score = MultiScore(duration_s=az.shape[0] * frame_s)
    for s, label in enumerate(labels):
        score.frames[label] = int(act[s].sum())
        score.hits[label] = int((slot[:, s] >= 0).sum())

    _, unexplained = explained(az, slot, truth, act, frame_s, hold_s)
    score.reports = int(has.sum())
    score.unmatched = int(unexplained.sum())
    min_frames = max(int(round(false_min_s / frame_s)), 1)
    score.false_tracks = len(false_track_starts(ids, unexplained, min_frames))

    if track_id is None:
        score.id_switches = None
    else:
        switches = 0
        for s in range(truth.shape[0]):
            frames = np.flatnonzero(slot[:, s] >= 0)
            seq = ids[frames, slot[frames, s]]
            switches += int(np.count_nonzero(np.diff(seq)))
        score.id_switches = switches
    return score
