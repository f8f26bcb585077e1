"""The command line's contract on any input, checked for one run of ``sslviz.cli.main``.

A run either succeeds (exit 0, a summary on stdout, a CSV with a header and one row per frame,
azimuths in (-180, 180] or empty) or refuses (exit 2, exactly one ``sslviz: error:`` line, the
last on stderr, after at most the banner and ``sslviz: warning:`` lines). Never a traceback,
never an input file changed, never a temporary file left behind, and the peak resident memory
grows by less than :data:`RSS_GROWTH_LIMIT_KB`.
"""

from __future__ import annotations

import csv
import hashlib
import re
import resource
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import pytest

from sslviz.cli import main

RSS_GROWTH_LIMIT_KB = 1024 * 1024  # 1 GiB (ru_maxrss is in KiB on Linux)
CSV_HEAD = ["time_s", "frame", "azimuth_deg", "confidence", "accepted", "reason", "active"]


@dataclass(frozen=True)
class Outcome:
    code: int
    out: str
    err: str

    @property
    def error_line(self) -> str:
        return self.err.splitlines()[-1] if self.err else ""


def sha256_files(paths: Iterable[Path]) -> dict[Path, str]:
    """sha256 of each path that is a regular file (links followed), by path."""
    hashes = {}
    for path in paths:
        if path.is_file():
            hashes[path] = hashlib.sha256(path.read_bytes()).hexdigest()
    return hashes


def run(argv: Sequence[str], capfd: pytest.CaptureFixture[str], inputs: Iterable[Path]) -> Outcome:
    """``main(argv)`` with fd-level capture; checks the contract above and returns the outcome.

    ``inputs``: every file the run may read and must not change (hashed before and after).
    """
    inputs = list(inputs)
    folders = {p.parent for p in inputs}
    temps_before = {t for folder in folders for t in folder.glob(".*.tmp")}
    before = sha256_files(inputs)
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    capfd.readouterr()
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code if isinstance(exc.code, int) else 2
    out, err = capfd.readouterr()
    outcome = Outcome(code, out, err)
    growth = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss_before
    assert growth < RSS_GROWTH_LIMIT_KB, f"peak RSS grew by {growth} KiB: {argv}"
    assert "Traceback" not in err and "Traceback" not in out, (argv, err)
    assert sha256_files(inputs) == before, f"an input changed: {argv}"
    temps_after = {t for folder in folders for t in folder.glob(".*.tmp")}
    assert temps_after == temps_before, f"temporary files left: {temps_after - temps_before}"
    assert code in (0, 2), (argv, code, err)
    if code == 2:
        check_refusal(err, argv)
    else:
        check_stderr_of_success(err, argv)
    return outcome


def check_refusal(err: str, argv: Sequence[str]) -> None:
    """Exactly one ``sslviz: error:`` line, the last; before it the banner or warnings only."""
    lines = err.splitlines()
    errors = [line for line in lines if line.startswith("sslviz: error: ")]
    assert len(errors) == 1, (argv, err)
    assert lines[-1] == errors[0], (argv, err)
    for line in lines[:-1]:
        assert line.startswith("sslviz: ") and "\x1b" not in line, (argv, err)


def check_stderr_of_success(err: str, argv: Sequence[str]) -> None:
    for line in err.splitlines():
        assert line.startswith("sslviz: ") and not line.startswith("sslviz: error"), (argv, err)
        assert "\x1b" not in line, (argv, err)


def summary_frames(out: str) -> int:
    """The frame count of replay's summary line ``frames: N (...)``."""
    match = re.search(r"^frames: (\d+) \(", out, re.MULTILINE)
    assert match, out
    return int(match.group(1))


def check_csv(path: Path, n_frames: int) -> list[dict[str, str]]:
    """``path`` parses as CSV: the header, one row per frame (0..n-1), azimuths in range."""
    with path.open(newline="") as f:
        table = list(csv.reader(f))
    assert table, f"{path} is empty"
    header, body = table[0], table[1:]
    assert header[: len(CSV_HEAD)] == CSV_HEAD, header
    assert len(body) == n_frames, (len(body), n_frames)
    rows = [dict(zip(header, row, strict=True)) for row in body]
    for k, row in enumerate(rows):
        assert int(row["frame"]) == k
        az = row["azimuth_deg"]
        assert az == "" or -180.0 < float(az) <= 180.0, az
        if "truth_deg" in row and row["truth_deg"]:
            assert -180.0 < float(row["truth_deg"]) <= 180.0, row["truth_deg"]
    times = [float(row["time_s"]) for row in rows]
    assert times == sorted(times)
    return rows
