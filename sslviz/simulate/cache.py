"""Caches of simulated rooms: their key (a hash of the simulation code that made them) and how
a cache file is written."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

import numpy as np

# The modules whose code decides a simulated recording (simulate() and what it calls).
ROOM_MODULES = ("noise.py", "phrases.py", "placement.py", "rendering.py", "room.py", "snr.py")


def code_hash(*extra_modules: str) -> str:
    """12 hex digits over pyroomacoustics' version, ``ROOM_MODULES`` and ``extra_modules``.

    Only named modules count, so a new tool beside them (faults, scenes) keeps the caches of
    rooms it cannot change.
    """
    import pyroomacoustics

    package = Path(__file__).resolve().parent
    digest = hashlib.sha256(pyroomacoustics.__version__.encode())
    for name in ROOM_MODULES + extra_modules:
        digest.update(name.encode() + b"\0" + (package / name).read_bytes())
    return digest.hexdigest()[:12]


def save_npz(path: Path, *, compressed: bool = True, **arrays: Any) -> None:
    """Write ``arrays`` to ``path`` (``.npz``) whole or not at all: a temporary file of this
    process beside it, renamed onto it, so a parallel worker or a killed run leaves no half
    file that a later run would load."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
    if compressed:
        np.savez_compressed(tmp, **arrays)
    else:
        np.savez(tmp, **arrays)
    tmp.replace(path)
