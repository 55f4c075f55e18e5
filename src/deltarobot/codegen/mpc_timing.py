"""Time the generated MPC step on this machine over pick cycles.

:func:`measure` closes the loop of a pick cycle on the reduced-model plant with the C
step (through ctypes, the Python loop of :func:`deltarobot.simulate`), records every
step's inputs, then replays them inside C (the harness' ``dr_h_mpc_replay``, one
clock read per step) several times; a step's time is its fastest replay (the machine
may be shared: the fastest of several runs leaves out the time slices of other
processes). The cycles: the nominal one and a faster one on which the torque box is
active, so that the working-set loop and the LDP solver are timed too.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..control.base import Controller
from ..errors import DeltaError
from .binding import CController, CLibrary

__all__ = ["Recording", "measure", "record"]


class Recording(Controller):
    """A controller whose inputs and commands are recorded: ``log`` holds, per step,
    (theta, thetadot, q_ref, qd_ref, qdd_ref, command); ``theta0`` the angles of the
    last reset (rad; None before one)."""

    def __init__(self, inner: Controller) -> None:
        super().__init__(inner.robot, inner.ts)
        self.inner = inner
        self.preview = inner.preview
        self.log: list[tuple[np.ndarray, ...]] = []
        self.theta0: np.ndarray | None = None

    def reset(self, theta: np.ndarray | None = None) -> None:
        self.inner.reset(theta)
        self.theta0 = None if theta is None else np.array(theta, dtype=np.float64)
        self.log = []

    def compute(self, theta: Any, thetadot: Any, q_ref: Any, qd_ref: Any,
                qdd_ref: Any) -> np.ndarray:
        out = self.inner.compute(theta, thetadot, q_ref, qd_ref, qdd_ref)
        self.log.append(tuple(np.array(a, dtype=np.float64) for a in
                              (theta, thetadot, q_ref, qd_ref, qdd_ref, out)))
        return out


def record(library: CLibrary, cycle_time: float = 0.4) -> dict[str, Any]:
    """The inputs of every step of a pick cycle closed by the C MPC step.

    The controller's robot is the plant (reduced model, default sensors), the cycle
    25/305/25 mm with a 0.05 s hold.

    Returns
    -------
    dict
        ``theta0`` (3,), ``theta``, ``thetadot`` (n, 3), ``q``, ``qd``, ``qdd`` (n, rows,
        3): the arguments of :meth:`CLibrary.mpc_replay`; ``history``: the step's
        counters after each step (:attr:`CController.history`).
    """
    from ..sensors import SensorModel
    from ..simulate import simulate
    from ..trajectory.pick_place import pick_and_place

    if not library.is_mpc:
        raise DeltaError("record: the library holds no MPC")
    robot = library.code.controller.robot
    ctrl = CController(library, record=True)
    rec = Recording(ctrl)
    simulate(robot, rec, pick_and_place(robot, cycle_time=cycle_time), plant="model",
             sensors=SensorModel(), hold=0.05)
    th, td, q, qd, qdd, _ = (np.stack(x) for x in zip(*rec.log, strict=True))
    return {"theta0": rec.theta0, "theta": th, "thetadot": td, "q": q, "qd": qd, "qdd": qdd,
            "history": list(ctrl.history)}


def measure(library: CLibrary, cycle_times: tuple[float, ...] = (0.4, 0.3),
            repeat: int = 5) -> list[dict[str, Any]]:
    """The C MPC step's time and work over pick cycles of the controller's robot.

    Parameters
    ----------
    library : CLibrary
        A built MPC folder.
    cycle_times : tuple of float
        Pick-and-place cycle times, s (25/305/25 mm, one cycle, 0.05 s hold).
    repeat : int
        Replays of the recorded steps; each step's time is its fastest.

    Returns
    -------
    list of dict
        Per cycle: ``cycle_time`` (s), ``steps``, ``qp_steps`` (steps that solved a
        QP), ``median_s``, ``p99_s``, ``max_s`` (step time, s), ``max_iterations``
        (LDP working-set changes in a step), ``max_solves`` (LDP solves in a step).
    """
    rows: list[dict[str, Any]] = []
    for tc in cycle_times:
        rec = record(library, tc)
        hist = rec["history"]
        args = [rec[k] for k in ("theta0", "theta", "thetadot", "q", "qd", "qdd")]
        best = None
        for _ in range(max(1, int(repeat))):
            out = library.mpc_replay(*args)
            best = out["seconds"] if best is None else np.minimum(best, out["seconds"])
        assert best is not None
        rows.append({
            "cycle_time": float(tc), "steps": len(best),
            "qp_steps": int(sum(h["last_qp"] for h in hist)),
            "median_s": float(np.median(best)), "p99_s": float(np.percentile(best, 99)),
            "max_s": float(best.max()),
            "max_iterations": int(max(h["last_iterations"] for h in hist)),
            "max_solves": int(max(h["last_solves"] for h in hist)),
        })
    return rows
