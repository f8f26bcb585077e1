"""``sslviz live``: localize a USB mic array as it captures, recording the session as it goes.

Threads and data flow::

    PortAudio thread   callback: copy the block into a free ring slot, queue the slot index
                       (sslviz.sources.capture.DeviceCapture; never allocates, logs or blocks)
    main thread        take blocks -> WAV recorder (every block, as captured; LiveFiles)
                                   -> staging buffer (Staging) -> every BATCH_FRAMES hops:
                                      Pipeline.feed (mic channels, resample to 16 kHz, engine)
                                      -> sinks (summary collector, CSV, Rerun)
                                   -> status line, latency, overflow/drop accounting

Batching: the engine and the sinks run once per ``BATCH_FRAMES`` = 8 hops (8 x 256 samples at
16 kHz = 128 ms of audio, about 8 frames; the engine makes 62.5 frames/s). A frame therefore
waits up to 128 ms in the staging buffer: that is the batching interval that the latency
figures include. The Rerun sink then holds each entity's columns for
``LIVE_HOLD_BATCHES`` = 3 batches and sends them as one ``send_columns`` (every 384 ms,
about 2.6 calls per entity a second instead of 8; each call costs about the same whatever its
length), so the viewer shows a frame up to 256 ms after the latency figure says (the same
rows are recorded; held columns older than 0.5 s go out on the next tick).

Latency of a frame: from ``time.monotonic()`` stamped in the callback on the arrival of the
block holding the frame's last input sample, to the moment every sink has taken the frame
(for Rerun: held, not yet sent).

Replay equivalence: blocks go to the WAV and, converted exactly (int16 / 32768, as libsndfile
reads them back), to the same :class:`~sslviz.pipeline.Pipeline` that replay uses. The engine
and the resampler are bit-exact for any block split, so ``sslviz replay`` of the recording gives
the live session's estimates frame for frame. Blocks lost in the ring (dropped) are replaced
by zeros in both, so time stays aligned with the device clock.
"""

from __future__ import annotations

import datetime as dt
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sslviz.app.latency import ArrivalLog
from sslviz.app.live_files import LiveFiles
from sslviz.app.live_report import LiveReport, summary_lines
from sslviz.app.live_setup import LiveSetup, resolve_live
from sslviz.app.live_staging import Staging
from sslviz.app.outputs import quiet_on_closed_pipe, rerun_on_stdout
from sslviz.app.progress import Status, StatusLine
from sslviz.app.setup import LiveRequest
from sslviz.app.stop import StopSignal
from sslviz.engine.result import FrameBatch
from sslviz.errors import printable
from sslviz.pipeline import Pipeline, Sink
from sslviz.sinks.summary import SummarySink

if TYPE_CHECKING:
    from sslviz.app.live_checks import LiveChecks
    from sslviz.sources.capture import DeviceCapture

BATCH_FRAMES = 8  # hops of audio per engine call / Rerun batch: 8 x 16 ms = 128 ms
STALL_S = 2.0  # no block for this long: the device is gone
STATUS_EVERY_S = 0.25
QUEUE_S = 4.0  # seconds of audio the capture ring holds before blocks are dropped

EXIT_OK = 0
EXIT_DEVICE_LOST = 1


# --------------------------------------------------------------------------------------------
# The session


