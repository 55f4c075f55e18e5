"""The reduced-model plant against a reference integration (scipy's DOP853 at tight
tolerance on a right-hand side written here from the public dynamics/actuator API),
energy conservation, virtual work (external force), and the drive limits."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from numba import njit
from scipy.integrate import solve_ivp

import deltarobot as dr
from deltarobot import actuators as ac
from deltarobot import dynamics as dy
from deltarobot import kinematics as kin
from deltarobot.errors import InputError
from deltarobot.plants import ModelPlant, Plant
from deltarobot.plants.model import model_step_kernel, stable_substep

RL5 = dr.load_robot("rl5-1450")
LAB = dr.load_robot("lab")
TH_RL5 = kin.inverse(RL5, np.array([0.1, 0.05, -1.0]))
TH_LAB = kin.inverse(LAB, np.array([0.03, -0.04, -0.36]))
ZERO3 = np.zeros(3)
ZERO3.setflags(write=False)


def exact(robot):
    """The robot the plant simulates: the rods' real inertia, whatever `robot` carries
    (the presets keep the thesis' lumped split, a controller's model choice)."""
    return robot.replace(masses={"rod_model": "exact"})


def rhs(robot, x, u, input="torque", fext=ZERO3):
    """xdot of (theta, thetadot[, i]) from the public API: drive, friction, J^T F, with
    the rods' real inertia."""
    robot = exact(robot)
    th, td = x[:3], x[3:6]
    if input == "torque":
        tau = ac.torque_drive(robot, u, td).torque
        tail = []
    else:
        la = robot.actuator.inductance
        out = ac.voltage_drive(robot, u, td, current=x[6:9] if la > 0 else None)
        tau = out.torque
        tail = [out.current_rate] if la > 0 else []
    jac = kin.jacobian(robot, th)
    qdd = dy.forward_dynamics(robot, th, td, tau + jac.T @ fext - ac.friction_torque(robot, td))
    return np.concatenate([td, qdd] + tail)


def reference_run(robot, x0, control, n, ts, input="torque", fext=ZERO3):
    """n control periods, each integrated by solve_ivp (DOP853, rtol 1e-11) with the
    input control(x) held; returns the states at the period ends (n, len(x0))."""
    x = np.array(x0, dtype=float)
    out = []
    for _ in range(n):
        u = control(x)
        sol = solve_ivp(lambda t, y, u=u: rhs(robot, y, u, input, fext), (0.0, ts), x,
                        method="DOP853", rtol=1e-11, atol=1e-12)
        x = sol.y[:, -1]
        out.append(x.copy())
    return np.array(out)


def pd_control(robot, th_goal, kp, kd):
    def control(x):
        return dy.gravity(robot, x[:3]) + kp * (th_goal - x[:3]) - kd * x[3:6]
    return control


def plant_run(plant, x0, control, n, ts):
    plant.reset(x0[:3], x0[3:6])
    out = []
    for _ in range(n):
        th, td = plant.state()
        x = np.concatenate([th, td, plant.current])
        plant.step(control(x), ts)
        th, td = plant.state()
        out.append(np.concatenate([th, td, plant.current]))
    return np.array(out)


# --------------------------------------------------------------------------------------


def test_follows_the_plant_protocol():
    # reference: the Plant protocol (plants/base.py) and kinematics.forward for tcp()
    plant = ModelPlant(RL5)
    assert isinstance(plant, Plant)
    assert plant.input == "torque" and plant.time == 0.0
    plant.reset(TH_RL5)
    plant.step(dy.gravity(RL5, TH_RL5), 1e-3)
    assert plant.time == pytest.approx(1e-3)
    np.testing.assert_array_equal(plant.tcp(), kin.forward(RL5, plant.state()[0]))


