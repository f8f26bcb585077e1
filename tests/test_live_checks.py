"""``sslviz live``'s array checks: the streaming checker on synthetic streams, and live end to
end on the virtual ALSA device (a dead channel warned about, the recording checked after)."""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np
import pytest
from test_live import (  # the live tests' device, feeder and helpers
    DEVICE,
    FifoFeeder,
    VirtualMic,
    _portaudio_ok,  # noqa: F401  (fixture vmic needs)
    live_cmd,
    rrd_frames,
    run_live,
    the_wav,
    vmic,  # noqa: F401  (fixture)
)

from sslviz.analysis.check.streaming import EVAL_FRAMES, LiveProblem, StreamingChecker
from sslviz.app.live_checks import LiveChecks
from sslviz.app.progress import StatusLine
from sslviz.cli import build_parser, live_request, main
from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.files.presets import load_array
from sslviz.pipeline import Pipeline
from sslviz.testing.virtual_mic import speech_array

FS = 16000


def stream(preset: str, seconds: float, azimuth_deg: float = 40.0, seed: int = 1) -> np.ndarray:
    """``(n, n_input_channels)`` float speech-like audio from ``azimuth_deg``, as live feeds it
    (int16 / 32768); a fresh copy (the tests break channels in place)."""
    return _stream(preset, seconds, azimuth_deg, seed).astype(np.float64) / 32768.0


@functools.cache
def _stream(preset: str, seconds: float, azimuth_deg: float, seed: int) -> np.ndarray:
    g = load_array(preset)
    n_ch = g.n_input_channels
    return speech_array(g.positions_m, g.channels, n_ch, azimuth_deg, seconds, FS, seed)


def check_stream(
    audio: np.ndarray, geometry: ArrayGeometry, block: int | list[int] = 2048
) -> list[LiveProblem]:
    """Every report of the checker on ``audio``, fed as live feeds it (audio, then frames)."""
    config = EngineConfig.best()
    pipe = Pipeline(geometry, config, FS, [])
    checker = StreamingChecker(geometry, config, FS)
    sizes = block if isinstance(block, list) else [block]
    out, k, i = [], 0, 0
    while k < audio.shape[0]:
        b = audio[k : k + sizes[i % len(sizes)]]
        checker.push_audio(b)
        out += checker.push_frames(pipe.feed(b))
        k, i = k + b.shape[0], i + 1
    assert checker.history == out
    return out


def keys(reports: list[LiveProblem]) -> list[tuple[str, tuple[int, ...], bool]]:
    return [(p.check, p.channels, p.cleared) for p in reports]


@pytest.mark.parametrize(
    ("preset", "azimuth_deg"), [("triangle-20cm", 40.0), ("triangle-20cm", 100.0),
                                ("respeaker-usb-v2", 40.0)],
)  # fmt: skip
def test_clean_stream_reports_nothing(preset: str, azimuth_deg: float) -> None:
    seconds = 9.0 if preset == "respeaker-usb-v2" else 7.0  # the streams other tests use
    assert check_stream(stream(preset, seconds, azimuth_deg), load_array(preset)) == []


def test_dead_channel_is_named_within_10_s_of_its_onset() -> None:
    g = load_array("respeaker-usb-v2")  # mics on channels 1-4: mic 2 is channel 3
    audio = stream("respeaker-usb-v2", 9.0)
    onset_s = 3.0
    audio[int(onset_s * FS) :, 3] = 0.0
    reports = check_stream(audio, g)
    assert keys(reports) == [("dead", (3,), False)], [p.line() for p in reports]
    p = reports[0]
    assert p.status == "fail"
    assert p.message == "mic 2 (channel 3) looks dead (digital silence)"
    assert onset_s < p.time_s <= onset_s + 10.0
    assert p.line() == f"at {p.time_s:.1f} s: check dead (fail): {p.message}"
    # Reported at the end of an evaluation window, on the engine's timeline.
    assert (p.frame_index + 1) % EVAL_FRAMES == 0
    assert p.center_sample == p.frame_index * 256 + 256


def test_clipped_channel_and_dc_offset_are_named() -> None:
    g = load_array("triangle-20cm")
    audio = stream("triangle-20cm", 7.0)
    audio[:, 2] = np.clip(audio[:, 2] * 8.0, -0.5, 0.5)
    audio[:, 0] += 0.08
    found = {(p.check, p.channels) for p in check_stream(audio, g)}
    assert ("clipping", (2,)) in found
    assert ("dc_offset", (0,)) in found
    assert not any(c == "dead" or ch == (1,) for c, ch in found), found


def test_delayed_channel_beyond_the_limit_is_named_on_its_pairs() -> None:
    # From 150 deg pair 0-1 is at its limit (+9.2 of 9.3 samples, 20 cm): 2 samples of
    # buffering on mic 0 put it beyond, inside the engine's lag range (12 samples).
    g = load_array("triangle-20cm")
    audio = stream("triangle-20cm", 7.0, azimuth_deg=150.0)
    assert check_stream(audio, g) == []
    audio[:, 0] = np.roll(audio[:, 0], 2)
    reports = check_stream(audio, g)
    assert keys(reports) == [("delay_limit", (0, 1), False)], [p.line() for p in reports]
    assert reports[0].message.startswith(
        "mics 0-1 (channels 0-1): 100 % of confident delays beyond the physical limit +-9.3"
    )


