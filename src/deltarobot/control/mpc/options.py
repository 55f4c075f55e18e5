"""Validation of the MPC's constructor arguments (every bad value a clear InputError)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ...errors import InputError
from ...robot import DeltaRobot
from ..base import default_bandwidth
from .layout import NX

ModelKind = Literal["feedback-linearized", "linearized"]
SolverKind = Literal["daqp", "osqp", "ldp"]


@dataclass(frozen=True)
class Options:
    """The validated options (SI units, arrays of their full shape).

    Attributes
    ----------
    q : ndarray (6,)
        State weights.
    r, du_weight : ndarray (3,)
        Input and input-rate weights.
    du_max : ndarray (3,) or None
        Torque rate limit, N m/s.
    du_per_sample : ndarray (3,)
        The limit per sample, N m (inf: none).
    state_lo, state_hi : ndarray (6,)
        State bounds, rad and rad/s (+/-inf: none).
    theta_op : ndarray (3,) or None
        Operating point of the linearized model (None: feedback-linearized).
    wn, estimator_bandwidth : float
        rad/s.
    meas_std : ndarray (2,)
        rad, rad/s.
    """

    q: np.ndarray
    r: np.ndarray
    du_weight: np.ndarray
    du_max: np.ndarray | None
    du_per_sample: np.ndarray
    state_lo: np.ndarray
    state_hi: np.ndarray
    theta_op: np.ndarray | None
    wn: float
    estimator_bandwidth: float
    meas_std: np.ndarray


def check_names(model: Any, solver: Any, horizon: Any, delay: Any,
                operating_point: Any) -> None:
    """The discrete options."""
    if model not in ("feedback-linearized", "linearized"):
        raise InputError(f"model = {model!r}; valid: 'feedback-linearized' or 'linearized'")
    if solver not in ("daqp", "osqp", "ldp"):
        raise InputError(f"solver = {solver!r}; valid: 'daqp', 'osqp' or 'ldp'")
    if isinstance(horizon, bool) or not isinstance(horizon, int | np.integer) or horizon < 1:
        raise InputError(f"horizon = {horizon!r}; valid: an integer >= 1 (samples)")
    if operating_point is not None and model != "linearized":
        raise InputError("operating_point is only used by model='linearized' (the "
                         "feedback-linearized model has none)")
    if isinstance(delay, bool) or not isinstance(delay, int | np.integer) \
            or not 0 <= delay <= 10:
        raise InputError(f"delay = {delay!r}; valid: an integer number of samples in [0, 10]")


def check_options(robot: DeltaRobot, ts: float, *, linearized: bool, q: Any, r: Any,
                  du_weight: Any, state_bounds: Any, du_max: Any, operating_point: Any,
                  wn: float | None, estimator_bandwidth: float | None,
                  meas_std: Any) -> Options:
    """The numeric options, checked and completed with the defaults (see MPC)."""
    w = default_bandwidth(ts) if wn is None else float(wn)
    if not (math.isfinite(w) and w > 0):
        raise InputError(f"wn = {wn!r} rad/s must be > 0")
    lam = 3.0 * w if estimator_bandwidth is None else float(estimator_bandwidth)
    if not (math.isfinite(lam) and lam > 0):
        raise InputError(f"estimator_bandwidth = {estimator_bandwidth!r} rad/s must be > 0")
    ms = weights(meas_std, "meas_std", (2,), positive=True)
    qv = weights((1.0, 2.0 / w**2) if q is None else q, "q",
                 (6,) if np.size(q) == 6 else (2,), positive=False)
    qdiag = qv if qv.size == 6 else np.repeat(qv, 3)
    if np.any(qdiag[:3] <= 0):
        raise InputError(f"q = {q!r}: the position weights must be > 0 (otherwise the "
                         "position is not penalized and the LQR does not exist)")
    rdiag = weights(1.0 / w**4 if r is None else r, "r", (3,), positive=True)
    ddiag = weights(du_weight, "du_weight", (3,), positive=False)
    if du_max is None:
        dmax = np.full(3, math.inf)
        dm = None
    else:
        dm = weights(du_max, "du_max", (3,), positive=True)
        dmax = dm * ts  # per sample
    xlo, xhi = _state_bounds(state_bounds)
    th_op = _operating_point(robot, operating_point) if linearized else None
    return Options(qdiag, rdiag, ddiag, dm, dmax, xlo, xhi, th_op, w, lam, ms)


def weights(value: Any, name: str, shape: tuple[int, ...], positive: bool) -> np.ndarray:
    """`value` broadcast to `shape`, every entry finite and > 0 (or >= 0)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
        v = np.broadcast_to(arr, shape).copy()
    except (TypeError, ValueError):
        raise InputError(f"{name} = {value!r}: must be a number or an array broadcastable "
                         f"to shape {shape}") from None
    bad = ~np.isfinite(v) | ((v <= 0) if positive else (v < 0))
    if np.any(bad):
        rule = "> 0" if positive else ">= 0"
        raise InputError(f"{name} = {value!r}: every entry must be finite and {rule}")
    return v


def _operating_point(robot: DeltaRobot, op: Any) -> np.ndarray:
    from ... import kinematics, workspace

    if op is None:
        return np.asarray(kinematics.inverse(robot, workspace.usable_cylinder(robot).centre),
                          dtype=np.float64)
    th = np.asarray(op, dtype=np.float64)
    if th.shape != (3,) or not np.all(np.isfinite(th)):
        raise InputError(f"operating_point = {op!r}: must be 3 finite joint angles (rad)")
    lim = robot.limits
    if np.any(th < lim.theta_min) or np.any(th > lim.theta_max):
        raise InputError(f"operating_point = {th.tolist()} rad is outside the actuator "
                         f"limits [{lim.theta_min:g}, {lim.theta_max:g}] rad")
    return th


def _state_bounds(sb: Any) -> tuple[np.ndarray, np.ndarray]:
    if sb is None:
        return np.full(NX, -math.inf), np.full(NX, math.inf)
    try:
        lo_, hi_ = sb
        lo = np.broadcast_to(np.asarray(lo_, dtype=np.float64), (NX,)).copy()
        hi = np.broadcast_to(np.asarray(hi_, dtype=np.float64), (NX,)).copy()
    except (TypeError, ValueError):
        raise InputError(f"state_bounds = {sb!r}: must be (lo, hi), each 6 numbers "
                         "(theta_1..3 rad, thetadot_1..3 rad/s; +/-inf for none)") from None
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo >= hi):
        raise InputError(f"state_bounds = {sb!r}: need lo < hi for every state (no NaN)")
    return lo, hi
