"""A virtual microphone array for live tests and benchmarks: no hardware needed.

alsa-lib's ``file`` PCM plugin makes a real ALSA capture device whose samples come from a raw
file or a named pipe (alsa-lib's pcm_file plugin, ``type file`` with ``infile``). PortAudio
lists and opens it like any microphone, so ``sslviz live`` runs its real capture path against
it.

- :class:`VirtualMic` writes the ALSA config and gives the environment (``ALSA_CONFIG_PATH``)
  a child process needs; it must be set before PortAudio initializes.
- :class:`FifoFeeder` feeds a FIFO in 256-frame blocks on a real-time clock. The clock starts
  when the reader first drains the pipe, so the start-up time of the reading process does not
  turn into a burst of backlog.
- :func:`speech_array` makes speech-like test audio arriving at each mic from one direction.

Pitfalls (measured here): the plugin returns stale bytes whenever a
pipe read finds less than it asked for, so the reader must take 256-frame pieces and the feeder
must write whole 256-frame blocks. PortAudio reads 256-frame periods only while the driver
buffer stays small: ``sslviz live --latency low`` (measured: bit-exact with a buffer of up to
~768 frames, stale data from ~1024 frames, e.g. the default ``high`` at 48 kHz). The feeder
opens the FIFO read-write, because PortAudio opens and closes the device while enumerating.
"""

from __future__ import annotations

import array
import contextlib
import ctypes.util
import fcntl
import os
import subprocess
import sys
import termios
import threading
import time
from pathlib import Path

import numpy as np

from sslviz.errors import SslvizError
from sslviz.sources.device import import_sounddevice

SYSTEM_ALSA_CONF = Path("/usr/share/alsa/alsa.conf")
DEVICE = "sslvizfeed"  # any channel count (up to 128), any rate: the feed's layout decides
NARROW_DEVICE = "sslviz2ch"  # exactly 2 channels (a multi plugin over the same feed)
RESPEAKER_DEVICE = "sslviz_respeaker_sim"  # same feed; its name matches a preset (auto-pick)

_CONF = """\
pcm.sslviznull {{ type null }}
pcm.{device} {{
    type file
    slave.pcm "sslviznull"
    file "/dev/null"
    infile "{feed}"
    format "raw"
}}
pcm.{respeaker} {{
    type file
    slave.pcm "sslviznull"
    file "/dev/null"
    infile "{feed}"
    format "raw"
}}
pcm.{narrow} {{
    type multi
    slaves.a {{ pcm "{device}" channels 2 }}
    bindings.0 {{ slave a channel 0 }}
    bindings.1 {{ slave a channel 1 }}
}}
"""


