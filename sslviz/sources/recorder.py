"""The session recorder: raw multichannel audio to a WAV whose header stays valid.

``SoundFile.flush()`` does *not* update a WAV header: libsndfile's ``sf_write_sync`` only
fsyncs, and the data chunk keeps the size written at open (0) until ``close``. A WAV cut off by
a crash then declares 0 samples. Here the header is rewritten with libsndfile's own
``SFC_UPDATE_HEADER_NOW`` command every ``header_every_s`` seconds, so after a SIGKILL the file
declares everything written up to the last update (at most that long ago) and holds at least
that much. Both ``soundfile`` and :func:`sslviz.sources.wav.open_wav` then read exactly the
declared samples: the bytes written after the last update are present but undeclared, which
``open_wav`` accepts (it rejects only a header that declares *more* than the file holds).

No fsync: data handed to ``write()`` survives the death of the process (it is in the page
cache), and an fsync can stall the capture loop for tens of milliseconds.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import time
from pathlib import Path

import numpy as np
import soundfile as sf

from sslviz.errors import SslvizError

SFC_UPDATE_HEADER_NOW = 0x1060  # libsndfile sndfile.h: rewrite the header for the data so far


def session_path(record_dir: Path, started: dt.datetime, prefix: str = "live") -> Path:
    """``record_dir/live-YYYYmmdd-HHMMSS.wav``, with ``-2``, ``-3`` ... if that already exists."""
    stem = f"{prefix}-{started:%Y%m%d-%H%M%S}"
    path = record_dir / f"{stem}.wav"
    k = 2
    while path.exists() or path.with_suffix(".toml").exists():
        path = record_dir / f"{stem}-{k}.wav"
        k += 1
    return path


class WavRecorder:
    """Writes ``(n, channels)`` int16 (PCM_16) or float32 (FLOAT) blocks to ``path`` as they come.

    The header is updated at most ``header_every_s`` after a write, so the file on disk is a
    valid WAV of all but (at most) the last ``header_every_s`` seconds at any moment.
    """

    def __init__(
        self,
        path: Path,
        rate_hz: int,
        channels: int,
        dtype: str,
        header_every_s: float = 0.5,
    ) -> None:
        subtype = {"int16": "PCM_16", "float32": "FLOAT"}.get(dtype)
        if subtype is None:
            raise SslvizError(f"{path}: cannot record samples of type {dtype}")
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = sf.SoundFile(
                str(self.path),
                "w",
                samplerate=int(rate_hz),
                channels=int(channels),
                subtype=subtype,
                format="WAV",
            )
        except (OSError, sf.LibsndfileError, RuntimeError) as exc:
            raise SslvizError(f"{self.path}: cannot write the recording ({exc})") from None
        self.rate_hz = int(rate_hz)
        self.dtype = np.dtype(dtype)
        self.header_every_s = float(header_every_s)
        self.frames = 0
        self._last_header = time.monotonic()
        self._dirty = False
        self.failed = False
        self.update_header()  # the header libsndfile wrote at open already reads as a valid WAV

    def write(self, block: np.ndarray) -> None:
        """Append ``block`` ``(n, channels)`` of this recorder's dtype."""
        if block.dtype != self.dtype:
            raise SslvizError(f"{self.path}: got {block.dtype} samples, recording {self.dtype}")
        if self.failed:
            return  # the session is ending on the first failure: the rest goes nowhere
        try:
            self._file.write(block)
        except (sf.LibsndfileError, OSError, RuntimeError) as exc:
            # A full disk: libsndfile says only "System error". The frames written so far stay
            # a readable WAV once the header is finalized.
            self.failed = True
            self.close()
            raise SslvizError(
                f"{self.path}: cannot write the recording ({str(exc).rstrip('.')}; is the disk "
                f"full?); it holds the session's first {self.duration_s:.1f} s"
            ) from None
        self.frames += block.shape[0]
        self._dirty = True
        if time.monotonic() - self._last_header >= self.header_every_s:
            self.update_header()

    def tick(self) -> None:
        """Update the header if the last update is ``header_every_s`` old (call when idle)."""
        if time.monotonic() - self._last_header >= self.header_every_s:
            self.update_header()

    def update_header(self) -> None:
        """Rewrite the RIFF and data sizes for everything written so far."""
        self._last_header = time.monotonic()
        if not self._dirty or self._file.closed:
            # Closed: finalized already, or by a failed write (libsndfile's handle is gone).
            return
        # soundfile exposes no wrapper for this command; its cffi handles are the way in.
        sf._snd.sf_command(self._file._file, SFC_UPDATE_HEADER_NOW, sf._ffi.NULL, 0)
        self._dirty = False

    @property
    def duration_s(self) -> float:
        return self.frames / self.rate_hz

    def close(self) -> None:
        """Finalize the header (libsndfile does it on close)."""
        if not self._file.closed:
            # The header is rewritten in place: only a failed disk stops it.
            with contextlib.suppress(sf.LibsndfileError, OSError, RuntimeError):
                self._file.close()
