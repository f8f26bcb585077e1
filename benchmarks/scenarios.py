"""The accuracy benchmark's rooms: which :class:`~sslviz.simulate.scenarios.Scenario` s it runs.

The scenario type, its simulation and its disk cache are :mod:`sslviz.simulate.scenarios`
(shared with the room tests); this file only lists the benchmark's rooms and where they are
cached (``~/.cache/sslviz-bench``, or ``$SSLVIZ_BENCH_CACHE``).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from sslviz.simulate.scenarios import Scenario, Track

DEFAULT_CACHE = Path(os.environ.get("SSLVIZ_BENCH_CACHE", "~/.cache/sslviz-bench")).expanduser()

RT60S = (0.3, 0.6)


def _static(
    group: str, array: str, distance: float, azimuths: Iterable[int], noise: str, seed0: int
) -> list[Scenario]:
    out = []
    for r, rt60 in enumerate(RT60S):
        for az in azimuths:
            # Seeded by the azimuth, not its index, so quick rooms are a subset of the full set.
            seed = seed0 + 400 * r + int(az)
            out.append(Scenario(group, array, distance, float(az), rt60, seed, noise=noise))
    return out


def _track(start: float, speed: float, duration: float) -> Track:
    return ((0.0, start), (duration, start + speed * duration))


# (start azimuth deg, speed deg/s) of the moving-source tracks, 6 s each: 20..50 deg/s, both ways.
MOVING_TRACKS = ((-70.0, 25.0), (100.0, -35.0), (-160.0, 45.0), (20.0, -50.0))


def scenarios(quick: bool = False, seed_offset: int = 0) -> list[Scenario]:
    """All benchmark rooms (``quick``: a subset with every column, for a few-minute run).

    - ``1m``/``2m``/``3m``: the 20 cm triangle, azimuths every 30 deg (quick: every 90), RT60 0.3
      and 0.6 s, white noise at 14 dB SNR;
    - ``diffuse``: triangle at 2 m, every 45 deg (quick: 90), both RT60s, 4 noise point sources
      (2 babble + 2 pink) plus sensor noise, 14 dB SNR;
    - ``4mic``: the square-4mic-10cm preset at 2 m, every 30 deg (quick: 90), both RT60s, white;
    - ``respeaker``: the same with the respeaker-usb-v2 preset (4 mics on a 32 mm radius);
    - ``moving``: triangle at 2 m, 4 tracks at 25..50 deg/s, 2 each way (quick: 1 each way),
      both RT60s, white.

    ``seed_offset`` shifts every seed (other speech, rooms and noise): a held-out set to check
    that settings tuned on the default set carry over.
    """
    step = 90 if quick else 30
    out: list[Scenario] = []
    for d, dist in enumerate((1.0, 2.0, 3.0)):
        seed0 = 1000 * (d + 1) + seed_offset
        out += _static(f"{dist:g}m", "triangle", dist, range(0, 360, step), "white", seed0)
    out += _static("diffuse", "triangle", 2.0, range(0, 360, 90 if quick else 45), "diffuse", 5000)
    out += _static(
        "4mic", "square-4mic-10cm", 2.0, range(0, 360, step), "white", 6000 + seed_offset
    )
    out += _static(
        "respeaker", "respeaker-usb-v2", 2.0, range(0, 360, step), "white", 8000 + seed_offset
    )
    for r, rt60 in enumerate(RT60S):
        for k, (start, speed) in enumerate(MOVING_TRACKS):
            if quick and k >= 2:  # one track each way, so an angle bias does not read as lag
                continue
            out.append(
                Scenario(
                    "moving",
                    "triangle",
                    2.0,
                    _track(start, speed, 6.0),
                    rt60,
                    7000 + 100 * r + k + seed_offset,
                    duration_s=6.0,
                )
            )
    return out
