"""``sslviz check`` through main(argv): report lines, exit codes 0/1/2, the JSON, --fix."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from sslviz.analysis.check.report import CHECK_NAMES
from sslviz.cli import main
from sslviz.files.sidecar import read_toml

RECORDINGS = Path(__file__).resolve().parents[1] / "recordings"
CLEAN = RECORDINGS / "tirot-1m-az030.wav"


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def copy_recording(tmp_path: Path, order: list[int] | None = None, name: str = "rec") -> Path:
    """The bundled 1 m recording and its sidecar, its channels reordered (``wav[:, c] =
    original[:, order[c]]``)."""
    data, fs = sf.read(CLEAN, dtype="int16")
    if order is not None:
        data = data[:, order]
    path = tmp_path / f"{name}.wav"
    sf.write(path, data, fs, subtype="PCM_16")
    shutil.copy(CLEAN.with_suffix(".toml"), path.with_suffix(".toml"))
    return path


def replay_accuracy(argv: list[str], capsys: pytest.CaptureFixture[str], tmp_path: Path) -> float:
    code, out, _ = run(["replay", *argv, "--csv", str(tmp_path / "out.csv"), "--quiet"], capsys)
    assert code == 0
    match = re.search(r"accuracy ([0-9.]+) %", out)
    assert match, out
    return float(match.group(1))


def test_a_clean_recording_exits_0_with_one_line_per_check(tmp_path: Path, capsys) -> None:
    out_json = tmp_path / "report.json"
    code, out, err = run(["check", str(CLEAN), "--json", str(out_json)], capsys)
    assert code == 0, out
    lines = out.splitlines()
    for name in CHECK_NAMES:
        (line,) = [x for x in lines if re.match(rf"^ok\s+{name}\s", x)]
        assert line
    assert lines[-1].startswith("check: ok")
    assert json.loads(out_json.read_text()) == {"ok": True, "problems": [], "fix": None}


def test_swapped_channels_exit_1_and_the_fix_replays_as_the_true_array(
    tmp_path: Path, capsys
) -> None:
    swapped = copy_recording(tmp_path, [1, 0, 2])
    out_json, out_fix = tmp_path / "report.json", tmp_path / "fixed.toml"
    code, out, _ = run(
        ["check", str(swapped), "--json", str(out_json), "--fix", str(out_fix)], capsys
    )
    assert code == 1, out
    assert re.search(r"^fail\s+channel_order\s", out, re.M), out
    report = json.loads(out_json.read_text())
    assert set(report) == {"ok", "problems", "fix"}
    assert report["ok"] is False
    for problem in report["problems"]:
        assert set(problem) == {"check", "status", "channels", "message"}
        assert problem["check"] in CHECK_NAMES and problem["status"] in ("warn", "fail")
        assert all(isinstance(c, int) for c in problem["channels"])
    order = [p for p in report["problems"] if p["check"] == "channel_order"]
    assert order and set(order[0]["channels"]) == {0, 1}
    assert report["fix"]["channels"] == [1, 0, 2]
    assert np.array(report["fix"]["mics"]).shape == (3, 3)
    fixed = read_toml(out_fix).array
    assert fixed is not None and fixed.channels == (1, 0, 2)

    truth_acc = replay_accuracy([str(CLEAN)], capsys, tmp_path)
    wrong_acc = replay_accuracy([str(swapped)], capsys, tmp_path)
    fixed_acc = replay_accuracy([str(swapped), "--array", str(out_fix)], capsys, tmp_path)
    assert wrong_acc < truth_acc - 30
    assert fixed_acc >= truth_acc - 3


def test_truth_flag_overrides_the_sidecar(tmp_path: Path, capsys) -> None:
    # The recording's talker is at 30 deg; told 150 deg, the front looks turned.
    code, out, _ = run(["check", str(CLEAN), "--truth", "150"], capsys)
    assert code == 1
    assert "truth static at 150.0 deg" in out
    assert re.search(r"^fail\s+orientation\s", out, re.M), out


def test_fix_without_a_problem_writes_the_declared_array(tmp_path: Path, capsys) -> None:
    out_fix = tmp_path / "same.toml"
    code, _, _ = run(["check", str(CLEAN), "--fix", str(out_fix)], capsys)
    assert code == 0
    declared = read_toml(CLEAN.with_suffix(".toml")).array
    fixed = read_toml(out_fix).array
    assert declared is not None and fixed is not None
    np.testing.assert_allclose(fixed.positions_m, declared.positions_m)
    assert fixed.channels == declared.channels


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["check", "missing.wav"], "missing.wav"),
        (["check", "{rec}", "--json", "{rec}"], "is the input recording"),
        (["check", "{rec}", "--fix", "{toml}"], "is the recording's sidecar"),
        (["check", "{rec}", "--json", "{dir}/a.json", "--fix", "{dir}/a.json"], "also the"),
        (["check", "{rec}", "--truth", "nan"], "--truth"),
        (["check", "{rec}", "--array", "no-such-preset"], "no-such-preset"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, capsys, argv: list[str], fragment: str
) -> None:
    rec = copy_recording(tmp_path)
    before = rec.read_bytes(), rec.with_suffix(".toml").read_bytes()
    values = {"rec": str(rec), "toml": str(rec.with_suffix(".toml")), "dir": str(tmp_path)}
    argv = [a.format(**values) for a in argv]
    code, out, err = run(argv, capsys)
    assert code == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("sslviz: error: "), err
    assert fragment in lines[0]
    assert (rec.read_bytes(), rec.with_suffix(".toml").read_bytes()) == before
    assert not (tmp_path / "a.json").exists()


def test_a_rate_other_than_the_sidecar_says_is_named(tmp_path: Path, capsys) -> None:
    rec = copy_recording(tmp_path)
    sidecar = rec.with_suffix(".toml")
    text = sidecar.read_text().replace("[recording]\n", "[recording]\nsample_rate_hz = 48000\n")
    assert "sample_rate_hz = 48000" in text
    sidecar.write_text(text)
    code, out, _ = run(["check", str(rec)], capsys)
    assert code == 1
    assert re.search(r"^fail\s+rate\s.*48000 Hz", out, re.M), out
