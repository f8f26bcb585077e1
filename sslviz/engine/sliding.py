"""Sliding extremes over a stream: the minimum or maximum of the last ``window`` values (or
rows), exact for any split of the stream into blocks. The activity gate, the SNR floor, the
tracker's loudness weight and its spatial background are all such windows."""

from __future__ import annotations

import numpy as np


def running_extreme(
    history: np.ndarray, values: np.ndarray, window: int, reduce: np.ufunc
) -> tuple[np.ndarray, np.ndarray]:
    """``(H,)`` past values (H < ``window``) and ``(F,)`` new finite ones -> ``(F,)``:
    ``reduce`` (``np.minimum`` or ``np.maximum``) of the ``window`` values ending at each new
    one (fewer at the stream's start), and the history for the next block: the last
    ``window - 1`` values seen (the infinite padding before the stream's start left out)."""
    pad = np.inf if reduce is np.minimum else -np.inf
    buf = np.concatenate([np.full(window - 1 - history.size, pad), history, values])
    windows = np.lib.stride_tricks.as_strided(
        buf, shape=(values.size, window), strides=(buf.strides[0], buf.strides[0]), writeable=False
    )  # (F, w): frame f's window ends at it (sliding_window_view, at a tenth of the cost)
    tail = buf[buf.size - (window - 1) :]
    return reduce.reduce(windows, axis=1), tail[np.isfinite(tail)]


def sliding_min(history: np.ndarray, values: np.ndarray, window: int) -> np.ndarray:
    """``(H, b)`` past rows and ``(F, b)`` new ones -> ``(F, b)``: row f is the minimum of the
    ``window`` rows ending at new row f (fewer at the start, when H < window - 1).

    By doubling: after k steps ``m[i]`` is the minimum of the 2^k rows from i, and a window is
    two such runs that overlap. A minimum involves no rounding, so this is exactly the direct
    minimum, in about log2(window) passes over the rows.
    """
    n_new, n_bins = values.shape
    # +inf rows (which never win a minimum) where the stream's first windows reach before it.
    pad = max(window - 1 - history.shape[0], 0)
    m = np.concatenate([np.full((pad, n_bins), np.inf), history, values])
    span = 1
    while 2 * span <= window:
        m = np.minimum(m[:-span], m[span:])
        span *= 2
    start = m.shape[0] + span - 1 - n_new - window + 1  # the first new row's window starts here
    tail = start + window - span
    return np.minimum(m[start : start + n_new], m[tail : tail + n_new])
