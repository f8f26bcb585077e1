"""Speech for simulated rooms: espeak-ng phrases, their schedule and their activity mask.

Speech comes from the ``espeak-ng`` command line, resampled to the requested rate; signals are
``(n_samples,)`` float64, peak 0.5.
"""

from __future__ import annotations

import functools
import math
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import soundfile as sf
from scipy.signal import resample_poly

from sslviz.errors import SslvizError

PHRASES: tuple[str, ...] = (
    "Come on, Tirot. Come here.",
    "Where is the robot?",
    "Turn left and look at me.",
    "Hello, can you hear me?",
    "Tirot, I am over here.",
    "Stop there and wait for me.",
)
"""The phrases :func:`speech_phrases` cycles through; the first one always comes first."""

VOICES: tuple[tuple[str, int], ...] = (
    ("en", 50),
    ("en-us+f3", 62),
    ("en-gb-scotland", 40),
    ("en-us+f2", 56),
    ("en+m3", 45),
)
"""(espeak-ng voice, pitch 0..99) pairs :func:`speech_phrases` picks from, so phrases differ."""

ACTIVITY_FRAME = 512
ACTIVITY_HOP = 256
ACTIVITY_THRESHOLD_DB = -35.0
"""Speech-activity rule: frame energy within this many dB of the loudest frame."""


