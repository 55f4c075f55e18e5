"""The files of a sweep's summary (:func:`write_summary`) and its page, ``summary.html``:
self-contained (plotly inlined, the PNG figures embedded; opens offline), with the
tables of :mod:`.summary`'s statistics, interactive box plots and scatter plots, the
failures and the sweep's settings.

The plotly figures are written as plain figure dicts (one trace per controller, the
arrays as they are) and serialized without plotly's per-property validation, which on
a sweep of thousands of cases costs more than the statistics.
"""

from __future__ import annotations

import base64
import datetime as _dt
import functools
import json
import math
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..util import fmt_number, jsonable
from .store import DB_NAME
from .summary import (
    _LOG,
    LAST_CYCLE,
    SweepSummary,
    _axis_unit,
    box_metrics,
    colors,
    label,
    numeric_axes,
    plot_distributions,
    plot_sensitivity,
    summarize,
)

__all__ = ["build_html", "plotly_boxes", "plotly_scatters", "write_summary"]

_MAX_SCATTER = 20000  # points per interactive scatter plot; more are thinned evenly
_MAX_OUTLIERS = 500  # outliers drawn per box; more are thinned evenly
_FONT = "system-ui, -apple-system, 'Segoe UI', Roboto, 'Helvetica Neue', Arial, sans-serif"
_CONFIG = {"displaylogo": False}


@functools.cache
def _template() -> dict[str, Any]:
    """plotly's ``plotly_white`` template as the figure dict holds it."""
    import plotly.io as pio

    return pio.templates["plotly_white"].to_plotly_json()


def _layout(head: str, height: int, bottom: int, **extra: Any) -> dict[str, Any]:
    return {"title": {"text": head, "x": 0.01, "font": {"size": 14}}, "height": height,
            "template": _template(), "font": {"family": _FONT, "size": 12},
            "margin": {"l": 70, "r": 20, "t": 50, "b": bottom}, **extra}


def _div(data: list[dict[str, Any]], layout: dict[str, Any], div_id: str) -> str:
    import plotly.io as pio

    return pio.to_html({"data": data, "layout": layout}, full_html=False,
                       include_plotlyjs=False, div_id=div_id, config=_CONFIG, validate=False)


