"""The localization engine: blocks of audio in, one result record per frame out. Pure numpy."""

from __future__ import annotations

import warnings

import numpy as np

from sslviz.engine.activity import ActivityGate, frame_level_db
from sslviz.engine.bayes import DelayBayesFilter
from sslviz.engine.config import EngineConfig
from sslviz.engine.consistency import ConsistencyFilter
from sslviz.engine.correlation import SubwindowCorrelator, lag_states, likelihood_from_correlation
from sslviz.engine.framing import Framer
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.localization import GridLocalizer
from sslviz.engine.result import ACCEPTED, HELD_INACTIVE, NOT_CHECKED, FrameBatch
from sslviz.engine.tracker import AzimuthTracker

# Frames per chunk: enough of them that numpy's per-call overhead is spread thin, few enough
# that a chunk's (frames, pairs, sub-windows, lags) arrays stay small (fresh large arrays cost
# page faults). Measured best near 128 frames for best mode's 3 x 49 states and 64 for paper
# mode's 3 x 4 x 25; this budget gives 136 and 66.
CHUNK_STATES = 20000
MIN_CHUNK_FRAMES, MAX_CHUNK_FRAMES = 32, 256


class CollinearArrayWarning(UserWarning):
    """All mics on one line: a source and its mirror image give the same delays."""


