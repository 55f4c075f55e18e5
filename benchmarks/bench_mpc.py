"""MPC figures: compute time per step (the whole compute() call) at N = 10, 20, 30.

The sequences of states are realistic: closed-loop runs of the pick cycle on the
rl5-1450 (reduced-model plant carrying 1 kg with 1.25x the friction; the controller's
model assumes 0.9 kg), recorded once per configuration. Each figure replays the
recorded measurements through a freshly reset controller 5 times (the controller is
deterministic, so every replay does the same work) and keeps, per step, the best of
the 5 times (best of 5: this removes the operating system's preemptions,
not the work); median and p99 are over the steps.

Three sequences: the default 0.40 s cycle within the robot's own 881 N m (its peak
feed-forward torque is about 600 N m: the box is never active); the cycle pushed to
0.32 s (about 950 N m needed: the box is active in about a quarter of the steps, the
realistic case for the budget); and a harder one, the 0.40 s cycle with the limit cut
to 0.8 x its peak torque (the box active in about half of the steps, for long
stretches). The loop has one sample of compute delay, as dr.simulate, and the MPC its
default delay = 1 model. "active" counts the steps whose unconstrained optimum
violated a bound somewhere in the horizon (a QP was solved).
``python benchmarks/bench_mpc.py --case-cost``: the median MPC sweep case over a
computed-torque one (issue 14, budget <= 2).

Exactness: the same sequence through the OSQP variant (sparse formulation, polished),
max relative difference of the commands over the QP steps. Each case runs with DAQP
(called from Python) and with the own LDP solver (``solver="ldp"``: the whole step,
QPs included, one compiled call).
"""

from __future__ import annotations

import time

import numpy as np

import deltarobot as dr
from deltarobot import dynamics
from deltarobot import trajectory as tj
from deltarobot.control.mpc import MPC
from deltarobot.plants.model import ModelPlant

TS = 1e-3
REPEAT = 5


def _reference(robot: dr.DeltaRobot, n: int, N: int, cycle: float = 0.40
               ) -> tuple[np.ndarray, ...]:
    """Joint reference (q, qd, qdd) at n + N + 2 samples (the window of a controller
    with horizon N and one sample of delay), the final point held."""
    cyc = tj.pick_and_place(robot, cycle_time=cycle, cycles=1, check=False)
    joint = cyc.to_joint(robot)
    t = np.arange(n + N + 2) * TS
    q, qd, qdd = (np.ascontiguousarray(a) for a in joint.sample(np.minimum(t, joint.duration))[:3])
    past = t > joint.duration
    qd[past] = 0.0
    qdd[past] = 0.0
    return q, qd, qdd


