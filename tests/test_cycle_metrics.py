"""Per-cycle metrics (references: a direct numpy computation over the cycles of a
synthetic result; the trajectory's own cycle time for the period a run records)."""

from __future__ import annotations

import numpy as np
import pytest

import deltarobot as dr
from deltarobot import cycle_metrics
from deltarobot.simresult import SimResult
from deltarobot.trajectory.cartesian import circle
from deltarobot.trajectory.pick_place import pick_and_place


def _synthetic(n: int, ts: float, meta: dict) -> SimResult:
    rng = np.random.default_rng(3)
    z3 = np.zeros((n, 3))
    p_ref = rng.normal(size=(n, 3)) * 0.1
    p = p_ref + rng.normal(size=(n, 3)) * 1e-4
    return SimResult(t=np.arange(n) * ts, theta=z3, theta_ref=z3, thetadot=z3,
                     thetadot_ref=z3, theta_meas=z3, thetadot_meas=z3, tau_cmd=z3, tau=z3,
                     saturated=np.zeros((n, 3), bool), p=p, p_ref=p_ref,
                     compute_time=np.full(n, np.nan), path_ref=p_ref[:2], ts=ts, meta=meta)


def test_per_cycle_max_matches_numpy():
    ts, period, cycles, hold = 1e-3, 0.25, 4, 37  # 250 samples a cycle, 37 of hold
    n = cycles * 250 + hold
    r = _synthetic(n, ts, {"period": period, "trajectory_duration": cycles * period})
    m = r.metrics()
    err = np.sqrt(((r.p - r.p_ref) ** 2).sum(axis=1))
    expect = [err[c * 250:(c + 1) * 250].max() for c in range(cycles - 1)]
    expect.append(err[(cycles - 1) * 250:].max())  # the hold belongs to the last cycle
    assert m["cycle_cart_err_max"] == pytest.approx(expect, rel=0, abs=0)
    assert m["cart_err_max_last"] == expect[-1]
    assert max(expect) == pytest.approx(m["cart_err_max"], rel=1e-15)


def test_partial_run_counts_the_started_cycles():
    r = _synthetic(620, 1e-3, {"period": 0.25, "trajectory_duration": 1.0})  # stopped early
    err = np.linalg.norm(r.p - r.p_ref, axis=1)
    m = cycle_metrics.compute(r)
    assert m["cycle_cart_err_max"] == [err[:250].max(), err[250:500].max(), err[500:].max()]


def test_no_period_gives_none():
    r = _synthetic(100, 1e-3, {"trajectory_duration": 0.1})
    m = r.metrics()
    assert m["cycle_cart_err_max"] is None and m["cart_err_max_last"] is None


def test_a_run_records_the_trajectory_period(tmp_path):
    robot = dr.load_robot("rl5-1450").with_payload(1.0)
    traj = pick_and_place(robot, cycle_time=0.4, cycles=2)
    assert traj.period == 0.4 and traj.to_joint(robot).period == 0.4
    res = dr.simulate(robot, dr.control.ComputedTorque(robot), traj, hold=0.05)
    assert res.meta["period"] == 0.4
    m = res.metrics()
    assert len(m["cycle_cart_err_max"]) == 2
    back = SimResult.load(res.save(tmp_path / "run.npz"))
    assert back.metrics()["cycle_cart_err_max"] == m["cycle_cart_err_max"]
    assert circle(traj.centre, 0.05, duration=0.5).period is None
