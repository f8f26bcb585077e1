"""The CSV sink: column-wise formatting gives the bytes per-row formatting gave, and azimuths
print in (-180, 180] (one that rounds to -180.00 prints 180.00)."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from sslviz.engine.localization import angular_error_deg
from sslviz.engine.result import REASON_LABELS, reason_labels
from sslviz.sinks.csv import CsvSink

PAIRS = ["0-1", "0-2", "1-2"]


@dataclass
class Batch:
    """The columns of a FrameBatch the CSV reads."""

    center_time_s: np.ndarray
    frame_index: np.ndarray
    azimuth_deg: np.ndarray
    confidence: np.ndarray
    accepted: np.ndarray
    reason: np.ndarray
    active: np.ndarray
    level_db: np.ndarray
    selected_delay_samples: np.ndarray
    xcorr_argmax_samples: np.ndarray

    def __len__(self) -> int:
        return self.frame_index.shape[0]


def awkward_batch(n: int = 400, seed: int = 0) -> Batch:
    """Random frames with the values formatting gets wrong: NaN, -0.0, halves, tiny and huge
    numbers, azimuths at the ends of the range."""
    rng = np.random.default_rng(seed)
    specials = np.array(
        [np.nan, -0.0, 0.0, 0.125, 2.675, -179.996, -179.995, -179.994, 179.995, 180.0,
         -180.0 + 1e-9, 1e-7, -1e-7, 123456789.0, 0.5, -0.5, 1.5, 2.5, 1e20, np.inf, -np.inf]
    )  # fmt: skip

    def col(scale: float, p_special: float = 0.2) -> np.ndarray:
        x = rng.uniform(-scale, scale, n)
        pick = rng.random(n) < p_special
        x[pick] = rng.choice(specials, int(pick.sum()))
        return x

    def delays() -> np.ndarray:
        d = np.round(rng.uniform(-12, 12, (n, len(PAIRS))) * rng.choice([1, 2, 4, 1000], (n, 1)))
        d /= rng.choice([1, 2, 4, 1000], (n, 1))
        d[rng.random((n, len(PAIRS))) < 0.1] = np.nan
        d[rng.random((n, len(PAIRS))) < 0.05] = -0.0
        return d

    az = col(180.0)
    az[np.abs(az) > 180] = np.nan
    return Batch(
        center_time_s=np.sort(rng.uniform(0, 4000, n)),
        frame_index=np.arange(n, dtype=np.int64) * 7 + 2**40,
        azimuth_deg=az,
        confidence=col(1.0).astype(np.float32).astype(np.float64),
        accepted=rng.random(n) < 0.5,
        reason=rng.integers(0, len(REASON_LABELS), n).astype(np.uint8),
        active=rng.random(n) < 0.5,
        level_db=col(120.0),
        selected_delay_samples=delays(),
        xcorr_argmax_samples=delays(),
    )


def _az(value: float) -> str:
    text = f"{value:.2f}"
    return "180.00" if text == "-180.00" else text


def per_row(path: Path, batches: list[Batch], truth_fn) -> None:  # noqa: ANN001
    """The CSV as the former sink wrote it, value by value (with the (-180, 180] fix)."""

    def num(value: float) -> str:
        return "" if np.isnan(value) else f"{value:g}"

    with path.open("w", newline="") as file:
        writer = csv.writer(file)
        header = ["time_s", "frame", "azimuth_deg", "confidence", "accepted", "reason", "active"]
        header += ["level_db"] + [f"delay_{p}_samples" for p in PAIRS]
        header += [f"xcorr_argmax_{p}_samples" for p in PAIRS]
        if truth_fn is not None:
            header += ["truth_deg", "error_deg"]
        writer.writerow(header)
        for batch in batches:
            reason = reason_labels(batch.reason)
            if truth_fn is not None:
                truth = truth_fn(batch.center_time_s)
                error = angular_error_deg(batch.azimuth_deg, truth)
            for k in range(len(batch)):
                az = batch.azimuth_deg[k]
                row = [
                    f"{batch.center_time_s[k]:.6f}",
                    int(batch.frame_index[k]),
                    "" if np.isnan(az) else _az(az),
                    f"{batch.confidence[k]:.4f}",
                    int(batch.accepted[k]),
                    reason[k],
                    int(batch.active[k]),
                    f"{batch.level_db[k]:.1f}",
                ]
                row += [num(v) for v in batch.selected_delay_samples[k]]
                row += [num(v) for v in batch.xcorr_argmax_samples[k]]
                if truth_fn is not None:
                    e = error[k]
                    row += [_az(truth[k]), "" if np.isnan(e) else f"{e:.2f}"]
                writer.writerow(row)


def sink_csv(path: Path, batches: list[Batch], truth_fn) -> None:  # noqa: ANN001
    sink = CsvSink(path, PAIRS, truth_fn)
    for batch in batches:
        sink.write(batch)  # type: ignore[arg-type]
    sink.close()


def truth_with_ends(time_s: np.ndarray) -> np.ndarray:
    """A truth track that visits -179.996 (rounds to -180.00), NaN and the rest."""
    t = np.asarray(time_s)
    out = np.where(np.arange(t.size) % 5 == 0, -179.996, (t * 0.37) % 360.0 - 179.999)
    out[np.arange(t.size) % 17 == 3] = np.nan
    return out


@pytest.mark.parametrize("truth_fn", [None, truth_with_ends])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_column_wise_bytes_equal_per_row_bytes(tmp_path: Path, truth_fn, seed: int) -> None:  # noqa: ANN001
    whole = awkward_batch(seed=seed)
    # Batches of many sizes, as replay (~94 frames) and live (~8) give them; one of 1.
    cuts = [0, 1, 9, 100, 101, 250, 400]
    batches = [
        Batch(**{k: v[a:b] for k, v in vars(whole).items()})
        for a, b in zip(cuts[:-1], cuts[1:], strict=True)
    ]
    sink_csv(tmp_path / "new.csv", batches, truth_fn)
    per_row(tmp_path / "old.csv", batches, truth_fn)
    assert (tmp_path / "new.csv").read_bytes() == (tmp_path / "old.csv").read_bytes()


def test_an_azimuth_that_rounds_to_minus_180_prints_180(tmp_path: Path) -> None:
    az = np.array([-179.996, -179.995, -179.9949, -180.0 + 1e-9, 180.0, 179.996, -0.001, np.nan])
    n = az.size
    batch = Batch(
        center_time_s=np.arange(n) * 0.016,
        frame_index=np.arange(n),
        azimuth_deg=az,
        confidence=np.full(n, 0.5),
        accepted=np.ones(n, dtype=bool),
        reason=np.zeros(n, dtype=np.uint8),
        active=np.ones(n, dtype=bool),
        level_db=np.full(n, -30.0),
        selected_delay_samples=np.zeros((n, 3)),
        xcorr_argmax_samples=np.zeros((n, 3)),
    )
    sink_csv(tmp_path / "o.csv", [batch], lambda t: np.full(t.shape, -179.999))
    rows = list(csv.reader((tmp_path / "o.csv").open(newline="")))[1:]
    printed = [row[2] for row in rows]
    assert printed == ["180.00", "180.00", "-179.99", "180.00", "180.00", "180.00", "-0.00", ""]
    assert {row[-2] for row in rows} == {"180.00"}  # the truth column too
    for text in printed[:-1]:
        assert -180.0 < float(text) <= 180.0


def test_empty_batch_writes_nothing(tmp_path: Path) -> None:
    batch = Batch(**{k: v[:0] for k, v in vars(awkward_batch(4)).items()})
    sink_csv(tmp_path / "o.csv", [batch], None)
    assert (tmp_path / "o.csv").read_text().count("\n") == 1  # the header
