"""Rerun sink with several sources, tracks and reflections: written to .rrd and read back."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_rerun_sink import (
    default_truth,
    make_batch,
    read_rrd,
    static_value,
    temporal_rows,
    triangle_geometry,
    two_sources,
    with_reflection,
    with_two_tracks,
    write_rrd,
)

from sslviz.engine.config import EngineConfig
from sslviz.engine.localization import wrap_deg
from sslviz.files.truth import Truth, source_labels
from sslviz.sinks.rerun.heatmap import azimuth_to_row
from sslviz.sinks.rerun.sink import SourceTruth
from sslviz.sinks.rerun.style import track_color

ONE_TRUTH = ["/polar/top/truth", "/azimuth/truth", "/pairs/0-1/delay/truth"]
ONE_TRUTH += ["/pairs/0-1/heatmap/plot/truth", "/tracker/heatmap/plot/truth"]


def bad_frames(batch) -> np.ndarray:
    """Rows of make_batch's bad frames that are mislocalized (every 40th, 40 deg off)."""
    err = wrap_deg(batch.azimuth_deg - default_truth(batch.center_time_s))
    return np.flatnonzero(np.isfinite(err) & (np.abs(err) > 15.0))


def test_each_source_has_its_own_truths(tmp_path: Path) -> None:
    geometry, config = triangle_geometry(), EngineConfig.best()
    batch = make_batch(geometry, config, 120)
    path = tmp_path / "two.rrd"
    write_rrd(path, geometry, config, [batch], sources=two_sources())
    store = read_rrd(path)
    assert not [p for p in ONE_TRUTH if p in store]
    t = batch.center_time_s
    for k, (source, name) in enumerate(zip(two_sources(), ["talker A", "source 2"], strict=True)):
        frames, _, az = temporal_rows(store, f"/azimuth/truths/{k}", "Scalars:scalars")
        assert np.array_equal(frames, batch.frame_index)
        assert np.allclose([v[0] for v in az], source.azimuth_at(t))
        assert static_value(store, f"/azimuth/truths/{k}", "SeriesLines:names") == [
            f"truth: {name}"
        ]
        assert static_value(store, f"/polar/top/truths/{k}", "Arrows2D:labels") == [
            f"truth: {name}"
        ]
        _, _, vec = temporal_rows(store, f"/polar/top/truths/{k}", "Arrows2D:vectors")
        angle = np.rad2deg(np.arctan2(vec[5][0][1], vec[5][0][0]))
        assert angle == pytest.approx(source.azimuth_at(t[5]), abs=1e-3)
        expected = geometry.delay_grid_samples(
            source.azimuth_at(t),
            config.sample_rate_hz,
            config.speed_of_sound_m_s,
            config.source_distance_m,
        )
        _, _, delay = temporal_rows(store, f"/pairs/0-2/delay/truths/{k}", "Scalars:scalars")
        assert np.allclose([v[0] for v in delay], expected[:, 1])
        for heatmap in ("/pairs/1-2/heatmap", "/tracker/heatmap"):
            line = f"{heatmap}/plot/truths/{k}"
            assert static_value(store, line, "LineStrips2D:labels") == [name]
    # The tracker heatmap's lines are where each source is (rows from +180 deg down).
    n_az = batch.azimuth_grid_deg.size
    strips = static_value(store, "/tracker/heatmap/plot/truths/1", "LineStrips2D:strips")
    ys = np.concatenate([np.asarray(s)[:, 1] for s in strips])
    rows = azimuth_to_row(two_sources()[1].azimuth_at(t), n_az)
    assert np.allclose(np.sort(ys), np.sort(rows[np.isfinite(rows)]))
    # The first source is the one scored.
    frames, _, _ = temporal_rows(store, "/azimuth/error", "Scalars:scalars")
    assert frames.size == np.isfinite(batch.azimuth_deg).sum()


