"""Azimuth tracker: a grid Bayes filter over (speed, azimuth), on top of the per-frame L(theta).

This stage is not in the paper. The paper filters each pair's delay on its own and then maps
the delays to an azimuth; here the evidence of all pairs is first combined per frame into
L(theta) (see :class:`sslviz.engine.localization.GridLocalizer`) and then filtered over time in
azimuth, where the pairs' evidence is consistent by construction. The state is a joint
distribution over azimuth (the localization grid) and angular speed (a few constant-speed
hypotheses), so a moving source is followed without the lag a random-walk model has:

- prediction, every ``predict_every`` frames (the motion model's time step): each speed slice
  moves by ``speed * step`` and is blurred by a Gaussian of ``sigma_deg * sqrt(frames per
  step)`` (one circular convolution, done in the Fourier domain); with probability
  ``switch_prob`` per frame the speed changes to any other, with ``drift_prob`` to a
  neighbouring one (so speeds between the grid's are followed without a steady lag), drifting
  away from standstill ``drift_away`` times less often than towards it; every state keeps at
  least ``floor / states`` of the mass, so a wrong lock can be left again quickly;
- update, every frame: times ``exp(weight * log_evidence)``; a frame of weight 0 (silence) adds
  nothing, so a moving source keeps moving through pauses.

The prediction is the costly part (two small FFTs), hence the option of a coarser motion step
than the frame hop; the step is aligned to absolute frame numbers, so any split of the stream
gives the same result. Shapes: V speeds, A azimuths, F frames.
"""

from __future__ import annotations

import numpy as np
import scipy.fft


def public_r2c(
    a: np.ndarray, axes: tuple[int], forward: bool, inorm: int, out: np.ndarray, nthreads: int
) -> np.ndarray:
    """``pypocketfft.r2c`` as the tracker calls it (forward, no scaling, into ``out``), public."""
    out[...] = scipy.fft.rfft(a, axis=axes[0])
    return out


def public_c2r(
    a: np.ndarray, axes: tuple[int], n: int, forward: bool, inorm: int, out: None, nthreads: int
) -> np.ndarray:
    """``pypocketfft.c2r`` as the tracker calls it (inverse, scaled by 1 / n), public."""
    return scipy.fft.irfft(a, n=n, axis=axes[0])


# Private: scipy.fft.rfft / irfft's own transforms (the same numbers) without their dispatch.
# Measured cost of the public ones: +8 ms per 60 s of best mode, tracker +25 %, engine +3-5 %.
# tests/test_tracker_fft.py fails if SciPy moves these or changes their positional arguments.
try:
    from scipy.fft._pocketfft.pypocketfft import c2r as _c2r
    from scipy.fft._pocketfft.pypocketfft import r2c as _r2c
except ImportError:  # pragma: no cover - a SciPy without this private module
    _r2c, _c2r = public_r2c, public_c2r


