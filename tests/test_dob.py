"""The disturbance observer and computed torque's ``dob`` option.

References: a torque disturbance injected into the plant (its value is the expected
estimate), the virtual-work map ``J^T f`` of a constant platform force (computed from
``kinematics.jacobian``), the final-value theorem (a PD loop alone leaves the offset
``d / (J Kp)``, with the observer none), the closed-form first-order response of the
filter, and the Python loop against the compiled one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import deltarobot as dr
from deltarobot import control
from deltarobot.control import dob
from deltarobot.errors import InputError
from deltarobot.plants.model import ModelPlant
from deltarobot.sensors import SensorModel
from deltarobot.simulate import simulate
from deltarobot.trajectory.pick_place import pick_and_place


@pytest.fixture(scope="module")
def frictionless():
    """The example robot (no friction, no drive limit)."""
    return dr.load_robot("example")


class DisturbedPlant(ModelPlant):
    """ModelPlant with a constant torque `d` added to the drive's input (no limit)."""

    def __init__(self, robot, d):
        super().__init__(robot)
        self.d = np.asarray(d, float)

    def step(self, u, dt):
        super().step(np.asarray(u) + self.d, dt)


def hold_loop(robot, ctrl, plant, q, n, ts=1e-3):
    """The controller holding q on the true state, the command applied one sample
    later (compute delay 1, the drive holding the model's gravity before that)."""
    plant.reset(q)
    ctrl.reset(q)
    z = np.zeros((1, 3))
    prev = dr.dynamics.gravity(ctrl.robot, q)
    err = []
    for _ in range(n):
        th, thd = plant.state()
        u = ctrl.compute(th, thd, q[None], z, z)
        plant.step(prev, ts)
        prev = u
        err.append(q - th)
    return np.array(err)


def estimate(ctrl):
    """The observer's current estimate d_hat (N m), read from the law's state."""
    from deltarobot.control.laws import CS_SIZE

    return ctrl._cs[CS_SIZE + dob.DS_DHAT:CS_SIZE + dob.DS_DHAT + 3].copy()


def test_estimate_converges_to_an_injected_torque(frictionless):
    d = np.array([3.0, -2.0, 1.0])  # N m, the reference
    q = dr.kinematics.inverse(frictionless, [0.0, 0.0, -0.7])
    ctrl = control.ComputedTorque(frictionless, 1e-3, outer="pd", dob=True, dob_bandwidth=200.0)
    err = hold_loop(frictionless, ctrl, DisturbedPlant(frictionless, d), q, 400)
    np.testing.assert_allclose(estimate(ctrl), d, rtol=1e-6)
    assert np.abs(err[-1]).max() < 1e-9
    # without the observer the PD loop leaves the final-value offset e = M^-1 d / Kp
    pd = control.ComputedTorque(frictionless, 1e-3, outer="pd")
    err0 = hold_loop(frictionless, pd, DisturbedPlant(frictionless, d), q, 400)
    m = dr.dynamics.mass_matrix(frictionless, q - err0[-1])
    np.testing.assert_allclose(-err0[-1], np.linalg.solve(m, d) / pd.kp, rtol=1e-3)


def test_estimate_converges_to_the_platform_force_by_virtual_work(frictionless):
    f = np.array([5.0, -3.0, -20.0])  # N on the platform
    q = dr.kinematics.inverse(frictionless, [0.02, 0.01, -0.72])
    plant = ModelPlant(frictionless)
    ctrl = control.ComputedTorque(frictionless, 1e-3, dob=True)
    plant.reset(q)
    plant.set_external_force(f)
    hold_loop(frictionless, ctrl, plant, q, 600)
    jt_f = dr.kinematics.jacobian(frictionless, q).T @ f
    np.testing.assert_allclose(estimate(ctrl), jt_f, rtol=1e-6)


