"""The Slotine-Li adaptive controller and its passivity regressor.

References: the regressor of :mod:`deltarobot.regressor` (``qd_r = thetadot``), the
public dynamics (mass matrix, bias, gravity, friction) in a hand-written Slotine-Li
law, the skew symmetry of ``Mdot - 2 C`` with Mdot by central finite differences of
``dynamics.mass_matrix``, the parameters of the plant (the payload it carries), the
bounds given to the projection, and the Python loop against the compiled one.
"""

from __future__ import annotations

import numpy as np
import pytest

import deltarobot as dr
from deltarobot import actuators, control, dynamics
from deltarobot.errors import InputError
from deltarobot.regressor import base_parameters, passivity_regressor, regressor
from deltarobot.scenario import load_scenario
from deltarobot.sensors import SensorModel
from deltarobot.simulate import simulate
from deltarobot.trajectory.pick_place import pick_and_place


def _robot(rod_model: str) -> dr.DeltaRobot:
    return dr.load_robot("rl5-1450").replace(
        masses={"rod_model": rod_model, "payload": 1.3},
        friction={"viscous": 2.5, "coulomb": 4.0, "smoothing": 0.05})


def _states(robot, n=12, seed=3):
    rng = np.random.default_rng(seed)
    th = dr.kinematics.inverse(robot, [0.0, 0.0, -0.9]) + rng.normal(0, 0.15, (n, 3))
    return th, rng.normal(0, 2.0, (n, 3)), rng.normal(0, 2.0, (n, 3)), rng.normal(0, 20, (n, 3))


def _c_times(robot, th, w, x):
    """C(theta, w) x by polarization of the public bias h(theta, w) = Gamma[w, w]."""
    return (dynamics.bias(robot, th, w + x) - dynamics.bias(robot, th, w - x)) / 4.0


