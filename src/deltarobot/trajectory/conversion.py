"""Cartesian trajectories in joint space: inverse kinematics and its derivatives.

For the platform centre p(t) with derivatives pd, pdd, pddd (docs/model.md, velocity
kinematics): theta = IK(p), and the joint derivatives arm by arm from the time
derivatives of each arm's loop closure |s_i|^2 = lb^2 (s_i = C_i - B_i,
b_i = dB_i/dtheta_i, b'_i = db_i/dtheta_i, b''_i = -b_i; w, alpha, j: joint speed,
acceleration and jerk of arm i)::

    s_i . s_i' = 0,                     s_i' = pd - b_i w_i
    s_i . s_i'' + |s_i'|^2 = 0,         s_i'' = pdd - b_i alpha_i - b'_i w_i^2
    s_i . s_i''' + 3 s_i' . s_i'' = 0,  s_i''' = pddd - b_i j_i - 3 b'_i w_i alpha_i
                                                 + b_i w_i^3

each solved for its one unknown, whose coefficient is Jq_i = s_i . b_i. This is
thetadot = Jq^-1 Jx pd and thetaddot = J^-1 (pdd - Jdot thetadot) without forming J:
only Jq must be invertible (no arm stretched or folded along its rod), not Jx.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit

from .. import kinematics
from ..arm_geometry import arms
from ..errors import SingularPoseError, UnreachableError

# the compiled kernels, so that one sample is one compiled call
from ..kinematics import ik_kernel
from ..linalg3 import dot3, finite3
from ..robot import P_CONE, DeltaRobot
from ..util import fmt_vector
from .base import Trajectory, TrajectoryError, raise_unreachable, register_joint_view
from .cartesian import compose_one
from .piecewise import pp_eval_one

__all__ = ["JointFromCartesian", "joint_derivatives", "reference_samples"]


@njit(cache=True, error_model="numpy", inline="always")
def _arm_derivs(arm, v, acc, jrk):
    """Joint speed, acceleration and jerk of one arm (an :data:`~..arm_geometry.Arm`)
    from the platform's velocity, acceleration and jerk (module docstring)."""
    s = arm.rod
    b = arm.db
    c = arm.ddb
    jq = dot3(s, b)  # Jq_i
    sbp = dot3(s, c)
    # s_i . s_i' = 0 with s_i' = pd - b_i w_i
    wi = dot3(s, v) / jq
    d1 = (v[0] - b[0] * wi, v[1] - b[1] * wi, v[2] - b[2] * wi)
    # s_i . s_i'' + |s_i'|^2 = 0 with s_i'' = pdd - b_i alpha_i - b'_i w_i^2
    alpha = (dot3(s, acc) - sbp * wi * wi + dot3(d1, d1)) / jq
    d2 = (acc[0] - b[0] * alpha - c[0] * wi * wi, acc[1] - b[1] * alpha - c[1] * wi * wi,
          acc[2] - b[2] * alpha - c[2] * wi * wi)
    jerk = (dot3(s, jrk) - 3.0 * sbp * wi * alpha + jq * wi * wi * wi
            + 3.0 * dot3(d1, d2)) / jq
    return wi, alpha, jerk


@njit(cache=True, error_model="numpy", inline="always")
def _derivs_one(prm, th, cart, n, out):
    """Joint speed, acceleration and jerk of sample n (theta th (3,), cart (4, N, 3))
    into out[:, n, :], arm by arm (module docstring); False where a result is not
    finite (Jq singular: an arm stretched or folded along its rod)."""
    p = (cart[0, n, 0], cart[0, n, 1], cart[0, n, 2])
    v = (cart[1, n, 0], cart[1, n, 1], cart[1, n, 2])
    acc = (cart[2, n, 0], cart[2, n, 1], cart[2, n, 2])
    jrk = (cart[3, n, 0], cart[3, n, 1], cart[3, n, 2])
    a0, a1, a2 = arms(prm, th[0], th[1], th[2], p)
    d0 = _arm_derivs(a0, v, acc, jrk)
    d1 = _arm_derivs(a1, v, acc, jrk)
    d2 = _arm_derivs(a2, v, acc, jrk)
    for i in range(3):
        out[0, n, i] = th[i]
    for k in range(3):
        out[k + 1, n, 0] = d0[k]
        out[k + 1, n, 1] = d1[k]
        out[k + 1, n, 2] = d2[k]
    return finite3(d0) and finite3(d1) and finite3(d2)


