"""The discrete-time closed loop: a controller sampled at ``ts`` driving a plant.

Each control step k (t_k = k ts):

1. the sensor reads the plant's true angles (encoder quantization, noise, delay) and
   estimates the speeds;
2. the controller computes a command from the measurement and the reference window;
3. the command reaches the drive ``compute_delay`` samples later (default 1: a real
   controller's computation takes a sample); before the first command arrives the
   drive holds the robot with the controller model's gravity torque (the robot
   starts at rest, held);
4. the plant advances one period with the drive's input held (zero-order hold),
   integrated on its own finer step.

Two equivalent implementations run that step sequence from the same parts (the
state check and the command delay line :class:`CommandDelay`, each in numpy with its
compiled twin; the logs :class:`LoopLogs`, named as in :class:`~deltarobot.SimResult`;
the sensor's kernel): a compiled loop, chosen when the plant offers a step kernel
(:class:`~deltarobot.plants.ModelPlant`) and the controller a compiled law
(:meth:`Controller.compiled_law <deltarobot.control.base.Controller.compiled_law>`),
runs the whole loop in one numba call (one loop function per family of laws: the
classical ones, the adaptive and learning ones, the MPC; so that a run compiles only
its own controller's kernels on an empty numba cache); the Python loop runs any plant
with any controller. They give identical results for the same inputs; the compiled
loop times the controller by replaying it on the logged measurements. How a run ended
is a :class:`LoopStatus`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from enum import IntEnum
from typing import Any

import numpy as np
from numba import njit

from .control.base import CompiledLaw, Controller
from .control.laws import CLASSICAL_KINDS, classical_law, law_kernel
from .control.mpc.layout import copy_history, history_spans
from .control.mpc.step import KIND_MPC, mpc_step
from .dynamics import gravity
from .errors import DeltaError, InputError
from .kinematics import fk_kernel
from .plants.base import Plant
from .plants.model import R_FLAGS, R_TAU, model_step_kernel
from .robot import DeltaRobot
from .sensors import Sensor, SensorModel, sensor_kernel
from .simresult import SimResult
from .trajectory.base import Trajectory
from .trajectory.conversion import reference_samples

__all__ = ["DIVERGENCE_RAD", "CommandDelay", "LoopLogs", "LoopStatus", "reference_samples",
           "simulate"]

#: A run counts as diverged when a joint's tracking error exceeds this (rad), the state
#: stops being finite, or the plant leaves its workspace.
DIVERGENCE_RAD = 0.5

ProgressFn = Callable[[int, int], None]


class LoopStatus(IntEnum):
    """How a closed-loop run ended (``SimResult.meta["status"]``)."""

    DONE = 0  #: every step ran
    DIVERGED = 1  #: the state left the reference by DIVERGENCE_RAD or stopped being finite
    CONTROLLER_FAILED = 2  #: the controller raised (its model could not be evaluated)
    PLANT_FAILED = 3  #: the plant could not advance (left its workspace, integrator)


# the same codes as plain ints for the compiled loop
_DONE = int(LoopStatus.DONE)
_DIVERGED = int(LoopStatus.DIVERGED)
_CONTROLLER_FAILED = int(LoopStatus.CONTROLLER_FAILED)
_PLANT_FAILED = int(LoopStatus.PLANT_FAILED)


def _make_plant(plant: str | Plant, robot: DeltaRobot, dt: float | None,
                input_kind: str) -> Plant:
    if isinstance(plant, str):
        if plant == "model":
            from .plants.model import ModelPlant

            return ModelPlant(robot, input=input_kind)  # type: ignore[arg-type]
        if plant == "mujoco":
            from .plants.mujoco import MujocoPlant

            return MujocoPlant(robot, dt=dt or 1e-4, input=input_kind)  # type: ignore
        raise InputError(f"plant = {plant!r}; valid: 'model', 'mujoco', or a Plant object")
    if not isinstance(plant, Plant):
        raise InputError(f"plant = {type(plant).__name__} object; valid: 'model', 'mujoco' "
                         "or a Plant")
    return plant


def simulate(robot: DeltaRobot, controller: Controller, trajectory: Trajectory, *,
             plant: str | Plant = "model", plant_dt: float | None = None,
             duration: float | None = None, hold: float = 0.0,
             sensors: SensorModel | None = None, compute_delay: int = 1,
             external_force: Any = None, seed: int = 0, compiled: bool | None = None,
             progress: ProgressFn | None = None) -> SimResult:
    """Run `controller` on `plant` along `trajectory`.

    Parameters
    ----------
    robot : DeltaRobot
        The plant's (true) robot. The controller carries its own model.
    controller : Controller
        Sampled at ``controller.ts``.
    trajectory : Trajectory
        Joint or Cartesian reference; a Cartesian one is converted with the
        controller's model.
    plant : {"model", "mujoco"} or Plant
        The reduced model (:class:`~deltarobot.plants.ModelPlant`), the MuJoCo
        multibody plant, or a plant object (already built for `robot`).
    plant_dt : float, optional
        MuJoCo physics step, s (default 1e-4).
    duration : float, optional
        Simulated time, s (default: the trajectory's duration + `hold`).
    hold : float
        Extra time after the trajectory ends, holding its final point, s.
    sensors : SensorModel, optional
        Default: 20-bit motor-side encoders, no noise, no measurement delay.
    compute_delay : int
        Samples between a measurement and its command reaching the drive.
    external_force : array_like (3,), optional
        Constant force on the platform, N, base frame.
    seed : int
        Seeds the sensor noise: the same seed gives the same result.
    compiled : bool, optional
        Force (True) or forbid (False) the compiled loop; default: use it when it
        applies (a plant with a step kernel and a controller with a compiled law).
    progress : callable(done, total), optional
        Called every 100 steps (Python loop) or once (compiled loop).

    Returns
    -------
    SimResult
        Time histories and :meth:`~SimResult.metrics`. A run that diverges stops
        there; the result holds what was computed, with ``diverged_at`` set and
        ``meta["status"]`` saying why (:class:`LoopStatus`).
    """
    ts = controller.ts
    if isinstance(compute_delay, bool) or not (isinstance(compute_delay, int)
                                               and 0 <= compute_delay <= 100):
        raise InputError(f"compute_delay = {compute_delay!r}; valid: a whole number of "
                         "samples in [0, 100]")
    if not (math.isfinite(hold) and hold >= 0):
        raise InputError(f"hold = {hold!r} s; valid: a finite number >= 0")
    total = trajectory.duration + hold if duration is None else float(duration)
    if not (math.isfinite(total) and total > 0):
        raise InputError(f"duration = {duration!r} s; valid: a finite number > 0")
    n = int(round(total / ts))
    sensors = sensors if sensors is not None else SensorModel()
    model = controller.robot
    q_ref, qd_ref, qdd_ref, p_ref = reference_samples(trajectory, model, n, ts, controller.preview)
    theta0 = q_ref[0].copy()
    the_plant = _make_plant(plant, robot, plant_dt, controller.command)
    the_plant.reset(theta0)
    if external_force is not None:
        the_plant.set_external_force(np.asarray(external_force, dtype=np.float64))
    controller.reset(theta0)
    sensor = Sensor(sensors, robot, ts, n, seed)
    u0 = gravity(model, theta0) if controller.command == "torque" else np.zeros(3)
    delay = CommandDelay(compute_delay, u0)

    law = controller.compiled_law()
    step_kernel = getattr(the_plant, "kernel_args", None)
    can_compile = law is not None and callable(step_kernel)
    if compiled and not can_compile:
        raise InputError(f"compiled = True needs a plant with a step kernel (plant = 'model') "
                         f"and a controller with a compiled law; {controller.name!r} on "
                         f"{type(the_plant).__name__} has "
                         + ("no compiled law" if law is None else "no plant kernel"))
    use_compiled = can_compile if compiled is None else bool(compiled)
    logs = LoopLogs(n)
    refs = (q_ref, qd_ref, qdd_ref)
    wall0 = time.perf_counter()
    history: _MpcHistory | None = None
    if use_compiled:
        assert law is not None and step_kernel is not None
        if law.kind == KIND_MPC:  # its memory before the steps the replay times
            history = _MpcHistory(law, n)
        status, k_end = _run_compiled(the_plant, step_kernel(), law, history,
                                      controller.preview, sensor, refs, delay, ts, n, logs)
        if progress is not None:
            progress(n, n)
    else:
        status, k_end = _run_python(the_plant, controller, sensor, refs, delay, ts, n, logs,
                                    progress)
    wall = time.perf_counter() - wall0
    diverged_at = None if k_end >= n else k_end * ts
    m = max(k_end, 0)
    if use_compiled and m > 0:
        assert law is not None
        logs.compute_time[:m] = _replay_timing(controller, law, logs, refs, m, history)
    meta = {
        "controller": controller.name, "controller_class": type(controller).__name__,
        "gains": controller.gains(), "ts": ts, "compute_delay": compute_delay,
        "plant": plant if isinstance(plant, str) else type(plant).__name__,
        "plant_robot": robot.name, "model_robot": model.name, "sensors": sensors.to_dict(),
        "seed": seed, "compiled": use_compiled, "wall_time": wall, "status": status,
        "duration": total, "trajectory_duration": trajectory.duration,
    }
    return SimResult.from_logs(logs, m, ts, q_ref, qd_ref, p_ref, diverged_at, meta,
                               reference=trajectory, model=model)


class LoopLogs:
    """Preallocated time histories of one run, named as the fields of
    :class:`~deltarobot.SimResult` (``saturated`` holds the drive's SAT_* bits).

    Parameters
    ----------
    n : int
        Control steps.
    """

    #: the logs a compiled loop writes, in the order it takes them
    KERNEL_ORDER = ("theta", "thetadot", "theta_meas", "thetadot_meas", "tau_cmd", "tau",
                    "saturated", "p")

    def __init__(self, n: int) -> None:
        self.theta = np.full((n, 3), np.nan)
        self.thetadot = np.full((n, 3), np.nan)
        self.theta_meas = np.full((n, 3), np.nan)
        self.thetadot_meas = np.full((n, 3), np.nan)
        self.tau_cmd = np.full((n, 3), np.nan)
        self.tau = np.full((n, 3), np.nan)
        self.saturated = np.zeros((n, 3), dtype=np.int64)
        self.p = np.full((n, 3), np.nan)
        self.compute_time = np.full(n, np.nan)

    def kernel_arrays(self) -> tuple[np.ndarray, ...]:
        """The arrays of :data:`KERNEL_ORDER`."""
        return tuple(getattr(self, k) for k in self.KERNEL_ORDER)


@njit(cache=True, error_model="numpy")
def delay_line_kernel(ring, u0, k, u, applied):
    """Push command `u` (3,) of step `k` into `ring` (delay + 1, 3) and write into
    `applied` (3,) the command that reaches the drive now: the one of step k - delay,
    or `u0` before the first arrives."""
    d = ring.shape[0] - 1
    ring[k % (d + 1)] = u
    if k >= d:
        applied[:] = ring[(k - d) % (d + 1)]
    else:
        applied[:] = u0


class CommandDelay:
    """The compute delay: commands reach the drive `delay` samples after they are
    computed; before the first one arrives the drive holds `u0`. The compiled loop
    runs the same ring buffer (:attr:`ring`) with :func:`delay_line_kernel`.

    Parameters
    ----------
    delay : int
        Samples, >= 0.
    u0 : (3,) array
        The drive's input until then (N m or V).
    """

    def __init__(self, delay: int, u0: np.ndarray) -> None:
        self.u0 = np.ascontiguousarray(u0, dtype=np.float64).copy()
        self.ring = np.tile(self.u0, (delay + 1, 1))
        self.applied = np.empty(3)

    def push(self, k: int, u: np.ndarray) -> np.ndarray:
        """The input (3,) the drive holds over step `k`, after the command `u` of step
        `k` (reused by the next call: copy it to keep it)."""
        # the steps of delay_line_kernel, in numpy (a kernel call from Python costs more
        # than the step)
        d = self.ring.shape[0] - 1
        self.ring[k % (d + 1)] = u
        self.applied[:] = self.ring[(k - d) % (d + 1)] if k >= d else self.u0
        return self.applied


@njit(cache=True, error_model="numpy")
def state_ok_kernel(theta, q_ref_k, div_rad):
    """Whether the joint angles `theta` (3,) are finite and within `div_rad` of the
    reference (3,) (otherwise the run has diverged); :func:`state_ok` in numpy."""
    for i in range(3):
        if not (math.isfinite(theta[i]) and abs(q_ref_k[i] - theta[i]) < div_rad):
            return False
    return True


def state_ok(theta: np.ndarray, q_ref_k: np.ndarray, div_rad: float) -> bool:
    """:func:`state_ok_kernel` for the Python loop."""
    return bool(np.all(np.isfinite(theta)) and np.all(np.abs(q_ref_k - theta) < div_rad))


Refs = tuple[np.ndarray, np.ndarray, np.ndarray]


def _run_python(plant: Plant, ctrl: Controller, sensor: Sensor, refs: Refs,
                delay: CommandDelay, ts: float, n: int, logs: LoopLogs,
                progress: ProgressFn | None) -> tuple[LoopStatus, int]:
    q_ref, qd_ref, qdd_ref = refs
    w = ctrl.preview + 1
    clock = time.perf_counter_ns
    for k in range(n):
        theta, thetadot = plant.state()
        logs.theta[k] = theta
        logs.thetadot[k] = thetadot
        logs.p[k] = plant.tcp()
        if not state_ok(logs.theta[k], q_ref[k], DIVERGENCE_RAD):
            return LoopStatus.DIVERGED, k
        tm, tdm = sensor.measure(logs.theta[k])
        logs.theta_meas[k] = tm
        logs.thetadot_meas[k] = tdm
        c0 = clock()
        try:
            u = ctrl.compute(tm, tdm, q_ref[k:k + w], qd_ref[k:k + w], qdd_ref[k:k + w])
        except DeltaError:
            return LoopStatus.CONTROLLER_FAILED, k
        logs.compute_time[k] = (clock() - c0) * 1e-9
        logs.tau_cmd[k] = u
        try:
            plant.step(delay.push(k, logs.tau_cmd[k]), ts)
        except DeltaError:
            return LoopStatus.PLANT_FAILED, k
        logs.tau[k] = plant.applied_torque
        logs.saturated[k] = plant.saturated
        if progress is not None and k % 100 == 0:
            progress(k, n)
    if progress is not None:
        progress(n, n)
    return LoopStatus.DONE, n


# The compiled loops: one per family of laws (classical, adaptive or learning, MPC), so
# that a run compiles (on an empty numba cache) only its own controller's kernels; all
# run the step sequence of _run_python through the same two helpers. Their arguments
# are tuples: `plant` the plant's step-kernel buffers (prm, opts, x, out), `sensor`
# (sp, ss), `refs` (q, qd, qdd), `delay` the delay line (ring, u0), `logs`
# LoopLogs.kernel_arrays().


@njit(cache=True, error_model="numpy")
def _sense(k, plant, sensor, q_ref, div_rad, logs):
    """Step `k` up to the controller: log the plant's state and TCP, check the state,
    measure it (into the logs). False: the run has diverged."""
    prm, _, x, _ = plant
    l_theta, l_thetadot, l_tm, l_tdm, _, _, _, l_p = logs
    l_theta[k] = x[0]
    l_thetadot[k] = x[1]
    fk_kernel(prm, x[0, 0], x[0, 1], x[0, 2], l_p[k])
    if not state_ok_kernel(l_theta[k], q_ref[k], div_rad):
        return False
    sp, ss = sensor
    sensor_kernel(sp, ss, l_theta[k], l_tm[k], l_tdm[k])
    return True


@njit(cache=True, error_model="numpy")
def _actuate(k, cmd, delay, applied, plant, ts, logs):
    """Step `k` after the controller: log its command `cmd` (3,), pass it through the
    delay line, advance the plant one period with what reaches the drive (`applied`,
    scratch (3,)) and log the torque it applied. False: the plant could not advance."""
    ring, u0 = delay
    prm, opts, x, pout = plant
    _, _, _, _, l_u, l_tau, l_sat, _ = logs
    l_u[k] = cmd
    delay_line_kernel(ring, u0, k, cmd, applied)
    if model_step_kernel(prm, opts, x, applied, ts, pout) != 0:
        return False
    for i in range(3):
        l_tau[k, i] = pout[R_TAU + i]
        l_sat[k, i] = int(pout[R_FLAGS + i])
    return True


@njit(cache=True, error_model="numpy")
def _classical_loop(law, plant, sensor, refs, w, delay, ts, n, div_rad, logs):
    """:func:`_run_python` with the plant's step kernel and a law of
    :func:`~deltarobot.control.laws.classical_law`, `law` = (kind, model, params,
    state), reference windows of `w` rows. Returns (LoopStatus code, steps run)."""
    kind, rprm, cp, cs = law
    q_ref, qd_ref, qdd_ref = refs
    l_tm, l_tdm = logs[2], logs[3]
    applied = np.empty(3)
    cmd = np.empty(3)
    for k in range(n):
        if not _sense(k, plant, sensor, q_ref, div_rad, logs):
            return _DIVERGED, k
        if classical_law(kind, rprm, cp, cs, l_tm[k], l_tdm[k], q_ref[k:k + w],
                         qd_ref[k:k + w], qdd_ref[k:k + w], cmd) != 0:
            return _CONTROLLER_FAILED, k
        if not _actuate(k, cmd, delay, applied, plant, ts, logs):
            return _PLANT_FAILED, k
    return _DONE, n


@njit(cache=True, error_model="numpy")
def _law_loop(law, plant, sensor, refs, w, delay, ts, n, div_rad, logs):
    """:func:`_classical_loop` with any law of
    :func:`~deltarobot.control.laws.law_kernel` (the adaptive and learning ones): the
    same body on purpose, as the classical laws' loop must not reference law_kernel
    (it would compile the adaptive and learning laws for every run)."""
    kind, rprm, cp, cs = law
    q_ref, qd_ref, qdd_ref = refs
    l_tm, l_tdm = logs[2], logs[3]
    applied = np.empty(3)
    cmd = np.empty(3)
    for k in range(n):
        if not _sense(k, plant, sensor, q_ref, div_rad, logs):
            return _DIVERGED, k
        if law_kernel(kind, rprm, cp, cs, l_tm[k], l_tdm[k], q_ref[k:k + w], qd_ref[k:k + w],
                      qdd_ref[k:k + w], cmd) != 0:
            return _CONTROLLER_FAILED, k
        if not _actuate(k, cmd, delay, applied, plant, ts, logs):
            return _PLANT_FAILED, k
    return _DONE, n


@njit(cache=True, error_model="numpy")
def _mpc_loop(law, history, plant, sensor, refs, w, delay, ts, n, div_rad, logs):
    """:func:`_classical_loop` with the MPC's step
    :func:`~deltarobot.control.mpc.step.mpc_step`, `law` = (model, index, reals, ints,
    flags) of its buffers; saves its memory before the steps of `history` =
    :meth:`_MpcHistory.loop_args`."""
    rprm, mi, cs, mints, mflags = law
    steps, rspans, ispans, rsnap, isnap = history
    q_ref, qd_ref, qdd_ref = refs
    l_tm, l_tdm = logs[2], logs[3]
    applied = np.empty(3)
    cmd = np.empty(3)
    j = 0
    for k in range(n):
        if not _sense(k, plant, sensor, q_ref, div_rad, logs):
            return _DIVERGED, k
        if j < steps.size and steps[j] == k:
            copy_history(cs, rspans, rsnap[j], True)
            copy_history(mints, ispans, isnap[j], True)
            j += 1
        if mpc_step(rprm, mi, cs, mints, mflags, l_tm[k], l_tdm[k], q_ref[k:k + w],
                    qd_ref[k:k + w], qdd_ref[k:k + w], cmd) != 0:
            return _CONTROLLER_FAILED, k
        if not _actuate(k, cmd, delay, applied, plant, ts, logs):
            return _PLANT_FAILED, k
    return _DONE, n


def _run_compiled(plant: Any, ka: Any, law: CompiledLaw, history: _MpcHistory | None,
                  preview: int, sensor: Sensor, refs: Refs, delay: CommandDelay, ts: float,
                  n: int, logs: LoopLogs) -> tuple[LoopStatus, int]:
    args = ((ka.prm, ka.opts, ka.x, ka.out), sensor.kernel_args, refs, preview + 1,
            (delay.ring, delay.u0), ts, n, DIVERGENCE_RAD, logs.kernel_arrays())
    if law.kind == KIND_MPC:
        assert history is not None
        st, k = _mpc_loop((law.model, law.offsets, law.state, law.ints, law.flags),
                          history.loop_args(), *args)
    elif law.kind in CLASSICAL_KINDS:
        st, k = _classical_loop((law.kind, law.model, law.params, law.state), *args)
    else:
        st, k = _law_loop((law.kind, law.model, law.params, law.state), *args)
    plant.time += int(k) * ts  # the kernel advanced the shared state, not the clock
    return LoopStatus(int(st)), int(k)


_REPLAY_MAX = 100  # timed steps: the laws do the same work every step


def _timed_steps(m: int) -> np.ndarray:
    """The steps of a run of `m` steps whose compute time is measured: up to
    _REPLAY_MAX, evenly spaced."""
    return np.unique(np.linspace(0, m - 1, min(m, _REPLAY_MAX)).astype(np.int64))


class _MpcHistory:
    """The MPC's memory (:data:`~deltarobot.control.mpc.layout.HISTORY`) before each
    step a run of `n` steps will time, saved by the compiled loop, restored by
    :func:`_replay_timing`."""

    def __init__(self, law: CompiledLaw, n: int) -> None:
        assert law.offsets is not None
        self.steps = _timed_steps(n)
        self.rspans, self.ispans = history_spans(law.offsets)
        self.reals = np.empty((self.steps.size, int(self.rspans[:, 1].sum())))
        self.ints = np.empty((self.steps.size, int(self.ispans[:, 1].sum())), dtype=np.int64)

    def loop_args(self) -> tuple[np.ndarray, ...]:
        """(steps, real spans, int spans, real snapshots, int snapshots)."""
        return self.steps, self.rspans, self.ispans, self.reals, self.ints

    def restore(self, j: int, law: CompiledLaw) -> None:
        """The law's memory as it was before timed step number `j`."""
        copy_history(law.state, self.rspans, self.reals[j], False)
        copy_history(law.ints, self.ispans, self.ints[j], False)


def _replay_timing(ctrl: Controller, law: CompiledLaw, logs: LoopLogs, refs: Refs,
                   m: int, history: _MpcHistory | None) -> np.ndarray:
    """Controller compute time per step, s, measured by calling it from Python on the
    logged measurements (at up to _REPLAY_MAX evenly spaced steps; NaN elsewhere).
    The classical laws do the same work every step, so a sample gives the
    distribution. The MPC's work depends on its history (active constraints, warm
    start): the compiled loop saved its memory before each step to be timed
    (`history`), restored here, so each timed step does exactly the work it did in the
    run (a run that ended early times the planned steps it reached). The law's state
    is restored afterwards; a step that raises is NaN."""
    q_ref, qd_ref, qdd_ref = refs
    out = np.full(m, np.nan)
    idx = _timed_steps(m) if history is None else history.steps[history.steps < m]
    saved = [a.copy() for a in law.mutable()]
    clock = time.perf_counter_ns
    w = ctrl.preview + 1
    try:
        for j, k in enumerate(idx.tolist()):
            if history is not None:
                history.restore(j, law)
            tm = logs.theta_meas[k]
            tdm = logs.thetadot_meas[k]
            qr, qdr, qddr = q_ref[k:k + w], qd_ref[k:k + w], qdd_ref[k:k + w]
            c0 = clock()
            try:
                ctrl.compute(tm, tdm, qr, qdr, qddr)
            except DeltaError:
                continue
            out[k] = (clock() - c0) * 1e-9
    finally:
        for a, v in zip(law.mutable(), saved, strict=True):
            a[...] = v
    return out
