"""Figures, HTML report and the robot drawing (deltarobot.report).

References: docs/model.md's closure |B_i - C_i| = lb and its point formulas (closed form at
theta = 0 and pi/2), the inradius geometry of the drawn triangles, the SimResult arrays
themselves (what a figure must show), the PNG signature (PNG spec), HTML attribute
parsing (stdlib html.parser) for self-containment, plotly's own bundle for inlining.
"""

from __future__ import annotations

import json
import math
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import deltarobot as dr
from deltarobot.report import figures as rf
from deltarobot.report import html as rh
from deltarobot.report import robot3d, write_figures, write_report
from deltarobot.report._style import colors
from deltarobot.trajectory.pick_place import pick_and_place

NAMES = ("pid", "pd-gravity", "computed-torque")
SLOW = "pid-slow"  # PID at wn = 2 rad/s: diverges at 0.124 s on this cycle
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SCENARIO = {"name": "test", "description": "report test", "seed": 0,
            "robot": {"preset": "rl5-1450", "payload": 0.0},
            "model": {"payload": 0.0, "friction_scale": 1.0},
            "trajectory": {"kind": "pick-place", "cycle_time": 0.40, "cycles": 1,
                           "height": 0.025, "width": 0.305, "hold": 0.0},
            "plant": {"kind": "model", "dt": None}, "control": {"ts": 1e-3, "compute_delay": 1},
            "sensors": {"encoder_bits": 20}}
VERSIONS = {"deltarobot": dr.__version__, "numpy": np.__version__}


@pytest.fixture(scope="module")
def robot():
    return dr.load_robot("rl5-1450")


@pytest.fixture(scope="module")
def results(robot):
    traj = pick_and_place(robot)
    out = {n: dr.simulate(robot, dr.control.make(n, robot), traj, duration=0.2, plant="model")
           for n in NAMES}
    out[SLOW] = dr.simulate(robot, dr.control.make("pid", robot, wn=2.0), traj, duration=0.2,
                            plant="model")
    assert out[SLOW].diverged_at is not None and out[SLOW].diverged_at < 0.2
    return out


@pytest.fixture(scope="module")
def metrics(results):
    return {n: r.metrics() for n, r in results.items()}


@pytest.fixture(scope="module")
def outdir(tmp_path_factory, results, robot, metrics):
    d = tmp_path_factory.mktemp("report")
    pngs = write_figures(results, d, robot)
    write_report(results, metrics, SCENARIO, VERSIONS, robot, d / "report.html", figures=pngs,
                 errors={"mpc": "MPC: solver failed (test)"})
    return d


# -- robot3d: the drawn links satisfy the kinematics -------------------------------------
def _u(i):
    phi = 2 * math.pi * i / 3
    return np.array([math.cos(phi), math.sin(phi), 0.0])


def test_link_points_closed_form(robot):
    """theta = 0: elbow at (f + la) u_i; theta = pi/2: straight down, f u_i - la z
    (docs/model.md B_i = A_i + la (cos th u_i - sin th z))."""
    g = robot.geometry
    theta = np.array([0.0, math.pi / 2, 0.0])
    pose = robot3d.link_geometry(robot, theta)
    for i in range(3):
        assert np.allclose(pose.a[i], g.f * _u(i), atol=1e-15)
    assert np.allclose(pose.b[0], (g.f + g.la) * _u(0), atol=1e-15)
    assert np.allclose(pose.b[2], (g.f + g.la) * _u(2), atol=1e-15)
    assert np.allclose(pose.b[1], g.f * _u(1) - g.la * np.array([0, 0, 1.0]), atol=1e-15)


