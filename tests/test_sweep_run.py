"""Running sweeps: serial and parallel agree, a case equals compare() on its scenario,
failures are recorded and the rest goes on, resume, the summary and the CLI (the kill,
crash and Dask tests are in test_sweep_resilience.py).

References: a second run with another number of processes, the lead's own
:func:`deltarobot.compare.compare` on the case's scenario, the case rebuilt alone from
the file, and the table read back with sqlite3.
"""

from __future__ import annotations

import json
import re
import sqlite3
import time

import numpy as np
import pytest

from deltarobot.compare import compare
from deltarobot.sweeps import (
    load_sweep,
    read_cases,
    run_case,
    run_sweep,
    summarize,
    write_summary,
)
from deltarobot.sweeps.cli import main

from .test_sweep_spec import write

#: compute times differ between runs; everything else must not
TIMING = ("compute_us_median", "compute_us_p99")

#: Three controllers (a compiled law, the Python loop's MPC), random payload, encoder
#: resolution and a little joint noise, so that the run seed matters too.
BODY = """
[base_overrides.sensors]
noise = 2e-6
[[axis]]
key = "control.controllers"
values = ["pid", "computed-torque", "mpc"]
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

#: A gain the controller rejects and payloads the scenario rejects (a normal draw below
#: 0 kg), both found only when the case runs.
FAILING = """
[[axis]]
key = "control.controllers"
values = ["pid"]
[[axis]]
key = "control.options.pid.kp"
values = [-1.0, 3.0e4]
[[axis]]
key = "robot.payload"
distribution = "normal"
mean = 0.1
std = 0.4
"""


def _metrics(rows):
    return {r["case_id"]: {k: v for k, v in r["metrics"].items() if k not in TIMING}
            for r in rows}


def _same(a, b):
    """Equal metric dicts, NaN equal to NaN."""
    assert a.keys() == b.keys()
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, float) and isinstance(y, float) and np.isnan(x) and np.isnan(y):
            continue
        assert x == y, (k, x, y)


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    return load_sweep(write(tmp_path_factory.mktemp("sweep"), BODY, cases=2))


@pytest.fixture(scope="module")
def serial(spec, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    run = run_sweep(spec, out, jobs=1)
    return run, read_cases(out)


def test_serial_run_stores_every_case(serial, spec):
    run, rows = serial
    assert (run.total, run.ran, run.failed, run.skipped) == (6, 6, 0, 0)
    assert [r["case_id"] for r in rows] == list(range(6))
    assert all(r["status"] == "done" for r in rows)
    for r in rows:
        case = spec.case(r["case_id"])
        assert r["settings"] == case.values and r["seed"] == case.seed
        assert r["controller"] == case.controller and r["attempts"] == 1
        assert r["robot.payload"] == case.values["robot.payload"]
        assert r["cart_err_max"] == r["metrics"]["cart_err_max"] > 0


def test_parallel_equals_serial(serial, spec, tmp_path):
    run = run_sweep(spec, tmp_path, jobs=2)
    assert run.workers == 2 and run.ran == 6
    rows = read_cases(tmp_path)
    assert len({r["worker"] for r in rows}) == 2  # both processes took cases
    a, b = _metrics(serial[1]), _metrics(rows)
    assert a.keys() == b.keys()
    for i in a:
        _same(a[i], b[i])


def test_a_case_equals_compare_on_its_scenario(serial, spec):
    # reference: the lead's compare() of the case's scenario, one controller
    rows = serial[1]
    for i in (0, 2):  # pid (compiled loop) and mpc (Python loop)
        case = spec.case(i)
        comp = compare(spec.scenario(case), controllers=[case.controller])
        want = {k: v for k, v in comp.metrics[case.controller].items() if k not in TIMING}
        _same(want, _metrics(rows)[i])


def test_a_case_reruns_alone_from_the_file(serial, spec):
    rows = serial[1]
    case, result = run_case(spec.source, 4)
    assert case == spec.case(4) and result["status"] == "done"
    _same({k: v for k, v in result["metrics"].items() if k not in TIMING}, _metrics(rows)[4])


def test_resume_of_a_finished_sweep_runs_nothing(serial, spec):
    run, rows = serial
    again = run_sweep(spec, run.out_dir, jobs=1, resume=True)
    assert (again.ran, again.skipped) == (0, 6)
    assert [r["finished_at"] for r in read_cases(run.out_dir)] == [r["finished_at"]
                                                                   for r in rows]


def test_failing_cases_are_recorded_and_the_rest_goes_on(tmp_path, capsys):
    f = write(tmp_path, FAILING, cases=3)
    out = tmp_path / "out"
    assert main(["sweep", str(f), "--jobs", "1", "--out", str(out), "--no-summary"]) == 0
    rows = read_cases(out)
    assert len(rows) == 6
    spec = load_sweep(f)
    n_neg = 0
    for r in rows:
        case = spec.case(r["case_id"])
        kp, payload = case.values["control.options.pid.kp"], case.values["robot.payload"]
        if payload < 0:
            n_neg += 1
            assert r["status"] == "failed" and "robot.payload" in r["error"], r["error"]
            assert "is out of range" in r["error"] and r["metrics"] == {}
        elif kp < 0:
            assert r["status"] == "failed" and "kp = -1.0" in r["error"], r["error"]
        else:
            assert r["status"] == "done" and r["error"] is None
    assert 0 < n_neg < 3  # the draws (seed 11) give both kinds of payload
    assert "cases failed" in capsys.readouterr().err
    # resume runs the failed ones again (and only those); they fail again, attempts 2
    before = {r["case_id"]: r for r in rows}
    run = run_sweep(spec, out, jobs=1, resume=True)
    assert run.ran == sum(r["status"] == "failed" for r in rows) == run.failed
    for r in read_cases(out):
        b = before[r["case_id"]]
        if b["status"] == "failed":
            assert r["attempts"] == 2 and r["error"] == b["error"]
        else:
            assert r["attempts"] == 1 and r["finished_at"] == b["finished_at"]
    # the summary lists the failures and ranks the rest
    s = summarize(out)
    assert len(s.failures) == run.failed and s.counts["pid"]["failed"] == run.failed


def test_summary_files(serial, tmp_path):
    run, rows = serial
    files = write_summary(run.out_dir, out=tmp_path)
    assert set(files) == {"distributions.png", "sensitivity.png", "summary.json",
                          "summary.html", "cases.csv"}
    for name in ("distributions.png", "sensitivity.png"):
        assert files[name].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads(files["summary.json"].read_text())
    # reference: the stored column, straight from SQL
    con = sqlite3.connect(run.db)
    for name in ("pid", "computed-torque", "mpc"):
        vals = [v for (v,) in con.execute("SELECT cart_err_max FROM cases WHERE controller = ?"
                                          " AND diverged = 0", (name,))]
        st = doc["stats"][name]["cart_err_max"]
        assert st["n"] == len(vals) == 2
        assert st["median"] == pytest.approx(float(np.median(vals)), rel=1e-15)
        assert st["max"] == max(vals)
    worst = max(rows, key=lambda r: r["cart_err_max"])
    assert doc["worst"][0]["case_id"] == worst["case_id"]
    assert doc["worst"][0]["settings"]["robot.payload"] == worst["robot.payload"]
    html = files["summary.html"].read_text()
    # self-contained (as the compare report's test): plotly.js inlined in full, and no
    # src/href outside that script loads from the network
    from plotly.offline import get_plotlyjs

    inlined = get_plotlyjs() in html
    assert inlined
    head, body = html.split("<script", 1)[0], html[html.index("</head>"):]
    remote = re.compile(r"^\s*(https?:|//|ftp:)", re.I)
    for chunk in (head, body):
        for m in re.finditer(r"""\b(?:src|href)\s*=\s*["']?([^"'\s>]+)""", chunk):
            assert not remote.match(m.group(1)), m.group(0)[:80]
    found = [t for t in ('id="worst-table"', 'id="box-cart_err_max"', 'id="controller-table"',
                         'id="scatter-robot.payload"', "data:image/png;base64,")
             if t in body]
    assert len(found) == 5, found


def test_cli_errors(tmp_path, capsys, serial):
    bad = write(tmp_path, '[[axis]]\nkey = "robot.payload"\ndistribution = "gaussian"\n')
    assert main(["sweep", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "axis 1 (robot.payload)" in err and "'gaussian'" in err
    good = write(tmp_path, BODY, cases=2, name="good.toml")
    assert main(["sweep", str(good), "--resume"]) == 2
    assert "--resume needs --out" in capsys.readouterr().err
    assert main(["sweep", str(good), "--cases", "-2"]) == 2
    assert "[--cases] = -2" in capsys.readouterr().err
    assert main(["sweep", str(good), "--out", str(serial[0].out_dir)]) == 2
    assert "pass --resume" in capsys.readouterr().err
    assert main(["sweep", str(good), "--case", "99"]) == 2
    assert "case id 99 does not exist" in capsys.readouterr().err


def test_cli_export(serial, tmp_path, capsys):
    out = serial[0].out_dir
    assert main(["sweep-export", str(out), "-o", str(tmp_path / "c.csv")]) == 0
    lines = (tmp_path / "c.csv").read_text().splitlines()
    assert len(lines) == 7 and lines[0].startswith("case_id,sample,grid_index,status")
    pytest.importorskip("pyarrow", reason="pyarrow (the [dask] extra) missing")
    assert main(["sweep-export", str(out), "-o", str(tmp_path / "c.parquet")]) == 0
    assert main(["sweep-export", str(out), "-o", str(tmp_path / "c.xlsx")]) == 2
    assert "valid: a file name ending in .csv or .parquet" in capsys.readouterr().err


def test_sample_setup_prepares_each_sample_once_and_shares_its_time(spec):
    from deltarobot import memo
    from deltarobot.sweeps.runner import execute_case, sample_setup

    cases = [c for c in spec.iter_cases() if c.sample in (0, 1)]
    for m in memo.MEMOS:
        m.clear()
    t0 = time.perf_counter()
    share = sample_setup(spec, cases)
    elapsed = time.perf_counter() - t0
    assert sorted(share) == [0, 1] and all(v > 0 for v in share.values())
    # each sample's time divided among its cases: the shares add up to the time spent
    assert sum(share[c.sample] for c in cases) == pytest.approx(elapsed, rel=0.05)
    misses = memo.PREPARED.misses
    assert misses == 2  # one preparation a sample (reference: the memo's own count)
    for c in cases:
        assert execute_case(spec, c)["status"] == "done"
    assert memo.PREPARED.misses == misses  # the cases found their sample's run prepared
