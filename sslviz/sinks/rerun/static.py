"""The static parts of a sink's recording: array views, texts and the styles of its series.

Logged once per sink (``static=True``), before its first frame; :func:`log_lag_statics` once
the lag states are known.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr

from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.files.engine_table import engine_toml
from sslviz.sinks.rerun.arrow import bar_static
from sslviz.sinks.rerun.paths import Delay, Paths
from sslviz.sinks.rerun.style import (
    BAR_WIDTHS,
    C_CLOSURE,
    C_CONFIDENCE,
    C_CURVE,
    C_ERROR,
    C_ESTIMATE,
    C_FORWARD,
    C_GRID,
    C_GRID_RESIDUAL,
    C_MARK,
    C_MIC,
    C_POST_PEAK,
    C_SELECTED,
    C_TRUTH,
    C_XCORR,
    GLOBAL_STATES,
    PAIR_STATES,
    RGBA,
    variant_color,
)

# Truth colours of a sidecar with several sources, by source in turn: greens, as the one truth
# is, told apart by shade and by their labels.
SOURCE_TRUTH_COLORS: tuple[RGBA, ...] = (
    (80, 220, 120, 255),
    (20, 150, 60, 255),
    (190, 255, 120, 255),
    (60, 200, 170, 255),
)


C_REFLECTION: RGBA = (255, 140, 0, 255)  # the marks of frames a reflection likely explains


def source_truth_color(source: int) -> RGBA:
    """Colour of the truth of source ``source`` (index from 0; cycles)."""
    return SOURCE_TRUTH_COLORS[source % len(SOURCE_TRUTH_COLORS)]


def array_radius_m(geometry: ArrayGeometry) -> float:
    """Largest horizontal distance of a mic from the centroid, m (at least 1 mm)."""
    pos = geometry.positions_m - geometry.centroid_m
    return float(max(np.linalg.norm(pos[:, :2], axis=1).max(), 1e-3))


def polar_radii(geometry: ArrayGeometry) -> tuple[float, float]:
    """Radius of L=0 and L=1 of the polar curve, metres in the top view."""
    r = array_radius_m(geometry)
    return 1.6 * r, 3.6 * r


def log_static(
    rec: rr.RecordingStream,
    paths: Paths,
    geometry: ArrayGeometry,
    config: EngineConfig,
    *,
    prefix: str,
    source_path: str | None,
    with_truth: bool,
    mislocalized_deg: float,
    source_labels: Sequence[str] = (),
) -> None:
    """Geometry, pair list, engine config, source path and truth flag, and series styles.

    ``source_labels`` (two or more: a sidecar with several sources) styles one truth arrow and
    series per source, labelled, instead of the one truth's.
    """
    per_source = len(source_labels) > 1
    g = geometry
    pos = g.positions_m - g.centroid_m
    mic_labels = [f"mic {m}" for m in range(g.n_mics)]
    r = array_radius_m(g)
    r0, r1 = polar_radii(g)

    # Top view (y-up child of the view origin).
    rec.log(paths.polar_top, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    rec.log(
        paths.polar_mics,
        rr.Points2D(
            pos[:, :2], labels=mic_labels, radii=0.12 * r, colors=[C_MIC], show_labels=True
        ),
        static=True,
    )
    rec.log(
        paths.polar_forward,
        rr.Arrows2D(vectors=[[r0 * 0.9, 0.0]], colors=[C_FORWARD], radii=0.03 * r),
        static=True,
    )
    theta = np.deg2rad(np.arange(0, 361, 2.0))
    ring = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    rec.log(
        paths.polar_rings,
        rr.LineStrips2D(
            [ring * r0, ring * (0.5 * (r0 + r1)), ring * r1],
            colors=[C_GRID],
            radii=rr.Radius.ui_points(0.6),
        ),
        static=True,
    )
    compass = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]]) * (r1 * 1.12)
    rec.log(
        paths.polar_compass,
        rr.Points2D(
            compass,
            labels=["0°", "90°", "180°", "-90°"],
            radii=0.01 * r,
            colors=[C_GRID],
            show_labels=True,
        ),
        static=True,
    )
    rec.log(
        paths.polar_likelihood,
        rr.LineStrips2D.from_fields(colors=[C_CURVE], radii=rr.Radius.ui_points(1.5)),
        static=True,
    )
    rec.log(
        paths.polar_estimate,
        rr.Arrows2D.from_fields(colors=[C_ESTIMATE], radii=0.05 * r),
        static=True,
    )
    if with_truth and not per_source:
        rec.log(
            paths.polar_truth,
            rr.Arrows2D.from_fields(colors=[C_TRUTH], radii=0.035 * r),
            static=True,
        )
    for k, name in enumerate(source_labels if per_source else ()):
        rec.log(
            paths.polar_source_truth(k),
            rr.Arrows2D.from_fields(
                colors=[source_truth_color(k)],
                radii=0.035 * r,
                labels=[f"truth: {name}"],
                show_labels=True,
            ),
            static=True,
        )
        rec.log(
            paths.azimuth_source_truth(k),
            rr.SeriesLines(colors=[source_truth_color(k)], names=[f"truth: {name}"], widths=[2.0]),
            static=True,
        )

    # 3D.
    rec.log(
        paths.array3d_mics,
        rr.Points3D(pos, labels=mic_labels, radii=0.04 * r, colors=[C_MIC]),
        static=True,
    )
    rec.log(
        paths.array3d_forward,
        rr.Arrows3D(
            vectors=[[1.5 * r, 0.0, 0.0]],
            labels=["+x forward"],
            colors=[C_FORWARD],
            radii=0.02 * r,
        ),
        static=True,
    )

    # Texts.
    rec.log(
        paths.config,
        rr.TextDocument(
            f"# Engine config ({config.stages})\n\n```toml\n{engine_toml(config)}```\n",
            media_type="text/markdown",
        ),
        static=True,
    )
    lines = [
        "# Recording",
        "",
        f"- source: `{source_path}`" if source_path else "- source: (live / none)",
        f"- array: {g.describe()}",
        f"- sample rate: {config.sample_rate_hz} Hz, hop {config.hop_samples} "
        f"samples ({config.sample_rate_hz / config.hop_samples:g} frames/s)",
        f"- stages: {config.stages} (mode {config.mode})",
        f"- ground truth: {'known' if with_truth else 'unknown'}",
        f"- prefix: `{prefix or '/'}`",
        "",
        "| mic | x (m) | y (m) | z (m) |",
        "|---|---|---|---|",
    ]
    lines += [
        f"| {m} | {p[0]:+.4f} | {p[1]:+.4f} | {p[2]:+.4f} |" for m, p in enumerate(g.positions_m)
    ]
    lines += ["", "| pair | spacing (m) | max delay (samples) |", "|---|---|---|"]
    max_delay = g.max_delay_samples(config.sample_rate_hz, config.speed_of_sound_m_s)
    lines += [
        f"| {label} | {s:.4f} | {d:.2f} |"
        for label, s, d in zip(g.pair_labels, g.pair_spacing_m, max_delay, strict=True)
    ]
    rec.log(
        paths.info,
        rr.TextDocument("\n".join(lines) + "\n", media_type="text/markdown"),
        static=True,
    )

    # Series styles.
    tag = f" [{prefix}]" if prefix else ""
    rec.log(
        paths.azimuth_estimate,
        rr.SeriesPoints(colors=[C_ESTIMATE], names=[f"estimate{tag}"], marker_sizes=[1.5]),
        static=True,
    )
    if with_truth:
        if not per_source:
            rec.log(
                paths.azimuth_truth,
                rr.SeriesLines(colors=[C_TRUTH], names=["truth"], widths=[2.0]),
                static=True,
            )
        rec.log(
            paths.azimuth_error,
            rr.SeriesLines(
                colors=[variant_color(prefix) or C_ERROR],
                names=[f"error{tag}"],
                widths=[1.0],
            ),
            static=True,
        )
        rec.log(
            paths.azimuth_mislocalized,
            rr.SeriesPoints(
                colors=[C_MARK],
                names=[f"|error| > {mislocalized_deg:g}°"],
                markers=["Cross"],
                marker_sizes=[3.0],
            ),
            static=True,
        )
    rec.log(
        paths.confidence,
        rr.SeriesLines(colors=[C_CONFIDENCE], names=["confidence"]),
        static=True,
    )
    rec.log(
        paths.closure_residual,
        rr.SeriesLines(colors=[C_CLOSURE], names=["closure residual"]),
        static=True,
    )
    rec.log(
        paths.grid_residual,
        rr.SeriesLines(colors=[C_GRID_RESIDUAL], names=["grid residual"]),
        static=True,
    )
    rec.log(
        paths.postfilter_decision,
        rr.StateConfiguration(
            values=[s[0] for s in GLOBAL_STATES],
            labels=[s[1] for s in GLOBAL_STATES],
            colors=[s[2] for s in GLOBAL_STATES],
        ),
        static=True,
    )
    argmax_series: tuple[tuple[Delay, RGBA, str], ...] = (
        ("posterior_argmax", C_POST_PEAK, "posterior peak"),
        ("xcorr_argmax", C_XCORR, "xcorr argmax"),
    )
    for label in g.pair_labels:
        rec.log(
            paths.pair_decision(label),
            rr.StateConfiguration(
                values=[s[0] for s in PAIR_STATES],
                labels=[s[1] for s in PAIR_STATES],
                colors=[s[2] for s in PAIR_STATES],
            ),
            static=True,
        )
        rec.log(
            paths.pair_delay(label, "selected"),
            rr.Measurements.from_fields(
                names=["selected ± σ posterior"],
                colors=[C_SELECTED],
                widths=[2.0],
                interpolation_mode="StepAfter",
                units=["samples"],
            ),
            static=True,
        )
        for delay, color, name in argmax_series:
            rec.log(
                paths.pair_delay(label, delay),
                rr.SeriesLines(
                    colors=[color], names=[name], widths=[1.0], interpolation_mode="StepAfter"
                ),
                static=True,
            )
        if with_truth and not per_source:
            rec.log(
                paths.pair_delay(label, "truth"),
                rr.SeriesLines(colors=[C_TRUTH], names=["truth"], widths=[1.5]),
                static=True,
            )
        for k, name in enumerate(source_labels if per_source else ()):
            rec.log(
                paths.pair_delay_source_truth(label, k),
                rr.SeriesLines(
                    colors=[source_truth_color(k)], names=[f"truth: {name}"], widths=[1.5]
                ),
                static=True,
            )


def log_reflection_style(rec: rr.RecordingStream, paths: Paths) -> None:
    """The style of the marks of mislocalized frames a reflection likely explains (static)."""
    rec.log(
        paths.azimuth_reflection,
        rr.SeriesPoints(
            colors=[C_REFLECTION],
            names=["reflection likely (competing xcorr peak)"],
            markers=["Diamond"],
            marker_sizes=[3.0],
        ),
        static=True,
    )


def log_lag_statics(
    rec: rr.RecordingStream, paths: Paths, pair_labels: list[str], lags: np.ndarray
) -> None:
    """Bar chart abscissa/colors/widths (static) of every pair's curves, ``lags`` (D,) samples."""
    step = float(np.median(np.diff(lags))) if lags.size > 1 else 1.0
    # The same three for every pair: built once (an archetype costs about a millisecond).
    statics = {
        curve: bar_static(color, lags, np.full(lags.size, width * step))
        for curve, color, width in BAR_WIDTHS
    }
    for label in pair_labels:
        for curve, batches in statics.items():
            rec.log(paths.pair_curve(label, curve), batches, static=True)
