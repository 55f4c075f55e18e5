"""Exit statuses of ``python -m deltarobot``, run as a separate process, one error path each.

The command runs as a user runs it (its own interpreter, ``PYTHONPATH`` at this tree's
``src``), so what is checked is the status the shell sees. The expected statuses are the
contract of the command's documentation (0 success, 1 a result that fails its check,
2 bad input, 3 no display for the viewer, 130 Ctrl-C); each case also checks the one
line that says why.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from deltarobot import cli

SRC = Path(__file__).resolve().parents[1] / "src"

# PID with every gain zero: nothing holds the arms up, so the run diverges (the computed
# torque controller beside it tracks); the reduced-model plant keeps it fast
DIVERGING = """
name = "diverging"
description = "a PID with zero gains beside computed torque"
[robot]
preset = "example"
payload = 0.0
[trajectory]
kind = "pick-place"
cycle_time = 1.0
cycles = {cycles}
hold = 0.0
[plant]
kind = "{plant}"
[control]
controllers = {controllers}
[control.options.pid]
kp = 0.0
ki = 0.0
kd = 0.0
"""

# the base is feasible; its one case asks a 0.05 s pick cycle, which the motors cannot
# follow, so the case fails its feasibility check when it runs
FAILING_SWEEP = """
name = "failing"
base = "default"
cases = 1
[base_overrides.plant]
kind = "model"
[base_overrides.trajectory]
cycles = 1
[[axis]]
key = "control.controllers"
values = ["pid"]
[[axis]]
key = "trajectory.cycle_time"
values = [0.05]
"""


def _env(**extra: str | None) -> dict[str, str]:
    """This environment with this tree's src first on the path; None removes a variable."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(SRC) + os.pathsep + env.get("PYTHONPATH", "")
    for key, value in extra.items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value
    return env


def deltarobot(*args: str, cwd: Path, **env: str | None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "deltarobot", *args], cwd=cwd,
                          env=_env(**env), capture_output=True, text=True, timeout=600,
                          stdin=subprocess.DEVNULL)


def _scenario(tmp_path: Path, controllers: str = '["pid", "computed-torque"]',
              plant: str = "model", cycles: int = 1) -> Path:
    path = tmp_path / "diverging.toml"
    path.write_text(DIVERGING.format(controllers=controllers, plant=plant, cycles=cycles))
    return path


def test_success_is_0_and_json_is_clean(tmp_path):
    r = deltarobot("robots", "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert {d["name"] for d in json.loads(r.stdout)} >= {"example", "lab", "rl5-1450"}


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("ik", "0", "0", "-5"), "unreachable for arm"),  # a DeltaError
        (("frobnicate",), "No such command"),  # usage
        (("robots", "--no-such-option"), "No such option"),
        (("trajectory", "pick-place", "--robot", "nosuchrobot"), "no robot file or preset"),
        (("compare", "nosuchscenario"), "nosuchscenario"),
    ],
)
def test_bad_input_is_2(tmp_path, args, needle):
    r = deltarobot(*args, cwd=tmp_path)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert needle in r.stderr
    assert "Traceback" not in r.stderr


def test_infeasible_trajectory_is_1(tmp_path):
    # 0.15 s for the 25/305/25 mm cycle needs several times the rl5-1450's motor torque
    r = deltarobot("trajectory", "pick-place", "--cycle", "0.15", cwd=tmp_path)
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert "NOT feasible" in r.stdout


def test_failed_sweep_case_is_1(tmp_path):
    spec = tmp_path / "failing.toml"
    spec.write_text(FAILING_SWEEP)
    r = deltarobot("sweep", str(spec), "--case", "0", cwd=tmp_path)
    assert r.returncode == 1, (r.stdout, r.stderr)
    out = json.loads(r.stdout)
    assert out["status"] == "failed" and "infeasible" in out["error"]


def test_compare_strict_is_1_when_a_controller_diverged(tmp_path):
    sc = _scenario(tmp_path)
    r = deltarobot("compare", str(sc), "--no-report", "--out", str(tmp_path / "a"),
                   "--strict", cwd=tmp_path)
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert "pid diverged" in r.stderr
    # the outputs are written all the same, and without --strict the status is 0
    assert (tmp_path / "a" / "metrics.json").exists()
    r = deltarobot("compare", str(sc), "--no-report", "--out", str(tmp_path / "b"),
                   cwd=tmp_path)
    assert r.returncode == 0, (r.stdout, r.stderr)
    r = deltarobot("run", str(sc), "-c", "computed-torque", "--no-report", "--strict",
                   "--out", str(tmp_path / "c"), cwd=tmp_path)
    assert r.returncode == 0, (r.stdout, r.stderr)


def test_view_without_display_is_3(tmp_path):
    r = deltarobot("view", "default", "-c", "pid", cwd=tmp_path, DISPLAY=None,
                   WAYLAND_DISPLAY=None)
    assert r.returncode == 3, (r.stdout, r.stderr)
    assert "no display" in r.stderr


