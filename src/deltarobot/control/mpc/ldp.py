"""The project's own compiled solver of the MPC's least-distance problem (LDP).

Solves ::

    minimize 1/2 |z|^2   subject to   lo <= G z <= hi        (G: m x n)

by a dual active-set method (the one DAQP uses, written from its description: the
dual of an LDP is ``min 1/2 lam' M lam + h' lam, lam >= 0`` with ``M = G_W G_W'`` on
the working set ``W``, and ``z = -G_W' lam``). Each row of the working set is one
side of a row of ``G``: ``s G_i z <= s b_i`` with ``s = +1`` (upper bound ``b = hi``)
or ``s = -1`` (lower bound ``b = lo``). One iteration:

1. solve the equality-constrained dual ``M lam* = -h_W`` with the factorization
   ``M = L D L'`` (L unit lower triangular), kept up to date: a row that joins the
   working set appends a row to ``L`` (O(|W| n + |W|^2)); a row that leaves deletes
   its row and column and applies a rank-one update to the trailing block
   (O(|W|^2));
2. if ``lam* >= 0``: ``lam = lam*``, ``z = -G_W' lam``; the most violated row
   (violation over the row's norm, beyond ``primal_tol``) joins ``W``; none: ``z``
   is optimal;
3. otherwise step from ``lam`` towards ``lam*`` until a multiplier reaches zero and
   remove that row from ``W``.

A row that would make ``M`` singular (its ``G_j`` lies in the span of ``G_W``)
instead moves the multipliers along the null direction ``p`` (``G_W'p_W + G_j = 0``,
``z`` unchanged) until a row of ``W`` leaves; if no row can leave, the dual is
unbounded along ``p``, i.e. the constraints are infeasible (status
:data:`LDP_INFEASIBLE`).

The warm start is a working set in DAQP's ``sense`` flags (0 inactive, 1 upper
bound active, 3 lower bound active), with multipliers starting at zero; a row that
is linearly dependent on the earlier ones, or whose bound is "none"
(:data:`~deltarobot.control.qp.DAQP_INF`), is left out of it. On return ``sense``
holds the final active set and ``lam`` the multipliers in DAQP's convention
(``> 0``: upper bound active, ``< 0``: lower). Zero rows (the padding of the MPC's
working rows) are never violated and are ignored.

The kernels allocate nothing: the factorization and the temporaries live in a work
array made once by :func:`ldp_workspace`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...errors import InputError
from ..qp import DAQP_INF, QPResult
from . import layout as F
from .layout import get, mat, vec
from .working_set import FM, R_DONE, drop_state_rows, finish_ldp

__all__ = ["LDP_BAD_WORKSPACE", "LDP_INFEASIBLE", "LDP_ITERATION_LIMIT", "LDP_OPTIMAL",
           "R_LDP_FAILED", "R_LDP_NO_END", "LdpSolver", "ldp_workspace", "mpc_workspace",
           "solve_ldp", "solve_staged"]

LDP_OPTIMAL = 1  #: status: optimal (DAQP's exit flag for the same)
LDP_INFEASIBLE = -1  #: status: the constraints admit no z
LDP_ITERATION_LIMIT = -4  #: status: the iteration limit was reached
LDP_BAD_WORKSPACE = -10  #: status: the work arrays are smaller than G needs

#: Return codes of :func:`solve_staged` besides R_DONE (those of the MPC's
#: ``prepare`` kernel are R_DONE, R_QP, 100, 101 and negative ones)
R_LDP_FAILED = 102  #: the LDP had no solution (with the state rows dropped, if any)
R_LDP_NO_END = 103  #: the working-set loop did not end (cannot happen: it only grows)

#: A new row's pivot below this fraction of its squared norm counts as dependent.
PIVOT_TOL = 1e-12
#: Multipliers of the equality-constrained dual above -DUAL_TOL count as >= 0.
DUAL_TOL = 1e-12

# rows of the float work array after the n x n factor L
_D, _LAM, _STAR, _TMP, _NORM = 0, 1, 2, 3, 4
_N_VEC = 5
# rows of the int work array: the working rows, their sides, each row's first nonzero
# column (the MPC's rows start at the column of their sample: leading zeros skipped)
_IDX, _SGN, _FIRST = 0, 1, 2


def ldp_workspace(m: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The work arrays of :func:`solve_ldp` for up to `m` rows of `n` variables.

    Returns
    -------
    fwork : ndarray, shape (n + 5, max(m, n)), float64
    iwork : ndarray, shape (3, max(m, n)), int64
    """
    if int(m) < 1 or int(n) < 1:
        raise InputError(f"ldp_workspace: m = {m!r}, n = {n!r} must be >= 1")
    w = max(int(m), int(n))
    return np.zeros((int(n) + _N_VEC, w)), np.zeros((3, w), dtype=np.int64)


