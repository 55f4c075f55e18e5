"""The HTML report of a comparison: one self-contained file that opens offline.

:func:`write_report` renders ``templates/report.html.j2`` (jinja2, autoescaped) with

- a header stating the scenario in one sentence;
- the summary table (rows: controllers; best value of each column highlighted;
  diverged or failed runs marked and left out of the ranking);
- interactive plotly plots: Cartesian error, joint errors, torques, 3D path;
- a 3D animation of the robot (base, upper arms, each lower arm as its parallelogram
  of two rods, platform) following each controller's motion, one controller at a
  time chosen from a dropdown, with play/pause and a time slider;
- the PNG figures, embedded as base64, when given;
- the full scenario, the versions and each controller's settings, collapsible.

plotly.js is inlined once (no CDN, no external font or script); the plot data are
decimated so the file stays a few MB.
"""

from __future__ import annotations

import base64
import datetime as _dt
import json
import math
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..metrics import TABLE
from ..robot import DeltaRobot
from ..simresult import SimResult
from ..util import jsonable
from ._style import LIMIT_COLOR, REFERENCE_COLOR, colors, true_scale_box
from .figures import drawable
from .learning import plot_learning_curve
from .robot3d import RobotPose, line_points, link_geometry

__all__ = ["COLUMNS", "MAX_FRAMES", "animation_rate", "best_cells", "build_report",
           "format_value", "robot_animation",
           "scenario_sentence", "write_report"]

#: Summary table columns: (metric key, header, unit shown, factor from SI to that unit).
#: Lower is better in every column.
COLUMNS: tuple[tuple[str, str, str, float], ...] = tuple(
    (key, label, unit, scale) for key, label, _, unit, scale in TABLE)
_LOG_FLOOR_MM = 1e-4  # lowest error the log axis shows (the run starts exactly on the path)
_MAX_POINTS = 3000  # per time-series trace; longer runs are min/max decimated
MAX_FRAMES = 600  #: most frames of the robot animation (about 0.5 MB per 60 frames of 5 runs)
_PLOT_CONFIG = {"displaylogo": False, "responsive": True}
_FONT = "system-ui, -apple-system, 'Segoe UI', Roboto, 'Helvetica Neue', Arial, sans-serif"


# -- numbers and the table ---------------------------------------------------------------
def _value(m: Mapping[str, Any], key: str) -> float:
    v = m.get(key)
    if isinstance(v, bool) or not isinstance(v, int | float):
        return math.nan
    return float(v)


def format_value(v: float) -> str:
    """A table entry: about 3 significant digits, ``-`` for a missing value (NaN)."""
    if not math.isfinite(v):
        return "-"
    a = abs(v)
    if a == 0:
        return "0"
    if a >= 100:
        return f"{v:.0f}"
    if a >= 10:
        return f"{v:.1f}"
    if a >= 1:
        return f"{v:.2f}"
    if a >= 1e-3:
        return f"{v:.3g}"
    return f"{v:.2e}"


def best_cells(metrics: Mapping[str, Mapping[str, Any]]) -> dict[str, set[str]]:
    """Per column key, the controllers holding its best (lowest) value as displayed.

    Diverged runs and missing values are left out; equal displayed values all count
    as best; a column where every ranked controller shows the same value has no best.
    """
    out: dict[str, set[str]] = {}
    for key, _, _, scale in COLUMNS:
        shown = {n: format_value(_value(m, key) * scale) for n, m in metrics.items()
                 if not m.get("diverged") and math.isfinite(_value(m, key))}
        if not shown:
            out[key] = set()
            continue
        low = min(shown, key=lambda n: _value(metrics[n], key))
        best = {n for n, s in shown.items() if s == shown[low]}
        out[key] = set() if len(best) == len(shown) and len(shown) > 1 else best
    return out


