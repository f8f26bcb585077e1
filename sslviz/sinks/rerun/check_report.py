"""The check report as the markdown document logged at ``check/report``."""

from __future__ import annotations

import numpy as np

from sslviz.analysis.check.report import CheckReport, CheckResult
from sslviz.engine.geometry import ArrayGeometry


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.3g}"


def report_markdown(
    report: CheckReport, geometry: ArrayGeometry, source_name: str | None = None
) -> str:
    """The report as a markdown document: verdict, the fix, one row per check, a legend."""
    verdict = "nothing wrong found" if report.ok else f"{len(report.problems)} problem(s)"
    lines = [
        f"# sslviz check: {verdict}",
        "",
        f"- recording: `{source_name}`" if source_name else "- recording: (samples)",
        f"- array: {geometry.describe()}, WAV channels {list(geometry.channels)}",
        f"- {report.duration_s:.1f} s analysed, {report.n_confident_frames} confident frames",
    ]
    if report.fix is not None:
        lines += ["", "## Fix (`--fix OUT.toml` writes it)", "", "```toml", "[array]"]
        lines.append(f"channels = {list(report.fix.channels)}")
        mics = ", ".join(
            "[" + ", ".join(f"{v:.5f}" for v in row) + "]" for row in np.asarray(report.fix.mics_m)
        )
        lines += [f"mics = [{mics}]", "```"]
    lines += [
        "",
        "## Checks",
        "",
        "| check | status | channels | value | threshold | unit | message |",
        "|---|---|---|---|---|---|---|",
    ]
    order = {"fail": 0, "warn": 1, "ok": 2}
    lines += [_result_row(r) for r in sorted(report.results, key=lambda r: order[r.status])]
    lines += [
        "",
        "Charts: one bar per WAV channel, red where its check warns or fails; pair i-j "
        "(mics i and j): histogram of the confident frames' delays, the physical limit "
        "+-d/c in red; assignment fit: RMS residual of the declared channels (orange), the "
        "best (green), the others tried (gray); top view: declared mics (orange), the fix "
        "(green), where a channel moves (red).",
    ]
    return "\n".join(lines) + "\n"


def _result_row(r: CheckResult) -> str:
    status = {"fail": "**FAIL**", "warn": "*warn*", "ok": "ok"}[r.status]
    chans = ", ".join(str(c) for c in r.channels) or "-"
    message = r.message.replace("|", "\\|").replace("\n", " ")
    return (
        f"| {r.check} | {status} | {chans} | {_fmt(r.value)} | {_fmt(r.threshold)} "
        f"| {r.unit} | {message} |"
    )
