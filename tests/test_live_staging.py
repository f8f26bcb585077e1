"""Live staging: device blocks in, fixed-size batches out, dropped blocks zero-filled."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sslviz.app.latency import ArrivalLog
from sslviz.app.live_staging import Staging


def run_staging(
    sizes: list[int], lost: set[int], batch: int, target: int | None
) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray], Staging]:
    """Feed blocks of ``sizes`` (those in ``lost`` dropped); return the audio sent, what was
    written, the fed batches (copies) and the staging."""
    rng = np.random.default_rng(len(sizes))
    audio = rng.standard_normal((sum(sizes), 2))
    written: list[np.ndarray] = []
    fed: list[np.ndarray] = []
    staging = Staging(
        batch,
        max(sizes),
        2,
        target,
        ArrivalLog(16000, 16000, 512),
        write=lambda x: written.append(x.copy()),
        feed=lambda x: fed.append(x.copy()),
    )
    start = 0
    for k, n in enumerate(sizes):
        if k not in lost and not staging.done:
            staging.take(audio[start : start + n], start, float(k))
        start += n
    staging.flush()
    return audio, written, fed, staging


@settings(max_examples=60, deadline=None)
@given(
    sizes=st.lists(st.integers(1, 700), min_size=1, max_size=30),
    lost_mask=st.lists(st.booleans(), min_size=30, max_size=30),
    batch=st.integers(1, 1024),
    target_share=st.one_of(st.none(), st.floats(0.0, 1.2)),
)
def test_batches_are_the_audio_with_dropped_blocks_as_zeros(
    sizes: list[int], lost_mask: list[bool], batch: int, target_share: float | None
) -> None:
    lost = {k for k, drop in enumerate(lost_mask[: len(sizes)]) if drop}
    total = sum(sizes)
    target = None if target_share is None else int(target_share * total)
    audio, written, fed, staging = run_staging(sizes, lost, batch, target)

    expect = audio.copy()
    start = 0
    for k, n in enumerate(sizes):
        if k in lost:
            expect[start : start + n] = 0.0
        start += n
    # Trailing drops are never seen (no later block reveals them), so they are not filled.
    last_taken = max((k for k in range(len(sizes)) if k not in lost), default=-1)
    end = sum(sizes[: last_taken + 1])
    if target is not None:
        end = min(end, target)
    expect = expect[:end]

    got_written = np.concatenate(written) if written else np.zeros((0, 2))
    got_fed = np.concatenate(fed) if fed else np.zeros((0, 2))
    np.testing.assert_array_equal(got_written, expect)
    np.testing.assert_array_equal(got_fed, expect)
    assert staging.samples_in == end
    # Every batch but the last is at least a full batch (a block may overfill it).
    assert all(b.shape[0] >= batch for b in fed[:-1])
    assert not staging.pending


def test_gap_zeros_are_counted_and_a_target_inside_a_gap_stops_there() -> None:
    _, _, fed, staging = run_staging([100, 100, 100, 100], {1, 2}, 64, None)
    assert staging.gap_samples == 200
    assert sum(b.shape[0] for b in fed) == 400
    _, written, _, staging = run_staging([100, 100, 100, 100], {1, 2}, 64, 150)
    assert staging.done
    assert staging.samples_in == 150 and staging.gap_samples == 50
    assert sum(w.shape[0] for w in written) == 150
