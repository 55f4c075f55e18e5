"""Scenario files: validation before any simulation, errors naming file, key, value."""

from __future__ import annotations

import numpy as np
import pytest

import deltarobot as dr
from deltarobot.scenario import builtin_scenarios, load_scenario

SMALL = {
    "robot": {"preset": "rl5-1450", "payload": 1.0},
    "model": {"payload": 0.9, "friction_scale": 0.8},
    "trajectory": {"kind": "pick-place", "cycle_time": 0.4, "cycles": 1, "hold": 0.05},
    "plant": {"kind": "model"},
    "control": {"controllers": ["pid", "computed-torque"]},
}


def write(tmp_path, text, name="s.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


def test_builtins_load_and_check():
    assert builtin_scenarios()[0] == "default"
    for name in builtin_scenarios():
        sc = load_scenario(name)
        sc.check()


def test_default_scenario_is_the_issue_s():
    sc = load_scenario()
    s = sc.settings
    assert s["robot"] == {"preset": "rl5-1450", "file": None, "payload": 1.0}
    assert s["trajectory"]["cycle_time"] == 0.40 and s["trajectory"]["cycles"] == 3
    assert (s["trajectory"]["height"], s["trajectory"]["width"]) == (0.025, 0.305)
    assert s["plant"] == {"kind": "mujoco", "dt": 1e-4, "integrator": "RK4",
                          "input": "torque"}
    assert s["control"]["ts"] == 1e-3 and s["control"]["compute_delay"] == 1
    assert s["sensors"]["encoder_bits"] == 20
    assert s["control"]["controllers"] == ["pid", "pd-gravity", "computed-torque",
                                           "lyapunov-pd", "mpc", "adaptive",
                                           "computed-torque (dob)", "mpc (dob)", "ilc"]
    true, model = sc.plant_robot(), sc.model_robot()
    assert true.masses.payload == 1.0 and model.masses.payload == 0.9
    # plant friction is 1.25x the model's
    assert true.friction.viscous == pytest.approx(1.25 * model.friction.viscous)
    assert true.friction.coulomb == pytest.approx(1.25 * model.friction.coulomb)


def test_round_trip():
    sc = load_scenario(SMALL)
    assert load_scenario(sc.to_dict()).settings == sc.settings


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ('colour = "red"\n[robot]\npreset = "rl5-1450"', "unknown key 'colour'"),
        ('[robot]\npreset = "rl5-1450"\n[plant]\nkind = "simscape"',
         r"\[plant.kind\] = 'simscape' is not valid; valid: one of 'mujoco', 'model'"),
        ('[robot]\npreset = "rl5-1450"\n[trajectory]\ncycle_time = "fast"',
         r"\[trajectory.cycle_time\] = 'fast' is not a number"),
        ('[robot]\npreset = "rl5-1450"\n[trajectory]\ncycles = 2.5',
         r"\[trajectory.cycles\] = 2.5 is not a whole number"),
        ('[robot]\npreset = "rl5-1450"\n[sensors]\nencoder_bits = 64',
         r"\[sensors.encoder_bits\] = 64 is out of range; valid: a number in \[1, 40\]"),
        ('[robot]\npreset = "rl5-1450"\nfile = "x.toml"', "exactly one of preset"),
        ('[robot]\npreset = "nope"', "no robot file or preset named 'nope'"),
        ('[robot]\npreset = "rl5-1450"\n[control]\ncontrollers = ["pid", "lqg"]',
         r"\[control.controllers\] has 'lqg'"),
        ('[robot]\npreset = "rl5-1450"\n[control.options.pid]\nkp = -3.0', None),
        ('[robot]\npreset = "rl5-1450"\n[model]\nspeed = 1', r"\[model\] unknown key 'speed'"),
    ],
)
def test_validation_errors_name_file_key_value(tmp_path, text, needle):
    f = write(tmp_path, text)
    if needle is None:  # an option error surfaces at check(), before simulating
        sc = load_scenario(f)
        with pytest.raises(dr.ConfigError, match=r"control.options.pid.*kp = -3.0"):
            sc.check()
        return
    with pytest.raises(dr.ConfigError, match=needle) as exc:
        load_scenario(f)
    assert str(f) in str(exc.value) or "nope" in str(exc.value)


