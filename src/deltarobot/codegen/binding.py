"""Build a generated folder with ``make`` and call the C through ctypes.

:func:`build` runs the folder's Makefile; :class:`CLibrary` loads the shared library
with the prototypes of the generated API and the harness; :class:`CController` runs
the generated controller step as a :class:`~deltarobot.control.Controller`, so that
``dr.simulate`` can drive a plant with the C code (software in the loop).
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np

from ..control.base import Controller
from ..errors import ConfigError, DeltaError, InputError
from .generator import GeneratedCode

__all__ = ["CController", "CLibrary", "build"]

_D = ctypes.POINTER(ctypes.c_double)
_I = ctypes.POINTER(ctypes.c_int)
_V = ctypes.c_void_p
_L = ctypes.c_long

_PROTOTYPES: dict[str, tuple[Any, list[Any]]] = {
    "dr_inverse": (ctypes.c_int, [_D, _D]),
    "dr_forward": (ctypes.c_int, [_D, _D]),
    "dr_jacobian": (None, [_D, _D]),
    "dr_gravity": (None, [_D, _D]),
    "dr_mass_matrix": (None, [_D, _D]),
    "dr_model": (ctypes.c_int, [_D, _D, _D, _D, _D]),
    "dr_controller_init": (None, [_V]),
    "dr_controller_step": (ctypes.c_int, [_V, _D, _D, _D, _D, _D, _D]),
    "dr_encoder_quantize": (None, [_D, _D]),
    "dr_estimator_init": (None, [_V]),
    "dr_estimator_update": (None, [_V, _D, _D]),
    "dr_h_sizeof_controller": (ctypes.c_size_t, []),
    "dr_h_sizeof_estimator": (ctypes.c_size_t, []),
    "dr_h_rows": (_L, []),
    "dr_h_inverse": (None, [_L, _D, _D, _I]),
    "dr_h_forward": (None, [_L, _D, _D, _I]),
    "dr_h_jacobian": (None, [_L, _D, _D]),
    "dr_h_gravity": (None, [_L, _D, _D]),
    "dr_h_mass_matrix": (None, [_L, _D, _D]),
    "dr_h_model": (None, [_L, _D, _D, _D, _D, _D, _I]),
    "dr_h_bench_inverse": (ctypes.c_double, [_L, _D]),
    "dr_h_bench_step": (ctypes.c_double, [_L, ctypes.c_int, _D, _D, _D, _D, _D, _D]),
    "dr_h_bench_estimator": (ctypes.c_double, [_L, _D, ctypes.c_double]),
}

#: The MPC's functions (present in a library generated for the MPC only).
_MPC_PROTOTYPES: dict[str, tuple[Any, list[Any]]] = {
    "dr_controller_start": (ctypes.c_int, [_V, _D]),
    "dr_h_mpc_counters": (None, [_V, ctypes.POINTER(_L)]),
    "dr_h_mpc_replay": (None, [_L, _D, _D, _D, _D, _D, _D, _D, _I, _I, _I, _D]),
}

#: Names of the MPC's counters (dr_h_mpc_counters), as MPC.stats and MPC.last.
MPC_COUNTERS = ("steps", "qp_solves", "solves", "iterations", "last_qp", "last_active",
                "last_solves", "last_iterations", "last_status")


def build(code: GeneratedCode, make: str = "make") -> Path:
    """Run ``make`` in the generated folder; returns the shared library's path.

    Raises
    ------
    ConfigError
        When make or the compiler is missing, or the build fails (the compiler's
        messages are in the error).
    """
    exe = shutil.which(make)
    if exe is None:
        raise ConfigError(f"{make!r} is not on PATH; it is needed to build {code.folder}")
    env = dict(os.environ)
    env.pop("CFLAGS", None)  # the Makefile's own flags, as documented
    proc = subprocess.run([exe, "-C", str(code.folder)], capture_output=True, text=True,
                          env=env, check=False)
    if proc.returncode != 0:
        raise ConfigError(f"building {code.folder} failed (make exit {proc.returncode}):\n"
                          f"{proc.stdout}\n{proc.stderr}")
    return code.shared_library


def _ptr(a: np.ndarray) -> Any:
    return a.ctypes.data_as(_D)


class CLibrary:
    """The generated shared library, loaded with ctypes.

    Parameters
    ----------
    code : GeneratedCode
        A folder already built by :func:`build`.

    Attributes
    ----------
    lib : ctypes.CDLL
        Every function of the API and the harness, with its prototype set.
    rows : int
        Reference rows a control step reads.
    is_mpc : bool
        The library holds the MPC (``dr_controller_start``, the counters, the replay).
    """

    def __init__(self, code: GeneratedCode) -> None:
        path = code.shared_library
        if not path.exists():
            raise ConfigError(f"{path} does not exist: build the folder first (make)")
        self.code = code
        self.lib = ctypes.CDLL(str(path.resolve()))
        for name, (res, args) in _PROTOTYPES.items():
            fn = getattr(self.lib, name)
            fn.restype = res
            fn.argtypes = args
        self.is_mpc = hasattr(self.lib, "dr_controller_start")
        if self.is_mpc:
            for name, (res, args) in _MPC_PROTOTYPES.items():
                fn = getattr(self.lib, name)
                fn.restype = res
                fn.argtypes = args
        self.rows = int(self.lib.dr_h_rows())

    def _batch3(self, x: object, what: str) -> np.ndarray:
        a = np.ascontiguousarray(np.asarray(x, dtype=np.float64))
        if a.ndim != 2 or a.shape[1] != 3:
            raise InputError(f"{what} must have shape (n, 3), got {a.shape}")
        return a

    def _with_status(self, fn: Any, x: object, what: str) -> tuple[np.ndarray, np.ndarray]:
        a = self._batch3(x, what)
        out = np.empty_like(a)
        st = np.empty(len(a), dtype=np.intc)
        fn(len(a), _ptr(a), _ptr(out), st.ctypes.data_as(_I))
        return out, st

    def inverse(self, p: object) -> tuple[np.ndarray, np.ndarray]:
        """(theta (n, 3), status (n,)) of dr_inverse for points p (n, 3)."""
        return self._with_status(self.lib.dr_h_inverse, p, "p")

    def forward(self, theta: object) -> tuple[np.ndarray, np.ndarray]:
        """(p (n, 3), status (n,)) of dr_forward for angles theta (n, 3)."""
        return self._with_status(self.lib.dr_h_forward, theta, "theta")

    def jacobian(self, theta: object) -> np.ndarray:
        """dr_jacobian of each row of theta (n, 3): (n, 3, 3)."""
        a = self._batch3(theta, "theta")
        out = np.empty((len(a), 3, 3))
        self.lib.dr_h_jacobian(len(a), _ptr(a), _ptr(out))
        return out

    def gravity(self, theta: object) -> np.ndarray:
        """dr_gravity of each row of theta (n, 3): (n, 3)."""
        a = self._batch3(theta, "theta")
        out = np.empty_like(a)
        self.lib.dr_h_gravity(len(a), _ptr(a), _ptr(out))
        return out

    def mass_matrix(self, theta: object) -> np.ndarray:
        """dr_mass_matrix of each row of theta (n, 3): (n, 3, 3)."""
        a = self._batch3(theta, "theta")
        out = np.empty((len(a), 3, 3))
        self.lib.dr_h_mass_matrix(len(a), _ptr(a), _ptr(out))
        return out

    def model(self, theta: object, thetadot: object) -> tuple[np.ndarray, ...]:
        """dr_model of each row: (M (n, 3, 3), h (n, 3), G (n, 3), status (n,))."""
        a = self._batch3(theta, "theta")
        w = self._batch3(thetadot, "thetadot")
        if w.shape != a.shape:
            raise InputError(f"thetadot shape {w.shape} differs from theta's {a.shape}")
        m = np.empty((len(a), 3, 3))
        h = np.empty_like(a)
        g = np.empty_like(a)
        st = np.empty(len(a), dtype=np.intc)
        self.lib.dr_h_model(len(a), _ptr(a), _ptr(w), _ptr(m), _ptr(h), _ptr(g),
                            st.ctypes.data_as(_I))
        return m, h, g, st

    def new_controller_state(self) -> ctypes.Array[ctypes.c_char]:
        """A buffer for one dr_controller_t, cleared by dr_controller_init."""
        buf = ctypes.create_string_buffer(int(self.lib.dr_h_sizeof_controller()))
        self.lib.dr_controller_init(buf)
        return buf

    def mpc_counters(self, state: ctypes.Array[ctypes.c_char]) -> dict[str, int]:
        """The MPC's counters in a dr_controller_t (:data:`MPC_COUNTERS`)."""
        self._need_mpc()
        out = (_L * len(MPC_COUNTERS))()
        self.lib.dr_h_mpc_counters(state, out)
        return dict(zip(MPC_COUNTERS, (int(v) for v in out), strict=True))

    def mpc_replay(self, theta0: object, theta: object, thetadot: object, q_ref: object,
                   qd_ref: object, qdd_ref: object, timed: bool = True) -> dict[str, np.ndarray]:
        """Run the MPC step over recorded inputs, from a state started at `theta0`.

        Parameters
        ----------
        theta0 : array_like (3,)
            rad, for dr_controller_start.
        theta, thetadot : array_like (n, 3)
            The measurements of each step, rad and rad/s.
        q_ref, qd_ref, qdd_ref : array_like (n, rows, 3)
            The reference windows of each step.

        Returns
        -------
        dict
            ``tau`` (n, 3) N m, ``status``, ``active`` (rows active at the solution),
            ``iterations`` (LDP working-set changes) (n,) and ``seconds`` (n,): each
            step's wall time, s, measured in C (clock_gettime; NaN unless `timed`).
        """
        self._need_mpc()
        th = self._batch3(theta, "theta")
        n = len(th)
        td = self._batch3(thetadot, "thetadot")
        t0 = np.ascontiguousarray(theta0, dtype=np.float64)
        refs = [np.ascontiguousarray(r, dtype=np.float64) for r in (q_ref, qd_ref, qdd_ref)]
        if td.shape != th.shape or t0.shape != (3,) or any(
                r.shape != (n, self.rows, 3) for r in refs):
            raise InputError(f"mpc_replay: theta, thetadot (n, 3), theta0 (3,), the windows "
                             f"(n, {self.rows}, 3); got {th.shape}, {td.shape}, {t0.shape}, "
                             f"{[r.shape for r in refs]}")
        tau = np.empty((n, 3))
        ints = [np.empty(n, dtype=np.intc) for _ in range(3)]
        sec = np.full(n, np.nan)
        self.lib.dr_h_mpc_replay(n, _ptr(t0), _ptr(th), _ptr(td), *(_ptr(r) for r in refs),
                                 _ptr(tau), *(a.ctypes.data_as(_I) for a in ints),
                                 _ptr(sec) if timed else None)
        return {"tau": tau, "status": ints[0], "active": ints[1], "iterations": ints[2],
                "seconds": sec}

    def _need_mpc(self) -> None:
        if not self.is_mpc:
            raise InputError(f"{self.code.shared_library.name} holds no MPC (generated for "
                             f"{self.code.controller.name!r})")

    def estimate(self, theta: object) -> tuple[np.ndarray, np.ndarray]:
        """Encoder and speed estimator over a sequence of true angles theta (n, 3).

        Returns (measured angles (n, 3), speed estimates (n, 3)), from a cleared
        estimator: dr_encoder_quantize then dr_estimator_update at each sample."""
        a = self._batch3(theta, "theta")
        buf = ctypes.create_string_buffer(int(self.lib.dr_h_sizeof_estimator()))
        self.lib.dr_estimator_init(buf)
        meas = np.empty_like(a)
        rate = np.empty_like(a)
        for k in range(len(a)):
            self.lib.dr_encoder_quantize(_ptr(a[k]), _ptr(meas[k]))
            self.lib.dr_estimator_update(buf, _ptr(meas[k]), _ptr(rate[k]))
        return meas, rate


