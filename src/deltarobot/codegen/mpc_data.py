"""The designed data of an MPC as C constants, and the options the generated C supports.

The matrices a :class:`~deltarobot.control.mpc.MPC` computes once (the prediction
model ``A``, ``B``, the Kalman gain ``L``, the gain ``K`` of the unconstrained optimum,
``R^-1`` of the condensed Hessian, the constraint rows' bounds) are read from the
controller's own buffers and written as ``static const`` arrays of exact double
literals. ``K`` is stored by rows of ``K'`` with its zeros left out (the three joints
are decoupled: two thirds of it are zeros); skipping an exact zero term of a sum does
not change the sum, so the C adds the same terms in the same order as the compiled
Python step.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..control.mpc import MPC
from ..control.mpc import layout as F
from ..control.mpc.constraints import RATE, TORQUE
from ..errors import ConfigError
from .constants import c_double

__all__ = ["check_options", "check_supported", "mpc_arrays"]


def _unsupported(solver: Any, model: Any, state_bounds: Any) -> list[str]:
    bad: list[str] = []
    if solver != "ldp":
        bad.append(f"solver = {solver!r} (valid: 'ldp', the project's solver the C "
                   "transcribes)")
    if model != "feedback-linearized":
        bad.append(f"model = {model!r} (valid: 'feedback-linearized')")
    if state_bounds is not None:
        bad.append("state_bounds (valid: none; the generated MPC has torque and torque-"
                   "rate rows only)")
    return bad


def check_options(options: dict[str, Any]) -> None:
    """Raise ConfigError for an MPC option (as given to the constructor) the generated
    C does not implement, before the MPC is designed (:func:`check_supported`)."""
    bad = _unsupported(options.get("solver", "ldp"),
                       options.get("model", "feedback-linearized"), options.get("state_bounds"))
    if bad:
        raise ConfigError("mpc: the generated C does not support " + "; ".join(bad))


def check_supported(ctrl: MPC) -> None:
    """Raise ConfigError for an option of `ctrl` the generated C does not implement.

    Supported: the feedback-linearized model, any horizon and compute delay, with or
    without the offset-free estimator, the friction feed-forward and the disturbance
    observer (``dob``), the torque box and the torque-rate limit (``du_max``), the own
    LDP solver.
    """
    bad = _unsupported(ctrl.solver, ctrl.model, ctrl.state_bounds)
    if bad:
        raise ConfigError("mpc: the generated C does not support " + "; ".join(bad))
    kind = ctrl._bufs.view(F.ROW_KIND)
    n = 3 * ctrl.horizon
    want = [TORQUE] * n + ([RATE] * n if kind.size > n else [])
    if kind.tolist() != want:  # pragma: no cover - the constraint table changed
        raise ConfigError("mpc: unexpected constraint rows for the generated C")


def _doubles(values: Any, per_line: int = 4) -> str:
    """Comma-separated exact literals, `per_line` to a line, indented."""
    lits = [c_double(float(v)) for v in np.asarray(values, dtype=np.float64).ravel()]
    lines = [", ".join(lits[i:i + per_line]) for i in range(0, len(lits), per_line)]
    return "    " + ",\n    ".join(lines)


def _ints(values: Any, per_line: int = 16) -> str:
    vals = [str(int(v)) for v in np.asarray(values).ravel()]
    lines = [", ".join(vals[i:i + per_line]) for i in range(0, len(vals), per_line)]
    return "    " + ",\n    ".join(lines)


def _matrix(name: str, a: np.ndarray, comment: str) -> str:
    dims = "".join(f"[{d}]" for d in a.shape)
    if a.ndim == 1:
        body = _doubles(a)
    else:
        rows = [_doubles(r).strip() for r in a.reshape(a.shape[0], -1)]
        body = "    {" + "},\n    {".join(rows) + "}"
    return f"/* {comment} */\nstatic const double {name}{dims} = {{\n{body}\n}};\n"


def mpc_arrays(ctrl: MPC) -> tuple[str, dict[str, int]]:
    """The C declarations of `ctrl`'s designed data and their sizes.

    Returns
    -------
    code : str
        ``static const`` arrays (for the .c file).
    sizes : dict
        ``nnz`` (nonzeros of K), ``doubles`` and ``indices`` (entries emitted).
    """
    b = ctrl._bufs
    N = ctrl.horizon
    n = 3 * N
    kt = np.asarray(b.view(F.OPTIMUM_GAIN_T))
    rinv = np.asarray(b.view(F.RINV))
    if np.any(np.tril(rinv, -1) != 0.0):  # pragma: no cover - R^-1 of a Cholesky factor
        raise ConfigError("mpc: R^-1 is not upper triangular")
    start = [0]
    cols: list[int] = []
    vals: list[float] = []
    for j in range(kt.shape[0]):
        nz = np.flatnonzero(kt[j])
        cols.extend(int(c) for c in nz)
        vals.extend(float(v) for v in kt[j, nz])
        start.append(len(cols))
    if len(cols) >= 65536 or n >= 65536:
        raise ConfigError(f"mpc: horizon = {N}: K has {len(cols)} nonzeros, more than the "
                          "generated code's 16-bit indices address (valid: a horizon with "
                          "fewer than 65536 nonzeros in K)")
    parts = [
        _matrix("DR_MPC_A", np.asarray(b.view(F.MODEL_A)), "prediction model x+ = A x + B w "
                "(ZOH double integrators, x = (theta, thetadot))"),
        _matrix("DR_MPC_B", np.asarray(b.view(F.MODEL_B)), "input matrix (w: rad/s^2)"),
        _matrix("DR_MPC_L", np.asarray(b.view(F.KALMAN_GAIN)), "steady-state Kalman gain of "
                "s = (x, d) on the innovation of (theta, thetadot)") if ctrl.offset_free else "",
        _matrix("DR_MPC_RINV", rinv, "R^-1, Hessian H = R'R of the condensed QP (upper "
                "triangular)"),
        _matrix("DR_MPC_ROW_LO", np.asarray(b.view(F.ROW_LO)), "lower bound of each "
                "constraint row: torque rows (N m), then rate rows (N m per sample)"),
        _matrix("DR_MPC_ROW_HI", np.asarray(b.view(F.ROW_HI)), "upper bounds"),
        "/* K' of the unconstrained optimum mu_unc = K p, by rows of K' (entry j of p),"
        " zeros left out:\n   row j has columns DR_MPC_K_COL[DR_MPC_K_START[j] .. "
        "DR_MPC_K_START[j + 1] - 1]. */\n"
        f"static const unsigned short DR_MPC_K_START[{len(start)}] = {{\n{_ints(start)}\n}};\n"
        f"static const unsigned short DR_MPC_K_COL[{max(len(cols), 1)}] = {{\n"
        f"{_ints(cols or [0])}\n}};\n"
        f"static const double DR_MPC_K_VAL[{max(len(vals), 1)}] = {{\n"
        f"{_doubles(vals or [0.0])}\n}};\n",
    ]
    sizes = {"nnz": len(vals), "doubles": 36 + 18 + 54 + n * n + 2 * b.view(F.ROW_LO).size
             + len(vals), "indices": len(start) + len(cols)}
    return "\n".join(parts), sizes
