"""Rerun sink: every stage of the engine on exact sample-clock timelines (rerun-sdk 0.41).

Usage::

    rec = make_recording()                       # log_time disabled, exact timelines only
    rec.save("out.rrd", default_blueprint=default_blueprint(geometry))
    sink = RerunSink(rec, geometry, config, truth=truth_fn, source_path="in.wav")
    sink.log_static()
    sink.log_audio("in.wav")
    for batch in engine_batches:                 # one batch for replay, many for live
        sink.log_batch(batch)                    # columnar: one send_columns per entity
    sink.finish()                                # static heatmap images of the whole session

Timelines: ``audio_time`` (duration, ns from the first input sample, exact whenever
``1e9 / sample_rate_hz`` is a whole number, e.g. 62 500 ns at 16 kHz; otherwise rounded to the
nearest ns) and ``frame`` (sequence, the engine frame index). ``log_time``/``log_tick`` are off.

Entity layout (below ``prefix``, see :class:`sslviz.sinks.blueprint.Paths`)::

    info/config, info/recording       TextDocument (static)
    array3d/mics, array3d/forward     Points3D / Arrows3D (static)
    polar/top/...                     top view: mics, +x arrow, L(theta), estimate/truth arrows
    azimuth/{estimate,truth,error,mislocalized}, confidence     time series (deg, [0, 1])
    pairs/<i-j>/curves/{xcorr,prior,posterior}                 BarChart over lags (samples)
    pairs/<i-j>/heatmap/plot/{image/*,cursor,truth}            posterior over time
    tracker/heatmap/plot/{image/*,cursor,truth}     azimuth tracker's posterior over time
    pairs/<i-j>/delay/{selected,xcorr_argmax,posterior_argmax,truth}   samples
    pairs/<i-j>/decision, postfilter/decision                  StateChange
    postfilter/{closure_residual,grid_residual}                 samples
    events                            TextLog: WARN per mislocalized frame, naming the stage
    audio                             AssetAudio at audio_time 0

This module (with :mod:`sslviz.sinks.blueprint`) is the only place that imports rerun.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import os
import uuid
import wave
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb

from sslviz.engine import result as res
from sslviz.engine.config import EngineConfig
from sslviz.errors import SslvizError
from sslviz.files.engine_table import engine_toml
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.localization import angular_error_deg, wrap_deg
from sslviz.engine.result import FrameBatch
from sslviz.sinks.blueprint import (
    AUDIO_TIMELINE,
    FRAME_TIMELINE,
    Paths,
    default_blueprint,
    heatmap_aspect,
    variant_color,
)
from sslviz.sinks.rerun_args import add_rerun_args, has_display

__all__ = [
    "AUDIO_TIMELINE",
    "FRAME_TIMELINE",
    "Paths",
    "RerunSink",
    "add_rerun_args",
    "default_blueprint",
    "has_display",
    "make_recording",
    "recording_from_args",
    "sample_to_ns",
]

TruthFn = Callable[[np.ndarray], np.ndarray]  # time_s (F,) -> azimuth deg (F,), NaN = unknown

MISLOCALIZED_DEG = 15.0
HEATMAP_TILE_FRAMES = 4096  # image width limit per tile (GPU texture limits)
HEAT_MERGE_EVERY = 64  # pieces of posterior heatmap kept before the older ones are merged
TRACKER_HEATMAP_ASPECT = 4.0  # width/height of the drawn tracker heatmap (its own tab)

# Colors (RGBA).
C_XCORR = (150, 150, 150, 130)
C_PRIOR = (255, 160, 40, 255)
C_POSTERIOR = (70, 150, 255, 255)
C_SELECTED = (70, 150, 255, 255)
C_POST_PEAK = (140, 200, 255, 255)
C_TRUTH = (80, 220, 120, 255)
C_ESTIMATE = (255, 90, 90, 255)
C_ERROR = (255, 200, 60, 255)
C_MARK = (255, 40, 40, 255)
C_MIC = (230, 230, 230, 255)
C_GRID = (90, 90, 100, 255)
C_CURVE = (90, 180, 255, 255)

# Post-filter states: (value, label, color).
_STATES: tuple[tuple[str, str, tuple[int, int, int, int]], ...] = (
    ("accepted", "accepted", (60, 190, 90, 255)),
    ("rejected:closure", "rejected (closure, this pair blamed)", (230, 60, 60, 255)),
    ("rejected:grid", "rejected (grid, this pair blamed)", (200, 40, 120, 255)),
    ("held:closure", "held (closure failed elsewhere)", (240, 150, 50, 255)),
    ("held:grid", "held (grid failed elsewhere)", (220, 170, 80, 255)),
    ("held:inactive", "held (inactive frame)", (110, 110, 120, 255)),
    ("off", "post-filter off", (80, 130, 220, 255)),
)
_GLOBAL_STATES: tuple[tuple[str, str, tuple[int, int, int, int]], ...] = (
    (res.ACCEPTED, "accepted", (60, 190, 90, 255)),
    (res.REJECT_CLOSURE, "rejected: closure", (230, 60, 60, 255)),
    (res.REJECT_GRID, "rejected: grid", (200, 40, 120, 255)),
    (res.HELD_INACTIVE, "held: inactive", (110, 110, 120, 255)),
    (res.NOT_CHECKED, "post-filter off", (80, 130, 220, 255)),
)


# --------------------------------------------------------------------------------------------
# Timelines


def sample_to_ns(samples: np.ndarray | int, sample_rate_hz: float) -> np.ndarray:
    """``(F,)`` int64 nanoseconds of sample counts at ``sample_rate_hz``.

    Integer arithmetic: exact when ``1e9 / rate`` is whole (62 500 ns per sample at 16 kHz),
    else rounded to the nearest ns (no float drift).
    """
    s = np.asarray(samples, dtype=np.int64)
    rate = float(sample_rate_hz)
    if rate.is_integer():
        r = int(rate)
        if 1_000_000_000 % r == 0:
            return s * (1_000_000_000 // r)
        return (s * 1_000_000_000 + r // 2) // r
    return np.round(s.astype(np.float64) * (1e9 / rate)).astype(np.int64)


def _time_columns(frame_index: np.ndarray, ns: np.ndarray) -> list[rr.TimeColumn]:
    return [
        rr.TimeColumn(AUDIO_TIMELINE, duration=np.asarray(ns, dtype=np.int64).astype("m8[ns]")),
        rr.TimeColumn(FRAME_TIMELINE, sequence=np.asarray(frame_index, dtype=np.int64)),
    ]


# --------------------------------------------------------------------------------------------
# Arrow columns built directly (the stock converters are per-row and slow)


class _Raw:
    """A ready Arrow array, in the shape ``rr.ComponentColumn`` expects of a component batch."""

    def __init__(self, array: pa.Array) -> None:
        self._array = array

    def as_arrow_array(self) -> pa.Array:
        return self._array


_TENSOR_TYPE: pa.StructType = rr.BarChart(np.zeros(1, np.float32)).values.as_arrow_array().type
_STRIP2D_TYPE: pa.DataType = (
    rr.LineStrips2D(strips=[[[0.0, 0.0], [1.0, 1.0]]]).strips.as_arrow_array().type
)


_UNION_T: pa.DenseUnionType = _TENSOR_TYPE.field("buffer").type
_F32_INDEX = [f.name for f in _UNION_T].index("F32")
_F32_CODE = _UNION_T.type_codes[_F32_INDEX]
_EMPTY_CHILDREN = [pa.array([], type=f.type) for f in _UNION_T]  # reused for every column


def tensor_data_array(values: np.ndarray) -> pa.StructArray:
    """``(F, D)`` float32 -> F rows of 1-D ``TensorData`` (the ``BarChart:values`` datatype).

    Equal to concatenating ``rr.BarChart(values[k]).values.as_arrow_array()`` over k.
    """
    v = np.ascontiguousarray(values, dtype=np.float32)
    n_rows, n = v.shape
    shape = pa.ListArray.from_arrays(
        pa.array(np.arange(n_rows + 1, dtype=np.int32)),
        pa.array(np.full(n_rows, n, dtype=np.uint64)),
        type=_TENSOR_TYPE.field("shape").type,
    )
    names = pa.nulls(n_rows, type=_TENSOR_TYPE.field("names").type)
    children = list(_EMPTY_CHILDREN)
    children[_F32_INDEX] = pa.ListArray.from_arrays(
        pa.array(np.arange(0, n_rows * n + 1, n, dtype=np.int32)),
        pa.array(v.ravel()),
        type=_UNION_T[_F32_INDEX].type,
    )
    type_ids = pa.py_buffer(np.full(n_rows, _F32_CODE, dtype=np.int8))
    offsets = pa.py_buffer(np.arange(n_rows, dtype=np.int32))
    buffer = pa.Array.from_buffers(_UNION_T, n_rows, [None, type_ids, offsets], children=children)
    return pa.StructArray.from_arrays([shape, names, buffer], fields=list(_TENSOR_TYPE))


def _pair_state(reason: str, blamed: bool) -> str:
    """A pair's post-filter state for the frame's decision ``reason``."""
    if reason == res.ACCEPTED:
        return "accepted"
    if reason in (res.REJECT_CLOSURE, res.REJECT_GRID):
        return ("rejected:" if blamed else "held:") + reason
    if reason == res.HELD_INACTIVE:
        return "held:inactive"
    if reason == res.NOT_CHECKED:
        return "off"
    return reason


def _as_logged(batch: FrameBatch) -> FrameBatch:
    """``batch`` as the sink keeps it while buffering: the curves it logs already float32 (as
    they are logged), the likelihood (never logged) and the tracker posterior (kept as its
    heatmap on arrival) emptied, so holding and joining ~48 s of frames copies a third of the
    bytes."""
    n = len(batch)
    return dataclasses.replace(
        batch,
        xcorr=batch.xcorr.astype(np.float32),
        prior=batch.prior.astype(np.float32),
        posterior=batch.posterior.astype(np.float32),
        localization_likelihood=batch.localization_likelihood.astype(np.float32),
        likelihood=np.zeros((n, 0), dtype=np.float32),
        tracker_posterior=np.zeros((n, 0), dtype=np.float32),
    )


def _bar_values_column(values: np.ndarray) -> rr.ComponentColumn:
    return rr.ComponentColumn(rr.BarChart.descriptor_values(), _Raw(tensor_data_array(values)))


def _strips_column(points: np.ndarray) -> rr.ComponentColumn:
    """``(F, N, 2)`` -> one ``LineStrips2D:strips`` row per frame, each a single N-point strip."""
    pts = np.ascontiguousarray(points, dtype=np.float32)
    n_rows, n, _ = pts.shape
    flat = pa.FixedSizeListArray.from_arrays(pa.array(pts.ravel()), 2)
    strips = pa.ListArray.from_arrays(
        pa.array(np.arange(0, n_rows * n + 1, n, dtype=np.int32)), flat
    ).cast(_STRIP2D_TYPE)
    return rr.ComponentColumn(rr.LineStrips2D.descriptor_strips(), _Raw(strips))


def _bar_static(color: Sequence[int], abscissa: np.ndarray, widths: np.ndarray) -> list:
    """The static parts of a BarChart (color, abscissa, widths), without values."""
    chart = rr.BarChart(
        np.zeros(len(abscissa), np.float32),
        color=list(color),
        abscissa=np.asarray(abscissa, np.float32),
        widths=np.asarray(widths, np.float32),
    )
    values = rr.BarChart.descriptor_values()
    return [b for b in chart.as_component_batches() if b.component_descriptor() != values]


# --------------------------------------------------------------------------------------------
# The sink


@dataclass
class _Previous:
    """What the sink remembers of the last frame it logged (for change detection over batches)."""

    xcorr_argmax: np.ndarray | None = None  # (P,)
    posterior_argmax: np.ndarray | None = None  # (P,)
    selected: np.ndarray | None = None  # (P,)
    pair_state: list[str] | None = None
    global_state: str | None = None


class RerunSink:
    """Logs :class:`FrameBatch` es of one engine run to a Rerun recording, below ``prefix``.

    ``truth(time_s) -> azimuth_deg`` (NaN where unknown) enables truth arrows/series, the azimuth
    error and mislocalization markers (``|error| > mislocalized_deg``). ``live_heatmap_every``
    (frames) also logs a rolling heatmap image of the last ``live_heatmap_window`` frames that
    often, for live sessions; :meth:`finish` always logs the whole posterior heatmap (static).
    ``buffer_frames`` > 0 collects batches until that many frames before sending (fewer, larger
    columns: faster and a smaller file; for replay, e.g. 1000). Leave 0 for live display.
    """

    def __init__(
        self,
        recording: rr.RecordingStream,
        geometry: ArrayGeometry,
        config: EngineConfig,
        *,
        prefix: str = "",
        truth: TruthFn | None = None,
        source_path: str | None = None,
        mislocalized_deg: float = MISLOCALIZED_DEG,
        delay_tolerance_samples: float = 1.0,
        live_heatmap_every: int | None = None,
        live_heatmap_window: int = 500,
        buffer_frames: int = 0,
    ) -> None:
        self.rec = recording
        self.geometry = geometry
        self.config = config
        self.prefix = prefix.strip("/")
        self.paths = Paths(self.prefix)
        self.truth = truth
        self.source_path = source_path
        self.mislocalized_deg = float(mislocalized_deg)
        self.delay_tolerance = float(delay_tolerance_samples)
        self.live_heatmap_every = live_heatmap_every
        self.live_heatmap_window = int(live_heatmap_window)
        self.labels = geometry.pair_labels
        self.buffer_frames = int(buffer_frames)
        self._pending: list[FrameBatch] = []
        self._pending_frames = 0
        self._aspect = heatmap_aspect(geometry.n_pairs)
        self._prev = _Previous()
        self._lags: np.ndarray | None = None
        self._heat = _HeatStore()  # (P, D, frames) uint8, rows from the largest lag down
        # (1, A, frames) uint8, rows from +180 deg down; only when the engine runs the tracker
        self._track_heat = _HeatStore() if config.tracker else None
        self._truth_azimuth: list[np.ndarray] = []  # per batch (f,) truth, deg (NaN unknown)
        self._first_frame: int | None = None
        self._last_live_tile = 0
        self._truth_delay: list[np.ndarray] = []  # per batch (f, P) expected delays (NaN unknown)
        self._static_done = False
        self._n_mislocalized = 0
        self._n_frames = 0
        recording.set_log_time_enabled(False)
        recording.set_log_tick_enabled(False)

    # ---------------------------------------------------------------- static

    def _pair_path(self, p: int) -> str:
        return self.paths.pair(self.labels[p])

    @property
    def _array_radius_m(self) -> float:
        pos = self.geometry.positions_m - self.geometry.centroid_m
        return float(max(np.linalg.norm(pos[:, :2], axis=1).max(), 1e-3))

    def _polar_radii(self) -> tuple[float, float]:
        """Radius of L=0 and L=1 of the polar curve, metres in the top view."""
        r = self._array_radius_m
        return 1.6 * r, 3.6 * r

    def log_static(self) -> None:
        """Geometry, pair list, engine config, source path and truth flag, once (static)."""
        rec, g, paths = self.rec, self.geometry, self.paths
        pos = g.positions_m - g.centroid_m
        mic_labels = [f"mic {m}" for m in range(g.n_mics)]
        r = self._array_radius_m
        r0, r1 = self._polar_radii()

        # Top view (y-up child of the view origin).
        top = paths.polar_top
        rec.log(top, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        rec.log(
            f"{top}/mics",
            rr.Points2D(
                pos[:, :2], labels=mic_labels, radii=0.12 * r, colors=[C_MIC], show_labels=True
            ),
            static=True,
        )
        rec.log(
            f"{top}/forward",
            rr.Arrows2D(vectors=[[r0 * 0.9, 0.0]], colors=[(200, 200, 200, 255)], radii=0.03 * r),
            static=True,
        )
        theta = np.deg2rad(np.arange(0, 361, 2.0))
        ring = np.stack([np.cos(theta), np.sin(theta)], axis=1)
        rec.log(
            f"{top}/rings",
            rr.LineStrips2D(
                [ring * r0, ring * (0.5 * (r0 + r1)), ring * r1],
                colors=[C_GRID],
                radii=rr.Radius.ui_points(0.6),
            ),
            static=True,
        )
        compass = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]]) * (r1 * 1.12)
        rec.log(
            f"{top}/compass",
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
            f"{top}/likelihood",
            rr.LineStrips2D.from_fields(colors=[C_CURVE], radii=rr.Radius.ui_points(1.5)),
            static=True,
        )
        rec.log(
            f"{top}/estimate",
            rr.Arrows2D.from_fields(colors=[C_ESTIMATE], radii=0.05 * r),
            static=True,
        )
        if self.truth is not None:
            rec.log(
                f"{top}/truth",
                rr.Arrows2D.from_fields(colors=[C_TRUTH], radii=0.035 * r),
                static=True,
            )

        # 3D.
        rec.log(
            f"{paths.array3d}/mics",
            rr.Points3D(pos, labels=mic_labels, radii=0.04 * r, colors=[C_MIC]),
            static=True,
        )
        rec.log(
            f"{paths.array3d}/forward",
            rr.Arrows3D(
                vectors=[[1.5 * r, 0.0, 0.0]],
                labels=["+x forward"],
                colors=[(200, 200, 200, 255)],
                radii=0.02 * r,
            ),
            static=True,
        )

        # Texts.
        rec.log(
            paths.config,
            rr.TextDocument(
                f"# Engine config ({self.config.stages})\n\n"
                f"```toml\n{engine_toml(self.config)}```\n",
                media_type="text/markdown",
            ),
            static=True,
        )
        lines = [
            "# Recording",
            "",
            f"- source: `{self.source_path}`" if self.source_path else "- source: (live / none)",
            f"- array: {g.describe()}",
            f"- sample rate: {self.config.sample_rate_hz} Hz, hop {self.config.hop_samples} "
            f"samples ({self.config.sample_rate_hz / self.config.hop_samples:g} frames/s)",
            f"- stages: {self.config.stages} (mode {self.config.mode})",
            f"- ground truth: {'known' if self.truth is not None else 'unknown'}",
            f"- prefix: `{self.prefix or '/'}`",
            "",
            "| mic | x (m) | y (m) | z (m) |",
            "|---|---|---|---|",
        ]
        lines += [
            f"| {m} | {p[0]:+.4f} | {p[1]:+.4f} | {p[2]:+.4f} |"
            for m, p in enumerate(g.positions_m)
        ]
        lines += ["", "| pair | spacing (m) | max delay (samples) |", "|---|---|---|"]
        max_delay = g.max_delay_samples(self.config.sample_rate_hz, self.config.speed_of_sound_m_s)
        lines += [
            f"| {label} | {s:.4f} | {d:.2f} |"
            for label, s, d in zip(self.labels, g.pair_spacing_m, max_delay, strict=True)
        ]
        rec.log(
            paths.info,
            rr.TextDocument("\n".join(lines) + "\n", media_type="text/markdown"),
            static=True,
        )

        # Series styles.
        tag = f" [{self.prefix}]" if self.prefix else ""
        az = paths.azimuth
        rec.log(
            f"{az}/estimate",
            rr.SeriesPoints(colors=[C_ESTIMATE], names=[f"estimate{tag}"], marker_sizes=[1.5]),
            static=True,
        )
        if self.truth is not None:
            rec.log(
                f"{az}/truth",
                rr.SeriesLines(colors=[C_TRUTH], names=["truth"], widths=[2.0]),
                static=True,
            )
            rec.log(
                f"{az}/error",
                rr.SeriesLines(
                    colors=[variant_color(self.prefix) or C_ERROR],
                    names=[f"error{tag}"],
                    widths=[1.0],
                ),
                static=True,
            )
            rec.log(
                f"{az}/mislocalized",
                rr.SeriesPoints(
                    colors=[C_MARK],
                    names=[f"|error| > {self.mislocalized_deg:g}°"],
                    markers=["Cross"],
                    marker_sizes=[3.0],
                ),
                static=True,
            )
        rec.log(
            paths.confidence,
            rr.SeriesLines(colors=[(200, 200, 255, 255)], names=["confidence"]),
            static=True,
        )
        pf = paths.postfilter
        rec.log(
            f"{pf}/closure_residual",
            rr.SeriesLines(colors=[(230, 60, 60, 255)], names=["closure residual"]),
            static=True,
        )
        rec.log(
            f"{pf}/grid_residual",
            rr.SeriesLines(colors=[(200, 40, 120, 255)], names=["grid residual"]),
            static=True,
        )
        rec.log(
            f"{pf}/decision",
            rr.StateConfiguration(
                values=[s[0] for s in _GLOBAL_STATES],
                labels=[s[1] for s in _GLOBAL_STATES],
                colors=[s[2] for s in _GLOBAL_STATES],
            ),
            static=True,
        )
        for p in range(g.n_pairs):
            base = self._pair_path(p)
            rec.log(
                f"{base}/decision",
                rr.StateConfiguration(
                    values=[s[0] for s in _STATES],
                    labels=[s[1] for s in _STATES],
                    colors=[s[2] for s in _STATES],
                ),
                static=True,
            )
            d = f"{base}/delay"
            rec.log(
                f"{d}/selected",
                rr.Measurements.from_fields(
                    names=["selected ± σ posterior"],
                    colors=[C_SELECTED],
                    widths=[2.0],
                    interpolation_mode="StepAfter",
                    units=["samples"],
                ),
                static=True,
            )
            for name, color, label in (
                ("posterior_argmax", C_POST_PEAK, "posterior peak"),
                ("xcorr_argmax", C_XCORR, "xcorr argmax"),
            ):
                rec.log(
                    f"{d}/{name}",
                    rr.SeriesLines(
                        colors=[color], names=[label], widths=[1.0], interpolation_mode="StepAfter"
                    ),
                    static=True,
                )
            if self.truth is not None:
                rec.log(
                    f"{d}/truth",
                    rr.SeriesLines(colors=[C_TRUTH], names=["truth"], widths=[1.5]),
                    static=True,
                )
            rec.log(f"{base}/heatmap/plot/cursor", _cursor_style(), static=True)
        if self._track_heat is not None:
            rec.log(f"{self._tracker_plot}/cursor", _cursor_style(), static=True)
        self._static_done = True

    def _log_lag_statics(self, lags: np.ndarray) -> None:
        """Bar chart abscissa/colors/widths (static), once the lag states are known."""
        step = float(np.median(np.diff(lags))) if lags.size > 1 else 1.0
        # The same three for every pair: built once (an archetype costs about a millisecond).
        statics = {
            name: _bar_static(color, lags, np.full(lags.size, width * step))
            for name, color, width in (
                ("xcorr", C_XCORR, 0.95),
                ("posterior", C_POSTERIOR, 0.65),
                ("prior", C_PRIOR, 0.3),
            )
        }
        for p in range(self.geometry.n_pairs):
            curves = f"{self._pair_path(p)}/curves"
            for name, batches in statics.items():
                self.rec.log(f"{curves}/{name}", batches, static=True)

    # ---------------------------------------------------------------- per batch

    def log_batch(self, batch: FrameBatch) -> None:
        """Log all frames of ``batch``: one ``send_columns`` per entity (never per-frame logs).

        With ``buffer_frames`` the batch may wait for more; :meth:`flush`/:meth:`finish` send it.
        """
        if len(batch) == 0:
            return
        if self._track_heat is not None:
            # Kept as uint8 at once: the heatmap is all that is logged of the tracker posterior.
            track = np.asarray(batch.tracker_posterior, dtype=np.float32)[:, None, ::-1]
            self._track_heat.append(_to_u8(track).transpose(1, 2, 0))  # (1, A, F)
        if self.buffer_frames <= 0:
            self._log_now(batch)
            return
        self._pending.append(_as_logged(batch))
        self._pending_frames += len(batch)
        if self._pending_frames >= self.buffer_frames:
            self.flush()

    def write(self, batch: FrameBatch) -> None:
        """The pipeline's Sink protocol: :meth:`log_batch`."""
        self.log_batch(batch)

    def close(self) -> None:
        """The pipeline's Sink protocol: :meth:`finish`."""
        self.finish()

    def flush(self) -> None:
        """Send the batches ``buffer_frames`` held back."""
        if self._pending:
            pending, self._pending, self._pending_frames = self._pending, [], 0
            self._log_now(FrameBatch.concatenate(pending))

    def _log_now(self, batch: FrameBatch) -> None:
        n = len(batch)
        if not self._static_done:
            self.log_static()
        lags = np.asarray(batch.lags_samples, dtype=np.float64)
        if self._lags is None:
            self._lags = lags
            self._log_lag_statics(lags)
        if self._first_frame is None:
            self._first_frame = int(batch.frame_index[0])
        rec = self.rec
        fs = self.config.sample_rate_hz
        ns = sample_to_ns(batch.center_sample, fs)
        times = _time_columns(batch.frame_index, ns)
        n_pairs = batch.selected_delay_samples.shape[1]

        truth_az = self._truth_at(batch)
        expected = (
            self.geometry.delay_grid_samples(
                truth_az,
                fs,
                self.config.speed_of_sound_m_s,
                self.config.source_distance_m,
            )
            if truth_az is not None
            else None
        )  # (F, P) or None

        # Per pair: curves, delays, decisions.
        post = np.asarray(batch.posterior, dtype=np.float32)
        prior = np.asarray(batch.prior, dtype=np.float32)
        xcorr = np.asarray(batch.xcorr, dtype=np.float32)
        peak = post.max(axis=2, keepdims=True)
        xabs = np.abs(xcorr).max(axis=2, keepdims=True)
        xscaled = xcorr * np.where(xabs > 0, peak / np.where(xabs > 0, xabs, 1.0), 0.0)
        std = np.asarray(batch.posterior_std_samples, dtype=np.float64)
        for p in range(n_pairs):
            base = self._pair_path(p)
            rec.send_columns(f"{base}/curves/xcorr", times, [_bar_values_column(xscaled[:, p])])
            rec.send_columns(f"{base}/curves/prior", times, [_bar_values_column(prior[:, p])])
            rec.send_columns(f"{base}/curves/posterior", times, [_bar_values_column(post[:, p])])
            d = f"{base}/delay"
            rec.send_columns(
                f"{d}/selected",
                times,
                rr.Measurements.columns(
                    values=batch.selected_delay_samples[:, p], variances=std[:, p] ** 2
                ),
            )
            rec.send_columns(
                f"{d}/posterior_argmax",
                times,
                rr.Scalars.columns(scalars=batch.posterior_argmax_samples[:, p]),
            )
            rec.send_columns(
                f"{d}/xcorr_argmax",
                times,
                rr.Scalars.columns(scalars=batch.xcorr_argmax_samples[:, p]),
            )
            if expected is not None:
                ok = np.isfinite(expected[:, p])
                if ok.any():
                    rec.send_columns(
                        f"{d}/truth",
                        self._sub_times(batch, ns, ok),
                        rr.Scalars.columns(scalars=expected[ok, p]),
                    )
        self._log_decisions(batch, times, ns)
        self._log_heatmap_columns(batch, post, times, int(ns[-1]), expected, truth_az)
        self._log_localization(batch, times, ns, truth_az)
        self._log_events(batch, ns, truth_az, expected)

        self._prev.xcorr_argmax = np.array(batch.xcorr_argmax_samples[-1], dtype=np.float64)
        self._prev.posterior_argmax = np.array(batch.posterior_argmax_samples[-1], dtype=np.float64)
        self._prev.selected = np.array(batch.selected_delay_samples[-1], dtype=np.float64)
        self._n_frames += n

    @staticmethod
    def _sub_times(batch: FrameBatch, ns: np.ndarray, mask: np.ndarray) -> list[rr.TimeColumn]:
        return _time_columns(batch.frame_index[mask], ns[mask])

    def _truth_at(self, batch: FrameBatch) -> np.ndarray | None:
        if self.truth is None:
            return None
        t = np.asarray(batch.center_time_s, dtype=np.float64)
        az = np.asarray(self.truth(t), dtype=np.float64).reshape(-1)
        if az.shape != t.shape:
            raise SslvizError(f"truth: expected {t.shape[0]} azimuths, got {az.shape[0]}")
        return az

    def _log_decisions(self, batch: FrameBatch, times: list[rr.TimeColumn], ns: np.ndarray) -> None:
        """Post-filter decision per frame as StateChange, only where the state changes."""
        reason = res.reason_labels(batch.reason)
        n_pairs = batch.pair_rejected.shape[1]
        rec = self.rec
        # Global decision.
        changed = np.ones(len(reason), dtype=bool)
        changed[1:] = reason[1:] != reason[:-1]
        if self._prev.global_state is not None:
            changed[0] = reason[0] != self._prev.global_state
        if changed.any():
            rec.send_columns(
                f"{self.paths.postfilter}/decision",
                self._sub_times(batch, ns, changed),
                rr.StateChange.columns(state=list(reason[changed])),
            )
        self._prev.global_state = str(reason[-1])
        # Per pair. The states are compared as integer keys (reason, blamed) and spelled out
        # only where they change: string arrays cost several us a frame.
        names, inverse = np.unique(reason, return_inverse=True)
        is_reject = np.isin(names, (res.REJECT_CLOSURE, res.REJECT_GRID))[inverse]
        # Every (reason, blamed) key spelled out once: key = 2 * reason index + blamed.
        spelled = np.array(
            [_pair_state(str(name), blamed) for name in names for blamed in (False, True)],
            dtype=object,
        )
        prev_states = self._prev.pair_state or [None] * n_pairs
        new_prev = []
        for p in range(n_pairs):
            blamed = batch.pair_rejected[:, p] & is_reject
            key = 2 * inverse + blamed
            ch = np.ones(len(key), dtype=bool)
            ch[1:] = key[1:] != key[:-1]
            at = np.flatnonzero(ch)
            states = spelled[key[at]].tolist()
            if prev_states[p] is not None and states[0] == prev_states[p]:
                at, states = at[1:], states[1:]
            if at.size:
                ch = np.zeros(len(key), dtype=bool)
                ch[at] = True
                rec.send_columns(
                    f"{self._pair_path(p)}/decision",
                    self._sub_times(batch, ns, ch),
                    rr.StateChange.columns(state=states),
                )
            new_prev.append(spelled[key[-1]])
        self._prev.pair_state = new_prev
        pf = self.paths.postfilter
        rec.send_columns(
            f"{pf}/closure_residual",
            times,
            rr.Scalars.columns(scalars=batch.closure_residual_samples),
        )
        rec.send_columns(
            f"{pf}/grid_residual", times, rr.Scalars.columns(scalars=batch.grid_residual_samples)
        )

    # ---------------------------------------------------------------- heatmap

    def _lag_to_row(self, lag: np.ndarray) -> np.ndarray:
        """Heatmap y coordinate (row units, 0 = top = largest lag) of delays in samples."""
        assert self._lags is not None
        lags = self._lags
        step = float(lags[1] - lags[0]) if lags.size > 1 else 1.0
        return (lags[-1] - lag) / step + 0.5

    def _log_heatmap_columns(
        self,
        batch: FrameBatch,
        post: np.ndarray,
        times: list[rr.TimeColumn],
        ns_last: int,
        expected: np.ndarray | None,
        truth_az: np.ndarray | None,
    ) -> None:
        """Keep uint8 copies of the posteriors (and the truth they are drawn with), log the
        per-frame cursors (and live tiles)."""
        n, n_pairs, d = post.shape
        self._heat.append(_to_u8(post)[:, :, ::-1].transpose(1, 2, 0))  # (P, D, F)
        self._truth_delay.append(
            expected if expected is not None else np.full((n, n_pairs), np.nan)
        )
        plots = [f"{self._pair_path(p)}/heatmap/plot" for p in range(n_pairs)]
        self._log_cursor(batch, times, plots, d)
        if self._track_heat is not None:
            self._truth_azimuth.append(truth_az if truth_az is not None else np.full(n, np.nan))
            n_az = batch.azimuth_grid_deg.size
            self._log_cursor(batch, times, [self._tracker_plot], n_az)
        every = self.live_heatmap_every
        if every and self._heat.frames - self._last_live_tile >= every:
            self._last_live_tile = self._heat.frames
            times = _time_columns(np.array([batch.frame_index[-1]]), np.array([ns_last]))
            self._log_live_tiles(self._heat, plots, self._aspect, times)
            if self._track_heat is not None:
                self._log_live_tiles(
                    self._track_heat, [self._tracker_plot], TRACKER_HEATMAP_ASPECT, times
                )

    @property
    def _tracker_plot(self) -> str:
        return f"{self.paths.tracker}/heatmap/plot"

    def _log_cursor(
        self, batch: FrameBatch, times: list[rr.TimeColumn], plots: list[str], n_rows: int
    ) -> None:
        """A vertical line at each frame's column of the heatmaps at ``plots``."""
        x = (np.asarray(batch.frame_index, dtype=np.float64) - self._first_frame) + 0.5
        cursor = np.zeros((x.size, 2, 2), dtype=np.float32)
        cursor[:, :, 0] = x[:, None]
        cursor[:, 1, 1] = n_rows
        col = _strips_column(cursor)
        for plot in plots:
            self.rec.send_columns(f"{plot}/cursor", times, [col])

    def _log_live_tiles(
        self, store: _HeatStore, plots: list[str], aspect: float, times: list[rr.TimeColumn]
    ) -> None:
        """Rolling image of the last ``live_heatmap_window`` frames of ``store``, one per plot."""
        heat = store.recent(self.live_heatmap_window)
        w = heat.shape[2]
        x0 = store.frames - w
        ky = max(self.live_heatmap_window, 1) / (aspect * heat.shape[1])
        for plot, image in zip(plots, heat, strict=True):
            self.rec.log(plot, rr.Transform3D(scale=[1.0, ky, 1.0]), static=True)
            self._send_row(
                f"{plot}/image/live", times, rr.Transform3D(translation=[float(x0), 0.0, 0.0])
            )
            self._send_row(
                f"{plot}/image/live/pixels",
                times,
                _heat_pixels(image),
            )

    def _log_static_tiles(
        self, plot: str, image: np.ndarray, aspect: float, truth_rows: np.ndarray | None
    ) -> None:
        """``(rows, frames)`` uint8 as static image tiles at ``plot``, with the truth line."""
        d, n = image.shape
        self.rec.log(plot, rr.Transform3D(scale=[1.0, max(n, 1) / (aspect * d), 1.0]), static=True)
        if self.live_heatmap_every:
            self.rec.log(f"{plot}/image/live", rr.Clear(recursive=True), static=True)
        for i, x0 in enumerate(range(0, n, HEATMAP_TILE_FRAMES)):
            tile = image[:, x0 : x0 + HEATMAP_TILE_FRAMES]
            self.rec.log(
                f"{plot}/image/{i}", rr.Transform3D(translation=[float(x0), 0.0, 0.0]), static=True
            )
            self.rec.log(f"{plot}/image/{i}/pixels", _heat_pixels(tile), static=True)
        if truth_rows is None or not np.isfinite(truth_rows).any():
            return
        strips = _finite_runs(np.stack([np.arange(n) + 0.5, truth_rows], axis=1))
        if strips:
            self.rec.log(
                f"{plot}/truth",
                rr.LineStrips2D(
                    strips,
                    colors=[(80, 220, 120, 160)],
                    radii=rr.Radius.ui_points(0.7),
                    draw_order=30.0,
                ),
                static=True,
            )

    def _send_row(self, path: str, times: list[rr.TimeColumn], archetype: rr.AsComponents) -> None:
        """One row of ``archetype`` at the single time in ``times`` (no stateful time)."""
        cols = []
        for b in archetype.as_component_batches():
            n = len(b.as_arrow_array())
            cols.append(rr.ComponentColumn(b.component_descriptor(), b, lengths=[n]))
        self.rec.send_columns(path, times, cols)

    # ---------------------------------------------------------------- localization

    def _log_direction(
        self,
        batch: FrameBatch,
        times: list[rr.TimeColumn],
        ns: np.ndarray,
        name: str,
        azimuth_deg: np.ndarray,
        length: float,
    ) -> np.ndarray:
        """Arrow in the polar view and azimuth series ``name``; returns where it is defined."""
        defined = np.isfinite(azimuth_deg)
        rad = np.deg2rad(np.where(defined, azimuth_deg, 0.0))
        vec = np.stack([np.cos(rad), np.sin(rad)], axis=1)[defined] * length
        self.rec.send_columns(
            f"{self.paths.polar_top}/{name}",
            times,
            rr.Arrows2D.columns(vectors=vec.astype(np.float32)).partition(defined.astype(np.int32)),
        )
        if defined.any():
            self.rec.send_columns(
                f"{self.paths.azimuth}/{name}",
                self._sub_times(batch, ns, defined),
                rr.Scalars.columns(scalars=azimuth_deg[defined]),
            )
        return defined

    def _log_localization(
        self,
        batch: FrameBatch,
        times: list[rr.TimeColumn],
        ns: np.ndarray,
        truth_az: np.ndarray | None,
    ) -> None:
        rec, paths = self.rec, self.paths
        r0, r1 = self._polar_radii()
        grid = np.deg2rad(np.asarray(batch.azimuth_grid_deg, dtype=np.float64))
        unit = (np.cos(grid) + 1j * np.sin(grid)).astype(np.complex64)  # (A,) x + iy
        like = np.asarray(batch.localization_likelihood, dtype=np.float32)
        # fmax/fmin map NaN to the bound: NaN -> 0. In place: fresh temporaries page-fault.
        radius = np.fmax(like, 0.0)
        np.fmin(radius, 1.0, out=radius)
        radius *= np.float32(r1 - r0)
        radius += np.float32(r0)
        n, a = radius.shape
        pts = np.empty((n, a + 1, 2), dtype=np.float32)  # closed curve: first point repeated
        # (x, y) pairs written as complex64 in one pass: a broadcast over a trailing axis of 2
        # runs numpy's slowest inner loop, and x and y apart are two strided passes.
        xy = pts.view(np.complex64)[:, :, 0]
        np.multiply(radius, unit, out=xy[:, :a])
        xy[:, a] = xy[:, 0]
        top = paths.polar_top
        rec.send_columns(f"{top}/likelihood", times, [_strips_column(pts)])

        az = np.asarray(batch.azimuth_deg, dtype=np.float64)
        has = self._log_direction(batch, times, ns, "estimate", az, r1 * 1.05)
        rec.send_columns(paths.confidence, times, rr.Scalars.columns(scalars=batch.confidence))
        if truth_az is None:
            return
        known = self._log_direction(batch, times, ns, "truth", truth_az, r1 * 0.95)
        both = known & has
        if both.any():
            err = wrap_deg(az[both] - truth_az[both])
            rec.send_columns(
                f"{paths.azimuth}/error",
                self._sub_times(batch, ns, both),
                rr.Scalars.columns(scalars=err),
            )

    # ---------------------------------------------------------------- mislocalizations

    def _log_events(
        self,
        batch: FrameBatch,
        ns: np.ndarray,
        truth_az: np.ndarray | None,
        expected: np.ndarray | None,
    ) -> None:
        if truth_az is None or expected is None:
            return
        az = np.asarray(batch.azimuth_deg, dtype=np.float64)
        err = wrap_deg(az - truth_az)
        bad = np.isfinite(err) & (np.abs(err) > self.mislocalized_deg)
        if not bad.any():
            return
        idx = np.flatnonzero(bad)
        texts = self.explain_frames(batch, idx, truth_az, expected)
        self._n_mislocalized += idx.size
        self.rec.send_columns(
            self.paths.events,
            self._sub_times(batch, ns, bad),
            rr.TextLog.columns(text=texts, level=["WARN"] * idx.size),
        )
        self.rec.send_columns(
            f"{self.paths.azimuth}/mislocalized",
            self._sub_times(batch, ns, bad),
            rr.Scalars.columns(scalars=err[bad]),
        )

    def explain_frames(
        self, batch: FrameBatch, frames: np.ndarray, truth_az: np.ndarray, expected: np.ndarray
    ) -> list[str]:
        """One line per mislocalized frame (rows ``frames`` of ``batch``) naming the stage(s)
        that moved.

        Compares each pair's xcorr argmax, posterior argmax and selected delay with the delays
        expected at the true azimuth (``expected`` (F, P), samples) and with the previous frame
        (row ``k - 1``, or for ``k = 0`` the last frame of the previous batch the sink logged).
        With the tracker (best mode), says whether this frame's L(θ) pointed at the truth while
        the tracker held another azimuth, or pointed off too.
        """
        lags = np.asarray(batch.lags_samples, dtype=np.float64)
        step = float(lags[1] - lags[0]) if lags.size > 1 else 1.0
        tol = max(self.delay_tolerance, step)
        n_pairs = expected.shape[1]
        nan_row = np.full((1, n_pairs), np.nan)

        def with_prev(column: np.ndarray, last: np.ndarray | None) -> tuple[list, list]:
            cur = np.asarray(column, dtype=np.float64)
            first = nan_row if last is None else last[None, :]
            prev = np.concatenate([first, cur[:-1]], axis=0)
            return cur[frames].tolist(), prev[frames].tolist()

        xa_rows, prev_xa_rows = with_prev(batch.xcorr_argmax_samples, self._prev.xcorr_argmax)
        pa_rows, prev_pa_rows = with_prev(
            batch.posterior_argmax_samples, self._prev.posterior_argmax
        )
        sel_rows = np.asarray(batch.selected_delay_samples, dtype=np.float64)[frames].tolist()
        exp_rows = expected[frames].tolist()
        blamed_rows = np.asarray(batch.pair_rejected, dtype=bool)[frames].tolist()
        reasons = res.reason_labels(batch.reason)[frames].tolist()
        az_list = np.asarray(batch.azimuth_deg, dtype=np.float64)[frames].tolist()
        truth_list = truth_az[frames].tolist()
        t_list = np.asarray(batch.center_time_s, dtype=np.float64)[frames].tolist()
        f_list = np.asarray(batch.frame_index)[frames].tolist()
        conf_list = np.asarray(batch.confidence, dtype=np.float64)[frames].tolist()
        labels = self.labels
        tracker = self.config.tracker
        if tracker:
            # Best mode: the tracker, fed by each frame's L(theta), gives the azimuth.
            like = np.asarray(batch.localization_likelihood)[frames]
            grid = np.asarray(batch.azimuth_grid_deg, dtype=np.float64)
            peaks = grid[np.argmax(like, axis=1)] if like.size else np.zeros(0)
            peak_list = peaks.tolist()
            peak_near = angular_error_deg(peaks, truth_az[frames]) <= self.mislocalized_deg
            peak_near_list = peak_near.tolist()

        texts = []
        for i in range(len(f_list)):
            xa, pxa, pa_, ppa = xa_rows[i], prev_xa_rows[i], pa_rows[i], prev_pa_rows[i]
            sel, exp, reason = sel_rows[i], exp_rows[i], reasons[i]
            az, tr = az_list[i], truth_list[i]
            err = (az - tr + 180.0) % 360.0 - 180.0
            head = (
                f"t={t_list[i]:.3f}s frame {f_list[i]}: |error| {abs(err):.0f}° "
                f"(estimate {az:.0f}°, truth {tr:.0f}°)"
            )
            parts: list[str] = []
            wrong_sel = any_x = any_post = False
            # Worst pair first (NaN, i.e. no delay yet, counts as worst).
            dist = [abs(sel[p] - exp[p]) if sel[p] == sel[p] else 1e9 for p in range(n_pairs)]
            order = sorted(range(n_pairs), key=lambda p: -dist[p])
            for p in order:
                if sel[p] != sel[p]:  # NaN: nothing accepted yet
                    wrong_sel = True
                    parts.append(f"pair {labels[p]} has no delay yet")
                    continue
                bits = []
                x_wrong = abs(xa[p] - exp[p]) > tol
                any_x |= x_wrong
                if x_wrong:
                    bits.append(f"xcorr peak {xa[p]:+.2f}{_jump_text(xa[p] - pxa[p], step)}")
                if abs(pa_[p] - exp[p]) > tol:
                    any_post = True
                    if abs(pa_[p] - ppa[p]) >= step / 2:
                        bits.append(f"posterior peak{_jump_text(pa_[p] - ppa[p], step)}")
                    else:
                        bits.append(f"posterior peak stuck at {pa_[p]:+.2f}")
                elif x_wrong:
                    bits.append("posterior still right")
                if abs(sel[p] - exp[p]) > tol:
                    wrong_sel = True
                    if sel[p] != pa_[p]:
                        bits.append(f"selected {sel[p]:+.2f} (held)")
                if bits:
                    parts.append(f"pair {labels[p]} {', '.join(bits)} (expected {exp[p]:+.2f})")
            stages = (["xcorr"] if any_x else []) + (["bayes"] if any_post else [])
            if reason == res.ACCEPTED:
                parts.append(
                    "post-filter accepted a wrong set" if wrong_sel else "post-filter accepted"
                )
                if wrong_sel:
                    stages.append("post-filter passed it")
            elif reason in (res.REJECT_CLOSURE, res.REJECT_GRID):
                blamed = [labels[p] for p in range(n_pairs) if blamed_rows[i][p]]
                who = f", blamed {'/'.join(blamed)}" if blamed else ""
                parts.append(f"post-filter rejected ({reason}{who}); held previous set")
                if wrong_sel:
                    stages.append("held set wrong")
            elif reason == res.HELD_INACTIVE:
                parts.append("activity gate: inactive frame; held previous set")
                if wrong_sel:
                    stages.append("held set wrong")
            else:
                parts.append("post-filter off")
            if tracker:
                peak = peak_list[i]
                if peak_near_list[i]:
                    stages.append("tracker")
                    parts.append(
                        f"this frame's L(θ) peaks at {peak:.0f}°, near the truth, but the "
                        f"tracker holds {az:.0f}° (confidence {conf_list[i]:.2f})"
                    )
                else:
                    stages += ["L(θ)", "tracker"]
                    parts.append(
                        f"this frame's L(θ) peaks at {peak:.0f}° too, and the tracker "
                        f"followed (confidence {conf_list[i]:.2f})"
                    )
            elif not wrong_sel:
                stages.append("localization")
                parts.append(
                    f"selected delays all within ±{tol:g} of truth, so the L(θ) peak is off "
                    f"(confidence {conf_list[i]:.2f})"
                )
            head += f" [{' → '.join(stages)}]"
            texts.append(head + ": " + "; ".join(parts))
        return texts

    # ---------------------------------------------------------------- end

    def finish(self) -> None:
        """Flush, then log the whole heatmaps (static image tiles) with their truth overlays."""
        self.flush()
        if not self._heat.frames:
            return
        heat = self._heat.whole()
        truth = np.concatenate(self._truth_delay, axis=0) if self._truth_delay else None
        for p in range(heat.shape[0]):
            rows = self._lag_to_row(truth[:, p]) if truth is not None else None
            self._log_static_tiles(
                f"{self._pair_path(p)}/heatmap/plot", heat[p], self._aspect, rows
            )
        if self._track_heat is not None and self._track_heat.frames:
            track = self._track_heat.whole()[0]
            truth_az = np.concatenate(self._truth_azimuth)
            rows = _azimuth_to_row(truth_az, track.shape[0])
            self._log_static_tiles(self._tracker_plot, track, TRACKER_HEATMAP_ASPECT, rows)

    # ---------------------------------------------------------------- audio

    def log_audio(
        self,
        source: str | os.PathLike[str] | np.ndarray,
        sample_rate_hz: float | None = None,
        *,
        channel: int | None = 0,
    ) -> None:
        """The audio as an ``AssetAudio`` at ``audio_time`` 0 (the first input sample).

        ``source`` is a sound file path, or samples ``(N,)``/``(N, C)`` (float in [-1, 1] or
        int16) with ``sample_rate_hz``. ``channel`` picks one mic channel (keeps the .rrd small);
        ``None`` keeps all channels (a file path is then embedded as is).
        """
        if isinstance(source, str | os.PathLike):
            path = Path(source)
            if channel is None and path.suffix.lower() in (".wav", ".flac", ".ogg"):
                self._send_audio(rr.AssetAudio(path=path))
                return
            from sslviz.sources.wav import open_wav, read_int16

            info = open_wav(path)
            if channel is not None and not 0 <= channel < info.n_channels:
                raise SslvizError(f"log_audio: channel {channel} of {info.n_channels} channels")
            data, sample_rate_hz = read_int16(info, channel), info.sample_rate_hz
        else:
            if sample_rate_hz is None:
                raise SslvizError("log_audio: samples need a sample_rate_hz")
            data = np.asarray(source)
            if data.ndim == 1:
                data = data[:, None]
            if channel is not None:
                if not 0 <= channel < data.shape[1]:
                    raise SslvizError(f"log_audio: channel {channel} of {data.shape[1]} channels")
                data = data[:, channel : channel + 1]
        self._send_audio(
            rr.AssetAudio(
                contents=wav_bytes(data, int(round(float(sample_rate_hz)))), media_type="audio/wav"
            )
        )

    def _send_audio(self, asset: rr.AssetAudio) -> None:
        times = [rr.TimeColumn(AUDIO_TIMELINE, duration=np.array([0], dtype="m8[ns]"))]
        self._send_row(self.paths.audio, times, asset)

    # ---------------------------------------------------------------- extra series (live)

    def log_scalars(
        self, rel: str, frame_index: np.ndarray, center_sample: np.ndarray, values: np.ndarray
    ) -> None:
        """``(F,)`` scalars at ``<prefix>/<rel>`` on the frame and audio_time timelines.

        ``frame_index`` and ``center_sample`` (engine rate) are ``(F,)``, as in a FrameBatch;
        ``sslviz live`` logs its latency, overflow and input-level series with this.
        """
        ns = sample_to_ns(np.asarray(center_sample), self.config.sample_rate_hz)
        self.rec.send_columns(
            self.paths._p(rel),
            _time_columns(np.asarray(frame_index), ns),
            rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)),
        )

    def log_text(
        self, rel: str, frame_index: int, center_sample: int, text: str, level: str = "INFO"
    ) -> None:
        """One ``TextLog`` line at ``<prefix>/<rel>`` (``"events"``: the events view)."""
        ns = sample_to_ns(np.array([center_sample]), self.config.sample_rate_hz)
        self.rec.send_columns(
            self.paths._p(rel),
            _time_columns(np.array([frame_index]), ns),
            rr.TextLog.columns(text=[text], level=[level]),
        )