class CController(Controller):
    """The generated controller step, called through ctypes, as a Controller.

    Parameters
    ----------
    library : CLibrary
        The built library of a generated folder.
    record : bool
        For the MPC: keep its counters after each step in :attr:`history`.

    Attributes
    ----------
    history : list of dict
        With `record`, the MPC's counters (:meth:`CLibrary.mpc_counters`) after each
        step since the last reset (empty otherwise, and for the classical laws).

    Notes
    -----
    The controller's name, model robot, sample period, preview and torque limit are
    those of the Python controller the code was generated from. For the MPC,
    :meth:`reset` with the first angles also calls ``dr_controller_start`` (the
    holding torque as the commands in flight, as the Python MPC's reset does).
    """

    name = "c-controller"

    def __init__(self, library: CLibrary, record: bool = False) -> None:
        py = library.code.controller
        super().__init__(py.robot, py.ts)
        self.name = f"c-{py.name}"  # type: ignore[misc]
        self.library = library
        self.preview = library.rows - 1
        self._state = library.new_controller_state()
        self._out = np.empty(3)
        self._record = bool(record) and library.is_mpc
        self.history: list[dict[str, int]] = []

    def reset(self, theta: np.ndarray | None = None) -> None:
        lib = self.library.lib
        lib.dr_controller_init(self._state)
        if theta is not None and self.library.is_mpc:
            th = np.ascontiguousarray(theta, dtype=np.float64)
            st = lib.dr_controller_start(self._state, _ptr(th))
            if st != 0:
                raise DeltaError(f"{self.name}: the model cannot be evaluated at theta = "
                                 f"{np.round(th, 6).tolist()} rad (status {st})")
        self.history = []

    def compute(self, theta: np.ndarray, thetadot: np.ndarray, q_ref: np.ndarray,
                qd_ref: np.ndarray, qdd_ref: np.ndarray) -> np.ndarray:
        rows = self.preview + 1
        refs = [np.ascontiguousarray(r, dtype=np.float64) for r in (q_ref, qd_ref, qdd_ref)]
        if any(r.shape != (rows, 3) for r in refs):
            raise InputError(f"reference windows must have shape ({rows}, 3), got "
                             f"{[r.shape for r in refs]}")
        th = np.ascontiguousarray(theta, dtype=np.float64)
        td = np.ascontiguousarray(thetadot, dtype=np.float64)
        st = self.library.lib.dr_controller_step(self._state, _ptr(th), _ptr(td),
                                                 _ptr(refs[0]), _ptr(refs[1]),
                                                 _ptr(refs[2]), _ptr(self._out))
        if self._record:
            self.history.append(self.library.mpc_counters(self._state))
        if st != 0:
            what = ("the step failed" if self.library.is_mpc
                    else "the model cannot be evaluated")
            raise DeltaError(f"{self.name}: {what} at theta = "
                             f"{np.round(th, 6).tolist()} rad (status {st})")
        return self._out.copy()

    def counters(self) -> dict[str, int]:
        """The MPC's counters now (:meth:`CLibrary.mpc_counters`)."""
        return self.library.mpc_counters(self._state)

    def gains(self) -> dict[str, Any]:
        return {"generated_from": self.library.code.controller.gains(),
                "library": str(self.library.code.shared_library)}
