"""MPC (control/mpc/, control/qp.py): the defining properties, each against an
independent reference.

References used: the discrete LQR from scipy's Riccati solver on a model built here
(closed-form ZOH double integrator; the linearization of deltarobot.linearize
discretized here with scipy.linalg.expm); a sparse QP formulated here from the cost
as documented and solved by OSQP with polishing; KKT optimality
conditions; the closed-form steady-state offset of the LQR under a constant torque;
the closed-form cubic of the thesis (Eq. 4.1-4.5); the dynamics functions of
deltarobot.dynamics for tau = M v + n.
"""

from __future__ import annotations

import math

import numpy as np
import osqp
import pytest
import scipy.linalg as sla
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

import deltarobot as dr
from deltarobot import dynamics, linearize
from deltarobot.actuators import friction_torque
from deltarobot.control.mpc import MPC
from deltarobot.plants.model import ModelPlant

TS = 1e-3
WN = 100.0  # explicit weights below: q = (1, 2/wn^2), r = 1/wn^4
Q2 = (1.0, 2.0 / WN**2)
R1 = 1.0 / WN**4


@pytest.fixture(scope="module")
def robot():
    return dr.load_robot("rl5-1450")


@pytest.fixture(scope="module")
def tight(robot):
    """The industrial robot with a 150 N m torque limit, so that a step saturates."""
    return robot.replace(limits={"torque_max": 150.0})


@pytest.fixture(scope="module")
def loose(robot):
    """The industrial robot with a torque limit no test state reaches."""
    return robot.replace(limits={"torque_max": 1e6})


@pytest.fixture(scope="module")
def smooth(robot):
    """The industrial robot without Coulomb friction: its tanh smoothing acts like a
    5000 N m s/rad damper near rest, which would only slow the final settling."""
    return robot.replace(friction={"coulomb": 0.0})


@pytest.fixture(scope="module")
def theta0(robot):
    return dr.kinematics.inverse(robot, dr.workspace.usable_cylinder(robot).centre)


def _zoh_double_integrator(ts):
    """Closed form: theta+ = theta + ts w + ts^2/2 a, w+ = w + ts a (per joint)."""
    eye = np.eye(3)
    A = np.block([[eye, ts * eye], [np.zeros((3, 3)), eye]])
    B = np.vstack([ts * ts / 2 * eye, ts * eye])
    return A, B


def _expm_zoh(Ac, Bc, ts):
    n, m = Bc.shape
    e = sla.expm(np.block([[Ac, Bc], [np.zeros((m, n + m))]]) * ts)
    return e[:n, :n], e[:n, n:]


def _dlqr(A, B, Q, R):
    P = sla.solve_discrete_are(A, B, Q, R)
    return np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A), P


def _accel(robot, theta, thetadot, tau, qd_ref0=None, friction=False):
    """v with tau = M v + n, n = h + G (+ friction at the reference speed)."""
    n = dynamics.bias(robot, theta, thetadot) + dynamics.gravity(robot, theta)
    if friction:
        n = n + friction_torque(robot, qd_ref0)
    return np.linalg.solve(dynamics.mass_matrix(robot, theta), tau - n)


def _rel(a, b):
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


def _const_window(q, N):
    return np.tile(q, (N + 1, 1)), np.zeros((N + 1, 3)), np.zeros((N + 1, 3))


# -- unconstrained MPC == discrete LQR ---------------------------------------------------


@pytest.mark.parametrize("horizon", [1, 5, 20])
def test_unconstrained_feedback_linearized_equals_dlqr(loose, theta0, horizon):
    """Reference: the LQR gain of the closed-form ZOH double integrator (scipy DARE)."""
    A, B = _zoh_double_integrator(TS)
    K, _ = _dlqr(A, B, np.diag([Q2[0]] * 3 + [Q2[1]] * 3), R1 * np.eye(3))
    ctrl = MPC(loose, horizon=horizon, q=Q2, r=R1, offset_free=False, delay=0)
    rng = np.random.default_rng(5)
    for _ in range(10):
        th = theta0 + rng.uniform(-0.05, 0.05, 3)
        td = rng.uniform(-0.5, 0.5, 3)
        ref = theta0 + rng.uniform(-0.05, 0.05, 3)
        ctrl.reset()
        tau = ctrl.compute(th, td, *_const_window(ref, horizon))
        assert not ctrl.last["qp"]
        v = _accel(loose, th, td, tau)
        assert _rel(v, -K @ np.concatenate([th - ref, td])) < 1e-8