def _value_text(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return json.dumps(v) if not isinstance(v, str) else v


def _log_axis(s: SweepSummary, key: str, scale: float) -> dict[str, Any]:
    """A log y axis; ticks at the decades when the values span more than two."""
    v = np.concatenate([s.values(c, key) for c in s.controllers] or [np.array([])]) * scale
    v = v[v > 0]
    out: dict[str, Any] = {"type": "log", "exponentformat": "power"}
    if v.size and math.log10(v.max() / v.min()) > 2:
        out["dtick"] = 1
    return out


def _thin(a: np.ndarray, most: int) -> np.ndarray:
    """At most `most` elements of `a`, evenly spaced (the first and the last kept)."""
    return a[np.linspace(0, a.size - 1, min(a.size, most)).astype(int)] if a.size else a


def plotly_boxes(s: SweepSummary) -> list[str]:
    """One interactive box plot per metric of :func:`box_metrics` (HTML divs): the
    quartiles, fences and mean computed here (exact for any number of cases), the
    outliers drawn (at most 500 a box, thinned evenly)."""
    col = colors(s.controllers)
    divs = []
    for key in box_metrics(s):
        head, scale = label(key)
        data: list[dict[str, Any]] = []
        for c in s.controllers:
            v = np.sort(s.values(c, key) * scale)
            if not v.size:
                continue
            q1, med, q3 = (float(q) for q in np.percentile(v, [25, 50, 75]))
            iqr = q3 - q1
            lo = float(v[v >= q1 - 1.5 * iqr].min())
            hi = float(v[v <= q3 + 1.5 * iqr].max())
            data.append({"type": "box", "name": c, "x": [c], "q1": [q1], "median": [med],
                         "q3": [q3], "lowerfence": [lo], "upperfence": [hi],
                         "mean": [float(v.mean())], "marker": {"color": col[c]},
                         "line": {"color": col[c]}, "boxpoints": False, "hoverinfo": "y"})
            out = _thin(v[(v < lo) | (v > hi)], _MAX_OUTLIERS)
            if out.size:
                data.append({"type": "scatter", "x": [c] * out.size, "y": out,
                             "mode": "markers",
                             "marker": {"color": col[c], "size": 4, "opacity": 0.6},
                             "showlegend": False, "hovertemplate": "%{y:.4g}"})
        yaxis = {**(_log_axis(s, key, scale) if key in _LOG else {}),
                 "title": {"text": head}}
        divs.append(_div(data, _layout(head, 340, 40, showlegend=False, yaxis=yaxis),
                         f"box-{key}"))
    return divs


def plotly_scatters(s: SweepSummary) -> list[str]:
    """The ranking metric against each numeric axis, one trace per controller (HTML
    divs; at most 20,000 points a plot, thinned evenly per controller)."""
    col = colors(s.controllers)
    head, scale = label(s.metric)
    t = s._columns
    keys = numeric_axes(s)
    if t is None or not keys:
        return []
    y_all = t.number(s.metric) * scale
    stride = max(1, math.ceil(int(t.ok.sum()) / _MAX_SCATTER))
    rows = {c: np.flatnonzero(t.ok & (t.controller == c))[::stride] for c in s.controllers}
    text = {c: [f"case {i}" for i in t.data["case_id"][r].tolist()] for c, r in rows.items()}
    divs = []
    for k in keys:
        data = [{"type": "scatter", "x": t.data[k][r].tolist(), "y": y_all[r], "name": c,
                 "mode": "markers", "marker": {"color": col[c], "size": 5, "opacity": 0.7},
                 "text": text[c], "hovertemplate": "%{text}: %{y:.4g} at %{x:.4g}"}
                for c, r in rows.items()]
        yaxis = {"title": {"text": head},
                 **(_log_axis(s, s.metric, scale) if s.metric in _LOG else {})}
        layout = _layout(f"{head} against {k}", 360, 50,
                         xaxis={"title": {"text": k + _axis_unit(k)}}, yaxis=yaxis)
        divs.append(_div(data, layout, f"scatter-{k}"))
    return divs


_STAT_COLS = (("cart_err_max", "median"), ("cart_err_max", "p95"), ("cart_err_max", "max"),
              ("cart_err_max_last", "max"),
              ("path_dev_max", "p95"), ("settle_time", "median"), ("torque_peak", "max"),
              ("saturation_frac", "median"))


def _sentence(s: SweepSummary) -> str:
    doc = s.meta.get("document") or {}
    axes = [a for a in doc.get("axis", []) if a["key"] != "control.controllers"]
    parts = []
    for a in axes:
        d = a.get("distribution")
        if d is None:
            parts.append(f"{a['key']} over {len(a.get('values', []))} values")
        elif d == "choice":
            parts.append(f"{a['key']} chosen among {a.get('values')}")
        elif d == "normal":
            parts.append(f"{a['key']} ~ normal({a['mean']:g}, {a['std']:g})")
        else:
            parts.append(f"{a['key']} ~ {d}[{a['low']:g}, {a['high']:g}]")
    base = doc.get("base", "?")
    varied = "; ".join(parts) if parts else "no other axis"
    return (f"{s.total} cases ({doc.get('cases', '?')} samples x "
            f"{s.meta.get('n_grid', '?')} grid points; seed {doc.get('seed', '?')}) on the "
            f"base scenario {base!r}: {', '.join(s.controllers)}; {varied}. "
            f"{s.stored} stored.")


def _png(path: Path) -> dict[str, str]:
    return {"name": path.name, "data": base64.b64encode(path.read_bytes()).decode("ascii")}


def _cell(x: Any, scale: float) -> str:
    return fmt_number(float(x) if isinstance(x, int | float) and not isinstance(x, bool)
                      else math.nan, scale)


def build_html(s: SweepSummary, figures: Sequence[Path] = ()) -> str:
    """The text of summary.html (self-contained)."""
    import jinja2
    from plotly.offline import get_plotlyjs

    col = colors(s.controllers)
    metric_head, mscale = label(s.metric)
    stat_cols: tuple[tuple[str, str], ...] = _STAT_COLS
    if s.has(LAST_CYCLE):
        stat_cols = (*_STAT_COLS[:3], (LAST_CYCLE, "median"), (LAST_CYCLE, "p95"),
                     *_STAT_COLS[3:])
    stat_heads = [f"{label(k)[0]} {q}" for k, q in stat_cols]
    rows = []
    for c in s.controllers:
        k = s.counts[c]
        cells = [_cell(s.stats[c][key][q], label(key)[1]) for key, q in stat_cols]
        rows.append({"name": c, "color": col[c], **k, "cells": cells})
    worst = []
    for w in s.worst:
        da = w.get("diverged_at")
        worst.append({"case_id": w["case_id"], "controller": w["controller"],
                      "value": _cell(w["value"], mscale), "seed": w["seed"],
                      "diverged": f"at {da:.3f} s" if isinstance(da, float) else "",
                      "cells": [_value_text(w["settings"].get(k)) for k in s.axis_keys]})
    failures = [{**f, "settings": json.dumps(jsonable(f["settings"]))} for f in s.failures]
    versions = s.meta.get("versions") or {}
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)
    page = resources.files("deltarobot.report").joinpath(
        "templates", "sweep_summary.html.j2").read_text(encoding="utf-8")
    return env.from_string(page).render(
        title=f"Sweep summary: {s.meta.get('name', '')}", sentence=_sentence(s),
        description=(s.meta.get("document") or {}).get("description", ""),
        generated=_dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        version=versions.get("deltarobot") or "", plotlyjs=get_plotlyjs(),
        stat_heads=stat_heads, controller_rows=rows, boxes=plotly_boxes(s),
        scatters=plotly_scatters(s), metric_head=metric_head, worst=worst,
        axis_keys=s.axis_keys, failures=failures, figures=[_png(p) for p in figures],
        sweep_json=json.dumps(jsonable(s.meta.get("document")), indent=2),
        base_json=json.dumps(jsonable(s.meta.get("base_scenario")), indent=2),
        versions_json=json.dumps(jsonable(versions), indent=2))


