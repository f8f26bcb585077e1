"""``sslviz check``: what is wrong with the array, the channels or the recording.

The recording's array and truth are resolved as replay resolves them (``--array``, else the
sidecar, else the default preset; ``--truth AZ`` over the sidecar's ``[truth]``), the checks
run (:func:`sslviz.analysis.check.run.run_checks`), and the report is one line per check.
``--json`` and ``--fix`` are checked before anything is read and written through a temporary
file renamed at the end (:mod:`sslviz.sinks.atomic`), never onto an input.

``--save`` (a Rerun recording of the check) plugs in as a :class:`CheckSink`: ``run_check``
calls each sink given with the report once it is complete.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from sslviz.analysis.check.report import CheckReport, CheckResult
from sslviz.analysis.check.run import run_checks
from sslviz.app.outputs import Named, check_outputs, engine_inputs, quiet_on_closed_pipe
from sslviz.app.setup import EngineRequest, check_recording, resolve_array, resolve_config
from sslviz.engine.geometry import ArrayGeometry
from sslviz.errors import SslvizError, printable
from sslviz.files.array import NOTES as ARRAY_NOTES
from sslviz.files.array import array_table
from sslviz.files.sidecar import load_sidecar, sidecar_path
from sslviz.files.toml import table_text
from sslviz.files.truth import Truth
from sslviz.sinks.atomic import ReplacedFile
from sslviz.sources.wav import WavInfo, open_wav, read_blocks

READ_BLOCK = 1 << 16


@dataclass(frozen=True)
class CheckRequest:
    """``sslviz check REC.wav [--array A] [--truth AZ] [--json OUT] [--fix OUT]``."""

    recording: Path
    array: str | None = None
    truth_deg: float | None = None
    json_path: Path | None = None
    fix_path: Path | None = None
    quiet: bool = False
    save_path: Path | None = None  # --save: a Rerun recording of the check


@dataclass(frozen=True)
class CheckSetup:
    """What the check ran on: the recording, the array, the truth (None: no direction)."""

    source: WavInfo
    geometry: ArrayGeometry
    truth: Truth | None
    speed_of_sound_m_s: float


class CheckSink(Protocol):
    """Where a finished check goes besides the terminal (e.g. a Rerun recording)."""

    def __call__(self, report: CheckReport, setup: CheckSetup, audio: np.ndarray) -> None: ...


def run_check(request: CheckRequest, sinks: Sequence[CheckSink] = ()) -> int:
    """``sslviz check``: 0 when nothing is wrong, 1 when a problem is found (errors raise
    :class:`SslvizError`, exit 2)."""
    if request.save_path is not None:
        sinks = [*sinks, _rerun_sink(request.save_path)]
    return quiet_on_closed_pipe(lambda: _check(request, sinks))


def _rerun_sink(path: Path) -> CheckSink:
    """``--save``: the check as a Rerun recording (rerun imported only then)."""

    def save(report: CheckReport, setup: CheckSetup, audio: np.ndarray) -> None:
        from sslviz.sinks.rerun.check import save_check
        from sslviz.sinks.rerun.options import RerunOptions

        save_check(RerunOptions(save=path), report, setup.geometry, source_name=setup.source.name)

    return save


def resolve_check(request: CheckRequest) -> CheckSetup:
    """Open the recording and its sidecar; pick the array, the truth and the speed of sound."""
    info = open_wav(request.recording)
    meta = load_sidecar(request.recording)
    engine = EngineRequest(array=request.array)
    geometry = resolve_array(engine, meta)
    config = resolve_config(engine, meta)
    info = check_recording(info, geometry, config)
    truth = meta.truth if meta is not None else None
    if request.truth_deg is not None:
        if not math.isfinite(request.truth_deg):
            raise SslvizError(
                f"--truth must be a finite azimuth in degrees, got {request.truth_deg}"
            )
        truth = Truth.static(request.truth_deg)
    return CheckSetup(info, geometry, truth, config.speed_of_sound_m_s)


def check_check_outputs(request: CheckRequest) -> None:
    """``--json`` and ``--fix`` against the recording, its sidecar, the array file and each
    other."""
    inputs = [
        Named(Path(request.recording), "the input recording"),
        Named(sidecar_path(request.recording), "the recording's sidecar"),
        *engine_inputs(EngineRequest(array=request.array)),
    ]
    outputs = []
    if request.json_path is not None:
        outputs.append(Named(Path(request.json_path), "--json"))
    if request.fix_path is not None:
        outputs.append(Named(Path(request.fix_path), "--fix"))
    if request.save_path is not None:
        outputs.append(Named(Path(request.save_path), "--save"))
    check_outputs(outputs, inputs)


def _check(request: CheckRequest, sinks: Sequence[CheckSink]) -> int:
    setup = resolve_check(request)
    check_check_outputs(request)
    info, geometry = setup.source, setup.geometry
    audio = np.concatenate(list(read_blocks(info, READ_BLOCK)), axis=0)
    expected = _expected_rate(request)
    truth_fn: Callable[[np.ndarray], np.ndarray] | None = (
        setup.truth.azimuth_at if setup.truth is not None else None
    )
    report = run_checks(
        audio,
        info.sample_rate_hz,
        geometry,
        truth_deg=truth_fn,
        speed_of_sound_m_s=setup.speed_of_sound_m_s,
        expected_rate_hz=expected,
    )
    for sink in sinks:
        sink(report, setup, audio)
    if request.json_path is not None:
        _write(request.json_path, json.dumps(report_json(report), indent=2) + "\n")
    if request.fix_path is not None:
        _write(request.fix_path, fix_toml(report, geometry))
    lines = [] if request.quiet else [_banner(setup)]
    lines += [format_result(r) for r in report.results]
    lines.append(_verdict(report, request))
    print("\n".join(printable(line) for line in lines), flush=True)
    return 0 if report.ok else 1


def _expected_rate(request: CheckRequest) -> int | None:
    """The rate the sidecar's ``[recording]`` says it was captured at (``sslviz live``)."""
    meta = load_sidecar(request.recording)
    rate = meta.recording.get("sample_rate_hz") if meta is not None else None
    return rate if isinstance(rate, int) and not isinstance(rate, bool) else None


