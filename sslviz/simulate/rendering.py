"""The room itself: pyroomacoustics' shoebox, its impulse responses, and the speech at the mics.

pyroomacoustics is an optional ``[test]`` extra, imported lazily. RIRs are returned as
``(length, n_mics)`` float64 with pyroomacoustics' fractional-delay offset removed, so that a
sample emitted at 0 arrives at its propagation delay.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.signal import fftconvolve, oaconvolve

from sslviz.errors import SslvizError
from sslviz.simulate.placement import SourceBlocks

MAX_ORDER_CAP = 17
"""Default cap on the image-source order when ``max_order`` is not given (speed)."""


def order_covering(room_dim_m: Sequence[float], cover_s: float, c: float = 343.0) -> int:
    """Image-source order whose images reach about ``c * cover_s`` metres in every direction.

    The images of order <= N fill the octahedron ``sum |x_i| / L_i <= N``; it holds a sphere of
    radius ``R`` once ``N >= R * |1/L| / sqrt(3)`` (here with 1.5 for sqrt(3), leaving the
    farthest diagonal images a little short). Rooms of 3.5 x 3 m at ``cover_s`` 0.4 s take
    order 55 (about 0.4 s per source on this machine), 10 x 8 m take 34; the energy a 0.8 s
    RT60 has left after 0.4 s is -30 dB.
    """
    inv = math.sqrt(sum(1.0 / float(d) ** 2 for d in room_dim_m))
    return max(int(math.ceil(c * cover_s * inv / 1.5)), 1)


def _import_pra() -> Any:
    try:
        import pyroomacoustics as pra
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise SslvizError(
            "room simulation needs pyroomacoustics: pip install 'sslviz[test]'"
        ) from exc
    return pra


def _room_acoustics(
    pra: Any, rt60_s: float, room_dim: np.ndarray, max_order: int | None
) -> tuple[float, int]:
    """(energy absorption, image-source order) for the requested RT60."""
    if max_order is not None and max_order < 0:
        raise SslvizError(f"simulate: max_order must be >= 0, got {max_order}")
    if rt60_s <= 0.0 or max_order == 0:
        return 1.0, 0
    try:
        e_absorption, order = pra.inverse_sabine(rt60_s, room_dim.tolist())
    except ValueError as exc:
        raise SslvizError(
            f"simulate: RT60 {rt60_s} s is too short for a {room_dim.tolist()} m room"
        ) from exc
    order = min(int(order), MAX_ORDER_CAP) if max_order is None else int(max_order)
    return float(min(e_absorption, 1.0)), order


def _stack_rirs(rir: list[list[np.ndarray]], src: int, n_mics: int, skip: int) -> np.ndarray:
    """``(length, n_mics)`` RIR of source ``src`` with the first ``skip`` samples dropped."""
    parts = [np.asarray(rir[m][src], dtype=np.float64)[skip:] for m in range(n_mics)]
    out = np.zeros((max(p.shape[0] for p in parts), n_mics))
    for m, p in enumerate(parts):
        out[: p.shape[0], m] = p
    return out


@dataclass
class RenderedRoom:
    """A shoebox with its RIRs computed: sources in the order they were added."""

    room: Any  # pyroomacoustics.ShoeBox
    fs: int
    n_mics: int
    e_absorption: float
    max_order: int
    skip: int  # samples of pyroomacoustics' fractional-delay offset to drop

    @property
    def speed_of_sound_m_s(self) -> float:
        return float(self.room.c)

    def rir(self, src: int) -> np.ndarray:
        """``(length, n_mics)`` RIR of source ``src`` (0-based, in the order added)."""
        return _stack_rirs(self.room.rir, src, self.n_mics, self.skip)

    def measured_rt60_s(self) -> float | None:
        """RT60 of mic 0's RIR to source 0 (20 dB decay, extrapolated); None when anechoic."""
        if self.max_order <= 0:
            return None
        pra = _import_pra()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return float(
                    pra.experimental.measure_rt60(self.room.rir[0][0], fs=self.fs, decay_db=20)
                )
        except Exception:  # pragma: no cover - measurement is informative only
            return None


def render_room(
    room_dim: np.ndarray,
    fs: int,
    mics: np.ndarray,
    sources: np.ndarray,
    rt60_s: float,
    max_order: int | None,
) -> RenderedRoom:
    """Build the shoebox for ``rt60_s`` with ``mics`` ``(n_mics, 3)`` and ``sources``
    ``(n_sources, 3)`` (metres) and compute every RIR (see :func:`_room_acoustics`)."""
    pra = _import_pra()
    e_absorption, order = _room_acoustics(pra, rt60_s, room_dim, max_order)
    room = pra.ShoeBox(
        room_dim.tolist(),
        fs=fs,
        materials=pra.Material(e_absorption),
        max_order=order,
        air_absorption=False,
        ray_tracing=False,
        use_rand_ism=False,
    )
    room.add_microphone_array(mics.T)
    for p in sources:
        room.add_source(p.tolist())
    room.compute_rir()
    skip = int(pra.constants.get("frac_delay_length")) // 2
    return RenderedRoom(room, fs, mics.shape[0], e_absorption, order, skip)


def speech_image(room: RenderedRoom, src_sig: np.ndarray, blocks: SourceBlocks) -> np.ndarray:
    """``(n_samples, n_mics)`` reverberant image of ``src_sig`` at the mics.

    Sources ``0 .. n_blocks-1`` of ``room`` are the blocks' positions. A moving source is cut in
    Hann windows of ``2 * hop`` (hop ``hop``, they sum to 1), each convolved with the RIR of its
    block and overlap-added.
    """
    n = src_sig.shape[0]
    if not blocks.moving:
        return oaconvolve(src_sig[:, None], room.rir(0), axes=0)[:n]
    hop = blocks.hop
    win = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(2 * hop) / (2 * hop))  # sums to 1 at hop
    out = np.zeros((n + 2 * hop, room.n_mics))
    for k in range(blocks.n_blocks):
        start = (k - 1) * hop
        lo, hi = max(start, 0), min(start + 2 * hop, n)
        if hi <= lo:
            continue
        seg = src_sig[lo:hi] * win[lo - start : hi - start]
        if not np.any(seg):
            continue
        y = fftconvolve(seg[:, None], room.rir(k), axes=0)
        stop = min(lo + y.shape[0], out.shape[0])
        out[lo:stop] += y[: stop - lo]
    return out[:n]
