"""Live staging: device blocks of any size in, batches of a fixed number of samples out.

Blocks the capture ring dropped become zeros, so the recording and the timeline stay aligned
with the device clock; ``--duration`` trims the last block.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sslviz.app.latency import ArrivalLog


class Staging:
    """Stages ``(n, n_channels)`` device blocks into batches of ``batch_samples``.

    Every sample taken (gap zeros included) goes to ``write`` as it comes (the WAV recorder),
    then into the staging buffer; each full batch goes to ``feed`` as a view of that buffer,
    which ``feed`` may scale in place. ``target_samples``: stop after this many (``None``: no
    end). ``arrivals`` dates each taken piece, for latency.
    """

    def __init__(
        self,
        batch_samples: int,
        block_samples: int,
        n_channels: int,
        target_samples: int | None,
        arrivals: ArrivalLog,
        write: Callable[[np.ndarray], None],
        feed: Callable[[np.ndarray], None],
    ) -> None:
        self.batch_samples = batch_samples
        self.target = target_samples
        self.arrivals = arrivals
        self._write = write
        self._feed = feed
        self._stage = np.zeros((batch_samples + block_samples, n_channels), dtype=np.float64)
        self._fill = 0
        self.since = 0.0
        """Arrival time of the oldest staged block (``time.monotonic()`` seconds)."""
        self.samples_in = 0
        """Input samples taken (written and staged), gap zeros included."""
        self.gap_samples = 0

    @property
    def pending(self) -> bool:
        """Samples are staged that no batch has fed yet."""
        return self._fill > 0

    @property
    def done(self) -> bool:
        """``target_samples`` are taken."""
        return self.target is not None and self.samples_in >= self.target

    def take(self, data: np.ndarray, start: int, arrival: float) -> bool:
        """Take one block that starts at input sample ``start``; True once the target is reached."""
        if start > self.samples_in:
            gap = start - self.samples_in
            if self.target is not None:
                gap = min(gap, self.target - self.samples_in)
            self.gap_samples += gap
            zeros = np.zeros((min(gap, self.batch_samples), data.shape[1]), dtype=data.dtype)
            while gap > 0:
                k = min(gap, zeros.shape[0])
                self._consume(zeros[:k], arrival)
                gap -= k
            if self.done:
                return True
        if self.target is not None:
            data = data[: max(0, self.target - self.samples_in)]
        if data.shape[0]:
            self._consume(data, arrival)
        return self.done

    def flush(self) -> None:
        """Feed what is staged, a partial batch (nothing when nothing is staged)."""
        if self._fill == 0:
            return
        self._feed(self._stage[: self._fill])
        self._fill = 0

    def _consume(self, data: np.ndarray, arrival: float) -> None:
        self._write(data)
        self.samples_in += data.shape[0]
        self.arrivals.add(self.samples_in, arrival)
        pos, n = 0, data.shape[0]
        if self._fill == 0:
            self.since = arrival
        while pos < n:
            k = min(n - pos, self._stage.shape[0] - self._fill)
            self._stage[self._fill : self._fill + k] = data[pos : pos + k]
            self._fill += k
            pos += k
            if self._fill >= self.batch_samples:
                self.flush()
                self.since = arrival
