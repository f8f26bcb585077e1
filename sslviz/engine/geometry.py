"""Microphone-array geometry: positions, pairs, delay states and the delay sign.

Conventions (used everywhere in sslviz):

- mic positions are ``(n_mics, 3)`` in metres; x forward, y left, z up;
- azimuth is in degrees, 0 deg = +x, counter-clockwise (towards +y) positive, reported in
  (-180, 180] (:func:`wrap_deg`);
- pairs are ``(i, j)`` with ``i < j``, in ``itertools.combinations`` order;
- the delay of pair ``(i, j)`` is ``t_ij = arrival time at mic i - arrival time at mic j``,
  in samples. It is the lag ``tau`` that maximizes ``sum_t x_i(t) x_j(t - tau)`` (paper eq. 5),
  and it is positive when the sound reaches mic j first.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from sslviz.errors import SslvizError

COINCIDENT_TOLERANCE_M = 1e-3
# Mic coordinates beyond this are a mistake, not an array (and their distances overflow).
MAX_COORDINATE_M = 1000.0


@dataclass(frozen=True, eq=False)
class ArrayGeometry:
    """A validated microphone array.

    ``positions_m`` is ``(n_mics, 3)``. ``channels[m]`` is the input channel that carries mic m;
    ``n_input_channels`` is how many channels the device or file must have at least.
    """

    positions_m: np.ndarray
    name: str = "array"
    channels: tuple[int, ...] = ()
    n_input_channels: int = 0
    description: str = ""
    pairs: tuple[tuple[int, int], ...] = field(init=False)

    def __post_init__(self) -> None:
        pos = np.asarray(self.positions_m, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 3:
            raise SslvizError(
                f"array {self.name!r}: mic positions must be rows of [x, y, z] metres, "
                f"got shape {pos.shape}"
            )
        n_mics = pos.shape[0]
        if n_mics < 2:
            raise SslvizError(f"array {self.name!r}: needs at least 2 mics, got {n_mics}")
        outside = ~(np.abs(pos) <= MAX_COORDINATE_M)  # nan and inf included
        if outside.any():
            m, axis = np.argwhere(outside)[0]
            raise SslvizError(
                f"array {self.name!r}: mic {m} {'xyz'[axis]} = {pos[m, axis]:g} m must be a "
                f"finite number in [-{MAX_COORDINATE_M:g}, {MAX_COORDINATE_M:g}] m"
            )
        for i, j in itertools.combinations(range(n_mics), 2):
            if np.linalg.norm(pos[i] - pos[j]) < COINCIDENT_TOLERANCE_M:
                raise SslvizError(
                    f"array {self.name!r}: mics {i} and {j} are coincident "
                    f"(closer than {COINCIDENT_TOLERANCE_M * 1000:g} mm)"
                )
        horizontal = pos[:, :2] - pos[:, :2].mean(axis=0)
        if np.abs(horizontal).max() < COINCIDENT_TOLERANCE_M / 2:
            raise SslvizError(
                f"array {self.name!r}: all mics lie on one vertical line (x and y within "
                f"{COINCIDENT_TOLERANCE_M * 1000:g} mm), so no azimuth can be told; positions "
                "are x forward, y left, z up"
            )
        channels = tuple(int(c) for c in self.channels) or tuple(range(n_mics))
        if len(channels) != n_mics:
            raise SslvizError(
                f"array {self.name!r}: {len(channels)} channels given for {n_mics} mics"
            )
        if min(channels) < 0 or len(set(channels)) != n_mics:
            raise SslvizError(
                f"array {self.name!r}: channels must be distinct non-negative indices, "
                f"got {list(channels)}"
            )
        n_input = int(self.n_input_channels) or max(channels) + 1
        if max(channels) >= n_input:
            raise SslvizError(
                f"array {self.name!r}: channel {max(channels)} is out of range "
                f"for {n_input} input channels"
            )
        pos.setflags(write=False)
        object.__setattr__(self, "positions_m", pos)
        object.__setattr__(self, "channels", channels)
        object.__setattr__(self, "n_input_channels", n_input)
        object.__setattr__(self, "pairs", tuple(itertools.combinations(range(n_mics), 2)))

    @property
    def n_mics(self) -> int:
        return int(self.positions_m.shape[0])

    @property
    def n_pairs(self) -> int:
        return len(self.pairs)

    @property
    def pair_labels(self) -> list[str]:
        """Names like ``"0-2"`` for pair (0, 2)."""
        return [f"{i}-{j}" for i, j in self.pairs]

    @property
    def pair_spacing_m(self) -> np.ndarray:
        """``(n_pairs,)`` distance between the two mics of each pair, metres."""
        i, j = np.array(self.pairs).T
        return np.linalg.norm(self.positions_m[j] - self.positions_m[i], axis=1)

    @property
    def centroid_m(self) -> np.ndarray:
        return self.positions_m.mean(axis=0)

    def is_collinear(self) -> bool:
        """True when all mics lie on one line seen from above (azimuth is in the horizontal
        plane), so front and back cannot be told apart."""
        centered = (self.positions_m - self.centroid_m)[:, :2]
        s = np.linalg.svd(centered, compute_uv=False)
        return bool(s.size < 2 or s[1] < 1e-6 * max(s[0], 1e-12))

    def max_delay_samples(self, sample_rate_hz: float, speed_of_sound_m_s: float) -> np.ndarray:
        """``(n_pairs,)`` largest physically possible |t_ij|, samples (fractional)."""
        return self.pair_spacing_m / speed_of_sound_m_s * sample_rate_hz

    def max_lag_samples(
        self, sample_rate_hz: float, speed_of_sound_m_s: float, margin_samples: int
    ) -> int:
        """The integer L of the lag states -L..L shared by all pairs: ceil(max spacing) + margin."""
        return int(
            math.ceil(float(self.max_delay_samples(sample_rate_hz, speed_of_sound_m_s).max()))
            + margin_samples
        )

    def delay_grid_samples(
        self,
        azimuth_deg: np.ndarray,
        sample_rate_hz: float,
        speed_of_sound_m_s: float,
        source_distance_m: float | None = None,
    ) -> np.ndarray:
        """``(n_azimuths, n_pairs)`` expected t_ij for a source in the array's plane, samples.

        ``source_distance_m=None`` is far field; otherwise the source stands at that distance from
        the array's centroid, at height of the centroid.
        """
        az = np.deg2rad(np.asarray(azimuth_deg, dtype=np.float64))
        unit = np.stack([np.cos(az), np.sin(az), np.zeros_like(az)], axis=1)
        pos = self.positions_m - self.centroid_m
        if source_distance_m is None:
            # Arrival time at mic m is -(p_m . u) / c up to a constant.
            arrival = -(unit @ pos.T) / speed_of_sound_m_s
        else:
            src = unit * source_distance_m
            arrival = np.linalg.norm(src[:, None, :] - pos[None, :, :], axis=2) / speed_of_sound_m_s
        i, j = np.array(self.pairs).T
        return (arrival[:, i] - arrival[:, j]) * sample_rate_hz

    def describe(self) -> str:
        return f"{self.name} ({self.n_mics} mics, {self.n_pairs} pairs)"


def wrap_deg(angle_deg: np.ndarray | float) -> np.ndarray:
    """Angles wrapped to (-180, 180] degrees (same shape as the input)."""
    a = np.asarray(angle_deg, dtype=np.float64)
    w = 180.0 - np.mod(180.0 - a, 360.0)
    # np.mod can round up to exactly 360.0 for a hair above 180: fold that back to +180.
    return np.where(w <= -180.0, w + 360.0, w) + 0.0


def angular_error_deg(estimate_deg: np.ndarray, truth_deg: np.ndarray) -> np.ndarray:
    """Absolute angular difference in [0, 180] degrees (NaN where either is NaN)."""
    return np.abs(wrap_deg(np.asarray(estimate_deg) - np.asarray(truth_deg)))
