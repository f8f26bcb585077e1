"""``sslviz live`` end to end through real sounddevice/PortAudio, on a virtual ALSA device.

The CLI runs as a subprocess, so ALSA_CONFIG_PATH is set before PortAudio initializes and
SIGINT/SIGKILL can be sent to it. The audio comes from a FIFO fed in real time in 256-frame
blocks (sslviz/testing/virtual_mic.py); the stream uses ``--latency low`` so PortAudio reads
256-frame periods (a larger driver buffer makes the file plugin return stale bytes from a pipe).

Tests that need no device (status line, device choice, errors from a fake PortAudio, the WAV
recorder under SIGKILL) come last and are not marked ``live``.
"""

from __future__ import annotations

import csv
import dataclasses
import os
import re
import signal
import subprocess
import sys
import time
import tomllib
import types
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from sslviz.cli import main
from sslviz.engine.localization import angular_error_deg
from sslviz.errors import SslvizError
from sslviz.files.presets import load_array
from sslviz.sources.wav import open_wav
from sslviz.testing.virtual_mic import (
    DEVICE,
    NARROW_DEVICE,
    RESPEAKER_DEVICE,
    FifoFeeder,
    VirtualMic,
    device_listed,
    speech_array,
    unavailable_reason,
)

REPO = Path(__file__).resolve().parents[1]
AZIMUTH_DEG = 40.0


# --------------------------------------------------------------------------------------------
# Fixtures and helpers


@pytest.fixture(scope="module")
def _portaudio_ok(tmp_path_factory: pytest.TempPathFactory) -> None:
    reason = unavailable_reason()
    if reason is None:
        probe = VirtualMic(tmp_path_factory.mktemp("probe"), fifo=False)
        reason = device_listed(probe)
    if reason is not None:
        pytest.skip(f"live tests need PortAudio and ALSA's file plugin: {reason}")


@pytest.fixture
def vmic(_portaudio_ok: None, tmp_path: Path) -> Iterator[VirtualMic]:
    mic = VirtualMic(tmp_path / "vmic")
    yield mic
    mic.cleanup()


def feed_for(preset: str, rate: int, seconds: float, seed: int = 0) -> np.ndarray:
    g = load_array(preset)
    return speech_array(
        g.positions_m, g.channels, g.n_input_channels, AZIMUTH_DEG, seconds, rate, seed
    )


def live_cmd(record_dir: Path, *args: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "sslviz",
        "live",
        "--record-dir",
        str(record_dir),
        "--latency",
        "low",
        *args,
    ]


def child_env(mic: VirtualMic, **extra: str) -> dict[str, str]:
    env = mic.env()
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("DISPLAY", None)  # never spawn a viewer
    env.update(extra)
    return env


def run_live(
    mic: VirtualMic, cmd: list[str], timeout_s: float = 60.0, **env: str
) -> types.SimpleNamespace:
    """Run ``cmd``; stdout/stderr decoded as is (a ``\r`` stays a ``\r``)."""
    r = subprocess.run(cmd, env=child_env(mic, **env), capture_output=True, timeout=timeout_s)
    return types.SimpleNamespace(
        returncode=r.returncode, stdout=r.stdout.decode(), stderr=r.stderr.decode()
    )


def the_wav(record_dir: Path) -> Path:
    wavs = sorted(record_dir.glob("live-*.wav"))
    assert len(wavs) == 1, wavs
    return wavs[0]


def read_csv(path: Path) -> list[list[str]]:
    with path.open(newline="") as f:
        return list(csv.reader(f))


def rrd_frames(path: Path, entity: str = "/confidence") -> np.ndarray:
    """Frame indices logged on ``entity`` in ``path`` (sorted)."""
    from rerun.chunk import RrdReader

    frames = []
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.entity_path != entity:
            continue
        rb = chunk.to_record_batch()
        if "frame" in rb.schema.names:
            frames.append(rb.column("frame").to_numpy())
    return np.sort(np.concatenate(frames)) if frames else np.zeros(0, dtype=np.int64)


