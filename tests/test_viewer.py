"""Render sslviz recordings in the real Rerun viewer (headless, software Vulkan) and check that
no view reports a visualization error. Skipped where the viewer cannot start."""

from __future__ import annotations

import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
from test_rerun_sink import (
    _slice,
    default_truth,
    make_batch,
    square_geometry,
    triangle_geometry,
)

from sslviz.engine.config import EngineConfig
from sslviz.sinks.rerun import screenshot as shots
from sslviz.sinks.rerun.blueprint import default_blueprint
from sslviz.sinks.rerun.session import make_recording
from sslviz.sinks.rerun.sink import RerunSink

pytestmark = pytest.mark.viewer


def _write(
    path: Path,
    geometry,
    variants: list[str] | None,
    active_tab: int = 0,
    live: bool = False,
    tracker: bool = False,
) -> Path:
    base = EngineConfig.best()
    rec = make_recording()
    bp = default_blueprint(
        geometry,
        True,
        variants or (),
        prefix=(variants or [""])[-1],
        active_tab=active_tab,
        with_tracker=tracker,
    )
    rec.save(path, default_blueprint=bp)
    for i, name in enumerate(variants or [""]):
        config = base.with_stages(name.split("/")[-1]) if name else base
        sink = RerunSink(
            rec,
            geometry,
            config,
            prefix=name,
            truth=default_truth,
            source_path="syn",
            live_heatmap_every=50 if live else None,
            live_heatmap_window=200,
        )
        sink.log_static()
        batch = make_batch(geometry, config, 400, seed=i)
        if i == 0:
            n = int(batch.center_sample[-1]) + config.frame_samples
            sink.log_audio(0.1 * np.sin(np.arange(n) * 0.05), config.sample_rate_hz)
        if live:  # live-style: small batches, rolling heatmap tiles, no close()
            for k in range(0, len(batch), 8):
                sink.write(_slice(batch, k, k + 8))
        else:
            sink.write(batch)
            sink.close()
    rec.flush()
    rec.disconnect()
    return path


@pytest.fixture
def viewer(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """A fresh headless viewer per test: the viewer keeps one active blueprint per application
    id, so a second sslviz recording opened in the same viewer would show the first's layout."""
    if shutil.which("rerun") is None:
        pytest.skip("the `rerun` viewer executable is not on PATH")
    for key, value in shots.isolate_home(str(tmp_path / "home")).items():
        monkeypatch.setenv(key, value)
    try:
        client = shots.spawn_viewer()
        client.get_state()
    except Exception as exc:  # no Vulkan adapter, no binary, port trouble
        pytest.skip(f"the Rerun viewer cannot start headless here: {exc}")
    yield client
    client.quit()


def _png_size(png: bytes) -> tuple[int, int]:
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", png[16:24])


@pytest.mark.parametrize(
    ("name", "n_mics", "variants", "tab"),
    [
        ("three", 3, None, 0),
        ("six", 4, None, 0),
        ("stages", 3, ["stages/xcorr", "stages/bayes", "stages/full"], 1),
        ("config", 3, None, 1),
        ("live", 3, None, 0),
        ("tracker", 3, None, 1),
    ],
)
def test_views_render_without_errors(viewer, tmp_path: Path, name, n_mics, variants, tab) -> None:
    geometry = triangle_geometry() if n_mics == 3 else square_geometry()
    tracker = name == "tracker"
    rrd = _write(
        tmp_path / f"{name}.rrd",
        geometry,
        variants,
        active_tab=tab,
        live=name == "live",
        tracker=tracker,
    )
    shot = shots.take(viewer, rrd, time_s=3.0, settle_s=1.0)
    (tmp_path / f"{name}.png").write_bytes(shot.png)
    width, height = _png_size(shot.png)
    assert width >= 1000 and height >= 600
    assert len(shot.png) > 50_000  # something was drawn
    views = shot.state.views
    n_tabs_views = 5 + 5 + (len(variants) + 1 if variants else 0) + (2 if tracker else 0)
    assert len(views) == 4 * geometry.n_pairs + n_tabs_views
    assert shot.problems() == []
