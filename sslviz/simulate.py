"""Simulated rooms for tests, benchmarks and the demo recordings.

Speech comes from the ``espeak-ng`` command line; rooms come from pyroomacoustics (an optional
``[test]`` extra, imported lazily). Conventions are those of :mod:`sslviz.engine.geometry`: mic
positions ``(n_mics, 3)`` metres, x forward, y left, z up, azimuth 0 deg = +x, counter-clockwise
positive; audio is ``(n_samples, n_channels)``.

Timing of the returned signals: ``SimResult.audio[n]`` is what the mics hear at sample ``n``; the
source emitted sample ``n`` at sample 0-based time ``n`` and it reaches the array centroid
``round(distance_m / c * fs)`` samples later (pyroomacoustics' fractional-delay offset is removed).
``mask`` and ``truth_azimuth_deg`` are shifted by that same propagation delay so that they line up
with the audio at the mics.
"""

from __future__ import annotations

import functools
import math
import shutil
import subprocess
import tempfile
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import soundfile as sf
from scipy.signal import fftconvolve, oaconvolve, resample_poly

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

NoiseKind = Literal["babble", "pink", "white"]

NOISE_KINDS: tuple[NoiseKind, ...] = ("babble", "pink")
"""Default kinds of the ``noise="diffuse"`` point sources, cycled over the sources."""

NOISE_MIN_DISTANCE_M = 2.0
"""Smallest distance from a ``noise="diffuse"`` point source to the array centroid, metres."""

MAX_ORDER_CAP = 17
"""Default cap on the image-source order when ``max_order`` is not given (speed)."""

SOURCE_MARGIN_M = 0.3
"""Smallest distance from a speech source to any wall, metres."""

ACTIVITY_FRAME = 512
ACTIVITY_HOP = 256
ACTIVITY_THRESHOLD_DB = -35.0
"""Speech-activity rule: frame energy within this many dB of the loudest frame."""

SENSOR_NOISE_DB = -20.0
"""With ``noise="diffuse"``: level of the independent sensor noise relative to the diffuse part."""

AzimuthSpec = float | Callable[[float], float] | Sequence[Sequence[float]]
"""A fixed azimuth (deg), a function of time (s -> deg) or a track ``[(t_s, az_deg), ...]``."""


def _import_pra() -> Any:
    try:
        import pyroomacoustics as pra
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise SslvizError(
            "room simulation needs pyroomacoustics: pip install 'sslviz[test]'"
        ) from exc
    return pra


# --------------------------------------------------------------------------------------- speech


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


# ------------------------------------------------------------------------------------- rooms


@dataclass
class SimResult:
    """A simulated recording.

    ``audio`` ``(n_samples, n_mics)`` float64 = ``speech + noise``; ``speech`` is the reverberant
    speech image at the mics and ``noise`` the scaled noise, same shape. ``truth_azimuth_deg``
    ``(n_samples,)`` is the source azimuth heard at each sample (deg, in (-180, 180]), ``mask``
    ``(n_samples,)`` bool the speech activity at the mics. ``track`` is the ``[(t_s, az_deg), ...]``
    track when one was given (times are emission times). ``metadata`` holds the room, the
    positions and the acoustics actually used.
    """

    audio: np.ndarray
    fs: int
    truth_azimuth_deg: np.ndarray
    mask: np.ndarray
    speech: np.ndarray
    noise: np.ndarray
    track: list[tuple[float, float]] | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        return self.audio.shape[0] / self.fs


def _wrap_deg(az: np.ndarray) -> np.ndarray:
    """Wrap degrees to (-180, 180]."""
    return 180.0 - np.mod(180.0 - np.asarray(az, dtype=np.float64), 360.0)