def wait_for_audio(feeder: FifoFeeder, seconds: float, timeout_s: float = 30.0) -> None:
    """Wait until the reader started and ``seconds`` of audio time passed since."""
    t0 = time.monotonic()
    while feeder.started_at is None:
        assert time.monotonic() - t0 < timeout_s, "sslviz live never started reading"
        time.sleep(0.02)
    time.sleep(max(0.0, feeder.started_at + seconds - time.monotonic()))


def error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("sslviz: error:")]


# --------------------------------------------------------------------------------------------
# Live, through PortAudio


@pytest.mark.live
def test_recording_is_exact_and_status_line_shows(vmic: VirtualMic, tmp_path: Path) -> None:
    rate, seconds = 16000, 2.5
    audio = feed_for("triangle-20cm", rate, seconds + 2)
    rec = tmp_path / "rec"
    with FifoFeeder(vmic.feed, audio, rate):
        r = run_live(
            vmic,
            live_cmd(rec, "--device", DEVICE, "--array", "triangle-20cm", "--rate", str(rate),
                     "--duration", str(seconds), "--csv", str(tmp_path / "live.csv")),
            SSLVIZ_STATUS="1",
        )  # fmt: skip
    assert r.returncode == 0, r.stderr
    wav = the_wav(rec)
    got, got_rate = sf.read(str(wav), dtype="int16", always_2d=True)
    assert got_rate == rate
    assert got.shape == (int(seconds * rate), 3)
    np.testing.assert_array_equal(got, audio[: got.shape[0]])
    info = open_wav(wav)  # sslviz's own reader accepts it and agrees
    assert info.n_samples == got.shape[0] and info.subtype == "PCM_16"

    side = tomllib.loads(wav.with_suffix(".toml").read_text())
    assert side["array"]["name"] == "triangle-20cm"
    assert side["recording"]["device"] == DEVICE
    assert side["recording"]["sample_rate_hz"] == rate
    assert side["recording"]["samples"] == got.shape[0]
    assert side["recording"]["overflows"] == 0

    assert "--duration 2.5 s reached" in r.stdout
    assert "overflows: 0 input overflow(s), 0 dropped block(s)" in r.stdout
    assert "latency: p50" in r.stdout and f"wav: {wav}" in r.stdout
    # The status line: \r-rewritten, with azimuth, confidence and per-channel dBFS.
    assert "\r" in r.stderr
    status = [s for s in r.stderr.split("\r") if "in dBFS" in s]
    assert len(status) >= 3, r.stderr
    assert any(f"az  +{AZIMUTH_DEG:.0f}°" in s or "az  +" in s for s in status)
    assert all(" conf " in s and " ovf 0 " in s and " lat " in s for s in status)


@pytest.mark.live
def test_live_estimates_match_replay_of_the_recording(vmic: VirtualMic, tmp_path: Path) -> None:
    # 48 kHz, 6 channels (ReSpeaker layout): the live path resamples in 256-sample blocks,
    # replay in 1-s blocks; both must give the same frames.
    rate, seconds = 48000, 2.5
    audio = feed_for("respeaker-usb-v2", rate, seconds + 2, seed=3)
    rec = tmp_path / "rec"
    live_csv, replay_csv = tmp_path / "live.csv", tmp_path / "replay.csv"
    with FifoFeeder(vmic.feed, audio, rate):
        r = run_live(
            vmic,
            live_cmd(rec, "--device", DEVICE, "--array", "respeaker-usb-v2", "--rate", str(rate),
                     "--duration", str(seconds), "--csv", str(live_csv)),
        )  # fmt: skip
    assert r.returncode == 0, r.stderr
    wav = the_wav(rec)
    np.testing.assert_array_equal(sf.read(str(wav), dtype="int16")[0], audio[: int(seconds * rate)])
    assert main(["replay", str(wav), "--csv", str(replay_csv), "--quiet"]) == 0
    live_rows, replay_rows = read_csv(live_csv), read_csv(replay_csv)
    assert len(live_rows) > 100
    assert live_rows == replay_rows  # every column of every frame, as text
    az = np.array([float(row[2]) for row in live_rows[1:] if row[2]])
    assert np.median(angular_error_deg(az, AZIMUTH_DEG)) < 10


