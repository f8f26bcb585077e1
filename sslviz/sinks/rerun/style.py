"""Colours (RGBA) and post-filter state styles of the Rerun recording (no rerun import)."""

from __future__ import annotations

from sslviz.engine.result import PostFilterReason
from sslviz.sinks.rerun.paths import Curve

RGBA = tuple[int, int, int, int]

C_XCORR: RGBA = (150, 150, 150, 130)
C_PRIOR: RGBA = (255, 160, 40, 255)
C_POSTERIOR: RGBA = (70, 150, 255, 255)
C_SELECTED: RGBA = (70, 150, 255, 255)
C_POST_PEAK: RGBA = (140, 200, 255, 255)
C_TRUTH: RGBA = (80, 220, 120, 255)
C_ESTIMATE: RGBA = (255, 90, 90, 255)
C_ERROR: RGBA = (255, 200, 60, 255)
C_MARK: RGBA = (255, 40, 40, 255)
C_MIC: RGBA = (230, 230, 230, 255)
C_GRID: RGBA = (90, 90, 100, 255)
C_CURVE: RGBA = (90, 180, 255, 255)
C_FORWARD: RGBA = (200, 200, 200, 255)  # the +x arrows
C_CONFIDENCE: RGBA = (200, 200, 255, 255)
C_CLOSURE: RGBA = (230, 60, 60, 255)
C_GRID_RESIDUAL: RGBA = (200, 40, 120, 255)
C_CURSOR: RGBA = (255, 255, 255, 255)  # the heatmaps' frame cursor
C_HEAT_TRUTH: RGBA = (80, 220, 120, 160)  # truth line over a heatmap

# Bar widths of the curves, as a share of the lag step: nested, so overlaid series stay readable.
BAR_WIDTHS: tuple[tuple[Curve, RGBA, float], ...] = (
    ("xcorr", C_XCORR, 0.95),
    ("posterior", C_POSTERIOR, 0.65),
    ("prior", C_PRIOR, 0.3),
)

# A pair's post-filter states (see sslviz.analysis.explain.pair_state): (value, label, color).
PAIR_STATES: tuple[tuple[str, str, RGBA], ...] = (
    ("accepted", "accepted", (60, 190, 90, 255)),
    ("rejected:closure", "rejected (closure, this pair blamed)", (230, 60, 60, 255)),
    ("rejected:grid", "rejected (grid, this pair blamed)", (200, 40, 120, 255)),
    ("held:closure", "held (closure failed elsewhere)", (240, 150, 50, 255)),
    ("held:grid", "held (grid failed elsewhere)", (220, 170, 80, 255)),
    ("held:inactive", "held (inactive frame)", (110, 110, 120, 255)),
    ("off", "post-filter off", (80, 130, 220, 255)),
)
# The frame's post-filter decision (FrameBatch.reason): (value, label, color).
GLOBAL_STATES: tuple[tuple[str, str, RGBA], ...] = (
    (PostFilterReason.ACCEPTED.label, "accepted", (60, 190, 90, 255)),
    (PostFilterReason.REJECT_CLOSURE.label, "rejected: closure", (230, 60, 60, 255)),
    (PostFilterReason.REJECT_GRID.label, "rejected: grid", (200, 40, 120, 255)),
    (PostFilterReason.HELD_INACTIVE.label, "held: inactive", (110, 110, 120, 255)),
    (PostFilterReason.NOT_CHECKED.label, "post-filter off", (80, 130, 220, 255)),
)

# Colors of the stage variants (error series in the comparison tab).
VARIANT_COLORS: dict[str, RGBA] = {
    "xcorr": (200, 200, 200, 255),
    "bayes": (255, 160, 40, 255),
    "full": (70, 150, 255, 255),
}
_PALETTE: list[RGBA] = [
    (230, 90, 200, 255),
    (90, 220, 200, 255),
    (240, 220, 90, 255),
    (160, 120, 255, 255),
]


def variant_color(prefix: str) -> RGBA | None:
    """Color of the sink with ``prefix`` in comparisons (None for the unprefixed main sink)."""
    name = prefix.strip("/").split("/")[-1]
    if not name:
        return None
    return VARIANT_COLORS.get(name, _PALETTE[sum(name.encode()) % len(_PALETTE)])


# Track colours (``--sources`` > 1), by track id in turn: apart from the estimate (red), the
# truth (green) and L(theta) (blue).
TRACK_COLORS: tuple[RGBA, ...] = (
    (255, 165, 0, 255),
    (220, 80, 255, 255),
    (0, 220, 230, 255),
    (255, 240, 60, 255),
    (255, 110, 170, 255),
    (150, 255, 90, 255),
    (140, 140, 255, 255),
    (255, 200, 150, 255),
)


def track_color(track_id: int) -> RGBA:
    """Colour of track ``track_id`` (ids cycle through :data:`TRACK_COLORS`)."""
    return TRACK_COLORS[track_id % len(TRACK_COLORS)]
