"""The accuracy benchmark's rooms: which :class:`~sslviz.simulate.scenarios.Scenario` s it runs.

The scenario type, its simulation and its disk cache are :mod:`sslviz.simulate.scenarios`
(shared with the room tests); the room and pose draws are :mod:`sslviz.simulate.layouts`. This
file lists the benchmark's rooms, in two splits on disjoint seeds, and where they are cached
(``~/.cache/sslviz-bench``, or ``$SSLVIZ_BENCH_CACHE``).

Rooms look like where robots stand: 3.5 x 3 to 10 x 8 m, 2.5-3.2 m high; the array anywhere at
least 0.3 m from the walls, cycling through the open floor (>= 1 m from every wall), within 1 m
of one wall and within 1 m of two (a corner), at a random yaw and 0.4-1.2 m high; the talker's
mouth 0.1-0.6 m above the array plane, one room in four with the talker within 0.8 m of a
wall; RT60 0.2-0.8 s (three bins, cycled with the placements); SNR 5-20 dB. Every draw of a
room comes from its seed.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from sslviz.simulate.layouts import Layout, Where, draw_arc, draw_static, draw_walk_past
from sslviz.simulate.rendering import order_covering
from sslviz.simulate.scenarios import Scenario

DEFAULT_CACHE = Path(os.environ.get("SSLVIZ_BENCH_CACHE", "~/.cache/sslviz-bench")).expanduser()

SPLITS = {"tune": 0, "held-out": 500_000}
"""Seed offset of each split. Tuning looks at "tune" only; seeds of the two never overlap (every
group's seeds stay below 100 000 + its base), nor do they meet tests/test_rooms.py's (90 000+)."""

RT60_BINS = ((0.2, 0.4), (0.4, 0.6), (0.6, 0.8))
SNR_DB = (5.0, 20.0)
TV_SNR_DB = (0.0, 10.0)
"""A TV plays speech 0-10 dB below the talker."""
WHERE: tuple[Where, ...] = ("free", "wall", "corner")
COVER_S = 0.4
"""Image sources cover this much of the RIR (:func:`~sslviz.simulate.rendering.order_covering`)."""
STATIC_S = 4.0
MOVING_S = 5.0

# (rooms in the full set, rooms in --quick) per group; quick rooms are the first of the full set.
# The 4-mic, ReSpeaker and point-noise groups had 6/6/10 rooms: one room moved a column by
# 10-16 points, so they hold 12/12/16 (each placement x RT60 pair at least once per 9 rooms).
# The ReSpeaker holds 60: its 12 tune rooms scored 98.5 % where 60 scored 91.3 % (acc4's notes),
# a steady reflection bias that only some placements give, so 12 rooms were a draw.
COUNTS = {
    "1m": (18, 6),
    "2m": (18, 6),
    "3m": (18, 6),
    "diffuse": (9, 3),
    "point": (16, 4),
    "4mic": (12, 3),
    "respeaker": (60, 3),
    "moving": (8, 4),
}
BASE_SEED = {
    "1m": 1000,
    "2m": 2000,
    "3m": 3000,
    "diffuse": 5000,
    "4mic": 6000,
    "moving": 7000,
    "respeaker": 8000,
    "point": 9000,
}
ARRAYS = {"4mic": "square-4mic-10cm", "respeaker": "respeaker-usb-v2"}


def max_order(room_dim_m: tuple[float, float, float], rt60_s: float) -> int:
    """Image order covering :data:`COVER_S`, at most what inverse Sabine asks for."""
    import pyroomacoustics as pra

    return min(order_covering(room_dim_m, COVER_S), int(pra.inverse_sabine(rt60_s, room_dim_m)[1]))


def _pose(layout: Layout) -> dict[str, object]:
    return {
        "room_dim_m": layout.room_dim_m,
        "array_center_m": layout.array_center_m,
        "array_yaw_deg": layout.array_yaw_deg,
        "source_height_m": layout.source_height_m,
    }


def _static(group: str, i: int, seed: int) -> Scenario:
    rng = np.random.default_rng([seed, 1])
    # A Latin square over (placement, RT60 bin): every 9 rooms hold each pair once, and the
    # first 3 (--quick) every placement and every bin.
    where = WHERE[i % 3]
    rt60 = round(float(rng.uniform(*RT60_BINS[(i + i // 3) % 3])), 3)
    near = i % 4 == 3
    distance = {"1m": 1.0, "3m": 3.0}.get(group, 2.0)
    layout, az = draw_static(rng, distance, where, talker_near_wall=near)
    tags: tuple[str, ...] = (where,) + (("talker-near-wall",) if near else ())
    noise, kinds, snr_range, n_sources = "white", None, SNR_DB, 4
    if group == "diffuse":
        noise = "diffuse"
    elif group == "point":
        kind = ("fan", "tv")[i % 2]
        noise, kinds, n_sources = "point", (kind,), 1
        snr_range = TV_SNR_DB if kind == "tv" else SNR_DB
        tags += (kind,)
    snr = round(float(rng.uniform(*snr_range)), 2)
    return Scenario(
        group,
        ARRAYS.get(group, "triangle"),
        distance,
        round(az, 3),
        rt60,
        seed,
        snr_db=snr,
        noise=noise,
        n_noise_sources=n_sources,
        duration_s=STATIC_S,
        noise_kinds=kinds,
        max_order=max_order(layout.room_dim_m, rt60),
        tags=tags,
        **_pose(layout),  # type: ignore[arg-type]
    )


def _moving(i: int, seed: int) -> Scenario:
    """Arcs at 20-60 deg/s (both ways) and, every third room, a talker walking past."""
    rng = np.random.default_rng([seed, 2])
    rt60 = round(float(rng.uniform(*RT60_BINS[i % 3])), 3)
    snr = round(float(rng.uniform(*SNR_DB)), 2)
    sign = 1.0 if i % 2 == 0 else -1.0
    distance_track = None
    if i % 3 == 2:
        speed_m_s = float(rng.uniform(0.7, 1.2))  # walking; <= 60 deg/s at the closest point
        closest = float(rng.uniform(max(0.8, speed_m_s / math.radians(60.0)), 2.0))
        where: Where = ("free", "wall")[(i // 3) % 2]
        layout, track, distance_track = draw_walk_past(rng, closest, speed_m_s, MOVING_S, where)
        distance, tags = closest, (where, "walk-past")
    else:
        where = ("free", "wall")[i % 2]
        distance = round(float(rng.uniform(1.0, 2.5 if where == "free" else 1.6)), 2)
        speed = sign * round(float(rng.uniform(20.0, 60.0)), 1)
        # The talker walks an arc of at most 200 deg (130 next to a wall), then stands there.
        sweep_s = min(MOVING_S, (200.0 if where == "free" else 130.0) / abs(speed))
        layout, arc = draw_arc(rng, distance, speed, round(sweep_s, 2), where)
        track = arc if sweep_s >= MOVING_S else (*arc, (MOVING_S, arc[-1][1]))
        tags = (where, "arc")
    return Scenario(
        "moving",
        "triangle",
        round(distance, 3),
        tuple((round(t, 3), round(a, 3)) for t, a in track),
        rt60,
        seed,
        snr_db=snr,
        duration_s=MOVING_S,
        distance_track=(
            None
            if distance_track is None
            else tuple((round(t, 3), round(d, 4)) for t, d in distance_track)
        ),
        max_order=max_order(layout.room_dim_m, rt60),
        tags=tags,
        **_pose(layout),  # type: ignore[arg-type]
    )


def scenarios(quick: bool = False, seed_offset: int = 0) -> list[Scenario]:
    """All benchmark rooms of one split (``seed_offset``: :data:`SPLITS`), ``quick``: the first
    rooms of every group (:data:`COUNTS`).

    - ``1m``/``2m``/``3m``: the 20 cm triangle, white noise;
    - ``diffuse``: the triangle at 2 m, 4 noise point sources (2 babble + 2 pink) >= 2 m away
      (1 m in rooms too small) plus sensor noise;
    - ``point``: the triangle at 2 m with one point source >= 1 m away, a fan (5-20 dB) or a TV
      playing speech (0-10 dB below the talker), alternately;
    - ``4mic``/``respeaker``: the square-4mic-10cm and respeaker-usb-v2 presets at 2 m, white;
    - ``moving``: the triangle, 5 s, arcs at 1-2.5 m (1-1.6 m next to a wall) and 20-60 deg/s,
      of at most 200 deg (130 deg next to a wall; the talker then stands), and walks past (0.7-1.2
      m/s, closest 0.8-2 m, at most 60 deg/s there), white.

    Every group takes ``seed_offset`` (other speech, rooms, poses and noise).
    """
    out: list[Scenario] = []
    for group, (n_full, n_quick) in COUNTS.items():
        for i in range(n_quick if quick else n_full):
            seed = BASE_SEED[group] + i + seed_offset
            out.append(_moving(i, seed) if group == "moving" else _static(group, i, seed))
    return out


def extra_scenarios(group: str, n: int, seed_offset: int = 0) -> list[Scenario]:
    """``n`` more rooms of a static ``group`` past its :data:`COUNTS` (room index ``n_full`` on),
    drawn as the benchmark draws them, for diagnosis on more rooms of the tune split than the
    table holds. Their seeds stay below the next group's base, so never meet the held-out split's.
    """
    n_full = COUNTS[group][0]
    if group == "moving" or n_full + n > 1000:
        raise ValueError(f"no extra rooms for {group!r} x {n}")
    return [
        _static(group, i, BASE_SEED[group] + i + seed_offset) for i in range(n_full, n_full + n)
    ]


def rt60_bin(rt60_s: float) -> str:
    """The RT60 bin's label, e.g. ``"0.2-0.4 s"``."""
    for lo, hi in RT60_BINS:
        if rt60_s < hi or math.isclose(rt60_s, hi):
            return f"{lo:g}-{hi:g} s"
    return f">{RT60_BINS[-1][1]:g} s"
