"""Sweeps that lose nothing: a sweep killed with SIGKILL mid-run resumes to every case
exactly once and to the metrics of an uninterrupted run, a dying worker fails only its
own case, and the Dask path on a real LocalCluster gives the same metrics as local
processes.

References: the cases table read back with sqlite3 (ids, counts, integrity), the rows
stored before the kill, each case run again in this process, and a run on local
processes of the same sweep.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

import deltarobot
from deltarobot.errors import ConfigError
from deltarobot.sweeps import THREAD_ENV, execute_case, load_sweep, read_cases, run_sweep

from .test_sweep_run import BODY, FAILING, TIMING, _metrics, _same
from .test_sweep_spec import write


def _crash_on_case_1(spec, case):
    """A worker that dies (as in a segfault) on case 1; the others report the worker's
    thread settings in their `worker` column."""
    if case.case_id == 1:
        os._exit(3)
    import numba

    out = execute_case(spec, case)
    out["worker"] = json.dumps({**{k: os.environ.get(k) for k in THREAD_ENV},
                                "numba_threads": numba.config.NUMBA_NUM_THREADS})
    return out


def test_a_dying_worker_fails_only_its_case(tmp_path):
    spec = load_sweep(write(tmp_path, FAILING.replace("[-1.0, 3.0e4]", "[3.0e4]").replace(
        "mean = 0.1", "mean = 1.0"), cases=4))
    saved = {k: os.environ.get(k) for k in THREAD_ENV}
    # tasks of two cases: the crash takes case 0 down with case 1; both run again alone
    run = run_sweep(spec, tmp_path / "out", jobs=2, batch=2, work=_crash_on_case_1)
    rows = read_cases(tmp_path / "out")
    assert [r["case_id"] for r in rows] == [0, 1, 2, 3] and run.failed == 1
    assert rows[1]["status"] == "failed" and "WorkerDied" in rows[1]["error"]
    assert all(r["status"] == "done" for r in rows if r["case_id"] != 1)
    # the workers (both pools) ran with one BLAS/OpenMP/numba thread
    for r in rows:
        if r["case_id"] != 1:
            assert json.loads(r["worker"]) == {**THREAD_ENV, "numba_threads": 1}
    assert all(os.environ.get(k) == v for k, v in saved.items())  # restored here


def _env() -> dict[str, str]:
    src = str(Path(deltarobot.__file__).resolve().parents[1])
    env = dict(os.environ)
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _count(db: Path) -> int:
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
        try:
            return int(con.execute("SELECT COUNT(*) FROM cases").fetchone()[0])
        finally:
            con.close()
    except sqlite3.OperationalError:  # not created yet
        return 0


KILL_AT = 8  #: the case at which _kill_sweep_at_case kills the sweep
KILL_DB = "DELTAROBOT_TEST_KILL_DB"  #: env: the results file the killing worker watches


def _wait_for_rows(n: int, seconds: float) -> None:
    """Wait until the results file named by KILL_DB holds `n` committed rows, or
    `seconds` have passed."""
    deadline = time.monotonic() + seconds
    while _count(Path(os.environ[KILL_DB])) < n and time.monotonic() < deadline:
        time.sleep(0.02)


def _kill_sweep_at_case(spec, case):
    """A worker that, given case KILL_AT, waits until two rows are committed and then
    kills the sweep's whole process group (the parent and both workers) with SIGKILL:
    a kill mid-run however fast the machine (the other cases run as usual)."""
    if case.case_id == KILL_AT:  # (the test bounds the wait: its own timeout)
        _wait_for_rows(2, math.inf)
        os.killpg(os.getpgid(0), signal.SIGKILL)
    return execute_case(spec, case)


def _run_killed_sweep(sweep_file: str, out: str) -> None:
    """The sweep of the test below, in a process of its own (tasks of one case)."""
    run_sweep(load_sweep(sweep_file), out, jobs=2, batch=1, work=_kill_sweep_at_case)


def test_killed_sweep_resumes_to_every_case_exactly_once(tmp_path):
    body = """
