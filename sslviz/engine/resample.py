"""Streaming polyphase resampling to the engine rate, bit-identical for any block split.

``StreamingResampler`` reproduces ``scipy.signal.resample_poly(x, up, down, axis=0)`` (default
``window=('kaiser', 5.0)``, zero padding) on a stream that arrives in blocks of any size: the
concatenation of every ``push`` output followed by ``flush`` equals resample_poly on the whole
signal to rounding (~1e-15 for unit-scale input), with the same length and start alignment.

Indices are absolute, counted from the start of the stream. With
``t = (j + n_pre_remove) * down``, output ``j`` uses polyphase branch ``p = t % up`` and inputs
``m = t // up - q`` for taps ``q = 0 .. n_taps - 1``: this is ``upfirdn``'s
``y[n] = sum_k h[k] xu[n down - k]`` over the non-zero samples of the upsampled input ``xu``,
after resample_poly drops its first ``n_pre_remove`` outputs to compensate the filter delay.

Chunking invariance is exact (``np.array_equal``), not just close. Outputs are computed only
in chunks of a fixed length ``L`` (a multiple of ``up``) at fixed absolute positions
``[c L, (c + 1) L)``, each by the same operations on arrays of the same shapes in the same
64-byte-aligned workspaces, so an output's arithmetic never depends on where the blocks
started or ended. A chunk that is only partly determined is computed with its missing inputs
as zeros and its determined outputs are returned at once; once more input arrives the whole
chunk is computed again, and those outputs come out the same because each one reads only its
own input window (dot products share no partial sums). The dot products use numpy's own
single-threaded einsum loop rather than BLAS, whose rounding can change with its thread count;
results are therefore reproducible for a given numpy build and CPU, across processes too.

Memory does not grow with an odd rate. The polyphase table holds ``up`` branches of
``n_taps`` coefficients, about ``20 max(up, down)`` in all: 8821 for 44.1 kHz but 7.7 million
(62 MB, with several times that while it is designed and gathered) for a prime rate near
384 kHz. Above ``_TABLE_MAX_RATE`` no table is built: each chunk of ``_LEAN_CHUNK_OUT`` outputs
evaluates its own coefficients from firwin's closed form (Kaiser-windowed sinc, scaled by the
sum of the whole filter, which is summed once in blocks), so memory stays a few MB whatever the
rate. Those coefficients equal firwin's to rounding; the common rates (max(up, down) up to a
few hundred) keep the table and its exact arithmetic.
"""

from __future__ import annotations

import math

import numpy as np

# Chunk sizing: about this many window elements (channels x outputs x taps) per chunk, and at
# most this many outputs unless one period of `up` outputs is longer. Only speed depends on
# it; the chunk length is fixed per resampler, so results never depend on the block split.
_CHUNK_ELEMENTS = 1 << 16
_CHUNK_MAX_OUT = 512
# Above this max(up, down) the polyphase table is not built (see the module docstring): 4096
# keeps every rate with a small reduced ratio (44.1 kHz family: 441, 11025 Hz: 640) on the
# table, and a prime rate (max = rate or 16000) off it. Lean chunks hold this many outputs.
_TABLE_MAX_RATE = 4096
_LEAN_CHUNK_OUT = 64
_KAISER_BETA = 5.0  # resample_poly's default window ('kaiser', 5.0)
# Filter coefficients evaluated per step when summing the whole filter once.
_SUM_BLOCK = 1 << 16
# I0(2 sqrt(t)) = sum_k t^k / (k!)^2; for t <= (beta / 2)^2 = 6.25 the terms after k = 24
# are below 1e-30 of the sum, so this equals scipy.special.i0 to ~1e-15 and is 4x faster.
_I0_TERMS = tuple(1.0 / math.factorial(k) ** 2 for k in range(25))
_I0_BETA = math.fsum(0.25**k * _KAISER_BETA ** (2 * k) * c for k, c in enumerate(_I0_TERMS))


