"""Recording sidecars and array files: reading, writing, round trips (sslviz.files.sidecar)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from sidecar_files import GOOD_ARRAY, SPEC_EXAMPLE, expect_error, write_toml

from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.errors import SslvizError
from sslviz.files.engine_table import engine_toml
from sslviz.files.presets import DEFAULT_PRESET, load_array
from sslviz.files.sidecar import RecordingMeta, load_sidecar, read_toml, write_sidecar
from sslviz.files.truth import Truth


def test_reads_the_documented_example(tmp_path):
    path = write_toml(tmp_path, "example.toml", SPEC_EXAMPLE)
    meta = read_toml(path)
    assert isinstance(meta, RecordingMeta)
    assert meta.path == path
    assert meta.array is not None
    np.testing.assert_array_equal(
        meta.array.positions_m,
        [[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]],
    )
    assert meta.array.channels == (0, 1, 2)
    assert meta.array.n_input_channels == 3
    assert meta.truth == Truth.static(30.0)
    assert meta.engine is None
    assert meta.recording == {}


def test_reads_the_documented_example_with_a_track(tmp_path):
    text = SPEC_EXAMPLE.replace("azimuth_deg = 30.0", "# azimuth_deg = 30.0").replace(
        "# track = ", "track = "
    )
    meta = read_toml(write_toml(tmp_path, "moving.toml", text))
    assert meta.truth == Truth.moving([(0.0, -70.0), (6.5, 60.0)])
    assert not meta.truth.is_static


def test_engine_table_is_kept_and_overlays_a_base(tmp_path):
    text = GOOD_ARRAY + '\n[engine]\nhop_samples = 128\nweighting = "phat"\n'
    meta = read_toml(write_toml(tmp_path, "eng.toml", text))
    assert meta.engine == {"hop_samples": 128, "weighting": "phat"}
    config = meta.engine_config(EngineConfig.paper())
    assert config.hop_samples == 128
    assert config.weighting == "phat"
    assert config.likelihood == EngineConfig.paper().likelihood
    # without [engine] the base comes back unchanged
    plain = read_toml(write_toml(tmp_path, "plain.toml", GOOD_ARRAY))
    assert plain.engine_config(EngineConfig.paper()) == EngineConfig.paper()


def test_recording_table_is_kept_as_a_dict(tmp_path):
    text = GOOD_ARRAY + '\n[recording]\ndevice = "ReSpeaker 4 Mic Array"\nsample_rate_hz = 16000\n'
    meta = read_toml(write_toml(tmp_path, "live.toml", text))
    assert meta.recording == {"device": "ReSpeaker 4 Mic Array", "sample_rate_hz": 16000}


def test_sidecar_without_array_table_is_read_with_array_none(tmp_path):
    meta = read_toml(write_toml(tmp_path, "truth-only.toml", "[truth]\nazimuth_deg = -45\n"))
    assert meta.array is None
    assert meta.truth == Truth.static(-45.0)


def test_load_sidecar_is_none_without_a_toml(tmp_path):
    wav = tmp_path / "quiet.wav"
    wav.write_bytes(b"")
    assert load_sidecar(wav) is None


# ------------------------------------------------------------------------------------------
# Writing: round trip
# ------------------------------------------------------------------------------------------


def test_sidecar_round_trip_static_truth(tmp_path):
    geometry = ArrayGeometry(
        positions_m=np.array([[0.1, 0.2, 0.0], [-0.3, 1e-5, 0.05], [1 / 3, -2 / 7, 0.0]]),
        name='my "odd" array',
        channels=(5, 0, 2),
        n_input_channels=8,
        description="line 1\nline 2 with \\ and \t",
    )
    truth = Truth.static(-123.456)
    recording = {
        "device": "USB Audio #2 \u00e9",
        "sample_rate_hz": 48000,
        "gain_db": -3.5,
        "clipped": False,
        "levels": [1, 2.5, -3],
        "started": "2024-05-01T12:00:00",
        "device info": {"hostapi": "ALSA", "index": 3},
        "numpy_rate": np.float64(44100.0),
    }
    wav = tmp_path / "take1.wav"
    write_sidecar(tmp_path / "take1.toml", geometry, truth, recording)
    meta = load_sidecar(wav)
    assert meta is not None
    assert meta.path == tmp_path / "take1.toml"
    np.testing.assert_array_equal(meta.array.positions_m, geometry.positions_m)
    assert meta.array.channels == (5, 0, 2)
    assert meta.array.n_input_channels == 8
    assert meta.array.name == geometry.name
    assert meta.array.description == geometry.description
    assert meta.truth == truth
    expected = dict(recording, numpy_rate=44100.0)
    assert meta.recording == expected


def test_sidecar_round_trip_track_and_no_truth(tmp_path):
    geometry = load_array("respeaker-6mic")
    track = Truth.moving([(0.0, -70.0), (1.25, 179.5), (6.5, 60.0)])
    write_sidecar(tmp_path / "a.toml", geometry, track)
    meta = load_sidecar(tmp_path / "a.wav")
    assert meta.truth == track
    np.testing.assert_array_equal(meta.array.positions_m, geometry.positions_m)
    assert meta.array.channels == geometry.channels
    assert meta.array.n_input_channels == 8

    write_sidecar(tmp_path / "b.toml", geometry)
    meta = load_sidecar(tmp_path / "b.wav")
    assert meta.truth is None
    assert meta.recording == {}


def test_written_sidecar_uses_the_documented_keys(tmp_path):
    g = load_array(DEFAULT_PRESET)
    path = tmp_path / "doc.toml"
    write_sidecar(path, g, Truth.static(30.0), {"device": "x"})
    data = tomllib.loads(path.read_text())
    assert set(data) == {"array", "truth", "recording"}
    assert set(data["array"]) == {"name", "description", "mics", "channels", "n_channels"}
    assert data["array"]["mics"] == g.positions_m.tolist()
    assert data["truth"] == {"azimuth_deg": 30.0}


@pytest.mark.parametrize(
    "truth",
    [
        Truth(azimuth_deg=-123.456, speech_s=((0.25, 1.5), (2, 3.125))),
        Truth(track=((0.0, -70.0), (1.25, 179.5), (6.5, 60.0)), speech_s=((0.0, 6.5),)),
    ],
    ids=["static", "moving"],
)
def test_sidecar_round_trip_with_every_table(tmp_path, truth):
    geometry = ArrayGeometry(
        positions_m=np.array([[0.1, 0.2, 0.0], [-0.3, 1e-5, 0.05], [1 / 3, -2 / 7, 0.0]]),
        name="Mic \u00e9t\u00e9 \u201cquoted\u201d",
        channels=(5, 0, 2),
        n_input_channels=8,
    )
    engine = EngineConfig.best(hop_samples=128, weighting="phat", band_hz=(100.0, 7000.5))
    recording = {
        "source": "sslviz live",
        "device": "R\u00f8de NT-USB \u2014 \u30de\u30a4\u30af (hw:2,0)",
        "hostapi": 'ALSA "default"\t\\',
        "device_index": np.int64(3),
        "channels": 8,
        "gain_db": -3.5,
        "levels": (1, 2.5, -3),
        "clipped": np.bool_(True),
        "engine_config": None,
        "info": {"serial": None, "firmware": "1.2", "rates": [16000, 48000]},
        "path": Path("/tmp/x y/take.wav"),
    }
    path = tmp_path / "take.toml"
    write_sidecar(path, geometry, truth, recording, engine=engine)

    meta = read_toml(path)
    assert meta.array is not None
    np.testing.assert_array_equal(meta.array.positions_m, geometry.positions_m)
    assert meta.array.name == geometry.name
    assert meta.array.channels == (5, 0, 2)
    assert meta.array.n_input_channels == 8
    assert meta.array.description == ""
    assert meta.truth == truth
    assert meta.engine_config(EngineConfig.best()) == engine
    assert meta.engine_config(EngineConfig.best()).mode == "best"
    # None values are left out (TOML has no null); numpy values, tuples and paths are plain.
    assert meta.recording == {
        "source": "sslviz live",
        "device": recording["device"],
        "hostapi": recording["hostapi"],
        "device_index": 3,
        "channels": 8,
        "gain_db": -3.5,
        "levels": [1, 2.5, -3],
        "clipped": True,
        "info": {"firmware": "1.2", "rates": [16000, 48000]},
        "path": "/tmp/x y/take.wav",
    }
    text = path.read_text(encoding="utf-8")
    assert "# engine_config = (none)\n" in text
    assert "counter-clockwise positive" in text  # the convention, as a comment


@pytest.mark.parametrize("mode", ["paper", "best"])
@pytest.mark.parametrize("stages", ["xcorr", "bayes", "full"])
def test_engine_toml_reads_back_over_its_mode(mode, stages):
    config = EngineConfig.for_mode(mode).with_stages(stages)
    text = engine_toml(config)
    table = tomllib.loads(text)["engine"]
    assert EngineConfig.from_dict(table, EngineConfig.for_mode(mode)) == config
    # every field is written, the None ones as false (TOML has no null)
    none = {k for k, v in config.to_dict().items() if v is None}
    # (paper mode has None fields; best has none since its L(theta) models a source at 1.5 m)
    assert (none or mode == "best") and set(table) == set(config.to_dict())
    for key in none:
        assert table[key] is False


def test_write_sidecar_refuses_what_toml_cannot_hold(tmp_path):
    g = load_array(DEFAULT_PRESET)
    path = tmp_path / "bad.toml"
    cases = [
        ({1: "x"}, "[recording] keys must be strings, got 1"),
        ({"handle": object()}, "[recording] handle: cannot write a value of type object"),
        ({"levels": [1, None]}, "[recording] levels: cannot write a value of type NoneType"),
    ]
    for recording, fragment in cases:
        with pytest.raises(SslvizError) as info:
            write_sidecar(path, g, recording=recording)
        message = str(info.value)
        assert message.startswith(f"{path}: "), message
        assert fragment in message, message
        assert "\n" not in message


# ------------------------------------------------------------------------------------------
# Malformed files: one SslvizError each, one line, naming the file
# ------------------------------------------------------------------------------------------


def test_error_toml_syntax(tmp_path):
    message = expect_error(tmp_path, "syntax.toml", "[array\nmics = [[0, 0, 0]]\n", "TOML")
    assert "line 1" in message  # tomllib's own message is carried along


def test_error_toml_syntax_in_a_value(tmp_path):
    expect_error(tmp_path, "syntax2.toml", "[array]\nmics = [[0, 0, 0], [1, 0\n", "TOML")


def test_error_not_utf8(tmp_path):
    expect_error(tmp_path, "binary.toml", "", "UTF-8", raw=b'[array]\nname = "\xff\xfe"\n')


def test_error_missing_array_table_in_an_empty_file(tmp_path):
    expect_error(tmp_path, "empty.toml", "# nothing here\n", "[array]")


def test_error_misspelled_array_table(tmp_path):
    expect_error(tmp_path, "typo.toml", "[arrray]\nmics = [[0, 0, 0], [1, 0, 0]]\n", "[array]")


def test_error_engine_unknown_key(tmp_path):
    text = GOOD_ARRAY + "\n[engine]\nwarp_factor = 9\n"
    expect_error(tmp_path, "engkey.toml", text, "[engine]", "warp_factor")


def test_error_engine_bad_value(tmp_path):
    text = GOOD_ARRAY + '\n[engine]\nband_hz = ["low", "high"]\n'
    expect_error(tmp_path, "engval.toml", text, "[engine]")


def test_error_recording_not_a_table(tmp_path):
    expect_error(tmp_path, "recscalar.toml", 'recording = "live"\n' + GOOD_ARRAY, "[recording]")


def test_error_path_is_a_directory(tmp_path):
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    with pytest.raises(SslvizError) as info:
        read_toml(folder)
    assert "folder.toml" in str(info.value)


def test_error_sidecar_problems_name_the_sidecar(tmp_path):
    wav = tmp_path / "broken.wav"
    wav.write_bytes(b"")
    (tmp_path / "broken.toml").write_text("[array]\nmics = [[0, 0, 0]]\n")
    with pytest.raises(SslvizError) as info:
        load_sidecar(wav)
    assert "broken.toml" in str(info.value)
