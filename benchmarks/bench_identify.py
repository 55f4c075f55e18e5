"""Identification of an unknown payload and the joint friction from MuJoCo logs.

    python benchmarks/bench_identify.py [--duration 8] [--payload 2.0] [--out FILE]

The robot file the identifier is given (``rl5-1450``) says the platform carries
nothing; MuJoCo's closed-chain plant carries `--payload` kg (exact rods). An
excitation trajectory (``dr.trajectory.excitation``: a Fourier series optimized for
the regressor's condition number within the workspace and the motors' limits) is
tracked by computed torque on the robot file's model, and ``dr.identify`` reads the
log as a drive records it (measured angles, commanded torques). Two logs: 20-bit
encoders, and 16-bit encoders with white noise of 1 % of each joint's RMS torque added
to the logged torques. Prints the relative errors of the payload and the viscous
friction (the targets: 1 % / 5 % and 3 % / 10 %) and writes JSON (default
``benchmarks/results/identify.json``).

References: the payload MuJoCo's model carries and the preset's viscous friction,
which MuJoCo applies as joint damping (an independent multibody model).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import deltarobot as dr

HERE = Path(__file__).resolve().parent
CASES = ((20, 0.0, 0.01, 0.05), (16, 0.01, 0.03, 0.10))  # bits, noise, targets


def measure(duration: float, payload: float) -> dict:
    known = dr.load_robot("rl5-1450")
    truth = known.replace(masses={"payload": payload, "rod_model": "exact"})
    t0 = time.perf_counter()
    traj = dr.trajectory.excitation(known, duration, payload=payload)
    t_exc = time.perf_counter() - t0
    rows = []
    for bits, noise, tol_p, tol_v in CASES:
        ctrl = dr.control.make("computed-torque", known)
        run = dr.simulate(truth, ctrl, traj, plant="mujoco",
                          sensors=dr.SensorModel(encoder_bits=bits))
        if noise:
            rng = np.random.default_rng(0)
            rms = np.sqrt(np.mean(run.tau_cmd**2, axis=0))
            run.tau_cmd = run.tau_cmd + rng.normal(0.0, 1.0, run.tau_cmd.shape) * noise * rms
        t1 = time.perf_counter()
        res = dr.identify(run, known)
        t_id = time.perf_counter() - t1
        e_p = abs(res.robot.masses.payload / payload - 1.0)
        e_v = abs(res.robot.friction.viscous / truth.friction.viscous - 1.0)
        rows.append({"encoder_bits": bits, "torque_noise": noise,
                     "payload_kg": res.robot.masses.payload, "payload_err": e_p,
                     "viscous": res.robot.friction.viscous, "viscous_err": e_v,
                     "targets": [tol_p, tol_v], "ok": bool(e_p <= tol_p and e_v <= tol_v),
                     "identify_s": t_id})
    return {"duration_s": duration, "payload_kg": payload, "excitation_s": t_exc,
            "cases": rows}


def run(quick: bool = False) -> list[dict]:
    """Figures for ``benchmarks/run.py``: the relative errors, against the targets."""
    out = measure(4.0 if quick else 8.0, 2.0)
    rows = []
    for r in out["cases"]:
        log = f"{r['encoder_bits']}-bit" + (", 1 % torque noise" if r["torque_noise"] else "")
        rows.append({"name": f"identify on MuJoCo ({log}): payload error",
                     "value": 100 * r["payload_err"], "unit": "%",
                     "budget": f"<= {100 * r['targets'][0]:g}"})
        rows.append({"name": f"identify on MuJoCo ({log}): viscous error",
                     "value": 100 * r["viscous_err"], "unit": "%",
                     "budget": f"<= {100 * r['targets'][1]:g}"})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=8.0, help="s of excitation (8)")
    ap.add_argument("--payload", type=float, default=2.0, help="kg carried (2.0)")
    ap.add_argument("--out", default=str(HERE / "results" / "identify.json"))
    a = ap.parse_args(argv)
    out = measure(a.duration, a.payload)
    print(f"excitation of {a.duration:g} s, {a.payload:g} kg unknown to the identifier "
          f"(designed in {out['excitation_s']:.1f} s)")
    print(f"  {'log':<34}{'payload':>10}{'error':>9}{'viscous':>10}{'error':>9}  target")
    for r in out["cases"]:
        log = f"MuJoCo, {r['encoder_bits']}-bit" + (
            f", {100 * r['torque_noise']:g} % torque noise" if r["torque_noise"] else "")
        print(f"  {log:<34}{r['payload_kg']:>8.4f}kg{100 * r['payload_err']:>8.3f}%"
              f"{r['viscous']:>10.4f}{100 * r['viscous_err']:>8.3f}%  "
              f"{100 * r['targets'][0]:g} % / {100 * r['targets'][1]:g} %"
              f"{'' if r['ok'] else '  MISSED'}")
    p = Path(a.out)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(out, indent=1))
    print(f"wrote {p}", file=sys.stderr)
    return 0 if all(r["ok"] for r in out["cases"]) else 1


if __name__ == "__main__":
    sys.exit(main())
