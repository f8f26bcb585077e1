"""What ``sslviz check`` finds: one :class:`CheckResult` per check, the fix, the diagnostics.

Channel indices in results are WAV channels; mic indices are rows of the declared array.
The diagnostics (:class:`ChannelStats`, :class:`DelayStats`, :class:`OrderFit`) hold what a
plot of the check needs (``--save``); their shapes are in their docstrings.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

Status = Literal["ok", "warn", "fail"]

# Every check's stable name, in the order the report lists them (the JSON uses these names).
CHECK_NAMES: tuple[str, ...] = (
    "dead",
    "clipping",
    "dc_offset",
    "hum",
    "gain",
    "polarity",
    "duplicate",
    "delay_limit",
    "channel_offset",
    "spacing",
    "rate",
    "channel_order",
    "orientation",
)


@dataclass(frozen=True)
class CheckResult:
    """One check's verdict.

    ``channels``: the WAV channels concerned (empty for array-wide); ``value``: the measured
    figure in ``unit`` (None when not measurable); ``threshold``: the figure at which the
    status turns (warn, or fail when failing); ``message``: what was measured and, for a
    problem, what to change.
    """

    check: str
    status: Status
    channels: tuple[int, ...]
    value: float | None
    threshold: float | None
    unit: str
    message: str

    @property
    def is_problem(self) -> bool:
        return self.status != "ok"


@dataclass(frozen=True)
class ArrayFix:
    """A corrected array: ``channels[m]`` is the WAV channel of mic m, ``mics_m`` ``(n_mics,
    3)`` its position in metres (x forward, y left, z up)."""

    channels: tuple[int, ...]
    mics_m: np.ndarray


@dataclass(frozen=True)
class ChannelStats:
    """Per mic channel measurements, each ``(n_mics,)`` in declared mic order.

    ``channels``: the WAV channel of each mic; ``level_db``: RMS of the loudest frames, dBFS;
    ``level_rel_db``: that against the median mic; ``clipping_pct``: share of samples at the
    channel's peak (within 0.1 %), percent; ``dc_pct``: mean, percent of full scale;
    ``hum_db``: power at 50/60 Hz and harmonics against the channel's power, dB;
    ``negative_share``: share of confident frames whose correlation peak with the other mics
    is negative (polarity); ``mix_r2``: how well a least-squares mix of the other mics
    reproduces the channel (1: exactly; duplicate).
    """

    channels: tuple[int, ...]
    level_db: np.ndarray
    level_rel_db: np.ndarray
    clipping_pct: np.ndarray
    dc_pct: np.ndarray
    hum_db: np.ndarray
    negative_share: np.ndarray
    mix_r2: np.ndarray


@dataclass(frozen=True)
class DelayStats:
    """Per-pair delays of the analysed frames, at ``sample_rate_hz``.

    ``pairs``: ``(P,)`` mic pairs (i, j), i < j, in the declared order (pair p's WAV channels
    are ``channels[i], channels[j]`` of :class:`ChannelStats`); ``frame_time_s`` ``(F,)``
    frame centres; ``delay_samples`` ``(F, P)`` the correlation peak of each pair (t_ij as in
    :mod:`sslviz.engine.geometry`, NaN where not measured); ``peak`` ``(F, P)`` its height,
    signed (normalized, in [-1, 1]); ``confident`` ``(F, P)`` the frames used for the
    statistics (active, sharp peak): ``delay_samples[confident[:, p], p]`` is pair p's
    histogram; ``limit_samples`` ``(P,)`` the physical limit +-d/c*fs of the declared array;
    ``search_samples``: the largest |lag| searched; ``correlation`` ``(F, P, D)`` each frame's
    normalized correlation at the ``(D,)`` lags ``lags_samples`` (zeros where not measured;
    None when not kept), which the steered fits read.
    """

    sample_rate_hz: float
    pairs: tuple[tuple[int, int], ...]
    frame_time_s: np.ndarray
    delay_samples: np.ndarray
    peak: np.ndarray
    confident: np.ndarray
    limit_samples: np.ndarray
    search_samples: float
    correlation: np.ndarray | None = None
    lags_samples: np.ndarray | None = None
    # ``(F, P, W)`` the whitened (GCC-PHAT) correlation of the blocks with enough confident
    # pairs to test a geometry (zeros elsewhere) at the ``(W,)`` lags
    # ``whitened_lags_samples`` (None: not measured).
    whitened: np.ndarray | None = None
    whitened_lags_samples: np.ndarray | None = None

    def pair_delays(self, p: int) -> np.ndarray:
        """``(n,)`` delays of pair ``p`` over its confident frames, samples."""
        return self.delay_samples[self.confident[:, p], p]


@dataclass(frozen=True)
class OrderFit:
    """How well mic<->channel assignments explain the delays, RMS over pairs, samples.

    ``declared_residual_samples``: the declared assignment (at the fitted ``scale``);
    ``best_residual_samples`` and ``best_channels``: the best assignment found
    (``best_channels[m]`` the WAV channel of mic m); ``candidates``: the assignments tried
    with their residuals, best first (at most a few dozen); ``indistinguishable``: how many
    assignments the array's symmetry makes fit equally well without a known direction
    (rotations and mirror images: 6 of 6 for an equilateral triangle, 8 of 24 for a square);
    ``scale``: the array scale the delays imply against the declared one (1: as declared).
    """

    declared_residual_samples: float
    best_residual_samples: float
    best_channels: tuple[int, ...]
    candidates: tuple[tuple[tuple[int, ...], float], ...]
    indistinguishable: int
    n_assignments: int
    scale: float


@dataclass(frozen=True)
class CheckReport:
    """Every check's result, the corrected array when one is found, and the diagnostics.

    ``fix`` is None when nothing about the order, orientation or spacing needs changing (or
    when it cannot be resolved). ``delays`` and ``order`` are None when no frame was confident
    enough to measure delays (too quiet, too short).
    """

    results: tuple[CheckResult, ...]
    fix: ArrayFix | None
    channels: ChannelStats
    delays: DelayStats | None
    order: OrderFit | None
    duration_s: float = 0.0
    n_confident_frames: int = 0

    @property
    def ok(self) -> bool:
        """True when no check warns or fails."""
        return not any(r.is_problem for r in self.results)

    @property
    def problems(self) -> tuple[CheckResult, ...]:
        return tuple(r for r in self.results if r.is_problem)

    def result(self, check: str) -> CheckResult | None:
        """The result of ``check`` (by name), or None if it did not run."""
        return next((r for r in self.results if r.check == check), None)
