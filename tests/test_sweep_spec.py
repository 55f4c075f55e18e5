"""Sweep files: validation before anything runs, cases and their seeds.

References: numpy's own ``SeedSequence.spawn`` (the documented way a case's draws are
derived), ``itertools.product`` for the grid order, closed-form moments of the
distributions, and the scenario's own validation for what a case's scenario holds.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from deltarobot.errors import ConfigError
from deltarobot.sweeps import Axis, load_sweep
from deltarobot.sweeps.spec import CONTROLLERS_KEY

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "sweep_robustness.toml"

#: A small, fast base: the reduced-model plant, one pick cycle and a short hold.
HEAD = """
name = "t"
base = "default"
seed = 11
cases = {cases}
[base_overrides.plant]
kind = "model"
[base_overrides.trajectory]
cycles = 1
hold = 0.05
"""


def write(tmp_path: Path, body: str, cases: int = 3, name: str = "sweep.toml") -> Path:
    p = tmp_path / name
    p.write_text(HEAD.format(cases=cases) + body)
    return p


PAYLOAD = """
[[axis]]
key = "control.controllers"
values = ["pid", "computed-torque"]
[[axis]]
key = "robot.payload"
distribution = "uniform"
low = 0.0
high = 2.0
[[axis]]
key = "sensors.encoder_bits"
distribution = "choice"
values = [14, 18, 20]
"""


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    return load_sweep(write(tmp_path_factory.mktemp("spec"), PAYLOAD, cases=4))


def test_seeds_are_numpy_spawned_children(spec):
    # reference: SeedSequence(seed).spawn(cases)[j], spawned in two again (draws, run seed)
    for case in spec.iter_cases():
        children = np.random.SeedSequence(11).spawn(spec.cases)  # fresh: spawn counts
        draws, run = children[case.sample].spawn(2)
        rng = np.random.default_rng(draws)
        payload = rng.uniform(0.0, 2.0)
        bits = [14, 18, 20][int(rng.choice(3))]
        assert case.values["robot.payload"] == payload
        assert case.values["sensors.encoder_bits"] == bits
        assert case.seed == int(run.generate_state(1, np.uint64)[0] >> np.uint64(1))
        assert 0 <= case.seed < 2**63


def test_a_case_alone_equals_the_case_in_sequence(spec):
    # reference: the full enumeration; a bigger count keeps every existing id's case
    seq = list(spec.iter_cases())
    assert [c.case_id for c in seq] == list(range(spec.n_cases)) and spec.n_cases == 8
    bigger = spec.with_cases(9)
    for c in seq:
        assert spec.case(c.case_id) == c == bigger.case(c.case_id)
    assert bigger.fingerprint() == spec.fingerprint()
    with pytest.raises(ConfigError, match="case id 8 does not exist; valid: 0 to 7"):
        spec.case(8)


def test_paired_samples_share_their_draws(spec, tmp_path):
    # paired (default): the controllers of one sample meet the same payload and noise seed
    for j in range(spec.cases):
        a, b = spec.case(2 * j), spec.case(2 * j + 1)
        assert (a.controller, b.controller) == ("pid", "computed-torque")
        assert a.values["robot.payload"] == b.values["robot.payload"] and a.seed == b.seed
    unpaired = load_sweep(_unpaired(tmp_path))
    # reference: child case_id of the master seed, not child sample
    for case in unpaired.iter_cases():
        children = np.random.SeedSequence(11).spawn(unpaired.n_cases)
        draws, _ = children[case.case_id].spawn(2)
        assert case.values["robot.payload"] == np.random.default_rng(draws).uniform(0.0, 2.0)
    assert unpaired.case(0).seed != unpaired.case(1).seed
    assert unpaired.fingerprint() != spec.fingerprint()


def _unpaired(tmp_path: Path) -> Path:
    p = tmp_path / "unpaired.toml"
    p.write_text(HEAD.format(cases=4).replace("cases = 4", "cases = 4\npaired = false")
                 + PAYLOAD)
    return p


def test_grid_order_and_the_implicit_controller_axis(tmp_path):
    body = """
[[axis]]
key = "trajectory.cycle_time"
values = [0.4, 0.5]
[[axis]]
key = "sensors.encoder_bits"
values = [16, 20, 24]
"""
    s = load_sweep(write(tmp_path, body, cases=2))
    names = ["pid", "pd-gravity", "computed-torque", "lyapunov-pd", "mpc",  # default.toml
             "adaptive", "computed-torque (dob)", "mpc (dob)", "ilc"]
    assert s.axes[-1].key == CONTROLLERS_KEY and s.controllers == tuple(names)
    grid = list(itertools.product([0.4, 0.5], [16, 20, 24], names))  # reference order
    assert s.n_grid == len(grid) and s.n_cases == 2 * len(grid)
    for case in s.iter_cases():
        want = grid[case.case_id % len(grid)]
        got = (case.values["trajectory.cycle_time"], case.values["sensors.encoder_bits"],
               case.controller)
        assert got == want and case.sample == case.case_id // len(grid)


def test_scenario_of_a_case(tmp_path):
    body = """
