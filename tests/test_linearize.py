"""Linearization against central differences of the nonlinear model (written here from
the public dynamics API and docs/model.md's motor equations), ZOH against scipy, and the
linear model's prediction against the nonlinear plant."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

import deltarobot as dr
from deltarobot import dynamics as dy
from deltarobot import kinematics as kin
from deltarobot import linearize as lz
from deltarobot.errors import InputError


def rel(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b)


RL5 = dr.load_robot("rl5-1450")
LAB = dr.load_robot("lab")


def f_nonlinear(robot, x, u, input, viscous=True):
    """xdot of the full model without Coulomb friction, from docs/model.md: rigid body
    (dynamics.forward_dynamics) + viscous friction + DC motor."""
    th, td = x[:3], x[3:6]
    fv = robot.friction.viscous if viscous else 0.0
    if input == "torque":
        tau = u
        tail = []
    else:
        a = robot.actuator
        kt = a.efficiency * a.gear_ratio * a.torque_constant
        kbkr = a.back_emf_constant * a.gear_ratio
        if a.inductance > 0:
            i = x[6:9]
            tail = [(u - a.resistance * i - kbkr * td) / a.inductance]
        else:
            i = (u - kbkr * td) / a.resistance
            tail = []
        tau = kt * i
    qdd = dy.forward_dynamics(robot, th, td, tau - fv * td)
    return np.concatenate([td, qdd] + tail)


def central_jacobians(robot, trim, input, viscous=True):
    """(A, B) by central differences of f_nonlinear about the trim."""
    x0 = np.concatenate([trim.theta, np.zeros(3)])
    u0 = trim.tau if input == "torque" else trim.voltage
    if input == "voltage" and robot.actuator.inductance > 0:
        x0 = np.concatenate([x0, trim.current])
    n = x0.size
    a = np.empty((n, n))
    b = np.empty((n, 3))
    for j in range(n):
        h = 1e-6 * max(1.0, abs(x0[j]))
        e = np.zeros(n)
        e[j] = h
        a[:, j] = (f_nonlinear(robot, x0 + e, u0, input, viscous)
                   - f_nonlinear(robot, x0 - e, u0, input, viscous)) / (2 * h)
    for j in range(3):
        h = 1e-6 * max(1.0, abs(u0[j]))
        e = np.zeros(3)
        e[j] = h
        b[:, j] = (f_nonlinear(robot, x0, u0 + e, input, viscous)
                   - f_nonlinear(robot, x0, u0 - e, input, viscous)) / (2 * h)
    return a, b


def pose(robot, p):
    return kin.inverse(robot, np.asarray(p, dtype=float))


CASES = [
    pytest.param(RL5, [0.1, 0.05, -1.0], id="rl5"),
    pytest.param(RL5.replace(masses={"rod_model": "exact"}).with_payload(1.0),
                 [-0.2, 0.1, -0.85], id="rl5-exact-payload"),
    pytest.param(LAB, [0.03, -0.04, -0.36], id="lab"),
]


@pytest.mark.parametrize("robot,p", CASES)
def test_trim_is_an_equilibrium(robot, p):
    # reference: at the trim the nonlinear model's state derivative is zero
    th = pose(robot, p)
    tr = lz.trim(robot, th)
    np.testing.assert_array_equal(tr.tau, dy.gravity(robot, th))
    x = np.concatenate([th, np.zeros(3), tr.current])
    assert np.max(np.abs(f_nonlinear(robot, x[:6], tr.tau, "torque"))) < 1e-12
    assert np.max(np.abs(f_nonlinear(robot, x, tr.voltage, "voltage"))) < 1e-9
    a = robot.actuator
    np.testing.assert_allclose(tr.voltage, a.resistance * tr.current, rtol=1e-15)
    np.testing.assert_allclose(a.efficiency * a.gear_ratio * a.torque_constant * tr.current,
                               tr.tau, rtol=1e-14)


@pytest.mark.parametrize("robot,p", CASES)
@pytest.mark.parametrize("input", ["torque", "voltage"])
@pytest.mark.parametrize("friction", ["viscous", "none"])
def test_linearization_matches_central_differences(robot, p, input, friction):
    # reference: central differences of f_nonlinear (step 1e-6, truncation ~1e-12)
    th = pose(robot, p)
    a, b = lz.linearize(robot, th, input=input, friction=friction)
    a_fd, b_fd = central_jacobians(robot, lz.trim(robot, th), input, friction == "viscous")
    n = 9 if input == "voltage" else 6
    assert a.shape == (n, n) and b.shape == (n, 3)
    assert rel(a, a_fd) < 1e-7
    assert rel(b, b_fd) < 1e-7


def test_voltage_without_inductance_has_six_states():
    # reference: central differences with the algebraic current i = (v - Kb Kr w) / Ra
    r = RL5.replace(actuator={"inductance": 0.0})
    th = pose(r, [0.0, 0.1, -0.95])
    a, b = lz.linearize(r, th, input="voltage")
    a_fd, b_fd = central_jacobians(r, lz.trim(r, th), "voltage")
    assert a.shape == (6, 6)
    assert rel(a, a_fd) < 1e-7 and rel(b, b_fd) < 1e-7
    assert lz.state_names(r, "voltage") == lz.state_names(r, "torque")


def test_gravity_stiffness_is_symmetric_hessian():
    # reference: central differences of gravity (the gradient of U), and symmetry of a
    # Hessian
    th = pose(RL5, [0.15, -0.1, -0.9])
    k = lz.gravity_stiffness(RL5, th)
    eye, d = np.eye(3), 1e-6
    k_fd = np.array([(dy.gravity(RL5, th + d * eye[j]) - dy.gravity(RL5, th - d * eye[j]))
                     / (2 * d) for j in range(3)]).T
    assert rel(k, k_fd) < 1e-7
    assert rel(k_fd, k_fd.T) < 1e-7


def test_discretize_matches_scipy_zoh():
    # reference: scipy.signal.cont2discrete(method="zoh")
    th = pose(RL5, [0.1, 0.05, -1.0])
    for input in ("torque", "voltage"):
        a, b = lz.linearize(RL5, th, input=input)
        ad, bd = lz.discretize(a, b, 1e-3)
        n = a.shape[0]
        ref = scipy.signal.cont2discrete((a, b, np.eye(n), np.zeros((n, 3))), 1e-3,
                                         method="zoh")
        assert rel(ad, ref[0]) < 1e-12
        assert rel(bd, ref[1]) < 1e-12


def test_linear_model_predicts_the_nonlinear_plant():
    # reference: the nonlinear ModelPlant (Coulomb friction removed) after a small torque
    # step from the trim; the ZOH model's error is second order in the perturbation.
    # The exact rods: the plant simulates them whatever the robot carries
    r = RL5.replace(friction={"coulomb": 0.0}, masses={"rod_model": "exact"})
    th = pose(r, [0.1, 0.05, -1.0])
    a, b = lz.linearize(r, th)
    ad, bd = lz.discretize(a, b, 1e-3)
    errs = []
    for du in (2.0, 1.0):
        plant = dr.plants.ModelPlant(r, substeps=8)
        plant.reset(th)
        u = lz.trim(r, th).tau + du * np.array([1.0, -0.5, 0.3])
        x = np.zeros(6)
        for _ in range(100):
            plant.step(u, 1e-3)
            x = ad @ x + bd @ (u - lz.trim(r, th).tau)
        theta, thetadot = plant.state()
        nl = np.concatenate([theta - th, thetadot])
        errs.append(np.linalg.norm(nl - x) / np.linalg.norm(nl))
    # the absolute error is O(du^2), so the relative error halves with du (measured 6.1e-4
    # at du = 2 N m after 0.1 s)
    assert errs[0] < 1e-3
    assert 1.8 < errs[0] / errs[1] < 2.2


def test_to_statespace():
    # reference: the matrices of linearize / discretize, and python-control's conventions
    control = pytest.importorskip("control")
    th = pose(RL5, [0.1, 0.05, -1.0])
    sys_c = lz.to_statespace(RL5, th, input="voltage")
    a, b = lz.linearize(RL5, th, input="voltage")
    assert isinstance(sys_c, control.StateSpace) and sys_c.dt == 0
    np.testing.assert_array_equal(sys_c.A, a)
    np.testing.assert_array_equal(sys_c.B, b)
    assert sys_c.state_labels[-1] == "current3" and sys_c.input_labels == ["v1", "v2", "v3"]
    sys_d = lz.to_statespace(RL5, th, ts=1e-3, output="theta")
    ad, bd = lz.discretize(*lz.linearize(RL5, th), 1e-3)
    assert sys_d.dt == 1e-3 and sys_d.noutputs == 3
    np.testing.assert_array_equal(sys_d.A, ad)
    np.testing.assert_array_equal(sys_d.B, bd)
    np.testing.assert_array_equal(sys_d.C, np.eye(6)[:3])


def test_bad_arguments():
    ex = dr.load_robot("example")
    th = pose(ex, [0, 0, -0.6])
    with pytest.raises(dr.ConfigError, match="voltage input"):
        lz.linearize(ex, th, input="voltage")
    with pytest.raises(InputError, match="Coulomb"):
        lz.linearize(RL5, pose(RL5, [0, 0, -1]), friction="coulomb")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="input"):
        lz.linearize(RL5, pose(RL5, [0, 0, -1]), input="current")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="ts"):
        lz.discretize(np.eye(2), np.ones((2, 1)), 0.0)
    with pytest.raises(InputError, match="square"):
        lz.discretize(np.ones((2, 3)), np.ones((2, 1)), 1e-3)
    with pytest.raises(InputError, match="not finite"):
        lz.trim(RL5, [np.nan, 0, 0])
    weak = RL5.replace(limits={"torque_max": 1.0})
    with pytest.raises(InputError, match="torque_max"):
        lz.trim(weak, pose(weak, [0, 0, -1]))
