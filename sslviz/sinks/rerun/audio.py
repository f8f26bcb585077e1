"""The recording's audio: one mic channel as a 16-bit WAV ``AssetAudio`` at ``audio_time`` 0."""

from __future__ import annotations

import io
import wave

import numpy as np
import rerun as rr

from sslviz.errors import SslvizError
from sslviz.sinks.rerun.arrow import audio_start_columns, row_columns
from sslviz.sinks.rerun.paths import Paths


def wav_bytes(samples: np.ndarray, sample_rate_hz: int) -> bytes:
    """``(N,)``/``(N, C)`` int16 (or float in [-1, 1]) samples as a 16-bit PCM WAV in memory."""
    data = np.asarray(samples)
    if data.ndim == 1:
        data = data[:, None]
    if data.dtype != np.int16:
        data = np.clip(np.rint(np.asarray(data, np.float64) * 32767.0), -32768, 32767).astype(
            np.int16
        )
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(data.shape[1])
        w.setsampwidth(2)
        w.setframerate(int(sample_rate_hz))
        w.writeframes(np.ascontiguousarray(data).astype("<i2").tobytes())
    return buf.getvalue()


def log_audio(
    rec: rr.RecordingStream, paths: Paths, samples: np.ndarray, sample_rate_hz: int
) -> None:
    """One mic channel at ``paths.audio`` as an ``AssetAudio`` (16-bit WAV), ``audio_time`` 0.

    ``samples``: ``(N,)`` or ``(N, 1)`` int16 (as ``sslviz.sources.wav.read_int16`` gives
    for one channel), or float in [-1, 1], converted to int16; ``sample_rate_hz`` of them.
    """
    data = np.asarray(samples)
    if data.ndim == 1:
        data = data[:, None]
    if data.ndim != 2 or data.shape[1] != 1:
        raise SslvizError(f"log_audio: expected one channel, got shape {data.shape}")
    asset = rr.AssetAudio(
        contents=wav_bytes(data, int(round(float(sample_rate_hz)))), media_type="audio/wav"
    )
    rec.send_columns(paths.audio, audio_start_columns(), row_columns(asset))
