"""One CSV row per frame: the estimate, the post-filter decision and the delays."""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path

import numpy as np

from sslviz.engine.localization import angular_error_deg
from sslviz.engine.result import FrameBatch, reason_labels
from sslviz.errors import SslvizError


class CsvSink:
    """Writes ``path`` as frames arrive; ``truth_deg(time_s)`` adds truth and error columns.

    Columns: time_s (frame centre), frame, azimuth_deg (in (-180, 180], empty when there is no
    estimate), confidence, accepted, reason, active, level_db, then per pair the selected delay
    and the raw cross-correlation argmax (samples), then truth_deg and error_deg when known.
    """

    def __init__(
        self,
        path: str | Path,
        pair_labels: list[str],
        truth_deg: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        self.path = Path(path)
        try:
            self._file = self.path.open("w", newline="")
        except OSError as exc:
            raise SslvizError(f"{self.path}: cannot write CSV ({exc.strerror})") from None
        self._writer = csv.writer(self._file)
        self._truth = truth_deg
        header = ["time_s", "frame", "azimuth_deg", "confidence", "accepted", "reason", "active"]
        header += ["level_db"]
        header += [f"delay_{label}_samples" for label in pair_labels]
        header += [f"xcorr_argmax_{label}_samples" for label in pair_labels]
        if truth_deg is not None:
            header += ["truth_deg", "error_deg"]
        self._writer.writerow(header)

    def write(self, batch: FrameBatch) -> None:
        truth = error = None
        if self._truth is not None:
            truth = self._truth(batch.center_time_s)
            error = angular_error_deg(batch.azimuth_deg, truth)
        reason = reason_labels(batch.reason)
        for k in range(len(batch)):
            az = batch.azimuth_deg[k]
            row = [
                f"{batch.center_time_s[k]:.6f}",
                int(batch.frame_index[k]),
                "" if np.isnan(az) else f"{az:.2f}",
                f"{batch.confidence[k]:.4f}",
                int(batch.accepted[k]),
                reason[k],
                int(batch.active[k]),
                f"{batch.level_db[k]:.1f}",
            ]
            row += [_num(v) for v in batch.selected_delay_samples[k]]
            row += [_num(v) for v in batch.xcorr_argmax_samples[k]]
            if truth is not None and error is not None:
                row += [f"{truth[k]:.2f}", "" if np.isnan(error[k]) else f"{error[k]:.2f}"]
            self._writer.writerow(row)

    def close(self) -> None:
        self._file.close()


def _num(value: float) -> str:
    return "" if np.isnan(value) else f"{value:g}"
