"""``sslviz check``'s analysis (sslviz.analysis.check) on simulated recordings with faults.

Every fault is built from a clean simulated room (pyroomacoustics + espeak-ng speech, 4 s, own
seeds 72_000+: neither the rooms the checks were tuned on, 71_000+, nor the benchmark's) and
must be named, with its WAV channel. Clean rooms, including 3 m at RT60 0.6 s, diffuse noise
and a moving talker, give no ``fail``. Two fixes are replayed through the engine: their
accuracy is within 3 points of the true array's.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

pytest.importorskip("pyroomacoustics")
if shutil.which("espeak-ng") is None:  # pragma: no cover - depends on the environment
    pytest.skip("needs espeak-ng", allow_module_level=True)

from sslviz.analysis.check.order import isometry, symmetries  # noqa: E402
from sslviz.analysis.check.report import CheckReport  # noqa: E402
from sslviz.analysis.check.run import run_checks  # noqa: E402
from sslviz.analysis.evaluation import GroupScore  # noqa: E402
from sslviz.engine.config import EngineConfig  # noqa: E402
from sslviz.engine.engine import Engine  # noqa: E402
from sslviz.engine.geometry import ArrayGeometry  # noqa: E402
from sslviz.simulate.scenarios import Room, Scenario, load  # noqa: E402

FS = 16000
SEED = 72_000
_ROOMS: dict[Scenario, Room] = {}

TRIANGLE_1M = Scenario("test", "triangle", 1.0, 20.0, 0.3, SEED, duration_s=4.0)
SQUARE_1M = Scenario("test", "square-4mic-10cm", 1.0, 110.0, 0.3, SEED + 1, duration_s=4.0)
CLEAN = [
    TRIANGLE_1M,
    SQUARE_1M,
    Scenario("test", "triangle", 3.0, -60.0, 0.6, SEED + 2, duration_s=4.0),
    Scenario("test", "triangle", 2.0, 150.0, 0.3, SEED + 3, noise="diffuse", duration_s=4.0),
    Scenario("test", "triangle", 2.0, ((0.0, -60.0), (4.0, 80.0)), 0.3, SEED + 4, duration_s=4.0),
    Scenario("test", "respeaker-usb-v2", 2.0, -100.0, 0.3, SEED + 5, duration_s=4.0),
]


def room(scenario: Scenario) -> Room:
    """Simulated once per session (no disk cache: tests must not depend on one)."""
    if scenario not in _ROOMS:
        _ROOMS[scenario] = load(scenario, cache_dir=None)
    return _ROOMS[scenario]


def truth_fn(r: Room):
    return lambda t: r.truth_deg[np.clip((np.asarray(t) * FS).astype(int), 0, r.truth_deg.size - 1)]


def check(r: Room, audio: np.ndarray, geometry: ArrayGeometry | None = None, truth: bool = True):
    geometry = geometry or ArrayGeometry(r.geometry.positions_m, name="test")
    return run_checks(audio, FS, geometry, truth_deg=truth_fn(r) if truth else None)


def named(report: CheckReport, name: str, channels: set[int] | None = None) -> bool:
    """``name`` is among the problems, concerning ``channels`` (a subset) when given."""
    for p in report.problems:
        if p.check == name and (channels is None or channels <= set(p.channels)):
            return True
    return False


def accuracy(r: Room, audio_mics: np.ndarray, geometry: ArrayGeometry) -> float:
    g = GroupScore()
    batch = Engine(geometry, EngineConfig.best()).process(audio_mics)
    g.add(batch.center_sample, batch.azimuth_deg, r.truth_deg, r.speech, r.scenario.moving)
    return g.accuracy


@pytest.mark.parametrize("scenario", CLEAN, ids=lambda s: s.name)
@pytest.mark.parametrize("with_truth", [True, False], ids=["truth", "no-truth"])
def test_clean_recordings_give_no_fail(scenario: Scenario, with_truth: bool) -> None:
    r = room(scenario)
    report = check(r, r.audio, truth=with_truth)
    fails = [p for p in report.problems if p.status == "fail"]
    assert not fails, fails
    assert report.fix is None
    assert report.delays is not None and report.order is not None
    assert report.n_confident_frames >= 6


@pytest.mark.parametrize("scenario", [TRIANGLE_1M, SQUARE_1M], ids=["triangle", "square"])
def test_channel_faults_are_named_with_their_channel(scenario: Scenario) -> None:
    r = room(scenario)
    a = r.audio
    others = np.delete(a, 1, axis=1)
    top = 0.3 * np.abs(a[:, 1]).max()
    faults = {
        "dead": np.column_stack([a[:, :1], np.zeros(len(a)), a[:, 2:]]),
        "clipping": _with(a, 1, np.clip(a[:, 1], -top, top)),
        "dc_offset": _with(a, 1, a[:, 1] + 0.1),
        "polarity": _with(a, 1, -a[:, 1]),
        "gain": _with(a, 1, a[:, 1] * 10 ** (-12 / 20)),
        "duplicate": _with(a, 1, others.mean(axis=1)),
    }  # fmt: skip
    for name, audio in faults.items():
        report = check(r, audio)
        assert named(report, name, {1}), (name, report.problems)
        assert not any(p.check == "channel_order" for p in report.problems), (name, report.problems)
    copy = check(r, _with(a, 1, a[:, 0]))
    assert named(copy, "duplicate", {0, 1}), copy.problems


def _with(a: np.ndarray, channel: int, column: np.ndarray) -> np.ndarray:
    out = a.copy()
    out[:, channel] = column
    return out


@pytest.mark.parametrize("scenario", [TRIANGLE_1M, SQUARE_1M], ids=["triangle", "square"])
@pytest.mark.parametrize("kind", ["swap", "cyclic", "reversed"])
def test_channel_order_is_found_and_fixed(scenario: Scenario, kind: str) -> None:
    r = room(scenario)
    n = r.audio.shape[1]
    # wav[:, c] = mic order[c]: mic m is on WAV channel order.index(m).
    orders = {"swap": [1, 0, *range(2, n)], "cyclic": [*range(1, n), 0]}
    order = orders.get(kind, list(range(n))[::-1])
    report = check(r, r.audio[:, order])
    moved = {c for c in range(n) if order[c] != c}
    assert named(report, "channel_order", moved), report.problems
    assert report.fix is not None
    assert list(report.fix.channels) == [order.index(m) for m in range(n)]


def test_mirror_and_rotation_are_found_with_a_known_direction() -> None:
    r = room(SQUARE_1M)
    pos = r.geometry.positions_m
    mirrored = ArrayGeometry(pos * np.array([1.0, -1.0, 1.0]), name="mirrored")
    assert named(check(r, r.audio, mirrored), "orientation")
    rotated = ArrayGeometry(np.column_stack([-pos[:, 1], pos[:, 0], pos[:, 2]]), name="rot90")
    assert named(check(r, r.audio, rotated), "orientation")
    # Without a direction the report says what cannot be told.
    blind = check(r, r.audio, rotated, truth=False)
    message = next(x for x in blind.results if x.check == "orientation").message
    assert "8 of 24" in message


def test_a_triangle_rotated_by_90_deg_is_fixed_by_its_positions() -> None:
    r = room(TRIANGLE_1M)
    pos = r.geometry.positions_m
    rotated = ArrayGeometry(np.column_stack([-pos[:, 1], pos[:, 0], pos[:, 2]]), name="rot90")
    report = check(r, r.audio, rotated)
    assert named(report, "orientation")
    assert report.fix is not None
    fixed = ArrayGeometry(report.fix.mics_m, channels=report.fix.channels)
    true_acc = accuracy(r, r.audio, r.geometry)
    assert accuracy(r, r.audio[:, list(report.fix.channels)], fixed) >= true_acc - 0.03


@pytest.mark.parametrize("factor", [2.0, 0.5, 1000.0])
def test_spacing_faults_are_named_and_the_fix_scales_back(factor: float) -> None:
    r = room(SQUARE_1M)
    pos = r.geometry.positions_m
    wrong = ArrayGeometry(pos * factor, name="wrong")
    report = check(r, r.audio, wrong)
    assert named(report, "spacing"), report.problems
    assert report.fix is not None
    scale = np.linalg.norm(report.fix.mics_m - report.fix.mics_m.mean(0)) / np.linalg.norm(pos)
    assert scale == pytest.approx(1.0, rel=0.1)


def test_the_fix_of_swapped_channels_replays_as_the_true_array() -> None:
    r = room(TRIANGLE_1M)
    wav = r.audio[:, [1, 0, 2]]
    report = check(r, wav)
    assert report.fix is not None
    fixed = ArrayGeometry(report.fix.mics_m, channels=report.fix.channels)
    true_acc = accuracy(r, r.audio, r.geometry)
    assert accuracy(r, wav, ArrayGeometry(r.geometry.positions_m)) < true_acc - 0.3
    assert accuracy(r, wav[:, list(report.fix.channels)], fixed) >= true_acc - 0.03


@pytest.mark.parametrize("delay", [3, 5])
@pytest.mark.parametrize("scenario", [TRIANGLE_1M, SQUARE_1M], ids=["triangle", "square"])
def test_a_delayed_channel_is_named(scenario: Scenario, delay: int) -> None:
    r = room(scenario)
    a = r.audio.copy()
    a[delay:, 1] = r.audio[:-delay, 1]
    a[:delay, 1] = 0.0
    report = check(r, a)
    # Named as an offset or a delay beyond the limit when the room lets it be told; at worst a
    # problem with channel 1 (a shifted channel can read as a swapped one).
    assert not report.ok
    assert 1 in {c for p in report.problems for c in p.channels}, report.problems


def test_array_symmetries() -> None:
    triangle = room(TRIANGLE_1M).geometry
    square = room(SQUARE_1M).geometry
    assert len(symmetries(triangle)) == 6
    assert len(symmetries(square)) == 8
    # Swapping mics 1 and 2 of the triangle (mic 0 on +x) is its mirror image across x.
    angle, mirror = isometry(triangle, (0, 2, 1))
    assert mirror and abs(angle) < 1.0
