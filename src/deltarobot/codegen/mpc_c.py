"""C source of the MPC step (:func:`deltarobot.control.mpc.step.mpc_step`, ``solver="ldp"``).

The compiled Python step transcribed kernel by kernel, in its order: the input check,
the inner loop's ``M`` and ``n = h + G (+ friction at the reference speed)`` at the
measured state, the offset-free estimator (steady-state Kalman filter), the start
state predicted through the commands in flight and ``M``, ``n`` re-evaluated there,
the reference input, the parameter vector, the unconstrained optimum ``mu_unc = K p``,
the torque offsets and the rows' bounds; then either the command (``mu_unc``
feasible) or the working-set loop: stage the violated rows and the previous active
set (shifted), solve the least-distance problem with the project's solver in C
(:mod:`.ldp_c`), add the rows the solution violates and solve again, keep the
active set one sample earlier as the next warm start, write the command, the
estimator's prediction and the memory of the next step.

One difference in form, not in result: the compiled Python step pads the working
rows with zero rows to the size of a DAQP workspace; the solver ignores zero rows,
so the C passes the working rows alone (the same iterations, the same solution).

With ``dob = true`` the disturbance observer's estimate corrects the inner loop's
``n`` (:mod:`.dob_c`). The designed matrices are constants (:mod:`.mpc_data`); the
state and every work array live in the caller's ``dr_controller_t`` (no heap, no
static mutable state).
"""

from __future__ import annotations

from ..control.dob import DP_ALPHA, DP_UMAX
from ..control.mpc import MPC
from ..control.mpc import layout as F
from ..control.mpc.step import LDP_ITER_LIMIT, LDP_PRIMAL_TOL
from .constants import Constant
from .dob_c import dob_snippets
from .laws_c import FRICTION_C, LawSpec
from .ldp_c import ldp_c
from .mpc_data import check_supported, mpc_arrays

__all__ = ["KIND_MPC_C", "MPC_API", "mpc_spec"]

#: LawSpec.kind of the generated MPC (apart from the classical laws' KIND_* codes).
KIND_MPC_C = 100

