"""Fuzzing ``sslviz replay`` (issue 10, item 6): generated recordings, TOML files and flags.

Every example runs the CLI in-process and checks the contract of :mod:`fuzz_contract`: exit 0
with a well-formed CSV, or exit 2 with one ``sslviz: error:`` line; never a traceback, never
an input changed, peak memory bounded. Hypothesis runs derandomized (the same examples on
every run, no example database), so CI is reproducible; the fixed cases of issue 10 are in
``test_fuzz_corpus.py``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import soundfile as sf
from conftest import TRIANGLE_M, delayed_noise, far_field_arrivals
from fuzz_contract import Outcome, check_csv, run, summary_frames
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from sslviz.engine.config import MODES, STAGES, EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.files.presets import list_presets

FS = 16000
# SSLVIZ_FUZZ_SCALE=20 runs 20 times the examples; SSLVIZ_FUZZ_RANDOM=1 new ones each run.
SCALE = int(os.environ.get("SSLVIZ_FUZZ_SCALE", "1"))
FUZZ = settings(
    deadline=None,
    derandomize=os.environ.get("SSLVIZ_FUZZ_RANDOM") != "1",
    database=None,
    suppress_health_check=[
        HealthCheck.function_scoped_fixture,
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
    ],
)
SIGNAL = delayed_noise(far_field_arrivals(ArrayGeometry(TRIANGLE_M), 60.0) + 30, FS, seed=5)
SIDECAR = """[array]
name = "triangle-20cm"
mics = [[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]]

