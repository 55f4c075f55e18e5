"""Compiled control laws of the classical controllers (docs/model.md "Control").

One dispatcher, :func:`law_kernel`, evaluates any of them from a kind code, a
parameter vector and a state vector, so that a compiled closed loop can run every
built-in classical controller without Python in the loop; :func:`classical_law` is its
part for the classical kinds (:data:`CLASSICAL_KINDS`: PID, PD plus gravity, computed
torque with or without the observer, Lyapunov PD). Layouts:

``cp`` (parameters, built by :func:`law_parameters`): the gains ``kp``, ``ki``, ``kd``
(3 each), the derivative filter's ``alpha``, ``u_max``, ``ts``, ``feedforward`` and
``lead``, at the offsets ``CP_*``; ``cs`` (state): the integral (3), the filtered
error rate (3) and a started flag, at the offsets ``CS_*``.

The references come as windows ``(rows, 3)``: row 0 at the current sample, row j
j samples ahead. The error is ``e = q_ref[0] - theta`` and its rate
``edot = qd_ref[0] - thetadot``, with the measured ``theta`` and ``thetadot``.

Feed-forward terms (computed torque's qdd_d and friction, Lyapunov PD's u_d) are
evaluated ``lead`` samples ahead, interpolated in the window: a command computed
now reaches the drive after the compute delay and is then held for a sample, so
with a one-sample delay its effect is centred 1.5 samples later. The model's
friction enters the feed-forward at the reference speed (docs/model.md's complete model;
at the measured speed its Coulomb term would chatter on the encoder noise).

Commands are not clipped here (the drive limits them and reports it); the
controller knows the drive's limit ``u_max`` only for its anti-windup: integrators
stop while the command exceeds it in the direction the error pushes (conditional
integration).

Two kinds extend the classical layouts: :data:`KIND_CT_DOB`, computed torque with the
disturbance observer of :mod:`.dob` (its parameters after ``CP_SIZE`` in ``cp``, its
state after ``CS_SIZE`` in ``cs``; the estimate is subtracted from the command), and
:data:`KIND_ADAPTIVE`, the Slotine-Li law of :mod:`.adaptive` (its own layouts, the
estimates in ``cs``).

The kernel allocates nothing and evaluates the model at most once per call (the
scalar core :func:`~deltarobot.dynamics.model_terms_inlined`): it runs every control step of
a compiled closed loop.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..actuators import friction_joint
from ..dynamics import ST_OK, model_terms_inlined
from .adaptive import KIND_ADAPTIVE, adaptive_kernel
from .dob import DP_DELAY, dob_record, dob_update
from .ilc_kernels import ilc_inner, ilc_step
from .window import ahead as _ahead

__all__ = ["CLASSICAL_KINDS", "KIND_ADAPTIVE", "KIND_CT", "KIND_CT_DOB", "KIND_ILC",
           "KIND_LYAPUNOV", "KIND_PDG", "KIND_PID", "classical_law", "law_kernel",
           "law_parameters"]

KIND_PID = 0  #: independent-joint PID (3.16), optional gravity feed-forward
KIND_PDG = 1  #: PD plus gravity (3.19)
KIND_CT = 2  #: computed torque with a PD or PID outer loop (3.13-3.18)
KIND_LYAPUNOV = 3  #: Lyapunov PD with feed-forward u_d (3.22, 3.27)
#: computed torque with a disturbance observer (:mod:`.dob`): ``cp`` continues with the
#: observer's parameters at ``CP_SIZE``, ``cs`` with its state at ``CS_SIZE``
KIND_CT_DOB = 4
KIND_ILC = 6  #: an inner law plus the learned feed-forward of control/ilc.py
#: The kinds :func:`classical_law` evaluates (the others: :func:`law_kernel`)
CLASSICAL_KINDS = (KIND_PID, KIND_PDG, KIND_CT, KIND_LYAPUNOV, KIND_CT_DOB)

#: Offsets in the parameter vector ``cp``: the gains (3 each), then scalars.
CP_KP, CP_KI, CP_KD = 0, 3, 6
CP_ALPHA = 9  #: the derivative filter's 1 - exp(-ts / tf) (1: no filter)
CP_UMAX = 10  #: the drive's torque limit (N m), for the anti-windup
CP_TS = 11  #: sample period (s)
CP_FEEDFORWARD = 12  #: 1.0: PID with gravity feed-forward
CP_LEAD = 13  #: samples ahead at which the feed-forward is evaluated
CP_SIZE = 14
#: Offsets in the state vector ``cs``: the integral (3), the filtered error rate (3)
#: and whether the filter has started.
CS_INTEGRAL, CS_RATE, CS_STARTED = 0, 3, 6
CS_SIZE = 7


def law_parameters(kp: np.ndarray, ki: np.ndarray, kd: np.ndarray, alpha: float,
                   u_max: float, ts: float, feedforward: bool, lead: float) -> np.ndarray:
    """The parameter vector ``cp`` (CP_SIZE,) of :func:`law_kernel` (CP_* layout)."""
    cp = np.zeros(CP_SIZE)
    cp[CP_KP:CP_KP + 3] = kp
    cp[CP_KI:CP_KI + 3] = ki
    cp[CP_KD:CP_KD + 3] = kd
    cp[CP_ALPHA] = alpha
    cp[CP_UMAX] = u_max
    cp[CP_TS] = ts
    cp[CP_FEEDFORWARD] = float(feedforward)
    cp[CP_LEAD] = lead
    return cp


@njit(cache=True, error_model="numpy")
def law_kernel(kind, rprm, cp, cs, theta, thetadot, qw, qdw, qddw, out):
    """Command (3,) into `out` for controller `kind` from the reference windows
    qw, qdw, qddw (rows, 3); returns 0, or a dynamics status code (ST_*) if the
    model cannot be evaluated (then `out` is not a command)."""
    if kind == KIND_ILC:  # the inner law on its part of cp and cs, then the learning
        icp, ics = ilc_inner(cp, cs)
        st = _inner_law(int(cp[0]), rprm, icp, ics, theta, thetadot, qw, qdw, qddw, out)
        if st == 0:
            st = ilc_step(rprm, cp, cs, theta, qw, out)
        return st
    return _inner_law(kind, rprm, cp, cs, theta, thetadot, qw, qdw, qddw, out)


@njit(cache=True, error_model="numpy")
def _inner_law(kind, rprm, cp, cs, theta, thetadot, qw, qdw, qddw, out):
    """:func:`law_kernel` for every kind but KIND_ILC."""
    if kind == KIND_ADAPTIVE:
        return adaptive_kernel(rprm, cp, cs, theta, thetadot, qw, qdw, qddw, out)
    return classical_law(kind, rprm, cp, cs, theta, thetadot, qw, qdw, qddw, out)


@njit(cache=True, error_model="numpy")
def classical_law(kind, rprm, cp, cs, theta, thetadot, qw, qdw, qddw, out):
    """:func:`law_kernel` for the classical kinds (:data:`CLASSICAL_KINDS`), on its own:
    a caller that runs only these compiles neither the adaptive nor the learning law."""
    alpha = cp[CP_ALPHA]
    umax = cp[CP_UMAX]
    ts = cp[CP_TS]
    ff = cp[CP_FEEDFORWARD]
    lead = cp[CP_LEAD]
    first = cs[CS_STARTED] == 0.0 or alpha >= 1.0
    for i in range(3):
        r = qdw[0, i] - thetadot[i]
        ri = CS_RATE + i
        cs[ri] = r if first else cs[ri] + alpha * (r - cs[ri])
    cs[CS_STARTED] = 1.0
    e = (qw[0, 0] - theta[0], qw[0, 1] - theta[1], qw[0, 2] - theta[2])
    # PD plus integral: a torque (PID, PD+G, Lyapunov) or an acceleration (CT)
    f0 = cp[CP_KP] * e[0] + cp[CP_KD] * cs[CS_RATE] + cs[CS_INTEGRAL]
    f1 = cp[CP_KP + 1] * e[1] + cp[CP_KD + 1] * cs[CS_RATE + 1] + cs[CS_INTEGRAL + 1]
    f2 = cp[CP_KP + 2] * e[2] + cp[CP_KD + 2] * cs[CS_RATE + 2] + cs[CS_INTEGRAL + 2]
    if kind == KIND_PID and ff == 0.0:
        u0, u1, u2 = f0, f1, f2
    else:
        if kind == KIND_LYAPUNOV:  # the model on the reference (u_d)
            q0, q1, q2 = _ahead(qw, lead)
            w0, w1, w2 = _ahead(qdw, lead)
        else:
            q0, q1, q2 = theta[0], theta[1], theta[2]
            w0, w1, w2 = thetadot[0], thetadot[1], thetadot[2]
        ct = kind == KIND_CT or kind == KIND_CT_DOB
        want_h = ct or kind == KIND_LYAPUNOV
        terms = model_terms_inlined(rprm, q0, q1, q2, w0, w1, w2, want_h)
        if terms.status != ST_OK:
            return terms.status
        g = terms.gravity
        h = terms.bias
        if not want_h:  # PID with gravity feed-forward, PD plus gravity (3.19)
            u0, u1, u2 = g[0] + f0, g[1] + f1, g[2] + f2
        else:
            m00, m11, m22, m01, m02, m12 = terms.mass
            vd0, vd1, vd2 = _ahead(qdw, lead)
            v0, v1, v2 = _ahead(qddw, lead)
            if ct:
                # tau = M(theta) (qdd_d + u) + h + G + tau_f(qd_d), u in 1/s^2
                v0 += f0
                v1 += f1
                v2 += f2
                x0 = x1 = x2 = 0.0
            else:
                # u_d = M(q_d) qdd_d + V(q_d, qd_d) qd_d + G(q_d) + tau_f(qd_d), plus PD
                x0, x1, x2 = f0, f1, f2
            fr0 = friction_joint(rprm, vd0)
            fr1 = friction_joint(rprm, vd1)
            fr2 = friction_joint(rprm, vd2)
            u0 = m00 * v0 + m01 * v1 + m02 * v2 + h[0] + g[0] + fr0 + x0
            u1 = m01 * v0 + m11 * v1 + m12 * v2 + h[1] + g[1] + fr1 + x1
            u2 = m02 * v0 + m12 * v1 + m22 * v2 + h[2] + g[2] + fr2 + x2
            if kind == KIND_CT_DOB:
                # subtract the observer's estimate (`out` is its buffer until written),
                # then record the command; n is the model torque apart from M qdd
                dp = cp[CP_SIZE:]
                ds = cs[CS_SIZE:]
                dob_update(dp, ds, thetadot, out)
                u0 -= out[0]
                u1 -= out[1]
                u2 -= out[2]
                out[0], out[1], out[2] = u0, u1, u2
                # the command acting over this sample was computed `delay` samples ago
                # with its friction `lead` ahead: n takes the friction at that speed
                vn0, vn1, vn2 = _ahead(qdw, max(lead - dp[DP_DELAY], 0.0))
                dob_record(dp, ds, terms.mass, h[0] + g[0] + friction_joint(rprm, vn0),
                           h[1] + g[1] + friction_joint(rprm, vn1),
                           h[2] + g[2] + friction_joint(rprm, vn2), thetadot, out)
    u = (u0, u1, u2)
    for i in range(3):
        out[i] = u[i]
        # integrate unless saturated in the direction the error pushes
        if not (abs(u[i]) >= umax and u[i] * e[i] > 0.0):
            cs[CS_INTEGRAL + i] += cp[CP_KI + i] * e[i] * ts
    return 0