@pytest.mark.parametrize("rod_model", ["lumped", "exact"])
def test_at_qd_r_equal_thetadot_it_is_the_regressor(rod_model):
    robot = _robot(rod_model)
    th, w, _, a = _states(robot)
    np.testing.assert_allclose(passivity_regressor(robot, th, w, w, a), regressor(robot, th, w, a),
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize("rod_model", ["lumped", "exact"])
def test_y_r_phi_is_m_qdd_r_plus_c_qd_r_plus_g_plus_friction(rod_model):
    robot = _robot(rod_model)
    th, w, v, a = _states(robot)
    wf = v[::-1]
    ref = (np.einsum("kij,kj->ki", dynamics.mass_matrix(robot, th), a) + _c_times(robot, th, w, v)
           + dynamics.gravity(robot, th) + actuators.friction_torque(robot, wf))
    got = passivity_regressor(robot, th, w, v, a, wf) @ base_parameters(robot)
    assert np.linalg.norm(got - ref) <= 1e-10 * np.linalg.norm(ref)


@pytest.mark.parametrize("rod_model", ["lumped", "exact"])
def test_mdot_minus_2c_is_skew(rod_model):
    # x^T (Mdot - 2 C) x = 0 for every x: the property the stability proof uses; C x is
    # Y_r(theta, w, qd_r = x, qdd_r = 0, friction at rest) phi - G
    robot = _robot(rod_model)
    th, w, x, _ = _states(robot, n=8)
    phi = base_parameters(robot)
    zero = np.zeros_like(x)
    cx = passivity_regressor(robot, th, w, x, zero, zero) @ phi - dynamics.gravity(robot, th)
    eps = 1e-6
    mdot = (dynamics.mass_matrix(robot, th + eps * w)
            - dynamics.mass_matrix(robot, th - eps * w)) / (2 * eps)
    quad = np.einsum("ki,kij,kj->k", x, mdot, x)
    skew = quad - 2 * np.einsum("ki,ki->k", x, cx)
    assert np.abs(skew).max() <= 1e-6 * np.abs(quad).max()
    assert np.abs(quad).max() > 0.1  # the test is not vacuous: Mdot is not small


def test_without_adaptation_it_is_the_hand_written_slotine_li_law():
    robot = _robot("exact")
    ts = 1e-3
    ctrl = control.Adaptive(robot, ts, adapt=[], lead=0.0)
    assert np.all(ctrl.gamma == 0)
    th, w, _, _ = _states(robot, n=1, seed=9)
    th, w = th[0], w[0]
    rng = np.random.default_rng(4)
    qd, qdd = rng.normal(0, 1.0, 3), rng.normal(0, 10, 3)
    q = th + rng.normal(0, 0.01, 3)
    lam, kd = ctrl.lam, ctrl.kd
    e, edot = q - th, qd - w
    s = edot + lam * e
    qd_r, qdd_r = qd + lam * e, qdd + lam * edot
    ref = (dynamics.mass_matrix(robot, th) @ qdd_r + _c_times(robot, th, w, qd_r)
           + dynamics.gravity(robot, th) + actuators.friction_torque(robot, qd) + kd * s)
    for _ in range(3):  # no adaptation: the same command every time
        u = ctrl.compute(th, w, q[None], qd[None], qdd[None])
        np.testing.assert_allclose(u, ref, rtol=1e-12, atol=1e-9)
    assert ctrl.estimates()["payload"] == pytest.approx(1.3, abs=1e-12)


def test_default_gains_follow_the_bandwidth_rule():
    robot = _robot("exact")
    ctrl = control.make("adaptive", robot, 1e-3)
    wn = control.default_bandwidth(1e-3)
    np.testing.assert_allclose(ctrl.lam, wn)
    np.testing.assert_allclose(ctrl.kd, control.nominal_inertia(robot) * wn)
    g = ctrl.gains()
    assert g["wn"] == wn and set(g["adapt"]) == {"payload", "viscous", "coulomb"}
    assert g["gamma"]["Ia"] == 0.0 and g["gamma"]["mp"] > 0.0


@pytest.fixture(scope="module")
def payload_case():
    plant = dr.load_robot("rl5-1450").replace(masses={"payload": 2.5, "rod_model": "exact"})
    model = plant.with_payload(0.9)
    return plant, model, pick_and_place(model, cycle_time=0.4, cycles=3)


class Recording(control.Adaptive):
    """Adaptive, keeping every estimate it produces."""

    def compute(self, *args):
        u = super().compute(*args)
        self.history.append(self.phi_hat)
        return u

    def reset(self, theta=None):
        super().reset(theta)
        self.history = []


def test_payload_estimate_converges_and_beats_computed_torque(payload_case):
    # the reduced-model plant carries 2.5 kg; the controllers' model says 0.9 kg and is
    # otherwise the plant's. Estimating only the payload (the one unknown), the estimate
    # closes most of the gap in three cycles; estimating friction too, the payload and
    # Coulomb columns are nearly collinear on this cycle (not persistently exciting) and
    # the estimates may trade off, but the tracking still improves
    plant, model, pick = payload_case
    r_ct = simulate(plant, control.make("computed-torque", model), pick, hold=0.2)
    ad = control.make("adaptive", model, adapt=["payload"])
    r_ad = simulate(plant, ad, pick, hold=0.2)
    assert abs(ad.estimates()["payload"] - 2.5) < 0.25 * abs(0.9 - 2.5)
    assert r_ad.metrics()["cart_err_max"] < 0.5 * r_ct.metrics()["cart_err_max"]
    r_all = simulate(plant, control.make("adaptive", model), pick, hold=0.2)
    assert r_all.metrics()["cart_err_max"] < 0.5 * r_ct.metrics()["cart_err_max"]


def test_projection_keeps_the_estimates_inside_their_bounds(payload_case):
    plant, model, pick = payload_case
    # a bound below the truth and a fast adaptation: the estimate must stop at it
    ctrl = Recording(model, 1e-3, payload_max=1.2, adaptation_rate=200.0,
                     viscous_max=2.5, coulomb_max=6.0)
    simulate(plant, ctrl, pick, compiled=False)
    hist = np.array(ctrl.history)
    names = ctrl.parameter_names
    mp = hist[:, names.index("mp")]
    mp_empty = model.platform_mass - model.masses.payload
    assert mp.min() >= mp_empty - 1e-12 and mp.max() <= mp_empty + 1.2 + 1e-12
    assert mp.max() == pytest.approx(mp_empty + 1.2, abs=1e-12)  # the bound is reached
    for k in (1, 2, 3):
        fv, fc = hist[:, names.index(f"Fv{k}")], hist[:, names.index(f"Fc{k}")]
        assert fv.min() >= 0.0 and fv.max() <= 2.5 + 1e-12
        assert fc.min() >= 0.0 and fc.max() <= 6.0 + 1e-12
    # the arm parameters are not adapted
    for n in ("Ia", "gA", "mb"):
        assert np.all(hist[:, names.index(n)] == base_parameters(model)[names.index(n)])


def test_compiled_and_python_loops_agree(payload_case):
    plant, model, _ = payload_case
    pick = pick_and_place(model, cycle_time=0.4)
    sens = SensorModel(encoder_bits=14, noise=1e-6)
    a = simulate(plant, control.make("adaptive", model), pick, compiled=True, seed=3, sensors=sens)
    b_ctrl = control.make("adaptive", model)
    b = simulate(plant, b_ctrl, pick, compiled=False, seed=3, sensors=sens)
    assert a.meta["compiled"] and not b.meta["compiled"]
    for key in ("theta", "tau", "tau_cmd", "p"):
        np.testing.assert_allclose(getattr(a, key), getattr(b, key), rtol=0, atol=1e-12)


def test_reset_restores_the_model_estimates(payload_case):
    plant, model, pick = payload_case
    ctrl = control.make("adaptive", model)
    simulate(plant, ctrl, pick_and_place(model, cycle_time=0.4))
    assert ctrl.estimates()["payload"] != pytest.approx(0.9)
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.phi_hat, base_parameters(model))


