"""Shared by the tests of sslviz.files: the documented example, and malformed-file checks."""

from __future__ import annotations

from pathlib import Path

import pytest

from sslviz.errors import SslvizError
from sslviz.files.sidecar import read_toml

CONVENTION = (
    "# one row per microphone, metres; x forward, y left, z up; "
    "azimuth 0 deg = +x, counter-clockwise positive"
)
SPEC_EXAMPLE = f"""\
[array]
name = "triangle-20cm"
{CONVENTION}
mics = [[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]]
channels = [0, 1, 2]     # optional: the WAV channel of each mic, default 0..N-1

[truth]                  # optional ground truth
azimuth_deg = 30.0       # a static source; or, for a moving one:
# track = [[0.0, -70.0], [6.5, 60.0]]   # (time_s, azimuth_deg) points, linear in between
"""

GOOD_ARRAY = """\
[array]
mics = [[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0], [0.0, 0.1, 0.0]]
"""


def write_toml(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def expect_error(tmp_path, name, text, *fragments, loader=read_toml, raw: bytes | None = None):
    """Write ``text`` (or ``raw``) to ``name``, load it, and check the one-line error."""
    path = tmp_path / name
    if raw is not None:
        path.write_bytes(raw)
    else:
        path.write_text(text, encoding="utf-8")
    with pytest.raises(SslvizError) as info:
        loader(path)
    message = str(info.value)
    assert name in message, message
    assert message.startswith(str(path)), message
    assert "\n" not in message, message
    problem = message[len(str(path)) :]  # the tmp folder is named after the test: skip it
    for fragment in fragments:
        assert fragment in problem, message
    return problem
