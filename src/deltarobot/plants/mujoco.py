"""The MuJoCo plant: the closed-chain multibody of :mod:`.mjcf` playing the real robot.

:class:`MujocoPlant` implements :class:`~deltarobot.plants.base.Plant` on the MJCF
built by :func:`~deltarobot.plants.mjcf.build_mjcf`; :class:`ClosedChain` and
:func:`closed_chain_torques` answer "what joint torques does the multibody need for
this motion", the reference the reduced model of :mod:`deltarobot.dynamics` is
compared with.

Closed-chain inverse dynamics. With q the 21 velocities of the model (3 actuated
hinges, 12 universal-joint hinges, the platform's 6) and Jc the 18 x 21 Jacobian of
the six connect constraints (site on the rod minus site on the platform), the
velocities that keep the loops closed are q' = Z thetadot with
Z = [I; -Jc_p^-1 Jc_a] (a: actuated, p: passive columns). The accelerations are
q'' = Z thetaddot + (0; -Jc_p^-1 Jcdot q'), and by virtual work (the constraint
forces Jc^T lambda do no work along Z) the actuator torques are

    tau = Z^T (M q'' + c),

with M (armature included) and c (gravity, Coriolis and centrifugal forces) MuJoCo's
own, Jcdot from ``mj_jacDot``. No soft-constraint term enters: this is the ideal
closed chain, which the simulation approaches as its loop gap goes to 0.
"""

from __future__ import annotations

import math
from typing import Literal

import mujoco
import numpy as np
from numba import njit

from .. import kinematics
from ..actuators import SAT_SPEED, SAT_TORQUE, SAT_VOLTAGE, clip_flagged
from ..errors import InputError
from ..robot import DeltaRobot
from .base import InputKind
from .mjcf import _ROD_TAGS, ActuatorKind, assembled_qpos, build_mjcf, layout

__all__ = ["ClosedChain", "MujocoPlant", "closed_chain_torques", "holding_torques"]

GapTracking = Literal["step", "substep", "off"]


