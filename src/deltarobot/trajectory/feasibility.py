"""Can the motors do it? Joint speeds, torques and voltages along a trajectory.

Along the trajectory (converted to joint space), at a fine time grid plus both
sides of every breakpoint:

- torque tau = M thetaddot + V thetadot + G (rigid body, :mod:`deltarobot.dynamics`)
  + friction (:func:`deltarobot.actuators.friction_torque`), against
  (1 - margin) times the joint torque limit: the drive's current limit
  min(current_max, torque_max / (eta Kr Km)) expressed as torque, or
  ``[limits] torque_max`` for a robot without actuator; the margin keeps a reserve
  for feedback (20 % by default);
- speed |thetadot| against the joint speed limit speed_max / Kr;
- voltage |v| = |Ra i + Kb Kr thetadot| (steady armature equation, i = tau / (eta
  Kr Km); the inductive term La di/dt is left out: it needs the torque's time
  derivative) against voltage_max;
- heating: the RMS joint torque over the trajectory (repeated without pause)
  against the continuous torque eta Kr Km current_rated (the standstill rating:
  optimistic at speed). Reported always; counted in ``ok`` only with
  ``thermal=True``, since a single motion may exceed it without overheating.

:func:`min_cycle_time` finds the shortest pick-and-place cycle the motors allow by
bisection over the cycle time (the path and the shape of the time law fixed, so
every time scales together).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import actuators, dynamics
from ..robot import DeltaRobot
from .base import Trajectory, TrajectoryError, as_positive, check_actuator_range
from .cartesian import Law
from .pick_place import Corners, cycle_centre, pick_and_place

__all__ = ["Feasibility", "MinCycle", "check", "min_cycle_time"]

_KINDS = ("torque", "speed", "voltage", "rms torque")
_UNITS = {"torque": "N m", "speed": "rad/s", "voltage": "V", "rms torque": "N m"}


@dataclass(frozen=True)
class Feasibility:
    """What a trajectory asks of the motors, and whether they can give it.

    Attributes
    ----------
    ok : bool
        Every checked ratio <= 1.
    limiting : str
        The binding checked quantity (the largest ratio): "torque", "speed",
        "voltage" or, with thermal=True, "rms torque".
    ratios : dict
        Demand over the allowed value for each quantity that has a limit (torque
        against (1 - margin) torque_max; "rms torque" against the continuous rating).
    checked : tuple of str
        The quantities that count in `ok` and `limiting`.
    peaks : dict
        Peak |torque| (N m), |speed| (rad/s), |voltage| (V); "rms torque": the
        largest RMS joint torque over the trajectory (N m).
    limits : dict
        Allowed values: torque (N m, after the margin), speed (rad/s), voltage (V),
        rms torque (N m, continuous).
    worst : dict
        For each quantity, (time s, arm 1-3) of its peak (for "rms torque" the time
        is the duration).
    margin : float
    t, theta, thetadot, thetaddot, tau, tau_friction, voltage : ndarray
        The samples (n,) and (n, 3): s, rad, rad/s, rad/s^2, N m (total), N m
        (friction part), V (NaN-free; zeros without an actuator).
    """

    ok: bool
    limiting: str
    ratios: dict[str, float]
    checked: tuple[str, ...]
    peaks: dict[str, float]
    limits: dict[str, float]
    worst: dict[str, tuple[float, int]]
    margin: float
    t: np.ndarray = field(repr=False)
    theta: np.ndarray = field(repr=False)
    thetadot: np.ndarray = field(repr=False)
    thetaddot: np.ndarray = field(repr=False)
    tau: np.ndarray = field(repr=False)
    tau_friction: np.ndarray = field(repr=False)
    voltage: np.ndarray = field(repr=False)

    def to_dict(self) -> dict[str, object]:
        """The verdict and figures (not the samples) as plain JSON-ready values; SI
        units as in the attributes (``units`` names them); a limit that is infinite
        is None."""
        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {
            "ok": bool(self.ok), "limiting": self.limiting, "margin": float(self.margin),
            "checked": list(self.checked),
            "ratios": {k: num(v) for k, v in self.ratios.items()},
            "peaks": {k: num(v) for k, v in self.peaks.items()},
            "limits": {k: num(v) for k, v in self.limits.items()},
            "worst": {k: {"t_s": float(t), "arm": int(a)} for k, (t, a) in self.worst.items()},
            "units": {k: _UNITS[k] for k in self.peaks},
        }

    def summary(self) -> str:
        """One line per checked quantity: peak, limit, ratio, where."""
        units = _UNITS
        lines = []
        for k in _KINDS:
            if k in self.peaks:
                lim = self.limits.get(k, math.inf)
                r = self.ratios.get(k)
                t, arm = self.worst[k]
                rs = f"{100 * r:5.1f} %" if r is not None else "  no limit"
                where = (f"arm {arm}, t = {t:.4f} s" if k != "rms torque"
                         else f"arm {arm}, repeated{'' if k in self.checked else ', not checked'}")
                word = "rms" if k == "rms torque" else "peak"
                lines.append(f"{k.split()[-1]:8s} {word:4s} {self.peaks[k]:9.4g} {units[k]:5s} "
                             f"limit {lim:9.4g} {units[k]:5s} {rs}  ({where})")
        verdict = "feasible" if self.ok else f"NOT feasible: {self.limiting} limit exceeded"
        lines.append(f"{verdict} (torque margin {100 * self.margin:.0f} %)")
        return "\n".join(lines)


def _times(traj: Trajectory, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """Fine grid plus both sides of every breakpoint: (t, left flag)."""
    grid = traj.times(rate)
    b = traj.breaks
    t = np.concatenate([grid, b, b])
    left = np.concatenate([np.zeros(grid.size + b.size, bool), np.ones(b.size, bool)])
    order = np.argsort(t, kind="stable")
    return t[order], left[order]


def _states(jt: Trajectory, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """The check's instants t (n,) and the joint trajectory's position, speed and
    acceleration there (3, n, 3): a breakpoint's left-hand limit on its second copy."""
    t, left = _times(jt, rate)
    st = np.empty((3, t.size, 3))
    for flag in (False, True):
        sel = left == flag
        if sel.any():
            s = jt.sample(t[sel], side="left" if flag else "right")
            for k in range(3):
                st[k][sel] = s[k]
    return t, st


