"""The MPC's offline design, in numpy and scipy: everything computed once per controller.

* the prediction model: the ZOH double integrator of the feedback-linearized model
  (:func:`double_integrator`), or the torque-input linearization at a holding trim
  discretized with a zero-order hold (:func:`linear_model`);
* the terminal cost and the LQR gain the unconstrained MPC equals (:func:`lqr_terminal`);
* the condensed QP in the input deviations (:func:`condense`);
* the steady-state Kalman filter of the state and an input disturbance, its
  disturbance intensity found by bisection on the slowest estimator pole
  (:func:`kalman_gain`);
* the sizes of the DAQP workspaces (:func:`workspace_sizes`);

and :func:`design`, which runs them in order for validated options (:class:`Design`).
A design depends only on its arguments (the robot only through the linearized
model), so :func:`design` keeps the recent ones within the process
(:data:`DESIGN_CACHE`, keyed by every argument; its arrays are read-only): the many
MPCs of a sweep, whose cases change the plant or the model's friction but not the
design, are built from one. It is off while :data:`deltarobot.memo.DESIGNS` is
(:func:`deltarobot.memo.disabled`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from ...errors import InputError
from ...linearize import discretize
from ...memo import DESIGNS, Memo, settings_key
from ...robot import DeltaRobot
from .layout import ND, NX

__all__ = ["DESIGN_CACHE", "Design", "condense", "design", "double_integrator", "kalman_gain",
           "build_design", "linear_model", "lqr_terminal", "workspace_sizes"]


def double_integrator(ts: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH model of three decoupled double integrators, x = (theta, thetadot), input
    the acceleration: A = [[I, ts I], [0, I]], B = [ts^2/2 I; ts I]."""
    eye = np.eye(3)
    A = np.block([[eye, ts * eye], [np.zeros((3, 3)), eye]])
    B = np.vstack([0.5 * ts * ts * eye, ts * eye])
    return A, B


def linear_model(robot: DeltaRobot, theta_op: np.ndarray) -> dict[str, np.ndarray]:
    """The torque-input linearization at the holding trim (theta*, 0, tau* = G(theta*))
    from :mod:`deltarobot.linearize` (viscous friction kept, Coulomb left out):
    A = [[0, I], [A21, A22]], B = [[0], [M*^-1]]."""
    from ... import linearize
    from ...dynamics import mass_matrix

    tr = linearize.trim(robot, theta_op)
    Ac, Bc = linearize.linearize(robot, tr.theta, input="torque", friction="viscous")
    return {"Ac": Ac, "Bc": Bc, "A21": Ac[3:, :3].copy(), "A22": Ac[3:, 3:].copy(),
            "Mop": mass_matrix(robot, tr.theta), "tau_op": tr.tau.copy(),
            "Minv": Bc[3:].copy()}


