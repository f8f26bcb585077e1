"""Engine configuration: one frozen record, readable from the ``[engine]`` table of a TOML file."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Literal

from sslviz.errors import SslvizError

STAGES: tuple[str, ...] = ("xcorr", "bayes", "full")
MODES: tuple[str, ...] = ("paper", "best")


@dataclass(frozen=True)
class EngineConfig:
    """Every knob of the engine. Times are in samples at ``sample_rate_hz`` unless named ``_s``.

    ``EngineConfig.paper()`` is the method exactly as the paper gives it;
    ``EngineConfig.best()`` (the default) adds the steps shown in the README's ablation table.
    """

    # Framing (paper section 3).
    sample_rate_hz: int = 16000
    frame_samples: int = 512
    hop_samples: int = 256
    subwindow_samples: int = 256
    n_subwindows: int = 4
    # Geometry.
    speed_of_sound_m_s: float = 343.0
    lag_margin_samples: int = 2
    lag_step_samples: float = 1.0
    # Measurement likelihood (eq. 5).
    weighting: Literal["none", "phat"] = "none"
    # PHAT exponent: the cross-spectrum is divided by |cross|^beta (1: full whitening).
    phat_beta: float = 1.0
    band_hz: tuple[float, float] | None = None
    subwindow_combine: Literal["product", "average"] = "product"
    # Onset weighting: bin weight 1 - alpha * recent power / power (0: off); recent power decays
    # by onset_decay per frame.
    onset_alpha: float = 0.0
    onset_decay: float = 0.7
    likelihood: Literal["clip", "exp"] = "clip"
    likelihood_temperature: float = 1.0
    likelihood_floor: float = 1e-3
    # Bayes filter (eq. 3, 4, 6).
    use_bayes: bool = True
    motion_sigma_samples: float = 1.0
    # Post-filter (the paper's "6 regions").
    use_post_filter: bool = True
    closure_tolerance_samples: float = 1.5
    grid_tolerance_samples: float = 1.5
    # Localization (eq. 7).
    azimuth_step_deg: float = 1.0
    source_distance_m: float | None = 1.0
    # "argmax": eq. 7 on the selected delays; "posterior": mean over pairs of each pair's
    # posterior read at t_ij(theta); "xcorr": the same with this frame's correlation (SRP).
    localize_from: Literal["argmax", "posterior", "xcorr"] = "argmax"
    # Azimuth tracker (not in the paper): a Bayes filter over (speed, azimuth) on L(theta).
    tracker: bool = False
    tracker_temperature: float = 0.5  # log evidence = n_pairs * L(theta) / T for "xcorr"
    tracker_sigma_deg: float = 0.5  # azimuth random walk per frame, deg
    tracker_max_speed_dps: float = 60.0  # constant-speed hypotheses -max..max, deg/s
    tracker_speed_step_dps: float = 10.0
    tracker_switch_prob: float = 0.002  # chance per frame that the speed changes
    tracker_drift_prob: float = 0.0  # chance per frame of a move to a neighbouring speed state
    tracker_drift_away: float = 1.0  # ... times this when away from standstill (< 1: pull to 0)
    tracker_floor: float = 1e-4  # probability mass every state keeps, in total
    # Evidence weight of a frame whose raw correlation peaks fail the closure test (1: no effect).
    tracker_reject_weight: float = 1.0
    tracker_predict_every: int = 1  # motion-model time step, frames (prediction is the costly part)
    # Activity gate: frames quieter than the tracked noise floor by less than this give no estimate.
    activity_gate_db: float | None = None
    # The noise floor is the lowest frame level over this much past audio (minimum statistics).
    noise_window_s: float = 1.5
    # Evidence weight of a frame ramps from 0 at floor + gate to 1 at floor + gate + ramp (0: hard).
    activity_ramp_db: float = 0.0
    mode: str = field(default="paper", compare=False)

    @classmethod
    def paper(cls, **overrides: Any) -> EngineConfig:
        return dataclasses.replace(cls(), mode="paper", **overrides)

    @classmethod
    def best(cls, **overrides: Any) -> EngineConfig:
        """The default: the paper's stages (still run and logged) plus, measured in
        ``benchmarks/bench_accuracy.py``: sub-window cross-spectra averaged (Welch), half-lag
        states, a 300-4000 Hz band, onset weighting (direct-path emphasis), a tempered per-pair
        likelihood, a sliding-minimum noise floor with a soft evidence weight, and the azimuth
        tracker (:mod:`sslviz.engine.tracker`) on L(theta) read from each frame's correlations,
        which gives the reported azimuth; frames whose raw correlation peaks fail the post-filter's
        closure test count a fifth. No PHAT: with the tracker integrating over time, whitening
        cost accuracy at 3 m (see the variants in the benchmark).
        """
        base = cls(
            lag_step_samples=0.5,
            onset_alpha=0.7,
            subwindow_combine="average",
            band_hz=(300.0, 4000.0),
            likelihood="exp",
            likelihood_temperature=0.1,
            localize_from="xcorr",
            tracker=True,
            tracker_temperature=1.0,
            tracker_speed_step_dps=20.0,
            tracker_predict_every=16,
            tracker_drift_prob=0.05,
            tracker_drift_away=0.8,
            tracker_reject_weight=0.2,
            activity_gate_db=0.0,
            activity_ramp_db=12.0,
            source_distance_m=None,
            mode="best",
        )
        return dataclasses.replace(base, **overrides)

    @classmethod
    def for_mode(cls, mode: str, **overrides: Any) -> EngineConfig:
        if mode not in MODES:
            raise SslvizError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}")
        return cls.paper(**overrides) if mode == "paper" else cls.best(**overrides)

    def with_stages(self, stages: str) -> EngineConfig:
        """A copy with stages switched on up to ``stages``.

        ``xcorr``: raw cross-correlation only; ``bayes``: + Bayes filter; ``full``: + post-filter.
        """
        if stages not in STAGES:
            raise SslvizError(f"unknown stages {stages!r}; choose one of {', '.join(STAGES)}")
        return dataclasses.replace(
            self, use_bayes=stages != "xcorr", use_post_filter=stages == "full"
        )

    @property
    def stages(self) -> str:
        if not self.use_bayes:
            return "xcorr" if not self.use_post_filter else "xcorr+post"
        return "full" if self.use_post_filter else "bayes"

    @property
    def subwindow_offsets_samples(self) -> tuple[int, ...]:
        """Start of each sub-window within a frame, spread evenly from 0 to frame - subwindow."""
        span = self.frame_samples - self.subwindow_samples
        k = self.n_subwindows
        if k == 1:
            return (span // 2,)
        return tuple(round(i * span / (k - 1)) for i in range(k))

    def validate(self) -> EngineConfig:
        problems = []
        if self.sample_rate_hz <= 0:
            problems.append("sample_rate_hz must be positive")
        if not 0 < self.hop_samples <= self.frame_samples:
            problems.append("hop_samples must be in 1..frame_samples")
        if not 0 < self.subwindow_samples <= self.frame_samples:
            problems.append("subwindow_samples must be in 1..frame_samples")
        if not 1 <= self.n_subwindows <= 16:
            problems.append("n_subwindows must be in 1..16")
        if self.speed_of_sound_m_s <= 0:
            problems.append("speed_of_sound_m_s must be positive")
        if not 0 < self.lag_step_samples <= 1 or (1 / self.lag_step_samples) % 1:
            problems.append("lag_step_samples must be 1/n for a whole n")
        if self.motion_sigma_samples <= 0:
            problems.append("motion_sigma_samples must be positive")
        if self.likelihood_temperature <= 0:
            problems.append("likelihood_temperature must be positive")
        if not 0 < self.phat_beta <= 1:
            problems.append("phat_beta must be in (0, 1]")
        if self.tracker_temperature <= 0 or self.tracker_sigma_deg <= 0:
            problems.append("tracker_temperature and tracker_sigma_deg must be positive")
        if self.tracker_max_speed_dps < 0 or self.tracker_speed_step_dps < 0:
            problems.append("tracker speeds must be >= 0")
        if not 0 <= self.tracker_switch_prob < 0.5 or not 0 <= self.tracker_floor < 1:
            problems.append("tracker_switch_prob must be in [0, 0.5), tracker_floor in [0, 1)")
        if not 0 <= self.onset_alpha <= 1 or not 0 <= self.onset_decay < 1:
            problems.append("onset_alpha must be in [0, 1], onset_decay in [0, 1)")
        if not 0 <= self.tracker_drift_prob <= 0.5 or not 0 <= self.tracker_drift_away <= 1:
            problems.append("tracker_drift_prob must be in [0, 0.5], tracker_drift_away in [0, 1]")
        if not 0 <= self.tracker_reject_weight <= 1:
            problems.append("tracker_reject_weight must be in [0, 1]")
        if not 1 <= self.tracker_predict_every <= 16:
            problems.append("tracker_predict_every must be in 1..16")
        if self.noise_window_s <= 0:
            problems.append("noise_window_s must be positive")
        if self.activity_ramp_db < 0:
            problems.append("activity_ramp_db must be >= 0")
        if self.azimuth_step_deg <= 0 or 360 % self.azimuth_step_deg:
            problems.append("azimuth_step_deg must divide 360")
        if self.source_distance_m is not None and self.source_distance_m <= 0:
            problems.append("source_distance_m must be positive (or absent for far field)")
        if self.band_hz is not None and not 0 <= self.band_hz[0] < self.band_hz[1]:
            problems.append("band_hz must be [low, high] with low < high")
        if problems:
            raise SslvizError("engine config: " + "; ".join(problems))
        return self

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, table: dict[str, Any], base: EngineConfig | None = None) -> EngineConfig:
        """Overlay ``table`` (an ``[engine]`` TOML table) on ``base``; unknown keys are errors."""
        base = base or cls.best()
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(table) - names)
        if unknown:
            raise SslvizError(f"engine config: unknown key(s) {', '.join(unknown)}")
        values = dict(table)
        if "band_hz" in values and values["band_hz"] is not None:
            band = values["band_hz"]
            if (
                not isinstance(band, list | tuple)
                or len(band) != 2
                or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in band)
            ):
                raise SslvizError("engine config: band_hz must be [low, high] in Hz")
            values["band_hz"] = (float(band[0]), float(band[1]))
        for f in dataclasses.fields(cls):
            if f.name not in values or values[f.name] is None:
                continue
            default = getattr(base, f.name)
            value = values[f.name]
            if isinstance(default, bool) and not isinstance(value, bool):
                raise SslvizError(f"engine config: {f.name} must be true or false")
            if isinstance(default, int | float) and not isinstance(default, bool):
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise SslvizError(f"engine config: {f.name} must be a number")
                values[f.name] = type(default)(value) if isinstance(default, float) else value
            if isinstance(default, str) and not isinstance(value, str):
                raise SslvizError(f"engine config: {f.name} must be a string")
        config = dataclasses.replace(base, **values).validate()
        choices = {
            "weighting": ("none", "phat"),
            "subwindow_combine": ("product", "average"),
            "likelihood": ("clip", "exp"),
            "localize_from": ("argmax", "posterior", "xcorr"),
        }
        for name, allowed in choices.items():
            if getattr(config, name) not in allowed:
                raise SslvizError(f"engine config: {name} must be one of {', '.join(allowed)}")
        return config
