"""Hostile sidecars and outputs on a full disk, each once a traceback, a hang or a lost file.

Refusals are checked by :func:`fuzz_contract.run`: one ``sslviz: error:`` line, exit 2, no
input changed, no temporary file left.
"""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import TRIANGLE_ARRAY_TOML
from fuzz_contract import run

from sslviz.app import outputs

ROOT = Path(__file__).resolve().parents[1]
FS = 16000
ARRAY = TRIANGLE_ARRAY_TOML


@pytest.fixture
def folder(noise_rec_folder: Path) -> Path:
    return noise_rec_folder


def inputs(folder: Path) -> list[Path]:
    return [folder / "rec.wav", folder / "rec.toml"]


def test_a_sidecar_nested_too_deeply_is_one_line(folder: Path, capfd) -> None:
    # tomllib's RecursionError went up as a traceback (exit 1).
    (folder / "rec.toml").write_text(ARRAY + "[truth]\nazimuth_deg = " + "[" * 5000 + "]" * 5000)
    outcome = run(["replay", "rec.wav", "--csv", "out.csv"], capfd, inputs(folder))
    assert outcome.code == 2
    assert "nested too deeply" in outcome.error_line


def test_a_sidecar_with_a_byte_order_mark_is_read(folder: Path, capfd) -> None:
    # Notepad's BOM gave "TOML syntax error: Invalid statement (at line 1, column 1)".
    (folder / "rec.toml").write_text("\ufeff" + ARRAY + "[truth]\nazimuth_deg = 60.0\n")
    outcome = run(["replay", "rec.wav", "--csv", "out.csv"], capfd, inputs(folder))
    assert outcome.code == 0, outcome.err
    assert "truth: static at 60.0 deg" in outcome.out


def test_an_array_of_thousands_of_mics_is_refused_before_its_pair_checks(
    folder: Path, capfd
) -> None:
    # The geometry compared all 4.5 million pairs of 3000 mics in Python: minutes, no output.
    rows = ", ".join(f"[{k * 0.001:.3f}, {(k * 7) % 100 * 0.001:.3f}, 0.0]" for k in range(3000))
    (folder / "big.toml").write_text(f'[array]\nname = "big"\nmics = [{rows}]\n')
    argv = ["check", "rec.wav", "--array", "big.toml"]
    outcome = run(argv, capfd, [folder / "rec.wav", folder / "big.toml"])
    assert outcome.code == 2
    assert outcome.error_line.endswith("[array] has 3000 mics; sslviz takes at most 256")


class _Statvfs:
    f_bavail = 4
    f_frsize = 4096


@pytest.mark.parametrize("command", ["check", "replay"])
def test_save_onto_a_nearly_full_disk_is_refused_before_rerun_opens_it(
    folder: Path, capfd, monkeypatch: pytest.MonkeyPatch, command: str
) -> None:
    # Rerun's file writer died on the blueprint (16 kB free) and `check --save` waited
    # forever inside Rerun, deaf to Ctrl+C and SIGTERM.
    monkeypatch.setattr(outputs.os, "statvfs", lambda path: _Statvfs())
    outcome = run([command, "rec.wav", "--save", "out.rrd"], capfd, inputs(folder))
    assert outcome.code == 2
    assert outcome.error_line.startswith("sslviz: error: --save out.rrd: only 16 kB free")
    assert not (folder / "out.rrd").exists()


def _check_save(folder: Path, limit_bytes: int | None) -> subprocess.CompletedProcess[str]:
    """``sslviz check rec.wav --save out.rrd`` with files limited to ``limit_bytes``: a write
    past it fails as on a full disk (EFBIG), for this process only."""

    def limit() -> None:
        if limit_bytes is not None:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    code = "import sys; from sslviz.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = [sys.executable, "-c", code, "check", "rec.wav", "--quiet", "--save", "out.rrd"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        argv, capture_output=True, text=True, timeout=300, env=env, cwd=folder,
        preexec_fn=limit, check=False,
    )  # fmt: skip


@pytest.mark.skipif(not hasattr(resource, "RLIMIT_FSIZE"), reason="no RLIMIT_FSIZE")
def test_a_save_cut_short_by_a_full_disk_is_an_error_not_a_truncated_file(folder: Path) -> None:
    # Rerun only logged that its last write failed: exit 0, and out.rrd was cut at the limit.
    full = _check_save(folder, None)
    assert full.returncode in (0, 1), full.stderr
    size = (folder / "out.rrd").stat().st_size
    (folder / "out.rrd").write_bytes(b"the old file")
    cut = _check_save(folder, size - 2000)
    assert cut.returncode == 2, cut.stderr
    assert "Traceback" not in cut.stderr
    lines = [line for line in cut.stderr.splitlines() if line.startswith("sslviz")]
    assert lines[-1] == (
        "sslviz: error: out.rrd: cannot write (the file came out incomplete: is the disk full?)"
    )
    assert (folder / "out.rrd").read_bytes() == b"the old file"
    assert not list(folder.glob(".*.tmp"))


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        # ALSA took it, and the process died of SIGSEGV (exit 139) as the stream closed.
        (["--latency", "1000"], "--latency 1000: at most 1 s"),
        # A ring of 8 such blocks reserved gigabytes; the session then ended before its
        # first block with exit 1 and no word why.
        (["--block", "100000000"], "--block 100000000: at most 65536 samples"),
    ],
)
def test_live_flags_far_out_of_range_are_refused_before_any_device(
    tmp_path: Path, capfd, flags: list[str], message: str
) -> None:
    argv = ["live", "--no-record", "--duration", "1", "--csv", str(tmp_path / "o.csv"), *flags]
    outcome = run(argv, capfd, [])
    assert outcome.code == 2
    assert outcome.error_line.startswith(f"sslviz: error: {message}")


