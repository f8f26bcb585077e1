"""The engine's memory budget: its state and per-chunk arrays, estimated before any is made.

Pure arithmetic in floats (an absurd config gives huge numbers, not an overflow or an
allocation). The sizes follow what :class:`sslviz.engine.engine.Engine` builds; the chunk size
and the counts of delay states, azimuths, speeds and noise-window frames are the engine's own
formulas, defined here and used there.
"""

from __future__ import annotations

import math

from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.errors import SslvizError

LIMIT_BYTES = 256 * 2**20

# Frames per chunk: enough of them that numpy's per-call overhead is spread thin, few enough
# that a chunk's (frames, pairs, sub-windows, lags) arrays stay small (fresh large arrays cost
# page faults). Measured best near 128 frames for best mode's 3 x 49 states and 64 for paper
# mode's 3 x 4 x 25; this budget gives 136 and 66.
CHUNK_STATES = 20000
MIN_CHUNK_FRAMES, MAX_CHUNK_FRAMES = 32, 256

# What the correlation reads beyond the delay states (interpolation.INTERP_TAPS, at most).
_LAG_READ_MARGIN = 8
# Arrays of one chunk's (F, P, K, D) size alive at once: correlation, its mean, likelihood,
# prior, posterior and the temporaries between them.
_DELAY_COPIES = 6
# (F, A) arrays of one chunk: L(theta), scaled, evidence, tracker posterior and work rows.
_AZIMUTH_COPIES = 8


def chunk_frames(states_per_frame: float) -> int:
    """Frames per chunk for ``states_per_frame`` = pairs x sub-windows kept x delay states."""
    frames = CHUNK_STATES // states_per_frame if states_per_frame >= 1 else MAX_CHUNK_FRAMES
    return int(min(max(frames, MIN_CHUNK_FRAMES), MAX_CHUNK_FRAMES))


def n_speeds(config: EngineConfig) -> float:
    """The tracker's constant-speed hypotheses -max..max (V), as AzimuthTracker counts them
    (inf for a step too small to count with)."""
    step = config.tracker_speed_step_dps
    n_side = config.tracker_max_speed_dps / step if step > 0 else 0.0
    return 2.0 * round(n_side) + 1 if math.isfinite(n_side) else math.inf


def noise_window_frames(config: EngineConfig) -> int:
    """Frames of the activity gate's sliding-minimum window (its length, as the gate takes it)."""
    return round(config.noise_window_s * config.sample_rate_hz / config.hop_samples)


