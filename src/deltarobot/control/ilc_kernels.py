"""The compiled kernels of learning control (:mod:`deltarobot.control.ilc`): the
zero-phase Q-filter, the cycle-boundary learning and the per-step feed-forward, with
the layouts of their parameter and state vectors (offsets ``P_*``, ``S_*``, ``B_*``).
"""

from __future__ import annotations

import math

from numba import njit

from ..dynamics_core import ST_OK, model_terms_inlined

__all__ = ["S_BUFFERS", "butterworth", "ilc_inner", "ilc_step", "zero_phase"]

# offsets in cp
P_INNER_KIND, P_INNER_NP, P_INNER_NS, P_N, P_CYCLES, P_GAIN, P_LEAD = 0, 1, 2, 3, 4, 5, 6
P_BQ = 7  #: b0, b1, b2, a1, a2 of the Butterworth biquad
P_WARM = 12  #: passes over the buffer before the filter's output is kept
P_WN = 16  #: rad/s
P_TS = 17  #: s
P_HEAD = 18
# offsets in cs
S_K = 0
S_HEAD = 1  #: then the buffers (S_BUFFERS, N): rows B_*
B_UFF, B_ERR, B_QREF, B_W1, B_W2, B_MASS = 0, 3, 6, 9, 12, 15  #: 3 rows each, B_MASS 6
S_BUFFERS = 21


def butterworth(cutoff: float, ts: float) -> tuple[float, float, float, float, float]:
    """Second-order Butterworth low-pass, bilinear transform with prewarping:
    (b0, b1, b2, a1, a2) of y = b0 x + b1 x1 + b2 x2 - a1 y1 - a2 y2."""
    k = math.tan(math.pi * cutoff * ts)
    q = math.sqrt(2.0)
    d = 1.0 + q * k + k * k
    b0 = k * k / d
    return b0, 2 * b0, b0, 2.0 * (k * k - 1.0) / d, (1.0 - q * k + k * k) / d


@njit(cache=True, error_model="numpy")
def _biquad_pass(x, bq, warm, backward):
    """Filter the periodic signal x (n,) in place with the biquad bq, in either
    direction, after `warm` passes that bring the filter to its periodic state."""
    b0, b1, b2, a1, a2 = bq[0], bq[1], bq[2], bq[3], bq[4]
    n = x.shape[0]
    s1 = 0.0
    s2 = 0.0
    for rep in range(warm + 1):
        for m in range(n):
            j = n - 1 - m if backward else m
            v = x[j]
            y = b0 * v + s1
            s1 = b1 * v - a1 * y + s2
            s2 = b2 * v - a2 * y
            if rep == warm:
                x[j] = y


@njit(cache=True, error_model="numpy")
def zero_phase(x, bq, warm):
    """Q: the biquad forward, then backward, over the periodic signal x (in place)."""
    _biquad_pass(x, bq, warm, False)
    _biquad_pass(x, bq, warm, True)


@njit(cache=True, error_model="numpy", inline="always")
def ilc_inner(cp, cs):
    """The inner law's parameters and state: views of `cp` and `cs`."""
    s0 = S_HEAD + S_BUFFERS * int(cp[P_N])
    return (cp[P_HEAD:P_HEAD + int(cp[P_INNER_NP])], cs[s0:s0 + int(cp[P_INNER_NS])])


@njit(cache=True, error_model="numpy")
def _mass_table(rprm, qref, mass):
    """M(q_ref[j]) of each sample j of the cycle into `mass` (6, n) (m00, m11, m22,
    m01, m02, m12); returns a dynamics status code (ST_OK: done)."""
    for j in range(qref.shape[1]):
        terms = model_terms_inlined(rprm, qref[0, j], qref[1, j], qref[2, j], 0.0, 0.0, 0.0,
                                    False)
        if terms.status != ST_OK:
            return terms.status
        for r in range(6):
            mass[r, j] = terms.mass[r]
    return ST_OK


@njit(cache=True, error_model="numpy")
def _learn(cp, uff, err, mass, w1, w2):
    """The cycle-boundary update u_ff <- Q u_ff + L Q e (module doc); buffers (3, n)."""
    n = uff.shape[1]
    bq = cp[P_BQ:P_BQ + 5]
    warm = int(cp[P_WARM])
    gain = cp[P_GAIN]
    wn = cp[P_WN]
    ts = cp[P_TS]
    lead = cp[P_LEAD]
    i0 = int(math.floor(lead))
    f = lead - i0
    for i in range(3):
        w1[i, :] = err[i, :]
        zero_phase(w1[i], bq, warm)
        for j in range(n):  # the nominal loop's inverse, in acceleration units
            a = w1[i, (j - 1) % n]
            b = w1[i, (j + 1) % n]
            w2[i, j] = ((b - 2.0 * w1[i, j] + a) / (ts * ts) + wn * (b - a) / ts
                        + wn * wn * w1[i, j])
        zero_phase(uff[i], bq, warm)
    for j in range(n):  # times M(q_ref), `lead` samples ahead
        ja = (j + i0) % n
        jb = (ja + 1) % n
        v0 = (1.0 - f) * w2[0, ja] + f * w2[0, jb]
        v1 = (1.0 - f) * w2[1, ja] + f * w2[1, jb]
        v2 = (1.0 - f) * w2[2, ja] + f * w2[2, jb]
        m00, m11, m22, m01, m02, m12 = (mass[0, ja], mass[1, ja], mass[2, ja], mass[3, ja],
                                        mass[4, ja], mass[5, ja])
        uff[0, j] += gain * (m00 * v0 + m01 * v1 + m02 * v2)
        uff[1, j] += gain * (m01 * v0 + m11 * v1 + m12 * v2)
        uff[2, j] += gain * (m02 * v0 + m12 * v1 + m22 * v2)


@njit(cache=True, error_model="numpy")
def ilc_step(rprm, cp, cs, theta, qw, out):
    """Add the learned feed-forward to the inner command `out` (3,) (in place),
    record this sample's error (and in the first cycle its reference) and, at a
    cycle boundary, learn (module doc); returns a dynamics status code (ST_OK: done)
    if the model cannot be evaluated on the reference."""
    n = int(cp[P_N])
    k = int(cs[S_K])
    cs[S_K] = k + 1.0
    b = cs[S_HEAD:S_HEAD + S_BUFFERS * n].reshape((S_BUFFERS, n))
    uff = b[B_UFF:B_UFF + 3]
    cycles = cp[P_CYCLES]
    c = k // n
    if cycles > 0 and c >= cycles:  # past the reference's cycles: hold the cycle's end
        for i in range(3):
            out[i] += uff[i, n - 1]
        return ST_OK
    j = k - c * n
    err = b[B_ERR:B_ERR + 3]
    if j == 0 and c > 0:
        mass = b[B_MASS:B_MASS + 6]
        if c == 1:  # the reference repeats: its mass matrices once
            st = _mass_table(rprm, b[B_QREF:B_QREF + 3], mass)
            if st != ST_OK:
                return st
        _learn(cp, uff, err, mass, b[B_W1:B_W1 + 3], b[B_W2:B_W2 + 3])
    for i in range(3):
        if c == 0:
            b[B_QREF + i, j] = qw[0, i]
        err[i, j] = qw[0, i] - theta[i]
        out[i] += uff[i, j]
    return ST_OK


