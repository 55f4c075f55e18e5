"""The MPC's buffers: one declared table of fields, two flat buffers, typed views.

Every array the compiled step reads or writes is a field of :data:`FIELDS`, declared
once below as ``NAME = _field(shape, dtype)``: the name is a module-level integer (the
field's row in the table, a compile-time constant in the kernels), the shape is built
from integers and the names of the sizes of :class:`Sizes`, the dtype chooses the
buffer: ``float64`` fields live in the buffer ``reals``, ``int64`` fields (flags,
sizes, counters, row indices) in ``ints``. :func:`allocate` turns the table and the
sizes of one controller into an ``index`` (one row per field: offset into its buffer
and the two extents) and the two zeroed buffers, held by :class:`Buffers`.

Kernels import this module as ``F`` and read a field with :func:`vec`, :func:`mat`
(views) or :func:`get` / :func:`put` (a scalar int), passing the buffer, the ``index``
and the field constant, e.g. ``mat(reals, index, F.MODEL_A)``; Python code uses
:meth:`Buffers.view` (the view shaped as declared) or :meth:`Buffers.get`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from ...dynamics import WS_ROWS

NX = 6  #: states (theta, thetadot)
NU = 3  #: inputs
ND = 3  #: disturbance states

REAL = np.dtype(np.float64)
INT = np.dtype(np.int64)


@dataclass(frozen=True)
class Sizes:
    """The sizes a field's shape may name.

    Attributes
    ----------
    N : int
        Horizon, samples.
    n : int
        Decision variables, 3 N.
    N1 : int
        N + 1 (predicted states x_0..x_N).
    npar : int
        Length of the parameter vector (e0, c_1..c_N, mu_prev).
    m : int
        Constraint rows (torque, rate, state).
    nstate : int
        State rows.
    nbuck : int
        DAQP workspace sizes.
    inflight : int
        Rows of the in-flight command buffer, max(delay, 1).
    ws : int
        Rows of the dynamics workspace.
    dob : int
        Length of the disturbance observer's state (0 without one).
    ldp_rows, ldp_cols : int
        The own LDP solver's float work array, n + 5 by max(m, n)
        (:func:`~deltarobot.control.mpc.ldp.ldp_workspace`).
    """

    N: int
    n: int
    N1: int
    npar: int
    m: int
    nstate: int
    nbuck: int
    inflight: int
    ws: int = WS_ROWS
    dob: int = 0

    @property
    def ldp_rows(self) -> int:
        return self.n + 5

    @property
    def ldp_cols(self) -> int:
        return max(self.m, self.n)


@dataclass(frozen=True)
class Field:
    """One declared array: shape (ints and names of :class:`Sizes`) and dtype."""

    shape: tuple[int | str, ...]
    dtype: np.dtype

    def extents(self, sizes: Sizes) -> tuple[int, ...]:
        return tuple(d if isinstance(d, int) else int(getattr(sizes, d)) for d in self.shape)


FIELDS: list[Field] = []


def _field(shape: tuple[int | str, ...], dtype: np.dtype = REAL) -> int:
    FIELDS.append(Field(shape, dtype))
    return len(FIELDS) - 1


# ---- the table ------------------------------------------------------------------------
# design-time data (written once by the controller)
MODEL_A = _field((NX, NX))  #: x+ = A x + B w
MODEL_B = _field((NX, NU))
KALMAN_GAIN = _field((NX + ND, NX))  #: L of the estimate s = (x, d)
OPTIMUM_GAIN_T = _field(("npar", "n"))  #: K' of mu_unc = K p
RINV = _field(("n", "n"))  #: R^-1, H = R'R (upper triangular)
RINV_T = _field(("n", "n"))
M_OP = _field((3, 3))  #: linearized model: M(theta*)
A21 = _field((3, 3))  #: linearized model: d thetaddot / d theta
A22 = _field((3, 3))  #: linearized model: d thetaddot / d thetadot
THETA_OP = _field((3,))  #: theta* (0 for the feedback-linearized model)
ROW_LO = _field(("m",))  #: physical bounds of every constraint row
ROW_HI = _field(("m",))
STATE_ROW_G = _field(("nstate", "n"))  #: LDP rows of the state rows (constant)
U_MAX = _field((1,))  #: torque limit, N m
SAMPLE_TIME = _field((1,))  #: s
LINEARIZED = _field((1,), INT)  #: 1: linearized model, 0: feedback-linearized
OFFSET_FREE = _field((1,), INT)  #: 1: estimate the input disturbance
FRICTION_FF = _field((1,), INT)  #: 1: model friction at the reference speed in n
HORIZON = _field((1,), INT)  #: N
N_ROWS = _field((1,), INT)  #: m
N_PARAMS = _field((1,), INT)  #: npar
DELAY = _field((1,), INT)  #: compute delay, samples
BUCKETS = _field(("nbuck",), INT)  #: sizes of the DAQP workspaces, increasing
ROW_KIND = _field(("m",), INT)  #: constraints.TORQUE, RATE or STATE
ROW_STAGE = _field(("m",), INT)  #: sample of the row along the horizon, 0..N-1
ROW_COMP = _field(("m",), INT)  #: joint (torque, rate) or state component
ROW_EARLIER = _field(("m",), INT)  #: the same constraint one sample earlier, or -1
# working data of the step
ESTIMATE = _field((NX + ND,))  #: s = (x, d_hat) after the measurement update
PREDICTED = _field((NX + ND,))  #: the estimator's prediction for the next sample
MEASURED = _field((NX,))  #: y (model coordinates); also scratch
START_STATE = _field((NX,))  #: x0: the state when the new command takes effect
NEXT_STATE = _field((NX,))  #: scratch of the in-flight prediction
INPUT = _field((3,))  #: scratch: a total input w
IN_FLIGHT = _field(("inflight", 3))  #: commands sent, not yet acting (oldest first)
TORQUE_GAIN = _field((3, 3))  #: T of tau = T w + b: M (feedback-linearized) or I
TORQUE_BIAS = _field((3,))  #: b: n = h + G (+ friction), or tau*
MASS_AHEAD = _field((3, 3))  #: M at the predicted state (scratch)
CORIOLIS = _field((3,))  #: h of the dynamics kernel
GRAVITY = _field((3,))  #: G of the dynamics kernel
DYN_WS = _field(("ws", 3))  #: workspace of the dynamics kernel
UREF = _field(("N", NU))  #: reference input u_ref,k
TORQUE_OFFSET = _field(("N", NU))  #: t_k of tau_k = T mu_k + t_k
PARAMS = _field(("npar",))  #: p = (e0, c_1..c_N, mu_prev)
PREDICTION = _field(("N1", NX))  #: predicted states (or the propagated reference)
MU_UNC = _field(("n",))  #: unconstrained optimum
MU = _field(("n",))  #: the solution used
MU_PREV = _field((NU,))  #: mu_0 of the previous sample
TAU_PREV = _field((3,))  #: the previous command, N m
ROW_VALUE = _field(("m",))  #: physical value of every row at a mu
LDP_LO = _field(("m",))  #: LDP bounds of every row (bound - value at mu_unc)
LDP_HI = _field(("m",))
STAGED_G = _field(("m", "n"))  #: the working rows' LDP rows (DAQP's G)
STAGED_LO = _field(("m",))  #: their bounds
STAGED_HI = _field(("m",))
FIRST_STEP = _field((1,), INT)  #: 1 until the first step (estimator starts at y)
N_STAGED = _field((1,), INT)  #: number of working rows
BUCKET = _field((1,), INT)  #: the DAQP workspace size in use
STATE_ROWS_OFF = _field((1,), INT)  #: 1: this sample's state rows were dropped
STAGED_ROW = _field(("m",), INT)  #: constraint row of each working row
IS_STAGED = _field(("m",), INT)  #: 1 if the row is a working row
ACTIVE = _field(("m",), INT)  #: warm start: DAQP sense of each row (0, 1, 3)
# the own LDP solver (solver="ldp") and the step's counters
LDP_Z = _field(("n",))  #: its solution z
LDP_LAM = _field(("m",))  #: its multipliers (> 0 upper bound active, < 0 lower)
LDP_FWORK = _field(("ldp_rows", "ldp_cols"))  #: its float work array
LDP_IWORK = _field((3, "ldp_cols"), INT)  #: its int work array (3 rows: zero skipping)
# the disturbance observer (dob=True)
DOB = _field((1,), INT)  #: 1: the observer's estimate corrects n
DOB_PARAMS = _field((4,))  #: its parameters (control.dob.dob_parameters)
DOB_STATE = _field(("dob",))  #: its state
DOB_EST = _field((3,))  #: its torque disturbance estimate d_hat, N m
DOB_MASS = _field((3, 3))  #: M at the measured state, for its update
DOB_BIAS = _field((3,))  #: n at the measured state, for its update
DOB_SPEED = _field((3,))  #: the measured speed, for its update
STATS = _field((5,), INT)  #: steps, qp_solves, solves, iterations, fallbacks
LAST = _field((4,), INT)  #: the last step: qp (0/1), active rows, iterations, status

#: The fields a step reads from the steps before it, the MPC's memory: the estimator's
#: prediction, the commands in flight, the previous deviation and command, the warm
#: start, the observer's state, the counters (and the inner loop's T and n, constant
#: for the linearized model). Every other working field is written by a step before it
#: reads it, so restoring these (:func:`copy_history`) repeats a step exactly.
HISTORY = (PREDICTED, FIRST_STEP, IN_FLIGHT, TORQUE_GAIN, TORQUE_BIAS, MU_PREV, TAU_PREV,
           ACTIVE, DOB_STATE, DOB_EST, STATS, LAST)


class Buffers:
    """The two flat buffers and their index, allocated from :data:`FIELDS`.

    Attributes
    ----------
    index : ndarray of int64, shape (len(FIELDS), 3)
        Per field: offset into its buffer, first and second extent (1 for a vector).
    reals : ndarray of float64
    ints : ndarray of int64
    """

    def __init__(self, sizes: Sizes) -> None:
        self.sizes = sizes
        rows = []
        used = {REAL: 0, INT: 0}
        for spec in FIELDS:
            ext = spec.extents(sizes)
            rows.append((used[spec.dtype], ext[0], ext[1] if len(ext) > 1 else 1))
            used[spec.dtype] += math.prod(ext)
        self.index = np.array(rows, dtype=np.int64).reshape(len(FIELDS), 3)
        self.reals = np.zeros(max(used[REAL], 1))
        self.ints = np.zeros(max(used[INT], 1), dtype=np.int64)

    def view(self, field: int) -> np.ndarray:
        """The field as an array of its declared shape (a view: writes go through)."""
        spec = FIELDS[field]
        off, d0, d1 = (int(v) for v in self.index[field])
        buf = self.reals if spec.dtype == REAL else self.ints
        flat = buf[off:off + d0 * d1]
        return flat if len(spec.shape) == 1 else flat.reshape((d0, d1))

    def get(self, field: int) -> int:
        """A scalar int field."""
        return int(self.ints[self.index[field, 0]])

    def set(self, field: int, value: Any) -> None:
        """Write `value` (broadcast) into the field."""
        self.view(field)[...] = value


def history_spans(index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The :data:`HISTORY` fields as (offset, length) rows (int64, (k, 2)): those in
    ``reals``, those in ``ints``, for :func:`copy_history` (`index` of a
    :class:`Buffers`)."""
    spans: dict[np.dtype, list[tuple[int, int]]] = {REAL: [], INT: []}
    for f in HISTORY:
        spans[FIELDS[f].dtype].append((int(index[f, 0]), int(index[f, 1] * index[f, 2])))
    return (np.array(spans[REAL], dtype=np.int64).reshape(-1, 2),
            np.array(spans[INT], dtype=np.int64).reshape(-1, 2))


