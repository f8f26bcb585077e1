"""The fixed corpus of issue 10's "Why": every case found there that main now handles, built
in code and run through the fuzz contract (:mod:`fuzz_contract`) so it stays handled.

Each case is a recording folder (a bundled recording and its sidecar as ``rec.wav`` and
``rec.toml``, plus what the case adds) and replay's flags; it must be refused with the given
fragment in its one error line, or succeed. Cases that are not fixed are strict xfails.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import scipy.signal
import soundfile as sf
from fuzz_contract import check_csv, run, summary_frames

from sslviz.engine.config import RULES, EngineConfig
from sslviz.files.engine_table import engine_toml
from sslviz.files.sidecar import read_toml
from sslviz.sources import wav

ROOT = Path(__file__).resolve().parents[1]
NAME = "tirot-2m-az075"
SIDECAR = (ROOT / "recordings" / f"{NAME}.toml").read_text()
ARRAY_TABLE = SIDECAR.split("[truth]")[0]


@pytest.fixture
def folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    shutil.copy(ROOT / "recordings" / f"{NAME}.wav", tmp_path / "rec.wav")
    (tmp_path / "rec.toml").write_text(SIDECAR)
    (tmp_path / "sub").mkdir()
    (tmp_path / "link").symlink_to(tmp_path)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def inputs(folder: Path) -> list[Path]:
    return [p for p in folder.iterdir() if p.is_file() and not p.is_symlink()]


def rewrite(path: Path, fmt: str, subtype: str, suffix: str, scale: float = 1.0) -> Path:
    """``rec.wav``'s audio as ``rec.SUFFIX`` in ``fmt``/``subtype`` (times ``scale``)."""
    x, fs = sf.read(path)
    out = path.with_suffix(f".{suffix}")
    sf.write(out, x * scale, fs, format=fmt, subtype=subtype)
    return out  # rec.toml is its sidecar too


def cut(path: Path, fraction: float) -> Path:
    os.truncate(path, int(path.stat().st_size * fraction))
    return path


def config(body: str) -> Callable[[Path], list[str]]:
    def make(folder: Path) -> list[str]:
        (folder / "cfg.toml").write_text(f"[engine]\n{body}\n")
        return ["--config", "cfg.toml"]

    return make


def sidecar(text: str) -> Callable[[Path], list[str]]:
    def make(folder: Path) -> list[str]:
        (folder / "rec.toml").write_text(text)
        return []

    return make


def flags(*argv: str) -> Callable[[Path], list[str]]:
    return lambda folder: list(argv)


def recording(edit: Callable[[Path], Path], *extra: str) -> Callable[[Path], list[str]]:
    """Replace the input by ``edit(rec.wav)``; the flags name the new file first."""

    def make(folder: Path) -> list[str]:
        return ["@" + str(edit(folder / "rec.wav")), *extra]

    return make


def zero_data_size(path: Path) -> Path:
    data = bytearray(path.read_bytes())
    at = data.index(b"data")
    data[at + 4 : at + 8] = bytes(4)
    path.write_bytes(bytes(data))
    return path


def at_10_mhz(path: Path) -> Path:
    """0.1 s of 3-channel audio at 10,000,019 Hz (the resampler took 4.8 GB for such a file)."""
    x = np.random.default_rng(0).standard_normal((1_000_002, 3)) * 0.1
    sf.write(path, x, 10_000_019, subtype="PCM_16")
    return path


