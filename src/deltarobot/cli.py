"""The ``deltarobot`` command.

SI units (m, rad) by default; ``--mm`` and ``--deg`` switch the edge units. Numbers
may be negative without ``--`` (``deltarobot ik 0 0 -0.6``). Errors print one line on
stderr; results go to ``--out`` (default ``./deltarobot-out/<command>-<timestamp>/``).

Exit status:

===  ==================================================================================
0    success
1    the work ran but its result fails a check: an infeasible trajectory, a failed
     ``sweep --case``, a controller that failed or diverged under ``compare --strict``
2    bad input: usage, a bad number, robot, scenario or sweep file (a ``DeltaError``)
3    this machine cannot do it: ``view`` without a display or OpenGL
130  interrupted (Ctrl-C)
===  ==================================================================================
"""

from __future__ import annotations

import _thread
import contextlib
import json
import math
import signal
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import typer

from . import __version__
from .errors import DeltaError

#: Exit status of a run whose result fails its check (see the module doc)
EXIT_FAILED = 1
#: Exit status of bad input
EXIT_BAD_INPUT = 2
#: Exit status when this machine cannot do what was asked (no display for ``view``)
EXIT_UNAVAILABLE = 3
#: Exit status after Ctrl-C (128 + SIGINT, the shell's convention)
EXIT_INTERRUPTED = 130
#: Delay before an interrupt a finalizer swallowed is delivered again, s
_REDELIVER_S = 0.01

