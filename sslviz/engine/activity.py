"""Activity gate: is there more than background noise in this frame?"""

from __future__ import annotations

import numpy as np

from sslviz.engine.sliding import running_extreme

SILENCE_DB = -200.0
# Until a whole window has been seen, the floor is the lowest level so far minus this margin, so
# a stream that starts with speech (and has no quieter frame yet) still gives estimates.
WARMUP_MARGIN_DB = 1.0
# A frame counts as active only when it clears floor + gate by more than this. The floor is the
# minimum of the window's levels, and stationary noise's own frames sit above that minimum by
# up to ~1.5 dB (3 mics x 512 samples of white noise: median 0.4 dB, 99th percentile 1.47 dB
# with the warm-up margin), so without it noise alone passed on 99 % of frames and a DC-only
# signal on all of them. The weight still ramps from floor + gate.
NOISE_SPREAD_DB = 2.0


def frame_level_db(frames: np.ndarray) -> np.ndarray:
    """``(F,)`` mean power over mics and samples of ``(F, mics, n)`` frames, dB full scale."""
    power = np.einsum("fcn,fcn->f", frames, frames) / (frames.shape[1] * frames.shape[2])
    with np.errstate(divide="ignore"):
        return np.maximum(10.0 * np.log10(power), SILENCE_DB)


class ActivityGate:
    """Tracks a noise floor and passes frames louder than it by ``gate_db``.

    The floor is the lowest frame level over the last ``window_frames`` frames (minimum
    statistics): it needs no look-ahead, so it runs the same live and in replay, and it follows a
    rising noise level within one window. Speech has pauses well within a window of 1.5 s, so
    speech itself does not lift the floor. During the first window the floor is the lowest level
    so far, :data:`WARMUP_MARGIN_DB` lower (a stream may start with speech). A frame passes when
    it is louder than floor + ``gate_db`` by more than :data:`NOISE_SPREAD_DB` (how far
    stationary noise rises above its own minimum). ``gate_db=None`` passes every frame that is
    not digital silence (paper mode).

    Besides the pass/fail decision, :meth:`process` gives each frame a weight in [0, 1] that ramps
    from 0 at ``floor + gate_db`` to 1 at ``floor + gate_db + ramp_db`` on active frames (0 on the
    others): how much a frame's evidence should count (``ramp_db=0``: the hard decision).
    """

    def __init__(self, gate_db: float | None, window_frames: int = 94, ramp_db: float = 0.0):
        self.gate_db = gate_db
        self.window_frames = max(int(window_frames), 1)
        self.ramp_db = ramp_db
        self.reset()

    def reset(self) -> None:
        # Levels of the frames before the current block, at most window - 1 of them.
        self._history = np.zeros(0)
        self._seen = 0

    def process(self, level_db: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(F,)`` frame levels, dB -> ``(active, weight, floor_db)``, each ``(F,)``."""
        level_db = np.asarray(level_db, dtype=np.float64)
        if self.gate_db is None:
            active = level_db > SILENCE_DB
            return active, active.astype(np.float64), np.full(level_db.shape, SILENCE_DB)
        w = self.window_frames
        if level_db.size == 0:
            return np.zeros(0, dtype=bool), np.zeros(0), np.zeros(0)
        # Exact sliding minimum over [history, block]: the same for any split of the stream.
        floor, self._history = running_extreme(self._history, level_db, w, np.minimum)
        warming = self._seen + np.arange(level_db.size) < w - 1
        floor[warming] -= WARMUP_MARGIN_DB
        self._seen += level_db.size
        margin = level_db - floor - self.gate_db
        active = (margin > NOISE_SPREAD_DB) & (level_db > SILENCE_DB)
        if self.ramp_db > 0:
            weight = np.where(active, np.clip(margin / self.ramp_db, 0.0, 1.0), 0.0)
        else:
            weight = active.astype(np.float64)
        return active, weight, floor


class LoudnessWeight:
    """How loud a frame is against the loudest of the last ``window_frames``: a weight in [0, 1].

    The tracker follows one source, the dominant one; an interferer that goes on through the
    talker's pauses (a TV playing speech a few dB below the talker) fills those pauses with
    frames quieter than the talker's. A frame ``free_db`` below the window's peak level
    weighs 1, and the weight changes linearly by 1 per ``ramp_db``, clipped to [``min_weight``,
    ``max_weight``] (at most 1 + free_db / ramp_db, at the peak). The peak is a sliding
    maximum over past frames and this one (causal, exact for any split of the stream).
    """

    def __init__(
        self,
        window_frames: int,
        free_db: float,
        ramp_db: float,
        min_weight: float = 0.0,
        max_weight: float = 1.0,
    ) -> None:
        self.window_frames = max(int(window_frames), 1)
        self.free_db = free_db
        self.ramp_db = max(ramp_db, 1e-9)
        self.min_weight = min_weight
        self.max_weight = max_weight
        self.reset()

    def reset(self) -> None:
        self._history = np.zeros(0)

    def process(self, level_db: np.ndarray) -> np.ndarray:
        """``(F,)`` frame levels, dB -> ``(F,)`` weights."""
        level_db = np.asarray(level_db, dtype=np.float64)
        if level_db.size == 0:
            return np.zeros(0)
        peak, self._history = running_extreme(
            self._history, level_db, self.window_frames, np.maximum
        )
        below = peak - level_db - self.free_db
        return np.clip(1.0 - below / self.ramp_db, self.min_weight, self.max_weight)
