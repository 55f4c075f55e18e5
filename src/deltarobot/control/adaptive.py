"""Passivity-based adaptive control (Slotine-Li) with parameter projection.

The law, with ``e = q_d - theta``, ``edot = qd_d - thetadot`` (measured angles, the
loop's speed estimate)::

    s      = edot + Lambda e                       sliding variable
    qd_r   = qd_d + Lambda e,   qdd_r = qdd_d + Lambda edot
    u      = Y_r phi_hat + K_D s,    Y_r = Y_r(theta, thetadot, qd_r, qdd_r; qd_d)
    phi_hat <- Proj[phi_hat + ts Gamma Y_r^T s]     (box projection, Gamma diagonal)

``Y_r phi = M(theta) qdd_r + C(theta, thetadot) qd_r + G(theta) + F(qd_d)`` is
:func:`~deltarobot.regressor.passivity_regressor`: the model is linear in its base
parameters phi (:mod:`deltarobot.regressor`: Ia, gA, mp (, mb), Fv1..3, Fc1..3), and C
is the Christoffel-symbol factorization of the bias, obtained from the model's
virtual-work form by polarization of its quadratic velocity terms, so that
``Mdot - 2 C`` is skew-symmetric.

**Stability** (continuous time, the plant in the model's class with true parameters
phi, ``phi~ = phi_hat - phi``): the closed loop is ``M sdot + C s + K_D s = -Y_r phi~``
and ``V = (s^T M s + phi~^T Gamma^-1 phi~) / 2`` gives ``Vdot = -s^T K_D s`` (the skew
property cancels ``s^T (Mdot - 2 C) s / 2``); projection onto a box containing phi
with diagonal Gamma only removes components that would increase ``phi~^T Gamma^-1
phi~``, so ``Vdot <= -s^T K_D s``: s -> 0, hence e -> 0 (``edot + Lambda e = s``), with
bounded estimates inside their physical bounds. The friction columns are evaluated at
the reference speed qd_d rather than the measured one (desired-compensation variant,
Sadegh and Horowitz): the Coulomb term then does not chatter on the encoder noise, and
the difference ``F(thetadot) - F(qd_d)`` is a Lipschitz (viscous) or bounded (Coulomb)
perturbation that K_D dominates near the reference.

**Discrete time** as the other laws: the command reaches the drive after the compute
delay and is held for a sample, so the feed-forward (qd_d in the friction and qdd_d)
is taken ``lead`` samples ahead (default 1.5); the update is forward Euler over ts.

**Estimated parameters** (option ``adapt``): ``"payload"`` (mp, the mass moving with
the platform: bounds payload in [0, payload_max]), ``"viscous"`` (Fv1..3 in
[0, viscous_max]) and ``"coulomb"`` (Fc1..3 in [0, coulomb_max]); the arm parameters
(Ia, gA, mb) stay at the model's values. The estimates start at the controller's model
(the scenario's ``[model]``).

**Gains** by the rule of :func:`~.base.default_bandwidth`: both poles of the error
dynamics at ``-wn`` at the workspace centre: ``Lambda = wn``, ``K_D = J wn`` (J the
diagonal of M there), i.e. the PD of computed torque. Adaptation gains: ``Gamma_j =
rate * mean(K_D) / y_j^2`` with y_j the size of column j of the regressor, so that an
error in parameter j decays at about ``rate`` (1/s) while its column is excited
(quasi-static ``s ~ K_D^-1 Y_r phi~``). With a ``reference`` (a scenario passes its
trajectory) y_j is the column's RMS along it, ``y_j^2 = mean_t sum_i Y_ij^2``, and the
default rate is ``wn / 2`` (50/s at 1 kHz); without one, y_j is a size at rest
(``g |J_z|`` for mp, 1 rad/s for Fv, 1 for Fc) and the default rate 0.3/s. A fast
motion excites the columns far beyond their size at rest: on the 0.40 s pick cycle of
rl5-1450 the payload column's RMS is 29 against ``g |J_z|`` = 1.4, the speed
columns' 2.3-4.2 rad/s. The quasi-static rate is only a scale: measured on the
default scenario's cycle (reduced model, 0-3 kg carried, 0.9 kg assumed), gains
scaled along the reference settle within one or two cycles at 50-100/s, and at
200/s and above the estimates swing within a cycle and the error grows (bursting);
hence the default's factor 4 below that.

The compiled law (:func:`adaptive_kernel`, kind :data:`KIND_ADAPTIVE`) keeps phi_hat in
its state vector; :class:`Adaptive` runs the same kernel from Python.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numba import njit

from ..dynamics import ST_OK
from ..errors import DeltaError, InputError
from ..regressor import base_parameters, parameter_names, passivity_regressor_kernel
from ..robot import P_EPS, P_FS, P_VS, DeltaRobot
from .base import CompiledLaw, Controller, default_bandwidth, nominal_inertia
from .gains import gain_vector
from .window import ahead

__all__ = ["ADAPT_GROUPS", "KIND_ADAPTIVE", "Adaptive", "adaptive_kernel"]

KIND_ADAPTIVE = 5  #: the law kind of :func:`~deltarobot.control.laws.law_kernel`
ADAPT_GROUPS = ("payload", "viscous", "coulomb")  #: what ``adapt`` may name

PMAX = 10  #: the most base parameters (exact rods, with friction)
#: Offsets in the parameter vector ``cp``
AP_LAMBDA, AP_KD, AP_LEAD, AP_TS, AP_NP = 0, 3, 6, 7, 8
AP_GAMMA, AP_LO, AP_HI = 10, 10 + PMAX, 10 + 2 * PMAX
AP_SIZE = 10 + 3 * PMAX
#: Offsets in the state vector ``cs``: phi_hat, then Y_r of the last step (3 x PMAX,
#: scratch the kernel overwrites each step)
AS_PHI, AS_Y = 0, PMAX
AS_SIZE = PMAX + 3 * PMAX


@njit(cache=True, error_model="numpy")
def adaptive_kernel(rprm, cp, cs, theta, thetadot, qw, qdw, qddw, out):
    """The command (3,) of the adaptive law into `out` and one update of phi_hat in
    `cs` (module docstring); returns 0 or the regressor's ST_* status (then neither
    `out` nor phi_hat is written)."""
    lead = cp[AP_LEAD]
    ts = cp[AP_TS]
    npar = int(cp[AP_NP])
    vd = ahead(qdw, lead)
    ad = ahead(qddw, lead)
    lam0, lam1, lam2 = cp[AP_LAMBDA], cp[AP_LAMBDA + 1], cp[AP_LAMBDA + 2]
    e0, e1, e2 = qw[0, 0] - theta[0], qw[0, 1] - theta[1], qw[0, 2] - theta[2]
    d0, d1, d2 = qdw[0, 0] - thetadot[0], qdw[0, 1] - thetadot[1], qdw[0, 2] - thetadot[2]
    s = (d0 + lam0 * e0, d1 + lam1 * e1, d2 + lam2 * e2)
    qd_r = (qdw[0, 0] + lam0 * e0, qdw[0, 1] + lam1 * e1, qdw[0, 2] + lam2 * e2)
    qdd_r = (ad[0] + lam0 * d0, ad[1] + lam1 * d1, ad[2] + lam2 * d2)
    y = cs[AS_Y:AS_Y + 3 * PMAX].reshape((3, PMAX))
    st = passivity_regressor_kernel(rprm, (theta[0], theta[1], theta[2]),
                                    (thetadot[0], thetadot[1], thetadot[2]), qd_r, qdd_r,
                                    vd, y)
    if st != ST_OK:
        return st
    fs = rprm[P_FS]
    for i in range(3):
        u = cp[AP_KD + i] * s[i]
        for j in range(npar):
            u += y[i, j] * cs[AS_PHI + j]
        if fs != 0.0:  # the model's Stribeck term, not in the regressor: known, fixed
            w = vd[i]
            r = w / rprm[P_VS]
            u += fs * math.exp(-r * r) * math.tanh(w / rprm[P_EPS])
        out[i] = u
    for j in range(npar):
        gam = cp[AP_GAMMA + j]
        if gam > 0.0:
            g = y[0, j] * s[0] + y[1, j] * s[1] + y[2, j] * s[2]
            v = cs[AS_PHI + j] + ts * gam * g
            cs[AS_PHI + j] = min(max(v, cp[AP_LO + j]), cp[AP_HI + j])
    return ST_OK


def _positive(x: Any, name: str, unit: str, allow_zero: bool = False) -> float:
    ok = isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
    if not ok or x < 0 or (x == 0 and not allow_zero):
        raise InputError(f"{name} = {x!r} {unit}; valid: a finite number "
                         + (">= 0" if allow_zero else "> 0"))
    return float(x)


class Adaptive(Controller):
    """Slotine-Li adaptive control estimating payload and friction online (module doc).

    Parameters
    ----------
    robot : DeltaRobot
        The controller's model: the estimates start at its parameters.
    ts : float
        Sample period, s.
    wn : float, optional
        Bandwidth, rad/s (default :func:`~.base.default_bandwidth`): ``Lambda = wn``,
        ``K_D = J wn``.
    lam, kd : float or (3,), optional
        Override Lambda (1/s) and K_D (N m s/rad).
    lead : float
        Samples by which the feed-forward leads (default 1.5, as computed torque).
    adapt : sequence of {"payload", "viscous", "coulomb"}
        What is estimated online (default all three; empty: a fixed-model
        passivity-based law).
    adaptation_rate : float, optional
        1/s: the decay rate the adaptation gains are scaled for (default wn / 2
        with a `reference`, 0.3 without; module docstring).
    gamma : (P,) array_like, optional
        The adaptation gains themselves (units of phi^2 / (N m rad/s s)), in the order
        of :func:`~deltarobot.regressor.parameter_names`; overrides adapt and
        adaptation_rate.
    payload_max : float
        Upper bound of the payload estimate, kg (default 5).
    viscous_max, coulomb_max : float, optional
        Upper bounds of the friction estimates, N m s/rad and N m (default 4 times the
        model's values).
    """

    name = "adaptive"
    kind = KIND_ADAPTIVE

    def __init__(self, robot: DeltaRobot, ts: float = 1e-3, *, wn: float | None = None,
                 lam: Any = None, kd: Any = None, lead: float = 1.5,
                 adapt: Sequence[str] = ADAPT_GROUPS, adaptation_rate: float | None = None,
                 gamma: Any = None, payload_max: float = 5.0,
                 viscous_max: float | None = None,
                 coulomb_max: float | None = None, reference: Any = None) -> None:
        super().__init__(robot, ts)
        self.wn = _positive(wn, "wn", "rad/s") if wn is not None else default_bandwidth(ts)
        j = nominal_inertia(robot)
        self.lam = gain_vector(lam if lam is not None else self.wn, "lam")
        self.kd = gain_vector(kd if kd is not None else j * self.wn, "kd")
        if not (isinstance(lead, int | float) and math.isfinite(lead) and 0 <= lead <= 50):
            raise InputError(f"lead = {lead!r} samples; valid: a number in [0, 50]")
        self.lead = float(lead)
        self.preview = int(math.ceil(self.lead))
        if isinstance(adapt, str) or not all(a in ADAPT_GROUPS for a in adapt):
            raise InputError(f"adapt = {adapt!r}; valid: a list of names from "
                             f"{', '.join(ADAPT_GROUPS)}")
        self.adapt = [a for a in ADAPT_GROUPS if a in adapt]
        if reference is not None and not (hasattr(reference, "sample")
                                          and hasattr(reference, "duration")):
            raise InputError(f"reference = {reference!r}; valid: a trajectory (an object "
                             "with sample() and duration), or None")
        self._reference = reference
        self.adaptation_rate = (_positive(adaptation_rate, "adaptation_rate", "1/s")
                                if adaptation_rate is not None
                                else (0.5 * self.wn if reference is not None else 0.3))
        fr = robot.friction
        self.payload_max = _positive(payload_max, "payload_max", "kg", allow_zero=True)
        if self.payload_max < robot.masses.payload:
            raise InputError(f"payload_max = {payload_max!r} kg; valid: at least the model's "
                             f"payload {robot.masses.payload:g} kg")
        self.viscous_max = (_positive(viscous_max, "viscous_max", "N m s/rad", True)
                            if viscous_max is not None else 4.0 * fr.viscous)
        self.coulomb_max = (_positive(coulomb_max, "coulomb_max", "N m", True)
                            if coulomb_max is not None else 4.0 * fr.coulomb)
        self.parameter_names = parameter_names(robot, True)
        self.phi0 = base_parameters(robot, True)
        npar = len(self.phi0)
        lo, hi = self.phi0.copy(), self.phi0.copy()
        mp_empty = robot.platform_mass - robot.masses.payload
        idx = {n: i for i, n in enumerate(self.parameter_names)}
        lo[idx["mp"]], hi[idx["mp"]] = mp_empty, mp_empty + self.payload_max
        for k in (1, 2, 3):
            lo[idx[f"Fv{k}"]], hi[idx[f"Fv{k}"]] = 0.0, max(self.viscous_max, fr.viscous)
            lo[idx[f"Fc{k}"]], hi[idx[f"Fc{k}"]] = 0.0, max(self.coulomb_max, fr.coulomb)
        if gamma is not None:
            g = np.asarray(gamma, dtype=np.float64)
            if g.shape != (npar,) or not np.all(np.isfinite(g)) or np.any(g < 0):
                raise InputError(f"gamma = {gamma!r}; valid: {npar} finite values >= 0 in "
                                 f"the order {', '.join(self.parameter_names)}")
            self.gamma = g.copy()
        else:
            self.gamma = self._default_gamma(idx)
        self.phi_min, self.phi_max = lo, hi
        self._cp = np.zeros(AP_SIZE)
        self._cp[AP_LAMBDA:AP_LAMBDA + 3] = self.lam
        self._cp[AP_KD:AP_KD + 3] = self.kd
        self._cp[AP_LEAD] = self.lead
        self._cp[AP_TS] = self.ts
        self._cp[AP_NP] = npar
        self._cp[AP_GAMMA:AP_GAMMA + npar] = self.gamma
        self._cp[AP_LO:AP_LO + npar] = lo
        self._cp[AP_HI:AP_HI + npar] = hi
        self._cs = np.zeros(AS_SIZE)
        self._out = np.empty(3)
        self.reset()

    def _default_gamma(self, idx: dict[str, int]) -> np.ndarray:
        """Gamma_j = rate mean(K_D) / y_j^2 (module docstring)."""
        scale = self.adaptation_rate * float(np.mean(self.kd))
        y2 = self.column_sizes() ** 2
        g = np.zeros(len(self.phi0))
        on = {"mp"} if "payload" in self.adapt else set()
        for k in (1, 2, 3):
            if "viscous" in self.adapt:
                on.add(f"Fv{k}")
            if "coulomb" in self.adapt:
                on.add(f"Fc{k}")
        for name in on:
            j = idx[name]
            g[j] = scale / y2[j] if y2[j] > 0.0 else 0.0  # a column the motion never excites
        return g

    def column_sizes(self) -> np.ndarray:
        """The sizes y_j (P,) the adaptation gains are scaled by (module docstring):
        along the `reference` if there is one, else at rest; units of torque / phi_j."""
        from .. import kinematics, workspace
        from ..regressor import regressor

        ref = self._reference
        if ref is not None:
            from ..trajectory.conversion import reference_samples

            # at the control period, or at 20000 instants spread over a longer reference
            n, dt = max(2, int(math.ceil(ref.duration / self.ts)) + 1), self.ts
            if n > 20000:
                n, dt = 20000, ref.duration / 19999
            q, qd, qdd, _ = reference_samples(ref, self.robot, n, dt, 0, source="adaptive")
            y = regressor(self.robot, q, qd, qdd)
            return np.asarray(np.sqrt(np.mean(np.sum(y * y, axis=-2), axis=0)))
        theta_c = kinematics.inverse(self.robot, workspace.usable_cylinder(self.robot).centre)
        jz = np.abs(kinematics.jacobian(self.robot, theta_c)[2]).mean()
        out = np.zeros(len(self.phi0))
        for j, name in enumerate(self.parameter_names):
            # g |J_z| for mp; y = 1 rad/s for Fv, 1 for Fc; the arm columns not adapted
            out[j] = self.robot.gravity * jz if name == "mp" else 1.0
        return out

    def reset(self, theta: np.ndarray | None = None) -> None:
        """Estimates back to the model's parameters."""
        self._cs[:] = 0.0
        self._cs[AS_PHI:AS_PHI + len(self.phi0)] = self.phi0

    def compute(self, theta: np.ndarray, thetadot: np.ndarray, q_ref: np.ndarray,
                qd_ref: np.ndarray, qdd_ref: np.ndarray) -> np.ndarray:
        st = adaptive_kernel(self.robot.packed, self._cp, self._cs, theta, thetadot, q_ref,
                             qd_ref, qdd_ref, self._out)
        if st != 0:
            raise DeltaError(f"{self.name}: the model cannot be evaluated at theta = "
                             f"{np.round(theta, 6).tolist()} rad (status {st}: singular or "
                             "unassembled pose)")
        return self._out.copy()

    def compiled_law(self) -> CompiledLaw:
        """This law for a compiled closed loop (its state, phi_hat, is the controller's
        own)."""
        return CompiledLaw(self.kind, self.robot.packed, self._cp, self._cs)

    @property
    def phi_hat(self) -> np.ndarray:
        """The current estimates (P,), in the order of :attr:`parameter_names`, SI."""
        return self._cs[AS_PHI:AS_PHI + len(self.phi0)].copy()

    def estimates(self) -> dict[str, float]:
        """The current estimates by name, with ``"payload"`` (kg): mp minus the
        model's empty platform mass."""
        out = dict(zip(self.parameter_names, self.phi_hat.tolist(), strict=True))
        out["payload"] = out["mp"] - (self.robot.platform_mass - self.robot.masses.payload)
        return out

    def gains(self) -> dict[str, Any]:
        out = super().gains()
        out.pop("phi0", None)
        out.pop("parameter_names", None)
        out["gamma"] = dict(zip(self.parameter_names, self.gamma.tolist(), strict=True))
        out["gains_scaled_along_reference"] = self._reference is not None
        out.pop("phi_min", None)
        out.pop("phi_max", None)
        return out
