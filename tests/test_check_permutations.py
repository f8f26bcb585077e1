"""Every channel permutation of a bundled real-room recording (2 m, RT60 0.5 s, known truth):
the identity is ok, and every other permutation is named as a channel order or orientation
fault, nothing else, with a fix that replays within 3 points of the true array's accuracy.

On the equilateral triangle every permutation is a rotation or a mirror image, and at 2 m
the room shortens the delays: a swap once read as one mic 4 samples late."""

from __future__ import annotations

import itertools
import json
import re
import shutil
from pathlib import Path

import pytest
import soundfile as sf

from sslviz.cli import main

RECORDING = Path(__file__).resolve().parents[1] / "recordings" / "tirot-2m-az075.wav"


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = main(argv)
    out, _ = capsys.readouterr()
    return code, out


def _accuracy(argv: list[str], capsys: pytest.CaptureFixture[str], tmp_path: Path) -> float:
    code, out = _run(["replay", *argv, "--csv", str(tmp_path / "out.csv"), "--quiet"], capsys)
    assert code == 0, out
    match = re.search(r"accuracy ([0-9.]+) %", out)
    assert match, out
    return float(match.group(1))


def test_every_permutation_is_named_and_fixed(tmp_path: Path, capsys) -> None:
    data, fs = sf.read(RECORDING, dtype="int16")
    true_acc = _accuracy([str(RECORDING)], capsys, tmp_path)
    assert true_acc > 90.0
    for order in itertools.permutations(range(3)):
        wav = tmp_path / f"perm-{''.join(map(str, order))}.wav"
        sf.write(wav, data[:, list(order)], fs, subtype="PCM_16")
        shutil.copy(RECORDING.with_suffix(".toml"), wav.with_suffix(".toml"))
        report_path, fix_path = tmp_path / "report.json", tmp_path / "fix.toml"
        code, out = _run(
            ["check", str(wav), "--json", str(report_path), "--fix", str(fix_path)], capsys
        )
        report = json.loads(report_path.read_text())
        names = {p["check"] for p in report["problems"]}
        if order == (0, 1, 2):
            assert code == 0 and report["ok"], out
            continue
        assert code == 1, (order, out)
        assert names and names <= {"channel_order", "orientation"}, (order, out)
        assert report["fix"] is not None, (order, out)
        fixed_acc = _accuracy([str(wav), "--array", str(fix_path)], capsys, tmp_path)
        assert fixed_acc >= true_acc - 3.0, (order, fixed_acc, true_acc, out)