@functools.lru_cache(maxsize=256)
def _speech_cached(text: str, fs: int, voice: str, speed_wpm: int, pitch: int | None) -> np.ndarray:
    exe = shutil.which("espeak-ng")
    if exe is None:
        raise SslvizError("speech synthesis needs the espeak-ng command line; it is not on PATH")
    with tempfile.TemporaryDirectory(prefix="sslviz-tts-") as tmp:
        path = Path(tmp) / "speech.wav"
        cmd = [exe, "-v", voice, "-s", str(int(speed_wpm)), "-w", str(path)]
        if pitch is not None:
            cmd += ["-p", str(int(pitch))]
        proc = subprocess.run([*cmd, text], capture_output=True, text=True, check=False)
        if proc.returncode != 0 or not path.exists():
            msg = (proc.stderr or proc.stdout).strip().splitlines()
            raise SslvizError(
                f"espeak-ng failed for voice {voice!r}: {msg[0] if msg else proc.returncode}"
            )
        x, fs_in = sf.read(str(path), dtype="float64", always_2d=True)
    x = x.mean(axis=1)
    if fs_in != fs:
        g = math.gcd(int(fs), int(fs_in))
        x = resample_poly(x, int(fs) // g, int(fs_in) // g)
    # Trim the synthesizer's leading/trailing silence, keeping 10 ms either side.
    loud = np.flatnonzero(np.abs(x) > 1e-3 * max(float(np.abs(x).max()), 1e-12))
    if loud.size == 0:
        raise SslvizError(f"espeak-ng produced silence for {text!r}")
    pad = int(0.01 * fs)
    x = x[max(loud[0] - pad, 0) : loud[-1] + pad + 1]
    x = 0.5 * x / np.abs(x).max()
    x.setflags(write=False)
    return x


def speech(
    text: str,
    fs: int = 16000,
    voice: str = "en",
    speed_wpm: int = 150,
    seed: int | None = None,
    pitch: int | None = None,
) -> np.ndarray:
    """Synthesize ``text`` with espeak-ng: ``(n_samples,)`` float64 at ``fs`` Hz, peak 0.5.

    ``pitch`` (0..99, espeak default 50) is passed as ``-p``; when it is None and ``seed`` is given,
    a pitch in 35..65 is drawn from the seed so that seeded calls differ. Results are cached
    in-process; each call returns a fresh copy.
    """
    if pitch is None and seed is not None:
        pitch = int(np.random.default_rng(seed).integers(35, 66))
    return _speech_cached(str(text), int(fs), str(voice), int(speed_wpm), pitch).copy()


def activity_mask(
    x: np.ndarray,
    frame: int = ACTIVITY_FRAME,
    hop: int = ACTIVITY_HOP,
    threshold_db: float = ACTIVITY_THRESHOLD_DB,
) -> np.ndarray:
    """``(n_samples,)`` bool speech activity of a clean 1-D signal.

    A frame of ``frame`` samples (hop ``hop``) is active when its mean energy is within
    ``threshold_db`` dB of the loudest frame; a sample is active when any frame covering it is.
    """
    x = np.asarray(x, dtype=np.float64)
    n = x.shape[0]
    mask = np.zeros(n, dtype=bool)
    if n == 0:
        return mask
    starts = np.arange(0, max(n - frame, 0) + 1, hop)
    if starts[-1] + frame < n:
        starts = np.append(starts, n - frame) if n >= frame else starts
    csum = np.concatenate([[0.0], np.cumsum(x * x)])
    ends = np.minimum(starts + frame, n)
    energy = (csum[ends] - csum[starts]) / (ends - starts)
    peak = float(energy.max())
    if peak <= 0.0:
        return mask
    active = energy > peak * 10.0 ** (threshold_db / 10.0)
    for s, e in zip(starts[active], ends[active], strict=True):
        mask[s:e] = True
    return mask


@dataclass(frozen=True)
class Phrase:
    """One phrase of a :func:`phrase_schedule`: text, espeak-ng voice and pitch, placement.

    ``start`` and ``n_samples`` are in samples of the concatenated signal; ``truncated`` is True
    when the phrase was cut at the end of the duration.
    """

    text: str
    voice: str
    pitch: int
    start: int
    n_samples: int
    truncated: bool


def phrase_schedule(
    fs: int = 16000,
    total_s: float = 8.0,
    gap_s: float = 0.35,
    seed: int = 0,
    phrases: Sequence[str] | None = None,
    lead_s: float = 0.3,
    speed_wpm: int = 150,
) -> list[Phrase]:
    """The phrases :func:`speech_phrases` speaks for these arguments, in order (see there)."""
    texts = list(PHRASES if phrases is None else phrases)
    if not texts:
        raise SslvizError("speech_phrases: no phrases given")
    n_total = int(round(total_s * fs))
    if n_total <= 0:
        raise SslvizError(f"speech_phrases: duration must be positive, got {total_s} s")
    rng = np.random.default_rng(seed)
    rest = [texts[i] for i in rng.permutation(np.arange(1, len(texts)))]
    order = [texts[0], *rest]
    out: list[Phrase] = []
    pos = int(round(lead_s * fs))
    while pos < n_total:
        k = len(out)
        voice, pitch = VOICES[int(rng.integers(len(VOICES)))]
        if k == 0:
            voice, pitch = VOICES[0]
        text = order[k % len(order)]
        length = speech(text, fs=fs, voice=voice, speed_wpm=speed_wpm, pitch=pitch).shape[0]
        take = min(length, n_total - pos)
        out.append(Phrase(text, voice, pitch, pos, take, take < length))
        pos += take + int(round(gap_s * fs * rng.uniform(0.7, 1.3)))
    return out


def speech_phrases(
    fs: int = 16000,
    total_s: float = 8.0,
    gap_s: float = 0.35,
    seed: int = 0,
    phrases: Sequence[str] | None = None,
    lead_s: float = 0.3,
    speed_wpm: int = 150,
) -> tuple[np.ndarray, np.ndarray]:
    """Phrases with short silences, exactly ``round(total_s * fs)`` samples.

    Returns ``(signal, mask)``: ``signal`` ``(n_samples,)`` float64 with peak 0.5 (each phrase is
    normalized to peak 0.5), ``mask`` ``(n_samples,)`` bool speech activity from
    :func:`activity_mask` on the clean signal (energy on 512-sample frames, hop 256, within 35 dB of
    the loudest frame), so pauses inside a phrase count as inactive.

    The first phrase is always ``phrases[0]`` ("Come on, Tirot. Come here." by default); the rest
    follow in a seeded order, cycling, each with a seeded voice/pitch from :data:`VOICES` and a gap
    of ``gap_s`` +-30 %. The signal starts with ``lead_s`` of silence; the last phrase is cut (with
    a 20 ms fade-out) where the duration ends. :func:`phrase_schedule` lists what is spoken.
    """
    schedule = phrase_schedule(fs, total_s, gap_s, seed, phrases, lead_s, speed_wpm)
    out = np.zeros(int(round(total_s * fs)))
    for p in schedule:
        seg = speech(p.text, fs=fs, voice=p.voice, speed_wpm=speed_wpm, pitch=p.pitch)
        seg = seg[: p.n_samples]
        if p.truncated:
            n_fade = min(int(0.02 * fs), p.n_samples)
            seg[p.n_samples - n_fade :] *= np.linspace(1.0, 0.0, n_fade)
        out[p.start : p.start + p.n_samples] = seg
    return out, activity_mask(out)
