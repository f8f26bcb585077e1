"""StreamingResampler: equal to resample_poly, bit-exact under any block split, bounded."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from scipy.signal import resample_poly

from sslviz.engine import resample
from sslviz.engine.resample import StreamingResampler

# (rate_in, expected up, expected down) for rate_out = 16000.
RATES = [(48000, 1, 3), (44100, 160, 441), (8000, 2, 1), (22050, 320, 441), (32000, 1, 2)]


def _noise(n_samples: int, n_channels: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).standard_normal((n_samples, n_channels))


def _split(n_samples: int, rng: np.random.Generator, sizes: list[int]) -> list[int]:
    """Block boundaries with block sizes drawn from ``sizes`` (seeded), ending at n_samples."""
    bounds = [0]
    while bounds[-1] < n_samples:
        bounds.append(min(bounds[-1] + int(rng.choice(sizes)), n_samples))
    return bounds


def _stream(r: StreamingResampler, x: np.ndarray, bounds: list[int]) -> np.ndarray:
    """Push x in the blocks given by ``bounds``, then flush; the concatenated output."""
    parts = [r.push(x[a:b]) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    parts.append(r.flush())
    for p in parts:
        assert p.dtype == np.float64
        assert p.ndim == 2 and p.shape[1] == x.shape[1]
    return np.concatenate(parts)


@pytest.mark.parametrize(("rate_in", "up", "down"), RATES)
def test_matches_resample_poly(rate_in: int, up: int, down: int) -> None:
    # An odd length, so that the last output straddles the end of the signal.
    n = rate_in // 5 + 7
    x = _noise(n, 4, seed=rate_in)
    r = StreamingResampler(rate_in, 16000, n_channels=4)
    assert (r.up, r.down, r.is_identity) == (up, down, False)

    bounds = _split(n, np.random.default_rng(1), [1, 7, 256, 1000, 4096])
    y = _stream(r, x, bounds)
    ref = resample_poly(x, up, down, axis=0)
    assert y.shape == ref.shape == (-(-n * up // down), 4)
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-10)


@pytest.mark.parametrize(("rate_in", "up", "down"), RATES)
def test_chunking_is_bit_exact(rate_in: int, up: int, down: int) -> None:
    n = rate_in // 20 + 3  # 50 ms: size-1 blocks stay fast
    x = _noise(n, 3, seed=7)
    whole = _stream(StreamingResampler(rate_in, 16000, 3), x, [0, n])
    rng = np.random.default_rng(rate_in)
    splits = {
        "ones": list(range(n + 1)),
        "sevens": _split(n, rng, [7]),
        "random small": _split(n, rng, [1, 2, 3, 5, 11]),
        "random mixed": _split(n, rng, [1, 7, 256, 1000]),
    }
    for name, bounds in splits.items():
        y = _stream(StreamingResampler(rate_in, 16000, 3), x, bounds)
        assert np.array_equal(y, whole), f"{rate_in} Hz, {name} blocks"


def test_push_returns_outputs_as_soon_as_they_are_final() -> None:
    # Outputs returned by push never change with later input (they equal the prefix of the
    # one-shot result), and only about one filter half-length is held back.
    rate_in = 44100
    r = StreamingResampler(rate_in, 16000, 2)
    x = _noise(rate_in // 10, 2, seed=3)
    ref = resample_poly(x, r.up, r.down, axis=0)
    got: list[np.ndarray] = []
    held_back_max = 10 * max(r.up, r.down) / r.down + 2  # filter half-length, in outputs
    for a, b in zip(range(0, 4000, 500), range(500, 4500, 500), strict=True):
        got.append(r.push(x[a:b]))
        n_got = sum(g.shape[0] for g in got)
        assert -(-b * r.up // r.down) - n_got <= held_back_max
        # Far from the end, the zero padding of resample_poly plays no part.
        np.testing.assert_allclose(np.concatenate(got), ref[:n_got], rtol=0, atol=1e-10)
    assert n_got > 0


def test_identity_passes_float64_copies() -> None:
    r = StreamingResampler(16000, 16000, n_channels=2)
    assert (r.up, r.down, r.is_identity) == (1, 1, True)
    x = _noise(1000, 2, seed=0).astype(np.float32)
    y = r.push(x)
    assert y.dtype == np.float64
    assert np.array_equal(y, x.astype(np.float64))
    x64 = _noise(10, 2, seed=1)
    y64 = r.push(x64)
    assert np.array_equal(y64, x64) and not np.shares_memory(y64, x64)
    assert r.flush().shape == (0, 2)


def test_gcd_reduction() -> None:
    r = StreamingResampler(96000, 48000)
    assert (r.up, r.down) == (1, 2)
    r = StreamingResampler(11025, 16000)
    assert (r.up, r.down) == (640, 441)


def test_sine_keeps_its_frequency_and_amplitude() -> None:
    fs_in, fs_out, f0 = 48000, 16000, 1000.0
    t = np.arange(fs_in) / fs_in  # 1 s
    x = np.sin(2 * np.pi * f0 * t)[:, None]
    r = StreamingResampler(fs_in, fs_out)
    y = np.concatenate([r.push(x[i : i + 480]) for i in range(0, fs_in, 480)] + [r.flush()])
    assert y.shape == (fs_out, 1)
    spectrum = np.abs(np.fft.rfft(y[:, 0] * np.hanning(fs_out)))
    peak_hz = np.fft.rfftfreq(fs_out, d=1 / fs_out)[np.argmax(spectrum)]  # 1 Hz bins
    assert peak_hz == pytest.approx(f0, abs=1.0)
    # Passband gain ~1 and no shift: compare with the ideal sine away from the edges.
    t_out = np.arange(fs_out) / fs_out
    ideal = np.sin(2 * np.pi * f0 * t_out)
    np.testing.assert_allclose(y[200:-200, 0], ideal[200:-200], atol=1e-3)


def test_float32_input_and_reset() -> None:
    x = _noise(5000, 2, seed=5).astype(np.float32)
    r = StreamingResampler(48000, 16000, 2)
    first = np.concatenate([r.push(x[:1234]), r.push(x[1234:]), r.flush()])
    ref = resample_poly(x.astype(np.float64), 1, 3, axis=0)
    np.testing.assert_allclose(first, ref, rtol=0, atol=1e-10)
    # flush ends the stream: the same resampler then gives the same result again.
    again = np.concatenate([r.push(x), r.flush()])
    assert np.array_equal(again, first)
    # reset() mid-stream discards the partial stream.
    r.push(_noise(777, 2, seed=6))
    r.reset()
    assert np.array_equal(np.concatenate([r.push(x), r.flush()]), first)


def test_memory_is_bounded_on_long_streams() -> None:
    r = StreamingResampler(44100, 16000, 2)
    block = _noise(441, 2, seed=9)
    kept = []
    for _ in range(400):  # 4 s
        r.push(block)
        kept.append(r._buf.shape[1])  # input samples held per channel
    assert max(kept) < 2000
    assert max(kept[-100:]) <= max(kept[:100])


def test_empty_stream_and_empty_blocks() -> None:
    r = StreamingResampler(44100, 16000, 3)
    assert r.push(np.zeros((0, 3))).shape == (0, 3)
    assert r.flush().shape == (0, 3)


@pytest.mark.parametrize("bad", [0, -16000, 16000.0, True, "16000", None])
def test_rejects_bad_rates(bad: object) -> None:
    with pytest.raises(ValueError, match="rate_in_hz"):
        StreamingResampler(bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="rate_out_hz"):
        StreamingResampler(48000, bad)  # type: ignore[arg-type]


def test_rejects_bad_channels_and_blocks() -> None:
    with pytest.raises(ValueError, match="n_channels"):
        StreamingResampler(48000, 16000, 0)
    for rate_in in (48000, 16000):  # resampling and identity validate alike
        r = StreamingResampler(rate_in, 16000, n_channels=4)
        with pytest.raises(ValueError, match="shape"):
            r.push(np.zeros((100, 3)))
        with pytest.raises(ValueError, match="shape"):
            r.push(np.zeros(100))
        with pytest.raises(ValueError, match="float"):
            r.push(np.zeros((100, 4), dtype=np.int16))


# Rates whose reduced ratio is large (primes): no polyphase table, coefficients per chunk.
ODD_RATES = [8009, 44101, 95989]


@pytest.mark.parametrize("rate_in", ODD_RATES)
def test_odd_rates_match_resample_poly(rate_in: int) -> None:
    n = rate_in // 10 + 5
    x = _noise(n, 2, seed=rate_in)
    r = StreamingResampler(rate_in, 16000, n_channels=2)
    assert r.up == 16000 and r.down == rate_in
    y = _stream(r, x, _split(n, np.random.default_rng(2), [1, 7, 300, 5000]))
    ref = resample_poly(x, r.up, r.down, axis=0)
    assert y.shape == ref.shape
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize("rate_in", ODD_RATES)
def test_odd_rates_chunking_is_bit_exact(rate_in: int) -> None:
    n = rate_in // 50 + 3  # 20 ms: size-1 blocks stay fast
    x = _noise(n, 3, seed=11)
    whole = _stream(StreamingResampler(rate_in, 16000, 3), x, [0, n])
    rng = np.random.default_rng(rate_in)
    for sizes in ([1, 2, 3], [7], [1, 64, 1000]):
        y = _stream(StreamingResampler(rate_in, 16000, 3), x, _split(n, rng, sizes))
        assert np.array_equal(y, whole), f"{rate_in} Hz, blocks of {sizes}"


@pytest.mark.parametrize("rate_in", [44100, 11025, 48000])
def test_per_chunk_coefficients_equal_the_table(monkeypatch, rate_in: int) -> None:
    # The same ratio through both paths: the closed form equals firwin's table to rounding.
    x = _noise(rate_in // 10, 2, seed=4)
    table = _stream(StreamingResampler(rate_in, 16000, 2), x, [0, x.shape[0]])
    monkeypatch.setattr(resample, "_TABLE_MAX_RATE", 0)
    lean = StreamingResampler(rate_in, 16000, 2)
    assert lean._lean
    y = _stream(lean, x, _split(x.shape[0], np.random.default_rng(5), [1, 99, 2000]))
    np.testing.assert_allclose(y, table, rtol=0, atol=1e-13)


def test_common_rates_keep_the_table() -> None:
    # Their outputs stay bit-identical to earlier versions because they keep the table path.
    for rate_in in (8000, 11025, 22050, 32000, 44100, 48000, 88200, 96000, 192000, 384000):
        assert not StreamingResampler(rate_in, 16000, 2)._lean, rate_in


def test_memory_does_not_grow_with_a_prime_rate() -> None:
    # 383987 Hz is prime: a table would hold 7.7 million coefficients (62 MB), and its design
    # and gather took 574 MB of peak RSS for 0.5 s of audio.
    x = _noise(383987 // 5, 3, seed=8)
    tracemalloc.start()
    try:
        r = StreamingResampler(383987, 16000, 3)
        n_out = sum(r.push(x[i : i + 4096]).shape[0] for i in range(0, x.shape[0], 4096))
        n_out += r.flush().shape[0]
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert n_out == -(-x.shape[0] * 16000 // 383987)
    assert peak < 8 * 2**20, f"peak {peak / 2**20:.1f} MB"
