"""Candidate directions per frame: the peaks of L(theta), each taken with suppression around it.

Which L(theta) (``CANDIDATE_MAPS`` in :mod:`sslviz.engine.multi`; the default is marked): read
from each pair's Bayes posterior over delay (``posterior``, before this module's defaults
changed), or from each pair's *intensity*, a short recursive mean of its frame likelihoods
(``intensity``, the default; :mod:`.intensity` gives why the posterior loses the quieter
talker, and ghosts of two talkers 120 deg apart). Whatever the single-source path localizes
from. The tracker alone on bench_multi's tune rooms (``benchmarks/multi_tracker_sweep.py``;
the 48 multi-source rooms pooled: share of the sources' active frames with a track, false
tracks and id switches per minute; then the 24 single-talker rooms' false tracks per minute):

==========================================  ========  =====  ========  ======
candidates from                             tracked   false  switches  single
==========================================  ========  =====  ========  ======
posterior (before)                          91.0 %    1.25   2.30      0.00
intensity, decay 0.95 a frame               86.4 %    0.21   0.42      0.00
intensity, decay 0.9                        89.6 %    0.84   1.46      0.00
intensity, decay 0.8                        92.9 %    0.84   1.67      0.50
**intensity, decay 0.7**                    93.5 %    0.63   1.67      0.50
intensity, decay 0.5                        93.0 %    0.63   1.88      0.00
hybrid: first from posterior (0.95)         89.4 %    1.67   1.67      0.00
union: posterior's + intensity's (0.95)     91.7 %    1.25   2.30      0.00
checked: union, ghost test at 0.7 (0.95)    90.1 %    1.04   1.88      0.00
==========================================  ========  =====  ========  ======

A slow mean (0.95) holds every talker but keeps the louder one the highest peak, and tracks
start only on the highest: fewer false tracks and switches, and the walker or a second
talker at 60 deg, 3 m, seldom gets a track (16 and 57 %). A short one (0.7: about 3 frames)
still does not collapse on one talker as the product does, and lets the second talker be
the highest in the frames it dominates. With it every room group of the tune split is
covered as well or better than from the posterior, except the walker (B: 64.7 -> 54.4 %); the
second talker at 120 deg 75.5 -> 81.2 % (1-2 m) and 62.3 -> 88.4 % (3 m). Letting steady
second peaks start tracks too (``strong_strength`` 0.7-0.9) made more false tracks (1.3-8.2
a minute).

Masking each pair's posterior around the first peak's delays, instead of masking L(theta)
around the first peak, measured worse (on the previous engine, seeds 500300-501202): on three
pairs, a second direction shares a delay with the first on some pair more often than not.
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

    def pick(
        self,
        likelihood: np.ndarray,
        lead: np.ndarray | None = None,
        exclude_deg: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(F, A)`` L(theta) >= 0 -> ``(F, C)`` azimuths (deg) and strengths.

        The strength is the peak's height over the frame's highest (1 for the first; 0 for
        a slot with no local peak left, whose azimuth is then NaN). With ``lead`` (another
        ``(F, A)`` map), the first candidate is ``lead``'s highest peak instead (strength 1),
        and the others are ``likelihood``'s peaks outside its suppression. ``exclude_deg``
        ``(F, X)``: grid azimuths (NaN: none) whose surroundings no candidate may take.
        """
        n_frames, n_az = likelihood.shape
        rows = np.arange(n_frames)
        wrapped = np.concatenate([likelihood[:, -1:], likelihood, likelihood[:, :1]], axis=1)
        is_peak = (likelihood >= wrapped[:, :-2]) & (likelihood >= wrapped[:, 2:])
        remaining = np.where(is_peak, likelihood, -np.inf)
        top = likelihood.max(axis=1)
        azimuth = np.full((n_frames, self.n_candidates), np.nan)
        strength = np.zeros((n_frames, self.n_candidates))
        first = 0
        if lead is not None:
            best = np.argmax(lead, axis=1)
            ok = lead[rows, best] > 0
            azimuth[:, 0] = np.where(ok, self.azimuth_grid_deg[best], np.nan)
            strength[:, 0] = ok
            remaining[self._near[best] & ok[:, None]] = -np.inf
            first = 1
        if exclude_deg is not None:
            # Bins of the grid azimuths given (NaN: none), each suppressed with its surroundings.
            grid0, step = (
                self.azimuth_grid_deg[0],
                self.azimuth_grid_deg[1] - self.azimuth_grid_deg[0],
            )
            for column in np.asarray(exclude_deg).T:
                has = ~np.isnan(column)
                index = np.rint((np.where(has, column, grid0) - grid0) / step).astype(np.int64)
                remaining[self._near[index % n_az] & has[:, None]] = -np.inf
        for c in range(first, self.n_candidates):
            best = np.argmax(remaining, axis=1)
            value = remaining[rows, best]
            ok = np.isfinite(value) & (top > 0)
            azimuth[:, c] = np.where(ok, self.azimuth_grid_deg[best], np.nan)
            with np.errstate(invalid="ignore", divide="ignore"):
                strength[:, c] = np.where(ok, value / np.where(top > 0, top, 1.0), 0.0)
            if c + 1 < self.n_candidates:
                remaining[self._near[best]] = -np.inf
        return azimuth, np.clip(strength, 0.0, 1.0)


# The highest strength of a candidate that must not count as the frame's strongest direction.
SECONDARY_STRENGTH = 0.99


def compose(
    mode: str,
    picker: PeakPicker,
    post_map: np.ndarray,
    spread_map: np.ndarray | None,
    check_share: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``(F, C)`` candidates from the posterior's ``(F, A)`` L(theta) and the intensity's
    (``spread_map``; None for ``mode = "posterior"``); see ``CANDIDATE_MAPS`` in the package.
    ``check_share``: in ``"checked"``, the posterior's highest peak counts as the strongest
    direction only where the intensity map reaches that share of its highest value."""
    if mode == "posterior" or spread_map is None:
        return picker.pick(post_map)
    if mode == "intensity":
        return picker.pick(spread_map)
    if mode == "hybrid":
        return picker.pick(spread_map, lead=post_map)
    azimuth, strength = picker.pick(post_map)
    extra_az, extra_st = picker.pick(spread_map, exclude_deg=azimuth)
    # The intensity's peaks feed tracks, but never as the strongest direction.
    extra_st = np.minimum(extra_st, SECONDARY_STRENGTH)
    azimuth, strength = np.hstack([azimuth, extra_az]), np.hstack([strength, extra_st])
    if mode == "checked":
        grid = picker.azimuth_grid_deg
        first = azimuth[:, 0]
        has = ~np.isnan(first)
        index = np.rint((np.where(has, first, grid[0]) - grid[0]) / (grid[1] - grid[0]))
        index = index.astype(np.int64) % grid.size
        there = spread_map[np.arange(len(first)), index]
        top = spread_map.max(axis=1)
        weak = has & (there < check_share * top)
        # A ghost of L(theta) (see intensity.py) is not the strongest: demoted to a last slot.
        demoted_az = np.where(weak, first, np.nan)
        azimuth = np.hstack([azimuth, demoted_az[:, None]])
        strength = np.hstack([strength, np.where(weak, SECONDARY_STRENGTH, 0.0)[:, None]])
        azimuth[weak, 0] = np.nan
        strength[weak, 0] = 0.0
    return azimuth, strength
