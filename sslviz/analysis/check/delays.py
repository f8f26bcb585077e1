"""Per-pair delays of a recording, measured as the engine measures them, and their checks.

The delays are the peaks of the engine's own sub-window correlator
(:class:`sslviz.engine.correlation.SubwindowCorrelator`), in best mode, over a lag range wider
than the declared array allows (a wrong spacing or a delayed channel puts peaks beyond it).
Only *confident* frames count: loud ones (speech, not the noise floor) whose peak is sharp. In
a reverberant room the other frames' peaks are often reflections.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sslviz.analysis.check.delays_fast import block_phat
from sslviz.analysis.check.order import usable
from sslviz.analysis.check.report import CheckResult, DelayStats, Status
from sslviz.engine.activity import frame_level_db
from sslviz.engine.config import PLAIN_CORRELATION, EngineConfig
from sslviz.engine.correlation import SubwindowCorrelator, lag_states
from sslviz.engine.framing import Framer
from sslviz.engine.geometry import ArrayGeometry

# The correlator's setup is best mode's: averaged (Welch) sub-window cross-spectra, half-lag
# states, its speech band and onset weighting (direct-path emphasis), normalized (eq. 5) so
# the peak's height says how sharp it is and its sign survives an inverted channel. PHAT was
# measured too: on the bundled and tuning rooms its peaks were reflections in 24 % of the
# confident blocks (plain with onset weighting: 11 %), and their medians up to 9 samples off.
# Whole-lag states: the peak is refined by a parabola, and the half-lag interpolation cost a
# fifth of the check's time.
# Plain (not best mode's SNR- and coherence-weighted PHAT, measured on the rooms above, not here).
CHECK_CONFIG = EngineConfig.best(
    lag_margin_samples=0, tracker=False, lag_step_samples=1.0, **PLAIN_CORRELATION
)
# Lags searched: this many times the declared limit, plus a driver's buffering offset, so that
# a spacing half the true one (true delays twice the limit) and a 5-sample delay still show
# as peaks, not as the edge of the search.
SEARCH_FACTOR = 2.5
SEARCH_EXTRA_SAMPLES = 6
MIN_SEARCH_SAMPLES = 12
# Beyond this (1.5 m of path at 16 kHz) a peak is a reflection or a different signal, not a
# mic pair: mm written as m gives a limit of thousands of samples, and the search stops here.
MAX_SEARCH_SAMPLES = 72
CHUNK_FRAMES = 256
# A block is the mean correlation of 4 frames (80 ms: a talker walking at 50 deg/s moves 4
# deg), one every 2 frames: one frame's peak is too often a reflection.
GROUP_FRAMES = 4
BLOCK_STEP = 2
WARMUP_FRAMES = 2
# A frame is loud enough when it is within this of the loudest frames (the 95th percentile of
# frame levels): speech, not the pauses between words, whose peaks are the room's noise.
ACTIVE_RANGE_DB = 25.0
# ... and this far above the quietest frames (the noise floor), so a recording of noise alone
# has no confident frames at all.
ACTIVE_ABOVE_FLOOR_DB = 6.0
# A peak at least this high (of 1 for a pure delay) is sharp: reflections and noise spread
# a whitened correlation over many lags, a direct path puts it in one.
CONFIDENT_PEAK = 0.15
# ... and at least this share of the pair's best peaks (its 90th percentile over the loud
# blocks): how high a direct path peaks depends on the spacing, the room and the noise.
CONFIDENT_SHARE_OF_BEST = 0.7
BEST_PERCENTILE = 90.0
# A peak within this of the physical limit is inside it: the parabola on whole lags, the
# reflections that merge with the direct path at end-fire and a source closer than the far
# field move a true peak by up to 1.5 samples (a 3 m, RT60 0.6 s room put half an end-fire
# pair's peaks 1-1.5 samples beyond the limit).
LIMIT_TOLERANCE_SAMPLES = 1.5
# Share of a pair's confident frames beyond the limit. In clean rooms at 3 m, RT60 0.6 s, up
# to 44 % of one pair's peaks were reflections beyond it (the bundled recordings and own
# simulated rooms); a spacing half the true one puts nearly all of them there. Against a wall
# or in a corner, clean tuning rooms put up to 80 % of a pair's there (the cross terms of the
# direct path with the wall's reflection); a x0.5 spacing or a delayed channel 93-100 %.
LIMIT_WARN_SHARE = 0.5
LIMIT_FAIL_SHARE = 0.85
MIN_CONFIDENT = 8  # blocks; fewer say nothing about a pair
# The whitened correlation (:mod:`.delays_fast`) of the confident blocks, which the spacing
# reads too: a band up to 6 kHz (as best mode's), on whole-sample lags (half-sample ones
# gave the same gains on the tuning rooms, at twice the cost).
WHITENED_BAND_HZ = (300.0, 6000.0)
WHITENED_UPSAMPLE = 1


def search_samples(geometry: ArrayGeometry, fs: float, c: float) -> float:
    """Largest |lag| searched, whole samples."""
    limit = float(geometry.max_delay_samples(fs, c).max())
    wanted = math.ceil(SEARCH_FACTOR * limit) + SEARCH_EXTRA_SAMPLES
    return float(min(max(wanted, MIN_SEARCH_SAMPLES), MAX_SEARCH_SAMPLES))


def measure_delays(mics: np.ndarray, geometry: ArrayGeometry, c: float) -> DelayStats:
    """``(n, n_mics)`` audio at the engine rate (16 kHz) -> the delays of every pair."""
    config = dataclasses.replace(CHECK_CONFIG, speed_of_sound_m_s=c)
    fs = config.sample_rate_hz
    search = search_samples(geometry, fs, c)
    lags = lag_states(int(search), config.lag_step_samples)
    correlator = SubwindowCorrelator(config, geometry.pairs, lags)
    framer = Framer(config.frame_samples, config.hop_samples, geometry.n_mics)
    frames, _ = framer.push(np.asarray(mics, dtype=np.float64))
    n_frames, n_pairs = frames.shape[0], geometry.n_pairs
    level = frame_level_db(frames) if n_frames else np.zeros(0)
    # Blocks of GROUP_FRAMES frames every BLOCK_STEP frames: the mean of their correlations.
    n_blocks = max(0, (n_frames - GROUP_FRAMES) // BLOCK_STEP + 1)
    starts = np.arange(n_blocks) * BLOCK_STEP
    level_sum = np.concatenate([[0.0], np.cumsum(level)])
    level = (level_sum[starts + GROUP_FRAMES] - level_sum[starts]) / GROUP_FRAMES
    active = _active(level)
    corr = _correlate_active(correlator, frames, starts[active], n_pairs, lags.size)
    total = np.concatenate([np.zeros((1, n_pairs, lags.size)), np.cumsum(corr, axis=0)])
    block_corr = (total[starts + GROUP_FRAMES] - total[starts]) / GROUP_FRAMES
    delay, peak = _peaks(block_corr, lags)
    delay[~active] = np.nan
    n_frames = n_blocks
    at_edge = np.abs(delay) >= search - config.lag_step_samples
    confident = active[:, None] & (np.abs(peak) >= _peak_threshold(peak, active)) & ~at_edge
    span = (GROUP_FRAMES - 1) * config.hop_samples + config.frame_samples
    block_start = np.arange(n_frames) * BLOCK_STEP * config.hop_samples
    center = (block_start + span / 2) / fs
    whitened_rows = np.flatnonzero(usable(confident))  # the blocks the geometry checks read
    phat, phat_lags = block_phat(
        np.asarray(mics, dtype=np.float64), block_start[whitened_rows], span, geometry.pairs,
        int(search), float(fs), WHITENED_BAND_HZ, WHITENED_UPSAMPLE,
    )  # fmt: skip
    whitened = np.zeros((n_frames, n_pairs, phat_lags.size))
    whitened[whitened_rows] = phat
    return DelayStats(
        sample_rate_hz=float(fs),
        pairs=geometry.pairs,
        frame_time_s=center,
        delay_samples=delay,
        peak=peak,
        confident=confident,
        limit_samples=geometry.max_delay_samples(fs, c),
        search_samples=search,
        correlation=np.where(active[:, None, None], block_corr, 0.0),
        lags_samples=np.asarray(lags, dtype=np.float64),
        whitened=whitened,
        whitened_lags_samples=phat_lags,
    )


def _correlate_active(
    correlator: SubwindowCorrelator,
    frames: np.ndarray,
    block_starts: np.ndarray,
    n_pairs: int,
    n_lags: int,
) -> np.ndarray:
    """``(F, P, D)`` correlation of the frames the loud blocks cover (0 elsewhere: pauses are
    not measured, which halves the work on speech). Each run of frames is correlated in one
    piece, from :data:`WARMUP_FRAMES` earlier (the onset weights' memory)."""
    n_frames = frames.shape[0]
    corr = np.zeros((n_frames, n_pairs, n_lags))
    need = np.zeros(n_frames + 1, dtype=bool)
    for s in block_starts:
        need[max(0, s - WARMUP_FRAMES) : s + GROUP_FRAMES] = True
    edges = np.flatnonzero(np.diff(np.concatenate([[False], need]).astype(np.int8)))
    for lo, hi in zip(edges[::2], edges[1::2], strict=True):
        correlator.reset()
        for s in range(int(lo), int(hi), CHUNK_FRAMES):
            e = min(s + CHUNK_FRAMES, int(hi))
            corr[s:e] = correlator.correlate(frames[s:e])[:, :, 0, :]
    return corr


def _peaks(corr: np.ndarray, lags: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(F, P, D)`` correlation -> ``(F, P)`` lag of the largest |value| (parabola-refined,
    samples) and the signed value there."""
    mag = np.abs(corr)
    k = np.argmax(mag, axis=-1)
    k_in = np.clip(k, 1, lags.size - 2)
    y0 = np.take_along_axis(mag, (k_in - 1)[..., None], -1)[..., 0]
    y1 = np.take_along_axis(mag, k_in[..., None], -1)[..., 0]
    y2 = np.take_along_axis(mag, (k_in + 1)[..., None], -1)[..., 0]
    denom = y0 - 2.0 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        shift = np.where(denom < 0, 0.5 * (y0 - y2) / denom, 0.0)
    shift = np.where(k == k_in, np.clip(shift, -0.5, 0.5), 0.0)
    step = lags[1] - lags[0]
    value = np.take_along_axis(corr, k[..., None], -1)[..., 0]
    return lags[k] + shift * step, value


def _peak_threshold(peak: np.ndarray, active: np.ndarray) -> np.ndarray:
    """``(P,)`` the peak height a pair's block needs to count: a share of its best blocks'."""
    if not active.any():
        return np.full(peak.shape[1], np.inf)
    best = np.percentile(np.abs(peak[active]), BEST_PERCENTILE, axis=0)
    return np.maximum(CONFIDENT_PEAK, CONFIDENT_SHARE_OF_BEST * best)


def _active(level_db: np.ndarray) -> np.ndarray:
    """``(F,)`` frames loud enough to measure delays on."""
    if not level_db.size:
        return np.zeros(0, dtype=bool)
    top = np.percentile(level_db, 95)
    floor = np.percentile(level_db, 5)
    return (level_db >= top - ACTIVE_RANGE_DB) & (level_db >= floor + ACTIVE_ABOVE_FLOOR_DB)


def beyond_limit_share(stats: DelayStats) -> np.ndarray:
    """``(P,)`` share of each pair's confident frames whose delay lies beyond the limit (NaN
    when a pair has too few confident frames)."""
    out = np.full(len(stats.pairs), np.nan)
    for p in range(len(stats.pairs)):
        d = stats.pair_delays(p)
        if d.size >= MIN_CONFIDENT:
            out[p] = float(np.mean(np.abs(d) > stats.limit_samples[p] + LIMIT_TOLERANCE_SAMPLES))
    return out


def check_delay_limit(stats: DelayStats, channels: tuple[int, ...]) -> CheckResult:
    """``delay_limit``: the worst pair's share of confident delays beyond +-d/c."""
    share = beyond_limit_share(stats)
    if np.all(np.isnan(share)):
        return CheckResult(
            "delay_limit", "ok", (), None, LIMIT_WARN_SHARE * 100, "%",
            "too few confident frames to measure delays (too quiet or too short)",
        )  # fmt: skip
    bad = [p for p in range(share.size) if share[p] >= LIMIT_WARN_SHARE]
    worst = int(np.nanargmax(share))
    value = 100 * float(share[worst])
    if not bad:
        return CheckResult(
            "delay_limit", "ok", (), value, LIMIT_WARN_SHARE * 100, "%",
            f"at most {value:.0f} % of confident frames beyond the physical limit "
            f"(pair {_label(stats, worst, channels)})",
        )  # fmt: skip
    status: Status = "fail" if share[worst] >= LIMIT_FAIL_SHARE else "warn"
    concerned = sorted({channels[m] for p in bad for m in stats.pairs[p]})
    pairs = ", ".join(
        f"{_label(stats, p, channels)} {100 * share[p]:.0f} % "
        f"(limit {stats.limit_samples[p]:.1f} samples)"
        for p in bad
    )
    return CheckResult(
        "delay_limit", status, tuple(concerned), value,
        (LIMIT_FAIL_SHARE if status == "fail" else LIMIT_WARN_SHARE) * 100, "%",
        f"confident delays beyond the physical limit +-d/c: {pairs}; the spacing or units in "
        "the array file are too small, or a channel is delayed",
    )  # fmt: skip


def _label(stats: DelayStats, p: int, channels: tuple[int, ...]) -> str:
    i, j = stats.pairs[p]
    return f"mics {i}-{j} (channels {channels[i]}-{channels[j]})"
