"""The public Python API: sslviz.localize, Engine, load_array, EngineConfig, log_to_rerun."""

from __future__ import annotations

import csv
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

import sslviz
from sslviz.cli import main
from sslviz.engine.localization import angular_error_deg

RECORDINGS = Path(__file__).resolve().parents[1] / "recordings"
REC = RECORDINGS / "tirot-2m-az075.wav"


def _csv_azimuths(path: Path) -> list[str]:
    with path.open(newline="") as f:
        return [row["azimuth_deg"] for row in csv.DictReader(f)]


def _assert_same_frames(a: sslviz.FrameBatch, b: sslviz.FrameBatch) -> None:
    assert len(a) == len(b)
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        np.testing.assert_array_equal(x, y, err_msg=f.name)


@pytest.mark.parametrize("mode", ["best", "paper"])
def test_localize_a_file_gives_replays_frames(tmp_path: Path, mode: str) -> None:
    frames = sslviz.localize(REC, config=mode)
    out = tmp_path / "r.csv"
    assert main(["replay", str(REC), "--mode", mode, "--csv", str(out), "--quiet"]) == 0
    expect = _csv_azimuths(out)
    got = ["" if np.isnan(a) else f"{a:.2f}" for a in frames.azimuth_deg]
    assert len(frames) == len(expect) > 300
    assert got == expect


def test_localize_samples_equals_localize_file() -> None:
    data, fs = sf.read(str(REC), dtype="float64", always_2d=True)
    array = sslviz.load_array(RECORDINGS / "tirot-2m-az075.toml")
    _assert_same_frames(sslviz.localize(data, array=array, fs=fs), sslviz.localize(REC))


def test_localize_resamples_any_rate() -> None:
    data, fs = sf.read(str(REC), dtype="float64", always_2d=True)
    # 48 kHz by repeating each sample: the estimate must still point at the source (75 deg).
    frames = sslviz.localize(np.repeat(data, 3, axis=0), array="triangle-20cm", fs=3 * fs)
    az = frames.azimuth_deg[frames.active]
    assert np.median(angular_error_deg(az, 75.0)) < 5.0


def test_engine_streams_blocks_as_localize() -> None:
    data, fs = sf.read(str(REC), dtype="float64", always_2d=True)
    array = sslviz.load_array("triangle-20cm")
    engine = sslviz.Engine(array, sslviz.EngineConfig.best())
    cuts = [0, 1, 777, 4096, 20000, data.shape[0]]
    streamed = sslviz.FrameBatch.concatenate(
        [engine.process(data[a:b]) for a, b in zip(cuts, cuts[1:], strict=False)]
    )
    _assert_same_frames(streamed, sslviz.localize(data, array=array, fs=fs))
    assert isinstance(streamed[3], sslviz.FrameResult)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"fs": 16000}, r"need fs= \(Hz\) and array="),
        ({"array": "triangle-20cm"}, r"need fs= \(Hz\) and array="),
        ({"array": "triangle-20cm", "fs": 0}, "fs must be a positive"),
        ({"array": "triangle-20cm", "fs": 16000, "config": "fast"}, "unknown mode 'fast'"),
        ({"array": "respeaker-usb-v2", "fs": 16000}, "needs 6"),
    ],
)
def test_localize_rejects_bad_samples(kwargs: dict, message: str) -> None:
    with pytest.raises(sslviz.SslvizError, match=message):
        sslviz.localize(np.zeros((16000, 3)), **kwargs)


def test_localize_rejects_non_finite_and_wrong_shapes() -> None:
    bad = np.zeros((16000, 3))
    bad[5, 1] = np.nan
    with pytest.raises(sslviz.SslvizError, match="NaN or inf"):
        sslviz.localize(bad, array="triangle-20cm", fs=16000)
    with pytest.raises(sslviz.SslvizError, match=r"\(n_samples, n_channels\)"):
        sslviz.localize(np.zeros(16000), array="triangle-20cm", fs=16000)
    with pytest.raises(sslviz.SslvizError, match="fewer samples than one frame"):
        sslviz.localize(np.zeros((100, 3)), array="triangle-20cm", fs=16000)


