"""One pipeline for replay and live: input blocks -> mic channels -> 16 kHz -> engine -> sinks."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from sslviz.engine.config import EngineConfig
from sslviz.engine.engine import Engine
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.resample import StreamingResampler
from sslviz.engine.result import FrameBatch


class Sink(Protocol):
    """Where frame results go (Rerun, CSV, a summary)."""

    def write(self, batch: FrameBatch) -> None: ...

    def close(self) -> None: ...


class Pipeline:
    """Feeds ``(n_samples, n_input_channels)`` blocks at ``input_rate_hz`` through the engine.

    The array's channel map picks the mic columns; a streaming resampler brings them to the
    engine rate. Every batch of frame results goes to each sink in order.
    """

    def __init__(
        self,
        geometry: ArrayGeometry,
        config: EngineConfig,
        input_rate_hz: int,
        sinks: Sequence[Sink] = (),
    ) -> None:
        self.geometry = geometry
        self.engine = Engine(geometry, config)
        self.input_rate_hz = int(input_rate_hz)
        self.resampler = StreamingResampler(
            self.input_rate_hz, config.sample_rate_hz, geometry.n_mics
        )
        self.sinks = list(sinks)
        self._channels = np.array(geometry.channels)
        # Mic m on input channel m: a block with exactly those channels is used as it is.
        self._identity_map = bool(np.array_equal(self._channels, np.arange(self._channels.size)))
        self.input_samples = 0
        self.n_frames = 0

    def feed(self, block: np.ndarray) -> FrameBatch:
        self.input_samples += block.shape[0]
        same = self._identity_map and block.shape[1] == self._channels.size
        mics = block if same else block[:, self._channels]
        if not self.resampler.is_identity:
            mics = self.resampler.push(mics)
        return self._run(mics)

    def finish(self) -> FrameBatch:
        """End of stream: the resampler's tail goes through; sinks stay open."""
        tail = np.zeros((0, self.geometry.n_mics))
        if not self.resampler.is_identity:
            tail = self.resampler.flush()
        return self._run(tail)

    def close(self) -> None:
        for sink in self.sinks:
            sink.close()

    def _run(self, mics: np.ndarray) -> FrameBatch:
        batch = self.engine.process(mics)
        if len(batch):
            self.n_frames += len(batch)
            for sink in self.sinks:
                sink.write(batch)
        return batch
