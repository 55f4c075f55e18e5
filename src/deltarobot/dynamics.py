"""Rigid-body dynamics of the delta robot, reduced model (MODEL.md, Eq. 2.41-2.55).

    M(theta) thetaddot + V(theta, thetadot) thetadot + G(theta) = tau

with theta the actuator angles (rad, positive downward), tau the joint torques (N m)
and G the holding torque (holding a level arm needs a negative, upward torque).
Rigid body only: no friction and no motor electrics (:mod:`deltarobot.actuators` adds
those); the rotor inertia reflected through the gearbox, Im Kr^2, is part of the arm
inertia Ia when the robot has an ``[actuator]`` section.

Two rod models (``[masses] rod_model``):

``"lumped"`` (the thesis)
    Half of each rod's mass at each end: ``M = Ia I + mp J^T J``,
    ``V thetadot = mp J^T (Jdot thetadot)``.
``"exact"``
    The rods' real inertia (uniform thin rods moving with the parallelogram). With
    ``b_i = dB_i/dtheta_i``, ``b'_i = d b_i/dtheta_i``, ``e_i`` the i-th unit vector
    and ``A_i = b_i e_i^T - J``, the rod kinetic energy differs from the lumped one
    by ``-(mb/6) |A_i thetadot|^2`` per lower arm, so
    ``M = M_lumped - (mb/3) sum_i A_i^T A_i`` and, from Lagrange's equations,
    ``h = h_lumped - (mb/3) sum_i A_i^T (b'_i thetadot_i^2 - Jdot thetadot)``.
    Written out (using ``|b_i| = la`` and ``b_i . b'_i = 0``)::

        M = (Ia - mb la^2/3) I + (mp - mb) J^T J + (mb/3) (Q + Q^T),   Q_ik = b_i . J e_k
        h = (mp - mb) J^T a + (mb/3) (B a + J^T sum_i b'_i thetadot_i^2),   a = Jdot thetadot

    with ``B`` the matrix of rows ``b_i^T``. Gravity is the same in both models (the
    rods' centre of mass is their midpoint). The rods are thin: a tube of radius r adds
    mb r^2/4 to the transverse inertia mb lb^2/12, 3e-4 of it for ``rl5-1450``, left out.

Every function is batched over leading axes (``theta`` ``(..., 3)``, matrices
``(..., 3, 3)``) and takes one compiled call for a single pose. Compiled code calls
the kernels :func:`dynamics_kernel`, :func:`forward_dynamics_kernel`,
:func:`inverse_dynamics_kernel` and :func:`terms_kernel` (arrays in and out) or the
scalar core :func:`terms_tuple` (:func:`terms_inline` on hot paths) directly with the
robot's ``packed`` vector; they return a status code (``ST_*`` of this module,
0 = ok) and never allocate.
:func:`raise_status` turns a status into the error that names the pose.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .errors import DeltaError, InputError, SingularPoseError, UnreachableError
from .kinematics import _fk_point, forward
from .robot import P_E, P_EXACT, P_F, P_G, P_GARM, P_IA, P_LA, P_MB, P_MP, DeltaRobot

__all__ = [
    "WS_ROWS",
    "InputError",
    "ST_COINCIDENT",
    "ST_NONFINITE",
    "ST_NOT_PD",
    "ST_NO_SOLUTION",
    "ST_OK",
    "ST_SINGULAR",
    "bias",
    "dynamics_kernel",
    "forward_dynamics",
    "forward_dynamics_kernel",
    "gravity",
    "inverse_dynamics",
    "inverse_dynamics_kernel",
    "kinetic_energy",
    "mass_matrix",
    "potential_energy",
    "raise_status",
    "solve_spd3",
    "terms_inline",
    "terms_kernel",
    "terms_tuple",
]


#: Status codes of the compiled kernels.
ST_OK = 0
ST_COINCIDENT = 3  #: FK case 3: sphere centres coincide or collinear (kinematics.FKCase)
ST_NO_SOLUTION = 4  #: FK case 4: the lower arms cannot meet
ST_SINGULAR = 5  #: det Jx = 0 (parallel singularity): J, M are not defined
ST_NOT_PD = 6  #: the mass matrix is not positive definite (non-physical parameters)
ST_NONFINITE = 7  #: an input is NaN or infinite

# Same floating-point freedoms as kinematics (no nnan/ninf: the kernels test for NaN).
_FM = {"contract", "arcp", "nsz"}

_S3 = math.sqrt(3.0) / 2.0


# --------------------------------------------------------------------------------------
# Compiled kernels
# --------------------------------------------------------------------------------------


@njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def _finite3(v):
    return math.isfinite(v[0]) and math.isfinite(v[1]) and math.isfinite(v[2])


@njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def _arm(la, fe, cu, su, t, x, y, z):
    """Arm at azimuth (cu, su), angle t, platform centre (x, y, z): the rod vector
    s = C - B, b = dB/dt and b' = db/dt (MODEL.md), and cos t."""
    ct = math.cos(t)
    st = math.sin(t)
    rho = fe + la * ct
    s = (x - rho * cu, y - rho * su, z + la * st)
    b = (-la * st * cu, -la * st * su, -la * ct)
    bp = (-la * ct * cu, -la * ct * su, la * st)
    return s, b, bp, ct


