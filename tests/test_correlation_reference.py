"""The correlator against the slow reference (tests/reference_correlation.py), in every
configuration, and bit-identical whatever the block split."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from reference_correlation import reference_correlation, reference_nfft

from sslviz.engine.config import EngineConfig
from sslviz.engine.correlation import SubwindowCorrelator, lag_states
from sslviz.engine.correlation.plan import share_plan
from sslviz.engine.framing import Framer

# The engine's spectra are float32 (its documented speed choice), the reference's float64:
# they agree to float32 rounding magnified by the FFT sums, not to 1e-9. The worst seen over
# 400 random cases of every configuration was 1.6e-6, on values in [-1, 1]. Any real slip (a
# lag off by one, a weight or normalization missed) moves values by far more than this.
ATOL = 1e-5

# (frame, sub-window, hop, K, frames, mics, max lag)
Shape = tuple[int, int, int, int, int, int, int]
# Sizes that give each kind of share plan (checked in test_example_shapes_cover_every_plan).
IRREGULAR: Shape = (48, 16, 7, 4, 6, 3, 3)  # hop 7 does not divide the offsets 0, 11, 21, 32
IRREGULAR_K16: Shape = (40, 8, 8, 16, 5, 2, 2)
REPEATED_OFFSETS_K8: Shape = (20, 16, 3, 8, 6, 2, 4)  # offsets 0, 1, 1, 2, 2, 3, 3, 4
REGULAR_K16: Shape = (48, 12, 12, 16, 4, 2, 2)
SHARED_EVERY_HOP: Shape = (48, 16, 16, 3, 6, 4, 5)  # the next frame's k is this frame's k + 1


@st.composite
def shapes(draw: st.DrawFn) -> Shape:
    frame = draw(st.integers(8, 64))
    n_sub = draw(st.integers(2, frame))
    hop = draw(st.integers(1, frame))
    return (
        frame,
        n_sub,
        hop,
        draw(st.integers(1, 16)),
        draw(st.integers(1, 6)),
        draw(st.integers(2, 4)),
        draw(st.integers(0, 6)),
    )


def make_config(
    shape: Shape,
    combine: str,
    weighting: str,
    onset: tuple[float, float] | None,
    band: tuple[float, float] | None,
    lag_step: float,
    beta: float,
) -> EngineConfig:
    frame, n_sub, hop, n_k = shape[:4]
    return EngineConfig(
        frame_samples=frame,
        subwindow_samples=n_sub,
        hop_samples=hop,
        n_subwindows=n_k,
        weighting=weighting,  # type: ignore[arg-type]
        phat_beta=beta,
        band_hz=band,
        subwindow_combine=combine,  # type: ignore[arg-type]
        onset_alpha=0.0 if onset is None else onset[0],
        onset_decay=0.7 if onset is None else onset[1],
        lag_step_samples=lag_step,
    ).validate()


def make_audio(shape: Shape, seed: int, amplitude: float, silence: bool) -> np.ndarray:
    """``(n, mics)`` noise covering the shape's frames (and a partial one), a delayed copy on
    mic 1, and with ``silence`` a silent stretch on one mic (silent sub-windows give 0)."""
    frame, _, hop, _, n_frames, n_mics, _ = shape
    rng = np.random.default_rng(seed)
    n = frame + hop * (n_frames - 1) + int(rng.integers(0, hop))
    x = rng.standard_normal((n, n_mics)) * amplitude
    x[2:, 1] += 0.8 * x[:-2, 0]
    if silence:
        start = int(rng.integers(0, n))
        x[start : start + int(rng.integers(1, frame + 1)), int(rng.integers(0, n_mics))] = 0.0
    return x


def correlate_blocks(correlator: SubwindowCorrelator, x: np.ndarray, cuts: list[int], shape: Shape):
    """The correlator fed ``x`` in blocks split at ``cuts``, through the engine's framer."""
    frame, _, hop, _, _, n_mics, _ = shape
    framer = Framer(frame, hop, n_mics)
    correlator.reset()
    parts = [correlator.correlate(framer.push(block)[0]) for block in np.split(x, sorted(cuts))]
    return np.concatenate(parts)


def unshared_layout(frames: np.ndarray) -> np.ndarray:
    """The same frames in memory where no two frames' samples are a whole hop apart (a frame
    stride that is no multiple of the time stride), so the plan shares nothing between frames."""
    n_frames, n_mics, n = frames.shape
    store = np.zeros((n_frames, 2 * n_mics * n + 1))
    view = store[:, : 2 * n_mics * n].reshape(n_frames, n_mics, 2 * n)[:, :, ::2]
    view[...] = frames
    assert n_frames == 1 or view.strides[0] % view.strides[2]
    return view


CONFIGS = list(
    itertools.product(
        ("product", "average"), ("none", "phat"), (False, True), (False, True), (1.0, 0.5, 0.25)
    )
)


