"""Why sslviz K = 2 makes false tracks and id switches: each event in bench_multi's rooms.

Run: ``nice -n 10 python benchmarks/multi_diagnose.py [--split tune] [--kinds walk,overlap] [-v]``.

Only for tuning: the default split is ``tune`` (held-out rooms are for the final figures).
Rooms come from :mod:`bench_multi`'s lists and its cache. Each id switch (the id assigned to a
source changes, :func:`sslviz.analysis.multi_evaluation.score_tracks`' definition) is put in one
class:

- ``reborn``: the old id had ended before the new one began (a track died and the same source
  got a new one); the gap and the angle between the death and the birth are printed;
- ``swap``: both ids alive, the new one held the other source before (tracks crossed);
- ``duplicate``: both alive, the new one never held the other source (a second track on it);
- ``other``: the rest (e.g. the old one ends later but was not on the source for a while).

Each false track (a run of >= 0.5 s of one id near no present source) is put in one class by
what that id did before the run: ``born-off`` (no frame of the id near a source before: born on
a reflection, a sidelobe or noise), ``drift`` (it held a source earlier, then left it: coasting
or pulled off), with its distance to the nearest source and the age of the track.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_multi import FS, SPLITS, group_of, load_room, run_sslviz, scenes, singles
from scenarios import DEFAULT_CACHE

from sslviz.analysis.multi_evaluation import (
    FALSE_MIN_S,
    assign,
    explained,
    false_track_starts,
    frame_sources,
    present,
)
from sslviz.engine.localization import angular_error_deg


def _spans(ids: np.ndarray) -> dict[int, tuple[int, int]]:
    """id -> (first frame, last frame) it is reported."""
    out: dict[int, tuple[int, int]] = {}
    for f, row in enumerate(ids):
        for tid in row[row >= 0].tolist():
            a, _ = out.get(tid, (f, f))
            out[tid] = (a, f)
    return out


def diagnose(spec: Any, cache: Path | None) -> list[tuple[str, str, str, str]]:
    """``(group, event kind, class, detail)`` for every switch and false track in one room."""
    loaded = load_room(spec, cache)
    room, truth, active = loaded.room, loaded.truth_deg, loaded.active
    tr = run_sslviz(room.audio, room.geometry, 2)
    assert tr.ids is not None
    ftruth, factive = frame_sources(truth, active, tr.center_sample)
    frame_s = float(np.median(np.diff(tr.center_sample))) / FS
    return classify(group_of(spec), tr.azimuth_deg, tr.ids, ftruth, factive, frame_s)


def classify(
    group: str,
    az: np.ndarray,
    track_ids: np.ndarray,
    ftruth: np.ndarray,
    factive: np.ndarray,
    frame_s: float,
) -> list[tuple[str, str, str, str]]:
    """:func:`diagnose` of ``(F, K)`` tracks against ``(S, F)`` frame truth and activity."""
    has = ~np.isnan(az)
    ids = np.where(has, track_ids, -1)
    spans = _spans(ids)
    slot = assign(az, ftruth, factive)
    n_src = ftruth.shape[0]
    out: list[tuple[str, str, str, str]] = []
    for s in range(n_src):
        frames = np.flatnonzero(slot[:, s] >= 0)
        seq = ids[frames, slot[frames, s]]
        for j in np.flatnonzero(np.diff(seq)):
            f_old, f_new = int(frames[j]), int(frames[j + 1])
            old, new = int(seq[j]), int(seq[j + 1])
            o0, o1 = spans[old]
            n0, _ = spans[new]
            t = f_new * frame_s
            if o1 < n0:
                # where old died and new was born
                k_old = int(np.flatnonzero(ids[o1] == old)[0])
                k_new = int(np.flatnonzero(ids[n0] == new)[0])
                d = float(angular_error_deg(az[o1, k_old], az[n0, k_new]))
                cls = "reborn"
                detail = f"t={t:.2f}s gap={(n0 - o1) * frame_s:.2f}s moved={d:.0f}deg"
            else:
                alive_old = o1 >= f_new
                other = [
                    q
                    for q in range(n_src)
                    if q != s
                    and np.any(
                        (slot[:f_new, q] >= 0)
                        & (ids[np.arange(f_new), np.maximum(slot[:f_new, q], 0)] == new)
                    )
                ]
                if alive_old and other:
                    cls = "swap"
                elif alive_old:
                    cls = "duplicate"
                else:
                    cls = "other"
                detail = (
                    f"t={t:.2f}s old={old} ({o0 * frame_s:.1f}-{o1 * frame_s:.1f}s) "
                    f"new={new} (born {n0 * frame_s:.1f}s) last on src at {f_old * frame_s:.2f}"
                )
            out.append((group, "switch", cls, detail))
    # false tracks, as score_tracks finds them
    assigned, unexplained = explained(az, slot, ftruth, factive, frame_s)
    pres = present(factive, frame_s).T  # (F, S)
    min_frames = max(int(round(FALSE_MIN_S / frame_s)), 1)
    for f, k in false_track_starts(ids, unexplained, min_frames):
        tid = int(ids[f, k])
        f0 = f - min_frames + 1
        before = slice(spans[tid][0], f0)
        k_rows = ids[before] == tid
        was_on = bool(np.any(assigned[before] & k_rows))
        err_all = angular_error_deg(az[f, k], ftruth[:, f])
        err_all = np.where(np.isnan(err_all), np.inf, err_all)
        dmin = float(np.min(err_all))
        age = (f0 - spans[tid][0]) * frame_s
        anyp = bool(pres[f].any())
        cls = "drift" if was_on else "born-off"
        if not anyp:
            cls += " (no source present)"
        detail = (
            f"t={f0 * frame_s:.2f}s id={tid} age={age:.2f}s "
            f"nearest source {dmin:.0f}deg away, az={az[f, k]:.0f}"
        )
        out.append((group, "false", cls, detail))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", choices=sorted(SPLITS), default="tune")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--kinds", default="overlap,alternate,walk,fan,tv,single")
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    ap.add_argument("-v", "--verbose", action="store_true", help="print every event")
    args = ap.parse_args(argv)
    kinds = set(args.kinds.split(","))
    seed0 = SPLITS[args.split]
    rooms: list[Any] = [s for s in scenes(args.quick, seed0) if s.kind in kinds]
    if "single" in kinds:
        rooms += singles(args.quick, seed0)
    counts: Counter[tuple[str, str]] = Counter()
    by_group: Counter[tuple[str, str, str]] = Counter()
    for spec in rooms:
        for group, kind, cls, detail in diagnose(spec, args.cache):
            counts[(kind, cls)] += 1
            by_group[(group, kind, cls)] += 1
            if args.verbose:
                print(f"{spec.name if hasattr(spec, 'name') else spec}: {kind} {cls}: {detail}")
    print(f"{len(rooms)} rooms, {args.split} split")
    for (kind, cls), n in sorted(counts.items()):
        print(f"{kind:7s} {cls:30s} {n}")
    print()
    for (group, kind, cls), n in sorted(by_group.items()):
        print(f"{group:24s} {kind:7s} {cls:30s} {n}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