@pytest.mark.live
@pytest.mark.filterwarnings("ignore:RRD file has no footer")  # live .rrd files have none
def test_sigint_stops_cleanly_and_finalizes_files(vmic: VirtualMic, tmp_path: Path) -> None:
    rate = 16000
    audio = feed_for("triangle-20cm", rate, 30)
    rec, rrd, out_csv = tmp_path / "rec", tmp_path / "live.rrd", tmp_path / "live.csv"
    cmd = live_cmd(rec, "--device", DEVICE, "--array", "triangle-20cm", "--rate", str(rate),
                   "--csv", str(out_csv), "--save", str(rrd))  # fmt: skip
    with FifoFeeder(vmic.feed, audio, rate) as feeder:
        proc = subprocess.Popen(cmd, env=child_env(vmic), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)  # fmt: skip
        wait_for_audio(feeder, 2.0)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "Traceback" not in err
    assert "live: interrupted (Ctrl+C)" in out
    # The footer is left out on purpose: the summary says so, Rerun's own WARN is not shown.
    assert "write_footer" not in err and "`rerun rrd optimize` adds one" in out
    for key in ("duration:", "frames:", "overflows:", "latency: p50", "wav:", "csv:", "rrd:"):
        assert key in out, out
    wav = the_wav(rec)
    got = sf.read(str(wav), dtype="int16", always_2d=True)[0]
    assert got.shape[0] >= 1.5 * rate
    np.testing.assert_array_equal(got, audio[: got.shape[0]])
    assert open_wav(wav).n_samples == got.shape[0]
    side = tomllib.loads(wav.with_suffix(".toml").read_text())["recording"]
    assert side["ended"] == "interrupted (Ctrl+C)" and side["samples"] == got.shape[0]
    rows = read_csv(out_csv)[1:]
    frames = rrd_frames(rrd)
    assert len(rows) > 50 and frames.size == len(rows)
    np.testing.assert_array_equal(frames, np.arange(len(rows)))
    # Live series on the same timelines, and the Live tab of the blueprint.
    np.testing.assert_array_equal(rrd_frames(rrd, "/live/latency_ms"), frames)
    assert rrd_frames(rrd, "/live/overflows").size >= len(rows) // 9
    assert rrd_frames(rrd, "/live/level_dbfs/ch2").size >= len(rows) // 9
    from rerun.chunk import RrdReader

    reader = RrdReader(rrd)
    names = []
    for chunk in reader.stream(store=reader.blueprints()[0]).to_chunks():
        rb = chunk.to_record_batch()
        if "ViewBlueprint:display_name" in rb.schema.names:
            names += [n[0] for n in rb.column("ViewBlueprint:display_name").to_pylist() if n]
    assert "latency (ms): block arrival -> sinks, per frame" in names


@pytest.mark.live
@pytest.mark.filterwarnings("ignore:RRD file has no footer")  # live .rrd files have none
def test_sigkill_leaves_readable_wav_and_rrd(vmic: VirtualMic, tmp_path: Path) -> None:
    rate = 16000
    audio = feed_for("triangle-20cm", rate, 30)
    rec, rrd = tmp_path / "rec", tmp_path / "live.rrd"
    cmd = live_cmd(rec, "--device", DEVICE, "--array", "triangle-20cm", "--rate", str(rate),
                   "--save", str(rrd))  # fmt: skip
    with FifoFeeder(vmic.feed, audio, rate) as feeder:
        proc = subprocess.Popen(cmd, env=child_env(vmic), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)  # fmt: skip
        wait_for_audio(feeder, 3.0)
        captured_s = time.monotonic() - feeder.started_at
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    wav = the_wav(rec)
    # soundfile and sslviz's own reader agree on the length; at most ~1 s is missing.
    data = sf.read(str(wav), dtype="int16", always_2d=True)[0]
    info = open_wav(wav)
    assert info.n_samples == data.shape[0] == sf.info(str(wav)).frames
    assert data.shape[0] >= (captured_s - 1.0) * rate
    np.testing.assert_array_equal(data, audio[: data.shape[0]])
    assert tomllib.loads(wav.with_suffix(".toml").read_text())["array"]["name"] == "triangle-20cm"
    # The .rrd reads back up to (about) the last flush: frames 0..n without holes.
    frames = rrd_frames(rrd)
    fps = 16000 / 256
    assert frames.size >= (captured_s - 2.0) * fps, (frames.size, captured_s)
    np.testing.assert_array_equal(frames, np.arange(frames.size))
    # And replay of the cut recording works.
    assert main(["replay", str(wav), "--csv", str(tmp_path / "r.csv"), "--quiet"]) == 0


