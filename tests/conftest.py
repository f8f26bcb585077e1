"""Shared fixtures: arrays and exactly delayed test signals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from sslviz.engine.geometry import ArrayGeometry

TRIANGLE_M = np.array([[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]])
SQUARE_M = np.array(
    [[0.05, 0.05, 0.0], [-0.05, 0.05, 0.0], [-0.05, -0.05, 0.0], [0.05, -0.05, 0.0]]
)


@pytest.fixture
def triangle() -> ArrayGeometry:
    return ArrayGeometry(TRIANGLE_M, name="triangle-20cm")


@pytest.fixture
def square() -> ArrayGeometry:
    return ArrayGeometry(SQUARE_M, name="square-10cm")


def delayed_noise(
    arrival_samples: np.ndarray, n_samples: int, seed: int = 0, band: bool = False
) -> np.ndarray:
    """``(n_samples, n_mics)`` white noise reaching mic m ``arrival_samples[m]`` late.

    Fractional delays are applied exactly in the frequency domain (circularly, on a longer
    signal that is then cut), so integer delays are exact sample shifts.
    """
    rng = np.random.default_rng(seed)
    pad = 64
    n = n_samples + 2 * pad
    s = rng.standard_normal(n)
    spectrum = np.fft.rfft(s)
    freqs = np.fft.rfftfreq(n)
    out = np.stack(
        [np.fft.irfft(spectrum * np.exp(-2j * np.pi * freqs * a), n=n) for a in arrival_samples],
        axis=1,
    )
    return out[pad : pad + n_samples] * 0.1


def far_field_arrivals(
    geometry: ArrayGeometry, azimuth_deg: float, fs: float = 16000, c: float = 343.0
) -> np.ndarray:
    """``(n_mics,)`` arrival times of a far-field plane wave from ``azimuth_deg``, samples."""
    az = np.deg2rad(azimuth_deg)
    u = np.array([np.cos(az), np.sin(az), 0.0])
    return -((geometry.positions_m - geometry.centroid_m) @ u) / c * fs


TRIANGLE_ARRAY_TOML = """[array]
name = "triangle-20cm"
mics = [[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]]
channels = [0, 1, 2]
"""
"""The triangle as a sidecar's ``[array]`` table."""


@pytest.fixture
def noise_rec_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """``rec.wav`` (1 s of noise from 60 deg at the triangle, 16 kHz, no sidecar) in the cwd."""
    arrivals = far_field_arrivals(ArrayGeometry(TRIANGLE_M), 60.0) + 30
    sf.write(tmp_path / "rec.wav", delayed_noise(arrivals, 16000, seed=3), 16000, subtype="PCM_16")
    monkeypatch.chdir(tmp_path)
    return tmp_path
