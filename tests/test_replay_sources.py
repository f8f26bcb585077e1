"""Replay's summary scores every source of a ``[[truth.source]]`` sidecar when K > 1."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from sslviz.analysis.multi_evaluation import score_tracks
from sslviz.cli import main
from sslviz.files.sidecar import load_sidecar

ROOT = Path(__file__).resolve().parents[1]
RECORDING = ROOT / "recordings" / "two-talkers" / "two-talkers-60deg.wav"
TRACK_LINE = re.compile(r"tracks: (.+): a track within \+-15 deg on ([\d.]+) % of its (\d+) speech")


@pytest.fixture
def recording(tmp_path: Path) -> Path:
    for path in (RECORDING, RECORDING.with_suffix(".toml")):
        shutil.copy(path, tmp_path / path.name)
    return tmp_path / RECORDING.name


def summary(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    assert main(["replay", *argv]) == 0
    captured = capsys.readouterr()
    return captured.out + captured.err


def test_every_source_is_scored_on_its_own_speech(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tracks_csv = tmp_path / "t.csv"
    err = summary(
        [str(recording), "--sources", "2", "--csv", str(tmp_path / "o.csv"),
         "--tracks-csv", str(tracks_csv)],
        capsys,
    )  # fmt: skip
    found = {m[1]: (float(m[2]), int(m[3])) for m in TRACK_LINE.finditer(err)}
    assert list(found) == ["talker A", "talker B"], err
    # The same figures from the tracks CSV, scored here frame by frame.
    rows = np.genfromtxt(tracks_csv, delimiter=",", names=True, dtype=None, encoding="utf-8")
    frames = np.genfromtxt(tmp_path / "o.csv", delimiter=",", names=True, encoding="utf-8")
    time_s = frames["time_s"]
    azimuth = np.full((len(time_s), 2), np.nan)
    ids = np.full((len(time_s), 2), -1)
    slot = np.zeros(len(time_s), dtype=int)
    for row in rows:
        k = int(np.searchsorted(time_s, row["time_s"] - 1e-9))
        azimuth[k, slot[k]], ids[k, slot[k]] = row["azimuth_deg"], row["track_id"]
        slot[k] += 1
    meta = load_sidecar(recording)
    assert meta is not None
    truth = np.stack([s.azimuth_at(time_s) for s in meta.sources])
    speech = np.stack([s.speech_at(time_s) for s in meta.sources])
    result = score_tracks(azimuth, truth, speech, 256 / 16000, ["talker A", "talker B"], ids)
    for label, (share_pct, n_frames) in found.items():
        assert n_frames == result.frames[label]
        assert share_pct == pytest.approx(100 * result.detection(label), abs=0.05)
        assert share_pct > 85.0  # both talkers tracked (K = 1 covers talker B on ~32 %)


def test_one_source_prints_no_track_lines(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = summary([str(recording), "--csv", str(tmp_path / "o.csv")], capsys)
    assert "accuracy" in err and "tracks:" not in err
