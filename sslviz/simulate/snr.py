"""Signal-to-noise ratio of a simulated recording, measured at mic 0."""

from __future__ import annotations

import math

import numpy as np

from sslviz.errors import SslvizError


def scale_to_snr(
    speech_img: np.ndarray, noise: np.ndarray, mask: np.ndarray, snr_db: float
) -> np.ndarray:
    """``noise`` ``(n, n_mics)`` scaled in place so that speech power over the ``mask`` samples
    of mic 0 over noise power at mic 0 is ``snr_db`` dB; returns it."""
    if not np.any(mask):
        raise SslvizError("simulate: the source has no speech-active samples to set the SNR")
    p_speech = float(np.mean(speech_img[mask, 0] ** 2))
    p_noise = float(np.mean(noise[:, 0] ** 2))
    noise *= math.sqrt(p_speech / (p_noise * 10.0 ** (snr_db / 10.0)))
    return noise
