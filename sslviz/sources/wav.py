"""WAV (and other libsndfile) recordings as a block source, validated at the edge."""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import soundfile as sf

from sslviz.errors import SslvizError, one_line

FLOAT_SUBTYPES = {"FLOAT", "DOUBLE"}
# Streaming writers leave these in the data-chunk size until they finalize the header.
UNKNOWN_DATA_SIZES = {0, 0xFFFFFFFF}


@dataclass(frozen=True)
class WavInfo:
    """What the file holds: ``n_samples`` frames of ``n_channels`` at ``sample_rate_hz``."""

    path: Path
    sample_rate_hz: int
    n_channels: int
    n_samples: int
    subtype: str
    format: str  # libsndfile's container name: WAV, FLAC, W64, RF64, ...

    @property
    def duration_s(self) -> float:
        return self.n_samples / self.sample_rate_hz


def _wav_data_chunk(path: Path) -> tuple[int, int] | None:
    """(byte offset, declared byte size) of a RIFF/WAVE data chunk, or None if not plain RIFF
    or its size is left unknown."""
    with path.open("rb") as f:
        header = f.read(12)
        if len(header) < 12 or header[:4] != b"RIFF" or header[8:12] != b"WAVE":
            return None
        while True:
            chunk = f.read(8)
            if len(chunk) < 8:
                return None
            chunk_id, chunk_size = chunk[:4], struct.unpack("<I", chunk[4:])[0]
            if chunk_id == b"data":
                return None if chunk_size in UNKNOWN_DATA_SIZES else (f.tell(), chunk_size)
            f.seek(chunk_size + (chunk_size & 1), 1)


def _declared_wav_samples(path: Path, block_align: int) -> tuple[int, int] | None:
    """(declared, present) sample counts of a RIFF/WAVE data chunk, or None if not plain RIFF."""
    chunk = _wav_data_chunk(path)
    if chunk is None:
        return None
    offset, size = chunk
    return size // block_align, (path.stat().st_size - offset) // block_align


def open_wav(path: str | Path) -> WavInfo:
    """Check that ``path`` is a readable, complete recording; raise a one-line SslvizError."""
    path = Path(path)
    if not path.exists():
        raise SslvizError(f"{path}: no such file")
    if path.is_dir():
        raise SslvizError(f"{path}: is a directory, not a recording")
    try:
        info = sf.info(str(path))
    except (sf.LibsndfileError, RuntimeError) as exc:
        raise SslvizError(f"{path}: not a readable audio file ({one_line(exc)})") from None
    if info.frames <= 0 or info.samplerate <= 0:
        raise SslvizError(f"{path}: holds no audio samples")
    if info.format == "WAV":
        block_align = info.channels * _bytes_per_sample(info.subtype)
        counts = _declared_wav_samples(path, block_align) if block_align else None
        if counts is not None and counts[1] < counts[0]:
            raise SslvizError(
                f"{path}: truncated WAV: the header declares {counts[0]} samples per channel "
                f"but the file holds {counts[1]}"
            )
    return WavInfo(
        path, int(info.samplerate), int(info.channels), int(info.frames), info.subtype, info.format
    )


def _bytes_per_sample(subtype: str) -> int:
    return {"PCM_U8": 1, "PCM_S8": 1, "PCM_16": 2, "PCM_24": 3, "PCM_32": 4, "FLOAT": 4,
            "DOUBLE": 8}.get(subtype, 0)  # fmt: skip


# Integer subtypes read as integers and scaled here: the same float64 values libsndfile gives
# (a power-of-two scale is exact), in about half the time of its per-sample conversion.
_INT_READ: dict[str, tuple[str, float]] = {
    "PCM_16": ("int16", 2.0**-15),
    "PCM_24": ("int32", 2.0**-31),
    "PCM_32": ("int32", 2.0**-31),
}


def read_blocks(info: WavInfo, block_samples: int) -> Iterator[np.ndarray]:
    """Yield ``(n, n_channels)`` float64 blocks in [-1, 1) of every file channel, in order."""
    with sf.SoundFile(str(info.path)) as f:
        if info.subtype not in _INT_READ:
            yield from f.blocks(blocksize=block_samples, dtype="float64", always_2d=True)
            return
        dtype, scale = _INT_READ[info.subtype]
        while True:
            block = f.read(block_samples, dtype=dtype, always_2d=True)
            if not block.shape[0]:
                return
            yield block * scale


def check_content(info: WavInfo, channels: tuple[int, ...], block_samples: int = 1 << 16) -> None:
    """Reject a recording whose mic channels are all zero, or hold NaN or inf (float files)."""
    # Integer samples are always finite, so for them the scan stops at the first sound.
    can_be_nonfinite = not info.subtype.startswith("PCM")
    any_signal = False
    start = 0
    for block in read_blocks(info, block_samples):
        block = block[:, channels]
        if not np.all(np.isfinite(block)):
            bad = start + int(np.argmax(~np.all(np.isfinite(block), axis=1)))
            raise SslvizError(
                f"{info.path}: non-finite sample (NaN or inf) at {bad / info.sample_rate_hz:.3f} s"
            )
        any_signal = any_signal or bool(np.any(block))
        if any_signal and not can_be_nonfinite:
            return
        start += block.shape[0]
    if not any_signal:
        raise SslvizError(f"{info.path}: the mic channels are all zero (silent recording)")


def read_int16(info: WavInfo, channel: int | None = None) -> np.ndarray:
    """``(n_samples, 1)`` int16 samples of file channel ``channel``, or all ``(n, n_channels)``.

    A 16-bit PCM WAV is mapped and the channel copied out, without decoding the others.
    """
    cols = slice(None) if channel is None else slice(channel, channel + 1)
    if info.subtype == "PCM_16" and info.format == "WAV":
        chunk = _wav_data_chunk(info.path)
        if chunk is not None:
            shape = (info.n_samples, info.n_channels)
            data = np.memmap(info.path, dtype="<i2", mode="r", offset=chunk[0], shape=shape)
            out = np.array(data[:, cols], dtype=np.int16)
            del data  # unmapped now, not at garbage collection
            return out
    data, _ = sf.read(str(info.path), dtype="int16", always_2d=True)
    return np.ascontiguousarray(data[:, cols])
