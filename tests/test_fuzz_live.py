"""Fuzzing ``sslviz live`` (issue 10, items 4 and 6) on the virtual ALSA device.

Each example draws flags (device names, arrays, configs, rates, blocks, latencies, durations,
outputs, record folders), a feed (noise, silence, DC, clipping or random samples, with the
array's channel count or another) and, for a session without a finite duration, when to send
Ctrl+C. ``sslviz live`` runs as a subprocess (ALSA_CONFIG_PATH must be set before PortAudio
starts) and is held to :mod:`fuzz_contract`'s rules: exit 0 with its summary and well-formed
files, or exit 2 with exactly one ``sslviz: error:`` line; never a traceback, never a signal,
never an input changed, never a temporary file left, and never a hang: every run ends within
its bounded time or the test fails.

A subprocess costs a few seconds, so CI runs a handful of examples (derandomized: the same
ones every run); ``SSLVIZ_FUZZ_SCALE=N`` runs N times as many and ``SSLVIZ_FUZZ_RANDOM=1``
new ones each run, as in ``test_fuzz.py``.
"""

from __future__ import annotations

import math
import os
import re
import resource
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fuzz_contract import (
    RSS_GROWTH_LIMIT_KB,
    check_csv,
    check_refusal,
    check_stderr_of_success,
    sha256_files,
)
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from sslviz.engine.config import MODES, STAGES
from sslviz.files.presets import load_array
from sslviz.testing.virtual_mic import (
    DEVICE,
    NARROW_DEVICE,
    RESPEAKER_DEVICE,
    FifoFeeder,
    VirtualMic,
    device_listed,
    unavailable_reason,
)

