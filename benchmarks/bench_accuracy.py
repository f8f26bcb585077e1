"""Accuracy benchmark on simulated rooms: sslviz stage by stage, and pyroomacoustics' own DOA.

Run: ``python benchmarks/bench_accuracy.py [--quick] [--split tune|held-out|both] [--jobs 2]
[--cache DIR] [--no-pra] [--rows main|all|snr] [--quick-held-out]`` (the last: full tune split,
held-out --quick subset). Both splits (111 rooms each, 452 s of audio each)
are simulated, cached and scored; every table cell reads ``tune / held-out``. Tuning looks at
the ``tune`` split only; the ``held-out`` split (seeds 500 000 up) is for reporting.

Rooms (listed in :mod:`scenarios`, simulated by :mod:`sslviz.simulate.scenarios`): shoeboxes
from 3.5 x 3 to 10 x 8 m; the array on the open floor, within 1 m of a wall or in a corner (>=
0.3 m from every wall), at a random yaw; the talker 0.1-0.6 m above the array plane (one room in
four within 0.8 m of a wall); RT60 0.2-0.8 s; SNR 5-20 dB; espeak-ng speech. Groups: the 20 cm
triangle at 1, 2 and 3 m (white noise); at 2 m in diffuse noise (4 point sources, 2 babble and 2
pink, plus sensor noise); at 2 m with one point source (a fan at 5-20 dB, or a TV playing speech
0-10 dB below the talker); the square-4mic-10cm and respeaker-usb-v2 presets at 2 m; moving
talkers (arcs at 20-60 deg/s, walks past with azimuth and distance changing together). The
image-source order covers 0.4 s of each RIR (at most inverse Sabine's); the measured RT60 (20 dB
decay, extrapolated) is printed per RT60 bin.
Rooms and estimates are cached on disk (``~/.cache/sslviz-bench`` or ``--cache``), keyed by
every parameter and a hash of the simulator, so re-runs for tuning only run the engine.

Score (:mod:`sslviz.analysis.evaluation`): the share of speech frames (clean-source activity,
not the engine's gate) whose estimate lies within +-15 deg of the truth; a frame with no
estimate is a miss. The 1/2/3 m columns are rooms of RT60 <= 0.6 s; RT60 above that has its own
column. For the moving talkers the lag is the time shift of the truth track that best fits the
estimates (positive: estimate late). Breakdowns: by the array's distance to the nearest wall
(triangle rooms at 1 and 2 m, RT60 <= 0.6 s), by RT60 bin (triangle, 1-3 m), by point-noise kind
and by kind of movement.
pyroomacoustics' SRP-PHAT and NormMUSIC get one 2048-sample (128 ms) Hann-windowed snapshot
centred on each sslviz frame centre (300..3500 Hz, 1 deg grid); to keep the first run short they
are evaluated on every ``--pra-stride``-th frame (6 by default), on the held-out split only
unless ``--pra-split`` says otherwise (it is never tuned; it is most of a cold run's time).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import multiprocessing
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

# This tree's sslviz first (not whichever checkout an editable install points at), then the
# shared scenarios next to this file.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from scenarios import DEFAULT_CACHE, RT60_BINS, SPLITS, rt60_bin, scenarios

from sslviz.analysis.evaluation import TOLERANCE_DEG, GroupScore
from sslviz.engine.config import PLAIN_CORRELATION, EngineConfig
from sslviz.engine.engine import Engine
from sslviz.engine.localization import wrap_deg
from sslviz.simulate.cache import save_npz
from sslviz.simulate.scenarios import Room, Scenario, cache_key, load

GROUPS = ("1m", "2m", "3m", "diffuse", "point", "4mic", "respeaker", "moving")
RT60_HEADLINE_S = 0.6
"""The 1/2/3 m columns (and the wall bins) are rooms up to this RT60."""
WALL_BINS_M = ((0.0, 0.7), (0.7, 1.5), (1.5, math.inf))
PRA_NFFT = 2048
PRA_BAND_HZ = (300.0, 3500.0)
PRA_METHODS = ("SRP", "NormMUSIC")

# Cumulative ablation: each row adds one step to the one above, from the paper to best().
# (label, overrides relative to EngineConfig.paper()).
ABLATION: tuple[tuple[str, dict[str, Any]], ...] = (
    ("+ averaged sub-windows (Welch)", {"subwindow_combine": "average"}),
    ("+ half-lag states", {"lag_step_samples": 0.5}),
    ("+ band 300-4000 Hz", {"band_hz": (300.0, 4000.0)}),
    ("+ tempered likelihood", {"likelihood": "exp", "likelihood_temperature": 0.1}),
    ("+ activity gate (noise floor)", {"activity_gate_db": 6.0}),
    (
        "+ posterior-fed L(theta), far field",
        {"localize_from": "posterior", "source_distance_m": None},
    ),
    (
        "+ azimuth tracker on L(theta) of the correlations",
        {
            "localize_from": "xcorr",
            "tracker": True,
            "tracker_temperature": 1.0,
            "tracker_speed_step_dps": 20.0,
            "tracker_predict_every": 16,
            "activity_gate_db": 0.0,
            "activity_ramp_db": 12.0,
        },
    ),
    ("+ onset weighting (direct-path emphasis)", {"onset_alpha": 0.7}),
    ("+ speed drift in the tracker", {"tracker_drift_prob": 0.05, "tracker_drift_away": 0.8}),
    ("+ frames failing the closure test count 1/5", {"tracker_reject_weight": 0.2}),
    (
        "+ PHAT weighted by SNR (median floor) and coherence",
        {
            "weighting": "phat",
            "snr_weighting": "wiener",
            "snr_rescale": False,
            "snr_noise_quantile": 0.5,
            "coherence_weighting": True,
        },
    ),
    (
        "+ coherent-to-diffuse coherence, band 300-6000 Hz, cubic L(theta) at 1.5 m",
        {
            "coherence_model": "cdr",
            "band_hz": (300.0, 6000.0),
            "localize_interpolation": "cubic",
            "source_distance_m": 1.5,
        },
    ),
    (
        "+ tracker weighted by loudness, steady background out, closure-failing 1/2",
        {
            "tracker_loudness_ramp_db": 9.0,
            "tracker_loudness_free_db": 12.0,
            "tracker_loudness_max_weight": 2.0,
            "tracker_background_scale": 0.5,
            "tracker_reject_weight": 0.5,
        },
    ),
    ("+ pairs weighted by spacing^2 in L(theta)", {"pair_weight_power": 2.0}),
    ("+ coherence less a quarter of the noise floor", {"coherence_noise_scale": 0.25}),
)

# best() before its tracker inputs of issue 12 (loudness weight, spatial background, closure-
# failing frames counting 1/2 instead of 1/5): TRACK_VARIANTS are overlaid on this.
TRACK_BEFORE: dict[str, Any] = {
    "tracker_loudness_ramp_db": 0.0,
    "tracker_loudness_free_db": 6.0,
    "tracker_loudness_max_weight": 1.0,
    "tracker_background_scale": 0.0,
    "tracker_reject_weight": 0.2,
}

# best() before its PHAT weighting (plain correlation, no SNR or coherence weights): the
# variants that were measured against it are overlaid on this.
PREVIOUS_BEST = PLAIN_CORRELATION

# Variants of best(): what was tried and not kept, or what one step is worth in the final system.
VARIANTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("best with plain correlation (best before PHAT)", PREVIOUS_BEST),
    ("best before PHAT, with PHAT", PREVIOUS_BEST | {"weighting": "phat"}),
    (
        "best before PHAT, with PHAT-beta 0.7",
        PREVIOUS_BEST | {"weighting": "phat", "phat_beta": 0.7},
    ),
    # PHAT weighted by each bin's SNR against its noise floor (sslviz.engine.correlation.snr),
    # the correlation's peak left at the mean weight; the floor by minimum statistics, or 6 dB
    # higher, or (best) a running median.
    (
        "best before PHAT, with SNR-weighted PHAT (minimum floor)",
        PREVIOUS_BEST | {"weighting": "phat", "snr_weighting": "wiener", "snr_rescale": False},
    ),
    (
        "best before PHAT, with SNR-weighted PHAT (minimum floor +6 dB)",
        PREVIOUS_BEST
        | {
            "weighting": "phat",
            "snr_weighting": "wiener",
            "snr_rescale": False,
            "snr_floor_db": 6.0,
        },
    ),
    (
        "best without coherence weighting (SNR-weighted PHAT, median floor)",
        {"coherence_weighting": False},
    ),
    (
        "best with PHAT weighted by coherence only",
        {"snr_weighting": "off", "snr_noise_quantile": 0.0},
    ),
    ("best, SNR floor by minimum statistics", {"snr_noise_quantile": 0.0}),
    ("best without onset weighting", {"onset_alpha": 0.0}),
    ("best, tracker without speed states", {"tracker_max_speed_dps": 0.0}),
    ("best, speed drift without the pull to 0", {"tracker_drift_away": 1.0}),
    ("best, tracker fed by the per-pair posteriors", {"localize_from": "posterior"}),
    ("best, hard activity gate (6 dB)", {"activity_gate_db": 6.0, "activity_ramp_db": 0.0}),
    ("best with quarter-lag states", {"lag_step_samples": 0.25}),
    ("best, tracker predicting every 8 frames", {"tracker_predict_every": 8}),
    ("best without the loudness weight", {"tracker_loudness_ramp_db": 0.0}),
    ("best without the spatial background", {"tracker_background_scale": 0.0}),
    ("best, closure-failing frames count 1/5", {"tracker_reject_weight": 0.2}),
    ("best before the tracker inputs of issue 12", TRACK_BEFORE),
)

# More SNR-weighted PHAT (issue 12), tried and not kept: the peak rescaled to 1, a hard mask,
# PHAT-beta. Run with --rows snr (best, the PHAT variants above and these).
SNR_VARIANTS_BEFORE: tuple[tuple[str, dict[str, Any]], ...] = (
    ("best with PHAT, Wiener SNR weights", {"weighting": "phat", "snr_weighting": "wiener"}),
    (
        "best with PHAT, SNR mask 3 dB",
        {"weighting": "phat", "snr_weighting": "mask", "snr_mask_db": 3.0},
    ),
    (
        "best with PHAT, Wiener SNR weights, peak not rescaled, floor +3 dB",
        {"weighting": "phat", "snr_weighting": "wiener", "snr_rescale": False, "snr_floor_db": 3.0},
    ),
    (
        "best with PHAT, SNR mask 0 dB, peak not rescaled, floor +3 dB",
        {
            "weighting": "phat",
            "snr_weighting": "mask",
            "snr_mask_db": 0.0,
            "snr_rescale": False,
            "snr_floor_db": 3.0,
        },
    ),
    (
        "best with PHAT-beta 0.7, Wiener SNR weights",
        {"weighting": "phat", "phat_beta": 0.7, "snr_weighting": "wiener"},
    ),
    (
        "best with PHAT-beta 0.7, Wiener SNR weights, peak not rescaled, floor +3 dB",
        {
            "weighting": "phat",
            "phat_beta": 0.7,
            "snr_weighting": "wiener",
            "snr_rescale": False,
            "snr_floor_db": 3.0,
        },
    ),
)


# The correlation side on small arrays and reflections (issue 12, branch acc3). Run with
# --rows acc3 (paper, best and these).
ACC3_BEFORE: dict[str, Any] = {
    "coherence_model": "msc",
    "band_hz": (300.0, 4000.0),
    "localize_interpolation": "linear",
    "source_distance_m": None,
}
"""best() as it was before acc3; its variants below are overlaid on this."""
ACC3_VARIANTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("best before acc3 (MSC coherence, 4 kHz band, linear far-field L(theta))", ACC3_BEFORE),
    (
        "best before acc3, coherence as coherent-to-diffuse share (CDR)",
        ACC3_BEFORE | {"coherence_model": "cdr"},
    ),
    (
        "best before acc3, L(theta) read by cubic interpolation",
        ACC3_BEFORE | {"localize_interpolation": "cubic"},
    ),
    (
        "best before acc3, CDR coherence and cubic L(theta)",
        ACC3_BEFORE | {"coherence_model": "cdr", "localize_interpolation": "cubic"},
    ),
    (
        "best before acc3, CDR and cubic, L(theta) for a source at 1.5 m",
        ACC3_BEFORE
        | {"coherence_model": "cdr", "localize_interpolation": "cubic", "source_distance_m": 1.5},
    ),
    (
        "best before acc3, CDR and cubic, band 300-6000 Hz",
        ACC3_BEFORE
        | {"coherence_model": "cdr", "localize_interpolation": "cubic", "band_hz": (300.0, 6000.0)},
    ),
    (
        "best before acc3, cubic L(theta), band 300-5000 Hz",
        ACC3_BEFORE | {"localize_interpolation": "cubic", "band_hz": (300.0, 5000.0)},
    ),
    (
        "best before acc3, cubic L(theta), band 300-6000 Hz",
        ACC3_BEFORE | {"localize_interpolation": "cubic", "band_hz": (300.0, 6000.0)},
    ),
    ("best with MSC coherence (no diffuse model)", {"coherence_model": "msc"}),
    ("best with band 300-7900 Hz", {"band_hz": (300.0, 7900.0)}),
    ("best, coherence over +-2 bins", {"coherence_bins": 2}),
)


ACC4_BEFORE: dict[str, Any] = {"pair_weight_power": 0.0}
"""best() as it was before acc4 (branch acc4's variants: ``--rows acc4``)."""
ACC4_VARIANTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("best before acc4 (pairs weighted equally in L(theta))", ACC4_BEFORE),
    ("best, pairs weighted by spacing^1 in L(theta)", {"pair_weight_power": 1.0}),
    ("best, pairs weighted by spacing^3 in L(theta)", {"pair_weight_power": 3.0}),
    ("best, bins weighted by f^1 (band tilt)", {"band_tilt": 1.0}),
    ("best, bins weighted by f^-0.5 (band tilt)", {"band_tilt": -0.5}),
    ("best, quarter-lag states", {"lag_step_samples": 0.25}),
    ("best, onset weighting 0.9", {"onset_alpha": 0.9}),
)


