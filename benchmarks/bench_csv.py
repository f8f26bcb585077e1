"""CSV speed: the time writing the CSV takes, and its share of the whole ``sslviz replay --csv``.

The bundled recordings, concatenated and tiled to 60 s and 10 min (triangle array, with the
sidecar's truth, so the truth and error columns are written too). For each length:

- ``replay --csv``: the whole command in a fresh process (wall s, best of ``--repeat``);
- the CSV sink alone on the same frames (computed once beforehand), to a file: column-wise
  formatting as :class:`sslviz.sinks.csv.CsvSink` does it, and the former per-row
  formatting (``f"{v:.2f}"`` per value through ``csv.writer``) for comparison; both must give
  the same bytes (checked);
- the share: the sink's time over the command's.

    python benchmarks/bench_csv.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import soundfile as sf

from sslviz.app.replay import REPLAY_BLOCK_S
from sslviz.engine.config import EngineConfig
from sslviz.engine.localization import angular_error_deg
from sslviz.engine.result import FrameBatch, reason_labels
from sslviz.files.sidecar import load_sidecar
from sslviz.pipeline import Pipeline
from sslviz.sinks.csv import CsvSink

ROOT = Path(__file__).resolve().parent.parent
RECORDINGS = ROOT / "recordings"
SIDECAR = RECORDINGS / "tirot-2m-az075.toml"  # its [array] and static [truth]


class _Keep:
    """A sink that keeps every batch."""

    def __init__(self) -> None:
        self.batches: list[FrameBatch] = []

    def write(self, batch: FrameBatch) -> None:
        self.batches.append(batch)

    def close(self) -> None:
        pass


def make_recording(folder: Path, seconds: int) -> Path:
    """``folder/bench-{seconds}s.wav`` (+ sidecar): the bundled recordings, tiled."""
    audio = np.concatenate([sf.read(f, dtype="int16")[0] for f in sorted(RECORDINGS.glob("*.wav"))])
    n = seconds * 16000
    audio = np.tile(audio, (n // audio.shape[0] + 1, 1))[:n]
    wav = folder / f"bench-{seconds}s.wav"
    sf.write(wav, audio, 16000, subtype="PCM_16")
    sidecar = SIDECAR.read_text().split("[recording]")[0]
    wav.with_suffix(".toml").write_text(sidecar)
    return wav


def frames_of(wav: Path) -> tuple[list[FrameBatch], list[str], Callable[[np.ndarray], np.ndarray]]:
    """The batches replay gives the CSV sink, the pair labels and the truth function."""
    meta = load_sidecar(wav)
    assert meta is not None and meta.array is not None and meta.truth is not None
    keep = _Keep()
    audio, fs = sf.read(wav, dtype="float64", always_2d=True)
    pipeline = Pipeline(meta.array, EngineConfig.for_mode("best"), fs, [keep])
    block = int(fs * REPLAY_BLOCK_S)
    for start in range(0, audio.shape[0], block):
        pipeline.feed(audio[start : start + block])
    pipeline.finish()
    return keep.batches, meta.array.pair_labels, meta.truth.azimuth_at


def per_row(path: Path, batches: list[FrameBatch], labels: list[str], truth_fn) -> None:  # noqa: ANN001
    """The former CsvSink: one list of f-strings per row through csv.writer."""

    def num(value: float) -> str:
        return "" if np.isnan(value) else f"{value:g}"

    with path.open("w", newline="") as file:
        writer = csv.writer(file)
        header = ["time_s", "frame", "azimuth_deg", "confidence", "accepted", "reason", "active"]
        header += ["level_db"] + [f"delay_{p}_samples" for p in labels]
        header += [f"xcorr_argmax_{p}_samples" for p in labels] + ["truth_deg", "error_deg"]
        writer.writerow(header)
        for batch in batches:
            truth = truth_fn(batch.center_time_s)
            error = angular_error_deg(batch.azimuth_deg, truth)
            reason = reason_labels(batch.reason)
            for k in range(len(batch)):
                az = batch.azimuth_deg[k]
                row = [
                    f"{batch.center_time_s[k]:.6f}",
                    int(batch.frame_index[k]),
                    "" if np.isnan(az) else f"{az:.2f}",
                    f"{batch.confidence[k]:.4f}",
                    int(batch.accepted[k]),
                    reason[k],
                    int(batch.active[k]),
                    f"{batch.level_db[k]:.1f}",
                ]
                row += [num(v) for v in batch.selected_delay_samples[k]]
                row += [num(v) for v in batch.xcorr_argmax_samples[k]]
                row += [f"{truth[k]:.2f}", "" if np.isnan(error[k]) else f"{error[k]:.2f}"]
                writer.writerow(row)


def columnwise(path: Path, batches: list[FrameBatch], labels: list[str], truth_fn) -> None:  # noqa: ANN001
    sink = CsvSink(path, labels, truth_fn)
    for batch in batches:
        sink.write(batch)
    sink.close()


def best_of(repeat: int, fn: Callable[[], object]) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def replay_wall_s(wav: Path, csv_path: Path, repeat: int) -> float:
    """Best wall time of ``sslviz replay WAV --csv OUT --quiet``, each in a fresh process
    (timed inside it, imports excluded, as bench_speed.py does)."""
    snippet = (
        "import sys, time\nfrom sslviz.cli import main\nt0 = time.perf_counter()\n"
        "code = main(['replay', sys.argv[1], '--csv', sys.argv[2], '--quiet'])\n"
        "print(time.perf_counter() - t0, code)\n"
    )
    best = float("inf")
    for _ in range(repeat):
        out = subprocess.run(
            [sys.executable, "-c", snippet, str(wav), str(csv_path)],
            capture_output=True,
            text=True,
            check=True,
        )
        wall, code = out.stdout.split()[-2:]
        if code != "0":
            raise SystemExit(f"replay failed with {code}: {out.stderr.strip()}")
        best = min(best, float(wall))
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="best of this many runs")
    parser.add_argument("--seconds", type=int, nargs="+", default=[60, 600])
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for seconds in args.seconds:
            wav = make_recording(folder, seconds)
            batches, labels, truth_fn = frames_of(wav)
            new, old = folder / "new.csv", folder / "old.csv"
            job = (batches, labels, truth_fn)
            t_new = best_of(args.repeat, lambda p=new, j=job: columnwise(p, *j))
            t_old = best_of(args.repeat, lambda p=old, j=job: per_row(p, *j))
            if new.read_bytes() != old.read_bytes():
                raise SystemExit("the column-wise CSV differs from the per-row one")
            replay = replay_wall_s(wav, folder / "replay.csv", args.repeat)
            if (folder / "replay.csv").read_bytes() != new.read_bytes():
                raise SystemExit("replay --csv differs from the sink's CSV")
            n = sum(len(b) for b in batches)
            rows.append((seconds, n, replay, t_new, t_old))
            print(
                f"  {seconds} s ({n} frames): replay --csv {replay:.3f} s; CSV sink "
                f"{t_new * 1000:.0f} ms ({t_new / replay:.0%} of it), per-row formatting "
                f"{t_old * 1000:.0f} ms",
                flush=True,
            )
    print()
    print(
        "| audio | frames | replay --csv (wall) | CSV sink, column-wise | share | per-row, former |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    for seconds, n, replay, t_new, t_old in rows:
        print(
            f"| {seconds} s | {n} | {replay:.2f} s | {t_new * 1000:.0f} ms | {t_new / replay:.0%} "
            f"| {t_old * 1000:.0f} ms ({t_old / (replay - t_new + t_old):.0%}) |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