@pytest.mark.parametrize("coulomb", [True, False], ids=["coulomb", "no-coulomb"])
@pytest.mark.parametrize("robot,th0,kp,kd", [
    pytest.param(RL5, TH_RL5, 3000.0, 120.0, id="rl5"),
    pytest.param(RL5.replace(masses={"rod_model": "exact"}).with_payload(1.0), TH_RL5,
                 3000.0, 120.0, id="rl5-exact-payload"),
    pytest.param(LAB, TH_LAB, 60.0, 2.0, id="lab"),
])
def test_rk4_and_adaptive_match_reference_integration(robot, th0, kp, kd, coulomb):
    # reference: solve_ivp DOP853 at rtol 1e-11 on rhs() (public API), same held inputs.
    # A PD move of 0.1 rad per joint from rest, 60 ms at 1 kHz. Bounds (measured
    # 0.7-2.0e-6 rad, 0.8-1.6e-4 rad/s with Coulomb friction; 2e-14 rad without):
    # the default RK4 (2 sub-steps) is first-order accurate across the tanh-smoothed
    # Coulomb friction's transition at the start from rest, fourth order without it;
    # the adaptive integrator (rtol 1e-9) resolves the transition
    if not coulomb:
        robot = robot.replace(friction={"coulomb": 0.0})
    goal = th0 + np.array([0.1, -0.1, 0.05])
    ctrl = pd_control(robot, goal, kp, kd)
    x0 = np.concatenate([th0, np.zeros(3)])
    ref = reference_run(robot, x0, ctrl, 60, 1e-3)
    rk4 = plant_run(ModelPlant(robot), x0, ctrl, 60, 1e-3)[:, :6]
    err_th = np.max(np.abs(rk4[:, :3] - ref[:, :3]))
    err_w = np.max(np.abs(rk4[:, 3:] - ref[:, 3:]))
    if coulomb:
        assert err_th < 3e-6 and err_w < 2e-4
    else:
        assert err_th < 2e-13 and err_w < 1e-11
    ada = plant_run(ModelPlant(robot, integrator="adaptive", rtol=1e-9, atol=1e-11), x0, ctrl,
                    60, 1e-3)[:, :6]
    assert np.max(np.abs(ada[:, :3] - ref[:, :3])) < 1e-11
    assert np.max(np.abs(ada[:, 3:] - ref[:, 3:])) < 1e-9
    assert np.max(np.abs(ref[-1, 3:])) > 0.3  # it moved


def test_rk4_converges_with_order_4_without_coulomb_friction():
    # reference: solve_ivp as above; RK4's global error falls ~16x per halving of h
    robot = RL5.replace(friction={"coulomb": 0.0})
    ctrl = pd_control(robot, TH_RL5 + 0.1, 3000.0, 120.0)
    x0 = np.concatenate([TH_RL5, np.zeros(3)])
    ref = reference_run(robot, x0, ctrl, 30, 2e-3)
    errs = [np.max(np.abs(plant_run(ModelPlant(robot, substeps=n), x0, ctrl, 30, 2e-3)[:, :6]
                          - ref)) for n in (1, 2)]
    assert 10 < errs[0] / errs[1] < 24


@pytest.mark.parametrize("coulomb", [True, False], ids=["coulomb", "no-coulomb"])
@pytest.mark.parametrize("inductance", [7.2e-3, 0.0])
def test_voltage_input_matches_reference_integration(inductance, coulomb):
    # reference: as above, with the DC motor (La > 0: the currents are states, 4.5 A
    # peak). Measured with Coulomb friction 3.0e-7 rad and 5.9e-5 A with La, 1.6e-6 rad
    # without; without Coulomb 9.4e-9 rad and 3.8e-6 A (the back-EMF damping and the
    # armature, Ra/La = 250 1/s, are fast modes: h lambda ~ 0.1-0.2 at 0.5 ms)
    robot = RL5.replace(actuator={"inductance": inductance})
    if not coulomb:
        robot = robot.replace(friction={"coulomb": 0.0})
    goal = TH_RL5 + np.array([0.05, -0.05, 0.02])
    a = robot.actuator
    kt = a.efficiency * a.gear_ratio * a.torque_constant

    def ctrl(x):  # a PD law on torque, turned into a voltage through Ra and the back-EMF
        tau = dy.gravity(robot, x[:3]) + 3000.0 * (goal - x[:3]) - 120.0 * x[3:6]
        return a.resistance * tau / kt + a.back_emf_constant * a.gear_ratio * x[3:6]

    plant = ModelPlant(robot, input="voltage")
    plant.reset(TH_RL5)
    x0 = np.concatenate([TH_RL5, np.zeros(3)] + ([plant.current] if inductance else []))
    ref = reference_run(robot, x0, ctrl, 40, 1e-3, input="voltage")
    got = plant_run(plant, x0, ctrl, 40, 1e-3)[:, :x0.size]
    err_th = np.max(np.abs(got[:, :3] - ref[:, :3]))
    err_i = np.max(np.abs(got[:, 6:] - ref[:, 6:])) if inductance else 0.0
    if coulomb:
        assert err_th < 3e-6 and err_i < 1e-4
    else:
        assert err_th < 2e-8 and err_i < 1e-5
    assert np.max(np.abs(ref[-1, 3:6])) > 0.1
    assert not np.any(plant.saturated)


