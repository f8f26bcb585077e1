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
    outside = {m for m in modules_importing("rerun") if not m.startswith("sinks/rerun/")}
    assert not outside, f"only sslviz/sinks/rerun/* may import rerun: {sorted(outside)}"
    # Its options (the command-line flags) are parsed without loading rerun.
    assert "sinks/rerun/options.py" not in modules_importing("rerun")
    assert "sinks/rerun/__init__.py" not in modules_importing("rerun")


def test_only_the_device_source_imports_sounddevice() -> None:
    assert modules_importing("sounddevice") <= {"sources/device.py"}


@pytest.mark.parametrize("name", ENGINE)
def test_engine_modules_do_no_io(name: str) -> None:
    path = ENGINE_FILES[name]
    allowed = {"numpy", "scipy", "scipy.fft", "scipy.signal", "scipy.sparse", "__future__",
               "dataclasses", "typing", "collections.abc", "itertools", "math", "warnings",
               "functools", "enum", "difflib",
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


def _modules_loaded_by(argv: list[str], tmp_path: Path) -> set[str]:
    """The modules a fresh interpreter has loaded after ``sslviz ARGV`` (exit status ignored)."""
    out = tmp_path / "modules.txt"
    code = (
        "import sys\n"
        "from sslviz.cli import main\n"
        "try:\n"
        f"    main({argv!r})\n"
        "except SystemExit:\n"
        "    pass\n"
        f"open({str(out)!r}, 'w').write('\\n'.join(sys.modules))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.exists(), result.stderr
    return set(out.read_text().split("\n"))


@pytest.mark.parametrize("argv", [["--help"], ["replay", "--help"], ["check", "--help"]])
def test_help_loads_no_numpy_scipy_or_rerun(argv: list[str], tmp_path: Path) -> None:
    # The parser needs a few constants: numpy, scipy.fft (with the engine) and rerun were
    # 1.0-1.4 s of a 1.2-1.45 s ``sslviz --help`` when the command modules loaded eagerly.
    loaded = _modules_loaded_by(argv, tmp_path)
    heavy = {"numpy", "scipy", "rerun", "soundfile", "sslviz.engine.engine", "sslviz.app.setup"}
    assert not heavy & loaded, sorted(heavy & loaded)


def test_check_loads_neither_rerun_nor_the_engine_it_does_not_run(tmp_path: Path) -> None:
    wav = REPO / "recordings" / "tirot-2m-az075.wav"
    loaded = _modules_loaded_by(["check", str(wav), "--quiet"], tmp_path)
    assert "sslviz.analysis.check.run" in loaded  # it did run
    unused = {"rerun", "sounddevice", "sslviz.engine.engine", "sslviz.engine.multi"}
    assert not unused & loaded, sorted(unused & loaded)


def test_importing_the_api_does_not_load_the_engine(tmp_path: Path) -> None:
    code = (
        "import sys, sslviz.api, sslviz\n"
        "assert sslviz.load_array('triangle-20cm').n_mics == 3\n"
        "bad = {'scipy', 'rerun', 'sslviz.engine.engine'} & set(sys.modules)\n"
        "assert not bad, bad\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_engine_package_names_load_on_first_use() -> None:
    import sslviz.engine as engine
    from sslviz.engine.engine import Engine

    assert engine.Engine is Engine
    assert set(engine.__all__) <= set(dir(engine))
    with pytest.raises(AttributeError):
        _ = engine.NoSuchName  # type: ignore[attr-defined]


# The layers, lowest first: a module may import its own layer's package and the layers below.
# files (the TOML formats) sit under the edges, which write them too; sources and sinks are
# independent edges: neither imports the other.
LAYERS: list[tuple[str, ...]] = [
    ("engine",),
    ("analysis",),
    ("pipeline",),
    ("files",),
    ("sources", "sinks"),
    ("app",),
    ("api",),
    ("cli",),
    ("__main__",),
]
SHARED = {"errors", ""}  # sslviz.errors, and sslviz itself (__version__)
TOOLS = {"simulate", "testing"}  # for tests, benchmarks and demo recordings: above the engine


def _part(module: str) -> str:
    """``sslviz.engine.bayes`` -> ``engine``; ``sslviz`` -> ``""``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _layer(part: str) -> int | None:
    return next((i for i, names in enumerate(LAYERS) if part in names), None)


def _own_modules() -> list[tuple[str, Path]]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = [p for p in rel.parts if p != "__init__"]
        out.append((".".join(parts), path))
    return out


def layer_violations(modules: list[tuple[str, Path]]) -> list[str]:
    """``module imports other`` for each import that does not point down the layers."""
    bad = []
    for module, path in modules:
        here = _part(module)
        if here in SHARED or here in TOOLS:
            continue
        level = _layer(here)
        if level is None:
            bad.append(f"{module} is in no layer of LAYERS")
            continue
        for imported in imported_modules(path):
            if not imported.startswith("sslviz.") or _part(imported) in SHARED | {here}:
                continue
            there = _layer(_part(imported))
            if there is None or there >= level:
                bad.append(f"{module} imports {imported}")
    return bad


def test_layers_only_import_downwards() -> None:
    bad = layer_violations(_own_modules())
    assert not bad, "\n".join(bad)


def test_the_layer_check_catches_upward_and_sideways_imports(tmp_path: Path) -> None:
    up = tmp_path / "up.py"
    up.write_text("def f():\n    from sslviz.app.replay import run_replay\n")
    side = tmp_path / "side.py"
    side.write_text("from sslviz.sources.wav import open_wav\n")
    fine = tmp_path / "fine.py"
    fine.write_text("import numpy\nfrom sslviz.engine.result import FrameBatch\n")
    found = layer_violations(
        [("sslviz.engine.x", up), ("sslviz.sinks.y", side), ("sslviz.app.z", fine)]
    )
    assert found == [
        "sslviz.engine.x imports sslviz.app.replay",
        "sslviz.sinks.y imports sslviz.sources.wav",
    ]


def test_no_layer_imports_the_tools() -> None:
    bad = [
        f"{module} imports {imported}"
        for module, path in _own_modules()
        if _part(module) not in TOOLS
        for imported in imported_modules(path)
        if _part(imported) in TOOLS and imported.startswith("sslviz.")
    ]
    assert not bad, "\n".join(bad)


def test_pipeline_is_pure() -> None:
    allowed = {"__future__", "collections.abc", "typing", "numpy"}
    bad = {
        m
        for m in imported_modules(PACKAGE / "pipeline.py")
        if m not in allowed and not m.startswith("sslviz.engine")
    }
    assert not bad, f"pipeline.py imports {bad}"


# ------------------------------------------------------------ tests, benchmarks and scripts

REPO = PACKAGE.parent
# Path strings naming another tree count as an import of it (sys.path hacks, importlib by path).
_DIR_PATTERN = r"(^|[/\\]){}([/\\]|$)"
# Tests that still reach into another tree, and where their import should go. Each entry must
# still be true (the test below fails on a stale one), so the list only shrinks.
PENDING: dict[tuple[str, str, str], str] = {}


def _docstrings(tree: ast.AST) -> set[int]:
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                ids.add(id(body[0].value))
    return ids


def reaches_into(path: Path, tree_dir: str) -> list[str]:
    """How ``path`` imports from the top-level folder ``tree_dir``: module names its files
    define (``import bench_accuracy``, ``from virtual_mic import ...``), or path strings that
    name the folder (``sys.path.insert(0, ".../benchmarks")``, ``ROOT / "scripts/x.py"``)."""
    import re

    modules = {p.stem for p in (REPO / tree_dir).glob("*.py")} | {tree_dir}
    tree = ast.parse(path.read_text())
    docstrings = _docstrings(tree)
    found = []
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        found += [f"imports {n}" for n in names if n.split(".")[0] in modules]
        if (
            isinstance(node, ast.Constant)
            and isinstance(node.value, str)
            and id(node) not in docstrings
            and re.search(_DIR_PATTERN.format(re.escape(tree_dir)), node.value)
        ):
            found.append(f"names the path {node.value!r}")
    return found


def _crossings() -> dict[tuple[str, str, str], list[str]]:
    out = {}
    this = Path(__file__).resolve()
    for source, targets in (("tests", ("benchmarks", "scripts")), ("benchmarks", ("tests",))):
        for path in sorted((REPO / source).rglob("*.py")):
            if path.resolve() == this:  # this file names the folders to look for them
                continue
            for target in targets:
                if found := reaches_into(path, target):
                    out[(source, path.relative_to(REPO / source).as_posix(), target)] = found
    return out


def test_tests_and_benchmarks_do_not_import_each_other_or_scripts() -> None:
    # Shared helpers live in the package (sslviz.simulate.scenarios, sslviz.analysis.evaluation,
    # sslviz.testing): tests must run without benchmarks/ and scripts/, benchmarks without tests/.
    crossings = _crossings()
    new = {k: v for k, v in crossings.items() if k not in PENDING}
    assert not new, new
    stale = set(PENDING) - set(crossings)
    assert not stale, f"fixed, remove from PENDING: {stale}"


def _import_graph() -> dict[str, set[str]]:
    """Module -> the sslviz modules it imports anywhere (function-level imports included)."""
    modules = dict(_own_modules())
    graph: dict[str, set[str]] = {}
    for module, path in modules.items():
        targets = set()
        for imported in imported_modules(path):
            if imported in modules:
                targets.add(imported)
        # ``from sslviz.x import y`` where y is a submodule imports that submodule too.
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                for alias in node.names:
                    if f"{node.module}.{alias.name}" in modules:
                        targets.add(f"{node.module}.{alias.name}")
        graph[module] = targets - {module}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles() -> None:
    assert _cycles(_import_graph()) == []


def test_the_cycle_check_finds_a_cycle() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
