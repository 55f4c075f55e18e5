"""The generated C against the Python implementation.

References: the Python kinematics, dynamics and controllers (the numba kernels the C
is generated to reproduce, computed by a different program: the C is compiled by gcc
from text, the Python by numba from the kernels) on 10,000 random states per robot,
and a closed-loop run of the pick cycle on the reduced-model plant driven once by the
Python controller and once by the C step. The build itself is checked with the
project's compiler flags and ``nm -u`` (the C library subset).

Skips only when gcc or make is missing, and fails then under ``CI=true``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import deltarobot as dr
from deltarobot import control
from deltarobot.codegen import generate
from deltarobot.codegen.binding import CController, CLibrary, build
from deltarobot.errors import ConfigError, DeltaError, UnreachableError
from deltarobot.sensors import Sensor, SensorModel
from deltarobot.simulate import simulate
from deltarobot.trajectory.pick_place import pick_and_place

FLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror"]
ALLOWED_LIBM = {"sqrt", "atan2", "acos", "sin", "cos", "tanh"}
N_STATES = 10_000
ROBOTS = ("rl5-1450", "lab")
# (name in files, controller, options)
LAWS = [("pid", "pid", {}), ("pd-gravity", "pd-gravity", {}),
        ("ct-pd", "computed-torque", {"outer": "pd"}),
        ("ct-pid", "computed-torque", {"outer": "pid"}),
        ("lyapunov-pd", "lyapunov-pd", {})]


def _toolchain() -> None:
    missing = [t for t in ("gcc", "make", "nm") if shutil.which(t) is None]
    if missing:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(f"{', '.join(missing)} missing: CI must compile the generated C")
        pytest.skip(f"{', '.join(missing)} not installed")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """{(robot, law, rod model): CLibrary}, built on first use."""
    _toolchain()
    cache: dict[tuple[str, str, str], CLibrary] = {}

    def get(robot: str, law: str, rod: str = "lumped") -> CLibrary:
        key = (robot, law, rod)
        if key not in cache:
            name, ctrl, opts = next(x for x in LAWS if x[0] == law)
            r = dr.load_robot(robot).replace(masses={"rod_model": rod})
            folder = tmp_path_factory.mktemp(f"{robot}-{law}-{rod}")
            code = generate(r, ctrl, folder, **opts)
            build(code)
            cache[key] = CLibrary(code)
        return cache[key]

    return get


def _rel(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-state norm-wise relative difference ||a - b|| / ||b|| over the last axes."""
    axes = tuple(range(1, a.ndim))
    return np.sqrt(((a - b) ** 2).sum(axis=axes)) / np.sqrt((b**2).sum(axis=axes))


def _points(robot: dr.DeltaRobot, n: int, seed: int) -> np.ndarray:
    """n points around and beyond the workspace (a third to a half of them unreachable)."""
    rng = np.random.default_rng(seed)
    g = robot.geometry
    z_mid = -(0.3 * g.la + 0.75 * g.lb)
    r = 0.5 * (g.la + g.lb) * np.sqrt(rng.uniform(size=n))
    a = rng.uniform(0, 2 * np.pi, n)
    z = z_mid + rng.uniform(-1.0, 1.0, n) * (g.la + g.lb) * 0.4
    return np.stack([r * np.cos(a), r * np.sin(a), z], axis=-1)


