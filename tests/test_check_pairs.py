"""A 2-mic array has one pair, and one delay fits some direction of any array: the geometry
checks say so instead of asking for louder speech."""

from __future__ import annotations

import numpy as np
from conftest import delayed_noise, far_field_arrivals

from sslviz.analysis.check.run import run_checks
from sslviz.engine.geometry import ArrayGeometry


def _report(positions_m: np.ndarray):
    geometry = ArrayGeometry(positions_m, name="test")
    audio = delayed_noise(far_field_arrivals(geometry, 30.0), 16000 * 4, seed=3)
    return {r.check: r for r in run_checks(audio, 16000, geometry).results}


def test_one_pair_says_the_geometry_cannot_be_tested() -> None:
    results = _report(np.array([[0.05, 0.0, 0.0], [-0.05, 0.0, 0.0]]))
    assert results["channel_order"].status == "ok"
    assert "1 usable mic pair" in results["channel_order"].message
    assert "louder" not in results["channel_order"].message


def test_three_mics_are_tested() -> None:
    results = _report(np.array([[0.1, 0.0, 0.0], [-0.05, 0.0866, 0.0], [-0.05, -0.0866, 0.0]]))
    assert "usable mic pair" not in results["channel_order"].message
