"""The MPC in the compiled closed loop (solver="ldp", CompiledLaw of kind KIND_MPC) and
the per-process cache of MPC designs.

References: the Python closed loop with the MPC solving its QPs with DAQP (a second,
independent solver; both checked against a sparse QP solved by OSQP in test_mpc.py):
the QP is strictly convex, so its solution is unique and the two solvers must give
the same commands to round-off; the Python loop running the same compiled step for
the compiled loop (bit for bit); for the cache, a design computed afresh with the
cache off (``memo.disabled``).
"""

from __future__ import annotations

import numpy as np
import pytest

import deltarobot as dr
from deltarobot import memo
from deltarobot.control.mpc import MPC
from deltarobot.control.mpc.design import DESIGN_CACHE
from deltarobot.control.mpc.layout import copy_history, history_spans
from deltarobot.control.mpc.step import KIND_MPC
from deltarobot.sensors import SensorModel
from deltarobot.simulate import LoopStatus

TS = 1e-3
UMAX = 400.0  # N m: below the 0.32 s cycle's peak torque (about 950 N m)
RATE = 5.0e4  # N m/s: active where the command moves into and out of the box


@pytest.fixture(scope="module")
def tight():
    return dr.load_robot("rl5-1450").replace(limits={"torque_max": UMAX})


@pytest.fixture(scope="module")
def fast(tight):
    return dr.trajectory.pick_and_place(tight, cycle_time=0.32, check=False)


def _run(robot, traj, solver, compiled, **kw):
    ctrl = MPC(robot.with_payload(0.9), TS, solver=solver, du_max=RATE, **kw)
    res = dr.simulate(robot.with_payload(1.0), ctrl, traj, compiled=compiled, seed=2,
                      sensors=SensorModel(noise=1e-6))
    assert res.meta["status"] == LoopStatus.DONE and res.meta["compiled"] == bool(compiled)
    return ctrl, res


@pytest.mark.parametrize("delay", [0, 1])
def test_compiled_loop_mpc_equals_daqp_python_loop(tight, fast, delay):
    """The compiled loop with the own solver gives the commands of the Python loop
    with DAQP to 1e-9 (relative to the torque limit) on a run where the torque box
    and the rate limit are both active."""
    ref_ctrl, ref = _run(tight, fast, "daqp", False, delay=delay)
    ctrl, res = _run(tight, fast, "ldp", True, delay=delay)
    tau = ref.tau_cmd
    at_box = np.any(np.abs(tau) >= UMAX * (1 - 1e-9), axis=1)
    dtau = np.abs(np.diff(tau, axis=0))
    at_rate = np.any(dtau >= RATE * TS * (1 - 1e-9), axis=1)
    assert at_box.sum() > 10 and at_rate.sum() > 10  # both limits shaped the run
    np.testing.assert_allclose(res.tau_cmd, tau, rtol=0, atol=1e-9 * UMAX)
    np.testing.assert_allclose(res.theta, ref.theta, rtol=0, atol=1e-9)
    # the compiled step kept the controller's counters: the same QP steps as DAQP's
    assert ctrl.stats["steps"] == ref_ctrl.stats["steps"] == len(res.t)
    assert ctrl.stats["qp_solves"] == ref_ctrl.stats["qp_solves"] > 50