def test_rods_close_the_chain_every_frame(robot, results):
    """Closure (docs/model.md): each of the six rods has length lb, the rods of a
    parallelogram are parallel and w apart, on every frame of every run."""
    g = robot.geometry
    for r in results.values():
        pose = robot3d.link_geometry(robot, r.theta)
        ends = pose.rods  # (n, 3, 2, 2, 3)
        length = np.linalg.norm(ends[..., 0, :] - ends[..., 1, :], axis=-1)
        assert length.shape == (len(r.t), 3, 2)
        assert np.max(np.abs(length - g.lb)) <= 1e-12 * g.lb
        rod_vec = ends[..., 1, :] - ends[..., 0, :]
        assert np.max(np.abs(rod_vec[..., 0, :] - rod_vec[..., 1, :])) <= 1e-14
        spacing = np.linalg.norm(ends[..., 0, 0, :] - ends[..., 1, 0, :], axis=-1)
        assert np.allclose(spacing, g.w, rtol=0, atol=1e-14)
        # the rod pairs straddle B_i and C_i symmetrically
        assert np.allclose(ends[..., 0, :].mean(axis=-2), pose.b, atol=1e-14)
        assert np.allclose(ends[..., 1, :].mean(axis=-2), pose.c, atol=1e-14)


def test_triangles_carry_the_joints(robot):
    """The base triangle has inradius f (its sides' midpoints are the A_i), the
    platform triangle inradius e around P (midpoints C_i)."""
    pose = robot3d.link_geometry(robot, np.array([0.1, -0.2, 0.3]))
    for outline, pts in ((pose.base, pose.a), (pose.platform, pose.c)):
        mids = 0.5 * (outline[:-1] + outline[1:])
        for pt in pts:
            assert np.min(np.linalg.norm(mids - pt, axis=-1)) < 1e-14
        assert np.allclose(outline[0], outline[-1])


def test_link_geometry_batches_and_nan_when_unreachable():
    """Leading axes are kept; a pose whose spheres do not meet gives NaN, no raise
    (reference: with lb = 0.3 and elbows 0.875 m apart at theta = 0 no point lies
    within lb of all three)."""
    short = dr.load_robot({"geometry": {"f": 0.2, "e": 0.045, "la": 0.35, "lb": 0.3},
                           "masses": {"ma": 0.4, "mb": 0.05, "mtcp": 0.2}})
    pose = robot3d.link_geometry(short, np.zeros((2, 4, 3)))
    assert pose.rods.shape == (2, 4, 3, 2, 2, 3) and pose.platform.shape == (2, 4, 4, 3)
    assert np.all(np.isnan(pose.p))
    assert np.all(np.isfinite(pose.b))
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        robot3d.link_geometry(short, np.zeros(4))


def test_line_points_layout(robot):
    """Three upper arms (2 points each), three closed parallelograms (5 points each),
    one closed platform outline, None between polylines; scaled to mm."""
    pose = robot3d.link_geometry(robot, np.array([0.2, 0.1, 0.0]))
    lp = robot3d.line_points(pose, 1e3)
    assert len(lp["arms"]["x"]) == 3 * 2 + 2 and lp["arms"]["x"].count(None) == 2
    assert len(lp["rods"]["z"]) == 3 * 5 + 2
    assert lp["arms"]["x"][1] == pytest.approx(pose.b[0, 0] * 1e3, rel=1e-15)
    assert len(lp["platform"]["y"]) == 4
    with pytest.raises(ValueError, match="one pose"):
        robot3d.line_points(robot3d.link_geometry(robot, np.zeros((2, 3))))


# -- figures ------------------------------------------------------------------------------
def test_write_figures_files(outdir):
    """The five named PNG files exist and are PNGs (signature of the PNG spec) of a
    readable size at dpi 120."""
    from PIL import Image

    for name in rf.FIGURES:
        path = outdir / name
        assert path.read_bytes()[:8] == PNG_MAGIC, name
        with Image.open(path) as im:
            assert im.size[0] >= 900 and im.size[1] >= 450, (name, im.size)


_UNIT = re.compile(r"\((s|mm|mrad|N m)\b[^)]*\)")


def _figures(results, robot, metrics):
    return {"joint": rf.plot_joint_errors(results), "cart": rf.plot_cartesian_error(results),
            "path": rf.plot_path_3d(results), "torque": rf.plot_torques(results, robot),
            "summary": rf.plot_summary(metrics)}