class AzimuthTracker:
    """Joint (speed, azimuth) grid filter; the azimuth grid is circular with ``step_deg`` bins."""

    def __init__(
        self,
        n_azimuths: int,
        step_deg: float,
        frame_dt_s: float,
        sigma_deg: float,
        max_speed_dps: float,
        speed_step_dps: float,
        switch_prob: float,
        floor: float,
        predict_every: int = 1,
        drift_prob: float = 0.0,
        drift_away: float = 1.0,
    ) -> None:
        n_side = int(round(max_speed_dps / speed_step_dps)) if speed_step_dps > 0 else 0
        self.speeds_dps = np.arange(-n_side, n_side + 1) * speed_step_dps  # (V,)
        n_speeds = self.speeds_dps.size
        self.n_azimuths = n_azimuths
        self.predict_every = every = max(int(predict_every), 1)
        # Fourier-domain kernel of "move by speed * step, then blur": a phase ramp times the
        # transform of a (periodized) Gaussian, one row per speed.
        k = np.arange(n_azimuths // 2 + 1)
        shift_bins = self.speeds_dps * frame_dt_s * every / step_deg
        sigma_bins = sigma_deg * np.sqrt(every) / step_deg
        blur = np.exp(-2.0 * (np.pi * k / n_azimuths * sigma_bins) ** 2)
        ramp = np.exp(-2j * np.pi * k[None, :] * shift_bins[:, None] / n_azimuths)
        # Speed changes over one step, as a (V, V) matrix from row speed to column speed: to any
        # other speed with p_switch (a new movement), to a neighbouring one with p_drift (speed
        # drifting between the grid's hypotheses, so that speeds between them are followed).
        self.transition = speed_transition(
            n_speeds, 1.0 - (1.0 - switch_prob) ** every, min(drift_prob * every, 0.5), drift_away
        )
        self._kernel = blur[None, :] * ramp  # (V, A/2 + 1)
        # The mix is real, so it is applied to the spectrum's (re, im) pairs as one real matmul
        # at half the work of the complex one: with a zero imaginary part the complex product
        # only adds exact zeros, and the numbers are the same (checked bit for bit against it).
        self._mix = np.ascontiguousarray(self.transition.T)  # (V, V)
        self._floor = floor / (n_speeds * n_azimuths)
        # Scratch of the prediction, reused: (A,) scale, (V, A) scaled state, 2 x (V, A/2 + 1).
        n_bins = n_azimuths // 2 + 1
        self._scale = np.empty(n_azimuths)
        self._scaled = np.empty((n_speeds, n_azimuths))
        self._spec = np.empty((n_speeds, n_bins), dtype=np.complex128)
        self._mixed = np.empty((n_speeds, n_bins), dtype=np.complex128)
        self._work_frames = np.empty((0, n_azimuths))
        self._work_marginals = np.empty((0, n_azimuths))
        self.reset()

    def reset(self) -> None:
        n = self.speeds_dps.size * self.n_azimuths
        # The state as of the last prediction; the evidence since then is kept apart as one
        # product over azimuth (it is the same for every speed), so frames between predictions
        # cost a few vectorized operations and no Python loop.
        self.state = np.full((self.speeds_dps.size, self.n_azimuths), 1.0 / n)
        self._pending = np.ones(self.n_azimuths)
        self._marginal = self.state.sum(axis=0)
        self.has_evidence = False
        self.next_frame = 0

    def _work(self, n_rows: int) -> tuple[np.ndarray, np.ndarray]:
        """Scratch for ``n_rows`` steps: ``(rows * every, A)`` frames, ``(rows, A)`` marginals.

        Kept from call to call: measured faster than fresh arrays (the memory stays in cache).
        """
        if self._work_frames.shape[0] < n_rows * self.predict_every:
            self._work_frames = np.empty((n_rows * self.predict_every, self.n_azimuths))
            self._work_marginals = np.empty((n_rows, self.n_azimuths))
        return self._work_frames[: n_rows * self.predict_every], self._work_marginals[:n_rows]

    def run(self, log_evidence: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step through F frames: ``log_evidence`` ``(F, A)``, ``weight`` ``(F,)`` in [0, 1].

        Returns ``(posterior, has_evidence)``: ``(F, A)`` the azimuth marginal (sums to 1) and
        ``(F,)`` whether any frame so far (this call or before) carried evidence.
        """
        n_frames = log_evidence.shape[0]
        n_az, every, first = self.n_azimuths, self.predict_every, self.next_frame
        w = np.asarray(weight, dtype=np.float64)
        seen = np.logical_or.accumulate(w > 0) | self.has_evidence
        if not n_frames:
            return np.zeros((0, n_az)), seen
        # Predictions happen before the frames whose absolute number is a multiple of `every`.
        # The frames are laid out in whole motion steps, (rows, every, A), the first row
        # starting `offset` slots before this call's first frame: the slot just before it holds
        # the product pending from the previous call and the earlier ones 1, so one running
        # product along each row continues it exactly (1 * x is x).
        offset = first % every
        n_rows = -(-(offset + n_frames) // every)
        end = offset + n_frames
        slots, marginals = self._work(n_rows)
        like = slots[offset:end]
        # Element-wise over frames, so the same whatever the block split. Weight 0 gives
        # exactly 1: a silent frame leaves the state as it is.
        np.subtract(log_evidence, np.maximum.reduce(log_evidence, axis=1, keepdims=True), out=like)
        np.multiply(like, w[:, None], out=like)
        np.exp(like, out=like)
        if offset:
            slots[: offset - 1] = 1.0
            slots[offset - 1] = self._pending
        slots[end:] = 1.0
        # Between two predictions the evidence is the same for every speed, so its running
        # product over each step is computed for all steps at once: a loop over the slots of
        # a step (np.cumprod along the middle axis is several times slower).
        rows = slots.reshape(n_rows, every, n_az)
        for j in range(1, every):
            np.multiply(rows[:, j], rows[:, j - 1], out=rows[:, j])
        step_products = rows[:, every - 1]  # (rows, A): the evidence over each whole step
        # The predictions themselves, one per row that starts in this call; marginals[r] is
        # the azimuth marginal of the prediction that row r's frames follow.
        state, pending, marginal = self.state, self._pending, self._marginal
        if offset:
            marginals[0] = marginal
        scale, scaled, spec, mixed = self._scale, self._scaled, self._spec, self._mixed
        spec_re, mixed_re = spec.view(np.float64), mixed.view(np.float64)  # (V, 2 * bins)
        kernel, mix, floor = self._kernel, self._mix, self._floor
        # Bound once: the prediction works on small arrays, where per-call overhead counts.
        multiply, divide, maximum, matmul = np.multiply, np.divide, np.maximum, np.matmul
        add_reduce, r2c, c2r, axes = np.add.reduce, _r2c, _c2r, (1,)
        for r in range(1 if offset else 0, n_rows):
            if r:
                pending = step_products[r - 1]
            # The evidence since the last prediction, normalized: the state's total after it
            # is the marginal times the pending product, summed over azimuth. (Not np.dot: BLAS
            # may round differently with the operands' alignment.)
            divide(pending, add_reduce(multiply(marginal, pending, out=scale)), out=scale)
            multiply(state, scale, out=scaled)
            r2c(scaled, axes, True, 0, spec, 1)
            multiply(spec, kernel, out=spec)
            # Fixed (V, V) @ (V, 2 bins) shapes: the same rounding whatever the block split.
            matmul(mix, spec_re, out=mixed_re)
            state = c2r(mixed, axes, n_az, False, 2, None, 1)
            # The floor also removes the small negative ripple of the fractional shifts.
            maximum(state, floor, out=state)
            marginal = add_reduce(state, 0, None, marginals[r])
        self._pending = slots[end - 1].copy()
        self._marginal = marginal.copy()  # a row of the reused scratch
        # Each frame: the marginal of its step's prediction times its running product,
        # normalized (into a new array: the scratch is reused by the next call).
        np.multiply(rows, marginals[:, None, :], out=rows)
        posterior = np.divide(like, add_reduce(like, axis=1, keepdims=True))
        self.has_evidence = bool(seen[-1])
        self.state = state
        self.next_frame = first + n_frames
        return posterior, seen


def speed_transition(
    n_speeds: int, p_switch: float, p_drift: float, away: float = 1.0
) -> np.ndarray:
    """``(V, V)`` row-stochastic speed transition over a symmetric speed grid (0 in the middle).

    To any other speed with ``p_switch`` (shared evenly); to each neighbour on the grid with
    ``p_drift / 2``, times ``away`` for the neighbour farther from standstill (``away < 1``: a
    mild pull towards 0, so a static source is not taken for a slowly moving one).
    """
    m = np.zeros((n_speeds, n_speeds))
    if n_speeds == 1:
        return np.ones((1, 1))
    m += p_switch / (n_speeds - 1)
    np.fill_diagonal(m, 0.0)
    mid = (n_speeds - 1) / 2
    for v in range(n_speeds):
        for u in (v - 1, v + 1):
            if 0 <= u < n_speeds:
                m[v, u] += 0.5 * p_drift * (away if abs(u - mid) > abs(v - mid) else 1.0)
    np.fill_diagonal(m, 1.0 - m.sum(axis=1))
    return m