# acc5 (issue 12, the tune rooms that fail at 2 m, 3 m and moving): the coherence weights at
# utterance starts, where the averaged spectra still hold the noise before the onset. Each is
# overlaid on best() (``--rows acc5``; today's best() takes the quarter floor, the rows
# marked "before acc5" are main 9cb676f's best() with the named change).
ACC5_BEFORE: dict[str, Any] = {"coherence_noise_scale": 0.0}
"""best() as it was before acc5 (main 9cb676f)."""
ACC5_VARIANTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("best before acc5 (main 9cb676f: the coherence from the raw auto-spectra)", ACC5_BEFORE),
    (
        "best before acc5, coherence raised by new power x 0.5",
        ACC5_BEFORE | {"coherence_onset": 0.5},
    ),
    (
        "best before acc5, coherence raised by new power x 0.75",
        ACC5_BEFORE | {"coherence_onset": 0.75},
    ),
    ("best before acc5, coherence raised by new power x 1", ACC5_BEFORE | {"coherence_onset": 1.0}),
    ("best, coherence less half the noise floor", {"coherence_noise_scale": 0.5}),
    ("best, coherence less the noise floor", {"coherence_noise_scale": 1.0}),
    (
        "best, coherence raised by new power x 0.5, less half the noise floor",
        {"coherence_onset": 0.5, "coherence_noise_scale": 0.5},
    ),
    ("best, coherence raised by new power x 0.5", {"coherence_onset": 0.5}),
    (
        "best, coherence raised by new power x 1, less the noise floor",
        {"coherence_onset": 1.0, "coherence_noise_scale": 1.0},
    ),
)


