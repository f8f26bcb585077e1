"""Entity paths, colours and per-channel figures of a ``sslviz check --save`` recording."""

from __future__ import annotations

from dataclasses import dataclass

from sslviz.sinks.rerun.style import RGBA

C_OK: RGBA = (110, 160, 230, 255)
C_FLAGGED: RGBA = (240, 80, 70, 255)
C_LIMIT: RGBA = (240, 80, 70, 255)
C_HIST: RGBA = (110, 160, 230, 255)
C_DECLARED: RGBA = (255, 160, 40, 255)
C_OTHERS: RGBA = (130, 130, 140, 255)
HIST_BIN_SAMPLES = 0.25


@dataclass(frozen=True)
class ChannelFigure:
    """One per-channel bar chart: ``field`` of ChannelStats, its ``check``, title and unit."""

    field: str
    check: str
    title: str


CHANNEL_FIGURES: tuple[ChannelFigure, ...] = (
    ChannelFigure("level_rel_db", "gain", "level vs median (dB)"),
    ChannelFigure("clipping_pct", "clipping", "clipped samples (%)"),
    ChannelFigure("dc_pct", "dc_offset", "DC (% full scale)"),
    ChannelFigure("hum_db", "hum", "hum 50/60 Hz (dB)"),
    ChannelFigure("negative_share", "polarity", "polarity: share negative"),
    ChannelFigure("mix_r2", "duplicate", "duplicate: R² of a mix"),
)
# A dead channel is flagged on the level chart too.
LEVEL_CHECKS = ("gain", "dead")


@dataclass(frozen=True)
class CheckPaths:
    """Entity paths of a check recording (the only place they are spelled)."""

    root: str = "/check"

    @property
    def report(self) -> str:
        return f"{self.root}/report"

    @property
    def channels(self) -> str:
        return f"{self.root}/channels"

    def channel_figure(self, field: str) -> str:
        return f"{self.root}/channels/{field}"

    def channel_bars(self, field: str, flagged: bool) -> str:
        return f"{self.root}/channels/{field}/{'flagged' if flagged else 'ok'}"

    def pair(self, label: str) -> str:
        return f"{self.root}/pairs/{label}"

    def pair_histogram(self, label: str) -> str:
        return f"{self.root}/pairs/{label}/histogram"

    def pair_limit(self, label: str) -> str:
        return f"{self.root}/pairs/{label}/limit"

    @property
    def delays(self) -> str:
        return f"{self.root}/delays"

    def pair_delays(self, label: str) -> str:
        return f"{self.root}/delays/{label}"

    @property
    def confident_pairs(self) -> str:
        return f"{self.root}/confident_pairs"

    @property
    def fit(self) -> str:
        return f"{self.root}/fit"

    def fit_bars(self, which: str) -> str:
        return f"{self.root}/fit/{which}"

    @property
    def array(self) -> str:
        return f"{self.root}/array"

    @property
    def array_top(self) -> str:
        return f"{self.root}/array/top"

    @property
    def array_declared(self) -> str:
        return f"{self.root}/array/top/declared"

    @property
    def array_fix(self) -> str:
        return f"{self.root}/array/top/fix"

    @property
    def array_moves(self) -> str:
        return f"{self.root}/array/top/moves"

    @property
    def array_forward(self) -> str:
        return f"{self.root}/array/top/forward"