def check(robot: DeltaRobot, traj: Trajectory, *, payload: float | None = None,
          margin: float = 0.2, rate: float | None = None, thermal: bool = False
          ) -> Feasibility:
    """Check a trajectory against the robot's torque, speed and voltage limits.

    Parameters
    ----------
    robot : DeltaRobot
    traj : Trajectory
        Joint or Cartesian (converted with ``to_joint``: unreachable points raise
        UnreachableError naming the point and time).
    payload : float, optional
        kg carried by the platform (default: the robot's own).
    margin : float
        Fraction of the torque limit kept in reserve, in [0, 1): |tau| must stay
        below (1 - margin) torque_max (default 0.2).
    rate : float, optional
        Sampling rate, Hz (default: 400 samples over the duration, at least 2 kHz).
    thermal : bool
        Also require the RMS torque (the trajectory repeated) within the continuous
        rating (default False: reported, not counted).

    Returns
    -------
    Feasibility
    """
    src = "check"
    m = float(margin)
    if not (0.0 <= m < 1.0):
        raise TrajectoryError(f"= {margin!r}; valid: [0, 1)", source=src, key="margin")
    if payload is not None:
        robot = robot.with_payload(float(payload))
    jt = traj.to_joint(robot)
    r = max(2000.0, 400.0 / jt.duration) if rate is None else as_positive(rate, "rate", src)
    from ..memo import SAMPLES

    # the samples depend on the trajectory alone (the entry holds it: no other object
    # can have its id while it is stored); the report gets its own copies
    _, t, st = SAMPLES.get(f"feasibility {id(jt)} {r!r}", lambda: (jt, *_states(jt, r)))
    t, st = t.copy(), st.copy()
    theta, w, alpha = st[0], st[1], st[2]
    if traj.space == "joint":  # (Cartesian ones were checked by to_joint)
        check_actuator_range(robot, theta, lambda k: f"{traj._name} leaves the actuator "
                             f"range at t = {t[k]:.6g} s")
    tau_rb = dynamics.inverse_dynamics(robot, theta, w, alpha)
    tau_f = actuators.friction_torque(robot, w)
    tau = tau_rb + tau_f
    a = robot.actuator
    peaks: dict[str, float] = {}
    limits: dict[str, float] = {}
    worst: dict[str, tuple[float, int]] = {}

    def peak(name: str, x: np.ndarray) -> None:
        k, arm = np.unravel_index(int(np.argmax(np.abs(x))), x.shape)
        peaks[name] = float(abs(x[k, arm]))
        worst[name] = (float(t[k]), int(arm) + 1)

    peak("torque", tau)
    peak("speed", w)
    if a is not None:
        tmax = actuators.current_limit(robot) * a.efficiency * a.gear_ratio * a.torque_constant
        i = actuators.current_for_torque(robot, tau)
        volt = a.resistance * i + actuators.back_emf(robot, w)
        peak("voltage", volt)
        limits["speed"] = a.joint_speed_max
        limits["voltage"] = a.voltage_max
        # time-weighted RMS (duplicated break times add nothing to the integral)
        rms = np.sqrt(np.trapezoid(tau * tau, t, axis=0) / jt.duration)
        arm = int(np.argmax(rms))
        peaks["rms torque"] = float(rms[arm])
        worst["rms torque"] = (jt.duration, arm + 1)
        limits["rms torque"] = a.efficiency * a.gear_ratio * a.torque_constant * a.current_rated
    else:
        tmax = robot.limits.torque_max
        volt = np.zeros_like(tau)
    limits["torque"] = (1.0 - m) * tmax
    ratios = {k: peaks[k] / limits[k] for k in limits if math.isfinite(limits[k])}
    checked = tuple(k for k in _KINDS if k in ratios and (thermal or k != "rms torque"))
    limiting = max(checked, key=lambda k: ratios[k]) if checked else "none"
    ok = all(ratios[k] <= 1.0 for k in checked)
    return Feasibility(ok=ok, limiting=limiting, ratios=ratios, checked=checked, peaks=peaks,
                       limits=limits, worst=worst, margin=m, t=t, theta=theta, thetadot=w,
                       thetaddot=alpha, tau=tau, tau_friction=tau_f, voltage=volt)


