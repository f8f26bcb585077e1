"""``sslviz view``: open a saved .rrd in the viewer that ships with rerun-sdk."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from sslviz.errors import SslvizError
from sslviz.sinks.rerun.options import has_display


def view(rrd: Path) -> int:
    """Open ``rrd`` in the native viewer (as ``rerun out.rrd`` does); its exit status."""
    if rrd.is_dir():
        raise SslvizError(f"{rrd}: is a folder, not a .rrd recording")
    if not rrd.is_file():
        raise SslvizError(f"{rrd}: no such file")
    if not has_display():
        raise SslvizError(f"{rrd}: no display to open a viewer on; copy it to a machine with one")
    return subprocess.call([sys.executable, "-m", "rerun", str(rrd)])
