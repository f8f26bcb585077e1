"""Localization on a pre-computed delay grid over 360 degrees (paper eq. 7)."""

from __future__ import annotations

import numpy as np
import scipy.sparse

from sslviz.engine.geometry import ArrayGeometry, angular_error_deg, wrap_deg

__all__ = ["GridLocalizer", "angular_error_deg", "wrap_deg"]

# Secondary peaks closer than this to the main peak belong to it.
CONFIDENCE_EXCLUSION_DEG = 30.0


INTERPOLATIONS: tuple[str, ...] = ("linear", "cubic")


def reading_weights(frac: np.ndarray, interpolation: str) -> tuple[np.ndarray, np.ndarray]:
    """Fractional positions ``frac`` in [0, 1) past a lag state -> (tap offsets ``(n_taps,)``
    from that state, weights ``(n_taps, *frac.shape)``).

    Linear: the two states around. Cubic: Lagrange through the four states around, exact for
    cubics. With half-lag states a 45 mm pair's whole delay range is a dozen states, and its
    correlation peak is smooth over them; a linear reading bends L(theta) towards the azimuths
    whose delays fall on a state (3 deg on the ReSpeaker in a room without reflections,
    measured; 0.5 deg with cubic or with eighth-lag states).
    """
    u = frac
    if interpolation == "linear":
        return np.array([0, 1]), np.stack([1.0 - u, u])
    coeffs = np.stack(
        [
            -u * (u - 1.0) * (u - 2.0) / 6.0,
            (u + 1.0) * (u - 1.0) * (u - 2.0) / 2.0,
            -(u + 1.0) * u * (u - 2.0) / 2.0,
            (u + 1.0) * u * (u - 1.0) / 6.0,
        ]
    )
    return np.array([-1, 0, 1, 2]), coeffs


