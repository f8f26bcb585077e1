"""Soak test of ``sslviz live`` on the virtual ALSA device: N sessions of S seconds in a row.

Each session is a fresh ``sslviz live --duration S --save --csv`` process reading the virtual
device of :mod:`sslviz.testing.virtual_mic`, fed in real time as in ``bench_live.py``. Prints
per session: the exit status (a signal as ``-N``, e.g. -11 for a segfault, which a shell shows
as 139), RSS growth during capture (VmRSS at the end minus at 1 s in, MiB), peak RSS, input
overflows and dropped blocks, latency p99, and whether the driver would not close the stream;
then one line of counts. Target (issue 10): every session exit 0, 0 drops, 0 crashes.

Run: ``python benchmarks/bench_soak.py --sessions 50 --seconds 3``. Needs PortAudio
(libportaudio2) and alsa-lib.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # this tree's sslviz, not whichever checkout is installed

from sslviz.files.presets import load_array  # noqa: E402
from sslviz.testing.virtual_mic import (  # noqa: E402
    DEVICE,
    FifoFeeder,
    VirtualMic,
    device_listed,
    speech_array,
    unavailable_reason,
)

NOT_CLOSED = "did not close the stream"


@dataclass
class Session:
    status: int  # exit code, or -signal
    rss_growth_mib: float
    peak_rss_mib: float
    overflows: int
    drops: int
    p99_ms: float
    not_closed: bool
    seconds: float
    err_tail: str

    @property
    def ok(self) -> bool:
        return self.status == 0 and self.overflows == 0 and self.drops == 0


def proc_status_mib(pid: int, key: str) -> float | None:
    """``key`` (VmRSS, VmHWM) of ``pid`` from /proc/PID/status, MiB; None once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1]) / 1024
    except (FileNotFoundError, ProcessLookupError):
        pass
    return None


def running(pid: int) -> bool:
    """Not exited yet (checked without reaping, so /proc stays readable until wait4)."""
    return os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is None


def one_session(work: Path, k: int, args: argparse.Namespace) -> Session:
    g = load_array(args.array)
    audio = speech_array(
        g.positions_m, g.channels, g.n_input_channels, 40.0, args.seconds + 5.0, args.rate, seed=k
    )
    folder = work / f"s{k:03d}"
    folder.mkdir()
    mic = VirtualMic(folder / "vmic")
    cmd = [
        sys.executable, "-m", "sslviz", "live", "--device", DEVICE, "--array", args.array,
        "--rate", str(args.rate), "--duration", str(args.seconds), "--latency", "low",
        "--record-dir", str(folder / "recordings"), "--csv", str(folder / "live.csv"),
        "--save", str(folder / "live.rrd"),
    ]  # fmt: skip
    env = mic.env()
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("DISPLAY", None)
    t0 = time.monotonic()
    with FifoFeeder(mic.feed, audio, args.rate) as feeder:
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        while feeder.started_at is None and running(proc.pid):
            time.sleep(0.01)
        time.sleep(min(1.0, args.seconds / 3))
        rss_start = proc_status_mib(proc.pid, "VmRSS")
        rss_end = peak = None
        end_at = (feeder.started_at or time.monotonic()) + args.seconds
        while running(proc.pid):
            if time.monotonic() < end_at - 0.1:
                rss_end = proc_status_mib(proc.pid, "VmRSS") or rss_end
            peak = proc_status_mib(proc.pid, "VmHWM") or peak
            time.sleep(0.02)
        try:
            out_b, err_b = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            out_b, err_b = proc.communicate()
    mic.cleanup()
    out, err = out_b.decode(errors="replace"), err_b.decode(errors="replace")
    lat = re.search(r"latency: p50 ([\d.]+) ms, p99 ([\d.]+) ms", out)
    ovf = re.search(r"overflows: (\d+) input overflow\(s\), (\d+) dropped block\(s\)", out)
    n_ovf, n_drop = (int(v) for v in ovf.groups()) if ovf else (-1, -1)
    growth = rss_end - rss_start if rss_end is not None and rss_start is not None else math_nan()
    if not args.keep:
        shutil.rmtree(folder, ignore_errors=True)
    return Session(
        status=proc.returncode,
        rss_growth_mib=growth,
        peak_rss_mib=peak if peak is not None else math_nan(),
        overflows=n_ovf,
        drops=n_drop,
        p99_ms=float(lat.group(2)) if lat else math_nan(),
        not_closed=NOT_CLOSED in err,
        seconds=time.monotonic() - t0,
        err_tail=err.strip().splitlines()[-1] if err.strip() else "",
    )


def math_nan() -> float:
    return float("nan")


def describe_status(status: int) -> str:
    if status >= 0:
        return f"exit {status}"
    name = signal.Signals(-status).name if -status in signal.valid_signals() else "?"
    return f"killed by {name} (shell: {128 - status})"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=20, help="sessions in a row (default 20)")
    parser.add_argument("--seconds", type=float, default=3.0, help="each session's length")
    parser.add_argument("--array", default="triangle-20cm", help="array preset")
    parser.add_argument("--rate", type=int, default=16000, help="capture rate, Hz")
    parser.add_argument("--keep", action="store_true", help="keep each session's files")
    args = parser.parse_args()

    work = Path(tempfile.mkdtemp(prefix="bench-soak-"))
    reason = unavailable_reason()
    probe = VirtualMic(work / "probe")
    reason = reason or device_listed(probe)
    probe.cleanup()
    if reason:
        print(f"bench_soak: cannot run: {reason}", file=sys.stderr)
        return 2
    print(f"bench_soak: {args.sessions} sessions of {args.seconds:g} s, array {args.array}, "
          f"{args.rate} Hz, --save + --csv, files in {work}")  # fmt: skip
    sessions = []
    for k in range(args.sessions):
        s = one_session(work, k, args)
        sessions.append(s)
        print(
            f"session {k + 1:3d}: {describe_status(s.status):28s} RSS {s.rss_growth_mib:+5.1f} "
            f"MiB (peak {s.peak_rss_mib:4.0f}), overflows {s.overflows}, drops {s.drops}, "
            f"p99 {s.p99_ms:6.1f} ms{', stream not closed' if s.not_closed else ''} "
            f"[{s.seconds:.1f} s]" + ("" if s.status == 0 else f"  stderr: {s.err_tail[:120]}"),
            flush=True,
        )
    crashes = sum(s.status < 0 or s.status >= 128 for s in sessions)
    print(
        f"total: {len(sessions)} sessions, {sum(s.status == 0 for s in sessions)} exit 0, "
        f"{crashes} crashed (signal), {sum(s.status > 0 for s in sessions)} other exit, "
        f"{sum(s.drops > 0 or s.overflows > 0 for s in sessions)} with drops/overflows "
        f"({sum(max(s.drops, 0) for s in sessions)} blocks dropped), "
        f"{sum(s.not_closed for s in sessions)} with the stream not closed; "
        f"{sum(s.ok for s in sessions)} clean"
    )
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if all(s.ok for s in sessions) else 1


if __name__ == "__main__":
    sys.exit(main())
