"""A live session whose CSV sink fails as it closes still sends Rerun's held columns, and
still finalizes its WAV and sidecar (the Rerun sink, last of the sinks, holds up to
``LIVE_HOLD_BATCHES`` batches of columns until it closes)."""

from __future__ import annotations

import time
import tomllib
import types
from pathlib import Path

import numpy as np
import pytest

from sslviz.errors import SslvizError
from sslviz.files.presets import load_array
from sslviz.testing.virtual_mic import speech_array


def _frames(path: Path, entity: str) -> np.ndarray:
    from rerun.chunk import RrdReader

    frames = [
        chunk.to_record_batch().column("frame").to_numpy()
        for chunk in RrdReader(path).stream().to_chunks()
        if chunk.entity_path == entity and "frame" in chunk.to_record_batch().schema.names
    ]
    return np.sort(np.concatenate(frames)) if frames else np.zeros(0, dtype=np.int64)


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_a_failing_csv_close_loses_no_rerun_rows_and_finalizes_the_wav(tmp_path: Path) -> None:
    from sslviz.app.live import LiveSession
    from sslviz.app.live_setup import LiveSetup
    from sslviz.app.setup import LiveRequest, Outputs
    from sslviz.app.stop import StopSignal
    from sslviz.engine.config import EngineConfig
    from sslviz.pipeline import Pipeline
    from sslviz.sinks.csv import CsvSink
    from sslviz.sinks.rerun.options import RerunOptions
    from sslviz.sources.device import DeviceChoice, InputDevice

    rate, block = 16000, 256
    g = load_array("triangle-20cm")
    audio = speech_array(g.positions_m, g.channels, 3, 40.0, 1.5, rate)
    rrd = tmp_path / "live.rrd"
    outputs = Outputs(csv=tmp_path / "live.csv", rerun=RerunOptions(save=rrd))
    request = LiveRequest(record_dir=tmp_path, outputs=outputs, block_samples=block)
    choice = DeviceChoice(InputDevice(0, "fake", "ALSA", 3, rate), None, rate, 3, "int16")
    session = LiveSession(LiveSetup(choice, g, EngineConfig.best(), request), StopSignal())
    files = session.files
    files.wav_path = tmp_path / "s.wav"
    sinks = files.open_sinks()
    csv_sink = next(s for s in sinks if isinstance(s, CsvSink))
    real_close = csv_sink.close

    def failing_close() -> None:
        real_close()
        raise SslvizError("live.csv: cannot write CSV (No space left on device)")

    csv_sink.close = failing_close  # type: ignore[method-assign]
    session.pipeline = Pipeline(g, session.setup.config, rate, sinks)
    files.open_recorder()
    session.capture = types.SimpleNamespace(overflows=0, dropped_blocks=0)  # type: ignore[assignment]
    session._stream_closed = True
    for k in range(audio.shape[0] // block):
        chunk = audio[k * block : (k + 1) * block]
        files.write(chunk)
        session.staging.take(chunk, k * block, time.monotonic())
    with pytest.raises(SslvizError, match="No space left"):
        session._finish()
    n_frames = session.pipeline.n_frames
    assert n_frames > 50
    np.testing.assert_array_equal(_frames(rrd, "/confidence"), np.arange(n_frames))
    np.testing.assert_array_equal(_frames(rrd, "/live/latency_ms"), np.arange(n_frames))
    side = tomllib.loads(files.wav_path.with_suffix(".toml").read_text())["recording"]
    assert side["samples"] == (audio.shape[0] // block) * block
