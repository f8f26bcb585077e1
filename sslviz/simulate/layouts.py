"""Random rooms where robots stand: room size, the array against a wall or in a corner, its yaw.

Every draw comes from the caller's generator. A :class:`Layout` is the room and the array's pose;
the ``draw_*`` functions also return the talker's azimuth (array frame, deg) or track, chosen
among those that keep the talker :data:`~sslviz.simulate.placement.SOURCE_MARGIN_M` from the walls
for the whole utterance (a talker is in the room: next to a wall, the azimuths behind the array
are the ones a far talker cannot take). Positions are metres in the room's frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from sslviz.engine.localization import wrap_deg
from sslviz.errors import SslvizError
from sslviz.simulate.placement import SOURCE_MARGIN_M, wall_distance_m

Where = Literal["free", "wall", "corner"]
"""Where the array stands: on the open floor (at least :data:`NEAR_WALL_M` from every wall),
within :data:`NEAR_WALL_M` of one wall (and that far from the others), or of two (a corner);
always at least :data:`ARRAY_WALL_MIN_M` from every wall."""

ROOM_X_M = (3.5, 10.0)
ROOM_Y_M = (3.0, 8.0)
ROOM_Z_M = (2.5, 3.2)
ARRAY_WALL_MIN_M = 0.3
"""The array centroid keeps at least this from every wall."""
NEAR_WALL_M = 1.0
TALKER_NEAR_WALL_M = 0.8
"""A talker "near a wall" has one within this."""
ARRAY_HEIGHT_M = (0.4, 1.2)
TALKER_ABOVE_M = (0.1, 0.6)
"""The talker's mouth above the array plane."""
TRACK_STEP_S = 0.1
"""Row spacing of the walking-past tracks (linear in between: < 0.1 deg off the line)."""

_EPS_M = 0.01  # keep clear of the simulator's own margin check


@dataclass(frozen=True)
class Layout:
    """A room and the array's pose in it (metres, deg) plus the talker's height above it."""

    room_dim_m: tuple[float, float, float]
    array_center_m: tuple[float, float, float]
    array_yaw_deg: float
    source_height_m: float

    @property
    def wall_distance_m(self) -> float:
        """Horizontal distance from the array centre to the nearest wall."""
        return wall_distance_m(self.room_dim_m, self.array_center_m)


def _near(rng: np.random.Generator, length: float) -> float:
    """A coordinate within NEAR_WALL_M of one of the two walls along an axis of ``length``."""
    d = rng.uniform(ARRAY_WALL_MIN_M, NEAR_WALL_M)
    return d if rng.random() < 0.5 else length - d


def _array_xy(rng: np.random.Generator, dim: np.ndarray, where: Where) -> np.ndarray | None:
    if where == "free":  # open floor: at least NEAR_WALL_M from every wall
        if np.any(dim[:2] < 2 * NEAR_WALL_M + 0.1):
            return None
        return rng.uniform(NEAR_WALL_M, dim[:2] - NEAR_WALL_M)
    if where == "corner":
        return np.array([_near(rng, dim[0]), _near(rng, dim[1])])
    axis = int(rng.integers(2))  # "wall": near one wall, >= NEAR_WALL_M from the others
    other = 1 - axis
    if dim[other] < 2 * NEAR_WALL_M + 0.1:
        return None
    xy = np.empty(2)
    xy[axis] = _near(rng, dim[axis])
    xy[other] = rng.uniform(NEAR_WALL_M, dim[other] - NEAR_WALL_M)
    return xy


def _fits(p: np.ndarray, dim: np.ndarray) -> bool:
    """Whether every horizontal position ``(..., 2)`` keeps the talker margin from the walls."""
    m = SOURCE_MARGIN_M + _EPS_M
    return bool(np.all(p >= m) and np.all(p <= dim[:2] - m))


