"""Generated C: step time of each controller on this machine and its operation count.

The code is generated for ``rl5-1450`` (the default robot) and built with its Makefile
(``gcc -std=c99 -O2 -Wall -Wextra -Werror``). Times come from loops of many calls
inside C (the harness' ``dr_h_bench_*``, called once through ctypes per run of 20,000
calls), the best of 21 runs in the process' CPU time, per call; the numba kernels the
C reproduces are timed the same way for reference. Operation counts, when valgrind is
installed, come from a small driver program run under callgrind at two loop lengths
(the difference removes start-up and set-up): x86-64 instructions executed per call, the C library's
included, and the number of calls of each C library function (sin, cos, atan2, sqrt,
tanh) per call. A user scales these to an MCU: the generated code's own instructions
are mostly double-precision loads, multiplies and adds, plus the target's cost of each
library call.

The MPC (the default one: horizon 20, compute delay 1, offset-free, own LDP solver) is
timed per step over pick cycles closed by its C step on the reduced-model plant
(:func:`deltarobot.codegen.mpc_timing.measure`: the recorded steps replayed in C five
times, each step's fastest wall time; the nominal 0.40 s cycle, on which no constraint
is active, and a 0.30 s one, on which the torque box is): median, 99th percentile and
maximum. Its operation count is callgrind's instructions per step over the replayed
0.30 s cycle (two replay counts, their difference), with the C library calls per
step; the numba step it transcribes is timed on the same replay for reference (mean
per step, a compiled loop); and the sizes of its generated source and object code.

    python benchmarks/bench_codegen.py      (or benchmarks/run.py --only codegen)
"""

from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import deltarobot as dr
from deltarobot.codegen import generate
from deltarobot.codegen.binding import CLibrary, build
from deltarobot.codegen.constants import c_array

LAWS = [("pid", "pid", {}), ("pd-gravity", "pd-gravity", {}),
        ("computed-torque (pd)", "computed-torque", {"outer": "pd"}),
        ("computed-torque (pid)", "computed-torque", {"outer": "pid"}),
        ("lyapunov-pd", "lyapunov-pd", {})]

_D = ctypes.POINTER(ctypes.c_double)

_DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "@NAME@.h"
double dr_h_bench_inverse(long n, const double p[3]);
double dr_h_bench_step(long n, int with_inverse, const double p[3], const double theta[3],
                       const double thetadot[3], const double *q_ref, const double *qd_ref,
                       const double *qdd_ref);
int main(int argc, char **argv)
{
    static const double p[3] = @P@;
    static const double th[3] = @TH@;
    static const double w[3] = @W@;
    static const double q[3 * DR_REF_ROWS] = @Q@;
    static const double qd[3 * DR_REF_ROWS] = @QD@;
    static const double qdd[3 * DR_REF_ROWS] = @QDD@;
    const long n = atol(argv[1]);
    const int what = argc > 2 ? atoi(argv[2]) : 0;
    double acc;
    if (what == 2) {
        acc = dr_h_bench_inverse(n, p);
    } else {
        acc = dr_h_bench_step(n, what, p, th, w, q, qd, qdd);
    }
    printf("%g\n", acc);
    return 0;
}
"""


def _state(robot: dr.DeltaRobot, rows: int):
    """A representative pose: the pick cycle's state at its fastest sample."""
    from deltarobot.trajectory.pick_place import pick_and_place

    traj = pick_and_place(robot, cycle_time=0.4)
    t = np.arange(400) * 1e-3
    q, qd, qdd = (np.asarray(a) for a in traj.sample(t)[:3])
    k = int(np.argmax(np.abs(qd).sum(axis=1)))
    theta = q[k] - 1e-4  # a small tracking error
    thetadot = qd[k] * 0.99
    win = [np.ascontiguousarray(a[k:k + rows]) for a in (q, qd, qdd)]
    p = dr.kinematics.forward(robot, q[k])
    return p, theta, thetadot, win


def _time(fn, n: int, repeat: int = 21) -> float:
    """Best over `repeat` runs of fn(n), per call, s, in CPU time of this process (the
    machine is shared: CPU time leaves out the slices other processes run in; one
    warm-up run)."""
    fn(n)
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        fn(n)
        best = min(best, (time.process_time() - t0) / n)
    return best


