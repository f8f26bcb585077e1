"""Outputs never touch inputs: ``--csv`` / ``--save`` are checked before anything is written,
written to a temporary file renamed at the end, and every output error is one line, exit 2.

Each case runs the CLI (``sslviz.cli.main`` with fd-level capture, so a line from Rerun's
native code would be seen too, or a subprocess) and checks the exit status, exactly one stderr
line and no traceback, and that every input file's bytes are unchanged.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from sslviz.app import replay as replay_app
from sslviz.cli import main
from sslviz.sources import device as dev

RECORDINGS = Path(__file__).resolve().parent.parent / "recordings"
NAME = "tirot-2m-az075"
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def rec(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A bundled recording and its sidecar copied to ``tmp_path`` (the cwd), plus a config
    and an array file: ``tmp_path/rec.wav``."""
    shutil.copy(RECORDINGS / f"{NAME}.wav", tmp_path / "rec.wav")
    shutil.copy(RECORDINGS / f"{NAME}.toml", tmp_path / "rec.toml")
    (tmp_path / "cfg.toml").write_text("[engine]\nmode = 'best'\n")
    (tmp_path / "arr.toml").write_text(
        (RECORDINGS / f"{NAME}.toml").read_text().split("[truth]")[0]
    )
    (tmp_path / "file.txt").write_text("not a folder\n")
    (tmp_path / "sub").mkdir()
    monkeypatch.chdir(tmp_path)
    return tmp_path / "rec.wav"


def hashes(folder: Path) -> dict[str, str]:
    """sha256 of every regular file in ``folder`` (not following links)."""
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.iterdir())
        if p.is_file() and not p.is_symlink()
    }


def temp_files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def one_error_line(err: str, *fragments: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("sslviz: error: "), err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def refused(
    argv: list[str], capfd: pytest.CaptureFixture[str], folder: Path, *fragments: str
) -> str:
    """Run ``argv``; it must exit 2 with one line and leave every file in ``folder`` as it was
    (and create none)."""
    before = hashes(folder)
    code = main(argv)
    out, err = capfd.readouterr()
    assert code == 2, err
    line = one_error_line(err, *fragments)
    assert hashes(folder) == before
    assert temp_files(folder) == []
    return line


# --------------------------------------------------------------------------------------------
# An output that is an input, or the other output


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--csv", "rec.wav"], "--csv rec.wav is the input recording; choose another path"),
        (["--save", "rec.wav"], "--save rec.wav is the input recording"),
        (["--csv", "rec.toml"], "--csv rec.toml is the recording's sidecar"),
        (["--save", "rec.toml"], "--save rec.toml is the recording's sidecar"),
        (["--csv", "cfg.toml", "--config", "cfg.toml"], "--csv cfg.toml is the --config file"),
        (["--save", "./cfg.toml", "--config", "cfg.toml"], "is the --config file"),
        (["--csv", "arr.toml", "--array", "arr.toml"], "--csv arr.toml is the --array file"),
        (["--csv", "o.csv", "--save", "o.csv"], "--save o.csv is also the --csv output"),
        (["--csv", "o", "--save", "sub/../o"], "--save sub/../o is also the --csv output"),
    ],
)
def test_an_output_that_is_an_input_is_refused(
    rec: Path, capfd: pytest.CaptureFixture[str], flags: list[str], message: str
) -> None:
    refused(["replay", "rec.wav", "--quiet", *flags], capfd, rec.parent, message)


