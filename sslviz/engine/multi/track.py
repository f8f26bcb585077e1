"""One tracked direction's state (:class:`Track`), and a call's births and deaths.

A track is an azimuth (deg) with a variance (deg^2: a random-walk Kalman filter on the circle),
an evidence level in [0, 1] and the frame it was last observed on. Its id is -1 while it is
tentative; ids are given at confirmation (:mod:`.lifecycle`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from sslviz.engine.result import TrackState

ACTIVE, COASTING = int(TrackState.ACTIVE), int(TrackState.COASTING)


@dataclass(eq=False)  # compared by identity: two tracks may hold equal values
class Track:
    azimuth_deg: float
    variance: float
    evidence: float
    last_seen: int
    born: int
    track_id: int = -1  # -1: tentative
    hits: int = 0
    probation: int = 0  # hits still needed before a seeded track stops following the lead
    # A confirmed track's last measurements (frame, azimuth deg), at most ``history_max``,
    # when contention is on.
    history: list[tuple[int, float]] | None = None
    history_max: int = 0
    history_weight: list[float] | None = None  # each measurement's frame weight w
    velocity: float | None = None  # deg/frame while in contention with another track
    # Its velocity was set with too few measurements to fit one (0 until they come).
    velocity_unfitted: bool = False
    # A velocity measurement came since the velocity was last fitted.
    velocity_fresh: bool = False
    contending: bool = False  # within ``contention_deg`` of another confirmed track

    def remember(self, frame: int, azimuth_deg: float, weight: float) -> None:
        """Add a measurement to ``history`` (kept on), dropping the oldest past ``history_max``."""
        h, hw = self.history, self.history_weight
        assert h is not None
        h.append((frame, azimuth_deg))
        if hw is not None:
            hw.append(weight)
        if len(h) > self.history_max:
            del h[0]
            if hw is not None:
                del hw[0]


@dataclass
class TrackEvents:
    """What happened in one call: ``(frame, track_id)`` pairs of births and deaths."""

    births: list[tuple[int, int]] = field(default_factory=list)
    deaths: list[tuple[int, int]] = field(default_factory=list)


def wrap(a: float) -> float:
    """An angle (deg) into (-180, 180]."""
    return 180.0 - (180.0 - a) % 360.0


def fit_velocity(
    history: list[tuple[int, float]], min_points: int, weights: list[float] | None = None
) -> float:
    """The slope (deg/frame) of a least-squares line through ``history``'s (frame, azimuth)
    points, unwrapped about the last one, each weighed by ``weights`` (None: all 1); 0 with
    fewer than ``min_points`` points."""
    n = len(history)
    if n < min_points:
        return 0.0
    f0, a0 = history[-1]
    ws = [1.0] * n if weights is None else weights
    sw = sum(ws)
    if sw <= 0.0:
        return 0.0
    ts = [float(f - f0) for f, _ in history]
    us = [(a - a0 + 180.0) % 360.0 - 180.0 for _, a in history]
    mt = sum(w * t for w, t in zip(ws, ts, strict=True)) / sw
    mu = sum(w * u for w, u in zip(ws, us, strict=True)) / sw
    stt = sum(w * (t - mt) ** 2 for w, t in zip(ws, ts, strict=True))
    if stt <= 0.0:
        return 0.0
    return sum(w * (t - mt) * (u - mu) for w, t, u in zip(ws, ts, us, strict=True)) / stt
