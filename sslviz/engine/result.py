"""The per-frame result record, and its columnar batch.

The engine returns a :class:`FrameBatch` per call: every diagnostic of every frame completed by
that call, as arrays whose first axis is the frame. ``batch[k]`` (or iterating) gives one
:class:`FrameResult`, the explicit record of one frame. Sinks that log many frames at once (Rerun's
``send_columns``, CSV) read the batch columns directly.

Shapes: F frames, P pairs, D delay states (``lags_samples``), A azimuths (``azimuth_grid_deg``),
K track slots (``EngineConfig.max_sources``).

Tracks: K slots per frame, slot 0 the strongest track (the one the single-source estimate
``azimuth_deg`` agrees with, when one does), then by strength. An empty slot holds id -1,
azimuth NaN, confidence 0 and :attr:`TrackState.NONE`. Ids count from 0 over the run and a
track keeps its id from birth to death. With K = 1 the one slot is the single-source estimate
itself (id 0 from its first estimate on), so nothing else about a K = 1 run changes.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, fields
from enum import IntEnum

import numpy as np


class PostFilterReason(IntEnum):
    """The post-filter's decision on one frame; a batch holds them as ``uint8`` codes."""

    ACCEPTED = 0
    REJECT_CLOSURE = 1  # t_ij + t_jk - t_ik too far from 0 on some mic triangle
    REJECT_GRID = 2  # no direction on the delay grid produces the set
    HELD_INACTIVE = 3  # activity gate: no evidence this frame, previous set held
    NOT_CHECKED = 4  # post-filter switched off

    @property
    def label(self) -> str:
        """The decision as the CSV spells it (``accepted``, ``closure``, ...)."""
        return str(REASON_LABELS[self])


# Labels by code: indexing it with a batch's codes spells them all at once.
REASON_LABELS = np.array(["accepted", "closure", "grid", "inactive", "off"])


class TrackState(IntEnum):
    """The state of a track slot in one frame; a batch holds them as ``uint8`` codes.

    ``TENTATIVE`` is a candidate still being confirmed: the multi-source tracker keeps those to
    itself (they get no id, so a candidate that never confirms costs no id), and reports a
    track from its birth (confirmation) on as ``ACTIVE`` while it is observed, ``COASTING``
    while it is kept without a recent observation (a pause in speech), until its death.
    """

    NONE = 0  # empty slot: no source
    TENTATIVE = 1  # not reported in slots (see above)
    ACTIVE = 2  # observed recently
    COASTING = 3  # alive, not observed recently

    @property
    def label(self) -> str:
        """The state as the tracks CSV spells it (``none``, ``active``, ...)."""
        return str(STATE_LABELS[self])


STATE_LABELS = np.array(["none", "tentative", "active", "coasting"])


def state_labels(state: np.ndarray) -> np.ndarray:
    """Str labels of :class:`TrackState` codes (same shape)."""
    return STATE_LABELS[np.asarray(state, dtype=np.intp)]