def test_filter_is_first_order_at_the_bandwidth():
    # one joint of inertia m at rest under a constant torque: d_raw = d from the first
    # sample on, so d_hat_k = d (1 - exp(-wd ts k)) (the closed form)
    wd, ts, d = 150.0, 1e-3, 2.0
    dp = dob.dob_parameters(wd, ts, 1e9, 1)
    ds = np.zeros(dob.dob_state_size(1))
    dob.dob_reset(dp, ds, np.zeros(3))
    m = np.diag([0.5, 0.5, 0.5])
    w = np.zeros(3)
    out = np.zeros(3)
    got = []
    for _ in range(30):
        dob.dob_update(dp, ds, w, out)
        got.append(out[0])
        # the plant applies tau + d = 0 + d: the speed grows by d ts / m per sample
        dob.dob_record_arrays(dp, ds, m, np.zeros(3), w, np.zeros(3))
        w = w + np.array([d, 0.0, 0.0]) * ts / 0.5
    k = np.arange(30)
    ref = d * (1.0 - np.exp(-wd * ts * k))
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-14)


def test_applied_torque_is_the_delayed_limited_command():
    # the observer's raw disturbance is n - tau with tau the command of `delay` samples
    # ago, limited to u_max; before that the drive's u0
    dp = dob.dob_parameters(100.0, 1e-3, 5.0, 2)
    ds = np.zeros(dob.dob_state_size(2))
    u0 = np.array([1.0, 2.0, 3.0])
    dob.dob_reset(dp, ds, u0)
    cmds = [np.array([7.0, -1.0, 0.5]), np.array([-9.0, 4.0, 0.0]), np.zeros(3),
            np.ones(3)]
    applied = []
    for c in cmds:
        dob.dob_record_arrays(dp, ds, np.eye(3), np.zeros(3), np.zeros(3), c)
        applied.append(-ds[dob.DS_RAW:dob.DS_RAW + 3].copy())
    np.testing.assert_array_equal(applied[0], u0)
    np.testing.assert_array_equal(applied[1], u0)
    np.testing.assert_array_equal(applied[2], [5.0, -1.0, 0.5])
    np.testing.assert_array_equal(applied[3], [-5.0, 4.0, 0.0])


@pytest.fixture(scope="module")
def rl5():
    return dr.load_robot("rl5-1450").with_payload(2.5)


def test_compiled_and_python_loops_agree(rl5):
    model = rl5.with_payload(0.9)
    pick = pick_and_place(model, cycle_time=0.4)
    runs = [simulate(rl5, control.make("computed-torque", model, dob=True), pick,
                     compiled=c, seed=3, sensors=SensorModel(encoder_bits=14, noise=1e-6))
            for c in (True, False)]
    assert runs[0].meta["compiled"] and not runs[1].meta["compiled"]
    for key in ("theta", "tau", "tau_cmd", "p"):
        np.testing.assert_allclose(getattr(runs[0], key), getattr(runs[1], key), rtol=0,
                                   atol=1e-12)


def test_observer_removes_most_of_the_payload_error(rl5):
    # 2.5 kg carried, 0.9 kg assumed, on the reduced model: the error of computed torque
    # comes from the payload (the model is otherwise the plant's)
    model = rl5.with_payload(0.9)
    pick = pick_and_place(model, cycle_time=0.4, cycles=2)
    plain = simulate(rl5, control.make("computed-torque", model), pick).metrics()
    with_dob = simulate(rl5, control.make("computed-torque", model, dob=True), pick).metrics()
    assert with_dob["cart_err_max"] < 0.5 * plain["cart_err_max"]


def test_default_is_without_observer(rl5):
    ct = control.ComputedTorque(rl5, 1e-3)
    assert ct.dob is False and ct.kind == control.laws.KIND_CT


@pytest.mark.parametrize(("opts", "match"), [
    ({"dob": "yes"}, "dob = 'yes'"),
    ({"dob": True, "dob_bandwidth": -1.0}, "dob_bandwidth = -1.0"),
    ({"dob": True, "dob_bandwidth": math.inf}, "dob_bandwidth = inf"),
    ({"dob": True, "compute_delay": 1.5}, "compute_delay = 1.5"),
])
def test_bad_options_fail_clearly(rl5, opts, match):
    with pytest.raises(InputError, match=match):
        control.ComputedTorque(rl5, 1e-3, **opts)


def test_scenario_takes_a_labelled_observer_variant():
    sc = dr.scenario.load_scenario("default").with_values({
        "control.controllers": ["computed-torque", "computed-torque (dob)"],
        "control.options.computed-torque (dob).dob": True,
        "control.options.computed-torque (dob).dob_bandwidth": 300.0})
    labelled = sc.controller("computed-torque (dob)")
    assert labelled.dob is True and labelled.dob_bandwidth == 300.0
    assert sc.controller("computed-torque").dob is False
