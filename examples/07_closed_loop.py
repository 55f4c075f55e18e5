"""One controller in the discrete-time closed loop, as a drive runs it.

Computed torque with its nominal model (payload 0.9 kg, friction 20 % low, exact rods) drives the
reduced-model plant of the real robot (1 kg) along the 0.40 s pick cycle: 1 kHz
sampling, 20-bit motor encoders, one sample of compute delay. Prints the metrics and
saves the time histories.

    python examples/07_closed_loop.py [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import deltarobot as dr
from deltarobot.trajectory.pick_place import pick_and_place


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one cycle instead of three")
    ap.add_argument("--out", type=Path, default=Path("deltarobot-out/examples"))
    args = ap.parse_args(argv)
    real = dr.load_robot("rl5-1450").with_payload(1.0)
    fr = real.friction
    model = real.with_payload(0.9).replace(  # the rods' real inertia, as the plant's
        masses={"rod_model": "exact"},
        friction={"viscous": 0.8 * fr.viscous, "coulomb": 0.8 * fr.coulomb})
    traj = pick_and_place(real, cycle_time=0.40, cycles=1 if args.quick else 3)
    ctrl = dr.control.ComputedTorque(model, ts=1e-3)
    res = dr.simulate(real, ctrl, traj, plant="model", hold=0.2,
                      sensors=dr.SensorModel(encoder_bits=20), compute_delay=1)
    m = res.metrics()
    print(f"controller {ctrl.name}, gains kp {ctrl.kp[0]:.4g} 1/s^2, kd {ctrl.kd[0]:.4g} 1/s")
    print(f"cart_err_max {m['cart_err_max'] * 1e3:.4f} mm, cart_err_rms "
          f"{m['cart_err_rms'] * 1e3:.4f} mm, joint_err_max {m['joint_err_max'] * 1e3:.4f} mrad")
    print(f"torque_peak {m['torque_peak']:.1f} N m, saturation {100 * m['saturation_frac']:.1f} %")
    print(f"wall time {res.meta['wall_time'] * 1e3:.1f} ms for {res.t[-1] + res.ts:.2f} s "
          f"simulated")
    args.out.mkdir(parents=True, exist_ok=True)
    res.save(args.out / "07_closed_loop.npz")
    res.to_csv(args.out / "07_closed_loop.csv")
    print(f"wrote {args.out / '07_closed_loop.npz'} and .csv")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
