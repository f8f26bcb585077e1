"""Rotation and mirror of the declared array against a known direction.

With the blocks' best azimuths ``est`` in the declared frame and the true ones ``truth``,
a rotation by phi gives ``truth = est + phi`` and a mirror (y -> -y, clockwise numbering) then
a rotation ``truth = -est + phi``. With a single direction both fit exactly: they are told apart
only by a source that moves (or recordings from two directions).
"""

from __future__ import annotations

import math

import numpy as np

from sslviz.analysis.check import order as order_mod
from sslviz.analysis.check.report import CheckResult, Status
from sslviz.engine.geometry import ArrayGeometry
from sslviz.engine.localization import wrap_deg

# An offset below this is the talker not standing exactly where the truth says.
ORIENTATION_TOL_DEG = 10.0
# ... and up to this, a warning: near a wall or in a corner the blocks' directions of clean
# tuning rooms came out up to 27 deg off (the early reflection turns them), where the faults
# this check is for turn the array by 60-180 deg or mirror it.
ORIENTATION_FAIL_DEG = 30.0
# A hypothesis fits when its blocks scatter less than this around it (median |error|); a
# turn or mirror that does not fit is a warning at most. On the tuning split every rotated or
# mirrored array read by the blocks' directions scattered 0-4 deg, a clean triangle against a
# wall read as mirrored 58 deg (and mm-as-m and x0.5 spacings turned by 137-148 deg, 19-60).
SPREAD_FIT_DEG = 12.0


def circular_median_deg(angles_deg: np.ndarray) -> tuple[float, float]:
    """The angle minimizing the median absolute wrapped difference (1-degree search), and
    that median, degrees."""
    candidates = np.arange(-179.0, 181.0, 1.0)
    diff = np.abs(wrap_deg(angles_deg[None, :] - candidates[:, None]))
    spread = np.median(diff, axis=1)
    k = int(np.argmin(spread))
    return float(candidates[k]), float(spread[k])


def orientation_fit(est_deg: np.ndarray, truth_deg: np.ndarray) -> tuple[float, bool, float, bool]:
    """``(phi_deg, mirror, spread_deg, decided)``: the rotation (after the mirror) that best
    maps the declared frame's azimuths onto the truth; ``decided`` is False when rotation and
    mirror fit equally (a static source)."""
    rot, rot_spread = circular_median_deg(wrap_deg(truth_deg - est_deg))
    mir, mir_spread = circular_median_deg(wrap_deg(truth_deg + est_deg))
    moving = float(np.ptp(np.unwrap(np.deg2rad(truth_deg)))) > math.radians(30.0)
    if moving and mir_spread + 3.0 < rot_spread:
        return mir, True, mir_spread, True
    if moving:
        return rot, False, rot_spread, True
    # One direction: a plain mirror (phi ~ 0) is the likelier fault than a rotation by an odd
    # angle; otherwise take the rotation.
    if abs(mir) <= ORIENTATION_TOL_DEG and abs(rot) > ORIENTATION_FAIL_DEG:
        return mir, True, mir_spread, False
    return rot, False, rot_spread, False


def oriented_positions(positions_m: np.ndarray, phi_deg: float, mirror: bool) -> np.ndarray:
    """``(n, 3)`` positions mirrored (y -> -y) if ``mirror``, then rotated by ``phi_deg`` about
    the array's centroid (z up): the array that gives ``truth = (+-est) + phi``."""
    pos = np.array(positions_m, dtype=np.float64)
    centre = pos.mean(axis=0)
    rel = pos - centre
    if mirror:
        rel[:, 1] = -rel[:, 1]
    a = math.radians(phi_deg)
    rot = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0, 0, 1]])
    return rel @ rot.T + centre


def orientation_result(
    chosen: tuple[int, ...],
    orient: tuple[float, bool, float, bool] | None,
    symmetric: list[tuple[int, ...]],
    geometry: ArrayGeometry,
    has_truth: bool,
) -> CheckResult:
    """``orientation``: the fit ``orient`` (:func:`orientation_fit`; None when the blocks'
    directions were not read) under the channel order ``chosen``; ``symmetric``: the array's
    rotations and mirror images (:func:`order.symmetries`)."""
    n = geometry.n_mics
    if not has_truth:
        return CheckResult(
            "orientation", "ok", (), None, ORIENTATION_TOL_DEG, "deg",
            "no known direction (sidecar truth or --truth AZ): the front and the handedness "
            f"cannot be told; {len(symmetric)} of {math.factorial(n)} channel orders are rotations "
            "or mirror images of the array",
        )  # fmt: skip
    if orient is None and chosen in symmetric and chosen != tuple(range(n)):
        angle, mirror = order_mod.isometry(geometry, chosen)
        turned = f" and rotated by {angle:.0f} deg" if abs(angle) > 1 else ""
        what = "mirrored" + turned if mirror else f"rotated by {angle:.0f} deg"
        return CheckResult(
            "orientation", "fail", tuple(sorted(geometry.channels)), angle, ORIENTATION_TOL_DEG,
            "deg", f"against the known direction the array is {what}; for this array that is the "
            "channel reordering channel_order gives (the fix)",
        )  # fmt: skip
    if orient is None:
        return CheckResult(
            "orientation", "ok", (), 0.0, ORIENTATION_TOL_DEG, "deg",
            "the declared front and handedness fit the known direction",
        )  # fmt: skip
    phi, mirror, spread, decided = orient
    if abs(phi) <= ORIENTATION_TOL_DEG and not mirror:
        return CheckResult(
            "orientation", "ok", (), phi, ORIENTATION_TOL_DEG, "deg",
            f"the declared front fits the known direction within {abs(phi):.0f} deg",
        )  # fmt: skip
    caveat = "" if decided else (
        "; from one direction a rotation and a mirror fit equally (a second direction or a "
        "moving talker tells them apart), the fix is right for this one"
    )  # fmt: skip
    turned = f", then rotated by {phi:.0f} deg" if abs(phi) > ORIENTATION_TOL_DEG else ""
    what = "mirrored (numbered clockwise)" + turned if mirror else f"rotated by {phi:.0f} deg"
    status: Status = "fail" if mirror or abs(phi) > ORIENTATION_FAIL_DEG else "warn"
    if status == "fail" and spread > SPREAD_FIT_DEG:
        status = "warn"
        caveat += (
            f"; the blocks' directions scatter {spread:.0f} deg about it (a fit is within "
            f"{SPREAD_FIT_DEG:.0f}): the delays fit no turn of the array well, check the "
            "spacing and the room first"
        )
    elif status == "warn":
        caveat += (
            f"; up to {ORIENTATION_FAIL_DEG:.0f} deg a reflection near the array turns the "
            "measured direction too: check where the talker stood"
        )
    return CheckResult(
        "orientation", status, (), phi,
        ORIENTATION_FAIL_DEG if status == "fail" else ORIENTATION_TOL_DEG, "deg",
        f"against the known direction the array is {what} (median spread {spread:.0f} deg)"
        f"{caveat}; use the corrected mic positions (--fix)",
    )  # fmt: skip
