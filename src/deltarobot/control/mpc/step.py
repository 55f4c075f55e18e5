"""The MPC's whole step as one compiled call: prepare, the QP by the own LDP solver, the
command (``solver="ldp"``).

:func:`mpc_step` runs :func:`.kernels.prepare`; when a constraint is active,
:func:`solve_with_ldp` finishes it with :func:`.ldp.solve_staged` (the working-set
loop of :meth:`MPC.solve_prepared <deltarobot.control.mpc.MPC.solve_prepared>`, with
:func:`.ldp.solve_ldp` in place of DAQP) on work arrays kept in the controller's
buffers (``LDP_*``), and counts what it did (``STATS``, ``LAST``). So the step needs
nothing but ``(index, reals, ints, sense)``: a compiled closed loop calls it for a
:class:`~deltarobot.control.base.CompiledLaw` of kind :data:`KIND_MPC`
(:meth:`MPC.compiled_law <deltarobot.control.mpc.MPC.compiled_law>`), and
:meth:`MPC.compute` calls the same kernel, so the two give the same commands.
"""

from __future__ import annotations

from numba import njit

from ..base import LOOP_KIND_MIN
from . import layout as F
from .kernels import prepare
from .layout import mat, vec
from .ldp import R_LDP_FAILED, R_LDP_NO_END, solve_staged
from .working_set import FM, R_QP

__all__ = ["C_FALLBACKS", "C_ITERATIONS", "C_QP_SOLVES", "C_SOLVES", "C_STEPS", "KIND_MPC",
           "LDP_ITER_LIMIT", "LDP_PRIMAL_TOL", "L_ACTIVE", "L_ITERATIONS", "L_QP", "L_STATUS",
           "R_LDP_FAILED", "R_LDP_NO_END", "mpc_step", "solve_with_ldp"]

#: The CompiledLaw kind of the MPC step (apart from the classical laws' KIND_* codes).
KIND_MPC = LOOP_KIND_MIN

#: The solver's feasibility tolerance (relative to each row's norm) and iteration
#: limit: DaqpLDP's settings.
LDP_PRIMAL_TOL = 1e-10
LDP_ITER_LIMIT = 2000

#: Entries of the counters STATS (as in MPC.stats) and of LAST (MPC.last)
C_STEPS, C_QP_SOLVES, C_SOLVES, C_ITERATIONS, C_FALLBACKS = 0, 1, 2, 3, 4
L_QP, L_ACTIVE, L_ITERATIONS, L_STATUS = 0, 1, 2, 3


@njit(cache=True, error_model="numpy", fastmath=FM)
def solve_with_ldp(index, reals, ints, sense, out):
    """Finish a step that :func:`.kernels.prepare` left at R_QP with the own LDP
    solver: the command into `out`. Returns R_DONE, R_LDP_FAILED or R_LDP_NO_END;
    updates STATS and LAST."""
    stats = vec(ints, index, F.STATS)
    last = vec(ints, index, F.LAST)
    lam = vec(reals, index, F.LDP_LAM)
    st, solves, iters, fallbacks, ldp_status = solve_staged(
        index, reals, ints, sense, out, vec(reals, index, F.LDP_Z), lam,
        mat(reals, index, F.LDP_FWORK), mat(ints, index, F.LDP_IWORK), LDP_PRIMAL_TOL,
        LDP_ITER_LIMIT)
    stats[C_QP_SOLVES] += 1
    stats[C_SOLVES] += solves
    stats[C_ITERATIONS] += iters
    stats[C_FALLBACKS] += fallbacks
    active = 0
    for j in range(lam.size):
        if lam[j] != 0.0:
            active += 1
    last[L_QP] = 1
    last[L_ACTIVE] = active
    last[L_ITERATIONS] = iters
    last[L_STATUS] = ldp_status
    return st


@njit(cache=True, error_model="numpy", fastmath=FM)
def mpc_step(prm, index, reals, ints, sense, theta, thetadot, qref, qdref, qddref, out):
    """One MPC step: the command (3,), N m, into `out` from the measured `theta`,
    `thetadot` (3,) and the reference windows (preview + 1, 3). Returns R_DONE, an
    error code of :func:`.kernels.prepare` or one of :func:`solve_with_ldp`."""
    stats = vec(ints, index, F.STATS)
    last = vec(ints, index, F.LAST)
    stats[C_STEPS] += 1
    for i in range(4):
        last[i] = 0
    st = prepare(prm, index, reals, ints, theta, thetadot, qref, qdref, qddref, sense, out)
    if st != R_QP:
        return st
    return solve_with_ldp(index, reals, ints, sense, out)