REPO = Path(__file__).resolve().parents[1]
SCALE = int(os.environ.get("SSLVIZ_FUZZ_SCALE", "1"))
FUZZ = settings(
    deadline=None,
    derandomize=os.environ.get("SSLVIZ_FUZZ_RANDOM") != "1",
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
# How long a run may take beyond its audio: start-up (imports, PortAudio's enumeration) on a
# loaded 2-core machine takes up to ~10 s; a run past this is a hang.
GRACE_S = 45.0
# After Ctrl+C a session must be gone within this.
STOP_S = 20.0

# Arrays with the device channels they need.
ARRAYS = ["triangle-20cm", "square-4mic-10cm", "respeaker-usb-v2", "minidsp-uma8", "arr.toml",
          "garbage.toml", "cfg.toml", "nope", "nope.toml", "sub", ""]  # fmt: skip
DEVICES = [DEVICE, DEVICE, NARROW_DEVICE, RESPEAKER_DEVICE, "nope", "", "0", "-1", "99999",
           "sslviz", "SSLVIZFEED", "\x1b[31mred", "feed\nline", "\u202egnp"]  # fmt: skip
RATES = ["16000", "16000", "48000", "44100", "8000", "22050", "383987", "0", "-16000", "7999",
         "384001", "abc", "16000.5", "1e4", ""]  # fmt: skip
BLOCKS = ["256", "64", "1000", "1", "0", "-5", "1000000000", "x", "2.5"]
LATENCIES = ["low", "low", "low", "high", "0", "-1", "0.001", "1e9", "nan", "inf", "x"]
DURATIONS = ["0.3", "0.5", "0.8", "0", "-1", "nan", "inf", "x", "1e-9", "1e9", None]
CONFIGS = ["cfg.toml", "garbage.toml", "arr.toml", "nope.toml", "sub"]
OUTPUT_PLACES = ["out", "sub", "nope/x", "file.txt/x", "/dev/full", "/dev/null", "cfg.toml",
                 "arr.toml", "same"]  # fmt: skip
RECORD_DIRS = ["rec", "rec", "sub", ".", "file.txt", "nope/deeper", "/proc/sslviz", None]
FEEDS = ["noise", "noise", "silence", "dc", "clip", "random"]

CONFIG_TEXT = "[engine]\nmode = 'paper'\nhop_samples = 128\n"
ARRAY_TEXT = """[array]
name = "triangle-20cm"
mics = [[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]]
"""


@pytest.fixture(scope="module")
def _portaudio_ok(tmp_path_factory: pytest.TempPathFactory) -> None:
    reason = unavailable_reason()
    if reason is None:
        reason = device_listed(VirtualMic(tmp_path_factory.mktemp("probe"), fifo=False))
    if reason is not None:
        pytest.skip(f"live fuzzing needs PortAudio and ALSA's file plugin: {reason}")


# Half the examples draw from values that should work, so that sessions really run.
GOOD = {
    "--device": [DEVICE, RESPEAKER_DEVICE, "sslvizfeed"],
    "--array": ["triangle-20cm", "square-4mic-10cm", "respeaker-usb-v2", "arr.toml"],
    "--mode": list(MODES),
    "--stages": list(STAGES),
    "--config": ["cfg.toml"],
    "--rate": ["16000", "48000", "44100", "8000", "22050", "383987"],
    "--block": ["256", "64", "1000"],
    "--latency": ["low"],
    "--duration": ["0.3", "0.5", "0.8", None],
    "outputs": ["out", "/dev/null"],
    "record": ["rec", ".", "sub", None],
}
ANY = {
    "--device": DEVICES,
    "--array": ARRAYS,
    "--mode": list(MODES),
    "--stages": list(STAGES),
    "--config": CONFIGS,
    "--rate": RATES,
    "--block": BLOCKS,
    "--latency": LATENCIES,
    "--duration": DURATIONS,
    "outputs": OUTPUT_PLACES,
    "record": RECORD_DIRS,
}


@st.composite
def live_cases(draw: st.DrawFn) -> dict[str, Any]:
    pool = GOOD if draw(st.booleans()) else ANY
    flags: list[str] = []
    # (flag, one time in how many it is left out; 0: never given unless drawn 0)
    for flag, leave_out in (("--device", 6), ("--array", 4), ("--rate", 4)):
        if draw(st.integers(0, leave_out - 1)):
            flags += [flag, draw(st.sampled_from(pool[flag]))]
    for flag in ("--mode", "--stages", "--config", "--block"):
        if draw(st.integers(0, 3)) == 0:
            flags += [flag, draw(st.sampled_from(pool[flag]))]
    flags += ["--latency", draw(st.sampled_from(pool["--latency"]))]
    duration = draw(st.sampled_from(pool["--duration"]))
    if duration is not None:
        flags += ["--duration", duration]
    for flag, suffix in (("--csv", ".csv"), ("--save", ".rrd")):
        if draw(st.integers(0, 2)) == 0:
            place = draw(st.sampled_from(pool["outputs"]))
            if place == "same":
                place = "same.out"  # both outputs to one file
            elif "." not in Path(place).name and place not in ("sub", "/dev/full", "/dev/null"):
                place += suffix
            flags += [flag, place]
    if draw(st.integers(0, 2)) == 0:
        flags.append("--headless")
    record = draw(st.sampled_from(pool["record"]))
    flags += ["--no-record"] if record is None else ["--record-dir", record]
    return {
        "flags": flags,
        "feed": draw(st.sampled_from(FEEDS)),
        "feed_channels": draw(st.sampled_from([None, None, None, 1, 2, 8])),
        "interrupt_after_s": draw(st.sampled_from([0.3, 0.8, 1.5])),
        "seed": draw(st.integers(0, 2**16)),
    }


def flag_value(flags: list[str], flag: str) -> str | None:
    """The last value given to ``flag`` (argparse keeps the last), else None."""
    values = [flags[k + 1] for k, f in enumerate(flags[:-1]) if f == flag]
    return values[-1] if values else None


def as_number(text: str | None) -> float | None:
    try:
        return float(text) if text is not None else None
    except ValueError:
        return None


def feed_audio(case: dict[str, Any], rate_hz: int, seconds: float) -> np.ndarray:
    """``(n, channels)`` int16 for the FIFO: the case's content, ``seconds`` long."""
    array = flag_value(case["flags"], "--array") or "triangle-20cm"
    try:
        channels = load_array(array).n_input_channels
    except Exception:  # noqa: BLE001 - not a preset: any layout will do
        channels = 3
    channels = case["feed_channels"] or channels
    n = int(rate_hz * seconds)
    rng = np.random.default_rng(case["seed"])
    kind = case["feed"]
    if kind == "noise":
        x = rng.standard_normal((n, channels)) * 3000
    elif kind == "silence":
        x = np.zeros((n, channels))
    elif kind == "dc":
        x = np.full((n, channels), 8000.0)
    elif kind == "clip":
        x = np.where(rng.random((n, channels)) < 0.5, -32768.0, 32767.0)
    else:
        x = rng.integers(-32768, 32768, (n, channels)).astype(np.float64)
    return np.clip(x, -32768, 32767).astype(np.int16)


def scratch_inputs(folder: Path) -> list[Path]:
    (folder / "cfg.toml").write_text(CONFIG_TEXT)
    (folder / "arr.toml").write_text(ARRAY_TEXT)
    (folder / "garbage.toml").write_bytes(b"\x00\xff[[[ = nan\n")
    (folder / "file.txt").write_text("not a folder\n")
    (folder / "sub").mkdir()
    return [folder / n for n in ("cfg.toml", "arr.toml", "garbage.toml", "file.txt")]


@contextmanager
def scratch() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="sslviz-fuzz-live-") as folder:
        yield Path(folder)


