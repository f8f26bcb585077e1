"""Benchmark the whole live path in real time: virtual device FIFO -> sslviz live -> .rrd file.

A feeder writes speech-like audio (espeak-ng phrases arriving from 40 deg, or noise bursts
without espeak-ng) into the virtual ALSA device of :mod:`sslviz.testing.virtual_mic` at the
real-time rate, in 256-frame blocks. ``sslviz live --save`` captures it through PortAudio, runs
the engine and logs every stage to Rerun (a file sink), exactly as on a robot.

Prints, for the ``sslviz live`` process:

- CPU use as % of one core (user + system time of all its threads, from /proc/PID/stat),
  during capture (steady state) and over the whole run including start-up;
  target <= 25 % during capture;
- latency p50/p99 from the session summary (block arrival in the PortAudio callback -> every
  sink took the frame; includes the 128 ms batching interval); target p99 <= 50 ms + 128 ms;
- input overflows and dropped blocks; target 0.

Run: ``python benchmarks/bench_live.py`` (60 s), or ``--seconds 10`` for a quick look. Needs
PortAudio (libportaudio2) and alsa-lib.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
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

BATCH_MS = 128.0
TARGET_CPU_PCT = 25.0
TARGET_P99_MS = 50.0 + BATCH_MS


def cpu_seconds(pid: int) -> float | None:
    """utime + stime of process ``pid`` (all threads), seconds; None once it has exited."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError):
        return None
    if fields[0] == "Z":  # exited, not yet reaped: its times are no longer meaningful here
        return None
    ticks = os.sysconf("SC_CLK_TCK")
    return (int(fields[11]) + int(fields[12])) / ticks  # fields 14, 15 of stat(5)


def running(pid: int) -> bool:
    """The child has not exited (checked without reaping it, so wait4 still can)."""
    return os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is None


def peak_rss_mib(pid: int) -> float | None:
    """VmHWM (peak resident set) of ``pid``, MiB. (wait4's ru_maxrss is no good here: after
    fork + exec it can report the parent's size from before the exec.)"""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except (FileNotFoundError, ProcessLookupError):
        pass
    return None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="audio to feed (default 60)")
    parser.add_argument("--array", default="triangle-20cm", help="array preset")
    parser.add_argument("--rate", type=int, default=16000, help="capture rate, Hz")
    parser.add_argument("--keep", type=Path, help="keep the recording and .rrd in this folder")
    parser.add_argument("--no-rerun", action="store_true", help="CSV only (engine cost alone)")
    args = parser.parse_args()

    reason = unavailable_reason()
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench-live-"))
    work.mkdir(parents=True, exist_ok=True)
    mic = VirtualMic(work / "vmic")
    reason = reason or device_listed(mic)
    if reason:
        print(f"bench_live: cannot run: {reason}", file=sys.stderr)
        return 2

    g = load_array(args.array)
    audio = speech_array(
        g.positions_m, g.channels, g.n_input_channels, 40.0, args.seconds + 5.0, args.rate
    )
    rrd = work / "live.rrd"
    cmd = [
        sys.executable, "-m", "sslviz", "live", "--device", DEVICE, "--array", args.array,
        "--rate", str(args.rate), "--duration", str(args.seconds), "--latency", "low",
        "--record-dir", str(work / "recordings"), "--csv", str(work / "live.csv"),
    ]  # fmt: skip
    cmd += [] if args.no_rerun else ["--save", str(rrd)]
    env = mic.env()
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("DISPLAY", None)

    print(
        f"bench_live: {args.seconds:g} s of {g.n_input_channels}-ch audio at {args.rate} Hz, "
        f"array {g.describe()}, {'CSV only' if args.no_rerun else 'Rerun --save + CSV'}"
    )
    with FifoFeeder(mic.feed, audio, args.rate) as feeder:
        t_launch = time.monotonic()
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        while feeder.started_at is None and running(proc.pid):
            time.sleep(0.01)
        # Steady state: from 1 s after capture started to the last sample before it ends.
        time.sleep(1.0)
        t0, c0 = time.monotonic(), cpu_seconds(proc.pid)
        t1, c1 = t0, c0
        end_at = feeder.started_at + args.seconds if feeder.started_at else t0
        while running(proc.pid) and time.monotonic() < end_at - 0.3:
            time.sleep(0.25)
            c = cpu_seconds(proc.pid)
            if c is not None:
                t1, c1 = time.monotonic(), c
        rss = None
        while running(proc.pid):  # until it exits: the peak of the final flush counts too
            rss = peak_rss_mib(proc.pid) or rss
            time.sleep(0.02)
        _, status, usage = os.wait4(proc.pid, 0)
        t_end = time.monotonic()
        out = proc.stdout.read().decode()
        err = proc.stderr.read().decode()
        proc.returncode = os.waitstatus_to_exitcode(status)
    mic.cleanup()
    if proc.returncode != 0:
        print(out, err, sep="\n", file=sys.stderr)
        print(f"bench_live: sslviz live failed (exit {proc.returncode})", file=sys.stderr)
        return 1

    steady = 100.0 * (c1 - c0) / max(t1 - t0, 1e-9) if c0 is not None else float("nan")
    total = 100.0 * (usage.ru_utime + usage.ru_stime) / max(t_end - t_launch, 1e-9)
    lat = re.search(r"latency: p50 ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms", out)
    ovf = re.search(r"overflows: (\d+) input overflow\(s\), (\d+) dropped block\(s\)", out)
    frames = re.search(r"frames: (\d+)", out)
    p50, p99, pmax = (float(v) for v in lat.groups()) if lat else (float("nan"),) * 3
    n_ovf, n_drop = (int(v) for v in ovf.groups()) if ovf else (-1, -1)

    def verdict(ok: bool) -> str:
        return "ok" if ok else "OVER TARGET"

    print(f"frames:   {frames.group(1) if frames else '?'}")
    print(
        f"CPU:      {steady:.1f} % of one core during capture ({t1 - t0:.1f} s), "
        f"{total:.1f} % over the whole run incl. start-up ({t_end - t_launch:.1f} s, "
        f"peak RSS {rss or float('nan'):.0f} MiB)  [target <= {TARGET_CPU_PCT:g} %: "
        f"{verdict(steady <= TARGET_CPU_PCT)}]"
    )
    print(
        f"latency:  p50 {p50:.1f} ms, p99 {p99:.1f} ms, max {pmax:.1f} ms (includes the "
        f"{BATCH_MS:g} ms batching)  [target p99 <= {TARGET_P99_MS:g} ms: "
        f"{verdict(p99 <= TARGET_P99_MS)}]"
    )
    print(
        f"overflows: {n_ovf}, dropped blocks: {n_drop}  [target 0: "
        f"{verdict(n_ovf == 0 and n_drop == 0)}]"
    )
    if rrd.exists():
        print(f"rrd:      {rrd.stat().st_size / 1e6:.1f} MB ({rrd})")
    if not args.keep:
        import shutil

        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
