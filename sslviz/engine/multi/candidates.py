"""Candidate directions per frame: the peaks of L(theta), each taken with suppression around it.

Which L(theta): the one read from each pair's Bayes posterior over delay (as
``localize_from = "posterior"``), whatever the single-source path localizes from. Measured on
two-talker rooms (20 cm triangle, 1.5 m, RT60 0.3/0.6 s, seeds 500300-501202, frames where both
talk), share of frames where the two highest peaks hold each talker within 15 deg, mean over
rooms and the two talkers:

============  ======  ======  =======
L(theta) of   30 deg  60 deg  120 deg
============  ======  ======  =======
posterior     0.81    0.55    0.64
correlation   0.73    0.47    0.51
argmax set    (one source per frame: its second peak is the first one's flank)
============  ======  ======  =======

So the per-pair stages do keep more than one delay hypothesis, and need no more than they
already have: each pair's posterior is a whole distribution over the delay grid, and the motion
model carries a mode that was seen a few frames ago (the other talker's) into frames where the
other dominates the correlation. Only the argmax set (the paper's eq. 7 input) is single-valued,
so it is not used here. Masking each pair's posterior around the first peak's delays, instead of
masking L(theta) around the first peak, measured worse (0.49-0.54 at 60 and 120 deg): on three
pairs, a second direction shares a delay with the first on some pair more often than not.

Per frame one source dominates about half the frames even when both talk (speech is sparse);
the tracker (:mod:`sslviz.engine.multi.tracker`) carries the tracks across the others.
Shapes: F frames, A azimuths, C candidates.
"""

from __future__ import annotations

import numpy as np


class PeakPicker:
    """The ``n_candidates`` highest local peaks of ``(F, A)`` maps, ``exclusion_deg`` apart."""

    def __init__(
        self, azimuth_grid_deg: np.ndarray, step_deg: float, n_candidates: int, exclusion_deg: float
    ) -> None:
        self.azimuth_grid_deg = azimuth_grid_deg
        self.n_candidates = n_candidates
        n_az = azimuth_grid_deg.size
        k = np.arange(n_az)
        radius = int(round(exclusion_deg / step_deg))
        row = np.minimum(k, n_az - k) <= radius
        # (A, A) circulant: near[i] masks the bins within the exclusion of bin i.
        self._near = np.stack([np.roll(row, i) for i in range(n_az)])

    def pick(self, likelihood: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(F, A)`` L(theta) >= 0 -> ``(F, C)`` azimuths (deg) and strengths.

        The strength is the peak's height over the frame's highest (1 for the first; 0 for
        a slot with no local peak left, whose azimuth is then NaN).
        """
        n_frames, n_az = likelihood.shape
        rows = np.arange(n_frames)
        wrapped = np.concatenate([likelihood[:, -1:], likelihood, likelihood[:, :1]], axis=1)
        is_peak = (likelihood >= wrapped[:, :-2]) & (likelihood >= wrapped[:, 2:])
        remaining = np.where(is_peak, likelihood, -np.inf)
        top = likelihood.max(axis=1)
        azimuth = np.full((n_frames, self.n_candidates), np.nan)
        strength = np.zeros((n_frames, self.n_candidates))
        for c in range(self.n_candidates):
            best = np.argmax(remaining, axis=1)
            value = remaining[rows, best]
            ok = np.isfinite(value) & (top > 0)
            azimuth[:, c] = np.where(ok, self.azimuth_grid_deg[best], np.nan)
            with np.errstate(invalid="ignore", divide="ignore"):
                strength[:, c] = np.where(ok, value / np.where(top > 0, top, 1.0), 0.0)
            if c + 1 < self.n_candidates:
                remaining[self._near[best]] = -np.inf
        return azimuth, np.clip(strength, 0.0, 1.0)