[[axis]]
key = "control.controllers"
values = ["mpc"]
[[axis]]
key = "robot.payload"
distribution = "uniform"
low = 0.0
high = 2.0
"""
    f = write(tmp_path, body, cases=12)
    out = tmp_path / "out"
    db = out / "results.sqlite"
    env = _env()
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[1]) + os.pathsep + env["PYTHONPATH"]
    env[KILL_DB] = str(db)
    code = ("import sys; from tests.test_sweep_resilience import _run_killed_sweep; "
            "_run_killed_sweep(sys.argv[1], sys.argv[2])")
    proc = subprocess.Popen([sys.executable, "-c", code, str(f), str(out)], env=env,
                            start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        _, stderr = proc.communicate(timeout=900)  # cold compiles on a slow machine
    finally:
        if proc.poll() is None:  # not killed in time: end the sweep, then fail below
            os.killpg(proc.pid, signal.SIGKILL)
            _, stderr = proc.communicate()
    assert proc.returncode == -signal.SIGKILL, stderr  # killed, not finished
    before = {r["case_id"]: r["finished_at"] for r in read_cases(db)}
    assert 2 <= len(before) < 12 and KILL_AT not in before, sorted(before)
    run = run_sweep(load_sweep(f), out, jobs=2, resume=True)
    assert run.skipped == len(before) and run.ran == 12 - len(before)
    con = sqlite3.connect(db)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    ids = [r[0] for r in con.execute("SELECT case_id FROM cases WHERE status = 'done'")]
    assert sorted(ids) == list(range(12))  # every case, exactly once (no duplicates)
    assert con.execute("SELECT COUNT(*) FROM cases").fetchone()[0] == 12
    con.close()
    after = {r["case_id"]: r["finished_at"] for r in read_cases(db)}
    assert all(after[i] == t for i, t in before.items())  # the done ones were not rerun
    # the killed and resumed sweep holds what an uninterrupted one computes
    spec = load_sweep(f)
    resumed = _metrics(read_cases(db))
    for case in spec.iter_cases():
        ref = execute_case(spec, case)
        assert ref["status"] == "done"
        _same(resumed[case.case_id],
              {k: v for k, v in ref["metrics"].items() if k not in TIMING})


def _last_case_waits_for_the_others(spec, case):
    """A worker whose last case waits (up to 60 s) until the rows of the cases before it
    are committed, and reports in its `worker` column how many it saw."""
    if case.case_id == spec.n_cases - 1:
        _wait_for_rows(spec.n_cases - 1, 60.0)
    out = execute_case(spec, case)
    out["worker"] = str(_count(Path(os.environ[KILL_DB])))
    return out


def test_rows_finished_before_a_long_case_are_committed_while_it_runs(tmp_path,
                                                                      monkeypatch):
    # reference: the rows a second sqlite3 connection sees while the sweep still runs
    spec = load_sweep(write(tmp_path, FAILING.replace("[-1.0, 3.0e4]", "[3.0e4]").replace(
        "mean = 0.1", "mean = 1.0"), cases=4))
    monkeypatch.setenv(KILL_DB, str(tmp_path / "out" / "results.sqlite"))
    run_sweep(spec, tmp_path / "out", jobs=1, batch=1, work=_last_case_waits_for_the_others)
    rows = read_cases(tmp_path / "out")
    assert [r["status"] for r in rows] == ["done"] * 4
    assert rows[-1]["worker"] == "3"  # all three were on disk before the last one ended


def test_dask_local_cluster_equals_in_process_runs(tmp_path):
    pytest.importorskip("distributed", reason="dask.distributed (the [dask] extra) missing")
    spec = load_sweep(write(tmp_path, BODY, cases=2))
    run = run_sweep(spec, tmp_path / "dask", jobs=2, dask="local")
    assert run.executor.startswith("dask (tcp://127.0.0.1:") and run.workers == 2
    rows = read_cases(tmp_path / "dask")
    assert all(r["status"] == "done" for r in rows) and len(rows) == 6
    assert len({r["worker"] for r in rows}) == 2
    # reference: each case run here, in this process
    got = _metrics(rows)
    for case in spec.iter_cases():
        want = execute_case(spec, case)["metrics"]
        _same({k: v for k, v in want.items() if k not in TIMING}, got[case.case_id])


@pytest.mark.slow
def test_dask_scheduler_address(tmp_path, monkeypatch):
    """--dask ADDRESS: connect to a scheduler that is already running (here a
    LocalCluster this test starts on the loopback interface)."""
    distributed = pytest.importorskip("distributed",
                                      reason="dask.distributed (the [dask] extra) missing")
    spec = load_sweep(write(tmp_path, FAILING.replace("[-1.0, 3.0e4]", "[3.0e4]").replace(
        "mean = 0.1", "mean = 1.0"), cases=3))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        run = run_sweep(spec, tmp_path / "out", dask=cluster.scheduler_address, batch=2)
        assert run.executor == f"dask ({cluster.scheduler_address})" and run.workers == 1
    rows = read_cases(tmp_path / "out")
    assert [r["status"] for r in rows] == ["done"] * 3
    for case in spec.iter_cases():  # reference: each case run here
        want = execute_case(spec, case)["metrics"]
        _same({k: v for k, v in want.items() if k not in TIMING}, _metrics(rows)[case.case_id])
    monkeypatch.setattr("deltarobot.sweeps.runner.CONNECT_TIMEOUT", 2.0)
    with pytest.raises(ConfigError, match="cannot connect to the Dask scheduler"):
        run_sweep(spec, tmp_path / "out2", dask="tcp://127.0.0.1:9")
