"""The summary of a sweep read as columns: its statistics, worst cases and failures
against a direct computation, the figures' artists, the page.

Reference: the ``metrics`` and ``settings`` JSON of each row, read with sqlite3 and
decoded here (the summary reads the metric columns instead, written by the store
from the same dicts), reduced with numpy and sorted by the rule the summary states
(diverged first, earliest first; then never settled; then the largest value first).
"""

from __future__ import annotations

import json
import math
import sqlite3

import numpy as np
import pytest

from deltarobot.metrics import KEYS
from deltarobot.sweeps import ResultStore, read_columns, summarize, write_summary
from deltarobot.sweeps import summary as summary_mod
from deltarobot.sweeps.summary import BOX_METRICS, LAST_CYCLE, numeric_axes, plot_sensitivity

CTRL = ("pid", "pd-gravity", "computed-torque", "lyapunov-pd", "mpc")
AXES = ("control.controllers", "robot.payload", "sensors.encoder_bits", "trajectory.centre",
        "control.use_dob")
SAMPLES = 60


def _doc() -> dict:
    return {"name": "t", "base": "default", "seed": 5, "cases": SAMPLES,
            "summary": {"metric": "cart_err_max", "worst": 12},
            "axis": [{"key": "control.controllers", "values": list(CTRL)},
                     {"key": "robot.payload", "distribution": "uniform", "low": 0.0,
                      "high": 3.0},
                     {"key": "sensors.encoder_bits", "distribution": "choice",
                      "values": [12, 16, 20]},
                     {"key": "trajectory.centre", "values": [[0.0, 0.0, -0.9]]},
                     {"key": "control.use_dob", "values": [True, False]}]}


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    """300 cases: failed ones, diverged ones (two at the same time), never settled
    ones, ties, a per-cycle list metric and its last cycle, seeds of 63 bits."""
    rng = np.random.default_rng(7)
    path = tmp_path_factory.mktemp("summary") / "results.sqlite"
    meta = {"name": "t", "document": _doc(), "n_cases": SAMPLES * len(CTRL),
            "n_grid": len(CTRL)}
    with ResultStore(path, AXES, meta, commit_rows=100, commit_seconds=60.0) as store:
        for i in range(SAMPLES * len(CTRL)):
            c = CTRL[i % len(CTRL)]
            values = {"control.controllers": c, "robot.payload": float(rng.uniform(0, 3)),
                      "sensors.encoder_bits": int(rng.choice([12, 16, 20])),
                      "trajectory.centre": [0.0, 0.0, -0.9],
                      "control.use_dob": bool(rng.random() < 0.5)}
            case = {"case_id": i, "sample": i // len(CTRL), "grid_index": i % len(CTRL),
                    "seed": 2**62 + 977 * i, "values": values}
            if rng.random() < 0.04:
                store.write(case, {"status": "failed", "metrics": None,
                                   "error": f"ConfigError: case {i}", "traceback": "tb"},
                            attempts=1 + i % 3)
                continue
            m = {k: float(rng.lognormal(-7, 1)) for k in KEYS}
            if i in (40, 41, 42):
                m["cart_err_max"] = 0.5  # a tie among the largest
            m["settle_time"] = math.nan if rng.random() < 0.1 else float(rng.uniform(0, .1))
            if i in (7, 70) or rng.random() < 0.03:
                m.update(diverged=True, diverged_at=1e-3 if i in (7, 70) else
                         float(rng.uniform(0.01, 0.6)))
            else:
                m.update(diverged=False, diverged_at=None)
            if i % 11 == 3:
                m["cart_err_max"] = math.nan
            cycles = [float(x) for x in rng.lognormal(-7, 0.5, 3)]
            m.update(cycle_cart_err_max=cycles, cart_err_max_last=cycles[-1])
            store.write(case, {"status": "done", "metrics": m, "wall_time": 0.01,
                               "worker": "h:1"})
    return path


def _reference(path):
    con = sqlite3.connect(path)
    rows = con.execute("SELECT case_id, status, controller, metrics, settings, error, "
                       "attempts, seed FROM cases ORDER BY case_id").fetchall()
    con.close()
    return [{"case_id": i, "status": s, "controller": c,
             "metrics": json.loads(m) if m else {}, "settings": json.loads(v), "error": e,
             "attempts": a, "seed": seed} for i, s, c, m, v, e, a, seed in rows]


def _finite(x) -> bool:
    return isinstance(x, float) and math.isfinite(x)