class VirtualMic:
    """The ALSA config of a virtual device reading ``feed`` (a FIFO unless ``fifo=False``)."""

    def __init__(self, workdir: Path, fifo: bool = True) -> None:
        self.dir = Path(workdir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.feed = self.dir / ("feed.fifo" if fifo else "feed.raw")
        self.conf = self.dir / "asound.conf"
        self.conf.write_text(
            _CONF.format(
                device=DEVICE, narrow=NARROW_DEVICE, respeaker=RESPEAKER_DEVICE, feed=self.feed
            )
        )
        self._keeper: int | None = None
        if fifo:
            if self.feed.exists():
                self.feed.unlink()
            os.mkfifo(self.feed)
            # Hold the pipe open: PortAudio opens every device while enumerating, and opening
            # a FIFO for reading blocks until it has a writer (tests without a feeder hang).
            self._keeper = os.open(self.feed, os.O_RDWR | os.O_NONBLOCK)
        elif not self.feed.exists():
            self.feed.write_bytes(b"")

    @property
    def alsa_config_path(self) -> str:
        return f"{SYSTEM_ALSA_CONF}:{self.conf}"

    def env(self, base: dict[str, str] | None = None) -> dict[str, str]:
        """``base`` (default: os.environ) with ALSA_CONFIG_PATH pointing at this device."""
        env = dict(os.environ if base is None else base)
        env["ALSA_CONFIG_PATH"] = self.alsa_config_path
        return env

    def write_raw(self, audio: np.ndarray) -> None:
        """Make ``audio`` ``(n, channels)`` int16 the feed (non-FIFO device: not paced)."""
        self.feed.write_bytes(np.ascontiguousarray(audio, dtype="<i2").tobytes())

    def cleanup(self) -> None:
        if self._keeper is not None:
            os.close(self._keeper)
            self._keeper = None
        for path in (self.feed, self.conf):
            if path.exists():
                path.unlink()


def unavailable_reason() -> str | None:
    """Why the virtual device cannot work here (None if it can): PortAudio, ALSA, sounddevice."""
    if sys.platform != "linux":
        return "the virtual ALSA device needs Linux"
    if ctypes.util.find_library("portaudio") is None:
        return "PortAudio is not installed (apt-get install libportaudio2)"
    if not SYSTEM_ALSA_CONF.exists():
        return f"alsa-lib config {SYSTEM_ALSA_CONF} not found (apt-get install libasound2)"
    try:
        import_sounddevice()
    except SslvizError as exc:
        return str(exc)
    return None


def device_listed(mic: VirtualMic, timeout_s: float = 20.0) -> str | None:
    """None if PortAudio (in a fresh process) lists the virtual device, else why not."""
    code = (
        "import sounddevice as sd, sys; "
        f"sys.exit(0 if any(d['name'] == {DEVICE!r} for d in sd.query_devices()) else 3)"
    )
    try:
        r = subprocess.run(
            [sys.executable, "-c", code],
            env=mic.env(),
            capture_output=True,
            text=True,
            timeout=timeout_s,
        )
    except subprocess.TimeoutExpired:
        return "listing PortAudio devices timed out"
    if r.returncode == 3:
        return f"PortAudio does not list the ALSA file-plugin device {DEVICE!r}"
    if r.returncode != 0:
        return f"PortAudio failed: {r.stderr.strip().splitlines()[-1:]}"
    return None


class FifoFeeder:
    """Writes ``audio`` ``(n, channels)`` int16 to a FIFO at ``rate_hz`` in real time.

    Keeps ``lead`` frames ahead of the clock, writing ``block``-frame pieces. The clock starts
    when the reader takes the first bytes out of the pipe. ``stall_after_s`` stops writing
    (keeping the pipe open, as a device that hangs) after that much audio time. After the audio
    ends the pipe stays open and silent until :meth:`close`.
    """

    def __init__(
        self,
        fifo: Path,
        audio: np.ndarray,
        rate_hz: int,
        *,
        block: int = 256,
        lead: int = 4096,
        stall_after_s: float | None = None,
    ) -> None:
        self.audio = np.ascontiguousarray(audio, dtype="<i2")
        if self.audio.ndim != 2:
            raise ValueError("audio must be (n_samples, n_channels) int16")
        self.rate = int(rate_hz)
        self.block = int(block)
        # Never more than half a default 64 KiB pipe ahead, so the first write cannot block.
        self.lead = int(min(lead, 32768 // (2 * self.audio.shape[1])))
        self.stall_after = stall_after_s
        self.written = 0  # frames written
        self.started_at: float | None = None  # monotonic time the reader started
        self.error: BaseException | None = None
        # O_RDWR: the pipe never sees its last writer go away (PortAudio opens and closes the
        # device while enumerating), and open() does not wait for a reader.
        self._fd = os.open(fifo, os.O_RDWR | os.O_NONBLOCK)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fifo-feeder", daemon=True)

    def __enter__(self) -> FifoFeeder:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        self._thread.start()

    def _queued_bytes(self) -> int:
        buf = array.array("i", [0])
        fcntl.ioctl(self._fd, termios.FIONREAD, buf, True)
        return buf[0]

    def _write(self, upto: int) -> None:
        # Whole blocks only: the reader takes 256-frame pieces, and a pipe read that finds
        # less than it asked for makes the plugin return stale bytes (virtual-mic.md).
        if upto < self.audio.shape[0]:
            upto -= upto % self.block
        while self.written < upto and not self._stop.is_set():
            end = min(self.written + self.block, upto)
            data = memoryview(self.audio[self.written : end].tobytes())
            # Non-blocking fd: a full pipe (reader gone or slow) must not keep close() waiting.
            while data and not self._stop.is_set():
                try:
                    data = data[os.write(self._fd, data) :]
                except BlockingIOError:
                    time.sleep(0.002)
            self.written = end

    def _run(self) -> None:
        try:
            n = self.audio.shape[0]
            self._write(min(self.lead, n))
            primed = self._queued_bytes()
            while not self._stop.is_set() and self._queued_bytes() >= primed > 0:
                time.sleep(0.002)
            t0 = time.monotonic()
            self.started_at = t0
            while not self._stop.is_set() and self.written < n:
                clock = (time.monotonic() - t0) * self.rate
                if self.stall_after is not None and clock >= self.stall_after * self.rate:
                    break
                self._write(min(n, int(clock) + self.lead))
                time.sleep(0.004)
        except BaseException as exc:  # noqa: BLE001 - reported to the test, never raised here
            self.error = exc

    def wait_written(self, timeout_s: float) -> bool:
        """Wait until every frame is written (or the feeder stalls/stops)."""
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
        with contextlib.suppress(OSError):
            os.close(self._fd)


# --------------------------------------------------------------------------------------------
# Test audio


def delayed(signal: np.ndarray, arrivals_samples: np.ndarray) -> np.ndarray:
    """``(n, n_mics)``: ``signal`` ``(n,)`` reaching mic m ``arrivals_samples[m]`` late.

    Fractional delays are applied exactly in the frequency domain on a zero-padded copy.
    """
    pad = 256
    n = signal.shape[0]
    x = np.concatenate([np.zeros(pad), signal, np.zeros(pad)])
    spectrum = np.fft.rfft(x)
    freqs = np.fft.rfftfreq(x.shape[0])
    out = np.stack(
        [
            np.fft.irfft(spectrum * np.exp(-2j * np.pi * freqs * a), n=x.shape[0])
            for a in arrivals_samples
        ],
        axis=1,
    )
    return out[pad : pad + n]


def speech_like(seconds: float, rate_hz: int, seed: int = 0) -> np.ndarray:
    """``(n,)`` speech at ``rate_hz``: espeak-ng phrases with pauses, else noise bursts.

    Noise bursts (band-limited, 150-400 ms on, 100-300 ms off) stand in when espeak-ng is
    missing, so the tests do not depend on it.
    """
    n = int(round(seconds * rate_hz))
    rng = np.random.default_rng(seed)
    try:
        from sslviz.simulate.phrases import PHRASES, speech

        parts, total, k = [], 0, 0
        while total < n:
            s = speech(PHRASES[k % len(PHRASES)], fs=rate_hz, seed=seed + k)
            gap = np.zeros(int(rate_hz * rng.uniform(0.15, 0.35)))
            parts += [s, gap]
            total += s.shape[0] + gap.shape[0]
            k += 1
        x = np.concatenate(parts)[:n]
    except Exception:  # noqa: BLE001 - espeak-ng or the simulate module unavailable
        x = np.zeros(n)
        t = 0
        while t < n:
            on = int(rate_hz * rng.uniform(0.15, 0.4))
            burst = rng.standard_normal(min(on, n - t))
            burst = np.convolve(burst, np.ones(4) / 4, mode="same")  # a little low-pass
            x[t : t + burst.shape[0]] = burst * 0.3 * np.hanning(burst.shape[0])
            t += on + int(rate_hz * rng.uniform(0.1, 0.3))
    return x


def speech_array(
    positions_m: np.ndarray,
    channels: tuple[int, ...],
    n_channels: int,
    azimuth_deg: float,
    seconds: float,
    rate_hz: int,
    seed: int = 0,
    snr_db: float = 30.0,
) -> np.ndarray:
    """``(n, n_channels)`` int16: speech-like audio from ``azimuth_deg`` (far field, c = 343).

    Mic m (``positions_m[m]``, metres) is written to column ``channels[m]``; the other columns
    carry low noise (as the processed/playback channels of a real array would carry something).
    """
    rng = np.random.default_rng(seed + 1)
    src = speech_like(seconds, rate_hz, seed)
    az = np.deg2rad(azimuth_deg)
    u = np.array([np.cos(az), np.sin(az), 0.0])
    pos = np.asarray(positions_m, dtype=np.float64)
    arrivals = -((pos - pos.mean(axis=0)) @ u) / 343.0 * rate_hz
    mics = delayed(src, arrivals)
    noise_rms = np.sqrt(np.mean(src**2)) * 10 ** (-snr_db / 20)
    out = rng.standard_normal((src.shape[0], n_channels)) * noise_rms
    out[:, list(channels)] += mics
    out *= 0.5 / max(np.abs(out).max(), 1e-9)
    return np.clip(np.rint(out * 32767), -32768, 32767).astype(np.int16)