def _record(plant_robot: dr.DeltaRobot, ctrl: MPC, q: np.ndarray,
            qd: np.ndarray, qdd: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Closed loop once, the command reaching the plant one sample late (as in
    dr.simulate; the drive holds the model's gravity torque before the first one):
    the measured states the controller sees, (n, 3) each."""
    W = ctrl.preview + 1
    plant = ModelPlant(plant_robot)
    plant.reset(q[0])
    ctrl.reset(q[0])
    pending = dynamics.gravity(ctrl.robot, q[0])
    ths = np.empty((n, 3))
    tds = np.empty((n, 3))
    for k in range(n):
        th, td = plant.state()
        ths[k] = th
        tds[k] = td
        tau = ctrl.compute(th, td, q[k:k + W], qd[k:k + W], qdd[k:k + W])
        plant.step(pending, TS)
        pending = tau
    return ths, tds


def _replay(ctrl: MPC, ths: np.ndarray, tds: np.ndarray, q: np.ndarray, qd: np.ndarray,
            qdd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-step best-of-REPEAT compute times (s), the QP flag and the commands."""
    W = ctrl.preview + 1
    n = ths.shape[0]
    wins = [(q[k:k + W], qd[k:k + W], qdd[k:k + W]) for k in range(n)]
    best = np.full(n, np.inf)
    qp = np.zeros(n, dtype=bool)
    taus = np.empty((n, 3))
    pc = time.perf_counter
    for _ in range(REPEAT):
        ctrl.reset(q[0])
        for k in range(n):
            th = ths[k]
            td = tds[k]
            w = wins[k]
            t0 = pc()
            tau = ctrl.compute(th, td, w[0], w[1], w[2])
            dt = pc() - t0
            if dt < best[k]:
                best[k] = dt
            qp[k] = ctrl.last["qp"]
            taus[k] = tau
    return best, qp, taus


def _case(label: str, robot: dr.DeltaRobot, plant_robot: dr.DeltaRobot, N: int, n: int,
          budget: bool, exact: bool, cycle: float = 0.40, **kw: object) -> list[dict]:
    q, qd, qdd = _reference(robot, n, N, cycle)
    ctrl = MPC(robot, TS, horizon=N, **kw)  # type: ignore[arg-type]
    ths, tds = _record(plant_robot, ctrl, q, qd, qdd, n)
    best, qp, taus = _replay(ctrl, ths, tds, q, qd, qdd)
    us = best * 1e6
    med, p99 = float(np.median(us)), float(np.percentile(us, 99))
    frac = float(qp.mean())
    note = (f"{label}; QP steps {frac:.0%}; unconstrained steps median "
            f"{np.median(us[~qp]) if (~qp).any() else float('nan'):.1f} us, QP steps median "
            f"{np.median(us[qp]) if qp.any() else float('nan'):.1f} us")
    name = f"MPC step N={N}, {kw.get('model', 'feedback-linearized')}, " \
           f"{kw.get('solver', 'daqp')}, {label}"
    rows = [
        {"name": name + ": median", "value": med, "unit": "us",
         "budget": "<= 20" if budget else None, "note": note},
        {"name": name + ": p99", "value": p99, "unit": "us",
         "budget": "<= 100" if budget else None, "note": note},
        {"name": name + ": steps with an active bound", "value": 100 * frac, "unit": "%"},
    ]
    if exact and qp.any():
        ref = MPC(robot, TS, horizon=N, solver="osqp",
                  **{k: v for k, v in kw.items() if k != "solver"})  # type: ignore[arg-type]
        _, qp2, taus2 = _replay_once(ref, ths, tds, q, qd, qdd)
        both = qp & qp2
        d = np.linalg.norm(taus[both] - taus2[both], axis=1) / np.linalg.norm(taus2[both],
                                                                             axis=1)
        rows.append({"name": name + ": max rel. difference vs OSQP (polished)",
                     "value": float(d.max()), "unit": "", "budget": "<= 1e-8",
                     "note": f"{int(both.sum())} QP steps compared"})
    return rows


def _replay_once(ctrl: MPC, ths: np.ndarray, tds: np.ndarray, q: np.ndarray, qd: np.ndarray,
                 qdd: np.ndarray) -> tuple[None, np.ndarray, np.ndarray]:
    W = ctrl.preview + 1
    n = ths.shape[0]
    qp = np.zeros(n, dtype=bool)
    taus = np.empty((n, 3))
    ctrl.reset(q[0])
    for k in range(n):
        taus[k] = ctrl.compute(ths[k], tds[k], q[k:k + W], qd[k:k + W], qdd[k:k + W])
        qp[k] = ctrl.last["qp"]
    return None, qp, taus


def robots(quick: bool = False) -> tuple[dr.DeltaRobot, dr.DeltaRobot, dr.DeltaRobot, int]:
    """The robots of the MPC benchmarks and their run length.

    Returns
    -------
    model : DeltaRobot
        The controller's model: rl5-1450 carrying 0.9 kg.
    plant_robot : DeltaRobot
        The plant: 1 kg, 1.25x the friction.
    tight : DeltaRobot
        The model with its torque limit cut to 0.8 x the peak torque of the 0.40 s
        cycle.
    n : int
        Steps of a run: the 0.40 s cycle and 50 ms at rest (300 with `quick`).
    """
    base = dr.load_robot("rl5-1450")
    fr = base.friction
    plant_robot = base.with_payload(1.0).replace(
        friction={"viscous": 1.25 * fr.viscous, "coulomb": 1.25 * fr.coulomb})
    model = base.with_payload(0.9)
    n = 300 if quick else 450
    q, qd, qdd = _reference(model, n, 0)
    peak = max(float(np.abs(dynamics.inverse_dynamics(model, q[k], qd[k], qdd[k])).max())
               for k in range(n))
    tight = model.replace(limits={"torque_max": round(0.8 * peak, 1)})
    return model, plant_robot, tight, n


def run(quick: bool = False) -> list[dict]:
    model, plant_robot, tight, n = robots(quick)
    lim = f"{model.torque_max:.0f} N m limit"
    rows: list[dict] = []
    for N in ((20,) if quick else (10, 20, 30)):
        # DAQP (from Python) and the own LDP solver (the whole step one compiled call)
        for solver in ("daqp", "ldp"):
            rows += _case(f"0.40 s cycle, {lim}", model, plant_robot, N, n, N == 20, False,
                          solver=solver)
            rows += _case(f"0.32 s cycle, {lim}", model, plant_robot, N, n, N == 20, True,
                          cycle=0.32, solver=solver)
            rows += _case(f"0.40 s cycle, {tight.torque_max:g} N m limit (0.8 x peak)",
                          tight, plant_robot, N, n, False, True, solver=solver)
    if not quick:
        rows += _case(f"0.32 s cycle, {lim}", model, plant_robot, 20, n, False, False,
                      cycle=0.32, model="linearized")
        rows += _case(f"0.32 s cycle, {lim}", model, plant_robot, 20, n, False, False,
                      cycle=0.32, solver="osqp")
    return rows


def case_cost(samples: int = 40) -> dict:
    """Issue 14's MPC case cost: the median wall and CPU time of an MPC sweep case over
    a computed-torque one on the robustness example (reduced model, 0.6 s a case;
    :func:`~deltarobot.sweeps.execute_case` in this process, the samples in order),
    budget <= 2."""
    from pathlib import Path

    from deltarobot.sweeps import execute_case, load_sweep

    example = Path(__file__).resolve().parents[1] / "examples" / "sweep_robustness.toml"
    spec = load_sweep(example, cases=samples)
    names = ("computed-torque", "mpc")
    cases = [c for c in spec.iter_cases() if c.controller in names]
    for c in cases[:6]:  # warm-up: kernels loaded, first calls
        execute_case(spec, c)
    wall: dict[str, list[float]] = {k: [] for k in names}
    cpu: dict[str, list[float]] = {k: [] for k in names}
    for c in cases:
        c0, w0 = time.process_time(), time.perf_counter()
        assert execute_case(spec, c)["status"] == "done"
        cpu[c.controller].append(time.process_time() - c0)
        wall[c.controller].append(time.perf_counter() - w0)
    w = {k: float(np.median(v)) for k, v in wall.items()}
    p = {k: float(np.median(v)) for k, v in cpu.items()}
    return {"ct_ms": w["computed-torque"] * 1e3, "mpc_ms": w["mpc"] * 1e3,
            "wall_ratio": w["mpc"] / w["computed-torque"],
            "cpu_ratio": p["mpc"] / p["computed-torque"], "budget": "<= 2"}


if __name__ == "__main__":
    import sys

    if "--case-cost" in sys.argv:
        print(case_cost())
        sys.exit(0)
    for r in run(quick=False):
        print(f"{r['name']:<90} {r['value']:>10.4g} {r['unit']:<4} {r.get('budget') or ''}"
              f"  {r.get('note', '')}")
