"""Rerun sink: write synthetic batches to .rrd files and read them back (rerun-sdk 0.41)."""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import io
import itertools
import re
import typing
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from sslviz.engine import result as res
from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.localization import wrap_deg
from sslviz.engine.result import FrameBatch
from sslviz.errors import SslvizError
from sslviz.files.engine_table import engine_toml
from sslviz.sinks.rerun.arrow import sample_to_ns
from sslviz.sinks.rerun.blueprint import default_blueprint
from sslviz.sinks.rerun.options import RerunOptions, add_rerun_args, has_display
from sslviz.sinks.rerun.paths import HeatmapPaths, Paths
from sslviz.sinks.rerun.session import make_recording, open_recording, open_session
from sslviz.sinks.rerun.sink import RerunSink, SourceTruth


def triangle_geometry(side_m: float = 0.2) -> ArrayGeometry:
    """3 mics on an equilateral triangle in the xy plane."""
    r = side_m / np.sqrt(3.0)
    ang = np.deg2rad([0.0, 120.0, 240.0])
    pos = np.stack([r * np.cos(ang), r * np.sin(ang), np.zeros(3)], axis=1)
    return ArrayGeometry(pos, name="triangle-test")


def square_geometry(side_m: float = 0.1) -> ArrayGeometry:
    """4 mics on a square (6 pairs)."""
    h = side_m / 2
    pos = np.array([[h, h, 0.0], [-h, h, 0.0], [-h, -h, 0.0], [h, -h, 0.0]])
    return ArrayGeometry(pos, name="square-test")


def default_truth(t: np.ndarray) -> np.ndarray:
    """A source sweeping around the array, degrees."""
    return wrap_deg(60.0 * t + 30.0)


def make_batch(
    geometry: ArrayGeometry,
    config: EngineConfig,
    n_frames: int,
    *,
    start_frame: int = 0,
    truth: Callable[[np.ndarray], np.ndarray] = default_truth,
    bad_every: int = 40,
    seed: int = 0,
) -> FrameBatch:
    """A plausible synthetic FrameBatch: Gaussian posteriors around the true delays.

    Every ``bad_every``-th frame pair 0's posterior peak jumps 4 lags, the post-filter rejects
    (closure, pair 0 blamed), and the azimuth estimate is 40 deg off.
    """
    rng = np.random.default_rng(seed)
    fs, c = config.sample_rate_hz, config.speed_of_sound_m_s
    step = config.lag_step_samples
    lag_max = geometry.max_lag_samples(fs, c, config.lag_margin_samples)
    lags = np.arange(-lag_max, lag_max + step / 2, step)
    frame_index = start_frame + np.arange(n_frames, dtype=np.int64)
    center = frame_index * config.hop_samples + config.frame_samples // 2
    t = center / fs
    az_true = truth(t)
    expected = geometry.delay_grid_samples(az_true, fs, c, config.source_distance_m)
    bad = (frame_index % bad_every) == bad_every - 1
    peak = expected.copy()
    peak[bad, 0] += 4.0
    d = lags[None, None, :] - peak[:, :, None]
    post = np.exp(-0.5 * (d / 0.8) ** 2) + 1e-4
    post /= post.sum(axis=2, keepdims=True)
    prior = np.exp(-0.5 * ((d + 0.3) / 1.5) ** 2) + 1e-4
    prior /= prior.sum(axis=2, keepdims=True)
    like = np.exp(-0.5 * (d / 1.2) ** 2) + 1e-3
    like /= like.sum(axis=2, keepdims=True)
    xcorr = np.cos(np.pi * d / (2 * lag_max)) * np.exp(-0.5 * (d / 3.0) ** 2)
    xcorr += 0.05 * rng.standard_normal(xcorr.shape)
    xcorr = np.clip(xcorr, -1, 1)
    post_arg = lags[post.argmax(axis=2)]
    xc_arg = lags[xcorr.argmax(axis=2)]
    sel = post_arg.copy()
    sel[bad] = np.roll(post_arg, 1, axis=0)[bad]  # held previous set
    reason = np.full(n_frames, res.PostFilterReason.ACCEPTED, dtype=np.uint8)
    reason[bad] = res.PostFilterReason.REJECT_CLOSURE
    pair_rejected = np.zeros((n_frames, geometry.n_pairs), dtype=bool)
    pair_rejected[bad, 0] = True
    az_grid = np.arange(-180.0, 180.0, config.azimuth_step_deg)
    az_est = wrap_deg(az_true + rng.normal(0, 2.0, n_frames))
    az_est[bad] = wrap_deg(az_est[bad] + 40.0)
    inactive = (frame_index % 97) == 0
    reason[inactive] = res.PostFilterReason.HELD_INACTIVE
    az_est[inactive] = np.nan
    dd = np.deg2rad(az_grid[None, :] - np.nan_to_num(az_est)[:, None])
    loc = np.exp(4.0 * (np.cos(dd) - 1.0))
    loc /= loc.max(axis=1, keepdims=True)
    conf = np.where(inactive, 0.0, rng.uniform(0.4, 1.0, n_frames))
    return FrameBatch(
        frame_index=frame_index,
        center_sample=center.astype(np.int64),
        center_time_s=t,
        lags_samples=lags,
        xcorr=xcorr,
        likelihood=like,
        prior=prior,
        posterior=post,
        xcorr_argmax_samples=xc_arg,
        posterior_argmax_samples=post_arg,
        posterior_std_samples=np.full((n_frames, geometry.n_pairs), 0.8),
        selected_delay_samples=sel,
        accepted=reason == res.PostFilterReason.ACCEPTED,
        reason=reason,
        pair_rejected=pair_rejected,
        closure_residual_samples=np.where(bad, 3.0, 0.2),
        grid_residual_samples=np.full(n_frames, 0.3),
        active=~inactive,
        level_db=np.full(n_frames, -30.0),
        azimuth_grid_deg=az_grid,
        localization_likelihood=loc,
        tracker_posterior=loc / loc.sum(axis=1, keepdims=True),
        azimuth_deg=az_est,
        confidence=conf,
    )


