"""``sslviz check --save``: the check's figures as a Rerun recording, with its own layout.

Everything is static (a check looks at the whole recording at once) but the delays over time,
on the ``audio_time`` timeline of replay. Entity layout, all below
``check/`` (:class:`~sslviz.sinks.rerun.check_paths.CheckPaths` spells every path)::

    check/report                          TextDocument: one row per check, the fix as TOML
    check/channels/<figure>/{ok,flagged}  BarChart per WAV channel (level, clipping, DC, hum,
                                          polarity, duplicate); flagged: a check warns/fails
    check/pairs/<i-j>/{histogram,limit}   BarChart: confident frames per delay bin (samples),
                                          and the physical limits +-d/c*fs as two thin bars
    check/delays/<i-j>                    confident delays over time (audio_time), samples
    check/confident_pairs                 pairs confident in each analysed frame (audio_time)
    check/fit/{declared,best,others}      BarChart: RMS residual of the assignments tried
    check/array/top/{declared,fix,moves}  top view: declared mics labelled with their channel
                                          (and the fix's, where it differs), fix positions
                                          no declared mic has, where each channel moves
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from sslviz.analysis.check.report import CheckReport
from sslviz.engine.geometry import ArrayGeometry
from sslviz.sinks.rerun.check_paths import (
    C_DECLARED,
    C_FLAGGED,
    C_HIST,
    C_LIMIT,
    C_OK,
    C_OTHERS,
    CHANNEL_FIGURES,
    HIST_BIN_SAMPLES,
    LEVEL_CHECKS,
    CheckPaths,
)
from sslviz.sinks.rerun.check_report import report_markdown
from sslviz.sinks.rerun.options import RerunOptions
from sslviz.sinks.rerun.paths import AUDIO_TIMELINE
from sslviz.sinks.rerun.session import SavedRrd, open_recording
from sslviz.sinks.rerun.style import C_ESTIMATE, C_GRID, C_TRUTH, RGBA


def _flagged_channels(report: CheckReport, checks: Sequence[str]) -> set[int]:
    return {c for r in report.problems if r.check in checks for c in r.channels}


def _bars(
    rec: rr.RecordingStream, path: str, x: np.ndarray, y: np.ndarray, color: RGBA, width: float
) -> None:
    rec.log(
        path,
        rr.BarChart(
            np.asarray(y, np.float32),
            color=list(color),
            abscissa=np.asarray(x, np.float32),
            widths=np.full(len(x), width, np.float32),
        ),
        static=True,
    )


def log_channels(rec: rr.RecordingStream, paths: CheckPaths, report: CheckReport) -> None:
    """One bar chart per figure over WAV channels; flagged channels in their own series."""
    stats = report.channels
    chans = np.asarray(stats.channels, dtype=np.float64)
    for fig in CHANNEL_FIGURES:
        values = np.nan_to_num(np.asarray(getattr(stats, fig.field), dtype=np.float64))
        checks = LEVEL_CHECKS if fig.check == "gain" else (fig.check,)
        flagged = _flagged_channels(report, checks)
        mask = np.array([c in flagged for c in stats.channels], dtype=bool)
        for is_flagged, color in ((False, C_OK), (True, C_FLAGGED)):
            sel = mask if is_flagged else ~mask
            if sel.any():
                _bars(
                    rec,
                    paths.channel_bars(fig.field, is_flagged),
                    chans[sel],
                    values[sel],
                    color,
                    0.7,
                )


def pair_labels(report: CheckReport) -> list[str]:
    """``"i-j"`` per pair of the report's delays, as :attr:`ArrayGeometry.pair_labels`."""
    return [] if report.delays is None else [f"{i}-{j}" for i, j in report.delays.pairs]


def log_pairs(rec: rr.RecordingStream, paths: CheckPaths, report: CheckReport) -> None:
    """Per pair: histogram of the confident frames' delays and the physical limits."""
    delays = report.delays
    if delays is None:
        return
    # Wide enough for the limits and every delay seen, no wider: a narrow peak stays visible.
    seen = np.abs(delays.delay_samples[delays.confident & np.isfinite(delays.delay_samples)])
    limit_max = float(np.max(delays.limit_samples))
    edge = max(1.5 * limit_max + 1.0, float(seen.max(initial=0.0)) + 0.5)
    edge = min(edge, max(float(delays.search_samples), limit_max + 1.0))
    n_bins = int(np.ceil(edge / HIST_BIN_SAMPLES))
    bins = np.arange(-n_bins, n_bins + 1) * HIST_BIN_SAMPLES
    centres = 0.5 * (bins[:-1] + bins[1:])
    for p, label in enumerate(pair_labels(report)):
        counts, _ = np.histogram(delays.pair_delays(p), bins=bins)
        _bars(rec, paths.pair_histogram(label), centres, counts, C_HIST, HIST_BIN_SAMPLES * 0.9)
        limit = float(delays.limit_samples[p])
        top = max(float(counts.max(initial=0)), 1.0)
        _bars(
            rec, paths.pair_limit(label), np.array([-limit, limit]), np.full(2, top), C_LIMIT, 0.12
        )


