"""Make the demo recording set: simulated rooms, espeak-ng speech, the default 20 cm triangle.

Usage: ``python scripts/make_recordings.py [--out recordings]``. Deterministic: rerunning it on
the same versions of espeak-ng, numpy, scipy and pyroomacoustics rewrites the same files. Writes
``NAME.wav`` (16 kHz, 16-bit PCM, one channel per mic), ``NAME.toml`` (array, truth and a
description) and ``README.md`` into the output folder; the two-talker recordings go to
``two-talkers/`` in it, each sidecar with one ``[[truth.source]]`` table per talker (a subfolder,
so tools that take ``recordings/*.wav`` as single-source recordings keep doing so).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import soundfile as sf

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sslviz.analysis.evaluation import Score, score  # noqa: E402
from sslviz.analysis.multi_evaluation import MultiScore, score_tracks  # noqa: E402
from sslviz.api import localize  # noqa: E402
from sslviz.engine.config import EngineConfig  # noqa: E402
from sslviz.files.sidecar import load_sidecar  # noqa: E402
from sslviz.simulate import VOICES, phrase_schedule, simulate, speech_phrases  # noqa: E402
from sslviz.simulate.multi import Source, render, talker_speech  # noqa: E402

FS = 16000
ARRAY_NAME = "triangle-20cm"
MICS = [[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]]
ROOM = (7.0, 6.0, 3.0)
ARRAY_HEIGHT_M = 1.0
PEAK = 0.5  # -6 dBFS, the same for every file


@dataclass(frozen=True)
class Spec:
    """One recording: a static azimuth (deg) or a track [(t_s, az_deg), ...]."""

    name: str
    duration_s: float
    distance_m: float
    azimuth: float | list[tuple[float, float]]
    rt60_s: float
    snr_db: float
    noise: str
    seed: int


RECORDINGS = [
    Spec("tirot-1m-az030", 7.0, 1.0, 30.0, 0.45, 15.0, "diffuse", 1),
    Spec("tirot-1m-az-090", 6.0, 1.0, -90.0, 0.60, 13.0, "white", 2),
    Spec("tirot-2m-az-120", 7.0, 2.0, -120.0, 0.40, 14.0, "diffuse", 3),
    Spec("tirot-2m-az075", 6.0, 2.0, 75.0, 0.50, 15.0, "white", 4),
    Spec("tirot-3m-az150", 8.0, 3.0, 150.0, 0.30, 14.0, "diffuse", 5),
    Spec("tirot-3m-az-010", 6.0, 3.0, -10.0, 0.35, 13.0, "diffuse", 6),
    Spec("moving-m70-to-p60", 6.5, 2.0, [(0.0, -70.0), (6.5, 60.0)], 0.40, 14.0, "diffuse", 7),
]

MULTI_DIR = "two-talkers"


@dataclass(frozen=True)
class Talker:
    """One talker of a multi-talker recording: where, which voice, when it talks."""

    label: str
    azimuth: float
    distance_m: float
    voice: int  # index into sslviz.simulate.VOICES
    start_s: float


@dataclass(frozen=True)
class MultiSpec:
    """A recording of several static talkers, each talking from its start to the end."""

    name: str
    duration_s: float
    talkers: tuple[Talker, ...]
    rt60_s: float
    snr_db: float
    noise: str
    seed: int


MULTI_RECORDINGS = [
    MultiSpec(
        "two-talkers-60deg",
        8.0,
        (Talker("talker A", -20.0, 1.5, 0, 0.3), Talker("talker B", 40.0, 2.0, 1, 1.1)),
        0.40,
        15.0,
        "white",
        8,
    ),
]

NOISE_TEXT = {
    "white": "independent white noise per mic",
    "diffuse": "4 noise point sources in the room, 2 babble and 2 pink, plus sensor noise",
}


def full_order(rt60_s: float) -> int:
    """The image-source order pyroomacoustics' inverse_sabine asks for (no speed cap)."""
    import pyroomacoustics as pra

    return int(pra.inverse_sabine(rt60_s, list(ROOM))[1])


