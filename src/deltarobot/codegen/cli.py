"""The ``deltarobot codegen`` command (mounted by :mod:`deltarobot.cli`)."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from ..errors import ConfigError

__all__ = ["codegen", "parse_option"]


def parse_option(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` -> (key, value): an integer (``horizon=20``), a number, a bool
    (true/false), a list of three numbers (``1,2,3``) or a string."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: expected KEY=VALUE (e.g. outer=pd, wn=80)")
    key, raw = (s.strip() for s in text.split("=", 1))
    low = raw.lower()
    if low in ("true", "false"):
        return key, low == "true"
    try:
        if "," in raw:
            return key, [float(v) for v in raw.split(",")]
        if raw.lstrip("+-").isdigit():
            return key, int(raw)
        return key, float(raw)
    except ValueError:
        return key, raw


def codegen(
    robot: Annotated[str, typer.Option("--robot", "-r", help="Preset name or robot TOML "
                                       "file (the controller's model).")] = "rl5-1450",
    controller: Annotated[str, typer.Option(
        "--controller", "-c", help="pid, pd-gravity, computed-torque, lyapunov-pd or mpc.")
    ] = "computed-torque",
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="Folder to write (default ./deltarobot-out/codegen-<timestamp>/)."
    )] = None,
    ts: Annotated[float, typer.Option("--ts", help="Sample period, s.")] = 1e-3,
    option: Annotated[list[str] | None, typer.Option(
        "--set", help="Controller option KEY=VALUE, repeatable: outer=pd, wn=80, "
                      "lead=1.5, kp=1,2,3, gravity_feedforward=true.")] = None,
    encoder_bits: Annotated[int | None, typer.Option(
        "--encoder-bits", help="Encoder counts per motor revolution = 2^bits (default "
                               "20; 0: ideal angle sensor).")] = None,
    velocity: Annotated[str, typer.Option(
        "--velocity", help="Speed estimate: bdf2 or backward.")] = "bdf2",
    velocity_cutoff: Annotated[float | None, typer.Option(
        "--velocity-cutoff", help="Low-pass on the speed estimate, Hz (default none).")
    ] = None,
    build: Annotated[bool, typer.Option("--build/--no-build",
                                        help="Run make in the folder (the MPC: also time "
                                             "its step, into the README).")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print what was written as "
                                          "JSON.")] = False,
) -> None:
    """Write dependency-free C99 of a robot's model and a controller (+ Makefile).

    The MPC (``--controller mpc``) is the feedback-linearized one with the project's
    LDP solver; ``--set horizon=20``, ``delay=1``, ``du_max=...``, ``dob=true``,
    ``offset_free=false``, ``friction_feedforward=false`` are supported."""
    from ..sensors import SensorModel
    from .binding import build as run_make
    from .generator import generate

    options = dict(parse_option(o) for o in option or [])
    bits = 20 if encoder_bits is None else (None if encoder_bits == 0 else encoder_bits)
    try:
        sensors = SensorModel(encoder_bits=bits, velocity=velocity,
                              velocity_cutoff=velocity_cutoff)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    folder = out if out is not None else Path("deltarobot-out") / (
        f"codegen-{time.strftime('%Y%m%d-%H%M%S')}")
    code = generate(robot, controller, folder, ts=ts, sensors=sensors, **options)
    files = [code.header, code.source, code.harness, code.makefile, code.readme]
    if build:
        files += [run_make(code), code.static_library]
        if code.spec.sizes.get("horizon"):
            _time_mpc(code)
    doc: dict[str, Any] = {"robot": code.controller.robot.name, "controller": code.controller.name,
           "name": code.name, "folder": str(code.folder), "reference_rows": code.rows,
           "files": [p.name for p in files]}
    if as_json:
        typer.echo(json.dumps(doc, indent=2))
        return
    typer.echo(f"wrote {code.folder}/ ({', '.join(doc['files'])})")
    if not build:
        typer.echo(f"  build: make -C {code.folder}")


def _time_mpc(code: Any) -> None:
    """Time the built MPC step on pick cycles and write the figures into the README."""
    from .binding import CLibrary
    from .buildfiles import readme
    from .mpc_timing import measure

    rows = measure(CLibrary(code))
    ctrl = code.controller
    code.readme.write_text(readme(code.name, ctrl.robot, code.spec, code.sensors, ctrl.ts,
                                  timing=rows))
