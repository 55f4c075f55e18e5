"""The standard pick-and-place cycle by which delta robots are rated.

Up `height` (25 mm), across `width` (305 mm), down `height`, and back the same way
(the "Adept cycle"; ABB rates the IRB 360-3/1130 at 0.40 s for it with 1 kg, i.e.
150 picks per minute). One cycle is there and back; each leg takes half of it and
goes from rest to rest. Two ways to round the corners:

``corners="overlap"`` (default: the "arch" or overlapped motion of industrial
    controllers). A vertical move z(t) (up over the first `rise` fraction of the
    leg, down over the last) and a horizontal move x(t) run at the same time, each
    a rest-to-rest time law; x starts once the platform has risen `clearance` and
    ends when it is `clearance` above the place point, so the part leaves and
    enters vertically. The corners are blended by superposition; the path reaches
    exactly `height` (at mid-leg when rise = 1/2) and spans exactly `width`.
``corners="clothoid"``
    A geometric path, the polyline pick -> above pick -> above place -> place
    with both corners blended by clothoid pairs over `blend` m
    (:func:`~deltarobot.trajectory.paths.polyline`: continuous curvature), and one
    time law of arc length along it (:func:`~.cartesian.time_law`). Literal
    geometry (a straight horizontal leg at exactly `height`), but the normal
    acceleration v^2 kappa in the small corners makes it about twice as demanding
    on the motors at the same cycle time.

By default the cycle is centred in the robot's usable cylinder
(:func:`deltarobot.workspace.usable_cylinder`): the midpoint of the horizontal
span, at half the height, sits at the cylinder's centre.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from ..robot import DeltaRobot
from .base import SampleKernel, Trajectory, TrajectoryError, as_positive, as_vector
from .cartesian import Law, PathTrajectory, time_law
from .paths import polyline
from .piecewise import PiecewisePolynomial

__all__ = ["DEFAULT_CYCLE_TIME", "PickPlace", "cycle_centre", "pick_and_place"]

#: s, the rating cycle of an ABB IRB 360-3/1130 with 1 kg (the default scenario's cycle)
DEFAULT_CYCLE_TIME = 0.40

Corners = Literal["overlap", "clothoid"]


class PickPlace(Trajectory):
    """The pick-and-place cycle (Cartesian, m), with its geometry.

    Attributes
    ----------
    pick, place : ndarray (3,)
        The two end points, m.
    centre : ndarray (3,)
        Midpoint of the horizontal span at half the height, m.
    height, width : float
        m (see :func:`pick_and_place`).
    corners : str
        "overlap" or "clothoid".
    blend, clearance, rise : float or None
        The corner parameters of the chosen mode (None for the other).
    cycle_time : float
        s, one cycle (there and back); ``duration = cycles * cycle_time``; also the
        trajectory's ``period``.
    cycles : int
    law : str
        The time law of each move.
    inner : Trajectory
        What is sampled: a PathTrajectory (clothoid) or a PiecewisePolynomial (overlap).
    """

    def __init__(self, inner: Trajectory, **geometry: object):
        self.inner = inner
        self._name = "pick_and_place"
        self.space = "cartesian"
        self.ndof = 3
        self.duration = inner.duration
        self.continuity = inner.continuity
        self.pick: np.ndarray = np.asarray(geometry.pop("pick"))
        self.place: np.ndarray = np.asarray(geometry.pop("place"))
        self.centre: np.ndarray = np.asarray(geometry.pop("centre"))
        self.height = float(geometry.pop("height"))  # type: ignore[arg-type]
        self.width = float(geometry.pop("width"))  # type: ignore[arg-type]
        self.cycle_time = float(geometry.pop("cycle_time"))  # type: ignore[arg-type]
        self.cycles = int(geometry.pop("cycles"))  # type: ignore[call-overload]
        self.period = self.cycle_time
        self.corners = str(geometry.pop("corners"))
        self.law = str(geometry.pop("law"))
        self.blend: float | None = geometry.pop("blend", None)  # type: ignore[assignment]
        self.clearance: float | None = geometry.pop("clearance", None)  # type: ignore[assignment]
        self.rise: float | None = geometry.pop("rise", None)  # type: ignore[assignment]

    @property
    def breaks(self) -> np.ndarray:
        return self.inner.breaks

    def _eval(self, t: np.ndarray, out: np.ndarray, left: bool) -> None:
        self.inner._eval(t, out, left)

    def _eval1(self, t: float, out: np.ndarray, left: bool) -> None:
        self.inner._eval1(t, out, left)

    def _eval_positions(self, t: np.ndarray, out: np.ndarray) -> None:
        self.inner._eval_positions(t, out)

    def sample_kernel(self) -> SampleKernel | None:
        return self.inner.sample_kernel()


_CENTRES: dict[tuple[object, object], tuple[float, float, float]] = {}


def cycle_centre(robot: DeltaRobot) -> np.ndarray:
    """Default centre of the cycle (3,), m: the centre of the usable cylinder
    (cached per geometry and limits, on which alone the cylinder depends)."""
    key = (robot.geometry, robot.limits)
    if key not in _CENTRES:
        from .. import workspace

        cx, cy, cz = (float(x) for x in workspace.usable_cylinder(robot).centre)
        _CENTRES[key] = (cx, cy, cz)
    return np.array(_CENTRES[key])


def pick_and_place(robot: DeltaRobot | None = None, *, cycle_time: float | None = None,
                   v_max: float | None = None, a_max: float | None = None,
                   j_max: float | None = None, height: float = 0.025, width: float = 0.305,
                   centre: object | None = None, corners: Corners = "overlap",
                   clearance: float | None = None, rise: float = 0.5,
                   blend: float | None = None, direction: float = 0.0,
                   law: Law = "jerk-limited", cycles: int = 1, check: bool = True) -> PickPlace:
    """The 25 / 305 / 25 mm pick-and-place cycle.

    Parameters
    ----------
    robot : DeltaRobot, optional
        Places the cycle (default centre) and checks it is reachable. Needed unless
        `centre` is given.
    cycle_time : float, optional
        s, one full cycle (there and back). Default: 0.40 s, unless limits are given.
    v_max, a_max, j_max : float, optional
        Limits (m/s, m/s^2, m/s^3): per axis (horizontal, vertical) for "overlap",
        along the path for "clothoid". With limits and no `cycle_time` each move is
        time-optimal under them; with both, the cycle takes `cycle_time` and must
        respect them.
    height, width : float
        m: the vertical rise and the horizontal span (default 0.025 and 0.305).
    centre : array_like (3,), optional
        Midpoint of the horizontal span at half the height, m (default: the centre
        of the robot's usable cylinder).
    corners : {"overlap", "clothoid"}
        How the corners are rounded (module docstring).
    clearance : float, optional
        "overlap": the height (m) risen vertically before the horizontal move
        starts, in [0, height] (default height / 5).
    rise : float
        "overlap" with a cycle time: the fraction of a leg the vertical move up
        takes (and the move down), in (0, 1/2] (default 1/2).
    blend : float, optional
        "clothoid": the distance (m) from each corner where the blend starts and
        ends, in (0, min(height, width / 2)] (default: height).
    direction : float
        Azimuth of the across move from +x, rad (default 0: along +x).
    law : {"jerk-limited", "trapezoidal", "quintic", "cubic"}
        Time law of each move (:func:`~.cartesian.time_law`; the default is C2).
    cycles : int
        Number of cycles in a row (duration = cycles * cycle time).
    check : bool
        With a robot, check every point is reachable (raises UnreachableError naming
        the point and time).

    Returns
    -------
    PickPlace
        Cartesian trajectory from rest at the pick point back to it at rest.
    """
    src = "pick_and_place"
    h = as_positive(height, "height", src)
    w = as_positive(width, "width", src)
    az = float(direction)
    if not math.isfinite(az):
        raise TrajectoryError(f"= {direction!r} rad is not finite", source=src,
                              key="direction")
    if isinstance(cycles, bool) or not isinstance(cycles, int | np.integer) or cycles < 1:
        raise TrajectoryError(f"= {cycles!r}; valid: an integer >= 1", source=src,
                              key="cycles")
    if corners not in ("overlap", "clothoid"):
        raise TrajectoryError(f"= {corners!r}; valid: 'overlap' or 'clothoid'", source=src,
                              key="corners")
    if centre is None:
        if robot is None:
            raise TrajectoryError("give a robot (to centre the cycle in its usable "
                                  "cylinder) or a centre", source=src, key="centre")
        c = cycle_centre(robot)
    else:
        c = as_vector(centre, "centre", src, 3)
    if cycle_time is None and v_max is None and a_max is None and j_max is None:
        cycle_time = DEFAULT_CYCLE_TIME
    leg = None if cycle_time is None else as_positive(cycle_time, "cycle_time", src) / 2
    u = np.array([math.cos(az), math.sin(az), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    pick = c - 0.5 * w * u - 0.5 * h * up
    place = c + 0.5 * w * u - 0.5 * h * up
    lims = {"v_max": v_max, "a_max": a_max, "j_max": j_max}
    # Continuity: a rest-to-rest law has antisymmetric end accelerations (s''(end) =
    # -s''(0): zero, or +/- 6 L/T^2 for the cubic, +/- a for the trapezoid), so the
    # there-and-back junctions are C2; a hold (at rest) next to a cubic is only C1;
    # the trapezoid steps its acceleration inside each move (C1).
    extra: dict[str, object]
    if corners == "clothoid":
        d = h if blend is None else as_positive(blend, "blend", src)
        if d > min(h, w / 2) * (1 + 1e-12):
            raise TrajectoryError(f"= {blend!r} m; valid: (0, {min(h, w / 2):.6g}] m "
                                  "(at most the height and half the width)", source=src,
                                  key="blend")
        path = polyline([pick, pick + h * up, place + h * up, place], d, name=src)
        there = time_law(path.length, duration=leg, law=law, source=src, **lims)
        back = there.affine(-1.0, path.length)
        cont = min(path.continuity, there.continuity, 2)
        s = PiecewisePolynomial.concatenate([there, back] * int(cycles), continuity=cont,
                                            name=src)
        inner: Trajectory = PathTrajectory(path, s, name=src)
        T_cycle = 2 * there.duration
        extra = {"blend": d}
    else:
        x_leg, z_leg, cl, rs, holds = _overlap_leg(h, w, leg, law, clearance, rise, lims, src)
        cont = 1 if law == "trapezoidal" or (law == "cubic" and holds) else 2
        one = PiecewisePolynomial.stack([x_leg, z_leg], continuity=cont, name=src)
        # position = pick + x u + z up, both legs (back: x -> w - x, the same z)
        c_there = np.einsum("mkd,dj->mkj", one.coef, np.stack([u, up]))
        c_there[:, 0] += pick
        c_back = np.einsum("mkd,dj->mkj", one.coef, np.stack([-u, up]))
        c_back[:, 0] += pick + w * u
        leg_there = PiecewisePolynomial(one.breaks, c_there, space="cartesian",
                                        continuity=cont, name=src)
        leg_back = PiecewisePolynomial(one.breaks, c_back, space="cartesian",
                                       continuity=cont, name=src)
        inner = PiecewisePolynomial.concatenate([leg_there, leg_back] * int(cycles),
                                                continuity=cont, name=src)
        T_cycle = 2 * one.duration
        extra = {"clearance": cl, "rise": rs}
    traj = PickPlace(inner, pick=pick, place=place, centre=c, height=h, width=w,
                     cycle_time=T_cycle, cycles=int(cycles), corners=corners, law=law,
                     **extra)
    if check and robot is not None:
        traj.to_joint(robot)
    return traj


def _first_time_at(pp: PiecewisePolynomial, level: float) -> float:
    """First t where the increasing 1-D profile pp reaches `level` (bisection, s)."""
    lo, hi = 0.0, pp.duration
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if pp.sample(mid).q[0] < level:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-15 * pp.duration:
            break
    return hi


def _overlap_leg(h: float, w: float, leg: float | None, law: Law, clearance: float | None,
                 rise: float, lims: dict[str, float | None], src: str
                 ) -> tuple[PiecewisePolynomial, PiecewisePolynomial, float, float, bool]:
    """x(t) (0 -> w) and z(t) (0 -> h -> 0) of one leg, same duration; and whether
    either rests (a hold piece) during the leg."""
    cl = 0.2 * h if clearance is None else float(clearance)
    if not (math.isfinite(cl) and 0.0 <= cl <= h):
        raise TrajectoryError(f"= {clearance!r} m; valid: [0, height = {h:g}] m", source=src,
                              key="clearance")
    rs = float(rise)
    if not (math.isfinite(rs) and 0.0 < rs <= 0.5):
        raise TrajectoryError(f"= {rise!r}; valid: (0, 0.5] (a fraction of the leg)",
                              source=src, key="rise")
    z_up = time_law(h, duration=None if leg is None else rs * leg, law=law, source=src,
                    **lims)
    t_v = z_up.duration
    t_o = 0.0 if cl == 0.0 else _first_time_at(z_up, cl)
    if leg is None:
        x_mv = time_law(w, law=law, source=src, **lims)
        leg = max(2 * t_o + x_mv.duration, 2 * t_v)
        t_o = 0.5 * (leg - x_mv.duration)  # centre the horizontal move in the leg
    else:
        if leg - 2 * t_o <= 0:
            raise TrajectoryError(f"= {clearance!r} m leaves no time for the horizontal move",
                                  source=src, key="clearance")
        x_mv = time_law(w, duration=leg - 2 * t_o, law=law, source=src, **lims)
    tol = 1e-12 * leg
    parts_x = []
    if t_o > tol:
        parts_x.append(PiecewisePolynomial.constant(0.0, t_o))
    parts_x.append(x_mv)
    rest = leg - sum(p.duration for p in parts_x)
    if rest > tol:
        parts_x.append(PiecewisePolynomial.constant(w, rest))
    z_down = z_up.affine(-1.0, h)
    parts_z = [z_up]
    hold = leg - 2 * t_v
    if hold > tol:
        parts_z.append(PiecewisePolynomial.constant(h, hold))
    parts_z.append(z_down)
    x = PiecewisePolynomial.concatenate(parts_x, continuity=2, name=src)
    z = PiecewisePolynomial.concatenate(parts_z, continuity=2, name=src)
    # equal durations up to rounding: both end at rest, so stretch the last break
    T = max(x.duration, z.duration)
    x = _end_at(x, T)
    z = _end_at(z, T)
    holds = len(parts_x) > 1 or len(parts_z) > 2
    return x, z, cl, rs, holds


def _end_at(pp: PiecewisePolynomial, T: float) -> PiecewisePolynomial:
    """pp with its last break moved to T (a change of rounding size only)."""
    b = pp.breaks.copy()
    if abs(b[-1] - T) > 1e-9 * T:
        raise TrajectoryError(f"internal: leg durations differ ({float(b[-1])!r} vs {T!r} s)",
                              source="pick_and_place", key="cycle_time")
    b[-1] = T
    return PiecewisePolynomial(b, pp.coef, space=pp.space, continuity=pp.continuity,
                               name=pp._name)
