"""The project's LDP solver (control/mpc/ldp.py) against DAQP on the MPC's own QPs.

The QPs are those the MPC (N = 20, feedback-linearized, DAQP) stages during the
closed-loop runs of bench_mpc.py (rl5-1450 carrying 1 kg with 1.25x the friction, the
controller's model 0.9 kg): the 0.32 s pick cycle within the robot's 881 N m and the
0.40 s cycle with the limit cut to 0.8 x its peak torque. Every solve of every step is
recorded (its staged rows, bounds and warm-start working set) and then solved again
by each solver from the same warm start:

* ``ldp (compiled loop)``: solve_ldp called from a numba loop over the recorded
  problems (no Python per call), per solve, best of 5 passes in the process' CPU
  time;
* ``ldp (from Python)``: through :class:`LdpSolver` (numba dispatch per call);
* ``ldp in C (loop)``: the generated C solver (codegen/ldp_c.py, gcc -O2) in a C loop
  over the recorded problems, one ctypes call per pass, best of 5 passes, per solve;
* ``DAQP (internal)``: DAQP's own ``solve_time`` (C, its setup and Python call
  excluded); ``DAQP (from Python)``: the whole ``DaqpLDP.solve`` as the MPC calls it.

Median and p99 over the solves; the agreement is the largest difference of z.

    python benchmarks/bench_ldp.py      (or benchmarks/run.py --only ldp)
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_mpc import TS, _record, _reference, robots
from numba import njit

import deltarobot as dr
from deltarobot.codegen.buildfiles import CFLAGS
from deltarobot.codegen.ldp_c import write_ldp
from deltarobot.control.mpc import MPC
from deltarobot.control.mpc.ldp import LdpSolver, ldp_workspace, solve_ldp
from deltarobot.control.qp import DaqpLDP

REPEAT = 5
N = 20


def _recorded(robot: dr.DeltaRobot, plant_robot: dr.DeltaRobot, n: int, cycle: float
              ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """(G, lo, hi, sense) of every DAQP solve of a closed-loop run."""
    ctrl = MPC(robot, TS, horizon=N, solver="daqp")  # records through its DAQP pool
    q, qd, qdd = _reference(robot, n, N, cycle)
    out: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    for solver in ctrl._pool.values():  # noqa: SLF001 - record the solver's inputs
        def rec(matrix_changed: bool = True, sense: np.ndarray | None = None, *,
                _s: DaqpLDP = solver, _orig=solver.solve):  # type: ignore[no-untyped-def]
            assert sense is not None
            out.append((_s.G.copy(), _s.lo.copy(), _s.hi.copy(), sense.copy()))
            return _orig(matrix_changed, sense)
        solver.solve = rec  # type: ignore[method-assign]
    _record(plant_robot, ctrl, q, qd, qdd, n)
    return out


@njit(cache=True)
def _loop(Gs, los, his, senses, sizes, n, z, lam, fw, iw, sense):
    """Solve every recorded problem once; their z into z (count, n)."""
    it = 0
    for p in range(sizes.size):
        b = sizes[p]
        for i in range(b):
            sense[i] = senses[p, i]
        _, k = solve_ldp(Gs[p, :b], los[p, :b], his[p, :b], sense[:b], z[p], lam[:b], fw,
                         iw, 1e-10, 2000)
        it += k
    return it


_C_LOOP = r"""
#include "dr_ldp.h"
int dr_ldp_loop(int count, const int *sizes, int mmax, const double *Gs, const double *los,
                const double *his, const int *senses, int *sense, double *z, double *lam,
                dr_ldp_work_t *w)
{
    int p, i, it, total = 0;
    for (p = 0; p < count; ++p) {
        const int b = sizes[p];
        for (i = 0; i < b; ++i) {
            sense[i] = senses[p * mmax + i];
        }
        dr_ldp_solve(b, Gs + (long)p * mmax * DR_LDP_N, los + (long)p * mmax,
                     his + (long)p * mmax, sense, z + (long)p * DR_LDP_N, lam, w, 1e-10, 2000,
                     &it);
        total += it;
    }
    return total;
}
"""


def _c_loop_time(Gs: np.ndarray, los: np.ndarray, his: np.ndarray, senses: np.ndarray,
                 sizes: np.ndarray) -> tuple[float, np.ndarray] | None:
    """Per-solve time (s) of the generated C over all problems, and its z (count, n)."""
    if shutil.which("gcc") is None:
        return None
    count, mmax, n = Gs.shape
    with tempfile.TemporaryDirectory() as tmp:
        _, c = write_ldp(tmp, n, mmax)
        loop = Path(tmp) / "loop.c"
        loop.write_text(_C_LOOP)
        so = Path(tmp) / "libldp.so"
        subprocess.run(["gcc", *CFLAGS.split(), "-fPIC", "-shared", str(c), str(loop), "-o",
                        str(so), "-lm"], check=True, capture_output=True)
        lib = ctypes.CDLL(str(so))
        D = ctypes.POINTER(ctypes.c_double)
        Ip = ctypes.POINTER(ctypes.c_int)
        sz = np.ascontiguousarray(sizes, dtype=np.intc)
        se = np.ascontiguousarray(senses, dtype=np.intc)
        sense = np.zeros(mmax, dtype=np.intc)
        z = np.zeros((count, n))
        lam = np.zeros(mmax)
        work = ctypes.create_string_buffer(8 * (n * n + 5 * n + 2 * mmax) + 64)
        args = (ctypes.c_int(count), sz.ctypes.data_as(Ip), ctypes.c_int(mmax),
                Gs.ctypes.data_as(D), los.ctypes.data_as(D), his.ctypes.data_as(D),
                se.ctypes.data_as(Ip), sense.ctypes.data_as(Ip), z.ctypes.data_as(D),
                lam.ctypes.data_as(D), work)
        lib.dr_ldp_loop(*args)
        best = np.inf
        for _ in range(REPEAT):
            t0 = time.process_time()
            lib.dr_ldp_loop(*args)
            best = min(best, time.process_time() - t0)
        return best / count, z


def _case(label: str, probs: list) -> list[dict]:
    count = len(probs)
    if not count:
        raise RuntimeError(f"{label}: the run staged no QP to time")
    n = probs[0][0].shape[1]
    mmax = max(p[0].shape[0] for p in probs)
    Gs = np.zeros((count, mmax, n))
    los = np.zeros((count, mmax))
    his = np.zeros((count, mmax))
    senses = np.zeros((count, mmax), dtype=np.intc)
    sizes = np.array([p[0].shape[0] for p in probs], dtype=np.int64)
    for k, (G, lo, hi, s) in enumerate(probs):
        b = G.shape[0]
        Gs[k, :b], los[k, :b], his[k, :b], senses[k, :b] = G, lo, hi, s
    z = np.zeros((count, n))
    lam = np.zeros(mmax)
    fw, iw = ldp_workspace(mmax, n)
    sense = np.zeros(mmax, dtype=np.intc)
    _loop(Gs, los, his, senses, sizes, n, z, lam, fw, iw, sense)  # compile / warm
    best = np.inf
    for _ in range(REPEAT):  # CPU time of the process, as the C loop's
        t0 = time.process_time()
        _loop(Gs, los, his, senses, sizes, n, z, lam, fw, iw, sense)
        best = min(best, time.process_time() - t0)
    per_loop = best / count * 1e6
    in_c = _c_loop_time(Gs, los, his, senses, sizes)

    ours_py = np.full(count, np.inf)
    daqp_py = np.full(count, np.inf)
    daqp_in = np.full(count, np.inf)
    iters_ours = np.zeros(count, dtype=np.int64)
    iters_daqp = np.zeros(count, dtype=np.int64)
    diff = 0.0
    pc = time.perf_counter
    for k, (G, lo, hi, s) in enumerate(probs):
        a = LdpSolver(G, lo, hi)
        d = DaqpLDP(G, lo, hi)
        for _ in range(REPEAT):
            t0 = pc()
            ra = a.solve(sense=s)
            t1 = pc()
            rd = d.solve(sense=s)
            t2 = pc()
            ours_py[k] = min(ours_py[k], t1 - t0)
            daqp_py[k] = min(daqp_py[k], t2 - t1)
            # the same update and solve, DAQP's own clock
            model = d._model  # noqa: SLF001
            model.update(A=G, bupper=hi, blower=lo, sense=s.copy())
            daqp_in[k] = min(daqp_in[k], model.solve()[3]["solve_time"])
        iters_ours[k] = ra.iterations
        iters_daqp[k] = rd.iterations
        diff = max(diff, float(np.abs(ra.x - rd.x).max()), float(np.abs(z[k] - rd.x).max()))
    note = (f"{count} solves, rows {sizes.min()}-{sizes.max()}, n = {n}; working-set "
            f"changes per solve: ldp mean {iters_ours.mean():.1f}, DAQP mean "
            f"{iters_daqp.mean():.1f}")
    name = f"LDP solve, MPC N={N}, {label}"
    rows = [{"name": f"{name}: ldp (compiled loop), mean", "value": per_loop, "unit": "us",
             "note": note}]
    if in_c is not None:
        rows.append({"name": f"{name}: ldp in C (loop), mean", "value": in_c[0] * 1e6,
                     "unit": "us"})
        rows.append({"name": f"{name}: max |z_C - z_numba|", "value":
                     float(np.abs(in_c[1] - z).max()), "unit": "", "budget": "<= 1e-9"})
    for what, arr in (("ldp (from Python)", ours_py), ("DAQP (internal)", daqp_in),
                      ("DAQP (from Python)", daqp_py)):
        us = arr * 1e6
        rows.append({"name": f"{name}: {what}, median", "value": float(np.median(us)),
                     "unit": "us"})
        rows.append({"name": f"{name}: {what}, p99", "value": float(np.percentile(us, 99)),
                     "unit": "us"})
    rows.append({"name": f"{name}: max |z_ldp - z_DAQP|", "value": diff, "unit": "",
                 "budget": "<= 1e-8"})
    return rows


def run(quick: bool = False) -> list[dict]:
    # the whole run even when quick: its QPs come late in the cycle
    model, plant_robot, tight, n = robots(quick=False)
    rows = _case(f"0.32 s cycle, {model.torque_max:.0f} N m limit",
                 _recorded(model, plant_robot, n, 0.32))
    if not quick:
        rows += _case(f"0.40 s cycle, {tight.torque_max:g} N m limit (0.8 x peak)",
                      _recorded(tight, plant_robot, n, 0.40))
    return rows


if __name__ == "__main__":
    for r in run(quick=False):
        print(f"{r['name']:<80} {r['value']:>10.4g} {r['unit']:<3} {r.get('budget') or ''}"
              f"  {r.get('note', '')}")
