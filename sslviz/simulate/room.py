"""``simulate()``: a recording in a shoebox room, composed of placement, rendering, noise and SNR.

Timing of the returned signals: ``SimResult.audio[n]`` is what the mics hear at sample ``n``; the
source emitted sample ``n`` at sample 0-based time ``n`` and it reaches the array centroid
``round(distance_m / c * fs)`` samples later (pyroomacoustics' fractional-delay offset is removed).
``mask`` and ``truth_azimuth_deg`` are shifted by that same propagation delay so that they line up
with the audio at the mics.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from sslviz.engine.localization import wrap_deg
from sslviz.errors import SslvizError
from sslviz.simulate.noise import NOISE_KINDS, NoiseKind, diffuse_noise, white_noise
from sslviz.simulate.phrases import activity_mask
from sslviz.simulate.placement import (
    AzimuthFunction,
    AzimuthSpec,
    _noise_positions,
    azimuth_function,
    distance_function,
    place_array,
    place_source,
    room_dimensions,
    rotate_yaw,
)
from sslviz.simulate.rendering import _import_pra, render_room, speech_image
from sslviz.simulate.snr import scale_to_snr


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


def _check_arguments(
    mics_rel: np.ndarray,
    src_sig: np.ndarray,
    fs: int,
    distance_m: float,
    block_s: float,
    noise: str,
    n_noise_sources: int,
    kinds: tuple[NoiseKind, ...],
) -> None:
    if mics_rel.ndim != 2 or mics_rel.shape[1] != 3 or mics_rel.shape[0] < 1:
        raise SslvizError(f"simulate: mic positions must be (n_mics, 3), got {mics_rel.shape}")
    if src_sig.ndim != 1 or src_sig.shape[0] == 0:
        raise SslvizError(f"simulate: source must be a non-empty 1-D signal, got {src_sig.shape}")
    if fs <= 0 or distance_m <= 0 or block_s <= 0:
        raise SslvizError("simulate: fs, distance_m and block_s must be positive")
    if noise not in ("white", "diffuse", "point"):
        raise SslvizError(f"simulate: noise must be 'white', 'diffuse' or 'point', got {noise!r}")
    if noise != "white" and n_noise_sources < 1:
        raise SslvizError(f"simulate: {noise} noise needs at least one noise source")
    if noise != "white" and (not kinds or set(kinds) - {"babble", "pink", "white", "fan", "tv"}):
        raise SslvizError(f"simulate: noise_kinds must be babble/pink/white/fan/tv, got {kinds}")


def _heard_at_mics(
    src_mask: np.ndarray,
    az_fn: AzimuthFunction,
    static_az: float | None,
    delay: int,
    fs: int,
    delay_fn: AzimuthFunction | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(mask, truth azimuth) ``(n,)`` at the mics: emission time plus ``delay`` samples.

    ``delay_fn`` (a source whose distance changes): the truth's delay in samples at each mic
    time (s) instead of ``delay``; the mask keeps ``delay``.
    """
    n = src_mask.shape[0]
    mask = np.zeros(n, dtype=bool)
    mask[delay:] = src_mask[: max(n - delay, 0)]
    if static_az is not None:
        return mask, np.full(n, float(wrap_deg(static_az)))
    if delay_fn is not None:
        t_mic = np.arange(n) / fs
        return mask, wrap_deg(az_fn(np.maximum(t_mic - delay_fn(t_mic) / fs, 0.0)))
    t_emit = np.maximum(np.arange(n) - delay, 0) / fs
    return mask, wrap_deg(az_fn(t_emit))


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
    noise: Literal["white", "diffuse", "point"] = "white",
    n_noise_sources: int = 4,
    seed: int = 0,
    max_order: int | None = None,
    source_mask: np.ndarray | None = None,
    block_s: float = 0.05,
    noise_kinds: Sequence[NoiseKind] = NOISE_KINDS,
    array_yaw_deg: float = 0.0,
    source_height_m: float = 0.0,
    distance_track_m: Sequence[Sequence[float]] | None = None,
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
    - ``noise="point"``: as ``"diffuse"`` but the sources only keep 1 m from the array (a fan, a
      TV: ``noise_kinds=("fan",)`` or ``("tv",)``; a TV at 0..10 dB below the talker is
      ``snr_db`` 0..10).
    - ``array_yaw_deg``: the array turned by this about z in the room; ``mic_positions_m`` and
      every azimuth (given and returned) stay in the array's own frame.
    - ``source_height_m``: the source's mouth this far above the mics' centroid (the distance
      stays horizontal; the truth is the azimuth).
    - ``distance_track_m`` ``[(t_s, distance_m), ...]``: the source's horizontal distance over
      time, linear in between (walking past: azimuth and distance change together); the truth
      azimuth then follows each sample's own propagation delay.

    Deterministic for a given ``seed``. The output has ``len(source)`` samples (the reverberant
    tail past the end is dropped).
    """
    _import_pra()  # fail before any work when the extra is missing
    mics_rel = np.asarray(mic_positions_m, dtype=np.float64)
    src_sig = np.asarray(source, dtype=np.float64)
    fs = int(fs)
    kinds = tuple(noise_kinds)
    _check_arguments(mics_rel, src_sig, fs, distance_m, block_s, noise, n_noise_sources, kinds)
    n, n_mics = src_sig.shape[0], mics_rel.shape[0]
    room_dim = room_dimensions(room_dim_m)
    centre, mics = place_array(rotate_yaw(mics_rel, array_yaw_deg), room_dim, array_center_m)
    ref = mics.mean(axis=0)
    az_fn, moving, track = azimuth_function(azimuth_deg)
    dist_fn = None if distance_track_m is None else distance_function(distance_track_m)
    moving = moving or dist_fn is not None
    blocks = place_source(
        az_fn,
        moving,
        n,
        fs,
        block_s,
        ref,
        distance_m,
        room_dim,
        height_m=source_height_m,
        distance_fn=dist_fn,
        yaw_deg=array_yaw_deg,
    )

    # One generator for every random draw, in this order: noise positions, then noise signals.
    rng = np.random.default_rng(seed)
    diffuse = noise != "white" and math.isfinite(snr_db)
    noise_pos = (
        _noise_positions(
            rng,
            n_noise_sources,
            room_dim,
            ref,
            blocks.positions_m,
            **({"min_distance_m": 1.0} if noise == "point" else {}),
        )
        if diffuse
        else np.zeros((0, 3))
    )
    room = render_room(
        room_dim, fs, mics, np.concatenate([blocks.positions_m, noise_pos]), rt60_s, max_order
    )
    speech_img = speech_image(room, src_sig, blocks)

    c = room.speed_of_sound_m_s
    delay_fn: AzimuthFunction | None = None
    if dist_fn is None and source_height_m == 0.0:
        delay = int(round(distance_m / c * fs))
    else:
        d0 = distance_m if dist_fn is None else float(dist_fn(np.zeros(1))[0])
        delay = int(round(math.hypot(d0, source_height_m) / c * fs))
        if dist_fn is not None:
            fn = dist_fn

            def delay_fn(t: np.ndarray) -> np.ndarray:
                return np.hypot(fn(t), source_height_m) / c * fs

    src_mask = activity_mask(src_sig) if source_mask is None else np.asarray(source_mask, bool)
    if src_mask.shape != (n,):
        raise SslvizError(f"simulate: source_mask must be ({n},), got {src_mask.shape}")
    static_az = None if moving else float(blocks.azimuth_deg[0])
    mask, truth = _heard_at_mics(src_mask, az_fn, static_az, delay, fs, delay_fn)

    if not math.isfinite(snr_db):
        if snr_db < 0:
            raise SslvizError("simulate: snr_db must not be -inf")
        noise_sig = np.zeros((n, n_mics))
    else:
        if noise == "white":
            noise_sig = white_noise(rng, n, n_mics)
        else:
            rirs = [room.rir(blocks.n_blocks + k) for k in range(n_noise_sources)]
            noise_sig = diffuse_noise(rng, n, n_mics, fs, kinds, rirs)
        scale_to_snr(speech_img, noise_sig, mask, snr_db)

    metadata: dict[str, Any] = {
        "room_dim_m": room_dim.tolist(),
        "array_center_m": centre.tolist(),
        "mic_positions_abs_m": mics.tolist(),
        "source_positions_m": blocks.positions_m.tolist(),
        "block_times_s": blocks.times_s.tolist(),
        "noise_positions_m": noise_pos.tolist(),
        "distance_m": float(distance_m),
        "rt60_nominal_s": float(rt60_s),
        "rt60_measured_s": room.measured_rt60_s(),
        "e_absorption": room.e_absorption,
        "max_order": room.max_order,
        "snr_db": float(snr_db),
        "noise": noise,
        "n_noise_sources": int(noise_pos.shape[0]),
        "noise_kinds": [kinds[k % len(kinds)] for k in range(noise_pos.shape[0])],
        "seed": int(seed),
        "speed_of_sound_m_s": c,
        "propagation_delay_samples": delay,
        "moving": moving,
    }
    if array_yaw_deg != 0.0 or source_height_m != 0.0 or dist_fn is not None:
        metadata["array_yaw_deg"] = float(array_yaw_deg)
        metadata["source_height_m"] = float(source_height_m)
        metadata["distance_track_m"] = (
            None if distance_track_m is None else [list(map(float, r)) for r in distance_track_m]
        )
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