def _azimuth_function(
    azimuth_deg: AzimuthSpec,
) -> tuple[Callable[[np.ndarray], np.ndarray], bool, list[tuple[float, float]] | None]:
    """(vectorized az(t), is_moving, track) for a fixed azimuth, a callable or a track."""
    if isinstance(azimuth_deg, int | float | np.number):
        value = float(azimuth_deg)
        if not math.isfinite(value):
            raise SslvizError(f"simulate: azimuth must be finite, got {azimuth_deg}")
        return (lambda t: np.full(np.shape(t), value)), False, None
    if callable(azimuth_deg):
        fn = azimuth_deg

        def vec(t: np.ndarray) -> np.ndarray:
            return np.fromiter((float(fn(float(v))) for v in np.ravel(t)), float, np.size(t))

        return vec, True, None
    track = np.asarray(azimuth_deg, dtype=np.float64)
    if track.ndim != 2 or track.shape[1] != 2 or track.shape[0] < 1:
        raise SslvizError(
            f"simulate: a track must be rows of [time_s, azimuth_deg], got shape {track.shape}"
        )
    if not np.all(np.isfinite(track)) or np.any(np.diff(track[:, 0]) <= 0):
        raise SslvizError("simulate: track times must be finite and strictly increasing")
    pairs = [(float(t), float(a)) for t, a in track]
    if track.shape[0] == 1:
        value = float(track[0, 1])
        return (lambda t: np.full(np.shape(t), value)), False, pairs
    return (lambda t: np.interp(t, track[:, 0], track[:, 1])), True, pairs


def _room_acoustics(
    pra: Any, rt60_s: float, room_dim: np.ndarray, max_order: int | None
) -> tuple[float, int]:
    """(energy absorption, image-source order) for the requested RT60."""
    if max_order is not None and max_order < 0:
        raise SslvizError(f"simulate: max_order must be >= 0, got {max_order}")
    if rt60_s <= 0.0 or max_order == 0:
        return 1.0, 0
    try:
        e_absorption, order = pra.inverse_sabine(rt60_s, room_dim.tolist())
    except ValueError as exc:
        raise SslvizError(
            f"simulate: RT60 {rt60_s} s is too short for a {room_dim.tolist()} m room"
        ) from exc
    order = min(int(order), MAX_ORDER_CAP) if max_order is None else int(max_order)
    return float(min(e_absorption, 1.0)), order


def _inside(p: np.ndarray, room_dim: np.ndarray, margin: float) -> bool:
    return bool(np.all(p >= margin) and np.all(p <= room_dim - margin))


def _pink(rng: np.random.Generator, n: int) -> np.ndarray:
    spec = np.fft.rfft(rng.standard_normal(n))
    f = np.arange(spec.shape[0], dtype=np.float64)
    f[0] = 1.0
    return np.fft.irfft(spec / np.sqrt(f), n)


def _babble(rng: np.random.Generator, n: int, fs: int, n_voices: int = 3) -> np.ndarray:
    out = np.zeros(n)
    for _ in range(n_voices):
        x, _ = speech_phrases(fs, n / fs, gap_s=0.1, seed=int(rng.integers(2**31)), lead_s=0.0)
        out += np.roll(x[:n], int(rng.integers(n)))
    return out


def _noise_positions(
    rng: np.random.Generator,
    k: int,
    room_dim: np.ndarray,
    centre: np.ndarray,
    avoid: np.ndarray,
) -> np.ndarray:
    """``(k, 3)`` random noise-source positions, >= 0.5 m from the walls and the speech source.

    They keep :data:`NOISE_MIN_DISTANCE_M` from the array centroid (1 m in rooms too small for
    that), so that the noise reaches the array mostly as reverberation, not as a direct path.
    """
    lo = np.array([0.5, 0.5, 0.5])
    hi = np.array([room_dim[0] - 0.5, room_dim[1] - 0.5, max(min(2.0, room_dim[2] - 0.5), 0.5)])
    for min_dist in (NOISE_MIN_DISTANCE_M, 1.0):
        out: list[np.ndarray] = []
        for _ in range(5000):
            p = rng.uniform(lo, hi)
            far = np.linalg.norm(p - centre) >= min_dist
            if far and np.min(np.linalg.norm(avoid - p, axis=1)) >= 0.5:
                out.append(p)
                if len(out) == k:
                    return np.array(out)
    raise SslvizError("simulate: could not place the diffuse noise sources in the room")


