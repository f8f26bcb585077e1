"""Careless and malicious command lines, each once a hang, a traceback or a silent wrong result.

Every refusal here is one ``sslviz: error:`` line and exit 2 (checked by
:func:`fuzz_contract.run`), with no input changed and no temporary file left.
"""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from conftest import TRIANGLE_ARRAY_TOML
from fuzz_contract import run

from sslviz.engine.geometry import ArrayGeometry
from sslviz.sources import wav as wav_source
from sslviz.sources.wav import open_wav, read_blocks, read_int16

ROOT = Path(__file__).resolve().parents[1]
FS = 16000
ARRAY = TRIANGLE_ARRAY_TOML


@pytest.fixture
def folder(noise_rec_folder: Path) -> Path:
    return noise_rec_folder


def replay_process(folder: Path, *flags: str, timeout: float = 60) -> tuple[int, str]:
    """``sslviz replay rec.wav FLAGS`` in a fresh interpreter (a hang is a timeout here)."""
    code = "import sys; from sslviz.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = [sys.executable, "-c", code, "replay", "rec.wav", "--csv", "out.csv", *flags]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    result = subprocess.run(
        argv, capture_output=True, timeout=timeout, env=env, cwd=folder, check=False, text=True
    )
    return result.returncode, result.stderr


# --- TOML inputs that are not regular files ---------------------------------------------------


def test_a_sidecar_that_is_a_fifo_is_refused_without_hanging(folder: Path) -> None:
    os.mkfifo(folder / "rec.toml")  # read_bytes() waited for a writer forever
    code, err = replay_process(folder, "--quiet", timeout=30)
    assert code == 2, err
    assert err.strip() == "sslviz: error: rec.toml: is a FIFO (named pipe), not a regular file"


def test_a_config_that_is_a_fifo_is_refused_without_hanging(folder: Path) -> None:
    os.mkfifo(folder / "cfg.toml")
    code, err = replay_process(folder, "--quiet", "--config", "cfg.toml", timeout=30)
    assert code == 2, err
    assert err.splitlines()[-1] == (
        "sslviz: error: cfg.toml: is a FIFO (named pipe), not a regular file"
    )


@pytest.mark.parametrize("flag", ["--config", "--array", "sidecar"])
def test_an_endless_device_as_toml_is_refused(folder: Path, capfd, flag: str) -> None:
    # /dev/zero was read to the end of memory: a MemoryError traceback (or the OOM killer).
    argv = ["replay", "rec.wav", "--csv", "out.csv", "--quiet"]
    if flag == "sidecar":
        (folder / "rec.toml").symlink_to("/dev/zero")
        shown = "rec.toml"
    else:
        argv += [flag, "/dev/zero"]
        shown = "/dev/zero"
    outcome = run(argv, capfd, [folder / "rec.wav"])
    assert outcome.code == 2
    assert outcome.error_line == (
        f"sslviz: error: {shown}: is a character device, not a regular file"
    )
    assert not (folder / "out.csv").exists()


def test_a_toml_file_too_large_to_be_one_is_refused(folder: Path, capfd) -> None:
    big = folder / "big.toml"
    with big.open("wb") as f:
        f.truncate(2**32)  # sparse: 4 GiB of NULs that read_bytes() would hold at once
    argv = ["replay", "rec.wav", "--csv", "out.csv", "--quiet", "--config", "big.toml"]
    outcome = run(argv, capfd, [folder / "rec.wav"])
    assert outcome.code == 2
    assert outcome.error_line.startswith("sslviz: error: big.toml: is 4096.0 MB; ")


def test_an_array_path_that_is_a_folder_says_so(folder: Path, capfd) -> None:
    (folder / "arrays").mkdir()
    argv = ["replay", "rec.wav", "--csv", "out.csv", "--quiet", "--array", "arrays/"]
    outcome = run(argv, capfd, [folder / "rec.wav"])
    assert outcome.error_line == "sslviz: error: arrays: is a directory, not a TOML file"


def test_a_dangling_sidecar_link_is_not_taken_for_no_sidecar(folder: Path, capfd) -> None:
    (folder / "rec.toml").symlink_to("moved/rec.toml")
    outcome = run(["replay", "rec.wav", "--csv", "out.csv"], capfd, [folder / "rec.wav"])
    assert outcome.code == 2
    assert outcome.error_line == (
        "sslviz: error: rec.toml: is a link to moved/rec.toml, which does not exist"
    )
    assert "using preset" not in outcome.err


