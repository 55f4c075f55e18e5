"""Run every benchmark, print a table, write JSON (machine, versions, figures).

    python benchmarks/run.py [--only NAME[,NAME]] [--out FILE] [--quick]

The benchmarks in ``SLOW`` (the robustness sweep on both plants, the identification from
MuJoCo logs: minutes) run only when ``--only`` names them.

A benchmark that raises is reported as FAILED in the table (its traceback on stderr) and
the others still run; the exit status is then 1. Each ``benchmarks/bench_*.py`` module
has ``run(quick: bool) -> list[dict]``; a dict is one figure: ``name``, ``value``,
``unit``, and optionally ``budget`` (str, e.g. ">= 10" or "<= 2", in the same unit, from
docs/architecture.md) and ``note``. Timing rules (docs/architecture.md): JIT warm-up
excluded, best of 5, one thread.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import importlib  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402
from pathlib import Path  # noqa: E402

HERE = Path(__file__).resolve().parent
#: Benchmarks that take minutes: run only when --only names them.
SLOW = {"robustness", "identify"}
sys.path.insert(0, str(HERE))


def meets(value: float, budget: str | None) -> bool | None:
    """Whether `value` is within a budget string such as '>= 10' or '<= 2'."""
    if not budget:
        return None
    op, num = budget.split()
    return value >= float(num) if op == ">=" else value <= float(num)


def machine() -> dict:
    import numpy

    info = {
        "python": platform.python_version(), "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
        "numpy": numpy.__version__,
    }
    for mod in ("numba", "scipy", "mujoco", "daqp", "osqp", "ruckig", "deltarobot"):
        try:
            info[mod] = importlib.import_module(mod).__version__
        except Exception:  # noqa: BLE001 - a missing optional package is reported, not fatal
            info[mod] = None
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return info


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="", help="comma-separated bench module names (no bench_)")
    ap.add_argument("--out", default=str(HERE / "results" / "latest.json"))
    ap.add_argument("--quick", action="store_true", help="smaller sizes (smoke run)")
    args = ap.parse_args(argv)
    names = sorted(p.stem[6:] for p in HERE.glob("bench_*.py"))
    if args.only:
        names = [n for n in names if n in args.only.split(",")]
    else:
        names = [n for n in names if n not in SLOW]
    rows: list[dict] = []
    failed: list[str] = []
    for name in names:
        t0 = time.perf_counter()
        try:
            mod = importlib.import_module(f"bench_{name}")
            got = list(mod.run(quick=args.quick))
        except Exception as exc:  # noqa: BLE001 - one broken benchmark must not hide the rest
            failed.append(name)
            got = [{"name": f"bench_{name}: FAILED", "value": float("nan"), "unit": "",
                    "note": f"{type(exc).__name__}: {exc}"}]
            traceback.print_exc()
        for r in got:
            r.setdefault("group", name)
            r["ok"] = False if r["name"].endswith("FAILED") else meets(r["value"],
                                                                       r.get("budget"))
            rows.append(r)
        print(f"[{name}: {time.perf_counter() - t0:.1f} s]", file=sys.stderr)
    w = max([len(r["name"]) for r in rows] + [10])
    print(f"{'figure':<{w}}  {'value':>12}  {'unit':<12} {'budget':<10} ok")
    for r in rows:
        ok = {True: "yes", False: "NO", None: ""}[r["ok"]]
        print(f"{r['name']:<{w}}  {r['value']:>12.4g}  {r['unit']:<12} {r.get('budget') or '':<10} "
              f"{ok}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"machine": machine(), "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
                               "quick": args.quick, "figures": rows}, indent=2))
    print(f"wrote {out}")
    missed = [r["name"] for r in rows if r["ok"] is False and r["name"] not in
              {f"bench_{n}: FAILED" for n in failed}]
    print(f"{sum(r['ok'] is True for r in rows)} figures within budget, {len(missed)} not"
          + (f"; benchmarks that failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
