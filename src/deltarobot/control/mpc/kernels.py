"""The MPC's compiled step, up to the QP: named steps on the buffers of :mod:`.layout`.

:func:`prepare` runs, in order: the input check, the inner loop's terms
(:func:`inner_loop_terms`), the estimator update (:func:`update_estimator`), the
start state predicted through the commands in flight (:func:`predict_start_state`),
the reference input (:func:`reference_input`), the parameter vector
(:func:`parameter_vector`), the unconstrained optimum (:func:`unconstrained_optimum`),
the torque offsets (:func:`torque_offsets`) and the constraint check
(:func:`.working_set.bound_rows`); then either the command (the optimum is feasible)
or the working rows staged for DAQP. Every kernel takes ``(index, reals, ints)``, the
buffers of one controller.
"""

from __future__ import annotations

import math

from numba import njit

from ...actuators import friction_joint
from ...dynamics import ST_NOT_PD, model_terms_into
from ...linalg3 import solve_spd3_into
from ..dob import dob_update
from . import layout as F
from .layout import ND, NU, NX, get, mat, put, real, vec
from .working_set import (
    FM,
    R_DONE,
    R_QP,
    accept_unconstrained,
    bound_rows,
    linear_step,
    stage_working_rows,
)

#: Return codes of :func:`prepare` besides R_DONE, R_QP and the negated ST_* codes of
#: the dynamics kernel.
R_BAD_MEAS = 100  #: non-finite theta or thetadot
R_BAD_REF = 101  #: non-finite reference


@njit(cache=True, error_model="numpy", fastmath=FM)
def prepare(prm, index, reals, ints, theta, thetadot, qref, qdref, qddref, sense, out):
    """Everything of a step up to the QP.

    Returns R_DONE (the unconstrained optimum is feasible: the command in `out`),
    R_QP (the working rows staged for DAQP: LDP rows, bounds and the warm-start
    flags in `sense`; the LDP bounds of every row kept for OSQP and the checks),
    R_BAD_* or -ST_* of the dynamics kernel.
    """
    N = get(ints, index, F.HORIZON)
    D = get(ints, index, F.DELAY)
    st = check_inputs(theta, thetadot, qref, qdref, qddref, N + D + 1)
    if st != R_DONE:
        return st
    if get(ints, index, F.LINEARIZED) == 0:
        st = inner_loop_terms(prm, index, reals, ints, theta, thetadot, qdref[D])
        if st != 0:
            return -st
        if get(ints, index, F.DOB) != 0:
            observe_disturbance(index, reals, thetadot)
    update_estimator(index, reals, ints, theta, thetadot)
    if not predict_start_state(prm, index, reals, ints, qdref[D], qddref[D]):
        return -ST_NOT_PD
    # the reference from the sample the command takes effect
    qref = qref[D:]
    qdref = qdref[D:]
    reference_input(index, reals, ints, qref, qdref)
    parameter_vector(index, reals, ints, qref, qdref)
    unconstrained_optimum(index, reals, ints)
    torque_offsets(index, reals, ints)
    if bound_rows(index, reals, ints):
        accept_unconstrained(index, reals, ints, out)
        return R_DONE
    stage_working_rows(index, reals, ints, sense)
    return R_QP


@njit(cache=True, error_model="numpy", fastmath=FM)
def check_inputs(theta, thetadot, qref, qdref, qddref, rows):
    """R_DONE, or R_BAD_MEAS / R_BAD_REF for a non-finite measurement / reference."""
    for i in range(3):
        if not (math.isfinite(theta[i]) and math.isfinite(thetadot[i])):
            return R_BAD_MEAS
    for k in range(rows):
        for i in range(3):
            if not (math.isfinite(qref[k, i]) and math.isfinite(qdref[k, i])
                    and math.isfinite(qddref[k, i])):
                return R_BAD_REF
    return R_DONE


