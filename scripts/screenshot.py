"""Screenshot an .rrd in the real Rerun viewer, headless (software Vulkan is enough).

    python scripts/screenshot.py recording.rrd out.png [--time 12.5]

The viewer runs headless at 1920x1080 with HOME/XDG_* in a temporary folder, on a free port,
and is shut down afterwards. Prints each view's visualization reports; exits 1 on any error.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from sslviz.sinks.rerun.screenshot import isolate_home, spawn_viewer, take


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rrd", help="recording to open")
    parser.add_argument("out", help="PNG to write")
    parser.add_argument("--time", type=float, default=None, help="audio_time, seconds")
    parser.add_argument("--settle", type=float, default=1.5, help="seconds to wait before")
    args = parser.parse_args()
    os.environ.update(isolate_home(tempfile.mkdtemp(prefix="sslviz-viewer-")))
    viewer = spawn_viewer()
    try:
        shot = take(viewer, args.rrd, time_s=args.time, settle_s=args.settle)
    finally:
        viewer.quit()
    Path(args.out).write_bytes(shot.png)
    print(f"wrote {args.out} ({len(shot.png) / 1e3:.0f} kB), {len(shot.state.views)} views")
    for line in shot.problems():
        print("  " + line)
    return 1 if shot.problems(warnings=False) else 0


if __name__ == "__main__":
    sys.exit(main())
