"""Benchmark the Rerun sink: log a synthetic 60-s FrameBatch to a .rrd file.

3 mics (3 pairs), D = 49 lag states, A = 360 azimuths, 62.5 frames/s at 16 kHz / hop 256.
Prints frames/s, times real time and the .rrd size. Run: ``python benchmarks/bench_logging.py``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from sslviz.engine import result as res
from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.localization import wrap_deg
from sslviz.engine.result import FrameBatch
from sslviz.sinks.rerun.blueprint import default_blueprint
from sslviz.sinks.rerun.session import make_recording
from sslviz.sinks.rerun.sink import RerunSink


def synthetic_batch(
    geometry: ArrayGeometry, config: EngineConfig, n_frames: int, seed: int = 0
) -> FrameBatch:
    """Gaussian posteriors around the delays of a source sweeping at 30 deg/s."""
    rng = np.random.default_rng(seed)
    fs, c = config.sample_rate_hz, config.speed_of_sound_m_s
    step = config.lag_step_samples
    lag_max = geometry.max_lag_samples(fs, c, config.lag_margin_samples)
    lags = np.arange(-lag_max, lag_max + step / 2, step)
    frames = np.arange(n_frames, dtype=np.int64)
    center = frames * config.hop_samples + config.frame_samples // 2
    t = center / fs
    az = wrap_deg(30.0 * t)
    exp = geometry.delay_grid_samples(az, fs, c, config.source_distance_m)
    d = lags[None, None, :] - exp[:, :, None]
    post = np.exp(-0.5 * (d / 0.8) ** 2) + 1e-4
    post /= post.sum(axis=2, keepdims=True)
    prior = np.exp(-0.5 * (d / 1.5) ** 2) + 1e-4
    prior /= prior.sum(axis=2, keepdims=True)
    xcorr = np.clip(np.exp(-0.5 * (d / 3.0) ** 2) + 0.05 * rng.standard_normal(d.shape), -1, 1)
    bad = frames % 50 == 49
    reason = np.where(bad, res.PostFilterReason.REJECT_CLOSURE, res.PostFilterReason.ACCEPTED)
    pair_rejected = np.zeros((n_frames, geometry.n_pairs), dtype=bool)
    pair_rejected[bad, 0] = True
    grid = np.arange(-180.0, 180.0, 360.0 / 360)
    est = az + rng.normal(0, 2, n_frames) + np.where(bad, 40.0, 0.0)
    est = wrap_deg(est)
    loc = np.exp(4.0 * (np.cos(np.deg2rad(grid[None, :] - est[:, None])) - 1.0))
    return FrameBatch(
        frame_index=frames,
        center_sample=center,
        center_time_s=t,
        lags_samples=lags,
        xcorr=xcorr,
        likelihood=post,
        prior=prior,
        posterior=post,
        xcorr_argmax_samples=lags[xcorr.argmax(axis=2)],
        posterior_argmax_samples=lags[post.argmax(axis=2)],
        posterior_std_samples=np.full((n_frames, geometry.n_pairs), 0.8),
        selected_delay_samples=lags[post.argmax(axis=2)],
        accepted=~bad,
        reason=reason,
        pair_rejected=pair_rejected,
        closure_residual_samples=np.where(bad, 3.0, 0.2),
        grid_residual_samples=np.full(n_frames, 0.3),
        active=np.ones(n_frames, dtype=bool),
        level_db=np.full(n_frames, -30.0),
        azimuth_grid_deg=grid,
        localization_likelihood=loc / loc.max(axis=1, keepdims=True),
        azimuth_deg=est,
        confidence=rng.uniform(0.3, 1.0, n_frames),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--batch", type=int, default=0, help="frames per write (0: all)")
    parser.add_argument("--out", default=None, help=".rrd path (default: a temporary file)")
    parser.add_argument("--repeat", type=int, default=3, help="runs (the machine may be busy)")
    parser.add_argument(
        "--buffer", type=int, default=0, help="RerunSink(buffer_frames=...): 0 sends each batch"
    )
    args = parser.parse_args()

    # A 20-cm triangle: ceil(max delay 9.33) + margin 2 = +-12 samples at step 1/2: D = 49.
    side = 0.2
    r = side / np.sqrt(3.0)
    ang = np.deg2rad([0.0, 120.0, 240.0])
    geometry = ArrayGeometry(np.stack([r * np.cos(ang), r * np.sin(ang), np.zeros(3)], 1))
    config = EngineConfig.best()
    fps = config.sample_rate_hz / config.hop_samples
    n = int(round(args.seconds * fps))
    batch = synthetic_batch(geometry, config, n)
    d, a = batch.lags_samples.size, batch.azimuth_grid_deg.size
    truth = lambda t: wrap_deg(30.0 * np.asarray(t))  # noqa: E731
    audio = (0.1 * np.sin(np.arange(int(args.seconds * config.sample_rate_hz)) * 0.05)).astype(
        np.float32
    )

    out = args.out or os.path.join(tempfile.mkdtemp(), "bench.rrd")
    step = args.batch or n
    print(
        f"{n} frames ({args.seconds:g} s audio), {geometry.n_pairs} pairs, D={d}, A={a}, ", end=""
    )
    print(f"batch={step}, buffer={args.buffer}; full logging (static, audio, every stage, heatmap)")
    rates = []
    for run in range(args.repeat):
        rec = make_recording()
        rec.save(out, default_blueprint=default_blueprint(geometry, with_truth=True))
        t0 = time.perf_counter()
        sink = RerunSink(
            rec,
            geometry,
            config,
            truth=truth,
            source_path="synthetic",
            buffer_frames=args.buffer,
        )
        sink.log_static()
        sink.log_audio(audio, config.sample_rate_hz)
        for k in range(0, n, step):
            sink.write(_slice(batch, k, k + step))
        sink.close()
        rec.flush()
        rec.disconnect()
        elapsed = time.perf_counter() - t0
        rates.append(n / elapsed)
        print(
            f"  run {run + 1}: {elapsed:.3f} s, {n / elapsed:,.0f} frames/s "
            f"({n / elapsed / fps:,.0f}x real time)"
        )
    best = max(rates)
    print(f"best: {best:,.0f} frames/s ({best / fps:,.0f}x real time); ", end="")
    print(f"median: {np.median(rates):,.0f} frames/s ({np.median(rates) / fps:,.0f}x)")
    print(f".rrd size: {os.path.getsize(out) / 1e6:.1f} MB ({out})")


def _slice(batch: FrameBatch, a: int, b: int) -> FrameBatch:
    from dataclasses import fields

    shared = ("lags_samples", "azimuth_grid_deg")
    return FrameBatch(
        **{
            f.name: getattr(batch, f.name) if f.name in shared else getattr(batch, f.name)[a:b]
            for f in fields(FrameBatch)
        }
    )


if __name__ == "__main__":
    main()
