"""Scenarios: one TOML file names everything a comparison needs.

A scenario is the true robot (what the plant plays), what the controllers believe
(their model: payload and friction known only nominally), the trajectory, the
plant, the controllers with their options, sensors, disturbances and the seed::

    name = "default"
    seed = 0
    [robot]
    preset = "rl5-1450"          # or file = "my_robot.toml"
    payload = 1.0                # kg, what the platform really carries
    [model]                      # the controllers' model of the robot
    payload = 0.9                # kg
    friction_scale = 0.8         # x the plant's friction
    rod_model = "lumped"         # or "exact"
    [trajectory]
    kind = "pick-place"          # pick-place | circle | cubic-via | csv | samples
    cycle_time = 0.40            # s, one cycle there and back
    cycles = 3
    hold = 0.2                   # s at rest after the motion
    [plant]
    kind = "mujoco"              # or "model"
    dt = 1e-4                    # s, physics step (MuJoCo)
    integrator = "RK4"           # MuJoCo's; "Euler" is first order (see Scenario.run)
    [control]
    ts = 1e-3                    # s, 1 kHz
    compute_delay = 1            # samples
    controllers = ["pid", "pd-gravity", "computed-torque", "lyapunov-pd", "mpc"]
    [control.options.mpc]        # per-controller options (gains, horizon, ...)
    horizon = 20
    [sensors]
    encoder_bits = 20
    [disturbance]
    force = [0.0, 0.0, 0.0]      # N on the platform

Every key, type and range is in :data:`SCHEMA`; unknown keys and bad values raise
:class:`~deltarobot.errors.ConfigError` naming the file, key, value and what is
valid, before anything is simulated (reachability and motor feasibility of the
trajectory are checked too).

:meth:`Scenario.run` is the one way a run is wired: ``compare``, ``deltarobot run`` and
the sweeps' cases all call it (robots, reference, sensors and the feasibility check
are prepared once per scenario)::

    sc = load_scenario("default")
    result = sc.run("computed-torque")   # a SimResult

``control.controllers`` takes the names of :mod:`deltarobot.control` (built-ins, names
registered through the ``deltarobot.controllers`` entry points, ``"module:Class"``).
"""

from __future__ import annotations

import copy
import functools
import os
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .control import CONTROLLERS
from .errors import ConfigError, DeltaError, UnreachableError
from .robot import DeltaRobot, load_robot
from .scenario_schema import SCHEMA, _controller_name
from .scenario_schema import check_value as _check

if TYPE_CHECKING:
    from .control.base import Controller
    from .simresult import SimResult

__all__ = ["OPTIONS_PREFIX", "SCHEMA", "PreparedRun", "Scenario", "builtin_scenarios",
           "load_scenario", "parse_assignments"]

#: Dotted keys ``control.options.NAME.OPTION`` set one option of controller NAME
OPTIONS_PREFIX = "control.options."

@dataclass(frozen=True)
class PreparedRun:
    """What every run of a scenario shares, built and checked once.

    Attributes
    ----------
    plant_robot, model_robot : DeltaRobot
        The true robot the plant plays, and the controllers' model of it.
    trajectory : Trajectory
        The reference (reachable; feasible unless ``check_feasible = false``).
    sensors : SensorModel
    """

    plant_robot: DeltaRobot
    model_robot: DeltaRobot
    trajectory: Any
    sensors: Any


def _scenario_key(key: Any, source: str) -> tuple[str, str]:
    """(section, key) of a dotted ``SECTION.KEY``, else a ConfigError saying what is valid."""
    sections = sorted(s for s in SCHEMA if s)
    sec, _, k = key.partition(".") if isinstance(key, str) else ("", "", "")
    if not k or sec not in sections:
        raise ConfigError(f"{key!r} is not a scenario key; valid: {', '.join(SCHEMA[''])}, "
                          f"SECTION.KEY with SECTION one of {', '.join(sections)}, or "
                          f"{OPTIONS_PREFIX}NAME.OPTION", source=source, key=str(key))
    if k not in SCHEMA[sec]:
        raise ConfigError(f"[{sec}] has no key {k!r}; valid: {', '.join(SCHEMA[sec])}",
                          source=source, key=key)
    return sec, k


