"""Assemble the generated C (header, source, harness) and write the folder.

``generate(robot, controller, out)`` writes, for a robot ``R`` and controller ``C``
(names made C-safe)::

    R_C.h          the API: kinematics, dynamics, controller (a law or the MPC),
                   speed estimator
    R_C.c          the implementation, the parameters as static const double
    R_C_harness.c  batch and timing loops for tests (ctypes), no main
    Makefile       a static and a shared library, gcc -std=c99 -O2 -Wall -Wextra -Werror
    README.md      how to call it from a 1 kHz interrupt

The code is plain C99: no heap, no global mutable state (the caller owns the state
structs), and of the C library only sqrt, atan2, sin, cos and tanh.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import __version__
from ..control import make
from ..control.base import Controller
from ..control.classical import LawController
from ..control.mpc import MPC
from ..errors import ConfigError, InputError
from ..robot import P_EXACT, DeltaRobot, load_robot
from ..sensors import SensorModel
from .buildfiles import makefile, readme
from .constants import Constant, declare, robot_constants
from .dynamics_c import dynamics_c
from .estimator_c import ESTIMATOR_STRUCT, estimator_c
from .harness_c import harness_c
from .kinematics_c import KINEMATICS_C, POSE_TYPE_C
from .laws_c import LawSpec, law_spec
from .mpc_c import mpc_spec
from .mpc_data import check_options

__all__ = ["COMPILED_LAWS", "CONTROLLERS", "GeneratedCode", "generate"]

#: The classical laws with a C emitter.
COMPILED_LAWS = ("pid", "pd-gravity", "computed-torque", "lyapunov-pd")
#: Controller names with a C emitter (the laws and the MPC).
CONTROLLERS = (*COMPILED_LAWS, "mpc")

#: The FK case tolerances of deltarobot.kinematics.forward (relative to lb^2).
_TANGENT_TOL = 1e-14
_COLLINEAR_TOL = 1e-12

_STATUS = r"""
/* Status codes (dr_forward, dr_model, dr_controller_step). */
#define DR_ST_OK 0
#define DR_ST_COINCIDENT 3  /* the elbows' sphere centres coincide or are collinear */
#define DR_ST_NO_SOLUTION 4 /* the lower arms cannot meet: the pose does not assemble */
#define DR_ST_SINGULAR 5    /* det Jx = 0 (parallel singularity): J and M undefined */
#define DR_ST_NONFINITE 7   /* an input is NaN or infinite */
"""

_API = r"""
/* Inverse kinematics, elbow-out branch: platform centre p (m) -> actuator angles theta
   (rad, positive downward). Returns 0, or the number 1-3 of the first arm that cannot
   reach p or would need an angle outside [DR_THETA_MIN_RAD, DR_THETA_MAX_RAD]. */
int dr_inverse(const double p[3], double theta[3]);

/* Forward kinematics: theta (rad) -> platform centre p (m), the solution below.
   Returns 0, or DR_ST_COINCIDENT / DR_ST_NO_SOLUTION (p is NaN) when no single
   assembly exists. */
int dr_forward(const double theta[3], double p[3]);

/* Manipulator Jacobian, row major: pdot = J thetadot (m/rad). NaN where the pose does
   not assemble or is singular. */
void dr_jacobian(const double theta[3], double J[9]);

/* Holding torque G(theta), N m (the torque that keeps the robot still). */
void dr_gravity(const double theta[3], double tau[3]);

/* Joint-space mass matrix M(theta), row major, kg m^2 (rotor inertia included). */
void dr_mass_matrix(const double theta[3], double M[9]);

/* M (row major), h = V(theta, thetadot) thetadot (N m) and G (N m) in one evaluation.
   Returns DR_ST_* (outputs written only on DR_ST_OK). */
int dr_model(const double theta[3], const double thetadot[3], double M[9], double h[3],
             double G[3]);

/* Controller: clear the state, then call dr_controller_step once per sample. */
void dr_controller_init(dr_controller_t *c);

/* One control step. theta, thetadot: measured (rad, rad/s). q_ref, qd_ref, qdd_ref:
   DR_REF_ROWS rows of 3 (row major), row j the reference j samples ahead (rad,
   rad/s, rad/s^2; hold the final value past the end). tau: the joint torque command,
   N m (not clipped: the drive limits it). Returns DR_ST_OK, or the DR_ST_* status of
   a model that cannot be evaluated (tau not written). */
int dr_controller_step(dr_controller_t *c, const double theta[3], const double thetadot[3],
                       const double *q_ref, const double *qd_ref, const double *qdd_ref,
                       double tau[3]);