# ----------------------------------------------------------------------------------------------
# Reading an .rrd back


def read_rrd(path: Path) -> dict[str, list[pa.RecordBatch]]:
    """Entity path -> record batches of its chunks (recording store only)."""
    out: dict[str, list[pa.RecordBatch]] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        out.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    return out


def temporal_rows(
    store: dict[str, list[pa.RecordBatch]], path: str, component: str
) -> tuple[np.ndarray, np.ndarray, list]:
    """(frame, audio_time ns, values) of ``component`` on ``path``, sorted by frame."""
    frames, ns, values = [], [], []
    for rb in store[path]:
        if component not in rb.schema.names or "frame" not in rb.schema.names:
            continue
        assert rb.schema.field("audio_time").type == pa.duration("ns")
        frames.append(rb.column("frame").to_numpy())
        ns.append(rb.column("audio_time").cast(pa.int64()).to_numpy())
        values.extend(rb.column(component).to_pylist())
    f = np.concatenate(frames)
    order = np.argsort(f, kind="stable")
    return f[order], np.concatenate(ns)[order], [values[i] for i in order]


def static_value(store: dict[str, list[pa.RecordBatch]], path: str, component: str) -> list:
    for rb in store[path]:
        names = rb.schema.names
        if component in names and "frame" not in names and "audio_time" not in names:
            return rb.column(component).to_pylist()[-1]
    raise AssertionError(f"no static {component} on {path}")


def blueprint_view_names(path: Path) -> list[str]:
    """Display names of the views in the blueprint stored in ``path``."""
    reader = RrdReader(path)
    names: list[str] = []
    for chunk in reader.stream(store=reader.blueprints()[0]).to_chunks():
        rb = chunk.to_record_batch()
        if "ViewBlueprint:display_name" in rb.schema.names:
            names += [n[0] for n in rb.column("ViewBlueprint:display_name").to_pylist() if n]
    return names


def write_rrd(
    path: Path,
    geometry: ArrayGeometry,
    config: EngineConfig,
    batches: list[FrameBatch],
    *,
    prefix: str = "",
    truth: Callable[[np.ndarray], np.ndarray] | None = default_truth,
    audio: bool = True,
    **sink_kwargs,
) -> RerunSink:
    rec = make_recording()
    rec.save(path, default_blueprint=default_blueprint(geometry, with_truth=truth is not None))
    sink = RerunSink(
        rec,
        geometry,
        config,
        prefix=prefix,
        truth=truth,
        source_path="synthetic.wav",
        **sink_kwargs,
    )
    sink.log_static()
    if audio:
        n = int(batches[-1].center_sample[-1]) + config.frame_samples
        sink.log_audio(0.1 * np.sin(np.arange(n) * 0.05), config.sample_rate_hz)
    for b in batches:
        sink.write(b)  # the pipeline's Sink protocol
    sink.close()
    rec.flush()
    rec.disconnect()
    return sink


# ----------------------------------------------------------------------------------------------
# Tests


def test_sample_to_ns_is_exact() -> None:
    s = np.array([0, 1, 256, 16_000, 10**9], dtype=np.int64)
    assert np.array_equal(sample_to_ns(s, 16_000), s * 62_500)
    assert sample_to_ns(np.array([48_000]), 48_000)[0] == 1_000_000_000
    assert sample_to_ns(np.array([1]), 48_000)[0] == 20_833  # rounded, no float drift
    assert sample_to_ns(np.array([44_100 * 3600]), 44_100)[0] == 3600 * 10**9


@pytest.fixture(scope="module")
def three_mic_rrd(tmp_path_factory: pytest.TempPathFactory):
    path = tmp_path_factory.mktemp("rrd") / "three.rrd"
    geometry, config = triangle_geometry(), EngineConfig.best()
    full = make_batch(geometry, config, 250)
    # Logged in three live-style batches: the sink must carry state across batches.
    parts = [_slice(full, 0, 40), _slice(full, 40, 41), _slice(full, 41, 250)]
    sink = write_rrd(path, geometry, config, parts)
    return path, geometry, config, full, sink


