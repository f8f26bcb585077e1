"""Arrow columns built directly for rerun-sdk 0.41, and the sample-clock time columns.

The stock converters encode one row at a time in Python (~870 us per ``BarChart``); these
build a whole column in a few numpy calls. They depend on 0.41's layout of ``TensorData``
(a struct of shape, names and a dense union of typed buffers) and of ``LineStrips2D:strips``,
read from Rerun's own encoders at import: ``tests/test_rerun_arrow.py`` pins the version and
checks every array here against Rerun's encoding of the same data (``test_rerun_sender.py``
the unit-row and time columns, which replace ``rr.Scalars.columns`` and the like: those cost
~0.1 ms a call, which live's ~40 small sends a batch paid in full).

Columns are kept as numpy until sent (:class:`Lazy`): live's held sends (:mod:`.sender`) join
several batches' rows as numpy and build each Arrow array once.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import lru_cache

import numpy as np
import pyarrow as pa
import rerun as rr

from sslviz.sinks.rerun.paths import AUDIO_TIMELINE, FRAME_TIMELINE

RERUN_VERSION = "0.41.0"  # the layout below was checked against this release


class RawTime:
    """A ready Arrow time column, in the shape ``send_columns`` expects of ``rr.TimeColumn``."""

    def __init__(self, timeline: str, array: pa.Array) -> None:
        self._timeline = timeline
        self._array = array

    def timeline_name(self) -> str:
        return self._timeline

    def as_arrow_array(self) -> pa.Array:
        return self._array


class Lazy:
    """Numpy ``parts`` (rows along axis 0 of each) whose Arrow array ``build(*parts)`` makes
    when first asked for. Held sends (:mod:`.sender`) join the parts of several batches and
    build once: joining numpy rows is much cheaper than joining Arrow arrays."""

    def __init__(self, build: Callable[..., pa.Array], *parts: np.ndarray) -> None:
        self.build = build
        self.parts = parts
        self._built: pa.Array | None = None

    def as_arrow_array(self) -> pa.Array:
        if self._built is None:
            self._built = self.build(*self.parts)
        return self._built

    def joined(self, others: Sequence[Lazy]) -> pa.Array:
        """The Arrow array of this and ``others``' rows, in that order (same ``build``)."""
        items = [self, *others]
        return self.build(*(np.concatenate(p) for p in zip(*(i.parts for i in items), strict=True)))


class LazyTime(Lazy):
    """A time column kept as numpy until sent (see :class:`Lazy`)."""

    def __init__(self, timeline: str, build: Callable[..., pa.Array], values: np.ndarray) -> None:
        super().__init__(build, values)
        self._timeline = timeline

    def timeline_name(self) -> str:
        return self._timeline


class RawColumn(rr.ComponentColumn):
    """A ready Arrow list array (one list per row) under its component descriptor: what
    ``rr.ComponentColumn`` hands ``send_columns``, without its per-call offsets conversion."""

    def __init__(self, descriptor: rr.ComponentDescriptor, array: pa.Array | None) -> None:
        # Not ComponentColumn.__init__: its offsets would be computed and never used.
        self._descriptor = descriptor
        self._array = array

    def component_descriptor(self) -> rr.ComponentDescriptor:
        return self._descriptor

    def as_arrow_array(self) -> pa.Array:
        return self._array


class LazyColumn(RawColumn):
    """A component column kept as numpy until sent (see :class:`Lazy`)."""

    def __init__(
        self, descriptor: rr.ComponentDescriptor, build: Callable[..., pa.Array], *parts: np.ndarray
    ) -> None:
        super().__init__(descriptor, None)
        self.lazy = Lazy(build, *parts)

    def as_arrow_array(self) -> pa.Array:
        return self.lazy.as_arrow_array()


def _encoded_type(batch: rr.ComponentBatchLike | None) -> pa.DataType:
    """The Arrow type Rerun's own encoder gave ``batch``."""
    assert batch is not None
    return batch.as_arrow_array().type


_TENSOR_TYPE: pa.StructType = _encoded_type(rr.BarChart(np.zeros(1, np.float32)).values)
_STRIP2D_TYPE: pa.DataType = _encoded_type(
    rr.LineStrips2D(strips=[[[0.0, 0.0], [1.0, 1.0]]]).strips
)
_UNION_T: pa.DenseUnionType = _TENSOR_TYPE.field("buffer").type
_F32_INDEX = [f.name for f in _UNION_T].index("F32")
_F32_CODE = _UNION_T.type_codes[_F32_INDEX]
_EMPTY_CHILDREN = [pa.array([], type=f.type) for f in _UNION_T]  # reused for every column
_STRIP_POINTS_TYPE: pa.DataType = _STRIP2D_TYPE.value_type
_VEC2D_TYPE: pa.DataType = _encoded_type(rr.Arrows2D(vectors=[[1.0, 0.0]]).vectors)
_SCALARS = rr.Scalars.descriptor_scalars()
_MEAS_VALUES = rr.Measurements.descriptor_values()
_MEAS_VARIANCES = rr.Measurements.descriptor_variances()
_STATE = rr.StateChange.descriptor_state()


