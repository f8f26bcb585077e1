"""Cache keys of simulated rooms: a hash of the simulation code that made them."""

from __future__ import annotations

import hashlib
from pathlib import Path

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