def test_every_axis_labelled_with_units(results, robot, metrics):
    """Every visible axis names its quantity with a unit in parentheses (project
    standard: units in every axis label); the summary's bar axis names controllers."""
    for key, fig in _figures(results, robot, metrics).items():
        for ax in fig.axes:
            if not ax.get_visible():
                continue
            labels = [ax.get_ylabel()] + ([] if key == "summary" else [ax.get_xlabel()])
            if hasattr(ax, "get_zlabel"):
                labels.append(ax.get_zlabel())
            for lab in labels:
                if lab == "" and key in ("joint", "torque"):
                    continue  # shared time axis: labelled on the bottom row only
                assert _UNIT.search(lab), (key, lab)
        if key in ("joint", "torque"):
            assert any(ax.get_xlabel() == "time (s)" for ax in fig.axes)


def test_one_line_per_controller_with_its_data(results):
    """Each controller is one line per panel, in its colour, drawing exactly
    1e3 (theta_ref - theta) (mrad) and 1e3 |p - p_ref| (mm) of its result."""
    col = colors(results)
    fig = rf.plot_joint_errors(results, zoom=False)
    for i, ax in enumerate(fig.axes):
        for name, r in results.items():
            lines = [ln for ln in ax.get_lines() if ln.get_label() == rf.label(name, r)]
            assert len(lines) == 1, (i, name)
            assert lines[0].get_color().lower() == col[name].lower()
            assert np.array_equal(lines[0].get_ydata(), (r.theta_ref - r.theta)[:, i] * 1e3)
    ax = rf.plot_cartesian_error(results, log=False).axes[0]
    for name, r in results.items():
        (line,) = [ln for ln in ax.get_lines() if ln.get_label() == rf.label(name, r)]
        assert np.allclose(line.get_ydata(), np.linalg.norm(r.p - r.p_ref, axis=-1) * 1e3,
                           rtol=1e-15, atol=0)
        assert line.get_xdata()[-1] == r.t[-1]


def test_divergence_is_marked(results):
    """The diverged run is named with its divergence time and ends there, with a
    vertical line at that time; the others are not marked."""
    r = results[SLOW]
    fig = rf.plot_cartesian_error(results)
    ax = fig.axes[0]
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert f"{SLOW} (diverged at {r.diverged_at:.3f} s)" in labels
    assert sum("diverged" in lab for lab in labels) == 1
    vlines = [ln for ln in ax.get_lines() if np.allclose(ln.get_xdata(), r.diverged_at)]
    assert vlines
    assert r.t[-1] < r.diverged_at + 1e-12 < 0.2


def test_torque_limit_drawn(results, robot):
    """The drive limit eta Kr Km I_max (robot file) is drawn at +/- on every arm."""
    act = robot.actuator
    limit = act.efficiency * act.gear_ratio * act.torque_constant * act.current_max
    fig = rf.plot_torques(results, robot)
    for ax in fig.axes:
        levels = {round(float(ln.get_ydata()[0]), 6) for ln in ax.get_lines()
                  if len(set(np.atleast_1d(ln.get_ydata()))) == 1}
        assert round(limit, 6) in levels and round(-limit, 6) in levels


def test_joint_zoom_column_holds_the_precise_controllers(results):
    """When errors differ by > 5x, a second column shows only the precise ones:
    computed torque is tens of times more precise than PID here (their maxima)."""
    ej = {n: np.max(np.abs(results[n].theta_ref - results[n].theta)) for n in NAMES}
    assert ej["pid"] > 5 * ej["computed-torque"]  # the premise, from the data
    fig = rf.plot_joint_errors(results)
    assert len(fig.axes) == 6
    zoom = fig.axes[1]  # row 0, column 1
    names = {ln.get_label() for ln in zoom.get_lines() if not ln.get_label().startswith("_")}
    assert "computed-torque" in names and "pid" not in names and "pd-gravity" not in names


def test_precise_group_cases():
    """Hand-made maxima: the widest gap splits when it exceeds the ratio."""
    assert rf.precise_group({"a": 1.0, "b": 2.0, "c": 100.0}) == ["a", "b"]
    assert rf.precise_group({"a": 1.0, "b": 3.0, "c": 4.0}) == []
    assert rf.precise_group({"a": 1.0}) == []
    assert rf.precise_group({"a": 1.0, "b": math.nan, "c": 50.0}) == ["a"]