@njit(cache=True)
def copy_history(buf, spans, snap, save):
    """Copy the entries of `buf` in `spans` (rows (offset, length) of
    :func:`history_spans`) into `snap` (save) or back from it (not save); `snap`
    holds their lengths' sum."""
    j = 0
    for s in range(spans.shape[0]):
        o = spans[s, 0]
        for i in range(spans[s, 1]):
            if save:
                snap[j] = buf[o + i]
            else:
                buf[o + i] = snap[j]
            j += 1


# ---- compiled accessors -----------------------------------------------------------------


@njit(cache=True, inline="always")
def vec(buf, index, f):
    """Field `f` of `buf` as a 1-D view (all its entries)."""
    o = index[f, 0]
    return buf[o:o + index[f, 1] * index[f, 2]]


@njit(cache=True, inline="always")
def mat(buf, index, f):
    """Field `f` of `buf` as a 2-D view of its declared extents."""
    o = index[f, 0]
    return buf[o:o + index[f, 1] * index[f, 2]].reshape((index[f, 1], index[f, 2]))


@njit(cache=True, inline="always")
def get(ints, index, f):
    """Scalar int field `f`."""
    return ints[index[f, 0]]


@njit(cache=True, inline="always")
def put(ints, index, f, value):
    """Write scalar int field `f`."""
    ints[index[f, 0]] = value


@njit(cache=True, inline="always")
def real(reals, index, f):
    """Scalar real field `f`."""
    return reals[index[f, 0]]
