"""A nonlinear disturbance observer on the joint torque (Chen's form, in discrete time).

The robot obeys ``M(theta) thetaddot + n = tau + d``: ``n`` is what the controller's
model says the motion needs apart from ``M thetaddot`` (bias, gravity, friction as the
law models it), ``tau`` the torque the drive applies and ``d`` everything the model
misses (payload and friction errors, external torques). Chen's observer (W.-H. Chen et
al., "A nonlinear disturbance observer for robotic manipulators", IEEE TIE 2000)
``d_hat = z + p(thetadot)``, ``zdot = L (n - tau - p - z)`` with ``dp/dt = L M
thetaddot`` gives ``d_hat_dot = L (d - d_hat)`` without measuring the acceleration.
Its exact discrete counterpart over one sample, used here, filters the one-sample
measurement of the disturbance, which needs only speeds::

    d_k^raw = M_{k-1} (thetadot_k - thetadot_{k-1}) / ts + n_{k-1} - tau_{k-1}
    d_hat_k = (1 - a) d_hat_{k-1} + a d_k^raw,        a = 1 - exp(-wd ts)

i.e. ``d_hat_k = z_k + p_k`` with ``p_k = (a / ts) M_{k-1} thetadot_k`` and ``z_k`` what
the previous sample stored. ``M (thetadot_k - thetadot_{k-1}) / ts`` is the mean of
``M thetaddot`` over the sample (up to the change of M within it), so d_raw is the mean
disturbance over the last sample and d_hat its first-order low-pass at the bandwidth
``wd`` (rad/s). **Convergence**: the error obeys ``e_k = (1 - a) e_{k-1} + (change of
d over a sample)``, with ``0 < 1 - a < 1`` for every wd > 0: a constant disturbance is
estimated exactly (up to the model's variation within one sample), a varying one with
a lag of about ``1 / wd + ts``; no condition on wd ts, unlike the forward-Euler form of
the continuous observer, which diverges once ``wd ts`` times the spread of ``M``
becomes large. Speed noise enters the estimate with gain about ``wd M``, as it enters a
derivative gain: the bandwidth trades rejection against noise (the rule is that of the
controller using it).

The torque ``tau`` is the one the drive actually applies over the sample: the observer
keeps the commands of its last ``delay`` samples (the loop's compute delay), applies
the drive's limit ``|tau| <= u_max`` and, before the first command arrives, the torque
``u0`` the drive holds (the model's gravity at the start). The drive's speed limit is
not modelled (it acts only beyond the motors' rated speed).

Kernel API (compiled, allocation-free; for any law, e.g. computed torque or the MPC)::

    dp = dob_parameters(bandwidth, ts, u_max, delay)             # (DP_SIZE,)
    ds = np.zeros(dob_state_size(delay)); dob_reset(dp, ds, u0)  # at every reset
    # once per control step k, from compiled code:
    dob_update(dp, ds, thetadot, dhat)        # d_hat_k (3,) into dhat, N m
    u = law(...) - dhat                       # the compensated command
    ok = dob_record(dp, ds, mass6, n0, n1, n2, thetadot, u)   # this step's M, n, command

``mass6`` is ``M(theta_k)`` as the tuple ``(M00, M11, M22, M01, M02, M12)`` (the field
``mass`` of :func:`~deltarobot.dynamics.model_terms_inlined`) and ``n0..n2`` the
model's ``n`` at the measured state; :func:`dob_record_arrays` takes a (3, 3) M and a
(3,) n instead. The first update after a reset returns 0.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..errors import InputError

__all__ = ["DP_ALPHA", "DP_DELAY", "DP_SIZE", "DP_TS", "DP_UMAX", "DS_DHAT", "DS_K", "DS_M",
           "DS_RAW", "DS_RING", "DS_STARTED", "DS_U0", "DS_W", "dob_parameters", "dob_record",
           "dob_record_arrays", "dob_reset", "dob_state_size", "dob_update"]

#: Offsets in the observer's parameter vector ``dp``.
DP_ALPHA = 0  #: a = 1 - exp(-wd ts)
DP_TS = 1  #: sample period, s
DP_UMAX = 2  #: the drive's torque limit, N m
DP_DELAY = 3  #: compute delay, samples (a whole number as a float)
DP_SIZE = 4
#: Offsets in the observer's state vector ``ds``: the last estimate (3), the last
#: sample's M (6), speed (3) and n - tau (3), started flag, step count, the drive's
#: initial torque u0 (3), then the ring of the last delay + 1 commands (3 each).
DS_DHAT, DS_M, DS_W, DS_RAW, DS_STARTED, DS_K, DS_U0, DS_RING = 0, 3, 9, 12, 15, 16, 17, 20


def dob_state_size(delay: int) -> int:
    """Length of the observer's state vector for a compute delay of `delay` samples."""
    return DS_RING + 3 * (int(delay) + 1)


