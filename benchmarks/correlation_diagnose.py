"""Per-room diagnosis of best mode's correlation side on the accuracy benchmark's rooms.

Run: ``python benchmarks/correlation_diagnose.py [--split tune] [--groups respeaker,4mic]
[--variants best,NAME,...] [--rooms]``. Tune split only while tuning.

For each room and each variant (:data:`VARIANTS`, overrides of ``EngineConfig.best()``): the
share of speech frames within +-15 deg. For the first variant also where the truth is lost:

- ``pair``: share of (speech frame, pair) whose correlation peak lies within 0.5 samples of the
  pair's true delay (far field at the truth azimuth; the talker's elevation ignored, which
  shortens true delays by at most ~5 %);
- ``L``: share of speech frames whose L(theta) peak (no tracker) is within 15 deg;
- ``trk``: the tracker's (the reported) share;
- ``bias``: median signed error of the reported azimuth, deg (a steady bias shows a lock on a
  reflection rather than noise);
- ``Lratio``: median L(truth) / max L (1: the truth is L's peak).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from scenarios import DEFAULT_CACHE, SPLITS, extra_scenarios, scenarios

from sslviz.analysis.evaluation import TOLERANCE_DEG, frame_truth
from sslviz.engine.config import EngineConfig
from sslviz.engine.engine import Engine
from sslviz.engine.geometry import angular_error_deg, wrap_deg
from sslviz.simulate.scenarios import Room, load

# The candidate: cubic reading of L(theta) and CDR coherence weights.
CANDIDATE: dict[str, Any] = {"localize_interpolation": "cubic", "coherence_model": "cdr"}

# name -> overrides of EngineConfig.best(). They were tried on the tune split against cd8c4fc's
# best(), which had the MSC coherence, the 4 kHz band and a linear far-field L(theta); today's
# best() includes CANDIDATE, the 6 kHz band and a source at 1.5 m (bench_accuracy --rows acc3
# has the rows against the old best).
VARIANTS: dict[str, dict[str, Any]] = {
    "best": {},
    "paper": {"mode": "paper"},
    "b5k": {"band_hz": (300.0, 5000.0)},
    "b6k": {"band_hz": (300.0, 6000.0)},
    "b8k": {"band_hz": (300.0, 7900.0)},
    "lo500": {"band_hz": (500.0, 4000.0)},
    "on85": {"onset_alpha": 0.85},
    "on100": {"onset_alpha": 1.0},
    "ond5": {"onset_decay": 0.5},
    "ond85": {"onset_decay": 0.85},
    "coh5": {"coherence_decay": 0.5},
    "coh8": {"coherence_decay": 0.8},
    "q3": {"snr_noise_quantile": 0.3},
    "q7": {"snr_noise_quantile": 0.7},
    "cdr": {"coherence_model": "cdr"},
    "cub": {"localize_interpolation": "cubic"},
    "cubcdr": CANDIDATE,
    "fb1": CANDIDATE | {"coherence_bins": 1},
    "fb2": CANDIDATE | {"coherence_bins": 2},
    "fb4": CANDIDATE | {"coherence_bins": 4},
    "nf15": CANDIDATE | {"source_distance_m": 1.5},
    "nf2": CANDIDATE | {"source_distance_m": 2.0},
    "nf3": CANDIDATE | {"source_distance_m": 3.0},
    "sw128": CANDIDATE | {"subwindow_samples": 128, "n_subwindows": 7},
    "sw384": CANDIDATE | {"subwindow_samples": 384, "n_subwindows": 3},
    "sw512": CANDIDATE | {"subwindow_samples": 512, "n_subwindows": 1},
    # acc4: the ReSpeaker's tiny aperture; measured against f8ae487's best() (pairs weighted
    # equally, as "pw0" is now), so the rows below without "pw" were then equal-pair rows and
    # are today's best() with pair_weight_power 2 on top.
    "pw0": {"pair_weight_power": 0.0},
    "lag25": {"lag_step_samples": 0.25},
    "lag125": {"lag_step_samples": 0.125},
    "b1k6k": {"band_hz": (1000.0, 6000.0)},
    "b1k8k": {"band_hz": (1000.0, 7900.0)},
    "b2k8k": {"band_hz": (2000.0, 7900.0)},
    "b3k8k": {"band_hz": (3000.0, 7900.0)},
    "b8k4": {"band_hz": (300.0, 7900.0)},
    "on9": {"onset_alpha": 0.9},
    "on10": {"onset_alpha": 1.0},
    "ond5b": {"onset_decay": 0.5},
    "ond9": {"onset_decay": 0.9},
    "sw128b": {"subwindow_samples": 128, "n_subwindows": 7},
    "nfar": {"source_distance_m": None},
    "nosnr": {"snr_weighting": "off"},
    "nocoh": {"coherence_weighting": False},
    "msc": {"coherence_model": "msc"},
    "nosnrcoh": {"snr_weighting": "off", "coherence_weighting": False},
    "noonset": {"onset_alpha": 0.0},
    "coh4": {"coherence_decay": 0.4},
    "coh8b": {"coherence_decay": 0.8},
    "coh9": {"coherence_decay": 0.9},
    "knee6": {"snr_knee_db": 6.0},
    "knee12": {"snr_knee_db": 12.0},
    "floor3": {"snr_floor_db": 3.0},
    "fb1b": {"coherence_bins": 1},
    "beta8": {"phat_beta": 0.8},
    "pw1": {"pair_weight_power": 1.0},
    "pw2": {"pair_weight_power": 2.0},
    "pw3": {"pair_weight_power": 3.0},
    "pw4": {"pair_weight_power": 4.0},
    "t05": {"band_tilt": 0.5},
    "t1": {"band_tilt": 1.0},
    "t2": {"band_tilt": 2.0},
    "pw2t1": {"pair_weight_power": 2.0, "band_tilt": 1.0},
    "pw2lag25": {"pair_weight_power": 2.0, "lag_step_samples": 0.25},
    "pw2fb1": {"pair_weight_power": 2.0, "coherence_bins": 1},
    "pw2on9": {"pair_weight_power": 2.0, "onset_alpha": 0.9},
    "pw2b8k": {"pair_weight_power": 2.0, "band_hz": (300.0, 7900.0)},
    "pw2tm": {"pair_weight_power": 2.0, "band_tilt": -0.5},
    "tm05": {"band_tilt": -0.5},
    "tt05": {"tracker_temperature": 0.5},
    "tt2": {"tracker_temperature": 2.0},
    "sig1": {"tracker_sigma_deg": 1.0},
    "bg0": {"tracker_background_scale": 0.0},
    "bare": {"snr_weighting": "off", "coherence_weighting": False, "onset_alpha": 0.0},
    # acc5: the coherence weights at utterance starts (the averaged spectra still hold the
    # noise before the onset), measured against main 9cb676f's best() (no noise floor taken
    # out; today's best() takes a quarter of it, so the rows below are that plus the named
    # change, the coherence_noise_scale ones overriding it).
    "con5": {"coherence_onset": 0.5},
    "con10": {"coherence_onset": 1.0},
    "cns05": {"coherence_noise_scale": 0.5},
    "cns1": {"coherence_noise_scale": 1.0},
    "cns1con10": {"coherence_noise_scale": 1.0, "coherence_onset": 1.0},
    # best() now takes the quarter floor; "acc5before" is main 9cb676f's best().
    "acc5before": {"coherence_noise_scale": 0.0},
    "cns025": {"coherence_noise_scale": 0.25},
}


def config_of(name: str) -> EngineConfig:
    step = dict(VARIANTS[name])
    if step.pop("mode", None) == "paper":
        return EngineConfig.paper(**step)
    return EngineConfig.best(**step)


def diagnose(room: Room, config: EngineConfig) -> dict[str, Any]:
    """One room through one config: the shares described in the module docstring."""
    engine = Engine(room.geometry, config)
    batch = engine.process(room.audio)
    truth, speech = frame_truth(room.truth_deg, room.speech, batch.center_sample)
    err = np.nan_to_num(angular_error_deg(batch.azimuth_deg, truth), nan=180.0)
    out: dict[str, Any] = {
        "acc": float(np.mean(err[speech] <= TOLERANCE_DEG)),
        "n": int(speech.sum()),
        "err": err[speech],
    }
    signed = wrap_deg(batch.azimuth_deg - truth)[speech]
    out["bias"] = float(np.nanmedian(signed)) if np.isfinite(signed).any() else float("nan")
    grid = batch.azimuth_grid_deg
    loc = batch.localization_likelihood  # (F, A) scaled to max 1
    raw_az = grid[np.argmax(loc, axis=1)]
    out["L"] = float(np.mean(angular_error_deg(raw_az, truth)[speech] <= TOLERANCE_DEG))
    step = grid[1] - grid[0]
    idx = np.round((wrap_deg(truth) - grid[0]) / step).astype(int) % grid.size
    at_truth = loc[np.arange(loc.shape[0]), idx]
    out["Lratio"] = float(np.median(at_truth[speech]))
    true_delays = engine.localizer.grid_delays_samples[idx]  # (F, P)
    hit = np.abs(batch.xcorr_argmax_samples - true_delays) <= 0.5
    out["pair"] = float(np.mean(hit[speech]))
    out["pair_hits"] = hit[speech].mean(axis=0) if speech.any() else np.zeros(hit.shape[1])
    wrong = err[speech] > TOLERANCE_DEG
    out["gross"] = float(np.mean(err[speech] > 45.0))
    out["near"] = float(np.mean(wrong & (err[speech] <= 45.0)))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", choices=tuple(SPLITS), default="tune")
    ap.add_argument("--groups", default="respeaker,4mic")
    ap.add_argument("--variants", default="best")
    ap.add_argument("--rooms", action="store_true", help="print every room")
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    ap.add_argument("--extra", type=int, default=0, help="this many more rooms per static group")
    args = ap.parse_args(argv)
    groups = args.groups.split(",")
    names = args.variants.split(",")
    configs = [config_of(n) for n in names]
    rooms = [s for s in scenarios(False, SPLITS[args.split]) if s.group in groups]
    if args.extra:
        # Held-out extra rooms are for the one run of a final choice, as the table's are.
        rooms += [
            x
            for g in groups
            if g != "moving"
            for x in extra_scenarios(g, args.extra, SPLITS[args.split])
        ]
    t0 = time.perf_counter()
    pooled: dict[tuple[str, str], list[tuple[float, int]]] = {}
    errors: dict[str, list[np.ndarray]] = {n: [] for n in names}
    if args.rooms:
        print(
            "room | where | rt60 | snr | wall_m | "
            + " | ".join(names)
            + " | pair | L | bias | Lratio | near/gross | per pair"
        )
    for s in rooms:
        room = load(s, args.cache)
        res = [diagnose(room, c) for c in configs]
        for n, r in zip(names, res, strict=True):
            pooled.setdefault((s.group, n), []).append((r["acc"], r["n"]))
            errors[n].append(r["err"])
        if args.rooms:
            first = res[0]
            accs = " | ".join(f"{100 * r['acc']:5.1f}" for r in res)
            print(
                f"{s.group}-{s.seed} | {','.join(s.tags)} | {s.rt60_s:.2f} | {s.snr_db:4.1f} | "
                f"{s.wall_distance_m:.2f} | {accs} | {100 * first['pair']:5.1f} | "
                f"{100 * first['L']:5.1f} | {first['bias']:+6.1f} | {first['Lratio']:.2f} | "
                f"{100 * first['near']:4.1f}/{100 * first['gross']:4.1f} | "
                + " ".join(f"{100 * h:3.0f}" for h in first["pair_hits"]),
                flush=True,
            )
    print("\ngroup | " + " | ".join(names))
    for g in groups:
        cells = []
        for n in names:
            vals = pooled.get((g, n), [])
            total = sum(k for _, k in vals)
            cells.append(f"{100 * sum(a * k for a, k in vals) / max(total, 1):5.1f}")
        print(f"{g} | " + " | ".join(cells))
    meds = [f"{float(np.median(np.concatenate(errors[n]))):5.2f}" for n in names]
    print("median err | " + " | ".join(meds))
    print(f"\n{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
