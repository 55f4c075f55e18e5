"""The :class:`Trajectory` interface: a motion of fixed duration, sampled at any time.

A trajectory lives in *joint* space (actuator angles theta, rad) or in *Cartesian*
space (platform centre p, m). ``sample(t)`` is vectorized over ``t``: a scalar time
gives arrays of shape ``(ndof,)``, times of shape ``(...)`` give ``(..., ndof)``.
Every concrete trajectory evaluates in one compiled call per ``sample`` (numba
kernels), so a controller can sample it at its path-update rate (60 to 2000 Hz,
thesis section 4.1) without numpy's per-call overhead.

Derivatives are exact (analytic). ``qddd`` (jerk) is the piecewise jerk: at a
breakpoint where the trajectory is only C1 (see :attr:`Trajectory.continuity`) the
acceleration steps, the true jerk is an impulse there, and ``qddd`` gives the
one-sided value of the adjacent piece.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Literal, NamedTuple, NoReturn

import numpy as np

from .. import kinematics
from ..errors import ConfigError, UnreachableError

if TYPE_CHECKING:
    from ..robot import DeltaRobot

__all__ = ["SampleKernel", "Space", "State", "Trajectory", "TrajectoryError"]

Space = Literal["joint", "cartesian"]


class TrajectoryError(ConfigError):
    """Bad trajectory input: non-increasing times, NaN, limits that cannot be met.

    A :class:`~deltarobot.errors.ConfigError` (so a ``DeltaError`` and a
    ``ValueError``) whose source is the constructor and whose key is the argument.
    """

    def __init__(self, message: str, *, source: str = "trajectory", key: str | None = None):
        super().__init__(message, source=source, key=key)


class State(NamedTuple):
    """A sampled state: positions and their first three time derivatives.

    In joint space: rad, rad/s, rad/s^2, rad/s^3; in Cartesian space: m, m/s,
    m/s^2, m/s^3. Each has shape ``t.shape + (ndof,)``. Unpacks as
    ``q, qd, qdd, qddd = traj.sample(t)``; ``q, qd, qdd = traj.sample(t)[:3]``.
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    qddd: np.ndarray


class SampleKernel(NamedTuple):
    """A trajectory's own compiled evaluation at one time, offered by
    :meth:`Trajectory.sample_kernel` so that other kernels can call it.

    ``kernel(*tables, t, left, n, out)`` (a numba function) writes q, qd, qdd, qddd at
    the time t (s) into ``out[:, n, :]`` (out of shape (4, N, ndof)); `left` selects
    the piece ending at a breakpoint.
    """

    kernel: Any
    tables: tuple[np.ndarray, ...]


# The joint-space view of a Cartesian trajectory (conversion.JointFromCartesian). The
# conversion sits above this module in the package's layers, so it registers itself
# here when the package is imported instead of being imported by to_joint.
_joint_view: Callable[..., Trajectory] | None = None


def register_joint_view(view: Callable[..., Trajectory]) -> None:
    """Set what :meth:`Trajectory.to_joint` builds for a Cartesian trajectory:
    ``view(trajectory, robot, check_rate=...)``."""
    global _joint_view
    _joint_view = view


# relative slack on the time range, so t = duration computed as n / rate is accepted
_T_SLACK = 1e-12


