"""Shared machinery of the classical controllers: gains in, a compiled law out."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import DeltaError, InputError
from ..robot import DeltaRobot
from .base import CompiledLaw, Controller, default_bandwidth, nominal_inertia
from .gains import gain_vector
from .laws import CP_SIZE, CS_SIZE, classical_law, law_parameters

__all__ = ["LawController", "gain_vector"]


class LawController(Controller):
    """A controller evaluated by :func:`~deltarobot.control.laws.classical_law` (its
    kind one of :data:`~deltarobot.control.laws.CLASSICAL_KINDS`).

    Subclasses call :meth:`_setup` with their kind code and gains. The derivative
    path is filtered by a first-order low-pass of time constant ``tf`` (s; 0: none).
    """

    kind: int = -1

    def __init__(self, robot: DeltaRobot, ts: float = 1e-3) -> None:
        super().__init__(robot, ts)
        self._cp = np.zeros(CP_SIZE)
        self._cs = np.zeros(CS_SIZE)
        self._out = np.empty(3)

    def _setup(self, kp: Any, ki: Any, kd: Any, tf: float, feedforward: bool = False,
               lead: float = 0.0) -> None:
        self.kp = gain_vector(kp, "kp")
        self.ki = gain_vector(ki, "ki")
        self.kd = gain_vector(kd, "kd")
        if not (isinstance(tf, int | float) and math.isfinite(tf) and tf >= 0):
            raise InputError(f"tf = {tf!r} s; valid: a finite number >= 0")
        self.tf = float(tf)
        if not (isinstance(lead, int | float) and math.isfinite(lead) and 0 <= lead <= 50):
            raise InputError(f"lead = {lead!r} samples; valid: a number in [0, 50]")
        self.lead = float(lead)
        self.preview = int(math.ceil(lead))
        alpha = 1.0 if tf == 0 else 1.0 - math.exp(-self.ts / tf)
        self._cp[:] = law_parameters(self.kp, self.ki, self.kd, alpha, self.u_max, self.ts,
                                     feedforward, lead)

    def _setup_torque_pd(self, wn: float | None, kp: Any, kd: Any, tf: float | None,
                         lead: float = 0.0) -> None:
        """PD gains in torque units by the default rule: J_i = M_ii at the workspace
        centre, critically damped at wn: Kp = J wn^2, Kd = 2 J wn, tf = 1/(10 wn)."""
        self.wn = float(wn) if wn is not None else default_bandwidth(self.ts)
        j = nominal_inertia(self.robot)
        w = self.wn
        self._setup(kp if kp is not None else j * w**2, 0.0,
                    kd if kd is not None else 2 * j * w,
                    tf if tf is not None else 1 / (10 * w), lead=lead)

    def reset(self, theta: np.ndarray | None = None) -> None:
        self._cs[:] = 0.0

    def compute(self, theta: np.ndarray, thetadot: np.ndarray, q_ref: np.ndarray,
                qd_ref: np.ndarray, qdd_ref: np.ndarray) -> np.ndarray:
        st = classical_law(self.kind, self.robot.packed, self._cp, self._cs, theta, thetadot,
                           q_ref, qd_ref, qdd_ref, self._out)
        if st != 0:
            raise DeltaError(f"{self.name}: the model cannot be evaluated at theta = "
                             f"{np.round(theta, 6).tolist()} rad (status {st}: singular or "
                             "unassembled pose)")
        return self._out.copy()

    @property
    def kernel_args(self) -> tuple[int, np.ndarray, np.ndarray]:
        """(kind, cp, cs) for classical_law (or law_kernel) in a compiled loop."""
        return self.kind, self._cp, self._cs

    def compiled_law(self) -> CompiledLaw:
        """This law for a compiled closed loop (its state is the controller's own)."""
        return CompiledLaw(self.kind, self.robot.packed, self._cp, self._cs)