#: Rows of the (WS_ROWS, 3) workspace of :func:`terms_kernel`: Jx (rows s_i), J, the
#: platform centre p, diag Jq and a = Jdot thetadot.
WS_JX, WS_JAC, WS_P, WS_JQ, WS_A = 0, 3, 6, 7, 8
WS_ROWS = 9


@njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def terms_inline(prm, t0, t1, t2, w0, w1, w2, want_h):
    """The model terms of one pose as scalars, inlined into compiled callers.

    For the per-step hot paths (the plant's model evaluation, the control laws);
    elsewhere call :func:`terms_tuple`, the same function compiled once.

    Parameters
    ----------
    prm : ndarray
        ``robot.packed``.
    t0, t1, t2, w0, w1, w2 : float
        theta (rad) and thetadot (rad/s); thetadot is not used unless `want_h`.
    want_h : bool
        Compute h and a (else they are zeros).

    Returns
    -------
    tuple
        ``(status, p, s0, s1, s2, q, j0, j1, j2, m, g, h, a)``: the ST_* status, the
        platform centre p (3-tuple), the rod vectors s_i = C_i - B_i (rows of Jx),
        q = diag Jq, the columns j_i of J, m = (M00, M11, M22, M01, M02, M12), G, h and
        a = Jdot thetadot (3-tuples). When status != 0 the other entries are zeros.

    Notes
    -----
    The platform centre is kinematics' FK (its scalar core ``_fk_point``). The
    Jacobian is formed here in registers, from the relations of MODEL.md that
    ``kinematics.jacobian_kernel`` also uses (the tests check one against the other):
    with rows s_i of Jx and det = s_0 . (s_1 x s_2), the columns of Jx^-1 are
    (s_1 x s_2, s_2 x s_0, s_0 x s_1) / det, so column i of J is
    Jq_i (s_(i+1) x s_(i+2)) / det. Everything stays in scalars: array views passed
    between compiled functions cost reference counting, which made the plant's model
    evaluation 4x slower. Inlining saves the call and the return of the 13-tuple,
    about 20 ns of a 150 ns evaluation (the plant evaluates 8 per control period);
    inlined at every call site it multiplied the cold compile time by five, hence
    the two entry points.
    """
    z3 = (0.0, 0.0, 0.0)
    z6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    bad = (z3, z3, z3, z3, z3, z3, z3, z3, z6, z3, z3, z3)
    if not (math.isfinite(t0) and math.isfinite(t1) and math.isfinite(t2)):
        return (ST_NONFINITE,) + bad
    if want_h and not (math.isfinite(w0) and math.isfinite(w1) and math.isfinite(w2)):
        return (ST_NONFINITE,) + bad
    x, y, z, case = _fk_point(prm, t0, t1, t2)
    if case >= 3:
        return (case,) + bad
    la = prm[P_LA]
    fe = prm[P_F] - prm[P_E]
    s0, b0, bp0, ct0 = _arm(la, fe, 1.0, 0.0, t0, x, y, z)
    s1, b1, bp1, ct1 = _arm(la, fe, -0.5, _S3, t1, x, y, z)
    s2, b2, bp2, ct2 = _arm(la, fe, -0.5, -_S3, t2, x, y, z)
    q0 = _dot(s0, b0)
    q1 = _dot(s1, b1)
    q2 = _dot(s2, b2)
    k0 = _cross(s1, s2)
    k1 = _cross(s2, s0)
    k2 = _cross(s0, s1)
    det = _dot(s0, k0)
    if det == 0.0 or not math.isfinite(det):
        return (ST_SINGULAR,) + bad
    inv = 1.0 / det
    k0 = (k0[0] * inv, k0[1] * inv, k0[2] * inv)  # columns of Jx^-1
    k1 = (k1[0] * inv, k1[1] * inv, k1[2] * inv)
    k2 = (k2[0] * inv, k2[1] * inv, k2[2] * inv)
    j0 = (k0[0] * q0, k0[1] * q0, k0[2] * q0)  # columns of J
    j1 = (k1[0] * q1, k1[1] * q1, k1[2] * q1)
    j2 = (k2[0] * q2, k2[1] * q2, k2[2] * q2)
    if not (_finite3(j0) and _finite3(j1) and _finite3(j2)):
        return (ST_SINGULAR,) + bad

    exact = prm[P_EXACT] != 0.0
    mb = prm[P_MB]
    mp = prm[P_MP]
    mpe = mp - mb if exact else mp  # the platform-side mass of the J^T J term
    diag = prm[P_IA] - mb * la * la / 3.0 if exact else prm[P_IA]
    m00 = diag + mpe * _dot(j0, j0)
    m11 = diag + mpe * _dot(j1, j1)
    m22 = diag + mpe * _dot(j2, j2)
    m01 = mpe * _dot(j0, j1)
    m02 = mpe * _dot(j0, j2)
    m12 = mpe * _dot(j1, j2)
    if exact:
        t = mb / 3.0  # (mb/3) (Q + Q^T), Q_ik = b_i . J_k
        m00 += 2.0 * t * _dot(b0, j0)
        m11 += 2.0 * t * _dot(b1, j1)
        m22 += 2.0 * t * _dot(b2, j2)
        m01 += t * (_dot(b0, j1) + _dot(b1, j0))
        m02 += t * (_dot(b0, j2) + _dot(b2, j0))
        m12 += t * (_dot(b1, j2) + _dot(b2, j1))
    gg = prm[P_GARM] * prm[P_G]
    mpg = mp * prm[P_G]
    g = (-gg * ct0 + mpg * j0[2], -gg * ct1 + mpg * j1[2], -gg * ct2 + mpg * j2[2])
    h = z3
    a = z3
    if want_h:
        pd = (j0[0] * w0 + j1[0] * w1 + j2[0] * w2,
              j0[1] * w0 + j1[1] * w1 + j2[1] * w2,
              j0[2] * w0 + j1[2] * w1 + j2[2] * w2)
        # Jx pddot = Jq thetaddot + c, c_i = s_i . b'_i w_i^2 - |pdot - b_i w_i|^2
        d = (pd[0] - b0[0] * w0, pd[1] - b0[1] * w0, pd[2] - b0[2] * w0)
        c0 = _dot(s0, bp0) * w0 * w0 - _dot(d, d)
        d = (pd[0] - b1[0] * w1, pd[1] - b1[1] * w1, pd[2] - b1[2] * w1)
        c1 = _dot(s1, bp1) * w1 * w1 - _dot(d, d)
        d = (pd[0] - b2[0] * w2, pd[1] - b2[1] * w2, pd[2] - b2[2] * w2)
        c2 = _dot(s2, bp2) * w2 * w2 - _dot(d, d)
        a = (k0[0] * c0 + k1[0] * c1 + k2[0] * c2,
             k0[1] * c0 + k1[1] * c1 + k2[1] * c2,
             k0[2] * c0 + k1[2] * c1 + k2[2] * c2)
        h0 = mpe * _dot(j0, a)
        h1 = mpe * _dot(j1, a)
        h2 = mpe * _dot(j2, a)
        if exact:
            t = mb / 3.0  # (mb/3) (B a + J^T sum_i b'_i w_i^2)
            sb = (bp0[0] * w0 * w0 + bp1[0] * w1 * w1 + bp2[0] * w2 * w2,
                  bp0[1] * w0 * w0 + bp1[1] * w1 * w1 + bp2[1] * w2 * w2,
                  bp0[2] * w0 * w0 + bp1[2] * w1 * w1 + bp2[2] * w2 * w2)
            h0 += t * (_dot(b0, a) + _dot(j0, sb))
            h1 += t * (_dot(b1, a) + _dot(j1, sb))
            h2 += t * (_dot(b2, a) + _dot(j2, sb))
        h = (h0, h1, h2)
    return (ST_OK, (x, y, z), s0, s1, s2, (q0, q1, q2), j0, j1, j2,
            (m00, m11, m22, m01, m02, m12), g, h, a)