class Trajectory:
    """Base class of every trajectory.

    Subclasses set ``space``, ``ndof``, ``duration``, ``continuity``, ``breaks``
    and implement :meth:`_eval` (and, for speed, :meth:`_eval1` and
    :meth:`sample_kernel`: a Cartesian trajectory whose sample kernel is one of the
    package's is converted to joint space in one compiled call per sample).

    Attributes
    ----------
    space : {"joint", "cartesian"}
        What ``q`` is: actuator angles (rad) or the platform centre (m).
    ndof : int
        Number of coordinates (3 for a delta robot; polynomials take any).
    duration : float
        s; the trajectory is defined on [0, duration].
    continuity : int
        k such that the trajectory is C^k on [0, duration] (1: velocity
        continuous, 2: acceleration continuous too).
    period : float or None
        s, when the trajectory repeats a cycle (``duration`` is a whole number of
        periods); None (the default) when it does not.
    """

    space: Space
    ndof: int
    duration: float
    continuity: int
    period: float | None = None
    _name: str = "trajectory"

    # -- to implement ------------------------------------------------------------
    def _eval(self, t: np.ndarray, out: np.ndarray, left: bool) -> None:
        """Fill out (4, n, ndof) with q, qd, qdd, qddd at the times t (n,) (checked
        to be in [0, duration]); `left`: at a breakpoint use the piece ending there."""
        raise NotImplementedError

    def _eval1(self, t: float, out: np.ndarray, left: bool) -> None:
        """Fill out (4, ndof) at one time t (override with a single compiled call)."""
        full = np.empty((4, 1, self.ndof))
        self._eval(np.array([t]), full, left)
        out[:] = full[:, 0]

    @property
    def breaks(self) -> np.ndarray:
        """Times (s) where the trajectory changes piece, 0 and duration included."""
        return np.array([0.0, self.duration])

    def sample_kernel(self) -> SampleKernel | None:
        """Its compiled one-time evaluation and tables, for kernels that sample it
        inside their own compiled code (the joint-space conversion fuses it with the
        inverse kinematics); None (the default) when it has none."""
        return None

    # -- public API ----------------------------------------------------------------
    def sample(self, t: object, *, side: Literal["right", "left"] = "right",
               outside: Literal["raise", "hold"] = "raise") -> State:
        """Positions and derivatives at the times `t`.

        Parameters
        ----------
        t : float or array_like, shape (...)
            Times, s, in [0, duration].
        side : {"right", "left"}
            At a breakpoint, use the piece that starts there (default) or the one
            that ends there (for one-sided limits).
        outside : {"raise", "hold"}
            A time outside [0, duration]: raise :class:`TrajectoryError`, or hold the
            nearest end (position held, velocity, acceleration and jerk zero; only
            for a trajectory that starts and ends at rest).

        Returns
        -------
        State
            ``(q, qd, qdd, qddd)``, each of shape ``t.shape + (ndof,)``.
        """
        T = self.duration
        if (type(t) is float or type(t) is int) and 0.0 <= t <= T:  # one time: fast path
            one = np.empty((4, self.ndof))
            self._eval1(float(t), one, side == "left")
            return State(one[0], one[1], one[2], one[3])
        arr = np.asarray(t, dtype=np.float64)
        tt, held = self._check_times(arr.reshape(-1), outside)
        out = np.empty((4, tt.shape[0], self.ndof))
        self._eval(tt, out, side == "left")
        if held is not None:
            out[1:, held, :] = 0.0
        sh = arr.shape + (self.ndof,)
        return State(out[0].reshape(sh), out[1].reshape(sh), out[2].reshape(sh),
                     out[3].reshape(sh))

    def sample_into(self, t: float, out: np.ndarray, *, left: bool = False) -> np.ndarray:
        """One time into a caller's buffer: the allocation-free form for control loops.

        Parameters
        ----------
        t : float
            s, in [0, duration] (outside: :class:`TrajectoryError`).
        out : ndarray, shape (4, ndof), float64, C-contiguous
            Receives q, qd, qdd, qddd as its rows.
        left : bool
            At a breakpoint, use the piece ending there.

        Returns
        -------
        out
        """
        if out.shape != (4, self.ndof) or out.dtype != np.float64:
            raise TrajectoryError(f"must be a float64 array of shape (4, {self.ndof}), not "
                                  f"{out.dtype} {out.shape}", source=self._name, key="out")
        tf = float(t)
        if 0.0 <= tf <= self.duration:
            self._eval1(tf, out, left)
        else:  # raises unless within the rounding slack of an end
            s = self.sample(np.array([tf]), side="left" if left else "right")
            for k in range(4):
                out[k] = s[k][0]
        return out

    def positions(self, t: object) -> np.ndarray:
        """q alone at the times `t` (array_like (...), s, in [0, duration]), shape
        ``t.shape + (ndof,)``: :meth:`sample` without the derivatives, for long
        samplings of the path (piecewise polynomials evaluate only the value)."""
        arr = np.asarray(t, dtype=np.float64)
        tt, _ = self._check_times(arr.reshape(-1), "raise")
        out = np.empty((tt.shape[0], self.ndof))
        self._eval_positions(tt, out)
        return out.reshape(arr.shape + (self.ndof,))

    def _eval_positions(self, t: np.ndarray, out: np.ndarray) -> None:
        """Fill out (n, ndof) with q at the checked times t (n,); override where the
        value alone is cheaper than :meth:`_eval`."""
        full = np.empty((4, t.shape[0], self.ndof))
        self._eval(t, full, False)
        out[:] = full[0]

    def __call__(self, t: object) -> State:
        """Same as :meth:`sample`."""
        return self.sample(t)

    def times(self, rate: float) -> np.ndarray:
        """Sample times at a path-update rate: k / rate for k = 0, 1, ... up to the
        duration, the end time included (appended if it is not on the grid), s.

        Parameters
        ----------
        rate : float
            Hz, > 0 (the thesis' path-update rates are 60 to 2000 Hz).
        """
        if not (isinstance(rate, int | float) and math.isfinite(rate) and rate > 0):
            raise TrajectoryError(f"= {rate!r} Hz must be a finite number > 0",
                                  source=self._name, key="rate")
        n = int(math.floor(self.duration * rate * (1 + 1e-12))) + 1
        if n > 50_000_000:
            raise TrajectoryError(
                f"= {rate!r} Hz gives {n} samples over {self.duration:g} s; valid: at most "
                "5e7 samples", source=self._name, key="rate")
        t = np.arange(n) / float(rate)
        t = t[t <= self.duration]
        if self.duration - t[-1] > 1e-12 * max(1.0, self.duration):
            t = np.append(t, self.duration)
        else:
            t[-1] = min(t[-1], self.duration)
        return t

    def at_rate(self, rate: float) -> tuple[np.ndarray, State]:
        """``(t, state)``: the trajectory sampled at `rate` Hz (see :meth:`times`)."""
        t = self.times(rate)
        return t, self.sample(t)

    def to_joint(self, robot: DeltaRobot, *, check_rate: float = 2000.0) -> Trajectory:
        """This trajectory in joint space for `robot`.

        A joint trajectory is returned unchanged. A Cartesian one is converted by
        inverse kinematics, qd = J^-1 pd and qdd = J^-1 (pdd - Jdot qd) (and the
        jerk from the third derivative of the loop closure); see
        :class:`~deltarobot.trajectory.conversion.JointFromCartesian`. The path is
        checked for reachability at `check_rate` Hz and at every breakpoint: an
        unreachable point raises :class:`~deltarobot.errors.UnreachableError` naming
        the point and the time.
        """
        if self.space == "joint":
            return self
        if _joint_view is None:  # the package's __init__ imports conversion, which registers
            raise RuntimeError("deltarobot.trajectory.conversion was not imported")
        return _joint_view(self, robot, check_rate=check_rate)

    @property
    def start(self) -> np.ndarray:
        """q at t = 0, shape (ndof,)."""
        return self.sample(0.0).q

    @property
    def end(self) -> np.ndarray:
        """q at t = duration, shape (ndof,)."""
        return self.sample(self.duration).q

    def __repr__(self) -> str:
        return (f"<{type(self).__name__} {self.space} ndof={self.ndof} "
                f"duration={self.duration:.6g} s C{self.continuity}>")

    # -- helpers -------------------------------------------------------------------
    def _check_times(self, t: np.ndarray, outside: str) -> tuple[np.ndarray, np.ndarray | None]:
        """Validated contiguous times (a copy where a rounding slack is clamped) and the
        mask of held samples for outside="hold" (else None)."""
        T = self.duration
        if t.size == 0 or (t.min() >= 0.0 and t.max() <= T):
            return np.ascontiguousarray(t), None
        if np.isnan(t).any():
            k = int(np.flatnonzero(np.isnan(t))[0])
            raise TrajectoryError(f"t[{k}] is NaN; valid: times in [0, {T:.6g}] s",
                                  source=self._name, key="t")
        slack = _T_SLACK * max(1.0, T)
        near = (t >= -slack) & (t <= T + slack)
        if outside == "hold":
            if not self._at_rest_ends():
                raise TrajectoryError(
                    "outside='hold' needs a trajectory that starts and ends at rest",
                    source=self._name, key="outside")
            return np.clip(t, 0.0, T), ~near
        if outside != "raise":
            raise TrajectoryError(f"= {outside!r}; valid: 'raise' or 'hold'",
                                  source=self._name, key="outside")
        if not near.all():
            k = int(np.flatnonzero(~near)[0])
            raise TrajectoryError(
                f"t = {float(t[k])!r} s (index {k}) is outside the trajectory; valid: "
                f"[0, {T:.6g}] s (or outside='hold')", source=self._name, key="t")
        return np.clip(t, 0.0, T), None

    def _at_rest_ends(self) -> bool:
        s = np.empty((4, 2, self.ndof))
        self._eval(np.array([0.0, self.duration]), s, False)
        return bool(np.all(np.abs(s[1:3]) <= 1e-12 * (1.0 + np.abs(s[0]).max())))


