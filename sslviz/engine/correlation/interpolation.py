"""Lag states from inverse FFT rows: read at whole lags, interpolated onto a finer grid.

With ``lag_step_samples = 1/R`` the states are R times finer than the samples. Each is a
windowed-sinc interpolation of the whole lags around it (half-length :data:`INTERP_TAPS`,
Kaiser taper). States ``d = R * m + r`` share phase r's kernel, shifted by m whole lags: one
strided product per tap and phase instead of a dense (whole lags x states) matrix product.
"""

from __future__ import annotations

import numpy as np

from sslviz.engine.correlation.plan import LagGrid, strided

# Half-length of the windowed-sinc kernel that interpolates fractional lags, in whole lags.
INTERP_TAPS = 8
# Fine states per block of the interpolation: each block needs only the whole lags its kernels
# reach, so blocks skip most of the dense matrix's zeros; more blocks cost more calls.
INTERP_BLOCKS = 8

# (d0, d1, n0, n1, weights[n0:n1, d0:d1]): states d0:d1 need only the whole lags n0:n1.
Block = tuple[int, int, int, int, np.ndarray]
# (first whole lag, states, taps) of one phase.
Phase = tuple[int, int, np.ndarray]


def interpolation_weights(lags_samples: np.ndarray, whole: np.ndarray) -> np.ndarray:
    """``(2H + 1, D)`` windowed-sinc weights from the whole lags to each state."""
    x = lags_samples[None, :] - whole[:, None]  # (2H + 1, D)
    taper = np.interp(
        x, np.arange(-INTERP_TAPS, INTERP_TAPS + 1), np.kaiser(2 * INTERP_TAPS + 1, 8.0)
    )
    return np.sinc(x) * taper * (np.abs(x) < INTERP_TAPS)


def split_blocks(weights: np.ndarray) -> tuple[Block, ...]:
    """``(2H + 1, D)`` weights -> ``(d0, d1, n0, n1, weights[n0:n1, d0:d1])`` blocks.

    ``n0:n1`` spans the whole lags with a nonzero weight for any state in ``d0:d1``.
    """
    n_states = weights.shape[1]
    edges = np.linspace(0, n_states, min(INTERP_BLOCKS, n_states) + 1).round().astype(int)
    blocks = []
    for d0, d1 in zip(edges[:-1], edges[1:], strict=True):
        used = np.flatnonzero(np.any(weights[:, d0:d1] != 0, axis=1))
        n0, n1 = (int(used[0]), int(used[-1]) + 1) if used.size else (0, 0)
        blocks.append((int(d0), int(d1), n0, n1, np.ascontiguousarray(weights[n0:n1, d0:d1])))
    return tuple(blocks)


def split_polyphase(weights: np.ndarray, upsample: int) -> tuple[Phase, ...] | None:
    """``(2H + 1, D)`` weights -> per phase r ``(first whole lag, states, taps)``, or None.

    State ``d = upsample * m + r`` is lag ``m`` whole lags after state r: its kernel is
    phase r's taps, starting ``m`` whole lags later. None if the weights are not exactly
    that (then the blocks of :func:`split_blocks` are used).
    """
    n_whole, n_states = weights.shape
    spans = [np.flatnonzero(weights[:, d]) for d in range(n_states)]
    if any(not span.size for span in spans):
        return None
    n_taps = max(int(span[-1] - span[0]) + 1 for span in spans)
    phases = []
    for r in range(min(upsample, n_states)):
        first = int(spans[r][0])
        n_m = len(range(r, n_states, upsample))
        if first + n_m - 1 + n_taps > n_whole:
            return None
        taps = weights[first : first + n_taps, r].copy()
        for m in range(n_m):
            column = np.zeros(n_whole)
            column[first + m : first + m + n_taps] = taps
            if not np.array_equal(column, weights[:, r + upsample * m]):
                return None
        phases.append((first, n_m, taps))
    return tuple(phases)


