"""Framing: cut a stream of blocks into overlapping frames, whatever the block sizes."""

from __future__ import annotations

import numpy as np


class Framer:
    """Streaming framer. Frame k covers input samples ``[k * hop, k * hop + frame)``.

    ``push(block)`` takes ``(n_samples, n_channels)`` and returns the frames it completed as
    ``(n_frames, n_channels, frame_samples)`` -- time last, so the FFTs that follow run over
    contiguous memory -- plus the index of the first of them. The frames are a view, valid until
    the next push. Frames depend only on the samples they cover, never on how the stream was
    split.
    """

    def __init__(self, frame_samples: int, hop_samples: int, n_channels: int) -> None:
        self.frame_samples = frame_samples
        self.hop_samples = hop_samples
        self.n_channels = n_channels
        self.reset()

    def reset(self) -> None:
        # Channel-major (C, n), so a frame's samples of one channel are contiguous. The store is
        # reused from push to push (fresh large arrays cost page faults): samples [0, _fill) are
        # valid, of which the first _consumed are no longer needed once the caller is done
        # with the frames of the last push.
        self._store = np.zeros((self.n_channels, 0))
        self._fill = 0
        self._consumed = 0
        self._next_frame = 0
        self.samples_seen = 0

    def push(self, block: np.ndarray) -> tuple[np.ndarray, int]:
        first = self._next_frame
        n_new = block.shape[0]
        self.samples_seen += n_new
        # The frames handed out by the previous push are done with: drop what they consumed.
        keep = self._fill - self._consumed
        if self._consumed:
            self._store[:, :keep] = self._store[:, self._consumed : self._fill]
        if keep + n_new > self._store.shape[1]:
            grown = np.zeros((self.n_channels, max(keep + n_new, 2 * self._store.shape[1])))
            grown[:, :keep] = self._store[:, :keep]
            self._store = grown
        self._store[:, keep : keep + n_new] = np.asarray(block).T
        self._fill = fill = keep + n_new
        n_frames = max(0, (fill - self.frame_samples) // self.hop_samples + 1)
        self._consumed = n_frames * self.hop_samples
        self._next_frame += n_frames
        if n_frames == 0:
            return np.zeros((0, self.n_channels, self.frame_samples)), first
        # A read-only (F, C, frame) view of the store, valid until the next push.
        step_c, step_n = self._store.strides
        frames = np.lib.stride_tricks.as_strided(
            self._store,
            shape=(n_frames, self.n_channels, self.frame_samples),
            strides=(self.hop_samples * step_n, step_c, step_n),
            writeable=False,
        )
        return frames, first

    def center_sample(self, frame_index: np.ndarray) -> np.ndarray:
        """Input sample at the centre of each frame (``k * hop + frame / 2``)."""
        return np.asarray(frame_index, dtype=np.int64) * self.hop_samples + self.frame_samples // 2
