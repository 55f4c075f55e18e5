"""C source of the MPC's least-distance-problem solver (:mod:`deltarobot.control.mpc.ldp`).

The dual active-set method of :func:`deltarobot.control.mpc.ldp.solve_ldp`,
transcribed statement by statement (same working-set order, the same L D L' append,
delete and rank-one update, the same tolerances), for ``n`` variables and at most
``m`` rows fixed when the code is generated::

    min 1/2 |z|^2   subject to   lo <= G z <= hi

``int dr_ldp_solve(int rows, const double *G, const double *lo, const double *hi,
int *sense, double *z, double *lam, dr_ldp_work_t *w, double primal_tol,
int iter_limit, int *iterations)``: ``G`` row major ``rows x DR_LDP_N``; ``sense``
the warm start in, the active set out (0 inactive, 1 upper, 3 lower bound active);
``lam`` the multipliers (> 0 upper, < 0 lower); returns ``DR_LDP_OPTIMAL`` (1),
``DR_LDP_INFEASIBLE`` (-1) or ``DR_LDP_ITERATION_LIMIT`` (-4). The work struct is
the caller's (no heap, no static state); of the C library only ``sqrt`` (and
``memset``, which gcc emits for zeroing loops; GCC requires every environment,
freestanding ones included, to provide it).
"""

from __future__ import annotations

from pathlib import Path

from ..control.mpc.ldp import DUAL_TOL, PIVOT_TOL
from ..control.qp import DAQP_INF
from ..errors import InputError
from .constants import c_double

__all__ = ["ldp_c", "write_ldp"]

_HEADER = r"""
#define DR_LDP_N @N@ /* variables */
#define DR_LDP_M @M@ /* rows, at most */
#define DR_LDP_OPTIMAL 1
#define DR_LDP_INFEASIBLE (-1)
#define DR_LDP_ITERATION_LIMIT (-4)

/* Work space of dr_ldp_solve (the factorization of the working set and temporaries). */
typedef struct {
    double L[DR_LDP_N][DR_LDP_N]; /* unit lower triangular factor of G_W G_W' */
    double d[DR_LDP_N];           /* its diagonal D */
    double lam[DR_LDP_N];         /* multipliers of the working rows */
    double star[DR_LDP_N];        /* equality-constrained multipliers / null direction */
    double tmp[DR_LDP_N];
    double norm[DR_LDP_M];        /* |G_i|^2 */
    int idx[DR_LDP_N];            /* row of each working row */
    int sgn[DR_LDP_N];            /* its side: +1 upper, -1 lower bound */
    int first[DR_LDP_M];          /* first nonzero column of each row */
} dr_ldp_work_t;

/* min 1/2 |z|^2 s.t. lo <= G z <= hi (G row major, rows x DR_LDP_N, rows <= DR_LDP_M;
   bounds of magnitude >= 1e30 are none; zero rows are ignored). sense: the working
   set to start from (0 inactive, 1 upper, 3 lower bound active), on return the
   active set; lam: the multipliers (> 0 upper, < 0 lower). Returns DR_LDP_*; the
   number of working-set changes in *iterations. */
int dr_ldp_solve(int rows, const double *G, const double *lo, const double *hi, int *sense,
                 double *z, double *lam, dr_ldp_work_t *w, double primal_tol, int iter_limit,
                 int *iterations);
"""