app = typer.Typer(
    name="deltarobot",
    help="Model, simulate and control 3-DOF parallel DELTA robots.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)

from .codegen.cli import codegen  # noqa: E402
from .identification_cli import identify_command  # noqa: E402
from .sweeps.cli import sweep, sweep_export, sweep_summary  # noqa: E402
from .trajectory.cli import app as _trajectory_app  # noqa: E402 (after the app it joins)
from .tuning.cli import tune_command  # noqa: E402

app.add_typer(_trajectory_app, name="trajectory")
app.command("sweep")(sweep)
app.command("sweep-summary")(sweep_summary)
app.command("sweep-export")(sweep_export)
app.command("codegen")(codegen)
app.command("identify")(identify_command)
app.command("tune")(tune_command)

# context for commands whose positional numbers may be negative
_NUMBERS = {"ignore_unknown_options": True, "allow_extra_args": False}

RobotOpt = Annotated[str, typer.Option("--robot", "-r", help="Preset name or robot TOML file.")]
OutOpt = Annotated[Path | None, typer.Option("--out", "-o", help="Output folder.")]


def out_dir(command: str, out: Path | None) -> Path:
    """The output folder: `out`, or ./deltarobot-out/<command>-<timestamp>/ (created)."""
    path = out if out is not None else Path("deltarobot-out") / (
        f"{command}-{time.strftime('%Y%m%d-%H%M%S')}")
    path.mkdir(parents=True, exist_ok=True)
    return path


def _numbers(values: list[str], names: tuple[str, ...]) -> list[float]:
    if len(values) != len(names):
        raise typer.BadParameter(f"expected {len(names)} numbers ({' '.join(names)}), "
                                 f"got {len(values)}: {' '.join(values) or 'none'}")
    out = []
    for name, v in zip(names, values, strict=True):
        try:
            x = float(v)
        except ValueError:
            raise typer.BadParameter(f"{name} = {v!r} is not a number") from None
        if not math.isfinite(x):
            raise typer.BadParameter(f"{name} = {v!r} must be finite")
        out.append(x)
    return out


def _version(value: bool) -> None:
    if value:
        typer.echo(f"deltarobot {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """Model, simulate and control 3-DOF parallel DELTA robots."""


AsJsonOpt = Annotated[bool, typer.Option("--json", help="Print JSON.")]


@app.command()
def robots(as_json: AsJsonOpt = False) -> None:
    """List the built-in robots."""
    from rich.console import Console
    from rich.table import Table

    from .robot import load_robot, presets

    if as_json:
        listing = []
        for name in presets():
            r = load_robot(name)
            g = r.geometry
            listing.append({
                "name": name, "f_m": g.f, "e_m": g.e, "la_m": g.la, "lb_m": g.lb,
                "platform_mass_kg": r.platform_mass,
                "motor": r.actuator.motor if r.actuator else None})
        typer.echo(json.dumps(listing, indent=2))
        return
    table = Table(title="Built-in robots (deltarobot robots)")
    for col in ("name", "f (mm)", "e (mm)", "la (mm)", "lb (mm)", "platform mass (kg)",
                "motor"):
        table.add_column(col)
    for name in presets():
        r = load_robot(name)
        g = r.geometry
        motor = r.actuator.motor.split("(")[0].strip() if r.actuator else "none (torque input)"
        table.add_row(name, f"{g.f * 1e3:.0f}", f"{g.e * 1e3:.0f}", f"{g.la * 1e3:.0f}",
                      f"{g.lb * 1e3:.0f}", f"{r.platform_mass:.3g}", motor)
    Console().print(table)


@app.command(context_settings=_NUMBERS)
def ik(
    coords: Annotated[list[str], typer.Argument(help="X Y Z of the platform centre.")],
    robot: RobotOpt = "rl5-1450",
    mm: Annotated[bool, typer.Option("--mm", help="X Y Z in millimetres.")] = False,
    deg: Annotated[bool, typer.Option("--deg", help="Print angles in degrees.")] = False,
    as_json: AsJsonOpt = False,
) -> None:
    """Inverse kinematics: actuator angles for a platform position (m, or --mm)."""
    import numpy as np

    from . import kinematics
    from .robot import load_robot

    x, y, z = _numbers(coords, ("X", "Y", "Z"))
    r = load_robot(robot)
    p = np.array([x, y, z]) * (1e-3 if mm else 1.0)
    theta = kinematics.inverse(r, p)
    sg = kinematics.singularity(r, theta)
    shown = np.rad2deg(theta) if deg else theta
    unit = "deg" if deg else "rad"
    if as_json:
        typer.echo(json.dumps({"robot": r.name, "p_m": p.tolist(), "theta_rad": theta.tolist(),
                               "cond_J": float(sg.cond)}))
        return
    typer.echo(f"robot {r.name}: p = ({p[0]:.6g}, {p[1]:.6g}, {p[2]:.6g}) m")
    for i in range(3):
        typer.echo(f"  theta{i + 1} = {shown[i]: .9g} {unit}")
    typer.echo(f"  cond(J) = {float(sg.cond):.4g}")


@app.command(context_settings=_NUMBERS)
def fk(
    angles: Annotated[list[str], typer.Argument(help="T1 T2 T3 actuator angles.")],
    robot: RobotOpt = "rl5-1450",
    deg: Annotated[bool, typer.Option("--deg", help="Angles in degrees.")] = False,
    mm: Annotated[bool, typer.Option("--mm", help="Print the position in millimetres.")] = False,
    as_json: AsJsonOpt = False,
) -> None:
    """Forward kinematics: platform position for actuator angles (rad, or --deg)."""
    import numpy as np

    from . import kinematics
    from .kinematics import FKCase
    from .robot import load_robot

    t = np.array(_numbers(angles, ("T1", "T2", "T3")))
    theta = np.deg2rad(t) if deg else t
    r = load_robot(robot)
    p, case = kinematics.forward(r, theta, return_case=True)
    name = FKCase(int(case)).name.lower().replace("_", " ")
    if as_json:
        typer.echo(json.dumps({"robot": r.name, "theta_rad": theta.tolist(), "p_m": p.tolist(),
                               "fk_case": int(case), "fk_case_name": name}))
        return
    scale, unit = (1e3, "mm") if mm else (1.0, "m")
    typer.echo(f"robot {r.name}: theta = ({theta[0]:.6g}, {theta[1]:.6g}, {theta[2]:.6g}) rad")
    typer.echo(f"  p = ({p[0] * scale:.9g}, {p[1] * scale:.9g}, {p[2] * scale:.9g}) {unit}")
    typer.echo(f"  FK case {int(case)}: {name}")


@app.command()
def workspace(
    robot: RobotOpt = "rl5-1450",
    out: OutOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary JSON.")] = False,
) -> None:
    """Reachable volume, usable cylinder and dexterity maps of a robot (PNG + JSON)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from . import kinematics
    from . import workspace as ws_mod
    from .robot import load_robot

    r = load_robot(robot)
    folder = out_dir("workspace", out)
    ws = ws_mod.reachable_volume(r)
    cyl = ws_mod.usable_cylinder(r)
    sg = kinematics.singularity(r, kinematics.inverse(r, cyl.centre))
    figs = {
        "workspace.png": ws_mod.plot_workspace(r, ws, cyl),
        "dexterity_xz.png": ws_mod.plot_dexterity(r, plane="xz"),
        "dexterity_xy.png": ws_mod.plot_dexterity(r, plane="xy", offset=float(cyl.centre[2])),
    }
    for name, fig in figs.items():
        fig.savefig(folder / name, dpi=120)
        plt.close(fig)
    summary: dict[str, Any] = {
        "robot": r.name,
        "reachable_volume_m3": ws.volume,
        "reachable_z_range_m": list(ws.z_range),
        "usable_cylinder": {"diameter_m": cyl.diameter, "height_m": cyl.height,
                            "z_top_m": cyl.z_top, "z_bottom_m": cyl.z_bottom},
        "cond_J_at_cylinder_centre": float(sg.cond),
        "files": sorted(figs) + ["workspace.json"],
    }
    (folder / "workspace.json").write_text(json.dumps(summary, indent=2))
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
        return
    typer.echo(f"robot {r.name}")
    typer.echo(f"  reachable volume   {ws.volume:.4f} m^3 (actuator limits, ball-joint cone)")
    typer.echo(f"  usable cylinder    {cyl}")
    typer.echo(f"  cond(J) at its centre {float(sg.cond):.3g}")
    typer.echo(f"  wrote {folder}/ ({', '.join(summary['files'])})")


# click's base class of usage errors, found through typer's public BadParameter: typer
# 0.x either depends on click or vendors it in a private module, and this works for both
_CLICK_ERROR: type[Exception] = next(k for k in typer.BadParameter.__mro__
                                     if k.__name__ == "ClickException")


def _print_table(comp: Any) -> None:
    from rich.console import Console
    from rich.table import Table

    from .compare import COLUMNS

    sc = comp.scenario
    table = Table(title=f"{sc.name}: {sc.settings['description'] or sc.source}  "
                        "(* best in column)")
    table.add_column("controller", no_wrap=True, min_width=15)
    for _, head, _ in COLUMNS:
        table.add_column(head, justify="right")
    best = {key: comp.best(key) for key, _, _ in COLUMNS}
    for name, m in comp.metrics.items():
        if m["diverged"]:
            table.add_row(name, f"[red]diverged at {m['diverged_at']:.3f} s[/red]",
                          *[""] * (len(COLUMNS) - 1))
            continue
        cells = []
        for key, _, scale in COLUMNS:
            v = m[key]
            if not (isinstance(v, float) and math.isfinite(v)):
                cells.append("-")
                continue
            txt = f"{v * scale:.4g}"
            cells.append(f"[bold green]{txt}*[/bold green]" if name in best[key] else txt)
        table.add_row(name, *cells)
    for name, err in comp.errors.items():
        table.add_row(name, f"[red]failed: {err}[/red]", *[""] * (len(COLUMNS) - 1))
    Console(width=max(160, Console().width)).print(table)


def _run_comparison(command: str, scenario: str | None, controllers: list[str] | None,
                    out: Path | None, as_json: bool, quick: bool, report: bool,
                    strict: bool, sets: list[str] | None = None) -> None:
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from .compare import compare, metrics_document, write_outputs
    from .scenario import parse_assignments

    folder = out_dir(command, out)
    with Progress(TextColumn("{task.description:<18}"), BarColumn(), TextColumn(
            "{task.percentage:>3.0f}%"), TimeRemainingColumn(), transient=True,
            disable=as_json) as bar:
        tasks: dict[str, Any] = {}

        def progress(name: str, done: int, total: int) -> None:
            if name not in tasks:
                tasks[name] = bar.add_task(name, total=total)
            bar.update(tasks[name], completed=done)

        comp = compare(scenario, controllers=controllers, quick=quick, progress=progress,
                       values=parse_assignments(sets or []))
    files = write_outputs(comp, folder, figures=report, report=report)
    if as_json:
        typer.echo(json.dumps(metrics_document(comp), indent=2))
    else:
        _print_table(comp)
        typer.echo(f"wrote {folder}/ ({len(files)} files"
                   + (", open report.html" if "report.html" in files else "") + ")")
    bad = comparison_failures(comp)
    if strict and bad:
        typer.echo(f"--strict: {', '.join(bad)}", err=True)
        raise typer.Exit(EXIT_FAILED)


def comparison_failures(comp: Any) -> list[str]:
    """What makes ``--strict`` fail: each controller that failed or diverged, one phrase each."""
    bad = [f"{name} failed ({err})" for name, err in comp.errors.items()]
    bad += [f"{name} diverged at {m['diverged_at']:.4g} s"
            for name, m in comp.metrics.items() if m.get("diverged")]
    return bad


ScenarioArg = Annotated[str | None, typer.Argument(
    help="Built-in scenario name or TOML file (default: the built-in 'default').")]
QuickOpt = Annotated[bool, typer.Option("--quick", help="One cycle instead of the scenario's.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Also print metrics.json to stdout.")]
ReportOpt = Annotated[bool, typer.Option("--report/--no-report",
                                         help="Write the figures and report.html.")]
SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", help="KEY=VALUE: set a dotted scenario key (value as TOML, e.g. "
                  "robot.payload=2.0); repeatable.")]
StrictOpt = Annotated[bool, typer.Option(
    "--strict", help="Exit with status 1 when a controller failed or diverged.")]


@app.command()
def compare(
    scenario: ScenarioArg = None,
    controllers: Annotated[str | None, typer.Option(
        "--controllers", "-c", help="Comma-separated: pid,pd-gravity,computed-torque,"
        "lyapunov-pd,mpc (default: the scenario's).")] = None,
    out: OutOpt = None, as_json: JsonOpt = False, quick: QuickOpt = False,
    report: ReportOpt = True, strict: StrictOpt = False, sets: SetOpt = None,
) -> None:
    """Run controllers side by side on a scenario: table, metrics, figures, report.html."""
    names = None
    if controllers is not None:
        names = [c.strip() for c in controllers.split(",") if c.strip()]
    _run_comparison("compare", scenario, names, out, as_json, quick, report, strict, sets)


@app.command()
def run(
    scenario: Annotated[str, typer.Argument(help="Built-in scenario name or TOML file.")],
    controller: Annotated[str, typer.Option("--controller", "-c",
                                            help="The controller to run.")] = "computed-torque",
    out: OutOpt = None, as_json: JsonOpt = False, quick: QuickOpt = False,
    report: ReportOpt = True, strict: StrictOpt = False, sets: SetOpt = None,
) -> None:
    """Run one controller on a scenario, with the same outputs as compare."""
    _run_comparison("run", scenario, [controller], out, as_json, quick, report, strict, sets)


@app.command("export-mjcf")
def export_mjcf_cmd(
    robot: Annotated[str, typer.Argument(help="Preset name or robot TOML file.")] = "rl5-1450",
    output: Annotated[Path, typer.Option("--output", "-o", help="MJCF file to write.")] = Path(
        "robot.xml"),
    dt: Annotated[float, typer.Option("--dt", help="Physics time step, s.")] = 1e-4,
    voltage: Annotated[bool, typer.Option("--voltage",
                                          help="DC-motor (voltage) actuators, La = 0.")] = False,
) -> None:
    """Write the MuJoCo model (MJCF) of a robot: python -m mujoco.viewer --mjcf=FILE opens it."""
    from .plants.mjcf import export_mjcf
    from .robot import load_robot

    path = export_mjcf(load_robot(robot), output, dt, actuator="voltage" if voltage else "torque")
    typer.echo(f"wrote {path} (MuJoCo model of {robot}, physics step {dt:g} s)")


@app.command()
def scenarios(as_json: AsJsonOpt = False) -> None:
    """List the built-in scenarios."""
    from .scenario import builtin_scenarios, load_scenario

    listing = []
    for name in builtin_scenarios():
        sc = load_scenario(name)
        c, t = sc["control"], sc["trajectory"]
        listing.append({"name": name, "description": sc.settings["description"],
                        "robot": sc.plant_robot().name, "trajectory": t["kind"],
                        "plant": sc["plant"]["kind"], "controllers": list(c["controllers"])})
    if as_json:
        typer.echo(json.dumps(listing, indent=2))
        return
    for item in listing:
        typer.echo(f"{item['name']:14s} {item['description']}")


@app.command()
def view(
    scenario: Annotated[str, typer.Argument(help="Built-in scenario name or TOML file.")],
    controller: Annotated[str, typer.Option("--controller", "-c",
                                            help="The controller to run.")] = "computed-torque",
    quick: QuickOpt = False,
    speed: Annotated[float, typer.Option("--speed", help="Playback speed, x real time.")] = 1.0,
    loop: Annotated[bool, typer.Option("--loop", help="Replay again and again.")] = False,
) -> None:
    """Run one controller on a scenario, then replay the run in MuJoCo's viewer."""
    import mujoco

    from .compare import compare
    from .plants.mjcf import build_mjcf
    from .viewer import NoDisplayError, display_problem, play, replay_frames

    problem = display_problem()  # before the simulation, not a minute later
    if problem is not None:
        typer.echo(f"error: {problem}; the report of `deltarobot run {scenario} -c "
                   f"{controller}` has a 3D animation of the run instead", err=True)
        raise typer.Exit(EXIT_UNAVAILABLE)
    comp = compare(scenario, controllers=[controller], quick=quick)
    if controller in comp.errors:
        typer.echo(f"error: {controller} failed: {comp.errors[controller]}", err=True)
        raise typer.Exit(EXIT_FAILED)
    robot = comp.scenario.plant_robot()
    frames = replay_frames(robot, comp.results[controller])
    if frames.truncated_at is not None:
        typer.echo(f"the pose stops assembling at t = {frames.truncated_at:.4g} s "
                   "(the run diverged); replaying up to there", err=True)
    model = mujoco.MjModel.from_xml_string(build_mjcf(robot, comp.scenario["plant"]["dt"]))
    typer.echo(f"replaying {controller} on {comp.scenario.name} ({frames.t[-1]:.3g} s, the "
               "reference position in red); close the window to quit")
    try:
        play(model, frames, speed=speed, loop=loop)
    except NoDisplayError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(EXIT_UNAVAILABLE) from None


COMPILING = "compiling kernels (first run, about a minute)..."


def _announce_first_compile() -> None:
    """Print :data:`COMPILING` on stderr at the first kernel compile, if the cache is empty.

    numba's on-disk cache for this source tree (the folder :mod:`._jitcache` chose, or
    ``NUMBA_CACHE_DIR``) holds an index file per compiled function; when it holds none,
    this is the first run and the compile takes a while. numba's ``numba:compile`` event
    fires only on a real compile (not on a load from the cache).
    """
    import os

    from . import _jitcache

    folder = _jitcache.CACHE_DIR or os.environ.get("NUMBA_CACHE_DIR")
    if not folder or any(Path(folder).rglob("*.nbi")):
        return
    from numba.core import event

    class _Once(event.Listener):
        said = False

        def on_start(self, ev: event.Event) -> None:
            if not self.said:
                self.said = True
                typer.echo(COMPILING, err=True)

        def on_end(self, ev: event.Event) -> None:
            pass

    event.register("numba:compile", _Once())


class _CtrlC:
    """What Ctrl-C has done so far in this command (:func:`_quiet_after_interrupt`)."""

    def __init__(self) -> None:
        self.interrupted = False  # the SIGINT handler ran
        self.handled = False  # the command took it and is stopping: no more deliveries


@contextlib.contextmanager
def _quiet_after_interrupt() -> Iterator[_CtrlC]:
    """Ctrl-C raises ``KeyboardInterrupt`` as usual; once it has, the errors that
    finalizers of objects it left half built raise (``Exception ignored in ...``, e.g.
    llvmlite's when the signal lands in a numba compile) are not printed, then or at
    exit: the user asked to stop and gets one line.

    A ``KeyboardInterrupt`` raised while a finalizer or a callback from C runs is one
    Python cannot propagate: it reports it as unraisable and goes on. Such an interrupt
    is delivered again a moment later, in the code the finalizer interrupted, so Ctrl-C
    stops the run wherever it lands (without this, a Ctrl-C that landed in one was lost
    and the run went on to its end). Nothing is delivered once the command has taken
    the interrupt (``handled``) or the block is left."""
    ctrl_c = _CtrlC()
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield ctrl_c  # not ours to change (a thread, or a caller with its own handler)
        return
    inside = True
    lock = threading.Lock()  # no delivery once the block is left
    previous = sys.unraisablehook

    def on_sigint(signum: int, frame: Any) -> None:
        if ctrl_c.handled:
            return  # a delivery that raced the command's stop: it is stopping already
        ctrl_c.interrupted = True
        raise KeyboardInterrupt

    def deliver_again() -> None:
        with lock:
            if inside and not ctrl_c.handled:
                _thread.interrupt_main()  # runs on_sigint in the main thread, as a signal

    def on_unraisable(arg: Any) -> None:
        if (inside and ctrl_c.interrupted and arg.exc_type is not None
                and issubclass(arg.exc_type, KeyboardInterrupt)):
            # from a thread: raising here, in the finalizer, would be swallowed again
            threading.Timer(_REDELIVER_S, deliver_again).start()
            return
        if not ctrl_c.interrupted:
            previous(arg)

    signal.signal(signal.SIGINT, on_sigint)
    sys.unraisablehook = on_unraisable
    try:
        yield ctrl_c
    finally:
        with lock:
            inside = False
        signal.signal(signal.SIGINT, signal.default_int_handler)
        if not ctrl_c.interrupted:  # after Ctrl-C the hook stays quiet to the end
            sys.unraisablehook = previous


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the app and return its exit status (module doc).

    Bad input prints one line on stderr and returns 2.
    """
    with _quiet_after_interrupt() as ctrl_c:
        try:
            status = _run(argv, ctrl_c)
        except KeyboardInterrupt:  # delivered again just as _run was taking the first
            ctrl_c.handled = True
            status = EXIT_INTERRUPTED
        if ctrl_c.handled:  # (a command that stops on Ctrl-C itself says so itself)
            typer.echo("interrupted", err=True)
        return status


def _run(argv: list[str] | None, ctrl_c: _CtrlC) -> int:
    """The app's exit status; after Ctrl-C, EXIT_INTERRUPTED with the interrupt marked
    ``handled`` (main prints the line)."""
    try:
        _announce_first_compile()
        status = app(args=argv, standalone_mode=False)
    except typer.Exit as exc:
        return int(exc.exit_code)
    except (typer.Abort, KeyboardInterrupt):  # click < 8.2 and vendored click differ here
        status = EXIT_INTERRUPTED
    except Exception as exc:
        if not ctrl_c.interrupted:
            return _error_status(exc)
        # an error of something the interrupt left half built (e.g. numba's "no compiled
        # object yet" when it lands in llvmlite's callback): the user asked to stop
        status = EXIT_INTERRUPTED
    # without standalone mode, click returns the exit status of a typer.Exit raised in a
    # command (and a command's own return value, None for all of ours); typer's vendored
    # click turns Ctrl-C into status 130 silently
    if status == EXIT_INTERRUPTED:
        ctrl_c.handled = True
    return status if isinstance(status, int) else 0


def _error_status(exc: Exception) -> int:
    """Print the one line of an error a command raised and return the exit status; an
    error that is not one of bad input is raised again (a bug: its traceback helps)."""
    if isinstance(exc, DeltaError):
        typer.echo(f"error: {exc}", err=True)
        return EXIT_BAD_INPUT
    if isinstance(exc, _CLICK_ERROR):  # usage errors: unknown command or option, bad value
        msg = exc.format_message()  # type: ignore[attr-defined]
        if msg.strip():  # empty after the help of a bare command group, already shown
            typer.echo(f"error: {msg}", err=True)
        return int(exc.exit_code)  # type: ignore[attr-defined]
    if isinstance(exc, ValueError | OSError):
        typer.echo(f"error: {exc}", err=True)
        return EXIT_BAD_INPUT
    raise exc


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