/* Encoder counts (joint zero at count 0; counts per motor revolution through the
   gearbox) -> joint angles, rad. */
void dr_encoder_angles(const int64_t counts[3], double theta[3]);

/* The angle an encoder reports for the true angle theta: the nearest count (for
   simulation and tests). out may be theta. */
void dr_encoder_quantize(const double theta[3], double out[3]);

/* Speed estimator: clear the state, then one update per sample with the measured
   angles (rad) -> speed estimate thetadot (rad/s). */
void dr_estimator_init(dr_estimator_t *s);
void dr_estimator_update(dr_estimator_t *s, const double theta[3], double thetadot[3]);
"""


@dataclass(frozen=True)
class GeneratedCode:
    """The files of one generated folder.

    Attributes
    ----------
    folder : Path
    name : str
        Base name of the ``.c`` / ``.h`` files and of the libraries.
    header, source, harness, makefile, readme : Path
    rows : int
        Reference rows a control step reads (``DR_REF_ROWS``).
    controller : LawController or MPC
        The Python controller whose law, gains and options were compiled.
    sensors : SensorModel
        The encoder and estimator settings compiled.
    """

    folder: Path
    name: str
    header: Path
    source: Path
    harness: Path
    makefile: Path
    readme: Path
    rows: int
    controller: Controller
    sensors: SensorModel
    spec: LawSpec

    @property
    def shared_library(self) -> Path:
        """Path of the shared library ``make`` builds (test harness included)."""
        return self.folder / f"lib{self.name}.so"

    @property
    def static_library(self) -> Path:
        """Path of the static library ``make`` builds (no harness)."""
        return self.folder / f"lib{self.name}.a"


def c_name(robot: str, controller: str) -> str:
    """The C-safe base name of the files for `robot` and `controller`."""
    s = re.sub(r"[^0-9A-Za-z]+", "_", f"{robot}_{controller}").strip("_").lower()
    return s if s and not s[0].isdigit() else f"dr_{s}"


def _controller(robot: DeltaRobot, controller: Any, ts: float,
                options: dict[str, Any]) -> LawController | MPC:
    if isinstance(controller, LawController | MPC):
        if options:
            raise InputError("options apply to a controller given by name, not to a "
                             f"{type(controller).__name__} instance")
        return controller
    if not isinstance(controller, str):
        raise InputError(f"controller = {controller!r}; valid: one of "
                         f"{', '.join(CONTROLLERS)} or such a controller object")
    if controller not in CONTROLLERS:
        raise ConfigError(f"controller {controller!r} has no C generator; valid: "
                          f"{', '.join(CONTROLLERS)}")
    if controller == "mpc":
        check_options(options)  # before the design: the error alone, fast
    try:
        ctrl = make(controller, robot, ts, **options)
    except (ValueError, TypeError) as exc:
        raise ConfigError(str(exc)) from None
    assert isinstance(ctrl, LawController | MPC)
    return ctrl


def generate(robot: DeltaRobot | str, controller: Any = "computed-torque",
             out: str | Path = ".", *, ts: float = 1e-3, sensors: SensorModel | None = None,
             **options: Any) -> GeneratedCode:
    """Write the C99 code of `robot`'s model and `controller` into the folder `out`.

    Parameters
    ----------
    robot : DeltaRobot or str
        The controller's model of the robot (a preset name or robot file is loaded).
    controller : str, LawController or MPC
        ``"pid"``, ``"pd-gravity"``, ``"computed-torque"``, ``"lyapunov-pd"`` or
        ``"mpc"`` (built with ``options``, as :func:`deltarobot.control.make` does),
        or such a controller already built: its gains, options and (MPC) designed
        matrices are compiled in. The MPC's C supports the feedback-linearized model
        with the own LDP solver, any horizon and compute delay, the offset-free
        estimator, the friction feed-forward, the disturbance observer (``dob``) and
        the torque-rate limit; not ``state_bounds``, ``model="linearized"`` or another
        solver.
    out : path
        Folder to write (created).
    ts : float
        Sample period, s (when the controller is given by name).
    sensors : SensorModel, optional
        Encoder resolution and speed estimator (default: the simulation's default,
        20-bit motor-side encoders, ``"bdf2"``, no filter). Its noise and delay
        describe a simulated plant and are not compiled.
    **options
        Controller options (``outer="pd"``, ``wn=...``, ``kp=...``, ``lead=...``;
        for the MPC ``horizon``, ``delay``, ``du_max``, ...).

    Returns
    -------
    GeneratedCode

    Raises
    ------
    ConfigError
        An unknown controller or option, an MPC option the C does not support, or a
        robot the C cannot express (Stribeck friction).
    """
    if not (isinstance(ts, int | float) and math.isfinite(ts) and ts > 0):
        raise InputError(f"ts = {ts!r} s; valid: a positive number of seconds")
    rob = load_robot(robot) if isinstance(robot, str) else robot
    ctrl = _controller(rob, controller, float(ts), options)
    rob = ctrl.robot
    sens = sensors if sensors is not None else SensorModel()
    spec = mpc_spec(ctrl) if isinstance(ctrl, MPC) else law_spec(ctrl)
    name = c_name(rob.name, ctrl.name + ("-pd" if getattr(ctrl, "outer", "") == "pd" else ""))
    header, source = _sources(rob, ctrl, spec, sens, name)
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {
        "header": folder / f"{name}.h", "source": folder / f"{name}.c",
        "harness": folder / f"{name}_harness.c", "makefile": folder / "Makefile",
        "readme": folder / "README.md",
    }
    paths["header"].write_text(header)
    paths["source"].write_text(source)
    paths["harness"].write_text(harness_c(name, mpc=isinstance(ctrl, MPC)))
    paths["makefile"].write_text(makefile(name))
    paths["readme"].write_text(readme(name, rob, spec, sens, ctrl.ts))
    return GeneratedCode(folder, name, paths["header"], paths["source"], paths["harness"],
                         paths["makefile"], paths["readme"], spec.rows, ctrl, sens, spec)


def _banner(rob: DeltaRobot, ctrl: Controller, spec: LawSpec, sens: SensorModel) -> str:
    rod = "exact" if rob.packed[P_EXACT] != 0.0 else "lumped"
    enc = (f"{sens.encoder_bits} bits per motor revolution" if sens.encoder_bits
           else "ideal (no quantization)")
    lp = (f"low-pass {sens.velocity_cutoff:g} Hz" if sens.velocity_cutoff is not None
          else "no low-pass")
    return (f"Generated by deltarobot {__version__} (deltarobot codegen): do not edit.\n"
            f"Robot {rob.name!r} ({rob.source}), {rod} rod model,"
            f" payload {rob.masses.payload:g} kg.\n"
            f"Controller {spec.description}; sample period {ctrl.ts:g} s.\n"
            f"Encoders: {enc}; speed estimate {sens.velocity!r}, {lp}.\n"
            "SI units: m, rad, s, kg, N m.")


def _sources(rob: DeltaRobot, ctrl: Controller, spec: LawSpec, sens: SensorModel,
             name: str) -> tuple[str, str]:
    guard = f"DR_{name.upper()}_H"
    banner = _banner(rob, ctrl, spec, sens)
    comment = "/* " + banner.replace("\n", "\n   ") + " */\n"
    header = "\n".join([
        comment, f"#ifndef {guard}", f"#define {guard}", "", "#include <stdint.h>", "",
        "#ifdef __cplusplus", 'extern "C" {', "#endif", "",
        f"#define DR_REF_ROWS {spec.rows} /* reference rows a control step reads */",
        f"#define DR_TS_S {ctrl.ts!r} /* sample period the gains were made for, s */",
        f"#define DR_THETA_MIN_RAD ({rob.limits.theta_min!r}) /* [limits] theta_min */",
        f"#define DR_THETA_MAX_RAD ({rob.limits.theta_max!r}) /* [limits] theta_max */",
        _STATUS, spec.struct, ESTIMATOR_STRUCT, _API, spec.api, "#ifdef __cplusplus", "}",
        "#endif", "",
        f"#endif /* {guard} */", ""])
    exact = rob.packed[P_EXACT] != 0.0
    est_consts, est_code = estimator_c(rob, sens, ctrl.ts)
    body = (POSE_TYPE_C + KINEMATICS_C + dynamics_c(bool(exact)) + spec.code + est_code)
    consts: list[Constant] = [
        Constant("DR_PI", math.pi, "rad", "pi"),
        Constant("DR_TANGENT_TOL", _TANGENT_TOL, "1", "FK: |h^2| <= tol lb^2 is a tangent "
                 "(one solution)"),
        Constant("DR_COLLINEAR_TOL", _COLLINEAR_TOL, "1", "FK: |a x b| <= tol |a| |b| is "
                 "collinear"),
        *robot_constants(rob), *spec.constants, *est_consts]
    source = "\n".join([
        comment, f'#include "{name}.h"', "", "#include <math.h>", "",
        "/* Parameters (value; unit; source). */", declare(consts, body), body])
    return header, source