def sizes_bytes(geometry: ArrayGeometry, config: EngineConfig) -> dict[str, tuple[str, float]]:
    """The main memory items of an engine for ``geometry`` and a validated ``config``.

    ``{item: (what it is made of, bytes)}``; bytes are floats, possibly ``inf``.
    """
    fs, c = float(config.sample_rate_hz), float(config.speed_of_sound_m_s)
    n_mics, n_pairs = geometry.n_mics, geometry.n_pairs
    spacing_m = float(geometry.pair_spacing_m.max())
    # geometry.max_lag_samples and correlation.lag_states, in floats.
    max_lag = float(math.ceil(min(spacing_m / c * fs, 1e300)) + config.lag_margin_samples)
    n_lags = 2.0 * round(min(max_lag / config.lag_step_samples, 1e300)) + 1
    n_k = 1 if config.subwindow_combine == "average" else config.n_subwindows
    per_frame = n_pairs * n_k * n_lags
    frames = chunk_frames(per_frame)
    rows = frames * config.n_subwindows + 1  # distinct sub-windows of a chunk, at most
    nfft = config.subwindow_samples + max_lag + _LAG_READ_MARGIN + 1
    whole_lags = 2.0 * (max_lag + _LAG_READ_MARGIN) + 1
    n_az = float(round(360.0 / config.azimuth_step_deg))  # finite: validate() checked it
    speeds = n_speeds(config)
    # The SNR weighting's minimum-statistics floor keeps each bin's window; its running
    # quantile keeps one row.
    per_bin_window = config.snr_weighting != "off" and config.snr_noise_quantile == 0.0
    snr_bins = 5.0 * (nfft // 2 + 1) if per_bin_window else 0.0
    d = f"{_count(n_lags)} delay states"
    return {
        "delay states": (
            f"{frames} frames x {n_pairs} pairs x {n_k} sub-windows x {d}",
            _DELAY_COPIES * 8.0 * frames * per_frame,
        ),
        # gaussian_transition holds three (D, D) arrays at once while it builds the model.
        "Bayes motion model": (f"{d} x {d}", 3 * 8.0 * n_lags * n_lags),
        "sub-window spectra": (
            f"{rows} sub-windows x {n_mics} mics and {n_pairs} pairs x {_count(nfft)} FFT points",
            8.0 * rows * nfft * (n_mics + n_pairs) + 8.0 * rows * n_pairs * whole_lags,
        ),
        "frames": (
            f"{n_mics} mics x {frames} frames of {config.frame_samples} samples",
            2 * 8.0 * n_mics * (frames * config.hop_samples + config.frame_samples),
        ),
        "azimuth grid": (
            f"{_count(n_az)} azimuths x {_count(n_az)} (the confidence's exclusion zone) and x "
            f"{frames} frames",
            1.0 * n_az * n_az + _AZIMUTH_COPIES * 8.0 * frames * n_az + 48.0 * n_pairs * n_az,
        ),
        "tracker grid": (
            f"{_count(speeds)} speeds x {_count(n_az)} azimuths",
            8.0 * speeds * (4 * n_az + 2 * speeds),
        ),
        "noise window": (
            f"{_count(noise_window_frames(config))} frames of {config.hop_samples} samples"
            + (f" x {_count(nfft // 2 + 1)} bins" if per_bin_window else ""),
            # The SNR weighting's floor keeps each bin's window (and a few copies while it runs).
            8.0 * noise_window_frames(config) * (3 + snr_bins),
        ),
    }


def check_budget(
    geometry: ArrayGeometry, config: EngineConfig, limit_bytes: float = LIMIT_BYTES
) -> None:
    """Raise SslvizError when the engine would need more than ``limit_bytes`` (one line: the
    largest item, what makes it, its size, the total and the limit)."""
    sizes = sizes_bytes(geometry, config)
    total = sum(size for _, size in sizes.values())
    if total <= limit_bytes:
        return
    item, (what, size) = max(sizes.items(), key=lambda kv: kv[1][1])
    raise SslvizError(
        f"engine config too large for array {geometry.name!r}: the {item} ({what}) would take "
        f"{_mb(size)}, {_mb(total)} in all, over the limit of {_mb(limit_bytes)}; "
        f"{_cause(item)}"
    )


def _count(n: float) -> str:
    return f"{n:.0f}" if n < 1e9 else f"{n:.3g}"  # also inf


def _mb(n_bytes: float) -> str:
    mb = n_bytes / 2**20
    return f"{mb:.0f} MB" if mb < 1e6 else f"{mb:.3g} MB"


def _cause(item: str) -> str:
    """The config keys (and geometry) that size ``item``."""
    return {
        "delay states": "check speed_of_sound_m_s, lag_margin_samples, lag_step_samples, "
        "n_subwindows and the mic spacing",
        "Bayes motion model": "check speed_of_sound_m_s, lag_margin_samples, lag_step_samples "
        "and the mic spacing",
        "sub-window spectra": "check subwindow_samples, n_subwindows, speed_of_sound_m_s, "
        "lag_margin_samples and the mic spacing",
        "frames": "check frame_samples and hop_samples",
        "azimuth grid": "check azimuth_step_deg",
        "tracker grid": "check tracker_max_speed_dps, tracker_speed_step_dps and azimuth_step_deg",
        "noise window": "check noise_window_s (and hop_samples)",
    }[item]
