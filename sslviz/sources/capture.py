"""The capture ring: a PortAudio input stream whose callback only copies blocks into slots.

:class:`DeviceCapture` opens an ``InputStream`` (through :func:`sslviz.sources.device.
import_sounddevice`, so this module never imports ``sounddevice`` itself) whose callback copies
each block into a preallocated ring of slots and hands the slot index to the consumer through a
``queue.SimpleQueue``. It never allocates large objects, logs or blocks: when no slot is free
the block is counted as dropped; PortAudio's ``input_overflow`` flag is counted too.
"""

from __future__ import annotations

import contextlib
import math
import queue
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from sslviz.errors import SslvizError, one_line
from sslviz.sources import device
from sslviz.sources.device import DeviceChoice


@dataclass(frozen=True)
class Block:
    """One captured block: ``data`` is a view of the ring slot (valid until released)."""

    slot: int
    data: np.ndarray  # (n, channels), int16 or float32, a view into the ring
    start: int  # index of its first sample in the device stream (input rate)
    arrival: float  # time.monotonic() when the callback received it, s
    overflow: bool  # PortAudio flagged an input overflow before this block


class DeviceCapture:
    """An input stream feeding a preallocated ring of ``(block, channels)`` slots.

    ``queue_s`` seconds of audio fit in the ring: that is how far the consumer may fall
    behind before blocks are dropped (counted in ``dropped_blocks`` / ``dropped_samples``).
    Counters are written by the callback thread and read by the consumer; plain int updates
    are atomic under the GIL, and the consumer only reads them for status and summaries.
    """

    def __init__(self, choice: DeviceChoice, block: int, queue_s: float = 4.0) -> None:
        if block <= 0:
            raise SslvizError(f"--block must be a positive number of samples, got {block}")
        self.choice = choice
        self.block = int(block)
        n_slots = max(8, math.ceil(queue_s * choice.rate_hz / self.block))
        self._buf = np.zeros((n_slots, self.block, choice.channels), dtype=choice.dtype)
        self._start = np.zeros(n_slots, dtype=np.int64)
        self._frames = np.zeros(n_slots, dtype=np.int64)
        self._arrival = np.zeros(n_slots, dtype=np.float64)
        self._overflow = np.zeros(n_slots, dtype=bool)
        self._free: queue.SimpleQueue[int] = queue.SimpleQueue()
        self._filled: queue.SimpleQueue[int] = queue.SimpleQueue()
        for i in range(n_slots):
            self._free.put(i)
        self.n_slots = n_slots
        self.next_sample = 0  # samples delivered by PortAudio so far (dropped ones included)
        self.overflows = 0
        self.dropped_blocks = 0
        self.dropped_samples = 0
        self.callbacks = 0
        self.last_arrival = 0.0
        self.error: BaseException | None = None
        self.finished = threading.Event()
        self._closing = False
        self._stream: Any = None
        self._abort_exc: type[BaseException] = RuntimeError
        self._pending_overflow = False

    # ---------------------------------------------------------------- callback thread

    def _callback(self, indata: np.ndarray, frames: int, time_info: Any, status: Any) -> None:
        # Runs on PortAudio's thread: copy into a free slot and hand its index over; nothing
        # else (no allocation beyond small scalars, no logging, no waiting on the consumer).
        try:
            now = time.monotonic()
            self.callbacks += 1
            self.last_arrival = now
            if status.input_overflow:
                self.overflows += 1
                self._pending_overflow = True
            start = self.next_sample
            self.next_sample = start + frames
            if self._closing:
                return
            try:
                slot = self._free.get_nowait()
            except queue.Empty:
                self.dropped_blocks += 1
                self.dropped_samples += frames
                return
            n = frames if frames <= self.block else self.block
            self._buf[slot, :n] = indata[:n]
            self._start[slot] = start
            self._frames[slot] = n
            self._arrival[slot] = now
            self._overflow[slot] = self._pending_overflow
            self._pending_overflow = False
            self._filled.put(slot)
            if n < frames:  # PortAudio gives exactly `blocksize` frames; guard anyway
                self.dropped_samples += frames - n
        except Exception as exc:  # noqa: BLE001 - anything here ends the session cleanly
            self.error = exc
            raise self._abort_exc from None

    def _finished(self) -> None:
        self.finished.set()

    # ---------------------------------------------------------------- consumer side

    def start(self) -> None:
        """Open and start the stream (PortAudio errors become one-line SslvizErrors)."""
        sd = device.import_sounddevice()
        self._abort_exc = sd.CallbackAbort
        c = self.choice
        try:
            with device.quiet_stderr():
                self._stream = sd.InputStream(
                    device=c.device.index,
                    channels=c.channels,
                    samplerate=float(c.rate_hz),
                    dtype=c.dtype,
                    blocksize=self.block,
                    latency=c.latency,
                    callback=self._callback,
                    finished_callback=self._finished,
                )
                self.last_arrival = time.monotonic()
                self._stream.start()
        except (sd.PortAudioError, ValueError) as exc:
            raise SslvizError(
                f"cannot open device {c.device.describe()} with {c.channels} ch at "
                f"{c.rate_hz} Hz: {one_line(exc)}"
            ) from None

    @property
    def active(self) -> bool:
        """The stream still runs (False once it finished, was aborted or failed)."""
        s = self._stream
        if s is None or self.finished.is_set():
            return False
        try:
            return bool(s.active)
        except Exception:  # noqa: BLE001 - a stream whose device vanished may fail to answer
            return False

    def get(self, timeout: float) -> Block | None:
        """The next captured block, or None after ``timeout`` seconds without one."""
        try:
            slot = self._filled.get(timeout=timeout)
        except queue.Empty:
            return None
        return self._block(slot)

    def get_nowait(self) -> Block | None:
        try:
            slot = self._filled.get_nowait()
        except queue.Empty:
            return None
        return self._block(slot)

    def _block(self, slot: int) -> Block:
        n = int(self._frames[slot])
        return Block(
            slot=slot,
            data=self._buf[slot, :n],
            start=int(self._start[slot]),
            arrival=float(self._arrival[slot]),
            overflow=bool(self._overflow[slot]),
        )

    def release(self, block: Block) -> None:
        """Give the slot back to the callback (after its data has been used)."""
        self._free.put(block.slot)

    def stop(self, timeout_s: float = 2.0) -> bool:
        """Stop and close the stream; False when PortAudio did not return within ``timeout_s``.

        A device that vanished can leave PortAudio's thread stuck in a driver read, and then
        ``abort``/``close`` never return. They run on a daemon thread so the session can still
        end; in that case sounddevice's exit handler (which would stop the same stream again
        and hang the interpreter's exit) is unregistered.
        """
        self._closing = True
        stream = self._stream
        if stream is None:
            return True
        done = threading.Event()

        def _close() -> None:
            with contextlib.suppress(Exception):
                stream.abort()  # abort: do not wait for pending buffers of a dead device
            with contextlib.suppress(Exception):
                stream.close()
            done.set()

        threading.Thread(target=_close, name="sslviz-close-stream", daemon=True).start()
        if done.wait(timeout_s):
            return True
        sd = sys.modules.get("sounddevice")
        handler = getattr(sd, "_exit_handler", None)
        if handler is not None:
            import atexit

            atexit.unregister(handler)
        return False
