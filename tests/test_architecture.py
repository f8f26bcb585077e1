"""The layout is the architecture: which modules may import what."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "sslviz"
# Engine modules by dotted name under sslviz.engine ("bayes", "correlation", "correlation.plan").
ENGINE_FILES = {
    ".".join(p.relative_to(PACKAGE / "engine").with_suffix("").parts).removesuffix(".__init__"): p
    for p in (PACKAGE / "engine").rglob("*.py")
    if p != PACKAGE / "engine" / "__init__.py"
}
ENGINE = sorted(ENGINE_FILES)


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def modules_importing(top: str) -> set[str]:
    found = set()
    for path in PACKAGE.rglob("*.py"):
        if any(name == top or name.startswith(top + ".") for name in imported_modules(path)):
            found.add(path.relative_to(PACKAGE).as_posix())
    return found


def test_only_the_rerun_sink_imports_rerun() -> None:
    assert modules_importing("rerun") <= {"sinks/rerun_sink.py", "sinks/blueprint.py"}


def test_only_the_device_source_imports_sounddevice() -> None:
    assert modules_importing("sounddevice") <= {"sources/device.py"}


@pytest.mark.parametrize("name", ENGINE)
def test_engine_modules_do_no_io(name: str) -> None:
    path = ENGINE_FILES[name]
    if not path.exists():
        pytest.skip(f"{name}.py not in this tree")
    allowed = {"numpy", "scipy", "scipy.fft", "scipy.signal", "scipy.sparse", "__future__",
               "dataclasses", "typing", "collections.abc", "itertools", "math", "warnings",
               "functools", "enum",
               # scipy.fft's own transforms, called without its dispatch layer (tracker.py)
               "scipy.fft._pocketfft.pypocketfft"}  # fmt: skip
    engine_imports = {f"sslviz.engine.{m}" for m in ENGINE} | {"sslviz.engine", "sslviz.errors"}
    bad = {m for m in imported_modules(path) if m not in allowed and m not in engine_imports}
    assert not bad, f"{name}.py imports {bad}"


def test_replay_needs_neither_portaudio_nor_rerun_for_csv(tmp_path: Path) -> None:
    # A fresh interpreter: replay to CSV must not load sounddevice (PortAudio) at all.
    code = (
        "import sys, numpy as np, soundfile as sf\n"
        f"sf.write({str(tmp_path / 'r.wav')!r}, np.random.default_rng(0).standard_normal("
        "(16000, 3)) * 0.1, 16000)\n"
        "from sslviz.cli import main\n"
        f"code = main(['replay', {str(tmp_path / 'r.wav')!r}, '--csv', "
        f"{str(tmp_path / 'r.csv')!r}, '--quiet'])\n"
        "assert code == 0, code\n"
        "assert 'sounddevice' not in sys.modules, 'replay imported sounddevice'\n"
        # Nothing goes to Rerun: its flags are parsed without importing it (~0.4 s).
        "assert 'rerun' not in sys.modules, 'replay --csv imported rerun'\n"
        # No resampling at 16 kHz: scipy.signal (half a second to import) stays unloaded.
        "assert 'scipy.signal' not in sys.modules, 'replay imported scipy.signal'\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
