"""The MPC's compiled constraint handling: row values, DAQP's working rows, the command.

The constraint rows are those of :mod:`.constraints` (their table is in the buffers:
``ROW_KIND``, ``ROW_STAGE``, ``ROW_COMP``, ``ROW_EARLIER``, ``ROW_LO``, ``ROW_HI``).
The QP is solved in its least-distance form ``min |z|^2, lo <= G z <= hi`` with
``mu = mu_unc + R^-1 z`` on a working set of rows staged in ``STAGED_G``,
``STAGED_LO``, ``STAGED_HI`` (:func:`stage_row`), padded with zero rows to the size
of a DAQP workspace (:func:`pad`). After a solve, :func:`finish_ldp` adds the rows
the solution violates (solve again) or accepts it, keeping its active set shifted
one sample earlier as the next warm start; :func:`finish_given` accepts a solution
from another solver; :func:`drop_state_rows` removes the state rows of an
infeasible QP. :func:`accept` writes the command and the memory for the next step.
"""

from __future__ import annotations

import math

from numba import njit

from ..dob import dob_record_arrays
from ..qp import DAQP_INF
from . import layout as F
from .constraints import RATE, STATE
from .layout import ND, NU, NX, get, mat, put, real, vec

FM = {"contract", "arcp", "nsz"}  #: fastmath flags of the MPC's kernels

#: Return codes of the step kernels (>= 0)
R_DONE = 0  #: command written
R_QP = 1  #: a QP on the working rows must be solved (staged in the buffers)


@njit(cache=True, error_model="numpy", fastmath=FM)
def tau_row(T, tk, mu, k, i):
    """tau_k,i = T_i . mu_k + t_k,i."""
    return tk[k, i] + T[i, 0] * mu[3 * k] + T[i, 1] * mu[3 * k + 1] + T[i, 2] * mu[3 * k + 2]


@njit(cache=True, error_model="numpy", fastmath=FM)
def linear_step(A, B, x, w, x_next):
    """The prediction model's step x_next = A x + B w (x: its first 6 entries; w: 3
    entries, an array or a tuple)."""
    for r in range(NX):
        acc = 0.0
        for c in range(NX):
            acc += A[r, c] * x[c]
        for c in range(NU):
            acc += B[r, c] * w[c]
        x_next[r] = acc


@njit(cache=True, error_model="numpy", fastmath=FM)
def model_step(A, B, x, mu, k3, uref_k, x_next):
    """x_next = A x + B (mu_k + u_ref,k), mu_k = mu[k3:k3 + 3] (x: its first 6 entries)."""
    linear_step(A, B, x, (mu[k3] + uref_k[0], mu[k3 + 1] + uref_k[1], mu[k3 + 2] + uref_k[2]),
                x_next)


@njit(cache=True, error_model="numpy", fastmath=FM)
def first_state_row(index):
    """Index of the first state row (m - number of state rows)."""
    return index[F.ROW_KIND, 1] - index[F.STATE_ROW_G, 1]


@njit(cache=True, error_model="numpy", fastmath=FM)
def row_values(index, reals, ints, mu, val):
    """Physical value of every constraint row at mu (m,) into val: the torques, their
    changes (tau_-1 the last command), the bounded predicted states (x_1..x_N)."""
    N = get(ints, index, F.HORIZON)
    n = NU * N
    m = get(ints, index, F.N_ROWS)
    T = mat(reals, index, F.TORQUE_GAIN)
    tk = mat(reals, index, F.TORQUE_OFFSET)
    kind = vec(ints, index, F.ROW_KIND)
    stage = vec(ints, index, F.ROW_STAGE)
    comp = vec(ints, index, F.ROW_COMP)
    for r in range(n):  # the torque rows, r = 3 k + i
        val[r] = tau_row(T, tk, mu, stage[r], comp[r])
    X = mat(reals, index, F.PREDICTION)
    if index[F.STATE_ROW_G, 1] > 0:
        A = mat(reals, index, F.MODEL_A)
        B = mat(reals, index, F.MODEL_B)
        uref = mat(reals, index, F.UREF)
        x0 = vec(reals, index, F.START_STATE)
        for r in range(NX):
            X[0, r] = x0[r]
        for k in range(N):
            model_step(A, B, X[k], mu, 3 * k, uref[k], X[k + 1])
    taup = vec(reals, index, F.TAU_PREV)
    for r in range(n, m):
        k = stage[r]
        i = comp[r]
        if kind[r] == RATE:
            val[r] = val[3 * k + i] - (taup[i] if k == 0 else val[3 * (k - 1) + i])
        else:
            val[r] = X[k + 1, i]


