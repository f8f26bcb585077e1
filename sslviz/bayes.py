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


class DelayBayesFilter:
    """One independent filter per pair, stepped together: state ``(P, D)``, rows sum to 1.

    ``valid`` ``(P, D)`` marks the states a pair can take (|lag| <= its own maximum + margin);
    the others keep probability 0.
    """

    def __init__(self, lags_samples: np.ndarray, valid: np.ndarray, sigma_samples: float) -> None:
        self.transition = gaussian_transition(lags_samples, sigma_samples)
        self.valid = valid.astype(np.float64)
        self.reset()

    def reset(self) -> None:
        self.posterior = self.valid / self.valid.sum(axis=1, keepdims=True)

    def run(self, likelihood: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step through F frames. ``likelihood`` ``(F, P, D)``, ``active`` ``(F,)`` bool.

        Returns ``(prior, posterior)``, each ``(F, P, D)``. An inactive frame carries no
        measurement and the source is taken not to move in silence: prior = posterior = previous.
        """
        priors = np.empty_like(likelihood)
        posteriors = np.empty_like(likelihood)
        post = self.posterior
        transition = self.transition
        # The prediction leaks a little mass onto invalid states; the likelihood is 0 there, so
        # the posterior is unaffected, and the stored priors are masked afterwards in one go.
        for f in range(likelihood.shape[0]):
            if not active[f]:
                priors[f] = post
                posteriors[f] = post
                continue
            prior = np.matmul(post, transition, out=priors[f])
            post = np.multiply(prior, likelihood[f], out=posteriors[f])
            post /= post.sum(axis=1, keepdims=True)
        priors *= self.valid
        priors /= priors.sum(axis=2, keepdims=True)
        self.posterior = post
        return priors, posteriors