def _table(metrics: Mapping[str, Mapping[str, Any]], errors: Mapping[str, str],
           col: Mapping[str, str]) -> dict[str, Any]:
    best = best_cells(metrics)
    rows = []
    for name, m in metrics.items():
        div = _value(m, "diverged_at")
        status = f"diverged at {div:.3f} s" if m.get("diverged") and math.isfinite(div) else (
            "diverged" if m.get("diverged") else "ok")
        cells = [{"text": format_value(_value(m, key) * scale), "best": name in best[key],
                  "raw": _value(m, key)} for key, _, _, scale in COLUMNS]
        rows.append({"name": name, "color": col.get(name, "#888"), "status": status,
                     "diverged": bool(m.get("diverged")), "cells": cells})
    failed = [{"name": n, "error": e} for n, e in errors.items() if n not in metrics]
    return {"columns": [{"key": k, "header": h, "unit": u} for k, h, u, _ in COLUMNS],
            "rows": rows, "failed": failed}


def _glance(metrics: Mapping[str, Mapping[str, Any]], goal: float) -> list[str]:
    """Short factual lines under the table: who tracks best, at what torque and cost."""
    ok = {n: m for n, m in metrics.items() if not m.get("diverged")}
    lines = []

    def lowest(key: str) -> tuple[str, float] | None:
        vals = {n: _value(m, key) for n, m in ok.items() if math.isfinite(_value(m, key))}
        if not vals:
            return None
        n = min(vals, key=lambda k: vals[k])
        return n, vals[n]

    if (b := lowest("cart_err_max")) is not None:
        met = "met" if b[1] <= goal else "not met"
        lines.append(f"Best maximum Cartesian error: {format_value(b[1] * 1e3)} mm "
                     f"({b[0]}); goal {goal * 1e3:g} mm: {met}.")
    if (b := lowest("torque_rms")) is not None:
        lines.append(f"Lowest torque RMS: {format_value(b[1])} N m ({b[0]}).")
    if (b := lowest("compute_us_median")) is not None:
        lines.append(f"Fastest controller: {format_value(b[1])} µs median per step ({b[0]}).")
    div = [n for n, m in metrics.items() if m.get("diverged")]
    if div:
        lines.append("Diverged: " + ", ".join(div) + " (left out of the ranking).")
    return lines


# -- the one-sentence scenario -----------------------------------------------------------
def _get(d: Any, *keys: str) -> Any:
    for k in keys:
        if not isinstance(d, Mapping) or k not in d:
            return None
        d = d[k]
    return d


def _num(x: Any) -> float | None:
    return float(x) if isinstance(x, int | float) and not isinstance(x, bool) else None


def _trajectory_phrase(tr: Mapping[str, Any]) -> str:
    kind = str(tr.get("kind", "")).lower()
    if kind in ("pick-place", "pick_place", "pick-and-place"):
        h, w = _num(tr.get("height")), _num(tr.get("width"))
        ct, cyc = _num(tr.get("cycle_time")), _num(tr.get("cycles"))
        geo = f"{h * 1e3:g}/{w * 1e3:g}/{h * 1e3:g} mm " if h and w else ""
        at = f" at {ct:.2f} s" if ct else ""
        times = f" × {cyc:g}" if cyc and cyc != 1 else ""
        return f"the {geo}pick-and-place cycle{at}{times}"
    if kind == "circle":
        r, d = _num(tr.get("radius")), _num(tr.get("duration"))
        return ("a circle" + (f" of radius {r * 1e3:g} mm" if r else "")
                + (f" in {d:g} s" if d else ""))
    return f"a {kind} trajectory" if kind else "its trajectory"


