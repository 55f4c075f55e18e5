"""The result of one closed-loop run: time histories, settings and metrics."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .util import MissingExtraError, jsonable

__all__ = ["SimResult"]

_ARRAYS = ("t", "theta", "theta_ref", "thetadot", "thetadot_ref", "theta_meas",
           "thetadot_meas", "tau_cmd", "tau", "saturated", "p", "p_ref", "compute_time",
           "path_ref")
PATH_RATE = 10_000.0  #: Hz, sampling of the reference path for path_dev_max
#: the (n, 3) joint signals of a run and the unit suffix of their columns
_JOINT_SIGNALS = (("theta", "_rad"), ("theta_ref", "_rad"), ("thetadot", "_rad/s"),
                  ("thetadot_ref", "_rad/s"), ("theta_meas", "_rad"),
                  ("thetadot_meas", "_rad/s"), ("tau_cmd", "_Nm"), ("tau", "_Nm"))


@dataclass
class SimResult:
    """Time histories of a run at the control instants t_k = k ts (SI units).

    Attributes
    ----------
    t : (n,) s
    theta, theta_ref, thetadot, thetadot_ref : (n, 3) rad, rad/s
        True plant state and the reference.
    theta_meas, thetadot_meas : (n, 3)
        What the controller measured.
    tau_cmd : (n, 3) N m
        Commands as computed (before the compute delay and the drive's limits).
    tau : (n, 3) N m
        Torque the drives applied over [t_k, t_k+1).
    saturated : (n, 3) bool
        Drive limits hit during the step.
    p, p_ref : (n, 3) m
        Platform centre and its reference.
    compute_time : (n,) s
        Controller compute time per step (NaN where not measured).
    path_ref : (m, 3) m
        The reference path sampled at 10 kHz.
    diverged_at : float or None
        s, where the run stopped because it diverged.
    meta : dict
        Settings of the run (controller, gains, plant, sensors, seed, ...); ``period``
        (s) when the reference repeats.
    """

    t: np.ndarray
    theta: np.ndarray
    theta_ref: np.ndarray
    thetadot: np.ndarray
    thetadot_ref: np.ndarray
    theta_meas: np.ndarray
    thetadot_meas: np.ndarray
    tau_cmd: np.ndarray
    tau: np.ndarray
    saturated: np.ndarray
    p: np.ndarray
    p_ref: np.ndarray
    compute_time: np.ndarray
    path_ref: np.ndarray
    ts: float
    diverged_at: float | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_logs(cls, logs: Any, m: int, ts: float, q_ref: np.ndarray, qd_ref: np.ndarray,
                  p_ref: np.ndarray, diverged_at: float | None, meta: dict[str, Any],
                  reference: Any, model: Any) -> SimResult:
        """Assemble from the loop's logs (first m steps) and the reference."""
        from . import kinematics

        dur = min(reference.duration, m * ts)
        tt = np.linspace(0.0, dur, max(2, int(round(dur * PATH_RATE)) + 1))
        if reference.space == "cartesian":
            path = reference.positions(tt)
        else:
            path = kinematics.forward(model, reference.positions(tt))
        if getattr(reference, "period", None) is not None:  # the per-cycle metrics' cut
            meta = {**meta, "period": float(reference.period)}
        # the logs and references belong to this run: their leading rows are kept, not
        # copied
        return cls(
            t=np.arange(m) * ts, theta=logs.theta[:m], theta_ref=q_ref[:m],
            thetadot=logs.thetadot[:m], thetadot_ref=qd_ref[:m],
            theta_meas=logs.theta_meas[:m], thetadot_meas=logs.thetadot_meas[:m],
            tau_cmd=logs.tau_cmd[:m], tau=logs.tau[:m],
            saturated=logs.saturated[:m] != 0, p=logs.p[:m], p_ref=p_ref[:m],
            compute_time=logs.compute_time[:m], path_ref=np.ascontiguousarray(path), ts=ts,
            diverged_at=diverged_at, meta=meta)

    def metrics(self) -> dict[str, Any]:
        """The tracking metrics (see :mod:`deltarobot.metrics`), and on a periodic
        reference the per-cycle ones (:mod:`deltarobot.cycle_metrics`)."""
        from . import cycle_metrics
        from .metrics import compute

        return compute(self) | cycle_metrics.compute(self)

    # -- files ---------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write an ``.npz`` (arrays + settings as JSON; no pickle)."""
        path = Path(path)
        arrays = {k: getattr(self, k) for k in _ARRAYS}
        head = {"ts": self.ts, "diverged_at": self.diverged_at, "meta": self.meta}
        np.savez_compressed(path, _head=np.array(json.dumps(jsonable(head, nan_to_none=False))),
                            **arrays)
        return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")

    @classmethod
    def load(cls, path: str | Path) -> SimResult:
        """Read a result written by :meth:`save`."""
        with np.load(Path(path), allow_pickle=False) as f:
            head = json.loads(str(f["_head"]))
            arrays = {k: f[k] for k in _ARRAYS}
        return cls(**arrays, ts=head["ts"], diverged_at=head["diverged_at"], meta=head["meta"])

    # -- tables -------------------------------------------------------------------------
    def columns(self) -> dict[str, np.ndarray]:
        """Every logged signal as named columns (n,), units in the names (SI; compute
        time in us): ``t_s``, ``theta1_rad`` .. ``theta3_rad``, ``theta_ref1_rad``,
        ``thetadot1_rad/s``, ``thetadot_ref1_rad/s``, ``theta_meas1_rad``,
        ``thetadot_meas1_rad/s``, ``tau_cmd1_Nm``, ``tau1_Nm``, ``saturated1`` (0/1),
        ``p_x_m`` .. ``p_z_m``, ``p_ref_x_m``, ``compute_us`` (NaN where not measured)."""
        cols: dict[str, np.ndarray] = {"t_s": self.t}
        for name, unit in _JOINT_SIGNALS:
            arr = getattr(self, name)
            for i in range(3):
                cols[f"{name}{i + 1}{unit}"] = arr[:, i]
        for i in range(3):
            cols[f"saturated{i + 1}"] = self.saturated[:, i].astype(int)
        for name in ("p", "p_ref"):
            for i in range(3):
                cols[f"{name}_{'xyz'[i]}_m"] = getattr(self, name)[:, i]
        cols["compute_us"] = self.compute_time * 1e6
        return cols

    def to_csv(self, path: str | Path) -> Path:
        """Write every logged signal as CSV: one row per control step, a header naming
        each column with its unit (see :meth:`columns`)."""
        path = Path(path)
        cols = self.columns()
        data = np.column_stack(list(cols.values()))
        np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.10g")
        return path

    def to_pandas(self) -> Any:
        """The logged signals as a ``pandas.DataFrame`` indexed by ``t_s`` (columns of
        :meth:`columns`; ``saturated1..3`` as bool); :attr:`meta` in ``df.attrs``.

        Raises
        ------
        MissingExtraError
            pandas is not installed (``pip install pandas``).
        """
        try:
            import pandas as pd
        except ImportError:
            raise MissingExtraError("SimResult.to_pandas needs pandas: pip install "
                                         "pandas (or deltarobot[dev])") from None
        cols = self.columns()
        for i in range(3):
            cols[f"saturated{i + 1}"] = self.saturated[:, i].copy()
        df = pd.DataFrame(cols).set_index("t_s")
        df.attrs = {"ts": self.ts, "diverged_at": self.diverged_at,
                    "meta": jsonable(self.meta, nan_to_none=False)}
        return df

    def to_time_response(self) -> Any:
        """The run as python-control's ``TimeResponseData``: outputs the true joint
        angles ``theta[0..2]`` (rad), states (theta, thetadot) (rad, rad/s), inputs the
        applied joint torques ``tau[0..2]`` (N m), at the control instants."""
        import control as ct

        return ct.TimeResponseData(
            self.t, self.theta.T, states=np.vstack([self.theta.T, self.thetadot.T]),
            inputs=self.tau.T, output_labels=[f"theta[{i}]" for i in range(3)],
            state_labels=[f"theta[{i}]" for i in range(3)]
            + [f"thetadot[{i}]" for i in range(3)],
            input_labels=[f"tau[{i}]" for i in range(3)],
            title=f"{self.meta.get('controller', 'run')} (deltarobot)",
            sysname=str(self.meta.get("controller", "closed loop")))