# --------------------------------------------------------------------------------------------
# Helpers


def _jump_text(delta: float, step: float) -> str:
    """`` jumped N lags (+d)`` for a change of ``delta`` samples ('' if none or unknown)."""
    if delta != delta:  # NaN: no previous frame
        return ""
    lags = int(round(delta / step))
    if lags == 0:
        return ""
    return f" jumped {abs(lags)} lag{'s' if abs(lags) != 1 else ''} ({delta:+.2f})"


def _azimuth_to_row(azimuth_deg: np.ndarray, n_rows: int) -> np.ndarray:
    """Tracker heatmap y of azimuths (row units, 0 = top = +180 deg); NaN where it wraps."""
    rows = (180.0 - wrap_deg(azimuth_deg)) / (360.0 / n_rows) + 0.5
    # A step across +-180 deg is no motion: break the line there, not across the image.
    jump = np.zeros(rows.shape, dtype=bool)
    jump[1:] = np.abs(np.diff(rows)) > n_rows / 2
    return np.where(jump, np.nan, rows)


def _cursor_style() -> rr.LineStrips2D:
    """The heatmaps' frame cursor: a thin white line over everything."""
    return rr.LineStrips2D.from_fields(
        colors=[(255, 255, 255, 255)], radii=rr.Radius.ui_points(1.0), draw_order=40.0
    )