@pytest.mark.parametrize(("err", "span", "k"), [
    (4.74e-3, 0.305, 5.0),     # 0.1 * 0.305 / 4.74e-3 = 6.43 -> 5
    (5.45e-5, 0.305, 500.0),   # 559.6 -> 500
    (1.1e-2, 0.305, 2.0),      # 2.77 -> 2
    (0.2, 0.305, 1.0),         # already large: no magnification
    (0.0, 0.305, 1.0),         # no error
])
def test_magnification_examples(err, span, k):
    assert rf.magnification(err, span) == k


@given(st.floats(1e-9, 1.0), st.floats(1e-3, 2.0))
def test_magnification_is_round_and_close(err, span):
    """k is 1, 2 or 5 times a power of ten, never overshoots the target, and is within
    a factor 2.5 of it (the widest step of the 1-2-5 series)."""
    k = rf.magnification(err, span)
    target = 0.1 * span / err
    if target <= 1:
        assert k == 1.0
        return
    mant = k / 10 ** math.floor(math.log10(k) + 1e-12)
    assert any(math.isclose(mant, m, rel_tol=1e-9) for m in (1.0, 2.0, 5.0))
    assert k <= target * (1 + 1e-12) and target < 2.5 * k * (1 + 1e-12)


def test_summary_bars_are_the_metrics(metrics):
    """Bar heights are cart_err_max in mm and torque_rms in N m of each controller."""
    fig = rf.plot_summary(metrics)
    ax_e, ax_t = fig.axes[:2]
    names = list(metrics)
    assert [t.get_text() for t in ax_e.get_xticklabels()] == names
    heights_e = [p.get_height() for p in ax_e.patches]
    heights_t = [p.get_height() for p in ax_t.patches]
    assert np.allclose(heights_e, [metrics[n]["cart_err_max"] * 1e3 for n in names], rtol=1e-15)
    assert np.allclose(heights_t, [metrics[n]["torque_rms"] for n in names], rtol=1e-15)
    div = [p.get_hatch() for p in ax_e.patches]
    assert div[names.index(SLOW)] == "///" and div[names.index("pid")] in (None, "")


def test_figures_reject_bad_input(robot, tmp_path):
    with pytest.raises(ValueError, match="non-empty dict"):
        write_figures({}, tmp_path, robot)
    with pytest.raises(ValueError, match=r"results\['pid'\] is a dict, not a SimResult"):
        rf.plot_joint_errors({"pid": {}})
    with pytest.raises(ValueError, match="non-empty dict"):
        rf.plot_summary({})