[base_overrides.control.options.pid]
wn = 25.0
[[axis]]
key = "control.controllers"
values = ["pid"]
[[axis]]
key = "control.options.pid.tf"
values = [0.002, 0.004]
[[axis]]
key = "robot.payload"
values = [0.5]
"""
    s = load_sweep(write(tmp_path, body, cases=1))
    case = s.case(1)
    sc = s.scenario(case)
    assert sc["control"]["controllers"] == ["pid"]
    assert sc["control"]["options"]["pid"] == {"wn": 25.0, "tf": 0.004}  # merged
    assert sc["robot"]["payload"] == 0.5 and sc.plant_robot().masses.payload == 0.5
    assert sc["plant"]["kind"] == "model" and sc["trajectory"]["cycles"] == 1
    assert sc.settings["seed"] == case.seed
    assert s.base["control"]["options"]["pid"] == {"wn": 25.0}  # the base is unchanged


def test_distributions_match_their_moments():
    rng = np.random.default_rng(5)
    n = 4000
    u = np.array([Axis("robot.payload", distribution="uniform", low=1.0, high=3.0).draw(rng)
                  for _ in range(n)])
    # closed form: mean 2, std 2/sqrt(12); 5 standard errors
    assert u.min() >= 1.0 and u.max() <= 3.0
    assert abs(u.mean() - 2.0) < 5 * (2 / math.sqrt(12)) / math.sqrt(n)
    lg = np.log(np.array([Axis("x.y", distribution="loguniform", low=1e-3, high=1e1)
                          .draw(rng) for _ in range(n)]))
    lo, hi = math.log(1e-3), math.log(1e1)
    assert abs(lg.mean() - (lo + hi) / 2) < 5 * ((hi - lo) / math.sqrt(12)) / math.sqrt(n)
    tn = np.array([Axis("x.y", distribution="normal", mean=1.0, std=0.5, low=0.0).draw(rng)
                   for _ in range(n)])
    assert tn.min() >= 0.0
    # truncated normal at mean - 2 std: mean + std phi(2) / Phi(2) (closed form)
    phi, cdf = math.exp(-2.0) / math.sqrt(2 * math.pi), 0.5 * (1 + math.erf(2 / math.sqrt(2)))
    assert abs(tn.mean() - (1.0 + 0.5 * phi / cdf)) < 5 * 0.5 / math.sqrt(n)
    ch = [Axis("x.y", distribution="choice", values=("a", "b"), weights=(1.0, 3.0)).draw(rng)
          for _ in range(n)]
    p = ch.count("b") / n  # binomial, p = 0.75
    assert abs(p - 0.75) < 5 * math.sqrt(0.75 * 0.25 / n)
    ints = [Axis("sensors.encoder_bits", distribution="uniform", low=12, high=14,
                 integer=True).draw(rng) for _ in range(300)]
    assert set(ints) == {12, 13, 14} and all(type(i) is int for i in ints)


def test_cases_override(tmp_path):
    p = write(tmp_path, PAYLOAD, cases=3)
    assert load_sweep(p).n_cases == 6
    assert load_sweep(p, cases=10).n_cases == 20
    with pytest.raises(ConfigError, match=r"\[--cases\] = 0 is not a valid Monte-Carlo count"):
        load_sweep(p, cases=0)


def test_the_example_file():
    s = load_sweep(EXAMPLE)
    assert s.n_cases == 200 and s.controllers == ("pid", "pd-gravity", "computed-torque",
                                                  "lyapunov-pd", "mpc")
    assert s.base["plant"]["kind"] == "model" and s.base["trajectory"]["cycles"] == 1
    assert set(s.axis_keys) == {CONTROLLERS_KEY, "robot.payload", "model.friction_scale",
                                "sensors.encoder_bits"}
    assert load_sweep(EXAMPLE, cases=3).n_cases == 15
    for case in load_sweep(EXAMPLE, cases=3).iter_cases():
        assert 0.0 <= case.values["robot.payload"] <= 3.0
        assert case.values["sensors.encoder_bits"] in (12, 14, 16, 18, 20)


# Each bad sweep: (text added or substituted, the key named, the value named)
BAD = [
    ("caes = 3\n", "unknown key 'caes'", "caes"),
    ('[[axis]]\nkey = "robot.paylod"\nvalues = [1.0]\n', "axis 1", "'paylod'"),
    ('[[axis]]\nkey = "foo.bar"\nvalues = [1.0]\n', "axis 1", "'foo.bar'"),
    ('[[axis]]\nkey = "robot.payload"\ndistribution = "gaussian"\nmean = 1.0\n',
     "axis 1 (robot.payload)", "'gaussian'"),
    ('[[axis]]\nkey = "robot.payload"\ndistribution = "uniform"\nlow = 2.0\nhigh = 1.0\n',
     "axis 1 (robot.payload)", "low = 2.0, high = 1.0"),
    ('[[axis]]\nkey = "robot.payload"\ndistribution = "uniform"\nlow = 0.0\nhigh = 2000.0\n',
     "axis 1 (robot.payload)", "2000.0"),
    ('[[axis]]\nkey = "robot.payload"\nvalues = [-1.0]\n', "axis 1 (robot.payload)", "-1.0"),
    ('[[axis]]\nkey = "sensors.encoder_bits"\nvalues = [12.5]\n',
     "axis 1 (sensors.encoder_bits)", "12.5"),
    ('[[axis]]\nkey = "control.controllers"\nvalues = ["lqr"]\n',
     "axis 1 (control.controllers)", "'lqr'"),
    ('[[axis]]\nkey = "control.options.pid.kpp"\nvalues = [1.0]\n', "axis 1", "'kpp'"),
    ('[[axis]]\nkey = "control.options.lqr.kp"\nvalues = [1.0]\n', "axis 1", "'lqr'"),
    ('[[axis]]\nkey = "robot.payload"\ndistribution = "normal"\nmean = 1.0\nstd = 0.0\n',
     "axis 1 (robot.payload)", "std = 0.0"),
    ('[[axis]]\nkey = "robot.payload"\ndistribution = "normal"\nmean = 1.0\nstd = 0.1\n'
     'low = 5.0\n', "axis 1 (robot.payload)", "low = 5.0"),
    ('[[axis]]\nkey = "robot.payload"\ndistribution = "choice"\nvalues = [1.0, 2.0]\n'
     'weights = [1.0]\n', "axis 1 (robot.payload)", "weights = [1.0]"),
    ('[[axis]]\nkey = "plant.kind"\ndistribution = "uniform"\nlow = 0.0\nhigh = 1.0\n',
     "axis 1 (plant.kind)", "'uniform'"),
    ('[[axis]]\nkey = "robot.payload"\nvalues = [1.0]\nlow = 0.0\n',
     "axis 1 (robot.payload)", "low"),
    ('[[axis]]\nkey = "robot.payload"\nvalues = [1.0]\n[[axis]]\nkey = "robot.payload"\n'
     'values = [2.0]\n', "axis 2 (robot.payload)", "'robot.payload' appears twice"),
    ('[[axis]]\nkey = "robot.payload"\nvalues = []\n', "axis 1 (robot.payload)", "[]"),
    ('[[axis]]\nkey = "seed"\nvalues = [1]\n', "axis 1", "'seed'"),
    ("[summary]\nmetric = \"speed\"\n", "summary.metric", "'speed'"),
]


@pytest.mark.parametrize(("text", "key", "value"), BAD, ids=[b[1] + b[2] for b in BAD])
def test_bad_sweep_files_fail_naming_file_key_and_value(tmp_path, text, key, value):
    p = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_sweep(p)
    msg = str(info.value)
    assert str(p) in msg and key in msg and value in msg, msg


@pytest.mark.parametrize(("old", "new", "key", "value"), [
    ("cases = 3", "cases = -3", "[cases]", "-3"),
    ("cases = 3", "cases = 0", "[cases]", "= 0"),
    ("cases = 3", "cases = 2.5", "[cases]", "2.5"),
    ("seed = 11", "seed = -1", "[seed]", "-1"),
    ('base = "default"', 'base = "nope.toml"', "[base]", "'nope.toml'"),
    ('kind = "model"', 'kind = "fem"', "base_overrides.plant.kind", "'fem'"),
    ("cycles = 1", "cyclez = 1", "base_overrides.trajectory", "'cyclez'"),
])
def test_bad_heads_fail_naming_file_key_and_value(tmp_path, old, new, key, value):
    p = write(tmp_path, "")
    p.write_text(p.read_text().replace(old, new))
    with pytest.raises(ConfigError) as info:
        load_sweep(p)
    msg = str(info.value)
    assert str(p) in msg and key in msg and value in msg, msg


def test_not_a_file_or_not_toml(tmp_path):
    with pytest.raises(ConfigError, match="no such sweep file"):
        load_sweep(tmp_path / "missing.toml")
    p = tmp_path / "broken.toml"
    p.write_text("base = \n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_sweep(p)


def test_base_file_relative_to_the_sweep(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "my.toml").write_text(
        'name = "mine"\n[robot]\npreset = "rl5-1450"\npayload = 0.5\n[plant]\nkind = "model"\n'
        '[trajectory]\ncycles = 1\n[control]\ncontrollers = ["pid"]\n')
    p = tmp_path / "sub" / "s.toml"
    p.write_text('base = "my.toml"\n')
    s = load_sweep(p)
    assert s.base.name == "mine" and s.controllers == ("pid",) and s.n_cases == 1