def dob_parameters(bandwidth: float, ts: float, u_max: float, delay: int) -> np.ndarray:
    """The observer's parameter vector (DP_SIZE,).

    Parameters
    ----------
    bandwidth : float
        wd, rad/s (> 0): the estimate's low-pass.
    ts : float
        Sample period, s.
    u_max : float
        The drive's torque limit, N m.
    delay : int
        Compute delay, samples in [0, 100] (the closed loop's ``compute_delay``).
    """
    if not (isinstance(bandwidth, int | float) and math.isfinite(bandwidth) and bandwidth > 0):
        raise InputError(f"dob_bandwidth = {bandwidth!r} rad/s; valid: a finite number > 0")
    if isinstance(delay, bool) or not (isinstance(delay, int) and 0 <= delay <= 100):
        raise InputError(f"compute_delay = {delay!r}; valid: a whole number of samples in "
                         "[0, 100]")
    dp = np.zeros(DP_SIZE)
    dp[DP_ALPHA] = -math.expm1(-float(bandwidth) * float(ts))
    dp[DP_TS] = float(ts)
    dp[DP_UMAX] = float(u_max)
    dp[DP_DELAY] = float(delay)
    return dp


@njit(cache=True, error_model="numpy")
def dob_reset(dp, ds, u0):
    """Clear the state `ds`; `u0` (3,) is the torque the drive holds until the first
    command arrives (N m)."""
    ds[:] = 0.0
    for i in range(3):
        ds[DS_U0 + i] = u0[i]


@njit(cache=True, error_model="numpy", inline="always")
def dob_update(dp, ds, thetadot, dhat):
    """The estimate d_hat_k (3,) into `dhat` (N m) from this sample's speed; call it
    once per step, before :func:`dob_record`."""
    a = dp[DP_ALPHA]
    if ds[DS_STARTED] != 0.0:
        m00, m11, m22 = ds[DS_M], ds[DS_M + 1], ds[DS_M + 2]
        m01, m02, m12 = ds[DS_M + 3], ds[DS_M + 4], ds[DS_M + 5]
        its = 1.0 / dp[DP_TS]
        x0 = (thetadot[0] - ds[DS_W]) * its
        x1 = (thetadot[1] - ds[DS_W + 1]) * its
        x2 = (thetadot[2] - ds[DS_W + 2]) * its
        r0 = m00 * x0 + m01 * x1 + m02 * x2 + ds[DS_RAW]
        r1 = m01 * x0 + m11 * x1 + m12 * x2 + ds[DS_RAW + 1]
        r2 = m02 * x0 + m12 * x1 + m22 * x2 + ds[DS_RAW + 2]
        ds[DS_DHAT] += a * (r0 - ds[DS_DHAT])
        ds[DS_DHAT + 1] += a * (r1 - ds[DS_DHAT + 1])
        ds[DS_DHAT + 2] += a * (r2 - ds[DS_DHAT + 2])
    for i in range(3):
        dhat[i] = ds[DS_DHAT + i]


@njit(cache=True, error_model="numpy", inline="always")
def dob_record(dp, ds, mass6, n0, n1, n2, thetadot, u):
    """Record this step's command `u` (3,), M (`mass6`), n (``n0..n2``) and speed for
    the next update, with the torque the drive applies over this sample (module
    docstring). Returns True (the signature leaves room for a check)."""
    umax = dp[DP_UMAX]
    d = int(dp[DP_DELAY])
    k = int(ds[DS_K])
    slot = DS_RING + 3 * (k % (d + 1))
    for i in range(3):
        ds[slot + i] = u[i]
    src = DS_RING + 3 * ((k - d) % (d + 1)) if k >= d else DS_U0
    ds[DS_RAW] = n0 - min(max(ds[src], -umax), umax)
    ds[DS_RAW + 1] = n1 - min(max(ds[src + 1], -umax), umax)
    ds[DS_RAW + 2] = n2 - min(max(ds[src + 2], -umax), umax)
    for i in range(6):
        ds[DS_M + i] = mass6[i]
    for i in range(3):
        ds[DS_W + i] = thetadot[i]
    ds[DS_STARTED] = 1.0
    ds[DS_K] = k + 1.0
    return True


@njit(cache=True, error_model="numpy")
def dob_record_arrays(dp, ds, m, n, thetadot, u):
    """:func:`dob_record` with M as a (3, 3) array and n as a (3,) array."""
    return dob_record(dp, ds, (m[0, 0], m[1, 1], m[2, 2], m[0, 1], m[0, 2], m[1, 2]),
                      n[0], n[1], n[2], thetadot, u)
