"""The localization engine: blocks of audio in, one result record per frame out. Pure numpy."""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np

from sslviz.engine.activity import ActivityGate, LoudnessWeight, frame_level_db
from sslviz.engine.background import SpatialFloor
from sslviz.engine.bayes import DelayBayesFilter
from sslviz.engine.budget import check_budget, chunk_frames, noise_window_frames
from sslviz.engine.config import EngineConfig
from sslviz.engine.consistency import ConsistencyFilter
from sslviz.engine.correlation import SubwindowCorrelator, lag_states, likelihood_from_correlation
from sslviz.engine.framing import Framer
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.interferer import DirectionLoudness
from sslviz.engine.localization import GridLocalizer
from sslviz.engine.multi import MultiSource
from sslviz.engine.result import FrameBatch, PostFilterReason, single_source_tracks
from sslviz.engine.tracker import AzimuthTracker
from sslviz.errors import SslvizError


def delay_states(geometry: ArrayGeometry, config: EngineConfig) -> np.ndarray:
    """``(D,)`` delay states, samples, every pair's likelihood and posterior are over."""
    fs, c = config.sample_rate_hz, config.speed_of_sound_m_s
    max_lag = geometry.max_lag_samples(fs, c, config.lag_margin_samples)
    return lag_states(max_lag, config.lag_step_samples)


class CollinearArrayWarning(UserWarning):
    """All mics on one line: a source and its mirror image give the same delays."""


# The steps' results for a chunk of F frames (P pairs, D delay states, A azimuths).


class _Frames(NamedTuple):
    """Framing and the activity gate."""

    frame_index: np.ndarray  # (F,) int64
    center_sample: np.ndarray  # (F,) int64
    level_db: np.ndarray  # (F,) dBFS
    active: np.ndarray  # (F,) bool
    weight: np.ndarray  # (F,) in [0, 1], how much the frame's evidence counts


class _Delays(NamedTuple):
    """Correlation, likelihood and the Bayes filter, per pair."""

    xcorr: np.ndarray  # (F, P, D), mean over sub-windows
    xcorr_argmax: np.ndarray  # (F, P) samples, over the valid states
    likelihood: np.ndarray  # (F, P, D)
    prior: np.ndarray  # (F, P, D)
    posterior: np.ndarray  # (F, P, D)
    posterior_argmax: np.ndarray  # (F, P) samples
    posterior_std: np.ndarray  # (F, P) samples


class _Decision(NamedTuple):
    """The post-filter's verdict, with the activity gate applied."""

    accepted: np.ndarray  # (F,) bool
    reason: np.ndarray  # (F,) uint8 PostFilterReason codes
    pair_rejected: np.ndarray  # (F, P) bool
    closure_residual: np.ndarray  # (F,) samples
    grid_residual: np.ndarray  # (F,) samples


class _Azimuth(NamedTuple):
    """L(theta), the tracker and the estimate."""

    likelihood: np.ndarray  # (F, A) L(theta), scaled to max 1
    tracker_posterior: np.ndarray  # (F, A); zeros when the tracker is off
    tracker_weight: np.ndarray  # (F,); zeros when the tracker is off
    azimuth_deg: np.ndarray  # (F,) in (-180, 180]; NaN where there is no estimate
    confidence: np.ndarray  # (F,) in [0, 1]


