"""The checks of ``sslviz check`` on a stream: :class:`StreamingChecker`, for ``sslviz live``.

Every :data:`EVAL_FRAMES` engine frames (2.048 s) the per-channel checks (:mod:`.channels`:
dead, clipping, dc_offset, hum, gain, polarity, duplicate) and ``delay_limit`` (:mod:`.delays`)
run, with their thresholds, on those frames: the mic audio at the input rate (kept in a ring)
and the per-pair peaks of the engine's own correlation (one per 4-frame block, as the offline
check measures them). State is bounded by one window. A problem is reported once, when
:data:`CONFIRM` windows in a row find it, and cleared after :data:`CLEAR` in a row do not.
Windows end on frame indices, so any split of the stream into blocks and batches gives the
same problems at the same frames.

Problems are keyed by check and WAV channel (``delay_limit``: by pair; a copied channel: by
its two channels), with the names and the mic/channel numbering of ``sslviz check``'s report.
A problem present from the start is reported after two windows (4.1 s); one that starts
mid-stream within three (6.1 s), since the window it starts in is partly clean.

Only peaks within the engine's lag range are seen (the array's largest limit +
``lag_margin_samples``, whole samples), so ``delay_limit`` catches a delay that puts a pair
just beyond its limit, not one far beyond it (a spacing half the true one, a long buffering
delay), which the offline check, searching 2.5 times wider, does. A peak at the range's edge
counts as beyond the limit (the offline check leaves edge peaks out instead).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from sslviz.analysis.check import delays as dl
from sslviz.analysis.check.channels import (
    CLIP_LEVEL,
    ChannelSignal,
    channel_checks,
    measure_channels,
)
from sslviz.analysis.check.report import ChannelStats, CheckResult, DelayStats, Status
from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.result import FrameBatch

# The checks run every EVAL_FRAMES hops on the audio of those hops (2.048 s at 16 kHz): each
# sample is analysed once. Windows that overlapped (4 s every 1 s) cost four times as much:
# more CPU than the engine at 48 kHz.
EVAL_FRAMES = 128
MIN_WINDOW_S = 1.0  # no verdict on less audio than this (the first window of a stream)
CONFIRM = 2  # windows in a row that must find a problem before it is reported
CLEAR = 2  # ... and that must not find it before it is cleared
# A channel whose peak in the window is below this (about -50 dBFS, 100 steps of 16 bits) has
# no flat top to measure: quantized room noise sits on a handful of values, which the clipping
# share would read as a clip.
CLIP_MIN_PEAK = 100.0 / 32768.0

Key = tuple[str, tuple[int, ...]]
Found = dict[Key, tuple[Status, str]]  # the problems in one window: status and message


@dataclass(frozen=True)
class Window:
    """One window to check: it ends at engine frame ``frame_index`` (``center_sample`` at the
    engine rate), ``time_s`` seconds into the stream; ``mics`` ``(n, n_mics)`` its audio at
    the input rate, ``delays`` its correlation peaks (None: too few blocks)."""

    frame_index: int
    center_sample: int
    time_s: float
    mics: np.ndarray
    delays: DelayStats | None


@dataclass(frozen=True)
class LiveProblem:
    """A problem found (or cleared) at engine frame ``frame_index`` (``center_sample`` at the
    engine rate); ``time_s``: the end of the window checked, seconds of audio. ``channels``:
    the WAV channels concerned; ``message``: ``mic 2 (channel 3) looks dead (...)``."""

    check: str
    status: Status  # "warn" or "fail"; the status it had when cleared
    channels: tuple[int, ...]
    message: str
    frame_index: int
    center_sample: int
    time_s: float
    cleared: bool = False

    def line(self) -> str:
        """One line for a terminal, without the program's prefix."""
        if self.cleared:
            return f"at {self.time_s:.1f} s: check {self.check} cleared: {self.message}"
        return f"at {self.time_s:.1f} s: check {self.check} ({self.status}): {self.message}"