def _vec3(x: object, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.shape != (3,):
        raise InputError(f"{what} must have shape (3,), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{what} = {a.tolist()} must be finite")
    return a


def _site_pairs(m: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    s1 = [m.site(f"rod{i + 1}{t}_end").id for i in range(3) for t in _ROD_TAGS]
    s2 = [m.site(f"plat{i + 1}{t}").id for i in range(3) for t in _ROD_TAGS]
    return np.array(s1), np.array(s2)


class ClosedChain:
    """Closed-chain kinematics and inverse dynamics on a MuJoCo model of the robot.

    Parameters
    ----------
    robot : DeltaRobot
    model : mujoco.MjModel, optional
        A model built by :func:`~deltarobot.plants.mjcf.build_mjcf` for `robot`
        (default: built here, torque actuators, dt = 1e-4 s). It is not modified; the
        analysis has its own ``MjData``.
    """

    def __init__(self, robot: DeltaRobot, model: mujoco.MjModel | None = None):
        self.robot = robot
        self.model = model if model is not None else mujoco.MjModel.from_xml_string(
            build_mjcf(robot))
        self.data = mujoco.MjData(self.model)
        self.layout = layout()
        m = self.model
        self._s1, self._s2 = _site_pairs(m)
        self._b1 = m.site_bodyid[self._s1]
        self._b2 = m.site_bodyid[self._s2]
        self._act = self.layout.theta_dof
        self._pas = np.setdiff1d(np.arange(m.nv), self._act)
        self._jc = np.zeros((18, m.nv))
        self._jcdot = np.zeros((18, m.nv))
        self._tmp = np.zeros((3, m.nv))
        self._tmp2 = np.zeros((3, m.nv))

    def set_pose(self, theta: object) -> None:
        """Assemble the model at actuator angles `theta` (3,) (zero velocity)."""
        d = self.data
        d.qpos[:] = assembled_qpos(self.robot, _vec3(theta, "theta"))
        d.qvel[:] = 0.0
        mujoco.mj_fwdPosition(self.model, d)

    def constraint_jacobian(self, out: np.ndarray | None = None) -> np.ndarray:
        """Jc (18, nv): d(site on rod - site on platform)/dq at the current pose."""
        m, d = self.model, self.data
        jc = self._jc if out is None else out
        for k in range(6):
            mujoco.mj_jacSite(m, d, self._tmp, None, int(self._s1[k]))
            mujoco.mj_jacSite(m, d, self._tmp2, None, int(self._s2[k]))
            jc[3 * k:3 * k + 3] = self._tmp - self._tmp2
        return jc

    def velocity_map(self) -> np.ndarray:
        """Z (nv, 3) = dq/dtheta of the closed chain at the current pose (q' = Z thetadot)."""
        jc = self.constraint_jacobian()
        z = np.zeros((self.model.nv, 3))
        z[self._act] = np.eye(3)
        z[self._pas] = -np.linalg.solve(jc[:, self._pas], jc[:, self._act])
        return z

    def motion(self, theta: object, thetadot: object,
               thetaddot: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Set the closed chain in motion: (Z (nv, 3), q' (nv,), q'' (nv,)).

        The model is assembled at `theta`, its velocities q' = Z thetadot are set,
        and q'' = Z thetaddot + (0; -Jc_p^-1 Jcdot q') are the accelerations that
        keep the loops closed (Jcdot from ``mj_jacDot``).
        """
        m, d = self.model, self.data
        self.set_pose(theta)
        w = _vec3(thetadot, "thetadot")
        acc = _vec3(thetaddot, "thetaddot")
        z = self.velocity_map()
        jc = self._jc
        d.qvel[:] = z @ w
        mujoco.mj_fwdVelocity(m, d)  # cvel, cdof_dot, qfrc_bias at this velocity
        for k in range(6):
            mujoco.mj_jacDot(m, d, self._tmp, None, d.site_xpos[self._s1[k]], int(self._b1[k]))
            mujoco.mj_jacDot(m, d, self._tmp2, None, d.site_xpos[self._s2[k]],
                             int(self._b2[k]))
            self._jcdot[3 * k:3 * k + 3] = self._tmp - self._tmp2
        qacc = np.zeros(m.nv)
        qacc[self._act] = acc
        rhs = jc[:, self._act] @ acc + self._jcdot @ d.qvel
        qacc[self._pas] = -np.linalg.solve(jc[:, self._pas], rhs)
        return z, d.qvel.copy(), qacc

    def torques(self, theta: object, thetadot: object, thetaddot: object) -> np.ndarray:
        """Actuator torques (3,) N m the multibody needs for (theta, thetadot, thetaddot).

        tau = Z^T (M q'' + c) (module doc). Rigid body only (no friction, no joint
        damping), armature included.
        """
        z, _, qacc = self.motion(theta, thetadot, thetaddot)
        ma = np.zeros(self.model.nv)
        mujoco.mj_mulM(self.model, self.data, ma, qacc)
        return z.T @ (ma + self.data.qfrc_bias)

    def holding_torques(self, theta: object) -> np.ndarray:
        """Torques (3,) N m that hold the multibody still at `theta`: Z^T c at q' = 0."""
        self.set_pose(theta)
        z = self.velocity_map()
        mujoco.mj_fwdVelocity(self.model, self.data)
        return z.T @ self.data.qfrc_bias


def _batch(fn, *arrays: object) -> np.ndarray:
    arrs = np.broadcast_arrays(*[np.asarray(a, dtype=np.float64) for a in arrays])
    shape = arrs[0].shape
    if len(shape) == 0 or shape[-1] != 3:
        raise InputError(f"arguments must have shape (..., 3), got {shape}")
    flat = [np.ascontiguousarray(a.reshape(-1, 3)) for a in arrs]
    out = np.empty_like(flat[0])
    for n in range(out.shape[0]):
        out[n] = fn(*(f[n] for f in flat))
    return out.reshape(shape)


def closed_chain_torques(robot: DeltaRobot, theta: object, thetadot: object,
                         thetaddot: object, *, chain: ClosedChain | None = None) -> np.ndarray:
    """Joint torques the MuJoCo multibody needs for a motion, (..., 3) N m.

    The reference for :func:`deltarobot.dynamics.inverse_dynamics`: the ideal closed
    chain of :func:`~deltarobot.plants.mjcf.build_mjcf` (two real rods per lower arm,
    universal joints, a free platform), solved as described in the module doc. Rigid
    body only: friction is left out, the reflected rotor inertia is in (as in
    dynamics).

    Parameters
    ----------
    robot : DeltaRobot
    theta, thetadot, thetaddot : array_like, shape (..., 3)
        rad, rad/s, rad/s^2; broadcast together.
    chain : ClosedChain, optional
        Reuse a built model (saves building it per call).

    Returns
    -------
    ndarray, shape (..., 3)
    """
    cc = chain if chain is not None else ClosedChain(robot)
    return _batch(cc.torques, theta, thetadot, thetaddot)


def holding_torques(robot: DeltaRobot, theta: object, *,
                    chain: ClosedChain | None = None) -> np.ndarray:
    """Torques (..., 3) N m that hold the MuJoCo multibody still at `theta` (..., 3)."""
    cc = chain if chain is not None else ClosedChain(robot)
    return _batch(cc.holding_torques, theta)


# --------------------------------------------------------------------------------------
# Drives (the rules of deltarobot.actuators, applied per control or physics step)
# --------------------------------------------------------------------------------------

# Drive constants, packed for the kernels below.
_K, _KBKR, _RA, _ILIM, _WMAX, _TMAX, _VMAX, _ALPHA, _MEAN = range(9)


@njit(cache=True, error_model="numpy")
def _torque_drive(c, u, qvel, dof, ctrl, applied, flags):
    """Torque command: clip to +/- torque_max; above the speed limit no torque that
    would speed the joint up. Writes ctrl (MuJoCo's) and applied (3,), sets the SAT_*
    bits of flags (3,). Returns False (and writes nothing) if u is not finite."""
    for j in range(3):
        if not math.isfinite(u[j]):
            return False
    for j in range(3):
        t, f = clip_flagged(u[j], c[_TMAX], SAT_TORQUE)
        flags[j] = f
        w = qvel[dof[j]]
        if abs(w) > c[_WMAX] and t * w > 0.0:
            t = 0.0
            flags[j] |= SAT_SPEED
        ctrl[j] = t
        applied[j] = t
    return True


@njit(cache=True, error_model="numpy")
def _max_gap_rows(e):
    """Largest norm of the 3-vectors e[0:3], e[3:6], ... e[15:18] (m)."""
    g = 0.0
    for k in range(6):
        x, y, z = e[3 * k], e[3 * k + 1], e[3 * k + 2]
        g = max(g, x * x + y * y + z * z)
    return math.sqrt(g)


@njit(cache=True, error_model="numpy")
def _max_gap_sites(xpos, s1, s2):
    """Largest distance between the site pairs (s1[k], s2[k]) of xpos (nsite, 3) (m)."""
    g = 0.0
    for k in range(s1.shape[0]):
        a, b = s1[k], s2[k]
        x = xpos[a, 0] - xpos[b, 0]
        y = xpos[a, 1] - xpos[b, 1]
        z = xpos[a, 2] - xpos[b, 2]
        g = max(g, x * x + y * y + z * z)
    return math.sqrt(g)


@njit(cache=True, error_model="numpy")
def _voltage_drive(c, v_cmd, qvel, dof, cur, inductive, ctrl, flags):
    """One physics step of the voltage drive and DC motor.

    Voltage clipped to +/- voltage_max; above the speed limit the voltage is cut back
    to the back-EMF. La = 0 (inductive False): ctrl = the voltage for MuJoCo's affine
    actuator, cur = the algebraic current (clipped to the current limit, as the
    actuator's force range does). La > 0: with the speed held over the step,
    i(t) = i_ss + (i0 - i_ss) exp(-t Ra/La), i_ss = (v - Kb Kr w)/Ra, exactly; ctrl =
    the torque of the step's mean current, cur = the current at its end, both
    clipped to the current limit.
    """
    for j in range(3):
        v, f = clip_flagged(v_cmd[j], c[_VMAX], SAT_VOLTAGE)
        flags[j] |= f
        w = qvel[dof[j]]
        emf = c[_KBKR] * w
        if abs(w) > c[_WMAX] and (v - emf) * w > 0.0:
            v = emf
            flags[j] |= SAT_SPEED
        i_ss = (v - emf) / c[_RA]
        ilim = c[_ILIM]
        if inductive:
            i0 = cur[j]
            i_mean = i_ss + (i0 - i_ss) * c[_MEAN]
            i1 = i_ss + (i0 - i_ss) * c[_ALPHA]
            if i1 > ilim or i1 < -ilim or i_mean > ilim or i_mean < -ilim:
                flags[j] |= SAT_TORQUE
            cur[j] = min(ilim, max(-ilim, i1))
            ctrl[j] = c[_K] * min(ilim, max(-ilim, i_mean))
        else:
            if i_ss > ilim or i_ss < -ilim:
                flags[j] |= SAT_TORQUE
            cur[j] = min(ilim, max(-ilim, i_ss))
            ctrl[j] = v


class MujocoPlant:
    """The MuJoCo multibody as a :class:`~deltarobot.plants.base.Plant`.

    Parameters
    ----------
    robot : DeltaRobot
        The plant's "true" robot (friction, limits and actuator from its file).
    dt : float
        Physics time step, s (the loop stiffness follows it; see :mod:`.mjcf`).
    input : {"torque", "voltage"}
        ``"torque"``: u is the joint torque (N m), clipped to +/- torque_max; above
        the drive's speed limit (speed_max / Kr) a torque that would speed the joint
        up is zeroed (checked at each control instant). Fast path: one
        ``mj_step(nstep=n)`` call per control period.
        ``"voltage"``: u is the armature voltage (V) of docs/model.md's DC motor, clipped
        to +/- voltage_max. With La = 0 the motor is MuJoCo's affine actuator (current
        limit as its force range); with La > 0 the current is integrated here at each
        physics step (exactly, with the joint speed held over the step). Both step
        MuJoCo one physics step at a time (to apply the speed limit, flag the limits
        and, La > 0, update the current): slower than torque input.
        The limit rules are those of :mod:`deltarobot.actuators`.
    integrator : str
        MuJoCo's integrator (see :func:`~deltarobot.plants.mjcf.build_mjcf`). The
        default "Euler" (semi-implicit) is first order: its positions lead the true
        motion by about dt/2 times the speed (6e-5 rad after a 0.1 rad PD move in
        0.1 s at dt = 0.1 ms), while "RK4" stays within 2e-7 rad of the reduced model
        on the same move at about four times the cost per step. Scenarios use "RK4"
        (``[plant] integrator``).
    track_gap : {"step", "substep", "off"}
        When the running maximum of the loop gap (:attr:`max_loop_gap`) is updated:
        once per control step (default: the state the last physics step started
        from, read from MuJoCo's constraint residuals at no cost), at every physics
        step (steps MuJoCo one step at a time: slower), or never.

    Notes
    -----
    Friction: viscous as joint damping, Coulomb as MuJoCo's frictionloss (true
    stick-slip, not smoothed); the Stribeck excess is not modelled in this plant.
    Encoders, noise and delay belong to :mod:`deltarobot.sensors`, not to the plant.
    """

    def __init__(self, robot: DeltaRobot, dt: float = 1e-4, input: InputKind = "torque", *,
                 integrator: str = "Euler", track_gap: GapTracking = "step"):
        if input not in ("torque", "voltage"):
            raise InputError(f"input = {input!r} must be 'torque' or 'voltage'")
        if track_gap not in ("step", "substep", "off"):
            raise InputError(f"track_gap = {track_gap!r} must be 'step', 'substep' or 'off'")
        act = robot.actuator
        if input == "voltage" and act is None:
            raise InputError(f"robot {robot.name!r} has no [actuator] section, so it has no "
                             "voltage input; use input='torque'")
        self.robot = robot
        self.input: InputKind = input
        self.dt = float(dt)
        self.track_gap: GapTracking = track_gap
        self._inductive = bool(input == "voltage" and act is not None and act.inductance > 0)
        kind: ActuatorKind = "voltage" if input == "voltage" and not self._inductive \
            else "torque"
        self.xml = build_mjcf(robot, dt, actuator=kind, integrator=integrator)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self.layout = layout()
        self.chain = ClosedChain(robot, self.model)
        m = self.model
        self._s1, self._s2 = _site_pairs(m)
        d = self.data
        # MjData's fixed-size arrays, as views (each attribute access costs ~1 us)
        self._qvel, self._ctrl_mj, self._site_xpos = d.qvel, d.ctrl, d.site_xpos
        self._platform = m.body("platform").id
        self._th = self.layout.theta_qpos
        self._dof = np.ascontiguousarray(self.layout.theta_dof, dtype=np.int64)
        k = self.layout.platform_qpos
        self._pq = slice(k, k + 3)
        c = np.zeros(9)
        c[_TMAX] = robot.torque_max
        c[_WMAX] = math.inf
        if act is not None:
            c[_K] = act.efficiency * act.gear_ratio * act.torque_constant  # N m / A
            c[_KBKR] = act.back_emf_constant * act.gear_ratio
            c[_RA] = act.resistance
            c[_ILIM] = min(act.current_max, robot.torque_max / c[_K])
            c[_WMAX] = act.joint_speed_max
            c[_VMAX] = act.voltage_max
            if self._inductive:
                x = act.resistance * self.dt / act.inductance
                c[_ALPHA] = math.exp(-x)
                c[_MEAN] = -math.expm1(-x) / x
        self._c = c
        self._fext = np.zeros(3)
        self._current = np.zeros(3)
        self._applied = np.zeros(3)
        self._flags = np.zeros(3, dtype=np.int64)
        self._ctrl = np.zeros(3)
        self.time = 0.0
        self._gap_max = 0.0
        self._dt_ok, self._n_ok = -1.0, 0
        self.reset(np.full(3, float(m.qpos0[self._th[0]])))

    # ----------------------------------------------------------------------------- state
    def reset(self, theta: np.ndarray, thetadot: np.ndarray | None = None) -> None:
        """Assemble the robot at `theta` (3,) rad with speeds `thetadot` (3,) rad/s.

        The passive joints are set by geometry (:func:`~.mjcf.assembled_qpos`) and the
        velocities by the closed-chain map (q' = Z thetadot), so every loop is closed
        at t = 0 to rounding (:meth:`loop_gap`). Time 0. Voltage input with La > 0:
        the currents start at the value whose torque gives zero acceleration
        (V thetadot + G + tau_f - J^T F, MuJoCo's, with the Coulomb sign smoothed as
        in :mod:`deltarobot.actuators`), clipped to the current limit. The external
        force set by :meth:`set_external_force` stays.

        Raises
        ------
        InputError
            theta outside [theta_min, theta_max], a non-finite value, or a pose that
            does not assemble (:class:`~deltarobot.errors.UnreachableError`).
        """
        th = _vec3(theta, "theta")
        w = np.zeros(3) if thetadot is None else _vec3(thetadot, "thetadot")
        lim = self.robot.limits
        if np.any(th < lim.theta_min) or np.any(th > lim.theta_max):
            raise InputError(f"theta = {th.tolist()} rad is outside the actuator limits "
                             f"[{lim.theta_min:.6g}, {lim.theta_max:.6g}] rad")
        m, d = self.model, self.data
        q = assembled_qpos(self.robot, th)
        self.chain.set_pose(th)
        z = self.chain.velocity_map()
        mujoco.mj_resetData(m, d)
        d.qpos[:] = q
        d.qvel[:] = z @ w
        d.xfrc_applied[self._platform, :3] = self._fext
        mujoco.mj_forward(m, d)
        self.time = 0.0
        self._flags[:] = 0
        self._current[:] = 0.0
        self._applied[:] = 0.0
        if self._inductive:
            fr = self.robot.friction
            jac = kinematics.jacobian(self.robot, th)
            hold = (z.T @ d.qfrc_bias + fr.viscous * w + fr.coulomb * np.tanh(w / fr.smoothing)
                    - jac.T @ self._fext)
            c = self._c
            self._current[:] = np.clip(hold / c[_K], -c[_ILIM], c[_ILIM])
            self._applied[:] = c[_K] * self._current
        self._gap_max = self.loop_gap()

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(theta, thetadot), each (3,): actuated hinge angles (rad) and speeds (rad/s)."""
        d = self.data
        return d.qpos[self._th], d.qvel[self._dof]

    def tcp(self) -> np.ndarray:
        """Platform centre (3,) m: the free body's position (its origin is the TCP)."""
        return self.data.qpos[self._pq].copy()

    @property
    def applied_torque(self) -> np.ndarray:
        """Joint torque (3,) N m applied over the last step (voltage: at its end)."""
        return self._applied.copy()

    @property
    def saturated(self) -> np.ndarray:
        """(3,) bool: a drive limit (torque, current, voltage or speed) was hit."""
        return self._flags != 0

    @property
    def saturation_flags(self) -> np.ndarray:
        """(3,) int: the SAT_* bits of :mod:`deltarobot.actuators` seen in the last step."""
        return self._flags.copy()

    @property
    def current(self) -> np.ndarray:
        """Motor currents (3,) A at the end of the last step (voltage input; torque
        input: the torque-equivalent current, zeros without actuator)."""
        if self.input == "torque":
            k = self._c[_K]
            return self._applied / k if k > 0 else np.zeros(3)
        return self._current.copy()

    def set_external_force(self, force: np.ndarray) -> None:
        """Apply a constant force (3,) N on the platform at the TCP, base frame."""
        self._fext = _vec3(force, "force").copy()
        self.data.xfrc_applied[self._platform, :3] = self._fext

    # ----------------------------------------------------------------------------- loops
    def loop_gap(self) -> float:
        """Largest distance (m) between the two sites of the six connect constraints now."""
        mujoco.mj_kinematics(self.model, self.data)
        return float(_max_gap_sites(self._site_xpos, self._s1, self._s2))

    @property
    def max_loop_gap(self) -> float:
        """Largest loop gap (m) seen since the last reset (see ``track_gap``)."""
        return self._gap_max

    def _track_substep(self) -> None:
        # efc_pos of the 18 equality rows (MuJoCo puts equalities first): the gap
        # vectors of the state this physics step started from
        g = _max_gap_rows(self.data.efc_pos)
        if g > self._gap_max:
            self._gap_max = g

    def energy(self) -> tuple[float, float]:
        """(kinetic, potential) energy of the multibody now, J (potential: gravity, z = 0
        at the base; kinetic includes the reflected rotor inertia)."""
        m, d = self.model, self.data
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_energyPos(m, d)
        mujoco.mj_energyVel(m, d)
        return float(d.energy[1]), float(d.energy[0])

    # ------------------------------------------------------------------------------ step
    def _substeps(self, dt: float) -> int:
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
            raise InputError(f"dt = {dt!r} s must be a positive multiple of the physics "
                             f"step {self.dt:g} s")
        n = round(dt / self.dt)
        if n < 1 or abs(n * self.dt - dt) > 1e-6 * dt:
            raise InputError(f"dt = {dt!r} s must be a positive multiple of the physics "
                             f"step {self.dt:g} s")
        self._dt_ok, self._n_ok = dt, n
        return n

    def step(self, u: np.ndarray, dt: float) -> None:
        """Advance `dt` s (a multiple of the physics step) with `u` (3,) held.

        `u` is the joint torque (N m) or the armature voltage (V), see ``input``.
        """
        n = self._substeps(dt) if dt != self._dt_ok else self._n_ok
        if not (type(u) is np.ndarray and u.shape == (3,) and u.dtype == np.float64):
            u = np.asarray(u, dtype=np.float64)
            if u.shape != (3,):
                raise InputError(f"u must have shape (3,), got {u.shape}")
        m, d = self.model, self.data
        substep = self.track_gap == "substep"
        if self.input == "torque":
            if not _torque_drive(self._c, u, self._qvel, self._dof, self._ctrl_mj,
                                 self._applied, self._flags):
                raise InputError(f"u = {u.tolist()} must be finite (N m)")
            if substep:
                for _ in range(n):
                    mujoco.mj_step(m, d)
                    self._track_substep()
            else:
                mujoco.mj_step(m, d, nstep=n)
        else:
            if not np.all(np.isfinite(u)):
                raise InputError(f"u = {u.tolist()} must be finite (V)")
            self._flags[:] = 0
            for _ in range(n):
                _voltage_drive(self._c, u, self._qvel, self._dof, self._current,
                               self._inductive, self._ctrl_mj, self._flags)
                mujoco.mj_step(m, d)
                if substep:
                    self._track_substep()
            if not self._inductive:  # the current at the end of the step
                _voltage_drive(self._c, u, self._qvel, self._dof, self._current, False,
                               self._ctrl, self._flags)
            self._applied[:] = self._c[_K] * self._current
        self.time += n * self.dt
        if self.track_gap == "step":
            self._track_substep()
