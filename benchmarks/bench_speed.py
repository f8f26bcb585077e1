"""Speed: engine-only replay, pyroomacoustics SRP-PHAT on the same frames, and full replay to .rrd.

The engine and SRP rows run on one core (CPU affinity and single-threaded BLAS), on 60 s of
simulated speech in a room (the default triangle, or a 4-mic array), and print multiples of
real time side by side: CPU time of this process (``time.process_time``, which other load on
the machine inflates less than wall time) and wall time. The last rows, the whole
``sslviz replay --save`` command, run on all cores (Rerun encodes the .rrd on threads of its
own), each in a fresh process as a user runs it; its wall time is the figure that counts.

    python benchmarks/bench_speed.py [--seconds 60] [--srp-seconds 10] [--repeat 5] [--replay-only]
"""

from __future__ import annotations

import os

# One core, one thread: set before numpy loads its BLAS (and not passed on to the replays).
_SET_HERE = [v for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
             if v not in os.environ]  # fmt: skip
for _var in _SET_HERE:
    os.environ[_var] = "1"

import argparse  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import soundfile as sf  # noqa: E402

from sslviz.app.replay import REPLAY_BLOCK_S  # noqa: E402
from sslviz.engine.config import EngineConfig  # noqa: E402
from sslviz.engine.engine import Engine  # noqa: E402
from sslviz.engine.geometry import ArrayGeometry  # noqa: E402
from sslviz.files.presets import load_array  # noqa: E402
from sslviz.simulate import simulate, speech_phrases  # noqa: E402

FS = 16000
TRIANGLE_M = np.array([[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]])


def room_audio(positions_m: np.ndarray, seconds: float) -> np.ndarray:
    """``(n, mics)`` speech at 2 m, 60 deg, RT60 0.4 s, SNR 14 dB (order capped for speed)."""
    source, mask = speech_phrases(FS, seconds, seed=5)
    sim = simulate(positions_m, source, FS, 60.0, 2.0, 0.4, 14.0, seed=5, source_mask=mask)
    return sim.audio / np.abs(sim.audio).max() * 0.5


def timed(fn, repeat: int = 1) -> tuple[float, float]:  # noqa: ANN001
    """Best (CPU s, wall s) of ``repeat`` runs of ``fn()``."""
    best_cpu = best_wall = float("inf")
    for _ in range(repeat):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        best_cpu = min(best_cpu, time.process_time() - c0)
        best_wall = min(best_wall, time.perf_counter() - w0)
    return best_cpu, best_wall


def engine_only(geometry: ArrayGeometry, config: EngineConfig, audio: np.ndarray) -> None:
    engine = Engine(geometry, config)
    block = int(FS * REPLAY_BLOCK_S)  # blocks as replay feeds them
    for start in range(0, audio.shape[0], block):
        engine.process(audio[start : start + block])


def srp_frame_by_frame(positions_m: np.ndarray, audio: np.ndarray) -> int:
    """pyroomacoustics SRP-PHAT, one locate_sources call per sslviz frame (128-ms window)."""
    import pyroomacoustics as pra

    nfft, hop = 2048, 256
    doa = pra.doa.algorithms["SRP"](positions_m.T, FS, nfft, c=343.0, num_src=1)
    window = np.hanning(nfft)
    n = 0
    for start in range(0, audio.shape[0] - nfft + 1, hop):
        spectrum = np.fft.rfft(audio[start : start + nfft].T * window, axis=1)[:, :, None]
        doa.locate_sources(spectrum, freq_range=[300.0, 3500.0])
        n += 1
    return n


