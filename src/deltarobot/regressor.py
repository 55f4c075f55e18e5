"""The dynamics as linear in parameters: ``tau = Y(theta, thetadot, thetaddot) phi``.

The joint torque of the reduced model (:mod:`deltarobot.dynamics`) plus the joint
friction of :mod:`deltarobot.actuators` is linear in a few *base parameters* phi,
each a combination of the physical parameters of the robot file::

    Ia  = I_arm + Im Kr^2 + (mb + elbow_mass) la^2     kg m^2   arm inertia about its axis
    gA  = ma lc + (mb + elbow_mass) la                 kg m     arm first mass moment
    mp  = mtcp + 3 mb + payload                        kg       mass moving with the platform
    mb  = mb                                           kg       ``"exact"`` rods only
    Fv1, Fv2, Fv3 = viscous                            N m s/rad, per joint
    Fc1, Fc2, Fc3 = coulomb                            N m, per joint

With ``pdd = J thetaddot + Jdot thetadot`` (the platform acceleration), ``J_i`` the
i-th column of J, ``b_i``, ``b'_i`` the arm derivatives of
:mod:`deltarobot.arm_geometry` and ``g`` the gravity, row i of Y holds::

    Ia : thetaddot_i
    gA : -g cos theta_i
    mp : J_i . (pdd + g z)
    mb : -(la^2/3) thetaddot_i - J_i . pdd
         + (1/3) (b_i . pdd + J_i . sum_k (b_k thetaddot_k + b'_k thetadot_k^2))
    Fv_j : thetadot_i if i == j else 0
    Fc_j : tanh(thetadot_i / eps) if i == j else 0     (eps = robot.friction.smoothing)

The ``mb`` column is the exact rods' correction to the lumped model (the module
docstring of :mod:`deltarobot.dynamics`); the ``"lumped"`` model has no such term,
so its regressor has no ``mb`` column (9 parameters, 10 for ``"exact"``; 3 and 4
without the friction columns). The rods' mass also sits in Ia, gA and mp: the
decomposition above is the one in which every column is excited independently, so
that Y has full column rank on exciting data.

Not covered: the Stribeck term of the friction, which is not linear in its decay
speed; ``Y phi`` equals ``inverse_dynamics + friction_torque`` for robots with
``stribeck_torque = 0`` and misses ``Fs exp(-(w/vs)^2) tanh(w/eps)`` otherwise.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .arm_geometry import arms, jdot_thetadot, velocity_jacobian
from .dynamics_core import ST_NONFINITE, ST_OK, model_terms, raise_status
from .linalg3 import FASTMATH, dot3
from .robot import P_EPS, P_EXACT, P_G, P_LA, DeltaRobot
from .validate import broadcast, vec3

__all__ = ["base_parameters", "parameter_names", "parameter_units", "passivity_regressor",
           "passivity_regressor_kernel", "regressor", "regressor_kernel"]

_RIGID = ("Ia", "gA", "mp")
_FRICTION = ("Fv1", "Fv2", "Fv3", "Fc1", "Fc2", "Fc3")
_UNITS = {"Ia": "kg m^2", "gA": "kg m", "mp": "kg", "mb": "kg", "Fv": "N m s/rad",
          "Fc": "N m"}


def _exact(robot: DeltaRobot) -> bool:
    return robot.masses.rod_model == "exact"


def parameter_names(robot: DeltaRobot, friction: bool = True) -> list[str]:
    """Names of the base parameters, in the order of the columns of :func:`regressor`.

    ``["Ia", "gA", "mp"]``, then ``"mb"`` for ``rod_model = "exact"``, then
    ``"Fv1".."Fv3", "Fc1".."Fc3"`` with `friction` (module docstring).
    """
    names = list(_RIGID) + (["mb"] if _exact(robot) else [])
    return names + (list(_FRICTION) if friction else [])


def parameter_units(robot: DeltaRobot, friction: bool = True) -> list[str]:
    """SI units of the base parameters, in the order of :func:`parameter_names`."""
    return [_UNITS[n.rstrip("123")] for n in parameter_names(robot, friction)]


def base_parameters(robot: DeltaRobot, friction: bool = True) -> np.ndarray:
    """The base parameters phi (P,) of `robot` (module docstring; SI units).

    ``regressor(robot, ...) @ base_parameters(robot)`` is the joint torque of
    :func:`~deltarobot.dynamics.inverse_dynamics` plus, with `friction`, the
    friction of :func:`~deltarobot.actuators.friction_torque` (without its
    Stribeck term).
    """
    phi = [robot.arm_axis_inertia, robot.arm_gravity_moment, robot.platform_mass]
    if _exact(robot):
        phi.append(robot.masses.mb)
    if friction:
        fr = robot.friction
        phi += [fr.viscous] * 3 + [fr.coulomb] * 3
    return np.array(phi, dtype=np.float64)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _rigid_columns(prm, ar, jc, pdd, u, sb, out):
    """The rigid-body columns of the three rows of Y (or Y_r) into out (3, P), its
    other entries zeroed: Ia, gA, mp and, for exact rods, mb (module docstring), from
    the arms `ar`, the Jacobian's columns `jc`, the platform acceleration `pdd` (m/s^2),
    the arms' accelerations `u` (rad/s^2) and the rods' sum `sb` (exact rods only).
    Returns the first friction column."""
    g = prm[P_G]
    pg = (pdd[0], pdd[1], pdd[2] + g)
    exact = prm[P_EXACT] != 0.0
    la = prm[P_LA]
    for i in range(3):
        out[i, :] = 0.0
        out[i, 0] = u[i]
        out[i, 1] = -g * ar[i].cos
        out[i, 2] = dot3(jc[i], pg)
        if exact:
            out[i, 3] = (-la * la / 3.0 * u[i] - dot3(jc[i], pdd)
                         + (dot3(ar[i].db, pdd) + dot3(jc[i], sb)) / 3.0)
    return 4 if exact else 3


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def regressor_kernel(prm, theta, thetadot, thetaddot, friction, out):
    """Y of one pose into out (3, P) (P of :func:`parameter_names`); returns an ST_*
    status (0 = ok) of :mod:`deltarobot.dynamics`."""
    t0, t1, t2 = theta[0], theta[1], theta[2]
    w0, w1, w2 = thetadot[0], thetadot[1], thetadot[2]
    terms = model_terms(prm, t0, t1, t2, w0, w1, w2, True)
    if terms.status != ST_OK:
        return terms.status
    if not (math.isfinite(thetaddot[0]) and math.isfinite(thetaddot[1])
            and math.isfinite(thetaddot[2])):
        return ST_NONFINITE
    jc = terms.jac_cols
    a = terms.jdot_qd
    u0, u1, u2 = thetaddot[0], thetaddot[1], thetaddot[2]
    pdd = (jc[0][0] * u0 + jc[1][0] * u1 + jc[2][0] * u2 + a[0],
           jc[0][1] * u0 + jc[1][1] * u1 + jc[2][1] * u2 + a[1],
           jc[0][2] * u0 + jc[1][2] * u1 + jc[2][2] * u2 + a[2])
    a0, a1, a2 = arms(prm, t0, t1, t2, terms.p)
    sb = (0.0, 0.0, 0.0)
    if prm[P_EXACT] != 0.0:  # the rods' sum_k b_k thetaddot_k + b'_k thetadot_k^2
        sb = (a0.db[0] * u0 + a1.db[0] * u1 + a2.db[0] * u2
              + a0.ddb[0] * w0 * w0 + a1.ddb[0] * w1 * w1 + a2.ddb[0] * w2 * w2,
              a0.db[1] * u0 + a1.db[1] * u1 + a2.db[1] * u2
              + a0.ddb[1] * w0 * w0 + a1.ddb[1] * w1 * w1 + a2.ddb[1] * w2 * w2,
              a0.db[2] * u0 + a1.db[2] * u1 + a2.db[2] * u2
              + a0.ddb[2] * w0 * w0 + a1.ddb[2] * w1 * w1 + a2.ddb[2] * w2 * w2)
    col = _rigid_columns(prm, (a0, a1, a2), jc, pdd, thetaddot, sb, out)
    if friction:
        eps = prm[P_EPS]
        for i in range(3):
            out[i, col + i] = thetadot[i]
            out[i, col + 3 + i] = math.tanh(thetadot[i] / eps)
    return ST_OK


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _regressor_batch(prm, theta, thetadot, thetaddot, friction, out, status):
    bad = False
    for k in range(theta.shape[0]):
        status[k] = regressor_kernel(prm, theta[k], thetadot[k], thetaddot[k], friction,
                                     out[k])
        bad |= status[k] != ST_OK
    return bad


def regressor(robot: DeltaRobot, theta: object, thetadot: object, thetaddot: object,
              friction: bool = True) -> np.ndarray:
    """The regressor Y (..., 3, P): ``Y @ base_parameters(robot)`` is the joint torque.

    Parameters
    ----------
    robot : DeltaRobot
        Its geometry, gravity, rod model and friction smoothing enter Y; its masses
        and friction levels do not (they are phi).
    theta, thetadot, thetaddot : array_like, shape (..., 3)
        rad, rad/s, rad/s^2 (broadcast against each other).
    friction : bool
        Include the six friction columns (viscous and Coulomb, per joint).

    Returns
    -------
    Y : ndarray, shape (..., 3, P)
        Columns in the order of :func:`parameter_names` (module docstring), so
        ``Y @ phi`` equals ``dynamics.inverse_dynamics`` (N m) plus, with
        `friction`, ``actuators.friction_torque`` without its Stribeck term.

    Raises
    ------
    InputError, UnreachableError, SingularPoseError
        As :func:`deltarobot.dynamics.inverse_dynamics`.
    """
    arrs = {"theta": vec3(theta, "theta"), "thetadot": vec3(thetadot, "thetadot"),
            "thetaddot": vec3(thetaddot, "thetaddot")}
    b = broadcast(arrs)
    shape = b[0].shape
    th, td, tdd = (np.ascontiguousarray(v.reshape(-1, 3)) for v in b)
    n = th.shape[0]
    p = len(parameter_names(robot, friction))
    out = np.empty((n, 3, p))
    status = np.empty(n, dtype=np.int8)
    if _regressor_batch(robot.packed, th, td, tdd, bool(friction), out, status):
        k = int(np.flatnonzero(status)[0])
        idx = tuple(int(i) for i in np.unravel_index(k, shape[:-1])) if len(shape) > 1 else ()
        raise_status(robot, int(status[k]), th[k],
                     {"thetadot": td[k], "thetaddot": tdd[k]}, idx)
    return out.reshape(shape[:-1] + (3, p))


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def passivity_regressor_kernel(prm, theta, thetadot, qd_r, qdd_r, wf, out):
    """The Slotine-Li regressor Y_r of one pose into out (3, P) (P of
    :func:`parameter_names` with friction); returns an ST_* status (0 = ok).

    ``Y_r phi = M(theta) qdd_r + C(theta, thetadot) qd_r + G(theta) + F(wf)`` with C
    the Christoffel-symbol factorization of the bias, for which Mdot - 2 C is skew:
    h(theta, w) is a quadratic form in w, ``h = Gamma(theta)[w, w]`` with Gamma
    symmetric in its two slots, and ``C(theta, w) v = Gamma(theta)[w, v]``, obtained by
    polarization of the bias acceleration,
    ``Jdot(w) v -> (Jdot(w+v)(w+v) - Jdot(w-v)(w-v)) / 4``, and of the rods'
    ``b'_k w_k^2 -> b'_k w_k v_k``. With ``qd_r = thetadot`` it is :func:`regressor_kernel`.
    The friction columns are evaluated at the speed `wf`. The arguments after `prm`
    are 3-tuples: theta (rad), thetadot, qd_r, wf (rad/s), qdd_r (rad/s^2).
    """
    t0, t1, t2 = theta
    w0, w1, w2 = thetadot
    v0, v1, v2 = qd_r
    u0, u1, u2 = qdd_r
    for x in (w0, w1, w2, v0, v1, v2, u0, u1, u2, wf[0], wf[1], wf[2]):
        if not math.isfinite(x):
            return ST_NONFINITE
    terms = model_terms(prm, t0, t1, t2, 0.0, 0.0, 0.0, False)
    if terms.status != ST_OK:
        return terms.status
    a0, a1, a2 = arms(prm, t0, t1, t2, terms.p)
    _, _, kc, jc = velocity_jacobian(a0, a1, a2)
    ap = jdot_thetadot(a0, a1, a2, kc, jc, w0 + v0, w1 + v1, w2 + v2)
    am = jdot_thetadot(a0, a1, a2, kc, jc, w0 - v0, w1 - v1, w2 - v2)
    pdd = (jc[0][0] * u0 + jc[1][0] * u1 + jc[2][0] * u2 + 0.25 * (ap[0] - am[0]),
           jc[0][1] * u0 + jc[1][1] * u1 + jc[2][1] * u2 + 0.25 * (ap[1] - am[1]),
           jc[0][2] * u0 + jc[1][2] * u1 + jc[2][2] * u2 + 0.25 * (ap[2] - am[2]))
    # the rods' sum_k b_k qdd_r,k + b'_k thetadot_k qd_r,k (polarized)
    wv0, wv1, wv2 = w0 * v0, w1 * v1, w2 * v2
    sb = (a0.db[0] * u0 + a1.db[0] * u1 + a2.db[0] * u2
          + a0.ddb[0] * wv0 + a1.ddb[0] * wv1 + a2.ddb[0] * wv2,
          a0.db[1] * u0 + a1.db[1] * u1 + a2.db[1] * u2
          + a0.ddb[1] * wv0 + a1.ddb[1] * wv1 + a2.ddb[1] * wv2,
          a0.db[2] * u0 + a1.db[2] * u1 + a2.db[2] * u2
          + a0.ddb[2] * wv0 + a1.ddb[2] * wv1 + a2.ddb[2] * wv2)
    col = _rigid_columns(prm, (a0, a1, a2), jc, pdd, qdd_r, sb, out)
    eps = prm[P_EPS]
    for i in range(3):
        out[i, col + i] = wf[i]
        out[i, col + 3 + i] = math.tanh(wf[i] / eps)
    return ST_OK


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _passivity_batch(prm, theta, thetadot, qd_r, qdd_r, wf, out, status):
    bad = False
    for k in range(theta.shape[0]):
        status[k] = passivity_regressor_kernel(
            prm, (theta[k, 0], theta[k, 1], theta[k, 2]),
            (thetadot[k, 0], thetadot[k, 1], thetadot[k, 2]),
            (qd_r[k, 0], qd_r[k, 1], qd_r[k, 2]), (qdd_r[k, 0], qdd_r[k, 1], qdd_r[k, 2]),
            (wf[k, 0], wf[k, 1], wf[k, 2]), out[k])
        bad |= status[k] != ST_OK
    return bad


def passivity_regressor(robot: DeltaRobot, theta: object, thetadot: object, qd_r: object,
                        qdd_r: object, friction_speed: object | None = None) -> np.ndarray:
    """The Slotine-Li regressor Y_r (..., 3, P) of passivity-based adaptive control.

    ``Y_r @ base_parameters(robot)`` is ``M(theta) qdd_r + C(theta, thetadot) qd_r +
    G(theta)`` plus the friction at `friction_speed`, with C the factorization of the
    bias in which ``Mdot - 2 C`` is skew-symmetric (:func:`passivity_regressor_kernel`).

    Parameters
    ----------
    robot : DeltaRobot
        As :func:`regressor`.
    theta, thetadot, qd_r, qdd_r : array_like, shape (..., 3)
        rad, rad/s, the reference velocity (rad/s) and acceleration (rad/s^2),
        broadcast against each other.
    friction_speed : array_like, shape (..., 3), optional
        Speed at which the friction columns are evaluated, rad/s (default `thetadot`).

    Returns
    -------
    Y_r : ndarray, shape (..., 3, P)
        Columns in the order of :func:`parameter_names` (with friction).
    """
    wf = thetadot if friction_speed is None else friction_speed
    arrs = {"theta": vec3(theta, "theta"), "thetadot": vec3(thetadot, "thetadot"),
            "qd_r": vec3(qd_r, "qd_r"), "qdd_r": vec3(qdd_r, "qdd_r"),
            "friction_speed": vec3(wf, "friction_speed")}
    b = broadcast(arrs)
    shape = b[0].shape
    th, td, vr, ar, wfa = (np.ascontiguousarray(v.reshape(-1, 3)) for v in b)
    n = th.shape[0]
    p = len(parameter_names(robot, True))
    out = np.empty((n, 3, p))
    status = np.empty(n, dtype=np.int8)
    if _passivity_batch(robot.packed, th, td, vr, ar, wfa, out, status):
        k = int(np.flatnonzero(status)[0])
        idx = tuple(int(i) for i in np.unravel_index(k, shape[:-1])) if len(shape) > 1 else ()
        raise_status(robot, int(status[k]), th[k],
                     {"thetadot": td[k], "qd_r": vr[k], "qdd_r": ar[k]}, idx)
    return out.reshape(shape[:-1] + (3, p))