@njit(cache=True, error_model="numpy")
def _derivs(prm, theta, cart, out):
    """out (4, n, 3) = theta, thetadot, thetaddot, thetadddot from theta (n, 3) and
    cart (4, n, 3) = p, pd, pdd, pddd. Returns the first index whose result is not
    finite (a singular pose), or -1."""
    for n in range(theta.shape[0]):
        if not _derivs_one(prm, theta[n], cart, n, out):
            return n
    return -1


@njit(cache=True, error_model="numpy", inline="always")
def _ik_derivs1(prm, cart, out):
    """One sample: IK of cart[0, 0] and the derivatives into out (4, 3). Status 0 ok,
    1 unreachable, 2 singular."""
    th = np.empty(3)
    if ik_kernel(prm, cart[0, 0], th) != 0:
        return 1
    if not _derivs_one(prm, th, cart, 0, out.reshape((4, 1, 3))):
        return 2
    return 0


@njit(cache=True, error_model="numpy")
def _joint_pp1(prm, breaks, coef, t, left, out):
    """A piecewise-polynomial Cartesian trajectory in joint space at one time."""
    cart = np.empty((4, 1, 3))
    pp_eval_one(breaks, coef, t, left, 0, cart)
    return _ik_derivs1(prm, cart, out)


@njit(cache=True, error_model="numpy")
def _joint_path1(prm, lb, lc, kinds, sb, par, t, left, out):
    """A path trajectory in joint space at one time."""
    cart = np.empty((4, 1, 3))
    compose_one(lb, lc, kinds, sb, par, t, left, 0, cart)
    return _ik_derivs1(prm, cart, out)


# A trajectory's sample kernel (Trajectory.sample_kernel) -> the kernel that fuses it
# with the inverse kinematics into one compiled call. Written out per sample kernel so
# that numba caches them (a kernel passed as an argument would compile in every process).
_FUSED_JOINT_KERNELS: dict[object, Callable[..., int]] = {
    pp_eval_one: _joint_pp1,
    compose_one: _joint_path1,
}



def joint_derivatives(robot: DeltaRobot, cart: np.ndarray, t: np.ndarray | None = None,
                      *, source: str = "trajectory", out: np.ndarray | None = None
                      ) -> np.ndarray:
    """Joint positions and derivatives (4, n, 3) from Cartesian ones (4, n, 3).

    Parameters
    ----------
    robot : DeltaRobot
    cart : ndarray, shape (4, n, 3)
        p (m), pd (m/s), pdd (m/s^2), pddd (m/s^3).
    t : ndarray (n,), optional
        The times, s, named in error messages.
    out : ndarray (4, n, 3), optional
        Where to write the result.

    Raises
    ------
    UnreachableError
        A point outside the workspace (names the point and the time).
    SingularPoseError
        A pose where J cannot be inverted.
    """
    n = cart.shape[1]
    tt = np.arange(n, dtype=np.float64) if t is None else t
    theta, ok = kinematics.inverse(robot, cart[0], on_unreachable="nan", return_mask=True)
    if not np.all(ok):
        k = int(np.flatnonzero(~np.asarray(ok))[0])
        raise_unreachable(robot, cart[0], k, f"{source} leaves the workspace at t = "
                          f"{tt[k]:.6g} s")
    if out is None:
        out = np.empty((4, n, 3))
    k = _derivs(robot.packed, np.ascontiguousarray(theta), cart, out)
    if k >= 0:
        raise SingularPoseError(
            f"{source} at t = {tt[k]:.6g} s, point {fmt_vector(cart[0, k])} m: the Jacobian is "
            "singular there (Jq: an arm stretched or folded along its rod), so the joint "
            "speeds are not determined")
    return out


