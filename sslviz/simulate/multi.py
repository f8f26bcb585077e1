"""Several sources in one simulated room: talkers with their own voices, and noise sources.

Composed from :func:`sslviz.simulate.simulate`, one call per source, all with the same room
(``room_dim_m``, ``array_center_m``, ``seed``, ``rt60_s``, ``max_order``): the first source's
call also renders the room's noise at ``snr_db`` (speech power of the first source over its
active samples at mic 0, over noise power at mic 0), the others are rendered without noise, and
the images are summed. So the noise is added once, and each source keeps the timing rules of
:mod:`sslviz.simulate.room` (its truth and activity are shifted by its propagation delay).

Each source's level is set at the array: its image power over its active samples at mic 0 is
``level_db`` relative to the first source's (a fan or a TV is set the same way, over all its
samples). What :func:`simulate` cannot express, and so this module does not either: a source
whose distance changes (a moving source keeps its distance and moves on an arc), and a source
that is not at the array's height.

Shapes: ``S`` sources, ``n`` samples, ``M`` mics. Speech comes from espeak-ng; each talker
speaks every phrase in one voice of :data:`sslviz.simulate.phrases.VOICES`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from sslviz.errors import SslvizError
from sslviz.files.truth import Truth
from sslviz.simulate.noise import point_source_signal
from sslviz.simulate.phrases import PHRASES, VOICES, activity_mask, speech
from sslviz.simulate.room import simulate

Kind = Literal["talker", "fan", "tv"]


@dataclass(frozen=True)
class Source:
    """One source of a scene, before rendering.

    ``signal`` ``(n,)`` and its activity ``mask`` ``(n,)`` bool (emission time); ``azimuth_deg``
    a number or a track ``[(t_s, az_deg), ...]``; ``level_db`` at the array, relative to the
    scene's first source.
    """

    label: str
    kind: Kind
    signal: np.ndarray
    mask: np.ndarray
    azimuth_deg: float | tuple[tuple[float, float], ...]
    distance_m: float
    level_db: float = 0.0


@dataclass
class MultiResult:
    """A rendered scene: ``audio`` ``(n, M)`` = the sum of ``images`` ``(S, n, M)`` + ``noise``.

    ``truth_deg`` ``(S, n)``: each source's azimuth heard at each sample (deg, (-180, 180]);
    ``active`` ``(S, n)`` bool: its activity at the mics. ``labels``/``kinds`` name the sources.
    """

    audio: np.ndarray
    fs: int
    truth_deg: np.ndarray
    active: np.ndarray
    images: np.ndarray
    noise: np.ndarray
    labels: tuple[str, ...]
    kinds: tuple[Kind, ...]
    azimuths: tuple[float | tuple[tuple[float, float], ...], ...]
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def n_sources(self) -> int:
        return len(self.labels)

    def truths(self, min_gap_s: float = 0.1) -> tuple[Truth, ...]:
        """One :class:`Truth` per source for a sidecar: its azimuth or track (emission times),
        its activity at the mics as ``speech_s`` spans (gaps under ``min_gap_s`` merged), its
        label."""
        out = []
        for s, az in enumerate(self.azimuths):
            spans = activity_spans(self.active[s], self.fs, min_gap_s)
            if isinstance(az, tuple):
                out.append(Truth(track=az, speech_s=spans, label=self.labels[s]))
            else:
                out.append(Truth(azimuth_deg=az, speech_s=spans, label=self.labels[s]))
        return tuple(out)


def activity_spans(
    mask: np.ndarray, fs: int, min_gap_s: float = 0.1
) -> tuple[tuple[float, float], ...]:
    """``(start_s, end_s)`` runs of a per-sample mask, rounded outwards to the millisecond;
    gaps under ``min_gap_s`` are merged."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], np.asarray(mask, np.int8), [0]])))
    spans: list[tuple[float, float]] = []
    for start, end in zip(edges[::2] / fs, edges[1::2] / fs, strict=True):
        if spans and start - spans[-1][1] < min_gap_s:
            spans[-1] = (spans[-1][0], float(end))
        else:
            spans.append((float(start), float(end)))
    return tuple(
        (math.floor(a * 1000 + 1e-6) / 1000, math.ceil(b * 1000 - 1e-6) / 1000) for a, b in spans
    )


