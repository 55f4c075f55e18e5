"""The Trajectory interface: shapes, path-update rates, time checks; plots; the CLI.

References: the interface's contract (shapes (..., ndof), times k / rate with the
end included, errors that name the bad value), the sampled values themselves for
the CSV (written, read back), and matplotlib's figure state for the plots.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest
from matplotlib.figure import Figure
from typer.testing import CliRunner

import deltarobot as dr
from deltarobot import trajectory as tj
from deltarobot.trajectory import TrajectoryError
from deltarobot.trajectory.cli import app


@pytest.fixture(scope="module")
def rl5():
    return dr.load_robot("rl5-1450")


@pytest.fixture(scope="module")
def traj():
    return tj.quintic([0.0, 0.1, -0.1], [0.3, -0.2, 0.1], 0.5)


def test_sample_shapes(traj):
    assert traj.sample(0.2).q.shape == (3,)
    assert traj.sample(np.float64(0.2)).q.shape == (3,)
    assert traj.sample([0.1, 0.2]).qdd.shape == (2, 3)
    s = traj.sample(np.linspace(0, 0.5, 10).reshape(2, 5))
    assert all(x.shape == (2, 5, 3) for x in s)
    # a scalar call and a batch call agree
    np.testing.assert_array_equal(traj.sample(0.2).qd, traj.sample([0.2]).qd[0])
    q, qd, qdd = traj(0.3)[:3]
    assert q.shape == qd.shape == qdd.shape == (3,)


@pytest.mark.parametrize("rate", [60.0, 500.0, 1000.0, 2000.0, 333.0])
def test_times_at_path_update_rates(traj, rate):
    t = traj.times(rate)
    assert t[0] == 0.0 and t[-1] == traj.duration
    steps = np.diff(t)
    np.testing.assert_allclose(steps[:-1], 1.0 / rate, rtol=1e-12)
    assert 0 < steps[-1] <= 1.0 / rate * (1 + 1e-12)
    tt, s = traj.at_rate(rate)
    np.testing.assert_array_equal(tt, t)
    assert s.q.shape == (t.size, 3)


@pytest.mark.parametrize("bad", [0.0, -5.0, np.nan, np.inf])
def test_bad_rate(traj, bad):
    with pytest.raises(TrajectoryError, match="rate"):
        traj.times(bad)


def test_times_outside_raise_or_hold(traj):
    with pytest.raises(TrajectoryError, match=r"t = 0\.6 s \(index 1\).*\[0, 0\.5\]"):
        traj.sample([0.1, 0.6])
    with pytest.raises(TrajectoryError, match=r"t\[0\] is NaN"):
        traj.sample([np.nan])
    s = traj.sample([-1.0, 0.25, 0.7], outside="hold")
    np.testing.assert_array_equal(s.q[0], traj.start)
    np.testing.assert_allclose(s.q[2], traj.end, atol=1e-15)
    np.testing.assert_array_equal(s.qd[[0, 2]], 0.0)
    np.testing.assert_array_equal(s.q[1], traj.sample(0.25).q)
    # a rounding slack at the end is clamped, not an error
    assert traj.sample(0.5 * (1 + 1e-15)).q.shape == (3,)


def test_hold_needs_rest_ends():
    moving = tj.cubic(0.0, 1.0, 1.0, vf=1.0)
    with pytest.raises(TrajectoryError, match="at rest"):
        moving.sample(2.0, outside="hold")


def test_caller_array_is_not_modified(traj):
    t = np.array([0.0, 0.5 * (1 + 1e-15)])
    keep = t.copy()
    traj.sample(t)
    np.testing.assert_array_equal(t, keep)


def test_repr_and_metadata(traj):
    assert "joint" in repr(traj) and traj.ndof == 3 and traj.space == "joint"
    np.testing.assert_array_equal(traj.breaks, [0.0, 0.5])


# -- plots ------------------------------------------------------------------------------


def test_plot_trajectory_with_torque(rl5):
    tr = tj.pick_and_place(rl5, cycle_time=0.5)
    fig = tj.plot_trajectory(tr, rl5, payload=1.0)
    assert isinstance(fig, Figure)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels == ["position (m)", "velocity (m/s)", "acceleration (m/s²)", "jerk (m/s³)",
                      "joint torque (N m)"]
    assert all(ax.get_xlabel() in ("", "time (s)") for ax in fig.axes)
    assert fig.axes[-1].get_xlabel() == "time (s)"


def test_plot_joint_trajectory_and_path(rl5, traj, tmp_path):
    fig = tj.plot_trajectory(traj)
    assert [ax.get_ylabel() for ax in fig.axes][0] == "angle (rad)"
    assert len(fig.axes) == 4
    fig.savefig(tmp_path / "j.png")
    assert (tmp_path / "j.png").stat().st_size > 1000
    p = tj.plot_path(tj.pick_and_place(rl5))
    assert [ax.get_xlabel() for ax in p.axes] == ["x (m)", "x (m)"]
    with pytest.raises(ValueError, match="Cartesian"):
        tj.plot_path(traj)


# -- CLI ----------------------------------------------------------------------------------


runner = CliRunner()


def _run(*args):
    return runner.invoke(app, list(args))


def test_cli_pick_place_writes_plot_and_csv(tmp_path, rl5):
    png, table = tmp_path / "pp.png", tmp_path / "pp.csv"
    r = _run("pick-place", "--cycle", "0.4", "--plot", str(png), "--csv", str(table),
             "--rate", "500")
    assert r.exit_code == 0, r.output
    assert "feasible" in r.output and "torque" in r.output
    assert png.stat().st_size > 1000
    with open(table) as fh:
        rows = list(csv.reader(fh))
    head = rows[0]
    assert head[0] == "t_s" and "pz_m" in head and "theta1_rad" in head and "tau3_Nm" in head
    data = np.array(rows[1:], dtype=float)
    assert data.shape[0] == 201  # 0.4 s at 500 Hz, both ends
    # the written samples are the trajectory's (12 significant digits)
    tr = tj.pick_and_place(rl5, cycle_time=0.4)
    z = tr.sample(data[:, 0]).q[:, 2]
    np.testing.assert_allclose(data[:, head.index("pz_m")], z, rtol=1e-11)


def test_cli_min_cycle():
    r = _run("pick-place", "--robot", "rl5-1450", "--min-cycle")
    assert r.exit_code == 0, r.output
    assert "minimum cycle" in r.output and "limited by" in r.output


def test_cli_circle_line_cubic(tmp_path):
    assert _run("circle", "--radius", "0.1", "--duration", "0.6").exit_code == 0
    r = _run("line", "--start", "-0.2", "0", "-0.9", "--end", "0.2", "0", "-0.9",
             "--v-max", "2", "--a-max", "20", "--j-max", "500")
    assert r.exit_code == 0, r.output
    r = _run("cubic", "--start", "0", "0", "-0.9", "--via", "0.1,0,-0.85", "--end", "0.2",
             "0", "-0.9", "--rule", "continuous-acceleration", "--csv", str(tmp_path / "c.csv"))
    assert r.exit_code == 0, r.output
    assert "C2" in r.output


@pytest.mark.parametrize("args, needle", [
    (("pick-place", "--cycle", "nan"), "cycle_time"),
    (("pick-place", "--robot", "example", "--min-cycle"), "no motor limits"),
    (("pick-place", "--robot", "nosuchrobot"), "nosuchrobot"),
    (("circle", "--radius", "3", "--duration", "1"), "leaves the workspace at t = 0 s"),
    (("line", "--start", "0", "0", "-0.9", "--end", "0", "0", "-0.9"), "two distinct points"),
    (("cubic", "--start", "0", "0", "-0.9", "--end", "0.2", "0", "-0.9", "--duration", "-1"),
     "duration"),
    (("cubic", "--start", "0", "0", "-0.9", "--via", "1,2", "--end", "0.2", "0", "-0.9"),
     "--via #1"),
    (("pick-place", "--corners", "round"), "corners"),
])
def test_cli_bad_input_one_line(args, needle):
    r = _run(*args)
    assert r.exit_code == 2, r.output
    err = r.stderr if r.stderr_bytes is not None else r.output
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], err
    assert "Traceback" not in r.output


def test_cli_infeasible_exits_1():
    r = _run("pick-place", "--cycle", "0.15")
    assert r.exit_code == 1
    assert "NOT feasible" in r.output


def test_sample_into_equals_sample(rl5, traj):
    # the allocation-free form gives the same numbers as the batch form
    jt = tj.pick_and_place(rl5).to_joint(rl5)
    for tr in (traj, jt, tj.pick_and_place(rl5, corners="clothoid").to_joint(rl5)):
        buf = np.empty((4, 3))
        for t in np.linspace(0, tr.duration, 7):
            tr.sample_into(float(t), buf)
            np.testing.assert_array_equal(buf, np.stack(tr.sample(np.array([t])))[:, 0])
    with pytest.raises(TrajectoryError, match="out"):
        traj.sample_into(0.1, np.empty((3, 3)))
    with pytest.raises(TrajectoryError, match="outside"):
        traj.sample_into(0.6, np.empty((4, 3)))


def test_positions_equal_sample(rl5, traj):
    # positions() evaluates the value alone (piecewise polynomials: a value-only Horner
    # with an incremental piece search); the reference is sample(), which evaluates
    # value and derivatives together with a binary piece search
    rng = np.random.default_rng(3)
    pp = tj.pick_and_place(rl5)
    cases = (traj, pp, pp.to_joint(rl5), tj.pick_and_place(rl5, corners="clothoid"),
             tj.circle(tj.pick_place.cycle_centre(rl5), 0.1, duration=0.8))
    for tr in cases:
        sorted_t = np.linspace(0, tr.duration, 2001)  # every breakpoint region, in order
        shuffled = rng.permutation(sorted_t)  # the piece search must not assume order
        at_breaks = np.asarray(tr.breaks)
        for t in (sorted_t, shuffled, at_breaks, sorted_t.reshape(3, 667)):
            np.testing.assert_allclose(tr.positions(t), tr.sample(t).q, rtol=0, atol=1e-14)
    assert traj.positions(0.2).shape == (3,)
    with pytest.raises(TrajectoryError, match="outside"):
        traj.positions([0.1, 0.7])
