"""Framing: cut a stream of blocks into overlapping frames, whatever the block sizes."""

from __future__ import annotations

import numpy as np


class Framer:
    """Streaming framer. Frame k covers input samples ``[k * hop, k * hop + frame)``.

    ``push(block)`` takes ``(n_samples, n_channels)`` and returns the frames it completed as
    ``(n_frames, n_channels, frame_samples)`` -- time last, so the FFTs that follow run over
    contiguous memory -- plus the index of the first of them. Frames depend only on the samples
    they cover, never on how the stream was split.
    """

    def __init__(self, frame_samples: int, hop_samples: int, n_channels: int) -> None:
        self.frame_samples = frame_samples
        self.hop_samples = hop_samples
        self.n_channels = n_channels
        self.reset()

    def reset(self) -> None:
        # Channel-major (C, n), so a frame's samples of one channel are contiguous.
        self._buffer = np.zeros((self.n_channels, 0))
        self._next_frame = 0
        self.samples_seen = 0

    def push(self, block: np.ndarray) -> tuple[np.ndarray, int]:
        first = self._next_frame
        self.samples_seen += block.shape[0]
        buf = np.concatenate([self._buffer, np.asarray(block, dtype=np.float64).T], axis=1)
        n_frames = max(0, (buf.shape[1] - self.frame_samples) // self.hop_samples + 1)
        if n_frames == 0:
            self._buffer = buf
            return np.zeros((0, self.n_channels, self.frame_samples)), first
        # A read-only (F, C, frame) view of the buffer, which is replaced (never written) on
        # the next push: no copy needed.
        windows = np.lib.stride_tricks.sliding_window_view(buf, self.frame_samples, axis=1)
        frames = windows[:, :: self.hop_samples][:, :n_frames].transpose(1, 0, 2)
        self._buffer = buf[:, n_frames * self.hop_samples :]
        self._next_frame += n_frames
        return frames, first

    def center_sample(self, frame_index: np.ndarray) -> np.ndarray:
        """Input sample at the centre of each frame (``k * hop + frame / 2``)."""
        return np.asarray(frame_index, dtype=np.int64) * self.hop_samples + self.frame_samples // 2
