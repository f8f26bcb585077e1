"""Scoring estimates against ground truth, as the paper does: the share within +-15 degrees."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sslviz.engine.localization import angular_error_deg

TOLERANCE_DEG = 15.0


@dataclass(frozen=True)
class Score:
    n_frames: int  # frames scored (speech frames)
    accuracy: float  # share of scored frames within the tolerance; a frame with no estimate misses
    median_error_deg: float

    def describe(self) -> str:
        if not self.n_frames:
            return "no speech frames to score"
        return (
            f"accuracy {100 * self.accuracy:.1f} % within +-{TOLERANCE_DEG:g} deg over "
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
        return Score(0, float("nan"), float("nan"))
    hits = np.nan_to_num(err, nan=180.0) <= tolerance_deg
    return Score(n, float(hits.mean()), float(np.median(np.nan_to_num(err, nan=180.0))))