_STRUCT = r"""
#define DR_MPC_N @N@          /* horizon, samples */
#define DR_MPC_NV @NV@        /* decision variables, 3 N */
#define DR_MPC_M @M@          /* constraint rows: 3 N torque rows@RATE_ROWS@ */
#define DR_MPC_NPAR @NPAR@     /* parameter vector p = (e0, c_1..c_N, mu_prev) */
#define DR_MPC_DELAY @D@      /* compute delay, samples (the command acts D samples later) */
#define DR_MPC_INFLIGHT @NF@  /* rows of the in-flight command buffer, max(D, 1) */
#define DR_MPC_SOLVE_LIMIT (DR_MPC_M + 2) /* LDP solves per step, at most */
#define DR_MPC_ITER_LIMIT @ITERS@ /* working-set changes per LDP solve, at most */

/* Status codes of dr_controller_step besides DR_ST_* of the model. */
#define DR_ST_NOT_PD 6                /* M not positive definite (in-flight prediction) */
#define DR_ST_BAD_MEASUREMENT 100     /* theta or thetadot not finite */
#define DR_ST_BAD_REFERENCE 101       /* a reference row not finite */
#define DR_ST_QP_FAILED 102           /* the QP has no solution (LDP status in last_status) */
#define DR_ST_QP_NO_END 103           /* the working-set loop did not end (cannot happen) */
@LDP_DECL@
/* Work arrays of one step (overwritten every step; kept in the state struct so that
   the step needs no stack beyond a few scalars). */
typedef struct {
    double T[3][3];               /* inner loop's M where the command acts, kg m^2 */
    double nT[3];                 /* its n = h + G (+ friction), N m */
    double x0[6];                 /* the state when the command takes effect */
    double uref[DR_MPC_N][3];     /* reference input u_ref,k, rad/s^2 */
    double tk[DR_MPC_N][3];       /* torque offsets t_k of tau_k = T mu_k + t_k, N m */
    double p[DR_MPC_NPAR];        /* parameter vector */
    double X[DR_MPC_N + 1][6];    /* the reference propagated by the model */
    double mu_unc[DR_MPC_NV];     /* unconstrained optimum */
    double mu[DR_MPC_NV];         /* the solution used */
    double val[DR_MPC_M];         /* every row's value at a mu */
    double lo[DR_MPC_M];          /* every row's LDP bounds (bound - value at mu_unc) */
    double hi[DR_MPC_M];
    double G[DR_MPC_M][DR_MPC_NV]; /* the working rows' LDP rows */
    double glo[DR_MPC_M];         /* their bounds */
    double ghi[DR_MPC_M];
    double z[DR_MPC_NV];          /* LDP solution */
    double lam[DR_MPC_M];         /* LDP multipliers */
    int sense[DR_MPC_M];          /* LDP warm start / active set of the working rows */
    int row[DR_MPC_M];            /* constraint row of each working row */
    int staged[DR_MPC_M];         /* 1 if the constraint row is a working row */
    int ns;                       /* number of working rows */
@DOB_WORK@
    dr_ldp_work_t ldp;
} dr_mpc_work_t;

/* State of the MPC: dr_controller_init, then dr_controller_start with the first
   measured angles (optional), then dr_controller_step once per sample. */
typedef struct {
    double estimate[9];           /* s = (x, d_hat) after the measurement update */
    double predicted[9];          /* the estimator's prediction for the next sample */
    double in_flight[DR_MPC_INFLIGHT][3]; /* commands sent, not yet acting, N m */
    double mu_prev[3];            /* mu_0 of the previous sample, rad/s^2 */
    double tau_prev[3];           /* the previous command, N m */
    int active[DR_MPC_M];         /* warm start: the active set, one sample earlier */
    int first_step;               /* 1 until the first step */
    long steps, qp_steps, solves, iterations; /* counters since dr_controller_init */
    int last_qp;                  /* the last step: 1 if it solved a QP */
    int last_active;              /* its active rows */
    int last_solves;              /* its LDP solves */
    int last_iterations;          /* its working-set changes, in total */
    int last_status;              /* its last LDP status (DR_LDP_*; 0 without a QP) */
@DOB_STATE@
    dr_mpc_work_t work;
} dr_controller_t;
"""

#: Prototypes of the MPC besides dr_controller_init / dr_controller_step.
MPC_API = r"""
/* The commands in flight and the previous command at start: the holding torque G at
   the measured angles theta (rad), as the drive holds the robot until the first
   command arrives. Without this call they are zero. Returns DR_ST_* of the model. */
int dr_controller_start(dr_controller_t *c, const double theta[3]);
"""

