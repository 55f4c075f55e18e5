"""The generated C of the LDP solver (codegen/ldp_c.py) against the numba solver it
transcribes (control/mpc/ldp.py), which tests/test_ldp.py checks against DAQP, OSQP
and the KKT conditions.

The C is compiled with gcc -std=c99 -O2 -Wall -Wextra -Werror and loaded with ctypes.
References: solve_ldp on the same random LDPs (status, iterations, active set,
solution) and on the least-distance problems the MPC stages along a saturating step
response (N = 20), each also checked against the KKT conditions here.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess

import numpy as np
import pytest

import deltarobot as dr
from deltarobot.codegen.buildfiles import CFLAGS
from deltarobot.codegen.ldp_c import ldp_c, write_ldp
from deltarobot.control.mpc import MPC
from deltarobot.control.mpc import layout as F
from deltarobot.control.mpc.kernels import prepare
from deltarobot.control.mpc.ldp import LDP_OPTIMAL, ldp_workspace, solve_ldp
from deltarobot.control.mpc.working_set import R_DONE, R_QP, finish_ldp
from deltarobot.control.qp import DAQP_INF
from deltarobot.errors import DeltaError
from deltarobot.plants.model import ModelPlant

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")

_D = ctypes.POINTER(ctypes.c_double)
_I = ctypes.POINTER(ctypes.c_int)


class _CLdp:
    def __init__(self, tmp_path, n, m):
        h, c = write_ldp(tmp_path, n, m)
        so = tmp_path / "libdr_ldp.so"
        subprocess.run(["gcc", *CFLAGS.split(), "-fPIC", "-shared", str(c), "-o", str(so),
                        "-lm"], check=True, capture_output=True, text=True)
        assert "malloc" not in c.read_text() and "static double " not in h.read_text()
        self.lib = ctypes.CDLL(str(so))
        self.lib.dr_ldp_solve.restype = ctypes.c_int
        self.n, self.m = n, m
        self.work = ctypes.create_string_buffer(8 * (n * n + 5 * n + 2 * m) + 64)

    def solve(self, G, lo, hi, sense, tol=1e-10, limit=2000):
        rows = G.shape[0]
        assert G.shape[1] == self.n and rows <= self.m
        G = np.ascontiguousarray(G)
        s = np.ascontiguousarray(sense, dtype=np.intc).copy()
        z = np.zeros(self.n)
        lam = np.zeros(rows)
        it = ctypes.c_int(0)
        st = self.lib.dr_ldp_solve(
            ctypes.c_int(rows), G.ctypes.data_as(_D), np.ascontiguousarray(lo).ctypes.data_as(_D),
            np.ascontiguousarray(hi).ctypes.data_as(_D), s.ctypes.data_as(_I),
            z.ctypes.data_as(_D), lam.ctypes.data_as(_D), self.work, ctypes.c_double(tol),
            ctypes.c_int(limit), ctypes.byref(it))
        return st, it.value, z, lam, s


def _numba(G, lo, hi, sense, tol=1e-10, limit=2000):
    m, n = G.shape
    fw, iw = ldp_workspace(m, n)
    s = np.ascontiguousarray(sense, dtype=np.intc).copy()
    z = np.zeros(n)
    lam = np.zeros(m)
    st, it = solve_ldp(np.ascontiguousarray(G), lo, hi, s, z, lam, fw, iw, tol, limit)
    return st, it, z, lam, s


def _check_kkt(G, lo, hi, z, lam, tol=1e-9):
    Gz = G @ z
    scale = max(1.0, np.abs(z).max())
    assert np.all(Gz <= hi + tol * scale) and np.all(Gz >= lo - tol * scale)
    assert np.linalg.norm(z + G.T @ lam) <= tol * max(1.0, np.linalg.norm(lam))


def _agree(c, p):
    assert c[0] == p[0]
    if p[0] == LDP_OPTIMAL:  # (an infeasible one diverges: its path is round-off)
        assert c[1] == p[1]  # the same iterations
        assert np.array_equal(c[4], p[4])  # the same active set
        sc = max(1.0, np.abs(p[2]).max())
        assert np.allclose(c[2], p[2], rtol=0, atol=1e-12 * sc)
        assert np.allclose(c[3], p[3], rtol=0, atol=1e-12 * max(1.0, np.abs(p[3]).max()))


def test_random_ldps_match_the_numba_solver(tmp_path):
    n, m = 12, 40
    lib = _CLdp(tmp_path, n, m)
    rng = np.random.default_rng(5)
    outcomes = {1: 0, -1: 0}
    for trial in range(300):
        rows = int(rng.integers(3, m + 1))
        G = rng.standard_normal((rows, n))
        if trial % 3 == 0:  # dependent rows and leading zeros, as in the MPC's rows
            G[-3:] = rng.standard_normal((3, 2)) @ G[:2]
            G[: rows // 2, : int(rng.integers(0, n))] = 0.0
        if trial % 4 == 0:
            lo = rng.standard_normal(rows) - 0.5
            hi = lo + rng.uniform(0.0, 2.0, rows)
        else:
            v = G @ rng.standard_normal(n)
            lo = v - rng.uniform(0.0, 1.0, rows)
            hi = v + rng.uniform(0.0, 1.0, rows)
        lo[rng.random(rows) < 0.2] = -DAQP_INF
        sense = np.where(rng.random(rows) < 0.2, rng.choice([1, 3], rows), 0)
        c = lib.solve(G, lo, hi, sense)
        p = _numba(G, lo, hi, sense)
        _agree(c, p)
        outcomes[p[0]] = outcomes.get(p[0], 0) + 1
        if p[0] == LDP_OPTIMAL:
            _check_kkt(G, lo, hi, c[2], c[3])
    assert outcomes[1] > 100 and outcomes[-1] > 10


def test_the_mpcs_problems_match_the_numba_solver(tmp_path):
    """Every LDP the working-set loop solves along a saturating step (rl5-1450 at a
    150 N m limit, N = 20), solved by the C and by numba from the same warm start."""
    robot = dr.load_robot("rl5-1450").replace(limits={"torque_max": 150.0})
    theta0 = dr.kinematics.inverse(robot, dr.workspace.usable_cylinder(robot).centre)
    N = 20
    ctrl = MPC(robot, horizon=N, delay=0)
    idx, reals, ints, sense = ctrl.kernel_args
    m = int(idx[F.STAGED_G, 1])
    n = int(idx[F.STAGED_G, 2])
    lib = _CLdp(tmp_path, n, m)
    view = ctrl._bufs.view  # noqa: SLF001 - the staged rows, read only
    plant = ModelPlant(robot)
    plant.reset(theta0)
    ctrl.reset(theta0)
    win = [np.tile(theta0 + np.array([0.15, -0.1, 0.05]), (N + 1, 1)), np.zeros((N + 1, 3)),
           np.zeros((N + 1, 3))]
    solved = 0
    out = np.empty(3)
    for _ in range(120):
        th, td = plant.state()
        st = prepare(robot.packed, idx, reals, ints, th, td, *win, sense, out)
        while st == R_QP:
            nb = int(ints[idx[F.BUCKET, 0]])
            G = view(F.STAGED_G)[:nb].copy()
            lo = view(F.STAGED_LO)[:nb].copy()
            hi = view(F.STAGED_HI)[:nb].copy()
            c = lib.solve(G, lo, hi, sense[:nb])
            p = _numba(G, lo, hi, sense[:nb])
            _agree(c, p)
            assert p[0] == LDP_OPTIMAL
            _check_kkt(G, lo, hi, c[2], c[3])
            solved += 1
            sense[:nb] = p[4]
            st = finish_ldp(idx, reals, ints, p[2], p[3], sense, out)
        assert st == R_DONE
        plant.step(out, 1e-3)
    assert solved > 30


def test_bad_sizes():
    with pytest.raises(DeltaError, match="n = 0"):
        ldp_c(0, 4)