PAIR_COLORS: tuple[RGBA, ...] = (
    (110, 160, 230, 255),
    (255, 160, 40, 255),
    (80, 220, 120, 255),
    (230, 90, 200, 255),
    (240, 220, 90, 255),
    (90, 220, 200, 255),
    (200, 200, 200, 255),
    (160, 120, 255, 255),
)


def log_delays_over_time(rec: rr.RecordingStream, paths: CheckPaths, report: CheckReport) -> None:
    """Each pair's confident delays at their frame times (``audio_time``), one series a pair."""
    delays = report.delays
    if delays is None:
        return
    ns = np.round(np.asarray(delays.frame_time_s, dtype=np.float64) * 1e9).astype(np.int64)
    # Every analysed frame: how many pairs were confident (0 everywhere explains empty
    # histograms), and the recording gets its timeline even then.
    rec.log(
        paths.confident_pairs,
        rr.SeriesLines(colors=[C_OTHERS], names=["confident pairs"], widths=[1.0]),
        static=True,
    )
    if ns.size:
        rec.send_columns(
            paths.confident_pairs,
            indexes=[rr.TimeColumn(AUDIO_TIMELINE, duration=ns.astype("m8[ns]"))],
            columns=rr.Scalars.columns(scalars=delays.confident.sum(axis=1).astype(np.float64)),
        )
    for p, label in enumerate(pair_labels(report)):
        color = PAIR_COLORS[p % len(PAIR_COLORS)]
        path = paths.pair_delays(label)
        rec.log(
            path,
            rr.SeriesPoints(colors=[color], names=[f"pair {label}"], marker_sizes=[1.5]),
            static=True,
        )
        sel = delays.confident[:, p] & np.isfinite(delays.delay_samples[:, p])
        if not sel.any():
            continue
        rec.send_columns(
            path,
            indexes=[rr.TimeColumn(AUDIO_TIMELINE, duration=ns[sel].astype("m8[ns]"))],
            columns=rr.Scalars.columns(scalars=delays.delay_samples[sel, p]),
        )


def log_fit(rec: rr.RecordingStream, paths: CheckPaths, report: CheckReport) -> None:
    """Residuals of the assignments tried: declared (left), best, the others in rank order."""
    fit = report.order
    if fit is None:
        return
    _bars(
        rec,
        paths.fit_bars("declared"),
        np.array([-1.5]),
        np.array([fit.declared_residual_samples]),
        C_DECLARED,
        0.8,
    )
    _bars(
        rec,
        paths.fit_bars("best"),
        np.array([0.0]),
        np.array([fit.best_residual_samples]),
        C_TRUTH,
        0.8,
    )
    others = [res for chans, res in fit.candidates if tuple(chans) != tuple(fit.best_channels)]
    if others:
        x = np.arange(1, len(others) + 1, dtype=np.float64)
        _bars(rec, paths.fit_bars("others"), x, np.asarray(others), C_OTHERS, 0.8)


