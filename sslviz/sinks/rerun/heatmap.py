"""Posterior-over-time heatmaps: one per pair (lag × frame) and the tracker's (azimuth × frame).

The posteriors are kept as uint8 columns (255 = the frame's peak) while the session runs; each
frame logs only a cursor line. :meth:`Heatmaps.finish` logs the whole heatmap as static image
tiles with the truth drawn over them; live sessions also log a rolling image every few frames.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np
import pyarrow as pa
import rerun as rr

from sslviz.engine.localization import wrap_deg
from sslviz.engine.result import FrameBatch
from sslviz.sinks.rerun.arrow import (
    LazyTime,
    RawColumn,
    row_columns,
    strips_column,
    time_columns,
)
from sslviz.sinks.rerun.paths import HeatmapPaths, Paths
from sslviz.sinks.rerun.sender import Sender
from sslviz.sinks.rerun.static import source_truth_color
from sslviz.sinks.rerun.style import C_CURSOR, C_HEAT_TRUTH, RGBA, track_color

HEATMAP_TILE_FRAMES = 4096  # image width limit per tile (GPU texture limits)
HEAT_MERGE_EVERY = 64  # pieces of posterior heatmap kept before the older ones are merged
TRACKER_HEATMAP_ASPECT = 4.0  # width/height of the drawn tracker heatmap (its own tab)


def heatmap_aspect(n_pairs: int) -> float:
    """Width/height of the drawn posterior heatmap, matched to its panel in the default layout."""
    return 3.0 if n_pairs <= 3 else 4.5


def to_u8(values: np.ndarray) -> np.ndarray:
    """``(F, P, D)`` non-negative values -> uint8, each (frame, P) row scaled to its peak."""
    peak = values.max(axis=2, keepdims=True)
    norm = values / np.where(peak > 0, peak, 1.0).astype(values.dtype, copy=False)
    # fmax/fmin also send NaN to 0 (a NaN pixel is drawn as "no probability"). In place:
    # fresh temporaries page-fault.
    norm *= 255.0
    np.fmax(norm, 0.0, out=norm)
    np.fmin(norm, 255.0, out=norm)
    return np.rint(norm, out=norm).astype(np.uint8)


def heat_pixels(image: np.ndarray) -> rr.DepthImage:
    """``(rows, frames)`` uint8 heatmap (255 = the frame's peak), coloured by the viewer.

    One byte a pixel, mapped through viridis on the GPU: a third of the bytes of an RGB image,
    and no colouring pass here. Hovering a pixel reads its value over 255, as "depth".
    """
    return rr.DepthImage(
        np.ascontiguousarray(image), meter=255.0, colormap="viridis", depth_range=[0.0, 255.0]
    )


_PIXELS = rr.DepthImage.descriptor_buffer()


@lru_cache(maxsize=32)  # live: a few image sizes while the window fills, then one
def _pixel_row_constants(height: int, width: int) -> tuple[list[RawColumn], pa.DataType]:
    """The one-row columns of :func:`heat_pixels` of a ``(height, width)`` image, its buffer
    left out (its format, meter, colour map and range are the same for every such image),
    and the buffer's Arrow type."""
    cols = row_columns(heat_pixels(np.zeros((height, width), dtype=np.uint8)))
    pixels = next(c for c in cols if c.component_descriptor() == _PIXELS).as_arrow_array()
    rest = [
        RawColumn(c.component_descriptor(), c.as_arrow_array())
        for c in cols
        if c.component_descriptor() != _PIXELS
    ]
    return rest, pixels.type.value_type


def heat_pixel_columns(image: np.ndarray) -> list[RawColumn]:
    """``row_columns(heat_pixels(image))``: one row of a ``(rows, frames)`` uint8 image.

    Only the pixel buffer is built per image: ``rr.DepthImage`` and its row columns cost
    ~1.6 ms an image here, logged on each heatmap every second of a live session.
    """
    h, w = image.shape
    rest, blob_type = _pixel_row_constants(h, w)
    flat = pa.array(np.ascontiguousarray(image, dtype=np.uint8).ravel())
    ends = pa.array(np.array([0, len(flat)], dtype=np.int32))
    blob = pa.ListArray.from_arrays(ends, flat, type=blob_type)
    one = pa.array(np.array([0, 1], dtype=np.int32))
    return [RawColumn(_PIXELS, pa.ListArray.from_arrays(one, blob)), *rest]


def cursor_style() -> rr.LineStrips2D:
    """The heatmaps' frame cursor: a thin white line over everything."""
    return rr.LineStrips2D.from_fields(
        colors=[C_CURSOR], radii=rr.Radius.ui_points(1.0), draw_order=40.0
    )


def azimuth_to_row(azimuth_deg: np.ndarray, n_rows: int) -> np.ndarray:
    """Tracker heatmap y of azimuths (row units, 0 = top = +180 deg); NaN where it wraps."""
    rows = (180.0 - wrap_deg(azimuth_deg)) / (360.0 / n_rows) + 0.5
    # A step across +-180 deg is no motion: break the line there, not across the image.
    jump = np.zeros(rows.shape, dtype=bool)
    jump[1:] = np.abs(np.diff(rows)) > n_rows / 2
    return np.where(jump, np.nan, rows)


def finite_runs(points: np.ndarray) -> list[np.ndarray]:
    """Split ``(N, 2)`` points into runs without NaN (each at least 2 points)."""
    ok = np.all(np.isfinite(points), axis=1).astype(np.int8)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok, [0]])))
    return [points[a:b] for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a >= 2]


