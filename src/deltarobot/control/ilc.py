"""Learning control over the cycles of one run (``ilc``): a repetitive feed-forward.

A pick-and-place robot repeats one cycle of N = period / ts samples without a
restart between cycles. Whatever the model gets wrong (an unknown payload, friction)
then shows up as the same tracking error every cycle, and a feed-forward torque
``u_ff[j]`` indexed by the sample j within the cycle can learn it. Around any inner
controller (its command u_in), the command at step k (j = k mod N) is::

    u_k = u_in,k + u_ff[j]

and at each cycle boundary, from the measured joint error e[j] = q_ref - theta of
the cycle that ended::

    u_ff <- Q u_ff + L Q e,   L e[j] = gain * M(q_ref[j']) (e'' + 2 wn e' + wn^2 e)[j']

with j' = j + lead:

- ``Q`` is a zero-phase low-pass: a second-order Butterworth of cut-off ``cutoff``
  (Hz) run forward, then backward, over the cycle buffer taken as periodic (so
  no end effects; its gain is 1 / (1 + (f / cutoff)^4), its phase 0).
- ``L`` inverts the nominal process sensitivity P0(s) = M^-1 / (s^2 + 2 wn s +
  wn^2) (the error response of a critically damped loop at ``wn`` on the joint
  mass matrix M of the model, taken along the reference: the joints are coupled
  through the platform, and a diagonal inertia would learn the common, vertical
  motion slowly) times ``gain``, evaluated ``lead``
  samples ahead (linearly interpolated): the command of step k reaches the drive
  after the compute delay and is then held a sample, so its effect is centred
  ``compute delay + 1/2`` samples later (default lead 1.5). The derivatives are
  central differences over the filtered (periodic) buffer.

**Convergence.** With P the true closed-loop process sensitivity (from u_ff to the
joint angle, in the loop with the inner controller, sampled) and e_0 the error
without learning, cycle c has e_c = e_0 - P u_c, so u_c+1 = Q (1 - L P) u_c + Q L e_0:
the learning converges (monotonically, frequency by frequency) when::

    abs(Q(e^jw) (1 - L(e^jw) P(e^jw))) < 1   for every w up to the Nyquist frequency,

and the error left is what Q does not pass. :func:`convergence_factor` evaluates the
left side for a computed-torque inner loop with the compute delay and an inertia
off by a factor; the tests measure the contraction on the closed loop.

Past ``cycles`` cycles (the end of the reference; None: never) the learning stops
and the feed-forward holds its value at the end of the cycle, where the robot rests.

With an inner controller that has a compiled law, this is a compiled law too
(:data:`~deltarobot.control.laws.KIND_ILC`: the inner law, then
:func:`~deltarobot.control.ilc_kernels.ilc_step`);
otherwise the inner controller runs from Python and the same kernel after it.

Layouts: ``cp`` (parameters) holds the P_* scalars, then the inner law's parameters;
``cs`` (state) the sample counter, the feed-forward, the error and two work buffers
(N x 3 each), then the inner law's state.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from ..errors import DeltaError, InputError
from ..robot import DeltaRobot
from .base import LOOP_KIND_MIN, CompiledLaw, Controller, default_bandwidth
from .ilc_kernels import (
    P_BQ,
    P_CYCLES,
    P_GAIN,
    P_HEAD,
    P_INNER_KIND,
    P_INNER_NP,
    P_INNER_NS,
    P_LEAD,
    P_N,
    P_TS,
    P_WARM,
    P_WN,
    S_BUFFERS,
    S_HEAD,
    butterworth,
    ilc_inner,
    ilc_step,
    zero_phase,
)
from .laws import KIND_ILC, law_kernel

__all__ = ["ILC", "convergence_factor", "cycle_options", "zero_phase_lowpass"]

def zero_phase_lowpass(x: np.ndarray, cutoff: float, ts: float) -> np.ndarray:
    """The learning's Q-filter applied to one period of a periodic signal.

    Parameters
    ----------
    x : (n,) array
        One period, sampled at `ts`.
    cutoff : float
        Hz, below the Nyquist frequency 1 / (2 ts).
    ts : float
        s.

    Returns
    -------
    (n,) array
        Filtered, with phase 0 and gain 1 / (1 + (tan(pi f ts) / tan(pi cutoff ts))^4)
        at each frequency f (the bilinear transform's; about 1 / (1 + (f / cutoff)^4)
        well below the Nyquist frequency).
    """
    _check_cutoff(cutoff, ts)
    y = np.array(x, dtype=np.float64)
    if y.ndim != 1 or len(y) < 3:
        raise InputError(f"x has shape {y.shape}; valid: one period (n,), n >= 3")
    zero_phase(y, np.array(butterworth(cutoff, ts)), _warm_passes(cutoff, ts, len(y)))
    return y


def _check_cutoff(cutoff: Any, ts: float) -> float:
    if not (isinstance(cutoff, int | float) and math.isfinite(cutoff)
            and 0 < cutoff < 0.5 / ts):
        raise InputError(f"cutoff = {cutoff!r} Hz; valid: 0 < cutoff < the Nyquist "
                         f"frequency {0.5 / ts:g} Hz")
    return float(cutoff)


def _warm_passes(cutoff: float, ts: float, n: int) -> int:
    """Passes over a buffer of n samples after which the biquad's start-up
    transient is below 1e-12 of the signal (its poles' radius r: r^(n passes))."""
    _, _, _, a1, a2 = butterworth(cutoff, ts)
    r = math.sqrt(abs(a2)) if a1 * a1 < 4 * a2 else max(abs(np.roots([1.0, a1, a2])))
    return max(1, int(math.ceil(math.log(1e-12) / (n * math.log(max(r, 1e-300))))))


def cycle_options(trajectory: Any) -> dict[str, Any]:
    """The ``period`` (s) and ``cycles`` a learning controller takes from a periodic
    `trajectory` (its ``period`` attribute); {} for one without a period."""
    from ..cycle_metrics import cycle_count

    period = getattr(trajectory, "period", None)
    if period is None:
        return {}
    return {"period": float(period), "cycles": cycle_count(trajectory.duration, period)}


def convergence_factor(freq: np.ndarray, *, ts: float = 1e-3, wn: float | None = None,
                       gain: float = 0.7, cutoff: float = 50.0, lead: float = 1.5,
                       compute_delay: int = 1, inertia_ratio: float = 1.0) -> np.ndarray:
    """``abs(Q (1 - L P))`` at the frequencies `freq` (Hz), computed-torque inner loop.

    P is the sampled process sensitivity from the feed-forward torque to the joint
    angle of one decoupled joint (one mode of the mass matrix) of inertia
    ``inertia_ratio * J`` (J the model's) under the PD
    law at `wn` in acceleration units, with `compute_delay` samples of delay and the
    zero-order hold (exact discretization of the double integrator); L and Q as the
    controller builds them for the model J. Below 1 at every frequency: the
    learning converges (module doc).

    Parameters
    ----------
    freq : (m,) array
        Hz, in (0, 1 / (2 ts)).

    Returns
    -------
    (m,) array
    """
    f = np.asarray(freq, dtype=np.float64)
    wn = default_bandwidth(ts) if wn is None else float(wn)
    _check_cutoff(cutoff, ts)
    z = np.exp(2j * np.pi * f * ts)
    # ZOH double integrator theta/tau: ts^2 (z + 1) / (2 (z - 1)^2) per unit inertia
    g = ts**2 * (z + 1) / (2 * (z - 1) ** 2) / inertia_ratio
    zd = z ** (-compute_delay)
    # PD in acceleration units on the measured angle, speed by the BDF2 estimate
    s_est = (3 - 4 / z + 1 / z**2) / (2 * ts)
    c = wn**2 + 2 * wn * s_est
    p = zd * g / (1 + zd * g * c)  # J P: per unit model inertia
    d1 = (z - 1 / z) / (2 * ts)  # the central differences the learning takes
    d2 = (z - 2 + 1 / z) / ts**2
    linv = gain * (d2 + 2 * wn * d1 + wn**2) * z**lead
    q = 1 / (1 + (f / cutoff) ** 4)
    return np.asarray(np.abs(q * (1 - linv * p)))


#: The inner controllers' options without integral action (the ILC's default)
_PLAIN_INNER: dict[str, dict[str, Any]] = {"computed-torque": {"outer": "pd"},
                                           "mpc": {"offset_free": False}}


class ILC(Controller):
    """Repetitive learning of a feed-forward torque around an inner controller.

    Parameters
    ----------
    robot : DeltaRobot
        The controllers' model.
    ts : float
        Sample period, s.
    period : float
        s, the reference's cycle: a whole number N of samples (a scenario with a
        periodic trajectory passes it).
    cycles : int, optional
        Cycles to learn over (the reference's); afterwards the feed-forward holds
        its end-of-cycle value. None: learn for as long as the run lasts.
    inner : str
        The inner controller's name (``"computed-torque"``, ``"mpc"``, ...).
    inner_options : dict, optional
        Its options. Default: no integral action in the inner loop (computed torque:
        ``{"outer": "pd"}``; MPC: ``{"offset_free": False}``), the loop L inverts: an
        integrator makes P vanish at low frequencies, where the learning would then
        be slow, and the learning removes the constant errors it would.
    gain : float
        The learning gain, in (0, 2): 1 would cancel the nominal error in one cycle.
    cutoff : float
        Hz, the Q-filter's cut-off.
    lead : float
        Samples, in [0, 20]: the delay from a command to its effect (compute delay
        plus half a sample of hold).
    wn : float, optional
        rad/s, the bandwidth of the nominal process sensitivity L inverts (default:
        :func:`~deltarobot.control.base.default_bandwidth`, the inner laws' default).
    """

    name = "ilc"
    #: Builds the inner controller by name: the registry's ``make`` (it sets this, so
    #: that this module need not import the registry, which imports it)
    factory: ClassVar[Callable[..., Controller] | None] = None

    def __init__(self, robot: DeltaRobot, ts: float = 1e-3, *, period: float | None = None,
                 cycles: int | None = None, inner: str = "computed-torque",
                 inner_options: dict[str, Any] | None = None, gain: float = 0.7,
                 cutoff: float = 50.0, lead: float = 1.5, wn: float | None = None) -> None:
        super().__init__(robot, ts)
        if period is None:
            raise InputError("ilc needs the reference's period (s): option period = ..., "
                             "or a scenario whose trajectory repeats (a pick-place cycle)")
        if not (isinstance(period, int | float) and math.isfinite(period) and period > 0):
            raise InputError(f"period = {period!r} s; valid: a finite number > 0")
        n = int(round(period / self.ts))
        if n < 3 or abs(period / self.ts - n) > 1e-6 * max(n, 1):
            raise InputError(f"period = {period!r} s is {period / self.ts:.6g} samples of "
                             f"ts = {self.ts:g} s; valid: a whole number >= 3 of samples")
        if cycles is not None and (isinstance(cycles, bool) or not isinstance(cycles, int)
                                   or cycles < 1):
            raise InputError(f"cycles = {cycles!r}; valid: an integer >= 1, or None")
        if not (isinstance(gain, int | float) and 0 < gain < 2):
            raise InputError(f"gain = {gain!r}; valid: a number in (0, 2)")
        if not (isinstance(lead, int | float) and 0 <= lead <= 20):
            raise InputError(f"lead = {lead!r} samples; valid: a number in [0, 20]")
        if inner == "ilc" or not isinstance(inner, str):
            raise InputError(f"inner = {inner!r}; valid: the name of a controller other "
                             "than 'ilc'")
        if inner_options is not None and not isinstance(inner_options, dict):
            raise InputError(f"inner_options = {inner_options!r}; valid: a table of the "
                             f"options of {inner!r}")
        self.period = float(period)
        self.cycles = cycles
        self.gain = float(gain)
        self.cutoff = _check_cutoff(cutoff, self.ts)
        self.lead = float(lead)
        self.wn = default_bandwidth(self.ts) if wn is None else float(wn)
        if not (math.isfinite(self.wn) and self.wn > 0):
            raise InputError(f"wn = {wn!r} rad/s; valid: a finite number > 0")
        if inner_options is None:
            inner_options = _PLAIN_INNER.get(inner, {})
        if ILC.factory is None:  # set by the registry, deltarobot.control
            raise DeltaError("ilc: import deltarobot.control to build inner controllers")
        self.inner = ILC.factory(inner, robot, self.ts, **inner_options)
        if self.inner.command != "torque":
            raise InputError(f"inner = {inner!r} commands {self.inner.command}; valid: an "
                             "inner controller that commands torque")
        self.preview = self.inner.preview
        self.samples = n
        ilaw = self.inner.compiled_law()
        if ilaw is not None and ilaw.kind >= LOOP_KIND_MIN:
            ilaw = None  # a law the closed loop steps itself (the MPC): from Python
        self._inner_law = ilaw
        np_in = 0 if ilaw is None else len(ilaw.params)
        ns_in = 0 if ilaw is None else len(ilaw.state)
        self._cp = np.zeros(P_HEAD + np_in)
        self._cp[P_INNER_KIND] = -1 if ilaw is None else ilaw.kind
        self._cp[P_INNER_NP] = np_in
        self._cp[P_INNER_NS] = ns_in
        self._cp[P_N] = n
        self._cp[P_CYCLES] = 0 if cycles is None else cycles
        self._cp[P_GAIN] = self.gain
        self._cp[P_LEAD] = self.lead
        self._cp[P_BQ:P_BQ + 5] = butterworth(self.cutoff, self.ts)
        self._cp[P_WARM] = _warm_passes(self.cutoff, self.ts, n)
        self._cp[P_WN] = self.wn
        self._cp[P_TS] = self.ts
        if ilaw is not None:
            self._cp[P_HEAD:] = ilaw.params
        self._cs = np.zeros(S_HEAD + S_BUFFERS * n + ns_in)
        self._out = np.empty(3)
        self.reset()

    def reset(self, theta: np.ndarray | None = None) -> None:
        self.inner.reset(theta)
        self._cs[:] = 0.0
        if self._inner_law is not None:
            ilc_inner(self._cp, self._cs)[1][:] = self._inner_law.state

    @property
    def feedforward(self) -> np.ndarray:
        """The learned feed-forward torque (N, 3), N m, by sample of the cycle."""
        n = self.samples
        return self._cs[S_HEAD:S_HEAD + 3 * n].reshape(3, n).T.copy()

    def compute(self, theta: np.ndarray, thetadot: np.ndarray, q_ref: np.ndarray,
                qd_ref: np.ndarray, qdd_ref: np.ndarray) -> np.ndarray:
        if self._inner_law is not None:
            st = law_kernel(KIND_ILC, self.robot.packed, self._cp, self._cs, theta,
                            thetadot, q_ref, qd_ref, qdd_ref, self._out)
        else:
            self._out[:] = self.inner.compute(theta, thetadot, q_ref, qd_ref, qdd_ref)
            st = ilc_step(self.robot.packed, self._cp, self._cs, theta, q_ref, self._out)
        if st != 0:
            raise DeltaError(f"ilc ({self.inner.name}): the model cannot be evaluated "
                             f"at theta = {np.round(theta, 6).tolist()} rad or on the "
                             f"reference (status {st}: singular or unassembled pose)")
        return self._out.copy()

    def compiled_law(self) -> CompiledLaw | None:
        """The inner law and the learning as one compiled law, if the inner controller
        has a compiled law."""
        if self._inner_law is None:
            return None
        return CompiledLaw(KIND_ILC, self.robot.packed, self._cp, self._cs)

    def gains(self) -> dict[str, Any]:
        return {"period": self.period, "cycles": self.cycles, "gain": self.gain,
                "cutoff": self.cutoff, "lead": self.lead, "wn": self.wn,
                "inner": self.inner.name, "inner_gains": self.inner.gains()}