_FL_K = None


@settings(max_examples=60)
@given(st.lists(st.floats(-1.0, 1.0), min_size=9, max_size=9))
def test_unconstrained_equals_dlqr_anywhere(loose, theta0, u):
    """Property form over the workspace: random state and set point, same reference
    (the closed-form ZOH double integrator's DLQR)."""
    global _FL_K
    if _FL_K is None:
        A, B = _zoh_double_integrator(TS)
        _FL_K = (_dlqr(A, B, np.diag([Q2[0]] * 3 + [Q2[1]] * 3), R1 * np.eye(3))[0],
                 MPC(loose, horizon=20, q=Q2, r=R1, offset_free=False, delay=0))
    K, ctrl = _FL_K
    u = np.asarray(u)
    th = theta0 + 0.3 * u[:3]
    td = 2.0 * u[3:6]
    ref = th + 0.02 * u[6:]
    ctrl.reset()
    tau = ctrl.compute(th, td, *_const_window(ref, 20))
    v = _accel(loose, th, td, tau)
    expect = -K @ np.concatenate([th - ref, td])
    # norm-wise relative, with a 1 rad/s^2 floor for the states at the set point
    assert np.linalg.norm(v - expect) <= 1e-8 * max(np.linalg.norm(expect), 1.0)


def test_unconstrained_with_rate_weight_equals_augmented_dlqr(loose, theta0):
    """Reference: the LQR of the model augmented with the previous input (built here):
    stage e'Qe + u'Ru + (u - u_prev)'D(u - u_prev) as a cross-term LQR."""
    A, B = _zoh_double_integrator(TS)
    Q = np.diag([Q2[0]] * 3 + [Q2[1]] * 3)
    R = R1 * np.eye(3)
    D = 3 * R1 * np.eye(3)
    Aa = sla.block_diag(A, np.zeros((3, 3)))
    Ba = np.vstack([B, np.eye(3)])
    Qa = sla.block_diag(Q, D)
    Sa = np.vstack([np.zeros((6, 3)), -D])
    Pa = sla.solve_discrete_are(Aa, Ba, Qa, R + D, s=Sa)
    Ka = np.linalg.solve(R + D + Ba.T @ Pa @ Ba, Ba.T @ Pa @ Aa + Sa.T)
    N = 15
    ctrl = MPC(loose, horizon=N, q=Q2, r=R1, du_weight=3 * R1, offset_free=False, delay=0)
    rng = np.random.default_rng(7)
    ref = theta0 + 0.02
    u_prev = np.zeros(3)  # after reset
    for _ in range(6):
        th = theta0 + rng.uniform(-0.05, 0.05, 3)
        td = rng.uniform(-0.5, 0.5, 3)
        tau = ctrl.compute(th, td, *_const_window(ref, N))
        assert not ctrl.last["qp"]
        v = _accel(loose, th, td, tau)
        expect = -Ka @ np.concatenate([th - ref, td, u_prev])
        assert _rel(v, expect) < 1e-8
        u_prev = v


def test_unconstrained_linearized_equals_dlqr(loose, theta0):
    """Reference: the DLQR of linearize.linearize at theta*, discretized here (expm),
    torque weight M*^-1 diag(r) M*^-1; tau = tau* + u_ref - K (x - x_ref)."""
    op = theta0 + np.array([0.02, -0.01, 0.03])
    Ac, Bc = linearize.linearize(loose, op, input="torque", friction="viscous")
    A, B = _expm_zoh(Ac, Bc, TS)
    Minv = np.linalg.inv(dynamics.mass_matrix(loose, op))
    K, _ = _dlqr(A, B, np.diag([Q2[0]] * 3 + [Q2[1]] * 3), Minv @ (R1 * np.eye(3)) @ Minv)
    tau_op = dynamics.gravity(loose, op)
    N = 20
    ctrl = MPC(loose, model="linearized", horizon=N, q=Q2, r=R1, offset_free=False,
               operating_point=op, delay=0)
    rng = np.random.default_rng(11)
    for _ in range(8):
        th = op + rng.uniform(-0.05, 0.05, 3)
        td = rng.uniform(-0.5, 0.5, 3)
        ref = op + rng.uniform(-0.05, 0.05, 3)
        ctrl.reset()
        tau = ctrl.compute(th, td, *_const_window(ref, N))
        assert not ctrl.last["qp"]
        # plus the input that holds the linear model at the reference (at rest):
        # 0 = A21 (ref - theta*) + M*^-1 u_ref
        u_ref = -np.linalg.solve(Minv, Ac[3:, :3] @ (ref - op))
        u = u_ref - K @ np.concatenate([th - ref, td])
        assert _rel(tau - tau_op, u) < 1e-8