def lqr_terminal(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray,
                 D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Terminal weight and LQR gain of the MPC's cost.

    Without a rate weight (D = 0): P of the DARE of (A, B, Q, R) and
    K = (R + B'PB)^-1 B'PA (u = -K e). With D: the model augmented with the previous
    input, xi = (e, u_prev), stage cost e'Qe + u'Ru + (u - u_prev)'D(u - u_prev):
    A_a = [[A, 0], [0, 0]], B_a = [B; I], Q_a = diag(Q, D), R_a = R + D, cross term
    S_a = [0; -D]; returns (P_a, K_a) with u = -K_a xi.
    """
    nx, nu = B.shape
    if not np.any(D):
        P = sla.solve_discrete_are(A, B, Q, R)
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        return P, K
    Aa = np.zeros((nx + nu, nx + nu))
    Aa[:nx, :nx] = A
    Ba = np.vstack([B, np.eye(nu)])
    Qa = sla.block_diag(Q, D)
    Ra = R + D
    Sa = np.vstack([np.zeros((nx, nu)), -D])
    P = sla.solve_discrete_are(Aa, Ba, Qa, Ra, s=Sa)
    K = np.linalg.solve(Ra + Ba.T @ P @ Ba, Ba.T @ P @ Aa + Sa.T)
    return P, K


def condense(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, D: np.ndarray,
              P: np.ndarray, N: int) -> dict[str, np.ndarray]:
    """Condensed cost in mu (3N), parameters p = (e0, c_1..c_N, mu_prev).

    The predicted errors are E = Phi e0 + Gam mu + C (C: the reference's own
    inconsistency with the model). J = eps' W eps with eps = S_mu mu + S_p p stacking
    e_1..e_{N-1} (weight Q), the terminal xi_N (weight P), mu_k (R) and the rates
    (D). H = S_mu' W S_mu and the unconstrained optimum mu = K p,
    K = -H^-1 S_mu' W S_p.
    """
    nx, nu = B.shape
    n = nu * N
    npar = nx + nx * N + nu
    Apow = [np.eye(nx)]
    for _ in range(N):
        Apow.append(A @ Apow[-1])
    Gam = np.zeros((nx * N, n))
    Phi = np.zeros((nx * N, nx))
    for k in range(1, N + 1):
        Phi[nx * (k - 1):nx * k] = Apow[k]
        for m in range(k):
            Gam[nx * (k - 1):nx * k, nu * m:nu * (m + 1)] = Apow[k - 1 - m] @ B
    Ep = np.zeros((nx * N, npar))  # E = Gam mu + Ep p
    Ep[:, :nx] = Phi
    Ep[:, nx:nx + nx * N] = np.eye(nx * N)
    rate = bool(np.any(D))
    rows_mu: list[np.ndarray] = []
    rows_p: list[np.ndarray] = []
    weights: list[np.ndarray] = []
    for k in range(1, N):
        rows_mu.append(Gam[nx * (k - 1):nx * k])
        rows_p.append(Ep[nx * (k - 1):nx * k])
        weights.append(Q)
    eN_mu = Gam[nx * (N - 1):]
    eN_p = Ep[nx * (N - 1):]
    if rate:
        last = np.zeros((nu, n))
        last[:, n - nu:] = np.eye(nu)
        rows_mu.append(np.vstack([eN_mu, last]))
        rows_p.append(np.vstack([eN_p, np.zeros((nu, npar))]))
    else:
        rows_mu.append(eN_mu)
        rows_p.append(eN_p)
    weights.append(P)
    for k in range(N):
        sel = np.zeros((nu, n))
        sel[:, nu * k:nu * (k + 1)] = np.eye(nu)
        rows_mu.append(sel)
        rows_p.append(np.zeros((nu, npar)))
        weights.append(R)
    if rate:
        for k in range(N):
            d = np.zeros((nu, n))
            d[:, nu * k:nu * (k + 1)] = np.eye(nu)
            dp = np.zeros((nu, npar))
            if k == 0:
                dp[:, npar - nu:] = -np.eye(nu)
            else:
                d[:, nu * (k - 1):nu * k] = -np.eye(nu)
            rows_mu.append(d)
            rows_p.append(dp)
            weights.append(D)
    Smu = np.vstack(rows_mu)
    Sp = np.vstack(rows_p)
    W = sla.block_diag(*weights)
    H = Smu.T @ W @ Smu
    H = 0.5 * (H + H.T)
    F = Smu.T @ W @ Sp
    Rc = sla.cholesky(H, lower=False)
    K = -sla.cho_solve((Rc, False), F)
    Rinv = sla.solve_triangular(Rc, np.eye(n), lower=False)
    return {"H": H, "F": F, "K": K, "R": Rc, "Rinv": Rinv, "Gam": Gam, "Phi": Phi}


def kalman_gain(A: np.ndarray, B: np.ndarray, meas_std: tuple[float, float], lam: float,
            ts: float) -> tuple[np.ndarray, float, float]:
    """Steady-state Kalman filter gain L (9, 6) of the model with an input disturbance.

    s = (x, d), s+ = [[A, B], [0, I]] s + [B; 0] u, y = x (theta and thetadot).
    Measurement noise diag(sigma_theta^2 I, sigma_thetadot^2 I); process noise on x
    the same; on d a random walk of intensity sigma_d^2, set by bisection so that the
    spectral radius of the estimation error dynamics (I - L C) A_s is
    exp(-lam ts). Returns (L, sigma_d, spectral radius).
    """
    nx, nu = B.shape
    As = np.block([[A, B], [np.zeros((nu, nx)), np.eye(nu)]])
    C = np.hstack([np.eye(nx), np.zeros((nx, nu))])
    st, sw = meas_std
    Rv = np.diag([st**2] * 3 + [sw**2] * 3)
    target = math.exp(-lam * ts)

    def at(log_sd: float) -> tuple[np.ndarray, float]:
        Qw = sla.block_diag(Rv, np.exp(2 * log_sd) * np.eye(nu))
        Pf = sla.solve_discrete_are(As.T, C.T, Qw, Rv)
        L = Pf @ C.T @ np.linalg.inv(C @ Pf @ C.T + Rv)
        rho = float(np.max(np.abs(np.linalg.eigvals((np.eye(nx + nu) - L @ C) @ As))))
        return L, rho

    lo = math.log(sw) - 25.0
    hi = math.log(sw) + 25.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        _, rho = at(mid)
        if rho > target:
            lo = mid  # too slow: more disturbance noise
        else:
            hi = mid
        if hi - lo < 1e-4:
            break
    L, rho = at(hi)
    return L, math.exp(hi), rho


def workspace_sizes(m: int) -> list[int]:
    """Sizes of the DAQP workspaces: about 1.25 apart (padding a working set with
    zero rows to the next size costs DAQP's O(rows n) update at most 25 % more),
    the last one m."""
    out: list[int] = []
    b = 4
    while b < m:
        out.append(b)
        b = max(b + 1, int(math.ceil(1.25 * b)))
    out.append(m)
    return out


@dataclass
class Design:
    """The offline design of one MPC (every array float64, model coordinates).

    Attributes
    ----------
    A, B : ndarray (6, 6), (6, 3)
        The ZOH prediction model, x+ = A x + B w.
    Q, R, D, P : ndarray
        Stage weights on the error, the input deviation and its rate, and the
        terminal weight (one common scale: the minimizer is unchanged).
    K_lqr : ndarray (3, 6) or (3, 9)
        The LQR gain the unconstrained MPC equals.
    condensed : dict
        :func:`condense`'s output (H, K, R, Rinv, Gam, Phi, ...).
    L : ndarray (9, 6)
        Kalman gain (zeros without offset-free estimation).
    estimator : dict
        ``sigma_d`` and ``spectral_radius`` of the estimator design (empty without).
    theta_op, tau_op : ndarray (3,)
        Trim of the linearized model (zeros for the feedback-linearized one).
    linear : dict
        The linearized model's ``Mop``, ``A21``, ``A22`` (empty otherwise).
    """

    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    D: np.ndarray
    P: np.ndarray
    K_lqr: np.ndarray
    condensed: dict[str, np.ndarray]
    L: np.ndarray
    estimator: dict[str, float] = field(default_factory=dict)
    theta_op: np.ndarray = field(default_factory=lambda: np.zeros(3))
    tau_op: np.ndarray = field(default_factory=lambda: np.zeros(3))
    linear: dict[str, np.ndarray] = field(default_factory=dict)


#: The recent designs by their arguments (see the module doc)
DESIGN_CACHE = Memo(16)


def design(robot: DeltaRobot, ts: float, *, horizon: int, theta_op: np.ndarray | None,
           q: np.ndarray, r: np.ndarray, du_weight: np.ndarray, offset_free: bool,
           meas_std: tuple[float, float], estimator_bandwidth: float,
           describe: Callable[[], str] | None = None) -> Design:
    """The design for validated options, from :data:`DESIGN_CACHE` when it holds one
    for the same arguments (:func:`build_design` otherwise; same parameters)."""
    def build() -> Design:
        return build_design(robot, ts, horizon=horizon, theta_op=theta_op, q=q, r=r,
                            du_weight=du_weight, offset_free=offset_free, meas_std=meas_std,
                            estimator_bandwidth=estimator_bandwidth, describe=describe)

    if not DESIGNS.enabled:
        return build()
    key = settings_key("mpc-design", robot.to_dict() if theta_op is not None else None,
                       float(ts), int(horizon), theta_op, q, r, du_weight, bool(offset_free),
                       [float(v) for v in meas_std], float(estimator_bandwidth))
    return DESIGN_CACHE.get(key, lambda: _frozen(build()))


def _frozen(des: Design) -> Design:
    """`des` with every array read-only (a cached design is shared)."""
    for v in vars(des).values():
        for a in (v.values() if isinstance(v, dict) else (v,)):
            if isinstance(a, np.ndarray):
                a.setflags(write=False)
    return des


def build_design(robot: DeltaRobot, ts: float, *, horizon: int, theta_op: np.ndarray | None,
                 q: np.ndarray, r: np.ndarray, du_weight: np.ndarray, offset_free: bool,
                 meas_std: tuple[float, float], estimator_bandwidth: float,
                 describe: Callable[[], str] | None = None) -> Design:
    """The design for validated options, computed.

    Parameters
    ----------
    robot : DeltaRobot
        The robot the controller believes in.
    ts : float
        s.
    horizon : int
        N.
    theta_op : ndarray (3,) or None
        Operating point of the linearized model (rad); None: feedback-linearized.
    q : ndarray (6,)
        State weights.
    r, du_weight : ndarray (3,)
        Input and input-rate weights on the acceleration (s^2/rad)^2.
    offset_free : bool
        Design the disturbance estimator.
    meas_std : (float, float)
        rad, rad/s.
    estimator_bandwidth : float
        rad/s.
    describe : callable, optional
        Returns the options' text for the error message of a Riccati failure.
    """
    if theta_op is not None:
        lm = linear_model(robot, theta_op)
        A, B = discretize(lm["Ac"], lm["Bc"], ts)
        Minv = lm["Minv"]
        Rw = Minv @ np.diag(r) @ Minv
        Dw = Minv @ np.diag(du_weight) @ Minv
        th_op = theta_op
        tau_op = lm["tau_op"]
    else:
        A, B = double_integrator(ts)
        Rw = np.diag(r)
        Dw = np.diag(du_weight)
        th_op = np.zeros(3)
        lm = {}
        tau_op = np.zeros(3)
    # one scale for the whole cost (conditioning only: the minimizer is unchanged)
    scale = 1.0 / float(np.max(np.diag(Rw)))
    Qw = np.diag(q) * scale
    Rw = Rw * scale
    Dw = Dw * scale
    try:
        P, Klqr = lqr_terminal(A, B, Qw, Rw, Dw)
    except (np.linalg.LinAlgError, ValueError) as exc:
        what = describe() if describe is not None else ""
        raise InputError(f"MPC: the Riccati equation has no stabilizing solution for "
                         f"{what} ({exc})") from None
    cond = condense(A, B, Qw, Rw, Dw, P, int(horizon))
    est: dict[str, float] = {}
    if offset_free:
        L, sd, rho = kalman_gain(A, B, meas_std, estimator_bandwidth, ts)
        est = {"sigma_d": sd, "spectral_radius": rho}
    else:
        L = np.zeros((NX + ND, NX))
    linear = {k: lm[k] for k in ("Mop", "A21", "A22")} if lm else {}
    return Design(A, B, Qw, Rw, Dw, P, Klqr, cond, L, est, th_op, tau_op, linear)