# --- sidecars -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("sources", "label"),
    [
        ('label = "a"\n', "a"),  # both "a": the summary printed source 2's score for both
        ('label = "source 2"\n', "source 2"),  # the unlabelled second source's default name
    ],
)
def test_two_sources_with_one_label_are_refused(
    folder: Path, capfd, sources: str, label: str
) -> None:
    second = sources if label == "a" else ""
    (folder / "rec.toml").write_text(
        ARRAY + f"[[truth.source]]\nazimuth_deg = 10.0\n{sources}"
        f"[[truth.source]]\nazimuth_deg = 100.0\n{second}"
    )
    argv = ["replay", "rec.wav", "--csv", "out.csv", "--quiet", "--sources", "2"]
    outcome = run(argv, capfd, [folder / "rec.wav", folder / "rec.toml"])
    assert outcome.error_line == (
        f"sslviz: error: rec.toml: [[truth.source]] 2 of 2: its label {label!r} is also "
        "source 1's; give each source its own label"
    )


# --- flags ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "outputs", [["--csv", "out.csv"], ["--tracks-csv", "t.csv"], ["--csv", "o.csv", "--headless"]]
)
def test_compare_stages_without_rerun_is_refused(folder: Path, capfd, outputs) -> None:
    # It ran the main pipeline alone and said nothing: the comparison asked for went nowhere.
    argv = ["replay", "rec.wav", "--compare-stages", "--quiet", *outputs]
    outcome = run(argv, capfd, [folder / "rec.wav"])
    assert outcome.code == 2
    assert outcome.error_line.startswith("sslviz: error: --compare-stages logs the stage runs")
    assert not (folder / outputs[1]).exists()


# --- recordings with many channels ----------------------------------------------------------


def sparse_wav(path: Path, channels: int, rate: int, frames: int) -> Path:
    """A 16-bit WAV of ``frames`` x ``channels``: noise in its first 2000 frames, then a hole
    (a few MB on disk for hundreds of MB of samples)."""
    data = frames * channels * 2
    fmt = struct.pack("<IHHIIHH", 16, 1, channels, rate, rate * channels * 2, channels * 2, 16)
    header = b"RIFF" + struct.pack("<I", 36 + data) + b"WAVE" + b"fmt " + fmt
    header += b"data" + struct.pack("<I", data)
    noise = np.random.default_rng(0).standard_normal((2000, channels)) * 3000
    with path.open("wb") as f:
        f.write(header + noise.astype("<i2").tobytes())
        f.truncate(len(header) + data)
    return path


def test_blocks_of_a_1024_channel_file_stay_small(tmp_path: Path) -> None:
    # Replay asked for 2 s of every channel at once: 1.6 GB of float64 here (6 GB at 384 kHz,
    # 4 GB of peak memory for 1 s), for a file of 4 MB on disk.
    info = open_wav(sparse_wav(tmp_path / "rec.wav", 1024, 96000, 96000))
    rows = [block.shape[0] for block in read_blocks(info, 2 * 96000)]
    assert sum(rows) == 96000
    assert max(rows) * 1024 <= wav_source.MAX_BLOCK_VALUES


@pytest.mark.parametrize(("subtype", "suffix"), [("PCM_24", "wav"), ("PCM_16", "flac")])
def test_one_channel_as_int16_is_read_in_blocks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, subtype: str, suffix: str
) -> None:
    # The audio logged to Rerun: it read every channel of the whole file at once.
    x = np.random.default_rng(1).uniform(-0.9, 0.9, (5000, 4))
    path = tmp_path / f"rec.{suffix}"
    sf.write(path, x, FS, subtype=subtype)
    whole = sf.read(path, dtype="int16", always_2d=True)[0]
    monkeypatch.setattr(wav_source, "MAX_BLOCK_VALUES", 4 * 700)  # 700 frames a block
    got = read_int16(open_wav(path), 2)
    assert got.shape == (5000, 1) and got.dtype == np.int16
    assert np.array_equal(got, whole[:, 2:3])
    assert np.array_equal(read_int16(open_wav(path)), whole)


