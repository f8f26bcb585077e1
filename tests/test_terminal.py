"""Strings from files and devices reach the terminal escaped: one line stays one line."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from sslviz.cli import main
from sslviz.errors import printable

REC = Path(__file__).resolve().parents[1] / "recordings" / "tirot-1m-az030.wav"


def test_printable_escapes_controls_and_undecodable_bytes_only() -> None:
    assert printable("mic array 1, 20 cm — ok") == "mic array 1, 20 cm — ok"
    assert printable("a\nb\x1b[31m\t") == "a\\nb\\x1b[31m\\t"
    assert printable(b"rec-\xff.wav".decode("utf-8", "surrogateescape")) == "rec-\\xff.wav"
    assert printable(printable("x\ny")) == printable("x\ny") == "x\\ny"


def test_a_sidecar_array_name_with_controls_is_refused_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    wav = tmp_path / "evil.wav"
    shutil.copy(REC, wav)
    sidecar = REC.with_suffix(".toml").read_text()
    start = sidecar.index('name = "') + len('name = "')
    end = sidecar.index('"', start)
    sidecar = sidecar[:start] + "tri\\nangle\\u001b[2J" + sidecar[end:]
    wav.with_suffix(".toml").write_text(sidecar)
    assert main(["replay", str(wav), "--csv", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "\x1b" not in err and "tri\\nangle\\x1b[2J" in err, err


def test_a_file_name_with_controls_cannot_break_the_banner(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    wav = tmp_path / "a\x1b[2Jb.wav"
    shutil.copy(REC, wav)
    shutil.copy(REC.with_suffix(".toml"), wav.with_suffix(".toml"))
    assert main(["replay", str(wav), "--csv", str(tmp_path / "o.csv")]) == 0
    err = capsys.readouterr().err
    banner = [line for line in err.splitlines() if line.startswith("sslviz: a")]
    assert len(banner) == 1 and "a\\x1b[2Jb.wav" in banner[0], err
    assert "\x1b" not in err


def test_an_error_naming_a_strange_file_stays_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "a\nb\x1b[31m.wav"
    assert main(["replay", str(missing), "--csv", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "\x1b" not in err and "a\\nb\\x1b[31m.wav" in err