def fmt(x: float) -> str:
    return repr(float(x))


def speech_spans(mask: np.ndarray, fs: int, min_gap_s: float = 0.1) -> list[tuple[float, float]]:
    """(start_s, end_s) runs of the per-sample speech mask; gaps under ``min_gap_s`` are merged."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    spans: list[tuple[float, float]] = []
    for start, end in zip(edges[::2] / fs, edges[1::2] / fs, strict=True):
        if spans and start - spans[-1][1] < min_gap_s:
            spans[-1] = (spans[-1][0], end)
        else:
            spans.append((start, end))
    return [(round(a, 3), round(b, 3)) for a, b in spans]


def sidecar(spec: Spec, description: str, spans: list[tuple[float, float]]) -> str:
    """The NAME.toml text, in the form sslviz reads."""
    mics = ", ".join("[" + ", ".join(fmt(v) for v in row) + "]" for row in MICS)
    if isinstance(spec.azimuth, list):
        track = ", ".join(f"[{fmt(t)}, {fmt(a)}]" for t, a in spec.azimuth)
        truth = f"track = [{track}]"
    else:
        truth = f"azimuth_deg = {fmt(spec.azimuth)}"
    return (
        "[array]\n"
        f'name = "{ARRAY_NAME}"\n'
        "# one row per microphone, metres; x forward, y left, z up; "
        "azimuth 0 deg = +x, counter-clockwise positive\n"
        f"mics = [{mics}]\n"
        f"channels = [{', '.join(str(i) for i in range(len(MICS)))}]\n"
        "\n"
        "[truth]\n"
        f"{truth}\n"
        "# (start_s, end_s) spans of speech at the array, for scoring\n"
        f"speech_s = [{', '.join(f'[{fmt(a)}, {fmt(b)}]' for a, b in spans)}]\n"
        "\n"
        "[recording]\n"
        f"description = {json.dumps(description)}\n"
    )


def azimuth_text(spec: Spec) -> str:
    if isinstance(spec.azimuth, list):
        (t0, a0), (t1, a1) = spec.azimuth[0], spec.azimuth[-1]
        return f"{a0:g} -> {a1:+g} deg ({t0:g}-{t1:g} s, linear)"
    return f"{spec.azimuth:g} deg"


def make(spec: Spec, out: Path) -> dict[str, object]:
    t0 = time.perf_counter()
    source, mask = speech_phrases(FS, spec.duration_s, seed=spec.seed)
    texts = [p.text for p in phrase_schedule(FS, spec.duration_s, seed=spec.seed)]
    res = simulate(
        np.array(MICS),
        source,
        FS,
        spec.azimuth,
        spec.distance_m,
        spec.rt60_s,
        spec.snr_db,
        room_dim_m=ROOM,
        array_center_m=(ROOM[0] / 2, ROOM[1] / 2, ARRAY_HEIGHT_M),
        noise=spec.noise,  # type: ignore[arg-type]
        seed=spec.seed,
        max_order=full_order(spec.rt60_s),
        source_mask=mask,
    )
    audio = res.audio * (PEAK / np.abs(res.audio).max())
    wav = out / f"{spec.name}.wav"
    sf.write(str(wav), audio, FS, subtype="PCM_16", format="WAV")
    measured = res.metadata["rt60_measured_s"]
    spoken = " / ".join(dict.fromkeys(texts))
    description = (
        f"Simulated {ROOM[0]:g} x {ROOM[1]:g} x {ROOM[2]:g} m shoebox room (pyroomacoustics, "
        f"image sources to order {res.metadata['max_order']}), RT60 {spec.rt60_s:.2f} s "
        f"(measured {measured:.2f} s), SNR {spec.snr_db:g} dB ({NOISE_TEXT[spec.noise]}); "
        f"array centred in the room at {ARRAY_HEIGHT_M:g} m height; source {spec.distance_m:g} m "
        f"from the array at {azimuth_text(spec)}, same height; espeak-ng speech: {spoken}"
    )
    spans = speech_spans(res.mask, FS)
    (out / f"{spec.name}.toml").write_text(sidecar(spec, description, spans), encoding="utf-8")
    elapsed = time.perf_counter() - t0
    print(f"{spec.name}: {wav.stat().st_size / 1e6:.2f} MB in {elapsed:.1f} s", flush=True)
    return {
        "spec": spec,
        "rt60_measured": measured,
        "size": wav.stat().st_size,
        "speech_frac": float(res.mask.mean()),
        "score": best_mode_score(wav),
    }


def best_mode_score(wav: Path) -> Score:
    """What ``sslviz replay`` reports for the recording in best mode (sidecar speech spans)."""
    frames = localize(wav)
    meta = load_sidecar(wav)
    assert meta is not None and meta.truth is not None
    speech = meta.truth.speech_at(frames.center_time_s)
    assert speech is not None
    return score(frames.azimuth_deg, meta.truth.azimuth_at(frames.center_time_s), speech)


def multi_sidecar(spec: MultiSpec, description: str, spans: list[list[tuple[float, float]]]) -> str:
    """The NAME.toml text of a multi-talker recording: one [[truth.source]] per talker."""
    mics = ", ".join("[" + ", ".join(fmt(v) for v in row) + "]" for row in MICS)
    parts = [
        "[array]\n"
        f'name = "{ARRAY_NAME}"\n'
        "# one row per microphone, metres; x forward, y left, z up; "
        "azimuth 0 deg = +x, counter-clockwise positive\n"
        f"mics = [{mics}]\n"
        f"channels = [{', '.join(str(i) for i in range(len(MICS)))}]\n",
        "# one [[truth.source]] table per talker; speech_s: (start_s, end_s) spans of its speech "
        "at the array, for scoring\n",
    ]
    for talker, own in zip(spec.talkers, spans, strict=True):
        parts.append(
            "[[truth.source]]\n"
            f"label = {json.dumps(talker.label)}\n"
            f"azimuth_deg = {fmt(talker.azimuth)}\n"
            f"speech_s = [{', '.join(f'[{fmt(a)}, {fmt(b)}]' for a, b in own)}]\n"
        )
    parts.append(f"[recording]\ndescription = {json.dumps(description)}\n")
    return "\n".join(parts)


def multi_scores(wav: Path) -> dict[str, MultiScore]:
    """Per-talker scores of sslviz at K = 1 (the default) and K = 2, from the sidecar's spans."""
    meta = load_sidecar(wav)
    assert meta is not None
    labels = [t.label or f"source {k}" for k, t in enumerate(meta.sources)]
    out = {}
    for name, config in (("K=1", None), ("K=2", EngineConfig.best(max_sources=2))):
        frames = localize(wav) if config is None else localize(wav, config=config)
        t = frames.center_time_s
        truth = np.stack([src.azimuth_at(t) for src in meta.sources])
        active = np.stack([src.speech_at(t) for src in meta.sources])  # type: ignore[arg-type]
        out[name] = score_tracks(
            frames.track_azimuth_deg, truth, active, 256 / FS, labels, frames.track_id
        )
    return out