def test_statistics_equal_a_direct_computation(db):
    ref = _reference(db)
    s = summarize(db)
    assert s.controllers == list(CTRL) and s.stored == len(ref) == s.total
    assert s.has(LAST_CYCLE)
    for c in CTRL:
        mine = [r for r in ref if r["controller"] == c]
        done = [r for r in mine if r["status"] == "done"]
        ok = [r for r in done if not r["metrics"]["diverged"]]
        assert s.counts[c] == {
            "cases": len(mine), "done": len(done), "failed": len(mine) - len(done),
            "diverged": len(done) - len(ok),
            "unsettled": sum(not _finite(r["metrics"]["settle_time"]) for r in ok)}
        for key in (*BOX_METRICS, LAST_CYCLE):
            v = np.array([r["metrics"][key] for r in ok if _finite(r["metrics"][key])])
            assert s.stats[c][key] == {"n": v.size, "min": v.min(), "median": np.median(v),
                                       "p95": np.percentile(v, 95), "max": v.max()}, key
    assert sum(k["failed"] for k in s.counts.values()) >= 5  # the draws have failures
    assert sum(k["diverged"] for k in s.counts.values()) >= 5  # ... and divergences


def test_worst_cases_and_failures(db):
    ref = _reference(db)
    s = summarize(db, worst=len(ref))
    done = [r for r in ref if r["status"] == "done"]
    diverged = sorted((r for r in done if r["metrics"]["diverged"]),
                      key=lambda r: r["metrics"]["diverged_at"])  # stable: ties in id order
    rest = [r for r in done if not r["metrics"]["diverged"]]
    nan = [r for r in rest if r["metrics"]["cart_err_max"] is None]
    rest = sorted((r for r in rest if r["metrics"]["cart_err_max"] is not None),
                  key=lambda r: -r["metrics"]["cart_err_max"])
    order = diverged + nan + rest
    assert [w["case_id"] for w in s.worst] == [r["case_id"] for r in order]
    assert [w["case_id"] for w in s.worst[:2]] == [7, 70]  # diverged at the same time
    first = s.worst[0]
    r = order[0]
    assert first["seed"] == r["seed"] > 2**62 and first["diverged_at"] == 1e-3
    assert first["settings"] == {k: v for k, v in r["settings"].items()
                                 if k != "control.controllers"}
    last = s.worst[-1]
    assert last["value"] == order[-1]["metrics"]["cart_err_max"]
    assert last["diverged_at"] is None
    assert s.worst[len(diverged)]["value"] != s.worst[len(diverged)]["value"]  # NaN
    failed = [r for r in ref if r["status"] != "done"]
    assert [(f["case_id"], f["error"], f["attempts"]) for f in s.failures] == [
        (r["case_id"], r["error"], r["attempts"]) for r in failed]
    assert s.failures[0]["settings"]["control.use_dob"] in (True, False)
    assert len(summarize(db).worst) == 12  # the sweep's [summary] worst


def test_columns_and_numeric_axes(db):
    cols = read_columns(db, ["case_id", "cart_err_max", "robot.payload", "no such"],
                        numbers=["cart_err_max"])
    assert list(cols) == ["case_id", "robot.payload", "cart_err_max"]  # the table's order
    ref = _reference(db)
    assert cols["case_id"].tolist() == [r["case_id"] for r in ref]
    want = [r["metrics"].get("cart_err_max") for r in ref]
    got = cols["cart_err_max"]
    assert got.dtype == np.float64
    assert [None if math.isnan(x) else x for x in got.tolist()] == want
    assert cols["robot.payload"].tolist() == [r["settings"]["robot.payload"] for r in ref]
    # numbers: the payload and the encoder bits; not the list, nor the booleans
    # (stored as 0/1: the axis declares them)
    assert numeric_axes(summarize(db)) == ["robot.payload", "sensors.encoder_bits"]


def test_summary_reads_no_row_dicts(db, tmp_path, monkeypatch):
    """The statistics, figures and page come from the columns: the row dicts are
    never built (they stay available, on first use)."""
    def refuse(*a, **k):
        raise AssertionError("read_cases called")

    monkeypatch.setattr(summary_mod, "read_cases", refuse)
    files = write_summary(db, out=tmp_path, csv=False)
    assert set(files) == {"distributions.png", "sensitivity.png", "summary.json",
                          "summary.html"}
    doc = json.loads(files["summary.json"].read_text())
    s = summarize(db)
    assert doc["stats"]["mpc"]["cart_err_max"]["median"] == s.stats["mpc"]["cart_err_max"][
        "median"]
    monkeypatch.undo()
    assert [r["case_id"] for r in s.rows] == [r["case_id"] for r in _reference(db)]


def test_sensitivity_draws_one_artist_per_controller(db):
    s = summarize(db)
    fig = plot_sensitivity(s)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 2
    for ax in axes:
        lines = ax.get_lines()
        diverged = {c for c in CTRL if s.counts[c]["diverged"]}
        assert len(lines) == len(CTRL) + len(diverged)  # points, then crosses
        drawn = sum(np.isfinite(line.get_ydata()).sum() for line in lines
                    if line.get_marker() == "o")
        ok_finite = sum(s.values(c, "cart_err_max").size for c in CTRL)
        assert drawn == ok_finite