def hold_last_accepted(
    accepted: np.ndarray,
    delays: np.ndarray,
    posterior: np.ndarray,
    held_delays: np.ndarray,
    held_posterior: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's rule: each frame uses the last accepted set, this frame's if accepted.

    ``accepted`` ``(F,)``, ``delays`` ``(F, P)`` samples and ``posterior`` ``(F, P, D)`` of this
    call; ``held_delays`` ``(P,)`` and ``held_posterior`` ``(P, D)`` were held before it (NaN and
    0 before any set was accepted). Returns ``(F, P)`` delays and ``(F, P, D)`` posteriors.
    """
    if accepted.all():  # the common case: nothing to hold
        return delays, posterior
    last = np.maximum.accumulate(np.where(accepted, np.arange(accepted.shape[0]), -1))
    has_own = last >= 0
    src = np.maximum(last, 0)
    selected = np.where(has_own[:, None], delays[src], held_delays[None, :])
    held_post = np.where(has_own[:, None, None], posterior[src], held_posterior[None])
    return selected, held_post


class Engine:
    """Streaming localizer for one array.

    ``process(block)`` takes ``(n_samples, n_mics)`` float audio at ``config.sample_rate_hz``
    (mic m in column m) and returns a :class:`FrameBatch` of the frames the block completed.
    Any split of a stream into blocks gives exactly the same frames.
    """

    def __init__(self, geometry: ArrayGeometry, config: EngineConfig | None = None) -> None:
        self.geometry = geometry
        self.config = config = (config or EngineConfig.best()).validate()
        check_budget(geometry, config)  # before any of the arrays it counts is made
        if geometry.is_collinear():
            warnings.warn(
                f"array {geometry.name!r}: all mics are collinear, so front and back cannot be "
                "told apart (azimuths are mirrored across the array axis)",
                CollinearArrayWarning,
                stacklevel=2,
            )
        fs, c = config.sample_rate_hz, config.speed_of_sound_m_s
        self.lags_samples = delay_states(geometry, config)
        limit = geometry.max_delay_samples(fs, c) + config.lag_margin_samples
        self.valid = np.abs(self.lags_samples)[None, :] <= limit[:, None] + 1e-9  # (P, D)
        self.framer = Framer(config.frame_samples, config.hop_samples, geometry.n_mics)
        self.gate = ActivityGate(
            config.activity_gate_db,
            window_frames=noise_window_frames(config),
            ramp_db=config.activity_ramp_db,
        )
        self.correlator = SubwindowCorrelator(
            config, geometry.pairs, self.lags_samples, geometry.pair_spacing_m
        )
        self.bayes = DelayBayesFilter(self.lags_samples, self.valid, config.motion_sigma_samples)
        self.post_filter = ConsistencyFilter(
            geometry, fs, c, config.closure_tolerance_samples, config.grid_tolerance_samples
        )
        self.localizer = GridLocalizer(
            geometry,
            fs,
            c,
            config.azimuth_step_deg,
            config.source_distance_m,
            self.lags_samples,
            config.localize_interpolation,
            config.pair_weight_power,
        )
        self.tracker = AzimuthTracker(
            self.localizer.azimuth_grid_deg.size,
            config.azimuth_step_deg,
            config.hop_samples / fs,
            config.tracker_sigma_deg,
            config.tracker_max_speed_dps,
            config.tracker_speed_step_dps,
            config.tracker_switch_prob,
            config.tracker_floor,
            config.tracker_predict_every,
            config.tracker_drift_prob,
            config.tracker_drift_away,
        )
        # Optional tracker inputs (off in both modes' defaults unless set).
        hop_s = config.hop_samples / fs
        self.background = (
            SpatialFloor(
                self.localizer.azimuth_grid_deg.size,
                config.tracker_background_sub_frames,
                round(config.tracker_background_s / (hop_s * config.tracker_background_sub_frames)),
            )
            if config.tracker and config.tracker_background_scale > 0
            else None
        )
        self.loudness = (
            LoudnessWeight(
                round(config.tracker_loudness_window_s / hop_s),
                config.tracker_loudness_free_db,
                config.tracker_loudness_ramp_db,
                config.tracker_loudness_min_weight,
                config.tracker_loudness_max_weight,
            )
            if config.tracker and config.tracker_loudness_ramp_db > 0
            else None
        )
        self.direction = (
            DirectionLoudness(
                self.localizer.azimuth_grid_deg.size,
                round(config.tracker_loudness_window_s / hop_s),
                round(config.tracker_direction_s / hop_s),
                round(config.tracker_direction_width_deg / config.azimuth_step_deg),
                config.tracker_direction_free_db,
                config.tracker_direction_ramp_db,
                config.tracker_direction_min_weight,
            )
            if config.tracker and config.tracker_direction_ramp_db > 0
            else None
        )
        # More than one source: its own candidates and tracker beside the single-source path.
        self.multi = MultiSource(self.localizer, config) if config.max_sources > 1 else None
        n_k = 1 if config.subwindow_combine == "average" else config.n_subwindows
        states = geometry.n_pairs * n_k * self.lags_samples.size
        self.chunk_frames = chunk_frames(states)
        self._all_valid = bool(self.valid.all())
        self._uniform = self.valid / self.valid.sum(axis=1, keepdims=True)
        self.reset()

    def reset(self) -> None:
        """Forget the stream: the next block starts at sample 0 with a flat posterior."""
        self.framer.reset()
        self.gate.reset()
        self.bayes.reset()
        self.correlator.reset()
        self.tracker.reset()
        if self.background is not None:
            self.background.reset()
        if self.loudness is not None:
            self.loudness.reset()
        if self.direction is not None:
            self.direction.reset()
        if self.multi is not None:
            self.multi.reset()
        self._held_delays = np.full(self.geometry.n_pairs, np.nan)
        self._held_posterior = np.zeros_like(self._uniform)

    @property
    def samples_seen(self) -> int:
        return self.framer.samples_seen

    def process(self, block: np.ndarray) -> FrameBatch:
        """The frames ``block`` completes: ``(n, n_mics)`` float samples at the engine rate.

        Raises :class:`SslvizError` for a block of another shape (this is the public API's
        streaming edge: a block of input channels, not mics, is an easy mistake).
        """
        if block.ndim != 2 or block.shape[1] != self.geometry.n_mics:
            raise SslvizError(
                f"Engine.process: blocks are (n_samples, {self.geometry.n_mics} mics), got shape "
                f"{block.shape} (pick the mic channels with geometry.channels first)"
            )
        # Work in chunks of a few dozen frames: the temporaries stay in cache, and large fresh
        # allocations (page faults) cost more than the arithmetic here.
        step = self.chunk_frames * self.config.hop_samples
        batches = [self._process_chunk(block[k : k + step]) for k in range(0, len(block), step)]
        if not batches:
            batches = [self._process_chunk(block)]
        return FrameBatch.concatenate(batches)

    def _process_chunk(self, block: np.ndarray) -> FrameBatch:
        """The frames ``(n, M)`` audio completes, through every step in order."""
        frames, fr = self._frame_and_gate(block)
        delays = self._delays(frames, fr.active)
        decision = self._post_filter(delays.posterior_argmax, fr.active)
        selected, held_post = self._hold(decision.accepted, delays)
        loc, has_set = self._localize(delays.xcorr, held_post, selected, fr.active)
        az = self._estimate(loc, has_set, fr, delays.xcorr_argmax)
        if self.multi is not None:
            tracks = self.multi.process(
                delays.posterior, fr.level_db, fr.weight, az.azimuth_deg, delays.likelihood
            )
        else:
            tracks = single_source_tracks(az.azimuth_deg, az.confidence, fr.active)
        return self._batch(fr, delays, decision, selected, az, tracks)

    def _frame_and_gate(self, block: np.ndarray) -> tuple[np.ndarray, _Frames]:
        """``(n, M)`` block -> its completed ``(F, M, frame_samples)`` frames, levels and gate."""
        frames, first = self.framer.push(block)
        frame_index = np.arange(first, first + frames.shape[0], dtype=np.int64)
        center = self.framer.center_sample(frame_index)
        level_db = frame_level_db(frames)
        active, weight, _ = self.gate.process(level_db)
        return frames, _Frames(frame_index, center, level_db, active, weight)

    def _delays(self, frames: np.ndarray, active: np.ndarray) -> _Delays:
        """``(F, M, n)`` frames -> correlations, likelihoods and the Bayes filter's output."""
        cfg, lags = self.config, self.lags_samples
        corr = self.correlator.correlate(frames)  # (F, P, K, D)
        xcorr = corr[:, :, 0] if corr.shape[2] == 1 else corr.mean(axis=2)
        scored = xcorr if self._all_valid else np.where(self.valid[None], xcorr, -np.inf)
        xcorr_argmax = lags[np.argmax(scored, axis=2)]
        likelihood = likelihood_from_correlation(corr, self.valid, cfg)
        if cfg.use_bayes:
            prior, posterior = self.bayes.run(likelihood, active)
        else:
            prior = np.broadcast_to(self._uniform, likelihood.shape).copy()
            posterior = likelihood
        post_argmax = lags[np.argmax(posterior, axis=2)]
        mean = np.sum(posterior * lags, axis=2, keepdims=True)
        post_std = np.sqrt(np.sum(posterior * (lags - mean) ** 2, axis=2))
        return _Delays(xcorr, xcorr_argmax, likelihood, prior, posterior, post_argmax, post_std)

    def _post_filter(self, delays: np.ndarray, active: np.ndarray) -> _Decision:
        """``(F, P)`` posterior argmax delays -> the post-filter's verdict (or "off")."""
        # Checked even when the filter is off: the residuals are diagnostics.
        check = self.post_filter.check(delays)
        if self.config.use_post_filter:
            accepted, reason = check.accepted & active, check.reason.copy()
            pair_rejected = check.pair_rejected & active[:, None]
        else:
            accepted = active.copy()
            reason = np.full(active.shape[0], PostFilterReason.NOT_CHECKED, dtype=np.uint8)
            pair_rejected = np.zeros_like(check.pair_rejected)
        reason[~active] = PostFilterReason.HELD_INACTIVE
        return _Decision(
            accepted,
            reason,
            pair_rejected,
            check.closure_residual_samples,
            check.grid_residual_samples,
        )

    def _hold(self, accepted: np.ndarray, delays: _Delays) -> tuple[np.ndarray, np.ndarray]:
        """:func:`hold_last_accepted` carried across calls: ``(F, P)`` and ``(F, P, D)``."""
        selected, held_post = hold_last_accepted(
            accepted,
            delays.posterior_argmax,
            delays.posterior,
            self._held_delays,
            self._held_posterior,
        )
        if accepted.shape[0]:
            self._held_delays = selected[-1].copy()
            self._held_posterior = held_post[-1].copy()
        return selected, held_post

    def _localize(
        self, xcorr: np.ndarray, held_post: np.ndarray, selected: np.ndarray, active: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """L(theta) ``(F, A)`` (unscaled; 0 where there is no set) and ``(F,)`` has-a-set.

        From ``config.localize_from``: the held ``(F, P)`` delays (eq. 7), the held
        ``(F, P, D)`` posteriors, or this frame's ``(F, P, D)`` correlations.
        """
        has_set = ~np.isnan(selected[:, 0])
        if self.config.localize_from == "xcorr":
            # This frame's correlations, whatever the post-filter said: the tracker weighs them.
            loc = self.localizer.from_posteriors(xcorr)
            has_set = np.ones(selected.shape[0], dtype=bool) if self.config.tracker else active
        elif self.config.localize_from == "posterior":
            loc = self.localizer.from_posteriors(held_post)
        else:
            loc = self.localizer.from_delays(np.nan_to_num(selected))
        if not has_set.all():
            loc[~has_set] = 0.0
        return loc, has_set

    def _estimate(
        self, loc: np.ndarray, has_set: np.ndarray, fr: _Frames, xcorr_argmax: np.ndarray
    ) -> _Azimuth:
        """``(F, A)`` L(theta) -> azimuth and confidence: its peak, or the tracker's."""
        peak = loc.max(axis=1, keepdims=True)
        scaled = loc / np.where(peak > 0, peak, 1.0)
        if self.config.tracker:
            track_post, track_weight, has_set = self._track(loc, scaled, has_set, fr, xcorr_argmax)
            azimuth, confidence = self.localizer.peak(track_post)
        else:
            track_post = np.zeros_like(loc)
            track_weight = np.zeros(loc.shape[0])
            azimuth, confidence = self.localizer.peak(loc)
        azimuth = np.where(has_set, azimuth, np.nan)
        confidence = np.where(has_set & fr.active, confidence, 0.0)
        return _Azimuth(scaled, track_post, track_weight, azimuth, confidence)

    def _track(
        self,
        loc: np.ndarray,
        scaled: np.ndarray,
        has_set: np.ndarray,
        fr: _Frames,
        xcorr_argmax: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The azimuth tracker over ``(F, A)`` L(theta), unscaled and scaled to max 1.

        Returns its ``(F, A)`` posterior, the ``(F,)`` weight it gave each frame and ``(F,)``
        whether it has seen evidence yet.
        """
        cfg = self.config
        if self.background is not None:
            # The steady part of each direction's evidence (a fan, a TV) taken out first.
            loc = self.background.remove(loc, cfg.tracker_background_scale)
        if cfg.localize_from == "xcorr":
            # Sum over pairs of the correlation at t_p(theta), tempered: log of a product
            # of per-pair likelihoods exp(rho_p / T).
            log_evidence = loc * (self.geometry.n_pairs / cfg.tracker_temperature)
        else:
            log_evidence = np.log(np.maximum(scaled, 1e-6)) / cfg.tracker_temperature
        track_weight = np.where(has_set & fr.active, fr.weight, 0.0)
        loud_db = fr.level_db
        if self.direction is not None:
            # A quieter source that plays on through the talker's pauses (a TV): frames from a
            # direction never as loud as the loudest frames count less.
            factor, direction_db = self.direction.process(loc, fr.level_db, fr.active)
            track_weight *= factor
            if cfg.tracker_direction_feeds_loudness:
                # The loudness weight, too, reads a frame at its direction's loudest: a
                # talker's soft frames count as the talker does.
                loud_db = np.where(fr.active, direction_db, fr.level_db)
        if self.loudness is not None:
            track_weight *= self.loudness.process(loud_db)
        if cfg.tracker_reject_weight < 1.0 and self.post_filter.triangles.size:
            # The post-filter's closure test as a reliability test of this frame's raw
            # correlation peaks: when they do not close on a mic triangle, reflections
            # dominate the frame. (The full check with the grid test measured the same and
            # costs ten times more.)
            closure = self.post_filter.closure_residuals(xcorr_argmax).max(axis=1)
            raw_ok = closure <= cfg.closure_tolerance_samples
            track_weight *= np.where(raw_ok, 1.0, cfg.tracker_reject_weight)
        track_post, seen = self.tracker.run(log_evidence, track_weight)
        return track_post, track_weight, seen

    def _batch(
        self,
        fr: _Frames,
        delays: _Delays,
        decision: _Decision,
        selected: np.ndarray,
        az: _Azimuth,
        tracks: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    ) -> FrameBatch:
        """The steps' results as one :class:`FrameBatch` of F frames (``tracks``: the
        ``(F, K)`` slots: id, azimuth, confidence, state)."""
        track_id, track_az, track_conf, track_state = tracks
        return FrameBatch(
            frame_index=fr.frame_index,
            center_sample=fr.center_sample,
            center_time_s=fr.center_sample / self.config.sample_rate_hz,
            lags_samples=self.lags_samples,
            xcorr=delays.xcorr,
            likelihood=delays.likelihood,
            prior=delays.prior,
            posterior=delays.posterior,
            xcorr_argmax_samples=delays.xcorr_argmax,
            posterior_argmax_samples=delays.posterior_argmax,
            posterior_std_samples=delays.posterior_std,
            selected_delay_samples=selected,
            accepted=decision.accepted,
            reason=decision.reason,
            pair_rejected=decision.pair_rejected,
            closure_residual_samples=decision.closure_residual,
            grid_residual_samples=decision.grid_residual,
            active=fr.active,
            level_db=fr.level_db,
            azimuth_grid_deg=self.localizer.azimuth_grid_deg,
            localization_likelihood=az.likelihood,
            tracker_posterior=az.tracker_posterior,
            tracker_weight=az.tracker_weight,
            azimuth_deg=az.azimuth_deg,
            confidence=az.confidence,
            track_id=track_id,
            track_azimuth_deg=track_az,
            track_confidence=track_conf,
            track_state=track_state,
        )