@njit(cache=True, inline="always")
def _first(first, skip, i):
    """Row i's first nonzero column (0 without room for the table in iwork)."""
    return first[i] if skip else 0


@njit(cache=True, error_model="numpy", fastmath=FM)
def _dot_rows(G, i, j, n, first, skip):
    acc = 0.0
    for c in range(max(_first(first, skip, i), _first(first, skip, j)), n):
        acc += G[i, c] * G[j, c]
    return acc


@njit(cache=True, error_model="numpy", fastmath=FM)
def _append(G, n, L, d, idx, sgn, nw, j, s, tmp, norm, first, skip):
    """Append row j (side s) to L D L' of M = G_W G_W'. Returns False (nothing
    changed) if its pivot is below PIVOT_TOL of |G_j|^2 or W has n rows already: G_j
    is in the span of G_W;
    the null direction's L-part (L^-1 M_Wj) is then left in tmp[:nw]."""
    for a in range(nw):  # y = L^-1 M_Wj by forward substitution
        acc = s * sgn[a] * _dot_rows(G, idx[a], j, n, first, skip)
        for b in range(a):
            acc -= L[a, b] * tmp[b]
        tmp[a] = acc
    piv = norm[j]
    for a in range(nw):
        piv -= tmp[a] * tmp[a] / d[a]
    # n independent rows span R^n: a further one is dependent whatever its round-off
    if nw >= n or piv <= PIVOT_TOL * norm[j]:
        return False
    for a in range(nw):
        L[nw, a] = tmp[a] / d[a]
    d[nw] = piv
    idx[nw] = j
    sgn[nw] = s
    return True


@njit(cache=True, error_model="numpy", fastmath=FM)
def _remove(L, d, idx, sgn, lam, nw, k, tmp):
    """Delete working row k from L D L' (and from idx, sgn, lam): the rows below k
    move up, their trailing block gets the rank-one update d_k l l' (l = L[k+1:, k])."""
    nt = nw - k - 1
    for a in range(nt):
        tmp[a] = L[k + 1 + a, k]
    alpha = d[k]
    for r in range(k + 1, nw):
        for c in range(k):
            L[r - 1, c] = L[r, c]
        for c in range(k + 1, r):
            L[r - 1, c - 1] = L[r, c]
        d[r - 1] = d[r]
        idx[r - 1] = idx[r]
        sgn[r - 1] = sgn[r]
        lam[r - 1] = lam[r]
    # rank-one update L22 D2 L22' + alpha w w' of the trailing block (rows k..nw-2)
    for a in range(nt):
        p = tmp[a]
        ja = k + a
        dn = d[ja] + alpha * p * p
        beta = p * alpha / dn
        alpha = d[ja] * alpha / dn
        d[ja] = dn
        for r in range(a + 1, nt):
            tmp[r] -= p * L[k + r, ja]
            L[k + r, ja] += beta * tmp[r]


@njit(cache=True, error_model="numpy", fastmath=FM)
def _solve_dual(L, d, idx, sgn, lo, hi, nw, star):
    """star = -M^-1 h_W (h_i = s_i b_i)."""
    for a in range(nw):
        i = idx[a]
        acc = -(hi[i] if sgn[a] > 0 else -lo[i])
        for b in range(a):
            acc -= L[a, b] * star[b]
        star[a] = acc
    for a in range(nw):
        star[a] /= d[a]
    _back_substitute(L, nw, star)