def test_localize_a_file_without_sidecar_needs_an_array(tmp_path: Path) -> None:
    wav = tmp_path / "bare.wav"
    sf.write(str(wav), np.random.default_rng(0).standard_normal((16000, 3)) * 0.1, 16000)
    with pytest.raises(sslviz.SslvizError, match="give array="):
        sslviz.localize(wav)
    assert len(sslviz.localize(wav, array="triangle-20cm")) > 0


def test_log_to_rerun_writes_the_frames(tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    frames = sslviz.localize(REC)
    rrd = tmp_path / "api.rrd"
    sslviz.log_to_rerun(frames, "triangle-20cm", save=rrd, truth_deg=75.0)
    logged = {}
    for chunk in RrdReader(rrd).stream().to_chunks():
        rb = chunk.to_record_batch()
        if chunk.entity_path == "/azimuth/estimate" and "frame" in rb.schema.names:
            column = rb.column("Scalars:scalars").to_pylist()
            logged.update(zip(rb.column("frame").to_pylist(), column, strict=True))
    assert len(logged) == int(np.sum(~np.isnan(frames.azimuth_deg)))
    k = int(np.flatnonzero(~np.isnan(frames.azimuth_deg))[10])
    assert logged[int(frames.frame_index[k])] == pytest.approx([frames.azimuth_deg[k]])


def test_import_sslviz_is_cheap() -> None:
    code = (
        "import sys, sslviz\n"
        "assert 'numpy' not in sys.modules, 'import sslviz loaded numpy'\n"
        "assert sslviz.load_array('triangle-20cm').n_mics == 3\n"
        "assert 'rerun' not in sys.modules\n"
        "print(sorted(sslviz.__all__))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "localize" in out.stdout and "log_to_rerun" in out.stdout


def test_localize_scales_integer_samples_as_libsndfile_reads_them() -> None:
    as_int, fs = sf.read(str(REC), dtype="int16", always_2d=True)
    array = sslviz.load_array(RECORDINGS / "tirot-2m-az075.toml")
    _assert_same_frames(sslviz.localize(as_int, array=array, fs=fs), sslviz.localize(REC))


@pytest.mark.parametrize(
    ("samples", "fs", "message"),
    [
        ([[0.0, 0.0, 0.0]] * 100, "x", "fs must be a positive whole number"),
        (np.zeros((16000, 3)), 16000.5, "fs must be a positive whole number"),
        (np.zeros((16000, 3), dtype=np.uint8), 16000, "float or signed integers, not uint8"),
        ([["a", "b", "c"]] * 100, 16000, "float or signed integers"),
    ],
)
def test_localize_rejects_bad_rates_and_sample_types(
    samples: object, fs: object, message: str
) -> None:
    with pytest.raises(sslviz.SslvizError, match=message):
        sslviz.localize(samples, array="triangle-20cm", fs=fs)  # type: ignore[arg-type]


def test_localize_a_file_shorter_than_a_frame_is_an_error(tmp_path: Path) -> None:
    wav = tmp_path / "short.wav"
    sf.write(str(wav), np.random.default_rng(0).standard_normal((300, 3)) * 0.1, 16000)
    with pytest.raises(sslviz.SslvizError, match="shorter than one frame"):
        sslviz.localize(wav, array="triangle-20cm")


def test_engine_rejects_blocks_of_input_channels() -> None:
    engine = sslviz.Engine(sslviz.load_array("respeaker-usb-v2"))  # 4 mics on 6 channels
    with pytest.raises(sslviz.SslvizError, match=r"\(n_samples, 4 mics\), got shape \(512, 6\)"):
        engine.process(np.zeros((512, 6)))


def test_log_to_rerun_refuses_frames_of_another_array(tmp_path: Path) -> None:
    frames = sslviz.localize(REC)
    with pytest.raises(sslviz.SslvizError, match="not computed with array 'square-4mic-10cm'"):
        sslviz.log_to_rerun(frames, "square-4mic-10cm", save=tmp_path / "x.rrd")
    with pytest.raises(sslviz.SslvizError, match="delay states"):
        sslviz.log_to_rerun(frames, "triangle-20cm", "paper", save=tmp_path / "x.rrd")
    assert not (tmp_path / "x.rrd").exists()