class LiveSession:
    """One ``sslviz live`` run; :meth:`run` returns the exit status."""

    def __init__(self, setup: LiveSetup, stop: StopSignal) -> None:
        self.request = request = setup.request
        self.outputs = request.outputs
        self.setup = setup
        self.stop = stop
        c = setup.choice
        self.rate = int(c.rate_hz)
        self.fs = int(setup.config.sample_rate_hz)
        self.hop = int(setup.config.hop_samples)
        self.started = dt.datetime.now()
        # Exact integer->float conversion; libsndfile reads PCM_16 back as x * (1 / 0x8000).
        self.scale = 1.0 / 32768.0 if c.dtype == "int16" else None
        # Input samples per engine call: BATCH_FRAMES hops at the input rate.
        batch_in = max(1, round(BATCH_FRAMES * self.hop * self.rate / self.fs))
        self.block = int(request.block_samples)
        self.batch_s = batch_in / self.rate
        # (end sample, arrival) of recent blocks, to date frames (latency).
        self.arrivals = ArrivalLog(self.rate, self.fs, setup.config.frame_samples)
        self.summary = SummarySink(keep_columns=False)
        self.files = LiveFiles(setup, self.started, self.summary)
        self.staging = Staging(
            batch_in,
            self.block,
            c.channels,
            round(request.duration_s * self.rate) if request.duration_s is not None else None,
            self.arrivals,
            write=self.files.write,
            feed=self._feed,
        )
        self.latency_ms: list[np.ndarray] = []
        self.level_dbfs = np.full(c.channels, -np.inf)
        self.pipeline: Pipeline | None = None
        self.checks: LiveChecks | None = None  # --no-check: None
        self.capture: DeviceCapture | None = None
        self.status = StatusLine()
        self.end_reason = ""
        self.exit_code = EXIT_OK
        self._last_status = 0.0
        self._seen_overflows = 0
        self._seen_dropped = 0
        self._warned_at = -math.inf
        self._wall0 = time.monotonic()
        self._stream_closed = True

    # ---------------------------------------------------------------- run

    def run(self) -> int:
        from sslviz.sources.capture import DeviceCapture

        c, g = self.setup.choice, self.setup.geometry
        banner = (
            f"sslviz: live from {c.device.describe()} [{c.device.hostapi}]: {c.channels} ch "
            f"{c.dtype} at {self.rate} Hz, blocks of {self.block}; array {g.describe()}, mic "
            f"channels {list(g.channels)}; mode {self.setup.config.mode}, stages "
            f"{self.setup.config.stages}"
        )
        print(printable(banner), file=sys.stderr)
        try:
            if self.request.record_dir is not None:
                from sslviz.sources.recorder import session_path

                self.files.wav_path = session_path(Path(self.request.record_dir), self.started)
            sinks = self.files.open_sinks()  # first: a Rerun error must not leave an empty WAV
            try:
                self.files.open_recorder()
                self.pipeline = Pipeline(g, self.setup.config, self.rate, sinks)
                if self.request.check:
                    from sslviz.app.live_checks import LiveChecks

                    self.checks = LiveChecks(
                        g, self.setup.config, self.rate, self.status, self.files.rerun_sink
                    )
            except BaseException:
                # Nothing ran: the CSV's temporary file goes (found by test_fuzz_live.py with
                # a --record-dir that is a file).
                for sink in sinks:
                    abort = getattr(sink, "abort", None)
                    if abort is not None:
                        abort()
                raise
            self.capture = DeviceCapture(c, self.block, queue_s=QUEUE_S)
            if self.stop.reason is None:
                self.capture.start()
                self._stream_closed = False
                self._wall0 = time.monotonic()
                self._loop()
        finally:
            self._finish()
        self._summary()
        return self.exit_code

    def _loop(self) -> None:
        cap = self.capture
        assert cap is not None
        while True:
            if self.stop.reason is not None:
                self.end_reason = self.stop.reason
                return
            block = cap.get(timeout=0.05)
            if block is None:
                lost = self._device_lost()
                if lost:
                    self.end_reason = f"device lost: {lost}"
                    self.exit_code = EXIT_DEVICE_LOST
                    return
                # A partial batch must not wait for audio that may never come (device gone).
                staged_s = time.monotonic() - self.staging.since
                if self.staging.pending and staged_s > 2 * self.batch_s:
                    self.staging.flush()
                self._tick()
                continue
            try:
                done = self.staging.take(block.data, block.start, block.arrival)
            finally:
                cap.release(block)
            self._tick()
            if done:
                self.end_reason = f"--duration {self.request.duration_s:g} s reached"
                return

    def _device_lost(self) -> str | None:
        cap = self.capture
        assert cap is not None
        if cap.error is not None:
            return f"the capture callback failed ({type(cap.error).__name__}: {cap.error})"
        if not cap.active:
            return "the input stream stopped (device unplugged or its driver failed)"
        silent = time.monotonic() - cap.last_arrival
        if silent > STALL_S:
            return f"no audio from the device for {silent:.1f} s (unplugged or stalled?)"
        return None

    def _feed(self, x: np.ndarray) -> None:
        """Run a staged batch ``(n, n_channels)`` through the pipeline (and so the sinks);
        measure latency."""
        assert self.pipeline is not None
        if self.scale is not None:
            x *= self.scale
        power = np.einsum("ij,ij->j", x, x) / x.shape[0]
        with np.errstate(divide="ignore"):
            self.level_dbfs = 10.0 * np.log10(power)
        batch = self.pipeline.feed(x)
        sunk = time.monotonic()
        if len(batch):
            latency = self.arrivals.latency_ms(batch.center_sample, sunk)
            self.latency_ms.append(latency)
            self._log_live(batch, latency)
        if self.checks is not None:  # after the latency stamp: the checks are not in it
            self.checks.feed(x, batch)

    def _log_live(self, batch: FrameBatch, latency_ms: np.ndarray) -> None:
        """Latency, overflows, drops and levels on the Rerun timeline (if Rerun is on)."""
        cap = self.capture
        assert cap is not None
        sink = self.files.rerun_sink
        frames = np.asarray(batch.frame_index)
        centers = np.asarray(batch.center_sample)
        last_f, last_c = frames[-1:], centers[-1:]
        new_ovf = cap.overflows - self._seen_overflows
        new_drop = cap.dropped_blocks - self._seen_dropped
        self._seen_overflows, self._seen_dropped = cap.overflows, cap.dropped_blocks
        if (new_ovf or new_drop) and not self.status.enabled:
            now = time.monotonic()
            if now - self._warned_at > 5.0:
                self._warned_at = now
                print(
                    f"sslviz: warning: at {self.staging.samples_in / self.rate:.1f} s: "
                    f"{cap.overflows} input overflow(s), {cap.dropped_blocks} dropped block(s)",
                    file=sys.stderr,
                )
        if sink is None:
            return
        sink.log_live(
            frames,
            centers,
            latency_ms,
            overflows=cap.overflows,
            dropped_blocks=cap.dropped_blocks,
            level_dbfs=np.maximum(self.level_dbfs, -120.0),
        )
        if new_ovf or new_drop:
            t = self.staging.samples_in / self.rate
            what = []
            if new_ovf:
                what.append(f"{new_ovf} input overflow(s) (PortAudio lost input)")
            if new_drop:
                what.append(f"{new_drop} block(s) dropped (processing fell behind; zero-filled)")
            sink.log_event(
                int(last_f[0]),
                int(last_c[0]),
                f"t≈{t:.2f}s: " + ", ".join(what) + f"; totals: {cap.overflows} overflow(s), "
                f"{cap.dropped_blocks} dropped",
                level="WARN",
            )

    def _tick(self) -> None:
        """Periodic work: status line, header/.rrd flushes."""
        now = time.monotonic()
        self.files.tick(now)
        if now - self._last_status >= STATUS_EVERY_S:
            self._last_status = now
            self.status.show(self._status())

    def _status(self) -> Status:
        cap = self.capture
        lat = self.latency_ms[-1] if self.latency_ms else None
        return Status(
            elapsed_s=self.staging.samples_in / self.rate,
            azimuth_deg=self.summary.azimuth_deg,
            confidence=self.summary.confidence,
            level_dbfs=self.level_dbfs,
            mic_channels=tuple(self.setup.geometry.channels),
            overflows=cap.overflows if cap is not None else 0,
            dropped=cap.dropped_blocks if cap is not None else 0,
            latency_ms=float(lat.max()) if lat is not None and lat.size else math.nan,
        )

    # ---------------------------------------------------------------- stop

    def _finish(self) -> None:
        """Close the stream, drain the ring, finalize WAV, sidecar, CSV and .rrd."""
        cap = self.capture
        if cap is not None and not self._stream_closed:
            self._stream_closed = True
            if not cap.stop(timeout_s=2.0):
                print(
                    "sslviz: warning: the audio driver did not close the stream; leaving it",
                    file=sys.stderr,
                )
            # Blocks captured before the stream closed are part of the session.
            while True:
                block = cap.get_nowait()
                if block is None:
                    break
                try:
                    if not self.staging.done:
                        self.staging.take(block.data, block.start, block.arrival)
                finally:
                    cap.release(block)
        try:
            if self.pipeline is not None:
                self.staging.flush()
                self.pipeline.finish()  # the resampler's tail; not counted in latency
            if self.checks is not None:
                self.checks.close()  # the last windows' problems, before the summary
        finally:
            self.status.end()
            try:
                if self.pipeline is not None:
                    close_every(self.pipeline.sinks)  # CSV closed, Rerun heatmap logged
            finally:  # a sink that failed to close must not leave the WAV unfinalized
                cap = self.capture
                self.files.close(
                    {
                        "duration_s": round(self.staging.samples_in / self.rate, 6),
                        "samples": self.staging.samples_in,
                        "overflows": cap.overflows if cap is not None else 0,
                        "dropped_blocks": cap.dropped_blocks if cap is not None else 0,
                        "dropped_samples_zero_filled": self.staging.gap_samples,
                        "ended": self.end_reason,
                    },
                    self.staging.samples_in,
                )

    def _summary(self) -> None:
        cap = self.capture
        served = False
        if self.files.rec is not None:
            from sslviz.sinks.rerun.session import serves

            served = serves(self.outputs.rerun)
        report = LiveReport(
            end_reason=self.end_reason,
            audio_s=self.staging.samples_in / self.rate,
            wall_s=time.monotonic() - self._wall0,
            device=self.setup.choice.device.describe(),
            rate_hz=self.rate,
            n_frames=self.summary.n_frames,
            overflows=cap.overflows if cap else 0,
            dropped_blocks=cap.dropped_blocks if cap else 0,
            gap_samples=self.staging.gap_samples,
            latency_ms=np.concatenate(self.latency_ms) if self.latency_ms else np.zeros(0),
            batch_hops=BATCH_FRAMES,
            batch_ms=BATCH_FRAMES * self.hop / self.fs * 1000,
            checks=self.checks.summary() if self.checks is not None else None,
            wav_path=self.files.wav_path,
            csv=self.outputs.csv,
            tracks_csv=self.outputs.tracks_csv,
            rrd=self.outputs.rerun.save,
            served=served,
        )
        # With the Rerun stream on stdout (--stdout), the summary would corrupt it.
        out = sys.stderr if rerun_on_stdout(self.outputs) else sys.stdout
        print("\n".join(printable(line) for line in summary_lines(report)), file=out, flush=True)


def close_every(sinks: Sequence[Sink]) -> None:
    """Close each sink, even after one failed (the Rerun sink, last, sends the columns it
    holds as it closes; live keeps what it recorded), then raise the first failure."""
    error: BaseException | None = None
    for sink in sinks:
        try:
            sink.close()
        except BaseException as exc:  # noqa: BLE001 - raised below, once all are closed
            error = error or exc
    if error is not None:
        raise error


def run_live(request: LiveRequest) -> int:
    """``sslviz live``: see the module docstring. Returns 0, or 1 when the device was lost."""
    stop = StopSignal()
    stop.install()
    try:
        return quiet_on_closed_pipe(lambda: LiveSession(resolve_live(request), stop).run())
    finally:
        stop.restore()