class GridLocalizer:
    """L(theta) from a delay set or from whole posteriors, its argmax and a confidence.

    ``grid_delays_samples`` is ``(A, P)``: t_ij(theta) for each azimuth of ``azimuth_grid_deg``.
    """

    def __init__(
        self,
        geometry: ArrayGeometry,
        sample_rate_hz: float,
        speed_of_sound_m_s: float,
        azimuth_step_deg: float,
        source_distance_m: float | None,
        lags_samples: np.ndarray,
        interpolation: str = "linear",
        pair_weight_power: float = 0.0,
    ) -> None:
        """``interpolation``: how a pair's values at the lag states are read at t_p(theta),
        ``"linear"`` (between the two states around it) or ``"cubic"`` (Lagrange, the four).
        ``pair_weight_power``: :meth:`from_posteriors` weights pair p by its spacing to this
        power, the weights summing to 1 (0: the mean over pairs)."""
        if interpolation not in INTERPOLATIONS:
            raise ValueError(f"interpolation {interpolation!r}")
        n_az = int(round(360.0 / azimuth_step_deg))
        # (-180, 180], so the wrap matches the reported azimuths.
        self.azimuth_grid_deg = 180.0 - azimuth_step_deg * np.arange(n_az)[::-1]
        self.step_deg = azimuth_step_deg
        self.grid_delays_samples = geometry.delay_grid_samples(
            self.azimuth_grid_deg, sample_rate_hz, speed_of_sound_m_s, source_distance_m
        )
        step = lags_samples[1] - lags_samples[0]
        pos = (self.grid_delays_samples - lags_samples[0]) / step
        pos = np.clip(pos, 0, lags_samples.size - 1 - 1e-9)
        index = np.floor(pos).astype(np.int64)  # (A, P)
        weight = pos - index
        # Reading every posterior at t_p(theta) by interpolation is one sparse matrix
        # (P * D, A) with 2 P (linear) or 4 P (cubic) entries per azimuth, the same for every
        # frame.
        n_lags, n_pairs = lags_samples.size, geometry.n_pairs
        taps, coeffs = reading_weights(weight, interpolation)
        states = np.clip(index[None] + taps[:, None, None], 0, n_lags - 1)  # (n_taps, A, P)
        flat = np.arange(n_pairs)[None, None, :] * n_lags + states
        rows = flat.ravel()
        cols = np.tile(np.repeat(np.arange(n_az), n_pairs), taps.size)
        spacing = geometry.pair_spacing_m
        if pair_weight_power == 0.0 or np.allclose(spacing, spacing[0], rtol=1e-3, atol=0.0):
            # Spacings equal to 0.1 % (positions given to 5 digits): the plain mean, bit for bit.
            vals = coeffs.ravel() / n_pairs
        else:
            pair_w = spacing**pair_weight_power
            vals = (coeffs * (pair_w / pair_w.sum())[None, None, :]).ravel()
        self._read = scipy.sparse.csr_matrix(
            (vals, (rows, cols)), shape=(n_pairs * n_lags, n_az)
        ).T.tocsr()
        # One contiguous (A,) row per pair, for eq. 7's sum over pairs.
        self._grid_by_pair = np.ascontiguousarray(self.grid_delays_samples.T)  # (P, A)
        exclusion = int(round(CONFIDENCE_EXCLUSION_DEG / azimuth_step_deg))
        # (A, A) circulant: near[i, j] = row[(j - i) % A], row k within the exclusion of bin 0.
        # Built from windows of a doubled row: A * A bytes, not three (A, A) int64 temporaries
        # (a 0.1 deg grid would need 300 MB).
        k = np.arange(n_az)
        row = np.minimum(k, n_az - k) <= exclusion
        windows = np.lib.stride_tricks.sliding_window_view(np.concatenate([row, row]), n_az)
        self._near = np.ascontiguousarray(windows[n_az:0:-1])  # (A, A)
        # Squared-error floor of eq. 7: a set that matches the grid exactly gives a finite peak.
        self.epsilon = max(step, 0.25) ** 2

    def from_delays(self, delays_samples: np.ndarray) -> np.ndarray:
        """Eq. 7 for ``(F, P)`` delays: ``(F, A)`` of ``1 / sum_p (t_p(theta) - t_hat_p)^2``."""
        # Pair by pair over (F, A): contiguous passes, added in the order np.sum would use.
        total = None
        for p, grid in enumerate(self._grid_by_pair):
            err = grid[None, :] - delays_samples[:, p, None]
            err *= err
            total = err if total is None else np.add(total, err, out=total)
        total += self.epsilon
        return np.divide(1.0, total, out=total)

    def from_posteriors(self, posterior: np.ndarray) -> np.ndarray:
        """``(F, P, D)`` posteriors -> ``(F, A)``: mean over pairs of posterior at t_p(theta)
        (weighted by spacing ** ``pair_weight_power`` when the spacings differ).

        Each pair's posterior is read at the grid delay by interpolation, so the whole
        distribution votes, not only its argmax (an SRP-style sum, robust to one wrong pair).
        """
        flat = posterior.reshape(posterior.shape[0], posterior.shape[1] * posterior.shape[2])
        return np.asarray(self._read @ flat.T).T

    def peak(self, likelihood: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(F, A)`` L(theta) -> azimuth ``(F,)`` in (-180, 180] and confidence ``(F,)``.

        The azimuth is refined between grid points by a parabola through the peak and its two
        neighbours. Confidence is ``1 - L2 / L1``, L2 the highest other local peak farther than
        30 deg from the peak: 0 when two directions explain the delays equally (e.g. front and
        back), 1 when one direction stands alone.
        """
        n_frames, n_az = likelihood.shape
        rows = np.arange(n_frames)
        best = np.argmax(likelihood, axis=1)
        y0 = likelihood[rows, (best - 1) % n_az]
        y1 = likelihood[rows, best]
        y2 = likelihood[rows, (best + 1) % n_az]
        denom = y0 - 2.0 * y1 + y2
        with np.errstate(invalid="ignore", divide="ignore"):
            shift = np.where(denom < 0, 0.5 * (y0 - y2) / denom, 0.0)
        azimuth = self.azimuth_grid_deg[best] + np.clip(shift, -0.5, 0.5) * self.step_deg
        azimuth = wrap_deg(azimuth)
        # Local peaks on the circle: >= both neighbours (views into one wrapped copy, not rolls).
        wrapped = np.concatenate([likelihood[:, -1:], likelihood, likelihood[:, :1]], axis=1)
        not_peak = likelihood < wrapped[:, :-2]
        not_peak |= likelihood < wrapped[:, 2:]
        not_peak |= self._near[best]
        far = np.where(not_peak, -np.inf, likelihood)
        second = np.maximum(far.max(axis=1), 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            confidence = np.where(y1 > 0, 1.0 - second / y1, 0.0)
        return azimuth, np.clip(confidence, 0.0, 1.0)