def talker_speech(
    fs: int,
    total_s: float,
    voice: int,
    turns_s: Sequence[tuple[float, float]],
    seed: int = 0,
    gap_s: float = 0.3,
) -> tuple[np.ndarray, np.ndarray]:
    """One talker's ``(signal, mask)`` ``(round(total_s * fs),)``: phrases in voice
    ``VOICES[voice]``, spoken one after another inside each ``(start_s, end_s)`` turn (the
    last cut with a 20 ms fade), gaps of ``gap_s`` +-30 %, phrase order seeded."""
    n = int(round(total_s * fs))
    if n <= 0 or not 0 <= voice < len(VOICES):
        raise SslvizError(f"talker_speech: need total_s > 0 and a voice in 0..{len(VOICES) - 1}")
    rng = np.random.default_rng(seed)
    name, pitch = VOICES[voice]
    order = rng.permutation(len(PHRASES))
    out = np.zeros(n)
    k = 0
    for start_s, end_s in turns_s:
        pos, end = int(round(start_s * fs)), min(int(round(end_s * fs)), n)
        while pos < end:
            seg = speech(PHRASES[order[k % len(order)]], fs=fs, voice=name, pitch=pitch)
            k += 1
            take = min(seg.shape[0], end - pos)
            seg = seg[:take]
            if take < seg.shape[0] or pos + take == end:
                fade = min(int(0.02 * fs), take)
                seg[take - fade :] *= np.linspace(1.0, 0.0, fade)
            out[pos : pos + take] = seg
            pos += take + int(round(gap_s * fs * rng.uniform(0.7, 1.3)))
    return out, activity_mask(out)


def alternating_turns(
    total_s: float, rng: np.random.Generator, lead_s: float = 0.3
) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """Turn-taking: (A's turns, B's turns), 1.2-2.4 s each, alternating, 0.1-0.4 s apart."""
    a: list[tuple[float, float]] = []
    b: list[tuple[float, float]] = []
    t, who = lead_s, 0
    while t < total_s - 0.3:
        length = float(rng.uniform(1.2, 2.4))
        (a if who == 0 else b).append((t, min(t + length, total_s)))
        t += length + float(rng.uniform(0.1, 0.4))
        who = 1 - who
    return a, b


def noise_source(kind: Kind, n: int, fs: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``(signal, mask)`` ``(n,)`` of a stationary noise source: ``"fan"`` (pink noise with a
    blade-pass hum at 90 Hz and its harmonics; always active) or ``"tv"`` (babble of three
    espeak-ng voices; active where :func:`activity_mask` says)."""
    rng = np.random.default_rng(seed)
    if kind == "fan":
        x = point_source_signal(rng, "pink", n, fs)
        t = np.arange(n) / fs
        hum = sum(
            np.sin(2 * np.pi * 90.0 * h * t + rng.uniform(0, 2 * np.pi)) / h for h in (1, 2, 3)
        )
        x = x + 0.3 * hum
        return x / float(np.sqrt(np.mean(x * x))), np.ones(n, dtype=bool)
    if kind == "tv":
        x = point_source_signal(rng, "babble", n, fs)
        return x, activity_mask(x)
    raise SslvizError(f"noise_source: kind must be 'fan' or 'tv', got {kind!r}")


def render(
    mic_positions_m: np.ndarray,
    sources: Sequence[Source],
    fs: int,
    rt60_s: float,
    snr_db: float,
    room_dim_m: Sequence[float],
    array_center_m: Sequence[float] | None = None,
    noise: Literal["white", "diffuse"] = "white",
    seed: int = 0,
    max_order: int | None = None,
) -> MultiResult:
    """Render ``sources`` (the first one sets the SNR; see the module docstring) in one room."""
    if not sources:
        raise SslvizError("simulate.multi: no sources")
    n = sources[0].signal.shape[0]
    if any(s.signal.shape != (n,) or s.mask.shape != (n,) for s in sources):
        raise SslvizError("simulate.multi: every source needs a (n,) signal and mask, same n")
    images, truths, actives, meta = [], [], [], []
    noise_sig: np.ndarray | None = None
    for k, src in enumerate(sources):
        res = simulate(
            mic_positions_m,
            src.signal,
            fs,
            list(map(list, src.azimuth_deg))
            if isinstance(src.azimuth_deg, tuple)
            else src.azimuth_deg,
            src.distance_m,
            rt60_s,
            snr_db if k == 0 else math.inf,
            room_dim_m=room_dim_m,
            array_center_m=array_center_m,
            noise=noise,
            seed=seed,
            max_order=max_order,
            source_mask=src.mask,
        )
        if k == 0:
            noise_sig = res.noise
        images.append(res.speech)
        truths.append(res.truth_azimuth_deg)
        actives.append(res.mask)
        meta.append(res.metadata)
    assert noise_sig is not None
    ref = float(np.mean(images[0][actives[0], 0] ** 2))
    for k in range(1, len(sources)):
        own = float(np.mean(images[k][actives[k], 0] ** 2)) if np.any(actives[k]) else 0.0
        if own > 0:
            images[k] = images[k] * math.sqrt(ref / own * 10.0 ** (sources[k].level_db / 10.0))
    stack = np.stack(images)
    return MultiResult(
        audio=stack.sum(axis=0) + noise_sig,
        fs=fs,
        truth_deg=np.stack(truths),
        active=np.stack(actives),
        images=stack,
        noise=noise_sig,
        labels=tuple(s.label for s in sources),
        kinds=tuple(s.kind for s in sources),
        azimuths=tuple(s.azimuth_deg for s in sources),
        metadata={"sources": meta, "snr_db": float(snr_db), "seed": int(seed)},
    )