def test_roundtrip_values_and_timelines(three_mic_rrd) -> None:
    path, geometry, config, batch, _ = three_mic_rrd
    store = read_rrd(path)
    for p, label in enumerate(geometry.pair_labels):
        frames, ns, sel = temporal_rows(
            store, f"/pairs/{label}/delay/selected", "Measurements:values"
        )
        assert np.array_equal(frames, batch.frame_index)
        assert np.array_equal(ns, batch.center_sample * 62_500)  # exact ns at 16 kHz
        for k in (0, 39, 40, 41, 123, 249):
            assert sel[k] == [batch.selected_delay_samples[k, p]]
        _, _, var = temporal_rows(store, f"/pairs/{label}/delay/selected", "Measurements:variances")
        assert var[5] == [pytest.approx(batch.posterior_std_samples[5, p] ** 2)]
        frames, _, post = temporal_rows(
            store, f"/pairs/{label}/curves/posterior", "BarChart:values"
        )
        assert np.array_equal(frames, batch.frame_index)
        for k in (0, 40, 200):
            row = post[k][0]
            assert row["shape"] == [batch.lags_samples.size]
            assert np.array_equal(
                np.asarray(row["buffer"], np.float32), batch.posterior[k, p].astype(np.float32)
            )
        _, _, prior = temporal_rows(store, f"/pairs/{label}/curves/prior", "BarChart:values")
        assert np.array_equal(
            np.asarray(prior[77][0]["buffer"], np.float32), batch.prior[77, p].astype(np.float32)
        )
        abscissa = static_value(store, f"/pairs/{label}/curves/posterior", "BarChart:abscissa")
        assert np.allclose(abscissa[0]["buffer"], batch.lags_samples)
        _, _, xa = temporal_rows(store, f"/pairs/{label}/delay/xcorr_argmax", "Scalars:scalars")
        assert xa[123] == [batch.xcorr_argmax_samples[123, p]]
    # Timelines: only the sample clock and the frame counter, no wall clock.
    timelines = set()
    for chunk in RrdReader(path).stream().to_chunks():
        timelines |= set(chunk.timeline_names)
    assert timelines == {"audio_time", "frame"}


def test_static_info_audio_and_blueprint(three_mic_rrd) -> None:
    path, geometry, config, _, _ = three_mic_rrd
    store = read_rrd(path)
    text = static_value(store, "/info/config", "TextDocument:text")[0]
    assert engine_toml(config) in text
    info = static_value(store, "/info/recording", "TextDocument:text")[0]
    assert "synthetic.wav" in info and "0-1" in info
    labels = static_value(store, "/polar/top/mics", "Points2D:labels")
    assert labels == ["mic 0", "mic 1", "mic 2"]
    assert "/polar/top/forward" in store and "/array3d/mics" in store
    # Audio asset at the first sample time.
    rbs = [rb for rb in store["/audio"] if "AssetAudio:blob" in rb.schema.names]
    assert rbs and rbs[0].column("audio_time").cast(pa.int64()).to_pylist() == [0]
    assert rbs[0].column("AssetAudio:media_type").to_pylist() == [["audio/wav"]]
    blob = bytes(rbs[0].column("AssetAudio:blob").to_pylist()[0][0])
    assert blob[:4] == b"RIFF"
    # The blueprint travels in the same file, as its own store.
    reader = RrdReader(path)
    blueprints = reader.blueprints()
    assert len(blueprints) == 1
    view_names = blueprint_view_names(path)
    for label in geometry.pair_labels:
        assert f"{label}: delay (samples)" in view_names
        assert f"{label}: post-filter" in view_names
    assert any(name.startswith("L(θ)") for name in view_names)
    assert "audio" in view_names and "mislocalizations" in view_names


def test_decisions_and_mislocalization_events(three_mic_rrd) -> None:
    path, geometry, _, batch, sink = three_mic_rrd
    store = read_rrd(path)
    frames, _, states = temporal_rows(store, "/pairs/0-1/decision", "StateChange:state")
    # Only changes are logged; bad frames (every 40th) are rejected with pair 0-1 blamed.
    bad = np.flatnonzero(batch.frame_index % 40 == 39)
    for k in bad:
        i = int(np.flatnonzero(frames == k)[0])
        assert states[i] == ["rejected:closure"]
    assert len(frames) < len(batch) / 4
    _, _, s02 = temporal_rows(store, "/pairs/0-2/decision", "StateChange:state")
    assert ["held:closure"] in s02 and ["accepted"] in s02 and ["held:inactive"] in s02
    # Mislocalizations: every frame with |error| > 15 deg, WARN, naming the stage.
    err = wrap_deg(batch.azimuth_deg - default_truth(batch.center_time_s))
    expected = np.flatnonzero(np.isfinite(err) & (np.abs(err) > 15.0))
    frames, _, texts = temporal_rows(store, "/events", "TextLog:text")
    _, _, levels = temporal_rows(store, "/events", "TextLog:level")
    assert np.array_equal(frames, batch.frame_index[expected])
    assert all(level == ["WARN"] for level in levels)
    first = texts[0][0]
    assert "pair 0-1 xcorr peak" in first and "posterior peak jumped" in first
    assert "post-filter rejected (closure, blamed 0-1); held previous set" in first
    # Best mode: this frame's L(theta) points where the estimate does, and the tracker followed.
    assert "this frame's L(θ) peaks at" in first and "the tracker followed" in first
    assert "[xcorr → bayes → L(θ) → tracker]" in first
    marks, _, _ = temporal_rows(store, "/azimuth/mislocalized", "Scalars:scalars")
    assert np.array_equal(marks, frames)


