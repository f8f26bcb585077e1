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

import math
from collections.abc import Callable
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


def _mic_channel(geometry: ArrayGeometry, mic: int) -> int:
    if not 0 <= mic < geometry.n_mics:
        raise ValueError(f"mic {mic} is not one of the {geometry.n_mics} mics")
    return geometry.channels[mic]


def _with(geometry: ArrayGeometry, positions_m: np.ndarray, suffix: str) -> ArrayGeometry:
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


def replace_channels(geometry: ArrayGeometry, channels: list[int]) -> ArrayGeometry:
    """``geometry`` with mic m on WAV channel ``channels[m]``."""
    return ArrayGeometry(
        geometry.positions_m,
        name=geometry.name,
        channels=tuple(channels),
        n_input_channels=geometry.n_input_channels,
        description=geometry.description,
    )


def swap_channels(audio: np.ndarray, geometry: ArrayGeometry, a: int, b: int) -> Fault:
    """The channels of mics ``a`` and ``b`` are exchanged (a driver or a wiring swap)."""
    perm = list(range(geometry.n_mics))
    perm[a], perm[b] = b, a
    ca, cb = _mic_channel(geometry, a), _mic_channel(geometry, b)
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
    declared = _with(geometry, declared_m, f" ({kind})")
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


def _channel_fault(
    kind: str,
    description: str,
    audio: np.ndarray,
    geometry: ArrayGeometry,
    mic: int,
    change: Callable[[np.ndarray], np.ndarray],
    check: str,
) -> Fault:
    c = _mic_channel(geometry, mic)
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
    cs, cc = _mic_channel(geometry, source), _mic_channel(geometry, copy)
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
    c = _mic_channel(geometry, mic)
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