def single_source_tracks(
    azimuth_deg: np.ndarray, confidence: np.ndarray, active: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """K = 1 track slots from the single-source estimate: ``(F,)`` arrays -> ``(F, 1)`` id,
    azimuth, confidence and state (id 0 and ``ACTIVE``/``COASTING`` wherever there is an
    estimate, by the activity gate)."""
    azimuth = np.asarray(azimuth_deg, dtype=np.float64)
    has = ~np.isnan(azimuth)
    track_id = np.where(has, 0, -1).astype(np.int32)[:, None]
    state = np.where(
        has, np.where(np.asarray(active, dtype=bool), TrackState.ACTIVE, TrackState.COASTING), 0
    ).astype(np.uint8)[:, None]
    conf = np.where(has, np.asarray(confidence, dtype=np.float64), 0.0)[:, None]
    return track_id, azimuth[:, None].copy(), conf, state


def reason_labels(reason: np.ndarray) -> np.ndarray:
    """``(F,)`` str labels of ``(F,)`` :class:`PostFilterReason` codes."""
    return REASON_LABELS[np.asarray(reason, dtype=np.intp)]


@dataclass(frozen=True)
class FrameResult:
    """Everything the engine computed for one frame."""

    frame_index: int
    center_sample: int  # at the engine's sample rate, counted from the first input sample
    center_time_s: float
    lags_samples: np.ndarray  # (D,) delay states, samples
    xcorr: np.ndarray  # (P, D) normalized cross-correlation, mean over sub-windows, in [-1, 1]
    likelihood: np.ndarray  # (P, D) measurement likelihood, sums to 1 per pair
    prior: np.ndarray  # (P, D) prediction (eq. 4), sums to 1 per pair
    posterior: np.ndarray  # (P, D) update (eq. 6), sums to 1 per pair
    xcorr_argmax_samples: np.ndarray  # (P,) raw cross-correlation argmax
    posterior_argmax_samples: np.ndarray  # (P,) posterior argmax, before the post-filter
    posterior_std_samples: np.ndarray  # (P,) spread of the posterior
    selected_delay_samples: np.ndarray  # (P,) delays used for localization (held on reject)
    accepted: bool  # the post-filter accepted this frame's set
    reason: PostFilterReason
    pair_rejected: np.ndarray  # (P,) bool: pairs the failing check blames
    closure_residual_samples: float  # worst |t_ij + t_jk - t_ik| over mic triangles (0 if none)
    grid_residual_samples: float  # RMS distance of the set to the nearest grid direction
    active: bool  # activity gate passed
    level_db: float  # frame level, dBFS (mean over mics)
    azimuth_grid_deg: np.ndarray  # (A,)
    localization_likelihood: np.ndarray  # (A,) L(theta) (eq. 7), scaled to max 1
    azimuth_deg: float  # in (-180, 180]; NaN when there is no estimate
    confidence: float  # in [0, 1]; 0 when there is no estimate
    # (A,) azimuth tracker posterior (best mode), sums to 1; all 0 when the tracker is off.
    tracker_posterior: np.ndarray = None  # type: ignore[assignment]
    # Weight in [0, 1] the tracker gave this frame's evidence (activity, post-filter); 0 when off.
    tracker_weight: float = 0.0
    # (K,) track slots, K = config.max_sources (see the module docstring); None: from the estimate.
    track_id: np.ndarray = None  # type: ignore[assignment]  # int32, -1 for an empty slot
    track_azimuth_deg: np.ndarray = None  # type: ignore[assignment]  # NaN for an empty slot
    track_confidence: np.ndarray = None  # type: ignore[assignment]  # in [0, 1], 0 if empty
    track_state: np.ndarray = None  # type: ignore[assignment]  # uint8 TrackState codes

    def __post_init__(self) -> None:
        if self.tracker_posterior is None:
            object.__setattr__(
                self, "tracker_posterior", np.zeros_like(self.localization_likelihood)
            )
        if self.track_id is None:
            tracks = single_source_tracks(
                np.array([self.azimuth_deg]), np.array([self.confidence]), np.array([self.active])
            )
            for name, column in zip(_TRACK_FIELDS, tracks, strict=True):
                object.__setattr__(self, name, column[0])


# Fields that do not vary across frames: stored once in the batch.
_SHARED = ("lags_samples", "azimuth_grid_deg")
# The track slots, in the order single_source_tracks returns them.
_TRACK_FIELDS = ("track_id", "track_azimuth_deg", "track_confidence", "track_state")


@dataclass(frozen=True)
class FrameBatch:
    """The columns of F consecutive :class:`FrameResult` records (see the module docstring)."""

    frame_index: np.ndarray  # (F,) int64
    center_sample: np.ndarray  # (F,) int64
    center_time_s: np.ndarray  # (F,)
    lags_samples: np.ndarray  # (D,)
    xcorr: np.ndarray  # (F, P, D)
    likelihood: np.ndarray  # (F, P, D)
    prior: np.ndarray  # (F, P, D)
    posterior: np.ndarray  # (F, P, D)
    xcorr_argmax_samples: np.ndarray  # (F, P)
    posterior_argmax_samples: np.ndarray  # (F, P)
    posterior_std_samples: np.ndarray  # (F, P)
    selected_delay_samples: np.ndarray  # (F, P)
    accepted: np.ndarray  # (F,) bool
    reason: np.ndarray  # (F,) uint8 PostFilterReason codes
    pair_rejected: np.ndarray  # (F, P) bool
    closure_residual_samples: np.ndarray  # (F,)
    grid_residual_samples: np.ndarray  # (F,)
    active: np.ndarray  # (F,) bool
    level_db: np.ndarray  # (F,)
    azimuth_grid_deg: np.ndarray  # (A,)
    localization_likelihood: np.ndarray  # (F, A)
    azimuth_deg: np.ndarray  # (F,)
    confidence: np.ndarray  # (F,)
    tracker_posterior: np.ndarray = None  # type: ignore[assignment]  # (F, A); zeros if absent
    tracker_weight: np.ndarray = None  # type: ignore[assignment]  # (F,); zeros if absent
    # Track slots (module docstring); absent: K = 1 from azimuth_deg, confidence and active.
    track_id: np.ndarray = None  # type: ignore[assignment]  # (F, K) int32, -1 empty
    track_azimuth_deg: np.ndarray = None  # type: ignore[assignment]  # (F, K), NaN empty
    track_confidence: np.ndarray = None  # type: ignore[assignment]  # (F, K) in [0, 1]
    track_state: np.ndarray = None  # type: ignore[assignment]  # (F, K) uint8 TrackState

    def __post_init__(self) -> None:
        if self.tracker_posterior is None:
            object.__setattr__(
                self, "tracker_posterior", np.zeros_like(self.localization_likelihood)
            )
        if self.tracker_weight is None:
            object.__setattr__(self, "tracker_weight", np.zeros(len(self.frame_index)))
        if self.track_id is None:
            tracks = single_source_tracks(self.azimuth_deg, self.confidence, self.active)
            for name, column in zip(_TRACK_FIELDS, tracks, strict=True):
                object.__setattr__(self, name, column)

    @property
    def max_sources(self) -> int:
        """K, the number of track slots."""
        return int(self.track_id.shape[1])

    def __len__(self) -> int:
        return int(self.frame_index.shape[0])

    def __getitem__(self, k: int) -> FrameResult:
        values = {}
        for f in fields(FrameResult):
            column = getattr(self, f.name)
            if f.name in _SHARED:
                values[f.name] = column
            else:
                item = column[k]
                values[f.name] = item.item() if np.ndim(item) == 0 else item
        values["reason"] = PostFilterReason(values["reason"])
        return FrameResult(**values)

    def __iter__(self) -> Iterator[FrameResult]:
        for k in range(len(self)):
            yield self[k]

    @classmethod
    def concatenate(cls, batches: list[FrameBatch]) -> FrameBatch:
        """One batch of all frames of ``batches`` (which share lags and azimuth grid)."""
        if len(batches) == 1:
            return batches[0]
        values = {}
        for f in fields(cls):
            if f.name in _SHARED:
                values[f.name] = getattr(batches[0], f.name)
            else:
                values[f.name] = np.concatenate([getattr(b, f.name) for b in batches], axis=0)
        return cls(**values)