@njit(cache=True, error_model="numpy", fastmath=FM)
def _back_substitute(L, nw, x):
    """x[:nw] = L^-T x[:nw] (L unit lower triangular)."""
    for a in range(nw - 1, -1, -1):
        acc = x[a]
        for b in range(a + 1, nw):
            acc -= L[b, a] * x[b]
        x[a] = acc


@njit(cache=True, error_model="numpy", fastmath=FM)
def _null_direction(L, d, nw, tmp, p):
    """p[:nw] = -M_WW^-1 M_Wj from tmp = L^-1 M_Wj (left by _append): p = -L^-T D^-1 tmp."""
    for a in range(nw):
        p[a] = -tmp[a] / d[a]
    _back_substitute(L, nw, p)


@njit(cache=True, error_model="numpy", fastmath=FM)
def solve_ldp(G, lo, hi, sense, z, lam, fwork, iwork, primal_tol, iter_limit):
    """Solve min 1/2 |z|^2 s.t. lo <= G z <= hi (warm start: `sense`).

    Parameters
    ----------
    G : ndarray (m, n)
        Constraint rows (zero rows are ignored).
    lo, hi : ndarray (m,)
        Bounds; magnitudes >= DAQP_INF are "none".
    sense : ndarray (m,) of int
        In: the working set to start from (0 inactive, 1 upper, 3 lower bound
        active); out: the active set of the solution.
    z : ndarray (n,)
        Out: the solution.
    lam : ndarray (m,)
        Out: the multipliers (> 0 upper bound active, < 0 lower; 0 inactive).
    fwork, iwork : ndarray
        From :func:`ldp_workspace` (m and n at least those of G). An iwork of only
        (2, n) also works, without skipping the rows' leading zeros.
    primal_tol : float
        A row counts as satisfied when its violation is at most primal_tol |G_i|.
    iter_limit : int
        Maximum number of working-set changes.

    Returns
    -------
    status : int
        LDP_OPTIMAL, LDP_INFEASIBLE, LDP_ITERATION_LIMIT or LDP_BAD_WORKSPACE
        (nothing solved).
    iterations : int
        Working-set changes made.
    """
    m, n = G.shape
    if (fwork.shape[0] < n + _N_VEC or fwork.shape[1] < max(m, n) or iwork.shape[0] < 2
            or iwork.shape[1] < n or sense.size < m or lam.size < m or z.size < n):
        return LDP_BAD_WORKSPACE, 0
    L = fwork[:n]
    d = fwork[n + _D]
    lamw = fwork[n + _LAM]
    star = fwork[n + _STAR]
    tmp = fwork[n + _TMP]
    norm = fwork[n + _NORM]
    idx = iwork[_IDX]
    sgn = iwork[_SGN]
    # an int work array of 2 x n rows only (no room for the first-column table):
    # every row is taken from column 0
    skip = iwork.shape[0] > _FIRST and iwork.shape[1] >= m
    first = iwork[_FIRST] if skip else iwork[_IDX]
    for i in range(m):
        c0 = 0
        if skip:
            while c0 < n and G[i, c0] == 0.0:
                c0 += 1
            first[i] = c0
        acc = 0.0
        for c in range(c0, n):
            acc += G[i, c] * G[i, c]
        norm[i] = acc
    # the warm start
    nw = 0
    for i in range(m):
        f = sense[i]
        if f & 1 == 0 or nw == n or norm[i] == 0.0:
            continue
        s = -1 if f & 2 else 1
        if (hi[i] if s > 0 else -lo[i]) >= DAQP_INF:
            continue
        if _append(G, n, L, d, idx, sgn, nw, i, s, tmp, norm, first, skip):
            lamw[nw] = 0.0
            nw += 1
    status = LDP_ITERATION_LIMIT
    it = 0
    while it <= iter_limit:
        _solve_dual(L, d, idx, sgn, lo, hi, nw, star)
        k = -1
        alpha = 1.0
        for a in range(nw):
            if star[a] < -DUAL_TOL:  # blocking: the first multiplier to reach zero
                t = lamw[a] / (lamw[a] - star[a])
                if k < 0 or t < alpha:
                    alpha = t
                    k = a
        if k >= 0:
            if it == iter_limit:
                break
            for a in range(nw):
                lamw[a] += alpha * (star[a] - lamw[a])
            _remove(L, d, idx, sgn, lamw, nw, k, tmp)
            nw -= 1
            it += 1
            continue
        for a in range(nw):
            lamw[a] = max(star[a], 0.0)
        for c in range(n):
            z[c] = 0.0
        for a in range(nw):
            w = sgn[a] * lamw[a]
            i = idx[a]
            for c in range(_first(first, skip, i), n):
                z[c] -= w * G[i, c]
        # the most violated row outside W (relative to its norm)
        for i in range(m):
            sense[i] = 0
        for a in range(nw):
            sense[idx[a]] = 1
        j = -1
        sj = 1
        worst = primal_tol
        for i in range(m):
            if sense[i] != 0 or norm[i] == 0.0:
                continue
            gz = 0.0
            for c in range(_first(first, skip, i), n):
                gz += G[i, c] * z[c]
            nr = math.sqrt(norm[i])
            if gz - hi[i] > worst * nr:
                worst = (gz - hi[i]) / nr
                j = i
                sj = 1
            elif lo[i] - gz > worst * nr:
                worst = (lo[i] - gz) / nr
                j = i
                sj = -1
        if j < 0:
            status = LDP_OPTIMAL
            break
        if it == iter_limit:
            break
        it += 1
        lam_j = 0.0
        infeasible = False
        # a dependent row: move along the null direction until a row of W leaves
        while not _append(G, n, L, d, idx, sgn, nw, j, sj, tmp, norm, first, skip):
            _null_direction(L, d, nw, tmp, star)
            k = -1
            alpha = 0.0
            for a in range(nw):
                if star[a] < 0.0:
                    t = -lamw[a] / star[a]
                    if k < 0 or t < alpha:
                        alpha = t
                        k = a
            if k < 0:
                infeasible = True
                break
            for a in range(nw):
                lamw[a] += alpha * star[a]
            lam_j += alpha
            _remove(L, d, idx, sgn, lamw, nw, k, tmp)
            nw -= 1
        if infeasible:
            status = LDP_INFEASIBLE
            break
        lamw[nw] = lam_j
        nw += 1
    for i in range(m):
        sense[i] = 0
        lam[i] = 0.0
    if status == LDP_OPTIMAL:
        for a in range(nw):
            if lamw[a] > 0.0:
                i = idx[a]
                lam[i] = sgn[a] * lamw[a]
                sense[i] = 1 if sgn[a] > 0 else 3
    return status, it


