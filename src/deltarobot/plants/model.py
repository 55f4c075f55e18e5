"""The reduced-model plant: rigid-body dynamics + friction + drive/motor, compiled.

State, as a (3, 3) array ``x``: row 0 theta (rad), row 1 thetadot (rad/s), row 2 the
armature currents (A; a state only for voltage input with La > 0, otherwise the
algebraic or torque-equivalent current, for reporting). The equations::

    M(theta) thetaddot = tau_drive - V thetadot - G - tau_f(thetadot) + J^T F
    La di/dt = v - Ra i - Kb Kr thetadot                 (voltage input, La > 0)

with tau_drive the drive's output after its limits (:mod:`deltarobot.actuators`),
tau_f the smoothed friction and F a constant external force on the platform (N,
base frame). One call of :meth:`ModelPlant.step` is one compiled call of
:func:`model_step_kernel`, which a compiled closed loop can call itself (see
:meth:`ModelPlant.kernel_args`).

Integrators: fixed-step classical RK4 with ``substeps`` steps per call, or the
embedded Dormand-Prince 5(4) pair with error control (``integrator="adaptive"``;
local extrapolation, error per state scaled by ``atol + rtol |x|`` in the state's SI
unit, step size kept across calls). Both are explicit. The tanh-smoothed Coulomb
friction (:mod:`deltarobot.actuators`) is a stiff term of slope Fc/eps near zero
speed, which bounds the stable step (:func:`stable_substep`; the plant warns when a
sub-step exceeds it) and, because its transition (eps = 1e-3 rad/s) is shorter than
any affordable step, makes fixed-step RK4 first-order accurate where a joint speed
crosses zero. Measured against a DOP853 reference at rtol 1e-11 (tests, rl5-1450 at
1 kHz): a PD move from rest, 60 ms, errs by 2e-6 rad and 1.4e-4 rad/s with the
default 2 sub-steps (9e-7 rad with 4, 3.7e-7 with 8), while without Coulomb friction
the same RK4 errs by 2e-14 rad (order 4). Use the adaptive integrator for
reference-quality runs (rtol 1e-9: 1e-13 rad on the same move, at about the cost of
RK4 with 2 sub-steps while no speed reverses).
"""

from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import numpy as np
from numba import njit

from ..actuators import (
    SAT_TORQUE,
    _current_limit,
    friction_joint,
    require_actuator,
    torque_drive_joint,
    voltage_drive_joint,
)
from ..dynamics import (
    ST_COINCIDENT,
    ST_NO_SOLUTION,
    ST_NONFINITE,
    ST_NOT_PD,
    ST_OK,
    ST_SINGULAR,
    model_terms,
    model_terms_inlined,
    raise_status,
)
from ..errors import DeltaError, InputError, SingularPoseError, UnreachableError
from ..kinematics import forward
from ..linalg3 import FASTMATH, solve_spd3
from ..robot import (
    P_ETA,
    P_HAS_ACT,
    P_IA,
    P_KM,
    P_KR,
    P_LIND,
    DeltaRobot,
)
from .base import InputKind

__all__ = [
    "ModelPlant",
    "StepKernelArgs",
    "exact_rods",
    "model_step_kernel",
    "stable_substep",
]

_FM = FASTMATH

#: Layout of the `opts` vector of :func:`model_step_kernel`.
O_VOLTAGE, O_SUBSTEPS, O_ADAPTIVE, O_RTOL, O_ATOL, O_MAXSTEPS, O_FEXT, O_HLAST = (
    0, 1, 2, 3, 4, 5, 6, 9)
O_SIZE = 10
#: Layout of the `out` vector of :func:`model_step_kernel`.
R_TAU, R_FLAGS, R_CURRENT, R_NRHS, R_NREJ = 0, 3, 6, 9, 10
R_SIZE = 11
#: Extra status codes (beyond dynamics.ST_*).
ST_BAD_DT = 8  #: dt not finite or not > 0
ST_MAX_STEPS = 9  #: the adaptive integrator needed more than max_steps steps

# Dormand-Prince 5(4) tableau (Dormand & Prince 1980); the model is autonomous over a
# step (u held), so the nodes c_i are not needed.
_DP_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0.0],
    [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
])
_DP_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0])
# b (order 5) minus b* (order 4): the local error estimate's weights
_DP_E = np.array([71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525,
                  -1 / 40])
