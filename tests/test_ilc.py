"""Learning control (``ilc``). References: the digital Butterworth's gain
1 / (1 + (tan(pi f ts) / tan(pi fc ts))^4) derived by hand and the phase of a
sinusoid measured by projection (Q-filter); the closed loop on the reduced-model
plant (learning); the Python loop against the compiled one (the same law twice)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import deltarobot as dr
from deltarobot.control.ilc import ILC, convergence_factor, cycle_options, zero_phase_lowpass
from deltarobot.errors import DeltaError
from deltarobot.scenario import load_scenario
from deltarobot.trajectory.pick_place import pick_and_place


@pytest.mark.parametrize("freq", [2.5, 25.0, 40.0, 75.0])
def test_q_filter_is_zero_phase(freq):
    ts, n, fc = 1e-3, 400, 40.0
    t = np.arange(n) * ts
    x = np.sin(2 * np.pi * freq * t + 0.3)
    y = zero_phase_lowpass(x, fc, ts)
    # amplitude and phase of y by projection on the sinusoid's own basis (whole periods)
    c = 2 / n * np.sum(y * np.exp(-1j * (2 * np.pi * freq * t + 0.3)))
    gain = 1 / (1 + (math.tan(math.pi * freq * ts) / math.tan(math.pi * fc * ts)) ** 4)
    assert abs(np.angle(1j * c)) < 1e-9  # sin = Im e^{j...}: phase 0
    assert abs(c) == pytest.approx(gain, rel=1e-9)


def test_convergence_condition_holds_over_frequency():
    f = np.linspace(0.01, 499.99, 5000)
    for ratio in (0.5, 1.0, 2.0, 3.5):  # the plant's inertia 0.5x .. 3.5x the model's
        assert np.max(convergence_factor(f, inertia_ratio=ratio)) < 1
    assert np.max(convergence_factor(f, lead=0.0, gain=1.9)) > 1  # and it can fail


@pytest.fixture(scope="module")
def payload_case():
    """2.5 kg carried, 0.9 kg assumed, 10 cycles, reduced-model plant."""
    return load_scenario("default").with_values(
        {"plant.kind": "model", "robot.payload": 2.5, "trajectory.cycles": 10})


def test_error_decreases_cycle_after_cycle(payload_case):
    sc = payload_case
    ctrl = sc.controller("ilc")
    assert (ctrl.period, ctrl.cycles) == (0.4, 10)  # from the scenario's trajectory
    m = sc.run(ctrl).metrics()
    cyc = m["cycle_cart_err_max"]
    assert len(cyc) == 10
    first = cyc[0]
    assert first > 1e-3  # the PD inner loop alone: over a millimetre
    for a, b in zip(cyc[:3], cyc[1:4], strict=True):  # contraction while far from the floor
        assert b < 0.5 * a
    assert max(cyc[4:]) < 0.05 * first
    assert m["cart_err_max_last"] < 0.02e-3
    # without learning the same inner loop repeats its error every cycle
    plain = sc.run(dr.control.make("computed-torque", sc.prepared.model_robot, outer="pd"))
    assert plain.metrics()["cycle_cart_err_max"][-1] > 0.9 * first


def test_compiled_equals_python():
    robot = dr.load_robot("rl5-1450").with_payload(2.0)
    model = dr.load_robot("rl5-1450").with_payload(0.9)
    traj = pick_and_place(model, cycle_time=0.4, cycles=3)
    ctrl = ILC(model, 1e-3, **cycle_options(traj))
    a = dr.simulate(robot, ctrl, traj, hold=0.05, compiled=True)
    b = dr.simulate(robot, ctrl, traj, hold=0.05, compiled=False)
    assert a.meta["compiled"] and not b.meta["compiled"]
    np.testing.assert_allclose(a.tau_cmd, b.tau_cmd, rtol=0, atol=1e-12 * np.abs(b.tau_cmd).max())
    np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=1e-12)
    assert a.metrics()["cycle_cart_err_max"][-1] < 0.5 * a.metrics()["cycle_cart_err_max"][0]


def test_around_a_python_inner_controller():
    """The MPC has no compiled law: the learning runs after it from Python."""
    robot = dr.load_robot("rl5-1450").with_payload(2.5)
    model = dr.load_robot("rl5-1450").with_payload(0.9)
    traj = pick_and_place(model, cycle_time=0.4, cycles=3)
    ctrl = ILC(model, 1e-3, inner="mpc", **cycle_options(traj))
    assert ctrl.compiled_law() is None and ctrl.preview == ctrl.inner.preview
    cyc = dr.simulate(robot, ctrl, traj).metrics()["cycle_cart_err_max"]
    assert cyc[2] < 0.5 * cyc[0]


def test_bad_options_name_the_value():
    model = dr.load_robot("rl5-1450")
    with pytest.raises(DeltaError, match="period"):
        ILC(model)
    with pytest.raises(DeltaError, match=r"period = 0.4005 s"):
        ILC(model, period=0.4005)
    with pytest.raises(DeltaError, match="gain = 2.5"):
        ILC(model, period=0.4, gain=2.5)
    with pytest.raises(DeltaError, match="cutoff = 600"):
        ILC(model, period=0.4, cutoff=600.0)
    with pytest.raises(DeltaError, match="inner = 'ilc'"):
        ILC(model, period=0.4, inner="ilc")
    sc = load_scenario("circle")
    with pytest.raises(DeltaError, match="period"):
        sc.controller("ilc")


def test_registered():
    assert "ilc" in dr.control.controller_names()
    assert dr.control.controller_class("ilc") is ILC