def _free_motion_energy_drift(robot, substeps, t_end=0.3):
    """Max |E - E0| (E = T + U - tau.theta) of the frictionless plant under a constant
    torque, U from the body heights (as in test_dynamics)."""
    tau = dy.gravity(robot, TH_RL5) + np.array([30.0, -25.0, 10.0])
    plant = ModelPlant(robot, substeps=substeps)
    plant.reset(TH_RL5)
    m = robot.masses

    def energy():
        th, td = plant.state()
        bz = -robot.geometry.la * np.sin(th)
        pz = plant.tcp()[2]
        u = robot.gravity * (-m.ma * m.lc * np.sum(np.sin(th)) + (m.elbow_mass + m.mb)
                             * np.sum(bz) + (m.mtcp + m.payload + 3 * m.mb) * pz)
        return dy.kinetic_energy(exact(robot), th, td) + u - tau @ th

    e0 = energy()
    drift = 0.0
    for _ in range(int(round(t_end / 1e-3))):
        plant.step(tau, 1e-3)
        drift = max(drift, abs(energy() - e0))
    return drift, plant.state()[1]


@pytest.mark.parametrize("rod_model", ["lumped", "exact"])
def test_energy_conserved_in_free_frictionless_motion(rod_model):
    # reference: energy conservation (docs/model.md) of the exact-rod model, which the
    # plant simulates whatever rod_model the robot carries. Bound: the default RK4
    # (2 x 0.5 ms per 1 ms step) drifts < 1e-12 J over 0.3 s while the joints reach
    # 3 rad/s (measured 2.6e-13 J); one sub-step (1 ms) drifts ~16x more (order 4;
    # measured 13.0x, near the rounding floor of ~3e-14 J)
    robot = RL5.replace(masses={"rod_model": rod_model},
                        friction={"viscous": 0.0, "coulomb": 0.0})
    d2, w = _free_motion_energy_drift(robot, 2)
    d1, _ = _free_motion_energy_drift(robot, 1)
    assert np.max(np.abs(w)) > 1.0
    assert d2 < 1e-12
    assert 10 < d1 / d2 < 24


def _pd_run(plant, th0, control, n):
    plant.reset(th0)
    out = []
    for _ in range(n):
        th, td = plant.state()
        plant.step(control(np.concatenate([th, td])), 1e-3)
        out.append(np.concatenate(plant.state()))
    return np.array(out)


def test_plant_simulates_the_exact_rods_whatever_the_robot_carries():
    # The plant is the truth: a robot with rod_model = "lumped" (the presets' default)
    # is simulated with the rods' real inertia. Reference 1: the plant of the same robot
    # with rod_model = "exact" (bit-equal). Reference 2 (independent): the MuJoCo
    # multibody (real rod bodies, closed loops), integrated by MuJoCo's RK4 at 0.1 ms
    # (its Euler is first order: 6e-5 rad off on this move), frictionless, under the
    # same PD law for 100 ms. Measured: 2.2e-7 rad, 7.1e-6 rad/s; simulating the lumped
    # split instead errs by 1.4e-3 rad and 4.4e-2 rad/s against MuJoCo.
    from deltarobot.plants.mujoco import MujocoPlant

    lumped = RL5.with_payload(1.0).replace(friction={"coulomb": 0.0})
    assert lumped.masses.rod_model == "lumped"
    exact_robot = exact(lumped)
    plant = ModelPlant(lumped)
    assert plant.robot.masses.rod_model == "exact"
    assert plant.robot.masses.payload == 1.0
    assert stable_substep(lumped) == stable_substep(exact_robot)
    ctrl = pd_control(lumped, TH_RL5 + np.array([0.1, -0.1, 0.05]), 3000.0, 120.0)
    got = _pd_run(plant, TH_RL5, ctrl, 100)
    np.testing.assert_array_equal(got, _pd_run(ModelPlant(exact_robot), TH_RL5, ctrl, 100))
    mj = _pd_run(MujocoPlant(lumped, dt=1e-4, integrator="RK4"), TH_RL5, ctrl, 100)
    assert np.max(np.abs(mj[:, 3:])) > 1.0  # it moved
    assert np.max(np.abs(got[:, :3] - mj[:, :3])) < 1e-6
    assert np.max(np.abs(got[:, 3:] - mj[:, 3:])) < 3e-5