class LdpSolver:
    """min 1/2 |z|^2 s.t. lo <= G z <= hi with :func:`solve_ldp`: a drop-in for
    :class:`~deltarobot.control.qp.DaqpLDP` (same arrays kept by reference, same
    :class:`~deltarobot.control.qp.QPResult`, same warm-start flags).

    Parameters
    ----------
    G : ndarray, shape (m, n)
        Constraint matrix, C-contiguous float64, kept by reference.
    lo, hi : ndarray, shape (m,)
        Bounds, kept by reference; use +/- DAQP_INF for "none".
    primal_tol : float
        Feasibility tolerance, relative to each row's norm (default 1e-10).
    iter_limit : int
        Maximum number of working-set changes per solve.
    """

    def __init__(self, G: np.ndarray, lo: np.ndarray, hi: np.ndarray, *,
                 primal_tol: float = 1e-10, iter_limit: int = 2000) -> None:
        for name, a, nd in (("G", G, 2), ("lo", lo, 1), ("hi", hi, 1)):
            if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.ndim == nd
                    and a.flags.c_contiguous):
                raise InputError(f"{name} must be a C-contiguous float64 array with {nd} "
                                 f"dimension(s), got {type(a).__name__}")
        m, n = G.shape
        if lo.shape != (m,) or hi.shape != (m,):
            raise InputError(f"lo, hi must have shape ({m},), got {lo.shape}, {hi.shape}")
        if not (math.isfinite(primal_tol) and primal_tol > 0):
            raise InputError(f"primal_tol = {primal_tol!r} must be > 0")
        if int(iter_limit) < 1:
            raise InputError(f"iter_limit = {iter_limit!r} must be >= 1")
        self.G, self.lo, self.hi = G, lo, hi
        self.m, self.n = m, n
        self.primal_tol = float(primal_tol)
        self.iter_limit = int(iter_limit)
        self._fwork, self._iwork = ldp_workspace(m, n)
        self.sense = np.zeros(m, dtype=np.intc)
        self.reset()

    def reset(self) -> None:
        """Clear the warm start."""
        self.sense[:] = 0

    def solve(self, matrix_changed: bool = True, sense: np.ndarray | None = None) -> QPResult:
        """Solve with the current G, lo, hi.

        Parameters
        ----------
        matrix_changed : bool
            Accepted for compatibility with DaqpLDP (nothing is kept between solves).
        sense : ndarray of np.intc, shape (m,), optional
            The working set to start from (0 inactive, 1 upper, 3 lower bound
            active); default: the active set of the previous solve.
        """
        if sense is not None:
            s = np.asarray(sense)
            if s.shape != (self.m,):
                raise InputError(f"sense must have shape ({self.m},), got {s.shape}")
            self.sense[:] = s
        z = np.empty(self.n)
        lam = np.empty(self.m)
        status, it = solve_ldp(self.G, self.lo, self.hi, self.sense, z, lam, self._fwork,
                               self._iwork, self.primal_tol, self.iter_limit)
        return QPResult(z, status == LDP_OPTIMAL, int(status), int(it),
                        int(np.count_nonzero(lam)), lam)

    def __repr__(self) -> str:
        return f"LdpSolver(m={self.m}, n={self.n})"