class LagReadout:
    """``(rows, nfft)`` inverse FFTs -> ``(rows, D)`` correlation at the lag states."""

    def __init__(self, lags_samples: np.ndarray, upsample: int, grid: LagGrid) -> None:
        self.upsample = upsample
        self.n_states = lags_samples.size
        self.nfft = grid.nfft
        self.index = grid.index
        if upsample == 1:
            return
        weights = interpolation_weights(lags_samples, grid.lags)
        self._blocks = split_blocks(weights)
        self._polyphase = split_polyphase(weights, upsample)
        # All phases in one einsum when they start at the same whole lag and the rows cover
        # every phase's padded last state (its value is then computed, never read).
        self._joint_taps: np.ndarray | None = None
        if self._polyphase is not None:
            first, n_m = self._polyphase[0][0], self._polyphase[0][1]
            n_taps = self._polyphase[0][2].size
            if all(phase[0] == first for phase in self._polyphase) and (
                first + n_m - 1 + n_taps <= weights.shape[0]
            ):
                self._joint_taps = np.stack([phase[2] for phase in self._polyphase], axis=1)

    def coarse(self, inverse: np.ndarray) -> np.ndarray:
        """``(rows, nfft)`` inverse FFTs -> ``(rows, C)`` float32 values at the whole lags."""
        return inverse[:, self.index]

    def finish(
        self, inverse: np.ndarray, lead: tuple[int, ...], scale: float | np.ndarray
    ) -> np.ndarray:
        """``(rows, nfft)`` inverse FFTs -> ``lead + (D,)`` correlation, scaled and clipped."""
        if self.upsample == 1:
            corr = self.coarse(inverse).astype(np.float64).reshape(*lead, -1)
            if not (isinstance(scale, float) and scale == 1.0):
                corr *= scale
            return np.clip(corr, -1.0, 1.0, out=corr)
        # Whole lags first, one column per row: the interpolation then runs along rows.
        half = self.index.size // 2  # the whole lags -H..-1 wrap to the end
        coarse_t = np.empty((self.index.size, inverse.shape[0]))
        coarse_t[:half] = inverse[:, self.nfft - half :].T
        coarse_t[half:] = inverse[:, : half + 1].T
        fine = self._fine_phases(coarse_t)  # (phases, M, rows)
        # State phases * m + r is fine[r, m]: interleave the phases (a copy of contiguous rows),
        # then back to one row per (frame, pair), scaled and clipped in the same pass.
        n_phases, n_m, n_rows = fine.shape
        states = np.empty((n_m, n_phases, n_rows))
        np.copyto(states, fine.transpose(1, 0, 2))
        source = states.reshape(n_m * n_phases, n_rows)[: self.n_states].T
        corr = np.empty((n_rows, self.n_states))
        if isinstance(scale, float) and scale == 1.0:
            np.clip(source, -1.0, 1.0, out=corr)
        else:
            np.multiply(source, np.reshape(scale, (-1, 1)), out=corr)
            np.clip(corr, -1.0, 1.0, out=corr)
        return corr.reshape(*lead, -1)

    def interpolate(self, coarse: np.ndarray) -> np.ndarray:
        """``(..., 2H + 1)`` values at whole lags -> ``(..., D)`` at the fine lag states."""
        lead = coarse.shape[:-1]
        coarse_t = np.ascontiguousarray(coarse.reshape(-1, coarse.shape[-1]).T)
        fine = self._fine_phases(coarse_t)  # (phases, M, rows)
        flat = fine.transpose(2, 1, 0).reshape(coarse_t.shape[1], -1)  # a copy, C order
        return np.ascontiguousarray(flat[:, : self.n_states]).reshape(*lead, -1)

    def _fine_phases(self, coarse_t: np.ndarray) -> np.ndarray:
        """``(2H + 1, rows)`` contiguous values at whole lags -> ``(R, M, rows)`` fine states.

        State ``d = R * m + r`` is at ``[r, m]``; entries past the last state are not states.
        """
        # einsum, not matmul: BLAS rounding depends on the batch shape, einsum's does not, and
        # results must not depend on how the stream was split into blocks. Each state is
        # summed over the whole lags in order, a product then an add each, as the dense
        # matrix product would; the whole lags it skips have weight exactly 0 (adding 0
        # changes nothing). Rows innermost make the loops long.
        n_rows = coarse_t.shape[1]
        if n_rows == 1:
            # One row can leave einsum one output per state block, which it then sums as a dot
            # product, in another order: compute it as one of two rows, as in any larger call.
            return self._fine_phases(np.repeat(coarse_t, 2, axis=1))[..., :1]
        if self._polyphase is None:
            fine = np.empty((1, self.n_states, n_rows))
            for d0, d1, n0, n1, weights in self._blocks:
                np.einsum("nr,nd->dr", coarse_t[n0:n1], weights, out=fine[0, d0:d1])
            return fine
        n_m = self._polyphase[0][1]
        fine = np.empty((len(self._polyphase), n_m, n_rows))
        row = coarse_t.strides[0]
        if self._joint_taps is not None:
            # windows[j, m] = coarse_t[first + m + j]; each (tap, phase) is one loop over
            # (states x rows) contiguous values.
            first = self._polyphase[0][0]
            shape = (self._joint_taps.shape[0], n_m, n_rows)
            strides = (row, row, coarse_t.strides[1])
            windows = strided(coarse_t, first * row, shape, strides)
            return np.einsum("jmr,jp->pmr", windows, self._joint_taps, out=fine)
        for r, (first, states, taps) in enumerate(self._polyphase):
            # windows[j, m] = coarse_t[first + m + j]: all of phase r's states at once, so
            # each tap is one loop over (states x rows) contiguous values.
            shape, strides = (taps.size, states, n_rows), (row, row, coarse_t.strides[1])
            windows = strided(coarse_t, first * row, shape, strides)
            np.einsum("jmr,j->mr", windows, taps, out=fine[r, :states])
            fine[r, states:] = 0.0
        return fine
