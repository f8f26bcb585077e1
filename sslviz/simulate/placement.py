"""Where things stand in a simulated room: the array, the speech source (per block), the noise.

Positions are metres in the room's frame, rows ``(x, y, z)``; x forward, y left, z up, azimuth
0 deg = +x, counter-clockwise positive (:mod:`sslviz.engine.geometry`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from sslviz.errors import SslvizError

SOURCE_MARGIN_M = 0.3
"""Smallest distance from a speech source to any wall, metres."""

NOISE_MIN_DISTANCE_M = 2.0
"""Smallest distance from a ``noise="diffuse"`` point source to the array centroid, metres."""

AzimuthSpec = float | Callable[[float], float] | Sequence[Sequence[float]]
"""A fixed azimuth (deg), a function of time (s -> deg) or a track ``[(t_s, az_deg), ...]``."""

AzimuthFunction = Callable[[np.ndarray], np.ndarray]
"""Vectorized azimuth of the source (deg) at emission times (s), any shape."""


def azimuth_function(
    azimuth_deg: AzimuthSpec,
) -> tuple[AzimuthFunction, bool, list[tuple[float, float]] | None]:
    """(vectorized az(t), is_moving, track) for a fixed azimuth, a callable or a track."""
    if isinstance(azimuth_deg, int | float | np.number):
        value = float(azimuth_deg)
        if not math.isfinite(value):
            raise SslvizError(f"simulate: azimuth must be finite, got {azimuth_deg}")
        return (lambda t: np.full(np.shape(t), value)), False, None
    if callable(azimuth_deg):
        fn = azimuth_deg

        def vec(t: np.ndarray) -> np.ndarray:
            return np.fromiter((float(fn(float(v))) for v in np.ravel(t)), float, np.size(t))

        return vec, True, None
    track = np.asarray(azimuth_deg, dtype=np.float64)
    if track.ndim != 2 or track.shape[1] != 2 or track.shape[0] < 1:
        raise SslvizError(
            f"simulate: a track must be rows of [time_s, azimuth_deg], got shape {track.shape}"
        )
    if not np.all(np.isfinite(track)) or np.any(np.diff(track[:, 0]) <= 0):
        raise SslvizError("simulate: track times must be finite and strictly increasing")
    pairs = [(float(t), float(a)) for t, a in track]
    if track.shape[0] == 1:
        value = float(track[0, 1])
        return (lambda t: np.full(np.shape(t), value)), False, pairs
    return (lambda t: np.interp(t, track[:, 0], track[:, 1])), True, pairs


def distance_function(track_m: Sequence[Sequence[float]]) -> AzimuthFunction:
    """Vectorized horizontal distance (m) at emission times (s) of a track
    ``[(t_s, distance_m), ...]``, linear in between and held constant outside."""
    track = np.asarray(track_m, dtype=np.float64)
    if track.ndim != 2 or track.shape[1] != 2 or track.shape[0] < 1:
        raise SslvizError(
            f"simulate: distance_track_m must be rows of [time_s, distance_m], got {track.shape}"
        )
    if not np.all(np.isfinite(track)) or np.any(np.diff(track[:, 0]) <= 0):
        raise SslvizError("simulate: distance track times must be finite and strictly increasing")
    if np.any(track[:, 1] <= 0):
        raise SslvizError("simulate: distances in distance_track_m must be positive")
    return lambda t: np.interp(t, track[:, 0], track[:, 1])


def rotate_yaw(mics_rel: np.ndarray, yaw_deg: float) -> np.ndarray:
    """``(n_mics, 3)`` positions turned by ``yaw_deg`` about z (counter-clockwise)."""
    if yaw_deg == 0.0:
        return mics_rel
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return mics_rel @ rot.T


def wall_distance_m(
    room_dim_m: Sequence[float] | np.ndarray, point_m: Sequence[float] | np.ndarray
) -> float:
    """Horizontal distance from ``point_m`` to the nearest wall (floor and ceiling left out), m."""
    x, y = float(point_m[0]), float(point_m[1])
    return min(x, y, float(room_dim_m[0]) - x, float(room_dim_m[1]) - y)


def _inside(p: np.ndarray, room_dim: np.ndarray, margin: float) -> bool:
    return bool(np.all(p >= margin) and np.all(p <= room_dim - margin))


def room_dimensions(room_dim_m: Sequence[float]) -> np.ndarray:
    """``(3,)`` room size, metres (checked positive)."""
    room_dim = np.asarray(room_dim_m, dtype=np.float64)
    if room_dim.shape != (3,) or np.any(room_dim <= 0):
        raise SslvizError(f"simulate: room_dim_m must be 3 positive lengths, got {room_dim_m}")
    return room_dim


def place_array(
    mics_rel: np.ndarray, room_dim: np.ndarray, array_center_m: Sequence[float] | None
) -> tuple[np.ndarray, np.ndarray]:
    """(array centre ``(3,)``, absolute mic positions ``(n_mics, 3)``), metres.

    The centre defaults to the middle of the floor plan at 1.0 m height; every mic keeps 5 cm
    from the walls.
    """
    centre = (
        np.array([room_dim[0] / 2, room_dim[1] / 2, 1.0])
        if array_center_m is None
        else np.asarray(array_center_m, dtype=np.float64)
    )
    mics = centre + mics_rel
    for m, p in enumerate(mics):
        if not _inside(p, room_dim, 0.05):
            raise SslvizError(f"simulate: mic {m} at {p.round(3).tolist()} m is outside the room")
    return centre, mics


@dataclass(frozen=True)
class SourceBlocks:
    """The speech source's positions: one per block of ``hop`` samples (one block if static).

    ``times_s`` ``(n_blocks,)`` block centre emission times, ``azimuth_deg`` ``(n_blocks,)``,
    ``positions_m`` ``(n_blocks, 3)``.
    """

    hop: int
    times_s: np.ndarray
    azimuth_deg: np.ndarray
    positions_m: np.ndarray

    @property
    def n_blocks(self) -> int:
        return int(self.times_s.shape[0])

    @property
    def moving(self) -> bool:
        return self.n_blocks > 1


def place_source(
    az_fn: AzimuthFunction,
    moving: bool,
    n_samples: int,
    fs: int,
    block_s: float,
    ref: np.ndarray,
    distance_m: float,
    room_dim: np.ndarray,
    height_m: float = 0.0,
    distance_fn: AzimuthFunction | None = None,
    yaw_deg: float = 0.0,
) -> SourceBlocks:
    """The source ``distance_m`` from ``ref`` horizontally, at its azimuth per block.

    A moving source gets a block every ``block_s`` (one before the start, one past the end);
    every position keeps :data:`SOURCE_MARGIN_M` from the walls. ``height_m``: the source stands
    that far above ``ref``'s height; ``distance_fn``: its horizontal distance at emission times
    (s -> m) instead of ``distance_m``; ``yaw_deg``: the array's yaw in the room, so that the
    azimuths (array frame) point at ``azimuth + yaw_deg`` in the room.
    """
    if moving:
        hop = max(int(round(block_s * fs)), 1)
        n_blocks = int(math.ceil(n_samples / hop)) + 1
        block_t = np.arange(n_blocks) * hop / fs
    else:
        hop = n_samples
        block_t = np.zeros(1)
    block_az = np.asarray(az_fn(block_t), dtype=np.float64)
    # Only the new options take the new arithmetic: the default path stays bit-identical.
    rad = np.deg2rad(block_az if yaw_deg == 0.0 else block_az + yaw_deg)
    dist: float | np.ndarray = (
        distance_m if distance_fn is None else np.asarray(distance_fn(block_t))[:, None]
    )
    src_pos = ref + dist * np.stack([np.cos(rad), np.sin(rad), np.zeros_like(rad)], axis=1)
    if height_m != 0.0:
        src_pos[:, 2] += height_m
    for p, a in zip(src_pos, block_az, strict=True):
        if not _inside(p, room_dim, SOURCE_MARGIN_M):
            away = f"{distance_m} m away" if distance_fn is None else "on its distance track"
            raise SslvizError(
                f"simulate: a source {away} at {a:.1f} deg lands at "
                f"{p.round(2).tolist()} m, outside the {room_dim.tolist()} m room "
                f"(with a {SOURCE_MARGIN_M} m margin); use a bigger room or move the array"
            )
    return SourceBlocks(hop, block_t, block_az, src_pos)


def _noise_positions(
    rng: np.random.Generator,
    k: int,
    room_dim: np.ndarray,
    centre: np.ndarray,
    avoid: np.ndarray,
    min_distance_m: float = NOISE_MIN_DISTANCE_M,
) -> np.ndarray:
    """``(k, 3)`` random noise-source positions, >= 0.5 m from the walls and the speech source.

    They keep ``min_distance_m`` (:data:`NOISE_MIN_DISTANCE_M`) from the array centroid (1 m in
    rooms too small for that), so that diffuse noise reaches the array mostly as reverberation,
    not as a direct path.
    """
    lo = np.array([0.5, 0.5, 0.5])
    hi = np.array([room_dim[0] - 0.5, room_dim[1] - 0.5, max(min(2.0, room_dim[2] - 0.5), 0.5)])
    for min_dist in (min_distance_m, 1.0):
        out: list[np.ndarray] = []
        for _ in range(5000):
            p = rng.uniform(lo, hi)
            far = np.linalg.norm(p - centre) >= min_dist
            if far and np.min(np.linalg.norm(avoid - p, axis=1)) >= 0.5:
                out.append(p)
                if len(out) == k:
                    return np.array(out)
    raise SslvizError("simulate: could not place the diffuse noise sources in the room")