def _callgrind(exe: Path, n: int, what: int, out: Path,
               argv: list[str] | None = None) -> tuple[int, dict[str, int]]:
    """(instructions executed, {C library function: calls from the dr_* code}); the
    program's arguments `argv` (default: n, what)."""
    args = argv if argv is not None else [str(n), str(what)]
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", str(exe),
                    *args], check=True, capture_output=True)
    text = out.read_text()
    m = re.search(r"^(?:summary|totals):\s+(\d+)", text, re.M)
    names: dict[str, str] = {}

    def resolve(ref: str) -> str:
        mm = re.match(r"\((\d+)\)\s*(.*)", ref.strip())
        if not mm:
            return ref.strip()
        if mm.group(2):
            names[mm.group(1)] = mm.group(2)
        return names.get(mm.group(1), "?")

    calls: dict[str, int] = {}
    fn = cfn = ""
    for line in text.splitlines():
        if line.startswith("fn="):
            fn = resolve(line[3:])
        elif line.startswith("cfn="):
            cfn = resolve(line[4:])
        elif line.startswith("calls=") and fn.startswith("dr_") and not cfn.startswith("dr_"):
            name = re.sub(r"^__|_(?:fma|avx2|sse2|evex)\w*$", "", cfn)
            calls[name] = calls.get(name, 0) + int(line[6:].split()[0])
    return (int(m.group(1)) if m else -1), calls


def _counts(folder: Path, name: str, state, what: int) -> tuple[float, str]:
    """(instructions per call, "calls per call" of the C library), from callgrind at two
    loop lengths (their difference removes start-up and set-up)."""
    p, theta, thetadot, win = state
    src = (_DRIVER.replace("@NAME@", name).replace("@P@", c_array(p))
           .replace("@TH@", c_array(theta)).replace("@W@", c_array(thetadot))
           .replace("@Q@", c_array(win[0].ravel())).replace("@QD@", c_array(win[1].ravel()))
           .replace("@QDD@", c_array(win[2].ravel())))
    (folder / "driver.c").write_text(src)
    exe = folder / "driver"
    subprocess.run(["gcc", "-std=c99", "-O2", "-o", str(exe), str(folder / "driver.c"),
                    str(folder / f"{name}.c"), str(folder / f"{name}_harness.c"), "-lm"],
                   check=True)
    n1, n2 = 1000, 3000
    ir1, c1 = _callgrind(exe, n1, what, folder / "cg.1")
    ir2, c2 = _callgrind(exe, n2, what, folder / "cg.2")
    per = {k: (c2.get(k, 0) - c1.get(k, 0)) / (n2 - n1) for k in sorted(set(c1) | set(c2))}
    libm = ", ".join(f"{v:g} {k}" for k, v in per.items() if v > 0) or "none"
    return (ir2 - ir1) / (n2 - n1), libm


def _numba_reference(robot: dr.DeltaRobot, state, n: int) -> tuple[float, float]:
    """(computed-torque (pid) step, IK + step) of the numba kernels the C reproduces,
    s per call, timed the same way (a compiled loop of n calls, CPU time)."""
    from numba import njit

    from deltarobot.control.laws import law_kernel
    from deltarobot.kinematics import ik_kernel

    ctrl = dr.control.make("computed-torque", robot)
    kind, cp, cs = ctrl.kernel_args
    p, theta, thetadot, win = state

    @njit(cache=False)
    def loop(n, with_ik, kind, cp, cs, prm, p, theta, thetadot, q, qd, qdd, out):
        acc = 0.0
        for _ in range(n):
            if with_ik:
                acc += ik_kernel(prm, p, q[0])
            law_kernel(kind, prm, cp, cs, theta, thetadot, q, qd, qdd, out)
            acc += out[0]
        return acc

    args = (kind, cp, cs, robot.packed, np.ascontiguousarray(p), np.ascontiguousarray(theta),
            np.ascontiguousarray(thetadot), win[0].copy(), win[1], win[2], np.empty(3))
    step = _time(lambda k: loop(k, False, *args), n)
    both = _time(lambda k: loop(k, True, *args), n)
    return step, both


_MPC_DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "@NAME@.h"
void dr_h_mpc_replay(long n, const double theta0[3], const double *theta,
                     const double *thetadot, const double *q, const double *qd,
                     const double *qdd, double *tau, int *status, int *active, int *iters,
                     double *seconds);