def make_multi(spec: MultiSpec, out: Path) -> dict[str, object]:
    t0 = time.perf_counter()
    sources = []
    for k, talker in enumerate(spec.talkers):
        sig, mask = talker_speech(
            FS, spec.duration_s, talker.voice, [(talker.start_s, spec.duration_s)], spec.seed + k
        )
        sources.append(Source(talker.label, "talker", sig, mask, talker.azimuth, talker.distance_m))
    res = render(
        np.array(MICS),
        sources,
        FS,
        spec.rt60_s,
        spec.snr_db,
        room_dim_m=ROOM,
        array_center_m=(ROOM[0] / 2, ROOM[1] / 2, ARRAY_HEIGHT_M),
        noise=spec.noise,  # type: ignore[arg-type]
        seed=spec.seed,
        max_order=full_order(spec.rt60_s),
    )
    folder = out / MULTI_DIR
    folder.mkdir(parents=True, exist_ok=True)
    audio = res.audio * (PEAK / np.abs(res.audio).max())
    wav = folder / f"{spec.name}.wav"
    sf.write(str(wav), audio, FS, subtype="PCM_16", format="WAV")
    first = res.metadata["sources"][0]
    measured = first["rt60_measured_s"]
    who = "; ".join(
        f"{t.label} {t.distance_m:g} m away at {t.azimuth:g} deg, espeak-ng voice "
        f"{VOICES[t.voice][0]} (pitch {VOICES[t.voice][1]}), talking from {t.start_s:g} s"
        for t in spec.talkers
    )
    description = (
        f"Simulated {ROOM[0]:g} x {ROOM[1]:g} x {ROOM[2]:g} m shoebox room (pyroomacoustics, "
        f"image sources to order {first['max_order']}), RT60 {spec.rt60_s:.2f} s "
        f"(measured {measured:.2f} s), SNR {spec.snr_db:g} dB against talker A "
        f"({NOISE_TEXT[spec.noise]}); array centred in the room at {ARRAY_HEIGHT_M:g} m height; "
        f"{len(spec.talkers)} talkers at the array's height, equal level at the array: {who}"
    )
    spans = [speech_spans(res.active[k], FS) for k in range(res.n_sources)]
    (folder / f"{spec.name}.toml").write_text(
        multi_sidecar(spec, description, spans), encoding="utf-8"
    )
    overlap = float((res.active[0] & res.active[1]).mean()) if res.n_sources > 1 else 0.0
    print(
        f"{MULTI_DIR}/{spec.name}: {wav.stat().st_size / 1e6:.2f} MB in "
        f"{time.perf_counter() - t0:.1f} s",
        flush=True,
    )
    return {
        "spec": spec,
        "rt60_measured": measured,
        "size": wav.stat().st_size,
        "overlap": overlap,
        "scores": multi_scores(wav),
    }