def test_an_estimate_at_another_source_is_a_swap(tmp_path: Path) -> None:
    geometry, config = triangle_geometry(), EngineConfig.best()
    batch = with_reflection(make_batch(geometry, config, 120), geometry, config)
    bad = bad_frames(batch)
    path = tmp_path / "swap.rrd"
    # Source 2 stands where the bad frames point (40 deg from the truth); source 3 nowhere.
    third = SourceTruth("fan", lambda t: np.full(np.shape(t), -170.0))
    write_rrd(path, geometry, config, [batch], sources=[*two_sources(), third])
    store = read_rrd(path)
    frames, _, texts = temporal_rows(store, "/events", "TextLog:text")
    assert np.array_equal(frames, batch.frame_index[bad])
    for text in texts:
        assert "[swap]: the estimate points at source 2" in text[0]
        assert "post-filter" not in text[0] and "reflection" not in text[0]
    # A swap is not a reflection: no mark, although the xcorr has the two peaks.
    assert "/azimuth/reflection" not in store
    assert "/azimuth/truths/2" in store
    # The same frames with one truth: the stages are blamed, and the reflection is named.
    one = tmp_path / "one.rrd"
    write_rrd(one, geometry, config, [batch])
    store = read_rrd(one)
    _, _, texts = temporal_rows(store, "/events", "TextLog:text")
    assert all("swap" not in text[0] for text in texts)
    # Where pair 0-1's posterior went past the end of the lag range, its peak there is a slope.
    inside = np.abs(batch.posterior_argmax_samples[bad, 0]) < batch.lags_samples[-1]
    assert inside.sum() >= 2
    named = ["a reflection likely won" in text[0] for text in texts]
    assert named == inside.tolist()
    for text in np.array(texts, dtype=object)[inside]:
        assert text[0].split("[")[1].startswith("reflection → xcorr")
    marks, _, err = temporal_rows(store, "/azimuth/reflection", "Scalars:scalars")
    assert np.array_equal(marks, batch.frame_index[bad[inside]])
    assert np.allclose([e[0] for e in err], 40.0, atol=10.0)


def test_one_source_logs_as_the_truth_alone(tmp_path: Path) -> None:
    geometry, config = triangle_geometry(), EngineConfig.best()
    batch = make_batch(geometry, config, 60)
    write_rrd(tmp_path / "a.rrd", geometry, config, [batch])
    write_rrd(
        tmp_path / "b.rrd", geometry, config, [batch], sources=[SourceTruth("x", default_truth)]
    )
    a, b = read_rrd(tmp_path / "a.rrd"), read_rrd(tmp_path / "b.rrd")
    assert set(a) == set(b) and all(p in a for p in ONE_TRUTH)
    for path in ONE_TRUTH[:2]:
        for component in ("Scalars:scalars", "Arrows2D:vectors"):
            if any(component in rb.schema.names for rb in a[path]):
                assert temporal_rows(a, path, component)[2] == temporal_rows(b, path, component)[2]


def test_tracks_are_lines_over_the_tracker_heatmap(tmp_path: Path) -> None:
    geometry, config = triangle_geometry(), EngineConfig.best(max_sources=2)
    batch = with_two_tracks(make_batch(geometry, config, 120))
    path = tmp_path / "tracks.rrd"
    write_rrd(path, geometry, config, [batch])
    store = read_rrd(path)
    n_az, n = batch.azimuth_grid_deg.size, len(batch)
    for tid in (0, 1):
        line = f"/tracker/heatmap/plot/tracks/{tid}"
        assert static_value(store, line, "LineStrips2D:labels") == [f"track {tid}"]
        color = static_value(store, line, "LineStrips2D:colors")[0]
        r, g, b_, a = track_color(tid)
        assert color == (r << 24) | (g << 16) | (b_ << 8) | a
    # Track 1 is at 90 deg from the middle frame on: one run there, at 90 deg's row.
    strips = static_value(store, "/tracker/heatmap/plot/tracks/1", "LineStrips2D:strips")
    assert len(strips) == 1
    run = np.asarray(strips[0])
    assert run[0, 0] == pytest.approx(n // 2 + 0.5) and run[-1, 0] == pytest.approx(n - 0.5)
    assert np.allclose(run[:, 1], azimuth_to_row(np.array([90.0]), n_az)[0])
    # K = 1 draws no track lines; paper mode has no tracker heatmap to draw on.
    write_rrd(tmp_path / "k1.rrd", geometry, EngineConfig.best(), [batch])
    assert not [p for p in read_rrd(tmp_path / "k1.rrd") if "/plot/tracks" in p]
    write_rrd(tmp_path / "paper.rrd", geometry, EngineConfig.paper(max_sources=2), [batch])
    assert not [p for p in read_rrd(tmp_path / "paper.rrd") if p.startswith("/tracker")]


def test_source_labels_name_every_source() -> None:
    sources = [Truth(azimuth_deg=10.0, label="talker A"), Truth(azimuth_deg=20.0)]
    assert source_labels(sources) == ["talker A", "source 2"]
    assert source_labels([]) == []