def _layout(rng: np.random.Generator, where: Where) -> tuple[Layout, np.ndarray, np.ndarray]:
    """(layout, room dims (3,), array xy (2,)); tried until the array fits."""
    for _ in range(1000):
        dim = np.array([rng.uniform(*ROOM_X_M), rng.uniform(*ROOM_Y_M), rng.uniform(*ROOM_Z_M)])
        xy = _array_xy(rng, dim, where)
        if xy is None:
            continue
        z = rng.uniform(*ARRAY_HEIGHT_M)
        h = rng.uniform(*TALKER_ABOVE_M)
        if z + h > dim[2] - 0.3:
            continue
        yaw = float(rng.uniform(-180.0, 180.0))
        layout = Layout(
            (float(dim[0]), float(dim[1]), float(dim[2])),
            (float(xy[0]), float(xy[1]), float(z)),
            yaw,
            float(h),
        )
        return layout, dim, xy
    raise SslvizError(f"layouts: could not place an array {where!r}")  # pragma: no cover


def draw_static(
    rng: np.random.Generator, distance_m: float, where: Where, talker_near_wall: bool = False
) -> tuple[Layout, float]:
    """(layout, talker azimuth in the array frame, deg) for a talker ``distance_m`` away."""
    for _ in range(5000):
        layout, dim, xy = _layout(rng, where)
        for _ in range(64):
            direction = rng.uniform(-180.0, 180.0)
            r = math.radians(direction)
            p = xy + distance_m * np.array([math.cos(r), math.sin(r)])
            if not _fits(p, dim):
                continue
            if talker_near_wall and wall_distance_m(dim, p) > TALKER_NEAR_WALL_M:
                continue
            return layout, float(wrap_deg(direction - layout.array_yaw_deg))
    raise SslvizError(f"layouts: no room fits a talker {distance_m} m away ({where})")


def draw_arc(
    rng: np.random.Generator, distance_m: float, speed_dps: float, duration_s: float, where: Where
) -> tuple[Layout, tuple[tuple[float, float], ...]]:
    """(layout, track ``((0, az0), (duration_s, az1))`` in the array frame): a talker circling
    the array at ``distance_m`` and ``speed_dps`` for ``duration_s``, inside the room throughout
    (the caller keeps the sweep short enough for ``where``)."""
    t = np.arange(0.0, duration_s + 0.2, 0.05)
    for _ in range(20000):
        layout, dim, xy = _layout(rng, where)
        start = rng.uniform(-180.0, 180.0)
        r = np.deg2rad(start + speed_dps * t)
        pts = xy + distance_m * np.stack([np.cos(r), np.sin(r)], axis=1)
        if _fits(pts, dim):
            az0 = float(wrap_deg(start - layout.array_yaw_deg))
            return layout, ((0.0, az0), (float(duration_s), az0 + speed_dps * duration_s))
    raise SslvizError(f"layouts: no room fits an arc at {speed_dps} deg/s ({where})")


def draw_walk_past(
    rng: np.random.Generator, closest_m: float, speed_m_s: float, duration_s: float, where: Where
) -> tuple[Layout, tuple[tuple[float, float], ...], tuple[tuple[float, float], ...]]:
    """(layout, azimuth track, distance track), rows every :data:`TRACK_STEP_S`: a talker walking
    a straight line at ``speed_m_s`` that passes ``closest_m`` from the array half-way (+-0.5 s);
    the azimuth sweeps ``speed_m_s / closest_m`` rad/s there."""
    v = speed_m_s
    t = np.round(np.arange(0.0, duration_s + TRACK_STEP_S / 2, TRACK_STEP_S), 6)
    t_check = np.arange(0.0, duration_s + 0.2, 0.05)
    for _ in range(20000):
        layout, dim, xy = _layout(rng, where)
        phi = rng.uniform(0.0, 2 * math.pi)
        normal = np.array([math.cos(phi), math.sin(phi)])
        along = np.array([-normal[1], normal[0]]) * (1.0 if rng.random() < 0.5 else -1.0)
        t0 = duration_s / 2 + rng.uniform(-0.5, 0.5)

        closest = closest_m * normal
        if not _fits(xy + closest + (t_check[:, None] - t0) * v * along, dim):
            continue
        rel = closest + (t[:, None] - t0) * v * along
        az = np.rad2deg(np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))) - layout.array_yaw_deg
        az -= 360.0 * round(float(az[0]) / 360.0)  # start in (-180, 180]
        dist = np.hypot(rel[:, 0], rel[:, 1])
        az_track = tuple((float(a), float(b)) for a, b in zip(t, az, strict=True))
        d_track = tuple((float(a), float(b)) for a, b in zip(t, dist, strict=True))
        return layout, az_track, d_track
    raise SslvizError(f"layouts: no room fits a walk past at {closest_m} m ({where})")