def test_mislocalization_texts_name_the_tracker_or_the_localizer(tmp_path: Path) -> None:
    geometry = triangle_geometry()
    batch = make_batch(geometry, EngineConfig.best(), 120)
    # Paper mode: the held set was right, so eq. 7's L(theta) peak is to blame.
    write_rrd(tmp_path / "paper.rrd", geometry, EngineConfig.paper(), [batch])
    _, _, texts = temporal_rows(read_rrd(tmp_path / "paper.rrd"), "/events", "TextLog:text")
    assert "[xcorr → bayes → localization]" in texts[0][0]
    # Best mode, L(theta) peaked at the truth while the estimate is off: the tracker held on.
    truth = default_truth(batch.center_time_s)
    grid = batch.azimuth_grid_deg
    near_truth = np.exp(4.0 * (np.cos(np.deg2rad(grid[None, :] - truth[:, None])) - 1.0))
    held = dataclasses.replace(batch, localization_likelihood=near_truth)
    write_rrd(tmp_path / "best.rrd", geometry, EngineConfig.best(), [held])
    _, _, texts = temporal_rows(read_rrd(tmp_path / "best.rrd"), "/events", "TextLog:text")
    first = texts[0][0]
    assert "near the truth, but the tracker holds" in first
    assert first.split("[")[1].startswith("xcorr → bayes → tracker]")


def test_heatmap_static_image_and_cursor(three_mic_rrd) -> None:
    path, geometry, _, batch, _ = three_mic_rrd
    store = read_rrd(path)
    for label in geometry.pair_labels:
        base = f"/pairs/{label}/heatmap/plot"
        fmt = static_value(store, f"{base}/image/0/pixels", "DepthImage:format")[0]
        assert fmt["width"] == len(batch) and fmt["height"] == batch.lags_samples.size
        frames, _, cursor = temporal_rows(store, f"{base}/cursor", "LineStrips2D:strips")
        assert np.array_equal(frames, batch.frame_index)
        assert cursor[10][0][0][0] == pytest.approx(10.5)
        assert "/pairs/0-1/heatmap/plot/truth" in store


def test_tracker_heatmap_shows_the_tracker_posterior(three_mic_rrd, tmp_path: Path) -> None:
    path, geometry, _, batch, _ = three_mic_rrd
    store = read_rrd(path)
    base = "/tracker/heatmap/plot"
    fmt = static_value(store, f"{base}/image/0/pixels", "DepthImage:format")[0]
    n_az = batch.azimuth_grid_deg.size
    assert fmt["width"] == len(batch) and fmt["height"] == n_az
    # One byte a pixel, coloured by the viewer (viridis over 0..255).
    assert static_value(store, f"{base}/image/0/pixels", "DepthImage:colormap") == [
        rr.components.Colormap.Viridis.value
    ]
    brightness = np.frombuffer(
        bytes(static_value(store, f"{base}/image/0/pixels", "DepthImage:buffer")[0]), np.uint8
    ).reshape(n_az, len(batch))
    # Row 0 is the last azimuth of the grid: each frame's posterior peak, counted from the top,
    # is its brightest pixel (a tie with a neighbour is fine).
    peak_row = n_az - 1 - batch.tracker_posterior.argmax(axis=1)
    assert np.array_equal(brightness[peak_row, np.arange(len(batch))], brightness.max(axis=0))
    assert np.all(brightness.min(axis=0) < brightness.max(axis=0))
    frames, _, _ = temporal_rows(store, f"{base}/cursor", "LineStrips2D:strips")
    assert np.array_equal(frames, batch.frame_index)
    assert f"{base}/truth" in store
    # Paper mode has no tracker: nothing is logged for it.
    paper = tmp_path / "paper.rrd"
    write_rrd(paper, geometry, EngineConfig.paper(), [batch])
    assert not [k for k in read_rrd(paper) if k.startswith("/tracker")]


def test_polar_and_azimuth(three_mic_rrd) -> None:
    path, _, _, batch, _ = three_mic_rrd
    store = read_rrd(path)
    frames, _, strips = temporal_rows(store, "/polar/top/likelihood", "LineStrips2D:strips")
    assert len(frames) == len(batch)
    assert len(strips[0][0]) == batch.azimuth_grid_deg.size + 1  # closed curve
    assert strips[0][0][0] == pytest.approx(strips[0][0][-1])
    has = np.isfinite(batch.azimuth_deg)
    frames, _, az = temporal_rows(store, "/azimuth/estimate", "Scalars:scalars")
    assert np.array_equal(frames, batch.frame_index[has])
    assert az[3] == [pytest.approx(batch.azimuth_deg[has][3])]
    frames, _, arrows = temporal_rows(store, "/polar/top/estimate", "Arrows2D:vectors")
    assert len(frames) == len(batch)
    assert [len(a) for a in arrows] == list(has.astype(int))  # no arrow without an estimate


