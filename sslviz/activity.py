"""Activity gate: is there more than background noise in this frame?"""

from __future__ import annotations

import numpy as np

SILENCE_DB = -200.0
# Where the noise floor starts: about the self-noise of a quiet mic at 16 bits. The floor then
# follows the level down at once and up slowly, so a loud first frame is not taken for noise.
INITIAL_FLOOR_DB = -70.0


def frame_level_db(frames: np.ndarray) -> np.ndarray:
    """``(F,)`` mean power over mics and samples of ``(F, mics, n)`` frames, dB full scale."""
    power = np.einsum("fcn,fcn->f", frames, frames) / (frames.shape[1] * frames.shape[2])
    with np.errstate(divide="ignore"):
        return np.maximum(10.0 * np.log10(power), SILENCE_DB)


class ActivityGate:
    """Tracks a noise floor and passes frames louder than it by ``gate_db``.

    The floor follows the level down at once and rises at most ``rise_db_per_frame`` a frame,
    a minimum-statistics tracker that needs no look-ahead, so it runs the same live and in replay.
    ``gate_db=None`` passes every frame (paper mode).
    """

    def __init__(self, gate_db: float | None, rise_db_per_frame: float = 0.05) -> None:
        self.gate_db = gate_db
        self.rise_db_per_frame = rise_db_per_frame
        self.reset()

    def reset(self) -> None:
        self._floor_db = INITIAL_FLOOR_DB

    def step(self, level_db: float) -> bool:
        if self.gate_db is None:
            return level_db > SILENCE_DB
        self._floor_db = min(self._floor_db + self.rise_db_per_frame, level_db)
        return level_db > self._floor_db + self.gate_db
