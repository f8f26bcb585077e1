"""What a live session writes: the WAV and its sidecar, the CSVs and the Rerun recording."""

from __future__ import annotations

import datetime as dt
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sslviz.app.live_setup import LiveSetup
from sslviz.files.sidecar import write_sidecar
from sslviz.pipeline import Sink
from sslviz.sinks.summary import SummarySink

if TYPE_CHECKING:
    from sslviz.sinks.rerun.sink import RerunSink
    from sslviz.sources.recorder import WavRecorder

RRD_FLUSH_EVERY_S = 1.0  # the .rrd on disk is at most this stale (plus Rerun's own batching)
WAV_HEADER_EVERY_S = 0.5  # the WAV header on disk is at most this stale
LIVE_HEATMAP_EVERY = 64  # frames (~1 s) between rolling posterior-heatmap images
# Batches whose columns go to Rerun together, one chunk per entity: 3 x 128 ms. A frame reaches
# the viewer up to 256 ms later than with 1, for about a third of the send calls (each costs
# ~0.1 ms on the main thread and again on Rerun's threads, whatever its length).
LIVE_HOLD_BATCHES = 3
HELD_MAX_S = 0.5  # held columns older than this (wall clock) go out anyway: a stalled stream
MAX_AUDIO_ASSET_S = 600.0  # longer sessions are not embedded in the .rrd as audio


class LiveFiles:
    """The outputs of one ``sslviz live`` run, opened by :meth:`open_sinks` and
    :meth:`open_recorder` and closed by :meth:`close`."""

    def __init__(self, setup: LiveSetup, started: dt.datetime, summary: SummarySink) -> None:
        self.setup = setup
        self.outputs = setup.request.outputs
        self.started = started
        self.summary = summary
        self.wav_path: Path | None = None
        self.recorder: WavRecorder | None = None
        self.rec: Any = None  # rr.RecordingStream; rerun is imported only when it logs
        self.rerun_sink: RerunSink | None = None
        self._last_flush = time.monotonic()

    def recording_info(self, final: dict[str, Any] | None = None) -> dict[str, Any]:
        """The sidecar's ``[recording]`` table; ``final``: the figures known at the end."""
        c = self.setup.choice
        request = self.setup.request
        info: dict[str, Any] = {
            "source": "sslviz live",
            "device": c.device.name,
            "device_index": c.device.index,
            "hostapi": c.device.hostapi,
            "sample_rate_hz": int(c.rate_hz),
            "channels": c.channels,
            "sample_format": c.dtype,
            "block_samples": int(request.block_samples),
            "started": self.started.isoformat(timespec="seconds"),
            "mode": self.setup.config.mode,
            "stages": self.setup.config.stages,
            "engine_config": (
                str(request.engine.config_path) if request.engine.config_path else None
            ),
        }
        if final is not None:
            info.update(final)
        return info

    def open_sinks(self) -> list[Sink]:
        """The summary, then Rerun, the CSVs, and the Rerun sink last."""
        out, g = self.outputs, self.setup.geometry
        sinks: list[Sink] = [self.summary]
        if out.to_rerun:
            from sslviz.sinks.rerun.session import open_session, serve_hint, serves

            name = self.wav_path.stem if self.wav_path else f"live-{self.started:%Y%m%d-%H%M%S}"
            # --save is written in place, readable while the session runs (a viewer may follow
            # it); replay writes a temporary file and renames it (SavedRrd). The CSV is renamed
            # onto its path when the pipeline closes, whatever ended the session.
            self.rec, self.rerun_sink = open_session(
                out.rerun,
                g,
                self.setup.config,
                recording_name=name,
                source_path=str(self.wav_path) if self.wav_path else None,
                live_heatmap_every=LIVE_HEATMAP_EVERY,
                live=True,
                hold_batches=LIVE_HOLD_BATCHES,
            )
            if serves(out.rerun):
                print(serve_hint(out.rerun.headless), file=sys.stderr)
        if out.csv:  # after Rerun: its error (a taken --serve port) must leave no CSV file
            from sslviz.sinks.csv import CsvSink

            sinks.append(CsvSink(out.csv, g.pair_labels))
        if out.tracks_csv:
            from sslviz.sinks.tracks_csv import TracksCsvSink

            sinks.append(TracksCsvSink(out.tracks_csv))
        if self.rerun_sink is not None:
            sinks.append(self.rerun_sink)
        return sinks

    def open_recorder(self) -> None:
        """The WAV at :attr:`wav_path` (if any) and its first sidecar."""
        from sslviz.sources.recorder import WavRecorder

        if self.wav_path is None:
            return
        c = self.setup.choice
        self.recorder = WavRecorder(
            self.wav_path, int(c.rate_hz), c.channels, c.dtype, header_every_s=WAV_HEADER_EVERY_S
        )
        # Written now as well as at the end, so a killed session still has its geometry.
        write_sidecar(
            self.wav_path.with_suffix(".toml"),
            self.setup.geometry,
            recording=self.recording_info(),
            engine=self.setup.config,  # so that replay reproduces the session under any flags
        )

    def write(self, data: np.ndarray) -> None:
        """Record ``(n, n_channels)`` captured samples, as they came."""
        if self.recorder is not None:
            self.recorder.write(data)

    def tick(self, now_s: float) -> None:
        """Periodic flushes: the .rrd and the WAV header."""
        if self.rerun_sink is not None:
            self.rerun_sink.flush_held(older_than_s=HELD_MAX_S)
        if self.rec is not None and now_s - self._last_flush >= RRD_FLUSH_EVERY_S:
            self._last_flush = now_s
            # Non-blocking: a slow remote viewer must not stall capture; the file sink
            # writes what the flush hands it within milliseconds.
            self.rec.flush(timeout_sec=0.0)
        if self.recorder is not None:
            self.recorder.tick()

    def close(self, final: dict[str, Any], samples_in: int) -> None:
        """Finalize the WAV and its sidecar, embed short sessions' audio, flush the .rrd."""
        rate = int(self.setup.choice.rate_hz)
        if self.recorder is not None and self.wav_path is not None:
            self.recorder.close()
            write_sidecar(
                self.wav_path.with_suffix(".toml"),
                self.setup.geometry,
                recording=self.recording_info(final),
                engine=self.setup.config,
            )
        short = 0 < samples_in <= MAX_AUDIO_ASSET_S * rate
        if self.rerun_sink is not None and self.wav_path is not None and short:
            from sslviz.sources.wav import open_wav, read_int16

            mic0 = read_int16(open_wav(self.wav_path), self.setup.geometry.channels[0])
            self.rerun_sink.log_audio(mic0, rate)
        if self.rec is not None:
            try:
                self.rec.flush(timeout_sec=10.0)
            except Exception as exc:  # noqa: BLE001 - a vanished remote viewer
                print(f"sslviz: warning: Rerun flush: {exc}", file=sys.stderr)