@njit(cache=True, error_model="numpy", fastmath=_FM)
def terms_tuple(prm, t0, t1, t2, w0, w1, w2, want_h):
    """:func:`terms_inline` compiled once (a call, not a copy): same arguments and
    returns."""
    return terms_inline(prm, t0, t1, t2, w0, w1, w2, want_h)


@njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def solve_spd3_tuple(m, r):
    """(ok, x) with M x = r for M = (M00, M11, M22, M01, M02, M12) symmetric positive
    definite (Sylvester's criterion on the leading minors; ok False otherwise).

    Solved with the adjugate: one division, short latency (the plant's integration is
    a sequential chain), and M is well conditioned.
    """
    a, d, f, b, c, e = m
    c00 = d * f - e * e
    c01 = c * e - b * f
    c02 = b * e - c * d
    det = a * c00 + b * c01 + c * c02
    if not (a > 0.0 and a * d - b * b > 0.0 and det > 0.0):
        return False, (0.0, 0.0, 0.0)
    c11 = a * f - c * c
    c12 = b * c - a * e
    c22 = a * d - b * b
    inv = 1.0 / det
    return True, ((c00 * r[0] + c01 * r[1] + c02 * r[2]) * inv,
                  (c01 * r[0] + c11 * r[1] + c12 * r[2]) * inv,
                  (c02 * r[0] + c12 * r[1] + c22 * r[2]) * inv)


