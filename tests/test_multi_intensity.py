"""More than one voice, the parts before the tracker: each pair's intensity, the candidate maps,
and strong secondary candidates. Synthetic inputs only (no room simulation): fast."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sslviz.engine.bayes import DelayBayesFilter
from sslviz.engine.multi import CANDIDATE_MAPS, MultiTracker, MultiTrackerParams, PairIntensity
from sslviz.engine.multi.candidates import PeakPicker
from sslviz.engine.multi.track import Track, TrackEvents

LAGS = np.arange(-10.0, 10.5, 0.5)  # (D,) samples
FRAME_S = 256 / 16000


def bump(center: float, width: float = 0.7) -> np.ndarray:
    """``(D,)`` a frame likelihood peaked at ``center`` samples, summing to 1."""
    like = np.exp(-0.5 * ((LAGS - center) / width) ** 2) + 1e-3
    return like / like.sum()


def two_talker_likelihoods(n: int = 200) -> np.ndarray:
    """``(n, 1, D)``: talker A (delay -4) wins 3 frames of 4, talker B (+5) the fourth."""
    return np.stack([bump(5.0 if f % 4 == 3 else -4.0)[None] for f in range(n)])


def is_mode(row: np.ndarray, at: float, share: float) -> bool:
    """A local maximum within one sample of ``at``, at least ``share`` of the row's highest."""
    near = np.flatnonzero(np.abs(LAGS - at) <= 1.0)
    k = near[np.argmax(row[near])]
    left, right = row[max(k - 1, 0)], row[min(k + 1, row.size - 1)]
    return bool(row[k] >= left and row[k] >= right and row[k] >= share * row.max())


def test_intensity_keeps_the_quieter_talker_where_the_product_filter_loses_it() -> None:
    like = two_talker_likelihoods()
    weight = np.ones(len(like))
    spread = PairIntensity(0.95).process(like, weight)
    assert is_mode(spread[-1, 0], -4.0, 0.2) and is_mode(spread[-1, 0], 5.0, 0.2)
    # The Bayes filter multiplies the same frames: B's mass is gone after a while.
    bayes = DelayBayesFilter(LAGS, np.ones((1, LAGS.size), dtype=bool), 1.0)
    _, posterior = bayes.run(like, np.ones(len(like), dtype=bool))
    assert not is_mode(posterior[-1, 0], 5.0, 0.2)


def test_intensity_ignores_silence_and_any_block_split() -> None:
    like = two_talker_likelihoods(60)
    weight = np.where(np.arange(60) % 7 == 0, 0.0, np.linspace(0.2, 1.0, 60))
    whole = PairIntensity(0.9).process(like, weight)
    split = PairIntensity(0.9)
    parts = np.concatenate(
        [split.process(like[:17], weight[:17]), split.process(like[17:], weight[17:])]
    )
    np.testing.assert_array_equal(whole, parts)
    silent = np.flatnonzero(weight == 0)[1:]
    np.testing.assert_array_equal(whole[silent], whole[silent - 1])


GRID = 180.0 - np.arange(360)[::-1].astype(np.float64)  # (-180, 180], 1 deg


def lobe(center_deg: float, height: float) -> np.ndarray:
    d = (GRID - center_deg + 180.0) % 360.0 - 180.0
    return height * np.exp(-0.5 * (d / 6.0) ** 2)


def test_picker_takes_the_lead_maps_peak_first_and_suppresses_around_excluded() -> None:
    picker = PeakPicker(GRID, 1.0, 3, 20.0)
    spread = (lobe(40.0, 1.0) + lobe(-90.0, 0.8) + lobe(150.0, 0.6))[None]
    lead = lobe(-90.0, 1.0)[None]
    az, st = picker.pick(spread, lead=lead)
    assert az[0, 0] == -90.0 and st[0, 0] == 1.0
    assert az[0, 1] == 40.0 and az[0, 2] == 150.0  # -90 suppressed in the spread map
    az, st = picker.pick(spread, exclude_deg=np.array([[40.0, np.nan]]))
    assert az[0, 0] == -90.0 and st[0, 0] == pytest.approx(0.8)
    assert not np.any(np.abs(az[0][~np.isnan(az[0])] - 40.0) <= 20.0)


def feed(tracker: MultiTracker, rows: list[tuple[float, float]], n: int):
    """``n`` frames of the candidates ``rows`` (azimuth deg, strength), strongest first."""
    az = np.array([[a for a, _ in rows]] * n)
    st = np.array([[s for _, s in rows]] * n)
    return tracker.run(az, st, np.ones(n), np.full(n, np.nan))


def test_a_steady_strong_second_peak_starts_a_track_only_when_asked() -> None:
    rows = [(30.0, 1.0), (-100.0, 0.9)]
    default = MultiTracker(2, FRAME_S)
    ids, *_ = feed(default, rows, 120)
    assert set(ids[-1].tolist()) == {0, -1}  # a second peak never starts a track
    strong = MultiTracker(
        2, FRAME_S, dataclasses.replace(MultiTrackerParams(), strong_strength=0.85)
    )
    ids, az, *_ = feed(strong, rows, 120)
    assert set(ids[-1].tolist()) == {0, 1}
    assert sorted(np.round(az[-1]).tolist()) == [-100.0, 30.0]


def test_candidate_maps_are_checked(triangle) -> None:
    from sslviz.engine.config import EngineConfig
    from sslviz.engine.engine import Engine
    from sslviz.engine.multi import MultiSource

    assert set(CANDIDATE_MAPS) >= {"posterior", "intensity"}
    geometry = triangle
    config = EngineConfig.best(max_sources=2)
    engine = Engine(geometry, config)
    with pytest.raises(ValueError, match="candidates_from"):
        MultiSource(engine.localizer, config, candidates_from="argmax")


def test_the_tracker_parts_stay_importable() -> None:
    t = Track(10.0, 36.0, 0.5, 0, 0)
    assert t.track_id == -1 and TrackEvents().births == []
