"""All checks of one recording: :func:`run_checks`.

The per-channel checks are :mod:`.channels`', ``delay_limit`` is :mod:`.delays`', the
geometry checks :mod:`.geometry_checks`' (``channel_offset`` :mod:`.offset`, ``spacing``
:mod:`.spacing`, ``rate`` :mod:`.rate`, ``channel_order`` :mod:`.order_choice`,
``orientation`` :mod:`.orientation`).
"""

from __future__ import annotations

import numpy as np

from sslviz.analysis.check.channels import ChannelSignal, channel_checks, measure_channels
from sslviz.analysis.check.delays import check_delay_limit, measure_delays
from sslviz.analysis.check.geometry_checks import GEOMETRY_CHECKS, geometry_checks
from sslviz.analysis.check.order_choice import (
    NEAR_SAMPLES,
    ORDER_GAIN_AT_TRUTH,
    ORDER_VS_TURN,
    TRUTH_FIT_SAMPLES,
)
from sslviz.analysis.check.rate import RATE_MATCH, STANDARD_RATES_HZ
from sslviz.analysis.check.report import CheckReport, CheckResult, OrderFit
from sslviz.analysis.check.spacing import (
    FAULT_OCTAVES,
    GAIN_FAIL,
    GAIN_WARN,
    SCALE_HIGH_FAIL,
    SCALE_HIGH_WARN,
    SCALE_LOW_FAIL,
    SCALE_LOW_WARN,
    SCALE_SNAPS,
    SNAP,
    STEERED_SCALES,
    TRUTH_GAIN_FAIL,
    UNITS_HIGH,
    UNITS_LOW,
)
from sslviz.analysis.evaluation import TruthFn
from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.resample import StreamingResampler

# (the thresholds were defined here before the geometry checks got modules of their own)
__all__ = [
    "FAULT_OCTAVES",
    "GAIN_FAIL",
    "GAIN_WARN",
    "NEAR_SAMPLES",
    "ORDER_GAIN_AT_TRUTH",
    "ORDER_VS_TURN",
    "RATE_MATCH",
    "SCALE_HIGH_FAIL",
    "SCALE_HIGH_WARN",
    "SCALE_LOW_FAIL",
    "SCALE_LOW_WARN",
    "SCALE_SNAPS",
    "SNAP",
    "STANDARD_RATES_HZ",
    "STEERED_SCALES",
    "TRUTH_FIT_SAMPLES",
    "TRUTH_GAIN_FAIL",
    "UNITS_HIGH",
    "UNITS_LOW",
    "run_checks",
]


def run_checks(
    audio: np.ndarray,
    sample_rate_hz: int,
    geometry: ArrayGeometry,
    *,
    truth_deg: TruthFn | None = None,
    speed_of_sound_m_s: float = 343.0,
    expected_rate_hz: int | None = None,
) -> CheckReport:
    """Check a recording against its array.

    ``audio`` ``(n, n_channels)`` float, every WAV channel, at ``sample_rate_hz``; the mics are
    the columns ``geometry.channels``. ``truth_deg`` maps ``(F,)`` times (s) to the talker's
    azimuth (deg), when known. ``expected_rate_hz``: the rate the array file or device says.
    """
    channels = geometry.channels
    # One float64 copy of the mic channels, channel-major (every statistic, the framer and
    # the resampler run along a channel); ``mics`` is its (n, n_mics) view.
    rows = np.asarray(audio).T[list(channels)].astype(np.float64, copy=False)
    mics = rows.T
    fs16 = EngineConfig().sample_rate_hz
    mics16 = _resample(mics, sample_rate_hz, fs16)
    enough = mics16.shape[0] >= EngineConfig().frame_samples * 8
    delays = measure_delays(mics16, geometry, speed_of_sound_m_s) if enough else None
    signal = ChannelSignal(mics, float(sample_rate_hz))
    stats = measure_channels(mics, float(sample_rate_hz), channels, delays, signal)
    results, unusable = channel_checks(mics, float(sample_rate_hz), stats, delays, signal)
    fit: OrderFit | None = None
    fix = None
    n_conf = 0
    if delays is not None:
        results.append(check_delay_limit(delays, channels))
        geo, fit, fix, n_conf = geometry_checks(
            delays, geometry, unusable, truth_deg, speed_of_sound_m_s, sample_rate_hz,
            expected_rate_hz,
        )  # fmt: skip
        results.extend(geo)
    else:
        for name in ("delay_limit", *GEOMETRY_CHECKS):
            results.append(CheckResult(name, "ok", (), None, None, "", "recording too short"))
    return CheckReport(
        results=tuple(results),
        fix=fix,
        channels=stats,
        delays=delays,
        order=fit,
        duration_s=mics.shape[0] / sample_rate_hz,
        n_confident_frames=n_conf,
    )


def _resample(mics: np.ndarray, rate_in: int, rate_out: int) -> np.ndarray:
    resampler = StreamingResampler(int(rate_in), rate_out, mics.shape[1])
    if resampler.is_identity:
        return mics
    return np.concatenate([resampler.push(mics), resampler.flush()])