# -- constrained MPC: bounds and a second solver -------------------------------------------


def _reference_qp(A, B, Q, R, P, N, x0, r, uref, T, t, umax):
    """The MPC's QP formulated here, sparse, in the errors e_k = x_k - r_k:
    variables (mu_0..mu_{N-1}, e_1..e_N),
    min sum_{k=1}^{N-1} e_k'Q e_k + e_N'P e_N + sum_k mu_k'R mu_k
    s.t. x_{k+1} = A x_k + B (mu_k + uref_k), i.e.
    e_{k+1} = A e_k + B mu_k + (A r_k + B uref_k - r_{k+1}), and |T mu_k + t_k| <= umax.
    Solved by OSQP with polishing (the KKT system of the active set it found).
    Returns mu (N, 3)."""
    nx, nu = 6, 3
    nv = nu * N + nx * N

    def es(k):  # e_k, k = 1..N
        return nu * N + nx * (k - 1)

    Pm = np.zeros((nv, nv))
    for k in range(1, N + 1):
        Pm[es(k):es(k) + nx, es(k):es(k) + nx] = 2 * (Q if k < N else P)
    for k in range(N):
        Pm[nu * k:nu * k + nu, nu * k:nu * k + nu] = 2 * R
    Aeq = np.zeros((nx * N, nv))
    beq = np.zeros(nx * N)
    for k in range(N):
        rows = slice(nx * k, nx * k + nx)
        Aeq[rows, es(k + 1):es(k + 1) + nx] = np.eye(nx)
        Aeq[rows, nu * k:nu * k + nu] = -B
        beq[rows] = A @ r[k] + B @ uref[k] - r[k + 1]
        if k == 0:
            beq[rows] += A @ (x0 - r[0])
        else:
            Aeq[rows, es(k):es(k) + nx] = -A
    Ain = np.zeros((nu * N, nv))
    for k in range(N):
        Ain[nu * k:nu * k + nu, nu * k:nu * k + nu] = T
    lo = np.concatenate([beq, (-umax - t).ravel()])
    hi = np.concatenate([beq, (umax - t).ravel()])
    # scaling for OSQP's sake (the minimizer is unchanged): errors of unit cost
    # (e = S y), dynamics rows divided by the same, the cost by max(R)
    s = 1 / np.sqrt(np.diag(P))
    S = np.diag(np.concatenate([np.ones(nu * N), np.tile(s, N)]))
    Eq = np.diag(np.concatenate([np.tile(1 / s, N), np.ones(nu * N)]))
    c = 1.0 / np.max(np.diag(R))
    prob = osqp.OSQP()
    prob.setup(sp.csc_matrix(c * S @ Pm @ S), np.zeros(nv),
               sp.csc_matrix(Eq @ np.vstack([Aeq, Ain]) @ S), Eq @ lo, Eq @ hi,
               eps_abs=1e-10, eps_rel=1e-10, polishing=True, polish_refine_iter=10,
               max_iter=200_000, verbose=False)
    res = prob.solve(raise_error=False)
    assert res.info.status_val == 1 and res.info.status_polish == 1
    return (S @ res.x)[:nu * N].reshape(N, nu)


