"""``--serve``: a replay keeps serving over gRPC until Ctrl+C (or SIGTERM), says where, and a
second process reads the frames back from it.

Rerun's flags have no port option (sslviz mirrors ``rr.script_add_args``, which has none, and
no environment variable sets it), so the server is on Rerun's default port 9876: the tests
skip when something else holds it. The reader is ``rerun download`` (Rerun's own CLI, a gRPC
client of the server's ``/proxy`` endpoint): the Python SDK of 0.41 has no reader for it. The
download never ends while the server lives, so the test reads its growing file until it holds
as many rows as the replay's own ``--save`` file, which the replay finalizes before it waits.
Loopback only; each served replay takes a few seconds.
"""

from __future__ import annotations

import collections
import contextlib
import os
import queue
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace
from typing import IO

import pytest

from sslviz.cli import main
from sslviz.sinks.rerun.session import GRPC_PORT, WEB_PORT, serve_hint
from sslviz.testing.virtual_mic import (
    FifoFeeder,
    VirtualMic,
    device_listed,
    unavailable_reason,
)

ROOT = Path(__file__).resolve().parent.parent
RECORDINGS = ROOT / "recordings"
NAME = "tirot-2m-az075"
FRAMES = 374  # frames of that recording (its summary's "frames: 374")
GUARD_S = 60.0  # a hung process fails the test after this long; no duration is asserted
SSLVIZ = [sys.executable, "-m", "sslviz"]
RERUN_DOWNLOAD = [sys.executable, "-m", "rerun", "download"]  # Rerun's CLI, in its wheel
STILL_SERVING = "sslviz: replay done; still serving Rerun until Ctrl+C (or SIGTERM)"


def port_free(port: int) -> bool:
    with socket.socket() as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


