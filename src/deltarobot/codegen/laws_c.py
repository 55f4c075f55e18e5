"""C source of the four compiled control laws, gains baked in as constants.

The laws of :mod:`deltarobot.control.laws` (PID, PD plus gravity, computed torque with
a PD or PID outer loop, Lyapunov PD), specialised when the code is generated to the
chosen law and the Python controller's settings (its parameter vector, read from
``controller.kernel_args``): error ``e = q_ref[0] - theta``, error rate
``qd_ref[0] - thetadot`` through the first-order low-pass of the derivative path,
feed-forward terms ``lead`` samples ahead (linear interpolation in the reference
window), the model's friction at the reference speed, and conditional integration
(anti-windup) against the drive's torque limit.
"""

from __future__ import annotations

import math

import numpy as np

from ..control.classical import LawController
from ..control.laws import (
    CP_ALPHA,
    CP_FEEDFORWARD,
    CP_KD,
    CP_KI,
    CP_KP,
    CP_LEAD,
    CP_TS,
    CP_UMAX,
    KIND_CT,
    KIND_LYAPUNOV,
    KIND_PDG,
    KIND_PID,
)
from ..errors import ConfigError
from .constants import Constant

__all__ = ["FRICTION_C", "LawSpec", "law_spec"]

_GAIN_UNITS = {  # (kp, ki, kd) units: computed torque's outer loop acts on acceleration
    KIND_CT: ("1/s^2", "1/s^3", "1/s"),
}
_TORQUE_UNITS = ("N m/rad", "N m/(rad s)", "N m s/rad")

_STRUCT = r"""
/* State of the controller: clear it with dr_controller_init before the first step. */
typedef struct {
    double integral[3]; /* integral of the error times ki, @IUNIT@ */
    double rate[3];     /* filtered error rate, rad/s */
    int started;        /* 0 until the first step */
} dr_controller_t;
"""


class LawSpec:
    """What the emitter needs of one Python law controller.

    Attributes
    ----------
    kind : int
        ``KIND_*`` of :mod:`deltarobot.control.laws`.
    rows : int
        Reference rows the step reads (``controller.preview + 1``).
    constants : list of Constant
        The gains and options as C constants.
    struct : str
        The C declaration of ``dr_controller_t`` (for the header).
    code : str
        ``dr_controller_init`` and ``dr_controller_step`` (for the .c file).
    description : str
        One line naming the law and its settings.
    api : str
        Prototypes beyond dr_controller_init / dr_controller_step (for the header).
    sizes : dict
        Sizes of the generated data (the MPC's matrices), for the README.
    """

    def __init__(self, kind: int, rows: int, constants: list[Constant], struct: str,
                 code: str, description: str, api: str = "",
                 sizes: dict[str, int] | None = None) -> None:
        self.kind = kind
        self.rows = rows
        self.constants = constants
        self.struct = struct
        self.code = code
        self.description = description
        self.api = api
        self.sizes = dict(sizes or {})


def _ahead(name: str, i0: int, last: int, axis: str) -> str:
    """C expression of row `lead` of reference `name`, component `axis`."""
    if i0 >= last:
        return f"{name}[{3 * last} + {axis}]"
    return (f"(DR_LEAD_G * {name}[{3 * i0} + {axis}] + "
            f"DR_LEAD_F * {name}[{3 * (i0 + 1)} + {axis}])")


