"""Sub-window share plan: which sub-windows of one call are the same samples, computed once.

Sub-window k of frame f starts ``f * hop + offset_k`` samples into the stream. When two such
starts coincide (a frame's last sub-window is the next frame's first with hop 256 and offsets
0, 85, 171, 256), their windowed samples, FFT rows and energies are the same: the plan gives
each distinct sub-window one row ``U`` of the per-sub-window arrays, and maps (frame, k) to
its row. :class:`LagGrid` says which lag each point of an inverse FFT row is (as
``scipy.signal.correlation_lags`` gives the lags beside a correlation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.fft

# Reused scratch buffers (and cached plans) grow to at most this many rows (a few engine chunks).
KEEP_ROWS = 4096
# ... and a :class:`Scratch` array to at most this many bytes.
KEEP_BYTES = 64 << 20


def strided(
    array: np.ndarray, offset: int, shape: tuple[int, ...], strides: tuple[int, ...]
) -> np.ndarray:
    """A read-only view into C-contiguous ``array`` from byte ``offset`` (cheaper than
    ``as_strided``). The view must stay inside ``array``.
    """
    view = np.ndarray(shape, array.dtype, buffer=array, offset=offset, strides=strides)
    view.flags.writeable = False
    return view


@dataclass(frozen=True)
class SharePlan:
    """Where each frame's sub-windows live among the distinct sub-windows of one call.

    ``rows[f, k]`` is the row of sub-window k of frame f in the per-sub-window arrays (their
    ``U`` axis); ``fill`` lists ``(k, frames, rows)`` copies that load every row once (index
    arrays, or slices when regular). With ``step`` set, ``rows[f, k] = step * f + rows[0, k]``,
    so the rows of one k are a strided slice (a view, no gather); with ``k_step`` set too,
    ``rows[0, k] = rows[0, 0] + k_step * k``, so all (k, f) rows are one strided view.
    """

    rows: np.ndarray  # (F, K) int
    n_rows: int
    step: int | None
    k_step: int | None
    fill: tuple[tuple[int, slice | np.ndarray, slice | np.ndarray], ...]

    def take(self, per_row: np.ndarray, k: int, axis: int = 0) -> np.ndarray:
        """Rows ``(U)`` on ``axis`` -> frames ``(F)``: sub-window k of every frame."""
        if self.step is None:
            return np.take(per_row, self.rows[:, k], axis=axis)
        first = int(self.rows[0, k])
        stop = first + self.step * (self.rows.shape[0] - 1) + 1
        return per_row[(slice(None),) * axis + (slice(first, stop, self.step),)]

    def subwindows(self, per_row: np.ndarray, axis: int) -> np.ndarray | None:
        """Rows ``(U)`` on ``axis`` of a C-contiguous array -> ``(K, F)`` there, as a read-only
        view (None if irregular)."""
        if self.step is None or self.k_step is None or not per_row.flags.c_contiguous:
            return None
        stride = per_row.strides[axis]
        shape = per_row.shape[:axis] + self.rows.shape[::-1] + per_row.shape[axis + 1 :]
        strides = (
            per_row.strides[:axis]
            + (self.k_step * stride, self.step * stride)
            + per_row.strides[axis + 1 :]
        )
        return strided(per_row, int(self.rows[0, 0]) * stride, shape, strides)


def share_plan(n_frames: int, offsets: np.ndarray, hop: int | None) -> SharePlan:
    """Sub-window k of frame f starts at ``f * hop + offsets[k]`` in each channel's memory.

    Equal starts are the same memory, hence the same samples: such sub-windows share one row.
    ``hop=None``: frames do not share memory (only equal offsets within a frame share).
    """
    n_k = offsets.size
    frame_index = np.arange(n_frames)[:, None]
    if hop is None:
        # Distinct per frame: any stride larger than every offset keeps frames apart.
        starts = frame_index * (int(offsets.max()) + 1) + offsets[None, :]
    else:
        starts = frame_index * hop + offsets[None, :]
    _, first, inverse = np.unique(starts.ravel(), return_index=True, return_inverse=True)
    # Rows in order of first appearance (frame by frame), so a regular pattern is strided.
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    rows = rank[inverse.reshape(-1)].reshape(n_frames, n_k)
    first_flat = np.zeros(n_frames * n_k, dtype=bool)
    first_flat[first] = True
    is_first = first_flat.reshape(n_frames, n_k)
    step = int(rows[1, 0] - rows[0, 0]) if n_frames > 1 else 1
    regular = step > 0 and np.array_equal(rows, step * frame_index + rows[0][None, :])
    k_step: int | None = int(rows[0, 1] - rows[0, 0]) if n_k > 1 else 0
    if k_step is not None and (
        k_step < 0 or not np.array_equal(rows[0], rows[0, 0] + k_step * np.arange(n_k))
    ):
        k_step = None
    fill: list[tuple[int, slice | np.ndarray, slice | np.ndarray]] = []
    for k in range(n_k):
        frames_k = np.flatnonzero(is_first[:, k])
        if not frames_k.size:
            continue
        lo, hi = int(frames_k[0]), int(frames_k[-1]) + 1
        if regular and frames_k.size == hi - lo:
            first_row = int(rows[lo, k])
            fill.append((k, slice(lo, hi), slice(first_row, first_row + step * (hi - lo), step)))
        else:
            fill.append((k, frames_k, rows[frames_k, k]))
    return SharePlan(rows, order.size, step if regular else None, k_step, tuple(fill))


class PlanCache:
    """Share plans by frame count and memory layout, built once each."""

    def __init__(self, offsets: np.ndarray) -> None:
        self.offsets = offsets
        self._plans: dict[tuple[int, int | None], SharePlan] = {}

    def __call__(self, frames: np.ndarray) -> SharePlan:
        """The sharing plan for ``(F, mics, frame)`` frames, from their memory layout."""
        s_frame, _, s_time = frames.strides
        hop = None
        # Sub-window (f, k) of channel c starts at f * s_frame + c * s_chan + offset * s_time
        # bytes: when s_frame is a whole number of samples, equal starts are the same memory.
        if s_time > 0 and s_frame > 0 and s_frame % s_time == 0:
            hop = s_frame // s_time
        key = (frames.shape[0], hop)
        plan = self._plans.get(key)
        if plan is None:
            plan = share_plan(frames.shape[0], self.offsets, hop)
            if len(self._plans) > 64:
                self._plans.clear()
            if frames.shape[0] <= KEEP_ROWS:
                self._plans[key] = plan
        return plan


@dataclass(frozen=True)
class LagGrid:
    """The whole lags read from each inverse FFT row of ``nfft`` points, and where they are.

    ``lags[c]`` is at ``index[c] = lags[c] % nfft`` of a row (negative lags wrap to its end).
    ``nfft`` leaves room for the linear (not circular) correlation at ``|lag| <= max_lag +
    margin``, the margin being what an interpolation kernel reads beyond the states.
    """

    nfft: int
    lags: np.ndarray  # (C,) int
    index: np.ndarray  # (C,) int

    @classmethod
    def for_states(
        cls, lags_samples: np.ndarray, n_sub: int, upsample: int, margin: int
    ) -> LagGrid:
        """Whole-lag states (``upsample == 1``): the states themselves. Finer states: the
        whole lags ``-H..H``, ``H = max_lag + margin``, that feed the interpolation."""
        max_lag = int(np.ceil(np.abs(lags_samples).max()))
        nfft = scipy.fft.next_fast_len(n_sub + max_lag + margin + 1, real=True)
        if upsample == 1:
            lags = np.round(lags_samples).astype(np.int64)
        else:
            lags = np.arange(-(max_lag + margin), max_lag + margin + 1)
        return cls(nfft, lags, lags % nfft)


class Scratch:
    """Work arrays reused from call to call, by name. A fresh large array's memory can be
    mapped page by page at first touch; the pair products' and band copies' arrays reused, a
    best-mode correlate of 2 s took 12.2 ms instead of 14.6 (measured, one process, alternating).
    Use only where measured. An array is valid until the next request for the same name."""

    def __init__(self) -> None:
        self._flat: dict[str, np.ndarray] = {}

    def __call__(self, name: str, shape: tuple[int, ...], dtype: np.dtype | type) -> np.ndarray:
        """A C-contiguous ``shape`` array of ``dtype``, contents undefined."""
        size = math.prod(shape)
        flat = self._flat.get(name)
        if flat is None or flat.dtype != dtype or flat.size < size:
            flat = np.empty(size, dtype)
            if flat.nbytes <= KEEP_BYTES:  # a huge call keeps no huge buffer
                self._flat[name] = flat
        return flat[:size].reshape(shape)
