"""Discrete Bayes filter over the delay state of each pair (paper eq. 3, 4, 6)."""

from __future__ import annotations

import numpy as np


def gaussian_transition(lags_samples: np.ndarray, sigma_samples: float) -> np.ndarray:
    """``(D, D)`` motion model P(x_t = lags[b] | x_{t-1} = lags[a]) at row a, column b (eq. 3).

    Each row is a Gaussian of standard deviation ``sigma_samples`` around the previous state,
    normalized over the states, so ``prior = posterior @ T`` is eq. 4.
    """
    diff = lags_samples[None, :] - lags_samples[:, None]
    kernel = np.exp(-0.5 * (diff / sigma_samples) ** 2)
    return kernel / kernel.sum(axis=1, keepdims=True)


# The running posterior is kept unnormalized and rescaled only every this many frames (counted
# from the stream's start, so any block split rescales at the same frames), and at any frame
# whose likelihood falls below RESCALE_BELOW somewhere: a frame shrinks the mass by at most
# about its smallest likelihood, so it cannot underflow in between.
RESCALE_EVERY_FRAMES = 16
RESCALE_BELOW = 1e-15


class DelayBayesFilter:
    """One independent filter per pair, stepped together: state ``(P, D)``, one row per pair.

    :meth:`run` returns priors and posteriors whose rows sum to 1; the state carried between
    frames (``posterior``) is the same up to one scale factor per pair.

    ``valid`` ``(P, D)`` marks the states a pair can take (|lag| <= its own maximum + margin);
    the others keep probability 0.
    """

    def __init__(self, lags_samples: np.ndarray, valid: np.ndarray, sigma_samples: float) -> None:
        self.transition = gaussian_transition(lags_samples, sigma_samples)
        self.valid = valid.astype(np.float64)
        self._all_valid = bool(valid.all())
        self.reset()

    def reset(self) -> None:
        # The last frame's posterior, up to one scale factor per pair (see RESCALE_EVERY_FRAMES).
        self.posterior = self.valid / self.valid.sum(axis=1, keepdims=True)
        self.next_frame = 0

    def run(self, likelihood: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step through F frames. ``likelihood`` ``(F, P, D)``, ``active`` ``(F,)`` bool.

        Returns ``(prior, posterior)``, each ``(F, P, D)``. An inactive frame carries no
        measurement and the source is taken not to move in silence: prior = posterior = previous.
        """
        priors = np.empty_like(likelihood)
        posteriors = np.empty_like(likelihood)
        post = self.posterior
        transition = self.transition
        multiply = np.multiply
        first = self.next_frame
        frames = np.arange(first, first + active.size)
        scored = likelihood if self._all_valid else np.where(self.valid > 0, likelihood, np.inf)
        lowest = scored.min(axis=(1, 2))
        rescale = ((frames % RESCALE_EVERY_FRAMES == 0) | (lowest < RESCALE_BELOW)).tolist()
        # Only the prediction and the update run per frame; normalizing (eq. 6's denominator)
        # commutes with both, so it is done for all frames at once afterwards. The prediction
        # leaks a little mass onto invalid states; the likelihood is 0 there, so the posterior
        # is unaffected, and the stored priors are masked afterwards too.
        for f in np.flatnonzero(active).tolist():
            # ndarray.dot with out=: the least call overhead; a fixed (P, D) @ (D, D) shape, so
            # the same BLAS rounding whatever the block split.
            prior = post.dot(transition, out=priors[f])
            post = multiply(prior, likelihood[f], out=posteriors[f])
            if rescale[f]:
                post /= post.sum(axis=1, keepdims=True)
        if not active.all():
            # Frames of silence hold the state: fill each from the last active frame before it.
            last = np.maximum.accumulate(np.where(active, np.arange(active.size), -1))
            idle = np.flatnonzero(~active)
            src = last[idle]
            held = np.where(src[:, None, None] >= 0, posteriors[np.maximum(src, 0)], self.posterior)
            priors[idle] = held
            posteriors[idle] = held
        if active.size:
            # Unnormalized, as the loop would carry it on: the same rounding for any split.
            self.posterior = posteriors[-1].copy()
        posteriors /= posteriors.sum(axis=2, keepdims=True)
        if not self._all_valid:
            priors *= self.valid
        priors /= priors.sum(axis=2, keepdims=True)
        self.next_frame = first + active.size
        return priors, posteriors