class HeatStore:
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


class Heatmaps:
    """The pair heatmaps (and the tracker's, with ``tracker``) of one sink, below ``paths``.

    ``live_every`` (frames) also logs a rolling image of the last ``live_window`` frames that
    often. ``source_labels`` (two or more: a sidecar with several sources) draws each
    source's truth as its own labelled line, instead of the one truth line. ``tracks``
    (``--sources`` > 1) draws each track's azimuth over the tracker heatmap, in its colour.
    """

    def __init__(
        self,
        recording: Sender,
        paths: Paths,
        pair_labels: list[str],
        *,
        tracker: bool,
        live_every: int | None = None,
        live_window: int = 500,
        source_labels: Sequence[str] = (),
        tracks: bool = False,
    ) -> None:
        self.rec = recording
        self.paths = paths
        self.source_labels = list(source_labels) if len(source_labels) > 1 else []
        self.pair_maps = [paths.pair_heatmap(label) for label in pair_labels]
        self.tracker_map = paths.tracker_heatmap
        self.live_every = live_every
        self.live_window = int(live_window)
        self.aspect = heatmap_aspect(len(pair_labels))
        self._heat = HeatStore()  # (P, D, frames) uint8, rows from the largest lag down
        # (1, A, frames) uint8, rows from +180 deg down; only when the engine runs the tracker
        self._track_heat = HeatStore() if tracker else None
        self._lags: np.ndarray | None = None
        self._first_frame: int | None = None
        self._last_live_tile = 0
        # Per batch, per source (one without source_labels): (f, P, S) expected delays and
        # (f, S) truth azimuths, deg (NaN unknown).
        self._truth_delay: list[np.ndarray] = []
        self._truth_azimuth: list[np.ndarray] = []
        # Per batch (f, K) track ids and azimuths, deg: kept with ``tracks`` and the tracker.
        self._tracks: list[tuple[np.ndarray, np.ndarray]] | None = (
            [] if tracks and tracker else None
        )

    @property
    def has_tracker(self) -> bool:
        return self._track_heat is not None

    def log_cursor_styles(self) -> None:
        """The cursor's line style (static), on every plot."""
        for hm in self.pair_maps:
            self.rec.log(hm.cursor, cursor_style(), static=True)
        if self._track_heat is not None:
            self.rec.log(self.tracker_map.cursor, cursor_style(), static=True)

    def keep_tracker(self, batch: FrameBatch) -> None:
        """Keep the batch's tracker posterior as uint8 at once (before any buffering): the
        heatmap is all that is logged of it."""
        if self._track_heat is not None:
            track = np.asarray(batch.tracker_posterior, dtype=np.float32)[:, None, ::-1]
            self._track_heat.append(to_u8(track).transpose(1, 2, 0))  # (1, A, F)

    def log_batch(
        self,
        batch: FrameBatch,
        post: np.ndarray,
        times: list[LazyTime],
        ns_last: int,
        expected: np.ndarray | None,
        truth_az: np.ndarray | None,
    ) -> None:
        """Keep uint8 copies of the posteriors ``post`` (F, P, D) (and the truths they are drawn
        with: ``expected`` (F, P, S) samples, ``truth_az`` (F, S) deg, S sources or 1), log the
        per-frame cursors (and live tiles)."""
        if self._lags is None:
            self._lags = np.asarray(batch.lags_samples, dtype=np.float64)
        if self._first_frame is None:
            self._first_frame = int(batch.frame_index[0])
        n, n_pairs, d = post.shape
        n_sources = max(len(self.source_labels), 1)
        self._heat.append(to_u8(post)[:, :, ::-1].transpose(1, 2, 0))  # (P, D, F)
        self._truth_delay.append(
            expected if expected is not None else np.full((n, n_pairs, n_sources), np.nan)
        )
        maps = self.pair_maps[:n_pairs]
        self._log_cursor(batch, times, maps, d)
        if self._track_heat is not None:
            self._truth_azimuth.append(
                truth_az if truth_az is not None else np.full((n, n_sources), np.nan)
            )
            if self._tracks is not None:
                self._tracks.append((batch.track_id.copy(), batch.track_azimuth_deg.copy()))
            n_az = batch.azimuth_grid_deg.size
            self._log_cursor(batch, times, [self.tracker_map], n_az)
        every = self.live_every
        if every and self._heat.frames - self._last_live_tile >= every:
            self._last_live_tile = self._heat.frames
            times = time_columns(np.array([batch.frame_index[-1]]), np.array([ns_last]))
            self._log_live_tiles(self._heat, maps, self.aspect, times)
            if self._track_heat is not None:
                self._log_live_tiles(
                    self._track_heat, [self.tracker_map], TRACKER_HEATMAP_ASPECT, times
                )

    def finish(self) -> None:
        """The whole heatmaps as static image tiles, with their truth overlays."""
        if not self._heat.frames:
            return
        heat = self._heat.whole()
        truth = np.concatenate(self._truth_delay, axis=0)  # (F, P, S)
        for p in range(heat.shape[0]):
            rows = self._lag_to_row(truth[:, p])  # (F, S)
            self._log_static_tiles(self.pair_maps[p], heat[p], self.aspect)
            self._log_truths(self.pair_maps[p], rows)
        if self._track_heat is not None and self._track_heat.frames:
            track = self._track_heat.whole()[0]
            truth_az = np.concatenate(self._truth_azimuth)  # (F, S)
            rows = np.stack(
                [azimuth_to_row(truth_az[:, k], track.shape[0]) for k in range(truth_az.shape[1])],
                axis=1,
            )
            self._log_static_tiles(self.tracker_map, track, TRACKER_HEATMAP_ASPECT)
            self._log_truths(self.tracker_map, rows)
            self._log_track_lines(track.shape[0])

    def _log_track_lines(self, n_rows: int) -> None:
        """Each track's azimuth as a line in its colour over the tracker heatmap (``n_rows``
        azimuths), labelled ``track N``."""
        if not self._tracks:
            return
        ids = np.concatenate([i for i, _ in self._tracks], axis=0)  # (F, K)
        az = np.concatenate([a for _, a in self._tracks], axis=0)
        for tid in np.unique(ids[ids >= 0]).tolist():
            mine = ids == tid
            # NaN where the track is absent (an id holds at most one slot a frame).
            track_az = np.where(mine.any(axis=1), np.where(mine, az, 0.0).sum(axis=1), np.nan)
            self._log_line(
                self.paths.tracker_track(tid),
                azimuth_to_row(track_az, n_rows),
                track_color(tid),
                f"track {tid}",
                width=1.2,
            )

    def _lag_to_row(self, lag: np.ndarray) -> np.ndarray:
        """Heatmap y coordinate (row units, 0 = top = largest lag) of delays in samples."""
        assert self._lags is not None
        lags = self._lags
        step = float(lags[1] - lags[0]) if lags.size > 1 else 1.0
        return (lags[-1] - lag) / step + 0.5

    def _log_cursor(
        self,
        batch: FrameBatch,
        times: list[LazyTime],
        maps: list[HeatmapPaths],
        n_rows: int,
    ) -> None:
        """A vertical line at each frame's column of the heatmaps ``maps``."""
        assert self._first_frame is not None
        x = (np.asarray(batch.frame_index, dtype=np.float64) - self._first_frame) + 0.5
        cursor = np.zeros((x.size, 2, 2), dtype=np.float32)
        cursor[:, :, 0] = x[:, None]
        cursor[:, 1, 1] = n_rows
        col = strips_column(cursor)
        for hm in maps:
            self.rec.send_columns(hm.cursor, times, [col])

    def _log_live_tiles(
        self,
        store: HeatStore,
        maps: list[HeatmapPaths],
        aspect: float,
        times: list[LazyTime],
    ) -> None:
        """Rolling image of the last ``live_window`` frames of ``store``, one per heatmap."""
        heat = store.recent(self.live_window)
        w = heat.shape[2]
        x0 = store.frames - w
        ky = max(self.live_window, 1) / (aspect * heat.shape[1])
        for hm, image in zip(maps, heat, strict=True):
            self.rec.log(hm.plot, rr.Transform3D(scale=[1.0, ky, 1.0]), static=True)
            self.rec.send_columns(
                hm.live_image,
                times,
                row_columns(rr.Transform3D(translation=[float(x0), 0.0, 0.0])),
            )
            self.rec.send_columns(hm.live_pixels, times, heat_pixel_columns(image))

    def _log_truths(self, hm: HeatmapPaths, truth_rows: np.ndarray) -> None:
        """The truth line of ``hm`` (``truth_rows`` (F, 1)), or one labelled line per source
        (``truth_rows`` (F, S), with ``source_labels``)."""
        if not self.source_labels:
            self._log_line(hm.truth, truth_rows[:, 0], C_HEAT_TRUTH)
            return
        for k, label in enumerate(self.source_labels):
            color = source_truth_color(k)
            self._log_line(
                hm.source_truth(k), truth_rows[:, k], (*color[:3], C_HEAT_TRUTH[3]), label
            )

    def _log_line(
        self,
        entity: str,
        rows: np.ndarray,
        color: RGBA,
        label: str | None = None,
        width: float = 0.7,
    ) -> None:
        """``(F,)`` heatmap rows (NaN: no line there) as a static line over the image."""
        if not np.isfinite(rows).any():
            return
        strips = finite_runs(np.stack([np.arange(rows.size) + 0.5, rows], axis=1))
        if strips:
            self.rec.log(
                entity,
                rr.LineStrips2D(
                    strips,
                    colors=[color],
                    radii=rr.Radius.ui_points(width),
                    draw_order=30.0,
                    labels=None if label is None else [label],
                    show_labels=None if label is None else True,
                ),
                static=True,
            )

    def _log_static_tiles(self, hm: HeatmapPaths, image: np.ndarray, aspect: float) -> None:
        """``(rows, frames)`` uint8 as static image tiles of ``hm``."""
        d, n = image.shape
        scale = rr.Transform3D(scale=[1.0, max(n, 1) / (aspect * d), 1.0])
        self.rec.log(hm.plot, scale, static=True)
        if self.live_every:
            self.rec.log(hm.live_image, rr.Clear(recursive=True), static=True)
        for i, x0 in enumerate(range(0, n, HEATMAP_TILE_FRAMES)):
            tile = image[:, x0 : x0 + HEATMAP_TILE_FRAMES]
            self.rec.log(
                hm.image(i), rr.Transform3D(translation=[float(x0), 0.0, 0.0]), static=True
            )
            self.rec.log(hm.pixels(i), heat_pixels(tile), static=True)