@njit(cache=True, error_model="numpy", fastmath=FM)
def inner_loop_terms(prm, index, reals, ints, theta, thetadot, qd_act):
    """Feedback-linearized model: the inner loop's M (F.TORQUE_GAIN) and n = h + G
    (+ the friction at the reference speed qd_act (3,), F.TORQUE_BIAS) at the measured
    state. Returns the dynamics kernel's status."""
    T = mat(reals, index, F.TORQUE_GAIN)
    nT = vec(reals, index, F.TORQUE_BIAS)
    h = vec(reals, index, F.CORIOLIS)
    g = vec(reals, index, F.GRAVITY)
    st = model_terms_into(prm, theta, thetadot, True, T, h, g, mat(reals, index, F.DYN_WS))
    if st != 0:
        return st
    fric = get(ints, index, F.FRICTION_FF) != 0
    for i in range(3):
        nT[i] = h[i] + g[i]
        if fric:
            nT[i] += friction_joint(prm, qd_act[i])
    return 0


@njit(cache=True, error_model="numpy", fastmath=FM)
def observe_disturbance(index, reals, thetadot):
    """The disturbance observer's estimate d_hat (F.DOB_EST) of the torque the model
    misses, taken out of the inner loop's n (F.TORQUE_BIAS: tau = M v + n - d_hat);
    M, n and the speed kept for the observer's update once the command is known
    (:func:`.working_set.accept`)."""
    T = mat(reals, index, F.TORQUE_GAIN)
    nT = vec(reals, index, F.TORQUE_BIAS)
    dm = mat(reals, index, F.DOB_MASS)
    dn = vec(reals, index, F.DOB_BIAS)
    dw = vec(reals, index, F.DOB_SPEED)
    dh = vec(reals, index, F.DOB_EST)
    for i in range(3):
        for j in range(3):
            dm[i, j] = T[i, j]
        dn[i] = nT[i]
        dw[i] = thetadot[i]
    dob_update(vec(reals, index, F.DOB_PARAMS), vec(reals, index, F.DOB_STATE), dw, dh)
    for i in range(3):
        nT[i] -= dh[i]


@njit(cache=True, error_model="numpy", fastmath=FM)
def update_estimator(index, reals, ints, theta, thetadot):
    """The steady-state Kalman filter (filter form) on the measurement; the first
    step (or without offset-free estimation) takes the measurement as the state and
    d = 0."""
    s = vec(reals, index, F.ESTIMATE)
    sp = vec(reals, index, F.PREDICTED)
    y = vec(reals, index, F.MEASURED)
    thop = vec(reals, index, F.THETA_OP)
    for i in range(3):
        y[i] = theta[i] - thop[i]
        y[3 + i] = thetadot[i]
    if get(ints, index, F.OFFSET_FREE) != 0 and get(ints, index, F.FIRST_STEP) == 0:
        L = mat(reals, index, F.KALMAN_GAIN)
        for r in range(NX + ND):
            acc = sp[r]
            for c in range(NX):
                acc += L[r, c] * (y[c] - sp[c])
            s[r] = acc
    else:
        for r in range(NX):
            s[r] = y[r]
        for r in range(ND):
            s[NX + r] = 0.0
    put(ints, index, F.FIRST_STEP, 0)


