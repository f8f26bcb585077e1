"""WAV (and other libsndfile) recordings as a block source, validated at the edge.

Every problem here is a one-line :class:`SslvizError` that says what is true of the file (no
such file, a FIFO, permission denied, a format libsndfile does not know, cut short, undecodable
from some second on), and names the file printably whatever the bytes of its name.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from types import TracebackType
from typing import BinaryIO

import numpy as np
import soundfile as sf

from sslviz.errors import SslvizError, one_line, printable
from sslviz.sources.containers import DataRegion, data_region, log_says_truncated, ogg_cut_at
from sslviz.sources.paths import regular_file_size
from sslviz.sources.quiet import quiet_stderr

# Samples libsndfile can read headerless (format RAW) from a data chunk whose size is unknown.
RAW_SUBTYPES = {"PCM_U8", "PCM_S8", "PCM_16", "PCM_24", "PCM_32", "FLOAT", "DOUBLE", "ULAW",
                "ALAW"}  # fmt: skip
RAW_CONTAINERS = {"RIFF", "RIFX", "RF64", "W64", "AU"}  # samples stored plainly after the header
# Levels the engine is not made for: a peak above +60 dBFS (e.g. int16 values stored as floats)
# or below -120 dBFS (where frame powers near its -200 dB silence floor). Such a file is scaled
# by a power of two, which changes no mantissa, to a peak in [-6, 0) dBFS.
HIGH_PEAK = 1e3
LOW_PEAK = 1e-6
# Recordings are read at the rates the engine runs at (its sample_rate_hz rule).
MIN_RATE_HZ, MAX_RATE_HZ = 8000, 384000
# Most samples (all channels) in one block read: 64 MB as float64. A header may declare 1024
# channels at 384 kHz, where replay's 2-s block alone was 6 GB (a sparse file does it on a few
# MB of disk). The engine gives the same results for any block size.
MAX_BLOCK_VALUES = 1 << 23


@dataclass(frozen=True)
class WavInfo:
    """What the file holds: ``n_samples`` frames of ``n_channels`` at ``sample_rate_hz``."""

    path: Path
    sample_rate_hz: int
    n_channels: int
    n_samples: int
    subtype: str
    format: str  # libsndfile's container name: WAV, FLAC, W64, RF64, ...
    # A WAV whose header declares an empty data chunk is read headerless from this byte on.
    raw_offset: int | None = None
    raw_endian: str = "LITTLE"
    gain: float = 1.0  # every sample read is multiplied by this (see check_content)

    @property
    def duration_s(self) -> float:
        return self.n_samples / self.sample_rate_hz

    # The path, its file name and stem, printable (see printable_path): Rerun and terminals
    # take them whatever bytes the name holds.
    @property
    def name(self) -> str:
        return printable(self.path)

    @property
    def file_name(self) -> str:
        return printable(self.path.name)

    @property
    def stem(self) -> str:
        return printable(self.path.stem)


def _libsndfile_reason(exc: Exception) -> str:
    """What libsndfile's error means, without its ``Error opening 'path':`` prefix."""
    code = getattr(exc, "code", None)
    reasons = {
        # libsndfile reports some unknown bytes (those its MPEG probe rejects) as code 7,
        # "File does not exist or is not a regular file": the file exists and is regular here.
        1: "not a readable audio file: libsndfile recognizes no audio format in it",
        7: "not a readable audio file: libsndfile recognizes no audio format in it",
        3: "not a readable audio file: libsndfile knows its format but finds the file "
        "malformed (corrupt or cut short)",
        4: "not a readable audio file: its encoding is one libsndfile does not support",
    }
    if code in reasons:
        return reasons[code]
    text = getattr(exc, "error_string", None) or str(exc)
    return f"not a readable audio file ({one_line(Exception(text))})"


