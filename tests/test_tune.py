"""Gain tuning (deltarobot.tuning): objectives, search spaces, margin check, studies."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("optuna")

from deltarobot import control  # noqa: E402
from deltarobot.errors import InputError  # noqa: E402
from deltarobot.scenario import load_scenario  # noqa: E402
from deltarobot.tuning import (  # noqa: E402
    SPACES,
    load_overlay,
    margin_ok,
    parse_objective,
    rule_point,
    tune,
)
from deltarobot.tuning.space import _law_loop  # noqa: E402

SRC = str(Path(__file__).resolve().parents[1] / "src")
# the reduced-model plant and one short cycle: a trial costs a few runs of ~0.3 s
FAST = {"plant.kind": "model", "trajectory.cycles": 1}


# -- objectives ------------------------------------------------------------------------
@pytest.mark.parametrize("text, names", [
    ("p95:cart_err_mx", ["cart_err_mx", "cart_err_max"]),      # metric, and the valid ones
    ("p97:cart_err_max", ["p97", "p95"]),                      # statistic
    ("cart_err_max", ["cart_err_max", "STAT:METRIC"]),         # form
    ("p95:cart_err_max+-2*mean:torque_rms", ["-2", ">= 0"]),   # weight
    ("", ["STAT:METRIC"]),
])
def test_objective_errors_name_the_value_and_what_is_valid(text, names):
    with pytest.raises(InputError) as err:
        parse_objective(text)
    for n in names:
        assert n in str(err.value)


def test_objective_value_is_the_weighted_sum_of_statistics():
    obj = parse_objective("p95:cart_err_max+0.001*mean:torque_rms")
    runs = [{"cart_err_max": float(k), "torque_rms": 10.0 * k} for k in range(1, 21)]
    # p95 of 1..20 by linear interpolation: rank 0.95 * 19 = 18.05 -> 19 + 0.05 = 19.05;
    # mean torque 105
    assert obj.value(runs) == pytest.approx(19.05 + 0.105, rel=1e-12)
    assert str(obj) == "p95:cart_err_max+0.001*mean:torque_rms"


# -- spaces and margins ----------------------------------------------------------------
@pytest.fixture(scope="module")
def model():
    return load_scenario("default").model_robot()


@pytest.mark.parametrize("name", ["pid", "pd-gravity", "lyapunov-pd", "computed-torque"])
def test_rule_point_is_the_constructors_default_rule(name, model):
    # reference: the controller built without options (its own default rule)
    default = control.make(name, model, 1e-3)
    ruled = control.make(name, model, 1e-3, **SPACES[name].options(model, 1e-3,
                                                                    rule_point(name)))
    for g in ("kp", "ki", "kd", "tf", "lead"):
        np.testing.assert_allclose(getattr(ruled, g), getattr(default, g), rtol=1e-5)


def test_rule_point_of_mpc_is_its_default(model):
    default = control.make("mpc", model, 1e-3)
    ruled = control.make("mpc", model, 1e-3, **SPACES["mpc"].options(model, 1e-3,
                                                                      rule_point("mpc")))
    np.testing.assert_allclose(ruled.lqr_gain, default.lqr_gain, rtol=1e-5)
    np.testing.assert_allclose(ruled.estimator_gain, default.estimator_gain, rtol=1e-5)
    assert ruled.horizon == default.horizon


def test_law_loop_poles_match_the_hand_derived_polynomial():
    # proportional feedback on a ZOH double integrator, no delay:
    # (z - 1)^2 + b kp ts^2 / 2 (z + 1) = 0
    ts, b, kp = 1e-3, 2.0, 3e5
    m = _law_loop(kp, 0.0, 0.0, 1.0, ts, b, 0)
    poles = np.linalg.eigvals(m)
    c = b * kp * ts**2 / 2
    ref = np.roots([1.0, -2.0 + c, 1.0 + c])
    nonzero = poles[np.abs(poles) > 1e-9]  # the filtered-rate state is a pole at 0
    np.testing.assert_allclose(np.sort_complex(nonzero), np.sort_complex(ref), atol=1e-9)


def test_margin_accepts_the_rule_and_rejects_a_fast_loop(model):
    for name in SPACES:
        ok, why = margin_ok(name, SPACES[name].options(model, 1e-3, rule_point(name)), model,
                            1e-3, 1)
        assert ok, (name, why)
    fast = {**rule_point("pid"), "wn": 4.0}
    ok, why = margin_ok("pid", SPACES["pid"].options(model, 1e-3, fast), model, 1e-3, 1)
    assert not ok and "pole radius" in why


def test_labelled_controller_is_its_base_under_its_own_name():
    assert control.controller_class("pid (tuned)") is control.PID
    with pytest.raises(InputError):
        control.controller_class("nope (tuned)")


# -- studies ---------------------------------------------------------------------------
@pytest.mark.slow
def test_tiny_study_returns_a_feasible_best_no_worse_than_the_rule(tmp_path):
    res = tune("default", "pid", trials=5, out=tmp_path, validate_samples=1, values=FAST)
    assert res.best_options is not None
    assert res.best_value <= res.rule_value  # the rule is trial 0 of the study
    assert (tmp_path / "history.png").stat().st_size > 0
    # the overlay reproduces the best trial's objective when run again
    sc = load_scenario("default").with_values(FAST).with_values(load_overlay(
        tmp_path / "tuned.toml"))
    m = sc.run("pid").metrics()
    assert m["cart_err_max"] == pytest.approx(res.best_value, rel=1e-9)


def _finished(db: Path) -> dict[int, float | None]:
    if not db.exists():
        return {}
    try:
        with sqlite3.connect(db, timeout=30) as con:
            rows = con.execute("SELECT t.number, v.value FROM trials t LEFT JOIN "
                               "trial_values v ON v.trial_id = t.trial_id "
                               "WHERE t.state IN ('COMPLETE', 'PRUNED')").fetchall()
    except sqlite3.OperationalError:  # tables not created yet
        return {}
    return {int(n): v for n, v in rows}


#: `deltarobot tune` in a process that kills itself with SIGKILL as trial KILL_AT starts
#: (trials 0 to KILL_AT - 1 finished, one running): a kill mid-study however fast the
#: machine
KILL_AT = 3
KILLED_TUNE = f"""
import os, signal
from deltarobot.tuning import study
make = study.trial_objective
def killing_objective(cfg):
    fn = make(cfg)
    def objective(trial):
        if trial.number == {KILL_AT}:
            os.kill(os.getpid(), signal.SIGKILL)
        return fn(trial)
    return objective
study.trial_objective = killing_objective
from deltarobot.cli import main
main()
"""


@pytest.mark.slow
def test_study_killed_and_resumed_loses_no_finished_trial(tmp_path):
    out = tmp_path / "study"
    args = ["tune", "default", "--controller", "pid", "--trials", "6", "--out", str(out),
            "--validate-samples", "1", "--set", "plant.kind=model", "--set",
            "trajectory.cycles=1"]
    env = {**os.environ, "PYTHONPATH": SRC}
    killed = subprocess.run([sys.executable, "-c", KILLED_TUNE, *args], env=env,
                            capture_output=True, text=True, timeout=900)
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    db = out / "study.sqlite"
    before = _finished(db)
    assert sorted(before) == list(range(KILL_AT))  # the finished ones; trial 3 was running
    cmd = [sys.executable, "-c", "from deltarobot.cli import main; main()", *args]
    done = subprocess.run([*cmd, "--resume"], env=env, capture_output=True, text=True,
                          timeout=900)
    assert done.returncode == 0, done.stderr
    after = _finished(db)
    assert len(after) >= 6
    for n, v in before.items():
        assert n in after and after[n] == v