# -- the HTML report ----------------------------------------------------------------------
class _Tags(HTMLParser):
    """Start tags and their attributes; script and style bodies are not parsed as tags."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.styles: list[str] = []
        self._in_style = False

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        self._in_style = tag == "style"

    def handle_endtag(self, tag):
        self._in_style = False

    def handle_data(self, data):
        if self._in_style:
            self.styles.append(data)


@pytest.fixture(scope="module")
def page(outdir):
    text = (outdir / "report.html").read_text(encoding="utf-8")
    parser = _Tags()
    parser.feed(text)
    return text, parser


def test_report_is_self_contained(page, outdir):
    """No attribute of any element loads from the network (src, href, srcset, data,
    action), no external stylesheet or @import/url(http...) in CSS, no iframe or
    object; plotly.js is inlined in full (the bundle plotly.py ships)."""
    from plotly.offline import get_plotlyjs

    text, parser = page
    remote = re.compile(r"^\s*(https?:|//|ftp:)", re.I)
    for tag, attrs in parser.tags:
        for key in ("src", "href", "srcset", "data", "action", "poster"):
            val = attrs.get(key)
            if val is not None:
                assert not remote.match(val), (tag, key, val[:80])
                if key == "src":
                    assert val.startswith("data:image/png;base64,"), val[:40]
        assert tag not in ("iframe", "object", "embed", "link"), tag
    css = " ".join(parser.styles)
    assert "@import" not in css and not re.search(r"url\(\s*['\"]?(https?:|//)", css)
    # the same on the raw text: src=/href= attributes outside the inlined script
    head, script_and_rest = text.split("<script", 1)
    body = text[text.index("</head>"):]
    for chunk in (head, body):
        for m in re.finditer(r"""\b(?:src|href)\s*=\s*["']?([^"'\s>]+)""", chunk):
            assert not remote.match(m.group(1)), m.group(0)[:80]
    assert get_plotlyjs() in text
    size = (outdir / "report.html").stat().st_size
    assert size < 10e6, size


def _rows(text):
    table = text[text.index('<table class="summary"'):text.index("</table>")]
    rows = {}
    for m in re.finditer(r'<tr class="([^"]*)" data-controller="([^"]+)">(.*?)</tr>', table,
                         re.S):
        cells = re.findall(r"<td([^>]*)>(.*?)</td>", m.group(3), re.S)
        rows[m.group(2)] = (m.group(1), cells)
    return rows


def test_table_has_every_controller_and_marks_the_best(page, metrics):
    """One row per controller (plus the failed one); in every column the marked cell
    is the lowest value among the converged runs (computed here from the metrics);
    displayed numbers match the metrics to their 3 significant digits."""
    text, _ = page
    rows = _rows(text)
    assert set(rows) == set(metrics) | {"mpc"}
    assert "failed" in rows["mpc"][0] and "MPC: solver failed (test)" in rows["mpc"][1][1][1]
    converged = [n for n in metrics if not metrics[n]["diverged"]]
    for j, (key, _, _, scale) in enumerate(rh.COLUMNS):
        vals = {n: metrics[n][key] for n in converged if math.isfinite(metrics[n][key])}
        marked = {n for n in metrics if 'class="best"' in rows[n][1][1 + j][0]}
        if not vals or len(set(vals.values())) == 1:
            assert marked <= set(vals), key
            continue
        low = min(vals, key=vals.get)
        assert low in marked, (key, low, marked)
        assert SLOW not in marked
        for n in metrics:
            shown = rows[n][1][1 + j][1]
            v = metrics[n][key] * scale
            if not math.isfinite(v):
                assert shown == "-", (n, key, shown)
            else:
                assert float(shown) == pytest.approx(v, rel=5e-3, abs=5e-3 * abs(v) + 1e-12), (
                    n, key, shown, v)
    # the cart_err_max column, explicitly: the best converged controller is marked
    j = [c[0] for c in rh.COLUMNS].index("cart_err_max")
    best = min(converged, key=lambda n: metrics[n]["cart_err_max"])
    assert 'class="best"' in rows[best][1][1 + j][0]


def test_diverged_row_says_when(page, results):
    text, _ = page
    cls, cells = _rows(text)[SLOW]
    assert "diverged" in cls
    assert cells[-1][1] == f"diverged at {results[SLOW].diverged_at:.3f} s"
    assert not any('class="best"' in attrs for attrs, _ in cells)


def test_report_sections_present(page):
    """Header sentence, the five plotly graphs (four plots and the animation), the
    embedded PNGs and the collapsible scenario and versions."""
    text, parser = page
    ids = {a.get("id") for _, a in parser.tags}
    for i in ("plot-cartesian", "plot-joint-errors", "plot-torques", "plot-path",
              "plot-robot", "summary-table", "scenario-json", "versions-json"):
        assert i in ids, i
    imgs = [a for t, a in parser.tags if t == "img"]
    assert len(imgs) == len(rf.FIGURES)
    assert sum(t == "details" for t, _ in parser.tags) >= 2
    assert "40 frames per second of" in text
    sentence = re.search(r'id="scenario-sentence">(.*?)</p>', text, re.S).group(1)
    for piece in ("rl5-1450", "25/305/25 mm", "0.40 s", "reduced-model plant", "1 kHz",
                  "one-sample compute delay", "20-bit encoders", "4 controllers"):
        assert piece in sentence, piece
    scen = re.search(r'id="scenario-json">(.*?)</pre>', text, re.S).group(1)
    assert json.loads(scen.replace("&#34;", '"').replace("&quot;", '"')) == SCENARIO


def test_animation_frames_and_geometry(results, robot):
    """Frames at 40 per second of motion; every drawn rod has length lb (in mm) and
    the diverged run holds its last pose after it stopped."""
    fps = 40.0
    fig = rh.robot_animation(results, robot, fps=fps, first="computed-torque")
    t_end = max(r.t[-1] for r in results.values())
    assert len(fig.frames) == math.floor(t_end * fps + 1e-9) + 1 + (
        t_end * fps % 1 > 1e-9)
    names = list(results)
    lb_mm = robot.geometry.lb * 1e3
    for frame in fig.frames:
        for c in range(len(names)):
            rods = frame.data[3 * c + 1]
            pts = np.array([[x, y, z] for x, y, z in zip(rods.x, rods.y, rods.z, strict=True)
                            if x is not None], dtype=float).reshape(3, 5, 3)
            # polyline: rod+ (0 -> 1), platform end (1 -> 2), rod- (2 -> 3), elbow end
            assert np.allclose(np.linalg.norm(pts[:, 1] - pts[:, 0], axis=-1), lb_mm,
                               rtol=1e-12)
            assert np.allclose(np.linalg.norm(pts[:, 2] - pts[:, 3], axis=-1), lb_mm,
                               rtol=1e-12)
    k = names.index(SLOW)
    last = [np.array(f.data[3 * k].x, dtype=float) for f in fig.frames]
    t_frames = np.array([float(f.name) for f in fig.frames])
    after = np.flatnonzero(t_frames > results[SLOW].t[-1])
    assert len(after) >= 2 and all(np.array_equal(last[after[0]], last[a], equal_nan=True)
                                   for a in after)
    shown = [tr.name for tr in fig.data if tr.visible is not False]  # None: plotly's default
    assert len(shown) == 3 + 4  # static traces + the first controller's four
    assert all(n.startswith("computed-torque: ") for n in shown[3:])


def test_long_runs_get_fewer_frames():
    """At most MAX_FRAMES frames: 20 s at 40 per s would be 801, so the rate drops to
    (600 - 1) / 20 s; a 1.4 s run keeps its 40 per s."""
    from types import SimpleNamespace

    long = {"a": SimpleNamespace(t=np.arange(0, 20.0 + 1e-9, 1e-3))}
    assert rh.MAX_FRAMES == 600
    assert rh.animation_rate(long, 40.0) == pytest.approx(599 / 20.0, rel=1e-9)
    assert math.floor(20.0 * rh.animation_rate(long, 40.0)) + 1 <= 600
    short = {"a": SimpleNamespace(t=np.arange(0, 1.4, 1e-3))}
    assert rh.animation_rate(short, 40.0) == 40.0


def test_decimation_keeps_peaks():
    """Long series are thinned to about the point budget and keep their extremes."""
    n = 100_000
    y = np.sin(np.linspace(0, 60, n))
    y[31_337] = 7.0
    y[77_777] = -9.0
    keep = rh._keep(y, 3000)
    assert len(keep) <= 3100 and keep[0] == 0 and keep[-1] == n - 1
    assert y[keep].max() == 7.0 and y[keep].min() == -9.0
    assert np.array_equal(rh._keep(y[:500], 3000), np.arange(500))


def test_format_value_cases():
    assert rh.format_value(math.nan) == "-"
    assert rh.format_value(1937.1) == "1937"
    assert rh.format_value(45.04) == "45.0"
    assert rh.format_value(3.274) == "3.27"
    assert rh.format_value(0.05448) == "0.0545"
    assert rh.format_value(0.0) == "0"
    assert rh.format_value(2.5e-5) == "2.50e-05"


def test_best_cells_ties_and_diverged():
    m = {"a": {"x": 1.0, "diverged": False}, "b": {"x": 1.0, "diverged": False},
         "c": {"x": 0.1, "diverged": True}}
    cols = rh.COLUMNS
    try:
        rh.COLUMNS = (("x", "x", "", 1.0),)
        assert rh.best_cells(m) == {"x": set()}  # all converged tie: no best
        m["b"]["x"] = 2.0
        assert rh.best_cells(m) == {"x": {"a"}}  # diverged c is lower but not ranked
        m["b"]["x"] = None  # as in metrics.json (NaN -> null)
        assert rh.best_cells(m) == {"x": {"a"}}
    finally:
        rh.COLUMNS = cols


def test_scenario_sentence_without_settings(results, robot):
    """An empty scenario still gives a sentence, from the runs' metadata."""
    s = rh.scenario_sentence({}, robot, results)
    assert s.startswith("rl5-1450 carrying 0 kg") and "reduced-model plant" in s
    assert s.endswith("simulated.")


def test_report_rejects_bad_input(results, metrics, robot, tmp_path):
    path = tmp_path / "r.html"
    with pytest.raises(ValueError, match="non-empty dict"):
        write_report({}, {}, SCENARIO, VERSIONS, robot, path)
    with pytest.raises(ValueError, match="metrics has no entry for pid"):
        write_report({"pid": results["pid"]}, {}, SCENARIO, VERSIONS, robot, path)
    with pytest.raises(ValueError, match="robot must be a DeltaRobot"):
        write_report(results, metrics, SCENARIO, VERSIONS, "rl5-1450", path)
    with pytest.raises(ValueError, match=r"fps = 500"):
        write_report(results, metrics, SCENARIO, VERSIONS, robot, path, fps=500)
    bad = tmp_path / "x.png"
    bad.write_text("not a png")
    with pytest.raises(ValueError, match="is not a PNG"):
        write_report(results, metrics, SCENARIO, VERSIONS, robot, path, figures=[bad])
    with pytest.raises(ValueError, match="cannot be read"):
        write_report(results, metrics, SCENARIO, VERSIONS, robot, path,
                     figures=[tmp_path / "missing.png"])
    with pytest.raises(ValueError, match="scenario must be a dict"):
        write_report(results, metrics, None, VERSIONS, robot, path)  # type: ignore[arg-type]
    assert not Path(path).exists()


def test_report_accepts_metrics_json_nulls(results, metrics, robot, tmp_path):
    """metrics as written to metrics.json (NaN as null) render with "-"."""
    doc = json.loads(json.dumps({n: {k: (None if isinstance(v, float) and math.isnan(v) else v)
                                     for k, v in m.items()} for n, m in metrics.items()}))
    path = write_report(results, doc, SCENARIO, VERSIONS, robot, tmp_path / "r.html")
    rows = _rows(path.read_text(encoding="utf-8"))
    j = [c[0] for c in rh.COLUMNS].index("settle_time")
    assert rows[SLOW][1][1 + j][1] == "-"


def test_learning_curve_when_a_run_has_cycles(robot, results, metrics):
    """One line per controller with the per-cycle maxima (mm) the metrics give (those
    checked against numpy in test_cycle_metrics); absent for one-cycle runs."""
    from deltarobot.control.ilc import cycle_options
    from deltarobot.report.learning import plot_learning_curve

    traj = pick_and_place(robot, cycles=3)
    runs = {"computed-torque": dr.simulate(robot, dr.control.make("computed-torque", robot),
                                           traj, hold=0.05),
            "ilc": dr.simulate(robot, dr.control.make("ilc", robot, **cycle_options(traj)),
                               traj, hold=0.05)}
    col = colors(list(runs))
    fig = plot_learning_curve(runs, col, rh._base_layout("t", 300))
    assert [t.name for t in fig.data] == list(runs)
    for t in fig.data:
        per = runs[t.name].metrics()["cycle_cart_err_max"]
        assert list(t.x) == [1, 2, 3]
        np.testing.assert_allclose(t.y, np.array(per) * 1e3, rtol=1e-15)
    page = rh.build_report(runs, {n: r.metrics() for n, r in runs.items()}, SCENARIO,
                           VERSIONS, robot)
    assert 'id="plot-learning"' in page
    assert plot_learning_curve(results, colors(list(results)), rh._base_layout("t", 300)) is None
    assert 'id="plot-learning"' not in rh.build_report(results, metrics, SCENARIO, VERSIONS,
                                                       robot)