# --------------------------------------------------------------------------------------------
# Timelines


def sample_to_ns(samples: np.ndarray | int, sample_rate_hz: float) -> np.ndarray:
    """``(F,)`` int64 nanoseconds of sample counts at ``sample_rate_hz``.

    Integer arithmetic: exact when ``1e9 / rate`` is whole (62 500 ns per sample at 16 kHz),
    else rounded to the nearest ns (no float drift).
    """
    s = np.asarray(samples, dtype=np.int64)
    rate = float(sample_rate_hz)
    if rate.is_integer():
        r = int(rate)
        if 1_000_000_000 % r == 0:
            return s * (1_000_000_000 // r)
        return (s * 1_000_000_000 + r // 2) // r
    return np.round(s.astype(np.float64) * (1e9 / rate)).astype(np.int64)


def time_columns(frame_index: np.ndarray, ns: np.ndarray) -> list[LazyTime]:
    """``audio_time`` (duration, ns) and ``frame`` (sequence) columns of ``(F,)`` rows.

    The arrays ``rr.TimeColumn`` would build (duration[ns], int64), built directly: it costs
    ~30 us a call here, a few times a batch on every entity's rows.
    """
    return [
        LazyTime(AUDIO_TIMELINE, _duration_ns, np.asarray(ns)),
        LazyTime(FRAME_TIMELINE, _int64, np.asarray(frame_index)),
    ]


def _duration_ns(ns: np.ndarray) -> pa.Array:
    return pa.array(np.ascontiguousarray(ns, dtype=np.int64).view("m8[ns]"))


def _int64(values: np.ndarray) -> pa.Array:
    return pa.array(np.ascontiguousarray(values, dtype=np.int64))


def masked_time_columns(
    frame_index: np.ndarray, ns: np.ndarray, mask: np.ndarray
) -> list[LazyTime]:
    """:func:`time_columns` of the ``(F,)`` rows where ``mask`` is set."""
    return time_columns(frame_index[mask], ns[mask])


def audio_start_columns() -> list[rr.TimeColumn]:
    """One row at ``audio_time`` 0 (the first input sample), no frame."""
    return [rr.TimeColumn(AUDIO_TIMELINE, duration=np.array([0], dtype="m8[ns]"))]


# --------------------------------------------------------------------------------------------
# Unit-row columns (one value per row), as ``rr.X.columns(...)`` partitions them


@lru_cache(maxsize=64)
def _unit_offsets(n_rows: int) -> pa.Array:
    """int32 offsets 0..n_rows: one element per row (cached: live batches repeat a few sizes)."""
    return pa.array(np.arange(n_rows + 1, dtype=np.int32))


def _unit_list(values: pa.Array) -> pa.ListArray:
    return pa.ListArray.from_arrays(_unit_offsets(len(values)), values)


def _f64_rows(values: np.ndarray) -> pa.ListArray:
    return _unit_list(pa.array(np.ascontiguousarray(values, dtype=np.float64).ravel()))


def scalars_column(values: np.ndarray) -> list[RawColumn]:
    """``(F,)`` -> the ``Scalars:scalars`` column, one scalar per row.

    Equal to ``rr.Scalars.columns(scalars=values)``, which costs ~100 us a call here in
    conversions and checks (most of a live batch's small sends).
    """
    return [LazyColumn(_SCALARS, _f64_rows, np.asarray(values))]


def measurements_column(values: np.ndarray, variances: np.ndarray) -> list[RawColumn]:
    """``(F,)`` values and variances -> ``rr.Measurements.columns(values=, variances=)``."""
    return [
        LazyColumn(_MEAS_VALUES, _f64_rows, np.asarray(values)),
        LazyColumn(_MEAS_VARIANCES, _f64_rows, np.asarray(variances)),
    ]


def _utf8_rows(texts: np.ndarray) -> pa.ListArray:
    return _unit_list(pa.array(texts, type=pa.utf8()))


def states_column(states: Sequence[str]) -> list[RawColumn]:
    """One ``StateChange:state`` per row: ``rr.StateChange.columns(state=states)`` (~0.5 ms
    a call here)."""
    return [LazyColumn(_STATE, _utf8_rows, np.asarray(list(states), dtype=object))]


def _vec2d(points: np.ndarray, vec_type: pa.DataType) -> pa.Array:
    """``(N, 2)`` float32 as N fixed-size lists of 2 of ``vec_type`` (no cast: ~150 us)."""
    flat = pa.array(np.ascontiguousarray(points, dtype=np.float32).ravel())
    return pa.Array.from_buffers(vec_type, len(flat) // 2, [None], children=[flat])


def _arrow_rows(vectors: np.ndarray, defined: np.ndarray) -> pa.ListArray:
    offsets = np.zeros(defined.size + 1, dtype=np.int32)
    np.cumsum(defined, out=offsets[1:])
    return pa.ListArray.from_arrays(pa.array(offsets), _vec2d(vectors, _VEC2D_TYPE))


def arrows_column(vectors: np.ndarray, defined: np.ndarray) -> list[RawColumn]:
    """``(N, 2)`` vectors over ``(F,)`` rows, one vector in each row where ``defined`` (N of
    them, in order), none in the others: ``rr.Arrows2D.columns(vectors=...).partition(...)``.
    """
    vec = np.asarray(vectors).reshape(-1, 2)
    return [LazyColumn(rr.Arrows2D.descriptor_vectors(), _arrow_rows, vec, np.asarray(defined))]


# --------------------------------------------------------------------------------------------
# Component columns


def tensor_data_array(values: np.ndarray) -> pa.StructArray:
    """``(F, D)`` float32 -> F rows of 1-D ``TensorData`` (the ``BarChart:values`` datatype).

    Equal to concatenating ``rr.BarChart(values[k]).values.as_arrow_array()`` over k.
    """
    v = np.ascontiguousarray(values, dtype=np.float32)
    n_rows, n = v.shape
    shape = pa.ListArray.from_arrays(
        pa.array(np.arange(n_rows + 1, dtype=np.int32)),
        pa.array(np.full(n_rows, n, dtype=np.uint64)),
        type=_TENSOR_TYPE.field("shape").type,
    )
    names = pa.nulls(n_rows, type=_TENSOR_TYPE.field("names").type)
    children = list(_EMPTY_CHILDREN)
    children[_F32_INDEX] = pa.ListArray.from_arrays(
        pa.array(np.arange(0, n_rows * n + 1, n, dtype=np.int32)),
        pa.array(v.ravel()),
        type=_UNION_T[_F32_INDEX].type,
    )
    type_ids = pa.py_buffer(np.full(n_rows, _F32_CODE, dtype=np.int8))
    offsets = pa.py_buffer(np.arange(n_rows, dtype=np.int32))
    buffer = pa.Array.from_buffers(_UNION_T, n_rows, [None, type_ids, offsets], children=children)
    return pa.StructArray.from_arrays([shape, names, buffer], fields=list(_TENSOR_TYPE))


def strips_array(points: np.ndarray) -> pa.ListArray:
    """``(F, N, 2)`` -> F rows of ``LineStrips2D:strips``, each a single N-point strip.

    Equal to concatenating ``rr.LineStrips2D([points[k]]).strips.as_arrow_array()`` over k.
    """
    n_rows, n, _ = points.shape
    flat = _vec2d(points.reshape(n_rows * n, 2), _STRIP_POINTS_TYPE)
    return pa.ListArray.from_arrays(
        pa.array(np.arange(0, n_rows * n + 1, n, dtype=np.int32)), flat, type=_STRIP2D_TYPE
    )


def bar_values_column(values: np.ndarray) -> rr.ComponentColumn:
    """``(F, D)`` -> the ``BarChart:values`` column, one bar chart per row."""
    return LazyColumn(rr.BarChart.descriptor_values(), _bar_rows, values)


def _bar_rows(values: np.ndarray) -> pa.ListArray:
    return _unit_list(tensor_data_array(values))


def strips_column(points: np.ndarray) -> rr.ComponentColumn:
    """``(F, N, 2)`` -> the ``LineStrips2D:strips`` column, one N-point strip per row."""
    return LazyColumn(rr.LineStrips2D.descriptor_strips(), _strip_rows, points)


def _strip_rows(points: np.ndarray) -> pa.ListArray:
    return _unit_list(strips_array(points))


def bar_static(
    color: Sequence[int], abscissa: np.ndarray, widths: np.ndarray
) -> list[rr.DescribedComponentBatch]:
    """The static parts of a BarChart (color, abscissa, widths), without values."""
    chart = rr.BarChart(
        np.zeros(len(abscissa), np.float32),
        color=list(color),
        abscissa=np.asarray(abscissa, np.float32),
        widths=np.asarray(widths, np.float32),
    )
    values = rr.BarChart.descriptor_values()
    return [b for b in chart.as_component_batches() if b.component_descriptor() != values]


def row_columns(archetype: rr.AsComponents) -> list[rr.ComponentColumn]:
    """``archetype`` as the columns of a single row (for ``send_columns`` at one time)."""
    cols = []
    for b in archetype.as_component_batches():
        n = len(b.as_arrow_array())
        cols.append(rr.ComponentColumn(b.component_descriptor(), b, lengths=[n]))
    return cols
