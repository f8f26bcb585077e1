"""Sub-window cross-correlation (paper eq. 5) and its mapping to a measurement likelihood."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.fft

from sslviz.engine.config import EngineConfig

# Half-length of the windowed-sinc kernel that interpolates fractional lags, in whole lags.
INTERP_TAPS = 8
# Reused scratch buffers grow to at most this many sub-window rows (a few engine chunks).
KEEP_ROWS = 4096
# Fine states per block of the interpolation: each block needs only the whole lags its kernels
# reach, so blocks skip most of the dense matrix's zeros; more blocks cost more calls.
INTERP_BLOCKS = 8


def lag_states(max_lag_samples: int, lag_step_samples: float) -> np.ndarray:
    """``(D,)`` delay states ``-L, -L + step, ..., L`` in samples."""
    n_side = int(round(max_lag_samples / lag_step_samples))
    return np.arange(-n_side, n_side + 1) * lag_step_samples


def _strided(
    array: np.ndarray, offset: int, shape: tuple[int, ...], strides: tuple[int, ...]
) -> np.ndarray:
    """A read-only view into C-contiguous ``array`` from byte ``offset`` (cheaper than
    ``as_strided``). The view must stay inside ``array``.
    """
    view = np.ndarray(shape, array.dtype, buffer=array, offset=offset, strides=strides)
    view.flags.writeable = False
    return view


@dataclass(frozen=True)
class _SharePlan:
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
        return _strided(per_row, int(self.rows[0, 0]) * stride, shape, strides)


def _share_plan(n_frames: int, offsets: np.ndarray, hop: int | None) -> _SharePlan:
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
    is_first = np.zeros(n_frames * n_k, dtype=bool)
    is_first[first] = True
    is_first = is_first.reshape(n_frames, n_k)
    step = int(rows[1, 0] - rows[0, 0]) if n_frames > 1 else 1
    regular = step > 0 and np.array_equal(rows, step * frame_index + rows[0][None, :])
    k_step = int(rows[0, 1] - rows[0, 0]) if n_k > 1 else 0
    if k_step < 0 or not np.array_equal(rows[0], rows[0, 0] + k_step * np.arange(n_k)):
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
    return _SharePlan(rows, order.size, step if regular else None, k_step, tuple(fill))


class SubwindowCorrelator:
    """Normalized cross-correlation of every mic pair over K sub-windows of each frame.

    Each channel's FFT is taken once per distinct sub-window and reused by all its pairs: with
    hop 256 and offsets 0, 85, 171, 256, a frame's last sub-window is the next frame's first,
    so a call of F frames takes 3F + 1 FFTs, not 4F. With ``lag_step_samples = 1/R`` the
    correlation is interpolated onto a grid R times finer.

    Every shortcut here gives bit-identical results to the direct computation: the same
    floating-point operations on the same values, only fewer of them (repeats and exact zeros
    skipped).
    """

    def __init__(
        self,
        config: EngineConfig,
        pairs: tuple[tuple[int, int], ...],
        lags_samples: np.ndarray,
    ) -> None:
        self.offsets = np.asarray(config.subwindow_offsets_samples)
        self.n_sub = config.subwindow_samples
        max_lag = int(np.ceil(np.abs(lags_samples).max()))
        # Linear (not circular) correlation over |lag| <= max_lag + taps needs that many more
        # points than the sub-window.
        self.nfft = scipy.fft.next_fast_len(self.n_sub + max_lag + INTERP_TAPS + 1, real=True)
        self.upsample = int(round(1.0 / config.lag_step_samples))
        self.n_states = lags_samples.size
        self.pair_i = np.array([p[0] for p in pairs])
        self.pair_j = np.array([p[1] for p in pairs])
        self._second_mics = sorted({int(j) for j in self.pair_j})
        if self.upsample == 1:
            self._coarse_index = np.round(lags_samples).astype(np.int64) % self.nfft
        else:
            # Whole lags -H..H, H = max_lag + taps, feed the interpolator.
            half = max_lag + INTERP_TAPS
            self._coarse_index = np.arange(-half, half + 1) % self.nfft
            # Windowed-sinc weights from the whole lags to each fine state, as one dense matrix.
            whole = np.arange(-half, half + 1)
            x = lags_samples[None, :] - whole[:, None]  # (2H + 1, D)
            taper = np.interp(
                x, np.arange(-INTERP_TAPS, INTERP_TAPS + 1), np.kaiser(2 * INTERP_TAPS + 1, 8.0)
            )
            self._interp = np.sinc(x) * taper * (np.abs(x) < INTERP_TAPS)
            self._interp_blocks = self._split_interp(self._interp)
            self._polyphase = self._split_polyphase(self._interp, self.upsample)
            # All phases in one einsum when they start at the same whole lag and the rows cover
            # every phase's padded last state (its value is then computed, never read).
            self._joint_taps: np.ndarray | None = None
            if self._polyphase is not None:
                first, n_m = self._polyphase[0][0], self._polyphase[0][1]
                n_taps = self._polyphase[0][2].size
                if all(phase[0] == first for phase in self._polyphase) and (
                    first + n_m - 1 + n_taps <= self._interp.shape[0]
                ):
                    self._joint_taps = np.stack([phase[2] for phase in self._polyphase], axis=1)
        n_bins = self.nfft // 2 + 1
        freqs_hz = np.arange(n_bins) * config.sample_rate_hz / self.nfft
        if config.band_hz is None:
            band = np.ones(n_bins)
        else:
            band = ((freqs_hz >= config.band_hz[0]) & (freqs_hz <= config.band_hz[1])).astype(float)
        self.band = band.astype(np.float32)
        self._band_limited = bool(np.any(band == 0))
        # The band is one run of bins; outside it every weight is 0, so those bins of the
        # cross-spectra and onset weights are never computed (their product would be 0).
        in_band_bins = np.flatnonzero(band)
        self._lo = int(in_band_bins[0]) if in_band_bins.size else 0
        self._hi = int(in_band_bins[-1]) + 1 if in_band_bins.size else 0
        self.phat = config.weighting == "phat"
        # After whitening, a pure delay peaks at (full-spectrum bins in band) / nfft; scale it to 1.
        in_band = 2.0 * band.sum() - band[0] - band[-1]
        self._phat_weight = band.astype(np.float32)  # float64 would upcast the spectra
        self._scale = self.nfft / max(in_band, 1.0) if self.phat else 1.0
        # PHAT-beta: divide by |cross|^beta, beta < 1 whitens only partly, so strong bins (where
        # the speech is) still count more than weak ones (where the noise is).
        self.beta = float(config.phat_beta)
        # Each rfft bin stands for itself and its negative-frequency twin, except DC and Nyquist.
        twin = np.full(n_bins, 2.0, dtype=np.float32)
        twin[0] = 1.0
        if self.nfft % 2 == 0:
            twin[-1] = 1.0
        self._twin_band = twin * self._phat_weight
        # Onset weighting (direct-path emphasis): a bin counts in proportion to how much of its
        # power is new, 1 - alpha * (recent power) / (power now). Reverberation is old power, so
        # this keeps the direct sound at onsets and drops the tails, where the diffuse field's
        # zero-lag coherence pulls the delays towards 0.
        self.onset_alpha = config.onset_alpha
        self.onset_decay = config.onset_decay
        self.average = config.subwindow_combine == "average"
        self._plans: dict[tuple[int, int | None], _SharePlan] = {}
        # Zero-padded float32 sub-windows (mics, rows, nfft), reused: only [:n_sub] is written.
        self._padded = np.zeros((0, 0, self.nfft), dtype=np.float32)
        # Band-limited cross-spectra to invert (rows, bins), reused: bins outside stay 0.
        self._spectrum_rows = np.zeros((0, n_bins), dtype=np.complex64)
        self.reset()

    def reset(self) -> None:
        """Forget the recent power (the onset weighting's only state)."""
        self._recent: np.ndarray | None = None

    @staticmethod
    def _split_interp(
        weights: np.ndarray,
    ) -> tuple[tuple[int, int, int, int, np.ndarray], ...]:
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

    @staticmethod
    def _split_polyphase(
        weights: np.ndarray, upsample: int
    ) -> tuple[tuple[int, int, np.ndarray], ...] | None:
        """``(2H + 1, D)`` weights -> per phase r ``(first whole lag, states, taps)``, or None.

        State ``d = upsample * m + r`` is lag ``m`` whole lags after state r: its kernel is
        phase r's taps, starting ``m`` whole lags later. None if the weights are not exactly
        that (then the blocks of :meth:`_split_interp` are used).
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

    def _plan(self, frames: np.ndarray) -> _SharePlan:
        """The sharing plan for these frames, from their memory layout."""
        s_frame, _, s_time = frames.strides
        hop = None
        # Sub-window (f, k) of channel c starts at f * s_frame + c * s_chan + offset * s_time
        # bytes: when s_frame is a whole number of samples, equal starts are the same memory.
        if s_time > 0 and s_frame > 0 and s_frame % s_time == 0:
            hop = s_frame // s_time
        key = (frames.shape[0], hop)
        plan = self._plans.get(key)
        if plan is None:
            plan = _share_plan(frames.shape[0], self.offsets, hop)
            if len(self._plans) > 64:
                self._plans.clear()
            if frames.shape[0] <= KEEP_ROWS:
                self._plans[key] = plan
        return plan

    def _load(self, frames: np.ndarray, plan: _SharePlan) -> np.ndarray:
        """``(F, mics, frame)`` -> ``(mics, U, nfft)`` float32 distinct sub-windows, zero padded.

        Mic-major, so each mic's spectra are one contiguous block for the pair products.
        """
        n_mics = frames.shape[1]
        if self._padded.shape[1] < plan.n_rows or self._padded.shape[0] != n_mics:
            padded = np.zeros((n_mics, max(plan.n_rows, 4 * 64 + 1), self.nfft), np.float32)
            if plan.n_rows <= KEEP_ROWS:  # a huge call keeps no huge buffer
                self._padded = padded
        else:
            padded = self._padded
        padded = padded[:, : plan.n_rows]
        sub = padded[..., : self.n_sub]
        for k, frame_sel, row_sel in plan.fill:
            offset = int(self.offsets[k])
            sub[:, row_sel] = frames[frame_sel, :, offset : offset + self.n_sub].transpose(1, 0, 2)
        return padded

    def _band_rows(self, n_rows: int) -> np.ndarray:
        """``(n_rows, bins)`` complex64 scratch; only the band is ever written, the rest stays 0."""
        if self._spectrum_rows.shape[0] >= n_rows:
            return self._spectrum_rows[:n_rows]
        rows = np.zeros((max(n_rows, 4 * 64 * self.pair_i.size), self.nfft // 2 + 1), np.complex64)
        if n_rows <= KEEP_ROWS * self.pair_i.size:  # a huge call keeps no huge buffer
            self._spectrum_rows = rows
        return rows[:n_rows]

    def _band(self, spectra: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """``(mics, U, bins)`` spectra -> their band and its conjugate, ``(mics, U, band bins)``.

        Band-limited: both C-contiguous copies (one strided pass), so everything after runs
        over contiguous memory. Otherwise the spectra themselves, and no conjugate yet.
        """
        if not self._band_limited:
            return spectra, None
        conj = np.conjugate(spectra[..., self._lo : self._hi])
        return np.conjugate(conj), conj  # conj(conj(x)) is x exactly

    def _cross(self, band: np.ndarray, conj: np.ndarray | None) -> np.ndarray:
        """``(mics, U, b)`` spectra (and conjugates, if at hand) -> ``(P, U, b)`` cross-spectra."""
        n_pairs = self.pair_i.size
        cross = np.empty((n_pairs, *band.shape[1:]), dtype=band.dtype)
        if conj is None:
            conj = {j: np.conjugate(band[j]) for j in self._second_mics}
        for p in range(n_pairs):
            # With out= (never a temporary the multiply could reuse in place) numpy takes its
            # SIMD complex multiply, whose rounding (fused) every call here shares.
            np.multiply(band[self.pair_i[p]], conj[int(self.pair_j[p])], out=cross[p])
        return cross

    def _mean_power(self, band: np.ndarray, plan: _SharePlan) -> np.ndarray:
        """``(mics, U, b)`` C-contiguous spectra (or conjugates) -> ``(F, b)`` float64 power,
        mean over mics and K."""
        values = band.view(np.float32)
        squares = values * values  # re^2, im^2 interleaved
        # (re^2 + i im^2) * (1 - i) has real part re^2 + im^2, rounded once whether or not the
        # multiply is fused (the products by 1 are exact): the float32 re * re + im * im, in
        # one contiguous pass instead of two strided ones.
        mixed = squares.view(np.complex64) * np.complex64(1 - 1j)
        power = mixed.real.astype(np.float64)  # (mics, U, b)
        n_mics, n_k = band.shape[0], self.offsets.size
        # Summed mic by mic, sub-window by sub-window: np.sum's order over (mics, K). einsum
        # keeps that order when the mic axis has the largest stride and k its own (k_step > 0).
        terms = plan.subwindows(power, 1) if plan.k_step else None  # (mics, K, F, hi - lo)
        if terms is not None:
            total = np.einsum("mkfb->fb", terms)
        else:
            total = plan.take(power[0], 0).copy()
            for m in range(n_mics):
                for k in range(1 if m == 0 else 0, n_k):
                    total += plan.take(power[m], k)
        total /= n_mics * n_k
        return total

    def correlate(self, frames: np.ndarray) -> np.ndarray:
        """``(F, mics, frame)`` frames -> ``(F, P, K, D)`` normalized correlation in [-1, 1].

        With ``subwindow_combine = "average"`` the K axis has length 1: the sub-window
        cross-spectra are averaged first (a Welch estimate), then whitened or normalized.

        Plain mode is eq. 5: ``sum x_i(t) x_j(t - tau) / sqrt(sum x_i^2 sum x_j^2)``. PHAT mode
        whitens the cross-spectrum first (GCC-PHAT, or partly with ``phat_beta < 1``); its peak
        is then 1 for a pure delay. With ``onset_alpha > 0`` each bin is also weighted by its
        onset weight (:meth:`_onset_in_band`): after whitening in PHAT mode (the peak stays 1),
        as is in plain mode (frames of reverberant tail give less evidence).
        """
        n_frames, n_pairs, n_k = frames.shape[0], self.pair_i.size, self.offsets.size
        k_out = 1 if self.average else n_k
        if n_frames == 0:
            return np.zeros((0, n_pairs, k_out, self.n_states))
        plan = self._plan(frames)
        padded = self._load(frames, plan)  # (mics, U, nfft)
        # float32 spectra: twice the FFT speed, and 1e-7 relative error is far below the noise.
        spectra = scipy.fft.rfft(padded, axis=-1)  # (mics, U, bins)
        if self.phat and not self.onset_alpha:
            return self._correlate_phat(spectra, plan, None)
        band, conj = self._band(spectra)  # (mics, U, hi - lo)
        onset = self._onset_in_band(self._mean_power(band, plan)) if self.onset_alpha else None
        if self.phat:
            return self._correlate_phat(spectra, plan, onset)
        sub = padded[..., : self.n_sub]
        lo, hi = self._lo, self._hi
        cross = self._cross(band, conj)  # (P, U, hi - lo)
        cross_re = cross.view(np.float32)  # (P, U, 2 (hi - lo)): re, im interleaved
        if self.average:
            # Normalize each sub-window (eq. 5) and average them in one pass over the spectra.
            energy = np.einsum("mun,mun->mu", sub, sub)  # (mics, U)
            norm = np.sqrt(energy[self.pair_i] * energy[self.pair_j])
            # Silent sub-windows have no correlation at all: 0, not 0/0.
            inv = (np.where(norm > 0, 1.0 / np.where(norm > 0, norm, 1.0), 0.0) / n_k).astype(
                np.float32
            )  # (P, U)
            # Scaling re and im by a real factor is exactly the complex product by (factor + 0j).
            # einsum sums over k in order, a product then an add each, as a loop over k would.
            cross_k, inv_k = plan.subwindows(cross_re, 1), plan.subwindows(inv, 1)
            if cross_k is not None and inv_k is not None:
                mean = np.einsum("pkfb,pkf->fpb", cross_k, inv_k)  # (F, P, 2 (hi - lo))
            else:
                mean = (plan.take(cross_re, 0, 1) * plan.take(inv, 0, 1)[..., None]).transpose(
                    1, 0, 2
                )
                for k in range(1, n_k):
                    term = plan.take(cross_re, k, 1) * plan.take(inv, k, 1)[..., None]
                    mean += term.transpose(1, 0, 2)
            rows = self._band_rows(n_frames * n_pairs)
            target = rows.view(np.float32).reshape(n_frames, n_pairs, -1)[..., 2 * lo : 2 * hi]
            if onset is not None:
                # Not renormalized: a frame that is mostly reverberant tail gives less evidence.
                # (In the band, onset * band is onset itself.)
                np.multiply(mean, np.repeat(onset, 2, axis=1)[:, None, :], out=target)
            else:
                target[...] = mean
            inverse = scipy.fft.irfft(rows, axis=-1, n=self.nfft)  # (F * P, nfft)
            return self._finish(inverse, (n_frames, n_pairs, 1), 1.0)
        # np.sum(sub * sub): squares of whole padded rows (the zeros too: one contiguous pass),
        # then the same pairwise sum over each row's n_sub samples.
        energy = np.add.reduce((padded * padded)[..., : self.n_sub], axis=-1)  # (mics, U)
        norm = np.sqrt(energy[self.pair_i] * energy[self.pair_j])
        # Silent sub-windows have no correlation at all: 0, not 0/0. numpy divides a complex
        # by (norm + 0j) as re * (1 / norm), im * (1 / norm); so does this (einsum: one
        # product per element, with less overhead per row than a broadcast multiply).
        recip = np.float32(1.0) / np.where(norm > 0, norm, np.inf)  # (P, U)
        cross = np.einsum("pub,pu->pub", cross_re, recip).view(np.complex64)
        if onset is None:
            # Every frame's sub-window k is an inverse FFT shared by its other occurrences.
            if self._band_limited:
                rows = self._band_rows(n_pairs * plan.n_rows)
                rows.reshape(n_pairs, plan.n_rows, -1)[..., lo:hi] = cross
            else:
                rows = cross.reshape(n_pairs * plan.n_rows, -1)
            inverse = scipy.fft.irfft(rows, axis=-1, n=self.nfft)  # (P * U, nfft)
            lags = self._coarse(inverse).reshape(n_pairs, plan.n_rows, -1)
            if self.upsample == 1:
                np.clip(lags, -1.0, 1.0, out=lags)  # before the float64 copy: same values
                # numpy sums over K (the likelihood, the engine's mean) in order, unless K is the
                # innermost axis and K >= 8 (pairwise then). The direct gather gave lag-major
                # memory, K innermost; keep it when it matters, else C order (faster sums).
                if n_k >= 8:
                    corr = np.empty((self.n_states, n_frames, n_pairs, n_k)).transpose(1, 2, 3, 0)
                else:
                    corr = np.empty((n_frames, n_pairs, n_k, self.n_states))
                for k in range(n_k):
                    corr[:, :, k] = plan.take(lags, k, 1).transpose(1, 0, 2)
                return corr
            coarse = np.empty((n_frames, n_pairs, n_k, lags.shape[-1]))
            for k in range(n_k):
                coarse[:, :, k] = plan.take(lags, k, 1).transpose(1, 0, 2)
            return np.clip(self._interpolate(coarse), -1.0, 1.0)
        # Onset weights differ per frame: each frame's sub-windows are weighted apart.
        rows = self._band_rows(n_frames * n_pairs * n_k)
        target = rows.reshape(n_frames, n_pairs, n_k, -1)[..., lo:hi]
        for k in range(n_k):
            cross_k = plan.take(cross, k, 1).transpose(1, 0, 2)  # (F, P, hi - lo)
            np.multiply(cross_k, onset[:, None, :], out=target[:, :, k])
        inverse = scipy.fft.irfft(rows, axis=-1, n=self.nfft)
        return self._finish(inverse, (n_frames, n_pairs, n_k), 1.0)

    def _correlate_phat(
        self, spectra: np.ndarray, plan: _SharePlan, onset_in_band: np.ndarray | None
    ) -> np.ndarray:
        """PHAT (or PHAT-beta) whitening of the per-frame cross-spectra -> ``(F, P, K, D)``."""
        n_frames, n_k = plan.rows.shape
        shared = self._cross(spectra, None)  # (P, U, bins)
        cross = np.stack(
            [plan.take(shared, k, 1).transpose(1, 0, 2) for k in range(n_k)], axis=2
        )  # (F, P, K, bins)
        if self.average:
            cross = cross.sum(axis=2, keepdims=True) / n_k
        onset = None
        if onset_in_band is not None:
            onset = np.zeros((n_frames, spectra.shape[-1]), dtype=np.float32)
            onset[:, self._lo : self._hi] = onset_in_band
        scale = self._scale
        if self.beta == 1.0 and onset is None:
            power = cross.real * cross.real + cross.imag * cross.imag
            # Bins with no energy carry no phase information: weight them zero, not 1/eps.
            cross *= np.where(power > 1e-30, 1.0 / np.sqrt(np.maximum(power, 1e-30)), 0.0)
            cross *= self._phat_weight
        else:
            power = cross.real * cross.real + cross.imag * cross.imag
            live = power > 1e-30
            power = np.maximum(power, 1e-30)
            # Whiten (wholly or partly), then weight the bins by band (and onset).
            weight = self._phat_weight if onset is None else onset[:, None, None, :] * self.band
            cross *= np.where(live, power ** (-0.5 * self.beta), 0.0) * weight
            # What is left of each bin's magnitude, |cross|^(1 - beta), times its onset weight:
            # their sum over the whole spectrum is the peak of a pure delay, so dividing by it
            # scales that peak to 1.
            left = np.where(live, power ** (0.5 - 0.5 * self.beta), 0.0)
            if onset is not None:
                left *= onset[:, None, None, :]
            total = np.einsum("...b,b->...", left, self._twin_band)
            scale = self.nfft / np.maximum(total, 1e-30)[..., None].astype(np.float64)
        inverse = scipy.fft.irfft(cross, axis=-1, n=self.nfft)
        return self._finish(inverse.reshape(-1, self.nfft), cross.shape[:3], scale)

    def _coarse(self, inverse: np.ndarray) -> np.ndarray:
        """``(rows, nfft)`` inverse FFTs -> ``(rows, C)`` float32 values at the coarse lags."""
        return inverse[:, self._coarse_index]

    def _finish(
        self, inverse: np.ndarray, lead: tuple[int, ...], scale: float | np.ndarray
    ) -> np.ndarray:
        """``(rows, nfft)`` inverse FFTs -> ``lead + (D,)`` correlation, scaled and clipped."""
        if self.upsample == 1:
            corr = self._coarse(inverse).astype(np.float64).reshape(*lead, -1)
            if not (isinstance(scale, float) and scale == 1.0):
                corr *= scale
            return np.clip(corr, -1.0, 1.0, out=corr)
        # Whole lags first, one column per row: the interpolation then runs along rows.
        half = self._coarse_index.size // 2  # the whole lags -H..-1 wrap to the end
        coarse_t = np.empty((self._coarse_index.size, inverse.shape[0]))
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

    def _onset_in_band(self, power: np.ndarray) -> np.ndarray:
        """``(F, band bins)`` float64 mean power -> ``(F, band bins)`` float32 onset weights."""
        if not power.shape[1]:
            return np.zeros(power.shape, dtype=np.float32)  # an empty band: nothing to weigh
        a = self.onset_decay
        prev = np.zeros(power.shape[1]) if self._recent is None else self._recent
        # smoothed[f] = a * smoothed[f - 1] + (1 - a) * power[f], its state carried over between
        # calls (the same arithmetic whatever the split); recent[f] is smoothed[f - 1], the
        # power before frame f. A loop over frames, each a vector over bins: the same products
        # and sums as scipy.signal.lfilter([1 - a], [1, -a], ...), without importing
        # scipy.signal (half a second at every start).
        fresh = power * (1.0 - a)
        n = power.shape[0]
        recent = np.empty_like(power)
        if n:
            recent[0] = prev
            for f in range(1, n):
                np.multiply(recent[f - 1], a, out=recent[f])
                recent[f] += fresh[f - 1]
            self._recent = recent[n - 1] * a + fresh[n - 1]
        # A bin with no power now has no onset (weight 0, never 0/0).
        # 1 - alpha * recent / max(power, 1e-30), in that order, in place.
        recent *= self.onset_alpha
        recent /= np.maximum(power, 1e-30)
        weight = np.subtract(1.0, recent, out=recent)
        return np.clip(weight, 0.0, 1.0, out=weight).astype(np.float32)

    def _interpolate(self, coarse: np.ndarray) -> np.ndarray:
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
        if self._polyphase is None:
            fine = np.empty((1, self.n_states, n_rows))
            for d0, d1, n0, n1, weights in self._interp_blocks:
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
            windows = _strided(coarse_t, first * row, shape, strides)
            return np.einsum("jmr,jp->pmr", windows, self._joint_taps, out=fine)
        for r, (first, states, taps) in enumerate(self._polyphase):
            # windows[j, m] = coarse_t[first + m + j]: all of phase r's states at once, so
            # each tap is one loop over (states x rows) contiguous values.
            shape, strides = (taps.size, states, n_rows), (row, row, coarse_t.strides[1])
            windows = _strided(coarse_t, first * row, shape, strides)
            np.einsum("jmr,j->mr", windows, taps, out=fine[r, :states])
            fine[r, states:] = 0.0
        return fine


def _sum_subwindows(values: np.ndarray) -> np.ndarray:
    """``(F, P, K, D)`` -> ``(F, P, D)``: ``np.sum(values, axis=2)``, bit for bit.

    In C order np.sum adds the K terms one after the other, and so does einsum (one loop over
    D per term), in one cheaper call. In other layouts (K innermost: pairwise) keep np.sum.
    """
    if values.flags.c_contiguous and values.shape[3] > 1:
        return np.einsum("fpkd->fpd", values)
    return np.sum(values, axis=2)


def likelihood_from_correlation(
    corr: np.ndarray, valid: np.ndarray, config: EngineConfig
) -> np.ndarray:
    """``(F, P, K, D)`` correlations -> ``(F, P, D)`` likelihood, summing to 1 over valid states.

    A correlation is not a probability: it can be negative. Two mappings:

    - ``clip`` (paper mode): ``max(rho, 0) + floor``. The paper uses rho itself as the likelihood;
      a negative value (anti-phase) is no evidence for that delay, and the small floor keeps one
      bad sub-window from zeroing a state for good.
    - ``exp``: ``exp((rho - max rho) / T)``, a tempered likelihood. It is positive everywhere and
      monotone in rho, and T sets how much one frame may move the posterior, so reverberant
      frames with several near-equal peaks do not overrule the prior.

    With ``subwindow_combine = "product"`` (paper mode) the K sub-windows are K observations of
    one delay (the motion model holds it constant within a frame), so their likelihoods multiply.
    With ``"average"`` the correlator already averaged them into one observation (K axis of 1).
    """
    if config.likelihood == "clip":
        log_like = np.maximum(corr, 0.0)
        log_like += config.likelihood_floor
        log_like = _sum_subwindows(np.log(log_like, out=log_like))  # (F, P, D)
    elif corr.shape[2] == 1:
        log_like = corr[:, :, 0] / config.likelihood_temperature  # a sum of one term
    else:
        log_like = _sum_subwindows(corr / config.likelihood_temperature)
    # Invalid states get -inf (exp: 0). Adding 0 leaves the valid ones exactly as they are.
    # C order from here on, as np.where gave: the sums over D below then run along rows.
    mask = np.where(valid, 0.0, -np.inf)
    if log_like.flags.c_contiguous:
        log_like += mask
    else:
        log_like = np.add(log_like, mask, order="C")
    log_like -= log_like.max(axis=2, keepdims=True)
    like = np.exp(log_like, out=log_like)
    like /= like.sum(axis=2, keepdims=True)
    return like