_SOURCE = r"""
#define DR_LDP_INF @INF@
#define DR_LDP_PIVOT_TOL @PIVOT@
#define DR_LDP_DUAL_TOL @DUAL@

static double dr__ldp_dot(const double *G, int i, int j, const int *first)
{
    double acc = 0.0;
    int c = first[i] > first[j] ? first[i] : first[j];
    for (; c < DR_LDP_N; ++c) {
        acc += G[i * DR_LDP_N + c] * G[j * DR_LDP_N + c];
    }
    return acc;
}

/* Append row j (side s) to L D L'; 0 (nothing changed) if it is dependent on the
   working rows, tmp then holding L^-1 M_Wj. */
static int dr__ldp_append(const double *G, dr_ldp_work_t *w, int nw, int j, int s)
{
    double piv;
    int a, b;
    for (a = 0; a < nw; ++a) {
        double acc = s * w->sgn[a] * dr__ldp_dot(G, w->idx[a], j, w->first);
        for (b = 0; b < a; ++b) {
            acc -= w->L[a][b] * w->tmp[b];
        }
        w->tmp[a] = acc;
    }
    piv = w->norm[j];
    for (a = 0; a < nw; ++a) {
        piv -= w->tmp[a] * w->tmp[a] / w->d[a];
    }
    if (nw >= DR_LDP_N || piv <= DR_LDP_PIVOT_TOL * w->norm[j]) {
        return 0;
    }
    for (a = 0; a < nw; ++a) {
        w->L[nw][a] = w->tmp[a] / w->d[a];
    }
    w->d[nw] = piv;
    w->idx[nw] = j;
    w->sgn[nw] = s;
    return 1;
}

/* Delete working row k: the rows below move up, their trailing block gets the rank-one
   update d_k l l' (l = L[k+1:, k]). */
static void dr__ldp_remove(dr_ldp_work_t *w, int nw, int k)
{
    const int nt = nw - k - 1;
    double alpha = w->d[k];
    int a, r, c;
    for (a = 0; a < nt; ++a) {
        w->tmp[a] = w->L[k + 1 + a][k];
    }
    for (r = k + 1; r < nw; ++r) {
        for (c = 0; c < k; ++c) {
            w->L[r - 1][c] = w->L[r][c];
        }
        for (c = k + 1; c < r; ++c) {
            w->L[r - 1][c - 1] = w->L[r][c];
        }
        w->d[r - 1] = w->d[r];
        w->idx[r - 1] = w->idx[r];
        w->sgn[r - 1] = w->sgn[r];
        w->lam[r - 1] = w->lam[r];
    }
    for (a = 0; a < nt; ++a) {
        const double p = w->tmp[a];
        const int ja = k + a;
        const double dn = w->d[ja] + alpha * p * p;
        const double beta = p * alpha / dn;
        alpha = w->d[ja] * alpha / dn;
        w->d[ja] = dn;
        for (r = a + 1; r < nt; ++r) {
            w->tmp[r] -= p * w->L[k + r][ja];
            w->L[k + r][ja] += beta * w->tmp[r];
        }
    }
}

/* star = -M^-1 h_W (h_i = s_i b_i). */
static void dr__ldp_solve_dual(dr_ldp_work_t *w, const double *lo, const double *hi, int nw)
{
    int a, b;
    for (a = 0; a < nw; ++a) {
        const int i = w->idx[a];
        double acc = -(w->sgn[a] > 0 ? hi[i] : -lo[i]);
        for (b = 0; b < a; ++b) {
            acc -= w->L[a][b] * w->star[b];
        }
        w->star[a] = acc;
    }
    for (a = 0; a < nw; ++a) {
        w->star[a] /= w->d[a];
    }
    for (a = nw - 1; a >= 0; --a) {
        double acc = w->star[a];
        for (b = a + 1; b < nw; ++b) {
            acc -= w->L[b][a] * w->star[b];
        }
        w->star[a] = acc;
    }
}

/* star = -L^-T D^-1 tmp: the null direction's multipliers of the working rows. */
static void dr__ldp_null_direction(dr_ldp_work_t *w, int nw)
{
    int a, b;
    for (a = 0; a < nw; ++a) {
        w->star[a] = -w->tmp[a] / w->d[a];
    }
    for (a = nw - 1; a >= 0; --a) {
        double acc = w->star[a];
        for (b = a + 1; b < nw; ++b) {
            acc -= w->L[b][a] * w->star[b];
        }
        w->star[a] = acc;
    }
}

int dr_ldp_solve(int rows, const double *G, const double *lo, const double *hi, int *sense,
                 double *z, double *lam, dr_ldp_work_t *w, double primal_tol, int iter_limit,
                 int *iterations)
{
    int i, a, c, nw = 0, it = 0, status = DR_LDP_ITERATION_LIMIT;
    for (i = 0; i < rows; ++i) {
        int c0 = 0;
        double acc = 0.0;
        while (c0 < DR_LDP_N && G[i * DR_LDP_N + c0] == 0.0) {
            ++c0;
        }
        w->first[i] = c0;
        for (c = c0; c < DR_LDP_N; ++c) {
            acc += G[i * DR_LDP_N + c] * G[i * DR_LDP_N + c];
        }
        w->norm[i] = acc;
    }
    for (i = 0; i < rows; ++i) { /* the warm start */
        const int f = sense[i];
        int s;
        if ((f & 1) == 0 || nw == DR_LDP_N || w->norm[i] == 0.0) {
            continue;
        }
        s = (f & 2) ? -1 : 1;
        if ((s > 0 ? hi[i] : -lo[i]) >= DR_LDP_INF) {
            continue;
        }
        if (dr__ldp_append(G, w, nw, i, s)) {
            w->lam[nw] = 0.0;
            ++nw;
        }
    }
    while (it <= iter_limit) {
        int k = -1, j = -1, sj = 1, infeasible = 0;
        double alpha = 1.0, worst = primal_tol, lam_j = 0.0;
        dr__ldp_solve_dual(w, lo, hi, nw);
        for (a = 0; a < nw; ++a) {
            if (w->star[a] < -DR_LDP_DUAL_TOL) {
                const double t = w->lam[a] / (w->lam[a] - w->star[a]);
                if (k < 0 || t < alpha) {
                    alpha = t;
                    k = a;
                }
            }
        }
        if (k >= 0) { /* step towards star until a multiplier reaches zero */
            if (it == iter_limit) {
                break;
            }
            for (a = 0; a < nw; ++a) {
                w->lam[a] += alpha * (w->star[a] - w->lam[a]);
            }
            dr__ldp_remove(w, nw, k);
            --nw;
            ++it;
            continue;
        }
        for (a = 0; a < nw; ++a) {
            w->lam[a] = w->star[a] > 0.0 ? w->star[a] : 0.0;
        }
        for (c = 0; c < DR_LDP_N; ++c) {
            z[c] = 0.0;
        }
        for (a = 0; a < nw; ++a) {
            const double wa = w->sgn[a] * w->lam[a];
            i = w->idx[a];
            for (c = w->first[i]; c < DR_LDP_N; ++c) {
                z[c] -= wa * G[i * DR_LDP_N + c];
            }
        }
        for (i = 0; i < rows; ++i) {
            sense[i] = 0;
        }
        for (a = 0; a < nw; ++a) {
            sense[w->idx[a]] = 1;
        }
        for (i = 0; i < rows; ++i) { /* the most violated row, relative to its norm */
            double gz = 0.0, nr;
            if (sense[i] != 0 || w->norm[i] == 0.0) {
                continue;
            }
            for (c = w->first[i]; c < DR_LDP_N; ++c) {
                gz += G[i * DR_LDP_N + c] * z[c];
            }
            nr = sqrt(w->norm[i]);
            if (gz - hi[i] > worst * nr) {
                worst = (gz - hi[i]) / nr;
                j = i;
                sj = 1;
            } else if (lo[i] - gz > worst * nr) {
                worst = (lo[i] - gz) / nr;
                j = i;
                sj = -1;
            }
        }
        if (j < 0) {
            status = DR_LDP_OPTIMAL;
            break;
        }
        if (it == iter_limit) {
            break;
        }
        ++it;
        /* a dependent row: move along the null direction until a working row leaves */
        while (!dr__ldp_append(G, w, nw, j, sj)) {
            dr__ldp_null_direction(w, nw);
            k = -1;
            alpha = 0.0;
            for (a = 0; a < nw; ++a) {
                if (w->star[a] < 0.0) {
                    const double t = -w->lam[a] / w->star[a];
                    if (k < 0 || t < alpha) {
                        alpha = t;
                        k = a;
                    }
                }
            }
            if (k < 0) {
                infeasible = 1;
                break;
            }
            for (a = 0; a < nw; ++a) {
                w->lam[a] += alpha * w->star[a];
            }
            lam_j += alpha;
            dr__ldp_remove(w, nw, k);
            --nw;
        }
        if (infeasible) {
            status = DR_LDP_INFEASIBLE;
            break;
        }
        w->lam[nw] = lam_j;
        ++nw;
    }
    for (i = 0; i < rows; ++i) {
        sense[i] = 0;
        lam[i] = 0.0;
    }
    if (status == DR_LDP_OPTIMAL) {
        for (a = 0; a < nw; ++a) {
            if (w->lam[a] > 0.0) {
                i = w->idx[a];
                lam[i] = w->sgn[a] * w->lam[a];
                sense[i] = w->sgn[a] > 0 ? 1 : 3;
            }
        }
    }
    *iterations = it;
    return status;
}
"""


