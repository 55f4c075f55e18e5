"""The controller protocol shared by every controller, and the default tuning rule.

A controller is built from the robot it believes in (its *model*: nominal payload and
friction, which may differ from the plant's), runs at a fixed sample period ``ts``,
and maps a measurement and a window of references to an actuator command::

    ctrl = dr.control.ComputedTorque(robot, ts=1e-3)
    ctrl.reset(theta0)
    u = ctrl.compute(theta_meas, thetadot_meas, q_ref, qd_ref, qdd_ref)

``q_ref``, ``qd_ref``, ``qdd_ref`` are arrays of shape ``(preview + 1, 3)``: row 0 is
the reference at the current sample, row j the reference j samples ahead (the closed
loop holds the final value past the end). Only MPC asks for ``preview > 0``.

Default gains come from one stated rule so that a comparison is fair without hand
tuning (:func:`default_bandwidth`): every loop is placed at the same natural frequency
``wn`` with critical damping, scaled by the joint inertia where the loop acts in torque.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np

from ..errors import InputError
from ..robot import DeltaRobot

__all__ = ["CompiledLaw", "Controller", "default_bandwidth", "nominal_inertia"]

CommandKind = Literal["torque", "voltage"]


#: CompiledLaw kinds from this code on are stepped by the closed loop itself (the MPC's
#: step), not by :func:`~deltarobot.control.laws.law_kernel`.
LOOP_KIND_MIN = 100


class CompiledLaw(NamedTuple):
    """A controller's law in the form a compiled closed loop evaluates without Python:
    the arguments of :func:`~deltarobot.control.laws.law_kernel`, or of the MPC's
    step :func:`~deltarobot.control.mpc.step.mpc_step` (kind
    :data:`~deltarobot.control.mpc.step.KIND_MPC`).

    Attributes
    ----------
    kind : int
        The law (``KIND_*`` of :mod:`~deltarobot.control.laws`, or ``KIND_MPC``).
    model : (P,) float array
        The packed parameters of the controller's robot model (``robot.packed``).
    params : float array
        The law's parameters (gains, filter, limits), read only.
    state : float array
        The law's state (integrators, filters), updated in place by every step; the
        same array the controller's :meth:`~Controller.compute` updates. For the
        MPC: its real buffer.
    offsets, ints, flags : array, optional
        The MPC's buffer index (int64, 2-D), int buffer (int64; updated in place)
        and solver warm-start flags (intc; updated in place); None for the other
        laws.
    """

    kind: int
    model: np.ndarray
    params: np.ndarray
    state: np.ndarray
    offsets: np.ndarray | None = None
    ints: np.ndarray | None = None
    flags: np.ndarray | None = None

    def mutable(self) -> tuple[np.ndarray, ...]:
        """The arrays a step updates (to save and restore the law's state)."""
        return tuple(a for a in (self.state, self.ints, self.flags) if a is not None)


def default_bandwidth(ts: float) -> float:
    """Default closed-loop natural frequency wn (rad/s) for sample period ts (s).

    wn = 0.1 / ts (100 rad/s, 16 Hz at 1 kHz). With one sample of compute delay and
    the zero-order hold the loop sees a delay of about 1.5 ts; at this wn that
    leaves a phase margin of about 58 degrees for a critically damped PD loop
    (crossover near 2.2 wn) and 45 degrees for a triple-pole PID (crossover near
    3 wn), computed for the double-integrator error dynamics.
    """
    if not ts > 0:
        raise InputError(f"ts = {ts!r} s; valid: a sample period > 0")
    return 0.1 / ts


def nominal_inertia(robot: DeltaRobot, theta: np.ndarray | None = None) -> np.ndarray:
    """Diagonal of M(theta) (3,), kg m^2, at `theta` (default: the centre of the usable
    cylinder): the inertia each joint loop sees, for scaling torque gains."""
    from .. import dynamics, kinematics, workspace

    if theta is None:
        theta = kinematics.inverse(robot, workspace.usable_cylinder(robot).centre)
    return np.diag(dynamics.mass_matrix(robot, theta)).copy()


class Controller(ABC):
    """Base class of the controllers.

    Subclasses set ``name`` (the CLI and metrics key), implement :meth:`compute`,
    and keep their own state (integrators, filters, warm starts), cleared by
    :meth:`reset`.

    Parameters
    ----------
    robot : DeltaRobot
        The controller's model of the robot.
    ts : float
        Sample period, s.
    """

    name: ClassVar[str] = "controller"
    preview: int = 0
    command: CommandKind = "torque"

    def __init__(self, robot: DeltaRobot, ts: float = 1e-3) -> None:
        if not (isinstance(ts, int | float) and math.isfinite(ts) and ts > 0):
            raise InputError(f"ts = {ts!r} s; valid: a finite sample period > 0")
        self.robot = robot
        self.ts = float(ts)
        self.u_max = float(robot.torque_max)  # joint torque limit the drive enforces

    @abstractmethod
    def compute(self, theta: np.ndarray, thetadot: np.ndarray, q_ref: np.ndarray,
                qd_ref: np.ndarray, qdd_ref: np.ndarray) -> np.ndarray:
        """Command (3,) (N m) from the measured state and the reference window."""

    def reset(self, theta: np.ndarray | None = None) -> None:  # noqa: B027 - optional hook
        """Clear the controller's internal state (integrators, filters, warm start)."""

    def compiled_law(self) -> CompiledLaw | None:
        """The controller as a compiled law, or None (the default) if it has none.

        A controller that returns one must compute, in :meth:`compute`, exactly what
        the law kernel computes with these arrays: the closed loop then runs it
        compiled (:func:`deltarobot.simulate`), with identical results.
        """
        return None

    def gains(self) -> dict[str, Any]:
        """The controller's settings, for reports (SI units, lists for arrays)."""
        out: dict[str, Any] = {}
        for k, v in vars(self).items():
            if k.startswith("_") or k == "robot":
                continue
            out[k] = v.tolist() if isinstance(v, np.ndarray) else v
        return out

    def __repr__(self) -> str:
        return f"{type(self).__name__}(robot={self.robot.name!r}, ts={self.ts:g})"