def write_summary(folder: str | Path, *, out: str | Path | None = None,
                  metric: str | None = None, worst: int | None = None,
                  csv: bool = True) -> dict[str, Path]:
    """Write the summary of the sweep stored in `folder`: distributions.png,
    sensitivity.png, summary.json, summary.html (see :mod:`.summary`) and cases.csv.

    Parameters
    ----------
    folder : str or Path
        The sweep's output folder (or its results.sqlite).
    out : str or Path, optional
        Where to write (default: `folder`).
    metric, worst : optional
        See :func:`summarize`.
    csv : bool
        Also export the cases to ``cases.csv``.

    Returns
    -------
    dict of str to Path
        File name -> path of every file written.
    """
    from .store import export_csv

    src = Path(folder)
    dest = Path(out) if out is not None else (src if src.is_dir() else src.parent)
    dest.mkdir(parents=True, exist_ok=True)
    s = summarize(src, metric=metric, worst=worst)
    files: dict[str, Path] = {}
    pngs = []
    if s.stored:
        for name, fig in (("distributions.png", plot_distributions(s)),
                          ("sensitivity.png", plot_sensitivity(s))):
            p = dest / name
            fig.savefig(p, dpi=110)
            files[name] = p
            pngs.append(p)
    files["summary.json"] = dest / "summary.json"
    files["summary.json"].write_text(json.dumps(s.to_dict(), indent=2))
    files["summary.html"] = dest / "summary.html"
    files["summary.html"].write_text(build_html(s, pngs), encoding="utf-8")
    if csv:
        files["cases.csv"] = export_csv(src if src.is_file() else src / DB_NAME,
                                        dest / "cases.csv")
    return files