def _banner(setup: CheckSetup) -> str:
    info = setup.source
    truth = setup.truth.describe() if setup.truth is not None else "none (give --truth AZ)"
    return (
        f"sslviz check: {info.file_name}: {info.duration_s:.1f} s, {info.n_channels} ch at "
        f"{info.sample_rate_hz} Hz; array {setup.geometry.describe()}, channels "
        f"{list(setup.geometry.channels)}; truth {truth}"
    )


def format_result(result: CheckResult) -> str:
    """One line: ``fail  channel_order   0.93 samples (threshold 0.5): message``."""
    figure = "" if result.value is None else f"{_figure(result.value)} {result.unit}".strip()
    if result.threshold is not None:
        figure += f" (threshold {_figure(result.threshold)})" if figure else ""
    return f"{result.status:<4}  {result.check:<14}  {figure}: {result.message}".replace(
        "  : ", "  "
    )


def _figure(value: float) -> str:
    return f"{value:.3g}" if abs(value) < 100 else f"{value:.0f}"


def _verdict(report: CheckReport, request: CheckRequest) -> str:
    if report.ok:
        return "check: ok, nothing wrong found"
    names = ", ".join(sorted({p.check for p in report.problems}))
    tail = ""
    if report.fix is not None:
        tail = f"; corrected channels {list(report.fix.channels)}"
        if request.fix_path is not None:
            tail += f" written to {request.fix_path} (sslviz replay --array {request.fix_path})"
        else:
            tail += " (--fix OUT.toml writes the corrected array)"
    return f"check: {len(report.problems)} problem(s): {names}{tail}"


def report_json(report: CheckReport) -> dict[str, Any]:
    """``{"ok", "problems": [{"check", "status", "channels", "message"}], "fix"}``."""
    fix = None
    if report.fix is not None:
        fix = {
            "channels": [int(c) for c in report.fix.channels],
            "mics": [[float(v) for v in row] for row in np.asarray(report.fix.mics_m)],
        }
    return {
        "ok": report.ok,
        "problems": [
            {
                "check": p.check,
                "status": p.status,
                "channels": [int(c) for c in p.channels],
                "message": p.message,
            }
            for p in report.problems
        ],
        "fix": fix,
    }


def fixed_geometry(report: CheckReport, geometry: ArrayGeometry) -> ArrayGeometry:
    """The declared array with the fix applied (the declared one when there is no fix)."""
    if report.fix is None:
        return geometry
    return ArrayGeometry(
        positions_m=np.asarray(report.fix.mics_m),
        name=f"{geometry.name}-checked",
        channels=report.fix.channels,
        n_input_channels=geometry.n_input_channels,
        description=f"{geometry.name} as corrected by sslviz check",
    )


def fix_toml(report: CheckReport, geometry: ArrayGeometry) -> str:
    """An array file (``[array]``) that ``sslviz replay --array`` reads."""
    fixed = fixed_geometry(report, geometry)
    header = (
        "# sslviz array file written by sslviz check"
        + ("" if report.fix is not None else " (nothing to fix: the declared array)")
        + "\n"
    )
    return header + table_text("array", array_table(fixed), "--fix", ARRAY_NOTES)


def _write(path: Path, text: str) -> None:
    out = ReplacedFile(path)
    try:
        with out.open_text() as f:
            f.write(text)
        out.commit()
    except OSError as exc:  # a full disk (/dev/full), a vanished folder: one line, exit 2
        out.discard()
        raise SslvizError(f"{path}: cannot write: {exc.strerror or exc}") from None
    except BaseException:
        out.discard()
        raise