_CODE = r"""
@SOLVE_SPD3@
/* M (full) and n = h + G (+ the model's friction at the reference speed qd) at one
   state; DR_ST_* of the model (T, nT untouched unless DR_ST_OK). */
static int dr__mpc_terms(const double theta[3], const double thetadot[3], const double qd[3],
                         double T[3][3], double nT[3])
{
    double m[6], h[3], g[3];
    int i;
    const int st = dr__model(theta, thetadot, m, g, h);
    if (st != DR_ST_OK) {
        return st;
    }
    T[0][0] = m[0];
    T[1][1] = m[1];
    T[2][2] = m[2];
    T[0][1] = T[1][0] = m[3];
    T[0][2] = T[2][0] = m[4];
    T[1][2] = T[2][1] = m[5];
    for (i = 0; i < 3; ++i) {
        nT[i] = h[i] + g[i]@FRICTION@;
    }
    (void)qd;
    return DR_ST_OK;
}

@MODEL_STEP@
/* tau_k,i = T_i . mu_k + t_k,i */
static double dr__mpc_tau(const dr_mpc_work_t *w, const double *mu, int k, int i)
{
    return w->tk[k][i] + w->T[i][0] * mu[3 * k] + w->T[i][1] * mu[3 * k + 1]
           + w->T[i][2] * mu[3 * k + 2];
}

/* Every row's physical value at mu: the torques, then their changes (tau_-1 the last
   command). */
static void dr__mpc_row_values(const dr_controller_t *c, dr_mpc_work_t *w, const double *mu)
{
    int r;
    for (r = 0; r < DR_MPC_NV; ++r) {
        w->val[r] = dr__mpc_tau(w, mu, r / 3, r % 3);
    }
    for (r = DR_MPC_NV; r < DR_MPC_M; ++r) {
        const int k = (r - DR_MPC_NV) / 3;
        const int i = (r - DR_MPC_NV) % 3;
        w->val[r] = w->val[3 * k + i] - (k == 0 ? c->tau_prev[i] : w->val[3 * (k - 1) + i]);
    }
}

/* Append constraint row r to the working rows: its LDP row (of G = A R^-1), bounds and
   warm-start flag. */
static void dr__mpc_stage_row(dr_mpc_work_t *w, int r, int flag)
{
    const int j = w->ns;
    const int rate = r >= DR_MPC_NV;
    const int k = (rate ? r - DR_MPC_NV : r) / 3;
    const int i = (rate ? r - DR_MPC_NV : r) % 3;
    const double m0 = w->T[i][0], m1 = w->T[i][1], m2 = w->T[i][2];
    const int c0 = 3 * k;
    int cl;
    for (cl = 0; cl < c0; ++cl) {
        w->G[j][cl] = 0.0;
    }
    for (cl = c0; cl < DR_MPC_NV; ++cl) {
        w->G[j][cl] = m0 * DR_MPC_RINV[c0][cl] + m1 * DR_MPC_RINV[c0 + 1][cl]
                      + m2 * DR_MPC_RINV[c0 + 2][cl];
    }
    if (rate && k > 0) {
        const int c1 = c0 - 3;
        for (cl = c1; cl < DR_MPC_NV; ++cl) {
            w->G[j][cl] -= m0 * DR_MPC_RINV[c1][cl] + m1 * DR_MPC_RINV[c1 + 1][cl]
                           + m2 * DR_MPC_RINV[c1 + 2][cl];
        }
    }
    w->glo[j] = w->lo[r];
    w->ghi[j] = w->hi[r];
    w->row[j] = r;
    w->staged[r] = 1;
    w->sense[j] = flag;
    w->ns = j + 1;
}

/* The command from mu, the estimator's prediction and the memory of the next step. */
static void dr__mpc_accept(dr_controller_t *c, dr_mpc_work_t *w, double out[3])
{
    int i;
    for (i = 0; i < 3; ++i) {
        const double t = dr__mpc_tau(w, w->mu, 0, i);
        /* the QP enforces the box; this only removes solver round-off */
        const double lo = t > -DR_MPC_UMAX ? t : -DR_MPC_UMAX;
        out[i] = DR_MPC_UMAX < lo ? DR_MPC_UMAX : lo;
    }
@ACCEPT_DELAY@
    for (i = 0; i < 3; ++i) {
        c->mu_prev[i] = w->mu[i];
        c->tau_prev[i] = out[i];
    }
@DOB_RECORD@}

/* After an LDP solve of the working rows: mu = mu_unc + R^-1 z. Rows outside the
   working set that mu violates join it (1: solve again); otherwise the active set,
   one sample earlier, is the next warm start and the command is written (0). */
static int dr__mpc_finish(dr_controller_t *c, dr_mpc_work_t *w, double out[3])
{
    int i, j, r, added = 0;
    const int ns = w->ns;
    for (i = 0; i < DR_MPC_NV; ++i) {
        w->mu[i] = w->mu_unc[i];
    }
    for (j = 0; j < DR_MPC_NV; ++j) {
        const double zj = w->z[j];
        if (zj != 0.0) {
            for (i = 0; i <= j; ++i) { /* R^-1 upper triangular */
                w->mu[i] += DR_MPC_RINV[i][j] * zj;
            }
        }
    }
    dr__mpc_row_values(c, w, w->mu);
    for (r = 0; r < DR_MPC_M; ++r) {
        double bl, bu, ab, tol;
        if (w->staged[r]) {
            continue;
        }
        bl = DR_MPC_ROW_LO[r];
        bu = DR_MPC_ROW_HI[r];
        ab = isfinite(bu) ? (bu < 0.0 ? -bu : bu) : (bl < 0.0 ? -bl : bl);
        tol = 1e-9 * (ab > 1.0 ? ab : 1.0);
        if (w->val[r] > bu + tol || w->val[r] < bl - tol) {
            if (!added) {
                for (j = 0; j < ns; ++j) { /* warm start the re-solve from this active set */
                    const double v = w->lam[j];
                    w->sense[j] = v > 0.0 ? 1 : (v < 0.0 ? 3 : 0);
                }
                added = 1;
            }
            dr__mpc_stage_row(w, r, 0);
        }
    }
    if (added) {
        return 1;
    }
    for (r = 0; r < DR_MPC_M; ++r) {
        c->active[r] = 0;
    }
    for (j = 0; j < ns; ++j) {
        const double v = w->lam[j];
        int k, flag;
        if (v == 0.0) {
            continue;
        }
        r = w->row[j];
        k = (r >= DR_MPC_NV ? r - DR_MPC_NV : r) / 3;
        flag = v > 0.0 ? 1 : 3;
        if (k > 0) {
            c->active[r - 3] = flag; /* the same constraint one sample earlier */
        }
        if (k == DR_MPC_N - 1) {
            c->active[r] = flag;
        }
    }
    dr__mpc_accept(c, w, out);
    return 0;
}

void dr_controller_init(dr_controller_t *c)
{
    int i, j;
    for (i = 0; i < 9; ++i) {
        c->estimate[i] = 0.0;
        c->predicted[i] = 0.0;
    }
    for (j = 0; j < DR_MPC_INFLIGHT; ++j) {
        for (i = 0; i < 3; ++i) {
            c->in_flight[j][i] = 0.0;
        }
    }
    for (i = 0; i < 3; ++i) {
        c->mu_prev[i] = 0.0;
        c->tau_prev[i] = 0.0;
    }
    for (i = 0; i < DR_MPC_M; ++i) {
        c->active[i] = 0;
    }
    c->first_step = 1;
@DOB_INIT@
    c->steps = c->qp_steps = c->solves = c->iterations = 0;
    c->last_qp = c->last_active = c->last_solves = c->last_iterations = c->last_status = 0;
}

int dr_controller_start(dr_controller_t *c, const double theta[3])
{
    double m[6], g[3];
    int i, j;
    const int st = dr__model(theta, 0, m, g, 0);
    if (st != DR_ST_OK) {
        return st;
    }
    for (i = 0; i < 3; ++i) {
        c->tau_prev[i] = g[i];
        for (j = 0; j < DR_MPC_INFLIGHT; ++j) {
            c->in_flight[j][i] = g[i];
        }
@DOB_START@
    }
    return DR_ST_OK;
}

int dr_controller_step(dr_controller_t *c, const double theta[3], const double thetadot[3],
                       const double *q_ref, const double *qd_ref, const double *qdd_ref,
                       double tau[3])
{
    dr_mpc_work_t *w = &c->work;
    const double *qr = q_ref + 3 * DR_MPC_DELAY;  /* from the sample the command acts */
    const double *qdr = qd_ref + 3 * DR_MPC_DELAY;
    const double *qd_act = qdr;
    double y[6];
    int i, k, r, cl, st, feasible, solve;
    double *s = c->estimate;
    const double *dh = c->estimate + 6;
    c->steps += 1;
    c->last_qp = c->last_active = c->last_solves = c->last_iterations = c->last_status = 0;
    /* the input check */
    for (i = 0; i < 3; ++i) {
        if (!(isfinite(theta[i]) && isfinite(thetadot[i]))) {
            return DR_ST_BAD_MEASUREMENT;
        }
    }
    for (k = 0; k < 3 * DR_REF_ROWS; ++k) {
        if (!(isfinite(q_ref[k]) && isfinite(qd_ref[k]) && isfinite(qdd_ref[k]))) {
            return DR_ST_BAD_REFERENCE;
        }
    }
    /* the inner loop's terms at the measured state */
    st = dr__mpc_terms(theta, thetadot, qd_act, w->T, w->nT);
    if (st != DR_ST_OK) {
        return st;
    }
@DOB_OBSERVE@
    /* the estimator: steady-state Kalman filter (filter form) */
    for (i = 0; i < 3; ++i) {
        y[i] = theta[i];
        y[3 + i] = thetadot[i];
    }
@ESTIMATOR@
    c->first_step = 0;
    /* the start state, predicted through the commands in flight */
    for (r = 0; r < 6; ++r) {
        w->x0[r] = s[r];
    }
@PREDICT@
    /* the reference input: the mean reference acceleration over each sample */
    for (k = 0; k < DR_MPC_N; ++k) {
        for (i = 0; i < 3; ++i) {
            w->uref[k][i] = (qdr[3 * (k + 1) + i] - qdr[3 * k + i]) * DR_MPC_INV_TS;
        }
    }
    /* the parameter vector p = (e0, c_1..c_N, mu_prev) */
    for (i = 0; i < 3; ++i) {
        w->p[i] = w->x0[i] - qr[i];
        w->p[3 + i] = w->x0[3 + i] - qdr[i];
        w->X[0][i] = qr[i];
        w->X[0][3 + i] = qdr[i];
    }
    for (k = 0; k < DR_MPC_N; ++k) {
        const int o = 6 + 6 * k;
        for (r = 0; r < 6; ++r) {
            double acc = 0.0;
            for (cl = 0; cl < 6; ++cl) {
                acc += DR_MPC_A[r][cl] * w->X[k][cl];
            }
            for (cl = 0; cl < 3; ++cl) {
                acc += DR_MPC_B[r][cl] * w->uref[k][cl];
            }
            w->X[k + 1][r] = acc;
        }
        for (i = 0; i < 3; ++i) {
            w->p[o + i] = w->X[k + 1][i] - qr[3 * (k + 1) + i];
            w->p[o + 3 + i] = w->X[k + 1][3 + i] - qdr[3 * (k + 1) + i];
        }
    }
    for (i = 0; i < 3; ++i) {
        w->p[DR_MPC_NPAR - 3 + i] = c->mu_prev[i];
    }
    /* the unconstrained optimum mu_unc = K p (K' by rows, zeros left out) */
    for (i = 0; i < DR_MPC_NV; ++i) {
        w->mu_unc[i] = 0.0;
    }
    for (k = 0; k < DR_MPC_NPAR; ++k) {
        const double pk = w->p[k];
        if (pk != 0.0) {
            int e;
            for (e = DR_MPC_K_START[k]; e < DR_MPC_K_START[k + 1]; ++e) {
                w->mu_unc[DR_MPC_K_COL[e]] += DR_MPC_K_VAL[e] * pk;
            }
        }
    }
    /* the torque offsets t_k = n + T (u_ref,k - d_hat) */
    for (k = 0; k < DR_MPC_N; ++k) {
        for (i = 0; i < 3; ++i) {
            w->tk[k][i] = w->nT[i] + (w->T[i][0] * (w->uref[k][0] - dh[0])
                                      + w->T[i][1] * (w->uref[k][1] - dh[1])
                                      + w->T[i][2] * (w->uref[k][2] - dh[2]));
        }
    }
    /* the rows at mu_unc and their LDP bounds */
    dr__mpc_row_values(c, w, w->mu_unc);
    feasible = 1;
    for (r = 0; r < DR_MPC_M; ++r) {
        const double bl = DR_MPC_ROW_LO[r];
        const double bu = DR_MPC_ROW_HI[r];
        const double v = w->val[r];
        const double l = bl - v;
        const double u = bu - v;
        if (v > bu || v < bl) {
            feasible = 0;
        }
        w->lo[r] = l > -DR_LDP_INF ? l : -DR_LDP_INF;
        w->hi[r] = u < DR_LDP_INF ? u : DR_LDP_INF;
    }
    if (feasible) {
        for (i = 0; i < DR_MPC_NV; ++i) {
            w->mu[i] = w->mu_unc[i];
        }
        for (r = 0; r < DR_MPC_M; ++r) {
            c->active[r] = 0;
        }
        dr__mpc_accept(c, w, tau);
        return DR_ST_OK;
    }
    /* the working rows: the violated ones and the previous active set (warm start) */
    w->ns = 0;
    for (r = 0; r < DR_MPC_M; ++r) {
        w->staged[r] = 0;
    }
    for (r = 0; r < DR_MPC_M; ++r) {
        if (c->active[r] != 0 || w->hi[r] < 0.0 || w->lo[r] > 0.0) {
            dr__mpc_stage_row(w, r, c->active[r]);
        }
    }
    c->qp_steps += 1;
    c->last_qp = 1;
    st = DR_ST_QP_NO_END;
    for (solve = 0; solve < DR_MPC_SOLVE_LIMIT; ++solve) {
        int it = 0;
        const int ldp = dr_ldp_solve(w->ns, &w->G[0][0], w->glo, w->ghi, w->sense, w->z,
                                     w->lam, &w->ldp, DR_MPC_PRIMAL_TOL, DR_MPC_ITER_LIMIT, &it);
        c->last_solves += 1;
        c->last_iterations += it;
        c->last_status = ldp;
        if (ldp != DR_LDP_OPTIMAL) {
            st = DR_ST_QP_FAILED;
            break;
        }
        if (dr__mpc_finish(c, w, tau) == 0) {
            st = DR_ST_OK;
            for (r = 0; r < w->ns; ++r) {
                c->last_active += w->lam[r] != 0.0;
            }
            break;
        }
    }
    c->solves += c->last_solves;
    c->iterations += c->last_iterations;
    return st;
}
"""