def _and(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def scenario_sentence(scenario: Mapping[str, Any], robot: DeltaRobot,
                      results: Mapping[str, SimResult]) -> str:
    """The scenario in one sentence, from the scenario's settings and the runs' metadata.

    Unknown layouts degrade gracefully: what cannot be read is left out.
    """
    meta = next(iter(results.values())).meta if results else {}
    text = f"{robot.name} carrying {robot.masses.payload:g} kg"
    tr = _get(scenario, "trajectory")
    if isinstance(tr, Mapping):
        text += " on " + _trajectory_phrase(tr)
    mp = _num(_get(scenario, "model", "payload"))
    fs = _num(_get(scenario, "model", "friction_scale"))
    belief = []
    if mp is not None and mp != robot.masses.payload:
        belief.append(f"{mp:g} kg")
    if fs is not None and fs != 1.0:
        belief.append(f"{fs:g}× the friction")
    if belief:
        text += " (the controllers' model assumes " + " and ".join(belief) + ")"
    plant = _get(scenario, "plant", "kind") or meta.get("plant")
    dt = _num(_get(scenario, "plant", "dt"))
    if plant == "mujoco":
        text += ", on the MuJoCo closed-chain plant" + (f" (dt = {dt * 1e3:g} ms)" if dt
                                                        else "")
    elif plant == "model":
        text += ", on the reduced-model plant"
    elif plant:
        text += f", on the {plant} plant"
    ts = _num(meta.get("ts")) or _num(_get(scenario, "control", "ts"))
    ctl = []
    if ts:
        rate = 1.0 / ts
        ctl.append(f"{rate / 1e3:g} kHz control" if rate >= 1e3 else f"{rate:g} Hz control")
    delay = meta.get("compute_delay", _get(scenario, "control", "compute_delay"))
    if isinstance(delay, int) and delay > 0:
        ctl.append(f"a {'one' if delay == 1 else delay}-sample compute delay")
    bits = _get(scenario, "sensors", "encoder_bits") or _get(meta, "sensors", "encoder_bits")
    if isinstance(bits, int):
        ctl.append(f"{bits}-bit encoders")
    if ctl:
        text += ", with " + _and(ctl)
    dur = max((float(r.t[-1]) + r.ts for r in results.values() if len(r.t)), default=0.0)
    n = len(results)
    return text + f": {n} controller{'s' * (n != 1)}, {dur:.2f} s simulated."


# -- plot data ---------------------------------------------------------------------------
def _keep(y: np.ndarray, n_max: int = _MAX_POINTS) -> np.ndarray:
    """Indices that keep at most about n_max samples of y (n,) or (n, k): in each
    bucket, its first sample and the extremes of every column (peaks survive)."""
    n = len(y)
    if n <= n_max:
        return np.arange(n)
    yy = y.reshape(n, -1)
    nb = max(1, n_max // (1 + 2 * yy.shape[1]))
    edges = np.linspace(0, n, nb + 1).astype(int)
    idx = [edges[:-1]]
    for j in range(yy.shape[1]):
        col = np.where(np.isfinite(yy[:, j]), yy[:, j], 0.0)
        for fn in (np.argmin, np.argmax):
            idx.append(np.array([a + fn(col[a:b]) for a, b in zip(edges[:-1], edges[1:],
                                                                   strict=True)]))
    keep = np.unique(np.concatenate(idx + [np.array([n - 1])]))
    return keep


def _f32(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float32)


def _label(name: str, r: SimResult) -> str:
    return name if r.diverged_at is None else f"{name} (diverged at {r.diverged_at:.3f} s)"


def _base_layout(title: str, height: int) -> dict[str, Any]:
    return {"title": {"text": title, "x": 0.01, "font": {"size": 15}}, "height": height,
            "template": "plotly_white", "font": {"family": _FONT, "size": 12},
            "margin": {"l": 70, "r": 20, "t": 60, "b": 50},
            "legend": {"orientation": "h", "y": -0.12, "x": 0.0},
            "hovermode": "x unified"}


def _fig_cartesian(results: Mapping[str, SimResult], col: Mapping[str, str],
                   goal: float) -> Any:
    import plotly.graph_objects as go

    fig = go.Figure()
    for name, r in results.items():
        e = np.linalg.norm(r.p - r.p_ref, axis=-1) * 1e3
        k = _keep(e)
        fig.add_trace(go.Scatter(x=_f32(r.t[k]), y=_f32(e[k]), name=_label(name, r),
                                 line={"color": col[name], "width": 1.6},
                                 hovertemplate="%{y:.4g} mm"))
        if r.diverged_at is not None:
            fig.add_vline(x=r.diverged_at, line={"color": col[name], "dash": "dot"})
    fig.add_hline(y=goal * 1e3, line={"color": LIMIT_COLOR, "dash": "dash", "width": 1},
                  annotation_text=f"goal {goal * 1e3:g} mm", annotation_position="bottom right",
                  annotation_font={"color": LIMIT_COLOR, "size": 11})
    peaks = {n: float(np.nanmax(np.linalg.norm(r.p - r.p_ref, axis=-1))) * 1e3
             for n, r in results.items()}
    conv = [v for n, v in peaks.items() if results[n].diverged_at is None] or list(peaks.values())
    floor = max(_LOG_FLOOR_MM, max(max(conv), goal * 1e3) * 1e-5)
    top = max(max(peaks.values()), goal * 1e3)
    log_range = [math.log10(floor), math.log10(top) + 0.3]
    lay = _base_layout("Cartesian tracking error |p − p_ref|", 430)
    lay["xaxis"] = {"title": {"text": "time (s)"}}
    lay["yaxis"] = {"title": {"text": "error (mm)"}, "type": "log", "range": log_range,
                    "dtick": 1, "exponentformat": "power"}
    lay["updatemenus"] = [{
        "type": "buttons", "direction": "right", "x": 1.0, "xanchor": "right", "y": 1.13,
        "showactive": True, "active": 0, "buttons": [
            {"label": "log", "method": "relayout",
             "args": [{"yaxis.type": "log", "yaxis.range": log_range}]},
            {"label": "linear", "method": "relayout",
             "args": [{"yaxis.type": "linear", "yaxis.autorange": True}]}]}]
    fig.update_layout(**lay)
    return fig


def _fig_per_joint(results: Mapping[str, SimResult], col: Mapping[str, str], what: str,
                   robot: DeltaRobot) -> Any:
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=3, cols=1, shared_xaxes=True, vertical_spacing=0.05)
    unit = "mrad" if what == "error" else "N m"
    clipped = False
    for name, r in results.items():
        y = (r.theta_ref - r.theta) * 1e3 if what == "error" else r.tau
        k = _keep(y)
        for i in range(3):
            fig.add_trace(go.Scatter(
                x=_f32(r.t[k]), y=_f32(y[k, i]), name=_label(name, r), legendgroup=name,
                showlegend=i == 0, line={"color": col[name], "width": 1.4},
                hovertemplate=f"%{{y:.4g}} {unit}"), row=i + 1, col=1)
    tmax = float(robot.limits.torque_max)
    for i in range(3):
        if what == "torque" and math.isfinite(tmax):
            for s in (1, -1):
                fig.add_hline(y=s * tmax, line={"color": LIMIT_COLOR, "dash": "dash",
                                                "width": 1}, row=i + 1, col=1)
        label = f"arm {i + 1} ({unit})"
        fig.update_yaxes(title_text=label, row=i + 1, col=1)
        if what == "error":
            conv = [float(np.nanmax(np.abs(r.theta_ref[:, i] - r.theta[:, i]))) * 1e3
                    for r in results.values() if r.diverged_at is None]
            if conv and len(conv) < len(results) and max(conv) > 0:
                top = 1.15 * max(conv)  # a diverged run would flatten every other curve
                fig.update_yaxes(range=[-top, top], row=i + 1, col=1)
                clipped = True
    for r in results.values():
        if r.diverged_at is not None:
            fig.add_vline(x=r.diverged_at, line={"color": "#888", "dash": "dot"})
    fig.update_xaxes(title_text="time (s)", row=3, col=1)
    title = ("Joint tracking error θ_ref − θ" if what == "error" else
             "Joint torque applied by the drives"
             + (f" (dashed: drive limit ±{tmax:.0f} N m)" if math.isfinite(tmax) else ""))
    if clipped:
        title += " (diverged runs clipped: double-click to see all)"
    fig.update_layout(**_base_layout(title, 640))
    fig.update_layout(legend={"y": -0.08})
    return fig


def _fig_path(results: Mapping[str, SimResult], col: Mapping[str, str]) -> Any:
    import plotly.graph_objects as go

    ref = max((r.path_ref for r in results.values()), key=len) * 1e3
    k = _keep(ref)
    fig = go.Figure()
    fig.add_trace(go.Scatter3d(x=_f32(ref[k, 0]), y=_f32(ref[k, 1]), z=_f32(ref[k, 2]),
                               mode="lines", name="desired",
                               line={"color": REFERENCE_COLOR, "width": 4, "dash": "dash"},
                               hoverinfo="skip"))
    pts = [ref]
    for name, r in results.items():
        p = r.p * 1e3
        e = np.linalg.norm(r.p - r.p_ref, axis=-1) * 1e3
        kk = _keep(p)
        pts.append(p)
        fig.add_trace(go.Scatter3d(
            x=_f32(p[kk, 0]), y=_f32(p[kk, 1]), z=_f32(p[kk, 2]), mode="lines",
            name=_label(name, r), line={"color": col[name], "width": 3},
            customdata=np.stack([r.t[kk], e[kk]], axis=-1).astype(np.float32),
            hovertemplate="t = %{customdata[0]:.3f} s<br>|p − p_ref| = %{customdata[1]:.4g} mm"
                          "<extra>" + name + "</extra>"))
    lay = _base_layout("Platform path at true scale, desired (dashed) and actual (the errors "
                       "are far below the path's size: zoom in, or hover for |p − p_ref|)", 440)
    lay["hovermode"] = "closest"
    lo, hi = true_scale_box(np.concatenate(pts))
    ext = 1.8 * (hi - lo) / (hi - lo).max()  # > 1: fills more of the panel
    lay["scene"] = {"xaxis": {"title": {"text": "x (mm)"}, "range": [lo[0], hi[0]]},
                    "yaxis": {"title": {"text": "y (mm)"}, "range": [lo[1], hi[1]]},
                    "zaxis": {"title": {"text": "z (mm)"}, "range": [lo[2], hi[2]]},
                    "aspectmode": "manual",
                    "aspectratio": {"x": ext[0], "y": ext[1], "z": ext[2]},
                    "camera": {"eye": {"x": 0.3, "y": -1.4, "z": 0.55}}}
    lay["legend"] = {"orientation": "h", "y": -0.02}
    lay["margin"] = {"l": 10, "r": 10, "t": 60, "b": 10}
    fig.update_layout(**lay)
    return fig


def animation_rate(results: Mapping[str, SimResult], fps: float,
                   max_frames: int = MAX_FRAMES) -> float:
    """Frames per second of motion actually used: `fps`, lowered for long runs so
    that the animation has at most `max_frames` frames (the file stays small)."""
    t_end = max((float(r.t[-1]) for r in results.values() if len(r.t)), default=0.0)
    return min(fps, (max_frames - 1) / t_end) if t_end > 0 else fps


def robot_animation(results: Mapping[str, SimResult], robot: DeltaRobot, *,
                    fps: float = 40.0, first: str | None = None) -> Any:
    """A plotly figure of the robot following each controller's motion.

    Parameters
    ----------
    results : dict of str to SimResult
    robot : DeltaRobot
        Geometry of the drawing (:func:`~deltarobot.report.robot3d.link_geometry`
        of each run's actuator angles).
    fps : float
        Frames per second of motion (lowered to keep at most :data:`MAX_FRAMES`
        frames, see :func:`animation_rate`); frame k shows t = k / fps (and the last
        instant), each run at its last sample at or before that time, a diverged run
        holding its last pose.
    first : str, optional
        The controller shown at first (default: the first in `results`).

    Returns
    -------
    plotly.graph_objects.Figure
        Static traces (base outline and plate, desired path), then per controller
        four traces (its actual path, upper arms, parallelograms, platform; only
        `first`'s visible), one frame per time updating the last three of each
        controller, a dropdown choosing the controller, play/pause and a slider.
        Coordinates in mm.
    """
    import plotly.graph_objects as go

    results = _check_results(results, robot)
    names = list(results)
    col = colors(names)
    fps = animation_rate(results, fps)
    first = first if first is not None else names[0]
    if first not in results:
        raise InputError(f"first = {first!r} is not one of the results ({', '.join(names)})")
    t_end = max(float(r.t[-1]) for r in results.values() if len(r.t))
    times = np.arange(0.0, t_end + 1e-12, 1.0 / fps)
    if times[-1] < t_end - 1e-9:
        times = np.append(times, t_end)
    poses: dict[str, list[dict[str, Any]]] = {}
    for name, r in results.items():
        idx = np.minimum(np.searchsorted(r.t, times - 1e-9), len(r.t) - 1)
        geo = link_geometry(robot, r.theta[idx])
        last_ok = None
        seq = []
        for f in range(len(times)):
            if np.all(np.isfinite(geo.p[f])):
                last_ok = f
            g = last_ok if last_ok is not None else f
            seq.append(line_points(_pose_at(geo, g), 1e3))
        poses[name] = seq
    ref = max((r.path_ref for r in results.values()), key=len) * 1e3
    kref = _keep(ref, 800)
    base = link_geometry(robot, np.zeros(3)).base * 1e3
    fig = go.Figure()
    fig.add_trace(go.Scatter3d(x=base[:, 0], y=base[:, 1], z=base[:, 2], mode="lines",
                               name="base", line={"color": "#555", "width": 8},
                               hoverinfo="skip", showlegend=False))
    fig.add_trace(go.Mesh3d(x=base[:3, 0], y=base[:3, 1], z=base[:3, 2], i=[0], j=[1], k=[2],
                            color="#bbbbbb", opacity=0.5, hoverinfo="skip", showlegend=False))
    fig.add_trace(go.Scatter3d(x=_f32(ref[kref, 0]), y=_f32(ref[kref, 1]),
                               z=_f32(ref[kref, 2]), mode="lines", name="desired path",
                               line={"color": REFERENCE_COLOR, "width": 2, "dash": "dash"},
                               hoverinfo="skip"))
    n_static = len(fig.data)
    dyn: list[int] = []
    group: dict[str, list[int]] = {}
    for name in names:
        r = results[name]
        vis = name == first
        kk = _keep(r.p, 800)
        p = r.p[kk] * 1e3
        ids = []
        fig.add_trace(go.Scatter3d(x=_f32(p[:, 0]), y=_f32(p[:, 1]), z=_f32(p[:, 2]),
                                   mode="lines", name=f"{name}: actual path", visible=vis,
                                   line={"color": col[name], "width": 2}, hoverinfo="skip",
                                   showlegend=False))
        ids.append(len(fig.data) - 1)
        p0 = poses[name][0]
        for part, width, color in (("arms", 9, col[name]), ("rods", 4, col[name]),
                                   ("platform", 7, "#333333")):
            fig.add_trace(go.Scatter3d(**p0[part], mode="lines", visible=vis,
                                       name=f"{name}: {part}", showlegend=False,
                                       line={"color": color, "width": width},
                                       hoverinfo="skip"))
            ids.append(len(fig.data) - 1)
            dyn.append(len(fig.data) - 1)
        group[name] = ids
    frames = []
    for f, tf in enumerate(times):
        data = []
        for name in names:
            for part in ("arms", "rods", "platform"):
                data.append(go.Scatter3d(**poses[name][f][part]))
        frames.append(go.Frame(data=data, traces=dyn, name=f"{tf:.3f}"))
    fig.frames = frames
    n_tr = len(fig.data)
    buttons = []
    for name in names:
        visible = [True] * n_static + [False] * (n_tr - n_static)
        for i in group[name]:
            visible[i] = True
        buttons.append({"label": _label(name, results[name]), "method": "restyle",
                        "args": [{"visible": visible}]})
    frame_ms = 1000.0 / fps
    play = {"frame": {"duration": frame_ms, "redraw": True}, "fromcurrent": True,
            "transition": {"duration": 0}, "mode": "immediate"}
    pause = {"frame": {"duration": 0, "redraw": False}, "transition": {"duration": 0},
             "mode": "immediate"}
    steps = [{"label": f"{tf:.2f}", "method": "animate",
              "args": [[f"{tf:.3f}"], {"frame": {"duration": 0, "redraw": True},
                                       "transition": {"duration": 0}, "mode": "immediate"}]}
             for tf in times]
    lo, hi = _anim_bounds(poses, base)
    lay = _base_layout("The robot following the motion (true proportions)", 740)
    lay["hovermode"] = False
    lay["margin"] = {"l": 0, "r": 0, "t": 50, "b": 80}  # b: room for the slider
    lay["showlegend"] = False
    lay["scene"] = {"aspectmode": "data", "camera": {"eye": {"x": 1.3, "y": -1.55, "z": 0.6}},
                    "xaxis": {"title": {"text": "x (mm)"}, "range": [lo[0], hi[0]]},
                    "yaxis": {"title": {"text": "y (mm)"}, "range": [lo[1], hi[1]]},
                    "zaxis": {"title": {"text": "z (mm)"}, "range": [lo[2], hi[2]]}}
    lay["updatemenus"] = [
        {"type": "buttons", "direction": "right", "x": 0.0, "xanchor": "left", "y": 0.0,
         "yanchor": "top", "pad": {"t": 8, "r": 8}, "showactive": False,
         "buttons": [{"label": "▶ play", "method": "animate", "args": [None, play]},
                     {"label": "❚❚ pause", "method": "animate", "args": [[None], pause]}]},
        {"type": "dropdown", "direction": "down", "x": 0.0, "xanchor": "left", "y": 1.0,
         "yanchor": "top", "active": names.index(first), "buttons": buttons,
         "bgcolor": "#f4f4f4"}]
    lay["sliders"] = [{"active": 0, "x": 0.16, "len": 0.84, "y": 0.0, "yanchor": "top",
                       "pad": {"t": 8}, "steps": steps,
                       "font": {"color": "rgba(0,0,0,0)"},  # one label per frame: unreadable
                       "currentvalue": {"prefix": "t = ", "suffix": " s",
                                        "font": {"size": 13, "color": "#1d2329"}},
                       "transition": {"duration": 0}}]
    fig.update_layout(**lay)
    return fig


def _pose_at(geo: RobotPose, f: int) -> RobotPose:
    return RobotPose(p=geo.p[f], a=geo.a[f], b=geo.b[f], c=geo.c[f], rods=geo.rods[f],
                     base=geo.base, platform=geo.platform[f])


def _anim_bounds(poses: Mapping[str, list[dict[str, Any]]],
                 base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    vals: list[list[float]] = [[], [], []]
    for seq in poses.values():
        for pose in seq:
            for part in pose.values():
                for a, ax in enumerate("xyz"):
                    vals[a].extend(v for v in part[ax] if v is not None)
    for a in range(3):
        vals[a].extend(base[:, a].tolist())
    lo = np.array([min(v) for v in vals])
    hi = np.array([max(v) for v in vals])
    pad = 0.05 * float((hi - lo).max())
    return lo - pad, hi + pad


# -- the page ----------------------------------------------------------------------------
def _png(path: Path) -> dict[str, str]:
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"figure {str(p)!r} cannot be read ({exc.strerror}); pass the "
                         "paths write_figures returned") from None
    if not data.startswith(b"\x89PNG\r\n\x1a\n"):
        raise InputError(f"figure {str(p)!r} is not a PNG file; only PNG figures are embedded")
    return {"name": p.name, "alt": p.stem.replace("_", " "),
            "data": base64.b64encode(data).decode("ascii")}


def _check_results(results: Any, robot: Any) -> dict[str, SimResult]:
    if not isinstance(robot, DeltaRobot):
        raise InputError(f"robot must be a DeltaRobot, got {type(robot).__name__}")
    return drawable(results)


def _check_inputs(results: Any, metrics: Any, robot: Any) -> dict[str, SimResult]:
    runs = _check_results(results, robot)
    if not isinstance(metrics, Mapping):
        raise InputError(f"metrics must be a dict {{controller name: metrics dict}}, "
                         f"got {type(metrics).__name__}")
    missing = [n for n in results if n not in metrics]
    if missing:
        raise InputError(f"metrics has no entry for {', '.join(missing)}; valid: one "
                         "SimResult.metrics() dict per result")
    return runs


def build_report(results: Mapping[str, SimResult], metrics: Mapping[str, Mapping[str, Any]],
                 scenario: Mapping[str, Any], versions: Mapping[str, Any], robot: DeltaRobot,
                 figures: Sequence[Path] | None = None, *,
                 errors: Mapping[str, str] | None = None, title: str | None = None,
                 fps: float = 40.0, goal: float = 1e-4) -> str:
    """The report's HTML text (see :func:`write_report` for the parameters)."""
    runs = _check_inputs(results, metrics, robot)
    if not (math.isfinite(fps) and 5.0 <= fps <= 120.0):
        raise InputError(f"fps = {fps!r} frames per second of motion must be in [5, 120]")
    for what, d in (("scenario", scenario), ("versions", versions)):
        if not isinstance(d, Mapping):
            raise InputError(f"{what} must be a dict (JSON-able settings), got "
                             f"{type(d).__name__}")
    import jinja2
    from plotly.offline import get_plotlyjs

    names = list(dict.fromkeys([*metrics, *results]))
    col = colors(names)
    ok = {n: _value(metrics[n], "cart_err_max") for n in runs
          if not metrics[n].get("diverged") and math.isfinite(_value(metrics[n],
                                                                      "cart_err_max"))}
    first = min(ok, key=lambda n: ok[n]) if ok else next(iter(runs))
    plots = [
        ("plot-cartesian", _fig_cartesian(runs, col, goal)),
        ("plot-joint-errors", _fig_per_joint(runs, col, "error", robot)),
        ("plot-torques", _fig_per_joint(runs, col, "torque", robot)),
        ("plot-path", _fig_path(runs, col)),
    ]
    learning = plot_learning_curve(runs, col, _base_layout("Learning curve: the largest "
                                                           "error of each cycle", 380))
    if learning is not None:  # a periodic reference with more than one cycle
        plots.insert(1, ("plot-learning", learning))
    divs = [f.to_html(full_html=False, include_plotlyjs=False, div_id=i, config=_PLOT_CONFIG)
            for i, f in plots]
    anim = robot_animation(runs, robot, fps=fps, first=first)
    anim_div = anim.to_html(full_html=False, include_plotlyjs=False, div_id="plot-robot",
                            config=_PLOT_CONFIG, auto_play=False)
    settings = {n: jsonable(r.meta) for n, r in results.items()}
    src = resources.files(__package__).joinpath("templates", "report.html.j2").read_text(
        encoding="utf-8")
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)
    tpl = env.from_string(src)
    heading = title or f"Controller comparison: {scenario.get('name', robot.name)}"
    return tpl.render(
        title=heading, sentence=scenario_sentence(scenario, robot, results),
        description=scenario.get("description") or "", name=scenario.get("name") or "",
        generated=_dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        version=versions.get("deltarobot") or "", plotlyjs=get_plotlyjs(),
        table=_table(metrics, errors or {}, col), glance=_glance(metrics, goal),
        plots=divs, animation=anim_div, fps=animation_rate(runs, fps), first=first,
        figures=[_png(p) for p in figures or ()],
        scenario_json=json.dumps(jsonable(scenario), indent=2),
        versions_json=json.dumps(jsonable(versions), indent=2),
        settings_json=json.dumps(settings, indent=2))


