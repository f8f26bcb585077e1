"""Which mic<->channel assignment, and which array scale, explain the measured delays.

A delay set is explained by an assignment when some direction gives it: the residual of a
block is the RMS over its confident pairs of ``tau - s * t(theta)`` at the best azimuth on a
1-degree far-field grid (:meth:`ArrayGeometry.delay_grid_samples`), and an assignment's fit is
the median over blocks. Every permutation is tried for up to :data:`EXHAUSTIVE_MAX_MICS` mics
(720 for 6); beyond, a local search of pairwise swaps from the declared order.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from sslviz.engine.geometry import ArrayGeometry

AZIMUTH_GRID_DEG = np.arange(-179.0, 181.0, 1.0)
EXHAUSTIVE_MAX_MICS = 6
MIN_PAIRS_PER_BLOCK = 2  # one delay fits some direction of any array
MIN_BLOCKS = 6  # fewer blocks with enough pairs say nothing about the geometry
# Two arrays' pairwise distances that agree within this are the same shape (a symmetry).
SYMMETRY_TOLERANCE_M = 2e-3
CANDIDATES_KEPT = 24
# Orders scored in one batch of matrix products (memory: R x blocks x 360 directions).
PERMS_PER_PASS = 48

Perm = tuple[int, ...]


def pair_map(pairs: Sequence[tuple[int, int]], perm: Perm) -> tuple[np.ndarray, np.ndarray]:
    """Where mic pair p's delay is under ``perm`` (mic m on slot ``perm[m]``): ``(P,)`` index
    of the slot pair and ``(P,)`` sign (-1 when the slots come in the other order)."""
    index = {pair: k for k, pair in enumerate(pairs)}
    where, sign = [], []
    for i, j in pairs:
        a, b = perm[i], perm[j]
        where.append(index[(min(a, b), max(a, b))])
        sign.append(1.0 if a < b else -1.0)
    return np.array(where), np.array(sign)


def permuted(
    delays: np.ndarray, mask: np.ndarray, pairs: Sequence[tuple[int, int]], perm: Perm
) -> tuple[np.ndarray, np.ndarray]:
    """``(F, P)`` slot-pair delays and mask -> the mic-pair ones under ``perm``."""
    where, sign = pair_map(pairs, perm)
    return delays[:, where] * sign, mask[:, where]


def usable(mask: np.ndarray) -> np.ndarray:
    """``(F,)`` blocks with enough confident pairs to test a geometry."""
    return mask.sum(axis=1) >= MIN_PAIRS_PER_BLOCK


def block_fit(
    delays: np.ndarray, mask: np.ndarray, grid: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(F, P)`` delays (NaN-free where ``mask``), ``(A, P)`` grid -> ``(F,)`` RMS residual at
    the best azimuth, samples, and ``(F,)`` that azimuth's grid index."""
    m = mask.astype(np.float64)
    tau = np.where(mask, delays, 0.0)
    n = np.maximum(m.sum(axis=1), 1.0)
    sq = (m * tau**2).sum(axis=1)[:, None] - 2.0 * (m * tau) @ grid.T + m @ (grid**2).T
    best = np.argmin(sq, axis=1)
    residual = np.sqrt(np.maximum(sq[np.arange(sq.shape[0]), best], 0.0) / n)
    return residual, best


def fit_residual(delays: np.ndarray, mask: np.ndarray, grid: np.ndarray) -> float:
    """Median block residual, samples (inf when too few blocks are usable)."""
    keep = usable(mask)
    if keep.sum() < MIN_BLOCKS:
        return math.inf
    residual, _ = block_fit(delays[keep], mask[keep], grid)
    return float(np.median(residual))


def estimate_scale(delays: np.ndarray, mask: np.ndarray, grid: np.ndarray) -> float:
    """The scale s that best maps the grid onto the delays (1: as declared), the median over
    blocks of each block's least-squares scale at its best-matching direction (by angle, so
    the direction does not depend on the scale); NaN when too few blocks."""
    keep = usable(mask)
    if keep.sum() < MIN_BLOCKS:
        return math.nan
    m = mask[keep].astype(np.float64)
    tau = np.where(mask[keep], delays[keep], 0.0)
    dot = (m * tau) @ grid.T  # (F, A)
    gg = m @ (grid**2).T
    tt = (m * tau**2).sum(axis=1)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        cos2 = np.where(dot > 0, dot**2 / np.maximum(gg * tt, 1e-12), 0.0)
    best = np.argmax(cos2, axis=1)
    rows = np.arange(best.size)
    scale = dot[rows, best] / np.maximum(gg[rows, best], 1e-12)
    return float(np.median(scale))