SNR_VARIANTS = tuple(
    (label.replace("best with", "best before PHAT, with"), PREVIOUS_BEST | step)
    for label, step in SNR_VARIANTS_BEFORE
)


# The tracker against a steady interferer (issue 12: a TV, a fan): a spatial background of
# L(theta) taken out before the tracker, and frames weighted by loudness against the recent
# loudest; what was tried on the tune split on the way to best(). Each is overlaid on
# TRACK_BEFORE ("best" in these labels is best() before them). Run with --rows track.
TRACK_VARIANTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("best, spatial background 1.5 s, scale 1", {"tracker_background_scale": 1.0}),
    ("best, spatial background 1.5 s, scale 0.5", {"tracker_background_scale": 0.5}),
    (
        "best, spatial background 3 s, scale 1",
        {"tracker_background_scale": 1.0, "tracker_background_s": 3.0},
    ),
    ("best, loudness weight 6 + 12 dB", {"tracker_loudness_ramp_db": 12.0}),
    ("best, loudness weight 6 + 24 dB", {"tracker_loudness_ramp_db": 24.0}),
    (
        "best, loudness weight 3 + 12 dB",
        {"tracker_loudness_ramp_db": 12.0, "tracker_loudness_free_db": 3.0},
    ),
    ("best, activity ramp 24 dB", {"activity_ramp_db": 24.0}),
    (
        "best, loudness weight 6 + 12 dB, up to 1.5",
        {"tracker_loudness_ramp_db": 12.0, "tracker_loudness_max_weight": 1.5},
    ),
    (
        "best, loudness weight 12 + 12 dB, up to 2",
        {
            "tracker_loudness_ramp_db": 12.0,
            "tracker_loudness_free_db": 12.0,
            "tracker_loudness_max_weight": 2.0,
        },
    ),
    (
        "best, loudness weight 6 + 12 dB, 1.5 s",
        {"tracker_loudness_ramp_db": 12.0, "tracker_loudness_window_s": 1.5},
    ),
    ("best, tracker floor 1e-3", {"tracker_floor": 1e-3}),
    ("best, tracker floor 1e-2", {"tracker_floor": 1e-2}),
    ("best, closure-failing frames count 1/2", {"tracker_reject_weight": 0.5}),
    ("best, closure-failing frames count 0.35", {"tracker_reject_weight": 0.35}),
    (
        "best, loudness weight 6 + 12 dB, closure-failing 1/2",
        {"tracker_loudness_ramp_db": 12.0, "tracker_reject_weight": 0.5},
    ),
    (
        "best, loudness weight 6 + 12 dB up to 1.5, closure-failing 1/2",
        {
            "tracker_loudness_ramp_db": 12.0,
            "tracker_loudness_max_weight": 1.5,
            "tracker_reject_weight": 0.5,
        },
    ),
    (
        "best, loudness weight 12 + 12 dB up to 2, closure-failing 1/2",
        {
            "tracker_loudness_ramp_db": 12.0,
            "tracker_loudness_free_db": 12.0,
            "tracker_loudness_max_weight": 2.0,
            "tracker_reject_weight": 0.5,
        },
    ),
    (
        "best, loudness weight 6 + 12 dB, closure-failing 1/2, background 0.5",
        {
            "tracker_loudness_ramp_db": 12.0,
            "tracker_reject_weight": 0.5,
            "tracker_background_scale": 0.5,
        },
    ),
    (
        "best, loudness weight 6 + 18 dB, closure-failing 1/2",
        {"tracker_loudness_ramp_db": 18.0, "tracker_reject_weight": 0.5},
    ),
    (
        "best, loudness weight 12 + 12 dB up to 2, closure-failing 1/2, background 0.5",
        {
            "tracker_loudness_ramp_db": 12.0,
            "tracker_loudness_free_db": 12.0,
            "tracker_loudness_max_weight": 2.0,
            "tracker_reject_weight": 0.5,
            "tracker_background_scale": 0.5,
        },
    ),
    (
        "best, loudness weight 9 + 12 dB up to 1.75, closure-failing 1/2, background 0.5",
        {
            "tracker_loudness_ramp_db": 12.0,
            "tracker_loudness_free_db": 9.0,
            "tracker_loudness_max_weight": 1.75,
            "tracker_reject_weight": 0.5,
            "tracker_background_scale": 0.5,
        },
    ),
    (
        "best, loudness weight 6 + 12 dB, closure-failing 1/2, background 1",
        {
            "tracker_loudness_ramp_db": 12.0,
            "tracker_reject_weight": 0.5,
            "tracker_background_scale": 1.0,
        },
    ),
    (
        "best, loudness 12 + 12 dB up to 2 over 5 s, closure-failing 1/2, background 0.5",
        {
            "tracker_loudness_ramp_db": 12.0,
            "tracker_loudness_free_db": 12.0,
            "tracker_loudness_max_weight": 2.0,
            "tracker_reject_weight": 0.5,
            "tracker_background_scale": 0.5,
            "tracker_loudness_window_s": 5.0,
        },
    ),
    (
        "best, loudness 12 + 9 dB up to 2, closure-failing 1/2, background 0.5",
        {
            "tracker_loudness_ramp_db": 9.0,
            "tracker_loudness_free_db": 12.0,
            "tracker_loudness_max_weight": 2.0,
            "tracker_reject_weight": 0.5,
            "tracker_background_scale": 0.5,
        },
    ),
    (
        "best, loudness 9 + 9 dB up to 2, closure-failing 1/2, background 0.5",
        {
            "tracker_loudness_ramp_db": 9.0,
            "tracker_loudness_free_db": 9.0,
            "tracker_loudness_max_weight": 2.0,
            "tracker_reject_weight": 0.5,
            "tracker_background_scale": 0.5,
        },
    ),
    (
        "best, loudness 6 + 6 dB up to 2, closure-failing 1/2, background 0.5",
        {
            "tracker_loudness_ramp_db": 6.0,
            "tracker_loudness_free_db": 6.0,
            "tracker_loudness_max_weight": 2.0,
            "tracker_reject_weight": 0.5,
            "tracker_background_scale": 0.5,
        },
    ),
    (
        "best, loudness 12 + 12 dB 0.2 to 2, closure-failing 1/2, background 0.5",
        {
            "tracker_loudness_ramp_db": 12.0,
            "tracker_loudness_free_db": 12.0,
            "tracker_loudness_max_weight": 2.0,
            "tracker_reject_weight": 0.5,
            "tracker_background_scale": 0.5,
            "tracker_loudness_min_weight": 0.2,
        },
    ),
    (
        "best, loudness 12 + 12 dB up to 2, closure-failing 0.35, background 0.5",
        {
            "tracker_loudness_ramp_db": 12.0,
            "tracker_loudness_free_db": 12.0,
            "tracker_loudness_max_weight": 2.0,
            "tracker_reject_weight": 0.35,
            "tracker_background_scale": 0.5,
        },
    ),
    (
        "best, tracker temperature 0.5, closure-failing 1/2, background 0.5",
        {"tracker_temperature": 0.5, "tracker_reject_weight": 0.5, "tracker_background_scale": 0.5},
    ),
    (
        "best, loudness 12 + 9 dB up to 2, closure-failing 1/2",
        {
            "tracker_loudness_ramp_db": 9.0,
            "tracker_loudness_free_db": 12.0,
            "tracker_loudness_max_weight": 2.0,
            "tracker_reject_weight": 0.5,
        },
    ),
    (
        "best, tracker temperature 0.5, loudness 6 + 12 dB, closure-failing 1/2, background 0.5",
        {
            "tracker_temperature": 0.5,
            "tracker_loudness_ramp_db": 12.0,
            "tracker_reject_weight": 0.5,
            "tracker_background_scale": 0.5,
        },
    ),
    (
        "best, tracker temperature 0.5, loudness 6 + 18 dB, closure-failing 1/2, background 0.5",
        {
            "tracker_temperature": 0.5,
            "tracker_loudness_ramp_db": 18.0,
            "tracker_reject_weight": 0.5,
            "tracker_background_scale": 0.5,
        },
    ),
    (
        "best, tracker temperature 0.5, loudness 6 + 12 dB, closure-failing 1/5, background 0.5",
        {
            "tracker_temperature": 0.5,
            "tracker_loudness_ramp_db": 12.0,
            "tracker_background_scale": 0.5,
        },
    ),
)


