"""The Python API: localize a recording or an array of samples, and log results to Rerun.

>>> import sslviz
>>> frames = sslviz.localize("recordings/tirot-1m-az030.wav")   # array from the sidecar
>>> frames.center_time_s, frames.azimuth_deg, frames.confidence  # (F,) numpy arrays

For a stream, :class:`sslviz.Engine` takes blocks at the engine rate (16 kHz) and returns the
frames each block completes; any block split gives the same frames.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from sslviz.app.setup import EngineRequest, check_recording, resolve_config
from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.result import FrameBatch
from sslviz.errors import SslvizError
from sslviz.files.presets import load_array
from sslviz.files.sidecar import RecordingMeta, load_sidecar

# The engine (sslviz.engine.engine, with scipy.fft: 0.6-0.8 s) is imported by the functions
# that run it, so ``import sslviz.api`` stays cheap (numpy, soundfile and the file readers).
ArrayLike = ArrayGeometry | str | Path
ConfigLike = EngineConfig | str


def localize(
    source: str | Path | np.ndarray,
    *,
    array: ArrayLike | None = None,
    fs: int | None = None,
    config: ConfigLike | None = None,
) -> FrameBatch:
    """Every frame of ``source``, as ``sslviz replay`` computes them.

    ``source``: a sound file (its sidecar ``NAME.toml`` gives the array and ``[engine]``
    overrides, as for replay), or samples ``(n_samples, n_channels)`` at ``fs`` Hz (float in
    [-1, 1], or signed integers scaled by their full scale as libsndfile reads them; mic m on
    column ``array.channels[m]``; any rate, resampled to 16 kHz). ``array``: an
    :class:`ArrayGeometry`, an array file or a preset name (needed for samples). ``config``:
    an :class:`EngineConfig` (used as given), or a mode name (``"best"``, the default, or
    ``"paper"``) overlaid with the sidecar's ``[engine]`` table, as replay does.
    Raises :class:`SslvizError` for bad input.
    """
    if not isinstance(source, str | Path):
        if fs is None or array is None:
            raise SslvizError("localize: samples need fs= (Hz) and array=")
        geometry = _geometry(array)
        cfg = _config(config, None)
        rate = _rate(fs)
        samples = _checked_samples(source, geometry, cfg, rate)
        return _run(geometry, cfg, rate, [samples])

    from sslviz.app.replay import REPLAY_BLOCK_S
    from sslviz.sources.wav import open_wav, read_blocks

    info = open_wav(source)
    if fs is not None and _rate(fs) != info.sample_rate_hz:
        raise SslvizError(f"{info.name}: is at {info.sample_rate_hz} Hz, not fs={fs}")
    meta = load_sidecar(info.path)
    if array is not None:
        geometry = _geometry(array)
    elif meta is not None and meta.array is not None:
        geometry = meta.array
    else:
        raise SslvizError(f"{info.name}: no sidecar with an [array]; give array=")
    cfg = _config(config, meta)
    info = check_recording(info, geometry, cfg)
    block = max(1, int(info.sample_rate_hz * REPLAY_BLOCK_S))
    return _run(geometry, cfg, info.sample_rate_hz, read_blocks(info, block))


def log_to_rerun(
    frames: FrameBatch,
    array: ArrayLike,
    config: ConfigLike | None = None,
    *,
    save: str | Path | None = None,
    truth_deg: float | Callable[[np.ndarray], np.ndarray] | None = None,
    recording_name: str = "sslviz",
) -> None:
    """Log ``frames`` (from :func:`localize` or an :class:`Engine`) with sslviz's layout.

    ``save``: write an .rrd there; without it a viewer is spawned (it needs a display).
    ``truth_deg``: a static azimuth, or ``f(time_s) -> azimuth_deg``, for error and markers.
    ``config`` must be the one that computed ``frames`` (default: best mode).
    """
    from sslviz.sinks.rerun.options import RerunOptions
    from sslviz.sinks.rerun.session import open_session

    geometry = _geometry(array)
    cfg = _config(config, None)
    _check_frames_fit(frames, geometry, cfg)
    truth: Callable[[np.ndarray], np.ndarray] | None
    if truth_deg is None or callable(truth_deg):
        truth = truth_deg
    else:
        value = float(truth_deg)

        def truth(time_s: np.ndarray) -> np.ndarray:
            return np.full(np.shape(time_s), value)

    options = RerunOptions(save=Path(save) if save is not None else None)
    rec, sink = open_session(options, geometry, cfg, recording_name=recording_name, truth=truth)
    if len(frames):
        sink.write(frames)
    sink.close()
    rec.flush()


def _geometry(array: ArrayLike) -> ArrayGeometry:
    return array if isinstance(array, ArrayGeometry) else load_array(array)


def _config(config: ConfigLike | None, meta: RecordingMeta | None) -> EngineConfig:
    if isinstance(config, EngineConfig):
        return config.validate()
    return resolve_config(EngineRequest(mode=config or "best"), meta)


def _rate(fs: object) -> int:
    try:
        rate = float(fs)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        rate = float("nan")
    if not (rate > 0 and rate == int(rate)):
        raise SslvizError(f"localize: fs must be a positive whole number of Hz, got {fs!r}")
    return int(rate)


def _checked_samples(
    source: object, geometry: ArrayGeometry, config: EngineConfig, fs: int
) -> np.ndarray:
    try:
        samples = np.asarray(source)
    except (TypeError, ValueError) as exc:
        raise SslvizError(f"localize: samples must be an array of numbers ({exc})") from None
    if samples.ndim != 2:
        raise SslvizError(
            f"localize: samples must be (n_samples, n_channels), got shape {samples.shape}"
        )
    if samples.shape[1] < geometry.n_input_channels:
        raise SslvizError(
            f"localize: {samples.shape[1]} channel(s) but array {geometry.name!r} needs "
            f"{geometry.n_input_channels}"
        )
    if np.issubdtype(samples.dtype, np.signedinteger):
        # The full scale, as libsndfile reads integer PCM (int16: x / 32768).
        data = samples * 2.0 ** -(8 * samples.dtype.itemsize - 1)
    elif np.issubdtype(samples.dtype, np.floating):
        data = np.asarray(samples, dtype=np.float64)
    else:
        raise SslvizError(
            f"localize: samples must be float or signed integers, not {samples.dtype}"
        )
    if not np.all(np.isfinite(data)):
        raise SslvizError("localize: samples hold NaN or inf")
    if data.shape[0] * config.sample_rate_hz / fs < config.frame_samples:
        raise SslvizError("localize: fewer samples than one frame")
    return data


def _check_frames_fit(frames: FrameBatch, geometry: ArrayGeometry, config: EngineConfig) -> None:
    """``frames`` have the pairs, delay states and azimuth grid this array and config give."""
    from sslviz.engine.engine import delay_states

    lags = delay_states(geometry, config)
    n_azimuths = round(360.0 / config.azimuth_step_deg)
    fits = (
        frames.xcorr.shape[1:] == (geometry.n_pairs, lags.size)
        and np.array_equal(frames.lags_samples, lags)
        and frames.azimuth_grid_deg.size == n_azimuths
    )
    if not fits:
        raise SslvizError(
            f"log_to_rerun: these frames were not computed with array {geometry.name!r} and "
            f"this config ({frames.xcorr.shape[1]} pairs x {frames.lags_samples.size} delay "
            f"states, {frames.azimuth_grid_deg.size} azimuths; expected {geometry.n_pairs} x "
            f"{lags.size}, {n_azimuths})"
        )


def _run(
    geometry: ArrayGeometry, config: EngineConfig, fs: int, blocks: Iterable[np.ndarray]
) -> FrameBatch:
    from sslviz.pipeline import Pipeline

    pipeline = Pipeline(geometry, config, fs)
    batches = [pipeline.feed(block) for block in blocks]
    batches.append(pipeline.finish())
    return FrameBatch.concatenate(batches)
