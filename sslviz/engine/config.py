"""Engine configuration: one frozen record, readable from the ``[engine]`` table of a TOML file."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Literal

from sslviz.engine.rules import Rule, check_field, did_you_mean, is_finite, is_int, is_whole, show
from sslviz.errors import SslvizError

STAGES: tuple[str, ...] = ("xcorr", "bayes", "full")
MODES: tuple[str, ...] = ("paper", "best")
SNR_WEIGHTINGS: tuple[str, ...] = ("off", "wiener", "mask")
COHERENCE_MODELS: tuple[str, ...] = ("msc", "cdr")
MAX_SOURCES = 4  # track slots the multi-source tracker can fill (--sources 1..4)

_P = Rule("float", low=0.0, high=1.0)  # a probability or weight in [0, 1]


def _positive(unit: str = "", none: str = "") -> Rule:
    return Rule("float", unit, 0.0, open_low=True, none=none)


# Every field's type, range and unit, in field order (EngineConfig.validate reads them).
RULES: dict[str, Rule] = {
    "sample_rate_hz": Rule("int", "Hz", 8000, 384000),
    "frame_samples": Rule("int", "samples", 1),
    "hop_samples": Rule("int", "samples", 1, "frame_samples"),
    "subwindow_samples": Rule("int", "samples", 1, "frame_samples"),
    "n_subwindows": Rule("int", "", 1, 16),
    "speed_of_sound_m_s": _positive("m/s"),
    "lag_margin_samples": Rule("int", "samples", 0),
    "lag_step_samples": Rule("float", "samples", 0.0, 1.0, open_low=True),
    "weighting": Rule("choice", choices=("none", "phat")),
    "phat_beta": Rule("float", "", 0.0, 1.0, open_low=True),
    "band_hz": Rule("band", "Hz", high="sample_rate_hz", none="no band limit"),
    "subwindow_combine": Rule("choice", choices=("product", "average")),
    "onset_alpha": _P,
    "onset_decay": Rule("float", "", 0.0, 1.0, open_high=True),
    "snr_weighting": Rule("choice", choices=SNR_WEIGHTINGS),
    "snr_mask_db": Rule("float", "dB"),
    "snr_floor_db": Rule("float", "dB", 0.0),
    "snr_rescale": Rule("bool"),
    "snr_knee_db": Rule("float", "dB", -20.0, 40.0),
    "snr_noise_quantile": Rule("float", "", 0.0, 1.0, open_high=True),
    "snr_quantile_step_db": _positive("dB"),
    "coherence_weighting": Rule("bool"),
    "coherence_decay": Rule("float", "", 0.0, 1.0, open_high=True),
    "likelihood": Rule("choice", choices=("clip", "exp")),
    "likelihood_temperature": _positive(""),
    "likelihood_floor": Rule("float", "", 0.0, 1.0, open_low=True),
    "use_bayes": Rule("bool"),
    "motion_sigma_samples": _positive("samples"),
    "use_post_filter": Rule("bool"),
    "closure_tolerance_samples": Rule("float", "samples", 0.0),
    "grid_tolerance_samples": Rule("float", "samples", 0.0),
    "azimuth_step_deg": Rule("float", "deg", 0.0, 360.0, open_low=True),
    "source_distance_m": _positive("m", none="far field"),
    "localize_from": Rule("choice", choices=("argmax", "posterior", "xcorr")),
    "tracker": Rule("bool"),
    "tracker_temperature": _positive(""),
    "tracker_sigma_deg": _positive("deg"),
    "tracker_max_speed_dps": Rule("float", "deg/s", 0.0),
    "tracker_speed_step_dps": Rule("float", "deg/s", 0.0),
    "tracker_switch_prob": Rule("float", "", 0.0, 0.5, open_high=True),
    "tracker_drift_prob": Rule("float", "", 0.0, 0.5),
    "tracker_drift_away": _P,
    "tracker_floor": Rule("float", "", 0.0, 1.0, open_high=True),
    "tracker_reject_weight": _P,
    "tracker_predict_every": Rule("int", "frames", 1, 16),
    "activity_gate_db": Rule("float", "dB", none="no gate"),
    "noise_window_s": _positive("s"),
    "activity_ramp_db": Rule("float", "dB", 0.0),
    "max_sources": Rule("int", "sources", 1, MAX_SOURCES),
    "mode": Rule("choice", choices=MODES),
    "coherence_model": Rule("choice", choices=COHERENCE_MODELS),
    "localize_interpolation": Rule("choice", choices=("linear", "cubic")),
    "coherence_bins": Rule("int", "bins", 0, 16),
    "tracker_background_scale": _P,
    "tracker_background_s": _positive("s"),
    "tracker_background_sub_frames": Rule("int", "frames", 1, 64),
    "tracker_loudness_ramp_db": Rule("float", "dB", 0.0),
    "tracker_loudness_free_db": Rule("float", "dB", 0.0),
    "tracker_loudness_window_s": _positive("s"),
    "tracker_loudness_min_weight": _P,
    "tracker_loudness_max_weight": Rule("float", "", 1.0, 4.0),
    "pair_weight_power": Rule("float", "", 0.0, 4.0),
    "band_tilt": Rule("float", "", -2.0, 4.0),
    "coherence_onset": _P,
    "coherence_noise_scale": Rule("float", "", 0.0, 2.0),
    "tracker_direction_ramp_db": Rule("float", "dB", 0.0),
    "tracker_direction_free_db": Rule("float", "dB", 0.0),
    "tracker_direction_s": _positive("s"),
    "tracker_direction_width_deg": Rule("float", "deg", 0.0, 180.0),
    "tracker_direction_min_weight": _P,
    "tracker_direction_feeds_loudness": Rule("bool"),
}


# Fields that to_dict leaves out when they hold their default.
_LATER_FIELDS: tuple[str, ...] = (
    "max_sources",
    "snr_weighting",
    "snr_mask_db",
    "snr_floor_db",
    "snr_rescale",
    "snr_knee_db",
    "snr_noise_quantile",
    "snr_quantile_step_db",
    "coherence_weighting",
    "coherence_decay",
    "coherence_model",
    "localize_interpolation",
    "coherence_bins",
    "tracker_background_scale",
    "tracker_background_s",
    "tracker_background_sub_frames",
    "tracker_loudness_ramp_db",
    "tracker_loudness_free_db",
    "tracker_loudness_window_s",
    "tracker_loudness_min_weight",
    "tracker_loudness_max_weight",
    "pair_weight_power",
    "band_tilt",
    "coherence_onset",
    "coherence_noise_scale",
    "tracker_direction_ramp_db",
    "tracker_direction_free_db",
    "tracker_direction_s",
    "tracker_direction_width_deg",
    "tracker_direction_min_weight",
    "tracker_direction_feeds_loudness",
)


# best() with plain cross-correlation, as it was before its SNR- and coherence-weighted PHAT:
# ``EngineConfig.best(**PLAIN_CORRELATION)``. ``sslviz check`` reads delays so, and the accuracy
# benchmark measures the earlier variants against it. (Also as it was before the coherent-to-
# diffuse coherence, the 6 kHz band and the cubic reading of L(theta) at 1.5 m.)
PLAIN_CORRELATION: dict[str, Any] = {
    "weighting": "none",
    "snr_weighting": "off",
    "snr_rescale": True,
    "snr_noise_quantile": 0.0,
    "coherence_weighting": False,
    "coherence_model": "msc",
    "band_hz": (300.0, 4000.0),
    "localize_interpolation": "linear",
    "source_distance_m": None,
}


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
    # SNR weighting (:mod:`sslviz.engine.correlation.snr`; best mode: "wiener", the median floor,
    # no rescale): each bin weighted by S / (S + N) ("wiener") or by S / N > snr_mask_db ("mask")
    # against its noise floor N (minimum statistics over noise_window_s, or a running quantile).
    # snr_rescale: PHAT's pure-delay peak is scaled back to 1 after it (false: the peak is the
    # mean weight, so noisy frames correlate less).
    snr_weighting: Literal["off", "wiener", "mask"] = "off"
    snr_mask_db: float = 3.0
    snr_floor_db: float = 0.0  # the floor raised by this much first (over-subtraction)
    snr_rescale: bool = True
    # Wiener weights S / (S + knee N), knee = 10^(snr_knee_db / 10): 0 dB is S / (S + N); higher,
    # the weight keeps growing with the SNR up to the knee (towards the ML weighting's ~SNR).
    snr_knee_db: float = 0.0
    # The noise floor N: 0 is minimum statistics; q in (0, 1) a running q-quantile of each bin's
    # smoothed level (moving by snr_quantile_step_db a frame), where a TV or babble counts as noise.
    snr_noise_quantile: float = 0.0
    snr_quantile_step_db: float = 1.0
    # Coherence weighting (PHAT only; :mod:`sslviz.engine.correlation.coherence`): each bin of
    # each pair weighted by its magnitude-squared coherence, from spectra averaged over frames
    # (decay coherence_decay a frame): a diffuse field (babble far away, reverberation) weighs
    # little, a point source fully. The correlation's peak becomes the mean weight.
    coherence_weighting: bool = False
    coherence_decay: float = 0.65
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
    # Track slots: 1 is the single-source method; 2..4 add the multi-source tracker
    # (sslviz.engine.multi), whose tracks fill the result's track_* fields.
    max_sources: int = 1
    mode: str = field(default="paper", compare=False)
    # Fields added after mode (appended, so earlier field order stays as it was).
    # Coherence weight: "msc" the magnitude-squared coherence; "cdr" the squared share of the
    # bin's power that is coherent rather than diffuse, against the diffuse-field coherence of
    # the pair's spacing (:func:`sslviz.engine.correlation.coherence.coherent_share`): small
    # pairs, across which a diffuse field is coherent at low frequencies, then weigh it little.
    coherence_model: Literal["msc", "cdr"] = "msc"
    # How L(theta) reads a pair's correlation (or posterior) between its lag states at
    # t_p(theta): "linear", or "cubic" (Lagrange through four states: a small pair's delays
    # span few states, and a linear reading bends the azimuth towards the states).
    localize_interpolation: Literal["linear", "cubic"] = "linear"
    # The coherence weights from cross- and auto-spectra summed over this many bins either side
    # (0: each bin alone): a reflection's cross terms turn fast across bins and cancel there.
    coherence_bins: int = 0
    # Spatial background (:mod:`sslviz.engine.background`): the tracker reads L(theta) minus this
    # times each azimuth's floor, the minimum over tracker_background_s of its means over
    # sub-blocks of tracker_background_sub_frames frames (0: off). A source that is there all
    # the time (a fan, a TV) keeps its direction's floor up; a talker's falls in every pause.
    tracker_background_scale: float = 0.0
    tracker_background_s: float = 1.5
    tracker_background_sub_frames: int = 8
    # Loudness weight (:class:`sslviz.engine.activity.LoudnessWeight`): a frame's tracker weight
    # times 1 within tracker_loudness_free_db of the loudest frame of the last
    # tracker_loudness_window_s, changing by 1 per tracker_loudness_ramp_db, clipped to [min, max]
    # weight (ramp 0: off). The tracker follows the dominant source.
    tracker_loudness_ramp_db: float = 0.0
    tracker_loudness_free_db: float = 6.0
    tracker_loudness_window_s: float = 3.0
    tracker_loudness_min_weight: float = 0.0
    tracker_loudness_max_weight: float = 1.0  # > 1: frames near the peak count more than 1
    # L(theta) from correlations or posteriors: pair p weighted by its spacing ** this (0: the
    # pairs' mean). A pair's delay changes with azimuth in proportion to its spacing, so a long
    # pair tells the azimuth better (2: its Fisher information for a given delay error).
    pair_weight_power: float = 0.0
    # Each in-band bin of the correlation weighted by its frequency ** this (mean 1 over the
    # band; 0: flat). A delay error shows as a phase error growing with frequency.
    band_tilt: float = 0.0
    # Coherence weights at onsets (:mod:`sslviz.engine.correlation.coherence`): a bin's weight
    # raised towards 1 by this times the share of its power that is new this frame (0: off).
    # The averaged spectra the coherence is read from lag an onset by a few frames and then
    # describe the noise before it, while new power is direct sound (the precedence effect).
    coherence_onset: float = 0.0
    # The coherence read from auto-spectra less this times the SNR weighting's noise floor (0:
    # off): steady noise that is incoherent across mics (sensor noise) adds to the auto-spectra
    # only, so the coherence of what is left is the talker's against its reverberation; the SNR
    # weights already count the noise.
    coherence_noise_scale: float = 0.0
    # Loudness by direction (:class:`sslviz.engine.interferer.DirectionLoudness`): a frame's
    # tracker weight times 1 within tracker_direction_free_db of the loudness weight's peak,
    # changing by 1 per ramp_db, clipped to [min_weight, 1], read at the loudest level among
    # the frame and the frames of the last tracker_direction_s whose L(theta) peaked within
    # width_deg of its own (ramp 0: off). A TV's direction is never as loud as the talker's.
    # Off in both modes: on tune it lifted fan/TV 84.7 -> 89.6 %, on held-out 90.1 -> 90.1 %
    # with movers 97.5 -> 96.7 % and 4-6 % more engine time (benchmarks/notes/accuracy-tv.md).
    tracker_direction_ramp_db: float = 0.0
    tracker_direction_free_db: float = 3.0
    tracker_direction_s: float = 3.0
    tracker_direction_width_deg: float = 10.0
    tracker_direction_min_weight: float = 0.0
    # ... and the loudness weight reads each frame at that direction level (false: its own).
    tracker_direction_feeds_loudness: bool = False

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
        closure test count less; and PHAT weighting (a reflection wins less often) with each
        bin weighted by its SNR against a running median of its level (a TV or babble counts as
        noise) and by the pair's coherence there (a diffuse field counts little), the peak left
        at the mean weight so that noisy frames count less; the coherence taken as the share
        of a bin's power that is coherent rather than diffuse against the pair's diffuse-field
        coherence (small pairs), the band up to 6 kHz (sharper peaks: an early reflection bends
        the estimate less), and L(theta) read between lag states by cubic interpolation for a
        source 1.5 m away (the middle of where talkers stand). The tracker follows the dominant
        source: a frame's evidence counts up to twice within 3 dB of the loudest frame of the last
        3 s, once 12 dB below it, not at all 21 dB below (a TV in the talker's pauses is quieter
        than the talker); half the steady part of each direction's L(theta) (a fan, a TV) is
        taken out first (:mod:`sslviz.engine.background`); frames whose raw peaks fail the
        closure test count half. L(theta) weights each pair by its spacing squared (a long
        pair's delay turns faster with azimuth; on arrays whose pairs differ, the ReSpeaker's
        diagonals count twice its sides). The coherence is read from auto-spectra less a quarter
        of the SNR weighting's noise floor (steady sensor noise is incoherent and only adds to
        them, so at an utterance's start, where the averages still hold the noise before it, the
        talker's bins count less than they should).
        """
        base = cls(
            lag_step_samples=0.5,
            onset_alpha=0.7,
            subwindow_combine="average",
            likelihood="exp",
            likelihood_temperature=0.1,
            localize_from="xcorr",
            tracker=True,
            tracker_temperature=1.0,
            tracker_speed_step_dps=20.0,
            tracker_predict_every=16,
            tracker_drift_prob=0.05,
            tracker_drift_away=0.8,
            tracker_reject_weight=0.5,
            weighting="phat",
            snr_weighting="wiener",
            snr_rescale=False,
            snr_noise_quantile=0.5,
            coherence_weighting=True,
            activity_gate_db=0.0,
            activity_ramp_db=12.0,
            tracker_loudness_ramp_db=9.0,
            tracker_loudness_free_db=12.0,
            tracker_loudness_max_weight=2.0,
            tracker_background_scale=0.5,
            mode="best",
            coherence_model="cdr",
            band_hz=(300.0, 6000.0),
            localize_interpolation="cubic",
            source_distance_m=1.5,
            pair_weight_power=2.0,
            coherence_noise_scale=0.25,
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
        """``self`` if every field holds a value of its type in its range (:data:`RULES`);
        else SslvizError ``engine config: NAME = VALUE must be ...`` (all problems, one line).

        Whole-number fields refuse floats, even ``256.0``: TOML tells ``256`` from ``256.0``,
        and a float there is a sign of a mistaken field more often than of a whole value.
        """
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        problems = [
            problem
            for name, rule in RULES.items()
            if (problem := check_field(name, values[name], rule, values)) is not None
        ]
        bad = {p.split(" ", 1)[0] for p in problems}
        step = self.azimuth_step_deg
        if "azimuth_step_deg" not in bad and not is_whole(360.0 / step):
            problems.append(
                f"azimuth_step_deg = {show(step)} must divide 360 deg into whole steps "
                "(e.g. 0.1, 0.5, 1, 2, 5)"
            )
        lag_step = self.lag_step_samples
        if "lag_step_samples" not in bad and not is_whole(1.0 / lag_step):
            problems.append(
                f"lag_step_samples = {show(lag_step)} must be 1/n samples for a whole n "
                "(1, 0.5, 0.25, ...)"
            )
        if self.coherence_weighting is True and self.weighting != "phat":
            problems.append('coherence_weighting = true needs weighting = "phat"')
        if problems:
            raise SslvizError("engine config: " + "; ".join(problems))
        return self

    def to_dict(self) -> dict[str, Any]:
        """Every field, except those added later (``max_sources``, the ``snr_*`` and
        ``coherence_*`` fields) that hold their default, when their mode's config holds it too:
        a run that does not use them writes its config (sidecar, the .rrd's config text) as
        before they existed, and it reads back the same over its mode (a best-mode config with
        the SNR weighting off writes ``snr_weighting = "off"``, since best's is on)."""
        values = dataclasses.asdict(self)
        defaults = {f.name: f.default for f in dataclasses.fields(self)}
        own = dataclasses.asdict(EngineConfig.best()) if self.mode == "best" else defaults
        for name in _LATER_FIELDS:
            if values[name] == defaults[name] == own[name]:
                del values[name]
        return values

    @classmethod
    def from_dict(cls, table: dict[str, Any], base: EngineConfig | None = None) -> EngineConfig:
        """Overlay ``table`` (an ``[engine]`` TOML table) on ``base`` (default ``best()``).

        A ``mode`` key starts over from that mode's config (``base`` is set aside), and the
        table's other keys overlay it. Unknown keys are errors (with a "did you mean");
        values are checked by :meth:`validate`. None values keep the base's; ``false`` in a
        field that may be None (``band_hz``, ``source_distance_m``, ``activity_gate_db``) sets
        it to None, since TOML has no null. A table holding every field but the later ones (a
        written config) reads its missing later fields as their defaults, as they were written.
        """
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(table) - set(names))
        if unknown:
            hints = ", ".join(f"{key}{did_you_mean(key, names)}" for key in unknown)
            raise SslvizError(f"engine config: unknown key(s) {hints}")
        mode = table.get("mode")
        if mode is not None:
            problem = check_field("mode", mode, RULES["mode"], {})
            if problem:
                raise SslvizError(f"engine config: {problem}")
            base = cls.for_mode(mode)
        base = base or cls.best()
        values: dict[str, Any] = {}
        if set(names) - set(_LATER_FIELDS) <= set(table):
            # A whole written config (to_dict): a later field it lacks was at its default
            # when written (a best-mode file from before best weighted by SNR has no snr_*
            # fields, and meant them off), not at the base's value.
            defaults = {f.name: f.default for f in dataclasses.fields(cls)}
            values.update({name: defaults[name] for name in _LATER_FIELDS if name not in table})
        for name in names:
            value = table.get(name)
            if value is None:
                continue
            if value is False and RULES[name].none:  # TOML's "off" for an optional field
                values[name] = None
                continue
            kind = RULES[name].kind
            # TOML's 1 in a float field is 1.0; a list band is a tuple, as the defaults hold it.
            if kind == "float" and is_int(value):
                value = float(value)
            elif kind == "band" and isinstance(value, list) and all(is_finite(v) for v in value):
                value = tuple(float(v) for v in value)
            values[name] = value
        return dataclasses.replace(base, **values).validate()