for _a in (_DP_A, _DP_B, _DP_E):
    _a.setflags(write=False)

# Rows of the step kernel's float workspace (each row 3 wide). Everything is indexed
# in place (no array views passed between compiled functions: their reference counting
# cost more than the model itself).
_K = 0  # 7 stages x 4 rows: xdot (theta', thetadot', current') then the stage's torque
_XT = 28  # trial state (3 rows)
_XN = 31  # new state (3 rows)
_TACC = 34  # time-averaged applied torque
_CUR = 35  # current of the last evaluation
_NROWS = 36


# --------------------------------------------------------------------------------------
# Compiled kernels
# --------------------------------------------------------------------------------------


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _rhs(prm, voltage, src, so, u, fext, w, ko, flags):
    """State derivative of the state in rows so, so+1, so+2 of src (theta, thetadot,
    current) for input u: into rows ko..ko+2 of w, the applied torque into row ko+3,
    the current into row _CUR; ORs the drive's SAT_* bits into flags. Returns ST_*."""
    w0 = src[so + 1, 0]
    w1 = src[so + 1, 1]
    w2 = src[so + 1, 2]
    terms = model_terms_inlined(prm, src[so, 0], src[so, 1], src[so, 2], w0, w1, w2, True)
    if terms.status != ST_OK:
        return terms.status
    if voltage:
        t0, c0, d0, f0 = voltage_drive_joint(prm, u[0], src[so + 2, 0], w0)
        t1, c1, d1, f1 = voltage_drive_joint(prm, u[1], src[so + 2, 1], w1)
        t2, c2, d2, f2 = voltage_drive_joint(prm, u[2], src[so + 2, 2], w2)
    else:
        t0, f0 = torque_drive_joint(prm, u[0], w0)
        t1, f1 = torque_drive_joint(prm, u[1], w1)
        t2, f2 = torque_drive_joint(prm, u[2], w2)
        c0 = c1 = c2 = d0 = d1 = d2 = 0.0
    flags[0] |= f0
    flags[1] |= f1
    flags[2] |= f2
    fx = fext[0]
    fy = fext[1]
    fz = fext[2]
    j0, j1, j2 = terms.jac_cols
    h = terms.bias
    g = terms.gravity
    r = (t0 + j0[0] * fx + j0[1] * fy + j0[2] * fz - h[0] - g[0] - friction_joint(prm, w0),
         t1 + j1[0] * fx + j1[1] * fy + j1[2] * fz - h[1] - g[1] - friction_joint(prm, w1),
         t2 + j2[0] * fx + j2[1] * fy + j2[2] * fz - h[2] - g[2] - friction_joint(prm, w2))
    ok, qdd = solve_spd3(terms.mass, r)
    if not ok:
        return ST_NOT_PD
    w[ko, 0] = w0
    w[ko, 1] = w1
    w[ko, 2] = w2
    w[ko + 1, 0] = qdd[0]
    w[ko + 1, 1] = qdd[1]
    w[ko + 1, 2] = qdd[2]
    w[ko + 2, 0] = d0
    w[ko + 2, 1] = d1
    w[ko + 2, 2] = d2
    w[ko + 3, 0] = t0
    w[ko + 3, 1] = t1
    w[ko + 3, 2] = t2
    w[_CUR, 0] = c0
    w[_CUR, 1] = c1
    w[_CUR, 2] = c2
    return ST_OK


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _clip_current(prm, x, flags):
    ilim = _current_limit(prm)
    for j in range(3):
        if x[2, j] > ilim:
            x[2, j] = ilim
            flags[j] |= SAT_TORQUE
        elif x[2, j] < -ilim:
            x[2, j] = -ilim
            flags[j] |= SAT_TORQUE


