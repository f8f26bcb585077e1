"""The coherence weights at onsets and with the noise floor taken out (correlation/coherence.py,
``coherence_onset`` and ``coherence_noise_scale``)."""

from __future__ import annotations

import numpy as np

from sslviz.engine.config import EngineConfig
from sslviz.engine.correlation.coherence import CoherenceWeights, diffuse_coherence

FIRST, SECOND = np.array([0]), np.array([1])


def _spectra(
    rng: np.random.Generator, level: np.ndarray, noise: float, n_bins: int = 16
) -> tuple[np.ndarray, np.ndarray]:
    """(F, 1, b) cross-spectra and (F, 2, b) powers of two mics hearing one source of power
    ``level`` (F,) at a random delay, plus incoherent noise of power ``noise`` at each mic."""
    shape = (level.size, n_bins)
    src = (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / np.sqrt(2.0)
    src *= np.sqrt(level)[:, None]
    phase = np.exp(1j * np.linspace(0.0, 2.0, n_bins))
    n1, n2 = (
        np.sqrt(noise / 2.0) * (rng.standard_normal(shape) + 1j * rng.standard_normal(shape))
        for _ in range(2)
    )
    x1, x2 = src + n1, src * phase + n2
    cross = (x1 * np.conj(x2))[:, None, :].astype(np.complex64)
    power = np.stack([np.abs(x1) ** 2, np.abs(x2) ** 2], axis=1).astype(np.float32)
    return cross, power


def test_a_steady_source_keeps_its_weights_and_an_onset_raises_them_by_its_new_power() -> None:
    rng = np.random.default_rng(3)
    level = np.full(60, 0.01)
    level[40:] = 10.0  # the talker starts, 30 dB above the noise before it
    cross, power = _spectra(rng, level, noise=1.0)
    plain = CoherenceWeights(0.65, FIRST, SECOND)(cross, power)
    raised = CoherenceWeights(0.65, FIRST, SECOND, onset=1.0)(cross, power)
    assert np.all(raised >= plain - 1e-6)
    # The share of new power, as the weights must have taken it: 1 - average before / now.
    avg = np.empty_like(power, dtype=np.float64)
    avg[0] = power[0]
    for f in range(1, power.shape[0]):
        avg[f] = 0.65 * avg[f - 1] + 0.35 * power[f]
    before = np.concatenate([power[:1], avg[:-1]])
    fresh = np.clip(1.0 - before.sum(axis=1) / power.sum(axis=1), 0.0, 1.0)[:, None, :]
    assert np.allclose(raised, plain + fresh * (1.0 - plain), atol=1e-5)
    # At the onset frame much of the power is new; frames later, once the average has caught
    # up, far less is raised.
    assert np.mean(raised[40] - plain[40]) > 0.15
    assert np.mean(raised[50:] - plain[50:]) < 0.5 * np.mean(raised[40] - plain[40])
    # A constant power (not a random one) is never new: no raise at all.
    flat = np.ones_like(power)
    same = CoherenceWeights(0.65, FIRST, SECOND)(cross, flat)
    assert np.allclose(CoherenceWeights(0.65, FIRST, SECOND, onset=1.0)(cross, flat), same)


def test_the_onset_raise_stops_where_a_diffuse_field_is_coherent_across_the_pair() -> None:
    rng = np.random.default_rng(4)
    level = np.full(50, 0.1)
    level[30:] = 1.0
    cross, power = _spectra(rng, level, noise=1.0, n_bins=2)
    freqs_hz = np.array([400.0, 4000.0])
    for spacing_m in (0.045, 0.2):
        model = diffuse_coherence(np.array([spacing_m]), freqs_hz, 343.0)
        plain = CoherenceWeights(0.65, FIRST, SECOND, model)(cross, power)
        raised = CoherenceWeights(0.65, FIRST, SECOND, model, onset=1.0)(cross, power)
        full = CoherenceWeights(0.65, FIRST, SECOND, None, onset=1.0)(cross, power)
        plain_msc = CoherenceWeights(0.65, FIRST, SECOND, None)(cross, power)
        fresh = (full - plain_msc) / np.maximum(1.0 - plain_msc, 1e-6)
        expected = plain + fresh * (1.0 - model[None] ** 2) * (1.0 - plain)
        assert np.allclose(raised[30], expected[30], atol=1e-4)
    # 45 mm at 400 Hz: a diffuse field is 97 % coherent, so next to no raise there.
    g = diffuse_coherence(np.array([0.045]), freqs_hz, 343.0)[0, 0]
    assert 1.0 - g**2 < 0.1


def test_taking_the_noise_floor_out_leaves_the_coherence_of_the_source() -> None:
    rng = np.random.default_rng(5)
    level = np.full(400, 1.0)
    cross, power = _spectra(rng, level, noise=1.0)  # 0 dB: the coherence is about 1/4
    floor = np.ones((400, 16))
    plain = CoherenceWeights(0.9, FIRST, SECOND)(cross, power)
    cleaned = CoherenceWeights(0.9, FIRST, SECOND, noise_scale=1.0)(cross, power, floor)
    assert 0.1 < float(np.median(plain[50:])) < 0.45
    assert float(np.median(cleaned[50:])) > 0.7
    # Scale 0, or no floor given: the weights as before, bit for bit.
    assert np.array_equal(CoherenceWeights(0.9, FIRST, SECOND)(cross, power, floor), plain)
    scaled = CoherenceWeights(0.9, FIRST, SECOND, noise_scale=1.0)
    assert np.array_equal(scaled(cross, power), plain)


def test_paper_mode_has_neither_and_the_fields_validate() -> None:
    paper = EngineConfig.paper()
    assert paper.coherence_onset == 0.0 and paper.coherence_noise_scale == 0.0
    assert EngineConfig.best(coherence_onset=0.5).validate().coherence_onset == 0.5