def _heat_pixels(image: np.ndarray) -> rr.DepthImage:
    """``(rows, frames)`` uint8 heatmap (255 = the frame's peak), coloured by the viewer.

    One byte a pixel, mapped through viridis on the GPU: a third of the bytes of an RGB image,
    and no colouring pass here. Hovering a pixel reads its value over 255, as "depth".
    """
    return rr.DepthImage(
        np.ascontiguousarray(image), meter=255.0, colormap="viridis", depth_range=[0.0, 255.0]
    )


def _to_u8(values: np.ndarray) -> np.ndarray:
    """``(F, P, D)`` non-negative values -> uint8, each (frame, P) row scaled to its peak."""
    peak = values.max(axis=2, keepdims=True)
    norm = values / np.where(peak > 0, peak, 1.0).astype(values.dtype, copy=False)
    # fmax/fmin also send NaN to 0 (a NaN pixel is drawn as "no probability"). In place:
    # fresh temporaries page-fault.
    norm *= 255.0
    np.fmax(norm, 0.0, out=norm)
    np.fmin(norm, 255.0, out=norm)
    return np.rint(norm, out=norm).astype(np.uint8)


class _HeatStore:
    """A heatmap's ``(P, rows, frames)`` uint8 columns, kept as the pieces they came in."""

    def __init__(self) -> None:
        self.pieces: list[np.ndarray] = []
        self.frames = 0

    def append(self, piece: np.ndarray) -> None:
        self.pieces.append(np.ascontiguousarray(piece))
        self.frames += piece.shape[2]
        if len(self.pieces) > HEAT_MERGE_EVERY:
            # Merge all but the newest piece now and then, so live sessions keep a short list
            # without copying the whole history at every rolling image.
            self.pieces = [np.concatenate(self.pieces[:-1], axis=2), self.pieces[-1]]

    def whole(self) -> np.ndarray:
        """All frames as one ``(P, rows, frames)`` array (kept as the only piece)."""
        if len(self.pieces) > 1:
            self.pieces = [np.concatenate(self.pieces, axis=2)]
        return self.pieces[0]

    def recent(self, window: int) -> np.ndarray:
        """The last ``window`` frames (fewer at the start); copies only those pieces."""
        recent, n_recent = [], 0
        for piece in reversed(self.pieces):
            recent.append(piece)
            n_recent += piece.shape[2]
            if n_recent >= window:
                break
        heat = np.concatenate(recent[::-1], axis=2) if len(recent) > 1 else recent[0]
        return heat[:, :, max(heat.shape[2] - window, 0) :]