def _stack_rirs(rir: list[list[np.ndarray]], src: int, n_mics: int, skip: int) -> np.ndarray:
    """``(length, n_mics)`` RIR of source ``src`` with the first ``skip`` samples dropped."""
    parts = [np.asarray(rir[m][src], dtype=np.float64)[skip:] for m in range(n_mics)]
    out = np.zeros((max(p.shape[0] for p in parts), n_mics))
    for m, p in enumerate(parts):
        out[: p.shape[0], m] = p
    return out


def simulate(
    mic_positions_m: np.ndarray,
    source: np.ndarray,
    fs: int,
    azimuth_deg: AzimuthSpec,
    distance_m: float,
    rt60_s: float,
    snr_db: float,
    room_dim_m: Sequence[float] = (7.0, 6.0, 3.0),
    array_center_m: Sequence[float] | None = None,
    noise: Literal["white", "diffuse"] = "white",
    n_noise_sources: int = 4,
    seed: int = 0,
    max_order: int | None = None,
    source_mask: np.ndarray | None = None,
    block_s: float = 0.05,
    noise_kinds: Sequence[NoiseKind] = NOISE_KINDS,
) -> SimResult:
    """Simulate ``source`` played in a shoebox room and recorded by the array.

    - ``mic_positions_m`` ``(n_mics, 3)`` metres relative to ``array_center_m`` (default: centre of
      the floor plan at height 1.0 m). The source stands ``distance_m`` from the mics' centroid,
      horizontally, at ``azimuth_deg`` and at the centroid's height, >= 0.3 m from every wall.
    - ``azimuth_deg``: a number (static), a function of time in s, or a track
      ``[(t_s, az_deg), ...]`` linear in between (held constant outside). A moving source is
      simulated in blocks of ``block_s`` hop (Hann windows of twice that, overlap-added), each
      convolved with the RIR of the position at the block's centre time.
    - ``rt60_s`` sets the wall absorption with ``pra.inverse_sabine``; the image order is that
      given by ``inverse_sabine`` capped at :data:`MAX_ORDER_CAP` unless ``max_order`` is given
      (``max_order=0`` or ``rt60_s<=0`` is anechoic). The cap shortens the late tail, so the
      measured RT60 (``metadata["rt60_measured_s"]``) can be below the nominal one.
    - ``snr_db``: speech power over the speech-active samples at mic 0 / noise power at mic 0
      (``math.inf`` for no noise). ``noise="white"``: independent white noise per mic;
      ``"diffuse"``: ``n_noise_sources`` point sources at random positions (>= 2 m from the
      array where the room allows), convolved with the room, plus independent sensor noise
      20 dB below them; their kinds cycle through ``noise_kinds`` (babble of espeak-ng voices,
      pink or white noise; the default leaves out white point sources, which swamp speech above
      ~4 kHz).
    - ``source_mask``: the speech activity of ``source`` (e.g. from :func:`speech_phrases`);
      computed with :func:`activity_mask` when None.

    Deterministic for a given ``seed``. The output has ``len(source)`` samples (the reverberant
    tail past the end is dropped).
    """
    pra = _import_pra()
    mics_rel = np.asarray(mic_positions_m, dtype=np.float64)
    if mics_rel.ndim != 2 or mics_rel.shape[1] != 3 or mics_rel.shape[0] < 1:
        raise SslvizError(f"simulate: mic positions must be (n_mics, 3), got {mics_rel.shape}")
    src_sig = np.asarray(source, dtype=np.float64)
    if src_sig.ndim != 1 or src_sig.shape[0] == 0:
        raise SslvizError(f"simulate: source must be a non-empty 1-D signal, got {src_sig.shape}")
    fs = int(fs)
    if fs <= 0 or distance_m <= 0 or block_s <= 0:
        raise SslvizError("simulate: fs, distance_m and block_s must be positive")
    if noise not in ("white", "diffuse"):
        raise SslvizError(f"simulate: noise must be 'white' or 'diffuse', got {noise!r}")
    if noise == "diffuse" and n_noise_sources < 1:
        raise SslvizError("simulate: diffuse noise needs at least one noise source")
    kinds = tuple(noise_kinds)
    if noise == "diffuse" and (not kinds or set(kinds) - {"babble", "pink", "white"}):
        raise SslvizError(f"simulate: noise_kinds must be babble/pink/white, got {kinds}")
    n = src_sig.shape[0]
    n_mics = mics_rel.shape[0]
    room_dim = np.asarray(room_dim_m, dtype=np.float64)
    if room_dim.shape != (3,) or np.any(room_dim <= 0):
        raise SslvizError(f"simulate: room_dim_m must be 3 positive lengths, got {room_dim_m}")
    centre = (
        np.array([room_dim[0] / 2, room_dim[1] / 2, 1.0])
        if array_center_m is None
        else np.asarray(array_center_m, dtype=np.float64)
    )
    mics = centre + mics_rel
    for m, p in enumerate(mics):
        if not _inside(p, room_dim, 0.05):
            raise SslvizError(f"simulate: mic {m} at {p.round(3).tolist()} m is outside the room")
    ref = mics.mean(axis=0)

    az_fn, moving, track = _azimuth_function(azimuth_deg)
    if moving:
        hop = max(int(round(block_s * fs)), 1)
        n_blocks = int(math.ceil(n / hop)) + 1
        block_t = np.arange(n_blocks) * hop / fs
    else:
        hop = n
        block_t = np.zeros(1)
    block_az = np.asarray(az_fn(block_t), dtype=np.float64)
    rad = np.deg2rad(block_az)
    src_pos = ref + distance_m * np.stack([np.cos(rad), np.sin(rad), np.zeros_like(rad)], axis=1)
    for p, a in zip(src_pos, block_az, strict=True):
        if not _inside(p, room_dim, SOURCE_MARGIN_M):
            raise SslvizError(
                f"simulate: a source {distance_m} m away at {a:.1f} deg lands at "
                f"{p.round(2).tolist()} m, outside the {room_dim.tolist()} m room "
                f"(with a {SOURCE_MARGIN_M} m margin); use a bigger room or move the array"
            )

    rng = np.random.default_rng(seed)
    noise_pos = (
        _noise_positions(rng, n_noise_sources, room_dim, ref, src_pos)
        if noise == "diffuse" and math.isfinite(snr_db)
        else np.zeros((0, 3))
    )

    e_absorption, order = _room_acoustics(pra, rt60_s, room_dim, max_order)
    room = pra.ShoeBox(
        room_dim.tolist(),
        fs=fs,
        materials=pra.Material(e_absorption),
        max_order=order,
        air_absorption=False,
        ray_tracing=False,
        use_rand_ism=False,
    )
    room.add_microphone_array(mics.T)
    for p in (*src_pos, *noise_pos):
        room.add_source(p.tolist())
    room.compute_rir()
    c = float(room.c)
    skip = int(pra.constants.get("frac_delay_length")) // 2

    # Speech image at the mics.
    if not moving:
        rir = _stack_rirs(room.rir, 0, n_mics, skip)
        speech_img = oaconvolve(src_sig[:, None], rir, axes=0)[:n]
    else:
        win = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(2 * hop) / (2 * hop))  # sums to 1 at hop
        speech_img = np.zeros((n + 2 * hop, n_mics))
        for k in range(n_blocks):
            start = (k - 1) * hop
            lo, hi = max(start, 0), min(start + 2 * hop, n)
            if hi <= lo:
                continue
            seg = src_sig[lo:hi] * win[lo - start : hi - start]
            if not np.any(seg):
                continue
            rir = _stack_rirs(room.rir, k, n_mics, skip)
            y = fftconvolve(seg[:, None], rir, axes=0)
            stop = min(lo + y.shape[0], speech_img.shape[0])
            speech_img[lo:stop] += y[: stop - lo]
        speech_img = speech_img[:n]

    # Mask and truth at the mics: emission time plus the propagation delay to the centroid.
    delay = int(round(distance_m / c * fs))
    src_mask = activity_mask(src_sig) if source_mask is None else np.asarray(source_mask, bool)
    if src_mask.shape != (n,):
        raise SslvizError(f"simulate: source_mask must be ({n},), got {src_mask.shape}")
    mask = np.zeros(n, dtype=bool)
    mask[delay:] = src_mask[: max(n - delay, 0)]
    t_emit = np.maximum(np.arange(n) - delay, 0) / fs
    truth = _wrap_deg(az_fn(t_emit)) if moving else np.full(n, float(_wrap_deg(block_az[0])))

    # Noise, scaled to the SNR at mic 0.
    if not math.isfinite(snr_db):
        if snr_db < 0:
            raise SslvizError("simulate: snr_db must not be -inf")
        noise_sig = np.zeros((n, n_mics))
    else:
        if noise == "white":
            noise_sig = rng.standard_normal((n, n_mics))
        else:
            noise_sig = np.zeros((n, n_mics))
            for k in range(n_noise_sources):
                kind = kinds[k % len(kinds)]
                if kind == "babble":
                    x = _babble(rng, n, fs)
                elif kind == "pink":
                    x = _pink(rng, n)
                else:
                    x = rng.standard_normal(n)
                x = x / max(float(np.sqrt(np.mean(x * x))), 1e-12)
                rir = _stack_rirs(room.rir, src_pos.shape[0] + k, n_mics, skip)
                noise_sig += oaconvolve(x[:, None], rir, axes=0)[:n]
            p_diffuse = float(np.mean(noise_sig**2))
            sensor = rng.standard_normal((n, n_mics))
            noise_sig += sensor * math.sqrt(p_diffuse * 10.0 ** (SENSOR_NOISE_DB / 10.0))
        if not np.any(mask):
            raise SslvizError("simulate: the source has no speech-active samples to set the SNR")
        p_speech = float(np.mean(speech_img[mask, 0] ** 2))
        p_noise = float(np.mean(noise_sig[:, 0] ** 2))
        noise_sig *= math.sqrt(p_speech / (p_noise * 10.0 ** (snr_db / 10.0)))

    rt60_measured: float | None = None
    if order > 0:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rt60_measured = float(
                    pra.experimental.measure_rt60(room.rir[0][0], fs=fs, decay_db=20)
                )
        except Exception:  # pragma: no cover - measurement is informative only
            rt60_measured = None

    metadata: dict[str, Any] = {
        "room_dim_m": room_dim.tolist(),
        "array_center_m": centre.tolist(),
        "mic_positions_abs_m": mics.tolist(),
        "source_positions_m": src_pos.tolist(),
        "block_times_s": block_t.tolist(),
        "noise_positions_m": noise_pos.tolist(),
        "distance_m": float(distance_m),
        "rt60_nominal_s": float(rt60_s),
        "rt60_measured_s": rt60_measured,
        "e_absorption": e_absorption,
        "max_order": order,
        "snr_db": float(snr_db),
        "noise": noise,
        "n_noise_sources": int(noise_pos.shape[0]),
        "noise_kinds": [kinds[k % len(kinds)] for k in range(noise_pos.shape[0])],
        "seed": int(seed),
        "speed_of_sound_m_s": c,
        "propagation_delay_samples": delay,
        "moving": moving,
    }
    return SimResult(
        audio=speech_img + noise_sig,
        fs=fs,
        truth_azimuth_deg=truth,
        mask=mask,
        speech=speech_img,
        noise=noise_sig,
        track=track,
        metadata=metadata,
    )
