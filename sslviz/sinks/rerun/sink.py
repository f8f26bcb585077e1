"""Rerun sink: every stage of the engine on exact sample-clock timelines (rerun-sdk 0.41).

Usage::

    rec = make_recording()                       # log_time disabled, exact timelines only
    rec.save("out.rrd", default_blueprint=default_blueprint(geometry))
    sink = RerunSink(rec, geometry, config, truth=truth_fn, source_path="in.wav")
    sink.log_static()
    sink.log_audio(samples, sample_rate_hz)      # one mic channel, int16
    for batch in engine_batches:                 # one batch for replay, many for live
        sink.write(batch)                        # columnar: one send_columns per entity
    sink.close()                                 # static heatmap images of the whole session

The sink is a pipeline :class:`~sslviz.pipeline.Sink` (``write``/``close``); the audio asset
and ``sslviz live``'s series are logged by :mod:`.audio` and :mod:`.live` for it.
Timelines: ``audio_time`` (duration, ns from the first input sample, exact whenever
``1e9 / sample_rate_hz`` is a whole number, e.g. 62 500 ns at 16 kHz; otherwise rounded to the
nearest ns) and ``frame`` (sequence, the engine frame index). ``log_time``/``log_tick`` are off.

Entity layout (below ``prefix``, see :class:`sslviz.sinks.rerun.paths.Paths`)::

    info/config, info/recording       TextDocument (static)
    array3d/mics, array3d/forward     Points3D / Arrows3D (static)
    polar/top/...                     top view: mics, +x arrow, L(theta), estimate/truth arrows
    azimuth/{estimate,truth,error,mislocalized,reflection}, confidence   time series
    polar/top/tracks/<id>, azimuth/tracks/<id>, events/tracks   --sources > 1: per track
    polar/top/truths/<k>, azimuth/truths/<k>, .../truths/<k>    several sources: per source
    pairs/<i-j>/curves/{xcorr,prior,posterior}                 BarChart over lags (samples)
    pairs/<i-j>/heatmap/plot/{image/*,cursor,truth}            posterior over time
    tracker/heatmap/plot/{image/*,cursor,truth,tracks/<id>}     tracker's posterior over time
    pairs/<i-j>/delay/{selected,xcorr_argmax,posterior_argmax,truth}   samples
    pairs/<i-j>/decision, postfilter/decision                  StateChange
    postfilter/{closure_residual,grid_residual}                 samples
    events                            TextLog: WARN per mislocalized frame, naming the stage
    audio                             AssetAudio at audio_time 0
    live/{latency_ms,overflows,dropped_blocks,level_dbfs/chN}   sslviz live only
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence

import numpy as np
import rerun as rr

from sslviz.analysis.evaluation import TOLERANCE_DEG, TruthFn
from sslviz.analysis.explain import (
    PreviousFrame,
    last_frame,
)
from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.localization import wrap_deg
from sslviz.engine.result import FrameBatch
from sslviz.sinks.rerun import audio, live
from sslviz.sinks.rerun.arrow import (
    LazyTime,
    arrows_column,
    bar_values_column,
    masked_time_columns,
    measurements_column,
    sample_to_ns,
    scalars_column,
    strips_column,
    time_columns,
)
from sslviz.sinks.rerun.decisions import DecisionLogger
from sslviz.sinks.rerun.heatmap import Heatmaps
from sslviz.sinks.rerun.mislocalized import MislocalizationLogger
from sslviz.sinks.rerun.paths import Paths
from sslviz.sinks.rerun.sender import Sender
from sslviz.sinks.rerun.static import (
    array_radius_m,
    log_lag_statics,
    log_static,
    polar_radii,
)
from sslviz.sinks.rerun.tracks import TrackLogger
from sslviz.sinks.rerun.truths import SourceTruth, TruthDelays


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


class RerunSink:
    """Logs :class:`FrameBatch` es of one engine run to a Rerun recording, below ``prefix``.

    ``truth(time_s) -> azimuth_deg`` (NaN where unknown) enables truth arrows/series, the azimuth
    error and mislocalization markers (``|error| > mislocalized_deg``). ``sources`` (two or
    more, the first the one ``truth`` gives, which stays the one scored): every truth is drawn
    per source, labelled, and a mislocalization that points at another source says so.
    ``live_heatmap_every`` (frames) also logs a rolling heatmap image of the last
    ``live_heatmap_window`` frames that often, for live sessions; :meth:`close` always logs
    the whole posterior heatmap (static).
    ``buffer_frames`` > 0 collects batches until that many frames before sending (fewer, larger
    columns: faster and a smaller file; for replay, e.g. 1000). Leave 0 for live display.
    ``hold_batches`` > 1 (live) sends each entity's columns of that many written batches as one
    chunk (:class:`~sslviz.sinks.rerun.sender.Sender`): the same rows, fewer calls, seen that
    much later; :meth:`flush_held` sends them early.
    """

    def __init__(
        self,
        recording: rr.RecordingStream,
        geometry: ArrayGeometry,
        config: EngineConfig,
        *,
        prefix: str = "",
        truth: TruthFn | None = None,
        sources: Sequence[SourceTruth] = (),
        source_path: str | None = None,
        mislocalized_deg: float = TOLERANCE_DEG,
        delay_tolerance_samples: float = 1.0,
        live_heatmap_every: int | None = None,
        live_heatmap_window: int = 500,
        buffer_frames: int = 0,
        hold_batches: int = 1,
    ) -> None:
        self.rec = recording
        self._out = Sender(recording, hold_batches)
        self.geometry = geometry
        self.config = config
        self.prefix = prefix.strip("/")
        self.paths = Paths(self.prefix)
        self.sources = tuple(sources) if len(sources) > 1 else ()
        self.truth = truth if truth is not None or not self.sources else sources[0].azimuth_at
        self._truths = TruthDelays(
            geometry, config, self.truth, [s.azimuth_at for s in self.sources]
        )
        self.source_path = source_path
        self.mislocalized_deg = float(mislocalized_deg)
        self.delay_tolerance = float(delay_tolerance_samples)
        self.labels = geometry.pair_labels
        self.buffer_frames = int(buffer_frames)
        self._pending: list[FrameBatch] = []
        self._pending_frames = 0
        self._previous: PreviousFrame | None = None  # the last frame logged, for the texts
        self._lags: np.ndarray | None = None
        self._heatmaps = Heatmaps(
            self._out,
            self.paths,
            list(self.labels),
            tracker=config.tracker,
            live_every=live_heatmap_every,
            live_window=live_heatmap_window,
            source_labels=[s.label for s in self.sources],
            tracks=config.max_sources > 1,
        )
        # --sources > 1: the tracks, each its own arrow and series (a K = 1 run logs none).
        self._tracks: TrackLogger | None = None
        if config.max_sources > 1:
            self._tracks = TrackLogger(
                self._out,
                self.paths,
                polar_radii(geometry)[1],
                array_radius_m(geometry),
            )
        self._decisions = DecisionLogger(self._out, self.paths, self.labels)
        self._mislocalized = MislocalizationLogger(
            self._out,
            self.paths,
            self.labels,
            tracker=config.tracker,
            mislocalized_deg=self.mislocalized_deg,
            delay_tolerance_samples=self.delay_tolerance,
            source_labels=[s.label for s in self.sources],
        )
        self._static_done = False
        recording.set_log_time_enabled(False)
        recording.set_log_tick_enabled(False)

    # ---------------------------------------------------------------- static

    def log_static(self) -> None:
        """Geometry, pair list, engine config, source path and truth flag, once (static)."""
        log_static(
            self.rec,
            self.paths,
            self.geometry,
            self.config,
            prefix=self.prefix,
            source_path=self.source_path,
            with_truth=self.truth is not None,
            mislocalized_deg=self.mislocalized_deg,
            source_labels=[s.label for s in self.sources],
        )
        self._heatmaps.log_cursor_styles()
        self._static_done = True

    # ---------------------------------------------------------------- per batch (pipeline Sink)

    def write(self, batch: FrameBatch) -> None:
        """Log all frames of ``batch``: one ``send_columns`` per entity (never per-frame logs).

        With ``buffer_frames`` the batch may wait for more; :meth:`flush`/:meth:`close` send it.
        """
        if len(batch) == 0:
            return
        self._heatmaps.keep_tracker(batch)
        if self.buffer_frames <= 0:
            self._log_now(batch)
            self._out.end_batch()
            return
        self._pending.append(_as_logged(batch))
        self._pending_frames += len(batch)
        if self._pending_frames >= self.buffer_frames:
            self.flush()

    def flush(self) -> None:
        """Send the batches ``buffer_frames`` held back."""
        if self._pending:
            pending, self._pending, self._pending_frames = self._pending, [], 0
            self._log_now(FrameBatch.concatenate(pending))
            self._out.end_batch()

    def close(self) -> None:
        """Flush, then log the whole heatmaps (static image tiles) with their truth overlays."""
        self.flush()
        self._heatmaps.finish()
        self._out.flush()

    def flush_held(self, older_than_s: float = 0.0) -> None:
        """Send the columns ``hold_batches`` holds back, if held longer than ``older_than_s``
        (wall clock): a stalled stream's last frames must not wait for the next batch."""
        since = self._out.held_since
        if since is not None and time.monotonic() - since >= older_than_s:
            self._out.flush()

    def _log_now(self, batch: FrameBatch) -> None:
        if not self._static_done:
            self.log_static()
        lags = np.asarray(batch.lags_samples, dtype=np.float64)
        if self._lags is None:
            self._lags = lags
            log_lag_statics(self.rec, self.paths, list(self.labels), lags)
        rec, paths = self._out, self.paths
        fs = self.config.sample_rate_hz
        ns = sample_to_ns(batch.center_sample, fs)
        times = time_columns(batch.frame_index, ns)
        n_pairs = batch.selected_delay_samples.shape[1]

        truth_az, expected, sources_az, sources_expected = self._truths.at(batch)
        # The truth lines of the pair delay plots, (entity per pair, (F, P) delays): the one
        # truth's, or one per source.
        delay_truths: list[tuple[list[str], np.ndarray]] = []
        if sources_expected is not None:
            delay_truths = [
                (
                    [paths.pair_delay_source_truth(label, k) for label in self.labels],
                    sources_expected[..., k],
                )
                for k in range(sources_expected.shape[2])
            ]
        elif expected is not None:
            delay_truths = [([paths.pair_delay(label, "truth") for label in self.labels], expected)]

        # Per pair: curves, delays, decisions.
        post = np.asarray(batch.posterior, dtype=np.float32)
        prior = np.asarray(batch.prior, dtype=np.float32)
        xcorr = np.asarray(batch.xcorr, dtype=np.float32)
        peak = post.max(axis=2, keepdims=True)
        xabs = np.abs(xcorr).max(axis=2, keepdims=True)
        xscaled = xcorr * np.where(xabs > 0, peak / np.where(xabs > 0, xabs, 1.0), 0.0)
        std = np.asarray(batch.posterior_std_samples, dtype=np.float64)
        for p in range(n_pairs):
            label = self.labels[p]
            curve = paths.pair_curve
            rec.send_columns(curve(label, "xcorr"), times, [bar_values_column(xscaled[:, p])])
            rec.send_columns(curve(label, "prior"), times, [bar_values_column(prior[:, p])])
            rec.send_columns(curve(label, "posterior"), times, [bar_values_column(post[:, p])])
            rec.send_columns(
                paths.pair_delay(label, "selected"),
                times,
                measurements_column(batch.selected_delay_samples[:, p], std[:, p] ** 2),
            )
            rec.send_columns(
                paths.pair_delay(label, "posterior_argmax"),
                times,
                scalars_column(batch.posterior_argmax_samples[:, p]),
            )
            rec.send_columns(
                paths.pair_delay(label, "xcorr_argmax"),
                times,
                scalars_column(batch.xcorr_argmax_samples[:, p]),
            )
            for entity, delays in delay_truths:
                ok = np.isfinite(delays[:, p])
                if ok.any():
                    rec.send_columns(
                        entity[p],
                        masked_time_columns(batch.frame_index, ns, ok),
                        scalars_column(delays[ok, p]),
                    )
        self._decisions.log(batch, times, ns)
        if sources_expected is not None:
            self._heatmaps.log_batch(batch, post, times, int(ns[-1]), sources_expected, sources_az)
        else:
            self._heatmaps.log_batch(
                batch,
                post,
                times,
                int(ns[-1]),
                None if expected is None else expected[:, :, None],
                None if truth_az is None else truth_az[:, None],
            )
        self._log_localization(batch, times, ns, truth_az, sources_az)
        if self._tracks is not None:
            self._tracks.log(batch, times, ns)
        if truth_az is not None and expected is not None:
            self._mislocalized.log(
                batch, ns, truth_az, expected, sources_az, sources_expected, self._previous
            )
        self._previous = last_frame(batch)

    # ---------------------------------------------------------------- localization

    def _log_direction(
        self,
        batch: FrameBatch,
        times: list[LazyTime],
        ns: np.ndarray,
        arrow_path: str,
        series_path: str,
        azimuth_deg: np.ndarray,
        length: float,
    ) -> np.ndarray:
        """Arrow at ``arrow_path`` (polar view), series at ``series_path``, deg; returns where
        ``azimuth_deg`` is defined."""
        defined = np.isfinite(azimuth_deg)
        rad = np.deg2rad(np.where(defined, azimuth_deg, 0.0))
        vec = np.stack([np.cos(rad), np.sin(rad)], axis=1)[defined] * length
        self._out.send_columns(arrow_path, times, arrows_column(vec, defined))
        if defined.any():
            self._out.send_columns(
                series_path,
                masked_time_columns(batch.frame_index, ns, defined),
                scalars_column(azimuth_deg[defined]),
            )
        return defined

    def _log_localization(
        self,
        batch: FrameBatch,
        times: list[LazyTime],
        ns: np.ndarray,
        truth_az: np.ndarray | None,
        sources_az: np.ndarray | None,
    ) -> None:
        rec, paths = self._out, self.paths
        r0, r1 = polar_radii(self.geometry)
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
        rec.send_columns(paths.polar_likelihood, times, [strips_column(pts)])

        az = np.asarray(batch.azimuth_deg, dtype=np.float64)
        has = self._log_direction(
            batch, times, ns, paths.polar_estimate, paths.azimuth_estimate, az, r1 * 1.05
        )
        rec.send_columns(paths.confidence, times, scalars_column(batch.confidence))
        if truth_az is None:
            return
        if sources_az is None:
            known = self._log_direction(
                batch, times, ns, paths.polar_truth, paths.azimuth_truth, truth_az, r1 * 0.95
            )
        else:
            for k in range(sources_az.shape[1]):
                self._log_direction(
                    batch,
                    times,
                    ns,
                    paths.polar_source_truth(k),
                    paths.azimuth_source_truth(k),
                    sources_az[:, k],
                    r1 * 0.95,
                )
            known = np.isfinite(truth_az)
        both = known & has
        if both.any():
            err = wrap_deg(az[both] - truth_az[both])
            rec.send_columns(
                paths.azimuth_error,
                masked_time_columns(batch.frame_index, ns, both),
                scalars_column(err),
            )

    # ---------------------------------------------------------------- audio, live series

    def log_audio(self, samples: np.ndarray, sample_rate_hz: int) -> None:
        """One mic channel as an ``AssetAudio`` at ``audio_time`` 0 (:func:`.audio.log_audio`)."""
        audio.log_audio(self.rec, self.paths, samples, sample_rate_hz)

    def log_live(
        self,
        frame_index: np.ndarray,
        center_sample: np.ndarray,
        latency_ms: np.ndarray,
        *,
        overflows: int,
        dropped_blocks: int,
        level_dbfs: np.ndarray,
    ) -> None:
        """``sslviz live``'s own series (see :func:`.live.log_live`)."""
        live.log_live(
            self._out,
            self.paths,
            self.config.sample_rate_hz,
            frame_index,
            center_sample,
            latency_ms,
            overflows=overflows,
            dropped_blocks=dropped_blocks,
            level_dbfs=level_dbfs,
        )

    def log_event(
        self, frame_index: int, center_sample: int, text: str, level: str = "INFO"
    ) -> None:
        """One ``TextLog`` line in the events view at that frame (see :func:`.live.log_event`)."""
        live.log_event(
            self._out,
            self.paths,
            self.config.sample_rate_hz,
            frame_index,
            center_sample,
            text,
            level,
        )
