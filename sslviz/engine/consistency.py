"""Post-filter: reject delay sets that no source direction can produce (the paper's "6 regions").

The paper's 3-mic triangle accepts a set when it lies in one of 6 regions of delay space. For any
geometry, a far-field source in direction ``u`` (unit vector) gives ``t = A u`` with
``A[p] = (p_j - p_i) fs / c`` for pair p = (i, j). Two checks follow:

- closure: on every mic triangle (i, j, k), ``t_ij + t_jk - t_ik = 0``;
- grid: the set must lie within ``grid_tolerance`` of ``{A u : |u| <= 1}``, the delays that some
  direction (any elevation) produces. The distance is a small trust-region least-squares problem.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.result import PostFilterReason

# Newton steps for the distance to the producible set: a relative step below NEWTON_RTOL is
# converged: 6 steps for a triangle, 11 for one 0.3 mm off a line (the cap is far above).
NEWTON_RTOL = 1e-13
NEWTON_MAX_STEPS = 60


@dataclass(frozen=True)
class ConsistencyCheck:
    """Per-frame outcome of :meth:`ConsistencyFilter.check`, each array with F rows."""

    accepted: np.ndarray  # (F,) bool
    reason: np.ndarray  # (F,) uint8 PostFilterReason codes
    pair_rejected: np.ndarray  # (F, P) bool
    closure_residual_samples: np.ndarray  # (F,)
    grid_residual_samples: np.ndarray  # (F,)


class ConsistencyFilter:
    def __init__(
        self,
        geometry: ArrayGeometry,
        sample_rate_hz: float,
        speed_of_sound_m_s: float,
        closure_tolerance_samples: float,
        grid_tolerance_samples: float,
    ) -> None:
        pair_index = {pair: p for p, pair in enumerate(geometry.pairs)}
        self.triangles = np.array(
            [
                (pair_index[(i, j)], pair_index[(j, k)], pair_index[(i, k)])
                for i, j, k in itertools.combinations(range(geometry.n_mics), 3)
            ],
            dtype=np.int64,
        ).reshape(-1, 3)
        i, j = np.array(geometry.pairs).T
        a = (geometry.positions_m[j] - geometry.positions_m[i]) * sample_rate_hz
        a /= speed_of_sound_m_s
        u, s, vt = np.linalg.svd(a, full_matrices=False)
        keep = s > 1e-9 * s.max()
        self._u = u[:, keep]  # (P, r)
        self._s = s[keep]  # (r,)
        self.closure_tolerance = closure_tolerance_samples
        self.grid_tolerance = grid_tolerance_samples

    def closure_residuals(self, delays: np.ndarray) -> np.ndarray:
        """``(F, n_triangles)`` of |t_ij + t_jk - t_ik| for ``(F, P)`` delays."""
        t = self.triangles
        return np.abs(delays[:, t[:, 0]] + delays[:, t[:, 1]] - delays[:, t[:, 2]])

    def nearest_producible(self, delays: np.ndarray) -> np.ndarray:
        """``(F, P)``: the point of ``{A u : |u| <= 1}`` nearest to each delay set."""
        # Broadcast sums, not BLAS: a matmul's rounding depends on the batch size, and results
        # must not depend on how the stream was split.
        b = np.sum(delays[:, :, None] * self._u[None], axis=1)  # (F, r) coords in range(A)
        s = self._s
        c = b / s
        outside = np.sum(c * c, axis=1) > 1.0
        if np.any(outside):
            c[outside] = self._to_unit_ball(b[outside])
        return np.sum((c * s)[:, None, :] * self._u[None], axis=2)

    def _to_unit_ball(self, b: np.ndarray) -> np.ndarray:
        """``(n, r)`` -> ``(n, r)``: c minimizing ``|S c - b|`` subject to ``|c| = 1``.

        ``c = s b / (s^2 + lam)`` with ``lam > 0`` the root of ``phi(lam) = 1 - 1 / |c(lam)|``
        (the More-Sorensen form of the trust-region equation): Newton's method started left of
        the root climbs to it monotonically (quadratically near it). Each row
        stops on its own, so a row's result never depends on the others in its batch.
        """
        s = self._s
        s2 = s * s
        sb2 = s2 * b * b
        # A lower bound of the root: |c| >= s_min |b| / (s_max^2 + lam).
        lam = np.maximum(s.min() * np.linalg.norm(b, axis=1) - s2.max(), 0.0)
        done = np.zeros(b.shape[0], dtype=bool)
        for _ in range(NEWTON_MAX_STEPS):
            d = s2 + lam[:, None]
            w = sb2 / (d * d)
            n2 = np.sum(w, axis=1)
            n = np.sqrt(n2)
            step = np.where(done, 0.0, n2 * (n - 1.0) / np.sum(w / d, axis=1))
            lam = lam + np.maximum(step, 0.0)
            done |= step <= NEWTON_RTOL * lam
            if done.all():
                break
        return s * b / (s2 + lam[:, None])

    def check(self, delays: np.ndarray) -> ConsistencyCheck:
        """Check ``(F, P)`` delay sets, samples."""
        n_frames, n_pairs = delays.shape
        pair_rejected = np.zeros((n_frames, n_pairs), dtype=bool)
        if self.triangles.size:
            tri_res = self.closure_residuals(delays)
            closure = tri_res.max(axis=1)
            bad_tri = tri_res > self.closure_tolerance
            for t in range(self.triangles.shape[0]):
                pair_rejected[:, self.triangles[t]] |= bad_tri[:, t : t + 1]
        else:
            closure = np.zeros(n_frames)
        closure_bad = closure > self.closure_tolerance
        misfit = delays - self.nearest_producible(delays)
        grid = np.sqrt(np.mean(misfit * misfit, axis=1))
        grid_bad = (grid > self.grid_tolerance) & ~closure_bad
        pair_rejected |= grid_bad[:, None] & (np.abs(misfit) > self.grid_tolerance)
        # Blame at least the worst pair when the RMS fails but no single pair exceeds it.
        worst = np.argmax(np.abs(misfit), axis=1)
        pair_rejected[np.arange(n_frames), worst] |= grid_bad
        reason = np.full(n_frames, PostFilterReason.ACCEPTED, dtype=np.uint8)
        reason[closure_bad] = PostFilterReason.REJECT_CLOSURE
        reason[grid_bad] = PostFilterReason.REJECT_GRID
        return ConsistencyCheck(
            accepted=~(closure_bad | grid_bad),
            reason=reason,
            pair_rejected=pair_rejected,
            closure_residual_samples=closure,
            grid_residual_samples=grid,
        )