def as_vector(x: object, name: str, source: str, ndof: int | None = None) -> np.ndarray:
    """`x` as a finite float64 vector (ndof,), else a TrajectoryError naming it."""
    a = np.atleast_1d(np.asarray(x, dtype=np.float64))
    if a.ndim != 1 or (ndof is not None and a.shape[0] != ndof):
        want = f"({ndof},)" if ndof is not None else "(ndof,)"
        raise TrajectoryError(f"must be a scalar or a vector of shape {want}, got shape "
                              f"{a.shape}", source=source, key=name)
    if not np.isfinite(a).all():
        k = int(np.flatnonzero(~np.isfinite(a))[0])
        raise TrajectoryError(f"[{k}] = {float(a[k])!r} is not finite; valid: finite numbers",
                              source=source, key=name)
    return a


def raise_unreachable(robot: DeltaRobot, points: np.ndarray, k: int, what: str) -> NoReturn:
    """Raise the :class:`~deltarobot.errors.UnreachableError` of ``points[k]`` (m)
    with `what` (which point, at what time) in front of the kinematics' message."""
    try:
        kinematics.inverse(robot, points[k])
    except UnreachableError as exc:
        raise UnreachableError(f"{what}: {exc}", index=(k,), arm=exc.arm) from None
    raise UnreachableError(f"{what}: the point {points[k].tolist()} m is unreachable",
                           index=(k,))


