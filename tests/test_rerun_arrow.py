"""The Arrow columns sslviz builds itself for rerun-sdk 0.41 equal Rerun's own encoding.

These tests fail on a Rerun upgrade on purpose: re-check the layout in
``sslviz/sinks/rerun/arrow.py`` against the new release, then move the pin.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import rerun as rr

from sslviz.sinks.rerun import arrow


def test_rerun_version_is_the_one_the_layout_was_checked_against() -> None:
    assert rr.__version__ == arrow.RERUN_VERSION == "0.41.0", (
        f"rerun-sdk {rr.__version__}: re-check the hand-built TensorData union and LineStrips2D "
        "columns in sslviz/sinks/rerun/arrow.py against this release (these tests), "
        "then update RERUN_VERSION"
    )


def test_tensor_data_array_equals_rerun_s_bar_chart_values() -> None:
    values = np.random.default_rng(1).random((7, 13)).astype(np.float32)
    column = arrow.tensor_data_array(values)
    rows = pa.concat_arrays(
        [rr.BarChart(values[k]).values.as_arrow_array() for k in range(len(values))]
    )
    assert column.type == rows.type
    assert column.to_pylist() == rows.to_pylist()
    assert column.equals(rows)


def test_tensor_data_array_of_one_row_and_one_lag() -> None:
    values = np.array([[0.25]], dtype=np.float32)
    rows = rr.BarChart(values[0]).values.as_arrow_array()
    assert arrow.tensor_data_array(values).equals(rows)


def test_bar_values_column_is_the_bar_chart_values_component() -> None:
    values = np.arange(6, dtype=np.float32).reshape(2, 3)
    col = arrow.bar_values_column(values)
    assert col.component_descriptor() == rr.BarChart.descriptor_values()
    ours = col.as_arrow_array()
    theirs = pa.concat_arrays([rr.BarChart(v).values.as_arrow_array() for v in values])
    assert ours.type.value_type == theirs.type  # one bar chart per row
    assert ours.value_lengths().to_pylist() == [1, 1]
    assert ours.flatten().equals(theirs)


def test_strips_array_equals_rerun_s_line_strips() -> None:
    points = np.random.default_rng(2).random((5, 9, 2)).astype(np.float32)
    column = arrow.strips_array(points)
    rows = pa.concat_arrays(
        [rr.LineStrips2D([points[k]]).strips.as_arrow_array() for k in range(len(points))]
    )
    assert column.type == rows.type
    assert column.to_pylist() == rows.to_pylist()
    assert column.equals(rows)
    col = arrow.strips_column(points)
    assert col.component_descriptor() == rr.LineStrips2D.descriptor_strips()


def test_time_columns_are_rerun_s_duration_and_sequence() -> None:
    frames, ns = np.array([3, 4]), np.array([62_500, 125_000])
    ours = arrow.time_columns(frames, ns)
    theirs = [
        rr.TimeColumn("audio_time", duration=np.array([62_500, 125_000], dtype="m8[ns]")),
        rr.TimeColumn("frame", sequence=[3, 4]),
    ]
    for a, b in zip(ours, theirs, strict=True):
        assert a.timeline_name() == b.timeline_name()
        assert a.as_arrow_array().equals(b.as_arrow_array())


def test_heat_pixel_columns_equal_the_depth_image_s_row_columns() -> None:
    from sslviz.sinks.rerun.heatmap import heat_pixel_columns, heat_pixels

    rng = np.random.default_rng(4)
    for shape in ((49, 50), (360, 7), (49, 50)):  # the last from the cache
        image = rng.integers(0, 256, shape, dtype=np.uint8)
        ours = heat_pixel_columns(image)
        theirs = arrow.row_columns(heat_pixels(image))
        assert [c.component_descriptor() for c in ours] == [
            c.component_descriptor() for c in theirs
        ]
        for a, b in zip(ours, theirs, strict=True):
            assert a.as_arrow_array().type == b.as_arrow_array().type
            assert a.as_arrow_array().equals(b.as_arrow_array())