def _i0_series(t: np.ndarray) -> np.ndarray:
    """I0(2 sqrt(t)) for ``0 <= t <= 6.25`` by Horner's rule on the power series."""
    acc = np.full_like(t, _I0_TERMS[-1])
    for coef in _I0_TERMS[-2::-1]:
        acc *= t
        acc += coef
    return acc


def _aligned_empty(shape: tuple[int, ...]) -> np.ndarray:
    """Uninitialized float64 array whose data starts on a 64-byte boundary."""
    n = math.prod(shape)
    raw = np.empty(n + 8)
    start = (-raw.ctypes.data % 64) // 8
    return raw[start : start + n].reshape(shape)


def _check_rate(name: str, value: object) -> int:
    # bool is an int subclass; a rate of True is a bug, not 1 Hz.
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value <= 0:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


class StreamingResampler:
    """Resample ``(n_samples, n_channels)`` blocks from ``rate_in_hz`` to ``rate_out_hz``.

    ``push`` returns the output samples that no later input can change; ``flush`` returns the
    rest as if the stream were followed by zeros (as resample_poly pads) and then resets the
    resampler for a new stream. Outputs are float64 ``(n_out, n_channels)`` at ``rate_out_hz``.
    Memory is bounded: besides the block being pushed, only the input span of the current
    chunk is kept (about ``L * down / up + n_taps`` samples per channel).
    """

    def __init__(self, rate_in_hz: int, rate_out_hz: int = 16000, n_channels: int = 1) -> None:
        rate_in = _check_rate("rate_in_hz", rate_in_hz)
        rate_out = _check_rate("rate_out_hz", rate_out_hz)
        self._n_channels = _check_rate("n_channels", n_channels)
        self._lean = False  # set by _design_filter
        g = math.gcd(rate_in, rate_out)
        self._up = rate_out // g
        self._down = rate_in // g
        self.rate_in_hz = rate_in
        self.rate_out_hz = rate_out

        if not self.is_identity:  # identity pass-through needs no filter state
            self._design_filter()
        self.reset()

    def _design_filter(self) -> None:
        self._lean = max(self._up, self._down) > _TABLE_MAX_RATE
        if self._lean:
            self._design_lean()
        else:
            self._design_table()

    def _design_lean(self) -> None:
        """No table: chunks of ``_LEAN_CHUNK_OUT`` outputs, coefficients made per chunk."""
        up, down, n_ch = self._up, self._down, self._n_channels
        max_rate = max(up, down)
        half_len = 10 * max_rate
        n_filter = 2 * half_len + 1  # firwin's numtaps; its centre (alpha) is half_len
        self._half_len = half_len
        self._cutoff = 1.0 / max_rate  # firwin's, relative to Nyquist
        self._n_pre_pad = down - half_len % down  # as resample_poly pads (see _design_table)
        self._n_pre_remove = (half_len + self._n_pre_pad) // down
        self._n_taps = -(-(self._n_pre_pad + n_filter) // up)
        self._chunk_len = _LEAN_CHUNK_OUT
        # firwin scales the windowed sinc by its sum (unit gain at DC); resample_poly then by up.
        total = 0.0
        for start in range(0, n_filter, _SUM_BLOCK):
            k = np.arange(start, min(start + _SUM_BLOCK, n_filter), dtype=np.int64)
            total += float(np.sum(self._windowed_sinc(k)))
        self._gain = up / total
        # A chunk's newest inputs span at most ceil((L - 1) down / up) samples, whatever its phase.
        self._span_len = -(-(_LEAN_CHUNK_OUT - 1) * down // up) + self._n_taps
        # Aligned workspaces reused by every chunk, as in the table path.
        self._weights = _aligned_empty((_LEAN_CHUNK_OUT, self._n_taps))
        self._windows = _aligned_empty((n_ch, _LEAN_CHUNK_OUT, self._n_taps))
        self._products = _aligned_empty((n_ch, _LEAN_CHUNK_OUT))

    def _windowed_sinc(self, k: np.ndarray) -> np.ndarray:
        """firwin's coefficients ``k`` (int64, 0 <= k < 2 half_len + 1) before its scaling."""
        alpha = float(self._half_len)
        m = k.astype(np.float64) - alpha
        c = self._cutoff
        # sinc(c m) as np.sinc computes it, without its extra passes.
        x = np.pi * c * m
        centre = m == 0
        x[centre] = 1.0
        sinc = np.sin(x)
        sinc /= x
        sinc[centre] = 1.0
        # Kaiser window I0(beta sqrt(1 - (m / alpha)^2)) / I0(beta), I0 by its power series.
        t = (0.5 * _KAISER_BETA) ** 2 * (1.0 - (m / alpha) ** 2)
        return (c / _I0_BETA) * sinc * _i0_series(t)

    def _newest(self, j: int) -> int:
        """Absolute index of the newest input that output ``j`` reads."""
        return (j + self._n_pre_remove) * self._down // self._up

    def _design_table(self) -> None:
        up, down, n_ch = self._up, self._down, self._n_channels
        # Same filter as scipy.signal.resample_poly: firwin low-pass at the lower Nyquist,
        # 2 * 10 * max_rate + 1 taps, gain `up` to make up for the zeros upsampling inserts.
        from scipy.signal import firwin  # here: scipy.signal takes half a second to import

        max_rate = max(up, down)
        half_len = 10 * max_rate
        h = firwin(2 * half_len + 1, 1.0 / max_rate, window=("kaiser", 5.0)) * up
        # resample_poly pre-pads the filter so that after dropping `n_pre_remove` outputs the
        # first output is centred on input sample 0. Its post-pad only lengthens the upfirdn
        # output (equivalent to zero-extending the input), which flush does anyway.
        n_pre_pad = down - half_len % down
        npr = (half_len + n_pre_pad) // down
        h = np.concatenate([np.zeros(n_pre_pad), h])
        n_taps = -(-h.size // up)  # taps per polyphase branch
        h = np.concatenate([h, np.zeros(n_taps * up - h.size)])
        coef = h.reshape(n_taps, up).T  # coef[p, q] = h[p + q * up]: tap q of phase p

        # Chunk c holds outputs [c L, (c + 1) L) with L = reps * up, so output j = j0 + k up + r
        # (residue r) always has phase ((r + npr) down) % up and newest input
        # j0 down / up + a[r] + k down: per residue the windows are evenly spaced, and the
        # whole chunk is one gather plus one batched dot product.
        reps = max(1, min(_CHUNK_ELEMENTS // (up * n_ch * n_taps), _CHUNK_MAX_OUT // up))
        t_r = (np.arange(up, dtype=np.int64) + npr) * down
        a = t_r // up
        self._n_taps = n_taps
        self._n_pre_remove = npr
        self._reps = reps
        self._chunk_len = reps * up
        self._newest0 = int(a[0])  # newest input of output 0 of chunk 0
        self._offsets = (a - a[0]).astype(np.intp)  # residue r's newest input, rel. to r = 0
        self._span_len = int(self._offsets[-1]) + (reps - 1) * down + n_taps
        # Window element i holds tap n_taps - 1 - i (oldest first), hence the reversal.
        self._weights = _aligned_empty((up, n_taps))
        self._weights[:] = coef[t_r % up, ::-1]
        # Workspaces reused by every chunk (see _compute_chunk).
        self._windows = _aligned_empty((up, n_ch, reps, n_taps))
        self._products = _aligned_empty((up, n_ch * reps))

    @property
    def up(self) -> int:
        """Upsampling factor (``rate_out / gcd``)."""
        return self._up

    @property
    def down(self) -> int:
        """Downsampling factor (``rate_in / gcd``)."""
        return self._down

    @property
    def is_identity(self) -> bool:
        """True when the rates are equal: blocks pass through unfiltered."""
        return self._up == self._down == 1

    @property
    def n_channels(self) -> int:
        """Number of channels every block must have."""
        return self._n_channels

    def reset(self) -> None:
        """Forget the stream: the next ``push`` starts a new one at sample 0."""
        self._n_in = 0  # input samples pushed so far
        self._n_done = 0  # outputs already returned
        # Received input still needed, channel-major (n_channels, n_kept) so that each
        # channel's windows are contiguous; column 0 is absolute input index buf_start.
        self._buf = np.zeros((self._n_channels, 0))
        self._buf_start = 0

    def push(self, block: np.ndarray) -> np.ndarray:
        """Feed ``(n_samples, n_channels)`` float input; return newly determined output.

        Returns float64 ``(n_new, n_channels)``; ``n_new`` may be 0 (e.g. for tiny blocks or
        while the filter delay is being filled at the start of the stream).
        """
        x = self._check_block(block)
        if self.is_identity:
            return np.array(x, dtype=np.float64, copy=True)
        self._buf = np.concatenate([self._buf, x.T.astype(np.float64, copy=False)], axis=1)
        self._n_in += x.shape[0]
        # Output j is determined once its newest input m(j) < n_in, i.e.
        # (j + n_pre_remove) * down < n_in * up  <=>  j < ceil(n_in * up / down) - n_pre_remove.
        return self._emit(self._n_out_total(self._n_in) - self._n_pre_remove)

    def flush(self) -> np.ndarray:
        """Return the remaining output (input treated as zero-extended) and reset.

        Afterwards the total output length is ``ceil(n_in * up / down)``, like resample_poly.
        """
        if self.is_identity:
            return np.zeros((0, self._n_channels))
        out = self._emit(self._n_out_total(self._n_in))
        self.reset()
        return out

    def _n_out_total(self, n_in: int) -> int:
        return -(-n_in * self._up // self._down)

    def _check_block(self, block: np.ndarray) -> np.ndarray:
        x = np.asarray(block)
        if x.ndim != 2 or x.shape[1] != self._n_channels:
            raise ValueError(
                f"block must have shape (n_samples, {self._n_channels}), got {x.shape}"
            )
        if not np.issubdtype(x.dtype, np.floating):
            raise ValueError(f"block must be a real float array, got dtype {x.dtype}")
        return x

    def _span_start(self, chunk: int) -> int:
        """Absolute input index of the oldest tap any output of ``chunk`` uses."""
        j0 = chunk * self._chunk_len
        if self._lean:
            return self._newest(j0) - (self._n_taps - 1)
        # j0 is a multiple of up here, so j0 * down / up is exact.
        return j0 * self._down // self._up + self._newest0 - (self._n_taps - 1)

    def _emit(self, n_ready: int) -> np.ndarray:
        """Return outputs ``[n_done, n_ready)`` as ``(n, n_channels)``; drop unneeded input.

        Whole chunks are always computed, also the last, partly determined one (its inputs
        not received yet read as zeros); it is computed again, identically, on a later call.
        """
        j0 = self._n_done
        n_new = max(n_ready - j0, 0)
        out = np.empty((self._n_channels, n_new))
        length = self._chunk_len
        for chunk in range(j0 // length, -(-(j0 + n_new) // length)):
            lo = max(chunk * length, j0)
            hi = min((chunk + 1) * length, j0 + n_new)
            y = self._compute_chunk(chunk)
            out[:, lo - j0 : hi - j0] = y[:, lo - chunk * length : hi - chunk * length]
        self._n_done = j0 + n_new
        # Keep input from the first chunk not fully returned yet; never past what has been
        # received, so that buf_start + n_kept == n_in.
        keep_from = min(self._span_start(self._n_done // length), self._n_in)
        drop = keep_from - self._buf_start
        if drop > 0:
            # Copy so that a (possibly huge) pushed block is not kept alive by a view.
            self._buf = self._buf[:, drop:].copy()
            self._buf_start = keep_from
        return out.T.copy()

    def _compute_chunk(self, chunk: int) -> np.ndarray:
        """All ``L`` outputs of ``chunk`` as ``(n_channels, L)``; unreceived input reads as 0.

        Always the same shapes and the same operations for every chunk, so an output's value
        depends only on its own input window, never on the block split.
        """
        span = self._span(chunk)
        if self._lean:
            return self._compute_lean(chunk, span)
        n_ch, n_taps, reps = self._n_channels, self._n_taps, self._reps
        # view[o, c, k, i] = span[c, o + k * down + i] (np.ndarray over the buffer is
        # as_strided without its per-call Python overhead); residue r's windows are
        # view[offsets[r]], gathered into (up, n_channels, reps, n_taps).
        s_c, s_l = span.strides
        view = np.ndarray(
            (int(self._offsets[-1]) + 1, n_ch, reps, n_taps),
            dtype=np.float64,
            buffer=span,
            strides=(s_l, s_c, s_l * self._down, s_l),
        )
        # Gather into, and sum into, fixed 64-byte-aligned workspaces, so that no SIMD code path
        # chosen by alignment can differ between chunks or between resamplers.
        windows, y = self._windows, self._products
        if self._up == 1:
            np.copyto(windows, view)  # a single residue: no gather needed
        else:
            np.copyto(windows, view[self._offsets])
        # One dot product of n_taps per output, by numpy's own einsum loop (optimize=False,
        # never BLAS): unlike matmul its rounding cannot depend on a BLAS thread count.
        np.einsum(
            "rnq,rq->rn",
            windows.reshape(self._up, n_ch * reps, n_taps),
            self._weights,
            out=y,
            optimize=False,
        )
        # y[r, c, k] is output k * up + r of the chunk.
        return y.reshape(self._up, n_ch, reps).transpose(1, 2, 0).reshape(n_ch, self._chunk_len)

    def _span(self, chunk: int) -> np.ndarray:
        """Input span ``(n_channels, span_len)`` of ``chunk``, zero outside ``[0, n_in)`` (the
        zero padding before the signal, and after it at flush, is what resample_poly assumes)."""
        s0 = self._span_start(chunk)
        span = np.zeros((self._n_channels, self._span_len))
        lo = max(s0, self._buf_start)
        hi = min(s0 + self._span_len, self._n_in)
        if hi > lo:
            span[:, lo - s0 : hi - s0] = self._buf[:, lo - self._buf_start : hi - self._buf_start]
        return span

    def _compute_lean(self, chunk: int, span: np.ndarray) -> np.ndarray:
        """``_compute_chunk`` without a table: ``(n_channels, L)`` from this chunk's own
        coefficients, by the same operations on the same shapes for every chunk."""
        up, n_taps, length = self._up, self._n_taps, self._chunk_len
        j = np.arange(chunk * length, (chunk + 1) * length, dtype=np.int64) + self._n_pre_remove
        t = j * self._down
        newest = t // up
        # Window element i is input newest - (n_taps - 1) + i and takes tap q = n_taps - 1 - i
        # of phase p = t % up, i.e. filter coefficient p + q up (before the pre-pad zeros).
        q = np.arange(n_taps - 1, -1, -1, dtype=np.int64)
        k = (t % up)[:, None] + q * up - self._n_pre_pad
        valid = (k >= 0) & (k < 2 * self._half_len + 1)
        weights, windows, y = self._weights, self._windows, self._products
        np.multiply(np.where(valid, self._windowed_sinc(np.where(valid, k, 0)), 0.0),
                    self._gain, out=weights)  # fmt: skip
        first = newest - (n_taps - 1) - self._span_start(chunk)
        np.take(span, first[:, None] + np.arange(n_taps), axis=1, out=windows)
        np.einsum("clq,lq->cl", windows, weights, out=y, optimize=False)
        return y.copy()