def ldp_c(n: int, m: int) -> tuple[str, str]:
    """The C of the LDP solver for `n` variables and at most `m` rows.

    Returns
    -------
    declarations : str
        Sizes, status codes, ``dr_ldp_work_t`` and the prototype (for a header).
    code : str
        The implementation (after ``#include <math.h>``).
    """
    if int(n) < 1 or int(m) < 1:
        raise InputError(f"ldp_c: n = {n!r}, m = {m!r} must be >= 1")
    decl = _HEADER.replace("@N@", str(int(n))).replace("@M@", str(int(m)))
    code = (_SOURCE.replace("@INF@", c_double(DAQP_INF))
            .replace("@PIVOT@", c_double(PIVOT_TOL)).replace("@DUAL@", c_double(DUAL_TOL)))
    return decl, code


def write_ldp(folder: str | Path, n: int, m: int, name: str = "dr_ldp") -> tuple[Path, Path]:
    """Write ``name.h`` and ``name.c``: the solver alone, for `n` variables and at most
    `m` rows (plain C99; of the C library only sqrt). Returns their paths."""
    decl, code = ldp_c(n, m)
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    guard = f"DR_{name.upper()}_H"
    h = out / f"{name}.h"
    c = out / f"{name}.c"
    h.write_text(f"/* Generated by deltarobot (least-distance QP solver): do not edit. */\n"
                 f"#ifndef {guard}\n#define {guard}\n{decl}\n#endif /* {guard} */\n")
    c.write_text(f'/* Generated by deltarobot: do not edit. */\n#include "{name}.h"\n\n'
                 f"#include <math.h>\n{code}")
    return h, c
