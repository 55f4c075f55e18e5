"""Linear model predictive control of the three joints (the method: :mod:`.controller`).

Modules, in reading order:

* :mod:`.controller` -- the :class:`MPC` controller (method, options, inspection);
* :mod:`.options` -- validation of its arguments;
* :mod:`.design` -- the offline design (prediction model, LQR terminal cost,
  condensed QP, Kalman filter), numpy and scipy only;
* :mod:`.constraints` -- the table of constraint rows, described once;
* :mod:`.layout` -- the declared buffer layout the compiled step works on;
* :mod:`.kernels` -- the compiled step up to the QP (estimator, prediction, optimum);
* :mod:`.working_set` -- the compiled constraint handling (DAQP's working rows,
  the command);
* :mod:`.osqp_form` -- the sparse QP solved by OSQP;
* :mod:`.ldp` -- the project's own compiled solver of the least-distance QP;
* :mod:`.step` -- the whole step compiled with it (for the compiled closed loop).
"""

from __future__ import annotations

from .controller import MPC, MPCError
from .design import double_integrator, lqr_terminal

__all__ = ["MPC", "MPCError", "double_integrator", "lqr_terminal"]
