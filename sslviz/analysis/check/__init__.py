"""``sslviz check``: what is wrong with the array, the channels or the recording.

Pure functions of audio and an array (numpy, scipy and :mod:`sslviz.engine`):
:mod:`.report` the result types, :mod:`.channels` the per-channel checks, :mod:`.delays` the
per-pair delays and their checks, :mod:`.order` the mic<->channel assignment,
:mod:`.orientation` rotation and mirror against a known direction, :mod:`.run` all of them.
"""

from sslviz.analysis.check.report import (
    CHECK_NAMES,
    ArrayFix,
    ChannelStats,
    CheckReport,
    CheckResult,
    DelayStats,
    OrderFit,
    Status,
)

__all__ = [
    "CHECK_NAMES",
    "ArrayFix",
    "ChannelStats",
    "CheckReport",
    "CheckResult",
    "DelayStats",
    "OrderFit",
    "Status",
]