def test_external_force_enters_by_virtual_work():
    # reference: virtual work, a platform force F is balanced by joint torques -J^T F
    # (J from kinematics.jacobian); the robot then stays still
    robot = RL5.replace(friction={"coulomb": 0.0})
    f = np.array([30.0, -20.0, -50.0])
    plant = ModelPlant(robot)
    plant.set_external_force(f)
    plant.reset(TH_RL5)
    u = dy.gravity(robot, TH_RL5) - kin.jacobian(robot, TH_RL5).T @ f
    for _ in range(200):
        plant.step(u, 1e-3)
    th, td = plant.state()
    assert np.max(np.abs(th - TH_RL5)) < 1e-12 and np.max(np.abs(td)) < 1e-11
    # without the balancing term the platform starts to move as 1/2 t^2 J M^-1 J^T F
    # (from rest, frictionless, gravity held; t = 10 ms: the second-order terms of the
    # motion are ~1e-4 of it)
    robot = robot.replace(friction={"viscous": 0.0})
    plant = ModelPlant(robot)
    plant.set_external_force(f)
    plant.reset(TH_RL5)
    p0 = plant.tcp()
    for _ in range(10):
        plant.step(dy.gravity(robot, TH_RL5), 1e-3)
    jac, m = kin.jacobian(robot, TH_RL5), dy.mass_matrix(exact(robot), TH_RL5)
    pred = 0.5 * 0.01**2 * jac @ np.linalg.solve(m, jac.T @ f)
    dp = plant.tcp() - p0
    assert np.linalg.norm(dp - pred) < 2e-4 * np.linalg.norm(pred)


def test_voltage_hold_at_trim():
    # reference: docs/model.md trim, v* = Ra i*, eta Kr Km i* = G: the robot stays still
    from deltarobot import linearize as lz
    for inductance in (7.2e-3, 0.0):
        robot = RL5.replace(actuator={"inductance": inductance})
        tr = lz.trim(robot, TH_RL5)
        plant = ModelPlant(robot, input="voltage")
        plant.reset(TH_RL5)
        np.testing.assert_allclose(plant.current, tr.current, rtol=1e-12)
        for _ in range(100):
            plant.step(tr.voltage, 1e-3)
        th, td = plant.state()
        assert np.max(np.abs(th - TH_RL5)) < 1e-12
        np.testing.assert_allclose(plant.applied_torque, tr.tau, rtol=1e-12)


def test_drive_limits_saturate_and_are_reported():
    # reference: docs/model.md drive limits; torque_max = eta Kr Km i_max = 881.2 N m
    plant = ModelPlant(RL5)
    plant.reset(TH_RL5)
    plant.step(np.array([2000.0, 0.0, -2000.0]) + dy.gravity(RL5, TH_RL5), 1e-3)
    assert list(plant.saturated) == [True, False, True]
    np.testing.assert_allclose(plant.applied_torque[[0, 2]], [RL5.torque_max, -RL5.torque_max])
    np.testing.assert_array_equal(plant.saturation_flags, [ac.SAT_TORQUE, 0, ac.SAT_TORQUE])
    plant.step(dy.gravity(RL5, plant.state()[0]), 1e-3)
    # voltage input: |v| <= 400 V
    pv = ModelPlant(RL5, input="voltage")
    pv.reset(TH_RL5)
    pv.step(np.array([1000.0, 0.0, 0.0]), 1e-4)
    assert pv.saturation_flags[0] & ac.SAT_VOLTAGE
    assert not pv.saturated[1]