@dataclass(frozen=True)
class MinCycle:
    """Result of :func:`min_cycle_time`.

    Attributes
    ----------
    cycle_time : float
        s, the shortest feasible cycle (to within `tol`).
    limiting : str
        What binds at that cycle time: "torque", "speed" or "voltage".
    report : Feasibility
        The check at `cycle_time`.
    picks_per_minute : float
        60 / cycle_time.
    """

    cycle_time: float
    limiting: str
    report: Feasibility
    trajectory: Trajectory = field(repr=False)

    @property
    def picks_per_minute(self) -> float:
        return 60.0 / self.cycle_time


def min_cycle_time(robot: DeltaRobot, payload: float = 1.0, margin: float = 0.2, *,
                   tol: float = 1e-4, lo: float = 0.05, hi: float = 10.0,
                   law: Law = "jerk-limited", corners: Corners = "overlap",
                   clearance: float | None = None, rise: float = 0.5,
                   blend: float | None = None, height: float = 0.025, width: float = 0.305,
                   centre: object | None = None, rate: float | None = None,
                   thermal: bool = False) -> MinCycle:
    """Shortest pick-and-place cycle the motors allow, by bisection.

    The cycle (:func:`~.pick_place.pick_and_place` with these `law`, `corners`,
    `clearance`, `rise`, `blend`, `height`, `width`, `centre`) keeps its shape; only
    the cycle time changes, and with it every speed (as 1 / T) and acceleration (as
    1 / T^2).
    A coarse scan down from `hi` brackets the first infeasible cycle time; bisection
    then narrows it to `tol`.

    Parameters
    ----------
    robot : DeltaRobot
    payload : float
        kg (default 1, the rating load).
    margin : float
        Torque margin (see :func:`check`; default 0.2).
    tol : float
        s, bracket width at the end (default 0.1 ms).
    lo, hi : float
        s, the search range of the cycle time.
    law, corners, clearance, rise, blend, height, width, centre
        The cycle, see :func:`~.pick_place.pick_and_place`.
    rate : float, optional
        Sampling rate of the check, Hz (see :func:`check`).
    thermal : bool
        Also require the RMS torque of the cycle, repeated without pause, within the
        motors' continuous rating (see :func:`check`).

    Raises
    ------
    TrajectoryError
        The robot has no torque, speed or voltage limit (no ``[actuator]`` and no
        ``[limits] torque_max``); even `hi` is infeasible (e.g. the static torque
        exceeds the margin); or even `lo` is feasible.
    """
    src = "min_cycle_time"
    tol = as_positive(tol, "tol", src)
    lo = as_positive(lo, "lo", src)
    hi = as_positive(hi, "hi", src)
    if not lo < hi:
        raise TrajectoryError(f"lo = {lo!r} s must be below hi = {hi!r} s", source=src, key="lo")
    if robot.actuator is None and not math.isfinite(robot.limits.torque_max):
        raise TrajectoryError(
            f"robot {robot.name!r} has no motor limits (no [actuator] section and no "
            "[limits] torque_max), so no cycle is too fast for it; add an [actuator]",
            source=src, key="robot")
    loaded = robot.with_payload(float(payload))
    if centre is None:
        centre = cycle_centre(loaded)

    def at(T: float) -> tuple[Feasibility, Trajectory]:
        tr = pick_and_place(loaded, cycle_time=T, law=law, corners=corners,
                            clearance=clearance, rise=rise, blend=blend, height=height,
                            width=width, centre=centre, check=False)
        return check(loaded, tr, margin=margin, rate=rate, thermal=thermal), tr

    rep_hi, tr_hi = at(hi)
    if not rep_hi.ok:
        raise TrajectoryError(
            f"even a {hi:g} s cycle exceeds the {rep_hi.limiting} limit "
            f"({100 * rep_hi.ratios[rep_hi.limiting]:.0f} % of it, torque margin "
            f"{100 * margin:.0f} %, payload {payload:g} kg): no cycle time is feasible",
            source=src, key="hi")
    # coarse scan downward (factor 0.8): the first infeasible time brackets the answer
    good, good_rep, good_tr = hi, rep_hi, tr_hi
    bad = None
    T = hi
    while T > lo:
        T = max(lo, T * 0.8)
        rep, tr = at(T)
        if rep.ok:
            good, good_rep, good_tr = T, rep, tr
        else:
            bad = T
            break
    if bad is None:
        raise TrajectoryError(f"even a {lo:g} s cycle is feasible; lower lo", source=src,
                              key="lo")
    while good - bad > tol:
        mid = 0.5 * (good + bad)
        rep, tr = at(mid)
        if rep.ok:
            good, good_rep, good_tr = mid, rep, tr
        else:
            bad = mid
    return MinCycle(cycle_time=good, limiting=good_rep.limiting, report=good_rep,
                    trajectory=good_tr)
