"""Faults of the channel order and of the declared geometry: swapped, shifted or reversed
channels, a mirrored or rotated array file, wrong spacing or units."""

from __future__ import annotations

import math

import numpy as np

from sslviz.engine.geometry import ArrayGeometry
from sslviz.simulate.faults.records import (
    ORDER_CHECKS,
    Expected,
    Fault,
    is_planar_isometry,
    mic_channel,
    moved_channels,
    replace_channels,
    with_positions,
)


def _order_fault(
    kind: str, description: str, audio: np.ndarray, geometry: ArrayGeometry, perm: list[int]
) -> Fault:
    """Mic m's audio moves to the channel of mic ``perm[m]``; the declared array is unchanged."""
    if sorted(perm) != list(range(geometry.n_mics)) or perm == list(range(geometry.n_mics)):
        raise ValueError(f"{kind}: {perm} is not a non-trivial permutation of the mics")
    chans = geometry.channels
    out = np.array(audio, dtype=np.float64, copy=True)
    for m, p in enumerate(perm):
        out[:, chans[p]] = audio[:, chans[m]]
    true_array = replace_channels(geometry, [chans[p] for p in perm])
    moved = moved_channels(geometry, true_array)
    expected = Expected(
        ORDER_CHECKS, moved, resolvable=True, needs_truth=is_planar_isometry(geometry, true_array)
    )
    return Fault(kind, description, out, geometry, true_array, expected)


def swap_channels(audio: np.ndarray, geometry: ArrayGeometry, a: int, b: int) -> Fault:
    """The channels of mics ``a`` and ``b`` are exchanged (a driver or a wiring swap)."""
    perm = list(range(geometry.n_mics))
    perm[a], perm[b] = b, a
    ca, cb = mic_channel(geometry, a), mic_channel(geometry, b)
    return _order_fault("swap", f"channels {ca} and {cb} swapped", audio, geometry, perm)


def shift_channels(audio: np.ndarray, geometry: ArrayGeometry, k: int = 1) -> Fault:
    """Every mic's audio arrives ``k`` channels later, cyclically (an I2S slot offset)."""
    n = geometry.n_mics
    if k % n == 0:
        raise ValueError(f"a cyclic shift by {k} of {n} mics changes nothing")
    perm = [(m + k) % n for m in range(n)]
    return _order_fault("cyclic_shift", f"channels shifted by {k}", audio, geometry, perm)


def reverse_channels(audio: np.ndarray, geometry: ArrayGeometry) -> Fault:
    """The mics arrive in reversed order."""
    perm = list(range(geometry.n_mics))[::-1]
    return _order_fault("reversed", "channel order reversed", audio, geometry, perm)


def _rotation_z(deg: float) -> np.ndarray:
    r = math.radians(deg)
    c, s = math.cos(r), math.sin(r)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _geometry_fault(
    kind: str,
    description: str,
    audio: np.ndarray,
    geometry: ArrayGeometry,
    declared_m: np.ndarray,
    checks: tuple[str, ...],
    resolvable: bool,
) -> Fault:
    declared = with_positions(geometry, declared_m, f" ({kind})")
    moved = moved_channels(declared, geometry)
    expected = Expected(
        checks,
        moved,
        resolvable=resolvable,
        needs_truth=is_planar_isometry(declared, geometry),
        array_wide=True,
        mic_channels=tuple(sorted(geometry.channels)),
    )
    return Fault(kind, description, np.array(audio, dtype=np.float64), declared, geometry, expected)


def mirror_geometry(audio: np.ndarray, geometry: ArrayGeometry) -> Fault:
    """The array file numbers the mics clockwise: declared y is -y (mirrored about the x axis)."""
    centroid = geometry.centroid_m
    declared = (geometry.positions_m - centroid) * np.array([1.0, -1.0, 1.0]) + centroid
    return _geometry_fault(
        "mirrored", "geometry mirrored (clockwise)", audio, geometry, declared, ORDER_CHECKS, True
    )


def rotate_front(audio: np.ndarray, geometry: ArrayGeometry, degrees: float = 90.0) -> Fault:
    """The array file's front is ``degrees`` counter-clockwise of the real one."""
    centroid = geometry.centroid_m
    declared = (geometry.positions_m - centroid) @ _rotation_z(degrees).T + centroid
    return _geometry_fault(
        "rotated",
        f"front rotated by {degrees:g} deg",
        audio,
        geometry,
        declared,
        ORDER_CHECKS,
        True,
    )


def scale_spacing(audio: np.ndarray, geometry: ArrayGeometry, factor: float) -> Fault:
    """The declared positions are ``factor`` times the real ones: a radius given as a diameter
    (x2), the reverse (x0.5), millimetres written as metres (x1000).

    Positions divided by 1000 (metres taken for millimetres) put every mic within 1 mm of the
    others: :class:`ArrayGeometry` refuses that array before any check runs (SslvizError).
    """
    declared = geometry.positions_m * factor
    kind = "mm_as_m" if factor >= 100 or factor <= 0.01 else f"spacing_x{factor:g}"
    return _geometry_fault(
        kind, f"positions x{factor:g}", audio, geometry, declared, ("spacing",), False
    )