def engine_rows(variants: bool = True) -> list[tuple[str, EngineConfig]]:
    """The sslviz rows of the table: paper stages, the cumulative ablation, best(), variants."""
    paper = EngineConfig.paper()
    rows = [
        ("raw cross-correlation (paper, xcorr)", paper.with_stages("xcorr")),
        ("+ Bayes filter (paper, bayes)", paper.with_stages("bayes")),
        ("+ post-filter (paper mode)", paper),
    ]
    overrides: dict[str, Any] = {}
    for label, step in ABLATION:
        overrides |= step
        rows.append((label, EngineConfig.paper(**overrides)))
    best = EngineConfig.best()
    if rows[-1][1] != best:
        diff = {
            f.name: getattr(best, f.name)
            for f in dataclasses.fields(best)
            if f.compare and getattr(best, f.name) != getattr(rows[-1][1], f.name)
        }
        raise AssertionError(f"the ablation does not end at best(); missing {diff}")
    rows.append(("**best (sslviz default)**", best))
    if variants:
        rows += [(label, EngineConfig.best(**step)) for label, step in VARIANTS]
    return rows


def track_rows() -> list[tuple[str, EngineConfig]]:
    """best() and the tracker variants (``--rows track``)."""
    best = [r for r in engine_rows(False) if r[0] == "**best (sslviz default)**"]
    before = [("best before the tracker inputs of issue 12", EngineConfig.best(**TRACK_BEFORE))]
    return (
        best
        + before
        + [(label, EngineConfig.best(**(TRACK_BEFORE | step))) for label, step in TRACK_VARIANTS]
    )