@pytest.mark.parametrize("solver", ["daqp", "ldp"])
def test_constrained_fl_respects_torque_box_and_matches_second_solver(robot, tight, theta0,
                                                                      solver):
    """A step that saturates (150 N m limit): every predicted torque tau_k = M v_k + n
    (M, n from deltarobot.dynamics) stays in the box, the command equals M v_0 + n, the
    solution satisfies the KKT conditions, and it equals a sparse QP built here and
    solved by OSQP (polished) to 1e-8; with DAQP and with the own LDP solver."""
    N = 20
    umax = tight.torque_max
    ctrl = MPC(tight, horizon=N, q=Q2, r=R1, offset_free=False, friction_feedforward=False,
               delay=0, solver=solver)
    A, B = _zoh_double_integrator(TS)
    Q = np.diag([Q2[0]] * 3 + [Q2[1]] * 3)
    R = R1 * np.eye(3)
    _, P = _dlqr(A, B, Q, R)
    plant = ModelPlant(tight)
    plant.reset(theta0)
    ctrl.reset(theta0)
    target = theta0 + np.array([0.15, -0.1, 0.05])
    win = _const_window(target, N)
    checked = 0
    qp_steps = 0
    for _ in range(150):
        th, td = plant.state()
        tau = ctrl.compute(th, td, *win)
        assert np.all(np.abs(tau) <= umax * (1 + 1e-12))
        M = dynamics.mass_matrix(tight, th)
        n = dynamics.bias(tight, th, td) + dynamics.gravity(tight, th)
        mu = ctrl.last_qp()["mu"].reshape(N, 3)
        v = mu  # u_ref = qdd_ref = 0 and no disturbance estimate: v_k = mu_k
        tau_pred = v @ M.T + n
        assert np.max(np.abs(tau_pred)) <= umax * (1 + 1e-9)
        assert np.allclose(tau_pred[0], tau, rtol=0, atol=1e-9 * umax)
        if ctrl.last["qp"]:
            qp_steps += 1
            qp = ctrl.last_qp()
            _check_kkt(qp)
            if qp_steps % 20 == 1:
                x0 = np.concatenate([th, td])
                r = np.tile(np.concatenate([target, np.zeros(3)]), (N + 1, 1))
                mu_ref = _reference_qp(A, B, Q, R, P, N, x0, r, np.zeros((N, 3)), M,
                                       np.tile(n, (N, 1)), umax)
                assert _rel(mu, mu_ref) < 1e-8
                checked += 1
        plant.step(tau, TS)
    assert qp_steps > 20 and checked >= 3  # the box was active: the test exercised it
    # and so was the re-solve of a working set that missed a row
    assert ctrl.stats["solves"] > ctrl.stats["qp_solves"]


def _check_kkt(qp):
    """KKT conditions of min 1/2 mu'H mu + f'mu, lo <= A mu <= hi at the solution:
    feasibility, stationarity with multipliers of the right sign on the active rows."""
    H, f, A, lo, hi, mu = qp["H"], qp["f"], qp["A"], qp["lo"], qp["hi"], qp["mu"]
    Am = A @ mu
    scale = np.maximum(1.0, np.maximum(np.abs(np.where(np.isfinite(lo), lo, 0)),
                                       np.abs(np.where(np.isfinite(hi), hi, 0))))
    assert np.all(Am <= hi + 1e-9 * scale) and np.all(Am >= lo - 1e-9 * scale)
    up = np.abs(Am - hi) <= 1e-9 * scale
    dn = np.abs(Am - lo) <= 1e-9 * scale
    act = np.flatnonzero(up | dn)
    grad = H @ mu + f
    # H mu + f + A_act' lam = 0, lam >= 0 on upper, <= 0 on lower rows
    lam, *_ = np.linalg.lstsq(A[act].T, -grad, rcond=None)
    assert np.linalg.norm(grad + A[act].T @ lam) <= 1e-8 * max(1.0, np.linalg.norm(f))
    sign = np.where(up[act], 1.0, -1.0)
    assert np.all(sign * lam >= -1e-8 * max(1.0, np.abs(lam).max(initial=0.0)))


