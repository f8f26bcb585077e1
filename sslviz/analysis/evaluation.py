"""Scoring estimates against ground truth, as the paper does: the share within +-15 degrees.

:func:`score` scores frames against a truth (replay's summary). For simulated rooms, where the
truth and the speech activity are known per sample, :func:`frame_truth` turns them into frame
values, :func:`score_frames` gives the errors on the speech frames, and :class:`GroupScore`
pools rooms and fits the lag of a moving source's estimate. A frame with no estimate (NaN)
counts as an error of 180 deg: a miss.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from sslviz.engine.localization import angular_error_deg

TOLERANCE_DEG = 15.0
# A truth as a function of time: ``time_s (F,) -> azimuth_deg (F,)``, NaN where unknown.
TruthFn = Callable[[np.ndarray], np.ndarray]
"""An estimate within this many degrees of the truth is a hit."""

SPEECH_SHARE = 0.5
"""A frame is scored when at least this share of its samples is speech (clean-source mask)."""

LAG_SEARCH_S = np.arange(-0.2, 0.5001, 0.002)
"""Shifts of the truth track tried by :meth:`GroupScore.lag_ms`, seconds (positive: late)."""


@dataclass(frozen=True)
class Score:
    n_frames: int  # frames scored (speech frames)
    accuracy: float  # share of scored frames within the tolerance; a frame with no estimate misses
    median_error_deg: float
    tolerance_deg: float = TOLERANCE_DEG  # the tolerance ``accuracy`` counts within

    def describe(self) -> str:
        if not self.n_frames:
            return "no speech frames to score"
        return (
            f"accuracy {100 * self.accuracy:.1f} % within +-{self.tolerance_deg:g} deg over "
            f"{self.n_frames} speech frames, median error {self.median_error_deg:.1f} deg"
        )


def score(
    azimuth_deg: np.ndarray,
    truth_deg: np.ndarray,
    scored: np.ndarray,
    tolerance_deg: float = TOLERANCE_DEG,
) -> Score:
    """Score ``(F,)`` estimates (NaN = none) against ``(F,)`` truth on the ``scored`` frames."""
    scored = np.asarray(scored, dtype=bool) & ~np.isnan(truth_deg)
    err = angular_error_deg(azimuth_deg[scored], truth_deg[scored])
    n = int(scored.sum())
    if n == 0:
        return Score(0, float("nan"), float("nan"), tolerance_deg)
    err = np.nan_to_num(err, nan=180.0)
    hits = err <= tolerance_deg
    return Score(n, float(hits.mean()), float(np.median(err)), tolerance_deg)


def frame_truth(
    truth_deg: np.ndarray,
    speech: np.ndarray,
    center_sample: np.ndarray,
    frame_samples: int = 512,
) -> tuple[np.ndarray, np.ndarray]:
    """``(truth_deg, speech)`` ``(F,)`` each, for frames centred at ``center_sample``.

    ``truth_deg`` and ``speech`` are ``(n_samples,)`` per-sample truth (deg) and clean-source
    speech activity. A frame is speech when at least :data:`SPEECH_SHARE` of its
    ``frame_samples`` samples are; its truth is the azimuth heard at its centre.
    """
    c = np.asarray(center_sample, dtype=np.int64)
    n = speech.shape[0]
    csum = np.concatenate([[0], np.cumsum(speech.astype(np.int64))])
    lo = np.clip(c - frame_samples // 2, 0, n)
    hi = np.clip(c + frame_samples // 2, 0, n)
    share = (csum[hi] - csum[lo]) / frame_samples
    truth = truth_deg[np.clip(c, 0, n - 1)]
    return truth, share >= SPEECH_SHARE


def score_frames(
    center_sample: np.ndarray,
    azimuth_deg: np.ndarray,
    truth_deg: np.ndarray,
    speech: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(errors on the speech frames, frame truth ``(F,)``, frame speech ``(F,)``) of one room.

    ``center_sample`` and ``azimuth_deg`` ``(F,)`` are the estimates (NaN = none, an error of
    180 deg); ``truth_deg`` and ``speech`` ``(n_samples,)`` as in :func:`frame_truth`.
    """
    truth, frame_speech = frame_truth(truth_deg, speech, center_sample)
    err = np.nan_to_num(angular_error_deg(azimuth_deg, truth), nan=180.0)
    return err[frame_speech], truth, frame_speech


def track_lag_ms(
    tracks: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
    fs: int = 16000,
    search_s: np.ndarray = LAG_SEARCH_S,
) -> float:
    """Shift of the truth track minimizing the squared error (clipped at 15 deg), ms.

    Each track is (estimates ``(F,)`` deg, frame centre samples ``(F,)``, per-sample truth
    ``(n_samples,)`` deg, frame speech ``(F,)`` bool); the cost is summed over the tracks.
    Positive: the estimate is late. NaN without tracks.
    """
    if not tracks:
        return float("nan")
    cost = np.zeros(search_s.size)
    for est, center, truth, speech in tracks:
        unwrapped = np.rad2deg(np.unwrap(np.deg2rad(truth)))
        n = np.arange(unwrapped.size)
        for s, shift in enumerate(search_s):
            shifted = np.interp(center[speech] - shift * fs, n, unwrapped)
            err = angular_error_deg(est[speech], shifted)
            err = np.minimum(np.nan_to_num(err, nan=180.0), TOLERANCE_DEG)
            cost[s] += np.sum(err * err)
    return float(1000 * search_s[np.argmin(cost)])


@dataclass
class GroupScore:
    """Pooled errors of one method over a group of rooms (+ what the lag estimate needs)."""

    errors: list[np.ndarray] = field(default_factory=list)
    # For moving sources: (estimate, centre sample, per-sample truth, frame speech) per room.
    tracks: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = field(
        default_factory=list
    )
    seconds: float = 0.0  # CPU time the method spent
    audio_s: float = 0.0  # audio it processed
    fs: int = 16000

    def add(
        self,
        center_sample: np.ndarray,
        azimuth_deg: np.ndarray,
        truth_deg: np.ndarray,
        speech: np.ndarray,
        moving: bool = False,
    ) -> None:
        """Score one room's ``(F,)`` estimates against its ``(n_samples,)`` truth and speech."""
        err, _, frame_speech = score_frames(center_sample, azimuth_deg, truth_deg, speech)
        self.errors.append(err)
        if moving:
            self.tracks.append((azimuth_deg, center_sample, truth_deg, frame_speech))

    def all_errors(self) -> np.ndarray:
        return np.concatenate(self.errors) if self.errors else np.zeros(0)

    @property
    def accuracy(self) -> float:
        e = self.all_errors()
        return float(np.mean(e <= TOLERANCE_DEG)) if e.size else float("nan")

    @property
    def median_error_deg(self) -> float:
        e = self.all_errors()
        return float(np.median(e)) if e.size else float("nan")

    def lag_ms(self) -> float:
        """:func:`track_lag_ms` of the moving rooms."""
        return track_lag_ms(self.tracks, self.fs)