def open_wav(path: str | Path) -> WavInfo:
    """Check that ``path`` is a readable, complete recording; raise a one-line SslvizError."""
    path = Path(path)
    name = printable(path)
    file_size = regular_file_size(path, name)
    try:
        with quiet_stderr():  # libsndfile's mpg123 probe prints a line on some non-MPEG bytes
            info = sf.info(os.fsencode(path))
    except (sf.LibsndfileError, RuntimeError) as exc:
        raise SslvizError(f"{name}: {_libsndfile_reason(exc)}") from None
    if not MIN_RATE_HZ <= info.samplerate <= MAX_RATE_HZ:
        # The resampler's filter grows with the rate (10 MHz took 11 GB): refused up front.
        raise SslvizError(
            f"{name}: its header declares a sample rate of {info.samplerate} Hz; sslviz reads "
            f"{MIN_RATE_HZ}..{MAX_RATE_HZ} Hz"
        )
    with open(path, "rb") as f:
        region = data_region(f, file_size)
        ogg_cut = ogg_cut_at(f, file_size) if info.format == "OGG" else None
    block_align = info.channels * _bytes_per_sample(info.subtype)
    fmt = info.format
    rate, channels = int(info.samplerate), int(info.channels)
    found = WavInfo(path, rate, channels, int(info.frames), info.subtype, fmt)
    if region is not None and region.declared == 0 and region.present > 0:
        return _unfinalized(found, region, block_align)
    if info.frames <= 0:
        raise SslvizError(f"{name}: holds no audio samples")
    if region is not None and region.truncated and region.declared is not None:
        if block_align:
            declared = f"{region.declared // block_align} samples per channel"
            present = f"{region.present // block_align}"
        else:
            declared, present = f"{region.declared} bytes of audio", f"{region.present}"
        raise SslvizError(
            f"{name}: truncated {fmt}: the header declares {declared} but the file holds {present}"
        )
    cut = log_says_truncated(info.extra_info) if region is None else None
    if cut is not None:
        raise SslvizError(f"{name}: truncated {fmt}: libsndfile: {cut}")
    if ogg_cut is not None:
        raise SslvizError(
            f"{name}: truncated OGG: the stream stops at byte {ogg_cut} of {file_size} "
            "without its end-of-stream page"
        )
    return found


def _unfinalized(found: WavInfo, region: DataRegion, block_align: int) -> WavInfo:
    """A file whose data chunk declares 0 bytes but has audio after it: read what is there."""
    # A streaming writer (sox or arecord to a file, or a program that crashed) writes the
    # header first with size 0 and fills it in on close. The samples are intact, so they are
    # read rather than refused: a recording cut off that way is still worth localizing, and
    # the warning says what happened.
    what = (
        f"{found.name}: the {region.container} header declares an empty data chunk but "
        f"{region.present} bytes follow it (a streaming writer's header that was never "
        "finalized)"
    )
    rate = found.sample_rate_hz
    if (
        region.container in RAW_CONTAINERS
        and found.subtype in RAW_SUBTYPES
        and region.present >= block_align > 0
    ):
        n_samples = region.present // block_align
        warnings.warn(f"{what}; reading the {n_samples / rate:.2f} s there", stacklevel=3)
        return replace(
            found, n_samples=n_samples, raw_offset=region.offset, raw_endian=region.endian
        )
    if found.n_samples > 0:  # libsndfile reads it by itself
        warnings.warn(f"{what}; reading the {found.n_samples / rate:.2f} s there", stacklevel=3)
        return found
    raise SslvizError(
        f"{what}; sslviz reads past such a header only for plain samples in WAV, RF64, W64 or "
        f"AU files, not {found.subtype} in {region.container}"
    )


def _bytes_per_sample(subtype: str) -> int:
    return {"PCM_U8": 1, "PCM_S8": 1, "PCM_16": 2, "PCM_24": 3, "PCM_32": 4, "FLOAT": 4,
            "DOUBLE": 8, "ULAW": 1, "ALAW": 1}.get(subtype, 0)  # fmt: skip


class _FromOffset:
    """A binary file seen from byte ``offset`` on, for libsndfile's virtual I/O."""

    def __init__(self, f: BinaryIO, offset: int) -> None:
        self._f, self._offset = f, offset
        f.seek(offset)

    def seek(self, pos: int, whence: int = os.SEEK_SET) -> int:
        return self._f.seek(pos + self._offset if whence == os.SEEK_SET else pos, whence) - (
            self._offset
        )

    def tell(self) -> int:
        return self._f.tell() - self._offset

    def read(self, n: int = -1) -> bytes:
        return self._f.read(n)

    def readinto(self, buffer: bytearray | memoryview) -> int:
        return self._f.readinto(buffer)  # type: ignore[attr-defined]


