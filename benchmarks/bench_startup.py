"""Start-up: the wall time of short sslviz commands, each in a fresh process, as a user waits.

Each command runs ``--repeat`` times per tree, the trees taking turns (A B A B ...) so that
load on the machine falls on all of them alike; the table gives the median and the range (s).
Commands run with this interpreter (not a pyenv shim, which adds 0.1-0.3 s of bash) on a copy
of each tree's ``sslviz/`` without its ``__pycache__`` (so a cache one tree happens to have
does not favour it, and nothing is written into the trees), ``PYTHONPATH`` set to the copy.
Without ``--bytecode`` the environment is passed on as it is: with this machine's
``PYTHONDONTWRITEBYTECODE=1`` every run compiles sslviz's modules anew (the installed
packages keep the caches pip wrote). ``--bytecode`` compiles each copy first
(``compileall -q``) and lets Python use and write its cache.

    python benchmarks/bench_startup.py [--tree /work/main --tree .] [--repeat 7] [--bytecode]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
RECORDING = "recordings/tirot-2m-az075.wav"  # 6 s, bundled: check and replay --csv read it

COMMANDS: dict[str, list[str]] = {
    "sslviz --help": ["-m", "sslviz", "--help"],
    "sslviz replay --help": ["-m", "sslviz", "replay", "--help"],
    "sslviz check REC": ["-m", "sslviz", "check", "{rec}", "--quiet"],
    "sslviz replay REC --csv": ["-m", "sslviz", "replay", "{rec}", "--csv", "{tmp}/out.csv"],
    "import sslviz.api": ["-c", "import sslviz.api"],
}


def run_once(tree: Path, copy: Path, argv: list[str], env: dict[str, str], tmp: str) -> float:
    """Wall seconds of one fresh ``python ARGV`` on ``copy`` of ``tree`` (it must succeed:
    check's exit 1, a problem found, counts as success)."""
    rec = str(tree / RECORDING)
    args = [sys.executable, *(a.replace("{tmp}", tmp).replace("{rec}", rec) for a in argv)]
    t0 = time.perf_counter()
    result = subprocess.run(args, cwd=copy, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if result.returncode not in (0, 1):
        raise SystemExit(f"{tree}: {' '.join(argv)} failed: {result.stderr.strip()[-300:]}")
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--tree", type=Path, action="append", help="an sslviz checkout (default: this one)"
    )
    parser.add_argument("--repeat", type=int, default=7, help="fresh processes per command")
    parser.add_argument(
        "--bytecode", action="store_true", help="compile the trees and let Python use its cache"
    )
    args = parser.parse_args()
    trees = [t.resolve() for t in (args.tree or [HERE])]
    with tempfile.TemporaryDirectory() as tmp:
        copies, envs = {}, {}
        for i, tree in enumerate(trees):
            copy = Path(tmp) / f"tree{i}"
            shutil.copytree(
                tree / "sslviz", copy / "sslviz", ignore=shutil.ignore_patterns("__pycache__")
            )
            env = dict(os.environ, PYTHONPATH=str(copy))
            if args.bytecode:
                env.pop("PYTHONDONTWRITEBYTECODE", None)
                subprocess.run([sys.executable, "-m", "compileall", "-q", "sslviz"], cwd=copy)
            copies[tree], envs[tree] = copy, env
        table(trees, copies, envs, args, tmp)


def table(
    trees: list[Path],
    copies: dict[Path, Path],
    envs: dict[Path, dict[str, str]],
    args: argparse.Namespace,
    tmp: str,
) -> None:
    cache = "bytecode cached" if args.bytecode else (
        "PYTHONDONTWRITEBYTECODE=" + os.environ.get("PYTHONDONTWRITEBYTECODE", "(unset)")
    )  # fmt: skip
    print(f"wall s, median [min-max] of {args.repeat} fresh processes each; {cache}")
    print(f"{'command':<26}" + "".join(f"{str(t):>26}" for t in trees))
    for name, argv in COMMANDS.items():
        times: dict[Path, list[float]] = {t: [] for t in trees}
        for _ in range(args.repeat):
            for tree in trees:
                times[tree].append(run_once(tree, copies[tree], argv, envs[tree], tmp))
        cells = [
            f"{statistics.median(ts):.2f} [{min(ts):.2f}-{max(ts):.2f}]" for ts in times.values()
        ]
        print(f"{name:<26}" + "".join(f"{c:>26}" for c in cells), flush=True)


if __name__ == "__main__":
    main()
