"""The SNR weighting's running-quantile floor and knee (correlation/snr.py), and the coherence
weighting (correlation/coherence.py): what they weigh, and the same bits whatever the split."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from sslviz.engine.config import PLAIN_CORRELATION, EngineConfig
from sslviz.engine.correlation.coherence import CoherenceWeights
from sslviz.engine.correlation.snr import SnrWeights, track_quantile
from sslviz.engine.engine import Engine
from sslviz.engine.geometry import ArrayGeometry
from sslviz.errors import SslvizError


def test_the_running_quantile_settles_at_the_quantile_of_the_levels() -> None:
    rng = np.random.default_rng(1)
    level_db = rng.normal(0.0, 3.0, size=(6000, 4)) + np.array([0.0, 10.0, -20.0, 5.0])
    for q in (0.2, 0.5, 0.8):
        out = np.empty_like(level_db)
        track_quantile(level_db, q, 0.2, level_db[0], out)
        below = np.mean(level_db[1000:] <= out[999:-1], axis=0)
        assert np.all(np.abs(below - q) < 0.05), (q, below)


def test_the_running_quantile_is_the_same_for_any_split() -> None:
    rng = np.random.default_rng(2)
    power = rng.exponential(1.0, size=(300, 12, 9)).mean(axis=1)
    whole = SnrWeights("wiener", 3.0, 94, quantile=0.5, quantile_step_db=1.0)(power)
    split = SnrWeights("wiener", 3.0, 94, quantile=0.5, quantile_step_db=1.0)
    parts = [split(power[a:b]) for a, b in itertools.pairwise([0, 1, 1, 50, 51, 300])]
    assert np.array_equal(np.concatenate(parts), whole)


def test_a_noise_loud_half_the_time_is_noise_to_the_quantile_floor_not_to_the_minimum() -> None:
    # Bins 0-9: babble, 10 dB up in 160-ms bursts, half the time; bins 10-19: steady noise
    # that a 20 dB signal joins at frame 300.
    rng = np.random.default_rng(3)
    power = rng.exponential(1.0, size=(400, 12, 20)).mean(axis=1)
    burst = np.repeat(rng.random((40, 10)) < 0.5, 10, axis=0)
    power[:, :10] *= np.where(burst, 10.0, 1.0)
    power[300:, 10:] *= 100.0
    minimum = SnrWeights("wiener", 3.0, 94)(power)
    quantile = SnrWeights("wiener", 3.0, 94, quantile=0.5, quantile_step_db=1.0)(power)
    loud = minimum[150:, :10][burst[150:]], quantile[150:, :10][burst[150:]]
    assert loud[0].mean() > 0.75  # the minimum sits under the babble: its bursts count
    assert loud[1].mean() < 0.5 * loud[0].mean()
    # Steady noise weighs little either way.
    assert minimum[150:300, 10:].mean() < 0.1 and quantile[150:300, 10:].mean() < 0.15
    # A signal's onset still counts fully; the quantile floor then rises to it.
    assert quantile[300:305, 10:].mean() > 0.95
    assert quantile[380:, 10:].mean() < 0.5
    assert quantile.dtype == np.float32 and np.all((quantile >= 0) & (quantile <= 1))


def test_the_knee_is_the_wiener_weight_at_a_higher_noise_and_0_db_is_s_over_s_plus_n() -> None:
    rng = np.random.default_rng(4)
    power = rng.exponential(1.0, size=(200, 12, 15)).mean(axis=1) * rng.uniform(1, 30, 15)
    noise = SnrWeights("wiener", 3.0, 20).floor(power)
    signal = np.maximum(power - noise, 0.0)
    knee = SnrWeights("wiener", 3.0, 20, knee_db=10.0)(power)
    np.testing.assert_allclose(knee, signal / (signal + 10.0 * noise), rtol=1e-6, atol=1e-7)
    plain = SnrWeights("wiener", 3.0, 20, knee_db=0.0)(power)
    np.testing.assert_allclose(plain, signal / power, rtol=1e-6, atol=1e-7)
    assert np.all(knee <= plain + 1e-7) and knee.mean() < 0.8 * plain.mean()


def _pair_spectra(coherent: bool, n: int = 200, bins: int = 30) -> tuple[np.ndarray, np.ndarray]:
    """``(F, 1, b)`` cross-spectra and ``(F, 2, b)`` power of a pair of random spectra."""
    rng = np.random.default_rng(5)

    def spectrum() -> np.ndarray:
        return (rng.standard_normal((n, bins)) + 1j * rng.standard_normal((n, bins))).astype(
            np.complex64
        )

    x = spectrum()
    y = x * np.exp(1j * np.linspace(0, 3, bins)).astype(np.complex64) if coherent else spectrum()
    cross = (x * np.conj(y))[:, None, :]
    power = np.stack([np.abs(x) ** 2, np.abs(y) ** 2], axis=1).astype(np.float32)
    return cross, power


def test_a_point_source_is_coherent_and_independent_noise_is_not() -> None:
    pair = np.array([0]), np.array([1])
    for coherent, check in ((True, lambda m: m > 0.999), (False, lambda m: m < 0.35)):
        cross, power = _pair_spectra(coherent)
        weights = CoherenceWeights(0.65, *pair)(cross, power)
        assert weights.shape == cross.shape and weights.dtype == np.float32
        assert check(float(weights[20:].mean())), (coherent, weights[20:].mean())
        assert np.all((weights >= 0) & (weights <= 1))
    cross, power = _pair_spectra(False)
    whole = CoherenceWeights(0.65, *pair)(cross, power)
    split = CoherenceWeights(0.65, *pair)
    parts = [split(cross[a:b], power[a:b]) for a, b in itertools.pairwise([0, 1, 1, 77, 200])]
    assert np.array_equal(np.concatenate(parts), whole)
    split.reset()
    assert np.array_equal(split(cross, power), whole)


QUANTILE_COHERENCE = {
    "weighting": "phat",
    "snr_weighting": "wiener",
    "snr_rescale": False,
    "snr_noise_quantile": 0.5,
    "snr_quantile_step_db": 1.0,
    "coherence_weighting": True,
}


@pytest.mark.parametrize(
    "overrides",
    [
        QUANTILE_COHERENCE,
        QUANTILE_COHERENCE | {"subwindow_combine": "product", "phat_beta": 0.7},
        {"weighting": "phat", "coherence_weighting": True, "snr_knee_db": 6.0},
    ],
)
def test_the_engine_gives_the_same_frames_for_any_block_split(
    triangle: ArrayGeometry, overrides: dict[str, object]
) -> None:
    config = EngineConfig.best(**overrides)
    rng = np.random.default_rng(6)
    n = 16000 * 3
    speechy = rng.standard_normal(n) * (np.sin(np.arange(n) / 1600.0) > 0)
    x = 0.05 * rng.standard_normal((n, 3)) + np.stack([np.roll(speechy, d) for d in (0, 3, 6)], 1)
    whole = Engine(triangle, config).process(x)
    engine = Engine(triangle, config)
    cuts = [0, 1, 700, 700, 9000, 9001, 30000, n]
    parts = [engine.process(x[a:b]) for a, b in itertools.pairwise(cuts)]
    assert np.array_equal(np.concatenate([p.xcorr for p in parts]), whole.xcorr)
    azimuth = np.concatenate([p.azimuth_deg for p in parts])
    assert np.array_equal(azimuth, whole.azimuth_deg, equal_nan=True)
    # On: the correlation differs from the same config without coherence weights.
    off = Engine(triangle, dataclasses.replace(config, coherence_weighting=False)).process(x)
    assert not np.allclose(off.xcorr, whole.xcorr, atol=1e-3)


def test_the_new_settings_are_checked_and_left_out_of_written_configs_at_their_defaults() -> None:
    with pytest.raises(SslvizError, match="coherence_weighting = true needs weighting"):
        EngineConfig.best(coherence_weighting=True, weighting="none").validate()
    for name, bad in (
        ("snr_noise_quantile", 1.0),
        ("snr_quantile_step_db", 0.0),
        ("coherence_decay", 1.0),
        ("snr_knee_db", 50.0),
    ):
        with pytest.raises(SslvizError, match=name):
            EngineConfig.from_dict({name: bad})
    paper = EngineConfig.paper()
    written = paper.to_dict()
    for name in ("snr_knee_db", "snr_noise_quantile", "snr_quantile_step_db", "coherence_decay"):
        assert name not in written
    on = dataclasses.replace(paper, weighting="phat", coherence_weighting=True)
    assert on.to_dict()["coherence_weighting"] is True
    assert EngineConfig.from_dict(on.to_dict(), paper) == on


def test_a_best_mode_config_written_before_the_snr_fields_reads_back_as_it_ran() -> None:
    # A live session's sidecar of best mode from before best weighted by SNR and coherence:
    # every field but the later ones, weighting "none". It replays as it ran, not as an error.
    # (Also from before the CDR coherence, the 6 kHz band and the cubic L(theta) at 1.5 m.)
    # (And from before the coherence read less the noise floor, a field of its own.)
    old = EngineConfig.best(**PLAIN_CORRELATION, coherence_noise_scale=0.0)
    later = ("snr_", "coherence_", "max_sources", "localize_interpolation")
    # As a file holds it: None (far field) written false (sslviz.files.engine_table).
    table = {
        k: False if v is None else v for k, v in old.to_dict().items() if not k.startswith(later)
    }
    assert table["mode"] == "best" and table["weighting"] == "none"
    for base in (EngineConfig.best(), EngineConfig.paper()):
        assert EngineConfig.from_dict(table, base) == old
    # A hand-written table with a few keys still overlays best mode's values.
    few = EngineConfig.from_dict({"mode": "best", "hop_samples": 128})
    assert few.snr_weighting == "wiener" and few.coherence_weighting