def snr_rows() -> list[tuple[str, EngineConfig]]:
    """best(), its PHAT variants and the SNR-weighted ones (``--rows snr``)."""
    rows = [r for r in engine_rows() if r[0] == "**best (sslviz default)**" or "PHAT" in r[0]]
    return rows + [(label, EngineConfig.best(**step)) for label, step in SNR_VARIANTS]


# ------------------------------------------------------------------------------ evaluation


@dataclass
class Estimates:
    """Per-frame estimates of one method on one room."""

    center_sample: np.ndarray  # (F,)
    azimuth_deg: np.ndarray  # (F,), NaN = no estimate
    seconds: float = 0.0  # CPU time spent (engine only / DOA only)


def frame_centers(n_samples: int, frame: int = 512, hop: int = 256) -> np.ndarray:
    return np.arange(0, (n_samples - frame) // hop + 1) * hop + frame // 2


def run_engine(config: EngineConfig, room: Room) -> Estimates:
    engine = Engine(room.geometry, config)
    t0 = time.process_time()
    batch = engine.process(room.audio)
    return Estimates(batch.center_sample, batch.azimuth_deg, time.process_time() - t0)


def _pra_key(scenario: Scenario, method: str, stride: int) -> str:
    payload = json.dumps(
        [cache_key(scenario), method, PRA_NFFT, PRA_BAND_HZ, stride, "hann-centred-v1"]
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:20]


def run_pra(method: str, room: Room, stride: int, cache_dir: Path | None) -> Estimates:
    """pyroomacoustics ``method`` on one 128-ms snapshot per (every ``stride``-th) frame centre."""
    path = None
    if cache_dir is not None:
        path = Path(cache_dir) / "pra" / f"{_pra_key(room.scenario, method, stride)}.npz"
        if path.exists():
            with np.load(path) as z:
                return Estimates(z["center"], z["azimuth"], float(z["seconds"]))
    import pyroomacoustics as pra
    from scipy.signal import get_window

    centers = frame_centers(room.audio.shape[0])[::stride]
    pos = room.geometry.positions_m - room.geometry.centroid_m
    doa = pra.doa.algorithms[method](
        pos[:, :2].T,
        16000,
        PRA_NFFT,
        c=343.0,
        num_src=1,
        azimuth=np.deg2rad(np.arange(360.0)),
    )
    half = PRA_NFFT // 2
    padded = np.pad(room.audio, ((half, half), (0, 0)))
    win = get_window("hann", PRA_NFFT)[:, None]
    out = np.empty(centers.size)
    t0 = time.process_time()
    for k, c in enumerate(centers):
        spec = np.fft.rfft(padded[c : c + PRA_NFFT] * win, axis=0)  # (bins, M); c is centre - half
        doa.locate_sources(spec.T[:, :, None], freq_range=list(PRA_BAND_HZ))
        out[k] = np.rad2deg(doa.azimuth_recon[0])
    seconds = time.process_time() - t0
    out = wrap_deg(out)
    if path is not None:
        save_npz(path, compressed=False, center=centers, azimuth=out, seconds=np.float64(seconds))
    return Estimates(centers, out, seconds)


@dataclass
class RoomResult:
    """One room scored by every method: ``scores[m]`` holds that method's one-room GroupScore."""

    scenario: Scenario
    split: str
    rt60_measured_s: float | None
    scores: list[GroupScore]


def _work(task: tuple[Scenario, str, list[Any], int, Path | None, tuple[str, ...]]) -> RoomResult:
    scenario, split, methods, stride, cache_dir, pra_splits = task
    room = load(scenario, cache_dir)
    scores = []
    for method in methods:
        if isinstance(method, str) and split not in pra_splits:
            scores.append(GroupScore())  # not run on this split: a "–" cell
            continue
        est = (
            run_pra(method, room, stride, cache_dir)
            if isinstance(method, str)
            else run_engine(method, room)
        )
        g = GroupScore()
        g.add(est.center_sample, est.azimuth_deg, room.truth_deg, room.speech, scenario.moving)
        g.seconds = est.seconds
        g.audio_s = room.audio.shape[0] / 16000
        scores.append(g)
    return RoomResult(scenario, split, room.rt60_measured_s, scores)


def evaluate(
    methods: Sequence[EngineConfig | str],
    rooms: Sequence[tuple[Scenario, str]],
    jobs: int = 2,
    pra_stride: int = 6,
    cache_dir: Path | None = DEFAULT_CACHE,
    pra_splits: tuple[str, ...] = tuple(SPLITS),
) -> list[RoomResult]:
    """Score each method (an EngineConfig, or a pyroomacoustics method name) on each
    ``(scenario, split)``; results in the order of ``rooms``. pyroomacoustics runs on the
    ``pra_splits`` only."""
    tasks = [(s, split, list(methods), pra_stride, cache_dir, pra_splits) for s, split in rooms]
    # Moving rooms (a hundred RIRs each) first, so that the two workers finish together.
    order = sorted(range(len(tasks)), key=lambda k: not tasks[k][0].moving)
    if jobs > 1:
        with multiprocessing.get_context("fork").Pool(jobs) as pool:
            done = pool.map(_work, [tasks[k] for k in order], chunksize=1)
    else:
        done = [_work(tasks[k]) for k in order]
    results: list[RoomResult | None] = [None] * len(tasks)
    for k, r in zip(order, done, strict=True):
        results[k] = r
    return [r for r in results if r is not None]


# --------------------------------------------------------------------------------- cells


def _is_static_triangle(s: Scenario) -> bool:
    return s.group in ("1m", "2m", "3m")


def main_cells(s: Scenario) -> list[str]:
    """The main table's columns a room counts in."""
    if _is_static_triangle(s):
        return [s.group] if s.rt60_s <= RT60_HEADLINE_S + 1e-9 else ["rt>0.6"]
    return [s.group]


def wall_label(distance_m: float) -> str:
    for lo, hi in WALL_BINS_M:
        if distance_m < hi:
            if lo == 0:
                return f"wall < {hi:g} m"
            return f"wall {lo:g}-{hi:g} m" if hi < math.inf else f"wall > {lo:g} m"
    raise AssertionError(distance_m)  # pragma: no cover


def breakdown_cells(s: Scenario) -> list[str]:
    """The breakdown table's columns a room counts in."""
    out = []
    if s.group in ("1m", "2m") and s.rt60_s <= RT60_HEADLINE_S + 1e-9:
        out.append(wall_label(s.wall_distance_m))
    if _is_static_triangle(s):
        out.append(f"RT60 {rt60_bin(s.rt60_s)}")
        if "corner" in s.tags:
            out.append("corner")
        if "talker-near-wall" in s.tags:
            out.append("talker near wall")
    for tag in ("fan", "tv", "arc", "walk-past"):
        if tag in s.tags:
            out.append(tag)
    return out


MAIN_COLUMNS = ("1m", "2m", "3m", "rt>0.6", *GROUPS[3:])
MAIN_HEAD = (
    "1 m",
    "2 m",
    "3 m",
    "1-3 m, RT60 > 0.6 s",
    "diffuse",
    "fan / TV",
    "4-mic square",
    "ReSpeaker 4-mic",
    "moving (lag)",
)
BREAKDOWN_COLUMNS = (
    *(wall_label(0.5 * (lo + min(hi, lo + 2))) for lo, hi in WALL_BINS_M),
    *(f"RT60 {rt60_bin(0.5 * (lo + hi))}" for lo, hi in RT60_BINS),
    "corner",
    "talker near wall",
    "fan",
    "tv",
    "arc",
    "walk-past",
)


def pool_cells(
    results: Sequence[RoomResult], n_methods: int, cells: Any
) -> dict[tuple[str, str], list[GroupScore]]:
    """(split, cell) -> per-method pooled GroupScore; ``cells(scenario)`` names a room's cells."""
    out: dict[tuple[str, str], list[GroupScore]] = {}
    for r in results:
        for cell in [*cells(r.scenario), "all"]:
            pooled = out.setdefault((r.split, cell), [GroupScore() for _ in range(n_methods)])
            for g, one in zip(pooled, r.scores, strict=True):
                g.errors += one.errors
                g.tracks += one.tracks
                g.seconds += one.seconds
                g.audio_s += one.audio_s
    return out


# --------------------------------------------------------------------------------- report


def _cell(g: GroupScore | None, moving: bool = False) -> str:
    if g is None or not g.all_errors().size:
        return "–"
    text = f"{100 * g.accuracy:.1f}"
    if moving:
        text += f" ({g.lag_ms():+.0f} ms)"
    return text


def table(
    labels: Sequence[str],
    pooled: dict[tuple[str, str], list[GroupScore]],
    splits: Sequence[str],
    columns: Sequence[str],
    head: Sequence[str],
    median: bool = True,
) -> str:
    """Markdown table: rows = methods, cells ``tune / held-out`` accuracy % (moving: with lag)."""
    cols = [*head, "median err"] if median else list(head)
    lines = ["| method | " + " | ".join(cols) + " |", "|---|" + "---:|" * len(cols)]
    for m, label in enumerate(labels):
        cells = []
        for c in columns:
            parts = [
                _cell(pooled.get((sp, c), [None] * len(labels))[m], c == "moving") for sp in splits
            ]
            cells.append(" / ".join(parts))
        if median:
            meds = [f"{pooled[(sp, 'all')][m].median_error_deg:.1f}°" for sp in splits]
            cells.append(" / ".join(meds))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def counts(
    pooled: dict[tuple[str, str], list[GroupScore]], splits: Sequence[str], columns: Sequence[str]
) -> str:
    parts = []
    for c in columns:
        n = [pooled[(sp, c)][0].all_errors().size if (sp, c) in pooled else 0 for sp in splits]
        rooms = [len(pooled[(sp, c)][0].errors) if (sp, c) in pooled else 0 for sp in splits]
        parts.append(f"{c}: {'/'.join(map(str, rooms))} rooms, {'/'.join(map(str, n))} frames")
    return "; ".join(parts)


def rt60_report(results: Sequence[RoomResult]) -> str:
    """Measured RT60 (min-median-max over rooms) per nominal bin and split."""
    lines = []
    for lo, hi in RT60_BINS:
        label = rt60_bin(0.5 * (lo + hi))
        meas = [
            r.rt60_measured_s
            for r in results
            if r.rt60_measured_s is not None and rt60_bin(r.scenario.rt60_s) == label
        ]
        if meas:
            lines.append(
                f"  nominal {label}: measured {min(meas):.2f}-{float(np.median(meas)):.2f}-"
                f"{max(meas):.2f} s (min-median-max, {len(meas)} rooms)"
            )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a subset of rooms (a few minutes)")
    ap.add_argument("--split", choices=(*SPLITS, "both"), default="both", help="default both")
    ap.add_argument(
        "--quick-held-out",
        action="store_true",
        help="the full tune split but the held-out split's --quick subset",
    )
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="cache folder")
    ap.add_argument("--no-cache", action="store_true", help="simulate everything afresh")
    ap.add_argument("--no-pra", action="store_true", help="skip the pyroomacoustics rows")
    ap.add_argument(
        "--rows",
        choices=("main", "all", "snr", "acc3", "acc4", "acc5", "track"),
        default="all",
        help="main: paper, best and pra only; snr: best, its PHAT variants and the SNR-weighted "
        "ones; acc3 / acc4 / acc5: paper, best and the correlation-side variants of branch "
        "acc3 / acc4 / acc5; track: best and the tracker variants",
    )
    ap.add_argument("--pra-stride", type=int, default=6, help="pyroomacoustics on every n-th frame")
    ap.add_argument(
        "--pra-split",
        choices=(*SPLITS, "both"),
        default="held-out",
        help="where pyroomacoustics runs (default held-out: it is never tuned, and it is most "
        "of a cold run's time)",
    )
    args = ap.parse_args(argv)
    cache = None if args.no_cache else args.cache
    t_start = time.perf_counter()
    splits = list(SPLITS) if args.split == "both" else [args.split]
    rooms = [
        (s, sp)
        for sp in splits
        for s in scenarios(args.quick or (args.quick_held_out and sp == "held-out"), SPLITS[sp])
    ]
    rows = {"snr": snr_rows, "track": track_rows}.get(args.rows, engine_rows)()
    if args.rows == "acc3":
        rows = [
            r for r in rows if r[0] in ("+ post-filter (paper mode)", "**best (sslviz default)**")
        ]
        rows += [(label, EngineConfig.best(**step)) for label, step in ACC3_VARIANTS]
    if args.rows == "acc4":
        rows = [
            r for r in rows if r[0] in ("+ post-filter (paper mode)", "**best (sslviz default)**")
        ]
        rows += [(label, EngineConfig.best(**step)) for label, step in ACC4_VARIANTS]
    if args.rows == "acc5":
        rows = [
            r for r in rows if r[0] in ("+ post-filter (paper mode)", "**best (sslviz default)**")
        ]
        rows += [(label, EngineConfig.best(**step)) for label, step in ACC5_VARIANTS]
    if args.rows == "main":
        rows = [
            r for r in rows if r[0] in ("+ post-filter (paper mode)", "**best (sslviz default)**")
        ]
        rows.append((ACC5_VARIANTS[0][0], EngineConfig.best(**ACC5_VARIANTS[0][1])))
    labels = [label for label, _ in rows]
    methods: list[EngineConfig | str] = [config for _, config in rows]
    if not args.no_pra:
        labels += [f"pyroomacoustics {m} (128 ms)" for m in PRA_METHODS]
        methods += list(PRA_METHODS)
    seeds = [{s.seed for s, p in rooms if p == sp} for sp in splits]
    if len(seeds) == 2 and seeds[0] & seeds[1]:
        raise AssertionError(f"splits share seeds: {sorted(seeds[0] & seeds[1])[:5]}")
    pra_splits = tuple(SPLITS) if args.pra_split == "both" else (args.pra_split,)
    results = evaluate(methods, rooms, args.jobs, args.pra_stride, cache, pra_splits)
    main_pool = pool_cells(results, len(methods), main_cells)
    side_pool = pool_cells(results, len(methods), breakdown_cells)
    for sp in splits:
        audio_s = sum(s.duration_s for s, p in rooms if p == sp)
        print(f"split {sp}: {sum(p == sp for _, p in rooms)} rooms, {audio_s:.0f} s of audio")
    print(f"splits: {' / '.join(splits)}; cells: % of speech frames within +-{TOLERANCE_DEG:g} deg")
    print("(moving: lag of the estimate, ms); 1/2/3 m: RT60 <= 0.6 s\n")
    print(table(labels, main_pool, splits, MAIN_COLUMNS, MAIN_HEAD))
    print("\nrooms / frames per column (" + " / ".join(splits) + "): ")
    print("  " + counts(main_pool, splits, MAIN_COLUMNS))
    print(
        "\nBreakdown: array's distance to the nearest wall (triangle at 1-2 m, RT60 <= 0.6 s), "
        "RT60 (triangle, 1-3 m), corner and talker near a wall (triangle, 1-3 m), point-noise "
        "kind, movement\n"
    )
    print(table(labels, side_pool, splits, BREAKDOWN_COLUMNS, BREAKDOWN_COLUMNS, median=False))
    print("\nrooms / frames per column (" + " / ".join(splits) + "): ")
    print("  " + counts(side_pool, splits, BREAKDOWN_COLUMNS))
    print("\nmeasured RT60 of the rooms (mic 0, the talker's first position):")
    print(rt60_report(results))
    print("\nCPU time per method (engine only / DOA only), times real time:")
    for m, label in enumerate(labels):
        sec = sum(main_pool[(sp, "all")][m].seconds for sp in splits)
        dur = sum(main_pool[(sp, "all")][m].audio_s for sp in splits)
        print(f"  {label}: {sec:.1f} s, {dur / max(sec, 1e-9):.0f}x")
    print(f"\ntotal wall time {time.perf_counter() - t_start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