[truth]
azimuth_deg = 60.0
"""


@contextmanager
def scratch() -> Iterator[Path]:
    """A fresh folder per example (pytest's tmp_path is per test, not per example)."""
    with tempfile.TemporaryDirectory(prefix="sslviz-fuzz-") as folder:
        yield Path(folder)


def check_success(outcome: Outcome, csv_path: Path | None) -> None:
    """The summary's frame count, and the CSV's rows when there is one."""
    event(f"exit {outcome.code}")
    if outcome.code != 0:
        event(outcome.error_line.split(":")[-1].strip()[:40])
        return
    n = summary_frames(outcome.out)
    if csv_path is not None and csv_path.is_file():
        check_csv(csv_path, n)


# ------------------------------------------------------------------------------------------
# Recordings: libsndfile's containers with random fields, then mutated bytes
# ------------------------------------------------------------------------------------------

# (format, subtype, suffix, most channels the format takes)
FORMATS = [
    ("WAV", "PCM_16", "wav", 8),
    ("WAV", "PCM_24", "wav", 8),
    ("WAV", "PCM_32", "wav", 8),
    ("WAV", "PCM_U8", "wav", 8),
    ("WAV", "FLOAT", "wav", 8),
    ("WAV", "DOUBLE", "wav", 8),
    ("WAV", "ULAW", "wav", 8),
    ("WAV", "ALAW", "wav", 8),
    ("WAVEX", "PCM_24", "wav", 8),
    ("WAVEX", "FLOAT", "wav", 8),
    ("RF64", "PCM_16", "wav", 8),
    ("W64", "DOUBLE", "w64", 8),
    ("AIFF", "PCM_16", "aiff", 8),
    ("AIFF", "FLOAT", "aiff", 8),
    ("AU", "PCM_24", "au", 8),
    ("AU", "ULAW", "au", 8),
    ("CAF", "PCM_16", "caf", 8),
    ("NIST", "PCM_16", "nist", 8),
    ("IRCAM", "FLOAT", "sf", 8),
    ("FLAC", "PCM_16", "flac", 8),
    ("FLAC", "PCM_24", "flac", 8),
    ("OGG", "VORBIS", "ogg", 8),
    ("MAT5", "DOUBLE", "mat", 8),
    ("VOC", "PCM_16", "voc", 2),
]
RATES = [1, 7999, 8000, 11025, 16000, 22050, 44100, 48000, 95989, 96000, 192000, 383987,
         384000, 384001, 10000019]  # fmt: skip
SCALES = [0.0, 1e-30, 1e-10, 1e-6, 0.3, 1.0, 7.5, 3e4, 1e10, 1e30]
# A preset whose channels fit a file of n channels (others get "too few channels").
PRESET_FOR = {3: "triangle-20cm", 4: "square-4mic-10cm", 6: "respeaker-usb-v2", 8: "minidsp-uma8"}


@st.composite
def mutations(draw: st.DrawFn) -> list[tuple[Any, ...]]:
    """Byte edits: cut, flipped bytes (header or anywhere), wrong chunk sizes, appended bytes."""
    kinds = st.sampled_from(["cut", "flip_header", "flip", "chunk_size", "zero_data", "append"])
    edits = []
    for kind in draw(st.lists(kinds, max_size=3)):
        if kind == "cut":
            edits.append((kind, draw(st.floats(0.0, 1.0))))
        elif kind in ("flip", "flip_header"):
            edits.append((kind, draw(st.floats(0.0, 1.0)), draw(st.integers(1, 255))))
        elif kind == "chunk_size":
            size = draw(st.sampled_from([1, 2, 0xFFFFFFFF, 0x7FFFFFFF]) | st.integers(0, 2**32 - 1))
            edits.append((kind, draw(st.sampled_from([b"data", b"RIFF", b"fmt ", b"SSND"])), size))
        elif kind == "zero_data":
            edits.append((kind,))
        else:
            edits.append((kind, draw(st.binary(max_size=64))))
    return edits


def mutate(data: bytes, edits: list[tuple[Any, ...]]) -> bytes:
    buf = bytearray(data)
    for edit in edits:
        kind = edit[0]
        if kind == "cut":
            del buf[int(len(buf) * edit[1]) :]
        elif kind in ("flip", "flip_header") and buf:
            span = min(len(buf), 64) if kind == "flip_header" else len(buf)
            at = min(int(span * edit[1]), len(buf) - 1)
            buf[at] ^= edit[2]
        elif kind in ("chunk_size", "zero_data"):
            tag = edit[1] if kind == "chunk_size" else b"data"
            at = buf.find(tag)
            if at >= 0 and at + 8 <= len(buf):
                size = edit[2] if kind == "chunk_size" else 0
                endian = "big" if tag == b"SSND" else "little"
                buf[at + 4 : at + 8] = size.to_bytes(4, endian)
        elif kind == "append":
            buf += edit[1]
    return bytes(buf)


@st.composite
def recordings(draw: st.DrawFn) -> dict[str, Any]:
    fmt, subtype, suffix, most = draw(st.sampled_from(FORMATS))
    return {
        "format": fmt,
        "subtype": subtype,
        "suffix": suffix,
        "channels": draw(st.integers(1, most)),
        "rate": draw(st.sampled_from(RATES) | st.integers(1, 2**31 - 1)),
        "seconds": draw(st.sampled_from([0.0, 0.001, 0.02, 0.05, 0.3, 0.6])),
        "scale": draw(st.sampled_from(SCALES)),
        "content": draw(st.sampled_from(["noise", "noise", "dc", "nan", "inf"])),
        "edits": draw(mutations()),
        "seed": draw(st.integers(0, 2**16)),
    }


def write_recording(folder: Path, recipe: dict[str, Any]) -> Path:
    """The recipe's file (a WAV PCM_16 where libsndfile will not write that format)."""
    rate, channels = recipe["rate"], recipe["channels"]
    n = min(int(rate * recipe["seconds"]), 60000)
    rng = np.random.default_rng(recipe["seed"])
    x = rng.standard_normal((n, channels)) * 0.1
    if recipe["content"] == "dc":
        x = np.full((n, channels), 0.25)
    x *= recipe["scale"]
    if recipe["content"] in ("nan", "inf") and n:
        x[rng.integers(n), rng.integers(channels)] = (
            np.nan if recipe["content"] == "nan" else np.inf
        )
    path = folder / f"rec.{recipe['suffix']}"
    if recipe["subtype"] not in ("FLOAT", "DOUBLE"):
        # libsndfile's ULAW/ALAW and Vorbis encoders crash on huge or non-finite values, and
        # Vorbis on some rates (writing, not reading); integer formats clip anyway.
        x = np.nan_to_num(np.clip(x, -1, 1))
    if recipe["format"] == "OGG" and rate not in (8000, 16000, 44100, 48000):
        rate = 16000
    try:
        sf.write(path, x, rate, format=recipe["format"], subtype=recipe["subtype"])
    except (sf.LibsndfileError, RuntimeError, ValueError, TypeError):
        path = folder / "rec.wav"
        sf.write(path, np.clip(x, -1, 1), rate if 0 < rate < 2**31 else FS, subtype="PCM_16")
    path.write_bytes(mutate(path.read_bytes(), recipe["edits"]))
    return path


@settings(FUZZ, max_examples=150 * SCALE)
@given(recipe=recordings(), mode=st.sampled_from(MODES), quiet=st.booleans())
def test_fuzzed_recordings(capfd, recipe: dict[str, Any], mode: str, quiet: bool) -> None:
    with scratch() as folder:
        path = write_recording(folder, recipe)
        array = PRESET_FOR.get(recipe["channels"], "triangle-20cm")
        out_csv = folder / "out.csv"
        argv = ["replay", str(path), "--csv", str(out_csv), "--mode", mode, "--array", array]
        outcome = run([*argv, *(["--quiet"] if quiet else [])], capfd, [path])
        check_success(outcome, out_csv)


MAGIC = [b"", b"RIFF", b"RIFX", b"RF64", b"riff", b"FORM", b"fLaC", b"OggS", b".snd", b"caff",
         b"NIST_1A\n   1024\n", b"\x64\xa3\x01\x00", b"ID3", b"\xff\xfb"]  # fmt: skip


@settings(FUZZ, max_examples=60 * SCALE)
@given(magic=st.sampled_from(MAGIC), body=st.binary(max_size=4096))
def test_random_bytes(capfd, magic: bytes, body: bytes) -> None:
    with scratch() as folder:
        path = folder / "rec.wav"
        path.write_bytes(magic + body)
        (folder / "rec.toml").write_text(SIDECAR)
        argv = ["replay", str(path), "--csv", str(folder / "out.csv"), "--quiet"]
        outcome = run(argv, capfd, [path, folder / "rec.toml"])
        check_success(outcome, folder / "out.csv")


# ------------------------------------------------------------------------------------------
# TOML: sidecars, array files and configs from the real schema, with bad values
# ------------------------------------------------------------------------------------------

ENGINE_KEYS = [f.name for f in dataclasses.fields(EngineConfig)]
ARRAY_KEYS = ["name", "description", "mics", "channels", "n_channels"]
TRUTH_KEYS = ["azimuth_deg", "track", "speech_s"]
GOOD: dict[str, dict[str, Any]] = {
    "engine": {
        **{k: v for k, v in EngineConfig.best().to_dict().items() if v is not None},
        "band_hz": [300.0, 4000.0],
        "source_distance_m": 1.0,
        "activity_gate_db": 3.0,
        "mode": "paper",
    },
    "array": {
        "name": "triangle-20cm",
        "description": "fuzz",
        "mics": TRIANGLE_M.tolist(),
        "channels": [0, 1, 2],
        "n_channels": 3,
    },
    "truth": {"azimuth_deg": 60.0, "track": [[0.0, 60.0], [1.0, 70.0]], "speech_s": [[0.0, 1.0]]},
    "recording": {"device": "fuzz", "rate_hz": 16000},
}
for _k, _v in list(GOOD["engine"].items()):
    if isinstance(_v, tuple):
        GOOD["engine"][_k] = list(_v)

# Strings with unicode, control characters and terminal escapes.
TEXT = st.text(
    st.characters(codec="utf-8") | st.sampled_from("\x00\x07\x1b[31m\n\r\t\x7f\u202e"),
    max_size=20,
)
SPECIAL_FLOATS = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1e300, -1e300, 5e-324, 1e-9, 1e9]
SPECIAL_INTS = [0, -1, 1, 2, 10**5, 2**31, 2**63 - 1, -(2**63), 10**30]
SCALAR = (
    st.booleans()
    | st.sampled_from(SPECIAL_INTS)
    | st.integers(-(2**64), 2**64)
    | st.sampled_from(SPECIAL_FLOATS)
    | st.floats(allow_nan=True, allow_infinity=True)
    | TEXT
    | st.just(DATETIME := object())
)
ODD = st.recursive(
    SCALAR,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(TEXT, inner, max_size=3),
    max_leaves=8,
)