# classical RK4: stage s starts from x + _RK4_C[s] h k_(s-1); weights 1/6, 1/3, 1/3, 1/6
_RK4_C = (0.0, 0.5, 0.5, 1.0)
_RK4_B = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _rk4(prm, voltage, lstate, x, u, fext, dt, n, w, flags, out):
    hs = dt / n
    nrows = 3 if lstate else 2
    for j in range(3):
        w[_TACC, j] = 0.0
    for _ in range(n):
        st = _rhs(prm, voltage, x, 0, u, fext, w, _K, flags)
        if st != ST_OK:
            return st
        for s in range(1, 4):
            c = _RK4_C[s] * hs
            for r in range(nrows):
                for j in range(3):
                    w[_XT + r, j] = x[r, j] + c * w[_K + 4 * (s - 1) + r, j]
            st = _rhs(prm, voltage, w, _XT, u, fext, w, _K + 4 * s, flags)
            if st != ST_OK:
                return st
        for r in range(nrows):
            for j in range(3):
                x[r, j] += hs * (_RK4_B[0] * w[_K + r, j] + _RK4_B[1] * w[_K + 4 + r, j]
                                 + _RK4_B[2] * w[_K + 8 + r, j] + _RK4_B[3] * w[_K + 12 + r, j])
        for j in range(3):
            w[_TACC, j] += (_RK4_B[0] * w[_K + 3, j] + _RK4_B[1] * w[_K + 7, j]
                            + _RK4_B[2] * w[_K + 11, j] + _RK4_B[3] * w[_K + 15, j]) / n
        if lstate:
            _clip_current(prm, x, flags)
    out[R_NRHS] = 4.0 * n
    out[R_NREJ] = 0.0
    return ST_OK


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _dopri(prm, voltage, lstate, x, u, fext, dt, opts, w, flags, tflags, out):
    rtol = opts[O_RTOL]
    atol = opts[O_ATOL]
    max_steps = int(opts[O_MAXSTEPS])
    nrows = 3 if lstate else 2
    nstate = 3.0 * nrows
    for j in range(3):
        w[_TACC, j] = 0.0
    hh = opts[O_HLAST]
    if not (hh > 0.0) or hh > dt:
        hh = dt
    t = 0.0
    nrhs = 0
    nrej = 0
    steps = 0
    while t < dt:
        steps += 1
        if steps > max_steps:
            out[R_NRHS] = nrhs
            out[R_NREJ] = nrej
            return ST_MAX_STEPS
        last = t + hh >= dt * (1.0 - 1e-12)
        h = dt - t if last else hh
        for j in range(3):
            tflags[j] = 0
        st = _rhs(prm, voltage, x, 0, u, fext, w, _K, tflags)
        nrhs += 1
        for s in range(1, 7):
            if st != ST_OK:
                break
            for r in range(nrows):
                for j in range(3):
                    v = x[r, j]
                    for q in range(s):
                        v += h * _DP_A[s, q] * w[_K + 4 * q + r, j]
                    w[_XT + r, j] = v
            st = _rhs(prm, voltage, w, _XT, u, fext, w, _K + 4 * s, tflags)
            nrhs += 1
        if st != ST_OK:
            out[R_NRHS] = nrhs
            out[R_NREJ] = nrej
            return st
        err = 0.0
        for r in range(nrows):
            for j in range(3):
                xnew = x[r, j]
                e = 0.0
                for s in range(7):
                    kv = w[_K + 4 * s + r, j]
                    xnew += h * _DP_B[s] * kv
                    e += h * _DP_E[s] * kv
                w[_XN + r, j] = xnew
                sc = atol + rtol * max(abs(x[r, j]), abs(xnew))
                err += (e / sc) ** 2
        err = math.sqrt(err / nstate)
        if not math.isfinite(err):
            err = 1e10
        if err <= 1.0:
            for r in range(nrows):
                for j in range(3):
                    x[r, j] = w[_XN + r, j]
            if lstate:
                _clip_current(prm, x, tflags)
            for j in range(3):
                acc = 0.0
                for s in range(7):
                    acc += _DP_B[s] * w[_K + 4 * s + 3, j]
                w[_TACC, j] += acc * h / dt
                flags[j] |= tflags[j]
            t = dt if last else t + h
            fac = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err ** -0.2))
            if not last or h * fac > hh:
                hh = h * fac
        else:
            nrej += 1
            hh = h * max(0.2, 0.9 * err ** -0.2)
            if hh < 1e-14 * dt:
                out[R_NRHS] = nrhs
                out[R_NREJ] = nrej
                return ST_MAX_STEPS
    opts[O_HLAST] = hh
    out[R_NRHS] = nrhs
    out[R_NREJ] = nrej
    return ST_OK


