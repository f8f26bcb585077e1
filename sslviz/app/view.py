"""``sslviz view``: open a saved .rrd in the viewer that ships with rerun-sdk."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from sslviz.errors import SslvizError
from sslviz.sinks.rerun.options import has_display

# The first bytes of every file Rerun saves (its RRD stream header).
RRD_MAGIC = b"RRF"


def view(rrd: Path) -> int:
    """Open ``rrd`` in the native viewer (as ``rerun out.rrd`` does); its exit status."""
    if rrd.is_dir():
        raise SslvizError(f"{rrd}: is a folder, not a .rrd recording")
    if not rrd.exists():
        raise SslvizError(f"{rrd}: no such file")
    if not rrd.is_file():  # a FIFO or a device: reading its first bytes could block
        raise SslvizError(f"{rrd}: is not a regular file, not a .rrd recording")
    try:
        with open(rrd, "rb") as f:
            magic = f.read(len(RRD_MAGIC))
    except OSError as exc:
        raise SslvizError(f"{rrd}: cannot read: {exc.strerror or exc}") from None
    if magic != RRD_MAGIC:
        # The viewer would open and show an error there, or nothing (a WAV, a CSV, a typo'd
        # name of another output).
        what = "is empty" if not magic else "is not a Rerun recording"
        raise SslvizError(f"{rrd}: {what} (an .rrd file starts with {RRD_MAGIC.decode()})")
    if not has_display():
        raise SslvizError(f"{rrd}: no display to open a viewer on; copy it to a machine with one")
    return subprocess.call([sys.executable, "-m", "rerun", str(rrd)])