@njit(cache=True, error_model="numpy", fastmath=_FM)
def terms_kernel(prm, theta, thetadot, want_h, m, h, g, ws):
    """M (3, 3), h = V thetadot (3,) and G (3,) of one pose, no allocation.

    Parameters
    ----------
    prm : ndarray
        ``robot.packed``.
    theta, thetadot : ndarray (3,)
        rad, rad/s. `thetadot` is not used when `want_h` is False.
    want_h : bool
        Compute h (needs Jdot thetadot); when False, h is not touched.
    m, h, g : ndarray (3, 3), (3,), (3,)
        Outputs.
    ws : ndarray (WS_ROWS, 3)
        Workspace; on return it holds Jx (rows s_i), J, p, diag Jq (rows WS_*) and,
        with `want_h`, a = Jdot thetadot.

    Returns
    -------
    int
        Status code ST_* (0 = ok). See :func:`terms_tuple` for the method.
    """
    # thetadot is used only with want_h
    st, p, s0, s1, s2, q, j0, j1, j2, mm, gg, hh, a = terms_tuple(
        prm, theta[0], theta[1], theta[2], thetadot[0], thetadot[1], thetadot[2], want_h)
    if st != ST_OK:
        return st
    for r in range(3):
        ws[WS_JX, r] = s0[r]
        ws[WS_JX + 1, r] = s1[r]
        ws[WS_JX + 2, r] = s2[r]
        ws[WS_JAC + r, 0] = j0[r]
        ws[WS_JAC + r, 1] = j1[r]
        ws[WS_JAC + r, 2] = j2[r]
        ws[WS_P, r] = p[r]
        ws[WS_JQ, r] = q[r]
        g[r] = gg[r]
    _store_m(mm, m)
    if want_h:
        for r in range(3):
            ws[WS_A, r] = a[r]
            h[r] = hh[r]
    return ST_OK


@njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def _store_m(mm, m):
    m[0, 0] = mm[0]
    m[1, 1] = mm[1]
    m[2, 2] = mm[2]
    m[0, 1] = mm[3]
    m[1, 0] = mm[3]
    m[0, 2] = mm[4]
    m[2, 0] = mm[4]
    m[1, 2] = mm[5]
    m[2, 1] = mm[5]