@njit(cache=True, error_model="numpy", fastmath=_FM)
def model_step_kernel(prm, opts, x, u, dt, out):
    """Advance the reduced-model plant by dt with the input u held (one control period).

    Parameters
    ----------
    prm : ndarray
        ``robot.packed``.
    opts : ndarray (O_SIZE,)
        ``[O_VOLTAGE]`` 1 for voltage input (V), 0 for torque input (N m);
        ``[O_SUBSTEPS]`` RK4 steps per call; ``[O_ADAPTIVE]`` 1 for Dormand-Prince
        5(4); ``[O_RTOL]``, ``[O_ATOL]`` its tolerances; ``[O_MAXSTEPS]`` its step
        budget per call; ``[O_FEXT:O_FEXT + 3]`` the external platform force (N, base
        frame); ``[O_HLAST]`` the adaptive step memory (updated).
    x : ndarray (3, 3)
        State, updated in place: rows theta, thetadot, current.
    u : ndarray (3,)
        Input held over the step: joint torques (N m) or armature voltages (V).
    dt : float
        Step, s (> 0).
    out : ndarray (R_SIZE,)
        ``[R_TAU:+3]`` applied torque (torque input: its time average over the step;
        voltage input: eta Kr Km i at the end), ``[R_FLAGS:+3]`` SAT_* bits seen
        during the step, ``[R_CURRENT:+3]`` current at the end (A; torque input: the
        torque-equivalent current, 0 without actuator), ``[R_NRHS]`` model
        evaluations, ``[R_NREJ]`` rejected adaptive steps.

    Returns
    -------
    int
        0 ok, else a dynamics ST_* code (the state left the workspace, non-finite
        input), ST_BAD_DT or ST_MAX_STEPS. On failure x holds the last completed
        sub-step.
    """
    if not (dt > 0.0 and math.isfinite(dt)):
        return ST_BAD_DT
    if not (math.isfinite(u[0]) and math.isfinite(u[1]) and math.isfinite(u[2])):
        return ST_NONFINITE
    voltage = opts[O_VOLTAGE] != 0.0
    lstate = voltage and prm[P_LIND] > 0.0
    fext = opts[O_FEXT:O_FEXT + 3]
    w = np.empty((_NROWS, 3))
    flags = np.zeros(6, dtype=np.int64)
    if opts[O_ADAPTIVE] != 0.0:
        st = _dopri(prm, voltage, lstate, x, u, fext, dt, opts, w, flags[0:3], flags[3:6],
                    out)
    else:
        st = _rk4(prm, voltage, lstate, x, u, fext, dt, int(opts[O_SUBSTEPS]), w,
                  flags[0:3], out)
    if st != ST_OK:
        return st
    if voltage:
        # the current (and torque) at the end of the step
        for j in range(3):
            tj, cj, dj, fj = voltage_drive_joint(prm, u[j], x[2, j], x[1, j])
            x[2, j] = cj
            out[R_TAU + j] = tj
    else:
        kt = prm[P_ETA] * prm[P_KR] * prm[P_KM]
        for j in range(3):
            out[R_TAU + j] = w[_TACC, j]
            x[2, j] = w[_TACC, j] / kt if prm[P_HAS_ACT] != 0.0 else 0.0
    for j in range(3):
        out[R_FLAGS + j] = flags[j]
        out[R_CURRENT + j] = x[2, j]
    return ST_OK


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _steady_current(prm, x, fext, cur):
    """Current (3,) whose torque gives zero acceleration at state x: the drive's
    eta Kr Km i = V thetadot + G + tau_f - J^T F, clipped to the current limit."""
    terms = model_terms(prm, x[0, 0], x[0, 1], x[0, 2], x[1, 0], x[1, 1], x[1, 2], True)
    if terms.status != ST_OK:
        return terms.status
    kt = prm[P_ETA] * prm[P_KR] * prm[P_KM]
    ilim = _current_limit(prm)
    h = terms.bias
    g = terms.gravity
    for r in range(3):
        jr = terms.jac_cols[r]
        t = (h[r] + g[r] + friction_joint(prm, x[1, r])
             - (jr[0] * fext[0] + jr[1] * fext[1] + jr[2] * fext[2]))
        cur[r] = min(ilim, max(-ilim, t / kt))
    return ST_OK