RECORD_ONTO_A_FULL_DISK = """
import resource, signal, sys
import numpy as np
from sslviz.errors import SslvizError
from sslviz.sources.recorder import WavRecorder
from sslviz.sources.wav import open_wav

signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, resource.RLIM_INFINITY))
rec = WavRecorder(sys.argv[1], 16000, 3, "int16")
block = np.ones((256, 3), dtype=np.int16)
try:
    for _ in range(1000):  # 1.5 MB: the limit comes first
        rec.write(block)
except SslvizError as exc:
    print(exc)
rec.write(block)  # after the failure: nothing, no second error
rec.close()
print(open_wav(sys.argv[1]).n_samples >= rec.frames > 0)
"""


@pytest.mark.skipif(not hasattr(resource, "RLIMIT_FSIZE"), reason="no RLIMIT_FSIZE")
def test_a_live_recording_onto_a_full_disk_is_one_error_and_a_readable_wav(
    tmp_path: Path,
) -> None:
    # libsndfile's "System error." went up as a traceback (twice: again as the session
    # drained its ring), exit 1.
    wav = tmp_path / "live.wav"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    argv = [sys.executable, "-c", RECORD_ONTO_A_FULL_DISK, str(wav)]
    result = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    message, readable = result.stdout.splitlines()
    assert message.startswith(f"{wav}: cannot write the recording (")
    assert "is the disk full?); it holds the session's first " in message
    assert readable == "True"


def test_view_of_a_file_that_is_no_recording_says_so(folder: Path, capfd) -> None:
    # It said "no display to open a viewer on" (or, on a desktop, opened a viewer on a WAV).
    outcome = run(["view", "rec.wav"], capfd, [folder / "rec.wav"])
    assert outcome.code == 2
    assert outcome.error_line == (
        "sslviz: error: rec.wav: is not a Rerun recording (an .rrd file starts with RRF)"
    )


def test_view_of_a_fifo_is_not_called_missing(folder: Path, capfd) -> None:
    os.mkfifo(folder / "pipe.rrd")  # it said "no such file"
    outcome = run(["view", "pipe.rrd"], capfd, [])
    assert outcome.code == 2
    assert outcome.error_line == (
        "sslviz: error: pipe.rrd: is not a regular file, not a .rrd recording"
    )


@pytest.mark.parametrize(
    ("record_dir", "message"),
    [
        ("a-file", "--record-dir a-file: is not a folder"),
        ("a-file/sub", "--record-dir a-file/sub: is inside a-file, a file"),
    ],
)
def test_a_record_dir_that_cannot_be_one_is_refused_before_any_device(
    folder: Path, capfd, record_dir: str, message: str
) -> None:
    # Found only after the device opened, as "[Errno 17] File exists: 'a-file'" (or 20).
    (folder / "a-file").write_text("notes\n")
    argv = ["live", "--duration", "1", "--csv", "o.csv", "--record-dir", record_dir]
    outcome = run(argv, capfd, [folder / "a-file"])
    assert outcome.code == 2
    assert outcome.error_line.startswith(f"sslviz: error: {message}")


@pytest.mark.parametrize(
    "argv",
    [
        ["check", "rec.wav", "--fix", "PRESETS/triangle-20cm.toml"],
        ["replay", "rec.wav", "--csv", "PRESETS/square-4mic-10cm.toml"],
    ],
)
def test_an_output_onto_a_shipped_preset_is_refused(
    folder: Path, capfd, monkeypatch: pytest.MonkeyPatch, argv: list[str]
) -> None:
    # With the array from the sidecar, `check --fix .../presets/triangle-20cm.toml` rewrote
    # sslviz's default array. A copy of the presets stands in for them here.
    import shutil

    from sslviz.files import presets

    shipped = folder / "presets"
    shutil.copytree(presets.PRESETS_DIR, shipped)
    monkeypatch.setattr(presets, "PRESETS_DIR", shipped)
    monkeypatch.setattr(outputs, "PRESETS_DIR", shipped)
    (folder / "rec.toml").write_text(ARRAY)
    argv = [a.replace("PRESETS", str(shipped)) for a in argv]
    outcome = run(argv, capfd, [*inputs(folder), *shipped.glob("*.toml")])
    assert outcome.code == 2
    name = Path(argv[-1]).stem
    assert outcome.error_line == (
        f"sslviz: error: {argv[-2]} {argv[-1]} is the shipped preset {name}; choose another path"
    )