@njit(cache=True, error_model="numpy", fastmath=_FM)
def solve_spd3(m, rhs, out):
    """Solve m out = rhs for a symmetric positive definite 3x3 m; `out` may be `rhs`.

    Returns False (out untouched) unless m is positive definite (Sylvester's
    criterion on the leading minors); see :func:`solve_spd3_tuple`.
    """
    ok, x = solve_spd3_tuple((m[0, 0], m[1, 1], m[2, 2], m[0, 1], m[0, 2], m[1, 2]),
                             (rhs[0], rhs[1], rhs[2]))
    if not ok:
        return False
    out[0] = x[0]
    out[1] = x[1]
    out[2] = x[2]
    return True


@njit(cache=True, error_model="numpy", fastmath=_FM)
def dynamics_kernel(prm, theta, thetadot, m_out, h_out, g_out):
    """M (3, 3), h = V(theta, thetadot) thetadot (3,) and G (3,) of one pose.

    For compiled callers; returns a status code (ST_*, 0 = ok). No allocation.
    """
    st, p, s0, s1, s2, q, j0, j1, j2, mm, gg, hh, a = terms_tuple(
        prm, theta[0], theta[1], theta[2], thetadot[0], thetadot[1], thetadot[2], True)
    if st != ST_OK:
        return st
    _store_m(mm, m_out)
    for r in range(3):
        h_out[r] = hh[r]
        g_out[r] = gg[r]
    return ST_OK


@njit(cache=True, error_model="numpy", fastmath=_FM)
def forward_dynamics_kernel(prm, theta, thetadot, tau, qdd_out):
    """thetaddot = M^-1 (tau - V thetadot - G) into qdd_out (3,); returns ST_*.

    `qdd_out` may be any of the inputs. No allocation."""
    if not _finite3(tau):
        return ST_NONFINITE
    st, p, s0, s1, s2, q, j0, j1, j2, mm, gg, hh, a = terms_tuple(
        prm, theta[0], theta[1], theta[2], thetadot[0], thetadot[1], thetadot[2], True)
    if st != ST_OK:
        return st
    ok, x = solve_spd3_tuple(mm, (tau[0] - hh[0] - gg[0], tau[1] - hh[1] - gg[1],
                                  tau[2] - hh[2] - gg[2]))
    if not ok:
        return ST_NOT_PD
    qdd_out[0] = x[0]
    qdd_out[1] = x[1]
    qdd_out[2] = x[2]
    return ST_OK


@njit(cache=True, error_model="numpy", fastmath=_FM)
def inverse_dynamics_kernel(prm, theta, thetadot, thetaddot, tau_out):
    """tau = M thetaddot + V thetadot + G into tau_out (3,); returns ST_*.

    `tau_out` may be any of the inputs. No allocation."""
    if not _finite3(thetaddot):
        return ST_NONFINITE
    st, p, s0, s1, s2, q, j0, j1, j2, mm, gg, hh, a = terms_tuple(
        prm, theta[0], theta[1], theta[2], thetadot[0], thetadot[1], thetadot[2], True)
    if st != ST_OK:
        return st
    m00, m11, m22, m01, m02, m12 = mm
    a0 = thetaddot[0]
    a1 = thetaddot[1]
    a2 = thetaddot[2]
    tau_out[0] = m00 * a0 + m01 * a1 + m02 * a2 + hh[0] + gg[0]
    tau_out[1] = m01 * a0 + m11 * a1 + m12 * a2 + hh[1] + gg[1]
    tau_out[2] = m02 * a0 + m12 * a1 + m22 * a2 + hh[2] + gg[2]
    return ST_OK


