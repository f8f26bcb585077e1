"""The [array] table of array files and sidecars (sslviz.files.array)."""

from __future__ import annotations

import numpy as np
from sidecar_files import GOOD_ARRAY, expect_error, write_toml

from sslviz.files.sidecar import read_toml


def test_defaults_name_channels_and_channel_count(tmp_path):
    meta = read_toml(write_toml(tmp_path, "plain.toml", GOOD_ARRAY))
    assert meta.array.name == "plain"
    assert meta.array.channels == (0, 1, 2)
    assert meta.array.n_input_channels == 3
    assert meta.truth is None


def test_channels_and_n_channels(tmp_path):
    text = """\
[array]
name = "odd"
description = "two mics on channels 3 and 1 of 6"
mics = [[0, 0, 0], [0.1, 0, 0]]
channels = [3, 1]
n_channels = 6
"""
    g = read_toml(write_toml(tmp_path, "odd.toml", text)).array
    assert g.channels == (3, 1)
    assert g.n_input_channels == 6
    assert g.description == "two mics on channels 3 and 1 of 6"
    np.testing.assert_array_equal(g.positions_m, [[0, 0, 0], [0.1, 0, 0]])


def test_channel_count_defaults_to_max_channel_plus_one(tmp_path):
    text = GOOD_ARRAY + "channels = [4, 0, 2]\n"
    assert read_toml(write_toml(tmp_path, "c.toml", text)).array.n_input_channels == 5


# ------------------------------------------------------------------------------------------
# Malformed [array] tables: one SslvizError each, one line, naming the file
# ------------------------------------------------------------------------------------------


def test_error_array_not_a_table(tmp_path):
    expect_error(tmp_path, "scalar.toml", "array = 3\n", "[array]", "table")


def test_error_missing_mics(tmp_path):
    expect_error(tmp_path, "nomics.toml", '[array]\nname = "x"\n', "mics")


def test_error_mics_not_a_list(tmp_path):
    expect_error(tmp_path, "micsstr.toml", '[array]\nmics = "three"\n', "mics", "list")


def test_error_mics_rows_of_two(tmp_path):
    expect_error(tmp_path, "rows2.toml", "[array]\nmics = [[0, 0], [1, 0]]\n", "row 0", "3 numbers")


def test_error_mics_row_of_four(tmp_path):
    expect_error(
        tmp_path, "rows4.toml", "[array]\nmics = [[0, 0, 0], [1, 0, 0, 0]]\n", "row 1", "3 numbers"
    )


def test_error_mics_row_not_a_list(tmp_path):
    expect_error(tmp_path, "rowscalar.toml", "[array]\nmics = [1, 2, 3]\n", "row 0")


def test_error_fewer_than_two_mics(tmp_path):
    expect_error(tmp_path, "one.toml", "[array]\nmics = [[0, 0, 0]]\n", "at least 2")


def test_error_no_mics_at_all(tmp_path):
    expect_error(tmp_path, "zero.toml", "[array]\nmics = []\n", "at least 2")


def test_error_non_numeric_position(tmp_path):
    expect_error(
        tmp_path,
        "nonnum.toml",
        '[array]\nmics = [[0, 0, "0.1"], [1, 0, 0]]\n',
        "non-numeric",
        "row 0",
    )


def test_error_boolean_position_is_non_numeric(tmp_path):
    expect_error(
        tmp_path, "bool.toml", "[array]\nmics = [[0, 0, true], [1, 0, 0]]\n", "non-numeric"
    )


def test_error_non_finite_position(tmp_path):
    expect_error(tmp_path, "nan.toml", "[array]\nmics = [[0, 0, nan], [1, 0, 0]]\n", "finite")


def test_error_coincident_mics_from_geometry_are_prefixed(tmp_path):
    expect_error(
        tmp_path,
        "same.toml",
        "[array]\nmics = [[0, 0, 0], [0.1, 0, 0], [0.1, 0.0001, 0]]\n",
        "coincident",
    )


def test_error_channels_wrong_length(tmp_path):
    expect_error(
        tmp_path, "chlen.toml", GOOD_ARRAY + "channels = [0, 1]\n", "channels", "2", "3 mics"
    )


def test_error_channels_empty(tmp_path):
    expect_error(tmp_path, "chempty.toml", GOOD_ARRAY + "channels = []\n", "channels")


def test_error_channels_duplicates(tmp_path):
    expect_error(tmp_path, "chdup.toml", GOOD_ARRAY + "channels = [0, 1, 1]\n", "distinct")


def test_error_channels_negative(tmp_path):
    expect_error(tmp_path, "chneg.toml", GOOD_ARRAY + "channels = [0, -1, 2]\n", "non-negative")


def test_error_channels_out_of_range(tmp_path):
    expect_error(
        tmp_path,
        "chrange.toml",
        GOOD_ARRAY + "channels = [0, 1, 6]\nn_channels = 6\n",
        "channel 6",
        "6 input channels",
    )


def test_error_default_channels_out_of_range(tmp_path):
    expect_error(tmp_path, "chrange2.toml", GOOD_ARRAY + "n_channels = 2\n", "out of range")


def test_error_channels_not_whole_numbers(tmp_path):
    expect_error(tmp_path, "chfloat.toml", GOOD_ARRAY + "channels = [0, 1.5, 2]\n", "whole")


def test_error_channels_not_a_list(tmp_path):
    expect_error(tmp_path, "chscalar.toml", GOOD_ARRAY + "channels = 3\n", "channels")


def test_error_bad_n_channels(tmp_path):
    expect_error(tmp_path, "nch0.toml", GOOD_ARRAY + "n_channels = 0\n", "n_channels")
    expect_error(tmp_path, "nchstr.toml", GOOD_ARRAY + 'n_channels = "6"\n', "n_channels")


def test_error_name_not_a_string(tmp_path):
    expect_error(tmp_path, "name.toml", "[array]\nname = 5\nmics = [[0,0,0],[1,0,0]]\n", "name")