def write_report(results: Mapping[str, SimResult], metrics: Mapping[str, Mapping[str, Any]],
                 scenario: Mapping[str, Any], versions: Mapping[str, Any], robot: DeltaRobot,
                 path: str | Path, figures: Sequence[Path] | None = None, *,
                 errors: Mapping[str, str] | None = None, title: str | None = None,
                 fps: float = 40.0, goal: float = 1e-4) -> Path:
    """Write the self-contained HTML report of a comparison.

    Parameters
    ----------
    results : dict of str to SimResult
        Controller name -> result (a diverged one is drawn up to where it stopped).
    metrics : dict of str to dict
        Controller name -> ``SimResult.metrics()`` (SI units; None stands for NaN, as
        in metrics.json). Every result needs an entry.
    scenario : dict
        Every setting of the run (JSON-able), shown in full at the bottom; the header
        sentence reads its ``name``, ``description``, ``model``, ``trajectory``,
        ``plant``, ``control`` and ``sensors`` sections where present.
    versions : dict
        Package versions.
    robot : DeltaRobot
        The plant's robot (animation geometry, drive limit, payload).
    path : str or Path
        The file to write (parent directories are created).
    figures : list of Path, optional
        PNG files (from :func:`~deltarobot.report.write_figures`) to embed.
    errors : dict of str to str, optional
        Controllers that failed to build or run, with their error message: listed
        under the table.
    title : str, optional
        Page heading (default: "Controller comparison: <scenario name>").
    fps : float
        Animation frames per second of motion, in [5, 120] (default 40).
    goal : float
        m, the precision goal on the maximum Cartesian error (default 0.1 mm).

    Returns
    -------
    Path
        `path`.
    """
    text = build_report(results, metrics, scenario, versions, robot, figures, errors=errors,
                        title=title, fps=fps, goal=goal)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    return out