def test_a_problem_that_goes_away_is_cleared_once() -> None:
    g = load_array("triangle-20cm")
    audio = stream("triangle-20cm", 16.0)
    audio[int(2.1 * FS) : int(8.3 * FS), 1] = 0.0
    reports = check_stream(audio, g)
    assert keys(reports) == [("dead", (1,), False), ("dead", (1,), True)], [
        p.line() for p in reports
    ]
    raised, cleared = reports
    assert raised.time_s < 8.3 < cleared.time_s
    assert cleared.line().startswith(f"at {cleared.time_s:.1f} s: check dead cleared: mic 1")


def test_same_problems_for_any_block_split() -> None:
    g = load_array("respeaker-usb-v2")
    audio = stream("respeaker-usb-v2", 9.0)
    audio[int(1.5 * FS) :, 2] = 0.0  # mic 1 dies
    audio[:, 4] += 0.03  # mic 3 has a DC offset
    first = check_stream(audio, g, 2048)
    assert {(p.check, p.channels) for p in first} == {("dead", (2,)), ("dc_offset", (4,))}
    for block in (320, [1, 999, 5000, 256]):
        assert check_stream(audio, g, block) == first, block


def test_live_reporter_checks_on_a_worker_and_reports_as_the_checker(
    capsys: pytest.CaptureFixture[str],
) -> None:
    g = load_array("respeaker-usb-v2")
    audio = stream("respeaker-usb-v2", 9.0)
    audio[int(1.5 * FS) :, 2] = 0.0
    audio[:, 4] += 0.03
    expected = check_stream(audio, g)
    config = EngineConfig.best()
    checks = LiveChecks(g, config, FS, StatusLine(enabled=False), None)
    pipe = Pipeline(g, config, FS, [])
    for k in range(0, audio.shape[0], 2048):
        checks.feed(audio[k : k + 2048], pipe.feed(audio[k : k + 2048]))
    checks.close()
    lines = capsys.readouterr().err.splitlines()
    assert lines == [f"sslviz: warning: {p.line()}" for p in expected]
    assert checks.checker.history == expected
    assert checks.summary().startswith("checks: 2 problem(s) found; at the end: ")


def test_state_is_bounded_by_the_window() -> None:
    g = load_array("triangle-20cm")
    config = EngineConfig.best()
    checker = StreamingChecker(g, config, FS)
    pipe = Pipeline(g, config, FS, [])
    audio = stream("triangle-20cm", 7.0)[: 3 * FS]
    before = checker._audio.nbytes + checker._peak.nbytes
    for _ in range(3):  # 9 s through a ring of about 6 s
        for k in range(0, audio.shape[0], 4096):
            checker.push_audio(audio[k : k + 4096])
            checker.push_frames(pipe.feed(audio[k : k + 4096]))
    assert checker._audio.nbytes + checker._peak.nbytes == before
    assert checker._carry_corr is not None and checker._carry_corr.shape[0] < 4


# --------------------------------------------------------------------------------------------
# Live, through PortAudio


def rrd_texts(path: Path, entity: str) -> list[str]:
    """The ``TextLog`` lines logged on ``entity`` in ``path``."""
    from rerun.chunk import RrdReader

    texts: list[str] = []
    for chunk in RrdReader(path).stream().to_chunks():
        rb = chunk.to_record_batch()
        if chunk.entity_path == entity and "TextLog:text" in rb.schema.names:
            texts += [t for row in rb.column("TextLog:text").to_pylist() for t in row]
    return texts


@pytest.mark.live
def test_live_warns_of_a_dead_channel_and_its_recording_checks(
    vmic: VirtualMic,  # noqa: F811
    tmp_path: Path,
) -> None:
    rate, seconds = 16000, 6.0
    g = load_array("respeaker-usb-v2")
    audio = speech_array(g.positions_m, g.channels, g.n_input_channels, 40.0, seconds + 2, rate)
    audio[:, 3] = 0  # mic 2 (channel 3) dead from the start
    rec, rrd = tmp_path / "rec", tmp_path / "live.rrd"
    with FifoFeeder(vmic.feed, audio, rate):
        r = run_live(
            vmic,
            live_cmd(rec, "--device", DEVICE, "--array", "respeaker-usb-v2", "--rate",
                     str(rate), "--duration", str(seconds), "--save", str(rrd)),
        )  # fmt: skip
    assert r.returncode == 0, r.stderr
    warnings = [line for line in r.stderr.splitlines() if "check dead" in line]
    assert len(warnings) == 1, r.stderr
    head, at, rest = warnings[0].partition("sslviz: warning: at ")
    assert head == "" and rest.endswith(
        " s: check dead (fail): mic 2 (channel 3) looks dead (digital silence)"
    )
    assert float(rest.split(" s:")[0]) <= 10.0
    assert "checks: 1 problem(s) found; at the end: dead: mic 2 (channel 3)" in r.stdout
    # The Live tab's line, on the timeline.
    frames = rrd_frames(rrd, "/live/checks")
    assert frames.size == 1 and (frames[0] + 1) % EVAL_FRAMES == 0
    assert rrd_texts(rrd, "/live/checks") == [warnings[0].removeprefix("sslviz: warning: ")]
    # The recording it wrote checks afterwards, and names the same channel.
    report = tmp_path / "report.json"
    assert main(["check", str(the_wav(rec)), "--json", str(report)]) == 1
    problems = json.loads(report.read_text())["problems"]
    assert {"check": "dead", "status": "fail", "channels": [3]}.items() <= problems[0].items()


def test_no_check_turns_the_live_checks_off() -> None:
    assert live_request(build_parser().parse_args(["live"])).check is True
    assert live_request(build_parser().parse_args(["live", "--no-check"])).check is False