def test_six_pairs_all_present(tmp_path: Path) -> None:
    geometry, config = square_geometry(), EngineConfig.paper()
    assert geometry.n_pairs == 6
    path = tmp_path / "six.rrd"
    batch = make_batch(geometry, config, 80)
    write_rrd(path, geometry, config, [batch])
    store = read_rrd(path)
    for label in ["0-1", "0-2", "0-3", "1-2", "1-3", "2-3"]:
        for rel in (
            "curves/xcorr",
            "curves/prior",
            "curves/posterior",
            "delay/selected",
            "delay/xcorr_argmax",
            "decision",
            "heatmap/plot/cursor",
            "heatmap/plot/image/0/pixels",
        ):
            assert f"/pairs/{label}/{rel}" in store, (label, rel)
    frames, _, sel = temporal_rows(store, "/pairs/2-3/delay/selected", "Measurements:values")
    assert sel[42] == [batch.selected_delay_samples[42, 5]]
    bp = default_blueprint(geometry, with_truth=True)
    assert isinstance(bp, rrb.Blueprint)


def test_stage_variants_side_by_side(tmp_path: Path) -> None:
    """As ``sslviz replay --compare-stages``: the main run at the root, variants below stages/."""
    geometry, base = triangle_geometry(), EngineConfig.best()
    variants = ["stages/xcorr", "stages/bayes", "stages/full"]
    path = tmp_path / "stages.rrd"
    rec = make_recording()
    rec.save(path, default_blueprint=default_blueprint(geometry, True, variants))
    for i, prefix in enumerate(["", *variants]):
        config = base.with_stages(prefix.split("/")[-1]) if prefix else base
        sink = RerunSink(rec, geometry, config, prefix=prefix, truth=default_truth)
        sink.log_static()
        sink.write(make_batch(geometry, config, 60, seed=i))
        sink.close()
    rec.flush()
    rec.disconnect()
    store = read_rrd(path)
    for name in ["xcorr", "bayes", "full"]:
        assert f"/stages/{name}/azimuth/estimate" in store
        assert f"/stages/{name}/pairs/0-2/curves/posterior" in store
        text = static_value(store, f"/stages/{name}/info/config", "TextDocument:text")[0]
        assert engine_toml(base.with_stages(name)) in text
    names = static_value(store, "/stages/bayes/azimuth/estimate", "SeriesPoints:names")
    assert names == ["estimate [stages/bayes]"]
    assert "/pairs/0-1/curves/posterior" in store and "/azimuth/estimate" in store
    view_names = blueprint_view_names(path)
    for v in variants:
        assert f"{v}: azimuth (deg) vs truth" in view_names
    assert "azimuth error (deg), all variants" in view_names
    assert "0-1: delay (samples)" in view_names


def test_log_audio_of_one_channel(tmp_path: Path) -> None:
    import soundfile as sf

    from sslviz.sources.wav import open_wav, read_int16

    wav = tmp_path / "three.wav"
    x = np.zeros((4800, 3))
    x[:, 1] = 0.5 * np.sin(np.arange(4800) * 0.1)
    sf.write(wav, x, 48_000, subtype="PCM_16")
    geometry, config = triangle_geometry(), EngineConfig.best()
    path = tmp_path / "audio.rrd"
    rec = make_recording()
    rec.save(path)
    info = open_wav(wav)
    sink = RerunSink(rec, geometry, config)
    with pytest.raises(SslvizError, match="one channel"):
        sink.log_audio(read_int16(info), info.sample_rate_hz)
    sink.log_audio(read_int16(info, 1), info.sample_rate_hz)
    rec.flush()
    rec.disconnect()
    rb = [r for r in read_rrd(path)["/audio"] if "AssetAudio:blob" in r.schema.names][0]
    blob = bytes(rb.column("AssetAudio:blob").to_pylist()[0][0])
    data, rate = sf.read(io.BytesIO(blob), always_2d=True, dtype="int16")
    assert rate == 48_000 and data.shape == (4800, 1)
    assert np.array_equal(data, read_int16(info, 1))  # the file's samples, bit for bit


