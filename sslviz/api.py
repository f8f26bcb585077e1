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

from sslviz.engine.config import MODES, EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.result import FrameBatch
from sslviz.errors import SslvizError
from sslviz.files.presets import load_array
from sslviz.files.sidecar import RecordingMeta, load_sidecar
from sslviz.pipeline import Pipeline

BLOCK_S = 2.0  # replay's block length; results do not depend on it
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
    overrides, as for replay), or float samples ``(n_samples, n_channels)`` at ``fs`` Hz
    (mic m on column ``array.channels[m]``; any rate, resampled to 16 kHz). ``array``: an
    :class:`ArrayGeometry`, an array file or a preset name (needed for samples). ``config``:
    an :class:`EngineConfig` (used as given), or a mode name (``"best"``, the default, or
    ``"paper"``) overlaid with the sidecar's ``[engine]`` table, as replay does.
    Raises :class:`SslvizError` for bad input.
    """
    if isinstance(source, np.ndarray):
        if fs is None or array is None:
            raise SslvizError("localize: samples need fs= (Hz) and array=")
        geometry = _geometry(array)
        cfg = _config(config, None)
        samples = _checked_samples(source, geometry, cfg, int(fs))
        return _run(geometry, cfg, int(fs), [samples])

    from sslviz.sources.wav import check_content, open_wav, read_blocks

    info = open_wav(source)
    if fs is not None and fs != info.sample_rate_hz:
        raise SslvizError(f"{info.path}: is at {info.sample_rate_hz} Hz, not fs={fs}")
    meta = load_sidecar(info.path)
    if array is not None:
        geometry = _geometry(array)
    elif meta is not None and meta.array is not None:
        geometry = meta.array
    else:
        raise SslvizError(f"{info.path}: no sidecar with an [array]; give array=")
    if info.n_channels < geometry.n_input_channels:
        raise SslvizError(
            f"{info.path}: has {info.n_channels} channel(s) but array {geometry.name!r} needs "
            f"{geometry.n_input_channels}"
        )
    info = check_content(info, geometry.channels)
    cfg = _config(config, meta)
    block = max(1, int(info.sample_rate_hz * BLOCK_S))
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
    mode = config or "best"
    if mode not in MODES:
        raise SslvizError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}")
    base = EngineConfig.for_mode(mode)
    return meta.engine_config(base) if meta is not None and meta.engine else base


def _checked_samples(
    samples: np.ndarray, geometry: ArrayGeometry, config: EngineConfig, fs: int
) -> np.ndarray:
    if fs <= 0:
        raise SslvizError(f"localize: fs must be a positive number of Hz, got {fs}")
    if samples.ndim != 2:
        raise SslvizError(
            f"localize: samples must be (n_samples, n_channels), got shape {samples.shape}"
        )
    if samples.shape[1] < geometry.n_input_channels:
        raise SslvizError(
            f"localize: {samples.shape[1]} channel(s) but array {geometry.name!r} needs "
            f"{geometry.n_input_channels}"
        )
    data = np.asarray(samples, dtype=np.float64)
    if not np.all(np.isfinite(data)):
        raise SslvizError("localize: samples hold NaN or inf")
    if data.shape[0] * config.sample_rate_hz / fs < config.frame_samples:
        raise SslvizError("localize: fewer samples than one frame")
    return data


def _run(
    geometry: ArrayGeometry, config: EngineConfig, fs: int, blocks: Iterable[np.ndarray]
) -> FrameBatch:
    pipeline = Pipeline(geometry, config, fs)
    batches = [pipeline.feed(block) for block in blocks]
    batches.append(pipeline.finish())
    return FrameBatch.concatenate(batches)
