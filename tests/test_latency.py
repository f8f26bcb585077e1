"""Live latency: frames dated by the arrival of the block that held their last sample."""

from __future__ import annotations

import numpy as np

from sslviz.app.latency import ArrivalLog


def test_a_frame_is_dated_by_the_block_holding_its_last_input_sample() -> None:
    log = ArrivalLog(input_rate_hz=48000, engine_rate_hz=16000, frame_samples=512)
    for k in range(1, 11):  # blocks of 480 input samples (10 ms) arriving every 10 ms
        log.add(480 * k, 0.01 * k)
    # Centre 256: last engine sample 512 -> input sample 1536, in the 4th block (ends at 1920).
    # Centre 0: last sample 256 -> 768, in the 2nd block. Centre 896 -> 3456, the 8th block.
    got = log.latency_ms(np.array([0, 256, 896]), now_s=0.1)
    np.testing.assert_allclose(got, [80.0, 60.0, 20.0])


def test_a_frame_needing_a_block_not_yet_logged_takes_the_latest() -> None:
    log = ArrivalLog(input_rate_hz=16000, engine_rate_hz=16000, frame_samples=512)
    log.add(256, 1.0)
    log.add(512, 1.5)
    np.testing.assert_allclose(log.latency_ms(np.array([256, 4096]), now_s=2.0), [500.0, 500.0])
    # A block boundary exactly at the last sample counts that block, not the next one.
    np.testing.assert_allclose(log.latency_ms(np.array([0]), now_s=2.0), [1000.0])
