"""Truth for several sources: ``[[truth.source]]`` tables, read, checked and written."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from sidecar_files import GOOD_ARRAY, expect_error, write_toml

from sslviz.errors import SslvizError
from sslviz.files.presets import load_array
from sslviz.files.sidecar import RecordingMeta, load_sidecar, read_toml, write_sidecar
from sslviz.files.truth import Truth, sources_from_table, sources_table

TWO = (
    GOOD_ARRAY
    + """
[[truth.source]]
label = "talker A"
azimuth_deg = -30.0
speech_s = [[0.3, 1.9], [2.2, 4.0]]

[[truth.source]]
track = [[0.0, 90.0], [6.0, -60.0]]
"""
)


def test_two_sources_are_read_in_order(tmp_path):
    meta = read_toml(write_toml(tmp_path, "two.toml", TWO))
    a, b = meta.sources
    assert a == Truth(azimuth_deg=-30.0, speech_s=((0.3, 1.9), (2.2, 4.0)), label="talker A")
    assert b == Truth(track=((0.0, 90.0), (6.0, -60.0)))
    assert meta.truth == a  # the single-source field is the first source
    np.testing.assert_allclose(b.azimuth_at(np.array([0.0, 3.0, 6.0])), [90.0, 15.0, -60.0])
    np.testing.assert_array_equal(a.speech_at(np.array([0.0, 1.0, 2.0, 3.0])), [0, 1, 0, 1])
    assert b.speech_at(np.array([1.0])) is None
    assert a.describe() == "talker A: static at -30.0 deg"


def test_a_single_truth_table_is_one_source(tmp_path):
    meta = read_toml(write_toml(tmp_path, "one.toml", GOOD_ARRAY + "\n[truth]\nazimuth_deg = 5\n"))
    assert meta.sources == (Truth.static(5.0),)
    assert meta.truth == Truth.static(5.0)
    meta = read_toml(write_toml(tmp_path, "none.toml", GOOD_ARRAY))
    assert meta.sources == () and meta.truth is None


def test_one_source_table_equals_the_truth_table():
    assert sources_from_table({"source": [{"azimuth_deg": 12.0}]}) == (Truth.static(12.0),)
    assert sources_from_table({"azimuth_deg": 12.0}) == (Truth.static(12.0),)


def test_recording_meta_keeps_truth_and_sources_in_step():
    a, b = Truth.static(1.0), Truth.static(2.0)
    assert RecordingMeta(truth=a).sources == (a,)
    assert RecordingMeta(sources=(a, b)).truth == a
    with pytest.raises(SslvizError):
        RecordingMeta(truth=b, sources=(a, b))


@pytest.mark.parametrize(
    "sources",
    [
        (Truth.static(30.0),),
        (Truth(azimuth_deg=30.0, label="only"),),
        (
            Truth(azimuth_deg=-30.0, speech_s=((0.25, 1.5),), label="talker A"),
            Truth(track=((0.0, 170.0), (2.0, -170.0)), speech_s=((0.0, 2.0),), label="B"),
            Truth.static(120.0),
            Truth(azimuth_deg=0.0, label="fan"),
        ),
    ],
    ids=["one", "one-labelled", "four"],
)
def test_sources_round_trip_through_a_sidecar(tmp_path, sources):
    write_sidecar(tmp_path / "s.toml", load_array("triangle-20cm"), sources=sources)
    meta = load_sidecar(tmp_path / "s.wav")
    assert meta is not None
    assert meta.sources == sources
    data = tomllib.loads((tmp_path / "s.toml").read_text())
    if len(sources) == 1 and sources[0].label is None:
        assert data["truth"] == {"azimuth_deg": 30.0}  # written as today's [truth]
    else:
        assert len(data["truth"]["source"]) == len(sources)


def test_sources_table_needs_a_source_and_write_takes_one_form(tmp_path):
    with pytest.raises(SslvizError):
        sources_table(())
    with pytest.raises(SslvizError, match="not both"):
        g = load_array("triangle-20cm")
        write_sidecar(tmp_path / "x.toml", g, Truth.static(1.0), sources=(Truth.static(2.0),))
    assert not (tmp_path / "x.toml").exists()


# ------------------------------------------------------------------------------------------
# Malformed [[truth.source]] tables: one line, naming the file and the source
# ------------------------------------------------------------------------------------------


def test_error_unknown_key_in_a_source(tmp_path):
    text = GOOD_ARRAY + "\n[[truth.source]]\nazimuth_deg = 1.0\nazimut_deg = 2.0\n"
    problem = expect_error(tmp_path, "unknown.toml", text, "[[truth.source]] 1 of 1", "azimut_deg")
    assert "did you mean" in problem and "label" in problem


def test_error_label_in_a_single_truth_table(tmp_path):
    text = GOOD_ARRAY + '\n[truth]\nazimuth_deg = 1.0\nlabel = "x"\n'
    expect_error(tmp_path, "label.toml", text, "[truth]", "label")


def test_error_truth_keys_beside_source_tables(tmp_path):
    text = GOOD_ARRAY + "\n[truth]\nazimuth_deg = 1.0\n[[truth.source]]\nazimuth_deg = 2.0\n"
    expect_error(tmp_path, "mixed.toml", text, "azimuth_deg", "not both")


@pytest.mark.parametrize(
    ("label", "body", "fragments"),
    [
        ("neither", "speech_s = [[0.0, 1.0]]", ("2 of 2", "azimuth_deg", "track")),
        ("both", "azimuth_deg = 1.0\ntrack = [[0.0, 1.0]]", ("2 of 2", "only one")),
        ("aznan", "azimuth_deg = nan", ("2 of 2", "finite")),
        ("aztext", 'azimuth_deg = "north"', ("2 of 2", "azimuth_deg")),
        ("times", "track = [[1.0, 0.0], [1.0, 5.0]]", ("2 of 2", "increasing")),
        ("span", "azimuth_deg = 1.0\nspeech_s = [[2.0, 1.0]]", ("2 of 2", "speech_s span 0")),
        ("labelnum", "azimuth_deg = 1.0\nlabel = 3", ("2 of 2", "label")),
        ("labelempty", 'azimuth_deg = 1.0\nlabel = " "', ("2 of 2", "label")),
    ],
)
def test_error_bad_value_in_the_second_source(tmp_path, label, body, fragments):
    text = GOOD_ARRAY + f"\n[[truth.source]]\nazimuth_deg = 0.0\n\n[[truth.source]]\n{body}\n"
    problem = expect_error(tmp_path, f"bad-{label}.toml", text, *fragments)
    assert "[truth] " not in problem  # the message names the source, not a [truth] table


@pytest.mark.parametrize(
    ("label", "text"),
    [("empty", "[truth]\nsource = []\n"), ("scalar", "[truth]\nsource = 3\n")],
)
def test_error_source_not_tables(tmp_path, label, text):
    expect_error(tmp_path, f"src-{label}.toml", GOOD_ARRAY + text, "[[truth.source]]")


def test_error_a_source_that_is_not_a_table(tmp_path):
    text = GOOD_ARRAY + "[truth]\nsource = [{azimuth_deg = 1.0}, 5]\n"
    expect_error(tmp_path, "src-item.toml", text, "[[truth.source]] 2 of 2", "table")


def test_cli_refuses_a_bad_source_with_one_line_and_exit_2(tmp_path, capsys):
    from sslviz.cli import main

    wav = tmp_path / "rec.wav"
    import soundfile as sf

    sf.write(str(wav), np.zeros((16000, 3)), 16000)
    write_toml(tmp_path, "rec.toml", GOOD_ARRAY + "\n[[truth.source]]\ntrack = 5\n")
    assert main(["replay", str(wav), "--csv", str(tmp_path / "o.csv"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "rec.toml" in err and "[[truth.source]] 1 of 1" in err


def test_the_bundled_two_talker_recording_has_a_truth_per_talker():
    from pathlib import Path

    wav = Path(__file__).resolve().parents[1] / "recordings/two-talkers/two-talkers-60deg.wav"
    meta = load_sidecar(wav)
    assert meta is not None and meta.array is not None
    a, b = meta.sources
    assert (a.label, b.label) == ("talker A", "talker B")
    assert a.azimuth_deg is not None and b.azimuth_deg is not None
    assert 50.0 <= abs(b.azimuth_deg - a.azimuth_deg) <= 70.0  # about 60 deg apart
    t = np.arange(0.0, 8.0, 0.016)
    both = a.speech_at(t) & b.speech_at(t)  # type: ignore[operator]
    assert both.mean() > 0.3  # they overlap