@njit(cache=True, error_model="numpy", fastmath=FM)
def bound_rows(index, reals, ints):
    """The rows at mu_unc (F.ROW_VALUE) and their LDP bounds (bound - value; F.LDP_LO,
    F.LDP_HI). True if mu_unc satisfies every row."""
    m = get(ints, index, F.N_ROWS)
    val = vec(reals, index, F.ROW_VALUE)
    row_values(index, reals, ints, vec(reals, index, F.MU_UNC), val)
    lo = vec(reals, index, F.ROW_LO)
    hi = vec(reals, index, F.ROW_HI)
    lof = vec(reals, index, F.LDP_LO)
    hif = vec(reals, index, F.LDP_HI)
    put(ints, index, F.STATE_ROWS_OFF, 0)
    feasible = True
    for r in range(m):
        bl = lo[r]
        bu = hi[r]
        v = val[r]
        if v > bu or v < bl:
            feasible = False
        # LDP rows: bounds minus the value at mu_unc (z = 0 is mu_unc)
        lof[r] = max(bl - v, -DAQP_INF)
        hif[r] = min(bu - v, DAQP_INF)
    return feasible


@njit(cache=True, error_model="numpy", fastmath=FM)
def accept_unconstrained(index, reals, ints, out):
    """mu = mu_unc (no row active: the warm start is cleared) and the command."""
    mu = vec(reals, index, F.MU)
    muu = vec(reals, index, F.MU_UNC)
    for i in range(mu.size):
        mu[i] = muu[i]
    act = vec(ints, index, F.ACTIVE)
    for r in range(act.size):
        act[r] = 0
    accept(index, reals, ints, out)


@njit(cache=True, error_model="numpy", fastmath=FM)
def stage_working_rows(index, reals, ints, sense):
    """Stage the rows mu_unc violates and the previous active set (shifted), with
    the latter as DAQP's warm start, and pad."""
    m = get(ints, index, F.N_ROWS)
    ins = vec(ints, index, F.IS_STAGED)
    act = vec(ints, index, F.ACTIVE)
    lof = vec(reals, index, F.LDP_LO)
    hif = vec(reals, index, F.LDP_HI)
    put(ints, index, F.N_STAGED, 0)
    for r in range(m):
        ins[r] = 0
    for r in range(m):
        if act[r] != 0 or hif[r] < 0.0 or lof[r] > 0.0:
            stage_row(index, reals, ints, r, sense, act[r])
    pad(index, reals, ints, sense)


@njit(cache=True, error_model="numpy", fastmath=FM)
def stage_row(index, reals, ints, r, sense, flag):
    """Append constraint row r to the working rows: its LDP row (of G = A R^-1), its
    LDP bounds and the warm-start flag `flag` (DAQP sense)."""
    n = NU * get(ints, index, F.HORIZON)
    j = get(ints, index, F.N_STAGED)
    G = mat(reals, index, F.STAGED_G)
    kind = vec(ints, index, F.ROW_KIND)[r]
    if kind != STATE:
        # torque row (k, i): sum_l T[i, l] R^-1[3k + l, :] (R^-1 upper triangular:
        # columns >= 3k); a rate row is its torque row minus that of k - 1
        T = mat(reals, index, F.TORQUE_GAIN)
        Rinv = mat(reals, index, F.RINV)
        k = vec(ints, index, F.ROW_STAGE)[r]
        i = vec(ints, index, F.ROW_COMP)[r]
        m0 = T[i, 0]
        m1 = T[i, 1]
        m2 = T[i, 2]
        c0 = 3 * k
        for c in range(c0):
            G[j, c] = 0.0
        for c in range(c0, n):
            G[j, c] = m0 * Rinv[c0, c] + m1 * Rinv[c0 + 1, c] + m2 * Rinv[c0 + 2, c]
        if kind == RATE and k > 0:
            c1 = c0 - 3
            for c in range(c1, n):
                G[j, c] -= m0 * Rinv[c1, c] + m1 * Rinv[c1 + 1, c] + m2 * Rinv[c1 + 2, c]
    else:
        Gst = mat(reals, index, F.STATE_ROW_G)
        o = first_state_row(index)
        for c in range(n):
            G[j, c] = Gst[r - o, c]
    vec(reals, index, F.STAGED_LO)[j] = vec(reals, index, F.LDP_LO)[r]
    vec(reals, index, F.STAGED_HI)[j] = vec(reals, index, F.LDP_HI)[r]
    vec(ints, index, F.STAGED_ROW)[j] = r
    vec(ints, index, F.IS_STAGED)[r] = 1
    sense[j] = flag
    put(ints, index, F.N_STAGED, j + 1)


