"""The results store: one row per case, WAL, NaN as NULL, refusals, CSV/Parquet export.

References: the rows written by hand here, read back through sqlite3's own queries,
Python's csv module and pyarrow's Parquet reader.
"""

from __future__ import annotations

import csv
import json
import math
import sqlite3
import sys

import pytest

from deltarobot.errors import ConfigError
from deltarobot.metrics import KEYS
from deltarobot.sweeps import (
    MissingExtraError,
    ResultStore,
    export_csv,
    export_parquet,
    load_sweep,
    read_cases,
)
from deltarobot.sweeps.runner import _open_store

from .test_sweep_spec import PAYLOAD, write

AXES = ("control.controllers", "robot.payload", "trajectory.centre")


def _metrics(x: float) -> dict:
    m = {k: x for k in KEYS}
    m.update(settle_time=math.nan, diverged=False, diverged_at=None)
    return m


def _case(i: int, payload: float, name: str = "pid") -> dict:
    return {"case_id": i, "sample": i // 2, "grid_index": i % 2, "seed": 2**62 + i,
            "values": {"control.controllers": name, "robot.payload": payload,
                       "trajectory.centre": [0.0, 0.0, -0.9]}}


@pytest.fixture()
def store(tmp_path):
    with ResultStore(tmp_path / "results.sqlite", AXES, {"name": "t"}) as s:
        s.write(_case(0, 0.5), {"status": "done", "metrics": _metrics(1e-4), "wall_time": 0.1,
                                "worker": "h:1"})
        s.write(_case(1, 1.5, "mpc"), {"status": "failed", "metrics": None,
                                       "error": "ConfigError: kp = -1", "traceback": "tb"})
        yield s


def test_rows_columns_and_nulls(store):
    con = sqlite3.connect(store.path)
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    cols = [r[1] for r in con.execute("PRAGMA table_info(cases)")]
    assert {"case_id", "status", "settings", "seed", "metrics", "error", "wall_time",
            "finished_at", "robot.payload", "trajectory.centre", *KEYS} <= set(cols)
    row = con.execute('SELECT status, "robot.payload", cart_err_max, settle_time, diverged, '
                      "diverged_at, seed, controller FROM cases WHERE case_id = 0").fetchone()
    assert row == ("done", 0.5, 1e-4, None, 0, None, 2**62, "pid")
    failed = con.execute("SELECT status, error, cart_err_max FROM cases WHERE case_id = 1"
                         ).fetchone()
    assert failed == ("failed", "ConfigError: kp = -1", None)
    # a list-valued axis is JSON in its column; every setting is JSON in `settings`
    centre, settings = con.execute('SELECT "trajectory.centre", settings FROM cases '
                                   "WHERE case_id = 0").fetchone()
    assert json.loads(centre) == [0.0, 0.0, -0.9]
    assert json.loads(settings)["robot.payload"] == 0.5


def test_a_case_is_stored_once(store):
    store.write(_case(1, 1.5, "mpc"), {"status": "done", "metrics": _metrics(2e-4)},
                attempts=2)
    rows = read_cases(store.path)
    assert [r["case_id"] for r in rows] == [0, 1]
    assert rows[1]["status"] == "done" and rows[1]["attempts"] == 2
    assert rows[1]["metrics"]["cart_err_max"] == 2e-4
    assert math.isnan(rows[0]["metrics"]["settle_time"])  # NaN survives as NaN
    assert rows[0]["metrics"]["diverged_at"] is None


def test_export_csv(store, tmp_path):
    path = export_csv(store.path.parent, tmp_path / "out" / "cases.csv")
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    con = sqlite3.connect(store.path)
    n_cols = len(con.execute("SELECT * FROM cases").description)
    assert len(rows) == 2 and len(rows[0]) == n_cols
    assert float(rows[0]["robot.payload"]) == 0.5 and rows[0]["settle_time"] == ""
    assert rows[1]["error"] == "ConfigError: kp = -1" and rows[1]["status"] == "failed"