@pytest.mark.parametrize(("flag", "example"), [("--json", "out.json"), ("--fix", "out.toml")])
def test_check_output_that_is_a_folder_gets_an_example_of_its_kind(
    folder: Path, capfd, flag: str, example: str
) -> None:
    (folder / "sub").mkdir()
    outcome = run(["check", "rec.wav", flag, "sub"], capfd, [folder / "rec.wav"])
    assert outcome.error_line == (
        f"sslviz: error: {flag} sub is a folder; give a file path (e.g. sub/{example})"
    )


@pytest.mark.parametrize(
    "argv",
    [
        ["replay", "rec.wav", "--array", "", "--csv", "out.csv"],  # ran on the sidecar's array
        ["replay", "rec.wav", "--save", ""],  # ran as no --save: "no display"
        ["replay", "rec.wav", "--csv", ""],  # "--csv . is a folder"
        ["replay", "rec.wav", "--config", "", "--csv", "out.csv"],
        ["replay", "", "--csv", "out.csv"],
        ["check", "rec.wav", "--array", ""],
        ["check", "rec.wav", "--json", ""],
        ["live", "--device", "", "--no-record"],  # matched every device name
    ],
)
def test_an_empty_flag_value_is_refused(folder: Path, capfd, argv: list[str]) -> None:
    outcome = run(argv, capfd, [folder / "rec.wav"])
    assert outcome.code == 2
    assert outcome.error_line.startswith("sslviz: error: argument ")
    assert ": empty value (see sslviz " in outcome.error_line
    assert not (folder / "out.csv").exists()


# --- signals --------------------------------------------------------------------------------


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_a_terminated_replay_leaves_no_temporary_file(tmp_path: Path, signum: int) -> None:
    # The default action killed at once: a half-written .old.csv.XXXXXXXX.tmp stayed behind.
    x = np.random.default_rng(0).standard_normal((600 * FS, 3)) * 0.1  # 10 min: still running
    sf.write(tmp_path / "rec.wav", x, FS, subtype="PCM_16")
    (tmp_path / "old.csv").write_text("old\n")
    code = "import sys; from sslviz.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = [sys.executable, "-c", code, "replay", "rec.wav", "--csv", "old.csv", "--quiet"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    with subprocess.Popen(argv, cwd=tmp_path, env=env, stderr=subprocess.PIPE, text=True) as proc:
        while not list(tmp_path.glob(".old.csv.*.tmp")) and proc.poll() is None:
            time.sleep(0.01)
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signum, err
    assert err.splitlines()[-1] == f"sslviz: {signal.Signals(signum).name}: stopped"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.csv", "rec.wav"]
    assert (tmp_path / "old.csv").read_text() == "old\n"


# --- the Rerun stream on standard output ------------------------------------------------------


@pytest.mark.parametrize("flags", [["--stdout"], ["--save", "/dev/stdout"]])
def test_the_summary_stays_out_of_a_stream_on_stdout(folder: Path, flags: list[str]) -> None:
    # The summary was printed into the .rrd stream: the viewer's reader failed its CRC.
    code = "import sys; from sslviz.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = [sys.executable, "-c", code, "replay", "rec.wav", *flags]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    with (folder / "out.rrd").open("wb") as out:
        result = subprocess.run(
            argv, stdout=out, stderr=subprocess.PIPE, env=env, cwd=folder, timeout=120, check=False
        )
    stream = (folder / "out.rrd").read_bytes()
    assert result.returncode == 0, result.stderr
    assert stream.startswith(b"RRF2") and b"frames: " not in stream
    assert b"\nframes: " in result.stderr


@pytest.mark.parametrize("other", [["--save", "keep.rrd"], ["--serve"], ["--connect"]])
def test_stdout_with_another_rerun_sink_is_refused(folder: Path, capfd, other) -> None:
    # Rerun streams to stdout alone: an existing --save file was replaced by an empty one.
    (folder / "keep.rrd").write_bytes(b"an older recording")
    argv = ["replay", "rec.wav", "--stdout", *other, "--quiet"]
    outcome = run(argv, capfd, [folder / "rec.wav", folder / "keep.rrd"])
    assert outcome.error_line.startswith("sslviz: error: --stdout streams the recording to ")
    assert f"Rerun would ignore {other[0]}: give one or the other" in outcome.error_line
    assert outcome.out == ""


@pytest.mark.parametrize("flag", ["--csv", "--tracks-csv"])
def test_a_csv_on_stdout_beside_the_stream_is_refused(folder: Path, capfd, flag: str) -> None:
    argv = ["replay", "rec.wav", "--stdout", flag, "/dev/stdout", "--quiet"]
    outcome = run(argv, capfd, [folder / "rec.wav"])
    assert outcome.error_line == (
        f"sslviz: error: {flag} /dev/stdout is standard output, where --stdout streams"
    )


