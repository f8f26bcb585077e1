"""Several sources in one simulated room (sslviz.simulate.multi, sslviz.simulate.multi_scenes)."""

from __future__ import annotations

import functools

import numpy as np
import pytest

pytest.importorskip("pyroomacoustics")

from sslviz.analysis.multi_evaluation import frame_sources  # noqa: E402
from sslviz.engine.config import EngineConfig  # noqa: E402
from sslviz.engine.engine import Engine  # noqa: E402
from sslviz.engine.localization import angular_error_deg  # noqa: E402
from sslviz.errors import SslvizError  # noqa: E402
from sslviz.files.presets import load_array  # noqa: E402
from sslviz.files.sidecar import load_sidecar, write_sidecar  # noqa: E402
from sslviz.simulate.multi import (  # noqa: E402
    Source,
    activity_spans,
    noise_source,
    render,
    talker_speech,
)
from sslviz.simulate.multi_scenes import Scene, build, load  # noqa: E402

FS = 16000


def small(kind: str, **kw: object) -> Scene:
    args: dict[str, object] = {"duration_s": 3.0, "max_order": 4, "seed": 4242}
    args.update(kw)
    return Scene("test", kind, 20.0, 60.0, 1.5, 0.3, **args)  # type: ignore[arg-type]


@functools.cache
def built(kind: str) -> object:
    return build(small(kind))


def mic0_power(image: np.ndarray, active: np.ndarray) -> float:
    return float(np.mean(image[active, 0] ** 2))


def test_overlapping_talkers_sum_with_the_noise_and_overlap():
    r = built("overlap")
    assert r.audio.shape == (3 * FS, 3) and r.images.shape == (2, 3 * FS, 3)
    np.testing.assert_allclose(r.audio, r.images.sum(axis=0) + r.noise)
    assert r.labels == ("talker A", "talker B") and r.kinds == ("talker", "talker")
    np.testing.assert_array_equal(r.truth_deg[0], 20.0)
    np.testing.assert_array_equal(r.truth_deg[1], 80.0)
    both = (r.active[0] & r.active[1]).mean()
    assert both > 0.2  # they talk at the same time much of the time
    assert not np.array_equal(r.active[0], r.active[1])
    # equal level at the array (level_db 0), SNR 14 dB against talker A
    pa, pb = mic0_power(r.images[0], r.active[0]), mic0_power(r.images[1], r.active[1])
    assert pb == pytest.approx(pa, rel=1e-9)
    snr = 10 * np.log10(pa / np.mean(r.noise[:, 0] ** 2))
    assert snr == pytest.approx(14.0, abs=1e-6)


def test_alternating_talkers_take_turns():
    r = built("alternate")
    assert r.active[0].any() and r.active[1].any()
    assert (r.active[0] & r.active[1]).mean() < 0.01


def test_each_image_comes_from_its_truth_direction():
    r = built("overlap")
    geom = load_array("triangle-20cm")
    for s in range(2):
        batch = Engine(geom, EngineConfig.best()).process(r.images[s] + 0.01 * r.noise)
        truth, active = frame_sources(r.truth_deg, r.active, batch.center_sample)
        err = angular_error_deg(batch.azimuth_deg[active[s]], truth[s, active[s]])
        assert np.nanmedian(err) < 5.0, (s, np.nanmedian(err))


def test_walker_passes_the_other_talker():
    r = built("walk")
    np.testing.assert_array_equal(r.truth_deg[0], 20.0)
    b = r.truth_deg[1]
    assert b[0] == pytest.approx(-40.0, abs=0.5) and b[-1] == pytest.approx(80.0, abs=2.5)
    assert np.all(np.diff(b) >= 0)  # moving one way, through A's azimuth
    assert b.min() < 20.0 < b.max()
    truths = r.truths()
    assert truths[1].track is not None and truths[0].azimuth_deg == 20.0


@pytest.mark.parametrize("kind", ["fan", "tv"])
def test_talker_with_a_noise_source(kind):
    r = build(small(kind, level_b_db=-6.0))
    assert r.kinds == ("talker", kind)
    share = r.active[1].mean()
    assert share > 0.9  # stationary: active (almost) all along
    pa, pb = mic0_power(r.images[0], r.active[0]), mic0_power(r.images[1], r.active[1])
    assert 10 * np.log10(pb / pa) == pytest.approx(-6.0, abs=1e-6)


def test_fan_is_always_active_and_tv_is_babble():
    fan, fan_mask = noise_source("fan", FS, FS, 1)
    assert fan_mask.all() and np.sqrt(np.mean(fan**2)) == pytest.approx(1.0)
    tv, _ = noise_source("tv", FS, FS, 1)
    assert not np.allclose(tv, fan[: tv.size])
    with pytest.raises(SslvizError):
        noise_source("radio", FS, FS, 1)  # type: ignore[arg-type]


def test_talkers_keep_their_own_voice():
    a, ma = talker_speech(FS, 3.0, 0, [(0.3, 3.0)], seed=1)
    b, mb = talker_speech(FS, 3.0, 1, [(0.3, 3.0)], seed=1)
    assert a.shape == b.shape == ma.shape == (3 * FS,)
    assert not np.allclose(a, b)
    assert not ma[: int(0.26 * FS)].any() and ma.any()
    # speech only inside the turn
    c, mc = talker_speech(FS, 3.0, 2, [(1.0, 2.0)], seed=1)
    assert not np.any(c[: FS - 1]) and not np.any(c[2 * FS + 1 :])


def test_truths_go_to_a_sidecar_and_back(tmp_path):
    r = built("walk")
    truths = r.truths()
    write_sidecar(tmp_path / "w.toml", load_array("triangle-20cm"), sources=truths)
    meta = load_sidecar(tmp_path / "w.wav")
    assert meta is not None and meta.sources == truths
    # the spans cover the activity mask
    spans = truths[0].speech_s
    assert spans is not None
    t = np.arange(r.active.shape[1]) / FS
    inside = truths[0].speech_at(t)
    assert inside is not None and inside[r.active[0]].all()


def test_activity_spans_merge_short_gaps():
    mask = np.zeros(1000, dtype=bool)
    mask[100:200] = True
    mask[205:300] = True
    mask[600:700] = True
    assert activity_spans(mask, 1000, 0.01) == ((0.1, 0.3), (0.6, 0.7))


def test_render_checks_its_sources():
    with pytest.raises(SslvizError):
        render(np.zeros((3, 3)), [], FS, 0.3, 14.0, (7, 6, 3))
    s1 = Source("a", "talker", np.ones(100), np.ones(100, bool), 0.0, 1.0)
    s2 = Source("b", "talker", np.ones(50), np.ones(50, bool), 0.0, 1.0)
    with pytest.raises(SslvizError):
        render(np.zeros((3, 3)), [s1, s2], FS, 0.3, 14.0, (7, 6, 3))


def test_scenes_are_deterministic_and_cached(tmp_path):
    scene = small("overlap")
    first = load(scene, tmp_path)
    assert len(list(tmp_path.glob("*.npz"))) == 1
    again = load(scene, tmp_path)
    np.testing.assert_array_equal(first.audio, again.audio)
    np.testing.assert_array_equal(first.active, again.active)
    assert again.labels == ("talker A", "talker B")
    np.testing.assert_allclose(first.audio, built("overlap").audio, atol=1e-7)  # float32 cache