def test_constrained_linearized_matches_second_solver(robot, tight, theta0):
    """Linearized model, torque box active: the command matches a sparse QP built here
    from linearize.linearize (expm ZOH) and solved by OSQP (polished) to 1e-8."""
    N = 12
    op = theta0
    ctrl = MPC(tight, model="linearized", horizon=N, q=Q2, r=R1, offset_free=False,
               operating_point=op, delay=0)
    Ac, Bc = linearize.linearize(tight, op, input="torque", friction="viscous")
    A, B = _expm_zoh(Ac, Bc, TS)
    Minv = np.linalg.inv(dynamics.mass_matrix(tight, op))
    Q = np.diag([Q2[0]] * 3 + [Q2[1]] * 3)
    R = Minv @ (R1 * np.eye(3)) @ Minv
    _, P = _dlqr(A, B, Q, R)
    tau_op = dynamics.gravity(tight, op)
    plant = ModelPlant(tight)
    plant.reset(op)
    ctrl.reset(op)
    target = op + np.array([0.1, -0.08, 0.05])
    win = _const_window(target, N)
    checked = 0
    for k in range(60):
        th, td = plant.state()
        tau = ctrl.compute(th, td, *win)
        assert np.all(np.abs(tau) <= tight.torque_max * (1 + 1e-12))
        if ctrl.last["qp"] and k % 6 == 0:
            x0 = np.concatenate([th - op, td])
            r = np.tile(np.concatenate([target - op, np.zeros(3)]), (N + 1, 1))
            # u_ref of a reference at rest: M* (0 - A21 (q_ref - theta*)) = the torque
            # that holds the linear model at q_ref
            uref = np.tile(dynamics.mass_matrix(tight, op) @ (-Ac[3:, :3] @ (target - op)),
                           (N, 1))
            mu_ref = _reference_qp(A, B, Q, R, P, N, x0, r, uref, np.eye(3),
                                   tau_op + uref, tight.torque_max)
            assert _rel(ctrl.last_qp()["mu"].reshape(N, 3), mu_ref) < 1e-8
            checked += 1
        plant.step(tau, TS)
    assert checked >= 2


@pytest.mark.parametrize("other", ["osqp", "ldp"])
def test_osqp_solver_matches_daqp_with_rate_and_state_bounds(tight, theta0, other):
    """The sparse OSQP formulation (solver='osqp') and the condensed one solved by the
    own LDP solver (solver='ldp') give the commands of the condensed DAQP one, with the
    torque box, a torque-rate limit and a speed bound active."""
    N = 10
    rate = np.array([20_000.0, 15_000.0, 25_000.0])  # N m/s, per joint
    kw = dict(horizon=N, du_max=rate, delay=0,
              state_bounds=([-np.inf] * 3 + [-1.5] * 3, [np.inf] * 3 + [1.5] * 3))
    a = MPC(tight, solver="daqp", **kw)
    b = MPC(tight, solver=other, **kw)
    plant = ModelPlant(tight)
    plant.reset(theta0)
    a.reset(theta0)
    b.reset(theta0)
    win = _const_window(theta0 + np.array([0.12, -0.1, 0.06]), N)
    qp = 0
    tau_prev = dynamics.gravity(tight, theta0)
    for _ in range(120):
        th, td = plant.state()
        ta = a.compute(th, td, *win)
        tb = b.compute(th, td, *win)
        assert a.last["qp"] == b.last["qp"]
        qp += a.last["qp"]
        assert np.allclose(ta, tb, rtol=0, atol=1e-8 * tight.torque_max)
        assert np.all(np.abs(ta - tau_prev) <= rate * TS * (1 + 1e-9))
        tau_prev = ta
        plant.step(ta, TS)
    assert qp > 10
    assert a.stats["fallbacks"] == b.stats["fallbacks"] == 0


def test_state_bound_holds_in_prediction(tight, theta0):
    """With a speed bound the whole predicted trajectory respects it (the prediction
    rebuilt here from the closed-form double integrator and the returned inputs)."""
    N = 10
    wmax = 1.0
    ctrl = MPC(tight, horizon=N, offset_free=False, delay=0,
               state_bounds=([-np.inf] * 3 + [-wmax] * 3, [np.inf] * 3 + [wmax] * 3))
    A, B = _zoh_double_integrator(TS)
    plant = ModelPlant(tight)
    plant.reset(theta0)
    ctrl.reset(theta0)
    win = _const_window(theta0 + 0.1, N)
    peak = 0.0
    for _ in range(200):
        th, td = plant.state()
        tau = ctrl.compute(th, td, *win)
        x = np.concatenate([th, td])
        for v in ctrl.last_qp()["mu"].reshape(N, 3):
            x = A @ x + B @ v
            assert np.all(np.abs(x[3:]) <= wmax * (1 + 1e-9))
        peak = max(peak, np.abs(td).max())
        plant.step(tau, TS)
    assert 0.9 * wmax < peak < 1.1 * wmax  # the bound shaped the motion


