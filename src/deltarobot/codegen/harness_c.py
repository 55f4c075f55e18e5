"""C source of the test harness: batch loops and timing loops, no ``main``.

Compiled into the shared library next to the generated code (not into the static
library an embedded target links), so that Python can call it through ctypes:
batches of poses for the equivalence tests, the size of the state structs, and loops
of many calls of one function for timing it inside C. The harness lives in its own
translation unit, so the compiler cannot drop or hoist the calls it times.
"""

from __future__ import annotations

__all__ = ["harness_c"]

_TEMPLATE = r"""/* Test and timing harness of @NAME@.c (no main: called through ctypes). */
#include "@NAME@.h"

#include <stddef.h>

size_t dr_h_sizeof_controller(void) { return sizeof(dr_controller_t); }

size_t dr_h_sizeof_estimator(void) { return sizeof(dr_estimator_t); }

long dr_h_rows(void) { return DR_REF_ROWS; }

void dr_h_inverse(long n, const double *p, double *theta, int *status)
{
    long k;
    for (k = 0; k < n; ++k) {
        status[k] = dr_inverse(p + 3 * k, theta + 3 * k);
    }
}

void dr_h_forward(long n, const double *theta, double *p, int *status)
{
    long k;
    for (k = 0; k < n; ++k) {
        status[k] = dr_forward(theta + 3 * k, p + 3 * k);
    }
}

void dr_h_jacobian(long n, const double *theta, double *J)
{
    long k;
    for (k = 0; k < n; ++k) {
        dr_jacobian(theta + 3 * k, J + 9 * k);
    }
}

void dr_h_gravity(long n, const double *theta, double *G)
{
    long k;
    for (k = 0; k < n; ++k) {
        dr_gravity(theta + 3 * k, G + 3 * k);
    }
}

void dr_h_mass_matrix(long n, const double *theta, double *M)
{
    long k;
    for (k = 0; k < n; ++k) {
        dr_mass_matrix(theta + 3 * k, M + 9 * k);
    }
}

void dr_h_model(long n, const double *theta, const double *thetadot, double *M, double *h,
                double *G, int *status)
{
    long k;
    for (k = 0; k < n; ++k) {
        status[k] = dr_model(theta + 3 * k, thetadot + 3 * k, M + 9 * k, h + 3 * k, G + 3 * k);
    }
}

/* n calls of dr_inverse; returns a checksum. */
double dr_h_bench_inverse(long n, const double p[3])
{
    double th[3], acc = 0.0;
    long k;
    for (k = 0; k < n; ++k) {
        acc += (double)dr_inverse(p, th) + th[0];
    }
    return acc;
}

/* n control steps from a cleared state at the measurement (theta, thetadot) and the
   reference rows; with_inverse: each step first computes q_ref row 0 by dr_inverse(p).
   Returns a checksum. */
double dr_h_bench_step(long n, int with_inverse, const double p[3], const double theta[3],
                       const double thetadot[3], const double *q_ref, const double *qd_ref,
                       const double *qdd_ref)
{
    dr_controller_t c;
    double q[3 * DR_REF_ROWS], tau[3], acc = 0.0;
    long k;
    int i;
    for (i = 0; i < 3 * DR_REF_ROWS; ++i) {
        q[i] = q_ref[i];
    }
    dr_controller_init(&c);
    for (k = 0; k < n; ++k) {
        if (with_inverse) {
            acc += (double)dr_inverse(p, q);
        }
        acc += (double)dr_controller_step(&c, theta, thetadot, q, qd_ref, qdd_ref, tau);
        acc += tau[0];
    }
    return acc;
}

/* n estimator updates from a cleared state on angles theta + k * step; a checksum. */
double dr_h_bench_estimator(long n, const double theta[3], double step)
{
    dr_estimator_t s;
    double th[3], w[3], acc = 0.0;
    long k;
    dr_estimator_init(&s);
    for (k = 0; k < n; ++k) {
        th[0] = theta[0] + (double)k * step;
        th[1] = theta[1];
        th[2] = theta[2];
        dr_encoder_quantize(th, th);
        dr_estimator_update(&s, th, w);
        acc += w[0];
    }
    return acc;
}
"""


_MPC = r"""
/* The MPC's counters: steps, qp_steps, solves, iterations, then the last step's qp,
   active, solves, iterations, status. */
void dr_h_mpc_counters(const dr_controller_t *c, long out[9])
{
    out[0] = c->steps;
    out[1] = c->qp_steps;
    out[2] = c->solves;
    out[3] = c->iterations;
    out[4] = c->last_qp;
    out[5] = c->last_active;
    out[6] = c->last_solves;
    out[7] = c->last_iterations;
    out[8] = c->last_status;
}

static double dr__h_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Replay n recorded steps from a state started at theta0 (dr_controller_init and
   dr_controller_start): step k reads theta[3k..], thetadot[3k..] and the reference
   windows q[3 R k..] (R = DR_REF_ROWS rows each), writes the command tau[3k..], its
   status, its active rows and LDP iterations, and its wall time, s (one clock read
   per step: the step itself is timed, the replay loop around it is not; seconds NULL:
   not timed). */
void dr_h_mpc_replay(long n, const double theta0[3], const double *theta,
                     const double *thetadot, const double *q, const double *qd,
                     const double *qdd, double *tau, int *status, int *active, int *iters,
                     double *seconds)
{
    static dr_controller_t c; /* large: kept off the stack */
    long k;
    const long w = 3L * DR_REF_ROWS;
    double t0, t1;
    dr_controller_init(&c);
    (void)dr_controller_start(&c, theta0);
    t0 = seconds ? dr__h_now() : 0.0;
    for (k = 0; k < n; ++k) {
        status[k] = dr_controller_step(&c, theta + 3 * k, thetadot + 3 * k, q + w * k,
                                       qd + w * k, qdd + w * k, tau + 3 * k);
        if (seconds) {
            t1 = dr__h_now();
            seconds[k] = t1 - t0;
            t0 = t1;
        }
        active[k] = c.last_active;
        iters[k] = c.last_iterations;
    }
}
"""


def harness_c(name: str, mpc: bool = False) -> str:
    """The harness source for the generated files `name`.c / `name`.h (`mpc`: with the
    MPC's counters and a timed replay of recorded steps; POSIX clock_gettime)."""
    text = _TEMPLATE.replace("@NAME@", name)
    if not mpc:
        return text
    text = text.replace('#include "' + name + '.h"\n\n#include <stddef.h>',
                        '#define _POSIX_C_SOURCE 199309L /* clock_gettime, for timing */\n'
                        '#include "' + name + '.h"\n\n#include <stddef.h>\n#include <time.h>')
    text = text.replace("    dr_controller_t c;\n    double q[", "    static dr_controller_t c;\n"
                        "    double q[")
    return text + _MPC