def test_unreachable_path_fails_before_simulating(tmp_path):
    f = write(tmp_path, '[robot]\npreset = "rl5-1450"\n[trajectory]\nkind = "circle"\n'
                        "radius = 1.5\n")
    sc = load_scenario(f)
    with pytest.raises(dr.ConfigError, match=r"leaves the workspace at t = .* arm"):
        sc.check()


def test_infeasible_cycle_fails_before_simulating(tmp_path):
    f = write(tmp_path, '[robot]\npreset = "lab"\npayload = 1.0\n[trajectory]\n'
                        "cycle_time = 0.05\n")
    with pytest.raises(dr.ConfigError, match=r"trajectory.cycle_time.*infeasible.*peak"):
        load_scenario(f).check()


def test_robot_file_relative_to_scenario(tmp_path):
    (tmp_path / "bot.toml").write_text(
        'name = "bot"\n[geometry]\nf = 0.2\ne = 0.045\nla = 0.35\nlb = 0.8\n'
        "[masses]\nma = 0.4\nmb = 0.05\nmtcp = 0.2\n")
    f = write(tmp_path, '[robot]\nfile = "bot.toml"\n[plant]\nkind = "model"\n')
    assert load_scenario(f).plant_robot().name == "bot"


def test_csv_trajectory(tmp_path):
    (tmp_path / "wp.csv").write_text("t,x,y,z\n0,0,0,-0.9\n0.5,0.1,0,-0.9\n1.0,0.1,0.1,-0.95\n")
    f = write(tmp_path, '[robot]\npreset = "rl5-1450"\n[trajectory]\nkind = "csv"\n'
                        'file = "wp.csv"\n')
    traj = load_scenario(f).trajectory()
    assert traj.duration == pytest.approx(1.0)
    (tmp_path / "bad.csv").write_text("0,0,0\n1,0,0\n")
    f2 = write(tmp_path, '[robot]\npreset = "rl5-1450"\n[trajectory]\nkind = "csv"\n'
                         'file = "bad.csv"\n', "s2.toml")
    with pytest.raises(dr.ConfigError, match="3 columns; valid: 4"):
        load_scenario(f2).trajectory()


# --- Scenario.run: the one way a run is wired ----------------------------------------


def test_run_equals_simulate_wired_by_hand():
    # the reference: the scenario unpacked into simulate() as compare did before run()
    sc = load_scenario({**SMALL, "disturbance": {"force": [0.0, 0.0, -5.0]},
                        "sensors": {"noise": 1e-6}, "seed": 4})
    a = sc.run("computed-torque")
    true, model = sc.plant_robot(), sc.model_robot()
    b = dr.simulate(true, sc.controller("computed-torque", model), sc.trajectory(true),
                    plant="model", hold=0.05, sensors=sc.sensors(), compute_delay=1,
                    external_force=[0.0, 0.0, -5.0], seed=4)
    for key in ("theta", "tau", "tau_cmd", "theta_meas", "p"):
        assert (getattr(a, key) == getattr(b, key)).all(), key
    assert a.meta["seed"] == 4 and a.meta["plant"] == "model"


def test_run_prepares_and_checks_feasibility_once(monkeypatch):
    from deltarobot import compare
    from deltarobot.trajectory import feasibility

    calls = []
    real = feasibility.check

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(feasibility, "check", counting)
    comp = compare.compare(load_scenario(SMALL))
    assert set(comp.metrics) == {"pid", "computed-torque"} and len(calls) == 1


def test_run_takes_a_controller_object():
    sc = load_scenario(SMALL)
    ctrl = dr.control.PID(sc.prepared.model_robot, 1e-3, wn=50.0)
    r = sc.run(ctrl)
    assert r.meta["gains"]["wn"] == 50.0 and r.meta["status"] == 0


def test_infeasible_run_fails_before_simulating():
    sc = load_scenario({**SMALL, "trajectory": {**SMALL["trajectory"], "cycle_time": 0.05}})
    with pytest.raises(dr.ConfigError, match="infeasible"):
        sc.run("pid")


