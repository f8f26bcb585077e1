"""``sslviz check --save``: the .rrd holds the report, per-channel figures, delay histograms
with the physical limits, the assignment fit and the array (read back with RrdReader)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import soundfile as sf
from rerun.chunk import RrdReader
from test_rerun_sink import blueprint_view_names

from sslviz.analysis.check.report import (
    ArrayFix,
    ChannelStats,
    CheckReport,
    CheckResult,
    DelayStats,
    OrderFit,
)
from sslviz.cli import main
from sslviz.engine.geometry import ArrayGeometry
from sslviz.sinks.rerun.check import save_check
from sslviz.sinks.rerun.check_paths import CHANNEL_FIGURES, HIST_BIN_SAMPLES, CheckPaths
from sslviz.sinks.rerun.check_report import report_markdown
from sslviz.sinks.rerun.options import RerunOptions

# ReSpeaker-like: 4 mics on WAV channels 1..4 of 6.
POSITIONS = np.array([[0.032, 0, 0], [0, 0.032, 0], [-0.032, 0, 0], [0, -0.032, 0]])
GEOMETRY = ArrayGeometry(POSITIONS, name="resp", channels=(1, 2, 3, 4), n_input_channels=6)


def synthetic_report(with_fix: bool = True, with_delays: bool = True) -> CheckReport:
    """A report that found channels 2 and 4 swapped and channel 3 quiet."""
    rng = np.random.default_rng(0)
    n_frames, pairs = 50, GEOMETRY.pairs
    delays = rng.normal(0.0, 1.0, (n_frames, len(pairs)))
    delays[:, 0] = 7.0  # pair 0-1: beyond its limit in every frame
    confident = np.ones((n_frames, len(pairs)), dtype=bool)
    confident[::5] = False
    channels = ChannelStats(
        channels=GEOMETRY.channels,
        level_db=np.array([-20.0, -20.5, -32.0, -19.8]),
        level_rel_db=np.array([0.2, -0.2, -12.0, 0.3]),
        clipping_pct=np.array([0.0, 0.0, 0.0, 0.01]),
        dc_pct=np.array([0.01, 0.02, 0.0, 0.01]),
        hum_db=np.array([-40.0, -41.0, -39.0, -42.0]),
        negative_share=np.array([0.0, 0.1, 0.0, 0.05]),
        mix_r2=np.array([0.2, 0.3, 0.25, 0.2]),
    )
    stats = DelayStats(
        sample_rate_hz=16000.0,
        pairs=pairs,
        frame_time_s=np.arange(n_frames) * 0.016,
        delay_samples=delays,
        peak=np.full((n_frames, len(pairs)), 0.5),
        confident=confident,
        limit_samples=GEOMETRY.max_delay_samples(16000.0, 343.0),
        search_samples=8.0,
    )
    order = OrderFit(
        declared_residual_samples=1.8,
        best_residual_samples=0.3,
        best_channels=(1, 4, 3, 2),
        candidates=(((1, 4, 3, 2), 0.3), ((2, 3, 4, 1), 1.2), ((1, 2, 3, 4), 1.8)),
        indistinguishable=8,
        n_assignments=24,
        scale=1.0,
    )
    results = (
        CheckResult("dead", "ok", (), None, -30.0, "dB", "no dead channel"),
        CheckResult("gain", "warn", (3,), -12.0, -6.0, "dB", "channel 3 is 12 dB quieter | check"),
        CheckResult(
            "channel_order", "fail", (2, 4), 1.8, 0.6, "samples", "channels 2 and 4 look swapped"
        ),
    )
    fix = ArrayFix((1, 4, 3, 2), POSITIONS.copy()) if with_fix else None
    return CheckReport(
        results,
        fix,
        channels,
        stats if with_delays else None,
        order if with_delays else None,
        duration_s=6.0,
        n_confident_frames=40,
    )


def read_rrd(path: Path) -> dict[str, list[pa.RecordBatch]]:
    out: dict[str, list[pa.RecordBatch]] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        out.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    return out


def column(store: dict[str, list[pa.RecordBatch]], path: str, component: str) -> list:
    values = []
    for rb in store[path]:
        if component in rb.schema.names:
            values += [v for v in rb.column(component).to_pylist() if v is not None]
    assert values, f"{path} has no {component}"
    return values


def bars(store: dict[str, list[pa.RecordBatch]], path: str) -> tuple[np.ndarray, np.ndarray]:
    """(abscissa, values) of the BarChart on ``path``."""

    def tensor(component: str) -> np.ndarray:
        cell = column(store, path, component)[0][0]  # TensorData: shape, names, buffer
        return np.asarray(cell["buffer"], dtype=np.float64)

    return tensor("BarChart:abscissa"), tensor("BarChart:values")


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, CheckReport]:
    path = tmp_path_factory.mktemp("check") / "check.rrd"
    report = synthetic_report()
    save_check(RerunOptions(save=path), report, GEOMETRY, source_name="rec.wav")
    return path, report


def test_entities_are_the_ones_check_paths_spell(saved) -> None:
    path, report = saved
    store = read_rrd(path)
    p = CheckPaths()
    expected = {p.report, p.array_top, p.array_forward, p.array_declared}
    expected |= {p.array_moves, p.fit_bars("declared"), p.fit_bars("best"), p.fit_bars("others")}
    for fig in CHANNEL_FIGURES:
        expected.add(p.channel_bars(fig.field, flagged=False))
    expected.add(p.channel_bars("level_rel_db", flagged=True))  # channel 3 is quiet
    expected.add(p.confident_pairs)
    for label in GEOMETRY.pair_labels:
        expected |= {p.pair_histogram(label), p.pair_limit(label), p.pair_delays(label)}
    logged = {e for e in store if not e.startswith("/__")}
    assert logged == expected
    # Everything is static but the delays and confident pairs over time (replay's audio_time).
    for chunk in RrdReader(path).stream().to_chunks():
        timelines = set(chunk.timeline_names)
        temporal = chunk.entity_path.startswith(p.delays + "/") or (
            chunk.entity_path == p.confident_pairs
        )
        assert timelines == ({"audio_time"} if temporal else set()) or not timelines


def test_delays_over_time_are_the_confident_frames(saved) -> None:
    path, report = saved
    store = read_rrd(path)
    counts = [
        v[0]
        for rb in store[CheckPaths().confident_pairs]
        if "Scalars:scalars" in rb.schema.names
        for v in rb.column("Scalars:scalars").to_pylist()
    ]
    assert len(counts) == report.delays.confident.shape[0]
    assert sorted(counts) == sorted(report.delays.confident.sum(axis=1).tolist())
    for k, label in enumerate(GEOMETRY.pair_labels):
        ns, values = [], []
        for rb in store[CheckPaths().pair_delays(label)]:
            if "audio_time" in rb.schema.names and "Scalars:scalars" in rb.schema.names:
                ns += rb.column("audio_time").cast("int64").to_pylist()
                values += [v[0] for v in rb.column("Scalars:scalars").to_pylist()]
        sel = report.delays.confident[:, k]
        order = np.argsort(ns)
        np.testing.assert_allclose(np.array(values)[order], report.delays.delay_samples[sel, k])
        np.testing.assert_array_equal(
            np.array(ns)[order], np.round(report.delays.frame_time_s[sel] * 1e9).astype(np.int64)
        )


def test_report_document_lists_every_check_and_the_fix(saved) -> None:
    path, report = saved
    text = column(read_rrd(path), CheckPaths().report, "TextDocument:text")[0][0]
    assert text == report_markdown(report, GEOMETRY, "rec.wav")
    assert "2 problem(s)" in text and "`rec.wav`" in text
    lines = text.splitlines()
    rows = [line for line in lines if line.startswith("| ") and not line.startswith("| check")]
    assert [row.split("|")[1].strip() for row in rows] == ["channel_order", "gain", "dead"]
    assert "| 2, 4 |" in rows[0] and "**FAIL**" in rows[0]
    assert "\\| check" in rows[1]  # a | in a message does not break the table
    assert "channels = [1, 4, 3, 2]" in text and "mics = [[0.03200, 0.00000" in text


def test_level_bars_split_flagged_channels(saved) -> None:
    path, _ = saved
    store = read_rrd(path)
    p = CheckPaths()
    x_ok, y_ok = bars(store, p.channel_bars("level_rel_db", flagged=False))
    x_bad, y_bad = bars(store, p.channel_bars("level_rel_db", flagged=True))
    np.testing.assert_array_equal(x_ok, [1, 2, 4])
    np.testing.assert_allclose(y_ok, [0.2, -0.2, 0.3], rtol=1e-6)
    np.testing.assert_array_equal(x_bad, [3])
    np.testing.assert_allclose(y_bad, [-12.0])
    x_dc, y_dc = bars(store, p.channel_bars("dc_pct", flagged=False))
    np.testing.assert_array_equal(x_dc, [1, 2, 3, 4])
    np.testing.assert_allclose(y_dc, [0.01, 0.02, 0.0, 0.01], rtol=1e-6)


def test_histograms_count_confident_frames_and_draw_the_limits(saved) -> None:
    path, report = saved
    store = read_rrd(path)
    p = CheckPaths()
    assert report.delays is not None
    for k, label in enumerate(GEOMETRY.pair_labels):
        centres, counts = bars(store, p.pair_histogram(label))
        assert counts.sum() == report.delays.confident[:, k].sum() == 40
        np.testing.assert_allclose(np.diff(centres), HIST_BIN_SAMPLES, rtol=1e-5)
        x_lim, y_lim = bars(store, p.pair_limit(label))
        limit = report.delays.limit_samples[k]
        np.testing.assert_allclose(x_lim, [-limit, limit], rtol=1e-6)
        assert y_lim[0] == counts.max()
    centres, counts = bars(store, p.pair_histogram("0-1"))
    assert centres[np.argmax(counts)] == pytest.approx(7.0, abs=HIST_BIN_SAMPLES)


def test_fit_and_array_views(saved) -> None:
    path, _ = saved
    store = read_rrd(path)
    p = CheckPaths()
    assert bars(store, p.fit_bars("declared"))[1].tolist() == pytest.approx([1.8])
    assert bars(store, p.fit_bars("best"))[1].tolist() == pytest.approx([0.3])
    assert bars(store, p.fit_bars("others"))[1].tolist() == pytest.approx([1.2, 1.8])
    # The fix keeps the positions: each declared mic says which channel the fix reads there.
    labels = column(store, p.array_declared, "Points2D:labels")[0]
    assert labels == ["mic 0 = ch 1", "mic 1 = ch 2 → ch 4", "mic 2 = ch 3", "mic 3 = ch 4 → ch 2"]
    assert p.array_fix not in store
    # Channels 2 and 4 (at +-y) trade places; 1 and 3 stay.
    vectors = np.array(column(store, p.array_moves, "Arrows2D:vectors")[0])
    assert vectors.shape == (2, 2)
    np.testing.assert_allclose(np.abs(vectors), [[0.0, 0.064], [0.0, 0.064]], atol=1e-6)


def test_a_report_without_delays_or_fix_still_saves(tmp_path: Path) -> None:
    path = tmp_path / "quiet.rrd"
    save_check(RerunOptions(save=path), synthetic_report(False, False), GEOMETRY)
    store = read_rrd(path)
    p = CheckPaths()
    assert p.report in store and p.array_declared in store
    assert not any(e.startswith(p.root + "/pairs") or e.startswith(p.fit) for e in store)
    assert p.array_fix not in store
    assert list(tmp_path.iterdir()) == [path]  # the temporary file was renamed onto it


def test_blueprint_is_saved_with_the_recording(saved) -> None:
    path, _ = saved
    names = blueprint_view_names(path)
    assert "report" in names
    assert sum(n.startswith("pair ") for n in names) == GEOMETRY.n_pairs
    assert "pair 0-1 (ch 1, 2): delay" in names
    assert any(n.startswith("assignment fit") for n in names)


def test_sslviz_check_save_writes_the_report_of_the_run(tmp_path: Path) -> None:
    root = Path(__file__).resolve().parents[1] / "recordings"
    x, fs = sf.read(root / "tirot-1m-az030.wav", always_2d=True)
    wav = tmp_path / "swapped.wav"
    sf.write(wav, x[: 4 * fs, [0, 2, 1]], fs, subtype="PCM_16")
    shutil.copy(root / "tirot-1m-az030.toml", tmp_path / "swapped.toml")
    out, js = tmp_path / "check.rrd", tmp_path / "check.json"
    status = main(["check", str(wav), "--save", str(out), "--json", str(js), "--quiet"])
    problems = json.loads(js.read_text())["problems"]
    assert status == (1 if problems else 0)
    text = column(read_rrd(out), CheckPaths().report, "TextDocument:text")[0][0]
    assert "`" + str(wav) + "`" in text
    for p in problems:
        assert f"| {p['check']} | {'**FAIL**' if p['status'] == 'fail' else '*warn*'} |" in text
    # --save never lands on an input.
    before = wav.read_bytes()
    assert main(["check", str(wav), "--save", str(wav)]) == 2
    assert wav.read_bytes() == before


def test_a_fix_that_moves_mics_draws_them_apart(tmp_path: Path) -> None:
    rotated = POSITIONS @ np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]) * 0.5
    report = synthetic_report()
    report = CheckReport(
        report.results,
        ArrayFix((1, 2, 3, 4), rotated),
        report.channels,
        report.delays,
        report.order,
    )
    path = tmp_path / "rot.rrd"
    save_check(RerunOptions(save=path), report, GEOMETRY)
    store = read_rrd(path)
    p = CheckPaths()
    assert column(store, p.array_fix, "Points2D:labels")[0] == [
        f"fix: ch {c}" for c in (1, 2, 3, 4)
    ]
    points = np.array(column(store, p.array_fix, "Points2D:positions")[0])
    np.testing.assert_allclose(points, rotated[:, :2], atol=1e-6)
    assert len(column(store, p.array_moves, "Arrows2D:vectors")[0]) == 4