class _Reader:
    """The file's samples through libsndfile: ``read(n, dtype)`` -> ``(m, n_channels)``, with
    decoder errors as one-line SslvizErrors that say how far decoding got."""

    def __init__(self, info: WavInfo) -> None:
        self.info = info
        self.done = 0  # frames decoded so far
        self._raw: BinaryIO | None = None
        try:
            with quiet_stderr():
                if info.raw_offset is None:
                    self._file = sf.SoundFile(os.fsencode(info.path))
                else:
                    self._raw = open(info.path, "rb")  # noqa: SIM115 (closed in __exit__)
                    self._file = sf.SoundFile(
                        _FromOffset(self._raw, info.raw_offset), "r", format="RAW",
                        samplerate=info.sample_rate_hz, channels=info.n_channels,
                        subtype=info.subtype, endian=info.raw_endian,
                    )  # fmt: skip
        except (OSError, sf.LibsndfileError, RuntimeError) as exc:
            if self._raw is not None:
                self._raw.close()
            raise SslvizError(f"{info.name}: {_libsndfile_reason(exc)}") from None

    def __enter__(self) -> _Reader:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._file.close()
        if self._raw is not None:
            self._raw.close()

    def read(self, frames: int, dtype: str) -> np.ndarray:
        try:
            block = self._file.read(frames, dtype=dtype, always_2d=True)
        except (sf.LibsndfileError, RuntimeError) as exc:
            text = getattr(exc, "error_string", None) or str(exc)
            reason = one_line(Exception(text)).removeprefix("Error : ").rstrip(".")
            rate = self.info.sample_rate_hz
            raise SslvizError(
                f"{self.info.name}: decoding failed after {self.done / rate:.3f} s of the "
                f"{self.info.duration_s:.3f} s declared (sample {self.done}): {reason}"
            ) from None
        self.done += block.shape[0]
        return block

    def check_complete(self) -> None:
        """Raise if fewer frames were decoded than the header declares."""
        info = self.info
        if self.done != info.n_samples:
            raise SslvizError(
                f"{info.name}: truncated {info.format}: the header declares {info.n_samples} "
                f"samples per channel but only {self.done} could be decoded"
            )


# Integer subtypes read as integers and scaled here: the same float64 values libsndfile gives
# (a power-of-two scale is exact), in about half the time of its per-sample conversion.
_INT_READ: dict[str, tuple[str, float]] = {
    "PCM_16": ("int16", 2.0**-15),
    "PCM_24": ("int32", 2.0**-31),
    "PCM_32": ("int32", 2.0**-31),
}


