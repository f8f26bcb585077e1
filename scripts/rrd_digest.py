"""Compare two .rrd files by content: per (entity, column) a hash of its rows sorted by time.

    python scripts/rrd_digest.py A.rrd B.rrd     # lists the columns that differ; exit 1 if any
    python scripts/rrd_digest.py A.rrd           # one line per column: entity, column, rows, hash

Chunk boundaries, row ids, log_time/log_tick and the recording's start time are left out: Rerun
varies them from run to run, so ``rerun rrd compare`` fails even on two runs of the same code.
Use it before and after a change that must keep behaviour (with ``../shared/golden.sh`` for the
CSVs).
"""

from __future__ import annotations

import hashlib
import sys
from collections import defaultdict

import pyarrow as pa
from rerun.chunk import RrdReader

SKIPPED = {"rerun.controls.RowId", "log_time", "log_tick", "RecordingInfo:start_time"}

Digest = dict[tuple[str, str], tuple[int, str]]


def digest(path: str) -> Digest:
    rows: defaultdict[tuple[str, str], list[tuple[tuple[int, ...], str]]] = defaultdict(list)
    for chunk in RrdReader(path).stream().to_chunks():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        index = [
            n
            for n in names
            if n not in SKIPPED
            and (batch.schema.field(n).metadata or {}).get(b"rerun:kind") == b"index"
        ]
        keys: list[tuple[int, ...]] = (
            list(zip(*[batch.column(n).cast(pa.int64()).to_pylist() for n in index], strict=True))
            if index
            else [()] * batch.num_rows
        )
        for name in names:
            if name in SKIPPED or name in index:
                continue
            values = batch.column(name).to_pylist()
            rows[(chunk.entity_path, name)].extend(
                (key, repr(value)) for key, value in zip(keys, values, strict=True)
            )
    out: Digest = {}
    for column, found in rows.items():
        found.sort()
        h = hashlib.sha256()
        for key, value in found:
            h.update(repr(key).encode())
            h.update(value.encode())
        out[column] = (len(found), h.hexdigest()[:16])
    return out


def main(argv: list[str]) -> int:
    if len(argv) not in (1, 2):
        print(__doc__)
        return 2
    a = digest(argv[0])
    if len(argv) == 1:
        for (entity, column), (n, h) in sorted(a.items()):
            print(entity, column, n, h)
        return 0
    b = digest(argv[1])
    differ = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
    for key in differ:
        print("DIFF", key, a.get(key), b.get(key))
    print(f"{len(a)} columns vs {len(b)}; {len(differ)} differ")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
