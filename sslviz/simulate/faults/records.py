"""What a fault is (:class:`Fault`, :class:`Expected`) and the geometry helpers faults share."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sslviz.engine.geometry import ArrayGeometry

FULL_SCALE = 1.0
"""Full scale of float audio: a clipped channel is held at +-this value."""

ORDER_CHECKS = ("channel_order", "orientation")
"""A permutation or a rotation/mirror of the mics: either check may name it."""

GEOMETRY_TOLERANCE_M = 1e-4
"""Positions closer than this are the same (preset coordinates carry 5 digits)."""


@dataclass(frozen=True)
class Expected:
    """What ``sslviz check`` should say about a fault.

    ``checks``: the check names, one of which must report it (warn or fail). ``channels``: the
    WAV channels concerned, sorted; with ``exact`` the report must name exactly these, without
    (a copy: which of the two is the copy cannot be told) a non-empty subset of them.
    ``resolvable``: the check's fix should restore ``Fault.true_array`` (order and orientation
    faults). ``needs_truth``: the fault is a rotation or mirror image of the array, so only a
    known source direction can tell it. ``array_wide``: a fault of the whole declared geometry
    (mirrored, rotated, out of scale), which a report may also name with no channel (the
    report's "array-wide") or with every mic channel ``mic_channels``.
    """

    checks: tuple[str, ...]
    channels: tuple[int, ...]
    resolvable: bool = False
    needs_truth: bool = False
    exact: bool = True
    array_wide: bool = False
    mic_channels: tuple[int, ...] = ()

    def names(self, check: str, channels: set[int] | tuple[int, ...] | list[int]) -> bool:
        """True when a reported problem ``check`` on ``channels`` names this fault."""
        got = {int(c) for c in channels}
        want = set(self.channels)
        if check not in self.checks:
            return False
        if self.array_wide and (not got or got == set(self.mic_channels)):
            return True
        if not got:
            return False
        return got == want if self.exact else got <= want


@dataclass(frozen=True)
class Fault:
    """A faulty recording: ``audio`` ``(n_samples, n_channels)`` as the file holds it, the array
    ``declared`` (what the user's array file says) and ``true_array`` (the array that describes
    ``audio`` correctly: the original one, with its channels permuted for an order fault)."""

    kind: str
    description: str
    audio: np.ndarray
    declared: ArrayGeometry
    true_array: ArrayGeometry
    expected: Expected


def device_layout(mic_audio: np.ndarray, geometry: ArrayGeometry) -> np.ndarray:
    """``(n_samples, geometry.n_input_channels)``: mic m's ``(n_samples, n_mics)`` column on WAV
    channel ``geometry.channels[m]``.

    The channels no mic uses hold what such a device delivers there: the first one the mean of
    the mics (a processed beam, as ReSpeaker USB v2 channel 0), the others silence (an idle
    playback reference).
    """
    mic_audio = np.asarray(mic_audio, dtype=np.float64)
    out = np.zeros((mic_audio.shape[0], geometry.n_input_channels))
    out[:, list(geometry.channels)] = mic_audio
    unused = sorted(set(range(geometry.n_input_channels)) - set(geometry.channels))
    if unused:
        out[:, unused[0]] = mic_audio.mean(axis=1)
    return out


def mic_channel(geometry: ArrayGeometry, mic: int) -> int:
    if not 0 <= mic < geometry.n_mics:
        raise ValueError(f"mic {mic} is not one of the {geometry.n_mics} mics")
    return geometry.channels[mic]


def with_positions(geometry: ArrayGeometry, positions_m: np.ndarray, suffix: str) -> ArrayGeometry:
    return ArrayGeometry(
        np.asarray(positions_m, dtype=np.float64),
        name=f"{geometry.name}{suffix}",
        channels=geometry.channels,
        n_input_channels=geometry.n_input_channels,
        description=geometry.description,
    )


def _channel_positions(geometry: ArrayGeometry) -> dict[int, np.ndarray]:
    return {c: geometry.positions_m[m] for m, c in enumerate(geometry.channels)}


def moved_channels(declared: ArrayGeometry, true_array: ArrayGeometry) -> tuple[int, ...]:
    """WAV channels whose declared position is not where their mic really is, sorted."""
    want = _channel_positions(true_array)
    return tuple(
        sorted(
            c
            for c, p in _channel_positions(declared).items()
            if c not in want or np.linalg.norm(p - want[c]) > GEOMETRY_TOLERANCE_M
        )
    )


def is_planar_isometry(declared: ArrayGeometry, true_array: ArrayGeometry) -> bool:
    """True when the declared positions, channel by channel, are the true ones rotated and/or
    mirrored about the vertical axis through the centroid: delays cannot tell them apart
    without a known direction."""
    want = _channel_positions(true_array)
    got = _channel_positions(declared)
    if set(got) != set(want):
        return False
    chans = sorted(got)
    a = np.array([got[c] for c in chans])
    b = np.array([want[c] for c in chans])
    a -= a.mean(axis=0)
    b -= b.mean(axis=0)
    if np.max(np.abs(a[:, 2] - b[:, 2])) > GEOMETRY_TOLERANCE_M:
        return False
    # Orthogonal Procrustes in the plane: the best rotation or reflection taking b onto a.
    u, _, vt = np.linalg.svd(b[:, :2].T @ a[:, :2])
    q = u @ vt
    return bool(np.max(np.abs(b[:, :2] @ q - a[:, :2])) <= GEOMETRY_TOLERANCE_M)


def replace_channels(geometry: ArrayGeometry, channels: list[int]) -> ArrayGeometry:
    """``geometry`` with mic m on WAV channel ``channels[m]``."""
    return ArrayGeometry(
        geometry.positions_m,
        name=geometry.name,
        channels=tuple(channels),
        n_input_channels=geometry.n_input_channels,
        description=geometry.description,
    )
