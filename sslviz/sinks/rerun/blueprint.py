"""The default viewer layout (blueprint) sent with a recording.

Entity names come from :class:`sslviz.sinks.rerun.paths.Paths`, as the sink logs them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun.blueprint as rrb

from sslviz.engine.geometry import ArrayGeometry
from sslviz.sinks.rerun.paths import AUDIO_TIMELINE, Paths, subtree


def _azimuth_view(paths: Paths, with_truth: bool) -> rrb.TimeSeriesView:
    """Azimuth estimate (and truth, error, mislocalization marks) over time, degrees."""
    return rrb.TimeSeriesView(
        origin=paths.azimuth,
        contents=[subtree(paths.azimuth)],
        name="azimuth (deg): estimate" + (", truth, error" if with_truth else ""),
        axis_y=rrb.ScalarAxis(range=(-180.0, 180.0)),
        plot_legend=rrb.PlotLegend(corner="LeftTop"),
    )


def _pair_column(paths: Paths, label: str, legend: bool, compact: bool) -> rrb.Vertical:
    """Curves, heatmap, delays and decision of one pair; ``legend`` shows the plot legends."""
    return rrb.Vertical(
        rrb.BarChartView(
            origin=paths.pair_curves(label),
            name=f"{label}: posterior (blue), prior (orange), xcorr scaled (gray)",
            plot_legend=rrb.PlotLegend(visible=False),
        ),
        rrb.Spatial2DView(
            origin=paths.pair_heatmap(label).root,
            name=f"{label}: posterior over time (lag ↑, frame →)",
        ),
        rrb.TimeSeriesView(
            origin=paths.pair_delays(label),
            name=f"{label}: delay (samples)",
            plot_legend=rrb.PlotLegend(corner="LeftTop", visible=legend),
        ),
        rrb.StateTimelineView(origin=paths.pair_decision(label), name=f"{label}: post-filter"),
        row_shares=[2.2, 2.0, 2.2, 1.7] if compact else [3.0, 2.0, 3.0, 1.2],
        name=f"pair {label}",
    )


def default_blueprint(
    geometry: ArrayGeometry,
    with_truth: bool = False,
    stage_variants: Sequence[str] = (),
    *,
    prefix: str = "",
    active_tab: int = 0,
    live: bool = False,
    with_tracker: bool = False,
) -> rrb.Blueprint:
    """The default layout: one column per mic pair, the polar view, azimuth plot and audio beside.

    ``stage_variants`` are the prefixes of sinks that logged the same recording with different
    engine stages (e.g. ``["stages/xcorr", "stages/bayes", "stages/full"]``); with them a
    "Stage comparison" tab shows each variant's azimuth over time (with the truth when known).
    ``prefix`` is the sink shown in the Overview tab (default ``""``: the unprefixed main sink;
    pass e.g. ``stage_variants[-1]`` when only variants were logged). ``with_tracker`` (best
    mode) adds a "Tracker" tab: the azimuth tracker's posterior over time, which picks the
    reported azimuth, above the azimuth plot. ``active_tab``: 0 overview, then tracker (if any),
    then stage comparison (if any), then array & config. ``live`` adds a "Live" tab last:
    processing latency, input overflows / dropped blocks, input level per channel and the
    array checks' problems (``live/...`` entities of ``sslviz live``).
    """
    variants = [v.strip("/") for v in stage_variants]
    centered = geometry.positions_m - geometry.centroid_m
    radius = float(max(np.linalg.norm(centered, axis=1).max(), 1e-3))
    main = Paths(prefix)

    pair_columns = [
        _pair_column(main, label, legend=i == 0, compact=geometry.n_pairs > 3)
        for i, label in enumerate(geometry.pair_labels)
    ]
    n_pairs = len(pair_columns)
    if n_pairs <= 3:
        pairs_container: rrb.Container = rrb.Horizontal(*pair_columns, name="pairs")
    else:
        # 4+ mics: two rows of pair columns keep each column wide enough to read.
        per_row = (n_pairs + 1) // 2
        rows = [
            rrb.Horizontal(*pair_columns[i : i + per_row], name="pairs")
            for i in range(0, n_pairs, per_row)
        ]
        pairs_container = rrb.Vertical(*rows, name="pairs")

    side = rrb.Vertical(
        rrb.Spatial2DView(
            origin=main.polar,
            name="L(θ) (blue), estimate (red)"
            + (", truth (green)" if with_truth else "")
            + "; top view, x →",
            background=[20, 20, 24],
        ),
        _azimuth_view(main, with_truth),
        rrb.TimeSeriesView(
            origin=main.confidence,
            name="confidence",
            axis_y=rrb.ScalarAxis(range=(-0.02, 1.05)),
            plot_legend=rrb.PlotLegend(visible=False),
        ),
        rrb.AudioView(origin=main.audio, name="audio"),
        rrb.TextLogView(origin=main.events, name="mislocalizations" if with_truth else "events"),
        row_shares=[5.0, 3.0, 1.3, 1.0, 1.6],
        name="localization",
    )
    share_pairs = 3.0 if n_pairs <= 3 else 3.4
    overview = rrb.Horizontal(
        pairs_container, side, column_shares=[share_pairs, 1.25], name="Overview"
    )

    tabs: list[rrb.Container] = [overview]
    if with_tracker:
        tabs.append(
            rrb.Vertical(
                rrb.Spatial2DView(
                    origin=main.tracker_heatmap.root,
                    name="tracker posterior over time (azimuth ↑ from −180° to +180°, frame →)"
                    + ("; truth green" if with_truth else ""),
                ),
                _azimuth_view(main, with_truth),
                row_shares=[3.0, 2.0],
                name="Tracker",
            )
        )
    if variants:
        views = []
        for v in variants:
            paths = Paths(v)
            views.append(
                rrb.TimeSeriesView(
                    origin=paths.azimuth,
                    name=f"{v}: azimuth (deg)" + (" vs truth" if with_truth else ""),
                    axis_y=rrb.ScalarAxis(range=(-180.0, 180.0)),
                    plot_legend=rrb.PlotLegend(corner="LeftTop"),
                )
            )
        if with_truth:
            views.append(
                rrb.TimeSeriesView(
                    origin=Paths().root,
                    contents=[Paths(v).azimuth_error for v in variants],
                    name="azimuth error (deg), all variants",
                    axis_y=rrb.ScalarAxis(range=(-180.0, 180.0)),
                    plot_legend=rrb.PlotLegend(corner="LeftTop"),
                )
            )
        tabs.append(rrb.Vertical(*views, name="Stage comparison"))

    tabs.append(
        rrb.Horizontal(
            rrb.Spatial3DView(
                origin=main.array3d,
                name="array (3D, x forward, z up)",
                eye_controls=rrb.EyeControls3D(
                    position=[-6.0 * radius, -8.0 * radius, 6.0 * radius],
                    look_target=[0.0, 0.0, 0.0],
                    eye_up=[0.0, 0.0, 1.0],
                ),
            ),
            rrb.Vertical(
                rrb.TextDocumentView(origin=main.info, name="recording"),
                rrb.TextDocumentView(origin=main.config, name="engine config"),
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(origin=main.postfilter, name="post-filter residuals (samples)"),
                rrb.StateTimelineView(
                    origin=main.root,
                    contents=[main.postfilter_decision]
                    + [main.pair_decision(label) for label in geometry.pair_labels],
                    name="post-filter decisions",
                ),
            ),
            name="Array & config",
        )
    )
    if live:
        tabs.append(
            rrb.Vertical(
                rrb.TimeSeriesView(
                    origin=main.live_latency_ms,
                    name="latency (ms): block arrival -> sinks, per frame",
                    plot_legend=rrb.PlotLegend(visible=False),
                ),
                rrb.TimeSeriesView(
                    origin=main.live,
                    contents=[main.live_overflows, main.live_dropped_blocks],
                    name="input overflows and dropped blocks (totals)",
                ),
                rrb.TimeSeriesView(
                    origin=main.live_level_dbfs, name="input level per channel (dBFS)"
                ),
                rrb.TextLogView(origin=main.events, name="events"),
                rrb.TextLogView(origin=main.live_checks, name="array checks"),
                row_shares=[2.0, 1.5, 2.0, 1.0, 1.0],
                name="Live",
            )
        )

    return rrb.Blueprint(
        rrb.Tabs(*tabs, active_tab=min(active_tab, len(tabs) - 1)),
        rrb.TimePanel(timeline=AUDIO_TIMELINE, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        collapse_panels=False,
    )
