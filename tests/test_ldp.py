"""The project's own LDP solver (control/mpc/ldp.py).

References used: DAQP (an independent dual active-set implementation) on the same
problems; the KKT conditions of min 1/2 |z|^2, lo <= G z <= hi checked here with
numpy (feasibility, z = -G' lam, complementarity, multiplier signs); OSQP
(ADMM, polished) on the same QPs; infeasible problems built by hand (contradictory
bounds on one direction, three rows with no common point); closed-loop MPC runs in
which the same staged problems are solved by DAQP (``MPC(solver="daqp")``).
"""

from __future__ import annotations

import numpy as np
import osqp
import pytest
import scipy.sparse as sp

import deltarobot as dr
from deltarobot.control.mpc import MPC
from deltarobot.control.mpc.kernels import prepare
from deltarobot.control.mpc.ldp import (
    LDP_BAD_WORKSPACE,
    LDP_INFEASIBLE,
    LDP_OPTIMAL,
    LdpSolver,
    ldp_workspace,
    mpc_workspace,
    solve_ldp,
    solve_staged,
)
from deltarobot.control.mpc.working_set import R_DONE, R_QP
from deltarobot.control.qp import DAQP_INF, DaqpLDP
from deltarobot.errors import DeltaError
from deltarobot.plants.model import ModelPlant

TS = 1e-3


