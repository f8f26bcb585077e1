"""Several sources at once (``EngineConfig.max_sources`` > 1): each pair's intensity
(:mod:`.intensity`), candidates per frame from its L(theta) (:mod:`.candidates`), then a
multi-target tracker (:mod:`.tracker`).

:class:`MultiSource` is the engine's one entry point: per chunk it takes the per-pair
posteriors and frame likelihoods, the frame levels and the single-source estimate, and returns
the ``(F, K)`` track slots of :class:`~sslviz.engine.result.FrameBatch`.
"""

from __future__ import annotations

import numpy as np

from sslviz.engine.activity import ActivityGate
from sslviz.engine.budget import noise_window_frames
from sslviz.engine.config import EngineConfig
from sslviz.engine.localization import GridLocalizer
from sslviz.engine.multi.candidates import PeakPicker, compose
from sslviz.engine.multi.intensity import PairIntensity
from sslviz.engine.multi.tracker import MultiTracker, MultiTrackerParams, TrackEvents

__all__ = [
    "CANDIDATE_MAPS",
    "EXCLUSION_DEG",
    "CHECK_SHARE",
    "INTENSITY_DECAY",
    "MultiSource",
    "MultiTracker",
    "MultiTrackerParams",
    "PairIntensity",
    "PeakPicker",
    "TrackEvents",
]

# Suppression around a peak already taken: about the half width of L(theta)'s main lobe on
# the 20 cm triangle (a wider one hides a talker 30 deg away).
EXCLUSION_DEG = 20.0
# The gate the tracker weighs frames with when the engine has none (paper mode): the best
# mode's, relative to the tracked noise floor, so no per-device energy threshold is needed.
FALLBACK_GATE_DB = 0.0
FALLBACK_RAMP_DB = 12.0
# Where candidates come from: "posterior" (L(theta) of the Bayes posteriors), "intensity"
# (of each pair's recursive mean of likelihoods, :mod:`.intensity`), or "hybrid" (the first
# candidate from the posterior's L(theta), the frame's strongest direction as births need it;
# the others from the intensity's), or "union" (the posterior's candidates, then the
# intensity's peaks away from them, which only feed tracks: they never count as the strongest),
# or "checked" (as "union", and the posterior's highest peak counts as the strongest only where
# the intensity map reaches ``CHECK_SHARE`` of its highest: else it may be a ghost).
CANDIDATE_MAPS = ("posterior", "intensity", "hybrid", "union", "checked")
CHECK_SHARE = 0.5
CANDIDATES_FROM = "intensity"  # measured in candidates.py
INTENSITY_DECAY = 0.7  # per full-weight frame: a time constant of ~3 frames (50 ms)


class MultiSource:
    """Track slots for ``config.max_sources`` sources; see the package docstring."""

    def __init__(
        self,
        localizer: GridLocalizer,
        config: EngineConfig,
        params: MultiTrackerParams | None = None,
        candidates_from: str = CANDIDATES_FROM,
        intensity_decay: float = INTENSITY_DECAY,
        check_share: float = CHECK_SHARE,
    ) -> None:
        if candidates_from not in CANDIDATE_MAPS:
            raise ValueError(f"candidates_from: one of {CANDIDATE_MAPS}, got {candidates_from!r}")
        self.localizer = localizer
        self.candidates_from = candidates_from
        self.check_share = check_share
        self.intensity = PairIntensity(intensity_decay)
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
        self.intensity.reset()
        if self.gate is not None:
            self.gate.reset()

    def process(
        self,
        posterior: np.ndarray,
        level_db: np.ndarray,
        weight: np.ndarray,
        lead_deg: np.ndarray,
        likelihood: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(F, P, D)`` posteriors, ``(F,)`` levels (dBFS), gate weights and single-source
        azimuths, ``(F, P, D)`` frame likelihoods (needed unless candidates come from the
        posterior) -> ``(F, K)`` track id, azimuth, confidence and state."""
        if self.gate is not None:
            _, weight, _ = self.gate.process(level_db)
        azimuth, strength = self.candidates(posterior, weight, likelihood)
        velocity = None
        if self.tracker.params.velocity_from == "posterior":
            velocity, _ = self.picker.pick(self.localizer.from_posteriors(posterior))
        ids, az, conf, state, self.events = self.tracker.run(
            azimuth, strength, weight, lead_deg, velocity
        )
        return ids, az, conf, state

    def candidates(
        self, posterior: np.ndarray, weight: np.ndarray, likelihood: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(F, C)`` candidate azimuths and strengths (see ``CANDIDATE_MAPS``)."""
        mode = self.candidates_from
        if mode == "posterior":
            return self.picker.pick(self.localizer.from_posteriors(posterior))
        if likelihood is None:
            raise ValueError(f"candidates from {mode!r} need the frame likelihoods")
        spread = self.localizer.from_posteriors(self.intensity.process(likelihood, weight))
        if mode == "intensity":
            return self.picker.pick(spread)
        post_map = self.localizer.from_posteriors(posterior)
        return compose(mode, self.picker, post_map, spread, self.check_share)