@njit(cache=True, error_model="numpy", fastmath=FM)
def predict_start_state(prm, index, reals, ints, qd_act, qdd_act):
    """x0 (F.START_STATE): the state when the new command takes effect, D samples
    ahead, predicted with the commands in flight (oldest first; the first one acts
    now and gives the estimator's prediction for the next sample). The
    feedback-linearized model's M and n are then re-evaluated where the new command
    will act (:func:`terms_ahead`). False if M is not positive definite."""
    s = vec(reals, index, F.ESTIMATE)
    x0 = vec(reals, index, F.START_STATE)
    for r in range(NX):
        x0[r] = s[r]
    D = get(ints, index, F.DELAY)
    if D == 0:
        return True
    lin = get(ints, index, F.LINEARIZED) != 0
    A = mat(reals, index, F.MODEL_A)
    B = mat(reals, index, F.MODEL_B)
    T = mat(reals, index, F.TORQUE_GAIN)
    nT = vec(reals, index, F.TORQUE_BIAS)
    sp = vec(reals, index, F.PREDICTED)
    dh = s[NX:NX + ND]
    fifo = mat(reals, index, F.IN_FLIGHT)
    w = vec(reals, index, F.INPUT)
    xt = vec(reals, index, F.NEXT_STATE)
    for j in range(D):
        # total input w = T^-1 (tau - nT) + d_hat (T = M, or I for the linearized)
        for i in range(3):
            w[i] = fifo[j, i] - nT[i]
        if not lin:
            if not solve_spd3_into(T, w, w):
                return False
        for i in range(3):
            w[i] += dh[i]
        linear_step(A, B, x0, w, xt)
        for r in range(NX):
            x0[r] = xt[r]
        if j == 0:  # the estimator's prediction for the next sample
            for r in range(NX):
                sp[r] = x0[r]
            for r in range(ND):
                sp[NX + r] = dh[r]
    if not lin:
        terms_ahead(prm, index, reals, ints, qd_act, qdd_act)
    return True


@njit(cache=True, error_model="numpy", fastmath=FM)
def terms_ahead(prm, index, reals, ints, qd_act, qdd_act):
    """The inner loop's M and n at the predicted start state half a sample into the
    new command's hold (the reference acceleration qdd_act as the guess over that
    half sample); kept at the measured state if they do not evaluate there."""
    x0 = vec(reals, index, F.START_STATE)
    y = vec(reals, index, F.MEASURED)
    h = vec(reals, index, F.CORIOLIS)
    g = vec(reals, index, F.GRAVITY)
    T = mat(reals, index, F.TORQUE_GAIN)
    nT = vec(reals, index, F.TORQUE_BIAS)
    mt = mat(reals, index, F.MASS_AHEAD)
    hts = 0.5 * real(reals, index, F.SAMPLE_TIME)
    for i in range(3):
        y[i] = x0[i] + hts * x0[3 + i]
        y[3 + i] = x0[3 + i] + hts * qdd_act[i]
    if model_terms_into(prm, y[:3], y[3:], True, mt, h, g, mat(reals, index, F.DYN_WS)) == 0:
        fric = get(ints, index, F.FRICTION_FF) != 0
        dob = get(ints, index, F.DOB) != 0
        dh = vec(reals, index, F.DOB_EST)
        for i in range(3):
            for j in range(3):
                T[i, j] = mt[i, j]
            nT[i] = h[i] + g[i]
            if fric:
                nT[i] += friction_joint(prm, qd_act[i])
            if dob:
                nT[i] -= dh[i]


@njit(cache=True, error_model="numpy", fastmath=FM)
def reference_input(index, reals, ints, qref, qdref):
    """u_ref,k held over [k, k+1) (F.UREF): the mean reference acceleration
    (qd_{k+1} - qd_k) / ts, which a held input must equal to reach the next sample's
    speed (qdd_k itself lags by half a sample); for the linearized model the input of
    the continuous model at the interval's mid-point. `qref`, `qdref` start at the
    sample the command takes effect."""
    N = get(ints, index, F.HORIZON)
    uref = mat(reals, index, F.UREF)
    inv_ts = 1.0 / real(reals, index, F.SAMPLE_TIME)
    if get(ints, index, F.LINEARIZED) != 0:
        thop = vec(reals, index, F.THETA_OP)
        y = vec(reals, index, F.MEASURED)  # scratch: the measurement is consumed
        mop = mat(reals, index, F.M_OP)
        a21 = mat(reals, index, F.A21)
        a22 = mat(reals, index, F.A22)
        for k in range(N):
            for i in range(3):
                acc = (qdref[k + 1, i] - qdref[k, i]) * inv_ts
                for j in range(3):
                    acc -= (a21[i, j] * (0.5 * (qref[k, j] + qref[k + 1, j]) - thop[j])
                            + a22[i, j] * 0.5 * (qdref[k, j] + qdref[k + 1, j]))
                y[i] = acc
            for i in range(3):
                uref[k, i] = mop[i, 0] * y[0] + mop[i, 1] * y[1] + mop[i, 2] * y[2]
    else:
        for k in range(N):
            for i in range(3):
                uref[k, i] = (qdref[k + 1, i] - qdref[k, i]) * inv_ts