# --- the MuJoCo plant's integrator, the payload scenario, the MuJoCo robustness sweep --

SHORT = {"trajectory": {"cycles": 1, "hold": 0.05}}


def test_mujoco_run_uses_the_scenario_integrator():
    # the reference: simulate() wired by hand with a MujocoPlant built with the
    # integrator; Euler (first order) gives another run, and the meta says which ran
    from deltarobot.plants.mujoco import MujocoPlant

    sc = load_scenario({**SMALL, "plant": {"kind": "mujoco"}})
    assert sc.settings["plant"]["integrator"] == "RK4"
    a = sc.run("computed-torque")
    true, model = sc.plant_robot(), sc.model_robot()
    b = dr.simulate(true, sc.controller("computed-torque", model), sc.trajectory(true),
                    plant=MujocoPlant(true, dt=1e-4, integrator="RK4"), hold=0.05,
                    sensors=sc.sensors(), compute_delay=1, seed=0)
    assert (a.theta == b.theta).all() and (a.tau == b.tau).all()
    assert a.meta["plant"] == "mujoco" and a.meta["plant_integrator"] == "RK4"
    euler = sc.with_overrides(plant={"integrator": "Euler"}).run("computed-torque")
    assert euler.meta["plant_integrator"] == "Euler"
    assert np.max(np.abs(euler.theta - a.theta)) > 1e-7


def test_bad_integrator_names_the_valid_ones():
    with pytest.raises(dr.ConfigError, match=r"plant.integrator.*'RK4', 'Euler'"):
        load_scenario({**SMALL, "plant": {"kind": "mujoco", "integrator": "rk45"}})


def test_payload_scenario_is_the_issue_s_and_runs():
    # the issue's item 5: 10 pick cycles, 2.5 kg carried, 0.9 kg assumed, MuJoCo plant,
    # the default scenario's controllers; a short run shows the payload error: the same
    # controller errs more than on the default scenario (0.1 kg off)
    sc = load_scenario("payload")
    s = sc.settings
    assert s["robot"]["payload"] == 2.5 and s["model"]["payload"] == 0.9
    assert s["trajectory"]["kind"] == "pick-place" and s["trajectory"]["cycles"] == 10
    assert s["plant"]["kind"] == "mujoco" and s["plant"]["integrator"] == "RK4"
    assert s["control"]["controllers"] == load_scenario("default").settings["control"][
        "controllers"]
    sc.check()
    short = sc.with_overrides(**SHORT)
    assert short.prepared.plant_robot.masses.payload == 2.5
    assert short.prepared.model_robot.masses.payload == 0.9
    heavy = short.run("computed-torque").metrics()
    light = load_scenario("default").with_overrides(**SHORT).run("computed-torque").metrics()
    assert not heavy["diverged"] and heavy["cart_err_max"] > 1.5 * light["cart_err_max"]


def test_mujoco_robustness_sweep_is_the_reduced_one_on_mujoco():
    from pathlib import Path

    from deltarobot.sweeps import load_sweep

    ex = Path(__file__).resolve().parents[1] / "examples"
    mj = load_sweep(ex / "sweep_robustness_mujoco.toml")
    rm = load_sweep(ex / "sweep_robustness.toml")
    # the MuJoCo sweep adds the four controllers that remove the model error
    assert (mj.n_cases, rm.n_cases) == (360, 200)
    assert mj.controllers[:5] == rm.controllers
    assert mj.base.settings["plant"]["kind"] == "mujoco"
    assert mj.base.settings["plant"]["integrator"] == "RK4"
    assert mj.base.settings["trajectory"]["cycles"] == 3
    assert rm.base.settings["plant"]["kind"] == "model"
    for sample, c in ((0, 0), (1, 2), (24, 3), (39, 4)):  # the same draws and seeds
        a, b = mj.case(9 * sample + c), rm.case(5 * sample + c)
        assert a.controller == b.controller and a.values == b.values and a.seed == b.seed
    case = mj.case(3)
    r = mj.scenario(case).with_overrides(**SHORT).run(case.controller)
    assert r.meta["plant"] == "mujoco" and not r.metrics()["diverged"]
