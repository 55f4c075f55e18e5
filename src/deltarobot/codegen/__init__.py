"""Generated C99 of the robot's model and a controller, for a drive or microcontroller.

``deltarobot codegen --robot NAME --controller NAME -o DIR`` (or :func:`generate`)
writes one ``.c`` and one ``.h`` with the kinematics (``dr_inverse``, ``dr_forward``,
``dr_jacobian``), the dynamics (``dr_gravity``, ``dr_mass_matrix``, ``dr_model``),
the chosen controller (``dr_controller_init`` / ``dr_controller_step``: a classical
law, or the MPC with its LDP solver, :mod:`.mpc_c`) and the speed estimator of the
simulation, plus a ctypes test harness, a Makefile and a README. :mod:`.binding`
loads the built library and runs it as a :class:`~deltarobot.control.Controller`;
:mod:`.mpc_timing` times the MPC step.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .generator import COMPILED_LAWS, GeneratedCode, c_name, generate

__all__ = ["COMPILED_LAWS", "GeneratedCode", "c_name", "generate"]


def __getattr__(name: str) -> Any:
    # imported on first use: the CLI mounts this package's command without loading the
    # models and compiled kernels
    if name in __all__:
        from . import generator

        return getattr(generator, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