# --- arrays ---------------------------------------------------------------------------------


def test_an_array_in_mm_is_refused_with_the_unit_named(folder: Path, capfd) -> None:
    # The triangle in mm: the size refusal named delay states and MB but not the likely cause.
    (folder / "mm.toml").write_text(
        "[array]\nmics = [[115.47, 0.0, 0.0], [-57.74, 100.0, 0.0], [-57.74, -100.0, 0.0]]\n"
    )
    argv = ["replay", "rec.wav", "--array", "mm.toml", "--csv", "out.csv"]
    outcome = run(argv, capfd, [folder / "rec.wav", folder / "mm.toml"])
    assert outcome.error_line.startswith("sslviz: error: engine config too large for array 'mm'")
    assert outcome.error_line.endswith(
        "; its mics are up to 200 m apart: mic positions are in metres (mm or cm written as m?)"
    )


def test_a_sidecar_link_that_loops_says_so(folder: Path, capfd) -> None:
    (folder / "rec.toml").symlink_to("rec.toml")
    outcome = run(["replay", "rec.wav", "--csv", "out.csv"], capfd, [folder / "rec.wav"])
    assert outcome.error_line == (
        "sslviz: error: rec.toml: cannot read: Too many levels of symbolic links"
    )


@pytest.mark.parametrize(
    ("subtype", "suffix"), [("FLOAT", "wav"), ("DOUBLE", "wav"), ("VORBIS", "ogg")]
)
def test_the_audio_logged_for_a_float_file_is_not_silent(
    tmp_path: Path, subtype: str, suffix: str
) -> None:
    # libsndfile reads float samples as int16 without scaling: a peak of 0.5 came out as 0.
    x = np.zeros((FS, 3))
    x[:, 0] = 0.5 * np.sin(2 * np.pi * 440 * np.arange(FS) / FS)
    path = tmp_path / f"rec.{suffix}"
    sf.write(path, x, FS, subtype=subtype)
    got = read_int16(open_wav(path), 0)
    assert got.shape == (FS, 1) and got.dtype == np.int16
    assert 0.45 * 32767 < np.max(np.abs(got.astype(np.int64))) < 0.55 * 32767


# --- found by breakit in files it did not own, fixed by the lead ----------------------------


def test_a_hangup_stops_a_live_session_cleanly() -> None:
    # StopSignal knew SIGINT and SIGTERM only: a closed terminal (SIGHUP) killed live at once,
    # before its WAV header, sidecar and CSV were finished.
    from sslviz.app.stop import StopSignal

    stop = StopSignal()
    stop.install()
    try:
        os.kill(os.getpid(), signal.SIGHUP)
        time.sleep(0.05)
    finally:
        stop.restore()
    assert stop.reason == "terminated (SIGHUP)"


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full")
@pytest.mark.parametrize("flag", ["--json", "--fix"])
def test_check_onto_a_full_disk_is_one_line(folder: Path, capfd, flag: str) -> None:
    # The OSError of the write went up as a traceback (exit 1).
    outcome = run(["check", "rec.wav", flag, "/dev/full"], capfd, [folder / "rec.wav"])
    assert outcome.code == 2
    assert outcome.error_line == "sslviz: error: /dev/full: cannot write: No space left on device"


def test_a_vertical_line_of_mics_is_refused() -> None:
    # It got the front/back mirror warning and ran, though no azimuth can be told at all.
    from sslviz.errors import SslvizError

    with pytest.raises(SslvizError, match="all mics lie on one vertical line"):
        ArrayGeometry(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.1], [0.0, 0.0, 0.2]]))


def test_collinear_is_judged_from_above() -> None:
    # A vertical-plane array: not collinear in 3-D, but its horizontal projection is a line, so
    # front and back are mirrored; it got no warning. A tilted triangle is not collinear.
    flat_from_above = np.array([[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0], [0.0, 0.0, 0.15]])
    assert ArrayGeometry(flat_from_above).is_collinear()
    tilted = np.array([[0.1, 0.0, 0.0], [-0.05, 0.087, 0.05], [-0.05, -0.087, -0.05]])
    assert not ArrayGeometry(tilted).is_collinear()