@pytest.fixture
def rec(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A bundled recording and its sidecar in ``tmp_path`` (the cwd): ``tmp_path/rec.wav``."""
    shutil.copy(RECORDINGS / f"{NAME}.wav", tmp_path / "rec.wav")
    shutil.copy(RECORDINGS / f"{NAME}.toml", tmp_path / "rec.toml")
    monkeypatch.chdir(tmp_path)
    return tmp_path / "rec.wav"


def _frames_with_an_estimate(wav: Path) -> int:
    out = wav.with_name("estimates.csv")
    assert main(["replay", str(wav), "--csv", str(out), "--quiet"]) == 0
    rows = out.read_text().splitlines()[1:]
    out.unlink()
    assert len(rows) == FRAMES
    return sum(row.split(",")[2] != "" for row in rows)


class Lines:
    """The lines of a child's pipe, read by a thread, so that waiting on them can be bounded."""

    def __init__(self, stream: IO[str]) -> None:
        self.lines: list[str] = []
        self._queue: queue.Queue[str | None] = queue.Queue()
        threading.Thread(target=self._pump, args=(stream,), daemon=True).start()

    def _pump(self, stream: IO[str]) -> None:
        for line in stream:
            self._queue.put(line.rstrip("\n"))
        self._queue.put(None)

    def until(self, text: str) -> list[str]:
        """Every line up to the first that starts with ``text``, or up to the end of the
        pipe; fails at the guard."""
        deadline = time.monotonic() + GUARD_S
        while not any(line.startswith(text) for line in self.lines):
            try:
                line = self._queue.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                pytest.fail(f"no line {text!r} within {GUARD_S:.0f} s: {self.lines}")
            if line is None:
                self._queue.put(None)  # for rest()
                break
            self.lines.append(line)
        return self.lines

    def rest(self) -> list[str]:
        """Every line, once the child has exited."""
        while (line := self._queue.get(timeout=GUARD_S)) is not None:
            self.lines.append(line)
        return self.lines


def rows_by_entity(path: Path) -> collections.Counter[str]:
    """Rows per entity path of the recording in an .rrd (complete or still growing)."""
    from rerun.chunk import RrdReader

    rows: collections.Counter[str] = collections.Counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a growing download has no footer yet
        for chunk in RrdReader(path).stream().to_chunks():
            rows[chunk.entity_path] += chunk.num_rows
    return rows


def has_footer(path: Path) -> bool:
    from rerun.chunk import RrdReader

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        RrdReader(path)
    return not any("no footer" in str(w.message) for w in caught)


@contextlib.contextmanager
def download(folder: Path) -> Iterator[subprocess.Popen[bytes]]:
    """``rerun download`` of the served stream into ``folder/output.rrd`` (its name for a
    /proxy URL), as a second process; stopped at the end."""
    folder.mkdir()
    proc = subprocess.Popen(
        [*RERUN_DOWNLOAD, "-o", str(folder), f"rerun+http://127.0.0.1:{GRPC_PORT}/proxy"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        yield proc
    finally:
        proc.terminate()
        proc.wait(timeout=GUARD_S)


def read_back(
    path: Path, expected: collections.Counter[str], reader: subprocess.Popen[bytes]
) -> collections.Counter[str]:
    """The rows of the growing download once they are ``expected``, or all it got when it
    ended (or at the guard)."""
    deadline = time.monotonic() + GUARD_S
    rows: collections.Counter[str] = collections.Counter()
    while time.monotonic() < deadline:
        ended = reader.poll() is not None
        if path.exists():
            try:
                rows = rows_by_entity(path)
            except Exception:  # noqa: BLE001 - a message half written as we read
                rows = collections.Counter()
        if rows == expected or ended:
            break
        time.sleep(0.2)
    return rows


@pytest.mark.parametrize(
    ("stop", "how"),
    [(signal.SIGINT, "interrupted (Ctrl+C)"), (signal.SIGTERM, "terminated (SIGTERM)")],
    ids=["SIGINT", "SIGTERM"],
)
def test_a_served_replay_is_read_back_over_grpc_until_stopped(
    rec: Path, stop: signal.Signals, how: str
) -> None:
    if not port_free(GRPC_PORT):
        pytest.skip(f"port {GRPC_PORT} is taken")
    folder = rec.parent
    proc = subprocess.Popen(
        [*SSLVIZ, "replay", "rec.wav", "--serve", "--headless", "--save", "out.rrd"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        cwd=folder,
    )
    assert proc.stdout is not None and proc.stderr is not None
    out, err = Lines(proc.stdout), Lines(proc.stderr)
    try:
        lines = err.until(STILL_SERVING)
        if lines[-1:] != [STILL_SERVING]:  # the pipe closed: it exited
            if any(f"port {GRPC_PORT} is taken" in line for line in lines):
                pytest.skip(f"port {GRPC_PORT} was taken meanwhile")
            pytest.fail(f"the replay exited before serving: {lines}")
        # Where it serves, before the replay; the summary is out before it waits.
        assert lines[0] == serve_hint(headless=True)
        assert f":{GRPC_PORT}/proxy" in lines[0]
        summary = out.until("rrd: out.rrd")
        assert summary[0].startswith(f"frames: {FRAMES} ")
        # The file is finalized (footer) and in place while the server runs.
        assert proc.poll() is None
        assert has_footer(folder / "out.rrd")
        assert [p.name for p in folder.iterdir() if p.name.endswith(".tmp")] == []
        saved = rows_by_entity(folder / "out.rrd")
        # One row per frame with an estimate (the CSV's non-blank azimuths), and a static.
        assert saved["/azimuth/estimate"] == _frames_with_an_estimate(rec) + 1
        # A second process reads every row back over gRPC: what the file holds.
        with download(folder / "dl") as reader:
            served = read_back(folder / "dl" / "output.rrd", saved, reader)
        assert served == saved
        assert proc.poll() is None  # still serving after a viewer came and went
    finally:
        if proc.poll() is None:
            proc.send_signal(stop)
    assert proc.wait(timeout=GUARD_S) == 0
    errors = err.rest()
    assert errors[-1] == f"sslviz: stopped serving: {how}"
    assert "Traceback" not in "\n".join(errors)
    assert out.rest() == summary  # nothing more on stdout


def test_a_taken_port_is_one_line_and_no_file(rec: Path, capfd: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as holder:
        holder.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # past TIME_WAIT
        try:
            holder.bind(("0.0.0.0", GRPC_PORT))
        except OSError:
            pytest.skip(f"port {GRPC_PORT} is taken")
        holder.listen()
        code = main(["replay", "rec.wav", "--serve", "--headless", "--save", "o.rrd"])
    out, err = capfd.readouterr()
    assert code == 2, err
    assert err.splitlines() == [
        f"sslviz: error: --serve: port {GRPC_PORT} is taken (Address already in use); "
        "another sslviz or Rerun is serving: stop it, or push to it with --connect"
    ]
    assert sorted(p.name for p in rec.parent.iterdir()) == ["rec.toml", "rec.wav"]


def test_the_serve_hint_names_the_ports_served() -> None:
    host = socket.gethostname()
    grpc = f"rerun+http://{host}:{GRPC_PORT}/proxy"
    assert serve_hint(headless=True) == (
        f"sslviz: serving Rerun on all interfaces; viewer: rerun --connect {grpc}"
    )
    browser = f"http://{host}:{WEB_PORT}/?url=rerun%2Bhttp%3A%2F%2F{host}%3A{GRPC_PORT}%2Fproxy"
    assert serve_hint(headless=False).endswith(f" ; browser: {browser}")


@pytest.fixture
def live_mic(tmp_path: Path) -> Iterator[VirtualMic]:
    """The virtual ALSA device of test_live (skips where it cannot work)."""
    reason = unavailable_reason() or device_listed(VirtualMic(tmp_path / "probe", fifo=False))
    if reason is not None:
        pytest.skip(f"live tests need PortAudio and ALSA's file plugin: {reason}")
    mic = VirtualMic(tmp_path / "vmic")
    yield mic
    mic.cleanup()


def run_served_live(mic: VirtualMic, record_dir: Path, *flags: str) -> SimpleNamespace:
    """``sslviz live --serve --headless`` for 1.5 s of speech from the virtual device."""
    from test_live import DEVICE, feed_for, live_cmd, run_live

    rate = 16000
    with FifoFeeder(mic.feed, feed_for("triangle-20cm", rate, 4), rate):
        return run_live(
            mic,
            live_cmd(record_dir, "--device", DEVICE, "--array", "triangle-20cm", "--rate",
                     str(rate), "--duration", "1.5", "--serve", "--headless", *flags),
        )  # fmt: skip


@pytest.mark.live
def test_live_says_where_it_serves_and_that_it_stops_with_the_session(
    live_mic: VirtualMic, tmp_path: Path
) -> None:
    from test_live import the_wav

    if not port_free(GRPC_PORT):
        pytest.skip(f"port {GRPC_PORT} is taken")
    r = run_served_live(live_mic, tmp_path / "rec")
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    assert serve_hint(headless=True) in r.stderr.splitlines()
    assert r.stdout.splitlines()[-1] == (
        "serve: the server stops with the session (a connected viewer keeps what it received; "
        f"`sslviz replay {the_wav(tmp_path / 'rec')} --serve` serves it again)"
    )


@pytest.mark.live
def test_live_on_a_taken_port_is_one_line_and_leaves_no_file(
    live_mic: VirtualMic, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    with socket.socket() as holder:
        holder.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            holder.bind(("0.0.0.0", GRPC_PORT))
        except OSError:
            pytest.skip(f"port {GRPC_PORT} is taken")
        holder.listen()
        r = run_served_live(
            live_mic, out / "rec", "--csv", str(out / "o.csv"), "--save", str(out / "o.rrd")
        )
    assert r.returncode == 2
    assert r.stderr.splitlines()[-1].startswith(f"sslviz: error: --serve: port {GRPC_PORT}")
    assert "Traceback" not in r.stderr
    assert list(out.iterdir()) == []  # no WAV, sidecar, CSV or .rrd, not even a temporary one
