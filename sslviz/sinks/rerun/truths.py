"""The true azimuths of a recording's sources, and the delays they imply, frame by frame."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from sslviz.analysis.evaluation import TruthFn
from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.result import FrameBatch
from sslviz.errors import SslvizError


@dataclasses.dataclass(frozen=True)
class SourceTruth:
    """One source of a sidecar with several: its label (``talker A``, ``source 2``) and its
    true azimuth over time."""

    label: str
    azimuth_at: TruthFn


class TruthDelays:
    """``truth`` (the scored source) and, with several sources, every source's truth
    (``sources``, the first the scored one): azimuths and expected delays per frame."""

    def __init__(
        self,
        geometry: ArrayGeometry,
        config: EngineConfig,
        truth: TruthFn | None,
        sources: Sequence[TruthFn] = (),
    ) -> None:
        self.geometry = geometry
        self.config = config
        self.truth = truth
        self.sources = tuple(sources)

    def at(
        self, batch: FrameBatch
    ) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None, np.ndarray | None]:
        """``(truth_az (F,) deg, expected (F, P) samples, sources_az (F, S), sources_expected
        (F, P, S))``: None where there is no truth, the last two None without several
        sources."""
        truth_az = self._azimuth(batch, self.truth)
        expected = self._delays(truth_az)
        if not self.sources or truth_az is None or expected is None:
            return truth_az, expected, None, None
        azimuths, delays = [truth_az], [expected]
        for source in self.sources[1:]:
            az = self._azimuth(batch, source)
            delay = self._delays(az)
            assert az is not None and delay is not None
            azimuths.append(az)
            delays.append(delay)
        return truth_az, expected, np.stack(azimuths, axis=1), np.stack(delays, axis=2)

    def _azimuth(self, batch: FrameBatch, truth: TruthFn | None) -> np.ndarray | None:
        if truth is None:
            return None
        t = np.asarray(batch.center_time_s, dtype=np.float64)
        az = np.asarray(truth(t), dtype=np.float64).reshape(-1)
        if az.shape != t.shape:
            raise SslvizError(f"truth: expected {t.shape[0]} azimuths, got {az.shape[0]}")
        return az

    def _delays(self, truth_az: np.ndarray | None) -> np.ndarray | None:
        """``(F, P)`` delays expected at ``truth_az`` (F,) deg, samples (None without)."""
        if truth_az is None:
            return None
        return self.geometry.delay_grid_samples(
            truth_az,
            self.config.sample_rate_hz,
            self.config.speed_of_sound_m_s,
            self.config.source_distance_m,
        )
