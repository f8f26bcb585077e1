"""One CSV row per frame: the estimate, the post-filter decision and the delays.

Rows are formatted a column at a time: one ``%`` over a whole column gives exactly the text
``f"{value:.2f}"`` gives per value (the same C formatter), and ``",".join`` over the zipped
columns builds the lines. Per-row Python formatting took about a third of ``replay --csv``.
"""

from __future__ import annotations

import contextlib
import csv
import io
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TextIO

import numpy as np

from sslviz.engine.localization import angular_error_deg
from sslviz.engine.result import FrameBatch, reason_labels
from sslviz.errors import SslvizError
from sslviz.sinks.atomic import ReplacedFile

LINE_END = "\r\n"  # the csv module's default dialect, which the header is written with


class CsvSink:
    """Writes ``path`` as frames arrive; ``truth_deg(time_s)`` adds truth and error columns.

    Columns: time_s (frame centre), frame, azimuth_deg (in (-180, 180], empty when there is no
    estimate), confidence, accepted, reason, active, level_db, then per pair the selected delay
    and the raw cross-correlation argmax (samples), then truth_deg and error_deg when known.

    The rows go to a temporary file beside ``path``, renamed onto it by :meth:`close`;
    :meth:`abort` removes it instead (see :mod:`sslviz.sinks.atomic`; ``/dev/stdout``, FIFOs
    and devices are written in place). After a write error the sink is closed and further
    writes do nothing. A closed pipe raises :class:`BrokenPipeError`, other write errors
    :class:`SslvizError`.
    """

    def __init__(
        self,
        path: str | Path,
        pair_labels: list[str],
        truth_deg: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        self.path = Path(path)
        self._truth = truth_deg
        header = ["time_s", "frame", "azimuth_deg", "confidence", "accepted", "reason", "active"]
        header += ["level_db"]
        header += [f"delay_{label}_samples" for label in pair_labels]
        header += [f"xcorr_argmax_{label}_samples" for label in pair_labels]
        if truth_deg is not None:
            header += ["truth_deg", "error_deg"]
        self._open(header)

    def _open(self, header: Sequence[str]) -> None:
        """Open the temporary file and write ``header`` (subclasses with other columns too)."""
        text = io.StringIO()
        csv.writer(text, lineterminator=LINE_END).writerow(header)
        self._target = ReplacedFile(self.path)
        self._file: TextIO | None = None
        try:
            self._file = self._target.open_text()
        except OSError as exc:
            self._target.discard()
            raise SslvizError(f"{self.path}: cannot write CSV ({exc.strerror})") from None
        # Flushed now, so a device that takes nothing (/dev/full) fails before the run starts.
        self._put(text.getvalue(), flush=True)

    def write(self, batch: FrameBatch) -> None:
        if self._file is None or not len(batch):
            return
        self._put(format_rows(batch, self._truth))

    def close(self) -> None:
        """Flush, close and rename the file onto ``path``."""
        if self._file is None:
            return
        self._put("", flush=True)
        if self._file is None:
            return
        file, self._file = self._file, None
        try:
            file.close()
        except OSError as exc:
            self._target.discard()
            raise SslvizError(f"{self.path}: cannot write CSV ({exc.strerror})") from None
        self._target.commit()

    def abort(self) -> None:
        """Close without keeping anything: the temporary file is removed, ``path`` untouched."""
        file, self._file = self._file, None
        if file is not None:
            with contextlib.suppress(OSError):
                file.close()  # the descriptor is closed even when the final flush fails
        self._target.discard()

    def _put(self, text: str, flush: bool = False) -> None:
        assert self._file is not None
        try:
            if text:
                self._file.write(text)
            if flush:
                self._file.flush()
        except BrokenPipeError:
            self.abort()
            raise
        except OSError as exc:
            self.abort()
            raise SslvizError(f"{self.path}: cannot write CSV ({exc.strerror})") from None


def format_rows(batch: FrameBatch, truth_deg: Callable[[np.ndarray], np.ndarray] | None) -> str:
    """The CSV lines of ``batch`` (``\\r\\n`` after each), as :class:`CsvSink` writes them."""
    reason = reason_labels(batch.reason).tolist()  # plain words: csv would not quote them
    columns = [
        _column("%.6f", batch.center_time_s),
        _column("%d", batch.frame_index),
        _azimuth_column(batch.azimuth_deg, blank_nan=True),
        _column("%.4f", batch.confidence),
        _column("%d", batch.accepted.astype(np.int64)),
        reason,
        _column("%d", batch.active.astype(np.int64)),
        _column("%.1f", batch.level_db),
    ]
    for delays in (batch.selected_delay_samples, batch.xcorr_argmax_samples):
        columns += [_column("%g", d, blank_nan=True) for d in np.asarray(delays).T]
    if truth_deg is not None:
        truth = truth_deg(batch.center_time_s)
        error = angular_error_deg(batch.azimuth_deg, truth)
        columns += [_azimuth_column(truth), _column("%.2f", error, blank_nan=True)]
    return LINE_END.join(map(",".join, zip(*columns, strict=True))) + LINE_END


def _column(fmt: str, values: np.ndarray, blank_nan: bool = False) -> list[str]:
    """``fmt % v`` for each value (``""`` for NaN if ``blank_nan``), in one ``%`` call."""
    values = np.asarray(values)
    n = values.shape[0]
    if n == 0:
        return []
    # NUL separates the values: no number's text contains it.
    texts = ("\0".join([fmt] * n) % tuple(values.tolist())).split("\0")
    if blank_nan and values.dtype.kind == "f":
        for k in np.flatnonzero(np.isnan(values)).tolist():
            texts[k] = ""
    return texts


def _azimuth_column(deg: np.ndarray, blank_nan: bool = False) -> list[str]:
    """``%.2f`` of azimuths in (-180, 180]: one that rounds to -180.00 is printed 180.00."""
    texts = _column("%.2f", deg, blank_nan)
    with np.errstate(invalid="ignore"):
        near = np.flatnonzero(np.asarray(deg) < -179.99).tolist()
    for k in near:
        if texts[k] == "-180.00":
            texts[k] = "180.00"
    return texts