def readme_multi(rows: list[dict[str, object]]) -> str:
    """The README section of the multi-talker recordings."""
    lines = [
        "## Two talkers",
        "",
        f"In `{MULTI_DIR}/`, the same room, array and noise rules, with two people talking at "
        "once. Each sidecar has one `[[truth.source]]` table per talker (label, azimuth, "
        "speech spans). Detection: the share of each talker's speech frames (its own spans) "
        "in which a track lies within ±15° of it, one track per talker; `sslviz replay "
        "NAME.wav` (K = 1, the default) and `--sources 2` (K = 2).",
        "",
        # Not "| file |" nor "| `" rows: the single-source table's readers skip this one.
        "| recording | duration | talkers (azimuth, distance) | both talking | "
        "RT60 nominal / measured "
        "| SNR | noise | size | detection K = 1 | detection K = 2 |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        spec = row["spec"]
        assert isinstance(spec, MultiSpec)
        scores = row["scores"]
        assert isinstance(scores, dict)
        talkers = ", ".join(f"{t.azimuth:g} deg at {t.distance_m:g} m" for t in spec.talkers)
        labels = [t.label for t in spec.talkers]
        det = {
            k: " / ".join(f"{100 * scores[k].detection(lab):.1f} %" for lab in labels)
            for k in ("K=1", "K=2")
        }
        lines.append(
            f"| {MULTI_DIR}/{spec.name}.wav | {spec.duration_s:g} s | {talkers} | "
            f"{100 * float(row['overlap']):.0f} % of the time | "  # type: ignore[arg-type]
            f"{spec.rt60_s:.2f} s / {row['rt60_measured']:.2f} s | {spec.snr_db:g} dB | "
            f"{spec.noise} | {int(row['size']) / 1e6:.2f} MB | {det['K=1']} | {det['K=2']} |"  # type: ignore[call-overload]
        )
    lines += [
        "",
        "Notes: each talker speaks every phrase in one espeak-ng voice; talker B starts later "
        "and on another phrase, so the two overlap without moving in step. Each talker is its "
        "own `simulate()` run in the same room; the noise comes once, with talker A, and B is "
        "scaled to A's level at the array (speech power at mic 0 over its active samples).",
        "",
    ]
    return "\n".join(lines)


def readme(rows: list[dict[str, object]]) -> str:
    lines = [
        "# Demo recordings",
        "",
        "Simulated, not recorded: espeak-ng speech played in a pyroomacoustics shoebox room "
        f"({ROOM[0]:g} x {ROOM[1]:g} x {ROOM[2]:g} m) and picked up by the default "
        f"`{ARRAY_NAME}` array (mics {MICS}, metres, x forward, y left, z up), centred in the "
        f"room at {ARRAY_HEIGHT_M:g} m height. The source is at the array's height. 16 kHz, "
        "16-bit PCM, one channel per mic, peak -6 dBFS. Each `NAME.wav` has a `NAME.toml` "
        "sidecar with the array, the truth azimuth (or track) and a description.",
        "",
        "Regenerate (deterministic; needs the `[test]` extra and espeak-ng):",
        "",
        "```sh",
        "python scripts/make_recordings.py --out recordings",
        "```",
        "",
        "| file | duration | distance | azimuth (truth) | RT60 nominal / measured | SNR | noise | "
        "size | accuracy | median error |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    total = 0
    for row in rows:
        spec = row["spec"]
        assert isinstance(spec, Spec)
        size = int(row["size"])  # type: ignore[call-overload]
        total += size
        result = row["score"]
        assert isinstance(result, Score)
        lines.append(
            f"| `{spec.name}.wav` | {spec.duration_s:g} s | {spec.distance_m:g} m | "
            f"{azimuth_text(spec)} | {spec.rt60_s:.2f} s / {row['rt60_measured']:.2f} s | "
            f"{spec.snr_db:g} dB | {spec.noise} | {size / 1e6:.2f} MB | "
            f"{100 * result.accuracy:.1f} % | {result.median_error_deg:.1f}° |"
        )
    lines += [
        "",
        f"Total {total / 1e6:.2f} MB. Accuracy and median error: `sslviz replay NAME.wav` in "
        "best mode, on the sidecar's speech spans (`tests/test_recordings.py` checks each "
        "figure).",
        "",
        "Notes:",
        "",
        "- SNR = speech power over the speech-active samples at mic 0 / noise power at mic 0 "
        "(reverberant speech image vs. all noise). Speech activity: frame energy within 35 dB "
        "of the loudest frame (512-sample frames, hop 256) of the clean source.",
        "- *white*: independent white noise per mic. *diffuse*: 4 point sources at random "
        "positions in the room, at least 2 m from the array (2 babble of espeak-ng voices, 2 pink "
        "noise), convolved with the room, plus independent white sensor noise 20 dB below them. "
        "The babble sources are competing talker-like signals, quieter than the target.",
        "- The rooms are hard on purpose at 3 m: the critical distance of this room is about "
        "1 m, so the 2 m and 3 m sources are heard mostly through reverberation.",
        "- RT60 measured: from the simulated impulse response to mic 0 (20 dB decay, "
        "extrapolated). Image sources go to the full order `inverse_sabine` asks for.",
        "- The moving source's track times are emission times; the sound reaches the array "
        "about 6 ms (2 m / 343 m/s) later. It is simulated in 50 ms blocks (Hann-windowed, "
        "overlap-added), each from the position at its centre time.",
        "- Every file starts with about 0.3 s of noise only before the first phrase, "
        '"Come on, Tirot. Come here."',
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("recordings"), help="output folder")
    parser.add_argument(
        "--multi-only",
        action="store_true",
        help=f"write only the {MULTI_DIR}/ recordings (README.md untouched; its section printed)",
    )
    args = parser.parse_args(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if args.multi_only:
        for spec in MULTI_RECORDINGS:
            row = make_multi(spec, out)
            print(readme_multi([row]))
        return 0
    rows = [make(spec, out) for spec in RECORDINGS]
    multi_rows = [make_multi(spec, out) for spec in MULTI_RECORDINGS]
    (out / "README.md").write_text(readme(rows) + readme_multi(multi_rows), encoding="utf-8")
    total = sum(int(r["size"]) for r in rows)  # type: ignore[call-overload]
    print(f"{len(rows)} recordings, {total / 1e6:.2f} MB, in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
