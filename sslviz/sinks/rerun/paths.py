"""Entity paths and timeline names of the Rerun recording: the single source of both.

Every entity of one sink lives under its ``prefix`` (``""`` for the root, or e.g.
``"stages/xcorr"`` when several engine variants are logged side by side). The sink (its data),
:mod:`.static` (its styles), :mod:`.heatmap`, :mod:`.blueprint` (its views) and ``sslviz live``
(its ``live/*`` series) all take their names from :class:`Paths`; no entity path is spelled
anywhere else (a test checks every entity of a written recording against these members).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

AUDIO_TIMELINE = "audio_time"  # duration timeline driven by the sample clock
FRAME_TIMELINE = "frame"  # sequence timeline: engine frame index

Curve = Literal["xcorr", "prior", "posterior"]  # a pair's bar charts over lags
Delay = Literal["selected", "xcorr_argmax", "posterior_argmax", "truth"]  # its delays, samples


def subtree(path: str) -> str:
    """The blueprint query of ``path`` and every entity below it."""
    return f"{path}/**"


@dataclass(frozen=True)
class HeatmapPaths:
    """One posterior-over-time heatmap: ``root`` (its view's origin) and ``plot`` (the scaled
    image space) with the image tiles, the frame cursor and the truth line below it."""

    root: str

    @property
    def plot(self) -> str:
        return f"{self.root}/plot"

    @property
    def cursor(self) -> str:
        return f"{self.plot}/cursor"

    @property
    def truth(self) -> str:
        return f"{self.plot}/truth"

    def source_truth(self, source: int) -> str:
        """Source ``source``'s truth line (its index in the sidecar, from 0; several sources)."""
        return f"{self.plot}/truths/{source}"

    def image(self, tile: int) -> str:
        """Static image tile ``tile`` (its translation; the pixels below it)."""
        return f"{self.plot}/image/{tile}"

    def pixels(self, tile: int) -> str:
        return f"{self.plot}/image/{tile}/pixels"

    @property
    def live_image(self) -> str:
        """The rolling image of live sessions (its translation; the pixels below it)."""
        return f"{self.plot}/image/live"

    @property
    def live_pixels(self) -> str:
        return f"{self.plot}/image/live/pixels"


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
    def array3d(self) -> str:
        return self._p("array3d")

    @property
    def array3d_mics(self) -> str:
        return self._p("array3d/mics")

    @property
    def array3d_forward(self) -> str:
        return self._p("array3d/forward")

    # Top view: polar L(theta) around the array (y-up child of the view origin).
    @property
    def polar(self) -> str:
        return self._p("polar")

    @property
    def polar_top(self) -> str:
        return self._p("polar/top")

    @property
    def polar_mics(self) -> str:
        return self._p("polar/top/mics")

    @property
    def polar_forward(self) -> str:
        return self._p("polar/top/forward")

    @property
    def polar_rings(self) -> str:
        return self._p("polar/top/rings")

    @property
    def polar_compass(self) -> str:
        return self._p("polar/top/compass")

    @property
    def polar_likelihood(self) -> str:
        return self._p("polar/top/likelihood")

    @property
    def polar_estimate(self) -> str:
        return self._p("polar/top/estimate")

    @property
    def polar_truth(self) -> str:
        return self._p("polar/top/truth")

    def polar_source_truth(self, source: int) -> str:
        """Source ``source``'s truth arrow (its index in the sidecar, from 0; several sources)."""
        return self._p(f"polar/top/truths/{source}")

    def polar_track(self, track_id: int) -> str:
        """Track ``track_id``'s arrow (``--sources`` > 1)."""
        return self._p(f"polar/top/tracks/{track_id}")

    # Time series.
    @property
    def azimuth(self) -> str:
        return self._p("azimuth")

    @property
    def azimuth_estimate(self) -> str:
        return self._p("azimuth/estimate")

    @property
    def azimuth_truth(self) -> str:
        return self._p("azimuth/truth")

    def azimuth_source_truth(self, source: int) -> str:
        """Source ``source``'s true azimuth over time (its index in the sidecar, from 0)."""
        return self._p(f"azimuth/truths/{source}")

    @property
    def azimuth_reflection(self) -> str:
        """Mislocalized frames where a reflection likely won (a competing xcorr peak)."""
        return self._p("azimuth/reflection")

    def azimuth_track(self, track_id: int) -> str:
        """Track ``track_id``'s azimuth over time (``--sources`` > 1)."""
        return self._p(f"azimuth/tracks/{track_id}")

    @property
    def azimuth_error(self) -> str:
        return self._p("azimuth/error")

    @property
    def azimuth_mislocalized(self) -> str:
        return self._p("azimuth/mislocalized")

    @property
    def confidence(self) -> str:
        return self._p("confidence")

    @property
    def postfilter(self) -> str:
        return self._p("postfilter")

    @property
    def postfilter_decision(self) -> str:
        return self._p("postfilter/decision")

    @property
    def closure_residual(self) -> str:
        return self._p("postfilter/closure_residual")

    @property
    def grid_residual(self) -> str:
        return self._p("postfilter/grid_residual")

    @property
    def events(self) -> str:
        return self._p("events")

    @property
    def track_events(self) -> str:
        """Births, deaths and id switches of tracks (``--sources`` > 1)."""
        return self._p("events/tracks")

    @property
    def audio(self) -> str:
        return self._p("audio")

    @property
    def tracker_heatmap(self) -> HeatmapPaths:
        """The azimuth tracker's posterior over time."""
        return HeatmapPaths(self._p("tracker/heatmap"))

    def tracker_track(self, track_id: int) -> str:
        """Track ``track_id``'s azimuth as a line over the tracker heatmap (``--sources`` > 1)."""
        return f"{self.tracker_heatmap.plot}/tracks/{track_id}"

    # Per pair (``label`` as ArrayGeometry.pair_labels, e.g. "0-1").
    def pair_curves(self, label: str) -> str:
        return self._p(f"pairs/{label}/curves")

    def pair_curve(self, label: str, curve: Curve) -> str:
        return self._p(f"pairs/{label}/curves/{curve}")

    def pair_delays(self, label: str) -> str:
        return self._p(f"pairs/{label}/delay")

    def pair_delay(self, label: str, delay: Delay) -> str:
        return self._p(f"pairs/{label}/delay/{delay}")

    def pair_delay_source_truth(self, label: str, source: int) -> str:
        """Source ``source``'s true delay on the pair (its index in the sidecar, from 0)."""
        return self._p(f"pairs/{label}/delay/truths/{source}")

    def pair_decision(self, label: str) -> str:
        return self._p(f"pairs/{label}/decision")

    def pair_heatmap(self, label: str) -> HeatmapPaths:
        """The pair's posterior over time."""
        return HeatmapPaths(self._p(f"pairs/{label}/heatmap"))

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
