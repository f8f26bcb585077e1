"""``sslviz check``: what is wrong with the array, the channels or the recording.

Pure functions of audio and an array (numpy, scipy and :mod:`sslviz.engine`):
:mod:`.report` the result types, :mod:`.channels` the per-channel checks, :mod:`.delays` the
per-pair delays and ``delay_limit``, :mod:`.geometry_checks` the geometry checks in turn
(:mod:`.offset` a delayed channel, :mod:`.spacing` the scale, :mod:`.rate`, :mod:`.order` the
mic<->channel assignments' fits and :mod:`.order_choice` the one named, :mod:`.orientation`
rotation and mirror against a known direction; :mod:`.steered` and :mod:`.offset_steered`
steered power), :mod:`.run` all of them, :mod:`.streaming` the live checks.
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
