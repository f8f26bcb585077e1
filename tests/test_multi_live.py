"""``sslviz live --sources 2 --tracks-csv`` on the virtual ALSA device, and its replay."""

from __future__ import annotations

from pathlib import Path

import pytest
from test_live import (  # the live tests' device, feeder and helpers
    DEVICE,
    FifoFeeder,
    VirtualMic,
    _portaudio_ok,  # noqa: F401  (fixture vmic needs)
    feed_for,
    live_cmd,
    read_csv,
    run_live,
    the_wav,
    vmic,  # noqa: F401  (fixture)
)

from sslviz.cli import main
from sslviz.files.sidecar import load_sidecar


@pytest.mark.live
def test_live_tracks_csv_matches_replay(vmic: VirtualMic, tmp_path: Path) -> None:  # noqa: F811
    rate, seconds = 16000, 2.5
    audio = feed_for("triangle-20cm", rate, seconds + 2, seed=5)
    rec = tmp_path / "rec"
    live_tracks, replay_tracks = tmp_path / "live.csv", tmp_path / "replay.csv"
    with FifoFeeder(vmic.feed, audio, rate):
        r = run_live(
            vmic,
            live_cmd(rec, "--device", DEVICE, "--array", "triangle-20cm", "--rate", str(rate),
                     "--duration", str(seconds), "--sources", "2",
                     "--tracks-csv", str(live_tracks)),
        )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "tracks csv:" in r.stdout
    wav = the_wav(rec)
    # The session's sidecar keeps the engine config, --sources included.
    meta = load_sidecar(wav)
    assert meta is not None and meta.engine is not None
    assert meta.engine.get("max_sources") == 2
    assert main(["replay", str(wav), "--tracks-csv", str(replay_tracks), "--quiet"]) == 0
    live_rows, replay_rows = read_csv(live_tracks), read_csv(replay_tracks)
    assert live_rows[0] == ["time_s", "frame", "track_id", "azimuth_deg", "confidence", "state"]
    assert len(live_rows) > 50
    assert live_rows == replay_rows
