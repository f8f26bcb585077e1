"""The per-frame result record, and its columnar batch.

The engine returns a :class:`FrameBatch` per call: every diagnostic of every frame completed by
that call, as arrays whose first axis is the frame. ``batch[k]`` (or iterating) gives one
:class:`FrameResult`, the explicit record of one frame. Sinks that log many frames at once (Rerun's
``send_columns``, CSV) read the batch columns directly.

Shapes: F frames, P pairs, D delay states (``lags_samples``), A azimuths (``azimuth_grid_deg``).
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

    def __post_init__(self) -> None:
        if self.tracker_posterior is None:
            object.__setattr__(
                self, "tracker_posterior", np.zeros_like(self.localization_likelihood)
            )


# Fields that do not vary across frames: stored once in the batch.
_SHARED = ("lags_samples", "azimuth_grid_deg")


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

    def __post_init__(self) -> None:
        if self.tracker_posterior is None:
            object.__setattr__(
                self, "tracker_posterior", np.zeros_like(self.localization_likelihood)
            )
        if self.tracker_weight is None:
            object.__setattr__(self, "tracker_weight", np.zeros(len(self.frame_index)))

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