# What the generic single-pose / batch kernels compute.
_W_MASS, _W_GRAVITY, _W_BIAS, _W_INVDYN, _W_FWDDYN, _W_KE, _W_PE = 0, 1, 2, 3, 4, 5, 6


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _pose(prm, what, theta, thetadot, x, out, mout):
    """One pose: quantity `what` into out (3,) (energies: out[0]) or, for the mass
    matrix, mout (3, 3). Returns ST_*."""
    want_h = what == _W_BIAS or what == _W_INVDYN or what == _W_FWDDYN
    if (what == _W_INVDYN or what == _W_FWDDYN) and not _finite3(x):
        return ST_NONFINITE
    if what == _W_KE and not _finite3(thetadot):
        return ST_NONFINITE
    # thetadot is used only with want_h
    st, p, s0, s1, s2, q, j0, j1, j2, mm, g, h, a = terms_tuple(
        prm, theta[0], theta[1], theta[2], thetadot[0], thetadot[1], thetadot[2], want_h)
    if st != ST_OK:
        return st
    m00, m11, m22, m01, m02, m12 = mm
    if what == _W_MASS:
        _store_m(mm, mout)
    elif what == _W_GRAVITY:
        for r in range(3):
            out[r] = g[r]
    elif what == _W_BIAS:
        for r in range(3):
            out[r] = h[r]
    elif what == _W_INVDYN:
        out[0] = m00 * x[0] + m01 * x[1] + m02 * x[2] + h[0] + g[0]
        out[1] = m01 * x[0] + m11 * x[1] + m12 * x[2] + h[1] + g[1]
        out[2] = m02 * x[0] + m12 * x[1] + m22 * x[2] + h[2] + g[2]
    elif what == _W_FWDDYN:
        ok, y = solve_spd3_tuple(mm, (x[0] - h[0] - g[0], x[1] - h[1] - g[1],
                                      x[2] - h[2] - g[2]))
        if not ok:
            return ST_NOT_PD
        for r in range(3):
            out[r] = y[r]
    elif what == _W_KE:
        w0 = thetadot[0]
        w1 = thetadot[1]
        w2 = thetadot[2]
        out[0] = 0.5 * (m00 * w0 * w0 + m11 * w1 * w1 + m22 * w2 * w2
                        + 2.0 * (m01 * w0 * w1 + m02 * w0 * w2 + m12 * w1 * w2))
    elif what == _W_PE:
        sn = math.sin(theta[0]) + math.sin(theta[1]) + math.sin(theta[2])
        out[0] = prm[P_G] * (-prm[P_GARM] * sn + prm[P_MP] * p[2])
    return ST_OK


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _single(prm, what, theta, thetadot, x, out):
    """One pose, a (3,) quantity or energy (see _pose)."""
    return _pose(prm, what, theta, thetadot, x, out, np.empty((3, 3)))


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _mass_single(prm, theta, mout):
    return _pose(prm, _W_MASS, theta, theta, theta, np.empty(3), mout)


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _batch(prm, what, theta, thetadot, x, out, mout, status):
    """n poses (rows of theta, thetadot, x) into out (n, 3) or mout (n, 3, 3).
    status (n,) gets each pose's ST_*; bad poses get NaN. Returns the number bad."""
    nbad = 0
    scratch = np.empty((3, 3))
    scratch3 = np.empty(3)
    for n in range(theta.shape[0]):
        if what == _W_MASS:
            st = _pose(prm, what, theta[n], thetadot[n], x[n], scratch3, mout[n])
        else:
            st = _pose(prm, what, theta[n], thetadot[n], x[n], out[n], scratch)
        status[n] = st
        if st != ST_OK:
            nbad += 1
            out[n, :] = math.nan
            mout[n, :, :] = math.nan
    return nbad


# --------------------------------------------------------------------------------------
# Python API
# --------------------------------------------------------------------------------------

_F64 = np.dtype(np.float64)
_ND = np.ndarray
_SH3 = (3,)