def test_live_series_at_the_paths_paths_names(tmp_path: Path) -> None:
    geometry, config = triangle_geometry(), EngineConfig.best()
    path = tmp_path / "live_series.rrd"
    rec = make_recording()
    rec.save(path)
    sink = RerunSink(rec, geometry, config, prefix="x")
    frames = np.array([10, 11, 12])
    centers = frames * config.hop_samples + config.frame_samples // 2
    sink.log_live(
        frames,
        centers,
        np.array([5.0, 6.0, 7.5]),
        overflows=2,
        dropped_blocks=1,
        level_dbfs=np.array([-20.0, -120.0]),
    )
    sink.log_event(12, int(centers[-1]), "t≈0.2s: 1 input overflow(s)", level="WARN")
    rec.flush()
    rec.disconnect()
    store = read_rrd(path)
    paths = Paths("x")
    f, ns, lat = temporal_rows(store, paths.live_latency_ms, "Scalars:scalars")
    assert list(f) == [10, 11, 12] and lat == [[5.0], [6.0], [7.5]]
    assert np.array_equal(ns, centers * 62_500)
    for name, value in ((paths.live_overflows, 2.0), (paths.live_dropped_blocks, 1.0)):
        f, _, v = temporal_rows(store, name, "Scalars:scalars")
        assert list(f) == [12] and v == [[value]]
    for ch, value in enumerate([-20.0, -120.0]):
        f, _, v = temporal_rows(store, paths.live_level_dbfs_channel(ch), "Scalars:scalars")
        assert list(f) == [12] and v == [[value]]
    assert paths.live_level_dbfs_channel(1) == "/x/live/level_dbfs/ch1"
    f, _, text = temporal_rows(store, paths.events, "TextLog:text")
    assert list(f) == [12] and text == [["t≈0.2s: 1 input overflow(s)"]]
    assert temporal_rows(store, "/x/events", "TextLog:level")[2] == [["WARN"]]


def test_live_heatmap_tiles(tmp_path: Path) -> None:
    geometry, config = triangle_geometry(), EngineConfig.best()
    full = make_batch(geometry, config, 120)
    parts = [_slice(full, k, k + 8) for k in range(0, 120, 8)]
    path = tmp_path / "live.rrd"
    write_rrd(path, geometry, config, parts, live_heatmap_every=32, live_heatmap_window=50)
    store = read_rrd(path)
    frames, _, fmts = temporal_rows(
        store, "/pairs/0-1/heatmap/plot/image/live/pixels", "DepthImage:format"
    )
    assert list(frames) == [31, 63, 95]
    assert [f[0]["width"] for f in fmts] == [32, 50, 50]
    # The tracker heatmap rolls with them.
    frames, _, fmts = temporal_rows(
        store, "/tracker/heatmap/plot/image/live/pixels", "DepthImage:format"
    )
    assert list(frames) == [31, 63, 95]
    assert [(f[0]["width"], f[0]["height"]) for f in fmts] == [(32, 360), (50, 360), (50, 360)]
    # The same frames as one batch give the same per-frame data.
    _, _, sel = temporal_rows(store, "/pairs/1-2/delay/selected", "Measurements:values")
    assert [s[0] for s in sel] == list(full.selected_delay_samples[:, 2])


def test_buffered_batches_equal_unbuffered(tmp_path: Path) -> None:
    geometry, config = triangle_geometry(), EngineConfig.best()
    full = make_batch(geometry, config, 130)
    parts = [_slice(full, k, k + 7) for k in range(0, 130, 7)]
    path = tmp_path / "buffered.rrd"
    write_rrd(path, geometry, config, parts, buffer_frames=50)
    store = read_rrd(path)
    frames, _, sel = temporal_rows(store, "/pairs/0-2/delay/selected", "Measurements:values")
    assert np.array_equal(frames, full.frame_index)
    assert [s[0] for s in sel] == list(full.selected_delay_samples[:, 1])
    chunks = [rb for rb in store["/pairs/0-2/curves/posterior"] if "frame" in rb.schema.names]
    assert len(chunks) <= 3  # 50 + 50 + the rest at close()
    frames, _, _ = temporal_rows(store, "/events", "TextLog:text")
    err = wrap_deg(full.azimuth_deg - default_truth(full.center_time_s))
    assert len(frames) == int(np.sum(np.abs(err) > 15.0))


def test_no_truth(tmp_path: Path) -> None:
    geometry, config = triangle_geometry(), EngineConfig.best()
    path = tmp_path / "notruth.rrd"
    write_rrd(path, geometry, config, [make_batch(geometry, config, 30)], truth=None, audio=False)
    store = read_rrd(path)
    assert "/azimuth/estimate" in store
    assert "/azimuth/truth" not in store and "/events" not in store