def test_the_same_file_through_links_is_refused(
    rec: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    folder = rec.parent
    (folder / "linked").symlink_to(folder)  # a symlinked folder
    (folder / "alias.csv").symlink_to(rec)  # a symlink to the WAV
    os.link(rec, folder / "hard.csv")  # a hard link to it
    os.link(folder / "rec.toml", folder / "hard.toml")
    for path, what in [
        ("linked/rec.wav", "the input recording"),
        (f"{folder}/linked/linked/rec.toml", "the recording's sidecar"),
        ("alias.csv", "the input recording"),
        ("hard.csv", "the input recording"),
        ("hard.toml", "the recording's sidecar"),
    ]:
        for flag in ("--csv", "--save"):
            refused(["replay", "rec.wav", "--quiet", flag, path], capfd, folder, f"is {what}")
    # Two outputs that are one file, existing or not, through a link.
    (folder / "old.csv").write_text("old\n")
    (folder / "old-link.rrd").symlink_to(folder / "old.csv")
    refused(
        ["replay", "rec.wav", "--csv", "old.csv", "--save", "old-link.rrd"],
        capfd,
        folder,
        "is also the --csv output",
    )
    refused(
        ["replay", "rec.wav", "--csv", "new.csv", "--save", "linked/new.csv"],
        capfd,
        folder,
        "is also the --csv output",
    )
    assert not (folder / "new.csv").exists()


def test_a_sidecar_path_is_refused_even_without_a_sidecar(
    rec: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    (rec.parent / "rec.toml").unlink()  # the CSV would become the next replay's sidecar
    refused(
        ["replay", "rec.wav", "--array", "arr.toml", "--csv", "rec.toml"],
        capfd,
        rec.parent,
        "is the recording's sidecar",
    )
    assert not (rec.parent / "rec.toml").exists()


def test_an_array_preset_file_is_an_input(
    rec: Path, capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from sslviz.app import outputs
    from sslviz.files import presets

    # A copy of the presets: were the check to fail, the shipped file is not the one written.
    shutil.copytree(presets.PRESETS_DIR, rec.parent / "presets")
    monkeypatch.setattr(presets, "PRESETS_DIR", rec.parent / "presets")
    monkeypatch.setattr(outputs, "PRESETS_DIR", rec.parent / "presets")
    refused(
        ["replay", "rec.wav", "--array", "triangle-20cm", "--csv", "presets/triangle-20cm.toml"],
        capfd,
        rec.parent / "presets",
        "--csv presets/triangle-20cm.toml is the --array file",
    )


# --------------------------------------------------------------------------------------------
# Places that cannot take the file


@pytest.mark.parametrize("flag", ["--csv", "--save"])
@pytest.mark.parametrize(
    ("target", "message"),
    [
        ("sub", "{flag} sub is a folder; give a file path"),
        (".", "{flag} . is a folder"),
        ("nope/out.x", "{flag} nope/out.x: folder nope does not exist"),
        ("file.txt/out.x", "{flag} file.txt/out.x: file.txt is not a folder"),
        ("file.txt/deeper/out.x", "file.txt is not a folder"),
        ("/proc/x.out", "{flag} /proc/x.out: cannot create files in /proc"),
    ],
)
def test_an_output_place_that_cannot_take_a_file_is_one_line(
    rec: Path, capfd: pytest.CaptureFixture[str], flag: str, target: str, message: str
) -> None:
    refused(
        ["replay", "rec.wav", "--quiet", flag, target], capfd, rec.parent, message.format(flag=flag)
    )


@pytest.fixture
def read_only_folder(tmp_path: Path) -> Iterator[Path]:
    """A folder where no file can be created: a read-only bind mount as root (permissions do
    not stop root), else a folder without write permission."""
    folder = tmp_path / "ro"
    folder.mkdir()
    (folder / "old.csv").write_text("old\n")
    if os.geteuid() != 0:
        folder.chmod(0o555)
        yield folder
        folder.chmod(0o755)
        return
    mount = shutil.which("mount")
    r = subprocess.run(
        [mount or "mount", "--bind", "-o", "ro", str(folder), str(folder)], capture_output=True
    )
    if r.returncode != 0:
        pytest.skip(f"no read-only bind mount here: {r.stderr.decode().strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)


@pytest.mark.parametrize("flag", ["--csv", "--save"])
def test_a_read_only_folder_is_one_line(
    rec: Path, read_only_folder: Path, capfd: pytest.CaptureFixture[str], flag: str
) -> None:
    before = hashes(read_only_folder)
    refused(
        ["replay", "rec.wav", flag, str(read_only_folder / "new.out")],
        capfd,
        rec.parent,
        f"{flag} {read_only_folder / 'new.out'}: cannot create files in {read_only_folder}",
    )
    refused(
        ["replay", "rec.wav", flag, str(read_only_folder / "old.csv")],
        capfd,
        rec.parent,
        "old.csv: the file is not writable",
    )
    assert hashes(read_only_folder) == before


def test_dev_full_is_one_line(rec: Path, capfd: pytest.CaptureFixture[str]) -> None:
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full")
    refused(["replay", "rec.wav", "--csv", "/dev/full"], capfd, rec.parent, "/dev/full",
            "No space left on device")  # fmt: skip
    refused(["replay", "rec.wav", "--save", "/dev/full"], capfd, rec.parent,
            "--save /dev/full is a device")  # fmt: skip


def test_dev_null_takes_both_outputs(rec: Path, capfd: pytest.CaptureFixture[str]) -> None:
    before = hashes(rec.parent)
    assert main(["replay", "rec.wav", "--quiet", "--csv", os.devnull, "--save", os.devnull]) == 0
    assert capfd.readouterr().err == ""
    assert hashes(rec.parent) == before


# --------------------------------------------------------------------------------------------
# Written beside the target, renamed at the end


def stop_after_first_block(
    monkeypatch: pytest.MonkeyPatch, exc: BaseException, seen: dict[str, object]
) -> None:
    """Replay reads one block, then ``exc`` is raised; ``seen`` gets what the folder held."""
    real = replay_app.read_blocks

    def blocks(info, block):  # noqa: ANN001, ANN202
        for k, raw in enumerate(real(info, block)):
            if k == 1:
                seen["temp"] = temp_files(Path.cwd())
                seen["csv"] = Path("out.csv").read_bytes()
                raise exc
            yield raw

    monkeypatch.setattr(replay_app, "read_blocks", blocks)


@pytest.mark.parametrize(
    ("exc", "status"), [(KeyboardInterrupt(), 130), (MemoryError("boom"), None)]
)
def test_a_failed_run_leaves_the_old_files_and_no_temporary_one(
    rec: Path,
    monkeypatch: pytest.MonkeyPatch,
    capfd: pytest.CaptureFixture[str],
    exc: BaseException,
    status: int | None,
) -> None:
    folder = rec.parent
    (folder / "out.csv").write_text("old csv\n")
    (folder / "out.rrd").write_text("old rrd\n")
    seen: dict[str, object] = {}
    stop_after_first_block(monkeypatch, exc, seen)
    before = hashes(folder)
    argv = ["replay", "rec.wav", "--quiet", "--csv", "out.csv", "--save", "out.rrd"]
    if status is None:
        with pytest.raises(type(exc)):
            main(argv)
    else:
        assert main(argv) == status
    # While it ran, the old files stood and the new ones were temporary files beside them.
    assert seen["csv"] == b"old csv\n"
    temp = seen["temp"]
    assert isinstance(temp, list) and len(temp) == 2
    assert all(n.startswith((".out.csv.", ".out.rrd.")) for n in temp)
    assert hashes(folder) == before
    assert temp_files(folder) == []
    capfd.readouterr()


def test_a_finished_run_replaces_the_target_keeping_mode_and_links(
    rec: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    folder = rec.parent
    (folder / "real.csv").write_text("old\n")
    (folder / "real.csv").chmod(0o640)
    (folder / "link.csv").symlink_to("real.csv")
    before = hashes(folder)
    assert main(["replay", "rec.wav", "--quiet", "--csv", "link.csv", "--save", "o.rrd"]) == 0
    assert (folder / "link.csv").is_symlink()
    text = (folder / "real.csv").read_text()
    assert text.startswith("time_s,frame,azimuth_deg") and text.count("\n") == 375
    assert (folder / "real.csv").stat().st_mode & 0o777 == 0o640
    assert (folder / "o.rrd").stat().st_size > 10_000
    assert temp_files(folder) == []
    after = hashes(folder)
    for name in ("rec.wav", "rec.toml", "cfg.toml", "arr.toml"):
        assert after[name] == before[name]
    capfd.readouterr()


def test_csv_to_stdout_shares_its_offset_with_the_summary(rec: Path) -> None:
    out = rec.parent / "both.txt"
    argv = ["replay", "rec.wav", "--quiet", "--csv", "/dev/stdout"]
    with out.open("w") as f:
        r = subprocess.run(
            [sys.executable, "-m", "sslviz", *argv],
            stdout=f,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
            timeout=120,
        )
    assert r.returncode == 0 and r.stderr == ""
    lines = out.read_text().splitlines()
    assert lines[0].startswith("time_s,") and len(lines) == 375 + 4
    assert lines[375].startswith("frames: 374")  # after every row, none overwritten


# --------------------------------------------------------------------------------------------
# A closed pipe


def long_recording(folder: Path, seconds: int = 60) -> Path:
    """``folder/long.wav`` + sidecar: the recording tiled; its CSV (~300 kB) outgrows a pipe."""
    audio, fs = sf.read(RECORDINGS / f"{NAME}.wav", dtype="int16")
    n = seconds * fs
    sf.write(folder / "long.wav", np.tile(audio, (n // audio.shape[0] + 1, 1))[:n], fs)
    shutil.copy(RECORDINGS / f"{NAME}.toml", folder / "long.toml")
    return folder / "long.wav"


@pytest.mark.parametrize("extra", [[], ["--save", "o.rrd"]])
def test_a_closed_pipe_ends_quietly(rec: Path, extra: list[str]) -> None:
    folder = rec.parent
    long = long_recording(folder)
    before = hashes(folder)
    proc = subprocess.Popen(
        [sys.executable, "-m", "sslviz", "replay", str(long), "--csv", "/dev/stdout", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        cwd=folder,
    )
    assert proc.stdout is not None and proc.stderr is not None
    first = proc.stdout.readline()  # as `| head -1` does
    proc.stdout.close()
    err = proc.stderr.read().decode()
    status = proc.wait(timeout=120)
    assert first.startswith(b"time_s,frame,azimuth_deg")
    assert status == 141  # 128 + SIGPIPE, as a Unix tool in a shell
    assert "Traceback" not in err and "Error" not in err
    assert [line for line in err.splitlines() if not line.startswith("sslviz: long.wav")] == []
    assert hashes(folder) == before  # no .rrd left behind either
    assert temp_files(folder) == []


# --------------------------------------------------------------------------------------------
# Live: the same checks, before any device is searched


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--csv", "cfg.toml", "--config", "cfg.toml"], "--csv cfg.toml is the --config file"),
        (["--save", "arr.toml", "--array", "arr.toml"], "--save arr.toml is the --array file"),
        (["--csv", "o.csv", "--save", "o.csv"], "--save o.csv is also the --csv output"),
        (["--save", "sub"], "--save sub is a folder"),
        (["--csv", "nope/o.csv"], "--csv nope/o.csv: folder nope does not exist"),
        (["--csv", "file.txt/o.csv"], "file.txt is not a folder"),
        (["--save", "/proc/x.rrd"], "cannot create files in /proc"),
    ],
)
def test_live_checks_its_outputs_before_searching_devices(
    rec: Path,
    monkeypatch: pytest.MonkeyPatch,
    capfd: pytest.CaptureFixture[str],
    flags: list[str],
    message: str,
) -> None:
    def no_search() -> None:
        raise AssertionError("devices searched before the outputs were checked")

    monkeypatch.setattr(dev, "list_input_devices", no_search)
    refused(["live", "--no-record", *flags], capfd, rec.parent, message)


def test_a_closed_stdout_after_the_csv_is_written_ends_quietly(rec: Path) -> None:
    folder = rec.parent
    proc = subprocess.Popen(
        [sys.executable, "-m", "sslviz", "replay", "rec.wav", "--quiet", "--csv", "o.csv"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        cwd=folder,
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # nobody reads the summary
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141
    assert err == ""
    assert (folder / "o.csv").read_text().count("\n") == 375  # the CSV is whole
    assert temp_files(folder) == []


@pytest.mark.live
def test_live_csv_to_a_closed_pipe_ends_quietly_and_keeps_the_recording(tmp_path: Path) -> None:
    from test_live import (  # the virtual ALSA device and its helpers
        DEVICE,
        FifoFeeder,
        VirtualMic,
        child_env,
        feed_for,
        live_cmd,
        the_wav,
        unavailable_reason,
        wait_for_audio,
    )

    if (reason := unavailable_reason()) is not None:
        pytest.skip(f"live tests need PortAudio and ALSA's file plugin: {reason}")
    mic = VirtualMic(tmp_path / "vmic")
    rec_dir = tmp_path / "rec"
    cmd = live_cmd(rec_dir, "--device", DEVICE, "--array", "triangle-20cm", "--rate", "16000",
                   "--csv", "/dev/stdout")  # fmt: skip
    try:
        with FifoFeeder(mic.feed, feed_for("triangle-20cm", 16000, 30), 16000) as feeder:
            proc = subprocess.Popen(
                cmd, env=child_env(mic), stdout=subprocess.PIPE, stderr=subprocess.PIPE
            )
            assert proc.stdout is not None and proc.stderr is not None
            first = proc.stdout.readline()
            wait_for_audio(feeder, 1.0)
            proc.stdout.close()  # as `| head -1` does
            err = proc.stderr.read().decode()
            status = proc.wait(timeout=60)
    finally:
        mic.cleanup()
    assert first.startswith(b"time_s,frame,azimuth_deg")
    assert status == 141, err
    assert "Traceback" not in err and "error" not in err.lower()
    wav = the_wav(rec_dir)
    assert sf.info(str(wav)).frames >= 16000  # the session's recording is kept, and readable
    assert wav.with_suffix(".toml").exists()


@pytest.mark.parametrize("command", [["presets"], ["devices"]])
def test_a_listing_to_a_closed_pipe_ends_quietly(command: list[str]) -> None:
    # `sslviz presets | head -1` ended in a BrokenPipeError traceback when head had gone.
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader is gone before sslviz writes a byte
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "sslviz", *command],
            stdout=write_end,
            stderr=subprocess.PIPE,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
            timeout=60,
        )
    finally:
        os.close(write_end)
    err = proc.stderr.decode()
    assert "Traceback" not in err and "Error" not in err
    assert proc.returncode in (141, 2)  # closed pipe; `devices` without PortAudio: one line