@pytest.mark.parametrize(("opts", "match"), [
    ({"adapt": ["mass"]}, "adapt = \\['mass'\\]"),
    ({"adapt": "payload"}, "adapt = 'payload'"),
    ({"payload_max": 0.5}, "payload_max = 0.5"),
    ({"adaptation_rate": -1.0}, "adaptation_rate = -1.0"),
    ({"gamma": [1.0, 2.0]}, "gamma = \\[1.0, 2.0\\]"),
    ({"wn": 0.0}, "wn = 0.0"),
    ({"lead": 99}, "lead = 99"),
])
def test_bad_options_fail_clearly(opts, match):
    robot = _robot("exact")
    with pytest.raises(InputError, match=match):
        control.Adaptive(robot, 1e-3, **opts)


def test_registered_by_name():
    robot = _robot("lumped")
    assert "adaptive" in control.controller_names()
    assert {"adapt", "payload_max", "adaptation_rate"} <= set(control.option_names("adaptive"))
    assert isinstance(control.make("adaptive", robot, 2e-3), control.Adaptive)


def test_gains_are_scaled_by_the_columns_along_the_reference():
    # reference: the regressor's columns along the pick cycle, its joint speeds and
    # accelerations by central finite differences of the inverse kinematics of the
    # sampled Cartesian path (not the trajectory's analytic derivatives)
    model = _robot("exact")
    pick = pick_and_place(model, cycle_time=0.4, cycles=2)
    ts = 1e-3
    ctrl = control.make("adaptive", model, ts, reference=pick)
    t = np.arange(0.0, pick.duration + ts / 2, ts)
    h = 1e-5
    q = [dr.kinematics.inverse(model, pick.sample(np.clip(t + d, 0, pick.duration))[0])
         for d in (-h, 0.0, h)]
    qd, qdd = (q[2] - q[0]) / (2 * h), (q[2] - 2 * q[1] + q[0]) / h**2
    y = regressor(model, q[1], qd, qdd)
    ref = np.sqrt(np.mean(np.sum(y * y, axis=-2), axis=0))
    np.testing.assert_allclose(ctrl.column_sizes(), ref, rtol=2e-3)
    names = ctrl.parameter_names
    # the payload column along the motion is far above its size at rest (g |J_z|)
    rest = control.make("adaptive", model, ts).column_sizes()
    assert ctrl.column_sizes()[names.index("mp")] > 10 * rest[names.index("mp")]
    scale = ctrl.adaptation_rate * np.mean(ctrl.kd)
    assert ctrl.adaptation_rate == pytest.approx(ctrl.wn / 2)
    for n in ("mp", "Fv1", "Fc3"):
        j = names.index(n)
        assert ctrl.gamma[j] == pytest.approx(scale / ref[j] ** 2, rel=5e-3)


def test_scaled_along_the_reference_it_learns_the_payload_within_cycles():
    # the payload scenario on the reduced model: 2.5 kg carried, 0.9 kg assumed, the
    # plant's friction 1.25x the model's (reference: the plant's payload; the first
    # cycle's error, and computed torque's, on the same run)
    sc = load_scenario("payload").with_values({"plant.kind": "model",
                                                  "trajectory.cycles": 4})
    ad = sc.controller("adaptive")
    assert ad.gains()["gains_scaled_along_reference"]
    cycles = np.array(sc.run(ad).metrics()["cycle_cart_err_max"])
    ct = sc.run("computed-torque").metrics()["cart_err_max_last"]
    assert abs(ad.estimates()["payload"] - 2.5) < 0.05 * 2.5
    assert cycles[-1] < 0.25 * cycles[0] and cycles[-1] < 0.25 * ct