class Engine:
    """Streaming localizer for one array.

    ``process(block)`` takes ``(n_samples, n_mics)`` float audio at ``config.sample_rate_hz``
    (mic m in column m) and returns a :class:`FrameBatch` of the frames the block completed.
    Any split of a stream into blocks gives exactly the same frames.
    """

    def __init__(self, geometry: ArrayGeometry, config: EngineConfig | None = None) -> None:
        self.geometry = geometry
        self.config = config = (config or EngineConfig.best()).validate()
        if geometry.is_collinear():
            warnings.warn(
                f"array {geometry.name!r}: all mics are collinear, so front and back cannot be "
                "told apart (azimuths are mirrored across the array axis)",
                CollinearArrayWarning,
                stacklevel=2,
            )
        fs, c = config.sample_rate_hz, config.speed_of_sound_m_s
        max_lag = geometry.max_lag_samples(fs, c, config.lag_margin_samples)
        self.lags_samples = lag_states(max_lag, config.lag_step_samples)
        limit = geometry.max_delay_samples(fs, c) + config.lag_margin_samples
        self.valid = np.abs(self.lags_samples)[None, :] <= limit[:, None] + 1e-9  # (P, D)
        self.framer = Framer(config.frame_samples, config.hop_samples, geometry.n_mics)
        self.gate = ActivityGate(
            config.activity_gate_db,
            window_frames=round(config.noise_window_s * fs / config.hop_samples),
            ramp_db=config.activity_ramp_db,
        )
        self.correlator = SubwindowCorrelator(config, geometry.pairs, self.lags_samples)
        self.bayes = DelayBayesFilter(self.lags_samples, self.valid, config.motion_sigma_samples)
        self.post_filter = ConsistencyFilter(
            geometry, fs, c, config.closure_tolerance_samples, config.grid_tolerance_samples
        )
        self.localizer = GridLocalizer(
            geometry, fs, c, config.azimuth_step_deg, config.source_distance_m, self.lags_samples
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
        n_k = 1 if config.subwindow_combine == "average" else config.n_subwindows
        states = geometry.n_pairs * n_k * self.lags_samples.size
        self.chunk_frames = int(np.clip(CHUNK_STATES // states, MIN_CHUNK_FRAMES, MAX_CHUNK_FRAMES))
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
        self._held_delays = np.full(self.geometry.n_pairs, np.nan)
        self._held_posterior = np.zeros_like(self._uniform)

    @property
    def samples_seen(self) -> int:
        return self.framer.samples_seen

    def process(self, block: np.ndarray) -> FrameBatch:
        # Work in chunks of a few dozen frames: the temporaries stay in cache, and large fresh
        # allocations (page faults) cost more than the arithmetic here.
        step = self.chunk_frames * self.config.hop_samples
        batches = [self._process_chunk(block[k : k + step]) for k in range(0, len(block), step)]
        if not batches:
            batches = [self._process_chunk(block)]
        return FrameBatch.concatenate(batches)

    def _process_chunk(self, block: np.ndarray) -> FrameBatch:
        frames, first = self.framer.push(block)
        n_frames = frames.shape[0]
        cfg = self.config
        frame_index = np.arange(first, first + n_frames, dtype=np.int64)
        center = self.framer.center_sample(frame_index)
        level_db = frame_level_db(frames)
        active, weight, _ = self.gate.process(level_db)

        corr = self.correlator.correlate(frames)  # (F, P, K, D)
        xcorr = corr[:, :, 0] if corr.shape[2] == 1 else corr.mean(axis=2)
        lags = self.lags_samples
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

        check = self.post_filter.check(post_argmax)
        if cfg.use_post_filter:
            accepted, reason = check.accepted & active, check.reason.copy()
            pair_rejected = check.pair_rejected & active[:, None]
        else:
            accepted, reason = active.copy(), np.full(n_frames, NOT_CHECKED, dtype=object)
            pair_rejected = np.zeros_like(check.pair_rejected)
        reason[~active] = HELD_INACTIVE

        # Hold the last accepted set (the paper's rule), carried across calls.
        last = np.maximum.accumulate(np.where(accepted, np.arange(n_frames), -1))
        has_own = last >= 0
        src = np.maximum(last, 0)
        if accepted.all():  # the common case: nothing to hold
            selected, held_post = post_argmax, posterior
        else:
            selected = np.where(has_own[:, None], post_argmax[src], self._held_delays[None, :])
            held_post = np.where(has_own[:, None, None], posterior[src], self._held_posterior[None])
        if n_frames:
            self._held_delays = selected[-1].copy()
            self._held_posterior = held_post[-1].copy()

        has_set = ~np.isnan(selected[:, 0])
        if cfg.localize_from == "xcorr":
            # This frame's correlations, whatever the post-filter said: the tracker weighs them.
            loc = self.localizer.from_posteriors(xcorr)
            has_set = np.ones(n_frames, dtype=bool) if cfg.tracker else active
        elif cfg.localize_from == "posterior":
            loc = self.localizer.from_posteriors(held_post)
        else:
            loc = self.localizer.from_delays(np.nan_to_num(selected))
        if not has_set.all():
            loc[~has_set] = 0.0
        peak = loc.max(axis=1, keepdims=True)
        if cfg.tracker:
            if cfg.localize_from == "xcorr":
                # Sum over pairs of the correlation at t_p(theta), tempered: log of a product
                # of per-pair likelihoods exp(rho_p / T).
                log_evidence = loc * (self.geometry.n_pairs / cfg.tracker_temperature)
            else:
                ratio = loc / np.where(peak > 0, peak, 1.0)
                log_evidence = np.log(np.maximum(ratio, 1e-6)) / cfg.tracker_temperature
            track_weight = np.where(has_set & active, weight, 0.0)
            if cfg.tracker_reject_weight < 1.0 and self.post_filter.triangles.size:
                # The post-filter's closure test as a reliability test of this frame's raw
                # correlation peaks: when they do not close on a mic triangle, reflections
                # dominate the frame. (The full check with the grid test measured the same and
                # costs ten times more.)
                closure = self.post_filter.closure_residuals(xcorr_argmax).max(axis=1)
                raw_ok = closure <= cfg.closure_tolerance_samples
                track_weight *= np.where(raw_ok, 1.0, cfg.tracker_reject_weight)
            track_post, has_set = self.tracker.run(log_evidence, track_weight)
            azimuth, confidence = self.localizer.peak(track_post)
        else:
            track_post = np.zeros_like(loc)
            track_weight = np.zeros(n_frames)
            azimuth, confidence = self.localizer.peak(loc)
        azimuth = np.where(has_set, azimuth, np.nan)
        confidence = np.where(has_set & active, confidence, 0.0)
        loc = loc / np.where(peak > 0, peak, 1.0)
        if not cfg.use_post_filter:
            reason[active] = NOT_CHECKED
        reason[accepted & (reason == ACCEPTED)] = ACCEPTED

        return FrameBatch(
            frame_index=frame_index,
            center_sample=center,
            center_time_s=center / cfg.sample_rate_hz,
            lags_samples=lags,
            xcorr=xcorr,
            likelihood=likelihood,
            prior=prior,
            posterior=posterior,
            xcorr_argmax_samples=xcorr_argmax,
            posterior_argmax_samples=post_argmax,
            posterior_std_samples=post_std,
            selected_delay_samples=selected,
            accepted=accepted,
            reason=reason.astype(str),
            pair_rejected=pair_rejected,
            closure_residual_samples=check.closure_residual_samples,
            grid_residual_samples=check.grid_residual_samples,
            active=active,
            level_db=level_db,
            azimuth_grid_deg=self.localizer.azimuth_grid_deg,
            localization_likelihood=loc,
            tracker_posterior=track_post,
            tracker_weight=track_weight,
            azimuth_deg=azimuth,
            confidence=confidence,
        )