# --------------------------------------------------------------------------------------
# Python API
# --------------------------------------------------------------------------------------


def stable_substep(robot: DeltaRobot, input: InputKind = "torque") -> float:
    """Estimated largest stable explicit sub-step (s) for the plant's stiffest mode.

    The stiff modes are the smoothed friction near zero speed, slope
    ``Fv + (Fc + Fs) / eps`` (N m s/rad) over the smallest joint inertia, and for
    voltage input the back-EMF damping ``eta Kr^2 Km Kb / Ra`` over the same inertia
    and, with La > 0, the armature, ``Ra / La``. The inertia is bounded below
    by the arm alone, ``Im Kr^2 + I_arm + elbow_mass la^2``: the rods (real inertia,
    which :class:`ModelPlant` simulates whatever `robot`'s ``rod_model``) and the
    platform only add kinetic energy. RK4's stability
    limit on the negative real axis is |lambda h| <= 2.785; this returns
    ``2.5 / lambda_max`` (inf without a stiff term).
    """
    fr = robot.friction
    slope = fr.viscous + (fr.coulomb + fr.stribeck_torque) / fr.smoothing
    m = robot.masses
    i_min = robot.packed[P_IA] - m.mb * robot.geometry.la**2
    lam = slope / i_min
    a = robot.actuator
    if input == "voltage" and a is not None:
        emf = a.efficiency * a.gear_ratio**2 * a.torque_constant * a.back_emf_constant
        lam = max(lam, emf / a.resistance / i_min)
        if a.inductance > 0:
            lam = max(lam, a.resistance / a.inductance)
    return math.inf if lam == 0.0 else 2.5 / lam


def exact_rods(robot: DeltaRobot) -> DeltaRobot:
    """`robot` with the rods' real inertia (``rod_model = "exact"``): `robot` itself if
    it has them, else its copy with only the rod model changed."""
    if robot.masses.rod_model == "exact":
        return robot
    return robot.replace(masses={"rod_model": "exact"})


class StepKernelArgs(NamedTuple):
    """The plant's own buffers, for a compiled loop that calls
    ``model_step_kernel(prm, opts, x, u, dt, out)`` itself (state stays shared)."""

    prm: np.ndarray
    opts: np.ndarray
    x: np.ndarray
    out: np.ndarray


_STATUS_TEXT = {
    ST_BAD_DT: "dt must be finite and > 0",
    ST_MAX_STEPS: "the adaptive integrator exceeded its step budget (max_steps) or its "
                  "step fell below 1e-14 dt",
}

_F64 = np.dtype(np.float64)
_ND = np.ndarray
_SH3 = (3,)