static double *take(FILE *f, long n)
{
    double *a = malloc(sizeof(double) * (size_t)n);
    if (!a || fread(a, sizeof(double), (size_t)n, f) != (size_t)n) {
        exit(2);
    }
    return a;
}
int main(int argc, char **argv)
{
    FILE *f = fopen(argv[1], "rb");
    const int reps = atoi(argv[2]);
    double hdr;
    long n, w, r;
    double *t0, *th, *td, *q, *qd, *qdd, *tau, acc = 0.0;
    int *st, *ac, *it;
    if (!f || fread(&hdr, sizeof(double), 1, f) != 1) {
        return 2;
    }
    n = (long)hdr;
    w = 3L * DR_REF_ROWS * n;
    t0 = take(f, 3);
    th = take(f, 3 * n);
    td = take(f, 3 * n);
    q = take(f, w);
    qd = take(f, w);
    qdd = take(f, w);
    tau = malloc(sizeof(double) * 3 * (size_t)n);
    st = malloc(sizeof(int) * (size_t)n);
    ac = malloc(sizeof(int) * (size_t)n);
    it = malloc(sizeof(int) * (size_t)n);
    for (r = 0; r < reps; ++r) {
        dr_h_mpc_replay(n, t0, th, td, q, qd, qdd, tau, st, ac, it, NULL);
        acc += tau[3 * n - 1];
    }
    printf("%g\n", acc);
    return 0;
}
"""


def _mpc_rows(robot: dr.DeltaRobot, tmp: str, grind: bool, quick: bool) -> list[dict]:
    """The generated MPC: step times over pick cycles, operation count, sizes."""
    from numba import njit

    from deltarobot.codegen.mpc_timing import measure, record
    from deltarobot.control.mpc.step import mpc_step

    folder = Path(tmp) / "mpc"
    code = generate(robot, "mpc", folder)
    build(code)
    lib = CLibrary(code)
    rows: list[dict] = []
    for r in measure(lib, (0.4, 0.3), repeat=3 if quick else 5):
        label = f"C MPC step, pick cycle {r['cycle_time']:g} s"
        note = (f"{r['steps']} steps, {r['qp_steps']} with a QP; at most "
                f"{r['max_solves']} LDP solves, {r['max_iterations']} working-set changes "
                "in a step")
        rows.append({"name": f"{label}: median", "value": r["median_s"] * 1e6, "unit": "us",
                     "note": note})
        rows.append({"name": f"{label}: 99th percentile", "value": r["p99_s"] * 1e6,
                     "unit": "us"})
        rows.append({"name": f"{label}: max", "value": r["max_s"] * 1e6, "unit": "us"})
    rec = record(lib, 0.3)
    args = [np.ascontiguousarray(rec[k]) for k in ("theta0", "theta", "thetadot", "q", "qd",
                                                   "qdd")]
    n = len(args[1])
    # the C replay and the numba step on the same inputs, mean per step (whole loop)
    c_mean = _time(lambda k: [lib.mpc_replay(*args, timed=False) for _ in range(k)],
                   3 if quick else 10, repeat=5) / n
    py = dr.control.make("mpc", robot)

    @njit(cache=False)
    def replay(prm, index, reals, ints, sense, th, td, q, qd, qdd, out):
        for k in range(th.shape[0]):
            mpc_step(prm, index, reals, ints, sense, th[k], td[k], q[k], qd[k], qdd[k], out)

    def numba_replay(k: int) -> None:
        for _ in range(k):
            py.reset(args[0])
            replay(robot.packed, *py.kernel_args[:3], py.kernel_args[3], *args[1:],
                   np.empty(3))

    nb_mean = _time(numba_replay, 3 if quick else 10, repeat=5) / n
    rows.append({"name": "C MPC step, pick cycle 0.3 s: mean (whole replay)",
                 "value": c_mean * 1e6, "unit": "us"})
    rows.append({"name": "numba MPC step, same replay: mean (reference)",
                 "value": nb_mean * 1e6, "unit": "us"})
    if grind:
        data = folder / "replay.bin"
        with open(data, "wb") as f:
            np.array([float(n)]).tofile(f)
            for a in args:
                np.asarray(a, dtype=np.float64).tofile(f)
        (folder / "driver.c").write_text(_MPC_DRIVER.replace("@NAME@", code.name))
        exe = folder / "driver"
        subprocess.run(["gcc", "-std=c99", "-O2", "-o", str(exe), str(folder / "driver.c"),
                        str(code.source), str(code.harness), "-lm"], check=True)
        ir1, c1 = _callgrind_args(exe, [str(data), "1"], folder / "cg.m1")
        ir2, c2 = _callgrind_args(exe, [str(data), "3"], folder / "cg.m3")
        per = {k: (c2.get(k, 0) - c1.get(k, 0)) / (2 * n) for k in sorted(set(c1) | set(c2))}
        libm = ", ".join(f"{v:.3g} {k}" for k, v in per.items() if v > 0) or "none"
        rows.append({"name": "C MPC step: instructions per step (callgrind, 0.3 s cycle)",
                     "value": (ir2 - ir1) / (2 * n), "unit": "instr",
                     "note": f"C library calls per step: {libm}"})
    obj = folder / f"{code.name}.o"
    rows.append({"name": "C MPC: generated .c + .h", "value": (code.source.stat().st_size
                 + code.header.stat().st_size) / 1024, "unit": "kB",
                 "note": f"{code.spec.sizes['doubles']} doubles, "
                         f"{code.spec.sizes['indices']} indices of constants"})
    if shutil.which("size") and obj.exists():
        out = subprocess.run(["size", str(obj)], capture_output=True, text=True,
                             check=True).stdout.split("\n")[1].split()
        rows.append({"name": "C MPC: object code text + data (gcc -O2, x86-64)",
                     "value": (int(out[0]) + int(out[1])) / 1024, "unit": "kB",
                     "note": f"bss {int(out[2])} B"})
    return rows


def _callgrind_args(exe: Path, argv: list[str], out: Path) -> tuple[int, dict[str, int]]:
    """_callgrind with the program's own arguments."""
    return _callgrind(exe, 0, 0, out, argv)


