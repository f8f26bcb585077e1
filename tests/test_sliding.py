"""engine.sliding.running_extreme: the direct windowed minimum/maximum, for any split."""

from __future__ import annotations

import numpy as np
import pytest

from sslviz.engine.sliding import running_extreme


@pytest.mark.parametrize("reduce", [np.minimum, np.maximum], ids=["min", "max"])
@pytest.mark.parametrize("window", [1, 2, 7, 40])
def test_running_extreme_is_the_direct_extreme_for_any_split(reduce: np.ufunc, window: int) -> None:
    rng = np.random.default_rng(window)
    values = rng.normal(size=101)
    expect = np.array([reduce.reduce(values[max(0, f - window + 1) : f + 1]) for f in range(101)])
    whole, _ = running_extreme(np.zeros(0), values, window, reduce)
    np.testing.assert_array_equal(whole, expect)
    history, parts = np.zeros(0), []
    for a, b in zip([0, 3, 4, 30, 77], [3, 4, 30, 77, 101], strict=True):
        out, history = running_extreme(history, values[a:b], window, reduce)
        parts.append(out)
        assert history.size <= window - 1
    np.testing.assert_array_equal(np.concatenate(parts), whole)