class ModelPlant:
    """The reduced model as a plant (:class:`~deltarobot.plants.base.Plant`).

    Parameters
    ----------
    robot : DeltaRobot
        The plant's "true" robot (its masses, friction, actuator and limits). The
        plant always simulates the rods' real inertia (``rod_model = "exact"``),
        whatever `robot` carries: the plant is the truth, and the thesis' ``"lumped"``
        split of each rod's mass between its two ends is an approximation a
        controller's model may choose, not a property of the robot.
    input : {"torque", "voltage"}
        What :meth:`step` takes: joint torques, N m (a drive with a current loop), or
        armature voltages, V (needs an ``[actuator]``).
    substeps : int
        RK4 steps per :meth:`step` call. Default 2: 0.5 ms at 1 kHz control, inside
        the stable step of every preset (:func:`stable_substep`: 0.65 ms for ``lab``,
        0.81 ms for ``rl5-1450``), accurate to ~1e-14 rad per period for smooth
        motion and to ~1e-6 rad where a speed reverses (module docstring).
    integrator : {"rk4", "adaptive"}
        Fixed-step RK4, or Dormand-Prince 5(4) with error control.
    rtol, atol : float
        Tolerances of the adaptive integrator (per state, in its SI unit).
    max_steps : int
        Step budget of the adaptive integrator per :meth:`step` call.
    theta0 : array_like (3,), optional
        Initial actuator angles, rad (default 0: arms level), at rest.

    Notes
    -----
    :attr:`robot` is the robot the plant simulates: `robot` itself, or its copy with
    ``rod_model = "exact"`` when `robot` carries ``"lumped"``. The MuJoCo plant
    (:class:`~deltarobot.plants.mujoco.MujocoPlant`) models each rod as a real body
    too, so both plants play the same robot.

    ``step(u, dt)`` is one compiled call. ``applied_torque`` and ``saturated`` report
    the drive over the last step (:mod:`deltarobot.actuators` has the limits).
    """

    def __init__(self, robot: DeltaRobot, input: InputKind = "torque", substeps: int = 2,
                 integrator: str = "rk4", rtol: float = 1e-6, atol: float = 1e-8,
                 max_steps: int = 100_000, theta0: object | None = None) -> None:
        if input not in ("torque", "voltage"):
            raise InputError(f"input = {input!r}; valid: 'torque' or 'voltage'")
        if input == "voltage":
            require_actuator(robot, "voltage input")
        if integrator not in ("rk4", "adaptive"):
            raise InputError(f"integrator = {integrator!r}; valid: 'rk4' or 'adaptive'")
        if isinstance(substeps, bool) or not isinstance(substeps, int | np.integer) \
                or substeps < 1:
            raise InputError(f"substeps = {substeps!r}; valid: an integer >= 1")
        for name, v in (("rtol", rtol), ("atol", atol)):
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InputError(f"{name} = {v!r}; valid: a finite number > 0")
        if not (isinstance(max_steps, int | np.integer) and max_steps >= 1):
            raise InputError(f"max_steps = {max_steps!r}; valid: an integer >= 1")
        robot = exact_rods(robot)
        self.robot = robot
        self.input: InputKind = input
        self.integrator = integrator
        self.substeps = int(substeps)
        self.time = 0.0
        self._prm = robot.packed
        self._opts = np.zeros(O_SIZE)
        self._opts[O_VOLTAGE] = 1.0 if input == "voltage" else 0.0
        self._opts[O_SUBSTEPS] = substeps
        self._opts[O_ADAPTIVE] = 1.0 if integrator == "adaptive" else 0.0
        self._opts[O_RTOL] = rtol
        self._opts[O_ATOL] = atol
        self._opts[O_MAXSTEPS] = max_steps
        self._x = np.zeros((3, 3))
        self._out = np.zeros(R_SIZE)
        self._h_stable = stable_substep(robot, input)
        self._checked_dt = -1.0
        self.reset(np.zeros(3) if theta0 is None else theta0)

    # -- Plant protocol -----------------------------------------------------------------
    def reset(self, theta: object, thetadot: object | None = None) -> None:
        """Put the robot at `theta` (3,) rad with speeds `thetadot` (3,) rad/s (default
        0) and time 0. Voltage input with La > 0: the currents start at the value whose
        torque gives zero acceleration (V thetadot + G + tau_f - J^T F), clipped to the
        drive's current limit."""
        th = np.asarray(theta, dtype=np.float64)
        td = np.zeros(3) if thetadot is None else np.asarray(thetadot, dtype=np.float64)
        for name, v in (("theta", th), ("thetadot", td)):
            if v.shape != (3,):
                raise InputError(f"{name} must have shape (3,), got {v.shape}")
            if not np.all(np.isfinite(v)):
                raise InputError(f"{name} = {v} is not finite")
        x = np.zeros((3, 3))
        x[0] = th
        x[1] = td
        if self.robot.actuator is not None:
            st = _steady_current(self._prm, x, self._opts[O_FEXT:O_FEXT + 3], x[2])
            if st != ST_OK:
                raise_status(self.robot, st, th, {"thetadot": td})
        self._x[...] = x
        self._out[:] = 0.0
        self._out[R_CURRENT:R_CURRENT + 3] = x[2]
        self._opts[O_HLAST] = 0.0
        self.time = 0.0

    def step(self, u: np.ndarray, dt: float) -> None:
        """Advance `dt` s with the input `u` (3,) held (N m or V, see `input`)."""
        if not (type(u) is _ND and u.shape == _SH3 and u.dtype is _F64):
            u = np.asarray(u, dtype=np.float64)
            if u.shape != (3,):
                raise InputError(f"u must have shape (3,), got {u.shape}")
        if dt != self._checked_dt:
            self._check_dt(dt)
        st = model_step_kernel(self._prm, self._opts, self._x, u, dt, self._out)
        if st != ST_OK:
            self._fail(st, u, dt)
        self.time += dt

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(theta, thetadot), each (3,): rad, rad/s (copies)."""
        return self._x[0].copy(), self._x[1].copy()

    def tcp(self) -> np.ndarray:
        """Platform centre (3,), m."""
        return forward(self.robot, self._x[0])

    @property
    def applied_torque(self) -> np.ndarray:
        """Joint torque (3,) the drives applied over the last step, N m (torque input:
        time average; voltage input: eta Kr Km i at the end of the step)."""
        return self._out[R_TAU:R_TAU + 3].copy()

    @property
    def saturated(self) -> np.ndarray:
        """(3,) bool: whether each joint's drive hit a limit during the last step."""
        return self._out[R_FLAGS:R_FLAGS + 3] != 0.0

    def set_external_force(self, force: np.ndarray) -> None:
        """Apply a constant force (3,) N on the platform (base frame) from now on."""
        f = np.asarray(force, dtype=np.float64)
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            raise InputError(f"force must be 3 finite numbers (N), got {force!r}")
        self._opts[O_FEXT:O_FEXT + 3] = f

    # -- extras -------------------------------------------------------------------------
    @property
    def saturation_flags(self) -> np.ndarray:
        """(3,) int: SAT_* bits (torque/current, voltage, speed) seen in the last step."""
        return self._out[R_FLAGS:R_FLAGS + 3].astype(np.int64)

    @property
    def current(self) -> np.ndarray:
        """Armature currents (3,) at the end of the last step, A (torque input: the
        torque-equivalent current; zeros without actuator)."""
        return self._x[2].copy()

    @property
    def evaluations(self) -> int:
        """Model evaluations in the last step (adaptive: includes rejected steps)."""
        return int(self._out[R_NRHS])

    def kernel_args(self) -> StepKernelArgs:
        """The plant's buffers for ``model_step_kernel(prm, opts, x, u, dt, out)``.

        A compiled loop that calls the kernel advances this plant's state (``x``);
        it does not advance :attr:`time`.
        """
        return StepKernelArgs(self._prm, self._opts, self._x, self._out)

    def _check_dt(self, dt: float) -> None:
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
            raise InputError(f"dt = {dt!r}; valid: a finite number of seconds > 0")
        h = dt / self.substeps
        if self.integrator == "rk4" and h > self._h_stable:
            warnings.warn(
                f"ModelPlant: RK4 sub-step {h:.3g} s exceeds the estimated stable step "
                f"{self._h_stable:.3g} s of the stiffest mode (smoothed friction or "
                f"armature); use substeps >= {math.ceil(dt / self._h_stable)}",
                RuntimeWarning, stacklevel=3)
        self._checked_dt = float(dt)

    def _fail(self, st: int, u: np.ndarray, dt: float) -> None:
        where = f"ModelPlant.step(dt = {dt!r}) at t = {self.time:.6g} s"
        if st in _STATUS_TEXT:
            raise (InputError if st == ST_BAD_DT else DeltaError)(
                f"{where}: {_STATUS_TEXT[st]}")
        if st == ST_NONFINITE and not np.all(np.isfinite(u)):
            raise InputError(f"u = {u} is not finite; valid: finite numbers (N m or V)")
        th = "(" + ", ".join(f"{v:.6g}" for v in self._x[0]) + ")"
        after = f"the state left the model's domain after theta = {th} rad (the last "
        if st == ST_NO_SOLUTION:
            raise UnreachableError(f"{where}: {after}valid state): the three lower arms "
                                   "cannot meet at one platform point (FK case 4)")
        if st in (ST_COINCIDENT, ST_SINGULAR, ST_NOT_PD):
            raise SingularPoseError(f"{where}: {after}valid state): it reached a singular "
                                    f"pose (status {st}: FK case 3, det Jx = 0, or M not "
                                    "positive definite)")
        raise DeltaError(f"{where}: {after}valid state), status {st} (non-finite state?)")