def _states(robot: dr.DeltaRobot, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """n assembled poses (IK of reachable points) and random speeds, rad/s."""
    pts = _points(robot, 3 * n, seed)
    theta, ok = dr.kinematics.inverse(robot, pts, on_unreachable="nan", return_mask=True)
    theta = theta[ok][:n]
    assert len(theta) == n
    w = np.random.default_rng(seed + 1).uniform(-8.0, 8.0, (n, 3))
    return np.ascontiguousarray(theta), w


# --- the build ------------------------------------------------------------------------


@pytest.mark.parametrize("law", [x[0] for x in LAWS])
def test_compiles_warning_free_with_the_libm_subset(built, tmp_path, law):
    lib = built("rl5-1450", law)
    code = lib.code
    text = code.makefile.read_text()
    assert " ".join(FLAGS) in text
    undefined = undefined_symbols(code, tmp_path)
    assert undefined <= ALLOWED_LIBM, undefined - ALLOWED_LIBM
    assert "sin" in undefined  # the listing is real: the kinematics call sin
    assert code.static_library.exists() and code.shared_library.exists()
    src = code.source.read_text()
    assert "malloc" not in src and "main(" not in code.harness.read_text()


# --- kinematics -----------------------------------------------------------------------


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_inverse_matches_python_with_the_failing_arm(built, robot_name):
    lib = built(robot_name, "ct-pid")
    robot = lib.code.controller.robot
    pts = _points(robot, N_STATES, seed=11)
    theta_c, st = lib.inverse(pts)
    theta_py, ok = dr.kinematics.inverse(robot, pts, on_unreachable="nan", return_mask=True)
    assert 0.2 < ok.mean() < 0.9  # both kinds of points are tested
    np.testing.assert_array_equal(st == 0, ok)
    assert _rel(theta_c[ok], theta_py[ok]).max() <= 1e-12
    kinds = set()
    for k in np.flatnonzero(~ok):
        with pytest.raises(UnreachableError) as exc:
            dr.kinematics.inverse(robot, pts[k])
        assert st[k] == exc.value.arm, (pts[k], st[k], exc.value.arm)
        kinds.add("limits" in str(exc.value))
    assert kinds == {True, False}  # out-of-reach and outside-the-limits both occur


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_forward_and_jacobian_match_python(built, robot_name):
    lib = built(robot_name, "ct-pid")
    robot = lib.code.controller.robot
    theta = np.random.default_rng(5).uniform(-np.pi, np.pi, (N_STATES, 3))
    p_c, st = lib.forward(theta)
    p_py, case = dr.kinematics.forward(robot, theta, on_unreachable="nan", return_case=True)
    good = case < 3
    assert 0.1 < good.mean() < 0.95  # assembling and failing poses both tested
    np.testing.assert_array_equal(st == 0, good)
    np.testing.assert_array_equal(st[~good], case[~good])
    assert np.isnan(p_c[~good]).all()
    assert _rel(p_c[good], p_py[good]).max() <= 1e-12
    th, _ = _states(robot, N_STATES, seed=3)
    assert _rel(lib.jacobian(th), dr.kinematics.jacobian(robot, th)).max() <= 1e-12


# --- dynamics -------------------------------------------------------------------------


@pytest.mark.parametrize("rod", ["lumped", "exact"])
@pytest.mark.parametrize("robot_name", ROBOTS)
def test_dynamics_match_python(built, robot_name, rod):
    lib = built(robot_name, "ct-pid", rod)
    robot = lib.code.controller.robot
    assert robot.masses.rod_model == rod
    theta, w = _states(robot, N_STATES, seed=7)
    m_ref = dr.dynamics.mass_matrix(robot, theta)
    g_ref = dr.dynamics.gravity(robot, theta)
    h_ref = dr.dynamics.bias(robot, theta, w)
    assert _rel(lib.mass_matrix(theta), m_ref).max() <= 1e-12
    assert _rel(lib.gravity(theta), g_ref).max() <= 1e-12
    m, h, g, st = lib.model(theta, w)
    assert (st == 0).all()
    assert _rel(m, m_ref).max() <= 1e-12
    assert _rel(g, g_ref).max() <= 1e-12
    assert _rel(h, h_ref).max() <= 1e-12


def test_rotor_inertia_is_in_the_c_mass_matrix(built):
    # Ia contains Im Kr^2: the C M matches Python only if it carries the rotor term
    lib = built("rl5-1450", "ct-pid")
    robot = lib.code.controller.robot
    d = robot.to_dict()
    d["actuator"] = dict(d["actuator"], rotor_inertia=0.0)
    bare = dr.load_robot(d)
    assert robot.reflected_rotor_inertia > 0.0
    theta, _ = _states(robot, 10, seed=2)
    m_c = lib.mass_matrix(theta)
    diff = m_c - dr.dynamics.mass_matrix(bare, theta)
    np.testing.assert_allclose(np.einsum("nii->ni", diff), robot.reflected_rotor_inertia,
                               rtol=1e-9)


def test_model_reports_unassembled_poses(built):
    lib = built("lab", "ct-pid")
    robot = lib.code.controller.robot
    cand = np.random.default_rng(0).uniform(-np.pi, np.pi, (200, 3))
    _, case = dr.kinematics.forward(robot, cand, on_unreachable="nan", return_case=True)
    theta = np.stack([cand[np.flatnonzero(case == 4)[0]], [np.nan, 0.0, 0.0]])
    _, _, _, st = lib.model(theta, np.zeros((2, 3)))
    assert st[0] == 4
    assert st[1] == 7
    assert np.isnan(lib.gravity(theta)).all() and np.isnan(lib.mass_matrix(theta)).all()


# --- controllers in closed loop -------------------------------------------------------


def _setup(robot_name: str):
    plant_payload, model_payload = {"rl5-1450": (1.0, 0.9), "lab": (0.1, 0.0)}[robot_name]
    base = dr.load_robot(robot_name)
    return base.with_payload(plant_payload), base.with_payload(model_payload)


@pytest.mark.parametrize("law", [x[0] for x in LAWS])
@pytest.mark.parametrize("robot_name", ROBOTS)
def test_closed_loop_pick_cycle_same_torques(tmp_path, robot_name, law):
    _closed_loop(tmp_path, robot_name, law, "lumped")


def test_closed_loop_exact_rods(tmp_path):
    _closed_loop(tmp_path, "rl5-1450", "ct-pid", "exact")


def _closed_loop(tmp_path, robot_name: str, law: str, rod: str) -> None:
    _toolchain()
    plant, model = _setup(robot_name)
    plant = plant.replace(masses={"rod_model": "exact"})  # a plant is the truth
    model = model.replace(masses={"rod_model": rod})
    _, name, opts = next(x for x in LAWS if x[0] == law)
    py_ctrl = control.make(name, model, 1e-3, **opts)
    code = generate(model, control.make(name, model, 1e-3, **opts), tmp_path)
    build(code)
    c_ctrl = CController(CLibrary(code))
    assert c_ctrl.preview == py_ctrl.preview
    traj = pick_and_place(model, cycle_time=0.4)
    sens = SensorModel(noise=1e-6)  # the default encoders plus noise: a busy signal
    a = simulate(plant, py_ctrl, traj, plant="model", sensors=sens, seed=4, hold=0.05)
    b = simulate(plant, c_ctrl, traj, plant="model", sensors=sens, seed=4, hold=0.05)
    assert a.diverged_at is None and b.diverged_at is None
    assert a.meta["compiled"] and not b.meta["compiled"]  # numba loop vs Python loop + C
    scale = np.abs(a.tau_cmd).max()
    assert scale > 1.0  # the robot was moved
    np.testing.assert_allclose(b.tau_cmd, a.tau_cmd, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.theta, a.theta, rtol=0, atol=1e-12)


def test_controller_status_on_a_bad_pose(built):
    lib = built("lab", "ct-pid")
    ctrl = CController(lib)
    ctrl.reset()
    ref = np.zeros((lib.rows, 3))
    with pytest.raises(DeltaError, match="status 7"):
        ctrl.compute(np.array([np.nan, 0.0, 0.0]), np.zeros(3), ref, ref, ref)


# --- encoders and the speed estimator -------------------------------------------------


@pytest.mark.parametrize("sens", [SensorModel(), SensorModel(velocity="backward"),
                                  SensorModel(encoder_bits=12, velocity_cutoff=150.0),
                                  SensorModel(encoder_bits=None)],
                         ids=["bdf2", "backward", "12bit-filtered", "ideal"])
def test_estimator_matches_the_simulation_sensor(tmp_path, sens):
    _toolchain()
    robot = dr.load_robot("rl5-1450")
    code = generate(robot, "pid", tmp_path, sensors=sens)
    build(code)
    lib = CLibrary(code)
    traj = pick_and_place(robot, cycle_time=0.4)
    theta = np.ascontiguousarray(traj.sample(np.arange(400) * 1e-3)[0])
    meas_c, rate_c = lib.estimate(theta)
    py = Sensor(sens, robot, 1e-3, len(theta))
    meas_py = np.empty_like(theta)
    rate_py = np.empty_like(theta)
    for k in range(len(theta)):
        m, w = py.measure(theta[k])
        meas_py[k] = m
        rate_py[k] = w
    np.testing.assert_array_equal(meas_c, meas_py)
    np.testing.assert_allclose(rate_c, rate_py, rtol=1e-12, atol=1e-9)
    assert np.abs(rate_py).max() > 1.0


# --- the command and its errors -------------------------------------------------------


def test_cli_writes_the_folder(tmp_path):
    from deltarobot.cli import main

    out = tmp_path / "gen"
    assert main(["codegen", "--robot", "lab", "--controller", "computed-torque",
                 "--set", "outer=pd", "-o", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["Makefile", "README.md", "lab_computed_torque_pd.c",
                     "lab_computed_torque_pd.h", "lab_computed_torque_pd_harness.c"]
    text = (out / "lab_computed_torque_pd.c").read_text()
    wn = control.default_bandwidth(1e-3)
    assert f"DR_KP[3] = {{{wn**2!r}, {wn**2!r}, {wn**2!r}}}" in text  # PD: Kp = wn^2
    assert "static const double DR_LA = 0.2;  /* m; [geometry] la" in text
    readme = (out / "README.md").read_text()
    assert "interrupt" in readme and "malloc" in readme


def test_cli_bad_input_is_one_line_exit_2(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(_src()))
    for args, msg in ((["--controller", "adaptive"], "no C generator"),
                      (["--set", "outer=pi"], "outer"),
                      (["--robot", "nosuch"], "nosuch")):
        proc = subprocess.run([sys.executable, "-c", "import sys; from deltarobot.cli import "
                               "main; sys.exit(main())", "codegen", *args, "-o",
                               str(tmp_path)], capture_output=True, text=True, env=env)
        assert proc.returncode == 2, proc.stderr
        assert msg in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr


def _src():
    from pathlib import Path

    import deltarobot

    return Path(deltarobot.__file__).resolve().parents[1]


def test_stribeck_friction_is_refused(tmp_path):
    robot = dr.load_robot("lab").replace(friction={"stribeck_torque": 0.1,
                                                   "stribeck_velocity": 0.5})
    with pytest.raises(ConfigError, match="stribeck_torque = 0.1"):
        generate(robot, "pid", tmp_path)


def test_generate_rejects_bad_arguments(tmp_path):
    from deltarobot.errors import InputError

    with pytest.raises(InputError, match="ts = -1"):
        generate("lab", "pid", tmp_path, ts=-1)
    with pytest.raises(ConfigError, match="'adaptive' has no C generator"):
        generate("lab", "adaptive", tmp_path)
    with pytest.raises(ConfigError, match="outer"):
        generate("lab", "computed-torque", tmp_path, outer="pi")
    ctrl = control.make("pid", dr.load_robot("lab"))
    with pytest.raises(InputError, match="options apply"):
        generate("lab", ctrl, tmp_path, kp=1.0)
    with pytest.raises(InputError, match="controller = 3"):
        generate("lab", 3, tmp_path)


def test_gains_and_options_are_those_of_the_python_controller(tmp_path):
    robot = dr.load_robot("rl5-1450")
    code = generate(robot, "lyapunov-pd", tmp_path, wn=80.0, lead=0.0)
    py = control.make("lyapunov-pd", robot, 1e-3, wn=80.0, lead=0.0)
    text = code.source.read_text()
    kp = ", ".join(repr(float(v)) for v in py.kp)
    assert f"DR_KP[3] = {{{kp}}};" in text
    assert code.rows == 1 and "DR_LEAD" not in text  # lead 0: the reference row 0 only
    assert "#define DR_REF_ROWS 1" in code.header.read_text()


def test_closed_loop_comparison_sees_a_different_controller(tmp_path):
    # the same run with C generated for other gains must differ: the loop really
    # runs the C step (it agrees with Python bit for bit in the tests above)
    _toolchain()
    plant, model = _setup("lab")
    code = generate(model, "computed-torque", tmp_path, wn=90.0)
    build(code)
    traj = pick_and_place(model, cycle_time=0.4)
    a = simulate(plant, control.make("computed-torque", model), traj, duration=0.1)
    b = simulate(plant, CController(CLibrary(code)), traj, duration=0.1)
    assert np.abs(a.tau_cmd - b.tau_cmd).max() > 1e-3


def test_readme_interrupt_example_compiles(built, tmp_path):
    lib = built("lab", "ct-pid")
    compile_readme_example(lib.code, tmp_path)


def undefined_symbols(code, tmp_path) -> set[str]:
    """Compile the generated source and harness again by hand with exactly FLAGS
    (warnings are errors); the symbols the source's object needs from outside."""
    obj = tmp_path / "x.o"
    subprocess.run(["gcc", *FLAGS, "-c", str(code.source), "-o", str(obj)], check=True)
    subprocess.run(["gcc", *FLAGS, "-c", str(code.harness), "-o", str(tmp_path / "h.o")],
                   check=True)
    return set(subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True,
                              check=True).stdout.split()) - {"U"}


def compile_readme_example(code, tmp_path) -> None:
    """Compile (with FLAGS) the C example of the generated folder's README, with stubs
    for the drive's functions it calls; fail with gcc's message."""
    readme = code.readme.read_text()
    example = readme.split("```c\n", 1)[1].split("```", 1)[0]
    stubs = ("#include <stdint.h>\n"
             "static void read_encoders(int64_t c[3]) { c[0] = c[1] = c[2] = 0; }\n"
             "static void fault_stop(void) {}\n"
             "static void write_torque_commands(const double t[3]) { (void)t; }\n"
             "static void advance_reference(void) {}\n")
    src = tmp_path / "isr.c"
    src.write_text(stubs + example)
    proc = subprocess.run(["gcc", *FLAGS, "-I", str(code.folder), "-c", str(src), "-o",
                           str(tmp_path / "isr.o")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