@pytest.mark.parametrize("solver", ["daqp", "osqp", "ldp"])
def test_infeasible_state_bound_falls_back_to_the_torque_box(tight, theta0, solver):
    """Moving at 3 rad/s with a 0.5 rad/s speed bound: no torque in the box slows the
    joints enough by the next sample, so the QP is infeasible; the sample is solved
    without the state rows, i.e. exactly as by an MPC without state bounds."""
    N = 8
    wmax = 0.5
    kw = dict(horizon=N, offset_free=False, delay=0, solver=solver)
    bounded = MPC(tight, state_bounds=([-np.inf] * 3 + [-wmax] * 3, [np.inf] * 3 + [wmax] * 3),
                  **kw)
    free = MPC(tight, **kw)
    td = np.array([3.0, -3.0, 3.0])
    win = _const_window(theta0, N)
    ta = bounded.compute(theta0, td, *win)
    tb = free.compute(theta0, td, *win)
    assert bounded.stats["fallbacks"] == 1
    assert np.all(np.abs(ta) <= tight.torque_max * (1 + 1e-12))
    assert np.allclose(ta, tb, rtol=0, atol=1e-7 * tight.torque_max)


# -- offset-free tracking ----------------------------------------------------------------


@pytest.mark.parametrize("model", ["feedback-linearized", "linearized"])
def test_offset_free_removes_constant_torque(smooth, theta0, model):
    """A constant unmodelled joint torque added to the command: with the disturbance
    estimator the set-point error vanishes; without it, the feedback-linearized loop
    settles at the closed-form LQR offset e = K_theta^-1 M^-1 d."""
    N = 10
    d = np.array([40.0, -25.0, 15.0])
    target = theta0 + np.array([0.02, -0.01, 0.015])
    win = _const_window(target, N)

    def run(offset_free):
        ctrl = MPC(smooth, model=model, horizon=N, q=Q2, r=R1, offset_free=offset_free,
                   operating_point=theta0 if model == "linearized" else None, delay=0)
        plant = ModelPlant(smooth)
        plant.reset(theta0)
        ctrl.reset(theta0)
        for _ in range(600):
            th, td = plant.state()
            plant.step(ctrl.compute(th, td, *win) + d, TS)
        return plant.state()[0] - target, ctrl

    err, ctrl = run(True)
    assert np.max(np.abs(err)) < 1e-7
    err0, _ = run(False)
    assert np.max(np.abs(err0)) > 1e-4  # the disturbance matters
    if model == "feedback-linearized":
        A, B = _zoh_double_integrator(TS)
        K, _ = _dlqr(A, B, np.diag([Q2[0]] * 3 + [Q2[1]] * 3), R1 * np.eye(3))
        M0 = dynamics.mass_matrix(smooth, target + err0)  # at the settled pose
        expect = np.linalg.solve(K[:, :3], np.linalg.solve(M0, d))
        assert _rel(err0, expect) < 1e-6
        # the estimate converged to the acceleration the torque causes
        M = dynamics.mass_matrix(smooth, target + err)
        assert _rel(ctrl.disturbance, np.linalg.solve(M, d)) < 1e-6


# -- tracking ----------------------------------------------------------------------------


def _cubic(q0, qf, tf, t):
    """The thesis, Eq. 4.1-4.5: a0 = q0, a2 = 3 (qf - q0)/tf^2, a3 = -2 (qf - q0)/tf^3."""
    tt = np.minimum(t, tf)[:, None]
    d = qf - q0
    q = q0 + 3 * d / tf**2 * tt**2 - 2 * d / tf**3 * tt**3
    qd = 6 * d / tf**2 * tt - 6 * d / tf**3 * tt**2
    qdd = 6 * d / tf**2 - 12 * d / tf**3 * tt
    qd[t >= tf] = 0.0
    qdd[t >= tf] = 0.0
    return q, qd, qdd


@pytest.mark.parametrize("model", ["feedback-linearized", "linearized"])
def test_tracks_joint_cubic(smooth, theta0, model):
    """A 0.3 s joint-space cubic on the reduced model (plant with 1 kg payload the
    controller does not know): the error stays below 0.5 mrad and vanishes at rest."""
    N = 20
    th1 = theta0 + np.array([0.2, -0.1, 0.15])
    n = 500
    t = np.arange(n + N + 1) * TS
    q, qd, qdd = _cubic(theta0, th1, 0.3, t)
    ctrl = MPC(smooth, model=model, horizon=N, delay=0)
    plant = ModelPlant(smooth.with_payload(1.0))
    plant.reset(theta0)
    ctrl.reset(theta0)
    err = np.empty(n)
    for k in range(n):
        th, td = plant.state()
        err[k] = np.abs(th - q[k]).max()
        plant.step(ctrl.compute(th, td, q[k:k + N + 1], qd[k:k + N + 1], qdd[k:k + N + 1]),
                   TS)
    assert err.max() < 5e-4
    assert np.abs(plant.state()[0] - th1).max() < 2e-6