def _sigint_at_default() -> None:
    """In the child before it starts: SIGINT as a terminal's foreground command has it
    (a shell's background job, e.g. this suite run with ``&``, passes it on ignored, and
    the CLI then rightly leaves it ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child needs POSIX")
def test_ctrl_c_is_130(tmp_path):
    # 200 s of the MuJoCo plant: far more work than the test waits, so the signal lands
    # mid-run however slow the machine (the test ends it, it never runs to the end)
    sc = _scenario(tmp_path, controllers='["computed-torque"]', plant="mujoco", cycles=200)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "deltarobot", "compare", str(sc),
                             "--no-report", "--out", str(out)], cwd=tmp_path, env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL, preexec_fn=_sigint_at_default)
    try:
        deadline = time.monotonic() + 300
        while not out.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)  # the command creates its output folder, then simulates
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)
        # the signal may land while numba compiles the loop cold (minutes on old numba)
        stdout, stderr = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, (stdout, stderr)
    assert "interrupted" in stderr
    assert "Traceback" not in stderr
    assert not (out / "metrics.json").exists()  # stopped before the end


def test_first_run_says_kernels_compile(tmp_path):
    env: dict[str, str | None] = {"XDG_CACHE_HOME": str(tmp_path / "cache"),
                                  "NUMBA_CACHE_DIR": None}
    first = deltarobot("ik", "0", "0", "-0.9", "--json", cwd=tmp_path, **env)
    assert first.returncode == 0, first.stderr
    assert "compiling kernels" in first.stderr
    json.loads(first.stdout)  # stdout stays the JSON alone
    again = deltarobot("ik", "0", "0", "-0.9", "--json", cwd=tmp_path, **env)
    assert again.returncode == 0, again.stderr
    assert "compiling kernels" not in again.stderr


@pytest.fixture
def python_sigint():
    """SIGINT at Python's own handler in this process, as in a terminal's foreground (a
    shell's background job inherits it ignored, and then the CLI leaves it alone)."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


class _HalfBuilt:
    """An object whose finalizer fails, as one an interrupt left half built."""

    def __del__(self):
        raise AttributeError("'_HalfBuilt' object has no attribute '_ptr'")


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT needs POSIX")
def test_after_ctrl_c_finalizer_errors_are_not_printed(monkeypatch, python_sigint):
    # reference: a hook that records every unraisable error Python reports
    seen: list[str] = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: seen.append(str(u.exc_value)))
    with cli._quiet_after_interrupt():
        _HalfBuilt()  # before Ctrl-C: reported as usual
        assert len(seen) == 1
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
        _HalfBuilt()  # after it: not reported
    _HalfBuilt()  # nor later, up to the end of the process
    assert len(seen) == 1
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


class _SignalledInItsFinalizer:
    """An object whose finalizer Ctrl-C interrupts (as llvmlite's in a numba compile)."""

    def __del__(self):
        signal.raise_signal(signal.SIGINT)  # handled at once: KeyboardInterrupt in __del__


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT needs POSIX")
def test_ctrl_c_that_lands_in_a_finalizer_still_stops_the_run(monkeypatch, python_sigint):
    # after Ctrl-C the hook stays quiet to the end of the process: restored after the test
    monkeypatch.setattr(sys, "unraisablehook", sys.unraisablehook)
    # reference: Python's rule that an exception raised in __del__ is reported as
    # unraisable and dropped; without a second delivery the loop below runs its 5 s
    # and no KeyboardInterrupt comes (the likely way test_ctrl_c_is_130's compare once ran
    # to its end in CI, its stderr empty: the lost interrupt was not printed)
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        with cli._quiet_after_interrupt():
            _SignalledInItsFinalizer()
            while time.monotonic() < start + 5:  # the work Ctrl-C asked to stop
                sum(range(100))
    assert time.monotonic() - start < 4
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def _lose_an_interrupt_then_fail(args: Any = None, standalone_mode: bool = True) -> None:
    """A command whose Ctrl-C lands in a finalizer, then fails on what it left half
    built, at once (numba's "no compiled object yet" after one in llvmlite's callback)."""
    _SignalledInItsFinalizer()
    raise RuntimeError("no compiled object yet for <Library '_jac_one'>")


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT needs POSIX")
def test_an_error_after_ctrl_c_is_reported_as_the_interrupt(monkeypatch, capsys,
                                                             python_sigint):
    # reference: the exit-code convention of the module doc (130 and one line after
    # Ctrl-C); without the rule the RuntimeError escapes main, a traceback and status 1
    monkeypatch.setattr(sys, "unraisablehook", sys.unraisablehook)
    monkeypatch.setattr(cli, "app", _lose_an_interrupt_then_fail)
    assert cli.main([]) == cli.EXIT_INTERRUPTED
    assert capsys.readouterr().err == "interrupted\n"
    # the delivery of the lost interrupt, 10 ms later, is dropped: the command stopped
    start = time.monotonic()
    while time.monotonic() < start + 0.2:
        sum(range(100))
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_an_error_that_is_not_of_bad_input_still_raises(monkeypatch):
    # without Ctrl-C, an unexpected error is a bug: its traceback is kept
    def fail(args: Any = None, standalone_mode: bool = True) -> None:
        raise RuntimeError("a bug")

    monkeypatch.setattr(cli, "app", fail)
    with pytest.raises(RuntimeError, match="a bug"):
        cli.main([])
