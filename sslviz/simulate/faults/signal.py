"""Faults of one mic's signal: dead, clipped, DC offset, inverted, quieter, delayed, or not a
raw mic at all (a copy of another channel, the mean of the others)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sslviz.engine.geometry import ArrayGeometry
from sslviz.simulate.faults.records import FULL_SCALE, Expected, Fault, mic_channel


def _channel_fault(
    kind: str,
    description: str,
    audio: np.ndarray,
    geometry: ArrayGeometry,
    mic: int,
    change: Callable[[np.ndarray], np.ndarray],
    check: str,
) -> Fault:
    c = mic_channel(geometry, mic)
    out = np.array(audio, dtype=np.float64, copy=True)
    out[:, c] = change(out[:, c])
    expected = Expected((check,), (c,))
    return Fault(kind, f"channel {c} {description}", out, geometry, geometry, expected)


def dead_channel(
    audio: np.ndarray,
    geometry: ArrayGeometry,
    mic: int,
    below_db: float | None = None,
    seed: int = 0,
) -> Fault:
    """Mic ``mic`` is dead: digital silence, or with ``below_db`` only white electrical noise
    that many dB below the median mic's RMS."""
    if below_db is None:
        return _channel_fault("dead", "dead (silent)", audio, geometry, mic, np.zeros_like, "dead")
    mics = np.asarray(audio, dtype=np.float64)[:, list(geometry.channels)]
    median_rms = float(np.median(np.sqrt(np.mean(mics**2, axis=0))))
    rms = median_rms * 10.0 ** (-below_db / 20.0)
    noise = np.random.default_rng(seed).standard_normal(mics.shape[0]) * rms
    return _channel_fault(
        "dead", f"dead (noise {below_db:g} dB down)", audio, geometry, mic, lambda x: noise, "dead"
    )


def clip_channel(audio: np.ndarray, geometry: ArrayGeometry, mic: int, share: float) -> Fault:
    """Mic ``mic``'s gain is so high that ``share`` of its samples hit full scale."""
    if not 0.0 < share < 1.0:
        raise ValueError(f"clipped share must be in (0, 1), got {share}")

    def clip(x: np.ndarray) -> np.ndarray:
        level = float(np.quantile(np.abs(x), 1.0 - share))
        gain = FULL_SCALE / max(level, 1e-12)
        return np.clip(x * gain, -FULL_SCALE, FULL_SCALE)

    desc = f"clipped ({100 * share:g} % at full scale)"
    return _channel_fault("clipped", desc, audio, geometry, mic, clip, "clipping")


def dc_offset(audio: np.ndarray, geometry: ArrayGeometry, mic: int, offset: float) -> Fault:
    """Mic ``mic`` carries a constant ``offset`` (full scale 1)."""
    return _channel_fault(
        "dc_offset",
        f"DC offset {offset:+g}",
        audio,
        geometry,
        mic,
        lambda x: x + offset,
        "dc_offset",
    )


def invert_channel(audio: np.ndarray, geometry: ArrayGeometry, mic: int) -> Fault:
    """Mic ``mic``'s polarity is inverted."""
    return _channel_fault(
        "inverted", "polarity inverted", audio, geometry, mic, np.negative, "polarity"
    )


def attenuate_channel(
    audio: np.ndarray, geometry: ArrayGeometry, mic: int, gain_db: float = -12.0
) -> Fault:
    """Mic ``mic`` is ``gain_db`` louder (negative: quieter) than it should be."""
    g = 10.0 ** (gain_db / 20.0)
    return _channel_fault(
        "gain", f"gain {gain_db:+g} dB", audio, geometry, mic, lambda x: x * g, "gain"
    )


def delay_channel(audio: np.ndarray, geometry: ArrayGeometry, mic: int, samples: int) -> Fault:
    """Mic ``mic`` arrives ``samples`` samples late (driver buffering); the first are silent."""
    if samples < 1:
        raise ValueError(f"a delay must be at least 1 sample, got {samples}")

    def late(x: np.ndarray) -> np.ndarray:
        out = np.zeros_like(x)
        out[samples:] = x[:-samples]
        return out

    return _channel_fault(
        "delayed", f"delayed by {samples} samples", audio, geometry, mic, late, "channel_offset"
    )


def duplicate_channel(audio: np.ndarray, geometry: ArrayGeometry, source: int, copy: int) -> Fault:
    """Mic ``copy``'s channel carries mic ``source``'s audio: which is the copy cannot be told,
    so naming either channel (or both) is right."""
    cs, cc = mic_channel(geometry, source), mic_channel(geometry, copy)
    if cs == cc:
        raise ValueError("a channel cannot duplicate itself")
    out = np.array(audio, dtype=np.float64, copy=True)
    out[:, cc] = audio[:, cs]
    expected = Expected(("duplicate",), tuple(sorted((cs, cc))), exact=False)
    return Fault(
        "duplicate", f"channel {cc} is a copy of channel {cs}", out, geometry, geometry, expected
    )


def mean_of_others(audio: np.ndarray, geometry: ArrayGeometry, mic: int) -> Fault:
    """Mic ``mic``'s channel carries the mean of the other mics (a processed beam)."""
    c = mic_channel(geometry, mic)
    others = [ch for ch in geometry.channels if ch != c]
    out = np.array(audio, dtype=np.float64, copy=True)
    out[:, c] = np.asarray(audio, dtype=np.float64)[:, others].mean(axis=1)
    expected = Expected(("duplicate",), (c,))
    return Fault(
        "mean_of_others",
        f"channel {c} is the mean of the other mics",
        out,
        geometry,
        geometry,
        expected,
    )
