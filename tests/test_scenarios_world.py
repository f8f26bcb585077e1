"""Rooms where robots stand (sslviz.simulate): yaw, talker height, walking past, fan/TV noise,
and the layouts that place the array against walls and in corners."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pyroomacoustics")

from sslviz.engine.geometry import ArrayGeometry  # noqa: E402
from sslviz.engine.localization import angular_error_deg  # noqa: E402
from sslviz.errors import SslvizError  # noqa: E402
from sslviz.simulate import simulate  # noqa: E402
from sslviz.simulate.layouts import (  # noqa: E402
    ARRAY_WALL_MIN_M,
    NEAR_WALL_M,
    TALKER_NEAR_WALL_M,
    draw_arc,
    draw_static,
    draw_walk_past,
)
from sslviz.simulate.placement import SOURCE_MARGIN_M, wall_distance_m  # noqa: E402
from sslviz.simulate.rendering import order_covering  # noqa: E402
from sslviz.simulate.scenarios import Scenario  # noqa: E402

FS = 16000
C = 343.0
TRIANGLE = np.array([[0.11547, 0.0, 0.0], [-0.05774, 0.1, 0.0], [-0.05774, -0.1, 0.0]])


def white_source(n: int, seed: int = 123) -> np.ndarray:
    return 0.3 * np.random.default_rng(seed).standard_normal(n)


def xcorr_delays(audio: np.ndarray, pairs: tuple[tuple[int, int], ...], max_lag: int) -> np.ndarray:
    """tau maximizing sum_t x_i(t) x_j(t - tau), per pair (plain cross-correlation)."""
    out = []
    for i, j in pairs:
        r = [
            np.dot(audio[max_lag:-max_lag, i], np.roll(audio[:, j], t)[max_lag:-max_lag])
            for t in range(-max_lag, max_lag + 1)
        ]
        out.append(int(np.argmax(r)) - max_lag)
    return np.array(out)


@pytest.mark.parametrize("yaw", [37.0, -120.0])
@pytest.mark.parametrize("az", [0.0, 100.0, -150.0])
def test_yawed_array_hears_the_array_frame_azimuth(yaw: float, az: float) -> None:
    # The array turned in the room: its delays are those of the array-frame azimuth.
    geom = ArrayGeometry(TRIANGLE)
    res = simulate(TRIANGLE, white_source(FS // 4), FS, az, 1.5, 0.0, math.inf, array_yaw_deg=yaw)
    measured = xcorr_delays(res.audio, geom.pairs, 12)
    expected = geom.delay_grid_samples(np.array([az]), FS, C, source_distance_m=1.5)[0]
    assert np.all(np.abs(measured - expected) <= 1.0), (measured, expected)
    np.testing.assert_allclose(res.truth_azimuth_deg, az)
    # The source stands at az + yaw in the room.
    src = np.array(res.metadata["source_positions_m"][0])
    ref = np.mean(res.metadata["mic_positions_abs_m"], axis=0)
    room_az = math.degrees(math.atan2(src[1] - ref[1], src[0] - ref[0]))
    assert angular_error_deg(np.array([room_az]), np.array([az + yaw]))[0] < 1e-6
    assert res.metadata["array_yaw_deg"] == yaw


def test_talker_above_the_array() -> None:
    res = simulate(
        TRIANGLE, white_source(FS // 4), FS, 40.0, 1.2, 0.0, math.inf, source_height_m=0.5
    )
    src = np.array(res.metadata["source_positions_m"][0])
    ref = np.mean(res.metadata["mic_positions_abs_m"], axis=0)
    assert abs(src[2] - ref[2] - 0.5) < 1e-12
    assert abs(math.hypot(src[0] - ref[0], src[1] - ref[1]) - 1.2) < 1e-12
    # The arrival is later than the horizontal distance says: the slant path is 1.3 m.
    assert res.metadata["propagation_delay_samples"] == round(1.3 / C * FS)


def test_defaults_given_explicitly_change_nothing() -> None:
    src = white_source(FS // 2)
    kw = dict(rt60_s=0.3, snr_db=10.0, noise="diffuse", n_noise_sources=2, seed=4)
    a = simulate(TRIANGLE, src, FS, 45.0, 1.5, **kw)
    b = simulate(
        TRIANGLE,
        src,
        FS,
        45.0,
        1.5,
        array_yaw_deg=0.0,
        source_height_m=0.0,
        distance_track_m=None,
        **kw,
    )
    np.testing.assert_array_equal(a.audio, b.audio)
    assert a.metadata == b.metadata


def test_walking_past_changes_distance_and_azimuth_together() -> None:
    n = 2 * FS
    az_track = [(0.0, -60.0), (2.0, 60.0)]
    d_track = [(0.0, 2.0), (1.0, 1.0), (2.0, 2.0)]
    res = simulate(
        TRIANGLE,
        white_source(n),
        FS,
        az_track,
        2.0,
        0.0,
        math.inf,
        distance_track_m=d_track,
        room_dim_m=(8.0, 8.0, 3.0),
    )
    assert res.metadata["moving"]
    pos = np.array(res.metadata["source_positions_m"])
    t = np.array(res.metadata["block_times_s"])
    ref = np.mean(res.metadata["mic_positions_abs_m"], axis=0)
    dist = np.hypot(pos[:, 0] - ref[0], pos[:, 1] - ref[1])
    np.testing.assert_allclose(dist, np.interp(t, [0.0, 1.0, 2.0], [2.0, 1.0, 2.0]), atol=1e-9)
    # The truth follows each sample's own delay: 1 m at t = 1 s arrives ~2.9 ms after emission.
    k = FS + round(1.0 / C * FS)
    assert abs(res.truth_azimuth_deg[k] - 0.0) < 0.1
    # A distance track alone makes a static azimuth move in distance only.
    still = simulate(
        TRIANGLE,
        white_source(FS // 2),
        FS,
        30.0,
        2.0,
        0.0,
        math.inf,
        distance_track_m=[(0.0, 1.0), (0.5, 2.0)],
    )
    np.testing.assert_allclose(still.truth_azimuth_deg, 30.0)
    with pytest.raises(SslvizError, match="distance"):
        simulate(
            TRIANGLE,
            white_source(1000),
            FS,
            0.0,
            1.0,
            0.0,
            math.inf,
            distance_track_m=[(0.0, 1.0), (0.0, 2.0)],
        )


@pytest.mark.parametrize("kind", ["fan", "tv"])
def test_point_noise_source(kind: str) -> None:
    src = white_source(FS)
    mask = np.ones(FS, bool)
    kw = dict(rt60_s=0.3, room_dim_m=(5.0, 4.0, 2.7), seed=2, source_mask=mask)
    clean = simulate(TRIANGLE, src, FS, 20.0, 1.5, snr_db=math.inf, **kw)
    res = simulate(
        TRIANGLE,
        src,
        FS,
        20.0,
        1.5,
        snr_db=5.0,
        noise="point",
        n_noise_sources=1,
        noise_kinds=(kind,),
        **kw,
    )
    assert res.metadata["noise_kinds"] == [kind] and res.metadata["noise"] == "point"
    pos = np.array(res.metadata["noise_positions_m"])
    ref = np.mean(res.metadata["mic_positions_abs_m"], axis=0)
    assert pos.shape == (1, 3) and np.linalg.norm(pos[0] - ref) >= 1.0
    p_s = np.mean(clean.audio[:, 0] ** 2)
    p_n = np.mean(res.noise[:, 0] ** 2)
    assert abs(10 * np.log10(p_s / p_n) - 5.0) < 0.5
    # A point source: strongly correlated between mics (the sensor noise is 20 dB below).
    assert np.corrcoef(res.noise[:, 0], res.noise[:, 1])[0, 1] > 0.3
    spec = np.abs(np.fft.rfft(res.noise[:, 0])) ** 2
    f = np.fft.rfftfreq(FS, 1 / FS)
    low = spec[f < 1000].sum() / spec.sum()
    if kind == "fan":  # tilted to the low end, with a hum
        assert low > 0.8
    else:  # a loudspeaker talker: little below 150 Hz, most energy in the speech band
        assert spec[f < 100].sum() / spec.sum() < 0.05


@pytest.mark.parametrize("where", ["free", "wall", "corner"])
@pytest.mark.parametrize("distance", [1.0, 3.0])
def test_static_layouts(where: str, distance: float) -> None:
    rng = np.random.default_rng(11)
    for k in range(20):
        near = k % 2 == 1
        layout, az = draw_static(rng, distance, where, talker_near_wall=near)  # type: ignore[arg-type]
        dim = np.array(layout.room_dim_m)
        xy = np.array(layout.array_center_m[:2])
        assert 3.5 <= dim[0] <= 10.0 and 3.0 <= dim[1] <= 8.0
        gaps = np.concatenate([xy, dim[:2] - xy])
        assert gaps.min() >= ARRAY_WALL_MIN_M
        n_near = int(np.sum(np.minimum(xy, dim[:2] - xy) < NEAR_WALL_M))
        assert n_near == {"free": 0, "wall": 1, "corner": 2}[where]
        assert layout.wall_distance_m == wall_distance_m(dim, xy)
        # The talker, back in the room frame, is inside with the simulator's margin.
        r = math.radians(az + layout.array_yaw_deg)
        p = xy + distance * np.array([math.cos(r), math.sin(r)])
        assert np.all(p >= SOURCE_MARGIN_M) and np.all(p <= dim[:2] - SOURCE_MARGIN_M)
        if near:
            assert wall_distance_m(dim, p) <= TALKER_NEAR_WALL_M
        assert 0.1 <= layout.source_height_m <= 0.6
        assert layout.array_center_m[2] + layout.source_height_m <= dim[2] - 0.3


def test_moving_layouts_stay_in_the_room_and_walk_straight() -> None:
    rng = np.random.default_rng(5)
    layout, track = draw_arc(rng, 1.5, -50.0, 3.0, "wall")
    assert track[0][0] == 0.0 and track[1] == (3.0, track[0][1] - 150.0)
    layout, az, dist = draw_walk_past(rng, 1.2, 1.0, 5.0, "free")
    t = np.array([a for a, _ in az])
    a = np.deg2rad(np.array([b for _, b in az]) + layout.array_yaw_deg)
    d = np.array([b for _, b in dist])
    pts = np.stack([d * np.cos(a), d * np.sin(a)], axis=1)  # relative to the array
    # A straight line at 1 m/s passing 1.2 m away.
    assert abs(d.min() - 1.2) < 0.01
    speed = np.linalg.norm(np.diff(pts, axis=0), axis=1) / np.diff(t)
    np.testing.assert_allclose(speed, 1.0, atol=1e-6)
    u = pts[-1] - pts[0]
    cross = (pts[:, 0] - pts[0, 0]) * u[1] - (pts[:, 1] - pts[0, 1]) * u[0]
    assert np.max(np.abs(cross)) / np.linalg.norm(u) < 1e-6
    rate = np.abs(np.diff(np.rad2deg(a)) / np.diff(t))
    assert rate.max() <= math.degrees(1.0 / 1.2) + 0.5
    dim = np.array(layout.room_dim_m)
    room = pts + np.array(layout.array_center_m[:2])
    assert np.all(room >= SOURCE_MARGIN_M) and np.all(room <= dim[:2] - SOURCE_MARGIN_M)


def test_order_covering_and_scenario_fields() -> None:
    assert order_covering((3.5, 3.0, 2.5), 0.4) > order_covering((10.0, 8.0, 3.0), 0.4)
    assert order_covering((3.5, 3.0, 2.5), 0.8) >= 2 * order_covering((3.5, 3.0, 2.5), 0.4) - 1
    s = Scenario(
        "t",
        "triangle",
        1.0,
        10.0,
        0.3,
        1,
        room_dim_m=(4.0, 3.0, 2.6),
        array_center_m=(0.5, 1.5, 1.0),
    )
    assert s.room() == ((4.0, 3.0, 2.6), (0.5, 1.5, 1.0))
    assert s.wall_distance_m == 0.5
    # Without them the room is the original seeded draw.
    plain = Scenario("t", "triangle", 1.0, 10.0, 0.3, 1)
    assert plain.room()[0][0] >= 7.6 and plain.wall_distance_m > 3.0
