"""Reuse of prepared runs and controller designs within a process.

Reference: the same runs with the memo disabled (everything built afresh)."""

from __future__ import annotations

import numpy as np
import pytest

from deltarobot import memo
from deltarobot.control import CONTROLLERS
from deltarobot.scenario import load_scenario

BASE = {"robot": {"preset": "rl5-1450", "payload": 1.0}, "model": {"payload": 0.9},
        "trajectory": {"kind": "pick-place", "cycle_time": 0.4, "cycles": 1, "hold": 0.05},
        "plant": {"kind": "model"}, "sensors": {"noise": 1e-6}, "seed": 5}


def scenario(**changes):
    d = {k: dict(v) if isinstance(v, dict) else v for k, v in BASE.items()}
    for sec, vals in changes.items():
        d[sec] = {**d.get(sec, {}), **vals}
    return load_scenario(d)


@pytest.fixture(autouse=True)
def fresh_memo():
    for m in memo.MEMOS:
        m.clear()
    yield
    for m in memo.MEMOS:
        m.clear()


@pytest.mark.parametrize("name", CONTROLLERS)
def test_a_reused_design_runs_as_a_fresh_one(name):
    first = scenario().run(name)  # builds the design
    scenario(robot={"payload": 2.0}).run(name)  # another plant: the same design, run again
    hits = memo.DESIGNS.hits
    again = scenario().run(name)
    assert memo.DESIGNS.hits == hits + 1 and memo.PREPARED.hits >= 1
    with memo.disabled():
        fresh = scenario().run(name)
    for key in ("theta", "tau_cmd", "tau", "theta_meas", "p"):
        np.testing.assert_array_equal(getattr(again, key), getattr(fresh, key), err_msg=key)
        np.testing.assert_array_equal(getattr(first, key), getattr(fresh, key), err_msg=key)


def test_keys_follow_what_a_design_depends_on():
    scenario().run("pid")
    assert (memo.DESIGNS.misses, memo.PREPARED.misses) == (1, 1)
    scenario(sensors={"noise": 2e-6}).run("pid")  # sensors: a new set-up, same design
    assert (memo.DESIGNS.misses, memo.PREPARED.misses) == (1, 2)
    scenario(model={"payload": 0.5}).run("pid")  # the model: a new set-up and design
    assert (memo.DESIGNS.misses, memo.PREPARED.misses) == (2, 3)
    scenario(control={"options": {"pid": {"wn": 50.0}}}).run("pid")  # its options
    assert (memo.DESIGNS.misses, memo.PREPARED.misses) == (3, 3)
    scenario(plant={"dt": 2e-4}).run("pid")  # the plant alone: both reused
    assert (memo.DESIGNS.misses, memo.PREPARED.misses) == (3, 3)


def test_a_design_is_not_shared_across_what_the_scenario_passes_it():
    # the compute delay (the MPC's prediction, the observer's torque history) and the
    # reference (the adaptive gains) are passed by the scenario, not written in the
    # controller's options: a design built for one must not be reused for another
    # (reference: the values the controllers hold)
    dob = {"options": {"computed-torque": {"dob": True}}}
    a = scenario(control=dob)._design("computed-torque")
    b = scenario(control={**dob, "compute_delay": 2})._design("computed-torque")
    assert (a.compute_delay, b.compute_delay) == (1, 2)
    c = scenario()._design("mpc")
    d = scenario(control={"compute_delay": 2})._design("mpc")
    assert (c.delay, d.delay) == (1, 2)
    e = scenario()._design("adaptive")
    f = scenario(trajectory={"cycle_time": 0.8})._design("adaptive")
    assert e is not f and not np.array_equal(e.gamma, f.gamma)
    assert scenario()._design("adaptive") is e  # the same settings: reused


def test_a_changed_robot_file_is_read_again(tmp_path):
    from importlib import resources

    f = tmp_path / "r.toml"
    f.write_text((resources.files("deltarobot") / "presets" / "rl5-1450.toml").read_text())
    d = {**BASE, "robot": {"file": str(f), "payload": 1.0}}
    assert load_scenario(d).prepared.plant_robot.masses.payload == 1.0
    assert load_scenario(d).prepared.plant_robot.masses.payload == 1.0
    assert (memo.PREPARED.misses, memo.PREPARED.hits) == (1, 1)
    f.write_text(f.read_text() + "\n")  # same robot, another file stamp
    assert load_scenario(d).prepared.plant_robot.masses.payload == 1.0
    assert memo.PREPARED.misses == 2


def test_memo_keeps_the_most_recent():
    m = memo.Memo(2)
    assert [m.get(k, lambda k=k: k * 2) for k in ("a", "b", "a", "c")] == ["aa", "bb", "aa",
                                                                           "cc"]
    assert len(m) == 2 and m.hits == 1 and m.misses == 3
    assert m.get("b", lambda: "new") == "new"  # evicted: the least recently used


def test_robots_and_references_follow_what_they_depend_on():
    a = scenario().prepared
    b = scenario(robot={"payload": 2.0}).prepared  # another payload: the same reference
    assert b.trajectory is a.trajectory and memo.TRAJECTORIES.hits >= 1
    assert b.plant_robot.masses.payload == 2.0 and a.plant_robot.masses.payload == 1.0
    assert b.model_robot == a.model_robot  # the model keeps its own 0.9 kg
    c = scenario(trajectory={"cycle_time": 0.5}).prepared  # another reference
    assert c.trajectory is not a.trajectory and c.trajectory.duration == pytest.approx(0.5)
    with memo.disabled():
        fresh = scenario(robot={"payload": 2.0}).prepared
    assert fresh.plant_robot == b.plant_robot and fresh.model_robot == b.model_robot
    t = np.linspace(0.0, b.trajectory.duration, 101)
    for x, y in zip(fresh.trajectory.sample(t), b.trajectory.sample(t), strict=True):
        np.testing.assert_array_equal(x, y)


def test_robot_key_names_every_parameter():
    r = scenario().plant_robot()
    assert memo.robot_key(r) != memo.robot_key(r.with_payload(1.0 + 1e-15))
    assert memo.robot_key(r) != memo.robot_key(r.replace(gravity=9.81 + 1e-12))
    assert memo.robot_key(r) == memo.robot_key(r.replace(masses={}))  # same values


def test_feasibility_samples_shared_between_robots():
    """The check's joint samples are taken once per reference and rate: the report for
    another payload equals the one built afresh, and a report's arrays are its own."""
    from deltarobot.trajectory.feasibility import check

    sc = scenario()
    run = sc.prepared
    jt = run.trajectory.to_joint(run.plant_robot)
    heavy = run.plant_robot.with_payload(2.5)
    first = check(run.plant_robot, jt)
    first.theta[:] = np.nan  # the caller's copy: the memo keeps its own
    reused = check(heavy, jt)
    assert memo.SAMPLES.hits >= 1
    with memo.disabled():
        fresh = check(heavy, jt)
        other = check(heavy, sc.trajectory(heavy).to_joint(heavy), rate=3000.0)
    for k in ("t", "theta", "thetadot", "thetaddot", "tau", "voltage"):
        np.testing.assert_array_equal(getattr(reused, k), getattr(fresh, k), err_msg=k)
    assert reused.peaks == fresh.peaks and reused.ok == fresh.ok
    assert check(heavy, jt, rate=3000.0).t.size == other.t.size != fresh.t.size
