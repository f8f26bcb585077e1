"""Delay states and the measurement likelihood (eq. 5 as ``P(z | X = tau)``)."""

from __future__ import annotations

import numpy as np

from sslviz.engine.config import EngineConfig


def lag_states(max_lag_samples: int, lag_step_samples: float) -> np.ndarray:
    """``(D,)`` delay states ``-L, -L + step, ..., L`` in samples."""
    n_side = int(round(max_lag_samples / lag_step_samples))
    return np.arange(-n_side, n_side + 1) * lag_step_samples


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