def test_export_parquet(store, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet", reason="pyarrow (the [dask] extra) missing")
    path = export_parquet(store.path, tmp_path / "cases.parquet")
    t = pq.read_table(path).to_pydict()
    assert t["case_id"] == [0, 1] and t["robot.payload"] == [0.5, 1.5]
    assert t["cart_err_max"] == [1e-4, None] and t["status"] == ["done", "failed"]
    assert t["seed"] == [2**62, 2**62 + 1]


def test_parquet_without_pyarrow_says_what_to_install(store, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    with pytest.raises(MissingExtraError, match=r"pip install 'deltarobot\[dask\]'"):
        export_parquet(store.path, tmp_path / "x.parquet")


def test_no_results_here(tmp_path):
    with pytest.raises(ConfigError, match="no sweep results here"):
        read_cases(tmp_path)


def test_an_existing_sweep_is_never_overwritten(tmp_path):
    spec = load_sweep(write(tmp_path, PAYLOAD, cases=2))
    db = tmp_path / "out" / "results.sqlite"
    s = _open_store(spec, db, resume=False)
    case = spec.case(0)
    s.write(case.to_dict(), {"status": "done", "metrics": _metrics(1.0)})
    s.close()
    with pytest.raises(ConfigError, match="already holds a sweep .* pass --resume"):
        _open_store(spec, db, resume=False)
    # resuming with more cases is the same sweep; another seed is not
    _open_store(spec.with_cases(5), db, resume=True).close()
    other = load_sweep(write(tmp_path, PAYLOAD.replace("high = 2.0", "high = 1.5"), cases=2,
                             name="other.toml"))
    with pytest.raises(ConfigError, match="holds another sweep"):
        _open_store(other, db, resume=True)
    assert [r["case_id"] for r in read_cases(db)] == [0]


def test_list_and_new_metrics_get_their_own_columns(tmp_path):
    db = tmp_path / "results.sqlite"
    per_cycle = {**_metrics(1e-4), "cycle_cart_err_max": [3e-4, 2e-4, 1.5e-4],
                 "cart_err_max_last": 1.5e-4}
    with ResultStore(db, AXES, {"name": "t"}, commit_rows=10, commit_seconds=60.0) as s:
        s.write(_case(1, 1.0), {"status": "done", "metrics": per_cycle})
        s.write(_case(0, 0.5), {"status": "done", "metrics": _metrics(2e-4)})
        s.write(_case(2, 1.5), {"status": "failed", "metrics": None, "error": "E: x"})
        # batched: nothing committed yet
        assert sqlite3.connect(db).execute("SELECT COUNT(*) FROM cases").fetchone()[0] == 0
    con = sqlite3.connect(db)
    types = {r[1]: r[2] for r in con.execute("PRAGMA table_info(cases)")}
    assert types["cycle_cart_err_max"] == "TEXT" and types["cart_err_max_last"] == "REAL"
    rows = con.execute("SELECT case_id, cycle_cart_err_max, cart_err_max_last, cart_err_max "
                       "FROM cases ORDER BY case_id").fetchall()
    assert rows[0] == (0, None, None, 2e-4) and rows[2] == (2, None, None, None)
    assert json.loads(rows[1][1]) == [3e-4, 2e-4, 1.5e-4] and rows[1][2:] == (1.5e-4, 1e-4)
    con.close()
    # reopened (a resumed sweep): the added columns are kept and written
    with ResultStore(db, AXES, {"name": "t"}) as s:
        assert s.extra == ("cycle_cart_err_max", "cart_err_max_last")
        s.write(_case(3, 2.0), {"status": "done", "metrics": per_cycle})
    back = read_cases(db)
    assert [r["case_id"] for r in back] == [0, 1, 2, 3]
    assert back[3]["metrics"]["cycle_cart_err_max"] == [3e-4, 2e-4, 1.5e-4]
    assert json.loads(back[3]["cycle_cart_err_max"]) == [3e-4, 2e-4, 1.5e-4]


def test_batched_commits_reach_the_disk_on_time_and_on_close(tmp_path):
    db = tmp_path / "results.sqlite"
    s = ResultStore(db, AXES, {"name": "t"}, commit_rows=3, commit_seconds=60.0)

    def stored() -> int:
        return sqlite3.connect(db).execute("SELECT COUNT(*) FROM cases").fetchone()[0]

    for i in range(4):
        s.write(_case(i, 0.5), {"status": "done", "metrics": _metrics(1e-4)})
    assert stored() == 3  # the first three, in one transaction
    assert s.status().keys() == {0, 1, 2, 3} and stored() == 4  # status() commits first
    s.write(_case(4, 0.5), {"status": "done", "metrics": _metrics(1e-4)})
    s.close()
    assert stored() == 5
