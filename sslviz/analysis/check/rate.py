"""``rate``: the file's sample rate against the expected one, and whether another standard rate
explains delays that are out of scale."""

from __future__ import annotations

import math

from sslviz.analysis.check.report import CheckResult
from sslviz.analysis.check.spacing import SCALE_SNAPS, SNAP

STANDARD_RATES_HZ = (8000, 11025, 16000, 22050, 24000, 32000, 44100, 48000, 96000)
RATE_MATCH = 0.03


def rate_result(scale: float, rate_hz: int, expected_hz: int | None) -> CheckResult:
    """``rate``: the file's rate against the expected one; and, when the delays are out of
    scale (``scale`` != 1), whether another standard rate would explain them."""
    if expected_hz is not None and expected_hz != rate_hz:
        return CheckResult(
            "rate", "fail", (), float(rate_hz), float(expected_hz), "Hz",
            f"the recording is at {rate_hz} Hz but the array file or device says "
            f"{expected_hz} Hz: capture at {expected_hz} Hz or fix the file",
        )  # fmt: skip
    if math.isfinite(scale) and not any(abs(scale / s - 1.0) <= SNAP for s in SCALE_SNAPS):
        for true_rate in STANDARD_RATES_HZ:
            ratio = true_rate / rate_hz
            if true_rate != rate_hz and abs(scale / ratio - 1.0) <= RATE_MATCH:
                return CheckResult(
                    "rate", "warn", (), float(rate_hz), float(true_rate), "Hz",
                    f"the delays fit the geometry at {true_rate} Hz, not the file's {rate_hz} "
                    "Hz: the header's rate may be wrong",
                )  # fmt: skip
    return CheckResult("rate", "ok", (), float(rate_hz), None, "Hz", f"{rate_hz} Hz")