# -- compute delay ------------------------------------------------------------------------


def test_delay_plans_from_the_predicted_state(loose, theta0):
    """delay = 1, linearized model (constant M): the command equals the textbook MPC's
    (delay = 0) at the state predicted one sample ahead with the command in flight
    (closed-form x+ = Ad x + Bd (tau - tau*), Ad, Bd by expm here), reference shifted."""
    N = 10
    op = theta0
    Ac, Bc = linearize.linearize(loose, op, input="torque", friction="viscous")
    Ad, Bd = _expm_zoh(Ac, Bc, TS)
    tau_op = dynamics.gravity(loose, op)
    kw = dict(model="linearized", horizon=N, offset_free=False, operating_point=op)
    late = MPC(loose, delay=1, **kw)
    now = MPC(loose, delay=0, **kw)
    late.reset(op)
    pending = dynamics.gravity(loose, op)  # what the drive holds before the first command
    rng = np.random.default_rng(3)
    for _ in range(4):
        th = op + rng.uniform(-0.02, 0.02, 3)
        td = rng.uniform(-0.3, 0.3, 3)
        t = np.arange(N + 2)[:, None] * TS
        q = op + 0.01 + 0.1 * t
        qd = np.full_like(q, 0.1)
        qdd = np.zeros_like(q)
        tau = late.compute(th, td, q, qd, qdd)
        x1 = Ad @ np.concatenate([th - op, td]) + Bd @ (pending - tau_op)
        now.reset()
        expect = now.compute(x1[:3] + op, x1[3:], q[1:], qd[1:], qdd[1:])
        assert _rel(tau, expect) < 1e-10
        pending = tau


def _quintic(q0, qf, tf, t):
    """Rest to rest with zero end accelerations: q0 + d (10 s^3 - 15 s^4 + 6 s^5)."""
    s = np.minimum(t, tf)[:, None] / tf
    d = qf - q0
    q = q0 + d * (10 * s**3 - 15 * s**4 + 6 * s**5)
    qd = d * (30 * s**2 - 60 * s**3 + 30 * s**4) / tf
    qdd = d * (60 * s - 180 * s**2 + 120 * s**3) / tf**2
    return q, qd, qdd


def test_delay_model_recovers_undelayed_tracking(smooth, theta0):
    """A loop whose command reaches the plant one sample late: the MPC that models the
    delay tracks a quintic as well as the textbook MPC in an undelayed loop (the
    reference), and far better than the textbook MPC in the delayed loop."""
    N = 20
    n = 400
    t = np.arange(n + N + 2) * TS
    q, qd, qdd = _quintic(theta0, theta0 + np.array([0.2, -0.1, 0.15]), 0.3, t)
    model = smooth.replace(masses={"rod_model": "exact"})  # the rods the plant simulates

    def run(delay, loop_delay):
        ctrl = MPC(model, horizon=N, delay=delay, offset_free=False)
        plant = ModelPlant(smooth)
        plant.reset(theta0)
        ctrl.reset(theta0)
        pending = [dynamics.gravity(smooth, theta0)] * loop_delay
        err = 0.0
        for k in range(n):
            th, td = plant.state()
            err = max(err, np.abs(th - q[k]).max())
            w = slice(k, k + N + 1 + delay)
            pending.append(ctrl.compute(th, td, q[w], qd[w], qdd[w]))
            plant.step(pending.pop(0), TS)
        return err

    e_ref = run(0, 0)
    e1 = run(1, 1)
    e0 = run(0, 1)
    assert e1 < 1.2 * e_ref
    assert e1 < 0.25 * e0


# -- state, determinism, errors ------------------------------------------------------------