@pytest.mark.parametrize(("combine", "weighting", "onset_on", "band_on", "lag_step"), CONFIGS)
@settings(max_examples=3, deadline=None, database=None)
@given(
    shape=shapes(),
    seed=st.integers(0, 2**32 - 1),
    cuts=st.lists(st.integers(0, 400), max_size=5),
    amplitude=st.sampled_from([1e-3, 0.3, 20.0]),
    silence=st.booleans(),
    # high + 1 stays at or below Nyquist (8000 Hz); validate() refuses a band above it.
    band_edges=st.tuples(st.floats(0.0, 7999.0), st.floats(0.0, 7999.0)),
    onset=st.tuples(st.floats(0.05, 1.0), st.floats(0.0, 0.95)),
    beta=st.sampled_from([1.0, 0.5]) | st.floats(0.1, 1.0),
)
@example(IRREGULAR, 1, [0, 17, 80], 0.3, True, (300.0, 4000.0), (0.7, 0.7), 1.0)
@example(IRREGULAR_K16, 2, [9, 9, 50], 0.3, False, (1000.0, 7000.0), (1.0, 0.5), 0.5)
@example(REPEATED_OFFSETS_K8, 3, [1, 30], 20.0, True, (0.0, 5000.0), (0.5, 0.9), 0.7)
@example(REGULAR_K16, 4, [13, 14, 100], 1e-3, False, (200.0, 300.0), (0.9, 0.0), 1.0)
@example(SHARED_EVERY_HOP, 5, [40, 41], 0.3, True, (300.0, 4000.0), (0.7, 0.7), 0.5)
@example((8, 2, 1, 1, 2, 2, 0), 0, [8], 1e-3, False, (0.0, 0.0), (1.0, 0.0), 1.0)  # 1 row/call
def test_correlator_equals_the_reference_for_any_block_split(
    combine: str,
    weighting: str,
    onset_on: bool,
    band_on: bool,
    lag_step: float,
    shape: Shape,
    seed: int,
    cuts: list[int],
    amplitude: float,
    silence: bool,
    band_edges: tuple[float, float],
    onset: tuple[float, float],
    beta: float,
) -> None:
    low, high = sorted(band_edges)
    band = (low, high + 1.0) if band_on else None
    config = make_config(
        shape, combine, weighting, onset if onset_on else None, band, lag_step, beta
    )
    lags = lag_states(shape[6], lag_step)
    pairs = tuple(itertools.combinations(range(shape[5]), 2))
    x = make_audio(shape, seed, amplitude, silence)
    correlator = SubwindowCorrelator(config, pairs, lags)
    assert correlator.nfft == reference_nfft(config.subwindow_samples, lags)

    whole = correlate_blocks(correlator, x, [], shape)
    expected = reference_correlation(x, config, pairs, lags)
    assert whole.shape == expected.shape
    np.testing.assert_allclose(whole, expected, rtol=0, atol=ATOL)
    # Any split into blocks, and frames that share no memory, give the same bits.
    cuts = [min(c, x.shape[0]) for c in cuts]
    assert np.array_equal(correlate_blocks(correlator, x, cuts, shape), whole)
    frames = Framer(shape[0], shape[2], shape[5]).push(x)[0]
    correlator.reset()
    assert np.array_equal(correlator.correlate(unshared_layout(frames)), whole)


@pytest.mark.parametrize("weighting", ["none", "phat"])
@pytest.mark.parametrize(
    ("lags", "step"),
    [
        (lag_states(4, 1 / 3), 1 / 3),  # thirds are inexact: no polyphase split (dense blocks)
        (np.arange(-14, 17) * 0.25, 0.25),  # from -3.5: phases start at different whole lags
    ],
    ids=["thirds", "asymmetric-quarters"],
)
def test_correlator_equals_the_reference_on_other_lag_grids(
    weighting: str, lags: np.ndarray, step: float
) -> None:
    shape = IRREGULAR
    config = make_config(shape, "product", weighting, (0.6, 0.5), None, step, 0.8)
    pairs = ((0, 1), (0, 2), (1, 2))
    x = make_audio(shape, 11, 0.3, False)
    correlator = SubwindowCorrelator(config, pairs, lags)
    whole = correlate_blocks(correlator, x, [], shape)
    np.testing.assert_allclose(
        whole, reference_correlation(x, config, pairs, lags), rtol=0, atol=ATOL
    )
    assert np.array_equal(correlate_blocks(correlator, x, [5, 60, 61], shape), whole)


@pytest.mark.parametrize(("max_lag", "step"), [(0, 0.5), (1, 1 / 3), (2, 1 / 3), (3, 0.25)])
def test_one_row_interpolates_as_in_a_larger_call(max_lag: int, step: float) -> None:
    # One frame, one pair, one sub-window per call: einsum must not sum that row differently.
    lags = lag_states(max_lag, step)
    config = EngineConfig(lag_step_samples=step)
    readout = SubwindowCorrelator(config, ((0, 1),), lags).readout
    inverse = np.random.default_rng(max_lag).standard_normal((9, readout.nfft))
    whole = readout.finish(inverse, (9,), 1.0)
    rows = [readout.finish(inverse[r : r + 1], (1,), 1.0) for r in range(9)]
    assert np.array_equal(np.concatenate(rows), whole)
    coarse = readout.coarse(inverse)
    parts = [readout.interpolate(coarse[r : r + 1]) for r in range(9)]
    assert np.array_equal(np.concatenate(parts), readout.interpolate(coarse))


def test_example_shapes_cover_every_plan() -> None:
    def plan(shape: Shape):  # noqa: ANN202
        frame, n_sub, hop, n_k, n_frames = shape[:5]
        config = EngineConfig(
            frame_samples=frame, subwindow_samples=n_sub, hop_samples=hop, n_subwindows=n_k
        )
        return share_plan(n_frames, np.asarray(config.subwindow_offsets_samples), hop)

    for shape in (IRREGULAR, IRREGULAR_K16):
        assert plan(shape).step is None  # gathers by index
    repeated = plan(REPEATED_OFFSETS_K8)
    assert repeated.step is not None and repeated.k_step is None
    for shape in (REGULAR_K16, SHARED_EVERY_HOP):
        regular = plan(shape)
        assert regular.step is not None and regular.k_step == 1
        assert regular.n_rows < shape[3] * shape[4]  # some sub-windows are shared
