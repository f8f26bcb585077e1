"""Azimuth tracker: a grid Bayes filter over (speed, azimuth), on top of the per-frame L(theta).

This stage is not in the paper. The paper filters each pair's delay on its own and then maps
the delays to an azimuth; here the evidence of all pairs is first combined per frame into
L(theta) (see :class:`sslviz.localization.GridLocalizer`) and then filtered over time in azimuth,
where the pairs' evidence is consistent by construction. The state is a joint distribution over
azimuth (the localization grid) and angular speed (a few constant-speed hypotheses), so a moving
source is followed without the lag a random-walk model has:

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
        self._mix = np.ascontiguousarray(self.transition.T).astype(np.complex128)
        self._floor = floor / (n_speeds * n_azimuths)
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

    def run(self, log_evidence: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step through F frames: ``log_evidence`` ``(F, A)``, ``weight`` ``(F,)`` in [0, 1].

        Returns ``(posterior, has_evidence)``: ``(F, A)`` the azimuth marginal (sums to 1) and
        ``(F,)`` whether any frame so far (this call or before) carried evidence.
        """
        n_frames = log_evidence.shape[0]
        n_az, every, first = self.n_azimuths, self.predict_every, self.next_frame
        w = np.asarray(weight, dtype=np.float64)
        seen = np.logical_or.accumulate(w > 0) | self.has_evidence
        # Element-wise over frames, so the same whatever the block split. Weight 0 gives
        # exactly 1: a silent frame leaves the state as it is.
        like = np.exp(w[:, None] * (log_evidence - log_evidence.max(axis=1, keepdims=True)))
        # Predictions happen before the frames whose absolute number is a multiple of `every`.
        # Between two of them the evidence is the same for every speed, so its running product
        # over each motion step is computed for all frames at once: the head continues the
        # product pending from the previous call, then whole steps, then a partial tail.
        head = min((-first) % every, n_frames)
        n_whole = (n_frames - head) // every
        parts = []
        if head:
            parts.append(np.cumprod(np.concatenate([self._pending[None], like[:head]]), axis=0)[1:])
        body = like[head : head + n_whole * every].reshape(n_whole, every, n_az)
        parts.append(np.cumprod(body, axis=1).reshape(-1, n_az))
        parts.append(np.cumprod(like[head + n_whole * every :], axis=0))
        running = np.concatenate(parts) if n_frames else np.zeros((0, n_az))
        # The predictions themselves, one per step that starts in this call.
        starts = np.arange(head, n_frames, every)
        marginals = np.empty((starts.size + 1, n_az))
        marginals[0] = self._marginal
        state, pending = self.state, self._pending
        kernel, mix, floor = self._kernel, self._mix, self._floor
        for k, f in enumerate(starts):
            if f > 0:
                pending = running[f - 1]
            # The evidence since the last prediction, normalized: the state's total after it
            # is the marginal times the pending product, summed over azimuth. (Not np.dot: BLAS
            # may round differently with the operands' alignment.)
            state = state * (pending / np.sum(marginals[k] * pending))
            spec = scipy.fft.rfft(state, axis=1)
            spec *= kernel
            # Fixed (V, V) @ (V, bins) shapes: the same rounding whatever the block split.
            spec = mix @ spec
            state = scipy.fft.irfft(spec, n=n_az, axis=1)
            # The floor also removes the small negative ripple of the fractional shifts.
            np.maximum(state, floor, out=state)
            np.sum(state, axis=0, out=marginals[k + 1])
        # Each frame: the marginal of its step's prediction times its running product.
        step = np.searchsorted(starts, np.arange(n_frames), side="right")
        out = running * marginals[step]
        out /= out.sum(axis=1, keepdims=True)
        if n_frames:
            self._pending = running[-1]
            self._marginal = marginals[-1]
            self.has_evidence = bool(seen[-1])
        self.state = state
        self.next_frame = first + n_frames
        return out, seen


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