def test_python_loop_equals_compiled_loop_with_ldp(tight, fast):
    """MPC.compute (Python loop) and the compiled loop run the same kernel: identical
    logs."""
    ca, a = _run(tight, fast, "ldp", True)
    cb, b = _run(tight, fast, "ldp", False)
    for key in ("theta", "thetadot", "theta_meas", "thetadot_meas", "tau_cmd", "tau", "p"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    # the compiled loop's compute times: 100 steps replayed in sequence, the controller
    # then left as the loop left it
    assert np.isfinite(a.compute_time).sum() == 100
    assert ca.stats == cb.stats and ca.last == cb.last
    np.testing.assert_array_equal(ca.disturbance, cb.disturbance)


@pytest.mark.parametrize("kw", [{}, {"dob": True}, {"delay": 0, "du_weight": 1e-8}],
                         ids=["base", "dob", "delay0-du-weight"])
def test_restored_history_repeats_a_step(tight, fast, kw):
    """Restoring the fields of layout.HISTORY saved before a step repeats that step
    exactly, QP steps included (the compiled loop's timing replay relies on it).
    Reference: the step's command in the uninterrupted run."""
    ctrl, res = _run(tight, fast, "ldp", False, **kw)
    law = ctrl.compiled_law()
    assert law is not None and law.offsets is not None
    rspans, ispans = history_spans(law.offsets)
    q, qd, qdd = (np.ascontiguousarray(a) for a in ctrl_reference(ctrl, fast, len(res.t)))
    w = ctrl.preview + 1
    ctrl.reset(q[0])
    saved = {}
    for k in range(len(res.t)):
        if k % 23 == 0:
            rs = np.empty(int(rspans[:, 1].sum()))
            ins = np.empty(int(ispans[:, 1].sum()), dtype=np.int64)
            copy_history(law.state, rspans, rs, True)
            copy_history(law.ints, ispans, ins, True)
            saved[k] = (rs, ins)
        u = ctrl.compute(res.theta_meas[k], res.thetadot_meas[k], q[k:k + w], qd[k:k + w],
                         qdd[k:k + w])
        np.testing.assert_array_equal(u, res.tau_cmd[k])  # the run again, step by step
        if k in saved:
            saved[k] += (ctrl.last["qp"],)
    assert sum(v[2] for v in saved.values()) > 3  # QP steps among the repeated ones
    for k, (rs, ins, _) in saved.items():  # now from the end of the run
        copy_history(law.state, rspans, rs, False)
        copy_history(law.ints, ispans, ins, False)
        u = ctrl.compute(res.theta_meas[k], res.thetadot_meas[k], q[k:k + w], qd[k:k + w],
                         qdd[k:k + w])
        np.testing.assert_array_equal(u, res.tau_cmd[k], err_msg=f"step {k}")


def ctrl_reference(ctrl, traj, n):
    """The joint reference the closed loop gives `ctrl` for a run of n steps."""
    from deltarobot.simulate import reference_samples

    return reference_samples(traj, ctrl.robot, n, ctrl.ts, ctrl.preview)[:3]


def test_compiled_law_only_with_the_own_solver(tight):
    assert MPC(tight, TS).solver == "ldp"  # the default
    assert MPC(tight, TS, solver="daqp").compiled_law() is None
    assert MPC(tight, TS, solver="osqp").compiled_law() is None
    c = MPC(tight, TS, solver="ldp")
    law = c.compiled_law()
    assert law is not None and law.kind == KIND_MPC
    assert law.state is c.kernel_args[1] and law.flags is c.kernel_args[3]


def test_ldp_counts_and_resets(tight, fast):
    ctrl, _ = _run(tight, fast, "ldp", True)
    s = ctrl.stats
    assert s["steps"] == 320 and 0 < s["qp_solves"] <= s["solves"] and s["iterations"] > 0
    ctrl.reset()
    assert set(ctrl.stats.values()) == {0}
    assert ctrl.last == {"qp": False, "active": 0, "iterations": 0, "status": 0}


# -- the design cache ---------------------------------------------------------------------


def _commands(ctrl, robot, traj):
    return dr.simulate(robot, ctrl, traj, duration=0.1).tau_cmd


@pytest.mark.parametrize("model", ["feedback-linearized", "linearized"])
def test_cached_design_gives_the_fresh_design_commands(tight, fast, model):
    with memo.disabled():
        fresh = _commands(MPC(tight, TS, model=model, horizon=12), tight, fast)
    MPC(tight, TS, model=model, horizon=12)  # into the cache (if not there already)
    hits = DESIGN_CACHE.hits
    cached = MPC(tight, TS, model=model, horizon=12)
    assert DESIGN_CACHE.hits == hits + 1
    np.testing.assert_array_equal(_commands(cached, tight, fast), fresh)
    assert not cached._design.condensed["K"].flags.writeable  # shared: read-only


def test_design_cache_keys(tight):
    MPC(tight, TS, horizon=9)
    n = DESIGN_CACHE.misses
    # the feedback-linearized design does not depend on the robot
    MPC(tight.with_payload(2.0).replace(friction={"coulomb": 0.0}), TS, horizon=9)
    assert DESIGN_CACHE.misses == n
    for kw in ({"horizon": 8}, {"q": (2.0, 1e-4)}, {"estimator_bandwidth": 250.0},
               {"offset_free": False}):
        MPC(tight, TS, **{"horizon": 9, **kw})
        n += 1
        assert DESIGN_CACHE.misses == n, kw
    MPC(tight, 2e-3, horizon=9)
    assert DESIGN_CACHE.misses == n + 1
    # the linearized one does (its model is the robot's linearization)
    MPC(tight, TS, model="linearized", horizon=9)
    m = DESIGN_CACHE.misses
    MPC(tight.with_payload(2.0), TS, model="linearized", horizon=9)
    assert DESIGN_CACHE.misses == m + 1


# -- the disturbance observer option -------------------------------------------------------


@pytest.mark.parametrize("delay", [0, 1])
def test_dob_estimates_a_constant_torque_and_removes_the_offset(delay):
    """A constant unmodelled joint torque d added to the drive's input (the plant's
    model otherwise the controller's, no Coulomb friction): the observer's estimate
    converges to d itself (its definition: M thetaddot + n = tau + d), and with the
    observer alone (offset_free off) the set-point error vanishes; without either it
    settles at an offset (the LQR's, checked in test_mpc.py)."""
    from deltarobot.plants.model import ModelPlant

    robot = dr.load_robot("rl5-1450").replace(friction={"coulomb": 0.0})
    theta0 = dr.kinematics.inverse(robot, dr.workspace.usable_cylinder(robot).centre)
    d = np.array([40.0, -25.0, 15.0])
    target = theta0 + np.array([0.02, -0.01, 0.015])

    def run(dob):
        ctrl = MPC(robot, TS, horizon=10, offset_free=False, dob=dob, delay=delay)
        W = ctrl.preview + 1
        win = (np.tile(target, (W, 1)), np.zeros((W, 3)), np.zeros((W, 3)))
        plant = ModelPlant(robot)
        plant.reset(theta0)
        ctrl.reset(theta0)
        pending = [dr.dynamics.gravity(robot, theta0)] * delay
        for _ in range(800):
            th, td = plant.state()
            pending.append(ctrl.compute(th, td, *win))
            plant.step(pending.pop(0) + d, TS)
        return plant.state()[0] - target, ctrl

    err, ctrl = run(True)
    assert np.max(np.abs(err)) < 1e-7
    np.testing.assert_allclose(ctrl.dob_estimate, d, rtol=1e-6)
    err0, plain = run(False)
    assert np.max(np.abs(err0)) > 1e-4 and np.all(plain.dob_estimate == 0)


def test_dob_off_keeps_the_mpc(tight, fast):
    """dob = False (the default) is the MPC without the observer: identical commands."""
    a = dr.simulate(tight, MPC(tight, TS), fast, duration=0.1).tau_cmd  # as before dob
    b = dr.simulate(tight, MPC(tight, TS, dob=False, dob_bandwidth=300.0), fast,
                    duration=0.1).tau_cmd
    np.testing.assert_array_equal(a, b)


def test_dob_in_the_compiled_loop_equals_daqp(tight, fast):
    """The observer runs inside the compiled step too: ldp in the compiled loop equals
    DAQP in the Python loop, with the observer on and the box active."""
    _, ref = _run(tight, fast, "daqp", False, dob=True)
    _, res = _run(tight, fast, "ldp", True, dob=True)
    assert np.sum(np.any(np.abs(ref.tau_cmd) >= UMAX * (1 - 1e-9), axis=1)) > 10
    np.testing.assert_allclose(res.tau_cmd, ref.tau_cmd, rtol=0, atol=1e-9 * UMAX)


@pytest.mark.parametrize("kw, match", [
    ({"dob": 1}, "dob ="),
    ({"dob": True, "model": "linearized"}, "feedback-linearized"),
    ({"dob": True, "dob_bandwidth": -5.0}, "dob_bandwidth ="),
])
def test_dob_bad_options(tight, kw, match):
    with pytest.raises(ValueError, match=match):
        MPC(tight, TS, **kw)