def _sequence(ctrl, tight, theta0, steps=80):
    N = ctrl.horizon
    plant = ModelPlant(tight)
    plant.reset(theta0)
    win = _const_window(theta0 + np.array([0.1, -0.08, 0.05]), N)
    out = []
    for _ in range(steps):
        th, td = plant.state()
        tau = ctrl.compute(th, td, *win)
        out.append(tau)
        plant.step(tau + 5.0, TS)  # a disturbance, so the estimator state matters
    return np.array(out)


def test_deterministic(tight, theta0):
    """Same inputs, same outputs, bit for bit (two controllers, two runs)."""
    a = MPC(tight, horizon=10, delay=0)
    b = MPC(tight, horizon=10, delay=0)
    a.reset(theta0)
    b.reset(theta0)
    ra = _sequence(a, tight, theta0)
    rb = _sequence(b, tight, theta0)
    assert a.stats["qp_solves"] > 5
    assert np.array_equal(ra, rb)


def test_reset_clears_estimator_and_warm_start(tight, theta0):
    """After reset() a used controller behaves exactly like a fresh one."""
    used = MPC(tight, horizon=10, delay=0)
    used.reset(theta0)
    _sequence(used, tight, theta0, 60)
    assert np.any(used.disturbance != 0)
    used.reset(theta0)
    assert np.all(used.disturbance == 0) and used.stats["steps"] == 0
    fresh = MPC(tight, horizon=10, delay=0)
    fresh.reset(theta0)
    assert np.array_equal(_sequence(used, tight, theta0), _sequence(fresh, tight, theta0))


def test_interface(robot):
    ctrl = MPC(robot, horizon=7)
    assert ctrl.name == "mpc" and ctrl.preview == 8 and ctrl.command == "torque"
    assert MPC(robot, horizon=7, delay=0).preview == 7
    g = ctrl.gains()
    assert g["horizon"] == 7 and g["model"] == "feedback-linearized"
    assert isinstance(dr.control.make("mpc", robot, horizon=3), MPC)


@pytest.mark.parametrize("kw, match", [
    ({"horizon": 0}, "horizon ="),
    ({"horizon": -3}, "horizon ="),
    ({"horizon": 2.5}, "horizon ="),
    ({"horizon": True}, "horizon ="),
    ({"model": "nonlinear"}, "model ="),
    ({"solver": "cvxpy"}, "solver ="),
    ({"q": (-1.0, 0.0)}, "q ="),
    ({"q": (0.0, 1.0)}, "position weights"),
    ({"q": (1.0, -1e-3)}, "q ="),
    ({"r": -1.0}, "r = "),
    ({"r": 0.0}, "r = "),
    ({"r": (1.0, 2.0)}, "r = "),
    ({"du_weight": -1.0}, "du_weight ="),
    ({"du_max": 0.0}, "du_max ="),
    ({"du_max": -5.0}, "du_max ="),
    ({"state_bounds": ([1.0] * 6, [0.0] * 6)}, "state_bounds ="),
    ({"state_bounds": 3.0}, "state_bounds ="),
    ({"operating_point": [0.0, 0.0, 0.0]}, "operating_point"),
    ({"model": "linearized", "operating_point": [0.0, 0.0]}, "operating_point"),
    ({"model": "linearized", "operating_point": [3.0, 0.0, 0.0]}, "operating_point"),
    ({"ts": -1e-3}, "ts ="),
    ({"meas_std": (0.0, 1.0)}, "meas_std ="),
    ({"delay": -1}, "delay ="),
    ({"delay": 0.5}, "delay ="),
])
def test_bad_arguments(robot, kw, match):
    kw = dict(kw)
    ts = kw.pop("ts", TS)
    with pytest.raises(ValueError, match=match):
        MPC(robot, ts, **kw)


def test_bad_compute_inputs(robot, theta0):
    ctrl = MPC(robot, horizon=5, delay=0)
    win = _const_window(theta0, 5)
    with pytest.raises(ValueError, match=r"\(6, 3\)"):
        ctrl.compute(theta0, np.zeros(3), win[0][:4], win[1], win[2])
    with pytest.raises(ValueError, match="theta"):
        ctrl.compute(np.array([np.nan, 0.0, 0.0]), np.zeros(3), *win)
    with pytest.raises(ValueError, match="shape"):
        ctrl.compute(theta0[:2], np.zeros(3), *win)
    bad = win[2].copy()
    bad[3, 1] = math.inf
    with pytest.raises(ValueError, match="reference"):
        ctrl.compute(theta0, np.zeros(3), win[0], win[1], bad)