def _finite_runs(points: np.ndarray) -> list[np.ndarray]:
    """Split ``(N, 2)`` points into runs without NaN (each at least 2 points)."""
    ok = np.all(np.isfinite(points), axis=1).astype(np.int8)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok, [0]])))
    return [points[a:b] for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a >= 2]


def wav_bytes(samples: np.ndarray, sample_rate_hz: int) -> bytes:
    """``(N, C)`` float in [-1, 1] (or int16) samples as a 16-bit PCM WAV file in memory."""
    data = np.asarray(samples)
    if data.ndim == 1:
        data = data[:, None]
    if data.dtype != np.int16:
        data = np.clip(np.rint(np.asarray(data, np.float64) * 32767.0), -32768, 32767).astype(
            np.int16
        )
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(data.shape[1])
        w.setsampwidth(2)
        w.setframerate(int(sample_rate_hz))
        w.writeframes(np.ascontiguousarray(data).astype("<i2").tobytes())
    return buf.getvalue()


# --------------------------------------------------------------------------------------------
# Recording setup


def make_recording(
    application_id: str = "sslviz",
    *,
    recording_id: str | None = None,
    recording_name: str | None = None,
    enabled: bool = True,
) -> rr.RecordingStream:
    """A fresh recording stream (not global) with only the sample-clock timelines.

    Attach sinks with ``rec.save(path, default_blueprint=...)``, ``rec.set_sinks(...)``,
    ``rec.spawn(...)`` or :func:`recording_from_args`.
    """
    rec = rr.RecordingStream(
        application_id,
        recording_id=recording_id or str(uuid.uuid4()),
        default_enabled=enabled,
    )
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    if recording_name and enabled:
        rec.send_recording_name(recording_name)
    return rec