@pytest.mark.live
def test_device_that_stops_delivering_ends_the_session_cleanly(
    vmic: VirtualMic, tmp_path: Path
) -> None:
    rate = 16000
    audio = feed_for("triangle-20cm", rate, 10)
    rec, out_csv = tmp_path / "rec", tmp_path / "live.csv"
    # The session ends by itself (exit 1, "device lost"), well inside run_live's timeout.
    with FifoFeeder(vmic.feed, audio, rate, stall_after_s=1.5):
        r = run_live(
            vmic,
            live_cmd(rec, "--device", DEVICE, "--array", "triangle-20cm", "--rate", str(rate),
                     "--csv", str(out_csv)),
            timeout_s=30,
        )  # fmt: skip
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert "live: device lost: no audio from the device for" in r.stdout
    wav = the_wav(rec)
    got = sf.read(str(wav), dtype="int16", always_2d=True)[0]
    assert 1.0 * rate <= got.shape[0] <= 2.0 * rate
    np.testing.assert_array_equal(got, audio[: got.shape[0]])
    assert (
        "device lost" in tomllib.loads(wav.with_suffix(".toml").read_text())["recording"]["ended"]
    )
    assert len(read_csv(out_csv)) > 50


@pytest.mark.live
def test_device_named_like_an_array_is_picked_with_its_preset(
    vmic: VirtualMic, tmp_path: Path
) -> None:
    rate = 16000
    audio = feed_for("respeaker-usb-v2", rate, 4)
    rec = tmp_path / "rec"
    with FifoFeeder(vmic.feed, audio, rate):
        r = run_live(
            vmic,
            live_cmd(rec, "--rate", str(rate), "--duration", "1", "--csv", str(tmp_path / "c")),
        )
    assert r.returncode == 0, r.stderr
    assert f"{RESPEAKER_DEVICE}' (128 ch, 44100 Hz), whose name matches preset " in r.stderr, (
        r.stderr
    )
    assert "matches preset respeaker-usb-v2" in r.stderr, r.stderr
    side = tomllib.loads(the_wav(rec).with_suffix(".toml").read_text())
    assert side["array"]["name"] == "respeaker-usb-v2", side
    assert side["recording"]["device"] == RESPEAKER_DEVICE, side
    assert side["recording"]["channels"] == 6, side