def run(quick: bool = False) -> list[dict]:
    if shutil.which("gcc") is None or shutil.which("make") is None:
        return [{"name": "generated C (gcc or make missing: not measured)", "value": float(
            "nan"), "unit": "-"}]
    robot = dr.load_robot("rl5-1450")
    n = 5_000 if quick else 20_000
    grind = shutil.which("valgrind") is not None
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, name, opts in LAWS:
            folder = Path(tmp) / name.replace(" ", "") / str(len(rows))
            code = generate(robot, name, folder, **opts)
            build(code)
            lib = CLibrary(code)
            state = _state(robot, code.rows)
            p, theta, thetadot, win = state
            args = [np.ascontiguousarray(a, dtype=np.float64) for a in (p, theta, thetadot,
                                                                        *win)]
            ptrs = [a.ctypes.data_as(_D) for a in args]
            step = _time(lambda k: lib.lib.dr_h_bench_step(k, 0, *ptrs), n)  # noqa: B023
            row = {"name": f"C step, {label}", "value": step * 1e9, "unit": "ns"}
            rows.append(row)
            if grind:
                ins, libm = _counts(folder, code.name, state, 0)
                rows.append({"name": f"C step, {label}: instructions (callgrind)",
                             "value": ins, "unit": "instr", "note": f"C library calls: {libm}"})
            if name == "computed-torque" and opts["outer"] == "pid":
                both = _time(lambda k: lib.lib.dr_h_bench_step(k, 1, *ptrs), n)  # noqa: B023
                rows.append({"name": "C inverse + computed-torque (pid) step",
                             "value": both * 1e6, "unit": "us", "budget": "<= 0.5"})
                nb_step, nb_both = _numba_reference(robot, state, n)
                rows.append({"name": "numba computed-torque (pid) step (reference)",
                             "value": nb_step * 1e9, "unit": "ns"})
                rows.append({"name": "numba inverse + computed-torque (pid) (reference)",
                             "value": nb_both * 1e6, "unit": "us"})
                ik = _time(lambda k: lib.lib.dr_h_bench_inverse(k, ptrs[0]), n)  # noqa: B023
                rows.append({"name": "C dr_inverse", "value": ik * 1e9, "unit": "ns"})
                est = _time(lambda k, th=ptrs[1]: lib.lib.dr_h_bench_estimator(  # noqa: B023
                    k, th, 1e-6), n)
                rows.append({"name": "C encoder quantize + speed estimator", "value":
                             est * 1e9, "unit": "ns"})
                if grind:
                    ins, libm = _counts(folder, code.name, state, 1)
                    rows.append({"name": "C inverse + computed-torque (pid): instructions",
                                 "value": ins, "unit": "instr",
                                 "note": f"C library calls: {libm}"})
        rows += _mpc_rows(robot, tmp, grind, quick)
    return rows


if __name__ == "__main__":
    for r in run(quick=False):
        print(f"{r['name']:<55} {r['value']:>10.4g} {r['unit']:<6} {r.get('budget') or ''}"
              f"  {r.get('note', '')}")