def law_spec(ctrl: LawController) -> LawSpec:
    """The C of `ctrl`'s law with its gains and options (see the module docstring).

    Raises
    ------
    ConfigError
        If `ctrl` is not one of the four compiled laws.
    """
    kind, cp, _ = ctrl.kernel_args
    if kind not in (KIND_PID, KIND_PDG, KIND_CT, KIND_LYAPUNOV):
        raise ConfigError(f"controller kind {kind!r} has no C emitter; valid: pid, "
                          "pd-gravity, computed-torque, lyapunov-pd")
    cp = np.asarray(cp, dtype=np.float64)
    kp, ki, kd = (tuple(float(v) for v in cp[a:a + 3]) for a in (CP_KP, CP_KI, CP_KD))
    alpha, umax, ts, ff, lead = (float(cp[i]) for i in (CP_ALPHA, CP_UMAX, CP_TS,
                                                         CP_FEEDFORWARD, CP_LEAD))
    rows = int(ctrl.preview) + 1
    i0 = int(math.floor(lead))
    last = rows - 1
    f = lead - i0
    units = _GAIN_UNITS.get(kind, _TORQUE_UNITS)
    src = f"the Python {type(ctrl).__name__}"
    consts = [
        Constant("DR_KP", kp, units[0], f"proportional gain of {src}"),
        Constant("DR_KI", ki, units[1], f"integral gain of {src}"),
        Constant("DR_KD", kd, units[2], f"derivative gain of {src}"),
        Constant("DR_ALPHA", alpha, "1", "derivative filter, 1 - exp(-ts / tf) (1: none)"),
        Constant("DR_UMAX", umax, "N m", "drive torque limit ([limits] torque_max), for "
                 "the anti-windup"),
        Constant("DR_TS", ts, "s", "sample period"),
        Constant("DR_LEAD_F", f, "1", f"feed-forward lead {lead!r} samples: weight of row "
                 f"{i0 + 1}"),
        Constant("DR_LEAD_G", 1.0 - f, "1", f"weight of row {i0}"),
    ]
    integral = any(v != 0.0 for v in ki)
    lines: list[str] = []
    add = lines.append
    add("void dr_controller_init(dr_controller_t *c)")
    add("{")
    add("    int i;")
    add("    for (i = 0; i < 3; ++i) {")
    add("        c->integral[i] = 0.0;")
    add("        c->rate[i] = 0.0;")
    add("    }")
    add("    c->started = 0;")
    add("}")
    add("")
    add("int dr_controller_step(dr_controller_t *c, const double theta[3], "
        "const double thetadot[3],")
    add("                       const double *q_ref, const double *qd_ref, "
        "const double *qdd_ref, double tau[3])")
    add("{")
    add("    double e[3], f[3], u[3];")
    add("    int i;")
    needs_model = not (kind == KIND_PID and ff == 0.0)
    want_h = kind in (KIND_CT, KIND_LYAPUNOV)
    if needs_model:
        add("    double m[6], g[3];")
    if want_h:
        add("    double h[3], v[3], vd[3];")
    if kind == KIND_LYAPUNOV:
        add("    double qa[3], qda[3];")
    if needs_model:
        add("    int st;")
    if not want_h:
        add("    (void)qdd_ref;")
    add("    for (i = 0; i < 3; ++i) {")
    add("        const double r = qd_ref[i] - thetadot[i];")
    if alpha >= 1.0:
        add("        c->rate[i] = r;")
    else:
        add("        c->rate[i] = c->started ? c->rate[i] + DR_ALPHA * (r - c->rate[i]) : r;")
    add("    }")
    add("    c->started = 1;")
    add("    for (i = 0; i < 3; ++i) {")
    add("        e[i] = q_ref[i] - theta[i];")
    if integral:
        add("        f[i] = DR_KP[i] * e[i] + DR_KD[i] * c->rate[i] + c->integral[i];")
    else:
        add("        f[i] = DR_KP[i] * e[i] + DR_KD[i] * c->rate[i];")
    add("    }")
    if not needs_model:
        add("    for (i = 0; i < 3; ++i) {")
        add("        u[i] = f[i];")
        add("    }")
    elif not want_h:
        add("    st = dr__model(theta, 0, m, g, 0);")
        add("    if (st != DR_ST_OK) {")
        add("        return st;")
        add("    }")
        add("    for (i = 0; i < 3; ++i) {")
        add("        u[i] = g[i] + f[i];")
        add("    }")
    else:
        add("    for (i = 0; i < 3; ++i) {")
        if kind == KIND_LYAPUNOV:
            add(f"        qa[i] = {_ahead('q_ref', i0, last, 'i')};")
            add(f"        qda[i] = {_ahead('qd_ref', i0, last, 'i')};")
        add(f"        vd[i] = {_ahead('qd_ref', i0, last, 'i')};")
        add(f"        v[i] = {_ahead('qdd_ref', i0, last, 'i')};")
        if kind == KIND_CT:
            add("        v[i] += f[i];")
        add("    }")
        if kind == KIND_CT:
            add("    st = dr__model(theta, thetadot, m, g, h);")
        else:
            add("    st = dr__model(qa, qda, m, g, h);")
        add("    if (st != DR_ST_OK) {")
        add("        return st;")
        add("    }")
        extra = " + f[{i}]" if kind == KIND_LYAPUNOV else ""
        rowsm = (("m[0]", "m[3]", "m[4]"), ("m[3]", "m[1]", "m[5]"), ("m[4]", "m[5]", "m[2]"))
        for i, (a, b, cc) in enumerate(rowsm):
            add(f"    u[{i}] = {a} * v[0] + {b} * v[1] + {cc} * v[2] + h[{i}] + g[{i}] "
                f"+ dr__friction(vd[{i}]){extra.format(i=i)};")
    add("    for (i = 0; i < 3; ++i) {")
    add("        tau[i] = u[i];")
    if integral:
        add("        /* integrate unless saturated in the direction the error pushes */")
        add("        if (!(dr__abs(u[i]) >= DR_UMAX && u[i] * e[i] > 0.0)) {")
        add("            c->integral[i] += DR_KI[i] * e[i] * DR_TS;")
        add("        }")
    add("    }")
    add("    return DR_ST_OK;")
    add("}")
    code = "\n".join(lines) + "\n"
    if want_h:
        code = FRICTION_C + code
    code = _ABS + code if integral else code
    iunit = "rad/s^2" if kind == KIND_CT else "N m"
    desc = _describe(ctrl, kind, lead, ff)
    return LawSpec(kind, rows, consts, _STRUCT.replace("@IUNIT@", iunit), code, desc)


_ABS = r"""
static double dr__abs(double x)
{
    return x < 0.0 ? -x : x;
}
"""

FRICTION_C = r"""
/* Friction torque of one joint at speed w (rad/s), N m: viscous plus Coulomb, sgn
   smoothed as tanh(w / eps) (exactly +/-1 in double beyond |w / eps| = 19.1). */
static double dr__friction(double w)
{
    const double x = w / DR_EPS;
    double sx;
    if (x > 19.1) {
        sx = 1.0;
    } else if (x < -19.1) {
        sx = -1.0;
    } else {
        sx = tanh(x);
    }
    return DR_FV * w + DR_FC * sx;
}
"""


def _describe(ctrl: LawController, kind: int, lead: float, ff: float) -> str:
    names = {KIND_PID: "independent-joint PID (3.16)" + (" with gravity feed-forward"
                                                         if ff else ""),
             KIND_PDG: "PD plus gravity (3.19)",
             KIND_CT: f"computed torque (3.13), {getattr(ctrl, 'outer', 'pid')} outer loop",
             KIND_LYAPUNOV: "Lyapunov PD with feed-forward (3.22)"}
    text = f"{ctrl.name}: {names[kind]}"
    if kind in (KIND_CT, KIND_LYAPUNOV):
        text += f", feed-forward {lead:g} samples ahead"
    return text