@pytest.mark.live
@pytest.mark.filterwarnings("ignore:RRD file has no footer")  # live .rrd files have none
def test_overload_drops_are_counted_logged_and_zero_filled(
    _portaudio_ok: None, tmp_path: Path
) -> None:
    # A regular file as the feed is not paced: PortAudio delivers audio hundreds of times
    # faster than real time, the ring overflows and blocks are dropped.
    mic = VirtualMic(tmp_path / "vmic", fifo=False)
    rate = 16000
    audio = feed_for("triangle-20cm", rate, 30)
    mic.write_raw(audio)
    rec, rrd, out_csv = tmp_path / "rec", tmp_path / "live.rrd", tmp_path / "live.csv"
    r = run_live(
        mic,
        live_cmd(rec, "--device", DEVICE, "--array", "triangle-20cm", "--rate", str(rate),
                 "--duration", "5", "--csv", str(out_csv), "--save", str(rrd)),
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    dropped = int(re.search(r"(\d+) dropped block\(s\)", r.stdout).group(1))
    assert dropped > 0, r.stdout
    assert "warning: at " in r.stderr and "dropped block(s)" in r.stderr
    wav = the_wav(rec)
    side = tomllib.loads(wav.with_suffix(".toml").read_text())["recording"]
    assert side["dropped_blocks"] == dropped and side["dropped_samples_zero_filled"] > 0
    assert side["samples"] == 5 * rate == sf.info(str(wav)).frames
    assert rrd_frames(rrd, "/live/dropped_blocks").size > 0
    from rerun.chunk import RrdReader

    texts = []
    for chunk in RrdReader(rrd).stream().to_chunks():
        if chunk.entity_path == "/events":
            texts += chunk.to_record_batch().column("TextLog:text").to_pylist()
    assert any("dropped (processing fell behind; zero-filled)" in str(t) for t in texts), texts
    replay_csv = tmp_path / "replay.csv"
    assert main(["replay", str(wav), "--csv", str(replay_csv), "--quiet"]) == 0
    assert read_csv(out_csv) == read_csv(replay_csv)


@pytest.mark.live
def test_wrong_channel_count_is_a_one_line_error(vmic: VirtualMic, tmp_path: Path) -> None:
    r = run_live(
        vmic, live_cmd(tmp_path, "--device", NARROW_DEVICE, "--array", "triangle-20cm", "--csv",
                       str(tmp_path / "x.csv"))
    )  # fmt: skip
    assert r.returncode == 2
    lines = error_lines(r.stderr)
    assert len(lines) == 1 and r.stderr.strip().splitlines()[-1] == lines[0], r.stderr
    assert f"{NARROW_DEVICE!r} (2 ch" in lines[0] and "needs 3" in lines[0]
    assert DEVICE in lines[0]  # names a device that would work
    assert not list(tmp_path.glob("live-*.wav"))


@pytest.mark.live
def test_unknown_device_is_a_one_line_error(vmic: VirtualMic, tmp_path: Path) -> None:
    r = run_live(vmic, live_cmd(tmp_path, "--device", "no-such-mic", "--array", "triangle-20cm"))
    assert r.returncode == 2
    lines = error_lines(r.stderr)
    assert len(lines) == 1 and r.stderr.strip().splitlines()[-1] == lines[0], r.stderr
    assert "no input device matches 'no-such-mic'" in lines[0] and DEVICE in lines[0]
    assert NARROW_DEVICE not in lines[0]  # only 2 channels: would not work for 3 mics


@pytest.mark.live
def test_devices_lists_inputs_with_channels_rates_and_presets(vmic: VirtualMic) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "sslviz", "devices"],
        env=child_env(vmic),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()

    def row(name: str) -> list[str]:
        return next(line.lstrip("* ").split() for line in lines if f" {name}" in line)

    # id, channels, default rate, host API, name [, preset]
    assert row(DEVICE)[1:5] == ["128", "44100", "ALSA", DEVICE]
    assert row(NARROW_DEVICE)[1] == "2"
    assert row(RESPEAKER_DEVICE)[4:] == [RESPEAKER_DEVICE, "[respeaker-usb-v2]"]


# --------------------------------------------------------------------------------------------
# No device needed


def test_status_line_format_flags_dead_mics_and_unused_channels() -> None:
    from sslviz.app.progress import Status, format_status

    line = format_status(
        Status(
            elapsed_s=12.34,
            azimuth_deg=45.2,
            confidence=0.81,
            level_dbfs=np.array([-20.0, -31.4, -np.inf, -95.0, -30.0]),
            mic_channels=(1, 2, 3),
            overflows=2,
            dropped=1,
            latency_ms=95.4,
        )
    )
    assert line.startswith("   12.3 s  az  +45°  conf 0.81")
    assert "in dBFS (-20) -31 -99! -95! (-30)" in line
    assert line.endswith("ovf 2  drop 1  lat 95 ms")
    empty = format_status(Status())
    assert "az   --" in empty and "lat --" in empty


