"""Per-cycle tracking metrics of a run on a periodic reference (SI units).

A reference that repeats (the pick-and-place cycle with ``cycles > 1``, or any
:class:`~deltarobot.trajectory.base.Trajectory` whose ``period`` is set) is cut
into cycles: cycle c holds the control instants ``c T <= t_k < (c + 1) T`` of the
trajectory's ``duration / T`` cycles; the instants after the trajectory's end
(the hold at its final point) belong to the last cycle. A run that stopped early
(diverged) has only the cycles it started, the last one partial.

Keys of :func:`compute` (added to ``SimResult.metrics()``):

``cycle_cart_err_max`` (list of float, m)
    The largest ``norm(p - p_ref)`` within each cycle, in order: the learning curve.
``cart_err_max_last`` (m)
    That of the last cycle.

For a reference without a period both keys are ``None``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["KEYS", "compute", "cycle_bounds", "cycle_count"]

KEYS = ("cycle_cart_err_max", "cart_err_max_last")


def cycle_count(duration: float, period: float) -> int:
    """Whole cycles of `period` (s) in `duration` (s), at least 1 (a remainder below
    a millionth of a period is rounding)."""
    return max(1, int(math.floor(duration / period + 1e-6)))


def cycle_bounds(t: np.ndarray, period: float, cycles: int) -> np.ndarray:
    """Index of the first instant of each cycle (cycles + 1,) in the instants t (n,),
    s: cycle c is ``t[b[c]:b[c + 1]]``; the last cycle runs to the end of t."""
    starts = np.searchsorted(t, np.arange(cycles) * period - 1e-9 * period)
    return np.append(starts, len(t))


def compute(r: Any) -> dict[str, Any]:
    """The per-cycle metrics of a :class:`~deltarobot.simresult.SimResult` (see the
    module doc); ``r.meta["period"]`` (s) and ``r.meta["trajectory_duration"]`` (s)
    say how the run is cut."""
    out: dict[str, Any] = dict.fromkeys(KEYS)
    period = r.meta.get("period")
    if period is None or not len(r.t):
        return out
    duration = r.meta.get("trajectory_duration", r.t[-1] + r.ts)
    b = cycle_bounds(r.t, float(period), cycle_count(float(duration), float(period)))
    ec = np.linalg.norm(r.p - r.p_ref, axis=-1)
    per = [float(np.max(ec[b[c]:b[c + 1]])) for c in range(len(b) - 1) if b[c + 1] > b[c]]
    out["cycle_cart_err_max"] = per
    out["cart_err_max_last"] = per[-1]
    return out
