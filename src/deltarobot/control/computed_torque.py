"""Computed torque (thesis Eq. 3.13) with a PD or PID outer loop (3.16-3.18)."""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from ..errors import InputError
from ..robot import DeltaRobot
from .base import default_bandwidth
from .classical import LawController
from .dob import dob_parameters, dob_reset, dob_state_size
from .laws import CP_SIZE, CS_SIZE, KIND_CT, KIND_CT_DOB

__all__ = ["ComputedTorque"]


class ComputedTorque(LawController):
    """tau = M(theta) (qdd_d + u) + V(theta, thetadot) thetadot + G(theta).

    With an exact model the error obeys edd + Kd edot + Kp e (+ Ki int e) = 0
    (Eq. 3.18). Default outer-loop gains (acceleration units): PD critically damped
    at wn, Kp = wn^2, Kd = 2 wn; PID with a triple pole at -wn, Kp = 3 wn^2,
    Kd = 3 wn, Ki = wn^3. No derivative filter by default. The model's friction is
    added at the reference speed, and the feed-forward (qdd_d and friction) is taken
    `lead` samples ahead (see :mod:`.laws`).

    Parameters
    ----------
    outer : {"pd", "pid"}
        The outer loop (default "pid": it also removes constant model errors).
    kp, ki, kd : float or (3,), optional
        Outer-loop gains in 1/s^2, 1/s^3, 1/s.
    lead : float
        Samples by which the feed-forward leads (default 1.5: one sample of compute
        delay plus half a sample of zero-order hold; 0 for the textbook law).
    dob : bool
        Add the disturbance observer of :mod:`.dob` (default False): the command
        becomes ``tau - d_hat``, with d_hat the estimated torque the model misses
        (``n`` = h + G + the model's friction at the reference speed, as above).
    dob_bandwidth : float, optional
        The observer's bandwidth wd, rad/s (default 8 wn, wn the outer loop's: 800
        rad/s at 1 kHz; the estimate then lags by about 1/wd + ts = 2.25 samples).
        Measured on the pick cycle with 2.5 kg carried and 0.9 kg assumed (reduced
        model): cart_err_max 0.155 mm at 2 wn, 0.060 mm at 8 wn; on MuJoCo's hard
        cases (0 or 3 kg, friction scale 0.5 or 1.5, 12 bits) 16 wn was within 15 %
        of 8 wn.
    compute_delay : int
        Samples between a measurement and its command reaching the drive, as the
        closed loop's ``compute_delay`` (default 1): which past command the observer
        takes as the torque acting now. Used only with `dob`.
    """

    name = "computed-torque"
    kind = KIND_CT

    def __init__(self, robot: DeltaRobot, ts: float = 1e-3, *,
                 outer: Literal["pd", "pid"] = "pid", wn: float | None = None,
                 kp: Any = None, ki: Any = None, kd: Any = None, tf: float = 0.0,
                 lead: float = 1.5, dob: bool = False, dob_bandwidth: float | None = None,
                 compute_delay: int = 1) -> None:
        super().__init__(robot, ts)
        if outer not in ("pd", "pid"):
            raise InputError(f"outer = {outer!r}; valid: 'pd' or 'pid'")
        self.outer = outer
        self.wn = float(wn) if wn is not None else default_bandwidth(ts)
        w = self.wn
        if outer == "pd":
            dkp, dki, dkd = w**2, 0.0, 2 * w
        else:
            dkp, dki, dkd = 3 * w**2, w**3, 3 * w
        self._setup(kp if kp is not None else dkp, ki if ki is not None else dki,
                    kd if kd is not None else dkd, tf, lead=lead)
        if not isinstance(dob, bool):
            raise InputError(f"dob = {dob!r}; valid: true or false")
        self.dob = dob
        if dob:
            self.kind = KIND_CT_DOB
            wd = dob_bandwidth if dob_bandwidth is not None else 8 * w
            dp = dob_parameters(wd, self.ts, self.u_max, compute_delay)
            self.dob_bandwidth = float(wd)
            self.compute_delay = compute_delay
            self._cp = np.concatenate([self._cp, dp])
            self._cs = np.zeros(CS_SIZE + dob_state_size(compute_delay))

    def reset(self, theta: np.ndarray | None = None) -> None:
        """Clear the integrator, the filter and the observer (whose drive holds the
        model's gravity at `theta` until the first command arrives, as the loop's)."""
        super().reset(theta)
        if self.dob:
            from ..dynamics import gravity

            u0 = gravity(self.robot, theta) if theta is not None else np.zeros(3)
            dob_reset(self._cp[CP_SIZE:], self._cs[CS_SIZE:], u0)