class StreamingChecker:
    """Per-channel checks and ``delay_limit`` of a stream; pure (no I/O).

    Feed :meth:`push_audio` every input block ``(n, n_input_channels)`` float (full scale 1)
    at ``input_rate_hz``, and :meth:`push_frames` every :class:`FrameBatch` the engine made
    from them (after the audio it came from); :meth:`push_frames` returns what appeared or
    cleared. ``config``: the engine's (its rate, hop, frame and lag states).
    """

    def __init__(
        self,
        geometry: ArrayGeometry,
        config: EngineConfig,
        input_rate_hz: int,
        *,
        eval_frames: int = EVAL_FRAMES,
    ) -> None:
        self.geometry = geometry
        self.channels = geometry.channels
        self.rate = int(input_rate_hz)
        self.fs = int(config.sample_rate_hz)
        self.hop = int(config.hop_samples)
        self.frame = int(config.frame_samples)
        self.c = float(config.speed_of_sound_m_s)
        self.eval_frames = int(eval_frames)
        self.window_in = max(1, round(self.eval_frames * self.hop * self.rate / self.fs))
        self.min_in = round(MIN_WINDOW_S * self.rate)
        self.window_blocks = max(1, self.eval_frames // dl.BLOCK_STEP)
        self.limit_samples = geometry.max_delay_samples(self.fs, self.c)
        # Audio ring: absolute sample s at s % capacity; room for a window plus what arrives
        # before the frames that close it (resampler and framing delay, one live batch).
        self._cap = self.window_in + 4 * self.rate
        self._audio = np.zeros((self._cap, geometry.n_mics))
        self._n_audio = 0
        # Block peaks: block b (frames 2b .. 2b+3) in row b % capacity.
        n_pairs = geometry.n_pairs
        self._bcap = self.window_blocks + 8
        self._delay = np.full((self._bcap, n_pairs), np.nan)
        self._peak = np.zeros((self._bcap, n_pairs))
        self._level = np.zeros(self._bcap)
        self._n_blocks = 0
        self._carry_corr: np.ndarray | None = None  # (<GROUP_FRAMES, P, D) frames not yet blocked
        self._carry_level = np.zeros(0)
        self._first_carry = 0  # frame index of the carry's first frame
        self._lags: np.ndarray | None = None
        self._seen: dict[Key, int] = {}
        self._absent: dict[Key, int] = {}
        self.reported: dict[Key, LiveProblem] = {}  # open problems
        self.history: list[LiveProblem] = []  # every report and clearance, in order
        self.checked_s = 0.0  # audio the windows checked so far, seconds

    # ---------------------------------------------------------------- input

    def push_audio(self, block: np.ndarray) -> None:
        """``(n, n_input_channels)`` float input samples, as captured (all channels)."""
        mics = np.asarray(block)[:, list(self.channels)]
        n = mics.shape[0]
        if n > self._cap:
            mics, self._n_audio = mics[-self._cap :], self._n_audio + n - self._cap
            n = self._cap
        start = self._n_audio % self._cap
        first = min(n, self._cap - start)
        self._audio[start : start + first] = mics[:first]
        self._audio[: n - first] = mics[first:]
        self._n_audio += n

    def push_frames(self, batch: FrameBatch) -> list[LiveProblem]:
        """The engine's frames: every ``eval_frames`` frames the checks run on the window they
        close. Returns the problems reported or cleared by this batch, in order."""
        return [p for w in self.take_windows(batch) for p in self.update(w, self.find(w))]

    def take_windows(self, batch: FrameBatch) -> list[Window]:
        """The engine's frames: their correlation peaks are kept, and the windows they close
        are cut out (copies), for :meth:`find` (which may run on another thread) and then
        :meth:`update`, window by window in order."""
        if not len(batch):
            return []
        if self._lags is None:
            self._lags = np.asarray(batch.lags_samples, dtype=np.float64)
        frames = np.asarray(batch.frame_index)
        xcorr = np.asarray(batch.xcorr, dtype=np.float64)
        level = np.asarray(batch.level_db, dtype=np.float64)
        out: list[Window] = []
        # Split the batch after each frame that closes a window.
        closes = np.flatnonzero((frames + 1) % self.eval_frames == 0)
        lo = 0
        for k in [*closes.tolist(), len(frames) - 1]:
            if k < lo:
                continue
            self._add_frames(int(frames[lo]), xcorr[lo : k + 1], level[lo : k + 1])
            lo = k + 1
            if (int(frames[k]) + 1) % self.eval_frames == 0:
                window = self._window(int(frames[k]), int(batch.center_sample[k]))
                if window is not None:
                    out.append(window)
        return out

    def _add_frames(self, first: int, xcorr: np.ndarray, level: np.ndarray) -> None:
        """Frames ``first ..`` -> the blocks they complete (GROUP_FRAMES frames, every
        BLOCK_STEP), as :func:`.delays.measure_delays` makes them."""
        if self._carry_corr is None:
            self._carry_corr, self._carry_level, self._first_carry = xcorr, level, first
        else:
            self._carry_corr = np.concatenate([self._carry_corr, xcorr])
            self._carry_level = np.concatenate([self._carry_level, level])
        assert self._lags is not None
        group, step = dl.GROUP_FRAMES, dl.BLOCK_STEP
        # The next block starts at frame step * n_blocks; drop carried frames before it.
        skip = step * self._n_blocks - self._first_carry
        if skip > 0:
            self._carry_corr, self._carry_level = self._carry_corr[skip:], self._carry_level[skip:]
            self._first_carry += skip
        n_new = max(0, (self._carry_corr.shape[0] - group) // step + 1)
        if not n_new:
            return
        starts = np.arange(n_new) * step
        total = np.concatenate(
            [np.zeros((1, *self._carry_corr.shape[1:])), np.cumsum(self._carry_corr, axis=0)]
        )
        block_corr = (total[starts + group] - total[starts]) / group
        delay, peak = dl._peaks(block_corr, self._lags)
        lsum = np.concatenate([[0.0], np.cumsum(self._carry_level)])
        rows = (self._n_blocks + np.arange(n_new)) % self._bcap
        self._delay[rows], self._peak[rows] = delay, peak
        self._level[rows] = (lsum[starts + group] - lsum[starts]) / group
        self._n_blocks += n_new
        used = n_new * step
        self._carry_corr, self._carry_level = self._carry_corr[used:], self._carry_level[used:]
        self._first_carry += used

    # ---------------------------------------------------------------- checks

    def _window_audio(self, end: int) -> np.ndarray:
        """``(n, n_mics)`` mic audio of input samples ``[end - window, end)``."""
        end = min(end, self._n_audio)
        start = max(0, end - self.window_in, self._n_audio - self._cap)
        a, b = start % self._cap, end % self._cap
        if a < b or start == end:
            return self._audio[a : a + end - start]
        return np.concatenate([self._audio[a:], self._audio[:b]])

    def _window_delays(self, last_frame: int) -> DelayStats | None:
        """The blocks of the window ending at ``last_frame`` as :class:`DelayStats`."""
        assert self._lags is not None
        n_done = min(self._n_blocks, (last_frame + 1 - dl.GROUP_FRAMES) // dl.BLOCK_STEP + 1)
        first = max(0, n_done - self.window_blocks, self._n_blocks - self._bcap)
        if n_done - first < dl.MIN_CONFIDENT:
            return None
        rows = np.arange(first, n_done) % self._bcap
        delay, peak, level = self._delay[rows].copy(), self._peak[rows], self._level[rows]
        active = dl._active(level)
        delay[~active] = np.nan
        confident = active[:, None] & (np.abs(peak) >= dl._peak_threshold(peak, active))
        span = (dl.GROUP_FRAMES - 1) * self.hop + self.frame
        centre = (np.arange(first, n_done) * dl.BLOCK_STEP * self.hop + span / 2) / self.fs
        return DelayStats(
            sample_rate_hz=float(self.fs),
            pairs=self.geometry.pairs,
            frame_time_s=centre,
            delay_samples=delay,
            peak=peak,
            confident=confident,
            limit_samples=self.limit_samples,
            search_samples=float(np.abs(self._lags).max()),
        )

    def _window(self, frame: int, center_sample: int) -> Window | None:
        end_16k = frame * self.hop + self.frame
        mics = self._window_audio(end_16k * self.rate // self.fs)
        if mics.shape[0] < self.min_in:
            return None
        delays = self._window_delays(frame)
        return Window(frame, center_sample, end_16k / self.fs, mics.copy(), delays)

    def find(self, window: Window) -> Found:
        """The problems in one window. Reads only the checker's settings: safe on another
        thread while the stream goes on."""
        mics, delays = window.mics, window.delays
        fs = float(self.rate)
        signal = ChannelSignal(mics, fs)
        stats = measure_channels(mics, fs, self.channels, delays, signal)
        peak = np.abs(signal.rows).max(axis=1)
        stats = dataclasses.replace(
            stats, clipping_pct=np.where(peak >= CLIP_MIN_PEAK / CLIP_LEVEL, stats.clipping_pct, 0)
        )
        results, _ = channel_checks(mics, fs, stats, delays, signal)
        found: Found = {}
        for r in results:
            if r.is_problem:
                found.update(self._per_channel(r, stats, mics))
        if delays is not None:
            found.update(self._delay_limit(delays))
        return found

    def _mic(self, channel: int) -> str:
        return f"mic {self.channels.index(channel)} (channel {channel})"

    def _per_channel(self, r: CheckResult, s: ChannelStats, mics: np.ndarray) -> Found:
        """One problem per WAV channel of ``r`` (a pair of copies stays one)."""
        ch = self.channels
        if r.check == "duplicate" and len(r.channels) == 2:
            a, b = r.channels
            return {
                (r.check, r.channels): (
                    r.status,
                    f"channels {a} and {b} carry the same signal (mics {ch.index(a)} and "
                    f"{ch.index(b)})",
                )
            }
        out: Found = {}
        for c in r.channels:
            m = ch.index(c)
            out[(r.check, (c,))] = (r.status, f"{self._mic(c)} {_what(r.check, s, m, mics)}")
        return out

    def _delay_limit(self, delays: DelayStats) -> Found:
        share = dl.beyond_limit_share(delays)
        out: Found = {}
        for p, (i, j) in enumerate(delays.pairs):
            if not share[p] >= dl.LIMIT_WARN_SHARE:
                continue
            status: Status = "fail" if share[p] >= dl.LIMIT_FAIL_SHARE else "warn"
            a, b = self.channels[i], self.channels[j]
            out[("delay_limit", (a, b))] = (
                status,
                f"mics {i}-{j} (channels {a}-{b}): {100 * share[p]:.0f} % of confident delays "
                f"beyond the physical limit +-{delays.limit_samples[p]:.1f} samples (the "
                "spacing in the array file is too small, or a channel is delayed)",
            )
        return out

    def update(self, window: Window, found: Found) -> list[LiveProblem]:
        """What :meth:`find` found in ``window`` (windows in order): the problems reported
        (found in CONFIRM windows in a row) and cleared (absent from CLEAR in a row)."""
        frame, center, time_s = window.frame_index, window.center_sample, window.time_s
        self.checked_s += window.mics.shape[0] / self.rate
        out: list[LiveProblem] = []
        for key, (status, message) in found.items():
            self._seen[key] = self._seen.get(key, 0) + 1
            self._absent.pop(key, None)
            if key not in self.reported and self._seen[key] >= CONFIRM:
                p = LiveProblem(key[0], status, key[1], message, frame, center, time_s)
                self.reported[key] = p
                out.append(p)
        for key in list(self._seen):
            if key not in found:
                del self._seen[key]
        for key, old in list(self.reported.items()):
            if key in found:
                continue
            self._absent[key] = self._absent.get(key, 0) + 1
            if self._absent[key] >= CLEAR:
                del self.reported[key], self._absent[key]
                out.append(
                    dataclasses.replace(
                        old, frame_index=frame, center_sample=center, time_s=time_s,
                        cleared=True,
                    )
                )  # fmt: skip
        self.history.extend(out)
        return out


def _what(check: str, s: ChannelStats, m: int, mics: np.ndarray) -> str:
    """What is wrong with mic ``m``, in a few words with its figure."""
    if check == "dead":
        if np.ptp(mics[:, m]) == 0.0:
            return "looks dead (digital silence)"
        return f"looks dead ({-s.level_rel_db[m]:.0f} dB below the median mic)"
    if check == "clipping":
        return f"clips ({s.clipping_pct[m]:.2f} % of samples at its peak)"
    if check == "dc_offset":
        return f"has a DC offset ({s.dc_pct[m]:+.1f} % of full scale)"
    if check == "hum":
        return f"hums ({s.hum_db[m]:.0f} dB of its power at 50/60 Hz and harmonics)"
    if check == "gain":
        rel = float(s.level_rel_db[m])
        return f"is {abs(rel):.0f} dB {'louder' if rel > 0 else 'quieter'} than the median mic"
    if check == "polarity":
        share = 100 * s.negative_share[m]
        return f"looks inverted ({share:.0f} % of its correlation peaks negative)"
    if check == "duplicate":
        return f"is a mix of the other channels (R^2 {s.mix_r2[m]:.4f}): not a raw mic"
    return f"fails check {check}"