def check_actuator_range(robot: DeltaRobot, theta: np.ndarray,
                         where: Callable[[int], str]) -> None:
    """Raise :class:`~deltarobot.errors.UnreachableError` at the first sample of
    `theta` (n, 3), rad, outside the robot's actuator range; ``where(k)`` says which
    sample k it is (put before the angle and the range in the message)."""
    lim = robot.limits
    out = (theta < lim.theta_min) | (theta > lim.theta_max)
    if out.any():
        k, arm = (int(x) for x in np.argwhere(out)[0])
        raise UnreachableError(
            f"{where(k)}: theta{arm + 1} = {theta[k, arm]:.6g} rad, outside "
            f"[{lim.theta_min:.6g}, {lim.theta_max:.6g}] rad", index=(k,), arm=arm + 1)


def as_positive(x: object, name: str, source: str, *, allow_inf: bool = False) -> float:
    """`x` as a float > 0 (finite unless allow_inf), else a TrajectoryError."""
    try:
        v = float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise TrajectoryError(f"= {x!r} must be a number > 0", source=source, key=name) from None
    if not (v > 0) or (math.isinf(v) and not allow_inf):
        valid = "(0, inf]" if allow_inf else "(0, inf)"
        raise TrajectoryError(f"= {x!r} is out of range; valid: {valid}", source=source, key=name)
    return v
