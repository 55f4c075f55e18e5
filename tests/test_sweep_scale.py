"""The 10,000-case robustness sweep (``deltarobot sweep examples/sweep_robustness.toml
--cases 2000``), at a smaller size: every case stored once through the command on 2
local processes with the default tasks (one Monte-Carlo sample's cases each), the
store's rows batched, the memos reused in the workers, and the summary of the store.
The full size is timed by ``benchmarks/bench_sweep.py --scale``.

References: the cases table read back with sqlite3 (ids, statuses), and each of a few
stored cases run again alone in this process (:func:`run_case`, from the file).
"""

from __future__ import annotations

import json
import os
import sqlite3
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from deltarobot.sweeps import run_case, summarize

from .test_sweep_resilience import _env
from .test_sweep_run import TIMING, _metrics, _same
from .test_sweep_spec import EXAMPLE

pytestmark = pytest.mark.slow


def test_robustness_sweep_at_a_smaller_size(tmp_path):
    samples = 8  # 40 cases here; 2000 (10,000 cases) in the benchmark
    doc = tomllib.loads(EXAMPLE.read_text())
    n_ctrl = len(doc["axis"][0]["values"])
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "deltarobot.cli", "sweep", str(EXAMPLE), "--jobs", "2",
         "--cases", str(samples), "--out", str(out), "--json"], env=_env(),
        capture_output=True, text=True, timeout=900, cwd=os.getcwd())
    assert proc.returncode == 0, proc.stderr
    outcome = json.loads(proc.stdout[proc.stdout.index("{"):])
    assert (outcome["total"], outcome["ran"], outcome["failed"]) == (samples * n_ctrl,) * 2 + (0,)
    assert "summary.html" in outcome["files"]
    con = sqlite3.connect(out / "results.sqlite")
    ids = [r[0] for r in con.execute("SELECT case_id FROM cases WHERE status = 'done' "
                                     "ORDER BY case_id")]
    workers = {r[0] for r in con.execute("SELECT worker FROM cases")}
    con.close()
    assert ids == list(range(samples * n_ctrl)) and len(workers) == 2
    s = summarize(out)
    assert sum(c["cases"] for c in s.counts.values()) == samples * n_ctrl
    stored = {int(k): v for k, v in _metrics(s.rows).items()}
    for case_id in (0, n_ctrl + 2, samples * n_ctrl - 1):  # a few, rebuilt from the file
        _, ref = run_case(Path(EXAMPLE), case_id, cases=samples)
        _same(stored[case_id], {k: v for k, v in ref["metrics"].items() if k not in TIMING})