def srp_batched(positions_m: np.ndarray, audio: np.ndarray) -> None:
    """SRP-PHAT with pyroomacoustics' steering vectors, vectorized over all frames at once."""
    import pyroomacoustics as pra

    nfft, hop = 2048, 256
    doa = pra.doa.algorithms["SRP"](positions_m.T, FS, nfft, c=343.0, num_src=1)
    bins = np.arange(int(300 / FS * nfft), int(3500 / FS * nfft) + 1)
    steer = doa.mode_vec[bins, :, :]  # (bins, mics, grid)
    starts = np.arange(0, audio.shape[0] - nfft + 1, hop)
    window = np.hanning(nfft)
    for chunk in np.array_split(starts, max(1, len(starts) // 256)):
        frames = np.stack([audio[s : s + nfft] for s in chunk])  # (F, nfft, mics)
        spectra = np.fft.rfft(frames * window[None, :, None], axis=1)[:, bins]  # (F, bins, M)
        spectra /= np.maximum(np.abs(spectra), 1e-12)
        beam = np.matmul(spectra.transpose(1, 0, 2), np.conj(steer))  # (bins, F, grid)
        power = np.sum(beam.real**2 + beam.imag**2, axis=0)  # (F, grid)
        np.argmax(power, axis=1)


# One replay in a fresh interpreter, as a user runs the command: its first-run costs (the heap
# growing, FFT plans, Rerun's threads starting) are counted. The imports (~0.6 s: rerun,
# scipy) are not; they are the same for any length of recording.
_REPLAY_SNIPPET = """
import sys, time
import sslviz.sinks.rerun.session, sslviz.sources.wav
from sslviz.cli import main
c0, w0 = time.process_time(), time.perf_counter()
code = main(["replay", sys.argv[1], "--save", sys.argv[2], "--sources", sys.argv[3], "--quiet"])
print(time.process_time() - c0, time.perf_counter() - w0, code)
"""


def fresh_replay(wav: Path, rrd: Path, repeat: int, sources: int = 1) -> tuple[float, float]:
    """Best (CPU s, wall s) of ``repeat`` replays of ``wav`` to a new ``rrd`` (``--sources``),
    each in a fresh process. CPU time counts Rerun's encoder threads too."""
    best_cpu = best_wall = float("inf")
    for _ in range(repeat):
        rrd.unlink(missing_ok=True)  # a first save: truncating an old file costs ~10 ms more
        out = subprocess.run(
            [sys.executable, "-c", _REPLAY_SNIPPET, str(wav), str(rrd), str(sources)],
            capture_output=True,
            text=True,
            check=True,
            env={k: v for k, v in os.environ.items() if k not in _SET_HERE},
        )
        cpu, wall, code = out.stdout.split()[-3:]
        if code != "0":
            raise SystemExit(f"replay failed with {code}: {out.stderr.strip()}")
        best_cpu, best_wall = min(best_cpu, float(cpu)), min(best_wall, float(wall))
    return best_cpu, best_wall


def engine_rows(args: argparse.Namespace, tri: np.ndarray, add) -> None:  # noqa: ANN001
    """The one-core rows: the engine in both modes (3 and 4 mics) and SRP-PHAT."""
    square = load_array("square-4mic-10cm")
    quad = room_audio(square.positions_m, args.seconds)
    triangle = ArrayGeometry(TRIANGLE_M, name="triangle-20cm")
    seconds = tri.shape[0] / FS
    for mode in ("paper", "best"):
        config = EngineConfig.for_mode(mode)
        cpu, wall = timed(lambda c=config: engine_only(triangle, c, tri), args.repeat)
        add(f"sslviz engine, {mode} mode, 3 mics", seconds, cpu, wall)
    cpu, wall = timed(lambda: engine_only(square, EngineConfig.best(), quad), args.repeat)
    add("sslviz engine, best mode, 4 mics (6 pairs)", seconds, cpu, wall)

    n_srp = int(args.srp_seconds * FS)
    cpu, wall = timed(lambda: srp_frame_by_frame(TRIANGLE_M, tri[:n_srp]))
    add("pyroomacoustics SRP-PHAT, frame by frame, 3 mics", n_srp / FS, cpu, wall,
        f"on the first {args.srp_seconds:g} s")  # fmt: skip
    cpu, wall = timed(lambda: srp_batched(TRIANGLE_M, tri), args.repeat)
    add("SRP-PHAT (pyroomacoustics steering), batched, 3 mics", seconds, cpu, wall)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--srp-seconds", type=float, default=10.0)
    parser.add_argument("--repeat", type=int, default=5, help="best of this many runs")
    parser.add_argument("--replay-only", action="store_true", help="only the replay rows")
    args = parser.parse_args()
    all_cores = os.sched_getaffinity(0) if hasattr(os, "sched_setaffinity") else None
    if all_cores:
        os.sched_setaffinity(0, {sorted(all_cores)[0]})

    rows: list[tuple[str, float, float, str]] = []

    def add(name: str, audio_s: float, cpu_s: float, wall_s: float, note: str = "") -> None:
        rows.append((name, audio_s / cpu_s, audio_s / wall_s, note))
        print(f"  {name}: {audio_s / cpu_s:.0f}x (CPU), {audio_s / wall_s:.0f}x (wall)", flush=True)

    print(f"simulating {args.seconds:g} s of speech in a room ...", flush=True)
    tri = room_audio(TRIANGLE_M, args.seconds)
    seconds = tri.shape[0] / FS
    if not args.replay_only:
        engine_rows(args, tri, add)

    with tempfile.TemporaryDirectory() as tmp:
        wav = Path(tmp) / "bench.wav"
        sf.write(wav, tri, FS, subtype="PCM_16")
        rrd = Path(tmp) / "bench.rrd"
        # The whole command, as a user runs it, on the machine's cores: Rerun encodes the .rrd
        # on threads of its own. CPU time then counts those threads too; wall time is the figure.
        if all_cores:
            os.sched_setaffinity(0, all_cores)
        cpu, wall = fresh_replay(wav, rrd, args.repeat)
        size_mb = rrd.stat().st_size / 1e6
        add("sslviz replay --save (every stage to .rrd), 3 mics", seconds, cpu, wall,
            f"fresh process, all cores; .rrd {size_mb:.1f} MB for {seconds:.0f} s")  # fmt: skip
        # Issue 13's row: two sources tracked (one talker here; bench_replay.py has two).
        cpu, wall = fresh_replay(wav, rrd, args.repeat, sources=2)
        add("the same with --sources 2", seconds, cpu, wall, "fresh process, all cores")
        # The same audio 10 times over: the fixed costs (opening the .rrd, the static entities,
        # the final heatmap) spread over 10 min, as on a long session.
        long_wav = Path(tmp) / "bench-long.wav"
        sf.write(long_wav, np.tile(tri, (10, 1)), FS, subtype="PCM_16")
        cpu, wall = fresh_replay(long_wav, rrd, 1)
        size_mb = rrd.stat().st_size / 1e6
        add(f"the same on {10 * seconds / 60:.3g} min (the {seconds:g} s ten times over)",
            10 * seconds, cpu, wall,
            f"fresh process, all cores; .rrd {size_mb:.0f} MB")  # fmt: skip

    print()
    print(f"| {seconds:.0f} s of audio | x real time (CPU) | x real time (wall) | |")
    print("|---|---:|---:|---|")
    for name, cpu_x, wall_x, note in rows:
        print(f"| {name} | {cpu_x:.0f} | {wall_x:.0f} | {note} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
