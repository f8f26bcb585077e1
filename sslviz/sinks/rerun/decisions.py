"""The post-filter's decisions as Rerun ``StateChange`` series, logged only where they change."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sslviz.analysis.explain import REJECTED, pair_state
from sslviz.engine import result as res
from sslviz.engine.result import FrameBatch
from sslviz.sinks.rerun.arrow import LazyTime, masked_time_columns, scalars_column, states_column
from sslviz.sinks.rerun.paths import Paths
from sslviz.sinks.rerun.sender import Sender


class DecisionLogger:
    """Logs each batch's global and per-pair decisions and the post-filter's residuals; keeps
    the last frame's states, so a state carried over a batch boundary is not logged twice."""

    def __init__(self, recording: Sender, paths: Paths, labels: Sequence[str]):
        self.rec = recording
        self.paths = paths
        self.labels = list(labels)
        self._global_state: str | None = None
        self._pair_state: list[str] | None = None

    def log(self, batch: FrameBatch, times: list[LazyTime], ns: np.ndarray) -> None:
        """Post-filter decision per frame as StateChange, only where the state changes."""
        reason = res.reason_labels(batch.reason)
        n_pairs = batch.pair_rejected.shape[1]
        rec = self.rec
        # Global decision.
        changed = np.ones(len(reason), dtype=bool)
        changed[1:] = reason[1:] != reason[:-1]
        if self._global_state is not None:
            changed[0] = reason[0] != self._global_state
        if changed.any():
            rec.send_columns(
                self.paths.postfilter_decision,
                masked_time_columns(batch.frame_index, ns, changed),
                states_column(reason[changed].tolist()),
            )
        self._global_state = str(reason[-1])
        # Per pair. The states are compared as integer keys (reason, blamed) and spelled out
        # only where they change: string arrays cost several us a frame.
        codes, inverse = np.unique(batch.reason, return_inverse=True)
        is_reject = np.isin(codes, REJECTED)[inverse]
        # Every (reason, blamed) key spelled out once: key = 2 * reason index + blamed.
        spelled = np.array(
            [
                pair_state(res.PostFilterReason(code), blamed)
                for code in codes.tolist()
                for blamed in (False, True)
            ],
            dtype=object,
        )
        prev_states: list[str | None] = [None] * n_pairs
        if self._pair_state:
            prev_states = list(self._pair_state)
        new_prev = []
        for p in range(n_pairs):
            blamed = batch.pair_rejected[:, p] & is_reject
            key = 2 * inverse + blamed
            ch = np.ones(len(key), dtype=bool)
            ch[1:] = key[1:] != key[:-1]
            at = np.flatnonzero(ch)
            states = spelled[key[at]].tolist()
            if prev_states[p] is not None and states[0] == prev_states[p]:
                at, states = at[1:], states[1:]
            if at.size:
                ch = np.zeros(len(key), dtype=bool)
                ch[at] = True
                rec.send_columns(
                    self.paths.pair_decision(self.labels[p]),
                    masked_time_columns(batch.frame_index, ns, ch),
                    states_column(states),
                )
            new_prev.append(spelled[key[-1]])
        self._pair_state = new_prev
        rec.send_columns(
            self.paths.closure_residual,
            times,
            scalars_column(batch.closure_residual_samples),
        )
        rec.send_columns(
            self.paths.grid_residual, times, scalars_column(batch.grid_residual_samples)
        )