def log_array(
    rec: rr.RecordingStream, paths: CheckPaths, report: CheckReport, geometry: ArrayGeometry
) -> None:
    """Top view: the declared mics labelled with their WAV channels, the fix, the moves."""
    rec.log(paths.array_top, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    centroid = geometry.centroid_m
    declared = geometry.positions_m - centroid
    radius = float(max(np.linalg.norm(declared[:, :2], axis=1).max(), 1e-3))
    rec.log(
        paths.array_forward,
        rr.Arrows2D(
            vectors=[[1.9 * radius, 0.0]],
            labels=["+x front"],
            colors=[C_GRID],
            radii=0.02 * radius,
            show_labels=True,
        ),
        static=True,
    )
    fix = report.fix
    fixed = None if fix is None else np.asarray(fix.mics_m, dtype=np.float64)
    labels = [f"mic {m} = ch {c}" for m, c in enumerate(geometry.channels)]
    apart: list[int] = []  # fix mics at no declared position
    if fix is not None and fixed is not None:
        fixed = fixed - fixed.mean(axis=0)
        for k, c in enumerate(fix.channels):
            dist = np.linalg.norm(declared[:, :2] - fixed[k, :2], axis=1)
            m = int(np.argmin(dist))
            if dist[m] > 0.02 * radius:
                apart.append(k)
            elif c != geometry.channels[m]:
                labels[m] += f" → ch {c}"  # the fix reads this position from channel c
    rec.log(
        paths.array_declared,
        rr.Points2D(
            declared[:, :2],
            labels=labels,
            radii=0.07 * radius,
            colors=[C_DECLARED],
            show_labels=True,
        ),
        static=True,
    )
    if fix is None or fixed is None:
        return
    if apart:
        rec.log(
            paths.array_fix,
            rr.Points2D(
                fixed[apart, :2],
                labels=[f"fix: ch {fix.channels[k]}" for k in apart],
                radii=0.05 * radius,
                colors=[C_TRUTH],
                show_labels=True,
            ),
            static=True,
        )
    where = {c: declared[m, :2] for m, c in enumerate(geometry.channels)}
    strips = [
        [where[c], fixed[m, :2]]
        for m, c in enumerate(fix.channels)
        if c in where and np.linalg.norm(where[c] - fixed[m, :2]) > 1e-6
    ]
    if strips:
        rec.log(
            paths.array_moves,
            rr.Arrows2D(
                origins=[s[0] for s in strips],
                vectors=[s[1] - s[0] for s in strips],
                colors=[C_ESTIMATE],
                radii=0.015 * radius,
            ),
            static=True,
        )


def log_check(
    rec: rr.RecordingStream,
    report: CheckReport,
    geometry: ArrayGeometry,
    *,
    source_name: str | None = None,
    paths: CheckPaths | None = None,
) -> None:
    """Log every part of the check (static) to ``rec``."""
    paths = paths or CheckPaths()
    rec.log(
        paths.report,
        rr.TextDocument(report_markdown(report, geometry, source_name), media_type="text/markdown"),
        static=True,
    )
    log_channels(rec, paths, report)
    log_pairs(rec, paths, report)
    log_delays_over_time(rec, paths, report)
    log_fit(rec, paths, report)
    log_array(rec, paths, report, geometry)


def check_blueprint(report: CheckReport, paths: CheckPaths | None = None) -> rrb.Blueprint:
    """The report and the array on the left, per-channel figures, then the pairs and the fit."""
    paths = paths or CheckPaths()
    channel_views = [
        rrb.BarChartView(
            origin=paths.channel_figure(fig.field),
            name=fig.title,
            plot_legend=rrb.PlotLegend(visible=False),
        )
        for fig in CHANNEL_FIGURES
    ]
    chans = report.channels.channels
    pairs = report.delays.pairs if report.delays is not None else ()
    pair_views = [
        rrb.BarChartView(
            origin=paths.pair(label),
            name=f"pair {label} (ch {chans[i]}, {chans[j]}): delay",
            plot_legend=rrb.PlotLegend(visible=False),
        )
        for label, (i, j) in zip(pair_labels(report), pairs, strict=True)
    ]
    fit_view = rrb.BarChartView(
        origin=paths.fit,
        name="assignment fit (RMS, samples)",
        plot_legend=rrb.PlotLegend(visible=False),
    )
    left = rrb.Vertical(
        rrb.TextDocumentView(origin=paths.report, name="report"),
        rrb.Spatial2DView(
            origin=paths.array,
            name="array, top view (x →)",
            background=[20, 20, 24],
        ),
        row_shares=[3.0, 2.0],
        name="report",
    )
    delay_view = rrb.TimeSeriesView(
        origin=paths.delays,
        name="delays over time (samples)",
        plot_legend=rrb.PlotLegend(corner="LeftTop"),
    )
    confident_view = rrb.TimeSeriesView(
        origin=paths.confident_pairs,
        name="confident pairs per frame",
        plot_legend=rrb.PlotLegend(visible=False),
    )
    right: list[rrb.View] = [*pair_views, fit_view, delay_view, confident_view]
    return rrb.Blueprint(
        rrb.Horizontal(
            left,
            rrb.Grid(*channel_views, grid_columns=2, name="channels"),
            rrb.Grid(*right, grid_columns=2 if len(right) > 3 else 1, name="pairs"),
            column_shares=[1.6, 1.2, 1.4],
        ),
        rrb.TimePanel(timeline=AUDIO_TIMELINE, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        collapse_panels=False,
    )


def save_check(
    options: RerunOptions,
    report: CheckReport,
    geometry: ArrayGeometry,
    *,
    source_name: str | None = None,
) -> None:
    """Log the check where ``options`` say (``--save`` is written atomically: a temporary file
    beside the target, renamed once complete)."""
    saved = SavedRrd(options)
    name = f"sslviz check {Path(source_name).name}" if source_name else "sslviz check"
    try:
        rec = open_recording(saved.options, check_blueprint(report), recording_name=name)
        log_check(rec, report, geometry, source_name=source_name)
        saved.commit(rec)
    except BaseException:
        saved.discard()
        raise
