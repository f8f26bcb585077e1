"""Setup faults injected into a clean recording, for the tests and benchmark of ``sslviz check``.

Each fault takes a clean recording ``audio`` ``(n_samples, n_channels)`` laid out as the
device delivers it (mic m on WAV channel ``geometry.channels[m]``, see :func:`device_layout`)
and its true :class:`ArrayGeometry`, and returns a :class:`Fault`: what the file holds, what
the user's array file declares, the array that really describes the file, and the outcome a
check should report (:class:`Expected`: check names, WAV channels, whether a fix can restore
the true array, whether only a known direction can tell it).

Faults follow the setup mistakes of issue 11: channels in another order (a swap, a cyclic
shift, a reversed order), a geometry numbered the other way round (mirrored) or with its
front elsewhere (rotated), wrong spacing or units, a dead, clipped, DC-offset, inverted or
quieter mic, a channel delayed by a driver, and a channel that is not a raw mic (a copy of
another, or the mean of the others, as a device's processed beam).
"""

from __future__ import annotations

import numpy as np

from sslviz.engine.geometry import ArrayGeometry
from sslviz.simulate.faults.geometry import (
    mirror_geometry,
    reverse_channels,
    rotate_front,
    scale_spacing,
    shift_channels,
    swap_channels,
)
from sslviz.simulate.faults.records import (
    FULL_SCALE,
    GEOMETRY_TOLERANCE_M,
    ORDER_CHECKS,
    Expected,
    Fault,
    device_layout,
    is_planar_isometry,
    moved_channels,
    replace_channels,
)
from sslviz.simulate.faults.signal import (
    attenuate_channel,
    clip_channel,
    dc_offset,
    dead_channel,
    delay_channel,
    duplicate_channel,
    invert_channel,
    mean_of_others,
)

FAULT_KINDS = (
    "swap",
    "cyclic_shift",
    "reversed",
    "mirrored",
    "rotated",
    "spacing_x2",
    "spacing_x0.5",
    "mm_as_m",
    "dead",
    "clipped",
    "dc_offset",
    "inverted",
    "gain",
    "delayed",
    "duplicate",
    "mean_of_others",
)
"""Every kind :func:`draw` makes, in the order the benchmark prints them."""


def draw(kind: str, audio: np.ndarray, geometry: ArrayGeometry, rng: np.random.Generator) -> Fault:
    """A fault of ``kind`` with its free parameters (mics, amounts) drawn from ``rng``."""
    n = geometry.n_mics
    mic = int(rng.integers(n))
    if kind == "swap":
        a, b = (int(v) for v in rng.choice(n, 2, replace=False))
        return swap_channels(audio, geometry, a, b)
    if kind == "cyclic_shift":
        return shift_channels(audio, geometry, int(rng.integers(1, n)))
    if kind == "reversed":
        return reverse_channels(audio, geometry)
    if kind == "mirrored":
        return mirror_geometry(audio, geometry)
    if kind == "rotated":
        return rotate_front(audio, geometry, float(rng.choice([90.0, -90.0])))
    if kind == "spacing_x2":
        return scale_spacing(audio, geometry, 2.0)
    if kind == "spacing_x0.5":
        return scale_spacing(audio, geometry, 0.5)
    if kind == "mm_as_m":
        return scale_spacing(audio, geometry, 1000.0)
    if kind == "dead":
        below = None if rng.random() < 0.5 else float(rng.uniform(35.0, 60.0))
        return dead_channel(audio, geometry, mic, below, seed=int(rng.integers(2**31)))
    if kind == "clipped":
        return clip_channel(audio, geometry, mic, float(rng.uniform(0.01, 0.1)))
    if kind == "dc_offset":
        return dc_offset(
            audio, geometry, mic, float(rng.choice([-1.0, 1.0]) * rng.uniform(0.05, 0.2))
        )
    if kind == "inverted":
        return invert_channel(audio, geometry, mic)
    if kind == "gain":
        return attenuate_channel(audio, geometry, mic, -12.0)
    if kind == "delayed":
        return delay_channel(audio, geometry, mic, int(rng.integers(1, 6)))
    if kind == "duplicate":
        a, b = (int(v) for v in rng.choice(n, 2, replace=False))
        return duplicate_channel(audio, geometry, a, b)
    if kind == "mean_of_others":
        return mean_of_others(audio, geometry, mic)
    raise ValueError(f"unknown fault kind {kind!r}; known: {', '.join(FAULT_KINDS)}")


__all__ = [
    "FAULT_KINDS",
    "FULL_SCALE",
    "GEOMETRY_TOLERANCE_M",
    "ORDER_CHECKS",
    "Expected",
    "Fault",
    "attenuate_channel",
    "clip_channel",
    "dc_offset",
    "dead_channel",
    "delay_channel",
    "device_layout",
    "draw",
    "duplicate_channel",
    "invert_channel",
    "is_planar_isometry",
    "mean_of_others",
    "mirror_geometry",
    "moved_channels",
    "replace_channels",
    "reverse_channels",
    "rotate_front",
    "scale_spacing",
    "shift_channels",
    "swap_channels",
]