@njit(cache=True, error_model="numpy", fastmath=FM)
def pad(index, reals, ints, sense):
    """Pad the working rows with zero rows (DAQP ignores them) up to the next size of
    F.BUCKETS, whose DAQP workspace is then used (F.BUCKET)."""
    n = NU * get(ints, index, F.HORIZON)
    ns = get(ints, index, F.N_STAGED)
    b = get(ints, index, F.N_ROWS)
    sizes = vec(ints, index, F.BUCKETS)
    for q in range(sizes.size):
        if sizes[q] >= ns:
            b = sizes[q]
            break
    G = mat(reals, index, F.STAGED_G)
    los = vec(reals, index, F.STAGED_LO)
    his = vec(reals, index, F.STAGED_HI)
    for j in range(ns, b):
        for c in range(n):
            G[j, c] = 0.0
        los[j] = -1.0
        his[j] = 1.0
        sense[j] = 0
    put(ints, index, F.BUCKET, b)


@njit(cache=True, error_model="numpy", fastmath=FM)
def accept(index, reals, ints, out):
    """The command from mu (F.MU) into `out`, the estimator's prediction, the memory
    for the next step (in-flight commands, previous deviation and command) and the
    disturbance observer's update (with ``dob``)."""
    A = mat(reals, index, F.MODEL_A)
    B = mat(reals, index, F.MODEL_B)
    T = mat(reals, index, F.TORQUE_GAIN)
    tk = mat(reals, index, F.TORQUE_OFFSET)
    uref = mat(reals, index, F.UREF)
    mu = vec(reals, index, F.MU)
    s = vec(reals, index, F.ESTIMATE)
    sp = vec(reals, index, F.PREDICTED)
    mup = vec(reals, index, F.MU_PREV)
    taup = vec(reals, index, F.TAU_PREV)
    umax = real(reals, index, F.U_MAX)
    for i in range(3):
        t = tau_row(T, tk, mu, 0, i)
        # the QP enforces the box; this only removes solver round-off
        out[i] = min(umax, max(-umax, t))
    D = get(ints, index, F.DELAY)
    if D == 0:
        # prediction x+ = A x + B (u + d_hat) = A x + B (mu_0 + u_ref,0); d+ = d
        model_step(A, B, s, mu, 0, uref[0], sp)
        for r in range(ND):
            sp[NX + r] = s[NX + r]
    else:
        fifo = mat(reals, index, F.IN_FLIGHT)
        for j in range(D - 1):
            for i in range(3):
                fifo[j, i] = fifo[j + 1, i]
        for i in range(3):
            fifo[D - 1, i] = out[i]
    for i in range(3):
        mup[i] = mu[i]
        taup[i] = out[i]
    if get(ints, index, F.DOB) != 0:
        dob_record_arrays(vec(reals, index, F.DOB_PARAMS), vec(reals, index, F.DOB_STATE),
                          mat(reals, index, F.DOB_MASS), vec(reals, index, F.DOB_BIAS),
                          vec(reals, index, F.DOB_SPEED), out)


