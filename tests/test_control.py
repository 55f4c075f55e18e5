"""Classical controllers and the closed loop: each controller's defining property.

References: the closed-form solution of the designed linear error dynamics
(computed torque), the Lyapunov function of Eq. 3.23 (Lyapunov PD), the final-value
theorem (integral action removes a constant disturbance), and a test-local loop
written here with the true state, independent of ``dr.simulate``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import deltarobot as dr
from deltarobot import control
from deltarobot.plants.model import ModelPlant
from deltarobot.sensors import SensorModel
from deltarobot.simulate import simulate
from deltarobot.trajectory.pick_place import pick_and_place


@pytest.fixture(scope="module")
def frictionless():
    """The example robot with no friction (torque input, no drive limits)."""
    return dr.load_robot("example")


@pytest.fixture(scope="module")
def rl5():
    return dr.load_robot("rl5-1450").with_payload(1.0)


def hold_window(q):
    z = np.zeros((1, 3))
    return np.asarray(q, float)[None], z, z


def local_loop(robot, ctrl, q_target, theta0, t_end, ts, substeps=20):
    """Controller on the true state (no sensor, no delay), ModelPlant, ZOH."""
    plant = ModelPlant(robot, substeps=substeps)
    plant.reset(theta0)
    ctrl.reset(theta0)
    qw, qdw, qddw = hold_window(q_target)
    hist = []
    for _ in range(int(round(t_end / ts))):
        th, thd = plant.state()
        hist.append((th, thd))
        plant.step(ctrl.compute(th, thd, qw, qdw, qddw), ts)
    return hist


def test_computed_torque_gives_designed_error_dynamics(frictionless):
    # e'' + Kd e' + Kp e = 0 with Kp = wn^2, Kd = 2 wn (critically damped): from
    # e(0) = e0, e'(0) = 0 the solution is e0 (1 + wn t) exp(-wn t)
    wn, ts = 40.0, 1e-4
    ctrl = control.ComputedTorque(frictionless, ts, outer="pd", wn=wn, lead=0.0)
    q_target = dr.kinematics.inverse(frictionless, [0.0, 0.0, -0.7])
    e0 = np.array([0.02, -0.01, 0.015])
    hist = local_loop(frictionless, ctrl, q_target, q_target - e0, 0.2, ts, substeps=2)
    t = np.arange(len(hist)) * ts
    e = q_target - np.array([h[0] for h in hist])
    ref = e0 * ((1 + wn * t) * np.exp(-wn * t))[:, None]
    # the zero-order hold over ts makes it a slightly different discrete system:
    # error of order wn ts relative
    assert np.abs(e - ref).max() < 5 * wn * ts * np.abs(e0).max()
    # decoupled: each joint follows its own scalar law
    assert np.corrcoef(e[:, 0], ref[:, 0])[0, 1] > 0.9999


def test_pd_gravity_converges_to_set_point(frictionless):
    ts = 1e-3
    ctrl = control.PDGravity(frictionless, ts)
    q_target = dr.kinematics.inverse(frictionless, [0.05, -0.05, -0.75])
    theta0 = dr.kinematics.inverse(frictionless, [0.0, 0.0, -0.65])
    hist = local_loop(frictionless, ctrl, q_target, theta0, 1.0, ts)
    final = hist[-1][0]
    assert np.abs(final - q_target).max() < 1e-6
    # without the gravity term the same PD leaves a steady offset G / Kp
    ctrl_pd = control.PID(frictionless, ts, kp=ctrl.kp, ki=0.0, kd=ctrl.kd)
    off = local_loop(frictionless, ctrl_pd, q_target, theta0, 1.0, ts)[-1][0]
    g = dr.dynamics.gravity(frictionless, off)
    np.testing.assert_allclose(q_target - off, g / ctrl.kp, rtol=1e-3)


def test_pid_removes_a_constant_disturbance(frictionless):
    ts = 1e-3
    q_target = dr.kinematics.inverse(frictionless, [0.0, 0.05, -0.7])
    force = np.array([3.0, -2.0, -5.0])  # N on the platform, unknown to the controller
    for ki_on in (True, False):
        ctrl = control.PID(frictionless, ts, gravity_feedforward=True) if ki_on else \
            control.PDGravity(frictionless, ts)
        plant = ModelPlant(frictionless, substeps=10)
        plant.reset(q_target)
        plant.set_external_force(force)
        ctrl.reset()
        qw, qdw, qddw = hold_window(q_target)
        for _ in range(3000):
            th, thd = plant.state()
            plant.step(ctrl.compute(th, thd, qw, qdw, qddw), ts)
        err = np.abs(plant.state()[0] - q_target).max()
        if ki_on:
            assert err < 1e-7
        else:  # PD: static offset J^T F / Kp (final value), clearly nonzero
            jt_f = dr.kinematics.jacobian(frictionless, plant.state()[0]).T @ force
            np.testing.assert_allclose(q_target - plant.state()[0], -jt_f / ctrl.kp, rtol=2e-2)
            assert err > 1e-5


def test_lyapunov_function_decreases(frictionless):
    # V = 1/2 e^T Kp e + 1/2 edot^T M(theta) edot (Eq. 3.23) on a set point: V' <= 0
    ts = 1e-4
    ctrl = control.LyapunovPD(frictionless, ts, wn=30.0, tf=0.0, lead=0.0)
    q_target = dr.kinematics.inverse(frictionless, [0.0, 0.0, -0.7])
    theta0 = q_target + np.array([0.05, -0.03, 0.02])
    hist = local_loop(frictionless, ctrl, q_target, theta0, 0.3, ts, substeps=2)
    v = []
    for th, thd in hist:
        e = q_target - th
        m = dr.dynamics.mass_matrix(frictionless, th)
        v.append(0.5 * e @ (ctrl.kp * e) + 0.5 * thd @ m @ thd)
    v = np.array(v)
    assert v[-1] < 1e-3 * v[0]
    # non-increasing up to the zero-order hold's discretization (relative 1e-3)
    assert np.all(np.diff(v) <= 1e-3 * v[0])


def test_lyapunov_feedforward_is_inverse_dynamics(frictionless):
    # on the reference with zero error, the command is u_d = inverse dynamics (3.22)
    ctrl = control.LyapunovPD(frictionless, 1e-3, lead=0.0)
    q = dr.kinematics.inverse(frictionless, [0.02, 0.0, -0.7])
    qd = np.array([0.5, -0.2, 0.1])
    qdd = np.array([10.0, -5.0, 3.0])
    u = ctrl.compute(q, qd, q[None], qd[None], qdd[None])
    np.testing.assert_allclose(u, dr.dynamics.inverse_dynamics(frictionless, q, qd, qdd),
                               rtol=1e-12)


def test_friction_feedforward(rl5):
    # computed torque adds the model's friction at the reference speed
    ctrl = control.ComputedTorque(rl5, 1e-3, lead=0.0)
    q = dr.kinematics.inverse(rl5, [0.0, 0.0, -0.9])
    qd = np.array([1.0, -2.0, 0.0])
    u = ctrl.compute(q, qd, q[None], qd[None], np.zeros((1, 3)))
    fr = rl5.friction
    f = fr.viscous * qd + fr.coulomb * np.tanh(qd / fr.smoothing)
    np.testing.assert_allclose(u, dr.dynamics.inverse_dynamics(rl5, q, qd, np.zeros(3)) + f,
                               rtol=1e-12)


def test_default_gains_rule(rl5):
    ts = 1e-3
    wn = control.default_bandwidth(ts)
    j = control.nominal_inertia(rl5)
    pid = control.PID(rl5, ts)
    np.testing.assert_allclose(pid.kp, 3 * j * wn**2)
    np.testing.assert_allclose(pid.ki, j * wn**3)
    ct = control.ComputedTorque(rl5, ts)
    assert ct.outer == "pid" and np.allclose(ct.kp, 3 * wn**2) and np.allclose(ct.ki, wn**3)


def test_bad_arguments(rl5):
    with pytest.raises(ValueError, match="kp"):
        control.PID(rl5, kp=-1.0)
    with pytest.raises(ValueError, match="ts"):
        control.PID(rl5, ts=0.0)
    with pytest.raises(ValueError, match="outer"):
        control.ComputedTorque(rl5, outer="lqr")
    with pytest.raises(ValueError, match="unknown controller 'foo'"):
        control.make("foo", rl5)
    with pytest.raises(ValueError, match="controller 'pid'"):
        control.make("pid", rl5, bogus=1)


# --- the closed loop ----------------------------------------------------------------


@pytest.fixture(scope="module")
def pick(rl5):
    return pick_and_place(rl5, cycle_time=0.4)


def test_compiled_and_python_loops_agree(rl5, pick):
    model = rl5.with_payload(0.9)
    for name in ("pid", "computed-torque"):
        a = simulate(rl5, control.make(name, model), pick, compiled=True, seed=3,
                     sensors=SensorModel(noise=1e-6))
        b = simulate(rl5, control.make(name, model), pick, compiled=False, seed=3,
                     sensors=SensorModel(noise=1e-6))
        assert a.meta["compiled"] and not b.meta["compiled"]
        for key in ("theta", "tau", "tau_cmd", "p", "theta_meas"):
            np.testing.assert_allclose(getattr(a, key), getattr(b, key), rtol=0, atol=1e-12)


def test_same_seed_same_result(rl5, pick):
    model = rl5.with_payload(0.9)
    sens = SensorModel(noise=2e-6)
    runs = [simulate(rl5, control.make("lyapunov-pd", model), pick, sensors=sens, seed=s)
            for s in (7, 7, 8)]
    m = [r.metrics() for r in runs]
    for k in ("joint_err_rms", "cart_err_max", "torque_rms", "energy"):
        assert m[0][k] == m[1][k]
    assert m[0]["joint_err_rms"] != m[2]["joint_err_rms"]


def test_delay_as_configured(rl5, pick):
    ctrl = control.make("computed-torque", rl5)
    for delay in (0, 1, 3):
        r = simulate(rl5, ctrl, pick, compute_delay=delay, duration=0.1)
        # torque input without saturation: applied = command issued `delay` steps before
        np.testing.assert_allclose(r.tau[delay:], r.tau_cmd[:len(r.t) - delay], rtol=1e-12)
        if delay:
            g0 = dr.dynamics.gravity(rl5, r.theta_ref[0])
            np.testing.assert_allclose(r.tau[:delay], np.tile(g0, (delay, 1)), rtol=1e-12)


def test_saturation_as_configured(pick):
    weak = dr.load_robot("rl5-1450").with_payload(1.0).replace(limits={"torque_max": 150.0})
    r = simulate(weak, control.make("computed-torque", weak), pick)
    m = r.metrics()
    assert 0 < m["saturation_frac"] < 1
    assert np.abs(r.tau).max() <= 150.0 * (1 + 1e-12)
    assert m["torque_peak"] == pytest.approx(150.0)


def test_encoder_quantization_in_the_loop(rl5, pick):
    r = simulate(rl5, control.make("pid", rl5), pick, duration=0.05)
    q = SensorModel().resolution(rl5)
    assert q == pytest.approx(2 * math.pi / (2**20 * 55))
    counts = r.theta_meas / q
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)


def test_divergence_is_reported_and_results_kept(frictionless):
    # unstable with the delay; on a robot without drive limits (saturation would
    # bound it into a limit cycle instead)
    wild = control.PID(frictionless, kp=1e4, ki=0.0, kd=0.0)
    pick = pick_and_place(frictionless, cycle_time=0.8)
    r = simulate(frictionless, wild, pick)
    m = r.metrics()
    assert m["diverged"] and 0 < m["diverged_at"] < pick.duration
    assert len(r.t) == int(round(m["diverged_at"] / r.ts)) and np.isfinite(r.theta).all()


def test_best_controller_tracks_pick_cycle_on_reduced_model(rl5, pick):
    # the default comparison's mismatch: payload 10 % low, friction 1.25x low; the rods'
    # real inertia, which the plant simulates (as the default scenario's model)
    fr = rl5.friction
    model = rl5.with_payload(0.9).replace(
        masses={"rod_model": "exact"},
        friction={"viscous": fr.viscous / 1.25, "coulomb": fr.coulomb / 1.25})
    m = simulate(rl5, control.make("computed-torque", model), pick, hold=0.2).metrics()
    assert m["cart_err_max"] < 1e-4 and not m["diverged"]
    m_pid = simulate(rl5, control.make("pid", model), pick, hold=0.2).metrics()
    assert m_pid["cart_err_max"] > 5 * m["cart_err_max"]


def test_simresult_files(tmp_path, rl5, pick):
    r = simulate(rl5, control.make("pd-gravity", rl5), pick, duration=0.05)
    f = r.save(tmp_path / "run.npz")
    back = dr.simresult.SimResult.load(f)
    np.testing.assert_array_equal(back.theta, r.theta)
    assert back.meta["controller"] == "pd-gravity" and back.metrics() == r.metrics()
    c = r.to_csv(tmp_path / "run.csv")
    head = c.read_text().splitlines()[0].split(",")
    assert head[0] == "t_s" and "theta1_rad" in head and "p_z_m" in head
    data = np.loadtxt(c, delimiter=",", skiprows=1)
    assert data.shape == (len(r.t), len(head))