@njit(cache=True, error_model="numpy", fastmath=FM)
def parameter_vector(index, reals, ints, qref, qdref):
    """p = (e0, c_1..c_N, mu_prev) (F.PARAMS): the start error, the reference's own
    inconsistency with the model c_k = rho_k - r_k (rho: the reference propagated by
    the model with u_ref, in F.PREDICTION as scratch) and the previous deviation."""
    N = get(ints, index, F.HORIZON)
    npar = get(ints, index, F.N_PARAMS)
    A = mat(reals, index, F.MODEL_A)
    B = mat(reals, index, F.MODEL_B)
    thop = vec(reals, index, F.THETA_OP)
    x0 = vec(reals, index, F.START_STATE)
    uref = mat(reals, index, F.UREF)
    p = vec(reals, index, F.PARAMS)
    for i in range(3):
        p[i] = x0[i] - (qref[0, i] - thop[i])
        p[3 + i] = x0[3 + i] - qdref[0, i]
    X = mat(reals, index, F.PREDICTION)
    for i in range(3):
        X[0, i] = qref[0, i] - thop[i]
        X[0, 3 + i] = qdref[0, i]
    for k in range(N):
        # linear_step written out: the 2-D indexing vectorizes, the row views of a call
        # cost about 0.4 us per step (measured, N = 20)
        for r in range(NX):
            acc = 0.0
            for c in range(NX):
                acc += A[r, c] * X[k, c]
            for c in range(NU):
                acc += B[r, c] * uref[k, c]
            X[k + 1, r] = acc
        o = NX + NX * k
        for i in range(3):
            p[o + i] = X[k + 1, i] - (qref[k + 1, i] - thop[i])
            p[o + 3 + i] = X[k + 1, 3 + i] - qdref[k + 1, i]
    mup = vec(reals, index, F.MU_PREV)
    for i in range(NU):
        p[npar - NU + i] = mup[i]


@njit(cache=True, error_model="numpy", fastmath=FM)
def unconstrained_optimum(index, reals, ints):
    """mu_unc = K p (F.MU_UNC), K stored transposed: an axpy over its rows."""
    KT = mat(reals, index, F.OPTIMUM_GAIN_T)
    p = vec(reals, index, F.PARAMS)
    muu = vec(reals, index, F.MU_UNC)
    n = muu.size
    for i in range(n):
        muu[i] = 0.0
    # (2-D indexing with non-negative loop indices: the inner loops vectorize)
    for j in range(p.size):
        pj = p[j]
        if pj != 0.0:
            for i in range(n):
                muu[i] += KT[j, i] * pj


@njit(cache=True, error_model="numpy", fastmath=FM)
def torque_offsets(index, reals, ints):
    """t_k of tau_k = T mu_k + t_k (F.TORQUE_OFFSET): t_k = n + T (u_ref,k - d_hat)."""
    N = get(ints, index, F.HORIZON)
    T = mat(reals, index, F.TORQUE_GAIN)
    nT = vec(reals, index, F.TORQUE_BIAS)
    uref = mat(reals, index, F.UREF)
    dh = vec(reals, index, F.ESTIMATE)[NX:NX + ND]
    tk = mat(reals, index, F.TORQUE_OFFSET)
    for k in range(N):
        for i in range(3):
            tk[k, i] = nT[i] + (T[i, 0] * (uref[k, 0] - dh[0]) + T[i, 1] * (uref[k, 1] - dh[1])
                                + T[i, 2] * (uref[k, 2] - dh[2]))
