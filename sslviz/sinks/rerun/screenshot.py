"""Screenshots of an .rrd in the real Rerun viewer, headless (software Vulkan is enough).

For the viewer test and ``scripts/screenshot.py``: the viewer runs headless at 1920x1080 with
HOME/XDG_* in a folder of the caller's, on a free port; :class:`Shot` keeps each view's
visualization reports.
"""

from __future__ import annotations

import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path

from rerun.experimental import ViewerClient, ViewerState

from sslviz.sinks.rerun.paths import AUDIO_TIMELINE

# Reports that only say the machine has no sound card.
BENIGN_WARNINGS = ("No audio output device",)


@dataclass
class Shot:
    """What one screenshot saw."""

    png: bytes
    state: ViewerState

    def problems(self, *, warnings: bool = True) -> list[str]:
        """``view: severity: summary`` for every error (and non-benign warning) a view reports."""
        out = []
        for view in self.state.views:
            for r in view.reports:
                benign = r.severity != "error" and any(b in r.summary for b in BENIGN_WARNINGS)
                if r.severity == "error" or (warnings and not benign):
                    out.append(f"{view.name} ({view.view_class}): {r.severity}: {r.summary}")
        return out


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def isolate_home(root: str) -> dict[str, str]:
    """Environment pointing HOME and XDG_* folders into ``root`` (the viewer writes config)."""
    env = {"HOME": root}
    for name in ("XDG_CONFIG_HOME", "XDG_CACHE_HOME", "XDG_DATA_HOME", "XDG_STATE_HOME"):
        env[name] = os.path.join(root, name.lower())
    runtime = os.path.join(root, "runtime")
    env["XDG_RUNTIME_DIR"] = runtime
    for path in env.values():
        os.makedirs(path, exist_ok=True)
    os.chmod(runtime, 0o700)
    return env


def spawn_viewer(port: int | None = None) -> ViewerClient:
    """A headless viewer on a free port (raises if no graphics adapter can be found)."""
    return ViewerClient.spawn(headless=True, port=port or free_port(), hide_welcome_screen=True)


def take(
    viewer: ViewerClient,
    rrd: str | Path,
    *,
    time_s: float | None = None,
    settle_s: float = 1.0,
    timeout_s: float = 20.0,
) -> Shot:
    """Open ``rrd``, move the cursor to ``time_s`` (default: the middle), paint, screenshot."""
    viewer.open(str(Path(rrd).resolve()))
    deadline = time.monotonic() + timeout_s
    state = viewer.get_state()
    while (state.loading or not _timelines(state)) and time.monotonic() < deadline:
        time.sleep(0.2)
        state = viewer.get_state()
    if time_s is None:
        tl = _timelines(state).get(AUDIO_TIMELINE)
        time_s = ((tl.start or 0) + (tl.end or 0)) / 2e9 if tl else 0.0
    viewer.set_time(AUDIO_TIMELINE, duration=float(time_s), play_state="paused")
    time.sleep(settle_s)  # let every view paint at least once (reports come from painting)
    png = viewer.take_screenshot()
    return Shot(png=png, state=viewer.get_state())


def _timelines(state: ViewerState) -> dict:
    for rec in state.recordings:
        if rec.store_id == state.active_recording:
            return {tl.name: tl for tl in rec.timelines}
    return {}