def _random_ldp(rng, m, n, *, equalities=False, dependent=False):
    G = rng.standard_normal((m, n))
    if dependent:  # rows that are combinations of others (degenerate working sets)
        k = max(1, m // 4)
        G[-k:] = rng.standard_normal((k, 2)) @ G[:2]
    if rng.random() < 0.75:  # feasible by construction: a box around G z0
        v = G @ rng.standard_normal(n)
        lo = v - rng.uniform(0.0, 1.5, m)
        hi = v + rng.uniform(0.0, 1.5, m)
    else:  # boxes at random: often no common point
        lo = rng.standard_normal(m) - 0.5
        hi = lo + rng.uniform(0.0, 2.0, m)
    if equalities:
        k = max(1, min(m // 10, n // 2))  # DAQP refuses more equalities than n
        hi[:k] = lo[:k]
    lo[rng.random(m) < 0.2] = -DAQP_INF
    hi[rng.random(m) < 0.1] = DAQP_INF
    return G, lo, hi


def _check_kkt(G, lo, hi, z, lam, tol=1e-9):
    """KKT of min 1/2|z|^2, lo <= Gz <= hi: z + G'lam = 0, feasible, lam > 0 only at
    an upper bound, lam < 0 only at a lower one."""
    Gz = G @ z
    scale = max(1.0, np.abs(z).max())
    assert np.all(Gz <= hi + tol * scale) and np.all(Gz >= lo - tol * scale)
    assert np.linalg.norm(z + G.T @ lam) <= tol * max(1.0, np.linalg.norm(lam))
    up = lam > 0
    dn = lam < 0
    assert np.allclose(Gz[up], hi[up], rtol=0, atol=tol * scale)
    assert np.allclose(Gz[dn], lo[dn], rtol=0, atol=tol * scale)


def _osqp_ldp(G, lo, hi):
    m, n = G.shape
    s = osqp.OSQP()
    s.setup(sp.eye(n, format="csc"), np.zeros(n), sp.csc_matrix(G),
            np.where(lo <= -DAQP_INF, -np.inf, lo), np.where(hi >= DAQP_INF, np.inf, hi),
            eps_abs=1e-12, eps_rel=1e-12, max_iter=200_000, polishing=True, verbose=False)
    return s.solve()


@pytest.mark.parametrize("kind", ["plain", "equalities", "dependent"])
def test_random_ldps_match_daqp_and_satisfy_kkt(kind):
    rng = np.random.default_rng({"plain": 1, "equalities": 2, "dependent": 3}[kind])
    n_opt = n_inf = 0
    for _ in range(150):
        m = int(rng.integers(4, 70))
        n = int(rng.integers(2, 25))
        G, lo, hi = _random_ldp(rng, m, n, equalities=kind == "equalities",
                                dependent=kind == "dependent")
        ours = LdpSolver(G, lo, hi).solve()
        ref = DaqpLDP(G, lo, hi).solve(sense=np.zeros(m, dtype=np.intc))
        assert ours.ok == ref.ok, (ours.status, ref.status)
        if ours.ok:
            n_opt += 1
            _check_kkt(G, lo, hi, ours.x, ours.dual)
            assert np.allclose(ours.x, ref.x, rtol=0, atol=1e-8 * max(1, np.abs(ref.x).max()))
        else:
            n_inf += 1
            assert ours.status == LDP_INFEASIBLE
    assert n_opt > 50 and n_inf > 5  # both outcomes were exercised


def test_matches_osqp():
    rng = np.random.default_rng(7)
    done = 0
    for _ in range(40):
        G, lo, hi = _random_ldp(rng, 30, 12)
        ours = LdpSolver(G, lo, hi).solve()
        if not ours.ok:
            continue
        res = _osqp_ldp(G, lo, hi)
        assert res.info.status_val == 1
        assert np.allclose(ours.x, res.x, rtol=0, atol=1e-7)
        done += 1
    assert done > 10


def test_infeasible_cases_are_detected():
    # one direction bounded below by 1 and above by -1 (two rows)
    G = np.array([[1.0, 2.0, 0.0], [-1.0, -2.0, 0.0], [0.0, 0.0, 1.0]])
    lo = np.array([1.0, 1.0, -1.0])
    hi = np.array([2.0, 2.0, 1.0])
    r = LdpSolver(G, lo, hi).solve()
    assert not r.ok and r.status == LDP_INFEASIBLE
    assert not DaqpLDP(G, lo, hi).solve().ok
    # z1 >= 1, z2 >= 1, z1 + z2 <= 1: no two of them conflict, all three do
    G = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    lo = np.array([1.0, 1.0, -DAQP_INF])
    hi = np.array([DAQP_INF, DAQP_INF, 1.0])
    r = LdpSolver(G, lo, hi).solve()
    assert not r.ok and r.status == LDP_INFEASIBLE
    # ... and feasible once the last bound is 2: z = (1, 1)
    hi[2] = 2.0
    r = LdpSolver(G, lo, hi).solve()
    assert r.ok and np.allclose(r.x, [1.0, 1.0], rtol=0, atol=1e-14)


def test_warm_start_from_the_active_set_helps():
    rng = np.random.default_rng(11)
    G = rng.standard_normal((60, 20))
    v = G @ rng.standard_normal(20)  # narrow boxes around G z0: many active rows
    lo = v - rng.uniform(0.0, 0.3, 60)
    hi = v + rng.uniform(0.0, 0.3, 60)
    s = LdpSolver(G, lo, hi)
    cold = s.solve(sense=np.zeros(60, dtype=np.intc))
    assert cold.ok and cold.n_active >= 5 and cold.iterations >= cold.n_active
    again = s.solve()  # from the active set it returned
    assert again.ok and again.iterations == 0
    assert np.allclose(again.x, cold.x, rtol=0, atol=1e-12)  # factorized in another order
    # a nearby problem (the MPC's next sample): fewer iterations warm than cold
    lo2 = lo + 0.01 * rng.standard_normal(60)
    hi2 = np.maximum(hi + 0.01 * rng.standard_normal(60), lo2)
    warm_sense = s.sense.copy()
    lo[:], hi[:] = lo2, hi2
    warm = s.solve(sense=warm_sense)
    cold2 = s.solve(sense=np.zeros(60, dtype=np.intc))
    assert warm.ok and cold2.ok
    assert np.allclose(warm.x, cold2.x, rtol=0, atol=1e-10)
    assert warm.iterations < cold2.iterations


def test_zero_rows_are_ignored():
    G = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    lo = np.array([1.0, -1.0, -1.0])
    hi = np.array([2.0, 1.0, 1.0])
    sense = np.array([1, 1, 3], dtype=np.intc)  # a warm start naming the zero rows
    r = LdpSolver(G, lo, hi).solve(sense=sense)
    assert r.ok and np.allclose(r.x, [1.0, 0.0], rtol=0, atol=1e-15)
    assert r.dual.tolist() == [-1.0, 0.0, 0.0]


def test_bad_arguments():
    G = np.zeros((3, 2))
    with pytest.raises(DeltaError, match="lo, hi"):
        LdpSolver(G, np.zeros(2), np.zeros(3))
    with pytest.raises(DeltaError, match="C-contiguous"):
        LdpSolver(np.zeros((2, 3)).T, np.zeros(3), np.zeros(3))
    with pytest.raises(DeltaError, match="primal_tol"):
        LdpSolver(G, np.zeros(3), np.zeros(3), primal_tol=0.0)
    with pytest.raises(DeltaError, match="iter_limit"):
        LdpSolver(G, np.zeros(3), np.zeros(3), iter_limit=0)
    with pytest.raises(DeltaError, match="sense"):
        LdpSolver(G, np.zeros(3), np.zeros(3)).solve(sense=np.zeros(2, dtype=np.intc))
    with pytest.raises(DeltaError, match="m = 0"):
        ldp_workspace(0, 3)


# -- the MPC's own problems ---------------------------------------------------------------


@pytest.fixture(scope="module")
def tight():
    return dr.load_robot("rl5-1450").replace(limits={"torque_max": 150.0})


@pytest.fixture(scope="module")
def theta0(tight):
    return dr.kinematics.inverse(tight, dr.workspace.usable_cylinder(tight).centre)


@pytest.mark.parametrize("case", ["box", "rate-and-speed", "infeasible-speed"])
def test_mpc_working_set_loop_matches_daqp(tight, theta0, case):
    """The MPC's step finished by solve_staged gives the commands of MPC(solver='daqp')
    (which solves the same staged LDPs with DAQP) along a saturating step response,
    with the torque box (N = 20), a rate limit and a speed bound (N = 10), or a speed
    bound that makes the first QPs infeasible (the fallback drops the state rows)."""
    N = 20 if case == "box" else 10
    kw: dict = dict(horizon=N, delay=0)
    td0 = np.zeros(3)
    if case == "rate-and-speed":
        kw.update(du_max=np.array([20_000.0, 15_000.0, 25_000.0]),
                  state_bounds=([-np.inf] * 3 + [-1.5] * 3, [np.inf] * 3 + [1.5] * 3))
    elif case == "infeasible-speed":
        kw.update(state_bounds=([-np.inf] * 3 + [-0.5] * 3, [np.inf] * 3 + [0.5] * 3))
        td0 = np.array([3.0, -3.0, 3.0])
    ref = MPC(tight, solver="daqp", **kw)
    ours = MPC(tight, solver="daqp", **kw)  # only its buffers and prepare are used
    z, lam, fw, iw = mpc_workspace(ours.kernel_args[0])
    plant = ModelPlant(tight)
    plant.reset(theta0, td0)
    ref.reset(theta0)
    ours.reset(theta0)
    target = theta0 + np.array([0.15, -0.1, 0.05])
    win = [np.tile(target, (N + 1, 1)), np.zeros((N + 1, 3)), np.zeros((N + 1, 3))]
    idx, reals, ints, sense = ours.kernel_args
    qp_steps = fallbacks = 0
    for _ in range(200):
        th, td = plant.state()
        t_ref = ref.compute(th, td, *win)
        out = np.empty(3)
        st = prepare(tight.packed, idx, reals, ints, th, td, *win, sense, out)
        assert st in (R_DONE, R_QP)
        if st == R_QP:
            qp_steps += 1
            status, solves, _, fb, ldp_status = solve_staged(idx, reals, ints, sense, out,
                                                              z, lam, fw, iw, 1e-10, 2000)
            assert status == R_DONE and ldp_status == LDP_OPTIMAL and solves >= 1
            fallbacks += fb
        assert np.allclose(out, t_ref, rtol=0, atol=1e-9 * tight.torque_max)
        plant.step(t_ref, TS)
    assert qp_steps > 20  # constraints were active for a good part of the run
    assert fallbacks == ref.stats["fallbacks"]
    if case == "infeasible-speed":
        assert fallbacks >= 1


def test_a_small_int_work_array_gives_the_same_solution():
    """An int work array of (2, n) (no room for the leading-zero table) solves the
    same problems to round-off: the zero columns it does not skip add nothing."""
    rng = np.random.default_rng(13)
    for _ in range(40):
        m, n = 30, 10
        G, lo, hi = _random_ldp(rng, m, n)
        G[: m // 2, : n // 2] = 0.0
        fw, iw = ldp_workspace(m, n)
        sense = np.zeros(m, dtype=np.intc)
        z, lam = np.zeros(n), np.zeros(m)
        st, it = solve_ldp(G, lo, hi, sense, z, lam, fw, iw, 1e-10, 2000)
        iw2 = np.zeros((2, n), dtype=np.int64)
        sense2 = np.zeros(m, dtype=np.intc)
        z2, lam2 = np.zeros(n), np.zeros(m)
        st2, it2 = solve_ldp(G, lo, hi, sense2, z2, lam2, fw, iw2, 1e-10, 2000)
        assert st == st2
        if st == LDP_OPTIMAL:
            assert it == it2 and np.array_equal(sense, sense2)
            assert np.allclose(z, z2, rtol=0, atol=1e-12 * max(1.0, np.abs(z).max()))


def test_too_small_work_arrays_are_refused():
    G = np.eye(4)
    lo, hi = np.ones(4), 2 * np.ones(4)
    fw, iw = ldp_workspace(4, 3)  # sized for 3 variables, G has 4
    st, it = solve_ldp(G, lo, hi, np.zeros(4, dtype=np.intc), np.zeros(4), np.zeros(4),
                       fw, iw, 1e-10, 100)
    assert (st, it) == (LDP_BAD_WORKSPACE, 0)
    fw, iw = ldp_workspace(4, 4)
    st, _ = solve_ldp(G, lo, hi, np.zeros(4, dtype=np.intc), np.zeros(4), np.zeros(4),
                      fw, iw, 1e-10, 100)
    assert st == LDP_OPTIMAL
