"""The fence around the tracker's private SciPy transforms (sslviz/engine/tracker.py).

The tracker calls ``scipy.fft._pocketfft.pypocketfft`` with positional arguments, to skip the
public functions' dispatch. These tests fail when a SciPy upgrade moves those functions or
changes what their positional arguments mean.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.fft

from sslviz.engine import tracker
from sslviz.engine.tracker import AzimuthTracker, public_c2r, public_r2c


def test_the_tracker_uses_scipys_private_transforms() -> None:
    from scipy.fft._pocketfft import pypocketfft  # an ImportError here: SciPy moved them

    assert tracker._r2c is pypocketfft.r2c
    assert tracker._c2r is pypocketfft.c2r


@pytest.mark.parametrize("n_azimuths", [360, 45])
def test_private_transforms_take_the_arguments_the_tracker_passes(n_azimuths: int) -> None:
    rng = np.random.default_rng(0)
    a = rng.random((7, n_azimuths))
    out = np.empty((7, n_azimuths // 2 + 1), dtype=np.complex128)
    # (array, axes, forward, inorm, out, nthreads): forward, unscaled, written into out.
    assert tracker._r2c(a, (1,), True, 0, out, 1) is out
    np.testing.assert_array_equal(out, scipy.fft.rfft(a, axis=1))
    np.testing.assert_array_equal(out, public_r2c(a, (1,), True, 0, np.empty_like(out), 1))
    spec = out * rng.random(out.shape)
    # (array, axes, n, forward, inorm, out, nthreads): inverse, scaled by 1 / n, a new array.
    back = tracker._c2r(spec, (1,), n_azimuths, False, 2, None, 1)
    np.testing.assert_array_equal(back, scipy.fft.irfft(spec, n_azimuths, axis=1))
    np.testing.assert_array_equal(back, public_c2r(spec, (1,), n_azimuths, False, 2, None, 1))


def test_the_public_fallback_gives_the_same_tracker(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(1)
    evidence, weight = 3.0 * rng.standard_normal((200, 72)), rng.uniform(0.0, 1.0, 200)

    def run() -> np.ndarray:
        t = AzimuthTracker(72, 5.0, 0.016, 0.5, 60.0, 20.0, 0.002, 1e-4, 3, 0.05, 0.8)
        return np.concatenate([t.run(evidence[k : k + 37], weight[k : k + 37])[0]
                               for k in range(0, 200, 37)])  # fmt: skip

    private = run()
    monkeypatch.setattr(tracker, "_r2c", public_r2c)
    monkeypatch.setattr(tracker, "_c2r", public_c2r)
    np.testing.assert_array_equal(run(), private)
