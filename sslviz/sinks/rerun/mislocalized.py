"""Mislocalized frames: a WARN line each on the events view (the texts of
:mod:`sslviz.analysis.explain`), their error marked, and the frames a reflection likely explains."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr

from sslviz.analysis import explain
from sslviz.analysis.explain import (
    PreviousFrame,
    delay_tolerance,
    explain_frames,
    mislocalized,
    reflection_peaks,
    swapped_source,
)
from sslviz.engine.result import FrameBatch
from sslviz.sinks.rerun.arrow import masked_time_columns, scalars_column
from sslviz.sinks.rerun.paths import Paths
from sslviz.sinks.rerun.sender import Sender
from sslviz.sinks.rerun.static import log_reflection_style


class MislocalizationLogger:
    """Logs the mislocalized frames of each batch (``|error| > mislocalized_deg``)."""

    def __init__(
        self,
        recording: Sender,
        paths: Paths,
        labels: Sequence[str],
        *,
        tracker: bool,
        mislocalized_deg: float,
        delay_tolerance_samples: float,
        source_labels: Sequence[str] = (),
    ) -> None:
        self.rec = recording
        self.paths = paths
        self.labels = list(labels)
        self.tracker = tracker
        self.mislocalized_deg = mislocalized_deg
        self.delay_tolerance = delay_tolerance_samples
        self.source_labels = list(source_labels)
        self._reflection_styled = False

    def log(
        self,
        batch: FrameBatch,
        ns: np.ndarray,
        truth_az: np.ndarray,
        expected: np.ndarray,
        sources_az: np.ndarray | None,
        sources_expected: np.ndarray | None,
        previous: PreviousFrame | None,
    ) -> None:
        """``truth_az`` (F,) deg and ``expected`` (F, P) delays of the scored source; with
        several sources, ``sources_az`` (F, S) and ``sources_expected`` (F, P, S) of all."""
        err, bad = mislocalized(batch.azimuth_deg, truth_az, self.mislocalized_deg)
        if not bad.any():
            return
        idx = np.flatnonzero(bad)
        peaks = reflection_peaks(batch, idx, expected, self.delay_tolerance)
        texts = explain_frames(
            batch,
            idx,
            truth_az,
            expected,
            pair_labels=self.labels,
            tracker=self.tracker,
            previous=previous,
            delay_tolerance_samples=self.delay_tolerance,
            tolerance_deg=self.mislocalized_deg,
            sources_deg=sources_az,
            source_labels=self.source_labels,
            sources_delay_samples=sources_expected,
            peaks=peaks,
        )
        times = masked_time_columns(batch.frame_index, ns, bad)
        self.rec.send_columns(
            self.paths.events, times, rr.TextLog.columns(text=texts, level=["WARN"] * idx.size)
        )
        self.rec.send_columns(self.paths.azimuth_mislocalized, times, scalars_column(err[bad]))
        # The frames a reflection likely explains, marked beside their error on the azimuth
        # plots (Overview and Tracker tabs).
        reflected = np.zeros(len(batch), dtype=bool)
        tol = delay_tolerance(batch, self.delay_tolerance)
        reflected[idx] = explain.reflected(
            peaks, None if sources_expected is None else sources_expected[idx], tol
        )
        if sources_az is not None:
            reflected &= swapped_source(batch.azimuth_deg, sources_az, 0, self.mislocalized_deg) < 0
        if reflected.any():
            if not self._reflection_styled:  # styled on first use: most runs have none
                self._reflection_styled = True
                log_reflection_style(self.rec.rec, self.paths)
            self.rec.send_columns(
                self.paths.azimuth_reflection,
                masked_time_columns(batch.frame_index, ns, reflected),
                scalars_column(err[reflected]),
            )