def recording_from_args(
    args: argparse.Namespace,
    blueprint: rrb.BlueprintLike | None = None,
    *,
    application_id: str = "sslviz",
    recording_name: str | None = None,
    write_footer: bool = True,
) -> rr.RecordingStream:
    """A recording with the sinks the flags ask for (see :func:`add_rerun_args`).

    ``write_footer=False`` saves ``--save`` files without the RRD footer (manifest): the file
    sink otherwise keeps per-chunk metadata in memory until the end, which grows without
    bound in a live session (measured ~1-2 MB per second of audio with 6 pairs). Such a file
    still loads; ``rerun rrd optimize`` rewrites it with a footer.

    ``--save`` / ``--connect`` / ``--url`` / ``--serve`` may be combined; ``--stdout`` pipes the
    stream to a viewer (alone). ``--headless`` without any other sink logs nothing. With no
    flag a native viewer is spawned, or, without a display, :class:`SslvizError` says to use
    ``--save`` (the CLI turns it into exit status 2) instead of hanging.
    """
    save = getattr(args, "save", None)
    connect = bool(getattr(args, "connect", False)) or getattr(args, "url", None) is not None
    serve = bool(getattr(args, "serve", False))
    stdout = bool(getattr(args, "stdout", False))
    headless = bool(getattr(args, "headless", False))

    if stdout:
        rec = make_recording(application_id, recording_name=recording_name)
        rec.stdout(default_blueprint=blueprint)
        return rec
    sinks: list = []
    if save:
        sinks.append(rr.FileSink(str(save), write_footer=write_footer))
    if connect:
        sinks.append(rr.GrpcSink(getattr(args, "url", None)))
    server = None
    if serve:
        server = rr.GrpcServerSink()
        sinks.append(server)
    if sinks:
        rec = make_recording(application_id, recording_name=recording_name)
        rec.set_sinks(*sinks, default_blueprint=blueprint)
        if server is not None and not headless:
            rr.serve_web_viewer(open_browser=True, connect_to=server.uri)
        return rec
    if headless:
        return make_recording(application_id, enabled=False)
    if not has_display():
        raise SslvizError("no display; use --save out.rrd (or --connect, --serve)")
    rec = make_recording(application_id, recording_name=recording_name)
    rec.spawn(default_blueprint=blueprint)
    return rec