class JointFromCartesian(Trajectory):
    """A Cartesian trajectory seen in joint space (rad) through inverse kinematics.

    Parameters
    ----------
    source : Trajectory
        A Cartesian trajectory (platform centre, m).
    robot : DeltaRobot
    check_rate : float
        Hz: the path is checked at this rate and at every breakpoint, at
        construction: outside the actuator limits, beyond the lower arms' reach or
        beyond the ball-joint cone (docs/model.md) is an :class:`UnreachableError` naming
        the point and the time; a singular pose a :class:`SingularPoseError`.
    """

    def __init__(self, source: Trajectory, robot: DeltaRobot, *, check_rate: float = 2000.0):
        if source.space != "cartesian":
            raise TrajectoryError("needs a Cartesian trajectory", source="to_joint",
                                  key="source")
        self._name = f"{source._name} (joint space)"
        self.source = source
        self.robot = robot
        self.space = "joint"
        self.ndof = 3
        self.duration = source.duration
        self.continuity = source.continuity
        self.period = source.period
        t = np.union1d(source.times(check_rate), source.breaks)
        self.check(t)
        self._one = self._one_kernel()

    @property
    def breaks(self) -> np.ndarray:
        return self.source.breaks

    def check(self, t: np.ndarray) -> None:
        """Raise unless every point at the times t (s) is reachable, inside the
        ball-joint cone and not singular."""
        cart = self.source.sample(t)
        c = np.stack(cart)
        joint_derivatives(self.robot, c, t, source=self.source._name)
        _, theta3 = kinematics.passive_angles(self.robot, kinematics.inverse(self.robot, c[0]))
        tilt = np.abs(theta3 - np.pi / 2)
        cone = self.robot.packed[P_CONE]
        over = tilt > cone
        if over.any():
            k, arm = (int(x) for x in np.argwhere(over)[0])
            raise UnreachableError(
                f"{self.source._name} leaves the workspace at t = {t[k]:.6g} s: point "
                f"{fmt_vector(c[0, k])} m tilts rod {arm + 1} by {tilt[k, arm]:.4g} rad out of its "
                f"arm's plane, beyond the ball-joint cone of {cone:.4g} rad",
                index=(k,), arm=arm + 1)

    def _eval(self, t: np.ndarray, out: np.ndarray, left: bool) -> None:
        cart = np.empty((4, t.shape[0], 3))
        self.source._eval(t, cart, left)
        joint_derivatives(self.robot, cart, t, source=self.source._name, out=out)

    def _eval1(self, t: float, out: np.ndarray, left: bool) -> None:
        fn, args = self._one
        if fn is None or fn(*args, t, left, out) != 0:
            super()._eval1(t, out, left)  # general path: raises the named error, if any

    def _one_kernel(self) -> tuple[Callable[..., int] | None, tuple[object, ...]]:
        """The fused one-sample kernel for the source's sample kernel, and its
        arguments; (None, ()) when there is none (sampled in two steps then)."""
        sk = self.source.sample_kernel()
        fused = None if sk is None else _FUSED_JOINT_KERNELS.get(sk.kernel)
        if fused is None or sk is None:
            return None, ()
        return fused, (self.robot.packed, *sk.tables)


register_joint_view(JointFromCartesian)


def reference_samples(traj: Trajectory, robot: DeltaRobot, n: int, ts: float,
                      preview: int, *, source: str = "simulate") -> tuple[np.ndarray, ...]:
    """Joint reference (q, qd, qdd) at the n + preview control instants t = k ts, and
    the Cartesian reference at the n instants; past the end the final point is held.
    `source` names the caller in the error of an unreachable sample."""
    t = np.arange(n + preview) * ts
    tc = np.minimum(t, traj.duration)
    if traj.space == "cartesian":
        cart = np.stack(traj.sample(tc))
        p_all = cart[0]
        # IK and the derivative maps at exactly the samples the loop uses (an unreachable
        # sample raises naming the point and the time)
        q, qd, qdd = joint_derivatives(robot, cart, tc, source=source)[:3]
    else:
        p_all = None
        q, qd, qdd = traj.sample(tc)[:3]
    past = t > traj.duration
    qd[past] = 0.0
    qdd[past] = 0.0
    if p_all is None:
        p_all = kinematics.forward(robot, q)
    return (np.ascontiguousarray(q), np.ascontiguousarray(qd), np.ascontiguousarray(qdd),
            np.ascontiguousarray(p_all[:n]))