@dataclass
class _FakeFlags:
    input_overflow: bool = False


def _fake_sd(devices: list[dict], accept: dict[int, tuple[int, set[int]]]) -> types.ModuleType:
    """A sounddevice stand-in: ``accept[index] = (max channels, rates)``."""

    class PortAudioError(Exception):
        pass

    def check_input_settings(device: int, channels: int, dtype: str, samplerate: float) -> None:
        max_ch, rates = accept[device]
        if channels > max_ch:
            raise PortAudioError("Invalid number of channels")
        if int(samplerate) not in rates:
            raise PortAudioError("Invalid sample rate")

    sd = types.ModuleType("sounddevice")
    sd.PortAudioError = PortAudioError
    sd.query_devices = lambda: devices
    sd.query_hostapis = lambda: [{"name": "ALSA", "default_input_device": 0}]
    sd.default = types.SimpleNamespace(device=[0, 0])
    sd.check_input_settings = check_input_settings
    return sd


def _dev(index: int, name: str, ch: int, rate: float = 48000.0) -> dict:
    return {"index": index, "name": name, "hostapi": 0, "max_input_channels": ch,
            "max_output_channels": 0, "default_samplerate": rate}  # fmt: skip


@pytest.fixture
def fake_devices(monkeypatch: pytest.MonkeyPatch) -> types.ModuleType:
    from sslviz.sources import device as dev

    sd = _fake_sd(
        [
            _dev(0, "HDA Intel PCH: ALC3246 Analog (hw:0,0)", 2, 44100.0),
            _dev(1, "HDMI 0", 0),
            _dev(2, "ReSpeaker 4 Mic Array (UAC1.0): USB Audio (hw:1,0)", 6, 16000.0),
            _dev(3, "miniDSP UMA-8: USB Audio (hw:2,0)", 8, 48000.0),
        ],
        {0: (2, {44100, 48000}), 2: (6, {16000}), 3: (8, {16000, 48000})},
    )
    monkeypatch.setattr(dev, "import_sounddevice", lambda: sd)
    return sd


def test_device_choice_by_name_index_and_preset_table(fake_devices: types.ModuleType) -> None:
    from sslviz.sources import device as dev

    devices = dev.list_input_devices()
    assert [d.index for d in devices] == [0, 2, 3]  # HDMI has no inputs
    assert devices[0].is_default
    assert [d.preset for d in devices] == [None, "respeaker-usb-v2", "minidsp-uma8"]
    assert dev.find_device("respeaker", devices, None).index == 2
    assert dev.find_device("3", devices, None).index == 3
    assert dev.find_device("usb audio", devices, 8).index == 3  # the match with enough ch
    assert dev.auto_device(devices, None).index == 2
    assert dev.auto_device(devices, "minidsp-uma8").index == 3
    assert dev.auto_device(devices, "triangle-20cm") is None
    assert dev.default_device(devices).index == 0
    assert dev.choose_format(devices[2], 6, 16000, devices) == "int16"
    assert dev.parse_latency("low") == "low" and dev.parse_latency("0.05") == 0.05
    with pytest.raises(SslvizError, match="--latency"):
        dev.parse_latency("soon")