def test_speed_limit_holds_the_joint_speed():
    # reference: the drive gives no torque beyond speed_max / Kr = 10.44 rad/s; a large
    # constant torque then cannot push the joint much past it
    robot = RL5.replace(friction={"coulomb": 0.0, "viscous": 0.0})
    plant = ModelPlant(robot, substeps=8)
    plant.reset(TH_RL5)
    wmax = robot.actuator.joint_speed_max
    peak = 0.0
    for _ in range(150):
        th, _ = plant.state()
        plant.step(dy.gravity(robot, th) + np.array([400.0, 0.0, 0.0]), 1e-3)
        peak = max(peak, abs(plant.state()[1][0]))
    assert wmax < peak < 1.05 * wmax
    assert plant.saturation_flags[0] & ac.SAT_SPEED


def test_compiled_kernel_drives_the_same_state():
    # reference: the same plant stepped from Python (kernel_args shares the buffers)
    @njit
    def loop(prm, opts, x, out, u, n):
        for _ in range(n):
            st = model_step_kernel(prm, opts, x, u, 1e-3, out)
            if st != 0:
                return st
        return 0

    u = dy.gravity(RL5, TH_RL5) + np.array([5.0, -5.0, 2.0])
    a, b = ModelPlant(RL5), ModelPlant(RL5)
    a.reset(TH_RL5)
    b.reset(TH_RL5)
    for _ in range(50):
        a.step(u, 1e-3)
    ka = b.kernel_args()
    assert loop(ka.prm, ka.opts, ka.x, ka.out, u, 50) == 0
    np.testing.assert_array_equal(a.state()[0], b.state()[0])
    np.testing.assert_array_equal(a.applied_torque, b.applied_torque)


def test_stable_substep_warning():
    # reference: RK4's real-axis stability limit 2.785 on the friction mode's
    # eigenvalue (Fv + Fc/eps)/Ia, Ia bounded below by the arm without rods (the plant
    # simulates the rods' real inertia whatever the robot's rod_model): rl5
    # (2 + 5000)/1.5696 = 3187 1/s -> h < 0.87 ms
    ia = 55**2 * 4.31e-4 + 0.27854 + 0.226 * 0.42**2  # 1.569618 kg m^2
    for rod_model in ("lumped", "exact"):
        robot = RL5.replace(masses={"rod_model": rod_model})
        assert stable_substep(robot) == pytest.approx(2.5 * ia / (2 + 5 / 1e-3), rel=1e-12)
    plant = ModelPlant(RL5, substeps=1)
    plant.reset(TH_RL5)
    with pytest.warns(RuntimeWarning, match="stable step"):
        plant.step(dy.gravity(RL5, TH_RL5), 1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ModelPlant(RL5).step(dy.gravity(RL5, np.zeros(3)), 1e-3)


def test_bad_arguments_fail_clearly():
    ex = dr.load_robot("example")
    with pytest.raises(dr.ConfigError, match=r"no \[actuator\].*voltage input"):
        ModelPlant(ex, input="voltage")
    with pytest.raises(InputError, match="input"):
        ModelPlant(RL5, input="current")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="substeps"):
        ModelPlant(RL5, substeps=0)
    with pytest.raises(InputError, match="integrator"):
        ModelPlant(RL5, integrator="euler")
    with pytest.raises(InputError, match="rtol"):
        ModelPlant(RL5, integrator="adaptive", rtol=-1.0)
    plant = ModelPlant(RL5)
    with pytest.raises(InputError, match="u = .*not finite"):
        plant.step(np.array([0.0, np.nan, 0.0]), 1e-3)
    with pytest.raises(InputError, match="dt"):
        plant.step(np.zeros(3), 0.0)
    with pytest.raises(InputError, match="shape"):
        plant.step(np.zeros(4), 1e-3)
    with pytest.raises(InputError, match="theta"):
        plant.reset(np.array([np.inf, 0, 0]))
    with pytest.raises(InputError, match="force"):
        plant.set_external_force([1.0, 2.0])
    # a robot with short rods leaves its assembly region when pushed: named, not NaN
    short = dr.load_robot({"geometry": {"f": 0.2, "e": 0.045, "la": 0.35, "lb": 0.3},
                           "masses": {"ma": 0.4, "mb": 0.05, "mtcp": 0.2}})
    p = ModelPlant(short, theta0=np.full(3, 1.2))
    with pytest.raises(dr.UnreachableError, match=r"ModelPlant.step.* at t = .*cannot meet"):
        for _ in range(2000):
            p.step(np.array([-5.0, -5.0, -5.0]), 1e-3)
    assert np.all(np.isfinite(p.state()[0]))