def _option_key(key: str, source: str) -> tuple[str, str]:
    """(controller, option) of ``control.options.NAME.OPTION``, checked against the
    controller's options."""
    from .control import option_names

    name, _, opt = key[len(OPTIONS_PREFIX):].rpartition(".")
    if not name or not opt:
        raise ConfigError(f"{key!r}: a controller option is {OPTIONS_PREFIX}NAME.OPTION",
                          source=source, key=key)
    try:
        valid = option_names(name)
    except DeltaError as exc:
        raise ConfigError(str(exc), source=source, key=key) from None
    if opt not in valid:
        raise ConfigError(f"{name} has no option {opt!r}; valid: {', '.join(valid)}",
                          source=source, key=key)
    return name, opt


def parse_assignments(items: Sequence[str], source: str = "--set") -> dict[str, Any]:
    """``{key: value}`` from ``KEY=VALUE`` strings (the CLI's ``--set``).

    The value is read as TOML (``2.5``, ``true``, ``[0, 0, -5]``, ``"text"``); one that is
    not valid TOML is taken as text (``plant.kind=model``). The keys are checked by
    :meth:`Scenario.with_values`.

    Raises
    ------
    ConfigError
        An item without ``=`` or with an empty key (naming it), or a key given twice.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"{item!r} is not KEY=VALUE (e.g. robot.payload=2.0)",
                              source=source)
        if key in out:
            raise ConfigError(f"{key!r} is set twice", source=source, key=key)
        try:
            out[key] = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            out[key] = text.strip()
    return out


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package (``default`` first)."""
    root = resources.files("deltarobot") / "scenarios"
    names = sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))
    return sorted(names, key=lambda n: n != "default")


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``settings`` has every key (defaults filled in)."""

    settings: dict[str, Any]
    source: str = "<dict>"
    base_dir: str = "."  #: folder that relative file names in the scenario start from

    @property
    def name(self) -> str:
        return str(self.settings["name"])

    def __getitem__(self, section: str) -> dict[str, Any]:
        return self.settings[section]

    def to_dict(self) -> dict[str, Any]:
        """Every setting (JSON-able), for saving with the results."""
        return copy.deepcopy(self.settings)

    def with_overrides(self, **sections: Mapping[str, Any]) -> Scenario:
        """A copy with some keys changed, validated again."""
        d = self.to_dict()
        for sec, val in sections.items():
            d.setdefault(sec, {}).update(val)
        return _from_dict(d, f"{self.source} (modified)", self._base_dir())

    def with_values(self, values: Mapping[str, Any], *, source: str | None = None) -> Scenario:
        """A copy with dotted keys set, validated again.

        Parameters
        ----------
        values : dict
            Dotted key -> value: ``"robot.payload"`` (``SECTION.KEY`` of :data:`SCHEMA`),
            a top-level key (``"seed"``), or ``"control.options.NAME.OPTION"``.
        source : str, optional
            Names the origin in errors (default: this scenario's source).

        Raises
        ------
        ConfigError
            Naming the key and what is valid (an unknown key, a controller without that
            option), or the value the scenario rejects.
        """
        src = source or f"{self.source} (modified)"
        d = self.to_dict()
        for key, value in values.items():
            if key in SCHEMA[""]:
                d[key] = copy.deepcopy(value)
            elif isinstance(key, str) and key.startswith(OPTIONS_PREFIX):
                name, opt = _option_key(key, src)
                d["control"]["options"].setdefault(name, {})[opt] = copy.deepcopy(value)
            else:
                sec, k = _scenario_key(key, src)
                d[sec][k] = copy.deepcopy(value)
        return _from_dict(d, src, self._base_dir())

    def _base_dir(self) -> Path:
        return Path(self.base_dir)

    # -- what the run needs -------------------------------------------------------------
    def plant_robot(self) -> DeltaRobot:
        """The true robot the plant plays, with the true payload (built once per process
        for the same settings: :data:`deltarobot.memo.ROBOTS`)."""
        from .memo import ROBOTS, settings_key

        key = settings_key("plant", self.source_stamps(), self.settings["robot"])
        return ROBOTS.get(key, self._plant_robot)

    def _plant_robot(self) -> DeltaRobot:
        r = self.settings["robot"]
        base = load_robot(r["preset"] if r["preset"] is not None
                          else str(self._base_dir() / r["file"]))
        return base.with_payload(r["payload"])

    def model_robot(self) -> DeltaRobot:
        """The robot the controllers believe in (nominal payload and friction)."""
        from .memo import ROBOTS, settings_key

        key = settings_key("model", self.source_stamps(), self.settings["robot"],
                           self.settings["model"])
        return ROBOTS.get(key, self._model_robot)

    def _model_robot(self) -> DeltaRobot:
        true = self.plant_robot()
        m = self.settings["model"]
        changes: dict[str, Any] = {}
        payload = m["payload"] if m["payload"] is not None else true.masses.payload
        masses: dict[str, Any] = {"payload": payload}
        if m["rod_model"] is not None:
            masses["rod_model"] = m["rod_model"]
        changes["masses"] = masses
        k = m["friction_scale"]
        if k != 1.0:
            fr = true.friction
            changes["friction"] = {"viscous": fr.viscous * k, "coulomb": fr.coulomb * k,
                                   "stribeck_torque": fr.stribeck_torque * k}
        return true.replace(**changes)

    def trajectory(self, robot: DeltaRobot | None = None, *, cycles: int | None = None) -> Any:
        """The reference (checked reachable on `robot`, default the plant's robot)."""
        from .trajectory.cartesian import circle
        from .trajectory.pick_place import pick_and_place
        from .trajectory.polynomial import ik_via

        robot = robot if robot is not None else self.plant_robot()
        t = self.settings["trajectory"]
        kind = t["kind"]
        centre = t["centre"]
        if kind == "pick-place":
            return pick_and_place(robot, cycle_time=t["cycle_time"], height=t["height"],
                                  width=t["width"], centre=centre, corners=t["corners"],
                                  cycles=cycles if cycles is not None else t["cycles"])
        if kind == "circle":
            from .workspace import usable_cylinder

            c = centre if centre is not None else usable_cylinder(robot).centre
            traj = circle(c, t["radius"], duration=t["duration"])
            _reachable(robot, traj, self.source)
            return traj
        if kind == "cubic-via":
            if t["times"] is None or t["points"] is None:
                raise ConfigError("cubic-via needs both times (s) and points (m)",
                                  source=self.source, key="trajectory.times")
            return ik_via(robot, t["times"], t["points"])
        if kind == "samples":
            from .trajectory.samples import from_file

            if t["file"] is None:
                raise ConfigError("samples needs file = 'path.csv' or 'path.npz' (named "
                                  "columns)", source=self.source, key="trajectory.file")
            return from_file(self._base_dir() / t["file"], robot=robot)
        # csv
        if t["file"] is None:
            raise ConfigError("csv needs file = 'path.csv' (columns t, x, y, z in s, m)",
                              source=self.source, key="trajectory.file")
        path = self._base_dir() / t["file"]
        try:
            data = np.loadtxt(path, delimiter=",", ndmin=2, comments="#",
                              skiprows=_header_rows(path))
        except (OSError, ValueError) as exc:
            raise ConfigError(f"cannot read {str(path)!r}: {exc}", source=self.source,
                              key="trajectory.file") from None
        if data.shape[1] != 4:
            raise ConfigError(f"{str(path)!r} has {data.shape[1]} columns; valid: 4 (t, x, y, "
                              "z in s, m)", source=self.source, key="trajectory.file")
        return ik_via(robot, data[:, 0].tolist(), data[:, 1:].tolist())

    @cached_property
    def prepared(self) -> PreparedRun:
        """The robots, the reference and the sensors of a run, checked once:
        reachability on both robots and (unless disabled) torque/speed/voltage
        feasibility. Raises :class:`ConfigError` naming what fails.

        Within a process, scenarios with the same robot, model, trajectory and sensors
        settings (and files) share one (:data:`deltarobot.memo.PREPARED`)."""
        from .memo import PREPARED, settings_key

        sections = {k: self.settings[k] for k in ("robot", "model", "trajectory", "sensors")}
        key = settings_key(self.source_stamps(), sections)
        return PREPARED.get(key, self._prepare)

    def source_stamps(self) -> list[Any]:
        """Stamps (:func:`deltarobot.memo.file_stamp`) of the files the settings name:
        the robot file, a csv trajectory."""
        from .memo import file_stamp

        base = self._base_dir()
        out: list[Any] = [_resolved(str(base), os.getcwd())]
        if self.settings["robot"]["file"] is not None:
            out.append(file_stamp(base / self.settings["robot"]["file"]))
        t = self.settings["trajectory"]
        if t["kind"] == "csv" and t["file"] is not None:
            out.append(file_stamp(base / t["file"]))
        return out

    def _prepare(self) -> PreparedRun:
        from .memo import TRAJECTORIES, settings_key

        true = self.plant_robot()
        model = self.model_robot()
        # a reference depends on the robot's geometry and joint limits alone (placing it,
        # checking it is reachable, converting it to joint space), not on the payload a
        # sweep may vary
        key = settings_key(self.source_stamps(), self.settings["trajectory"], true.name,
                           repr(true.geometry), repr(true.limits))
        traj = TRAJECTORIES.get(key, lambda: self.trajectory(true))
        if self.settings["trajectory"]["check_feasible"]:
            self._check_feasible(true, TRAJECTORIES.get(key + " joint",
                                                        lambda: traj.to_joint(true)))
        return PreparedRun(true, model, traj, self.sensors())

    def _check_feasible(self, true: DeltaRobot, traj: Any) -> None:
        from .trajectory.feasibility import check

        f = check(true, traj, margin=self.settings["trajectory"]["margin"])
        if not f.ok:
            name = f.limiting
            when, arm = f.worst[name]
            raise ConfigError(
                f"the trajectory is infeasible for {true.name!r}: peak {name} "
                f"{f.peaks[name]:.4g} exceeds the limit {f.limits[name]:.4g} (arm {arm}, "
                f"t = {when:.4g} s); use a longer cycle_time or a robot with stronger "
                "motors", source=self.source, key="trajectory.cycle_time")

    def check(self) -> None:
        """Everything that can fail before simulating: :attr:`prepared` and every
        controller of ``control.controllers`` built with its options."""
        for name in self.settings["control"]["controllers"]:
            self._design(name)

    def _design(self, name: str) -> Any:
        """Controller `name` on the prepared model; a built-in one is reused within the
        process for the same design settings (:data:`deltarobot.memo.DESIGNS`)."""
        from .memo import DESIGNS, robot_key, settings_key

        model = self.prepared.model_robot
        if name not in CONTROLLERS:  # one's own: built every time (its reset is its own)
            return self.controller(name, model)
        c = self.settings["control"]
        # a design depends on the model robot, the period, the options and what the
        # scenario passes to the controller (compute delay, the reference) alone: cases
        # that vary only the plant's robot share it
        key = settings_key(name, robot_key(model), c["ts"], c["options"].get(name, {}),
                           self._passed(name)[1])
        return DESIGNS.get(key, lambda: self.controller(name, model))

    def _passed(self, name: str) -> tuple[dict[str, Any], dict[str, Any]]:
        """The options this scenario passes to controller `name` (a controller's own
        options in the file take precedence), and the settings they come from (JSON,
        for the design's key)."""
        from . import control

        names = control.option_names(name)
        opts: dict[str, Any] = {}
        source: dict[str, Any] = {}
        if "period" in names or "reference" in names:
            traj = self.prepared.trajectory
            source["trajectory"] = self.settings["trajectory"]
            source["stamps"] = self.source_stamps()
            if "period" in names:  # learning control: the reference's cycle
                from .control.ilc import cycle_options

                opts.update(cycle_options(traj))
            if "reference" in names:  # a law that scales its gains along the motion
                opts["reference"] = traj
        for key in ("compute_delay", "delay"):  # a law that models the loop's compute delay
            if key in names:
                opts[key] = source[key] = int(self.settings["control"]["compute_delay"])
        return opts, source

    def run(self, controller: str | Controller, *, progress: Any = None,
            compiled: bool | None = None) -> SimResult:
        """Run one controller on this scenario.

        Parameters
        ----------
        controller : str or Controller
            A controller name (built with its ``[control.options.NAME]``) or a
            controller object (built on :attr:`prepared`'s model robot).
        progress : callable(done, total), optional
            See :func:`deltarobot.simulate`.
        compiled : bool, optional
            See :func:`deltarobot.simulate` (default: the compiled loop when it applies).

        Returns
        -------
        SimResult
            With the scenario's plant, hold, sensors, compute delay, disturbance and seed.

        Notes
        -----
        The MuJoCo plant steps with ``plant.integrator``, by default MuJoCo's RK4.
        MuJoCo's semi-implicit Euler is first order: at dt = 0.1 ms its position leads
        the true motion by about dt/2 times the speed (6e-5 rad after a 0.1 rad PD
        move in 0.1 s, against 2e-7 rad with RK4, both against the reduced model
        integrated at rtol 1e-10), which makes the smallest tracking errors of the
        robustness sweep up to 1.6 times larger than the same run's on RK4 or on the
        reduced model. RK4 costs about four times Euler's step.
        """
        from .simulate import simulate

        run = self.prepared
        ctrl = self._design(controller) if isinstance(controller, str) else controller
        c, p = self.settings["control"], self.settings["plant"]
        force = self.settings["disturbance"]["force"]
        plant: Any = p["kind"]
        if plant == "mujoco":
            from .plants.mujoco import MujocoPlant

            plant = MujocoPlant(run.plant_robot, dt=p["dt"], input=ctrl.command,
                                integrator=p["integrator"])
        res = simulate(run.plant_robot, ctrl, run.trajectory, plant=plant,
                       plant_dt=p["dt"], hold=self.settings["trajectory"]["hold"],
                       sensors=run.sensors, compute_delay=c["compute_delay"],
                       external_force=force if any(force) else None,
                       seed=int(self.settings["seed"]), progress=progress, compiled=compiled)
        res.meta["plant"] = p["kind"]
        if p["kind"] == "mujoco":
            res.meta["plant_integrator"] = p["integrator"]
        return res

    def controller(self, name: str, model: DeltaRobot | None = None) -> Any:
        """Build controller `name` with its [control.options.NAME]."""
        from . import control

        model = model if model is not None else self.model_robot()
        c = self.settings["control"]
        opts = {**self._passed(name)[0], **c["options"].get(name, {})}
        try:
            return control.make(name, model, c["ts"], **opts)
        except (ValueError, TypeError) as exc:
            raise ConfigError(str(exc), source=self.source,
                              key=f"control.options.{name}") from None

    def sensors(self) -> Any:
        from .sensors import SensorModel

        s = self.settings["sensors"]
        return SensorModel(encoder_bits=s["encoder_bits"], noise=s["noise"], delay=s["delay"],
                           velocity=s["velocity"], velocity_cutoff=s["velocity_cutoff"])


@functools.lru_cache(maxsize=64)
def _resolved(folder: str, cwd: str) -> str:
    """The absolute, resolved form of a folder name relative to `cwd` (the current
    folder; resolved once per process)."""
    return str((Path(cwd) / folder).resolve())


def _header_rows(path: Path) -> int:
    with open(path) as fh:
        first = fh.readline()
    try:
        [float(x) for x in first.split(",")]
        return 0
    except ValueError:
        return 1


def _reachable(robot: DeltaRobot, traj: Any, source: str) -> None:
    from . import kinematics

    t = np.linspace(0.0, traj.duration, 201)
    try:
        kinematics.inverse(robot, traj.sample(t)[0])
    except UnreachableError as exc:
        k = exc.index[0] if exc.index else 0
        raise ConfigError(f"the path leaves the workspace at t = {t[k]:.4g} s: {exc}",
                          source=source, key="trajectory") from None


def load_scenario(x: str | Path | Mapping[str, Any] | Scenario | None = None) -> Scenario:
    """A scenario from a built-in name (default ``"default"``), a TOML file or a dict."""
    if x is None:
        x = "default"
    if isinstance(x, Scenario):
        return x
    if isinstance(x, Mapping):
        return _from_dict(x, "<dict>", Path("."))
    name = str(x)
    if name in builtin_scenarios():
        res = resources.files("deltarobot") / "scenarios" / f"{name}.toml"
        return _from_dict(tomllib.loads(res.read_text()), f"scenario {name!r}", Path("."))
    path = Path(name)
    if not path.is_file():
        raise ConfigError(f"no scenario file or built-in scenario named {name!r}; built-in: "
                          f"{', '.join(builtin_scenarios())}", source=name)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {exc}", source=str(path)) from None
    return _from_dict(data, str(path), path.parent)


def _table(raw: Any, valid: Any, source: str, key: str | None) -> Mapping[str, Any]:
    """`raw` if it is a table whose keys are all in `valid`, else a ConfigError."""
    if not isinstance(raw, Mapping):
        raise ConfigError(f"must be a table, not {raw!r}", source=source, key=key)
    bad = sorted(set(raw) - set(valid))
    if bad:
        raise ConfigError(f"unknown key {bad[0]!r}; valid keys: {', '.join(valid)}",
                          source=source, key=key)
    return raw


def _from_dict(data: Mapping[str, Any], source: str, base: Path) -> Scenario:
    sections = sorted(set(SCHEMA) - {""})
    top = _table(data, sorted({*SCHEMA[""], *sections}), source, None)
    out: dict[str, Any] = {k: _check(spec, top[k], source, k) if k in top else spec.default
                           for k, spec in SCHEMA[""].items()}
    for sec in sections:
        keys = SCHEMA[sec]
        raw = _table(data.get(sec, {}), keys, source, sec)
        out[sec] = {k: (_check(s, raw[k], source, f"{sec}.{k}") if k in raw
                        else copy.deepcopy(s.default)) for k, s in keys.items()}
    r = out["robot"]
    if (r["preset"] is None) == (r["file"] is None):
        raise ConfigError("give exactly one of preset = 'NAME' or file = 'robot.toml'",
                          source=source, key="robot")
    opts = out["control"]["options"]
    for name, o in opts.items():
        _controller_name(name, source, "control.options")
        if not isinstance(o, Mapping):
            raise ConfigError(f"must be a table of options, not {o!r}", source=source,
                              key=f"control.options.{name}")
    sc = Scenario(settings=out, source=source, base_dir=str(base))
    # robots resolve now, so a bad robot fails here with its own file and key
    sc.plant_robot()
    sc.model_robot()
    return sc
