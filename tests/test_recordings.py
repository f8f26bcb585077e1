"""The bundled recordings score what the READMEs say.

Each ``recordings/*.wav`` is replayed in best mode through the public CLI (``sslviz replay
--csv``), with its sidecar; the CSV's estimates and truth are scored with
:func:`sslviz.analysis.evaluation.score` on the sidecar's speech spans (``[truth] speech_s``,
ends included), as replay's own summary is. The README's sentence "The bundled recordings (full
image order) score A–B % with best mode ..., median errors C–D°" must hold as printed: every
recording, rounded as printed (0.1), within both ranges, and the ranges' ends reached.
"""

from __future__ import annotations

import csv
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from sslviz.analysis.evaluation import Score, score
from sslviz.cli import main

ROOT = Path(__file__).resolve().parents[1]
RECORDINGS = sorted((ROOT / "recordings").glob("*.wav"))
README_CLAIM = re.compile(
    r"The bundled recordings.{0,40}?score\s+(?P<acc_lo>[\d.]+)–(?P<acc_hi>[\d.]+)\s*%\s+with best"
    r"\s+mode.{0,80}?median\s+errors\s+(?P<med_lo>[\d.]+)–(?P<med_hi>[\d.]+)°",
    re.S,
)
_SCORES: dict[str, Score] = {}


def replay_score(wav: Path, tmp_path: Path) -> Score:
    """Best-mode replay of ``wav`` to CSV, scored on the sidecar's speech spans."""
    if wav.name not in _SCORES:
        out = tmp_path / f"{wav.stem}.csv"
        assert main(["replay", str(wav), "--mode", "best", "--csv", str(out), "--quiet"]) == 0
        with out.open(newline="") as f:
            rows = list(csv.DictReader(f))
        time_s = np.array([float(r["time_s"]) for r in rows])
        azimuth = np.array([float(r["azimuth_deg"] or "nan") for r in rows])
        truth = np.array([float(r["truth_deg"]) for r in rows])
        spans = tomllib.loads(wav.with_suffix(".toml").read_text())["truth"]["speech_s"]
        speech = np.zeros(time_s.shape, dtype=bool)
        for start, end in spans:
            speech |= (time_s >= start) & (time_s <= end)
        _SCORES[wav.name] = score(azimuth, truth, speech)
    return _SCORES[wav.name]


def readme_claim() -> dict[str, float]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    match = README_CLAIM.search(text)
    assert match, "README.md no longer states the bundled recordings' accuracy"
    return {k: float(v) for k, v in match.groupdict().items()}


def test_there_are_bundled_recordings_with_sidecars() -> None:
    assert len(RECORDINGS) == 7
    for wav in RECORDINGS:
        assert "speech_s" in tomllib.loads(wav.with_suffix(".toml").read_text())["truth"]


@pytest.mark.parametrize("wav", RECORDINGS, ids=[p.stem for p in RECORDINGS])
def test_recording_scores_within_the_readme_ranges(wav: Path, tmp_path: Path) -> None:
    claim = readme_claim()
    s = replay_score(wav, tmp_path)
    assert s.n_frames > 200
    assert claim["acc_lo"] <= round(100 * s.accuracy, 1) <= claim["acc_hi"], s.describe()
    assert claim["med_lo"] <= round(s.median_error_deg, 1) <= claim["med_hi"], s.describe()


def test_readme_ranges_are_the_recordings_extremes(tmp_path: Path) -> None:
    claim = readme_claim()
    scores = [replay_score(wav, tmp_path) for wav in RECORDINGS]
    accuracy = [round(100 * s.accuracy, 1) for s in scores]
    median = [round(s.median_error_deg, 1) for s in scores]
    assert (min(accuracy), max(accuracy)) == (claim["acc_lo"], claim["acc_hi"])
    assert (min(median), max(median)) == (claim["med_lo"], claim["med_hi"])


def _recordings_table() -> tuple[list[str], dict[str, list[str]]]:
    """(header cells, {file name: row cells}) of recordings/README.md's table."""
    lines = (ROOT / "recordings" / "README.md").read_text(encoding="utf-8").splitlines()
    header: list[str] = []
    rows: dict[str, list[str]] = {}
    for line in lines:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("| file |"):
            header = cells
        elif line.startswith("| `") and header:
            rows[cells[0].strip("`")] = cells
    return header, rows


def test_recordings_readme_lists_every_recording_and_its_figures(tmp_path: Path) -> None:
    header, rows = _recordings_table()
    assert sorted(rows) == [wav.name for wav in RECORDINGS]
    # Per-recording scores, where the table prints them, must be exactly what replay scores.
    columns = {name: k for k, name in enumerate(header)}
    assert "accuracy" in columns and "median error" in columns, header
    for wav in RECORDINGS:
        s = replay_score(wav, tmp_path)
        row = rows[wav.name]
        assert row[columns["accuracy"]] == f"{100 * s.accuracy:.1f} %", wav.name
        assert row[columns["median error"]] == f"{s.median_error_deg:.1f}°", wav.name
