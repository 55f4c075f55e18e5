"""Linear model predictive control (thesis Eq. 3.28-3.30).

Two prediction models, both with the state ``x = (theta, thetadot)`` of the three
joints (6 states) and 3 inputs, discretized exactly with a zero-order hold at ``ts``:

``"feedback-linearized"`` (default)
    An inner computed-torque loop ``tau = M(theta) v + n``, ``n = h + G`` (plus the
    model's friction at the reference speed when ``friction_feedforward``), makes
    every joint a double integrator ``thetaddot = v`` in the MPC's input ``v``
    (rad/s^2). ``M`` and ``n`` are frozen at the measured state over the horizon, so
    the torque box ``|tau| <= u_max`` becomes ``-u_max - n <= M v_k <= u_max - n``:
    linear constraints on ``v`` (exact for the first move, which is the one applied).
``"linearized"``
    The plant linearized at an operating point (:mod:`deltarobot.linearize`): trim
    ``tau* = G(theta*)``, ``x = (theta - theta*, thetadot)``, input ``u = tau - tau*``
    (N m), viscous friction kept, Coulomb friction left out (not differentiable at
    rest). The torque box is then a box on ``u``.

Cost, with ``e_k = x_k - r_k`` the predicted tracking error and ``mu_k = w_k - u_ref,k``
the input's deviation from the reference input (``w`` the total input, disturbance
estimate included; ``u_ref,k`` the input held over [k, k+1) that makes the model
follow the sampled reference: the mean reference acceleration
``(qd_ref,k+1 - qd_ref,k) / ts`` for the feedback-linearized model (``qdd_ref,k``
itself would lag by half a sample), ``M*(a - A21 (q_mid - theta*) - A22 qd_mid)``
with that mean acceleration ``a`` and the interval's mid-point values for the
linearized one)::

    J = sum_{k=1}^{N-1} e_k' Q e_k + sum_{k=0}^{N-1} (mu_k' R mu_k
        + (mu_k - mu_{k-1})' D (mu_k - mu_{k-1})) + V_N

with ``mu_{-1}`` the previous sample's deviation. The terminal cost ``V_N`` is the
infinite-horizon cost-to-go of the discrete LQR (``scipy.linalg.solve_discrete_are``):
``e_N' P e_N`` without a rate weight, and with one ``xi_N' P_a xi_N``,
``xi_N = (e_N, mu_{N-1})``, from the Riccati equation of the model augmented with
the previous input (the rate term is a cross term of that LQR). So the unconstrained
MPC is exactly the infinite-horizon LQR, for any reference the model can follow.

Offset-free tracking: an integrating disturbance ``d`` (3, constant) on the input
(an acceleration, rad/s^2, for the feedback-linearized model; a torque, N m, for the
linearized one): ``x+ = A x + B (u + d)``, ``d+ = d``, estimated with the measured
``(theta, thetadot)`` by a steady-state Kalman filter (measurement noise ``meas_std``;
process noise on x equal to the measurement noise; the random-walk intensity of
``d`` chosen so that the estimator's slowest pole is ``exp(-estimator_bandwidth ts)``).
The input then aims at ``u_ref - d_hat``, which removes a constant unmodelled torque.

The QP is condensed (decision variables: the ``3 N`` deviations ``mu``), built once
(Hessian ``H = R'R``, ``R^-1``, the gains of the unconstrained optimum on the state,
reference and previous input), and updated each sample: the unconstrained optimum
``mu_unc``, the constraint bounds and, for the feedback-linearized model, the torque
rows. When ``mu_unc`` satisfies every constraint it is the QP's solution (a convex
QP), and no solver is called (DAQP itself makes the same check first). Otherwise,
with ``DAQP``, the least-distance form ``min |z|^2, lo <= G z <= hi``
(``mu = mu_unc + R^-1 z``, ``G = A R^-1``: for the torque rows ``(I_N kron M) R^-1``,
built with the 3x3 structure, O(N n)) is solved on a working set of rows: the rows
``mu_unc`` violates and the previous sample's active set shifted one sample earlier
(which is also DAQP's warm start). If the solution violates a row left out, that row
joins and DAQP solves again (warm); a solution that satisfies every row solves the
whole QP, since it solves a relaxation of it. DAQP's cost per update is O(rows n), so
this keeps it to the rows that matter; the workspaces (one per size, in steps of
about 1.25, padded with zero rows that DAQP ignores) are set up once. With
``solver="osqp"`` the sparse (non-condensed) form, in (mu, e_1..e_N), is solved by
OSQP (for long horizons and state constraints). One compiled call prepares the
step, a second finishes it after each solve; :meth:`MPC.compute` is one compiled
call when no constraint is active. With ``solver="ldp"`` (the default) the project's
own compiled dual active-set solver replaces DAQP in the same working-set loop, and the whole step
is one compiled call (:func:`.step.mpc_step`), which the compiled closed loop runs
too (:meth:`MPC.compiled_law`).

A disturbance observer (``dob=True``, :mod:`deltarobot.control.dob`) can correct the
feedback-linearized model's ``n`` by its estimate of the torque the model misses
(``tau = M v + n - d_hat``), in the command, the torque rows and the prediction.

A compute delay of ``delay`` samples (the command computed at sample k acts from
k + delay) is modelled: the MPC plans from the state predicted at k + delay with the
commands already in flight (each converted to an acceleration with M and n at the
measured state), its reference starts at row ``delay``, and the feedback-linearized
model's M and n are those where the new command will act: at the predicted state
half a sample into its hold (the reference acceleration as the guess over that half
sample).

Optional constraints: the torque rate ``|tau_k - tau_{k-1}| <= du_max ts`` (``tau_{-1}``
the last command), and bounds on the predicted states (hard; a sample whose QP is
infeasible is re-solved without them and counted in ``stats``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...dynamics import raise_status
from ...errors import DeltaError, InputError
from ...robot import DeltaRobot
from ..base import CompiledLaw, Controller
from ..dob import dob_parameters, dob_reset, dob_state_size
from ..qp import DAQP_INF, DaqpLDP
from . import layout as F
from .constraints import ConstraintRows, constraint_rows
from .design import Design, design, workspace_sizes
from .kernels import R_BAD_MEAS, R_BAD_REF, prepare
from .layout import ND, NU, NX, Buffers, Sizes
from .options import ModelKind, SolverKind, check_names, check_options
from .osqp_form import SparseForm
from .step import (
    C_FALLBACKS,
    C_ITERATIONS,
    C_QP_SOLVES,
    C_SOLVES,
    C_STEPS,
    KIND_MPC,
    R_LDP_FAILED,
    R_LDP_NO_END,
    mpc_step,
    solve_with_ldp,
)
from .working_set import R_DONE, R_QP, drop_state_rows, finish_given, finish_ldp

__all__ = ["MPC", "MPCError"]


class MPCError(DeltaError):
    """The MPC could not compute a command (QP failure, model not evaluable)."""


class MPC(Controller):
    """Linear MPC with a condensed QP, DAQP (warm-started) or OSQP (module docstring).

    Parameters
    ----------
    robot : DeltaRobot
        The controller's model.
    ts : float
        Sample period, s.
    model : {"feedback-linearized", "linearized"}
        Prediction model (module docstring).
    horizon : int
        Prediction horizon N (samples, >= 1); ``preview`` is set to N, so
        :meth:`compute` wants reference windows of N + 1 rows.
    q : array_like, optional
        State weights: (2,) position (1/rad^2) and velocity (s^2/rad^2) weights for
        every joint, or (6,) per state (theta_1..3, thetadot_1..3). Position weights
        must be > 0. Default (the tuning rule): (1, 2/wn^2), with r = 1/wn^4: the
        continuous LQR of a double integrator with these weights is critically
        damped at wn (``wn`` default :func:`~.base.default_bandwidth`).
    r : float or array_like (3,), optional
        Input weight per joint (> 0) on the acceleration the input produces,
        (s^2/rad)^2; for the linearized model the torque weight is
        ``M*^-1 diag(r) M*^-1``. Default 1/wn^4.
    du_weight : float or array_like (3,)
        Weight (>= 0, same units as r) on the change of the input deviation between
        samples. Default 0.
    solver : {"ldp", "daqp", "osqp"}
        The QP solver: the project's own compiled LDP solver (:mod:`.ldp`, default),
        with which the whole step is one compiled call (:mod:`.step`) and the closed
        loop runs compiled (:meth:`compiled_law`); DAQP (called from Python) on the
        same least-distance problem (the QP is strictly convex: the same commands to
        round-off); or OSQP on the sparse form.
    offset_free : bool
        Estimate an integrating input disturbance (module docstring) and aim the
        input at cancelling it. False: the measured state is used as is, d = 0.
    state_bounds : (lo, hi), optional
        Bounds on the predicted states x_1..x_N, each array_like (6,): theta_1..3
        (rad) and thetadot_1..3 (rad/s); +/-inf for none.
    du_max : float or array_like (3,), optional
        Torque rate limit, N m/s (> 0): |tau_k - tau_{k-1}| <= du_max ts.
    operating_point : array_like (3,), optional
        theta* (rad) of the linearized model (default: the joint angles of the centre
        of the usable cylinder). Only for ``model="linearized"``.
    wn : float, optional
        rad/s, for the default weights and estimator bandwidth.
    estimator_bandwidth : float, optional
        rad/s, the disturbance estimator's slowest pole is exp(-lambda ts). Default
        3 wn (the rule of thumb: an estimator 2 to 5 times faster than the loop it
        feeds).
    meas_std : (float, float)
        Measurement noise standard deviations assumed by the Kalman filter: theta
        (rad) and thetadot (rad/s).
    friction_feedforward : bool
        Feedback-linearized model: add the model's friction at the reference speed
        to n (as :class:`~.computed_torque.ComputedTorque` does).
    delay : int
        Samples between the measurement and its command reaching the drive (the
        closed loop's compute delay; default 1, as in :func:`deltarobot.simulate`).
        The prediction starts from the state at the time the new command takes
        effect, predicted with the commands already sent (the first of them, acting
        now, also drives the estimator's prediction); ``preview`` is horizon + delay
        and the reference is read from row ``delay`` on. 0: the textbook MPC.
    dob : bool
        Feedback-linearized model: add the disturbance observer of
        :mod:`deltarobot.control.dob` (default False). Its estimate d_hat of the
        torque the model misses (with ``n`` as above, at the measured state; the
        commands taken as applied ``delay`` samples later, within the torque box) is
        taken out of the inner loop: ``tau = M v + n - d_hat``, in the command, the
        torque rows of the QP and the prediction of the commands in flight. The
        offset-free estimator (if on) then sees only what the observer leaves.
    dob_bandwidth : float, optional
        The observer's bandwidth, rad/s (default 2 wn).

    Attributes
    ----------
    stats : dict
        Counters since the last reset: ``steps``, ``qp_solves`` (steps whose
        unconstrained optimum violated a constraint), ``solves`` (solver calls),
        ``iterations`` (solver, total), ``fallbacks`` (infeasible with state bounds,
        re-solved without them).
    last : dict
        The last step: ``qp`` (a solver was called), ``active`` (number of active
        constraints), ``iterations``, ``status``.
    """


    name = "mpc"

    def __init__(self, robot: DeltaRobot, ts: float = 1e-3, *,
                 model: ModelKind = "feedback-linearized", horizon: int = 20,
                 q: Any = None, r: Any = None, du_weight: Any = 0.0,
                 solver: SolverKind = "ldp", offset_free: bool = True,
                 state_bounds: Any = None, du_max: Any = None,
                 operating_point: Any = None, wn: float | None = None,
                 estimator_bandwidth: float | None = None,
                 meas_std: tuple[float, float] = (1e-6, 1e-3),
                 friction_feedforward: bool = True, delay: int = 1, dob: bool = False,
                 dob_bandwidth: float | None = None) -> None:
        super().__init__(robot, ts)
        check_names(model, solver, horizon, delay, operating_point)
        self.model = model
        self.solver = solver
        self.horizon = int(horizon)
        self.delay = int(delay)
        self.preview = self.horizon + self.delay
        self.offset_free = bool(offset_free)
        self.friction_feedforward = bool(friction_feedforward)
        self._lin = model == "linearized"
        if not isinstance(dob, bool):
            raise InputError(f"dob = {dob!r}; valid: true or false")
        if dob and self._lin:
            raise InputError("dob = true needs model = 'feedback-linearized' (the observer "
                             "corrects the inner loop's n; the linearized model has none)")
        self.dob = dob
        opt = check_options(robot, self.ts, linearized=self._lin, q=q, r=r,
                            du_weight=du_weight, state_bounds=state_bounds, du_max=du_max,
                            operating_point=operating_point, wn=wn,
                            estimator_bandwidth=estimator_bandwidth, meas_std=meas_std)
        self.wn = opt.wn
        self.estimator_bandwidth = opt.estimator_bandwidth
        self.meas_std = opt.meas_std.tolist()
        self.q = opt.q.tolist()
        self.r = opt.r.tolist()
        self.du_weight = opt.du_weight.tolist()
        self.du_max = None if opt.du_max is None else opt.du_max.tolist()
        self.state_bounds = (None if state_bounds is None
                             else [opt.state_lo.tolist(), opt.state_hi.tolist()])
        self.operating_point = None if opt.theta_op is None else opt.theta_op.tolist()
        self.dob_bandwidth: float | None = None
        self._dob_params = self._observer(dob_bandwidth) if dob else None
        self._design = design(
            robot, self.ts, horizon=self.horizon, theta_op=opt.theta_op, q=opt.q, r=opt.r,
            du_weight=opt.du_weight, offset_free=self.offset_free,
            meas_std=(float(opt.meas_std[0]), float(opt.meas_std[1])),
            estimator_bandwidth=opt.estimator_bandwidth,
            describe=lambda: f"q = {self.q}, r = {self.r}, du_weight = {self.du_weight}")
        # state bounds in the model's coordinates (theta - theta*)
        xlo, xhi = opt.state_lo.copy(), opt.state_hi.copy()
        xlo[:3] -= self._design.theta_op
        xhi[:3] -= self._design.theta_op
        self._rows = constraint_rows(self.horizon, opt.du_per_sample, xlo, xhi, self.u_max)
        self._bufs = self._allocate(self._design, self._rows)
        self._sense = np.zeros(self._rows.m, dtype=np.intc)  # DAQP's working-set flags
        self._pool: dict[int, DaqpLDP] = {}
        self._sparse: SparseForm | None = None
        if solver == "daqp":
            self._setup_daqp()
        elif solver == "osqp":
            self._sparse = SparseForm(self._design, self._rows, self._lin)
        self.reset()

    # -- construction pieces ------------------------------------------------------------
    def _observer(self, bandwidth: float | None) -> np.ndarray:
        """The disturbance observer's parameters (bandwidth default 2 wn)."""
        wd = 2.0 * self.wn if bandwidth is None else bandwidth
        params = dob_parameters(wd, self.ts, self.u_max, self.delay)
        self.dob_bandwidth = float(wd)
        return params

    def _allocate(self, des: Design, rows: ConstraintRows) -> Buffers:
        """The buffers, with the design data written in."""
        N = self.horizon
        cond = des.condensed
        npar = int(cond["K"].shape[1])
        buckets = workspace_sizes(rows.m)
        bufs = Buffers(Sizes(N=N, n=NU * N, N1=N + 1, npar=npar, m=rows.m,
                             nstate=rows.n_state, nbuck=len(buckets),
                             inflight=max(self.delay, 1),
                             dob=dob_state_size(self.delay) if self.dob else 0))
        put = bufs.set
        put(F.LINEARIZED, int(self._lin))
        put(F.OFFSET_FREE, int(self.offset_free))
        put(F.FRICTION_FF, int(self.friction_feedforward and not self._lin))
        put(F.HORIZON, N)
        put(F.N_ROWS, rows.m)
        put(F.N_PARAMS, npar)
        put(F.DELAY, self.delay)
        put(F.DOB, int(self.dob))
        if self._dob_params is not None:
            put(F.DOB_PARAMS, self._dob_params)
        put(F.BUCKETS, buckets)
        put(F.MODEL_A, des.A)
        put(F.MODEL_B, des.B)
        put(F.KALMAN_GAIN, des.L)
        put(F.OPTIMUM_GAIN_T, cond["K"].T)
        put(F.RINV, cond["Rinv"])
        put(F.RINV_T, cond["Rinv"].T)
        for field, key in ((F.M_OP, "Mop"), (F.A21, "A21"), (F.A22, "A22")):
            put(field, des.linear.get(key, 0.0))
        put(F.THETA_OP, des.theta_op)
        put(F.U_MAX, self.u_max)
        put(F.SAMPLE_TIME, self.ts)
        put(F.ROW_KIND, rows.kind)
        put(F.ROW_STAGE, rows.stage)
        put(F.ROW_COMP, rows.comp)
        put(F.ROW_EARLIER, rows.earlier)
        put(F.ROW_LO, rows.lo)
        put(F.ROW_HI, rows.hi)
        # the LDP rows of the state bounds (constant): Gam_rows R^-1
        srows = rows.state_rows()
        if srows:
            put(F.STATE_ROW_G, cond["Gam"][[NX * (k - 1) + c for k, c in srows]] @ cond["Rinv"])
        # "no bound" until the first step (DAQP would take lo == hi for an equality)
        put(F.LDP_LO, -DAQP_INF)
        put(F.LDP_HI, DAQP_INF)
        return bufs

    def _setup_daqp(self) -> None:
        """One DAQP workspace per size of F.BUCKETS, each on the first rows of the staging
        buffers (zero rows and bounds +/-1 for the setup)."""
        bufs = self._bufs
        G = bufs.view(F.STAGED_G)
        los = bufs.view(F.STAGED_LO)
        his = bufs.view(F.STAGED_HI)
        los[:] = -1.0
        his[:] = 1.0
        for b in bufs.view(F.BUCKETS).tolist():
            self._pool[b] = DaqpLDP(G[:b], los[:b], his[:b])
        self._bucket_at = int(bufs.index[F.BUCKET, 0])

    # -- Controller protocol ------------------------------------------------------------
    def reset(self, theta: np.ndarray | None = None) -> None:
        """Clear the estimator, the previous input and the solver's warm start."""
        bufs = self._bufs
        bufs.set(F.ESTIMATE, 0.0)
        bufs.set(F.PREDICTED, 0.0)
        bufs.set(F.MU_PREV, 0.0)
        bufs.set(F.FIRST_STEP, 1)
        bufs.set(F.TORQUE_GAIN, np.eye(3) if self._lin else 0.0)
        bufs.set(F.TORQUE_BIAS, self._design.tau_op if self._lin else 0.0)
        if theta is not None:
            th = np.asarray(theta, dtype=np.float64)
            if th.shape != (3,) or not np.all(np.isfinite(th)):
                raise InputError(f"theta = {theta!r}: must be 3 finite angles (rad)")
        # the torque rate limit's first reference: the holding torque at theta (0 if
        # unknown), and the commands in flight (delay > 0): the drive holds the robot
        # with the model's gravity torque until the first command arrives (as
        # dr.simulate does)
        tau0 = np.zeros(3)
        if theta is not None:
            from ...dynamics import gravity

            tau0 = gravity(self.robot, np.asarray(theta, dtype=np.float64))
        bufs.set(F.TAU_PREV, tau0)
        bufs.set(F.IN_FLIGHT, tau0)
        bufs.set(F.ACTIVE, 0)  # DAQP's warm start
        if self.dob:
            dob_reset(bufs.view(F.DOB_PARAMS), bufs.view(F.DOB_STATE), tau0)
            bufs.set(F.DOB_EST, 0.0)
        if self._sparse is not None:
            self._sparse.reset()
        bufs.set(F.STATS, 0)
        bufs.set(F.LAST, 0)

    def compute(self, theta: np.ndarray, thetadot: np.ndarray, q_ref: np.ndarray,
                qd_ref: np.ndarray, qdd_ref: np.ndarray) -> np.ndarray:
        """Joint torque command (3,), N m.

        Parameters
        ----------
        theta, thetadot : ndarray (3,)
            Measured angles (rad) and speeds (rad/s).
        q_ref, qd_ref, qdd_ref : ndarray (preview + 1, 3)
            Reference window (rad, rad/s, rad/s^2): row k, k samples ahead.
        """
        N1 = self.preview + 1
        if not (type(theta) is np.ndarray and theta.shape == (3,)
                and theta.dtype == np.float64):
            theta = self._vec(theta, "theta")
        if not (type(thetadot) is np.ndarray and thetadot.shape == (3,)
                and thetadot.dtype == np.float64):
            thetadot = self._vec(thetadot, "thetadot")
        refs = []
        for name, w in (("q_ref", q_ref), ("qd_ref", qd_ref), ("qdd_ref", qdd_ref)):
            if not (type(w) is np.ndarray and w.ndim == 2 and w.shape[0] == N1
                    and w.shape[1] == 3 and w.dtype == np.float64 and w.flags.c_contiguous):
                w = self._window(w, name)
            refs.append(w)
        out = np.empty(3)
        bufs = self._bufs
        if self.solver == "ldp":  # the whole step in one compiled call
            st = mpc_step(self.robot.packed, bufs.index, bufs.reals, bufs.ints, self._sense,
                          theta, thetadot, refs[0], refs[1], refs[2], out)
            if st != R_DONE:
                self._raise(st, theta, thetadot)
            return out
        st = prepare(self.robot.packed, bufs.index, bufs.reals, bufs.ints, theta, thetadot,
                     refs[0], refs[1], refs[2], self._sense, out)
        self._counts[C_STEPS] += 1
        if st == R_DONE:
            self._last_step[:] = 0
            return out
        if st != R_QP:
            self._raise(st, theta, thetadot)
        self.solve_prepared(out)
        return out

    def compiled_law(self) -> CompiledLaw | None:
        """With ``solver="ldp"``: the whole step as a compiled law of kind
        :data:`.step.KIND_MPC` (:func:`.step.mpc_step` on this controller's buffers:
        ``state`` the real buffer, ``offsets`` its index, ``ints`` and ``flags`` the
        rest), which
        a compiled closed loop runs without Python; :meth:`compute` calls the same
        kernel. None with DAQP or OSQP (solved from Python)."""
        if self.solver != "ldp":
            return None
        b = self._bufs
        return CompiledLaw(KIND_MPC, self.robot.packed, np.zeros(0), b.reals,
                           offsets=b.index, ints=b.ints, flags=self._sense)

    # -- the compiled step, for a compiled closed loop ----------------------------------
    @property
    def kernel_args(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(index, reals, ints, sense): the buffers of :func:`.kernels.prepare`.

        A compiled loop calls ``prepare(robot.packed, index, reals, ints, theta,
        thetadot, q_ref, qd_ref, qdd_ref, sense, out)`` with the arguments of
        :meth:`compute` (float64, C-contiguous windows of ``preview + 1`` rows). It
        returns ``R_DONE`` (0: the command is in ``out``), ``R_QP`` (1: a constraint is
        active; call :meth:`solve_prepared`, which solves the QP with DAQP or OSQP in
        Python and writes ``out``) or an error code (:meth:`raise_for_status`). The
        buffers are the controller's own: :meth:`reset` clears them. ``stats["steps"]``
        counts the calls of :meth:`compute` only.
        """
        b = self._bufs
        return b.index, b.reals, b.ints, self._sense

    def raise_for_status(self, status: int, theta: np.ndarray, thetadot: np.ndarray) -> None:
        """Raise the error of a status of :func:`.kernels.prepare` other than R_DONE and
        R_QP (a non-finite input or a model that does not evaluate at theta)."""
        self._raise(status, np.asarray(theta, dtype=np.float64),
                    np.asarray(thetadot, dtype=np.float64))

    def solve_prepared(self, out: np.ndarray) -> None:
        """Finish a step that :func:`.kernels.prepare` left at R_QP: solve the QP on the
        staged rows and write the command (3,), N m, into `out`."""
        bufs = self._bufs
        index, reals, ints = bufs.index, bufs.reals, bufs.ints
        sense = self._sense
        if self.solver == "ldp":
            st = solve_with_ldp(index, reals, ints, sense, out)
            if st != R_DONE:
                self._raise(st, np.full(3, np.nan), np.full(3, np.nan))
            return
        stats = self._counts
        stats[C_QP_SOLVES] += 1
        if self.solver == "daqp":
            iters = 0
            pool = self._pool
            at = self._bucket_at
            for _ in range(self._rows.m + 2):
                nb = int(ints[at])
                res = pool[nb].solve(matrix_changed=True, sense=sense[:nb])
                stats[C_SOLVES] += 1
                iters += res.iterations
                if not res.ok:
                    if self._rows.n_state and bufs.get(F.STATE_ROWS_OFF) == 0:
                        stats[C_FALLBACKS] += 1
                        drop_state_rows(index, reals, ints, sense)
                        continue
                    raise MPCError(f"MPC: DAQP failed (exit flag {res.status}) at step "
                                   f"{stats[C_STEPS]}")
                if finish_ldp(index, reals, ints, res.x, res.dual, sense, out) == R_DONE:
                    break
            else:  # pragma: no cover - the working set only grows, m rows at most
                raise MPCError("MPC: the working-set loop did not terminate")
        else:
            assert self._sparse is not None
            res = self._sparse.solve(bufs, state_rows=True)
            if not res.ok and self._rows.n_state:
                stats[C_FALLBACKS] += 1
                res = self._sparse.solve(bufs, state_rows=False)
            if not res.ok:
                raise MPCError(f"MPC: OSQP failed (status {res.status}) at step "
                               f"{stats[C_STEPS]}")
            iters = res.iterations
            stats[C_SOLVES] += 1
            finish_given(index, reals, ints, np.ascontiguousarray(res.x[:NU * self.horizon]),
                         out)
        stats[C_ITERATIONS] += iters
        self._last_step[:] = (1, res.n_active, iters, res.status)

    def _raise(self, st: int, theta: np.ndarray, thetadot: np.ndarray) -> None:
        if st == R_LDP_FAILED:
            raise MPCError(f"MPC: the LDP solver failed (status {int(self._last_step[3])}) "
                           f"at step {int(self._counts[C_STEPS])}")
        if st == R_LDP_NO_END:  # pragma: no cover - the working set only grows
            raise MPCError("MPC: the working-set loop did not terminate")
        if st == R_BAD_MEAS:
            raise InputError(f"MPC.compute: theta = {theta.tolist()}, thetadot = "
                             f"{thetadot.tolist()} must be finite (rad, rad/s)")
        if st == R_BAD_REF:
            raise InputError("MPC.compute: the reference window contains a non-finite "
                             "value")
        raise_status(self.robot, -st, theta, {"thetadot": thetadot})

    def _vec(self, x: Any, name: str) -> np.ndarray:
        a = np.ascontiguousarray(x, dtype=np.float64)
        if a.shape != (3,):
            raise InputError(f"{name} must have shape (3,), got {a.shape}")
        return a

    def _window(self, w: Any, name: str) -> np.ndarray:
        a = np.ascontiguousarray(w, dtype=np.float64)
        N1 = self.preview + 1
        if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] < N1:
            raise InputError(f"{name} must have shape ({N1}, 3) (horizon + delay + 1 rows), "
                             f"got {a.shape}")
        return np.ascontiguousarray(a[:N1])

    # -- inspection ---------------------------------------------------------------------
    @property
    def stats(self) -> dict[str, int]:
        """Counters since the last reset: ``steps``, ``qp_solves`` (steps whose
        unconstrained optimum violated a constraint), ``solves`` (solver calls: a
        step needs more than one when a row outside DAQP's working rows turns out
        violated), ``iterations`` (solver, total), ``fallbacks`` (infeasible with
        state bounds, re-solved without them). A copy: read it again for new
        counts."""
        return dict(zip(("steps", "qp_solves", "solves", "iterations", "fallbacks"),
                        (int(v) for v in self._counts), strict=True))

    @property
    def last(self) -> dict[str, Any]:
        """The last step: ``qp`` (a solver was called), ``active`` (active
        constraints), ``iterations`` and the solver's ``status`` (0 without a QP)."""
        qp, active, iters, status = (int(v) for v in self._last_step)
        return {"qp": bool(qp), "active": active, "iterations": iters, "status": status}

    @property
    def _counts(self) -> np.ndarray:
        return self._bufs.view(F.STATS)

    @property
    def _last_step(self) -> np.ndarray:
        return self._bufs.view(F.LAST)

    @property
    def lqr_gain(self) -> np.ndarray:
        """Gain of the infinite-horizon LQR the unconstrained MPC equals: (3, 6) on the
        error e = x - r, or (3, 9) on (e, mu_prev) with a rate weight; mu = -K e."""
        return self._design.K_lqr.copy()

    @property
    def estimator_gain(self) -> np.ndarray:
        """Kalman gain L (9, 6) of (x, d) on the innovation of (theta, thetadot)."""
        return self._design.L.copy()

    @property
    def dob_estimate(self) -> np.ndarray:
        """The disturbance observer's torque estimate d_hat (3,), N m (zeros without
        ``dob``)."""
        return self._bufs.view(F.DOB_EST).copy()

    @property
    def disturbance(self) -> np.ndarray:
        """Current disturbance estimate (3,): rad/s^2 (feedback-linearized model) or
        N m (linearized)."""
        return self._bufs.view(F.ESTIMATE)[NX:NX + ND].copy()

    def last_qp(self) -> dict[str, np.ndarray]:
        """The QP of the last step in the deviations mu (3N), for checking:
        ``min 1/2 mu' H mu + f' mu`` s.t. ``lo <= A mu <= hi``, and its solution.

        Returns a dict with ``H`` (3N, 3N), ``f``, ``A`` (m, 3N), ``lo``, ``hi`` (m,)
        and ``mu`` (the solution used), ``t`` (N, 3): the first 3N rows of A are
        tau_k - t_k, tau_k = A_k mu + t_k.
        """
        bufs = self._bufs
        H2 = 2.0 * self._design.condensed["H"]
        muu = bufs.view(F.MU_UNC).copy()
        f = -H2 @ muu
        Acon = self._rows.dense(bufs.view(F.TORQUE_GAIN).copy(), self._design.condensed["Gam"])
        # LDP bounds are bounds - A mu_unc
        lo_ldp = bufs.view(F.LDP_LO)
        hi_ldp = bufs.view(F.LDP_HI)
        lo = np.where(lo_ldp <= -DAQP_INF, -np.inf, lo_ldp) + Acon @ muu
        hi = np.where(hi_ldp >= DAQP_INF, np.inf, hi_ldp) + Acon @ muu
        return {"H": H2, "f": f, "A": Acon, "lo": lo, "hi": hi, "mu": bufs.view(F.MU).copy(),
                "t": bufs.view(F.TORQUE_OFFSET).copy()}

    def gains(self) -> dict[str, Any]:
        out = super().gains()
        out["estimator"] = dict(self._design.estimator)
        return out