def _vec3(x: object, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 0 or a.shape[-1] != 3:
        raise InputError(f"{what} must have shape (..., 3), got {a.shape}")
    return a


def _fmt(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{float(c):.6g}" for c in v) + ")"


def raise_status(robot: DeltaRobot, status: int, theta: np.ndarray,
                 inputs: dict[str, np.ndarray] | None = None,
                 index: tuple[int, ...] = ()) -> None:
    """Raise the error a nonzero kernel status code (ST_*) stands for, naming the pose.

    Parameters
    ----------
    robot : DeltaRobot
    status : int
        A nonzero ST_* code.
    theta : ndarray (3,)
        The offending pose, rad.
    inputs : dict, optional
        The other (3,) inputs of the call by name, searched for the non-finite one.
    index : tuple of int
        Index of the pose in a batch, for the message.

    Raises
    ------
    InputError, UnreachableError, SingularPoseError, DeltaError
    """
    where = f" (index {index})" if index else ""
    if status == ST_NONFINITE:
        for name, v in {"theta": theta, **(inputs or {})}.items():
            if not np.all(np.isfinite(v)):
                raise InputError(f"{name} = {_fmt(v)}{where} is not finite; valid: finite "
                                 "numbers (SI units)")
        raise InputError(f"a non-finite input at theta = {_fmt(theta)} rad{where}")
    if status in (ST_COINCIDENT, ST_NO_SOLUTION):
        try:
            forward(robot, theta)  # raises UnreachableError / SingularPoseError
        except UnreachableError as exc:
            if not index:
                raise
            raise UnreachableError(f"{exc}{where}", index=index) from None
        except SingularPoseError as exc:
            if not index:
                raise
            raise SingularPoseError(f"{exc}{where}") from None
    if status == ST_SINGULAR:
        raise SingularPoseError(
            f"theta = {_fmt(theta)} rad{where} is a parallel singularity (det Jx = 0): the "
            "Jacobian, hence the mass matrix, is not defined there")
    if status == ST_NOT_PD:
        raise SingularPoseError(
            f"theta = {_fmt(theta)} rad{where}: the mass matrix is not positive definite "
            "(non-physical mass parameters)")
    raise DeltaError(f"dynamics kernel status {status} at theta = {_fmt(theta)} rad{where}")


def _compute(robot: DeltaRobot, what: int, theta: object, thetadot: object | None = None,
             x: object | None = None, xname: str = "") -> np.ndarray:
    """Batched evaluation of quantity `what` over broadcast inputs (..., 3)."""
    arrs = [_vec3(theta, "theta")]
    if thetadot is not None:
        arrs.append(_vec3(thetadot, "thetadot"))
    if x is not None:
        arrs.append(_vec3(x, xname))
    b = np.broadcast_arrays(*arrs)
    shape = b[0].shape
    flat = [np.ascontiguousarray(v.reshape(-1, 3)) for v in b]
    th = flat[0]
    n = th.shape[0]
    td = flat[1] if thetadot is not None else th
    xx = flat[-1] if x is not None else th
    if what == _W_MASS:
        out, mout = np.empty((n, 0)), np.empty((n, 3, 3))
    else:
        out, mout = np.empty((n, 3)), np.empty((n, 0, 0))
    status = np.empty(n, dtype=np.int8)
    if _batch(robot.packed, what, th, td, xx, out, mout, status):
        k = int(np.flatnonzero(status)[0])
        idx = tuple(int(i) for i in np.unravel_index(k, shape[:-1])) if len(shape) > 1 else ()
        inputs = {}
        if thetadot is not None:
            inputs["thetadot"] = td[k]
        if x is not None:
            inputs[xname] = xx[k]
        raise_status(robot, int(status[k]), th[k], inputs, idx)
    if what == _W_MASS:
        return mout.reshape(shape + (3,))
    if what in (_W_KE, _W_PE):
        return out[:, 0].reshape(shape[:-1])
    return out.reshape(shape)


def _is3(a: object) -> bool:
    return type(a) is _ND and a.shape == _SH3 and a.dtype is _F64


def mass_matrix(robot: DeltaRobot, theta: object) -> np.ndarray:
    """Joint-space mass matrix M(theta), kg m^2.

    Parameters
    ----------
    robot : DeltaRobot
        ``robot.masses.rod_model`` selects the rod model (module docstring).
    theta : array_like, shape (..., 3)
        Actuator angles, rad.

    Returns
    -------
    M : ndarray, shape (..., 3, 3)
        Symmetric positive definite; includes Im Kr^2 on the diagonal when the robot
        has an actuator.

    Raises
    ------
    UnreachableError, SingularPoseError
        Where the pose does not assemble, or det Jx = 0.
    InputError
        Non-finite or wrongly shaped input.
    """
    if _is3(theta):
        out = np.empty((3, 3))
        if _mass_single(robot.packed, theta, out) == ST_OK:
            return out
    return _compute(robot, _W_MASS, theta)


def gravity(robot: DeltaRobot, theta: object) -> np.ndarray:
    """Holding torque G(theta), N m: the torque that keeps the robot still.

    ``G_i = -(ma lc + (mb + elbow_mass) la) g cos(theta_i) + mp g (J^T z)_i``
    (Eq. 2.43, 2.44, 2.55). Negative holds a level arm up (theta is positive
    downward). The same for both rod models.

    Parameters
    ----------
    theta : array_like, shape (..., 3)
        rad.

    Returns
    -------
    G : ndarray, shape (..., 3)
    """
    if type(theta) is _ND and theta.shape == _SH3 and theta.dtype is _F64:
        out = np.empty(3)
        if _single(robot.packed, _W_GRAVITY, theta, theta, theta, out) == ST_OK:
            return out
    return _compute(robot, _W_GRAVITY, theta)


def bias(robot: DeltaRobot, theta: object, thetadot: object) -> np.ndarray:
    """Velocity-product torque h = V(theta, thetadot) thetadot, N m.

    Lumped rods: ``mp J^T (Jdot thetadot)`` (Eq. 2.54); exact rods: the module
    docstring.

    Parameters
    ----------
    theta, thetadot : array_like, shape (..., 3)
        rad, rad/s (broadcast against each other).

    Returns
    -------
    h : ndarray, shape (..., 3)
    """
    if _is3(theta) and _is3(thetadot):
        out = np.empty(3)
        if _single(robot.packed, _W_BIAS, theta, thetadot, theta, out) == ST_OK:
            return out
    return _compute(robot, _W_BIAS, theta, thetadot)


def inverse_dynamics(robot: DeltaRobot, theta: object, thetadot: object,
                     thetaddot: object) -> np.ndarray:
    """Joint torque tau = M thetaddot + V thetadot + G, N m (rigid body).

    Parameters
    ----------
    theta, thetadot, thetaddot : array_like, shape (..., 3)
        rad, rad/s, rad/s^2 (broadcast against each other).

    Returns
    -------
    tau : ndarray, shape (..., 3)
    """
    if (type(theta) is _ND and type(thetadot) is _ND and type(thetaddot) is _ND
            and theta.shape == _SH3 and thetadot.shape == _SH3 and thetaddot.shape == _SH3
            and theta.dtype is _F64 and thetadot.dtype is _F64 and thetaddot.dtype is _F64):
        out = np.empty(3)
        if inverse_dynamics_kernel(robot.packed, theta, thetadot, thetaddot, out) == ST_OK:
            return out
    return _compute(robot, _W_INVDYN, theta, thetadot, thetaddot, "thetaddot")


def forward_dynamics(robot: DeltaRobot, theta: object, thetadot: object,
                     tau: object) -> np.ndarray:
    """Joint acceleration thetaddot = M^-1 (tau - V thetadot - G), rad/s^2.

    Rigid body only: friction and external forces go into `tau`
    (:class:`deltarobot.plants.ModelPlant` adds them).

    Parameters
    ----------
    theta, thetadot : array_like, shape (..., 3)
        rad, rad/s.
    tau : array_like, shape (..., 3)
        Joint torques, N m (broadcast against theta and thetadot).

    Returns
    -------
    thetaddot : ndarray, shape (..., 3)
    """
    if (type(theta) is _ND and type(thetadot) is _ND and type(tau) is _ND
            and theta.shape == _SH3 and thetadot.shape == _SH3 and tau.shape == _SH3
            and theta.dtype is _F64 and thetadot.dtype is _F64 and tau.dtype is _F64):
        out = np.empty(3)
        if forward_dynamics_kernel(robot.packed, theta, thetadot, tau, out) == ST_OK:
            return out
    return _compute(robot, _W_FWDDYN, theta, thetadot, tau, "tau")


def kinetic_energy(robot: DeltaRobot, theta: object, thetadot: object) -> np.ndarray:
    """Kinetic energy 1/2 thetadot^T M thetadot, J; shape (...,) of the inputs."""
    if _is3(theta) and _is3(thetadot):
        out = np.empty(3)
        if _single(robot.packed, _W_KE, theta, thetadot, theta, out) == ST_OK:
            return out[0]
    return _compute(robot, _W_KE, theta, thetadot)


def potential_energy(robot: DeltaRobot, theta: object) -> np.ndarray:
    """Gravitational potential energy, J; shape (...,) of the input.

    ``U = -(ma lc + (mb + elbow_mass) la) g sum_i sin(theta_i) + mp g z`` with z the
    platform height (reference: arms level, platform at z = 0); ``dU/dtheta = G``.
    """
    if _is3(theta):
        out = np.empty(3)
        if _single(robot.packed, _W_PE, theta, theta, theta, out) == ST_OK:
            return out[0]
    return _compute(robot, _W_PE, theta)