def test_device_errors_name_the_devices_that_would_work(fake_devices: types.ModuleType) -> None:
    from sslviz.sources import device as dev

    devices = dev.list_input_devices()
    with pytest.raises(SslvizError) as e:
        dev.check_channels(devices[0], 6, "respeaker-usb-v2", devices)
    msg = str(e.value)
    assert "has 2 input channel(s) but array 'respeaker-usb-v2' needs 6" in msg
    assert "2 'ReSpeaker" in msg and "3 'miniDSP" in msg and "ALC3246" not in msg.split("ch:")[1]
    with pytest.raises(SslvizError, match=r"no input device with index 7"):
        dev.find_device("7", devices, None)
    with pytest.raises(SslvizError) as e:
        dev.choose_format(devices[1], 6, 48000, devices)  # the ReSpeaker does 16 kHz only
    msg = str(e.value)
    assert "cannot capture 6 ch at 48000 Hz" in msg and "it can do 16000 Hz" in msg
    assert "3 'miniDSP" in msg  # another device that can
    assert "\n" not in msg


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--array", "nope"], "unknown array preset 'nope'"),
        (["--config", "missing.toml"], "missing.toml: no such file"),
        (["--rate", "-5"], "--rate must be a positive number of Hz"),
    ],
)
def test_live_checks_its_flags_before_searching_devices(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], flags: list, message: str
) -> None:
    from sslviz.sources import device as dev

    monkeypatch.setattr(dev, "import_sounddevice", lambda: _fake_sd([], {}))  # no device at all
    assert main(["live", "--no-record", "--csv", "x.csv", *flags]) == 2
    err = capsys.readouterr().err
    assert message in err and "no audio input device" not in err
    assert err.count("\n") == 1


def test_missing_portaudio_is_a_one_line_error(monkeypatch: pytest.MonkeyPatch) -> None:
    from sslviz.sources import device as dev

    monkeypatch.setitem(sys.modules, "sounddevice", None)  # import raises ImportError
    with pytest.raises(SslvizError, match="needs PortAudio.*apt-get install libportaudio2"):
        dev.import_sounddevice()