def symmetries(geometry: ArrayGeometry) -> list[Perm]:
    """Permutations that keep every pairwise distance (rotations, mirror images): without a
    known direction they fit any recording exactly as well as the identity."""
    n = geometry.n_mics
    if n > EXHAUSTIVE_MAX_MICS + 2:
        return [tuple(range(n))]
    pos = geometry.positions_m
    dist = np.linalg.norm(pos[:, None] - pos[None, :], axis=2)
    found = []
    for perm in itertools.permutations(range(n)):
        idx = np.array(perm)
        if np.all(np.abs(dist[np.ix_(idx, idx)] - dist) <= SYMMETRY_TOLERANCE_M):
            found.append(perm)
    return found


def assignment_costs(
    delays: np.ndarray,
    mask: np.ndarray,
    pairs: Sequence[tuple[int, int]],
    grid: np.ndarray,
    n_mics: int,
) -> list[tuple[Perm, float]]:
    """``(perm, residual)`` of the permutations tried, best first."""
    identity = tuple(range(n_mics))
    keep = usable(mask)
    delays, mask = delays[keep], mask[keep]

    def cost(perm: Perm) -> float:
        d, m = permuted(delays, mask, pairs, perm)
        return fit_residual(d, m, grid)

    if n_mics <= EXHAUSTIVE_MAX_MICS:
        perms = list(itertools.permutations(range(n_mics)))
        costs = list(zip(perms, _all_residuals(delays, mask, pairs, grid, perms), strict=True))
    else:
        costs = _swap_search(identity, cost)
    # (rounded: orders that fit alike, an array's symmetries, stay in permutation order
    # whatever the last bits of the batched products)
    costs.sort(key=lambda item: round(item[1], 9))
    return costs


def _all_residuals(
    delays: np.ndarray,
    mask: np.ndarray,
    pairs: Sequence[tuple[int, int]],
    grid: np.ndarray,
    perms: Sequence[Perm],
) -> list[float]:
    """:func:`fit_residual` of every one of ``perms`` (mic-pair delays and mask permuted),
    from one pass: a permutation moves the pairs' columns and flips signs, which does not
    change which blocks are usable."""
    if usable(mask).sum() < MIN_BLOCKS:
        return [math.inf] * len(perms)
    keep = usable(mask)
    delays, mask = delays[keep], mask[keep]
    grid_t, grid_sq = grid.T, (grid**2).T
    # Every confident delay's square counts once whatever the order (a permutation moves
    # columns and flips signs): the per-block sum is shared.
    tt = (np.where(mask, delays, 0.0) ** 2).sum(axis=1)[None, :, None]
    n = np.maximum(mask.sum(axis=1), 1.0)[None, :]
    out: list[float] = []
    for lo in range(0, len(perms), PERMS_PER_PASS):
        maps = [pair_map(pairs, perm) for perm in perms[lo : lo + PERMS_PER_PASS]]
        where = np.stack([w for w, _ in maps])  # (R, P)
        sign = np.stack([s for _, s in maps])
        confident = mask[:, where].transpose(1, 0, 2)  # (R, F, P)
        m = confident.astype(np.float64)
        tau = np.where(confident, delays[:, where].transpose(1, 0, 2) * sign[:, None, :], 0.0)
        sq = tt - 2.0 * (tau @ grid_t) + m @ grid_sq  # (R, F, A)
        least = sq.min(axis=2)
        out.extend(np.median(np.sqrt(np.maximum(least, 0.0) / n), axis=1).tolist())
    return out


def _swap_search(start: Perm, cost: object) -> list[tuple[Perm, float]]:
    """Hill climbing over pairwise swaps: O(n^2) fits a step, a few steps."""
    assert callable(cost)
    seen: dict[Perm, float] = {start: cost(start)}
    current = start
    while True:
        best, best_cost = current, seen[current]
        for a, b in itertools.combinations(range(len(current)), 2):
            trial = list(current)
            trial[a], trial[b] = trial[b], trial[a]
            perm = tuple(trial)
            if perm not in seen:
                seen[perm] = cost(perm)
            if seen[perm] < best_cost:
                best, best_cost = perm, seen[perm]
        if best == current:
            return list(seen.items())
        current = best


def isometry(geometry: ArrayGeometry, perm: Perm) -> tuple[float, bool]:
    """The in-plane rotation (deg) and mirror that map the array onto itself under ``perm``
    (mic m takes the place of mic ``perm[m]``): positions[perm] = R positions."""
    pos = geometry.positions_m - geometry.centroid_m
    src, dst = pos[:, :2], pos[np.array(perm), :2]
    best = (0.0, False, math.inf)
    for mirror in (False, True):
        s = src * np.array([1.0, -1.0]) if mirror else src
        # 2-D Procrustes: the angle of sum(s x d) and sum(s . d).
        cross = float(np.sum(s[:, 0] * dst[:, 1] - s[:, 1] * dst[:, 0]))
        dot = float(np.sum(s[:, 0] * dst[:, 0] + s[:, 1] * dst[:, 1]))
        angle = math.atan2(cross, dot)
        rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
        err = float(np.abs(s @ rot.T - dst).max())
        if err < best[2]:
            best = (math.degrees(angle), mirror, err)
    return best[0], best[1]