def run_session(mic: VirtualMic, folder: Path, case: dict[str, Any]) -> tuple[int, str, str, bool]:
    """Run the case; (exit status, stdout, stderr, whether Ctrl+C was sent). Fails on a hang."""
    flags = case["flags"]
    rate = as_number(flag_value(flags, "--rate"))
    rate_hz = int(rate) if rate is not None and rate.is_integer() and 8000 <= rate <= 384000 else 0
    asked = as_number(flag_value(flags, "--duration"))
    duration = asked if asked is not None and 0 < asked <= 5 else 0.0  # 0: until Ctrl+C
    bounded = duration > 0
    seconds = (duration if bounded else case["interrupt_after_s"]) + 3.0
    env = mic.env()
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("DISPLAY", None)  # never a viewer
    cmd = [sys.executable, "-m", "sslviz", "live", *flags]
    interrupted = False
    # The feed runs at the rate asked for (the device's own when none is: 44.1 kHz here).
    with FifoFeeder(mic.feed, feed_audio(case, rate_hz or 44100, seconds), rate_hz or 44100) as fd:
        proc = subprocess.Popen(
            cmd, cwd=folder, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        start = time.monotonic()
        limit = start + GRACE_S + duration
        while proc.poll() is None and time.monotonic() < limit:
            reading_since = fd.started_at
            late = reading_since is not None and (
                time.monotonic() > reading_since + case["interrupt_after_s"]
            )
            if not bounded and late:
                proc.send_signal(signal.SIGINT)
                interrupted = True
                limit = time.monotonic() + STOP_S
                break
            time.sleep(0.02)
        try:
            out, err = proc.communicate(timeout=max(limit - time.monotonic(), 0.1))
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
            pytest.fail(
                f"live did not end within its time ({'after Ctrl+C' if interrupted else ''}): "
                f"{flags}\n{err.decode(errors='replace')[-2000:]}"
            )
    return proc.returncode, out.decode(errors="replace"), err.decode(errors="replace"), interrupted


@pytest.mark.live
@settings(FUZZ, max_examples=5 * SCALE)
@given(case=live_cases())
def test_fuzzed_live_sessions(_portaudio_ok: None, case: dict[str, Any]) -> None:
    flags = case["flags"]
    with scratch() as folder:
        inputs = scratch_inputs(folder)
        mic = VirtualMic(folder / "vmic")
        named = {flag_value(flags, f) for f in ("--array", "--config")}
        outputs = {flag_value(flags, f) for f in ("--csv", "--save")}
        inputs = [p for p in inputs if p.name in named or p.name not in outputs]
        before = sha256_files(inputs)
        try:
            code, out, err, interrupted = run_session(mic, folder, case)
        finally:
            mic.cleanup()
        event(f"exit {code}{' after Ctrl+C' if interrupted else ''}")
        assert "Traceback" not in err and "Traceback" not in out, (flags, err)
        assert code in (0, 2), (flags, code, err[-2000:])
        assert sha256_files(inputs) == before, f"an input changed: {flags}"
        temps = [p for p in folder.rglob(".*.tmp")]
        assert not temps, f"temporary files left: {temps}"
        children_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        assert children_kb < RSS_GROWTH_LIMIT_KB, f"a live run took {children_kb} KiB"
        if code == 2:
            check_refusal(err, flags)
            event(err.splitlines()[-1].split(":")[2].strip()[:30])
            return
        check_stderr_of_success(err, flags)
        check_session_files(folder, flags, out)


def check_session_files(folder: Path, flags: list[str], out: str) -> None:
    """A session that exited 0: its summary, its CSV, and its recording with a sidecar."""
    match = re.search(r"^frames: (\d+)", out, re.MULTILINE)
    assert match, out
    n_frames = int(match.group(1))
    csv_flag = flag_value(flags, "--csv")
    if csv_flag is not None and (folder / csv_flag).is_file():
        check_csv(folder / csv_flag, n_frames)
    record_dir = flag_value(flags, "--record-dir")
    if "--no-record" in flags or record_dir is None:
        assert not list(folder.rglob("live-*.wav")), "--no-record wrote a WAV"
        return
    wavs = sorted((folder / record_dir).glob("live-*.wav"))
    assert len(wavs) == 1, (wavs, out)
    side = tomllib.loads(wavs[0].with_suffix(".toml").read_text())
    assert side["recording"]["samples"] >= 0 and "engine" in side
    assert math.isfinite(float(side["recording"]["sample_rate_hz"]))


@pytest.mark.live
def test_a_session_that_cannot_record_leaves_no_csv_temporary(_portaudio_ok: None) -> None:
    # Found by the fuzzer: --record-dir naming a file failed after the CSV's temporary file was
    # opened, and left it behind.
    flags = ["--device", DEVICE, "--rate", "16000", "--latency", "low", "--duration", "0.3",
             "--csv", "out.csv", "--record-dir", "file.txt"]  # fmt: skip
    case = {"flags": flags, "feed": "noise", "feed_channels": None, "interrupt_after_s": 0.3}
    case["seed"] = 0
    with scratch() as folder:
        scratch_inputs(folder)
        mic = VirtualMic(folder / "vmic")
        try:
            code, _, err, _ = run_session(mic, folder, case)
        finally:
            mic.cleanup()
        assert code == 2 and "file.txt" in err.splitlines()[-1], err
        check_refusal(err, case["flags"])
        assert not list(folder.rglob(".*.tmp")) and not (folder / "out.csv").exists()


@pytest.mark.live
def test_a_session_without_duration_ends_on_ctrl_c(_portaudio_ok: None) -> None:
    # The harness's Ctrl+C path, every run (the derandomized examples may not draw it).
    flags = ["--device", DEVICE, "--array", "triangle-20cm", "--rate", "48000", "--latency",
             "low", "--csv", "out.csv", "--record-dir", "rec"]  # fmt: skip
    case = {"flags": flags, "feed": "noise", "feed_channels": None, "interrupt_after_s": 0.8}
    case["seed"] = 1
    with scratch() as folder:
        scratch_inputs(folder)
        mic = VirtualMic(folder / "vmic")
        try:
            code, out, err, interrupted = run_session(mic, folder, case)
        finally:
            mic.cleanup()
        assert interrupted and code == 0, err
        assert "live: interrupted (Ctrl+C)" in out
        check_stderr_of_success(err, flags)
        check_session_files(folder, flags, out)