_ESTIMATOR_KALMAN = r"""    if (!c->first_step) {
        for (r = 0; r < 9; ++r) {
            double acc = c->predicted[r];
            for (cl = 0; cl < 6; ++cl) {
                acc += DR_MPC_L[r][cl] * (y[cl] - c->predicted[cl]);
            }
            s[r] = acc;
        }
    } else {
        for (r = 0; r < 6; ++r) {
            s[r] = y[r];
        }
        for (r = 6; r < 9; ++r) {
            s[r] = 0.0;
        }
    }"""

_ESTIMATOR_NONE = r"""    for (r = 0; r < 6; ++r) {
        s[r] = y[r];
    }
    for (r = 6; r < 9; ++r) {
        s[r] = 0.0;
    }"""

_PREDICT_DELAY = r"""    {
        int j;
        double wv[3], xt[6], ya[6];
        for (j = 0; j < DR_MPC_DELAY; ++j) {
            /* total input w = M^-1 (tau - n) + d_hat */
            for (i = 0; i < 3; ++i) {
                wv[i] = c->in_flight[j][i] - w->nT[i];
            }
            if (!dr__mpc_solve_spd3((const double (*)[3])w->T, wv, wv)) {
                return DR_ST_NOT_PD;
            }
            for (i = 0; i < 3; ++i) {
                wv[i] += dh[i];
            }
            for (r = 0; r < 6; ++r) {
                double acc = 0.0;
                for (cl = 0; cl < 6; ++cl) {
                    acc += DR_MPC_A[r][cl] * w->x0[cl];
                }
                for (cl = 0; cl < 3; ++cl) {
                    acc += DR_MPC_B[r][cl] * wv[cl];
                }
                xt[r] = acc;
            }
            for (r = 0; r < 6; ++r) {
                w->x0[r] = xt[r];
            }
            if (j == 0) { /* the estimator's prediction for the next sample */
                for (r = 0; r < 6; ++r) {
                    c->predicted[r] = w->x0[r];
                }
                for (r = 0; r < 3; ++r) {
                    c->predicted[6 + r] = dh[r];
                }
            }
        }
        /* M and n half a sample into the new command's hold (the reference
           acceleration as the guess); kept at the measured state if they do not
           evaluate there */
        for (i = 0; i < 3; ++i) {
            ya[i] = w->x0[i] + DR_MPC_HALF_TS * w->x0[3 + i];
            ya[3 + i] = w->x0[3 + i] + DR_MPC_HALF_TS * qdd_ref[3 * DR_MPC_DELAY + i];
        }
@DOB_AHEAD@
    }"""