def test_open_recording(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert not has_display()
    with pytest.raises(SslvizError, match="no display; use --save"):
        open_recording(RerunOptions())
    rec = open_recording(RerunOptions(headless=True))
    assert not rec.is_enabled()
    out = tmp_path / "cli.rrd"
    geometry = triangle_geometry()
    rec = open_recording(RerunOptions(save=out), default_blueprint(geometry))
    sink = RerunSink(rec, geometry, EngineConfig.best())
    sink.write(make_batch(geometry, EngineConfig.best(), 10))
    sink.close()
    rec.flush()
    rec.disconnect()
    assert "/pairs/0-1/curves/posterior" in read_rrd(out)
    assert len(RrdReader(out).blueprints()) == 1
    monkeypatch.setenv("DISPLAY", ":99")
    assert has_display()


def test_open_session_logs_statics_and_the_live_tab(tmp_path: Path) -> None:
    geometry, config = triangle_geometry(), EngineConfig.best()
    out = tmp_path / "session.rrd"
    rec, sink = open_session(
        RerunOptions(save=out),
        geometry,
        config,
        recording_name="session",
        source_path="in.wav",
        truth=default_truth,
        live=True,
        live_heatmap_every=16,
    )
    sink.write(make_batch(geometry, config, 40))
    sink.close()
    rec.flush()
    rec.disconnect()
    with pytest.warns(Warning, match="no footer"):  # live: no RRD footer kept in memory
        store = read_rrd(out)
        names = blueprint_view_names(out)
    assert "in.wav" in static_value(store, "/info/recording", "TextDocument:text")[0]
    assert "/pairs/0-1/heatmap/plot/image/live/pixels" in store
    assert "latency (ms): block arrival -> sinks, per frame" in names
    assert "tracker posterior over time" in " ".join(names)


def test_rerun_options() -> None:
    assert not RerunOptions().any_flag
    for kw in ({"save": Path("a.rrd")}, {"connect": True}, {"url": "rerun+http://x"},
               {"serve": True}, {"headless": True}, {"stdout": True}):  # fmt: skip
        assert RerunOptions(**kw).any_flag, kw  # type: ignore[arg-type]
    with pytest.raises(dataclasses.FrozenInstanceError):
        RerunOptions().save = Path("b.rrd")  # type: ignore[misc]


def test_options_module_does_not_load_rerun() -> None:
    import subprocess
    import sys

    code = (
        "import sys, argparse\n"
        "from sslviz.sinks.rerun.options import RerunOptions, add_rerun_args\n"
        "import sslviz.sinks.rerun\n"
        "add_rerun_args(argparse.ArgumentParser())\n"
        "add_rerun_args(argparse.ArgumentParser().add_argument_group('g'))\n"
        "assert 'rerun' not in sys.modules, 'the options module imported rerun'\n"
        "from sslviz.sinks.rerun.sink import RerunSink\n"
        "assert 'rerun' in sys.modules\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def with_two_tracks(batch: FrameBatch) -> FrameBatch:
    """``batch`` with two track slots: id 0 on the estimate, id 1 from mid-batch on."""
    n = len(batch)
    ids = np.stack([np.zeros(n), np.where(np.arange(n) >= n // 2, 1, -1)], axis=1)
    az = np.stack([np.nan_to_num(batch.azimuth_deg), np.where(ids[:, 1] >= 0, 90.0, np.nan)], 1)
    return dataclasses.replace(
        batch,
        track_id=ids.astype(np.int32),
        track_azimuth_deg=az,
        track_confidence=np.where(ids >= 0, 0.5, 0.0),
        track_state=np.where(ids >= 0, 2, 0).astype(np.uint8),
    )


def two_sources() -> list[SourceTruth]:
    """The default truth, and a second source 40 deg from it: where the bad frames point."""
    return [
        SourceTruth("talker A", default_truth),
        SourceTruth("source 2", lambda t: wrap_deg(default_truth(t) + 40.0)),
    ]


def with_reflection(batch: FrameBatch, geometry: ArrayGeometry, config: EngineConfig) -> FrameBatch:
    """``batch`` (of :func:`make_batch`) with, in its bad frames, a second xcorr peak on pair
    0-1 at the true delay, 0.9 of the one its posterior went to (4 lags off)."""
    fs, c = config.sample_rate_hz, config.speed_of_sound_m_s
    expected = geometry.delay_grid_samples(
        default_truth(batch.center_time_s), fs, c, config.source_distance_m
    )
    bad = (batch.frame_index % 40) == 39
    xcorr = batch.xcorr.copy()
    bump = 0.9 * np.exp(-0.5 * ((batch.lags_samples - expected[:, :1]) / 0.8) ** 2)
    xcorr[bad, 0] = np.maximum(xcorr[bad, 0], bump[bad])
    return dataclasses.replace(batch, xcorr=xcorr)


def _slice(batch: FrameBatch, a: int, b: int) -> FrameBatch:
    shared = ("lags_samples", "azimuth_grid_deg")
    return FrameBatch(
        **{
            f.name: getattr(batch, f.name) if f.name in shared else getattr(batch, f.name)[a:b]
            for f in dataclasses.fields(FrameBatch)
        }
    )


def test_rerun_flags_are_rerun_s_own() -> None:
    """sslviz declares Rerun's flags itself (no rerun import to parse a command line): the
    same options, destinations, defaults, types and help as ``rr.script_add_args``."""

    def flags(add: Callable[[argparse.ArgumentParser], None]) -> list[tuple]:
        parser = argparse.ArgumentParser(add_help=False)
        add(parser)
        return [
            (a.option_strings, a.dest, a.default, a.type, a.nargs, a.const, a.help, type(a))
            for a in parser._actions
        ]

    assert flags(add_rerun_args) == flags(rr.script_add_args)


# ----------------------------------------------------------------------------------------------
# Every entity path comes from Paths


def paths_vocabulary(paths: Paths | HeatmapPaths, labels: Sequence[str]) -> set[str]:
    """Every value of every public member of ``paths``, recursively (a heatmap's members too):
    ``str`` arguments take each pair label, ``Literal`` ones each of their values, ``int`` ones
    0 and 1."""

    def choices(hint: object) -> Sequence[object]:
        if typing.get_origin(hint) is typing.Literal:
            return typing.get_args(hint)
        if hint is str:
            return labels
        if hint is int:
            return (0, 1)
        raise AssertionError(f"no test values for a {hint} argument")

    cls = type(paths)
    values: list[object] = [getattr(paths, f.name) for f in dataclasses.fields(cls)]
    for name, member in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(member, property):
            values.append(getattr(paths, name))
        elif inspect.isfunction(member):
            hints = typing.get_type_hints(member)
            hints.pop("return", None)
            for args in itertools.product(*(choices(h) for h in hints.values())):
                values.append(member(paths, *args))
    out: set[str] = set()
    for v in values:
        if isinstance(v, HeatmapPaths):
            out |= paths_vocabulary(v, labels)
        elif isinstance(v, str) and v.startswith("/"):  # not the prefix itself
            out.add(v)
    return out


def tile_zero(path: str) -> str:
    """``path`` with any static image tile index as tile 0."""
    return re.sub(r"/image/\d+(?=/|$)", "/image/0", path)


def not_from_paths(found: set[str], vocabulary: set[str]) -> set[str]:
    """The entity paths of ``found`` (Rerun's own ``/__*`` aside) no Paths member gives."""
    return {p for p in found if not p.startswith("/__") and tile_zero(p) not in vocabulary}


def blueprint_paths(path: Path) -> set[str]:
    """The view origins and the entity paths of the view contents of ``path``'s blueprint."""
    reader = RrdReader(path)
    out: set[str] = set()
    for chunk in reader.stream(store=reader.blueprints()[0]).to_chunks():
        rb = chunk.to_record_batch()
        for column in ("ViewBlueprint:space_origin", "ViewContents:query"):
            if column in rb.schema.names:
                for row in rb.column(column).to_pylist():
                    out |= {q.removesuffix("/**") for q in row or [] if q != "$origin/**"}
    return out


def test_every_entity_path_is_a_paths_member(tmp_path: Path) -> None:
    """The data (sink), the styles (static) and the views (blueprint) take every entity path
    from Paths; and every Paths member is logged or shown."""
    # Two sources, so that the track entities (two ids) are logged too.
    geometry, config = triangle_geometry(), EngineConfig.best(max_sources=2)
    labels = geometry.pair_labels
    variant = "stages/xcorr"
    path = tmp_path / "all.rrd"
    rec = make_recording()
    blueprint = default_blueprint(
        geometry, True, [variant], with_tracker=True, live=True, active_tab=1
    )
    rec.save(path, default_blueprint=blueprint)
    sink = RerunSink(
        rec, geometry, config, truth=default_truth, live_heatmap_every=32, buffer_frames=0
    )
    sink.log_static()
    full = with_reflection(with_two_tracks(make_batch(geometry, config, 120)), geometry, config)
    sink.log_audio(0.1 * np.sin(np.arange(int(full.center_sample[-1])) * 0.05), 16_000)
    for k in range(0, 120, 8):
        sink.write(_slice(full, k, k + 8))
    sink.close()
    centers = full.center_sample[-3:]
    sink.log_live(
        full.frame_index[-3:],
        centers,
        np.ones(3),
        overflows=1,
        dropped_blocks=0,
        level_dbfs=np.array([-20.0, -30.0]),
    )
    sink.log_event(int(full.frame_index[-1]), int(centers[-1]), "event")
    paper = EngineConfig.paper().with_stages("xcorr")
    other = RerunSink(rec, geometry, paper, prefix=variant, truth=default_truth)
    other.write(make_batch(geometry, paper, 60))
    other.close()
    rec.flush()
    rec.disconnect()

    # Several sources (their truths): their entities, in a second recording of the main sink
    # (with them, the one truth's entities are not logged).
    sources_rrd = tmp_path / "sources.rrd"
    write_rrd(
        sources_rrd, geometry, config, [make_batch(geometry, config, 60)], sources=two_sources()
    )

    main = paths_vocabulary(Paths(), labels)
    vocabulary = main | paths_vocabulary(Paths(variant), labels)
    found = set(read_rrd(path)) | set(read_rrd(sources_rrd))
    shown = blueprint_paths(path)
    assert len(found) > 80 and len(shown) > 20  # the whole layout was logged and viewed
    assert not_from_paths(found, vocabulary) == set()
    assert not_from_paths(shown, vocabulary) == set()
    # No member is dead: each one of the main sink's is logged or is a view's origin/contents.
    assert {tile_zero(p) for p in main} - {tile_zero(p) for p in found} - shown == set()
    # The check can fail: a path spelled elsewhere, or a typo in a name.
    strays = {"/pairs/0-1/curves/likelihood", "/azimuth/estimates", "/pairs/9-9/decision"}
    assert not_from_paths(found | strays, vocabulary) == strays
    assert not_from_paths({"/pairs/0-1/heatmap/plot/image/3/pixels"}, vocabulary) == set()
