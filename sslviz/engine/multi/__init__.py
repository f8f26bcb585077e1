"""Several sources at once (``EngineConfig.max_sources`` > 1): candidates per frame from
L(theta) (:mod:`.candidates`), then a multi-target tracker (:mod:`.tracker`).

:class:`MultiSource` is the engine's one entry point: per chunk it takes the per-pair
posteriors, the frame levels and the single-source estimate, and returns the ``(F, K)`` track
slots of :class:`~sslviz.engine.result.FrameBatch`.
"""

from __future__ import annotations

import numpy as np

from sslviz.engine.activity import ActivityGate
from sslviz.engine.budget import noise_window_frames
from sslviz.engine.config import EngineConfig
from sslviz.engine.localization import GridLocalizer
from sslviz.engine.multi.candidates import PeakPicker
from sslviz.engine.multi.tracker import MultiTracker, MultiTrackerParams, TrackEvents

__all__ = ["MultiSource", "MultiTracker", "MultiTrackerParams", "PeakPicker", "TrackEvents"]

# Suppression around a peak already taken: about the half width of L(theta)'s main lobe on
# the 20 cm triangle (a wider one hides a talker 30 deg away).
EXCLUSION_DEG = 20.0
# The gate the tracker weighs frames with when the engine has none (paper mode): the best
# mode's, relative to the tracked noise floor, so no per-device energy threshold is needed.
FALLBACK_GATE_DB = 0.0
FALLBACK_RAMP_DB = 12.0


class MultiSource:
    """Track slots for ``config.max_sources`` sources; see the package docstring."""

    def __init__(
        self,
        localizer: GridLocalizer,
        config: EngineConfig,
        params: MultiTrackerParams | None = None,
    ) -> None:
        self.localizer = localizer
        k = config.max_sources
        self.picker = PeakPicker(
            localizer.azimuth_grid_deg, localizer.step_deg, k + 1, EXCLUSION_DEG
        )
        self.tracker = MultiTracker(k, config.hop_samples / config.sample_rate_hz, params)
        self.gate: ActivityGate | None = None
        if config.activity_gate_db is None:
            self.gate = ActivityGate(
                FALLBACK_GATE_DB,
                window_frames=noise_window_frames(config),
                ramp_db=FALLBACK_RAMP_DB,
            )
        self.events = TrackEvents()  # of the last call

    def reset(self) -> None:
        self.tracker.reset()
        if self.gate is not None:
            self.gate.reset()

    def process(
        self,
        posterior: np.ndarray,
        level_db: np.ndarray,
        weight: np.ndarray,
        lead_deg: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(F, P, D)`` posteriors, ``(F,)`` levels (dBFS), gate weights and single-source
        azimuths -> ``(F, K)`` track id, azimuth, confidence and state."""
        if self.gate is not None:
            _, weight, _ = self.gate.process(level_db)
        likelihood = self.localizer.from_posteriors(posterior)
        azimuth, strength = self.picker.pick(likelihood)
        ids, az, conf, state, self.events = self.tracker.run(azimuth, strength, weight, lead_deg)
        return ids, az, conf, state
