"""Every ``sslviz check`` report of a tree, dumped in full, to prove that a change kept them.

Run: ``python benchmarks/check_identity.py --tree DIR OUT.json [--split held-out] [--rooms N]``.
``DIR`` is the tree whose sslviz runs (its ``benchmarks/bench_check.py`` gives the rooms, from
the shared cache). The dump holds, for each bundled recording (its sidecar's array and truth,
as ``sslviz check`` resolves them) and for each bench_check room of the split (faulty and
clean, with the truth known and without; the first six clean rooms also at 48 kHz, as
float32, the resampling path): every result (status, value, threshold, unit,
message, channels), the fix, the order fit, the per-channel figures, and a digest of every
array of the delay diagnostics. Two trees' dumps must be byte-identical (``cmp``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.signal import resample_poly


def _floats(values: Any) -> list[str]:
    """Exact: every float by its repr (17 significant digits; NaN and inf spelled out)."""
    return [repr(float(v)) for v in np.asarray(values, dtype=np.float64).ravel()]


def _digest(array: np.ndarray | None) -> str | None:
    if array is None:
        return None
    a = np.ascontiguousarray(array)
    return f"{a.dtype}{a.shape}:" + hashlib.sha256(a.tobytes()).hexdigest()[:16]


def dump(report: Any) -> dict[str, Any]:
    """The whole report as plain JSON, exact to the last bit."""
    out: dict[str, Any] = {
        "ok": report.ok,
        "results": [
            {
                "check": r.check,
                "status": r.status,
                "channels": [int(c) for c in r.channels],
                "value": None if r.value is None else repr(float(r.value)),
                "threshold": None if r.threshold is None else repr(float(r.threshold)),
                "unit": r.unit,
                "message": r.message,
            }
            for r in report.results
        ],
        "fix": None
        if report.fix is None
        else {"channels": list(report.fix.channels), "mics": _floats(report.fix.mics_m)},
        "duration_s": repr(report.duration_s),
        "n_confident_frames": report.n_confident_frames,
    }
    ch = report.channels
    out["channel_stats"] = {
        name: _floats(getattr(ch, name))
        for name in (
            "level_db",
            "level_rel_db",
            "clipping_pct",
            "dc_pct",
            "hum_db",
            "negative_share",
            "mix_r2",
        )
    }
    if report.order is not None:
        o = report.order
        out["order"] = {
            "declared": repr(o.declared_residual_samples),
            "best": repr(o.best_residual_samples),
            "best_channels": list(o.best_channels),
            "candidates": [[list(p), repr(c)] for p, c in o.candidates],
            "indistinguishable": o.indistinguishable,
            "n_assignments": o.n_assignments,
            "scale": repr(o.scale),
        }
    d = report.delays
    if d is not None:
        out["delays"] = {
            name: _digest(getattr(d, name))
            for name in (
                "frame_time_s",
                "delay_samples",
                "peak",
                "confident",
                "limit_samples",
                "correlation",
                "lags_samples",
                "whitened",
                "whitened_lags_samples",
            )
        }
        out["delays"]["search_samples"] = repr(d.search_samples)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", type=Path, required=True, help="the sslviz tree to run")
    ap.add_argument("out", type=Path)
    ap.add_argument("--split", default="held-out")
    ap.add_argument("--rooms", type=int, default=0, help="at most this many rooms (0: all)")
    args = ap.parse_args()
    tree = args.tree.resolve()
    sys.path.insert(0, str(tree))
    sys.path.insert(0, str(tree / "benchmarks"))
    import bench_check as B  # noqa: PLC0415 (the tree's own, after the path is set)

    from sslviz.analysis.check.run import run_checks  # noqa: PLC0415
    from sslviz.app.check import CheckRequest, _expected_rate, resolve_check  # noqa: PLC0415
    from sslviz.sources.wav import read_blocks  # noqa: PLC0415

    assert Path(B.__file__).resolve().parent == tree / "benchmarks"
    reports: dict[str, Any] = {}
    t0 = time.perf_counter()
    for wav in sorted((tree / "recordings").rglob("*.wav")):
        request = CheckRequest(recording=wav)
        setup = resolve_check(request)
        audio = np.concatenate(list(read_blocks(setup.source, 1 << 16)), axis=0)
        truth = setup.truth.azimuth_at if setup.truth is not None else None
        for label, fn in (("truth", truth), ("no truth", None)):
            report = run_checks(
                audio,
                setup.source.sample_rate_hz,
                setup.geometry,
                truth_deg=fn,
                speed_of_sound_m_s=setup.speed_of_sound_m_s,
                expected_rate_hz=_expected_rate(request),
            )
            reports[f"{wav.relative_to(tree)} ({label})"] = dump(report)
    faulty, clean = B.plan(False, B.SPLITS[args.split])
    code_hash = B.sim_code_hash()
    rooms: list[tuple[Any, str, int | None]] = [*faulty, *[(r, "clean", None) for r in clean]]
    if args.rooms:
        rooms = rooms[:: max(1, len(rooms) // args.rooms)][: args.rooms]
    for k, (room, kind, fault_seed) in enumerate(rooms):
        rec = B.load_recording(room, B.DEFAULT_CACHE, code_hash)
        if fault_seed is None:
            audio, declared = rec.audio.astype(np.float64), rec.geometry
        else:
            fault = B.F.draw(
                kind, rec.audio.astype(np.float64), rec.geometry, np.random.default_rng(fault_seed)
            )
            audio, declared = fault.audio, fault.declared
        for label, fn in (("truth", B.truth_for_check(rec)), ("no truth", None)):
            report = run_checks(audio, B.FS, declared, truth_deg=fn)
            reports[f"{kind} s{room.seed} {room.array} ({label})"] = dump(report)
        print(f"\r{k + 1}/{len(rooms)} rooms", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    # The first clean rooms of each array again at 48 kHz, as float32 (the resampling path).
    for room in clean[:6]:
        rec = B.load_recording(room, B.DEFAULT_CACHE, code_hash)
        audio = resample_poly(rec.audio.astype(np.float64), 3, 1, axis=0).astype(np.float32)
        for label, fn in (("truth", B.truth_for_check(rec)), ("no truth", None)):
            report = run_checks(audio, 48000, rec.geometry, truth_deg=fn, expected_rate_hz=16000)
            reports[f"clean s{room.seed} {room.array} at 48 kHz ({label})"] = dump(report)
    args.out.write_text(json.dumps(reports, indent=1, sort_keys=True) + "\n")
    print(f"{len(reports)} reports in {time.perf_counter() - t0:.0f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