def test_replay_never_imports_sounddevice(tmp_path: Path) -> None:
    code = (
        "import sys; sys.modules['sounddevice'] = None\n"
        "import sslviz.cli, sslviz.app.live, sslviz.sources.device, sslviz.sources.recorder\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr


def test_capture_callback_copies_counts_and_drops_without_blocking() -> None:
    from sslviz.sources.capture import DeviceCapture
    from sslviz.sources.device import DeviceChoice, InputDevice

    choice = DeviceChoice(InputDevice(0, "x", "ALSA", 2, 16000), None, 16000, 2, "int16")
    cap = DeviceCapture(choice, block=4, queue_s=0.0)  # the minimum: 8 slots
    blocks = [np.full((4, 2), k, dtype=np.int16) for k in range(10)]
    for k, b in enumerate(blocks):
        cap._callback(b, 4, None, _FakeFlags(input_overflow=k == 3))
    assert (cap.overflows, cap.dropped_blocks, cap.dropped_samples) == (1, 2, 8)
    got = [cap.get_nowait() for _ in range(8)]
    assert cap.get_nowait() is None
    assert [g.start for g in got] == [4 * k for k in range(8)]
    assert [g.overflow for g in got] == [k == 3 for k in range(8)]
    for k, g in enumerate(got):
        np.testing.assert_array_equal(g.data, blocks[k])
        cap.release(g)
    cap._callback(blocks[9], 4, None, _FakeFlags())
    assert cap.get_nowait().start == 40  # the dropped blocks left a gap of 8 samples


def test_capture_callback_error_aborts_the_stream_and_is_reported() -> None:
    from sslviz.sources.capture import DeviceCapture
    from sslviz.sources.device import DeviceChoice, InputDevice

    choice = DeviceChoice(InputDevice(0, "x", "ALSA", 2, 16000), None, 16000, 2, "int16")
    cap = DeviceCapture(choice, block=4, queue_s=0.0)
    with pytest.raises(RuntimeError):  # sounddevice.CallbackAbort once the stream started
        cap._callback(np.zeros((4, 3), dtype=np.int16), 4, None, _FakeFlags())  # wrong shape
    assert isinstance(cap.error, ValueError)
    assert not cap.active  # never started: the session loop treats it as gone


_KILL_WRITER = """
import sys, time, numpy as np
from sslviz.sources.recorder import WavRecorder
rec = WavRecorder(sys.argv[1], 16000, 3, sys.argv[2], header_every_s=0.5)
n = 0
while True:
    x = (np.arange(n, n + 256 * 3).reshape(-1, 3) % 20000 - 10000)
    rec.write(x.astype(np.int16) if sys.argv[2] == "int16" else (x / 32768).astype(np.float32))
    n += 256 * 3
    if n == 256 * 3 * 100:
        print("written", flush=True)
    time.sleep(0.004)
"""


@pytest.mark.parametrize("dtype", ["int16", "float32"])
def test_recorder_wav_survives_sigkill(tmp_path: Path, dtype: str) -> None:
    path = tmp_path / "k.wav"
    proc = subprocess.Popen(
        [sys.executable, "-c", _KILL_WRITER, str(path), dtype],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    assert proc.stdout.readline().strip() == "written"
    time.sleep(1.3)
    proc.kill()
    proc.wait(10)
    info = open_wav(path)  # declared <= present: accepted
    data = sf.read(str(path), dtype="float64", always_2d=True)[0]
    assert info.n_samples == data.shape[0] == sf.info(str(path)).frames >= 256 * 100
    expect = (np.arange(data.size).reshape(-1, 3) % 20000 - 10000) / 32768
    np.testing.assert_array_equal(data, expect)


@pytest.mark.parametrize(
    "config",
    [
        {"mode": "best"},
        {"mode": "paper"},
        {"mode": "paper", "stages": "bayes"},
        {"mode": "best", "tracker_sigma_deg": 1.5, "band_hz": (200.0, 3000.0)},  # as --config
    ],
    ids=["best", "paper", "paper-bayes", "best-config"],
)
def test_dropped_blocks_are_zero_filled_in_wav_and_engine_alike(
    tmp_path: Path, config: dict
) -> None:
    """Blocks the ring dropped become zeros in the WAV and the pipeline: replay still agrees,
    with no flags, whatever config the session ran (the sidecar's [engine] holds it)."""
    from sslviz.app.live import LiveSession
    from sslviz.app.live_setup import LiveSetup
    from sslviz.app.setup import LiveRequest, Outputs
    from sslviz.app.stop import StopSignal
    from sslviz.engine.config import EngineConfig
    from sslviz.pipeline import Pipeline
    from sslviz.sources.device import DeviceChoice, InputDevice

    rate, block = 16000, 256
    g = load_array("triangle-20cm")
    audio = speech_array(g.positions_m, g.channels, 3, AZIMUTH_DEG, 2.0, rate)
    request = LiveRequest(
        record_dir=tmp_path, outputs=Outputs(csv=tmp_path / "live.csv"), block_samples=block
    )
    choice = DeviceChoice(InputDevice(0, "fake", "ALSA", 3, rate), None, rate, 3, "int16")
    overrides = dict(config)
    engine_config = EngineConfig.for_mode(overrides.pop("mode"))
    if "stages" in overrides:
        engine_config = engine_config.with_stages(overrides.pop("stages"))
    engine_config = dataclasses.replace(engine_config, **overrides)
    setup = LiveSetup(choice, g, engine_config, request)
    session = LiveSession(setup, StopSignal())
    files = session.files
    files.wav_path = tmp_path / "s.wav"
    session.pipeline = Pipeline(g, session.setup.config, rate, files.open_sinks())
    files.open_recorder()
    session.capture = types.SimpleNamespace(overflows=0, dropped_blocks=3)
    lost = {10, 11, 40}  # block indices the ring dropped
    for k in range(audio.shape[0] // block):
        if k not in lost:
            session.staging.take(audio[k * block : (k + 1) * block], k * block, time.monotonic())
    session.staging.flush()
    session.pipeline.finish()
    session.pipeline.close()
    assert files.recorder is not None
    files.recorder.close()
    assert session.staging.gap_samples == 3 * block

    got = sf.read(str(files.wav_path), dtype="int16", always_2d=True)[0]
    expect = audio[: (audio.shape[0] // block) * block].copy()
    for k in lost:
        expect[k * block : (k + 1) * block] = 0
    np.testing.assert_array_equal(got, expect)
    assert main(["replay", str(files.wav_path), "--csv", str(tmp_path / "r.csv"), "--quiet"]) == 0
    assert read_csv(tmp_path / "live.csv") == read_csv(tmp_path / "r.csv")