@njit(cache=True, error_model="numpy", fastmath=FM)
def finish_ldp(index, reals, ints, z, lam, sense, out):
    """After DAQP solved the working rows (z, multipliers lam): mu = mu_unc + R^-1 z.

    If a row outside the working set is violated (beyond 1e-9 of its bound's size),
    the violated rows join the working set (warm start: the current active set) and
    R_QP is returned: solve again. Otherwise this solves the whole QP (it solves a
    relaxation and is feasible); its active set, shifted one sample earlier along the
    horizon, is kept as the next sample's warm start and the command goes into `out`
    (R_DONE).
    """
    N = get(ints, index, F.HORIZON)
    n = NU * N
    m = get(ints, index, F.N_ROWS)
    muu = vec(reals, index, F.MU_UNC)
    mu = vec(reals, index, F.MU)
    ns = get(ints, index, F.N_STAGED)
    sidx = vec(ints, index, F.STAGED_ROW)
    ins = vec(ints, index, F.IS_STAGED)
    nsr = first_state_row(index)
    RinvT = mat(reals, index, F.RINV_T)
    for i in range(n):
        mu[i] = muu[i]
    for j in range(n):
        zj = z[j]
        if zj != 0.0:
            for i in range(j + 1):  # R^-1 upper triangular: column j has rows <= j
                mu[i] += RinvT[j, i] * zj
    val = vec(reals, index, F.ROW_VALUE)
    row_values(index, reals, ints, mu, val)
    lo = vec(reals, index, F.ROW_LO)
    hi = vec(reals, index, F.ROW_HI)
    soff = get(ints, index, F.STATE_ROWS_OFF) != 0
    added = False
    for r in range(m):
        if ins[r] != 0 or (soff and r >= nsr):
            continue
        bl = lo[r]
        bu = hi[r]
        tol = 1e-9 * max(1.0, abs(bu) if math.isfinite(bu) else abs(bl))
        if val[r] > bu + tol or val[r] < bl - tol:
            if not added:
                for j in range(ns):  # warm start the re-solve from this active set
                    v = lam[j]
                    sense[j] = 1 if v > 0.0 else (3 if v < 0.0 else 0)
                added = True
            stage_row(index, reals, ints, r, sense, 0)
    if added:
        pad(index, reals, ints, sense)
        return R_QP
    # the next sample's warm start: this active set, one sample earlier
    act = vec(ints, index, F.ACTIVE)
    stage = vec(ints, index, F.ROW_STAGE)
    earlier = vec(ints, index, F.ROW_EARLIER)
    for r in range(m):
        act[r] = 0
    for j in range(ns):
        v = lam[j]
        if v == 0.0:
            continue
        r = sidx[j]
        flag = 1 if v > 0.0 else 3
        if stage[r] > 0:
            act[earlier[r]] = flag
        if stage[r] == N - 1:
            act[r] = flag
    accept(index, reals, ints, out)
    return R_DONE


@njit(cache=True, error_model="numpy", fastmath=FM)
def finish_given(index, reals, ints, mu_given, out):
    """Accept mu (3N) found by another solver: the command into `out` (R_DONE)."""
    mu = vec(reals, index, F.MU)
    for i in range(mu.size):
        mu[i] = mu_given[i]
    accept(index, reals, ints, out)
    return R_DONE


@njit(cache=True, error_model="numpy", fastmath=FM)
def drop_state_rows(index, reals, ints, sense):
    """Remove the state rows from the working set (their QP was infeasible) for this
    sample; R_QP: solve again."""
    n = NU * get(ints, index, F.HORIZON)
    put(ints, index, F.STATE_ROWS_OFF, 1)
    nsr = first_state_row(index)
    G = mat(reals, index, F.STAGED_G)
    los = vec(reals, index, F.STAGED_LO)
    his = vec(reals, index, F.STAGED_HI)
    sidx = vec(ints, index, F.STAGED_ROW)
    ins = vec(ints, index, F.IS_STAGED)
    keep = 0
    for j in range(get(ints, index, F.N_STAGED)):
        r = sidx[j]
        if r >= nsr:
            ins[r] = 0
            continue
        if keep != j:
            for c in range(n):
                G[keep, c] = G[j, c]
            los[keep] = los[j]
            his[keep] = his[j]
            sidx[keep] = r
        sense[keep] = 0
        keep += 1
    put(ints, index, F.N_STAGED, keep)
    pad(index, reals, ints, sense)
    return R_QP
