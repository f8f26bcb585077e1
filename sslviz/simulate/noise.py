"""Noise for simulated rooms: white per mic, or diffuse (point sources in the room + sensor noise).

Point-source kinds: ``babble`` (3 espeak-ng voices), ``pink``, ``white``, ``fan`` (low-tilted
broadband noise plus a blade-pass hum) and ``tv`` (one espeak-ng talker, loudspeaker band).
Every draw comes from the caller's generator, in a fixed order, so a seed gives the same noise.
Signals are float64, ``(n_samples,)`` per source or ``(n_samples, n_mics)`` at the mics.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
from scipy.signal import butter, lfilter, oaconvolve, sosfilt

from sslviz.simulate.phrases import speech_phrases

NoiseKind = Literal["babble", "pink", "white", "fan", "tv"]

NOISE_KINDS: tuple[NoiseKind, ...] = ("babble", "pink")
"""Default kinds of the ``noise="diffuse"`` point sources, cycled over the sources."""

SENSOR_NOISE_DB = -20.0
"""With ``noise="diffuse"``: level of the independent sensor noise relative to the diffuse part."""


def _pink(rng: np.random.Generator, n: int) -> np.ndarray:
    spec = np.fft.rfft(rng.standard_normal(n))
    f = np.arange(spec.shape[0], dtype=np.float64)
    f[0] = 1.0
    return np.fft.irfft(spec / np.sqrt(f), n)


def _babble(rng: np.random.Generator, n: int, fs: int, n_voices: int = 3) -> np.ndarray:
    out = np.zeros(n)
    for _ in range(n_voices):
        x, _ = speech_phrases(fs, n / fs, gap_s=0.1, seed=int(rng.integers(2**31)), lead_s=0.0)
        out += np.roll(x[:n], int(rng.integers(n)))
    return out


def _fan(rng: np.random.Generator, n: int, fs: int) -> np.ndarray:
    """A fan: broadband noise tilted to the low end (pink through a 1-pole low-pass at ~1 kHz)
    plus a wobbling blade-pass hum (fundamental 40..120 Hz, 8 harmonics at 1/k) at -6 dB."""
    broad = _pink(rng, n)
    a = math.exp(-2 * math.pi * 1000.0 / fs)
    broad = lfilter([1.0 - a], [1.0, -a], broad)
    broad /= max(float(np.sqrt(np.mean(broad * broad))), 1e-12)
    t = np.arange(n) / fs
    f0 = rng.uniform(40.0, 120.0)
    wobble = 1.0 + 0.01 * np.sin(2 * np.pi * rng.uniform(0.2, 1.0) * t)
    phase = 2 * np.pi * f0 * np.cumsum(wobble) / fs
    hum = np.zeros(n)
    for k in range(1, 9):
        hum += np.sin(k * phase + rng.uniform(0, 2 * np.pi)) / k
    hum /= max(float(np.sqrt(np.mean(hum * hum))), 1e-12)
    return broad + 0.5 * hum


def _tv(rng: np.random.Generator, n: int, fs: int) -> np.ndarray:
    """A TV: one espeak-ng talker with short pauses, through a 150..6000 Hz loudspeaker band."""
    x, _ = speech_phrases(fs, n / fs, gap_s=0.15, seed=int(rng.integers(2**31)), lead_s=0.0)
    sos = butter(2, (150.0, min(6000.0, 0.45 * fs)), btype="bandpass", fs=fs, output="sos")
    return np.asarray(sosfilt(sos, x[:n]))


def point_source_signal(rng: np.random.Generator, kind: NoiseKind, n: int, fs: int) -> np.ndarray:
    """``(n,)`` signal of one noise point source of ``kind``, unit RMS."""
    if kind == "babble":
        x = _babble(rng, n, fs)
    elif kind == "pink":
        x = _pink(rng, n)
    elif kind == "fan":
        x = _fan(rng, n, fs)
    elif kind == "tv":
        x = _tv(rng, n, fs)
    else:
        x = rng.standard_normal(n)
    return x / max(float(np.sqrt(np.mean(x * x))), 1e-12)


def white_noise(rng: np.random.Generator, n: int, n_mics: int) -> np.ndarray:
    """``(n, n_mics)`` independent unit-variance white noise per mic."""
    return rng.standard_normal((n, n_mics))


def diffuse_noise(
    rng: np.random.Generator,
    n: int,
    n_mics: int,
    fs: int,
    kinds: Sequence[NoiseKind],
    rirs: Sequence[np.ndarray],
) -> np.ndarray:
    """``(n, n_mics)`` point sources heard through the room, plus sensor noise.

    Source ``k`` is of kind ``kinds[k % len(kinds)]`` and ``rirs[k]`` is its ``(length, n_mics)``
    RIR. Independent white sensor noise :data:`SENSOR_NOISE_DB` below the sum is added.
    """
    out = np.zeros((n, n_mics))
    for k, rir in enumerate(rirs):
        x = point_source_signal(rng, kinds[k % len(kinds)], n, fs)
        out += oaconvolve(x[:, None], rir, axes=0)[:n]
    p_diffuse = float(np.mean(out**2))
    sensor = rng.standard_normal((n, n_mics))
    out += sensor * math.sqrt(p_diffuse * 10.0 ** (SENSOR_NOISE_DB / 10.0))
    return out