_SOLVE_SPD3 = r"""
/* Solve T x = r for the symmetric positive definite T (adjugate); 0 if T is not
   positive definite (Sylvester's criterion), x then untouched. */
static int dr__mpc_solve_spd3(const double T[3][3], const double r[3], double x[3])
{
    const double a = T[0][0], d = T[1][1], f = T[2][2];
    const double b = T[0][1], cc = T[0][2], e = T[1][2];
    const double c00 = d * f - e * e;
    const double c01 = cc * e - b * f;
    const double c02 = b * e - cc * d;
    const double det = a * c00 + b * c01 + cc * c02;
    const double r0 = r[0], r1 = r[1], r2 = r[2];
    double c11, c12, c22, inv;
    if (!(a > 0.0 && a * d - b * b > 0.0 && det > 0.0)) {
        return 0;
    }
    c11 = a * f - cc * cc;
    c12 = b * cc - a * e;
    c22 = a * d - b * b;
    inv = 1.0 / det;
    x[0] = (c00 * r0 + c01 * r1 + c02 * r2) * inv;
    x[1] = (c01 * r0 + c11 * r1 + c12 * r2) * inv;
    x[2] = (c02 * r0 + c12 * r1 + c22 * r2) * inv;
    return 1;
}

"""

_MODEL_STEP = r"""
/* x_next = A x + B (mu_k + u_ref,k), mu_k = mu[k3 .. k3 + 2]. */
static void dr__mpc_model_step(const double *x, const double *mu, int k3, const double uk[3],
                               double x_next[6])
{
    int r, cl;
    for (r = 0; r < 6; ++r) {
        double acc = 0.0;
        for (cl = 0; cl < 6; ++cl) {
            acc += DR_MPC_A[r][cl] * x[cl];
        }
        for (cl = 0; cl < 3; ++cl) {
            acc += DR_MPC_B[r][cl] * (mu[k3 + cl] + uk[cl]);
        }
        x_next[r] = acc;
    }
}

"""