def toml_key(key: str) -> str:
    """A TOML basic string: control characters escaped (lone surrogates kept: bad UTF-8)."""
    escaped = "".join(
        "\\" + c if c in '"\\' else f"\\u{ord(c):04x}" if ord(c) < 0x20 or c == "\x7f" else c
        for c in key
    )
    return f'"{escaped}"'


def toml_value(value: Any) -> str:
    """``value`` as TOML text (nan and inf as TOML spells them; lone surrogates stay bad)."""
    if value is DATETIME:
        return "1979-05-27T07:32:00Z"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return toml_key(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(type(value))


@st.composite
def bad_value(draw: st.DrawFn, good: Any) -> Any:
    """The schema's good value perturbed (negative, zero, huge, a float for an int), or anything."""
    if draw(st.booleans()) and isinstance(good, int | float) and not isinstance(good, bool):
        factor = draw(st.sampled_from([-1, 0, 0.5, 1.5, 2, 1e-9, 1e9, 1e300]))
        value = good * factor
        return value if isinstance(good, float) or draw(st.booleans()) else float(value)
    if draw(st.booleans()) and isinstance(good, list) and good:
        return draw(st.lists(bad_value(good[0]) | st.just(good[0]), max_size=len(good) + 2))
    return draw(ODD)


def misspell(key: str, k: int) -> str:
    k %= max(len(key), 1)
    return key[:k] + key[k + 1 :]


@st.composite
def toml_documents(draw: st.DrawFn, tables: tuple[str, ...]) -> str:
    lines = []
    for table in tables:
        if table not in GOOD or not draw(st.integers(0, 4)):
            continue  # a known table is left out one time in five
        keys = list(GOOD[table])
        picked = draw(st.lists(st.sampled_from(keys), unique=True, max_size=len(keys)))
        if table == "array" and draw(st.integers(0, 3)):
            picked = ["mics", *[k for k in picked if k != "mics"]]
        if table == "truth" and draw(st.integers(0, 2)):
            picked = ["azimuth_deg"]
        body = {key: GOOD[table][key] for key in picked}
        for key in (
            draw(st.lists(st.sampled_from(picked), unique=True, max_size=2)) if picked else []
        ):
            body[key] = draw(bad_value(GOOD[table][key]))
        if draw(st.integers(0, 6)) == 0:  # an unknown or misspelt key
            unknown = misspell(draw(st.sampled_from(keys)), draw(st.integers(0, 40)))
            body[draw(st.sampled_from([unknown, "x"]) | TEXT)] = draw(ODD)
        lines.append(f"[{table}]")
        lines += [f"{toml_key(k)} = {toml_value(v)}" for k, v in body.items()]
    if draw(st.integers(0, 9)) == 0:
        name = draw(st.sampled_from(["arary", "truht", "engin", "Array", "extra"]) | TEXT)
        lines += [f"[{toml_key(name)}]", f"x = {toml_value(draw(ODD))}"]
    text = "\n".join(lines) + "\n"
    if draw(st.integers(0, 9)) == 0:  # a text edit: cut, or a character replaced
        k = draw(st.integers(0, len(text)))
        text = text[:k] + draw(st.sampled_from(["", "=", "[", '"', "\\", "\x00", "\n"]))
    return text


def write_recording_3ch(folder: Path) -> Path:
    path = folder / "rec.wav"
    sf.write(path, SIGNAL, FS, subtype="PCM_16")
    return path


@settings(FUZZ, max_examples=150 * SCALE)
@given(
    role=st.sampled_from(["sidecar", "array", "config"]),
    text=st.sampled_from(["", "\n", *[None] * 18]),
    doc=st.data(),
    mode=st.sampled_from(MODES),
    quiet=st.booleans(),  # without --quiet the banner shows the array's name
)
def test_fuzzed_toml(
    capfd, role: str, text: str | None, doc: st.DataObject, mode: str, quiet: bool
) -> None:
    tables = {"sidecar": ("array", "truth", "engine", "recording"), "array": ("array",),
              "config": ("engine",)}[role]  # fmt: skip
    if text is None:
        text = doc.draw(toml_documents(tables))
    with scratch() as folder:
        wav = write_recording_3ch(folder)
        toml = folder / ("rec.toml" if role == "sidecar" else f"{role}.toml")
        toml.write_text(text, errors="surrogatepass")
        out_csv = folder / "out.csv"
        argv = ["replay", str(wav), "--csv", str(out_csv), "--mode", mode]
        argv += ["--quiet"] if quiet else []
        if role == "array":
            argv += ["--array", str(toml)]
        elif role == "config":
            argv += ["--config", str(toml)]
        outcome = run(argv, capfd, [wav, toml])
        check_success(outcome, out_csv)


@settings(FUZZ, max_examples=40 * SCALE)
@given(role=st.sampled_from(["sidecar", "array", "config"]), body=st.binary(max_size=512))
def test_random_bytes_as_toml(capfd, role: str, body: bytes) -> None:
    with scratch() as folder:
        wav = write_recording_3ch(folder)
        toml = folder / ("rec.toml" if role == "sidecar" else f"{role}.toml")
        toml.write_bytes(body)
        argv = ["replay", str(wav), "--csv", str(folder / "out.csv"), "--quiet"]
        argv += {"sidecar": [], "array": ["--array", str(toml)], "config": ["--config", str(toml)]}[
            role
        ]
        outcome = run(argv, capfd, [wav, toml])
        check_success(outcome, folder / "out.csv")


# ------------------------------------------------------------------------------------------
# Flags of `sslviz replay`
# ------------------------------------------------------------------------------------------

# Places an output may be sent, relative to the scratch folder ("{dev}" paths are absolute).
OUTPUT_PLACES = ["out.csv", "out.rrd", "old.csv", "rec.wav", "rec.toml", "cfg.toml", "arr.toml",
                 "garbage.toml", "sub", ".", "nope/x.csv", "file.txt/x.csv", "link/rec.wav",
                 "link/new.out", "/dev/null", "same"]  # fmt: skip
ARRAYS = [*list_presets(), "arr.toml", "garbage.toml", "nope.toml", "sub", "rec.wav", "rec.toml",
          "nope", ""]  # fmt: skip
CONFIGS = ["cfg.toml", "garbage.toml", "nope.toml", "sub", "rec.wav", "rec.toml", "arr.toml"]


def flag_folder(folder: Path) -> list[Path]:
    """The scratch folder's inputs: a recording, its sidecar, config, array and garbage."""
    wav = write_recording_3ch(folder)
    (folder / "rec.toml").write_text(SIDECAR)
    (folder / "cfg.toml").write_text("[engine]\nmode = 'paper'\nhop_samples = 128\n")
    (folder / "arr.toml").write_text(SIDECAR.split("[truth]")[0])
    (folder / "garbage.toml").write_bytes(b"\x00\xff[[[ = nan\n")
    (folder / "old.csv").write_text("old\n")
    (folder / "file.txt").write_text("not a folder\n")
    (folder / "sub").mkdir()
    (folder / "link").symlink_to(folder)
    return [wav, *(folder / n for n in ("rec.toml", "cfg.toml", "arr.toml", "garbage.toml"))]


@st.composite
def replay_flags(draw: st.DrawFn) -> list[str]:
    flags: list[str] = []
    if draw(st.booleans()):
        flags += ["--mode", draw(st.sampled_from(MODES))]
    if draw(st.booleans()):
        flags += ["--stages", draw(st.sampled_from(STAGES))]
    if draw(st.booleans()):
        flags += ["--array", draw(st.sampled_from(ARRAYS))]
    if draw(st.booleans()):
        flags += ["--config", draw(st.sampled_from(CONFIGS))]
    outputs = draw(st.sampled_from([["--csv"], ["--save"], ["--csv", "--save"]]))
    for flag in outputs:
        place = draw(st.sampled_from(OUTPUT_PLACES))
        flags += [flag, "x.out" if place == "same" else place]
    if draw(st.booleans()):
        flags.append("--compare-stages")
    if draw(st.booleans()):
        flags.append("--quiet")
    return flags


@settings(FUZZ, max_examples=80 * SCALE)
@given(flags=replay_flags())
def test_fuzzed_flags(capfd, monkeypatch, flags: list[str]) -> None:
    with scratch() as folder:
        inputs = flag_folder(folder)
        monkeypatch.chdir(folder)
        argv = ["replay", "rec.wav", *flags]
        # Every file but those an output names may overwrite (when they are no input).
        named = {flags[k + 1] for k, f in enumerate(flags) if f in ("--array", "--config")}
        outputs = {flags[k + 1] for k, f in enumerate(flags) if f in ("--csv", "--save")}
        protected = {"rec.wav", "rec.toml", *named}
        inputs = [p for p in inputs if p.name in protected or p.name not in outputs]
        outcome = run(argv, capfd, inputs)
        csv_path = flags[flags.index("--csv") + 1] if "--csv" in flags else None
        check_success(outcome, folder / csv_path if csv_path else None)
        if outcome.code == 0 and "--save" in flags:
            rrd = Path(flags[flags.index("--save") + 1])
            assert rrd == Path(os.devnull) or rrd.stat().st_size > 0
