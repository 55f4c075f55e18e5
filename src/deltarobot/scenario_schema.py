"""The schema of a scenario file: every section's keys, their types, defaults and limits
(:data:`SCHEMA`), and the check of one value against its key (:func:`check_value`).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .control import CONTROLLERS, controller_class
from .errors import ConfigError, DeltaError

__all__ = ["SCHEMA", "check_value"]

_INF = math.inf


@dataclass(frozen=True)
class _K:
    """One key of the schema: its type, default, limits or choices, and a short doc."""
    kind: Any  # type or tuple of types; "list3" for a 3-vector; "list" for a list
    default: Any = None
    lo: float = -_INF
    hi: float = _INF
    choices: tuple[Any, ...] = ()
    doc: str = ""
    required: bool = False

    def describe(self) -> str:
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind in (int, float):
            return f"a number in [{self.lo:g}, {self.hi:g}]"
        if self.kind == "list3":
            return "3 numbers"
        if self.kind is str:
            return "text"
        if self.kind is bool:
            return "true or false"
        if self.kind == "controllers":
            return "a list of controller names: " + ", ".join(CONTROLLERS) + ", a name " \
                "registered in the entry points deltarobot.controllers, or 'module:Class'"
        return str(self.kind)


SCHEMA: dict[str, dict[str, _K]] = {
    "": {
        "name": _K(str, "scenario"),
        "description": _K(str, ""),
        "seed": _K(int, 0, 0, 2**63 - 1, doc="seeds every random draw of the run"),
    },
    "robot": {
        "preset": _K(str, None, doc="a preset name (deltarobot robots)"),
        "file": _K(str, None, doc="a robot TOML file, relative to the scenario file"),
        "payload": _K(float, 0.0, 0.0, 1e3, doc="kg, carried by the platform"),
    },
    "model": {
        "payload": _K(float, None, 0.0, 1e3, doc="kg the controllers assume (default: true)"),
        "friction_scale": _K(float, 1.0, 0.0, 10.0, doc="model friction / plant friction"),
        "rod_model": _K(str, None, choices=("lumped", "exact"),
                        doc="the controllers' rod model (default: the robot's)"),
    },
    "trajectory": {
        "kind": _K(str, "pick-place",
                   choices=("pick-place", "circle", "cubic-via", "csv", "samples")),
        "cycle_time": _K(float, 0.40, 0.01, 100.0, doc="s, pick-place: one cycle"),
        "cycles": _K(int, 3, 1, 1000, doc="pick-place: cycles in a row"),
        "height": _K(float, 0.025, 1e-4, 2.0, doc="m, pick-place rise"),
        "width": _K(float, 0.305, 1e-4, 5.0, doc="m, pick-place span"),
        "corners": _K(str, "overlap", choices=("overlap", "clothoid")),
        "centre": _K("list3", None, doc="m, centre of the motion (default: usable cylinder)"),
        "radius": _K(float, 0.1, 1e-4, 5.0, doc="m, circle radius"),
        "duration": _K(float, 1.0, 0.01, 1000.0, doc="s, circle period"),
        "times": _K("list", None, doc="s, cubic-via: increasing times"),
        "points": _K("list", None, doc="m, cubic-via: one [x, y, z] per time"),
        "file": _K(str, None, doc="csv: columns t, x, y, z (s, m); samples: a CSV with a "
                   "header naming its columns, or .npz (deltarobot.trajectory.samples)"),
        "hold": _K(float, 0.2, 0.0, 100.0, doc="s at rest after the motion"),
        "check_feasible": _K(bool, True, doc="check torque, speed and voltage limits first"),
        "margin": _K(float, 0.0, 0.0, 0.99, doc="torque margin of the feasibility check"),
    },
    "plant": {
        "kind": _K(str, "mujoco", choices=("mujoco", "model")),
        "dt": _K(float, 1e-4, 1e-6, 1e-2, doc="s, physics step (MuJoCo)"),
        "integrator": _K(str, "RK4", choices=("RK4", "Euler", "implicitfast", "implicit"),
                         doc="MuJoCo's integrator (RK4: fourth order; the others are "
                         "first order)"),
        "input": _K(str, "torque", choices=("torque",), doc="drive input"),
    },
    "control": {
        "ts": _K(float, 1e-3, 1e-5, 0.1, doc="s, controller sample period"),
        "compute_delay": _K(int, 1, 0, 100, doc="samples from measurement to the drive"),
        "controllers": _K("controllers", list(CONTROLLERS),
                          doc="controller names (see deltarobot.control)"),
        "options": _K(dict, {}, doc="per-controller options, [control.options.NAME]"),
    },
    "sensors": {
        "encoder_bits": _K(int, 20, 1, 40, doc="counts per motor revolution = 2^bits"),
        "noise": _K(float, 0.0, 0.0, 1.0, doc="rad, joint-angle noise std"),
        "delay": _K(int, 0, 0, 1000, doc="samples, measurement delay"),
        "velocity": _K(str, "bdf2", choices=("bdf2", "backward")),
        "velocity_cutoff": _K(float, None, 1e-3, 1e6, doc="Hz, speed low-pass (none)"),
    },
    "disturbance": {
        "force": _K("list3", [0.0, 0.0, 0.0], doc="N on the platform, base frame"),
    },
}


def _controller_name(name: Any, source: str, key: str) -> str:
    """`name` if it names a controller (its class resolves), else a ConfigError."""
    try:
        controller_class(name)
    except DeltaError as exc:
        raise ConfigError(f"has {name!r}, which is not valid: {exc}", source=source,
                          key=key) from None
    return str(name)


def check_value(spec: _K, value: Any, source: str, key: str) -> Any:
    """`value` of scenario key `key` checked (and normalized) against its `spec`; a
    ConfigError naming `source`, the key, the value and what is valid otherwise."""
    def bad(why: str) -> ConfigError:
        return ConfigError(f"= {value!r} {why}; valid: {spec.describe()}", source=source, key=key)

    if value is None and spec.default is None:  # "not set" (a dict round trip; TOML has none)
        return None
    if spec.kind is bool:
        if not isinstance(value, bool):
            raise bad("is not true/false")
        return value
    if spec.kind in (int, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad("is not a number")
        if spec.kind is int and not isinstance(value, int):
            raise bad("is not a whole number")
        if not (math.isfinite(value) and spec.lo <= value <= spec.hi):
            raise bad("is out of range")
        return spec.kind(value)
    if spec.kind is str:
        if not isinstance(value, str):
            raise bad("is not text")
        if spec.choices and value not in spec.choices:
            raise bad("is not valid")
        return value
    if spec.kind == "list3":
        if not (isinstance(value, list) and len(value) == 3
                and all(isinstance(v, int | float) and not isinstance(v, bool)
                        and math.isfinite(v) for v in value)):
            raise bad("is not 3 finite numbers")
        return [float(v) for v in value]
    if spec.kind == "list":
        if not isinstance(value, list):
            raise bad("is not a list")
        return list(value)
    if spec.kind == "controllers":
        if not isinstance(value, list):
            raise bad("is not a list")
        for v in value:
            _controller_name(v, source, key)
        if not value:
            raise ConfigError("is empty; name at least one controller", source=source,
                              key=key)
        if len(set(value)) != len(value):
            raise ConfigError(f"= {value!r} names a controller twice", source=source,
                              key=key)
        return list(value)
    if spec.kind is dict:
        if not isinstance(value, Mapping):
            raise bad("is not a table")
        return copy.deepcopy(dict(value))
    raise AssertionError(spec.kind)
