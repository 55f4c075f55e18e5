"""The robustness sweep on both plants: every controller's Cartesian error, and how
well the reduced model predicts MuJoCo case by case.

    python benchmarks/bench_robustness.py [--cases 40] [--cycles 3]
        [--controllers pid,mpc] [--jobs 1] [--out FILE]

Runs ``examples/sweep_robustness.toml`` (payload U(0, 3) kg with 0.9 kg assumed,
friction scale U(0.5, 1.5), encoders 12-20 bits) twice with the same seed, so that
case k is the same draw on both: once on the reduced-model plant
(``plant.kind = "model"``) and once on the MuJoCo plant (``"mujoco"``). Prints, per
plant and controller, the median, 95th percentile and maximum of ``cart_err_max``
(mm; and of ``cart_err_max_last`` when the metrics have it), then per controller the
ratio reduced / MuJoCo of each case's ``cart_err_max`` (median and the largest
|ratio - 1|, overall and by encoder resolution), and writes everything as JSON (default
``benchmarks/results/robustness.json``). The controllers are by default those of
``examples/sweep_robustness_mujoco.toml`` (every built-in one).

``--plants model,mujoco,mujoco-fine`` adds MuJoCo at half its physics step and the
ratio MuJoCo / MuJoCo-fine of each case: how far the metric of a case is determined
at all. With coarse encoders (12-14 bits) the most precise controllers' errors are
set by the quantization, and a change far below any physical difference (MuJoCo's
step halved) moves a case's cart_err_max by as much as the plants differ.

Not part of the default ``benchmarks/run.py`` suite: the MuJoCo sweep of 40 samples x
9 controllers x 3 cycles takes several minutes. ``run.py --only robustness`` runs it
through :func:`run` (``--quick``: 4 samples, 1 cycle).
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import tomllib  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from deltarobot.sweeps import load_sweep, read_cases, run_sweep  # noqa: E402

HERE = Path(__file__).resolve().parent
EXAMPLE = HERE.parents[0] / "examples" / "sweep_robustness.toml"
#: The controllers by default: the MuJoCo variant's (every built-in one)
EXAMPLE_MUJOCO = HERE.parents[0] / "examples" / "sweep_robustness_mujoco.toml"
PLANTS = ("model", "mujoco")
#: MuJoCo at half its physics step: how far MuJoCo agrees with itself case by case,
#: the resolution against which the reduced model's agreement with it is judged
FINE = "mujoco-fine"
METRICS = ("cart_err_max", "cart_err_max_last")


def spec(plant: str, cases: int, cycles: int, controllers: list[str] | None = None):
    """The robustness sweep on `plant` ("model" or "mujoco") with `cases` samples and
    `cycles` pick cycles (the example's seed and distributions)."""
    doc = tomllib.loads(EXAMPLE.read_text())
    doc["base_overrides"]["plant"]["kind"] = "mujoco" if plant == FINE else plant
    if plant == FINE:
        from deltarobot.scenario import load_scenario

        dt = doc["base_overrides"]["plant"].get("dt", load_scenario(doc["base"])["plant"]["dt"])
        doc["base_overrides"]["plant"]["dt"] = dt / 2
    doc["base_overrides"]["trajectory"]["cycles"] = cycles
    doc["cases"] = cases
    if not controllers:
        mj = tomllib.loads(EXAMPLE_MUJOCO.read_text())
        controllers = next(ax["values"] for ax in mj["axis"]
                           if ax["key"] == "control.controllers")
    if controllers:
        for ax in doc["axis"]:
            if ax["key"] == "control.controllers":
                ax["values"] = list(controllers)
    return load_sweep(doc, base_dir=EXAMPLE.parent)


def sweep(plant: str, cases: int, cycles: int, controllers: list[str] | None,
          jobs: int) -> tuple[list[dict[str, Any]], float]:
    """Run the sweep on `plant`; (its rows in case order, wall time s)."""
    s = spec(plant, cases, cycles, controllers)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        run = run_sweep(s, d, jobs=jobs)
        wall = time.perf_counter() - t0
        rows = read_cases(d)
    if run.failed:
        bad = [(r["case_id"], r["error"]) for r in rows if r["status"] != "done"]
        raise SystemExit(f"{plant}: {run.failed} case(s) failed: {bad[:3]}")
    return rows, wall


def _stats(x: np.ndarray) -> dict[str, float]:
    return {"median": float(np.median(x)), "p95": float(np.percentile(x, 95)),
            "max": float(np.max(x)), "n": int(x.size)}


def tables(rows: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    """Per plant, metric and controller: median / p95 / max in mm; per controller the
    per-case ratio reduced / MuJoCo of cart_err_max."""
    out: dict[str, Any] = {"plants": {}, "ratio": {}}
    for plant, rs in rows.items():
        per: dict[str, Any] = {}
        for key in METRICS:
            by: dict[str, list[float]] = {}
            for r in rs:
                v = r["metrics"].get(key)
                if v is not None and math.isfinite(v):
                    by.setdefault(r["controller"], []).append(1e3 * v)
            if by:
                per[key] = {c: _stats(np.array(v)) for c, v in by.items()}
        out["plants"][plant] = per
    for a_name, b_name, label in (("model", "mujoco", "ratio"), ("mujoco", FINE, "ratio_fine")):
        if a_name in rows and b_name in rows:
            out[label] = _ratios(rows[a_name], rows[b_name])
    return out


def _ratios(rows_a: list[dict[str, Any]], rows_b: list[dict[str, Any]]) -> dict[str, Any]:
    """Per controller, the per-case ratio a / b of cart_err_max."""
    out: dict[str, Any] = {}
    other = {r["case_id"]: r for r in rows_b}
    by_c: dict[str, list[dict[str, Any]]] = {}
    for r in rows_a:
        m = other[r["case_id"]]
        a, b = r["metrics"]["cart_err_max"], m["metrics"]["cart_err_max"]
        by_c.setdefault(r["controller"], []).append(
            {"case_id": r["case_id"], "settings": r["settings"], "a_mm": 1e3 * a,
             "b_mm": 1e3 * b, "ratio": a / b})
    for c, cs in by_c.items():
        q = np.array([x["ratio"] for x in cs])
        worst = max(cs, key=lambda x: abs(x["ratio"] - 1.0))
        out[c] = {"median": float(np.median(q)), "min": float(q.min()),
                  "max": float(q.max()), "max_abs_dev": float(np.max(np.abs(q - 1.0))),
                  "worst_case": worst, "cases": cs}
    return out


def print_tables(t: dict[str, Any]) -> None:
    for plant, per in t["plants"].items():
        for key, by in per.items():
            print(f"\n{plant} plant, {key} (mm)")
            print(f"  {'controller':<18}{'median':>10}{'p95':>10}{'max':>10}")
            for c, s in by.items():
                print(f"  {c:<18}{s['median']:>10.4g}{s['p95']:>10.4g}{s['max']:>10.4g}")
    for label, title in (("ratio", "reduced model / MuJoCo"),
                         ("ratio_fine", "MuJoCo / MuJoCo at half its step")):
        if not t.get(label):
            continue
        print(f"\nper-case cart_err_max ratio {title}, by encoder bits: max |ratio - 1|")
        bits = sorted({x["settings"]["sensors.encoder_bits"]
                       for s in t[label].values() for x in s["cases"]})
        print(f"  {'controller':<22}{'median':>8}{'max|r-1|':>10}"
              + "".join(f"{b:>7}b" for b in bits) + "  worst case")
        for c, s in t[label].items():
            w = s["worst_case"]
            per = [max(abs(x["ratio"] - 1) for x in s["cases"]
                       if x["settings"]["sensors.encoder_bits"] == b) for b in bits]
            print(f"  {c:<22}{s['median']:>8.3f}{s['max_abs_dev']:>10.3f}"
                  + "".join(f"{v:>8.3f}" for v in per)
                  + f"  #{w['case_id']} {w['a_mm']:.4g} / {w['b_mm']:.4g} mm")
        dev = max(s["max_abs_dev"] for s in t[label].values())
        print(f"  every controller: max |ratio - 1| = {dev:.3f}")


def measure(cases: int, cycles: int, controllers: list[str] | None, jobs: int,
            plants: tuple[str, ...] = PLANTS) -> dict[str, Any]:
    rows: dict[str, list[dict[str, Any]]] = {}
    walls: dict[str, float] = {}
    for plant in plants:
        rows[plant], walls[plant] = sweep(plant, cases, cycles, controllers, jobs)
        print(f"[{plant}: {len(rows[plant])} cases in {walls[plant]:.1f} s]", file=sys.stderr)
    t = tables(rows)
    t["settings"] = {"cases": cases, "cycles": cycles, "controllers": controllers,
                     "jobs": jobs, "wall_time_s": walls, "sweep": EXAMPLE.name}
    return t


def run(quick: bool = False) -> list[dict]:
    """Figures for ``benchmarks/run.py``: the largest per-case deviation and each
    controller's worst case on MuJoCo."""
    t = measure(4 if quick else 40, 1 if quick else 3, None, 1)
    devs = [(x["settings"]["sensors.encoder_bits"], abs(x["ratio"] - 1.0))
            for s in t["ratio"].values() for x in s["cases"]]
    fine = [d for b, d in devs if b >= 16]
    rows = [{"name": "robustness: max |cart_err_max ratio reduced/MuJoCo - 1|, >= 16 bits",
             "value": max(fine) if fine else float("nan"), "unit": "", "budget": "<= 0.1"},
            {"name": "robustness: max |cart_err_max ratio reduced/MuJoCo - 1|, all bits",
             "value": max(d for _, d in devs), "unit": "",
             "note": "12-14 bits: set by the quantization; MuJoCo against itself at half "
                     "its step moves those cases as much (--plants ...,mujoco-fine)"}]
    for c, s in t["plants"]["mujoco"]["cart_err_max"].items():
        rows.append({"name": f"robustness on MuJoCo: {c} cart_err_max max",
                     "value": s["max"], "unit": "mm", "note": f"p95 {s['p95']:.3g} mm"})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=40, help="Monte-Carlo samples (40)")
    ap.add_argument("--cycles", type=int, default=3, help="pick cycles per case (3)")
    ap.add_argument("--controllers", default="",
                    help="comma-separated controller names (default: the sweep's)")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (1)")
    ap.add_argument("--plants", default=",".join(PLANTS),
                    help=f"comma-separated: model, mujoco, {FINE} (MuJoCo at half its step; "
                         "default model,mujoco)")
    ap.add_argument("--out", default=str(HERE / "results" / "robustness.json"))
    a = ap.parse_args(argv)
    ctrl = [c for c in a.controllers.split(",") if c] or None
    plants = tuple(p for p in a.plants.split(",") if p)
    if not plants or any(p not in (*PLANTS, FINE) for p in plants):
        ap.error(f"--plants {a.plants!r}; valid: a list of model, mujoco, {FINE} (MuJoCo "
                 "at half its step)")
    t = measure(a.cases, a.cycles, ctrl, a.jobs, plants)
    print_tables(t)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(t, indent=1, default=float))
    print(f"\nwrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
