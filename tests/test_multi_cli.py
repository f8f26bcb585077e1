"""``--sources`` and ``--tracks-csv`` through ``sslviz replay``, and the tracks in the .rrd."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from multi_rooms import TwoTalkers, load

from sslviz.app.setup import Outputs
from sslviz.cli import main
from sslviz.sinks.tracks_csv import HEADER

pytest.importorskip("pyroomacoustics")

SIDECAR = """[array]
name = "triangle-20cm"
mics = [[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]]
channels = [0, 1, 2]
"""


@pytest.fixture(scope="module")
def two_talker_wav(tmp_path_factory: pytest.TempPathFactory) -> Path:
    room = load(TwoTalkers(-30.0, 60.0, distance_m=1.5, seed=600003, duration_s=4.0))
    folder = tmp_path_factory.mktemp("two")
    path = folder / "two.wav"
    sf.write(path, 0.9 * room.audio / np.abs(room.audio).max(), 16000, subtype="PCM_16")
    (folder / "two.toml").write_text(SIDECAR)
    return path


def replay(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = main(["replay", *argv, "--quiet"])
    return code, capsys.readouterr().err


def read_rows(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        return list(reader.fieldnames or []), list(reader)


def assert_one_line_error(err: str, *fragments: str) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("sslviz: error: ") and "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


def test_tracks_csv_rows(two_talker_wav: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "tracks.csv"
    code, _ = replay([str(two_talker_wav), "--sources", "2", "--tracks-csv", str(out)], capsys)
    assert code == 0
    header, rows = read_rows(out)
    assert tuple(header) == HEADER
    assert out.read_bytes().count(b"\r\n") == len(rows) + 1
    frames = np.array([int(r["frame"]) for r in rows])
    assert np.all(np.diff(frames) >= 0)  # by frame, then slot
    ids = {int(r["track_id"]) for r in rows}
    assert ids == {0, 1}  # two talkers, ids counted from 0
    az = np.array([float(r["azimuth_deg"]) for r in rows])
    conf = np.array([float(r["confidence"]) for r in rows])
    assert np.all((az > -180) & (az <= 180)) and np.all((conf > 0) & (conf <= 1))
    assert {r["state"] for r in rows} <= {"active", "coasting"}
    for r in rows:  # time_s is the frame centre: (frame * hop + frame / 2) / fs
        assert float(r["time_s"]) == pytest.approx((int(r["frame"]) * 256 + 256) / 16000)
    # Each track near one of the talkers (-30 and 60 deg).
    for tid in ids:
        mine = np.array([int(r["track_id"]) == tid for r in rows])
        median = np.median(az[mine])
        assert min(abs(median + 30.0), abs(median - 60.0)) < 15.0, (tid, median)
    # At most one row per frame and id.
    keys = [(r["frame"], r["track_id"]) for r in rows]
    assert len(keys) == len(set(keys))


def test_frame_csv_is_the_same_with_more_sources(two_talker_wav: Path, tmp_path: Path, capsys):
    """--csv keeps azimuth_deg (and every other column) as the single-source run has it."""
    one, two = tmp_path / "one.csv", tmp_path / "two.csv"
    assert replay([str(two_talker_wav), "--csv", str(one)], capsys)[0] == 0
    assert replay([str(two_talker_wav), "--sources", "2", "--csv", str(two)], capsys)[0] == 0
    assert one.read_bytes() == two.read_bytes()


def test_tracks_csv_of_one_source_is_the_estimate(two_talker_wav: Path, tmp_path: Path, capsys):
    frames_csv, tracks_csv = tmp_path / "f.csv", tmp_path / "t.csv"
    argv = [str(two_talker_wav), "--csv", str(frames_csv), "--tracks-csv", str(tracks_csv)]
    assert replay(argv, capsys)[0] == 0
    _, frames = read_rows(frames_csv)
    _, tracks = read_rows(tracks_csv)
    estimated = [r for r in frames if r["azimuth_deg"] != ""]
    assert len(tracks) == len(estimated) > 0
    for f, t in zip(estimated, tracks, strict=True):
        assert (t["frame"], t["time_s"], t["azimuth_deg"]) == (
            f["frame"],
            f["time_s"],
            f["azimuth_deg"],
        )
        assert t["track_id"] == "0"


@pytest.mark.parametrize("value", ["0", "5", "-1", "99"])
def test_sources_out_of_range_is_one_line(two_talker_wav, tmp_path, capsys, value: str) -> None:
    out = tmp_path / "t.csv"
    code, err = replay([str(two_talker_wav), "--sources", value, "--tracks-csv", str(out)], capsys)
    assert code == 2
    assert_one_line_error(err, "--sources", "1..4")
    assert not out.exists()


@pytest.mark.parametrize("value", ["x", "2.5", ""])
def test_sources_not_a_number_is_one_line(two_talker_wav: Path, value: str) -> None:
    cmd = [sys.executable, "-m", "sslviz", "replay", str(two_talker_wav), "--sources", value]
    result = subprocess.run(cmd, capture_output=True, text=True)
    assert result.returncode == 2
    assert_one_line_error(result.stderr, "--sources")


def test_max_sources_in_config_is_checked(two_talker_wav, tmp_path, capsys) -> None:
    config = tmp_path / "engine.toml"
    config.write_text("[engine]\nmax_sources = 7\n")
    out = tmp_path / "t.csv"
    argv = [str(two_talker_wav), "--config", str(config), "--tracks-csv", str(out)]
    code, err = replay(argv, capsys)
    assert code == 2
    assert_one_line_error(err, "max_sources = 7", "1..4")
    config.write_text("[engine]\nmax_sources = 3\n")
    assert replay(argv, capsys)[0] == 0
    _, rows = read_rows(out)
    assert rows


def test_tracks_csv_path_is_checked_as_csv(two_talker_wav, tmp_path, capsys) -> None:
    wav = str(two_talker_wav)
    code, err = replay([wav, "--tracks-csv", wav], capsys)
    assert code == 2
    assert_one_line_error(err, "--tracks-csv", "input recording")
    same = tmp_path / "same.csv"
    code, err = replay([wav, "--csv", str(same), "--tracks-csv", str(same)], capsys)
    assert code == 2
    assert_one_line_error(err, "--tracks-csv", "--csv")
    assert not same.exists()
    code, err = replay([wav, "--tracks-csv", str(tmp_path)], capsys)
    assert code == 2
    assert_one_line_error(err, "--tracks-csv", "is a folder")
    code, err = replay([wav, "--tracks-csv", str(tmp_path / "no" / "t.csv")], capsys)
    assert code == 2
    assert_one_line_error(err, "--tracks-csv", "does not exist")


def test_tracks_csv_alone_is_the_scripting_path(tmp_path: Path) -> None:
    assert not Outputs(tracks_csv=tmp_path / "t.csv").to_rerun
    assert Outputs().to_rerun


def test_tracks_in_the_rrd(two_talker_wav: Path, tmp_path: Path, capsys) -> None:
    from rerun.chunk import RrdReader

    rrd = tmp_path / "two.rrd"
    tracks = tmp_path / "t.csv"
    argv = [str(two_talker_wav), "--sources", "2", "--save", str(rrd), "--tracks-csv", str(tracks)]
    assert replay(argv, capsys)[0] == 0
    texts: list[str] = []
    entities: set[str] = set()
    for chunk in RrdReader(rrd).stream().to_chunks():
        entities.add(chunk.entity_path)
        if chunk.entity_path == "/events/tracks":
            rb = chunk.to_record_batch()
            for row in rb.column("TextLog:text").to_pylist():
                texts += [str(t) for t in row or []]
    _, rows = read_rows(tracks)
    ids = sorted({int(r["track_id"]) for r in rows})
    for tid in ids:
        assert f"/polar/top/tracks/{tid}" in entities
        assert f"/azimuth/tracks/{tid}" in entities
        assert any(t.startswith(f"track {tid} born at") for t in texts), texts
    logged = {e for e in entities if "/tracks/" in e}
    # Each track: its arrow, its series and its line over the tracker heatmap (best mode).
    views = ("polar/top", "azimuth", "tracker/heatmap/plot")
    assert logged == {f"/{v}/tracks/{tid}" for v in views for tid in ids}
    assert "/events/tracks" in entities
