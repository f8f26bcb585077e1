"""`sslviz replay` through main(argv): outputs, summary, and one-line errors for bad input."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from conftest import TRIANGLE_M, delayed_noise, far_field_arrivals

from sslviz.cli import main
from sslviz.engine.geometry import ArrayGeometry

SIDECAR = """[array]
name = "triangle-20cm"
mics = [[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]]
channels = [0, 1, 2]

[truth]
azimuth_deg = {az}
"""


def write_recording(
    directory: Path, name: str = "rec", azimuth: float = 60.0, seconds: float = 2.0, fs: int = 16000
) -> Path:
    geometry = ArrayGeometry(TRIANGLE_M)
    arrivals = far_field_arrivals(geometry, azimuth, fs=fs) + 30
    x = delayed_noise(arrivals, int(seconds * fs), seed=3)
    path = directory / f"{name}.wav"
    sf.write(path, x, fs, subtype="PCM_16")
    (directory / f"{name}.toml").write_text(SIDECAR.format(az=azimuth))
    return path


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(err: str, *fragments: str) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("sslviz: error: ")
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0]


def test_replay_writes_csv_and_prints_summary(tmp_path: Path, capsys) -> None:
    wav = write_recording(tmp_path, azimuth=60.0)
    out_csv = tmp_path / "out.csv"
    code, out, _ = run(["replay", str(wav), "--csv", str(out_csv)], capsys)
    assert code == 0
    rows = list(csv.DictReader(out_csv.open()))
    assert len(rows) == (32000 - 512) // 256 + 1
    assert {"time_s", "azimuth_deg", "confidence", "accepted", "truth_deg", "error_deg"} <= set(
        rows[0]
    )
    assert float(rows[0]["time_s"]) == pytest.approx(256 / 16000)
    assert float(rows[1]["time_s"]) - float(rows[0]["time_s"]) == pytest.approx(256 / 16000)
    estimates = np.array([float(r["azimuth_deg"]) for r in rows if r["azimuth_deg"]])
    assert np.all((estimates > -180) & (estimates <= 180))
    assert np.median(np.abs(estimates - 60.0)) < 3.0
    assert "frames: 124" in out
    assert "x real time" in out
    assert "accuracy" in out and "median error" in out


def test_csv_alone_needs_no_display(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    wav = write_recording(tmp_path)
    code, _, _ = run(["replay", str(wav), "--csv", str(tmp_path / "o.csv")], capsys)
    assert code == 0


def test_no_display_and_no_sink_says_use_save(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    wav = write_recording(tmp_path)
    code, _, err = run(["replay", str(wav)], capsys)
    assert code == 2
    assert_one_line_error(err, "--save")


def test_replay_save_writes_an_rrd(tmp_path: Path, capsys) -> None:
    wav = write_recording(tmp_path, seconds=1.0)
    rrd = tmp_path / "out.rrd"
    code, out, _ = run(["replay", str(wav), "--save", str(rrd)], capsys)
    assert code == 0
    assert rrd.stat().st_size > 10_000
    assert f"rrd: {rrd}" in out


def test_paper_mode_and_stages_flags(tmp_path: Path, capsys) -> None:
    wav = write_recording(tmp_path)
    for stages in ("xcorr", "bayes", "full"):
        out_csv = tmp_path / f"{stages}.csv"
        code, _, err = run(
            ["replay", str(wav), "--mode", "paper", "--stages", stages, "--csv", str(out_csv)],
            capsys,
        )
        assert code == 0, err
        reasons = {r["reason"] for r in csv.DictReader(out_csv.open())}
        assert (
            reasons == {"off"} if stages != "full" else reasons <= {"accepted", "closure", "grid"}
        )


def test_other_sample_rates_are_resampled(tmp_path: Path, capsys) -> None:
    wav = write_recording(tmp_path, azimuth=-100.0, fs=48000)
    out_csv = tmp_path / "o.csv"
    code, _, _ = run(["replay", str(wav), "--csv", str(out_csv)], capsys)
    assert code == 0
    rows = list(csv.DictReader(out_csv.open()))
    assert len(rows) == (32000 - 512) // 256 + 1
    estimates = np.array([float(r["error_deg"]) for r in rows if r["error_deg"]])
    assert np.median(estimates) < 3.0


def test_array_flag_overrides_the_sidecar(tmp_path: Path, capsys) -> None:
    wav = write_recording(tmp_path)
    code, _, err = run(["replay", str(wav), "--array", "square-4mic-10cm", "--csv", "-"], capsys)
    # The 4-mic preset needs 4 channels; the file has 3.
    assert code == 2
    assert_one_line_error(err, "rec.wav", "3 channel", "4")


# --- bad input: one line naming the file, exit 2 -------------------------------------------


def test_missing_file(tmp_path: Path, capsys) -> None:
    code, _, err = run(["replay", str(tmp_path / "nope.wav"), "--csv", "x.csv"], capsys)
    assert code == 2
    assert_one_line_error(err, "nope.wav", "no such file")


@pytest.mark.parametrize("make_folder", [False, True])
def test_view_of_a_missing_file_or_a_folder(tmp_path: Path, capsys, make_folder: bool) -> None:
    target = tmp_path / "out.rrd"
    if make_folder:
        target.mkdir()
    code, _, err = run(["view", str(target)], capsys)
    assert code == 2
    assert_one_line_error(err, "out.rrd", "is a folder" if make_folder else "no such file")


def test_not_audio(tmp_path: Path, capsys) -> None:
    path = tmp_path / "text.wav"
    path.write_text("this is not a WAV file\n" * 10)
    code, _, err = run(["replay", str(path), "--csv", "x.csv"], capsys)
    assert code == 2
    assert_one_line_error(err, "text.wav", "not a readable audio file")


def test_truncated_wav(tmp_path: Path, capsys) -> None:
    wav = write_recording(tmp_path, seconds=1.0)
    data = wav.read_bytes()
    wav.write_bytes(data[: len(data) // 2])
    code, _, err = run(["replay", str(wav), "--csv", str(tmp_path / "o.csv")], capsys)
    assert code == 2
    assert_one_line_error(err, "rec.wav", "truncated")


def test_shorter_than_one_frame(tmp_path: Path, capsys) -> None:
    wav = write_recording(tmp_path, seconds=0.02)
    code, _, err = run(["replay", str(wav), "--csv", str(tmp_path / "o.csv")], capsys)
    assert code == 2
    assert_one_line_error(err, "rec.wav", "shorter than one frame")


def test_fewer_channels_than_the_array_needs(tmp_path: Path, capsys) -> None:
    wav = tmp_path / "stereo.wav"
    sf.write(wav, np.random.default_rng(0).standard_normal((16000, 2)) * 0.1, 16000)
    (tmp_path / "stereo.toml").write_text(SIDECAR.format(az=0.0))
    code, _, err = run(["replay", str(wav), "--csv", str(tmp_path / "o.csv")], capsys)
    assert code == 2
    assert_one_line_error(err, "stereo.wav", "2 channel", "needs 3")


@pytest.mark.parametrize("fill", [0.0, np.nan, np.inf])
def test_all_zero_or_non_finite_float_wav(tmp_path: Path, capsys, fill: float) -> None:
    x = np.random.default_rng(1).standard_normal((16000, 3)).astype(np.float32) * 0.1
    if fill == 0.0:
        x[:] = 0.0
    else:
        x[8000, 1] = fill
    wav = tmp_path / "float.wav"
    sf.write(wav, x, 16000, subtype="FLOAT")
    (tmp_path / "float.toml").write_text(SIDECAR.format(az=0.0))
    code, _, err = run(["replay", str(wav), "--csv", str(tmp_path / "o.csv")], capsys)
    assert code == 2
    assert_one_line_error(err, "float.wav", "all zero" if fill == 0.0 else "non-finite")


@pytest.mark.parametrize(
    ("array_table", "fragment"),
    [
        ("mics = [[0.1, 0.0], [0.0, 0.1], [-0.1, 0.0]]", "mics"),
        ("mics = [[0.1, 0.0, 0.0]]", "at least 2"),
        (
            "mics = [[0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [-0.1, 0.0, 0.0]]\n"
            "n_channels = 3\nchannels = [0, 1, 7]",
            "7",
        ),
        ("mics = [[0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.1, 0.0, 0.0]]", "coincident"),
        ("mics = 'three'", "mics"),
    ],
)
def test_malformed_sidecar(tmp_path: Path, capsys, array_table: str, fragment: str) -> None:
    wav = write_recording(tmp_path)
    (tmp_path / "rec.toml").write_text(f'[array]\nname = "bad"\n{array_table}\n')
    code, _, err = run(["replay", str(wav), "--csv", str(tmp_path / "o.csv")], capsys)
    assert code == 2
    assert_one_line_error(err, "rec.toml", fragment)


def test_sidecar_toml_syntax_error(tmp_path: Path, capsys) -> None:
    wav = write_recording(tmp_path)
    (tmp_path / "rec.toml").write_text("[array\nmics = \n")
    code, _, err = run(["replay", str(wav), "--csv", str(tmp_path / "o.csv")], capsys)
    assert code == 2
    assert_one_line_error(err, "rec.toml")


def test_unknown_preset(tmp_path: Path, capsys) -> None:
    wav = write_recording(tmp_path)
    code, _, err = run(["replay", str(wav), "--array", "no-such-array", "--csv", "o.csv"], capsys)
    assert code == 2
    assert_one_line_error(err, "no-such-array", "triangle-20cm")


def test_bad_engine_config(tmp_path: Path, capsys) -> None:
    wav = write_recording(tmp_path)
    config = tmp_path / "engine.toml"
    config.write_text("[engine]\nmotion_sigma_samples = -1.0\n")
    code, _, err = run(
        ["replay", str(wav), "--config", str(config), "--csv", str(tmp_path / "o.csv")], capsys
    )
    assert code == 2
    assert_one_line_error(err, "motion_sigma_samples")


def test_engine_config_file_is_applied(tmp_path: Path, capsys) -> None:
    wav = write_recording(tmp_path)
    config = tmp_path / "engine.toml"
    config.write_text("[engine]\nuse_post_filter = false\n")
    out_csv = tmp_path / "o.csv"
    code, _, _ = run(["replay", str(wav), "--config", str(config), "--csv", str(out_csv)], capsys)
    assert code == 0
    reasons = {r["reason"] for r in csv.DictReader(out_csv.open())}
    assert reasons <= {"off", "inactive"} and "off" in reasons


def test_unknown_flag_is_an_argparse_error(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["replay", "x.wav", "--no-such-flag"])
    assert exc.value.code == 2


def test_presets_command_lists_every_preset(capsys) -> None:
    code, out, _ = run(["presets"], capsys)
    assert code == 0
    for name in ("triangle-20cm", "respeaker-usb-v2", "respeaker-6mic", "minidsp-uma8"):
        assert name in out


def test_keep_freed_memory_reuses_freed_arrays() -> None:
    # In a fresh interpreter: the setting is process-wide, and the test suite must not run
    # under replay's allocator policy.
    code = """
import resource, sys
import numpy as np
from sslviz.app.memory import keep_freed_memory

if not keep_freed_memory():
    print("no-mallopt")
    sys.exit(0)

def faults_for_a_fresh_array():
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    a = np.ones(3 << 17)  # 3 MB: 768 pages if the kernel has to hand them out again
    after = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    del a
    return after - before

faults_for_a_fresh_array()  # the heap grows once
print(faults_for_a_fresh_array())
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    if out.stdout.strip() == "no-mallopt":
        pytest.skip("no glibc mallopt on this platform")
    assert int(out.stdout) < 100


@pytest.mark.parametrize(
    "argv",
    [
        ["replay", "x.wav", "--mode", "bogus"],
        ["replay"],
        ["frob"],
        [],
        ["live", "--rate", "fast"],
        ["replay", "x.wav", "--no-such-flag"],
    ],
)
def test_bad_flags_are_one_line_and_exit_2(argv: list[str]) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "sslviz", *argv], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("sslviz: error: "), r.stderr
    assert "--help)" in r.stderr and "usage:" not in r.stderr
