"""Per-channel checks: dead, clipping, dc_offset, hum, gain, polarity, duplicate.

Levels are measured on the loud part of the recording (the frames where the mics together are
loudest), so that a talker's pauses do not dilute them; every level is against the median mic,
since the mics of one array hear one talker at nearly one level.
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np
import scipy.fft

from sslviz.analysis.check.delays import LIMIT_TOLERANCE_SAMPLES
from sslviz.analysis.check.report import ChannelStats, CheckResult, DelayStats, Status

LEVEL_FRAME_S = 0.032
LOUD_SHARE = 0.3  # the loudest 30 % of frames: speech, in any recording with some
# A mic 30 dB below the others hears nothing of the talker (the definition of dead);
# digital silence (all samples equal) is dead whatever the others do.
DEAD_DB = -30.0
# The mics of an array hear a talker 1 m away within ~3 dB of each other (1/r over the
# aperture, the body of the board); 6 dB is a gain setting, 10 dB a fault (-12 dB is named).
GAIN_WARN_DB = 6.0
GAIN_FAIL_DB = 10.0
# Samples within 0.1 % of the channel's peak: speech reaches its peak on a handful of samples,
# a clipped channel on many (a flat top, at full scale or wherever an analog stage clips).
CLIP_LEVEL = 0.999
CLIP_WARN_PCT = 0.05
CLIP_FAIL_PCT = 0.5
# A DC offset as a share of full scale: 1 % costs a 16-bit ADC 1 % of its range and shows in
# the plain correlation's peak; 5 % is a broken bias.
DC_WARN_PCT = 1.0
DC_FAIL_PCT = 5.0
# Mains hum: power within 1 Hz of 50 or 60 Hz and their first harmonics against the channel's
# power. Speech and room noise put about -30 dB there; -15 dB is audible hum.
HUM_BASES_HZ = (50.0, 60.0)
HUM_HARMONICS = 5
HUM_WARN_DB = -15.0
HUM_FAIL_DB = -6.0
# Polarity: share of a pair's confident correlation peaks that are negative. Reflections
# flip a few; an inverted mic flips most of them with every other mic.
POLARITY_SHARE = 0.6
# Duplicate: a least-squares mix of the other channels (first differences, so the low
# frequencies where every mic looks alike do not count) that reproduces the channel this well.
# Real mics, even 3 cm apart, differ by their delays and their own noise.
DUPLICATE_R2 = 0.995
DUPLICATE_WARN_R2 = 0.98


class ChannelSignal:
    """One recording's mic channels, measured once for every per-channel check.

    ``rows`` ``(n_mics, n)``: the channels as contiguous rows (every statistic here runs along
    a channel; on ``(n, n_mics)`` numpy's inner loops would be n_mics long); the channel
    means, the loud frames, the first differences of their samples (and their products) and
    the polarity signs are computed on first use and shared by the checks that read them.
    """

    def __init__(self, mics: np.ndarray, fs: float) -> None:
        self.rows = np.ascontiguousarray(np.asarray(mics, dtype=np.float64).T)
        self.fs = fs
        self._loud: tuple[np.ndarray, int] | None = None
        self._cov: np.ndarray | None = None
        self._mean: np.ndarray | None = None
        self._polarity: tuple[DelayStats, tuple[np.ndarray, np.ndarray]] | None = None

    @property
    def n_mics(self) -> int:
        return int(self.rows.shape[0])

    def mean(self) -> np.ndarray:
        """``(n_mics,)`` each channel's mean (its DC)."""
        if self._mean is None:
            self._mean = self.rows.mean(axis=1)
        return self._mean

    def loud(self) -> tuple[np.ndarray, int]:
        """:func:`loud_frames` of the recording."""
        if self._loud is None:
            self._loud = _loud_frames_rows(self.rows, self.fs)
        return self._loud

    def difference_products(self) -> np.ndarray:
        """``(n_mics, n_mics)`` ``X^T X`` of the loud frames' first differences."""
        if self._cov is None:
            d = _loud_differences_rows(self.rows, *self.loud())
            self._cov = d @ d.T
        return self._cov

    def polarity(self, delays: DelayStats) -> tuple[np.ndarray, np.ndarray]:
        """:func:`polarity_signs` of ``delays`` (measured once: the negative shares and the
        polarity check read the same)."""
        if self._polarity is None or self._polarity[0] is not delays:
            self._polarity = (delays, polarity_signs(delays, self.n_mics))
        return self._polarity[1]


def _frames(rows: np.ndarray, n_frames: int, size: int) -> np.ndarray:
    """``(n_mics, n)`` -> ``(n_mics, n_frames, size)``."""
    return rows[:, : n_frames * size].reshape(rows.shape[0], n_frames, size)


def _loud_frames_rows(rows: np.ndarray, fs: float) -> tuple[np.ndarray, int]:
    size = max(1, int(LEVEL_FRAME_S * fs))
    n_frames = rows.shape[1] // size
    if n_frames == 0:
        return np.ones(1, dtype=bool), rows.shape[1]
    power = np.einsum("mfs,mfs->f", *(2 * [_frames(rows, n_frames, size)])) / (size * rows.shape[0])
    cut = np.quantile(power, 1.0 - LOUD_SHARE)
    return power >= cut, size


def loud_frames(mics: np.ndarray, fs: float) -> tuple[np.ndarray, int]:
    """``(n_frames,)`` bool: the loudest frames of the mean power over mics, and frame size."""
    return ChannelSignal(mics, fs).loud()


def _level_rows(signal: ChannelSignal) -> np.ndarray:
    loud, size = signal.loud()
    rows = signal.rows
    ac = _frames(rows, loud.size, size)[:, loud]  # (a copy: worked on in place)
    ac -= signal.mean()[:, None, None]
    rms = np.sqrt(np.mean(np.square(ac, out=ac), axis=(1, 2)))
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(rms)


def channel_levels(mics: np.ndarray, fs: float) -> np.ndarray:
    """``(n_mics,)`` RMS over the loud frames (DC removed), dBFS (-inf for silence)."""
    return _level_rows(ChannelSignal(mics, fs))


def _clipping_rows(rows: np.ndarray) -> np.ndarray:
    # |x| >= t is x >= t or x <= -t (t > 0): no |rows| copy of the whole recording.
    peak = np.maximum(rows.max(axis=1), -rows.min(axis=1))
    level = (CLIP_LEVEL * peak)[:, None]
    at_peak = np.count_nonzero(rows >= level, axis=1) + np.count_nonzero(rows <= -level, axis=1)
    return 100.0 * (np.where(peak > 0, at_peak, 0) / max(rows.shape[1], 1))


def clipping_pct(mics: np.ndarray) -> np.ndarray:
    """``(n_mics,)`` percent of samples within 0.1 % of the channel's peak."""
    return _clipping_rows(np.ascontiguousarray(np.asarray(mics, dtype=np.float64).T))


def _hum_rows(rows: np.ndarray, fs: float) -> np.ndarray:
    n_mics, n = rows.shape
    seg = int(min(n, fs))
    n_seg = n // seg
    x = rows[:, : n_seg * seg].reshape(n_mics, n_seg, seg)
    # Single precision halves the transform's time; its rounding (1e-7 of the total) is
    # far below the -15 dB warning.
    ac = np.subtract(x, x.mean(axis=2, keepdims=True), out=np.empty(x.shape, np.float32))
    power = np.abs(scipy.fft.rfft(ac, axis=2))
    spectrum = np.square(power, out=power).mean(axis=1, dtype=np.float64)
    above, lines = _hum_bins(seg, fs)
    # (bins-major copies, as a boolean index gives them: the same sums to the last bit)
    total = np.asfortranarray(spectrum[:, above:]).sum(axis=1)
    worst = np.full(n_mics, -np.inf)
    for harmonics in lines:
        excess = np.zeros(n_mics)
        for line, near in harmonics:
            # The smooth spectrum around the line (speech, noise) is not hum: only the excess.
            floor = np.median(spectrum[:, near], axis=1) * (line.stop - line.start)
            in_line = np.asfortranarray(spectrum[:, line]).sum(axis=1)
            excess += np.maximum(in_line - floor, 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            share = 10.0 * np.log10(excess / total)
        worst = np.maximum(worst, np.nan_to_num(share, nan=-np.inf))
    return worst


@functools.lru_cache(maxsize=8)
def _hum_bins(seg: int, fs: float) -> tuple[int, list[list[tuple[slice, np.ndarray]]]]:
    """The first bin above 20 Hz, and for each mains frequency the bins of each harmonic's
    line (within 1 Hz) and of the spectrum near it (2-10 Hz away), of a ``seg``-sample rfft."""
    freqs = np.fft.rfftfreq(seg, 1.0 / fs)
    above = int(np.searchsorted(freqs, 20.0, side="right"))
    lines = []
    for base in HUM_BASES_HZ:
        harmonics = []
        for k in range(1, HUM_HARMONICS + 1):
            f0 = k * base
            line = np.flatnonzero(np.abs(freqs - f0) <= 1.0)
            near = np.flatnonzero((np.abs(freqs - f0) > 2.0) & (np.abs(freqs - f0) <= 10.0))
            if line.size and near.size:
                harmonics.append((slice(int(line[0]), int(line[-1]) + 1), near))
        lines.append(harmonics)
    return above, lines


def hum_db(mics: np.ndarray, fs: float) -> np.ndarray:
    """``(n_mics,)`` power at the mains lines (either 50 or 60 Hz, the worse) against all,
    dB: the mean periodogram of 1-s segments (1 Hz bins)."""
    return _hum_rows(np.ascontiguousarray(np.asarray(mics, dtype=np.float64).T), fs)


def _loud_differences_rows(rows: np.ndarray, loud: np.ndarray, size: int) -> np.ndarray:
    """``(n_mics, n')`` first differences of the loud frames' samples."""
    frames = _frames(rows, loud.size, size)[:, loud]
    return np.diff(frames, axis=2).reshape(rows.shape[0], -1)


def mix_r2(mics: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """``(n_mics,)`` R^2 of each channel as a least-squares mix of the others, and ``(n_mics,)``
    the norm of that mix's weights (an average of the others has small weights)."""
    return _mix_from_cov(ChannelSignal(mics, fs).difference_products())


def _mix_from_cov(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R^2 and weight norms of each channel regressed on the others, from ``X^T X``."""
    n = cov.shape[0]
    r2, norm = np.zeros(n), np.full(n, np.inf)
    if n < 2:
        return r2, norm
    for k in range(n):
        others = [m for m in range(n) if m != k]
        energy = float(cov[k, k])
        if energy <= 0.0:
            continue
        a, b = cov[np.ix_(others, others)], cov[others, k]
        w = np.linalg.lstsq(a, b, rcond=None)[0]
        r2[k] = float(b @ w) / energy
        norm[k] = float(np.linalg.norm(w))
    return r2, norm


def known_pair(value: float) -> bool:
    return not np.isnan(value)


def _signed_peaks(stats: DelayStats, p: int) -> np.ndarray:
    """Pair ``p``'s signed correlation extreme in each confident block: within the physical
    limit (plus its tolerance) when the correlations were kept, else over all lags searched.
    The direct path lies within the limit; beyond it a plain correlation's side lobe, of the
    other sign, or a reflection can be the larger (inverted triangle mics near a wall read
    positive there)."""
    conf = stats.confident[:, p]
    if stats.correlation is None or stats.lags_samples is None:
        return stats.peak[conf, p]
    reach = stats.limit_samples[p] + LIMIT_TOLERANCE_SAMPLES
    corr = stats.correlation[conf, p][:, np.abs(stats.lags_samples) <= reach]
    if not corr.shape[1]:
        return stats.peak[conf, p]
    k = np.argmax(np.abs(corr), axis=1)
    return corr[np.arange(corr.shape[0]), k]


def polarity_signs(stats: DelayStats, n_mics: int) -> tuple[np.ndarray, np.ndarray]:
    """``(n_mics,)`` share of each mic's confident peaks that are negative, and ``(n_mics,)``
    bool: inverted, from the sign pattern of the pairs (the minority of mics flipped)."""
    neg = np.full(len(stats.pairs), np.nan)
    for p in range(len(stats.pairs)):
        peaks = _signed_peaks(stats, p)
        if peaks.size:
            neg[p] = float(np.mean(peaks < 0))
    per_mic = np.full(n_mics, np.nan)
    for m in range(n_mics):
        values = [neg[p] for p, pair in enumerate(stats.pairs) if m in pair and known_pair(neg[p])]
        if values:
            per_mic[m] = float(np.mean(values))
    negative = np.nan_to_num(neg, nan=0.0) >= POLARITY_SHARE
    known = ~np.isnan(neg)
    best: tuple[int, np.ndarray] = (-1, np.zeros(n_mics, dtype=bool))
    for flips in itertools.product((False, True), repeat=n_mics - 1):
        inverted = np.array((False, *flips))
        if inverted.sum() > n_mics / 2:
            inverted = ~inverted  # the minority is what was flipped
        agree = sum(
            int(negative[p] == (inverted[i] != inverted[j]))
            for p, (i, j) in enumerate(stats.pairs)
            if known[p]
        )
        if agree > best[0] or (agree == best[0] and inverted.sum() < best[1].sum()):
            best = (agree, inverted)
    return per_mic, best[1]


def measure_channels(
    mics: np.ndarray,
    fs: float,
    channels: tuple[int, ...],
    delays: DelayStats | None,
    signal: ChannelSignal | None = None,
) -> ChannelStats:
    """``(n, n_mics)`` mic audio at ``fs`` -> :class:`ChannelStats`. ``signal``: the same audio
    already measured (:class:`ChannelSignal`), to share with :func:`channel_checks`."""
    signal = signal if signal is not None else ChannelSignal(mics, fs)
    level = _level_rows(signal)
    finite = level[np.isfinite(level)]
    median = float(np.median(finite)) if finite.size else -np.inf
    r2, _ = _mix_from_cov(signal.difference_products())
    negative = signal.polarity(delays)[0] if delays is not None else np.full(signal.n_mics, np.nan)
    return ChannelStats(
        channels=channels,
        level_db=level,
        level_rel_db=level - median,
        clipping_pct=_clipping_rows(signal.rows),
        dc_pct=100.0 * signal.mean(),
        hum_db=_hum_rows(signal.rows, fs),
        negative_share=negative,
        mix_r2=r2,
    )


def _rank(value: float, warn: float, fail: float) -> Status:
    return "fail" if value >= fail else "warn" if value >= warn else "ok"


def channel_checks(
    mics: np.ndarray,
    fs: float,
    stats: ChannelStats,
    delays: DelayStats | None,
    signal: ChannelSignal | None = None,
) -> tuple[list[CheckResult], set[int]]:
    """The per-channel results, and the mics that carry no usable signal (dead, duplicate)
    whose pairs the geometry checks must leave out. ``signal``: as :func:`measure_channels`."""
    signal = signal if signal is not None else ChannelSignal(mics, fs)
    ch = stats.channels
    n = len(ch)
    results: list[CheckResult] = []
    unusable: set[int] = set()

    silent = [m for m in range(n) if np.ptp(signal.rows[m]) == 0.0]
    quiet = [m for m in range(n) if m not in silent and stats.level_rel_db[m] <= DEAD_DB]
    dead = silent + quiet
    unusable.update(dead)
    if dead:
        what = ", ".join(
            f"mic {m} (channel {ch[m]}) "
            + ("is digital silence" if m in silent
               else f"is {stats.level_rel_db[m]:.0f} dB below the median mic")
            for m in dead
        )  # fmt: skip
        results.append(CheckResult(
            "dead", "fail", tuple(ch[m] for m in dead),
            None if not quiet else float(min(stats.level_rel_db[m] for m in quiet)), DEAD_DB, "dB",
            f"{what}: check its wiring and the channel map (channels = [...] in the array file)",
        ))  # fmt: skip
    else:
        results.append(CheckResult(
            "dead", "ok", (), float(np.min(stats.level_rel_db)), DEAD_DB, "dB",
            f"every mic within {-np.min(stats.level_rel_db):.1f} dB of the median mic",
        ))  # fmt: skip

    results.append(_per_channel(
        "clipping", stats.clipping_pct, CLIP_WARN_PCT, CLIP_FAIL_PCT, "%", ch, dead,
        "of samples at the peak", "lower the input gain",
    ))  # fmt: skip
    dc = np.abs(stats.dc_pct)
    results.append(_per_channel(
        "dc_offset", dc, DC_WARN_PCT, DC_FAIL_PCT, "%", ch, silent,
        "of full scale DC offset", "high-pass the input or fix the mic's bias",
    ))  # fmt: skip
    results.append(_per_channel(
        "hum", stats.hum_db, HUM_WARN_DB, HUM_FAIL_DB, "dB", ch, dead,
        "of the power at 50/60 Hz and harmonics", "check grounding and the USB/power supply",
    ))  # fmt: skip
    # A clipping channel is loud because its gain is too high, which the clipping line
    # already says (lower the input gain): its level is no second fault (every clipped
    # channel of the tuning split failed gain too).
    clipped = [m for m in range(n) if stats.clipping_pct[m] >= CLIP_FAIL_PCT and m not in dead]
    gain = np.where(np.isin(np.arange(n), dead), 0.0, np.abs(stats.level_rel_db))
    results.append(_per_channel(
        "gain", gain, GAIN_WARN_DB, GAIN_FAIL_DB, "dB", ch, dead + clipped,
        "from the median mic's level", "match the channel gains (or check the mic's port)",
        signed=stats.level_rel_db,
    ))  # fmt: skip

    results.append(_polarity(delays, signal, ch, unusable))
    results.append(_duplicate(signal, ch, dead, unusable))
    return results, unusable


def _per_channel(
    name: str, values: np.ndarray, warn: float, fail: float, unit: str, ch: tuple[int, ...],
    skip: list[int], what: str, advice: str, signed: np.ndarray | None = None,
) -> CheckResult:  # fmt: skip
    vals = np.where(np.isin(np.arange(len(ch)), skip), -np.inf, np.nan_to_num(values, nan=-np.inf))
    worst = int(np.argmax(vals))
    shown = signed if signed is not None else values
    value = float(vals[worst]) if np.isfinite(vals[worst]) else None
    bad = [m for m in range(len(ch)) if _rank(float(vals[m]), warn, fail) != "ok"]
    if not bad:
        figure = "n/a" if value is None else f"{float(shown[worst]):.2f} {unit}"
        return CheckResult(
            name, "ok", (), value, warn, unit,
            f"worst mic {worst} (channel {ch[worst]}): {figure} {what}",
        )  # fmt: skip
    status: Status = (
        "fail" if any(_rank(float(vals[m]), warn, fail) == "fail" for m in bad) else "warn"
    )
    listed = ", ".join(f"mic {m} (channel {ch[m]}) {float(shown[m]):.2f} {unit}" for m in bad)
    return CheckResult(
        name, status, tuple(ch[m] for m in bad), value, fail if status == "fail" else warn,
        unit, f"{listed} {what}: {advice}",
    )  # fmt: skip


def _polarity(
    delays: DelayStats | None, signal: ChannelSignal, ch: tuple[int, ...], unusable: set[int]
) -> CheckResult:
    n = len(ch)
    if delays is None or not delays.confident.any():
        return CheckResult(
            "polarity", "ok", (), None, POLARITY_SHARE * 100, "%",
            "too few confident frames to tell",
        )  # fmt: skip
    share, inverted = signal.polarity(delays)
    flipped = [m for m in range(n) if inverted[m] and m not in unusable]
    if not flipped:
        value = float(np.nanmax(share)) * 100 if np.any(~np.isnan(share)) else None
        return CheckResult(
            "polarity", "ok", (), value, POLARITY_SHARE * 100, "%",
            "every mic's correlation peaks with the others are positive",
        )  # fmt: skip
    value = float(np.nanmax(share[flipped])) * 100
    names = ", ".join(f"mic {m} (channel {ch[m]})" for m in flipped)
    ambiguous = " (with two mics, either one)" if n == 2 else ""
    return CheckResult(
        "polarity", "fail", tuple(ch[m] for m in flipped), value, POLARITY_SHARE * 100, "%",
        f"{names} inverted{ambiguous}: {value:.0f} % of its correlation peaks with the other "
        "mics are negative; swap its wires or negate the channel",
    )  # fmt: skip


def _duplicate(
    signal: ChannelSignal, ch: tuple[int, ...], dead: list[int], unusable: set[int]
) -> CheckResult:
    n = len(ch)
    live = [m for m in range(n) if m not in dead]
    if len(live) < 2:
        return CheckResult("duplicate", "ok", (), None, DUPLICATE_R2, "", "too few live mics")
    if len(live) == n:
        cov = signal.difference_products()
    else:
        # The loud frames of the live mics alone (a dead one dilutes the mean power).
        rows = signal.rows[live]
        d = _loud_differences_rows(rows, *_loud_frames_rows(rows, signal.fs))
        cov = d @ d.T
    r2_live, norm_live = _mix_from_cov(cov)
    # Exact copies first: a channel equal (up to a gain) to another.
    copies = []
    for a, b in itertools.combinations(range(len(live)), 2):
        den = math.sqrt(float(cov[a, a]) * float(cov[b, b]))
        if den > 0 and abs(float(cov[a, b])) / den >= math.sqrt(DUPLICATE_R2):
            copies.append((live[a], live[b]))
    worst = int(np.argmax(r2_live))
    value = float(r2_live[worst])
    if copies:
        a, b = copies[0]
        unusable.update({b})
        return CheckResult(
            "duplicate", "fail", (ch[a], ch[b]), value, DUPLICATE_R2, "",
            f"channels {ch[a]} and {ch[b]} carry the same signal (mics {a} and {b}): one of "
            "them is not its mic; check the channel map (channels = [...] in the array file)",
        )  # fmt: skip
    if value < DUPLICATE_WARN_R2:
        return CheckResult(
            "duplicate", "ok", (), value, DUPLICATE_WARN_R2, "",
            f"no channel is a mix of the others (best R^2 {value:.3f}, mic {live[worst]})",
        )  # fmt: skip
    # Of the channels the others reproduce, the mix is the one with the smallest weights: an
    # average of the others (a device's beam) has weights ~1/(n-1); solving a real mic from
    # the average and the rest needs large ones.
    candidates = [k for k in range(len(live)) if r2_live[k] >= DUPLICATE_WARN_R2]
    k = min(candidates, key=lambda k: norm_live[k])
    m = live[k]
    unusable.add(m)
    status: Status = "fail" if r2_live[k] >= DUPLICATE_R2 else "warn"
    return CheckResult(
        "duplicate", status, (ch[m],), float(r2_live[k]),
        DUPLICATE_R2 if status == "fail" else DUPLICATE_WARN_R2, "",
        f"channel {ch[m]} (mic {m}) is a mix of the other channels (R^2 {r2_live[k]:.4f}): "
        "a processed or beamformed output, not a raw mic; map the raw mic channels instead",
    )  # fmt: skip