def random_bytes(path: Path) -> Path:
    path.write_bytes(np.random.default_rng(1).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    return path


def flac_with_garbage(path: Path) -> Path:
    flac = rewrite(path, "FLAC", "PCM_16", "flac")
    data = bytearray(flac.read_bytes())
    data[len(data) // 2 : len(data) // 2 + 3000] = np.random.default_rng(1).bytes(3000)
    flac.write_bytes(bytes(data))
    return flac


MIC_1E300 = ARRAY_TABLE.replace("mics = [", "mics = [[1e300, 0.0, 0.0], ", 1)
FAR_MICS = "[array]\nmics = [[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [0.0, 100.0, 0.0]]\n"

# (id, builder of the flags, fragment of the error line; None: it must succeed)
REFUSED: list[tuple[str, Callable[[Path], list[str]], str]] = [
    # Data loss
    ("csv-is-wav", flags("--csv", "rec.wav"), "is the input recording"),
    ("csv-is-wav-via-linked-folder", flags("--csv", "link/rec.wav"), "is the input recording"),
    ("csv-is-sidecar", flags("--csv", "rec.toml"), "is the recording's sidecar"),
    ("save-is-wav", flags("--save", "rec.wav"), "is the input recording"),
    ("save-and-csv-one-file", flags("--save", "x", "--csv", "x"), "is also the --csv output"),
    # Output errors
    ("save-to-folder", flags("--save", "sub"), "is a folder"),
    ("save-to-missing-folder", flags("--save", "nope/x.rrd"), "folder nope does not exist"),
    ("save-to-proc", flags("--save", "/proc/x.rrd"), "cannot create files in /proc"),
    ("save-to-dev-full", flags("--save", "/dev/full"), "is a device"),
    ("csv-to-dev-full", flags("--csv", "/dev/full"), "No space left on device"),
    # Inputs
    *[
        (
            f"flac-cut-{int(f * 100)}",
            recording(lambda p, f=f: cut(rewrite(p, "FLAC", "PCM_16", "flac"), f)),
            "rec.flac: ",
        )
        for f in (0.5, 0.75, 0.99)
    ],
    ("flac-garbage-inside", recording(flac_with_garbage), "decoding failed after"),
    *[
        (
            f"{fmt.lower()}-cut-in-half",
            recording(lambda p, a=(fmt, sub, suf): cut(rewrite(p, *a), 0.5)),
            "truncated",
        )
        for fmt, sub, suf in [
            ("RF64", "PCM_16", "wav"),
            ("W64", "PCM_16", "w64"),
            ("WAVEX", "PCM_16", "wav"),
            ("AIFF", "PCM_16", "aiff"),
            ("AU", "PCM_16", "au"),
            ("OGG", "VORBIS", "ogg"),
        ]
    ],
    ("random-bytes", recording(random_bytes), "recognizes no audio format"),
    # Configuration
    ("hop-float", config("hop_samples = 256.0"), "hop_samples = 256.0"),
    ("frame-float", config("frame_samples = 512.5"), "frame_samples = 512.5"),
    ("subwindows-float", config("n_subwindows = 2.5"), "n_subwindows = 2.5"),
    ("speed-nan", config("speed_of_sound_m_s = nan"), "speed_of_sound_m_s = nan"),
    ("noise-window-nan", config("noise_window_s = nan"), "noise_window_s = nan"),
    ("lag-margin-negative", config("lag_margin_samples = -1"), "lag_margin_samples = -1"),
    ("mic-at-1e300", sidecar(MIC_1E300), "1e+300"),
    ("speed-1e-9", config("speed_of_sound_m_s = 1e-9"), "256 MB"),
    ("speed-1", config("speed_of_sound_m_s = 1.0"), "256 MB"),
    ("lag-margin-100000", config("lag_margin_samples = 100000"), "256 MB"),
    ("lag-step-0.001", config("lag_step_samples = 0.001"), "256 MB"),
    ("noise-window-1e9", config("noise_window_s = 1e9"), "256 MB"),
    ("tracker-speed-1e7", config("tracker_max_speed_dps = 1e7"), "256 MB"),
    (
        "mics-100-m-apart",
        lambda f: ["--array", _write(f / "far.toml", FAR_MICS), "--csv", "o"],
        "256 MB",
    ),
    ("rate-10000019", recording(at_10_mhz), "10000019 Hz"),
    ("speed-inf", config("speed_of_sound_m_s = inf"), "speed_of_sound_m_s = inf"),
    ("band-above-nyquist", config("band_hz = [300.0, 9000.0]"), "band_hz = [300.0, 9000.0]"),
    ("gate-nan", config("activity_gate_db = nan"), "activity_gate_db = nan"),
    ("motion-sigma-nan", config("motion_sigma_samples = nan"), "motion_sigma_samples = nan"),
    ("temperature-inf", config("likelihood_temperature = inf"), "likelihood_temperature = inf"),
    ("weighting-phatt", config('weighting = "phatt"'), 'did you mean "phat"'),
    ("mode-papr", config('mode = "papr"'), 'did you mean "paper"'),
    ("chanels", sidecar(ARRAY_TABLE + "chanels = [2, 1, 0]\n"), "did you mean channels"),
    ("arary", sidecar(SIDECAR.replace("[array]", "[arary]")), "arary"),
    ("truht", sidecar(SIDECAR.replace("[truth]", "[truht]")), "truht"),
]


def _write(path: Path, text: str) -> str:
    path.write_text(text)
    return path.name


def argv_of(folder: Path, make: Callable[[Path], list[str]]) -> list[str]:
    extra = make(folder)
    wav = "rec.wav"
    if extra and extra[0].startswith("@"):
        wav, extra = extra[0][1:], extra[1:]
    if "--csv" not in extra and "--save" not in extra:
        extra += ["--csv", "out.csv"]
    return ["replay", wav, *extra]


@pytest.mark.parametrize(
    ("make", "fragment"), [c[1:] for c in REFUSED], ids=[c[0] for c in REFUSED]
)
def test_refused_with_one_line(folder: Path, capfd, make, fragment: str) -> None:
    argv = argv_of(folder, make)
    outcome = run(argv, capfd, inputs(folder))
    assert outcome.code == 2, outcome.err
    assert fragment in outcome.error_line, outcome.error_line


def test_a_closed_pipe_ends_quietly(folder: Path) -> None:
    # `sslviz replay rec.wav --csv /dev/stdout | head -1` gave a BrokenPipeError traceback.
    code = "import sys; from sslviz.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = [sys.executable, "-c", code, "replay", "rec.wav", "--csv", "/dev/stdout", "--quiet"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    assert proc.stdout is not None and proc.stderr is not None
    assert proc.stdout.readline().startswith(b"time_s,frame,")
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait(timeout=60) == 141 and err == b"", err


def test_a_fifo_is_refused_without_hanging(folder: Path) -> None:
    os.mkfifo(folder / "fifo.wav")
    code = "import sys; from sslviz.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = [sys.executable, "-c", code, "replay", "fifo.wav", "--csv", "o.csv"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    result = subprocess.run(argv, capture_output=True, timeout=60, env=env, check=False)
    assert result.returncode == 2 and result.stderr.count(b"\n") == 1, result.stderr
    assert b"is a FIFO" in result.stderr


def test_a_name_that_is_not_utf8(folder: Path, capfd) -> None:
    raw = os.fsencode(folder) + b"/r\xff\x1b[31m.wav"
    with open(raw, "wb") as f:
        f.write(b"RIFF but not really")
    outcome = run(["replay", os.fsdecode(raw), "--csv", "o.csv"], capfd, inputs(folder))
    assert outcome.code == 2 and "r\\xff\\x1b[31m.wav: not a readable" in outcome.error_line


def test_an_unfinalized_data_chunk_is_read(folder: Path, capfd) -> None:
    # A data chunk declaring 0 bytes with 7 s after it was "holds no audio samples".
    zero_data_size(folder / "rec.wav")
    outcome = run(["replay", "rec.wav", "--csv", "o.csv", "--quiet"], capfd, inputs(folder))
    assert outcome.code == 0 and "declares an empty data chunk" in outcome.err, outcome.err
    assert check_csv(folder / "o.csv", summary_frames(outcome.out))


@pytest.mark.parametrize("scale", [1e10, 1e-10])
def test_float_levels_far_out_are_normalized(folder: Path, capfd, scale: float) -> None:
    path = rewrite(folder / "rec.wav", "WAV", "FLOAT", "wav", scale)
    outcome = run(["replay", path.name, "--csv", "o.csv", "--quiet"], capfd, inputs(folder))
    assert outcome.code == 0 and outcome.err.count("sslviz: warning:") == 1, outcome.err
    assert "overflow" not in outcome.err
    rows = check_csv(folder / "o.csv", summary_frames(outcome.out))
    assert sum(r["azimuth_deg"] != "" for r in rows) > len(rows) // 2
    assert "within" in outcome.out  # scored against the sidecar's truth


def test_a_tenth_of_a_degree_runs(folder: Path, capfd) -> None:
    argv = ["replay", "rec.wav", "--csv", "o.csv", *config("azimuth_step_deg = 0.1")(folder)]
    outcome = run(argv, capfd, inputs(folder))
    assert outcome.code == 0, outcome.err
    check_csv(folder / "o.csv", summary_frames(outcome.out))


def test_sidecar_mode_paper_runs_paper(folder: Path, capfd) -> None:
    run(["replay", "rec.wav", "--csv", "paper.csv", "--mode", "paper"], capfd, inputs(folder))
    (folder / "rec.toml").write_text(SIDECAR + '\n[engine]\nmode = "paper"\n')
    outcome = run(["replay", "rec.wav", "--csv", "o.csv"], capfd, inputs(folder))
    assert "mode paper" in outcome.err
    assert (folder / "o.csv").read_bytes() == (folder / "paper.csv").read_bytes()


@pytest.mark.parametrize("name", ["a\\n\\u001b[2Jb", "x\\u202eevil", "bell\\u0007", "p\\u2029q"])
def test_control_characters_in_a_sidecar_name_are_refused(folder: Path, capfd, name) -> None:
    # A newline or ANSI escapes in [array] name went raw into the banner line (found by
    # test_fuzz.py once the banner was checked; fixed in sslviz/files/array.py).
    (folder / "rec.toml").write_text(SIDECAR.replace('name = "', f'name = "{name}', 1))
    outcome = run(["replay", "rec.wav", "--csv", "o.csv"], capfd, inputs(folder))
    assert outcome.code == 2 and "[array] name must be printable" in outcome.error_line
    assert not (folder / "o.csv").exists()


@pytest.mark.parametrize("name", ["tri angle", "mic\\u00a0array", "アレイ", "é-array"])
def test_printable_unicode_names_are_read(folder: Path, capfd, name: str) -> None:
    (folder / "rec.toml").write_text(SIDECAR.replace('name = "triangle-20cm', f'name = "{name}', 1))
    outcome = run(["replay", "rec.wav", "--csv", "o.csv"], capfd, inputs(folder))
    assert outcome.code == 0 and len(outcome.err.splitlines()) == 1, outcome.err
    assert f"array {read_toml(folder / 'rec.toml').array.name} (" in outcome.err


@pytest.mark.parametrize(
    ("rate", "ok"),
    [(7999, False), (8000, True), (384000, True), (384001, False), (10_000_019, False)],
)
def test_header_rates_outside_8_to_384_khz_are_refused(tmp_path: Path, capfd, rate, ok) -> None:
    # 0.1 s at 10,000,019 Hz made the resampler's filter take 11 GB before this check.
    n = max(int(rate * 0.05), 600)
    path = tmp_path / "rec.wav"
    sf.write(path, np.random.default_rng(0).standard_normal((n, 3)) * 0.1, rate, subtype="PCM_16")
    argv = ["replay", str(path), "--array", "triangle-20cm", "--csv", str(tmp_path / "o.csv")]
    outcome = run(argv, capfd, [path])
    if ok:
        assert outcome.code == 0, outcome.err
    else:
        assert outcome.code == 2
        assert f"sample rate of {rate} Hz; sslviz reads 8000..384000 Hz" in outcome.error_line


def test_the_rate_range_is_the_engine_rule() -> None:
    rule = RULES["sample_rate_hz"]
    assert (rule.low, rule.high) == (wav.MIN_RATE_HZ, wav.MAX_RATE_HZ)


@pytest.mark.parametrize("mode", ["paper", "best"])
def test_to_toml_round_trips(tmp_path: Path, mode: str) -> None:
    config_ = EngineConfig.for_mode(mode)
    (tmp_path / "c.toml").write_text(engine_toml(config_))
    read = read_toml(tmp_path / "c.toml").engine_config(EngineConfig.best())
    assert read == config_ and read.mode == mode


def test_live_checks_its_array_before_devices(capfd) -> None:
    outcome = run(["live", "--array", "nope"], capfd, [])
    assert outcome.code == 2 and "nope" in outcome.error_line
    assert "device" not in outcome.error_line


# Low-frequency noise has few degrees of freedom in a 32-ms frame, so its level swings by 2-4 dB
# around its own minimum, past the gate's fixed 2-dB margin (measured: 12-33 % of frames pass
# for white noise low-passed at 300 Hz, 34-74 % for 80-200 Hz band noise, by array).
RUMBLE = pytest.mark.xfail(
    strict=True, reason="issue 10: low-frequency noise still passes the activity gate"
)


@pytest.mark.parametrize(
    ("kind", "array", "n_channels"),
    [
        ("noise", "triangle-20cm", 3),
        ("dc", "triangle-20cm", 3),
        ("noise", "respeaker-usb-v2", 6),
        ("noise", "minidsp-uma8", 8),
        pytest.param("rumble", "triangle-20cm", 3, marks=RUMBLE),
    ],
)
def test_noise_and_dc_alone_are_not_speech(
    tmp_path: Path, capfd, kind: str, array: str, n_channels: int
) -> None:
    rng = np.random.default_rng(0)
    x = rng.standard_normal((5 * 16000, n_channels)) * 0.1
    if kind == "dc":
        x = 0.3 + x * 1e-4
    if kind == "rumble":
        x = scipy.signal.lfilter(*scipy.signal.butter(2, 300 / 8000), x, axis=0)
    sf.write(tmp_path / "rec.wav", x, 16000, subtype="FLOAT")
    argv = [
        "replay",
        str(tmp_path / "rec.wav"),
        "--array",
        array,
        "--csv",
        str(tmp_path / "o.csv"),
        "--quiet",
    ]
    outcome = run(argv, capfd, [tmp_path / "rec.wav"])
    rows = check_csv(tmp_path / "o.csv", summary_frames(outcome.out))
    assert sum(r["active"] == "1" for r in rows) <= 0.05 * len(rows)


# Found by test_fuzz_live.py: --headless alone used to open a disabled Rerun recording, and
# Rerun printed "Recording disabled" WARN lines (with ANSI escapes) on every log call.
def test_headless_alone_prints_only_sslviz_lines(folder: Path) -> None:
    # A fresh interpreter: Rerun's Rust logger writes to fd 2 from its own threads.
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("DISPLAY", None)
    r = subprocess.run(
        [sys.executable, "-m", "sslviz", "replay", "rec.wav", "--headless", "--quiet"],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    for line in r.stderr.splitlines():
        assert line.startswith("sslviz: ") and "\x1b" not in line, r.stderr