def read_blocks(info: WavInfo, block_samples: int) -> Iterator[np.ndarray]:
    """Yield ``(n, n_channels)`` float64 blocks in [-1, 1) of every file channel, in order.

    A decoder error, or a stream that ends before the declared length, raises a one-line
    :class:`SslvizError` from here (at the end of the stream for the latter), so a caller
    that finalizes its outputs only after the last block never finalizes them for a bad file.
    """
    dtype, scale = _INT_READ.get(info.subtype, ("float64", 1.0))
    scale *= info.gain  # both powers of two: exact
    block_samples = max(1, min(block_samples, MAX_BLOCK_VALUES // max(1, info.n_channels)))
    with _Reader(info) as reader:
        while True:
            block = reader.read(block_samples, dtype)
            if not block.shape[0]:
                break
            if dtype != "float64":
                yield block * scale
            elif scale != 1.0:
                block *= scale
                yield block
            else:
                yield block
        reader.check_complete()


def check_content(
    info: WavInfo, channels: tuple[int, ...], block_samples: int = 1 << 16
) -> WavInfo:
    """``info`` to read the recording from, after checking its mic channels' samples.

    Refuses mic channels that are all zero or hold NaN or inf. A peak above :data:`HIGH_PEAK`
    or below :data:`LOW_PEAK` gets one warning and a power-of-two ``gain``, so the engine sees
    a peak in [0.5, 1); any other recording is returned as it is, its samples untouched.
    """
    # Integer samples are finite and within [-1, 1), so for them the scan stops at the first
    # sample at or above LOW_PEAK (for 8- and 16-bit files: the first sound). A cut FLAC is
    # then caught by read_blocks at the end of the replay's own pass, not by a second decode
    # here (which would add half the replay time of a FLAC).
    bounded = info.subtype.startswith("PCM")
    peak = 0.0
    start = 0
    for block in read_blocks(info, block_samples):
        block = block[:, channels]
        if not np.all(np.isfinite(block)):
            bad = start + int(np.argmax(~np.all(np.isfinite(block), axis=1)))
            raise SslvizError(
                f"{info.name}: non-finite sample (NaN or inf) at {bad / info.sample_rate_hz:.3f} s"
            )
        if block.size:  # max and -min: no |block| temporary
            peak = max(peak, float(block.max()), -float(block.min()))
        if bounded and peak >= LOW_PEAK:
            return info
        start += block.shape[0]
    if peak == 0.0:
        raise SslvizError(f"{info.name}: the mic channels are all zero (silent recording)")
    if LOW_PEAK <= peak <= HIGH_PEAK:
        return info
    exponent = math.frexp(peak)[1]  # peak = m * 2**exponent, m in [0.5, 1)
    gain = 2.0**-exponent
    where = "above +60" if peak > HIGH_PEAK else "below -120"
    warnings.warn(
        f"{info.name}: the mic channels peak at {20 * math.log10(peak):+.0f} dBFS, far {where} "
        f"dBFS; their samples are scaled by 2**{-exponent} to a peak of "
        f"{20 * math.log10(peak * gain):+.1f} dBFS (levels in the output are the scaled ones)",
        stacklevel=2,
    )
    return replace(info, gain=gain)


def _fits(info: WavInfo, offset: int) -> bool:
    """Whether the file holds ``info.n_samples`` int16 frames from byte ``offset`` on."""
    return os.stat(info.path).st_size - offset >= info.n_samples * info.n_channels * 2


def read_int16(info: WavInfo, channel: int | None = None) -> np.ndarray:
    """``(n_samples, 1)`` int16 samples of file channel ``channel``, or all ``(n, n_channels)``.

    A 16-bit PCM WAV is mapped and the channel copied out, without decoding the others.
    """
    cols = slice(None) if channel is None else slice(channel, channel + 1)
    # The samples the engine sees, as 16-bit PCM: with a gain, and for float samples, which
    # libsndfile gives as int16 unscaled (a float WAV at a peak of 0.5 read as 0).
    if info.gain != 1.0 or info.subtype in ("FLOAT", "DOUBLE"):
        blocks = (np.rint(np.clip(b[:, cols], -1.0, 1.0) * 32767.0).astype(np.int16)
                  for b in read_blocks(info, 1 << 16))  # fmt: skip
        return np.ascontiguousarray(np.concatenate(list(blocks)))
    if info.subtype == "PCM_16" and info.format == "WAV" and info.raw_endian == "LITTLE":
        offset = info.raw_offset
        if offset is None:
            with open(info.path, "rb") as f:
                region = data_region(f, os.stat(info.path).st_size)
            if region is not None and region.container in ("RIFF", "RF64"):
                offset = region.offset
        if offset is not None and _fits(info, offset):
            shape = (info.n_samples, info.n_channels)
            data = np.memmap(info.path, dtype="<i2", mode="r", offset=offset, shape=shape)
            out = np.array(data[:, cols], dtype=np.int16)
            del data  # unmapped now, not at garbage collection
            return out
    # Block by block, keeping the one channel: the whole file at once held every channel.
    block = max(1, MAX_BLOCK_VALUES // max(1, info.n_channels))
    parts = []
    with _Reader(info) as reader:
        while (samples := reader.read(block, "int16")).shape[0]:
            parts.append(samples[:, cols].copy())
        reader.check_complete()
    if not parts:
        return np.zeros((0, info.n_channels if channel is None else 1), dtype=np.int16)
    return np.ascontiguousarray(np.concatenate(parts))
