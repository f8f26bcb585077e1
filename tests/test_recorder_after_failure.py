"""A live recorder whose disk filled up: its periodic header update is a no-op, not a crash."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# The session loop calls tick() while idle: after the failed write closed the file, it read
# libsndfile's handle (None) and raised a TypeError.
TICK_AFTER_A_FULL_DISK = """
import resource, signal, sys
import numpy as np
from sslviz.errors import SslvizError
from sslviz.sources.recorder import WavRecorder
from sslviz.sources.wav import open_wav

signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, resource.RLIM_INFINITY))
rec = WavRecorder(sys.argv[1], 16000, 3, "int16", header_every_s=3600.0)
block = np.ones((256, 3), dtype=np.int16)
try:
    for _ in range(1000):  # 1.5 MB: the limit comes first
        rec.write(block)
except SslvizError:
    pass
assert rec.failed
rec.header_every_s = 0.0
rec.tick()
rec.update_header()
rec.close()
print(open_wav(sys.argv[1]).n_samples >= rec.frames > 0)
"""


@pytest.mark.skipif(not hasattr(resource, "RLIMIT_FSIZE"), reason="no RLIMIT_FSIZE")
def test_the_header_update_after_a_failed_write_does_nothing(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-c", TICK_AFTER_A_FULL_DISK, str(tmp_path / "s.wav")],
        capture_output=True, text=True, timeout=120, env=env, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "True"