_ACCEPT_NO_DELAY = r"""    /* prediction x+ = A x + B (mu_0 + u_ref,0); d+ = d */
    dr__mpc_model_step(c->estimate, w->mu, 0, w->uref[0], c->predicted);
    for (i = 6; i < 9; ++i) {
        c->predicted[i] = c->estimate[i];
    }"""

_ACCEPT_DELAY = r"""    {
        int j;
        for (j = 0; j < DR_MPC_DELAY - 1; ++j) {
            for (i = 0; i < 3; ++i) {
                c->in_flight[j][i] = c->in_flight[j + 1][i];
            }
        }
        for (i = 0; i < 3; ++i) {
            c->in_flight[DR_MPC_DELAY - 1][i] = out[i];
        }
    }"""


def mpc_spec(ctrl: MPC) -> LawSpec:
    """The C of `ctrl`'s step, its designed data and state struct.

    Raises
    ------
    ConfigError
        For an option the generated C does not implement (:func:`.check_supported`).
    """
    check_supported(ctrl)
    N = ctrl.horizon
    n = 3 * N
    arrays, sizes = mpc_arrays(ctrl)
    m = 2 * n if ctrl.du_max is not None else n
    D = ctrl.delay
    ldp_decl, ldp_code = ldp_c(n, m)
    npar = int(ctrl._bufs.view(F.PARAMS).size)
    struct = (_STRUCT.replace("@N@", str(N)).replace("@NV@", str(n)).replace("@M@", str(m))
              .replace("@NPAR@", str(npar)).replace("@D@", str(D)).replace("@NF@", str(max(D, 1)))
              .replace("@ITERS@", str(LDP_ITER_LIMIT))
              .replace("@RATE_ROWS@", ", then 3 N rate rows" if m > n else "")
              .replace("@LDP_DECL@", ldp_decl))
    friction = " + dr__friction(qd[i])" if ctrl.friction_feedforward else ""
    code = (_CODE.replace("@FRICTION@", friction)
            .replace("@ESTIMATOR@", _ESTIMATOR_KALMAN if ctrl.offset_free else _ESTIMATOR_NONE)
            .replace("@PREDICT@", _PREDICT_DELAY if D > 0 else "")
            .replace("@MODEL_STEP@\n", "" if D > 0 else _MODEL_STEP)
            .replace("@SOLVE_SPD3@\n", _SOLVE_SPD3 if D > 0 else "")
            .replace("@ACCEPT_DELAY@", _ACCEPT_DELAY if D > 0 else _ACCEPT_NO_DELAY))
    for key, text in dob_snippets(ctrl.dob).items():
        code = code.replace(key, text)
        struct = struct.replace(key, text)
    if friction:
        code = FRICTION_C + code
    dp = ctrl._bufs.view(F.DOB_PARAMS)
    consts = [
        Constant("DR_MPC_DOB_ALPHA", float(dp[DP_ALPHA]), "1", "disturbance observer: "
                 f"1 - exp(-wd ts), wd = dob_bandwidth = {ctrl.dob_bandwidth} rad/s"),
        Constant("DR_MPC_DOB_UMAX", float(dp[DP_UMAX]), "N m", "disturbance observer: the "
                 "drive's limit on the applied torque"),
        Constant("DR_MPC_UMAX", float(ctrl.u_max), "N m", "drive torque limit ([limits] "
                 "torque_max), the torque box"),
        Constant("DR_MPC_INV_TS", 1.0 / ctrl.ts, "1/s", "1 / sample period"),
        Constant("DR_MPC_HALF_TS", 0.5 * ctrl.ts, "s", "half a sample period"),
        Constant("DR_MPC_PRIMAL_TOL", LDP_PRIMAL_TOL, "1", "LDP feasibility tolerance, "
                 "relative to each row's norm (as the Python step)"),
    ]
    body = ldp_code + "\n" + arrays + code
    desc = _describe(ctrl)
    rows = ctrl.preview + 1
    return LawSpec(KIND_MPC_C, rows, consts, struct, body, desc, api=MPC_API,
                   sizes={**sizes, "npar": npar, "rows": m, "horizon": N,
                          "iter_limit": LDP_ITER_LIMIT})


def _describe(ctrl: MPC) -> str:
    parts = [f"horizon {ctrl.horizon}", f"delay {ctrl.delay}",
             *(["disturbance observer"] if ctrl.dob else []),
             "offset-free" if ctrl.offset_free else "no disturbance estimate",
             "friction feed-forward" if ctrl.friction_feedforward else "no friction term",
             "torque box" + (" and rate limit" if ctrl.du_max is not None else "")]
    return f"mpc: feedback-linearized MPC (3.28-3.30), {', '.join(parts)}, own LDP solver"
