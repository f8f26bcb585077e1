"""Each pair's delay *intensity*: a recursive mean of its frame likelihoods, which keeps every
talker's delay as a mode, not only the one that won the last frames.

Why two talkers 120 deg apart go missing (``benchmarks/multi_peaks.py``, bench_multi's tune
rooms, frames of gate weight >= 0.9 where the source talks; talker A / B):

- Geometry. On the equilateral triangle a pair's delay is the same for a direction and its
  mirror image about the pair's axis, and the three axes are 60 deg apart. The mirror of A
  about one axis is the mirror of B about another exactly when B - A = +-120 deg: then three
  directions away from both talkers get the delay of A on one pair and of B on another (2 of 3
  pairs; checked on the delay grid for random A: at 30 and 60 deg no direction 20 deg from both
  gets more than 1). A talker's own direction gets 3 of 3 only if every pair holds both
  delays. The two talkers' delays are never equal on a pair in these rooms (within 1 sample in
  0 % of the frames: that needs the pair's axis within ~4 deg of their bisector), so one mode
  serving both is not the cause.
- The per-pair stage. The Bayes posterior is the *product* of the frames' likelihoods, so on
  each pair the mass of the quieter talker's delay shrinks by the ratio of the two likelihoods
  every frame the other dominates: B's delay is a mode of at least half the pair's highest
  value in 41 % of B's frames at 1-2 m (38 % at 3 m). Then B gets 2 of 3 pairs, as the ghosts
  do, and L(theta) often has its highest peak on a ghost (the tracker starts tracks only on
  the highest): B is within 15 deg of one of the 3 candidates in 56 % of its frames (68 % at
  3 m), and its track is born seconds after it starts talking, or a ghost's track takes the
  slot (``benchmarks/multi_diagnose.py``: both false tracks at 120 deg, 3 m were born 50-73
  deg from either talker).
- A recursive mean of the same likelihoods (decay 0.95 a frame) keeps B's delay a mode in
  80 % of B's frames (3 m: 77 %), and B within 15 deg of a candidate in 76 % (3 m: 87 %), A
  91 % (95 %). At 60 deg, 1-2 m, B: 65 -> 91 %. It does not make B the *highest* peak more
  often (38 -> 37 % of B's frames at 1-2 m): the louder talker's mean stays higher.

So with K > 1 each pair keeps this second, multimodal state beside its Bayes filter (which the
single-source path uses unchanged): the per-pair stages do need more than one hypothesis, and
a whole distribution that does not collapse is enough; several filters per pair are not
needed. The figures above are at decay 0.95; the tracker takes its candidates at 0.7, which
measured best with it (:mod:`.candidates` has the table). The mean counts each frame by its
gate weight w (a silent frame changes nothing) and has no motion model: with the Bayes
filter's blur B's delay stayed a mode less often (120 deg, 1-2 m: 71 % against 80 %; 3 m: 55
against 77 %). Shapes: F frames, P pairs, D delay states.
"""

from __future__ import annotations

import numpy as np


class PairIntensity:
    """``(P, D)`` state: each pair's recursive mean of likelihoods, ``decay`` a full-weight frame
    (zeros before the first frame of weight > 0)."""

    def __init__(self, decay: float) -> None:
        self.decay = decay
        self.reset()

    def reset(self) -> None:
        self.state: np.ndarray | None = None

    def process(self, likelihood: np.ndarray, weight: np.ndarray) -> np.ndarray:
        """``(F, P, D)`` frame likelihoods and ``(F,)`` weights in [0, 1] -> ``(F, P, D)``."""
        n_frames = likelihood.shape[0]
        out = np.empty(likelihood.shape)
        if not n_frames:
            return out
        rate = (1.0 - self.decay) * np.clip(weight, 0.0, 1.0)
        # s_f = (1 - r_f) s_(f-1) + r_f x_f: the r_f x_f terms for all frames at once, then two
        # in-place passes a frame (a silent frame, r = 0, copies the last state exactly).
        step = likelihood * rate[:, None, None]
        keep = (1.0 - rate).tolist()
        last = np.zeros(likelihood.shape[1:]) if self.state is None else self.state
        multiply, add = np.multiply, np.add
        for f in range(n_frames):
            row = out[f]
            multiply(last, keep[f], out=row)
            add(row, step[f], out=row)
            last = row
        self.state = out[-1].copy()
        return out
