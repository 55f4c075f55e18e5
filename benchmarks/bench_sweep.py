"""Sweeps: the robustness example as a 200-case sweep of the default scenario on the
reduced-model plant, 1 s simulated per case (two 0.40 s pick cycles and the 0.2 s hold;
40 Monte-Carlo samples x 5 controllers), on 1 local process, on 2, and on a Dask
LocalCluster of 2 workers (issue 7's closing note); and the same with tasks of 5 cases
(``batch=5``: one Monte-Carlo sample's five controllers per task).

Figures: wall time of each run from the call to the last stored row (worker start-up,
numba cache loading and the store included), the speed-up of 2 processes over 1, the
Dask run's overhead over the 2 local processes, and the steady throughput (cases per
second between the first and the last stored row, start-up excluded). Best of 2 runs
each (a full run is tens of seconds; the machine is shared). ``--quick``: 4 samples
(20 cases), one run each.

Issue 14's figures:

- the case overhead: per compiled-law controller, the median wall time of a sweep case
  (:func:`~deltarobot.sweeps.execute_case` in this process, the samples in order as a
  worker meets them: scenario, checks, controller, ``simulate``, metrics) over the
  median time of the case's own ``dr.simulate`` call (the same robot, controller,
  reference and settings, built beforehand), on the example as it is (0.6 s per case);
  budget <= 2. Wall and CPU (``time.process_time``) ratios, one figure each, the CPU one
  being the less sensitive to a shared machine (``--overhead``);
- the summary of a synthetic 10,000-row store (``summarize`` and ``write_summary``: the
  PNGs, summary.html and cases.csv; ``--summary N``), or of a store of one's own
  (``--summary-of DIR``: the same file timed before and after a change);
- ``python benchmarks/bench_sweep.py --scale [--cases N] [--dask]``: the 10,000-case
  sweep (``--cases 2000``) on 2 local processes (and on a Dask LocalCluster), its wall
  time and the peak RSS of the parent and of the largest worker.

Run as a script, it prints the figures of the modes asked for and writes them to
``--out`` (default ``benchmarks/results/bench_sweep.json``).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import resource
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

from deltarobot.sweeps import load_sweep, read_cases, run_sweep

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "sweep_robustness.toml"
_LOAD: list[float] = []  # 1-minute load average before each series (the machine is shared)


def _spec(samples: int):
    doc = tomllib.loads(EXAMPLE.read_text())
    doc["base_overrides"]["trajectory"]["cycles"] = 2  # 2 x 0.40 s + 0.2 s hold = 1 s
    doc["cases"] = samples
    return load_sweep(doc, base_dir=EXAMPLE.parent)


def _once(spec, **kw) -> tuple[float, float, list[dict]]:
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        run = run_sweep(spec, d, **kw)
        wall = time.perf_counter() - t0
        rows = read_cases(d)
    assert run.ran == spec.n_cases and run.failed == 0, (run.failed, run.ran)
    stamps = sorted(_dt.datetime.fromisoformat(r["finished_at"]).timestamp() for r in rows)
    steady = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    return wall, steady, rows


def _best(spec, repeat: int, **kw) -> tuple[float, float, list[dict]]:
    _LOAD.append(os.getloadavg()[0])
    runs = [_once(spec, **kw) for _ in range(repeat)]
    wall = min(r[0] for r in runs)
    steady = max(r[1] for r in runs)
    return wall, steady, runs[0][2]


COMPILED_LAWS = ("pid", "pd-gravity", "computed-torque", "lyapunov-pd")


def case_overhead(samples: int) -> list[dict]:
    """Median case time over its own ``dr.simulate`` time, per compiled-law controller.

    A case's time includes its share of its sample's set-up (the validated scenario,
    robots, reference and feasibility check its sample's cases share: the sweep's own
    accounting, :func:`deltarobot.sweeps.runner.sample_setup`); the figures marked
    "set-up on the first case" charge it all to each sample's first case (pid) instead.
    """
    import deltarobot as dr
    from deltarobot.sweeps import execute_case
    from deltarobot.sweeps.runner import sample_setup

    spec = load_sweep(EXAMPLE, cases=samples)
    all_cases = list(spec.iter_cases())
    for c in all_cases[:2 * spec.n_grid]:  # warm-up: kernels loaded, first calls
        execute_case(spec, c)
    spec = load_sweep(EXAMPLE, cases=samples + 2)  # samples the warm-up did not see
    all_cases = [c for c in spec.iter_cases() if c.sample >= 2]
    keys = ("wall", "cpu", "sim_wall", "sim_cpu", "first_wall", "first_cpu")
    t: dict[str, dict[str, list[float]]] = {k: {c: [] for c in COMPILED_LAWS} for k in keys}
    for sample in sorted({c.sample for c in all_cases}):
        group = [c for c in all_cases if c.sample == sample]
        c0, w0 = time.process_time(), time.perf_counter()
        sample_setup(spec, group)
        setup_cpu, setup_wall = time.process_time() - c0, time.perf_counter() - w0
        for i, c in enumerate(group):
            if c.controller not in COMPILED_LAWS:
                continue
            c0, w0 = time.process_time(), time.perf_counter()
            out = execute_case(spec, c)
            cpu, wall = time.process_time() - c0, time.perf_counter() - w0
            assert out["status"] == "done", out
            k = c.controller
            t["cpu"][k].append(cpu + setup_cpu / len(group))
            t["wall"][k].append(wall + setup_wall / len(group))
            t["first_cpu"][k].append(cpu + (setup_cpu if i == 0 else 0.0))
            t["first_wall"][k].append(wall + (setup_wall if i == 0 else 0.0))
            sc = spec.scenario(c)
            run = sc.prepared
            ctrl = sc.controller(c.controller, run.model_robot)
            s, ctl = sc.settings, sc.settings["control"]
            c0, w0 = time.process_time(), time.perf_counter()
            dr.simulate(run.plant_robot, ctrl, run.trajectory, plant=s["plant"]["kind"],
                        hold=s["trajectory"]["hold"], sensors=run.sensors,
                        compute_delay=ctl["compute_delay"], seed=int(s["seed"]))
            t["sim_cpu"][k].append(time.process_time() - c0)
            t["sim_wall"][k].append(time.perf_counter() - w0)
    rows = []
    load = os.getloadavg()[0]
    med = {k: {c: float(np.median(v)) for c, v in d.items()} for k, d in t.items()}
    for k in COMPILED_LAWS:
        for clock, unit in (("wall", "wall"), ("cpu", "CPU")):
            sim = med[f"sim_{clock}"][k]
            for key, how in ((clock, ""), (f"first_{clock}", ", set-up on the first case")):
                case = med[key][k]
                rows.append({"name": f"sweep case / its dr.simulate, {k} (median, {unit}{how})",
                             "value": case / sim, "unit": "x", "budget": "<= 2" if not how
                             else None, "note": f"case {case * 1e3:.2f} ms, simulate "
                             f"{sim * 1e3:.2f} ms; {len(t[clock][k])} cases, load {load:.1f}"})
    return rows


def synthetic_store(folder: Path, n: int = 10_000, seed: int = 0) -> Path:
    """A store of `n` done cases of the robustness example's shape (5 controllers,
    random axes and metrics, a per-cycle list metric and its last cycle), written
    through :class:`~deltarobot.sweeps.ResultStore`."""
    from deltarobot.metrics import KEYS
    from deltarobot.sweeps import ResultStore
    from deltarobot.sweeps.runner import _meta

    spec = load_sweep(EXAMPLE, cases=n // 5)
    rng = np.random.default_rng(seed)
    db = folder / "results.sqlite"
    with ResultStore(db, spec.axis_keys, _meta(spec), commit_rows=1000,
                     commit_seconds=60.0) as store:
        for case in spec.iter_cases():
            m = {k: float(rng.lognormal(-7, 1)) for k in KEYS}
            cycles = [float(x) for x in rng.lognormal(-7, 0.5, 3)]
            m.update(diverged=bool(rng.random() < 0.01), diverged_at=None,
                     cycle_cart_err_max=cycles, cart_err_max_last=cycles[-1])
            store.write(case.to_dict(), {"status": "done", "metrics": m,
                                         "wall_time": 0.01, "worker": "h:1"})
    return db


def summary_render(n: int) -> list[dict]:
    from deltarobot.sweeps import summarize, write_summary

    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        synthetic_store(Path(d), n)
        t_write = time.perf_counter() - t0
        t0 = time.perf_counter()
        s = summarize(d)
        t_sum = time.perf_counter() - t0
        t0 = time.perf_counter()
        files = write_summary(d)
        t_all = time.perf_counter() - t0
    assert s.stored == n and "summary.html" in files
    return [{"name": f"sweep summary of {n} rows: summarize", "value": t_sum, "unit": "s"},
            {"name": f"sweep summary of {n} rows: write_summary", "value": t_all, "unit": "s",
             "note": "read, statistics, 2 PNGs, summary.html, cases.csv"},
            {"name": f"sweep store: {n} rows written in batches", "value": t_write,
             "unit": "s"}]


def summary_of(db: Path) -> list[dict]:
    """``write_summary`` of an existing store (copied to a temporary folder first), wall
    and CPU: the same file timed before and after a change."""
    import shutil

    from deltarobot.sweeps import write_summary

    with tempfile.TemporaryDirectory() as d:
        src = Path(db) / "results.sqlite" if Path(db).is_dir() else Path(db)
        shutil.copy(src, Path(d) / "results.sqlite")
        c0, t0 = time.process_time(), time.perf_counter()
        write_summary(d)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return [{"name": f"sweep summary of {src}: write_summary", "value": wall, "unit": "s",
             "note": f"wall; CPU {cpu:.2f} s; load {os.getloadavg()[0]:.1f}"}]


def scale(samples: int, dask: bool) -> dict:
    """The robustness example at `samples` Monte-Carlo samples on 2 processes: wall time
    and peak RSS (parent, and the largest worker that has ended)."""
    spec = load_sweep(EXAMPLE, cases=samples)
    out: dict = {"cases": spec.n_cases, "load_before": os.getloadavg()[0]}
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        run = run_sweep(spec, d, jobs=2, dask="local" if dask else None)
        out["wall_s"] = time.perf_counter() - t0
        out["failed"] = run.failed
        rows = read_cases(d)
    out["stored"] = len(rows)
    out["parent_peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out["worker_peak_rss_mb"] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    per: dict[str, list[float]] = {}
    for r in rows:
        per.setdefault(r["controller"], []).append(r["wall_time"] or float("nan"))
    out["case_ms_median"] = {k: float(np.median(v)) * 1e3 for k, v in per.items()}
    out["executor"] = run.executor
    return out


def run(quick: bool = False) -> list[dict]:
    samples = 4 if quick else 40
    repeat = 1 if quick else 2
    spec = _spec(samples)
    n = spec.n_cases
    rows: list[dict] = case_overhead(6 if quick else 40)
    rows += summary_render(1000 if quick else 10_000)
    _once(_spec(1), jobs=1)  # warm-up: compile or load the numba cache (each worker still
    # loads it at its start, which the figures include)
    t1, s1, cases = _best(spec, repeat, jobs=1)
    t2, s2, _ = _best(spec, repeat, jobs=2)
    rows.append({"name": f"sweep {n} cases x 1 s, 1 local process", "value": t1, "unit": "s",
                 "note": "wall, start-up included"})
    rows.append({"name": f"sweep {n} cases x 1 s, 2 local processes", "value": t2,
                 "unit": "s", "note": "wall, start-up included"})
    rows.append({"name": "sweep speed-up, 2 processes over 1", "value": t1 / t2, "unit": "x",
                 "note": "issue 7 expects close to 2 on 2 cores; load average before the "
                         f"runs {_LOAD[0]:.2f}, {_LOAD[1]:.2f}"})
    rows.append({"name": "sweep steady throughput, 1 process", "value": s1, "unit": "cases/s"})
    rows.append({"name": "sweep steady throughput, 2 processes", "value": s2,
                 "unit": "cases/s", "note": f"{s2 / s1:.2f}x the 1-process rate"})
    for name in ("pid", "pd-gravity", "computed-torque", "lyapunov-pd", "mpc"):
        w = [r["wall_time"] for r in cases if r["controller"] == name]
        rows.append({"name": f"sweep case wall time, {name} (median)",
                     "value": float(np.median(w)) * 1e3, "unit": "ms",
                     "note": "in the worker: scenario, checks, controller, simulate, metrics"})
    t5, s5, _ = _best(spec, repeat, jobs=2, batch=5)
    rows.append({"name": f"sweep {n} cases x 1 s, 2 local processes, batch 5", "value": t5,
                 "unit": "s", "note": f"{t1 / t5:.2f}x 1 process; a task = one sample's 5 "
                                      "controllers (one robot, one process)"})
    try:
        import distributed  # noqa: F401
    except ImportError:
        rows.append({"name": "sweep on Dask LocalCluster: skipped", "value": float("nan"),
                     "unit": "", "note": "dask.distributed not installed (the [dask] extra)"})
        return rows
    td, sd, _ = _best(spec, repeat, jobs=2, dask="local")
    rows.append({"name": f"sweep {n} cases x 1 s, Dask LocalCluster 2 workers", "value": td,
                 "unit": "s", "note": "wall: cluster start, workers, cases, shutdown"})
    rows.append({"name": "sweep Dask overhead over 2 local processes", "value": td - t2,
                 "unit": "s", "note": f"{(td / t2 - 1) * 100:.0f} % of the local run; load "
                                      f"average before {_LOAD[-1]:.2f}"})
    rows.append({"name": "sweep steady throughput, Dask 2 workers", "value": sd,
                 "unit": "cases/s", "note": f"{(1 - sd / s2) * 100:.1f} % below 2 processes "
                 "(per-case scheduling)"})
    tdb, _, _ = _best(spec, repeat, jobs=2, dask="local", batch=5)
    rows.append({"name": f"sweep {n} cases x 1 s, Dask LocalCluster 2 workers, batch 5",
                 "value": tdb, "unit": "s", "note": f"overhead over local batch 5: "
                                                   f"{tdb - t5:.2f} s"})
    return rows


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", action="store_true", help="the 10,000-case sweep")
    ap.add_argument("--cases", type=int, default=2000, help="Monte-Carlo samples (x 5)")
    ap.add_argument("--dask", action="store_true", help="on a Dask LocalCluster")
    ap.add_argument("--overhead", action="store_true", help="the case / simulate ratios")
    ap.add_argument("--summary", type=int, default=0, help="time the summary of N rows")
    ap.add_argument("--summary-of", type=Path, default=None,
                    help="time the summary of this store (a results.sqlite or its folder)")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results"
                    / "bench_sweep.json", help="where to write the figures (JSON)")
    a = ap.parse_args()
    figures: list[dict] = []
    if a.scale:
        res = scale(a.cases, a.dask)
        print(json.dumps(res, indent=1))
        figures.append({"name": f"sweep {res['cases']} cases, 2 "
                                f"{'Dask workers' if a.dask else 'local processes'}",
                        "value": res["wall_s"], "unit": "s", "budget": "<= 60", "note": res})
    if a.overhead:
        figures += case_overhead(40)
    if a.summary:
        figures += summary_render(a.summary)
    if a.summary_of is not None:
        figures += summary_of(a.summary_of)
    for r in figures:
        note = r.get("note")
        print(f"{r['name']}: {r['value']:.2f} {r['unit']}"
              + (f" ({note})" if isinstance(note, str) else ""))
    if figures:
        from run import machine

        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps({"machine": machine(),
                                     "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
                                     "figures": figures}, indent=2, default=str))
        print(f"wrote {a.out}")
    sys.exit(0)
