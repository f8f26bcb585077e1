"""The WAV block source: the same float64 samples as libsndfile's own conversion, in order."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from sslviz.sources.wav import open_wav, read_blocks, read_int16


@pytest.mark.parametrize("subtype", ["PCM_16", "PCM_24", "PCM_32", "PCM_U8", "FLOAT", "DOUBLE"])
def test_blocks_equal_libsndfile_float64(tmp_path: Path, subtype: str) -> None:
    x = np.random.default_rng(4).uniform(-1.0, 1.0, (10_007, 3))
    x[:3] = [[-1.0, 0.0, 1.0 - 2.0**-15]] * 3  # full scale, zero, largest positive
    path = tmp_path / f"{subtype}.wav"
    sf.write(path, x, 16000, subtype=subtype)
    expected, _ = sf.read(str(path), dtype="float64", always_2d=True)
    blocks = list(read_blocks(open_wav(path), 4096))
    assert [b.shape for b in blocks] == [(4096, 3), (4096, 3), (1815, 3)]
    assert all(b.dtype == np.float64 for b in blocks)
    assert np.array_equal(np.concatenate(blocks), expected)


@pytest.mark.parametrize("subtype", ["PCM_16", "FLOAT"])
def test_read_int16_one_channel_or_all(tmp_path: Path, subtype: str) -> None:
    x = np.random.default_rng(5).uniform(-0.9, 0.9, (3001, 4))
    path = tmp_path / f"{subtype}.wav"
    sf.write(path, x, 48000, subtype=subtype)
    expected, _ = sf.read(str(path), dtype="int16", always_2d=True)
    if subtype == "FLOAT":  # libsndfile's int16 of float samples is unscaled (+-1 here)
        samples, _ = sf.read(str(path), dtype="float64", always_2d=True)
        expected = np.rint(samples * 32767.0).astype(np.int16)
    info = open_wav(path)
    for channel in range(4):
        got = read_int16(info, channel)
        assert got.dtype == np.int16 and got.flags.c_contiguous
        assert np.array_equal(got, expected[:, channel : channel + 1])
    assert np.array_equal(read_int16(info), expected)
