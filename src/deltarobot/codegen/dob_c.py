"""C of the disturbance observer (:mod:`deltarobot.control.dob`) inside the generated MPC.

The MPC's use of the observer (``dob = true``), transcribed from
:func:`deltarobot.control.mpc.kernels.observe_disturbance` (the estimate from this
sample's speed, taken out of the inner loop's ``n``), ``terms_ahead`` (out of ``n`` at
the predicted state too) and ``accept`` (the record of this step's ``M``, ``n``, speed
and the torque applied over the sample: the command ``delay`` samples ago within the
drive's limit, or the holding torque before the first one arrives). The observer's
ring of commands is indexed by a slot that wraps, instead of the Python step counter
(the same slots; no counter to overflow on a long-running target).
"""

from __future__ import annotations

__all__ = ["dob_snippets"]

_DOB_WORK = """\
    double dob_mm[6];             /* observer: M at the measured state (M00, M11, M22,
                                     M01, M02, M12), kg m^2 */
    double dob_n[3];              /* observer: n at the measured state, N m */
    double dob_speed[3];          /* observer: the measured speed, rad/s */
"""

_DOB_STATE = """\
    double dob_dhat[3];           /* disturbance observer: its estimate d_hat, N m */
    double dob_m[6];              /* the last sample's M (M00, M11, M22, M01, M02, M12) */
    double dob_w[3];              /* the last sample's speed, rad/s */
    double dob_raw[3];            /* the last sample's n - tau (tau as applied), N m */
    double dob_u0[3];             /* the torque the drive holds before the first command */
    double dob_ring[DR_MPC_DELAY + 1][3]; /* the last delay + 1 commands, N m */
    int dob_started;              /* 0 until the first command is recorded */
    int dob_slot;                 /* ring slot of the next command */
    int dob_count;                /* commands recorded, saturating at DR_MPC_DELAY */
"""

_DOB_INIT = r"""    for (i = 0; i < 3; ++i) {
        c->dob_dhat[i] = c->dob_w[i] = c->dob_raw[i] = c->dob_u0[i] = 0.0;
    }
    for (i = 0; i < 6; ++i) {
        c->dob_m[i] = 0.0;
    }
    for (j = 0; j <= DR_MPC_DELAY; ++j) {
        for (i = 0; i < 3; ++i) {
            c->dob_ring[j][i] = 0.0;
        }
    }
    c->dob_started = c->dob_slot = c->dob_count = 0;
"""

_DOB_START = r"""        c->dob_u0[i] = g[i];
"""

_DOB_OBSERVE = r"""    /* the disturbance observer: d_hat from this sample's speed, out of n */
    w->dob_mm[0] = w->T[0][0];
    w->dob_mm[1] = w->T[1][1];
    w->dob_mm[2] = w->T[2][2];
    w->dob_mm[3] = w->T[0][1];
    w->dob_mm[4] = w->T[0][2];
    w->dob_mm[5] = w->T[1][2];
    for (i = 0; i < 3; ++i) {
        w->dob_n[i] = w->nT[i];
        w->dob_speed[i] = thetadot[i];
    }
    if (c->dob_started) {
        const double *m = c->dob_m;
        const double x0 = (thetadot[0] - c->dob_w[0]) * DR_MPC_INV_TS;
        const double x1 = (thetadot[1] - c->dob_w[1]) * DR_MPC_INV_TS;
        const double x2 = (thetadot[2] - c->dob_w[2]) * DR_MPC_INV_TS;
        const double r0 = m[0] * x0 + m[3] * x1 + m[4] * x2 + c->dob_raw[0];
        const double r1 = m[3] * x0 + m[1] * x1 + m[5] * x2 + c->dob_raw[1];
        const double r2 = m[4] * x0 + m[5] * x1 + m[2] * x2 + c->dob_raw[2];
        c->dob_dhat[0] += DR_MPC_DOB_ALPHA * (r0 - c->dob_dhat[0]);
        c->dob_dhat[1] += DR_MPC_DOB_ALPHA * (r1 - c->dob_dhat[1]);
        c->dob_dhat[2] += DR_MPC_DOB_ALPHA * (r2 - c->dob_dhat[2]);
    }
    for (i = 0; i < 3; ++i) {
        w->nT[i] -= c->dob_dhat[i];
    }
"""

_DOB_AHEAD = r"""        if (dr__mpc_terms(ya, ya + 3, qd_act, w->T, w->nT) == DR_ST_OK) {
            for (i = 0; i < 3; ++i) {
                w->nT[i] -= c->dob_dhat[i];
            }
        }"""

_NO_DOB_AHEAD = r"""        (void)dr__mpc_terms(ya, ya + 3, qd_act, w->T, w->nT);"""

_DOB_RECORD = r"""    { /* the observer's record: this step's M, n, speed and the torque applied
         over the sample (the command DR_MPC_DELAY samples ago, within the limit) */
        const int slot = c->dob_slot;
        const double *src;
        for (i = 0; i < 3; ++i) {
            c->dob_ring[slot][i] = out[i];
        }
        src = c->dob_count >= DR_MPC_DELAY ? c->dob_ring[(slot + 1) % (DR_MPC_DELAY + 1)]
                                           : c->dob_u0;
        for (i = 0; i < 3; ++i) {
            const double u = src[i];
            const double lo = u > -DR_MPC_DOB_UMAX ? u : -DR_MPC_DOB_UMAX;
            c->dob_raw[i] = w->dob_n[i] - (DR_MPC_DOB_UMAX < lo ? DR_MPC_DOB_UMAX : lo);
            c->dob_w[i] = w->dob_speed[i];
        }
        for (i = 0; i < 6; ++i) {
            c->dob_m[i] = w->dob_mm[i];
        }
        c->dob_started = 1;
        c->dob_slot = (slot + 1) % (DR_MPC_DELAY + 1);
        if (c->dob_count < DR_MPC_DELAY) {
            c->dob_count += 1;
        }
    }
"""




def dob_snippets(enabled: bool) -> dict[str, str]:
    """The text of each ``@DOB_*@`` placeholder of the MPC's C (its line included):
    the observer's code, or nothing (`enabled` False; at the predicted state the
    model's terms are then used as they are)."""
    texts = {"@DOB_WORK@\n": _DOB_WORK, "@DOB_STATE@\n": _DOB_STATE,
             "@DOB_INIT@\n": _DOB_INIT, "@DOB_START@\n": _DOB_START,
             "@DOB_OBSERVE@\n": _DOB_OBSERVE, "@DOB_RECORD@": _DOB_RECORD,
             "@DOB_AHEAD@": _DOB_AHEAD}
    if enabled:
        return texts
    return {**dict.fromkeys(texts, ""), "@DOB_AHEAD@": _NO_DOB_AHEAD}
