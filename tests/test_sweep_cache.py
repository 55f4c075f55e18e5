"""Sweep cases reuse what they share (scenario, robots, reference, designs) and give the
same metrics, bit for bit, as cases built from nothing.

Reference: the same cases run with every memo disabled (:func:`deltarobot.memo.disabled`:
the scenario validated from the sweep's base, the robots, the reference and the
controllers built afresh), and the scenario of each case built by
:meth:`Scenario.with_values` alone.
"""

from __future__ import annotations

import dataclasses

import pytest

from deltarobot import memo
from deltarobot.sweeps import execute_case, load_sweep
from deltarobot.sweeps.spec import _scenario_values

from .test_sweep_run import TIMING, _same
from .test_sweep_spec import write

#: Every built-in controller with a compiled law, a random plant payload, model friction
#: and encoder resolution (the robustness example's axes), a little noise (the run seed)
BODY = """
[base_overrides.sensors]
noise = 1e-6
[[axis]]
key = "control.controllers"
values = ["pid", "pd-gravity", "computed-torque", "lyapunov-pd"]
[[axis]]
key = "robot.payload"
distribution = "uniform"
low = 0.0
high = 3.0
[[axis]]
key = "model.friction_scale"
distribution = "choice"
values = [0.5, 1.0]
[[axis]]
key = "sensors.encoder_bits"
distribution = "choice"
values = [14, 20]
"""


@pytest.fixture()
def fresh():
    for m in memo.MEMOS:
        m.clear()
    yield
    for m in memo.MEMOS:
        m.clear()


def _run(spec):
    return {c.case_id: execute_case(spec, c) for c in spec.iter_cases()}


def test_cached_cases_equal_uncached_bit_for_bit(tmp_path, fresh):
    spec = load_sweep(write(tmp_path, BODY, cases=4))
    cached = _run(spec)
    assert memo.SCENARIOS.hits >= 3 * 4 and memo.TRAJECTORIES.hits >= 3  # reuse happened
    with memo.disabled():
        misses = memo.TRAJECTORIES.misses
        fresh_runs = _run(spec)
        assert memo.TRAJECTORIES.misses == misses  # nothing was looked up
    assert cached.keys() == fresh_runs.keys()
    for i, r in cached.items():
        assert r["status"] == fresh_runs[i]["status"] == "done", (r, fresh_runs[i])
        a = {k: v for k, v in r["metrics"].items() if k not in TIMING}
        b = {k: v for k, v in fresh_runs[i]["metrics"].items() if k not in TIMING}
        _same(a, b)


def test_a_cases_scenario_equals_the_validated_one(tmp_path, fresh):
    spec = load_sweep(write(tmp_path, BODY, cases=2))
    for c in spec.iter_cases():
        sc = spec.scenario(c)
        ref = spec.base.with_values(_scenario_values(c.values))
        assert sc.settings == {**ref.settings, "seed": c.seed}
        assert sc.source.endswith(f"case {c.case_id}")
        assert dataclasses.replace(sc, source=ref.source).settings["control"][
            "controllers"] == [c.controller]
