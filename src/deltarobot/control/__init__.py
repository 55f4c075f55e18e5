"""Controllers: one module each, sharing the :class:`~.base.Controller` protocol.

The registry of controller names lives here, and only here. A name is one of

- a built-in: ``pid``, ``pd-gravity``, ``computed-torque``, ``lyapunov-pd``, ``mpc``,
  ``adaptive``;
- a name a package registers in the entry-point group ``deltarobot.controllers``
  (``[project.entry-points."deltarobot.controllers"] my-law = "mypkg.control:MyLaw"``);
- ``"module:Class"``, a class importable from the running Python (``sys.path``);
- ``"NAME (LABEL)"``: controller NAME under a label of its own (``"pid (tuned)"``: its
  own ``[control.options."pid (tuned)"]`` and results, beside ``pid``).

The class must implement the :class:`~.base.Controller` protocol (subclassing it is the
simple way): built as ``cls(robot, ts, **options)``, with ``name``, ``preview``,
``command``, :meth:`~.base.Controller.compute`, :meth:`~.base.Controller.reset`,
:meth:`~.base.Controller.gains` and :meth:`~.base.Controller.compiled_law` (None: the
closed loop runs it from Python). :func:`make` builds one by name,
:func:`controller_class` resolves a name, :func:`option_names` lists its options.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import re
import sys
from importlib.metadata import entry_points
from typing import TYPE_CHECKING, Any, cast

from ..errors import InputError
from ..robot import DeltaRobot
from .adaptive import Adaptive
from .base import CompiledLaw, Controller, default_bandwidth, nominal_inertia
from .computed_torque import ComputedTorque
from .ilc import ILC
from .lyapunov_pd import LyapunovPD
from .pd_gravity import PDGravity
from .pid import PID

if TYPE_CHECKING:
    from .mpc import MPC

__all__ = ["CONTROLLERS", "ENTRY_POINT_GROUP", "ILC", "Adaptive", "CompiledLaw",
           "ComputedTorque", "Controller", "LyapunovPD", "MPC", "PDGravity", "PID",
           "controller_class", "controller_names", "default_bandwidth", "make", "nominal_inertia",
           "option_names"]

#: The built-in controllers' names (CLI and metrics keys), in the default order
CONTROLLERS = ("pid", "pd-gravity", "computed-torque", "lyapunov-pd", "mpc", "adaptive")
#: The entry-point group through which packages register controller names
ENTRY_POINT_GROUP = "deltarobot.controllers"
#: What the closed loop and the reports use of a controller class
PROTOCOL = ("name", "preview", "command", "compute", "reset", "gains", "compiled_law")

_BUILTIN: dict[str, str] = {"pid": "PID", "pd-gravity": "PDGravity",
                            "computed-torque": "ComputedTorque", "lyapunov-pd": "LyapunovPD",
                            "mpc": "MPC", "adaptive": "Adaptive", "ilc": "ILC"}


def __getattr__(name: str) -> Any:
    if name == "MPC":
        from .mpc import MPC

        return MPC
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _registered() -> dict[str, Any]:
    """Entry points of :data:`ENTRY_POINT_GROUP` by name (not loaded)."""
    return _registered_on(tuple(sys.path))


@functools.lru_cache(maxsize=8)
def _registered_on(path: tuple[str, ...]) -> dict[str, Any]:
    # importlib.metadata reads the dist-info folders on sys.path: ~20 ms a scan, which a
    # sweep would pay for every sample's scenario; the same sys.path gives the same answer
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def controller_names() -> tuple[str, ...]:
    """The built-in names, then the names packages register (``module:Class`` names
    are valid too, without being listed)."""
    extra = sorted(n for n in _registered() if n not in _BUILTIN)
    return CONTROLLERS + tuple(n for n in _BUILTIN if n not in CONTROLLERS) + tuple(extra)


def _valid_text() -> str:
    return (", ".join(controller_names())
            + ", or 'module:Class' (a Controller class importable from sys.path)")


def controller_class(name: str) -> type[Controller]:
    """The class a controller name stands for (see the module doc).

    Raises
    ------
    InputError
        Naming `name` and what is valid: an unknown name, a module that cannot be
        imported, a missing class, or a class that does not implement the protocol.
    """
    if not isinstance(name, str) or not name:
        raise InputError(f"controller {name!r}; valid: {_valid_text()}")
    if name in _BUILTIN:
        return globals()[_BUILTIN[name]] if name != "mpc" else __getattr__("MPC")
    registered = _registered()
    if name in registered:
        try:
            cls = registered[name].load()
        except Exception as exc:  # noqa: BLE001 - a broken plug-in is named, not fatal
            raise InputError(f"controller {name!r} (entry point {registered[name].value!r} "
                             f"of {ENTRY_POINT_GROUP}) cannot be loaded: "
                             f"{type(exc).__name__}: {exc}") from None
        return _checked(cls, name)
    labelled = re.fullmatch(r"(.+?) \(([^()]+)\)", name)
    if labelled:  # "pid (tuned)": pid under its own label (options, results)
        return controller_class(labelled[1])
    module, sep, attr = name.partition(":")
    if not sep or not module or not attr:
        raise InputError(f"unknown controller {name!r}; valid: {_valid_text()}")
    try:
        mod = importlib.import_module(module)
    except Exception as exc:  # noqa: BLE001 - the import error is reported with the name
        raise InputError(f"controller {name!r}: module {module!r} cannot be imported "
                         f"({type(exc).__name__}: {exc}); valid: {_valid_text()}") from None
    obj: Any = mod
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise InputError(f"controller {name!r}: module {module!r} has no {attr!r}")
        obj = getattr(obj, part)
    return _checked(obj, name)


def _checked(cls: Any, name: str) -> type[Controller]:
    if not inspect.isclass(cls):
        raise InputError(f"controller {name!r} is a {type(cls).__name__}, not a class; valid: "
                         "a class implementing deltarobot.control.Controller")
    missing = [m for m in PROTOCOL if not hasattr(cls, m)]
    if missing:
        raise InputError(f"controller {name!r} ({cls.__module__}.{cls.__qualname__}) lacks "
                         f"{', '.join(missing)} of the Controller protocol (subclass "
                         "deltarobot.control.Controller to inherit the defaults)")
    return cast("type[Controller]", cls)


def option_names(name: str) -> tuple[str, ...]:
    """The keyword options of controller `name` (its constructor's keyword-only
    parameters, after robot and ts)."""
    params = inspect.signature(controller_class(name).__init__).parameters
    return tuple(p for p, par in params.items() if par.kind is inspect.Parameter.KEYWORD_ONLY)


def make(name: str, robot: DeltaRobot, ts: float = 1e-3, **options: Any) -> Controller:
    """Build the controller called `name` (see the module doc) with its options.

    Raises
    ------
    InputError
        An unknown name or an option the controller does not take (naming it and
        the valid options).
    """
    cls = controller_class(name)
    try:
        return cls(robot, ts, **options)
    except TypeError as exc:
        raise InputError(f"controller {name!r}: {exc}; valid options: "
                         f"{', '.join(option_names(name)) or 'none'}") from None


ILC.factory = staticmethod(make)  # the learning controller builds its inner one by name