def mpc_workspace(index: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                               np.ndarray]:
    """The arrays of :func:`solve_staged` for the MPC whose buffer index is `index`.

    Returns
    -------
    z : ndarray (3N,)
    lam : ndarray (m,)
    fwork, iwork : ndarray
        From :func:`ldp_workspace`.
    """
    m = int(index[F.STAGED_G, 1])
    n = int(index[F.STAGED_G, 2])
    return (np.zeros(n), np.zeros(m)) + ldp_workspace(m, n)


@njit(cache=True, error_model="numpy", fastmath=FM)
def solve_staged(index, reals, ints, sense, out, z, lam, fwork, iwork, primal_tol,
                 iter_limit):
    """Finish an MPC step that ``prepare`` left at R_QP with :func:`solve_ldp`: the
    working-set loop (solve the staged rows, add the rows the solution violates, solve
    again; on an infeasible LDP with state rows, drop them once), then the command
    into `out` (3,).

    `index`, `reals`, `ints`, `sense` are the MPC's buffers (``MPC.kernel_args``), `z`,
    `lam`, `fwork`, `iwork` those of :func:`mpc_workspace`.

    Returns
    -------
    status : int
        R_DONE, R_LDP_FAILED or R_LDP_NO_END.
    solves, iterations, fallbacks : int
        LDP solves, their working-set changes in total, state-row drops.
    ldp_status : int
        The status of the last LDP solve.
    """
    m = get(ints, index, F.N_ROWS)
    n_state = index[F.STATE_ROW_G, 1]
    G = mat(reals, index, F.STAGED_G)
    los = vec(reals, index, F.STAGED_LO)
    his = vec(reals, index, F.STAGED_HI)
    solves = 0
    iters = 0
    fallbacks = 0
    st = LDP_OPTIMAL
    for _ in range(m + 2):
        nb = get(ints, index, F.BUCKET)
        st, it = solve_ldp(G[:nb], los[:nb], his[:nb], sense[:nb], z, lam[:nb], fwork,
                           iwork, primal_tol, iter_limit)
        solves += 1
        iters += it
        if st != LDP_OPTIMAL:
            if n_state > 0 and get(ints, index, F.STATE_ROWS_OFF) == 0:
                fallbacks += 1
                drop_state_rows(index, reals, ints, sense)
                continue
            return R_LDP_FAILED, solves, iters, fallbacks, st
        if finish_ldp(index, reals, ints, z, lam, sense, out) == R_DONE:
            return R_DONE, solves, iters, fallbacks, st
    return R_LDP_NO_END, solves, iters, fallbacks, st
