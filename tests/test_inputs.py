"""Bad or unusual input files: one true line and exit 2, never a traceback, never a changed input.

Every container libsndfile writes here is cut, corrupted, replaced by a FIFO or a directory,
given a name that is not UTF-8, or scaled far out of full scale; replay must say what is true
of it (or read it, with one warning, where the audio is there and whole).
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from conftest import TRIANGLE_M, delayed_noise, far_field_arrivals

from sslviz.cli import main
from sslviz.engine.geometry import ArrayGeometry
from sslviz.errors import SslvizError, printable
from sslviz.sources import paths
from sslviz.sources import wav as wav_source
from sslviz.sources.wav import check_content, open_wav, read_blocks

ROOT = Path(__file__).resolve().parents[1]
SIDECAR = """[array]
name = "triangle-20cm"
mics = [[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]]
channels = [0, 1, 2]

[truth]
azimuth_deg = 60.0
"""
FS = 16000
# (format, subtype, suffix, rate): every container libsndfile writes that can hold 3 channels.
CONTAINERS = [
    ("WAV", "PCM_16", "wav", FS),
    ("WAV", "FLOAT", "wav", FS),
    ("WAV", "ULAW", "wav", FS),
    ("WAVEX", "PCM_24", "wav", FS),
    ("RF64", "PCM_16", "wav", FS),
    ("W64", "FLOAT", "w64", FS),
    ("AIFF", "PCM_16", "aiff", FS),
    ("AU", "PCM_16", "au", FS),
    ("NIST", "PCM_16", "nist", FS),
    ("OGG", "VORBIS", "ogg", FS),
    ("OGG", "OPUS", "opus", 48000),
    ("FLAC", "PCM_16", "flac", FS),
    ("FLAC", "PCM_24", "flac", FS),
    ("CAF", "PCM_16", "caf", FS),
    ("MAT4", "PCM_16", "mat", FS),
    ("VOC", "PCM_16", "voc", FS),  # 2 channels at most: a 2-mic array (see write)
    ("AVR", "PCM_16", "avr", FS),
    ("WVE", "ALAW", "wve", 8000),  # mono only, as SVX
    ("SVX", "PCM_16", "svx", FS),  # mono only: no array can run on it, but a cut is refused
]
PAIR_SIDECAR = """[array]
name = "pair-20cm"
mics = [[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0]]
channels = [0, 1]
"""


def signal(seconds: float = 2.0, fs: int = FS) -> np.ndarray:
    """``(n, 3)`` noise from 60 deg at the triangle, peak about 0.4."""
    arrivals = far_field_arrivals(ArrayGeometry(TRIANGLE_M), 60.0, fs=fs) + 30
    return delayed_noise(arrivals, int(seconds * fs), seed=3)


def write(path: Path, x: np.ndarray, fs: int = FS, **kwargs: str) -> Path:
    """``x`` to ``path`` with the triangle's sidecar; stereo- and mono-only formats get their
    first 1 or 2 channels (and a 2-mic sidecar)."""
    limit = {"VOC": 2, "AVR": 2, "WVE": 1, "SVX": 1}.get(kwargs.get("format", ""), x.shape[1])
    sf.write(path, x[:, :limit], fs, **kwargs)
    path.with_suffix(".toml").write_text(SIDECAR if limit >= 3 else PAIR_SIDECAR)
    return path


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def replay(path: Path | str, capsys: pytest.CaptureFixture[str], *flags: str) -> tuple[int, str]:
    out_csv = Path(os.fsdecode(path)).parent / "out.csv"
    code = main(["replay", os.fsdecode(path), "--csv", str(out_csv), "--quiet", *flags])
    return code, capsys.readouterr().err


def replay_process(
    path: bytes | Path, tmp_path: Path, *flags: str | Path
) -> subprocess.CompletedProcess[bytes]:
    """Replay in a fresh interpreter: its real fd 2, with what C libraries print there."""
    flags = flags or ("--quiet",)
    code = "import sys; from sslviz.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = [sys.executable, "-c", code, "replay", path, "--csv", tmp_path / "out.csv", *flags]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(argv, capture_output=True, timeout=60, env=env, check=False)


def assert_refused(code: int, err: str, *fragments: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, err
    assert len(lines) == 1, err
    assert lines[0].startswith("sslviz: error: "), err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


# --- truncation and corruption, in every container ------------------------------------------


@pytest.mark.parametrize(("fmt", "subtype", "suffix", "fs"), CONTAINERS[:-2])
def test_every_container_reads_whole(tmp_path, capsys, fmt, subtype, suffix, fs) -> None:
    path = write(tmp_path / f"rec.{suffix}", signal(fs=fs), fs, format=fmt, subtype=subtype)
    code, err = replay(path, capsys)
    assert code == 0, err
    pair = "sslviz: warning: array 'pair-20cm': all mics are collinear"
    assert err == "" or (fmt in ("VOC", "AVR") and err.startswith(pair) and err.count("\n") == 1), (
        err
    )


@pytest.mark.parametrize("fraction", [0.5, 0.75, 0.99])
@pytest.mark.parametrize(("fmt", "subtype", "suffix", "fs"), CONTAINERS)
def test_every_container_cut_short_is_refused(
    tmp_path, capsys, fmt, subtype, suffix, fs, fraction
) -> None:
    path = write(tmp_path / f"rec.{suffix}", signal(fs=fs), fs, format=fmt, subtype=subtype)
    os.truncate(path, int(path.stat().st_size * fraction))
    before = sha256(path)
    code, err = replay(path, capsys)
    line = assert_refused(code, err, f"rec.{suffix}: ")
    # What is true of each: cut (header vs bytes), undecodable from some point, or malformed.
    assert any(w in line for w in ("truncated", "decoding failed after", "malformed")), line
    assert sha256(path) == before


@pytest.mark.parametrize("subtype", ["PCM_16", "PCM_24"])
def test_flac_with_garbage_inside_names_the_position(tmp_path, capsys, subtype) -> None:
    path = write(tmp_path / "rec.flac", signal(), format="FLAC", subtype=subtype)
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 3000] = np.random.default_rng(1).bytes(3000)
    path.write_bytes(bytes(data))
    before = sha256(path)
    code, err = replay(path, capsys)
    line = assert_refused(code, err, "rec.flac: decoding failed after", "s of the 2.000 s declared")
    assert "(sample " in line
    assert sha256(path) == before


def test_cut_flac_is_refused_by_the_block_reader(tmp_path, capsys) -> None:
    # STREAMINFO keeps the declared length: the header alone looks whole, decoding does not.
    path = write(tmp_path / "rec.flac", signal(10.0), format="FLAC", subtype="PCM_16")
    os.truncate(path, path.stat().st_size * 3 // 4)
    assert open_wav(path).n_samples == 10 * FS
    assert_refused(*replay(path, capsys), "rec.flac: decoding failed after", "(sample ")


def test_block_reader_counts_frames_to_the_declared_length(tmp_path) -> None:
    # The safety net under every caller (the API too): the last block raises, not a short stream.
    path = write(tmp_path / "rec.flac", signal(), format="FLAC", subtype="PCM_16")
    info = open_wav(path)
    short = dataclasses.replace(info, n_samples=info.n_samples + 1)
    with pytest.raises(SslvizError, match="declares 32001 samples .* only 32000"):
        for _ in read_blocks(short, 4096):
            pass


# --- what the path is -------------------------------------------------------------------------


def test_fifo_is_refused_without_opening_it(tmp_path) -> None:
    fifo = tmp_path / "rec.wav"
    os.mkfifo(fifo)
    (tmp_path / "rec.toml").write_text(SIDECAR)
    result = replay_process(fifo, tmp_path)  # the old reader blocked here until the timeout
    err = result.stderr.decode()
    assert_refused(result.returncode, err, "rec.wav: is a FIFO (named pipe), not a regular file")


def test_directory_device_missing_and_empty(tmp_path, capsys) -> None:
    folder = tmp_path / "folder.wav"
    folder.mkdir()
    assert_refused(*replay(folder, capsys), "folder.wav: is a directory")
    assert_refused(*replay("/dev/null", capsys), "/dev/null: is a character device")
    assert_refused(*replay(tmp_path / "nope.wav", capsys), "nope.wav: no such file")
    assert_refused(*replay(tmp_path / "a" / "b.wav", capsys), "b.wav: no such file")
    (tmp_path / "file").write_text("x")
    assert_refused(*replay(tmp_path / "file" / "b.wav", capsys), "b.wav: no such file")
    empty = tmp_path / "empty.wav"
    empty.write_bytes(b"")
    assert_refused(*replay(empty, capsys), "empty.wav: is empty (0 bytes)")


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads files whatever their mode")
def test_unreadable_file_says_permission_denied(tmp_path, capsys) -> None:
    path = write(tmp_path / "rec.wav", signal())
    path.chmod(0)
    assert_refused(*replay(path, capsys), "rec.wav: permission denied")


def test_permission_error_says_permission_denied(tmp_path, capsys, monkeypatch) -> None:
    # The same case as root cannot make it: the open that checks readability is refused.
    path = write(tmp_path / "rec.wav", signal())

    def refuse(*args: object, **kwargs: object) -> None:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(paths, "open", refuse, raising=False)
    assert_refused(*replay(path, capsys), "rec.wav: permission denied")


# --- what the bytes are -----------------------------------------------------------------------


def test_random_bytes_say_not_audio_without_libmpg123_chatter(tmp_path) -> None:
    # These 5000 bytes make libsndfile's MPEG probe print a warning on fd 2, then fail with
    # "File does not exist or is not a regular file", which is not true of them.
    path = tmp_path / "noise.wav"
    path.write_bytes(np.random.default_rng(1).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    before = sha256(path)
    result = replay_process(path, tmp_path)
    err = result.stderr.decode()
    line = assert_refused(result.returncode, err, "noise.wav: not a readable audio file")
    assert "recognizes no audio format" in line
    assert "does not exist" not in err and "mpg123" not in err
    assert sha256(path) == before


def test_text_is_not_an_audio_file(tmp_path, capsys) -> None:
    path = tmp_path / "text.wav"
    path.write_text("this is not a WAV file\n" * 10)
    line = assert_refused(*replay(path, capsys), "text.wav: not a readable audio file")
    assert "Error opening" not in line  # libsndfile's prefix repeats the raw path


# --- names -----------------------------------------------------------------------------------


def test_printable_escapes_bytes_and_control_characters() -> None:
    name = os.fsdecode(b"/tmp/r\xff\x1b[31m\n\xc3\xa9 \\.wav")
    assert printable(name) == "/tmp/r\\xff\\x1b[31m\\né \\.wav"
    assert printable(Path("/plain/name with space.wav")) == "/plain/name with space.wav"


def test_name_that_is_not_utf8_is_printed_escaped(tmp_path) -> None:
    raw = os.fsencode(tmp_path) + b"/r\xff\x1b[31m.wav"
    with open(raw, "wb") as f:
        f.write(b"RIFF but not really")
    result = replay_process(raw, tmp_path)
    err = result.stderr.decode("utf-8")  # escaped: valid UTF-8, no raw ESC
    assert "\x1b" not in err
    assert_refused(result.returncode, err, "r\\xff\\x1b[31m.wav: not a readable audio file")


def test_recording_whose_name_is_not_utf8_is_read(tmp_path) -> None:
    raw = os.fsencode(tmp_path) + b"/r\xff.wav"
    sf.write(raw, signal(), FS)  # type: ignore[arg-type]  # soundfile takes bytes names too
    with open(os.fsencode(tmp_path) + b"/r\xff.toml", "w") as f:
        f.write(SIDECAR)
    # The banner (no --quiet) and Rerun's recording name (--save) take it printable.
    result = replay_process(raw, tmp_path, "--save", tmp_path / "out.rrd")
    assert result.returncode == 0, result.stderr
    assert result.stderr.decode().startswith("sslviz: r\\xff.wav: 2.0 s, 3 ch at 16000 Hz")
    assert b"Traceback" not in result.stderr
    assert len(rows(tmp_path / "out.csv")) == (2 * FS - 512) // 256 + 1
    assert (tmp_path / "out.rrd").stat().st_size > 0


def test_error_about_an_odd_name_is_escaped(tmp_path, capsys) -> None:
    name = tmp_path / "a\x1b[2Jb\x07.wav"
    write(name, signal() * 0.0)
    line = assert_refused(*replay(name, capsys), "a\\x1b[2Jb\\x07.wav: the mic channels are all")
    assert "\x1b" not in line and "\x07" not in line


# --- a header that was never finalized ----------------------------------------------------


def _zero_data_size(path: Path, riff_size: int | None = None) -> None:
    data = bytearray(path.read_bytes())
    at = data.index(b"data")
    data[at + 4 : at + 8] = (0).to_bytes(4, "little")
    if riff_size is not None:
        data[4:8] = riff_size.to_bytes(4, "little")
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("riff_size", [None, 8])  # RIFF size kept, or left at 8 as well
@pytest.mark.parametrize(("fmt", "subtype"), [("WAV", "PCM_16"), ("WAVEX", "FLOAT")])
def test_unfinalized_wav_header_reads_the_audio_there(
    tmp_path, capsys, fmt, subtype, riff_size
) -> None:
    whole = write(tmp_path / "whole.wav", signal(), format=fmt, subtype=subtype)
    assert main(["replay", str(whole), "--csv", str(tmp_path / "whole.csv"), "--quiet"]) == 0
    capsys.readouterr()
    path = write(tmp_path / "rec.wav", signal(), format=fmt, subtype=subtype)
    _zero_data_size(path, riff_size)
    before = sha256(path)
    code, err = replay(path, capsys)
    assert code == 0, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("sslviz: warning: "), err
    assert "declares an empty data chunk" in lines[0]
    assert "a streaming writer's header that was never finalized" in lines[0]
    assert "reading the 2.00 s there" in lines[0]
    # The same estimates as the finalized file, byte for byte.
    assert (tmp_path / "out.csv").read_bytes() == (tmp_path / "whole.csv").read_bytes()
    assert sha256(path) == before


def test_unfinalized_au_header_reads_the_audio_there(tmp_path, capsys) -> None:
    whole = write(tmp_path / "whole.au", signal(), format="AU", subtype="PCM_16")
    assert main(["replay", str(whole), "--csv", str(tmp_path / "whole.csv"), "--quiet"]) == 0
    capsys.readouterr()
    path = write(tmp_path / "rec.au", signal(), format="AU", subtype="PCM_16")
    data = bytearray(path.read_bytes())
    data[8:12] = bytes(4)  # the data size, big-endian
    path.write_bytes(bytes(data))
    code, err = replay(path, capsys)
    assert code == 0, err
    assert err.startswith("sslviz: warning: ") and "the AU header declares an empty data" in err
    assert (tmp_path / "out.csv").read_bytes() == (tmp_path / "whole.csv").read_bytes()


def test_unfinalized_aiff_header_is_refused_with_the_reason(tmp_path, capsys) -> None:
    path = write(tmp_path / "rec.aiff", signal(), format="AIFF", subtype="PCM_16")
    data = bytearray(path.read_bytes())
    at = data.index(b"SSND")
    data[at + 4 : at + 8] = (8).to_bytes(4, "big")  # its offset and block size, no samples
    path.write_bytes(bytes(data))
    before = sha256(path)
    assert_refused(
        *replay(path, capsys),
        "rec.aiff: the AIFF header declares an empty data chunk but 192000 bytes follow it",
        "never finalized",
        "not PCM_16 in AIFF",
    )
    assert sha256(path) == before


def test_empty_data_chunk_holds_no_samples(tmp_path, capsys) -> None:
    path = write(tmp_path / "rec.wav", np.zeros((0, 3)))
    assert_refused(*replay(path, capsys), "rec.wav: holds no audio samples")
    # An empty data chunk with metadata after it: the metadata is not read as samples.
    info = b"INFOISFT" + (14).to_bytes(4, "little") + b"some software\0"
    with path.open("ab") as f:
        f.write(b"LIST" + len(info).to_bytes(4, "little") + info)
    assert_refused(*replay(path, capsys), "rec.wav: holds no audio samples")


# --- levels --------------------------------------------------------------------------------


@pytest.mark.parametrize("scale", [1e10, 1e30, 1e-10, 1e-30, 3e4])
def test_float_levels_far_from_full_scale_are_normalized(tmp_path, capsys, scale) -> None:
    x = signal()
    base = write(tmp_path / "base.wav", x, subtype="DOUBLE")
    assert main(["replay", str(base), "--csv", str(tmp_path / "base.csv"), "--quiet"]) == 0
    capsys.readouterr()
    path = write(tmp_path / "rec.wav", x * scale, subtype="DOUBLE")
    before = sha256(path)
    code, err = replay(path, capsys)
    assert code == 0, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("sslviz: warning: "), err
    assert "/rec.wav: the mic channels peak at " in lines[0]
    assert "far above +60 dBFS" in lines[0] if scale > 1 else "far below -120 dBFS" in lines[0]
    assert "scaled by 2**" in lines[0]
    got, want = rows(tmp_path / "out.csv"), rows(tmp_path / "base.csv")
    assert len(got) == len(want)
    # Every estimate as for the unscaled file; only the frame level moves (by the gain).
    for a, b in zip(got, want, strict=True):
        assert {k: v for k, v in a.items() if k != "level_db"} == {
            k: v for k, v in b.items() if k != "level_db"
        }
    assert sha256(path) == before


@pytest.mark.parametrize("subtype", ["FLOAT", "DOUBLE"])
def test_float32_far_out_of_range_gives_no_overflow(tmp_path, capsys, subtype) -> None:
    path = write(tmp_path / "rec.wav", signal() * 1e10, subtype=subtype)
    code, err = replay(path, capsys)
    assert code == 0, err
    assert "overflow" not in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("peak", [1e-6, 0.4, 1.0, 7.5, 1e3])
def test_recordings_in_a_sane_range_are_untouched(tmp_path, peak) -> None:
    x = signal()
    x *= peak / np.max(np.abs(x))
    path = write(tmp_path / "rec.wav", x, subtype="DOUBLE")
    info = open_wav(path)
    with_gain = check_content(info, (0, 1, 2))
    assert with_gain is info  # no gain: the very same samples
    assert np.array_equal(np.concatenate(list(read_blocks(with_gain, 5000))), x)


def test_tiny_pcm24_signal_is_normalized(tmp_path) -> None:
    x = np.round(signal() / 0.4 * 3) * 2.0**-23  # +-3 LSB of 24 bits: about -129 dBFS
    path = write(tmp_path / "rec.wav", x, subtype="PCM_24")
    with pytest.warns(UserWarning, match="far below -120 dBFS; .* scaled by 2\\*\\*21"):
        info = check_content(open_wav(path), (0, 1, 2))
    got = np.concatenate(list(read_blocks(info, 4096)))
    assert np.array_equal(got, x * 2.0**21)  # exact: a power of two


def test_audio_for_rerun_is_the_scaled_audio(tmp_path) -> None:
    x = signal()
    path = write(tmp_path / "rec.wav", x * 1e12, subtype="FLOAT")
    with pytest.warns(UserWarning, match="far above"):
        info = check_content(open_wav(path), (0, 1, 2))
    scaled = np.concatenate(list(read_blocks(info, 4096)))
    assert 0.5 <= np.max(np.abs(scaled)) < 1.0
    expected = np.rint(scaled[:, 1:2] * 32767.0).astype(np.int16)
    assert np.array_equal(wav_source.read_int16(info, 1), expected)


def test_nonfinite_and_silent_still_refused(tmp_path, capsys) -> None:
    x = signal()
    x[1000, 1] = np.nan
    path = write(tmp_path / "nan.wav", x, subtype="FLOAT")
    assert_refused(*replay(path, capsys), "nan.wav: non-finite sample", "at 0.062 s")
    path = write(tmp_path / "zero.wav", np.zeros((FS, 3)), subtype="FLOAT")
    assert_refused(*replay(path, capsys), "zero.wav: the mic channels are all zero")
