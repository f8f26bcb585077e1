"""Ground truth: static and moving sources, speech spans, [truth] tables (sslviz.files.truth)."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
import tomli_w
from sidecar_files import GOOD_ARRAY, expect_error

from sslviz.errors import SslvizError
from sslviz.files.truth import Truth


def test_static_truth_is_constant_and_wrapped():
    t = np.array([0.0, 1.0, 100.0])
    np.testing.assert_array_equal(Truth.static(30.0).azimuth_at(t), [30.0, 30.0, 30.0])
    np.testing.assert_array_equal(Truth.static(200.0).azimuth_at(t), [-160.0] * 3)
    np.testing.assert_array_equal(Truth.static(-180.0).azimuth_at(t), [180.0] * 3)
    np.testing.assert_array_equal(Truth.static(540.0).azimuth_at(t), [180.0] * 3)
    np.testing.assert_array_equal(Truth.static(-90.0).azimuth_at(t), [-90.0] * 3)
    assert Truth.static(30.0).azimuth_at(np.zeros((2, 3))).shape == (2, 3)


def test_track_is_linear_between_points_and_held_at_the_ends():
    truth = Truth.moving([(0.0, -70.0), (6.5, 60.0)])
    t = np.array([-5.0, 0.0, 3.25, 6.5, 100.0])
    np.testing.assert_allclose(truth.azimuth_at(t), [-70.0, -70.0, -5.0, 60.0, 60.0], atol=1e-12)
    # 1 s is 20 deg along the 130 deg / 6.5 s path
    assert truth.azimuth_at(np.array([1.0]))[0] == pytest.approx(-50.0)


def test_track_takes_the_short_way_across_180():
    truth = Truth.moving([(0.0, 170.0), (2.0, -170.0)])
    t = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 3.0])
    np.testing.assert_allclose(
        truth.azimuth_at(t), [170.0, 175.0, 180.0, -175.0, -170.0, -170.0], atol=1e-12
    )
    back = Truth.moving([(0.0, -170.0), (2.0, 170.0)])
    np.testing.assert_allclose(
        back.azimuth_at(t), [-170.0, -175.0, 180.0, 175.0, 170.0, 170.0], atol=1e-12
    )


def test_track_with_several_wraps():
    # 90 -> -150 is +120 the short way (through 180); -150 -> 150 is -60 (back through 180).
    truth = Truth.moving([(0.0, 90.0), (1.0, -150.0), (2.0, 150.0)])
    t = np.array([0.5, 1.0, 1.5, 1.75])
    np.testing.assert_allclose(truth.azimuth_at(t), [150.0, -150.0, 180.0, 165.0], atol=1e-12)


def test_track_values_are_always_in_the_half_open_interval():
    truth = Truth.moving([(0.0, 0.0), (1.0, 179.0), (2.0, -2.0), (3.0, 178.0)])
    az = truth.azimuth_at(np.linspace(-1, 4, 2001))
    assert np.all(az > -180.0)
    assert np.all(az <= 180.0)


def test_single_point_track_is_constant():
    truth = Truth.moving([(1.0, 45.0)])
    np.testing.assert_array_equal(truth.azimuth_at(np.array([0.0, 1.0, 5.0])), [45.0] * 3)


def test_truth_describe():
    assert "30.0" in Truth.static(30.0).describe()
    text = Truth.moving([(0.0, -70.0), (6.5, 60.0)]).describe()
    assert "-70.0" in text and "60.0" in text and "6.5" in text and "2 points" in text


def test_truth_rejects_both_or_neither():
    with pytest.raises(SslvizError):
        Truth(azimuth_deg=1.0, track=((0.0, 1.0),))
    with pytest.raises(SslvizError):
        Truth()
    with pytest.raises(SslvizError):
        Truth.moving([(1.0, 0.0), (0.5, 0.0)])


def test_truth_table_reads_back():
    for truth in (
        Truth.static(30.0),
        Truth.moving([(0, 10), (2.5, -170)]),
        Truth(azimuth_deg=-5.0, speech_s=((0.25, 1.0), (2, 3.5))),
        Truth(track=((0.0, 170.0), (1.0, -170.0)), speech_s=((0.0, 0.5),)),
    ):
        table = tomllib.loads(tomli_w.dumps({"truth": truth.to_table()}))["truth"]
        assert Truth.from_table(table) == truth


# ------------------------------------------------------------------------------------------
# Malformed [truth] tables: one SslvizError each, one line, naming the file
# ------------------------------------------------------------------------------------------


def test_error_truth_with_both_azimuth_and_track(tmp_path):
    text = GOOD_ARRAY + "\n[truth]\nazimuth_deg = 30.0\ntrack = [[0.0, 1.0], [1.0, 2.0]]\n"
    expect_error(tmp_path, "both.toml", text, "azimuth_deg", "track")


def test_error_truth_with_neither(tmp_path):
    expect_error(tmp_path, "neither.toml", GOOD_ARRAY + "\n[truth]\n", "[truth]")


def test_error_truth_azimuth_not_a_number(tmp_path):
    text = GOOD_ARRAY + '\n[truth]\nazimuth_deg = "north"\n'
    expect_error(tmp_path, "aznum.toml", text, "azimuth_deg")


def test_error_truth_not_a_table(tmp_path):
    expect_error(tmp_path, "truthscalar.toml", "truth = 30\n" + GOOD_ARRAY, "[truth]")


@pytest.mark.parametrize(
    ("label", "track"),
    [
        ("scalar", "5"),
        ("flat", "[0.0, 1.0]"),
        ("triple", "[[0.0, 1.0, 2.0]]"),
        ("text", '[[0.0, "east"]]'),
        ("empty", "[]"),
    ],
)
def test_error_track_not_pairs(tmp_path, label, track):
    text = GOOD_ARRAY + f"\n[truth]\ntrack = {track}\n"
    expect_error(tmp_path, f"track-{label}.toml", text, "track")


@pytest.mark.parametrize(
    ("label", "track"),
    [("equal", "[[1.0, 0.0], [1.0, 10.0]]"), ("backwards", "[[2.0, 0.0], [1.0, 10.0]]")],
)
def test_error_track_times_not_increasing(tmp_path, label, track):
    text = GOOD_ARRAY + f"\n[truth]\ntrack = {track}\n"
    expect_error(tmp_path, f"times-{label}.toml", text, "increasing")
