"""Cache files of simulated rooms (sslviz.simulate.cache.save_npz)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sslviz.simulate.cache import save_npz


@pytest.mark.parametrize("compressed", [True, False])
def test_a_cache_file_is_written_whole_and_leaves_no_temporary(
    tmp_path: Path, compressed: bool
) -> None:
    path = tmp_path / "rooms" / "abc.npz"
    audio = np.arange(12, dtype=np.float32).reshape(4, 3)
    save_npz(path, compressed=compressed, audio=audio, rt60=np.float64(0.4))
    with np.load(path) as z:
        np.testing.assert_array_equal(z["audio"], audio)
        assert float(z["rt60"]) == 0.4
    assert sorted(p.name for p in path.parent.iterdir()) == ["abc.npz"]
    save_npz(path, compressed=compressed, audio=audio[:1])  # replaces the old file
    with np.load(path) as z:
        assert z["audio"].shape == (1, 3) and "rt60" not in z
