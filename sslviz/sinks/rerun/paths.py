"""Entity paths and timeline names of the Rerun recording: the single source of both.

Every entity of one sink lives under its ``prefix`` (``""`` for the root, or e.g.
``"stages/xcorr"`` when several engine variants are logged side by side). The sink, the
blueprint and ``sslviz live`` (its ``live/*`` series) all take their names from :class:`Paths`.
"""

from __future__ import annotations

from dataclasses import dataclass

AUDIO_TIMELINE = "audio_time"  # duration timeline driven by the sample clock
FRAME_TIMELINE = "frame"  # sequence timeline: engine frame index


@dataclass(frozen=True)
class Paths:
    """Entity paths of one sink, all below ``prefix``."""

    prefix: str = ""

    def _p(self, rel: str) -> str:
        base = self.prefix.strip("/")
        return f"/{base}/{rel}" if base else f"/{rel}"

    @property
    def root(self) -> str:
        return "/" + self.prefix.strip("/")

    # Static information.
    @property
    def config(self) -> str:
        return self._p("info/config")

    @property
    def info(self) -> str:
        return self._p("info/recording")

    @property
    def info_root(self) -> str:
        return self._p("info")

    @property
    def array3d(self) -> str:
        return self._p("array3d")

    # Top view: polar L(theta) around the array (y-up child of the view origin).
    @property
    def polar(self) -> str:
        return self._p("polar")

    @property
    def polar_top(self) -> str:
        return self._p("polar/top")

    # Time series.
    @property
    def azimuth(self) -> str:
        return self._p("azimuth")

    @property
    def confidence(self) -> str:
        return self._p("confidence")

    @property
    def postfilter(self) -> str:
        return self._p("postfilter")

    @property
    def events(self) -> str:
        return self._p("events")

    @property
    def audio(self) -> str:
        return self._p("audio")

    @property
    def tracker(self) -> str:
        return self._p("tracker")

    @property
    def tracker_plot(self) -> str:
        """The tracker heatmap's plot (image tiles, cursor and truth below it)."""
        return self._p("tracker/heatmap/plot")

    # Per pair.
    def pair(self, label: str) -> str:
        return self._p(f"pairs/{label}")

    def pair_plot(self, label: str) -> str:
        """The pair's posterior heatmap plot (image tiles, cursor and truth below it)."""
        return self._p(f"pairs/{label}/heatmap/plot")

    # Live session series (``sslviz live``).
    @property
    def live(self) -> str:
        return self._p("live")

    @property
    def live_latency_ms(self) -> str:
        return self._p("live/latency_ms")

    @property
    def live_overflows(self) -> str:
        return self._p("live/overflows")

    @property
    def live_dropped_blocks(self) -> str:
        return self._p("live/dropped_blocks")

    @property
    def live_level_dbfs(self) -> str:
        return self._p("live/level_dbfs")

    def live_level_dbfs_channel(self, channel: int) -> str:
        return self._p(f"live/level_dbfs/ch{channel}")
