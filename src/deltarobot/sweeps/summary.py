"""The summary of a sweep: per-controller distributions, the worst cases, summary.html.

:func:`summarize` reads a results store into a :class:`SweepSummary`: per controller,
how many cases ran, failed, diverged or never settled, and the distribution (min,
median, 95th percentile, max) of each key metric over the cases that did not diverge
(a diverged run's numbers only cover the run until it stopped, so they are counted,
not mixed in). The worst cases are ranked by the sweep's ``[summary] metric``
(default ``cart_err_max``, the precision goal), diverged ones first.

:func:`write_summary` writes, next to ``results.sqlite``:

- ``distributions.png``: box plots per controller of the key metrics (units on the axes);
- ``sensitivity.png``: the ranking metric against each numeric axis, per controller;
- ``summary.json``: the statistics and the worst cases;
- ``summary.html``: one self-contained page (plotly inlined, the PNGs embedded; opens
  offline) with the tables, interactive box plots and scatter plots, the failures and
  the sweep's settings.
"""

from __future__ import annotations

import base64
import datetime as _dt
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..util import fmt_number, jsonable
from .store import DB_NAME, read_cases, read_meta

__all__ = ["BOX_METRICS", "LAST_CYCLE", "SweepSummary", "box_metrics", "plot_distributions",
           "plot_sensitivity", "summarize", "write_summary"]

#: The metrics shown as distributions (keys of ``SimResult.metrics()``).
BOX_METRICS = ("cart_err_max", "cart_err_rms", "path_dev_max", "joint_err_max",
               "settle_time", "torque_peak", "saturation_frac", "energy")
#: Metrics drawn on a log axis (positive and spanning decades across controllers).
_LOG = {"cart_err_max", "cart_err_rms", "path_dev_max", "joint_err_max", "joint_err_rms",
        "cart_err_max_last"}
_MAX_SCATTER = 20000  # points per interactive scatter plot; more are thinned evenly
_FONT = "system-ui, -apple-system, 'Segoe UI', Roboto, 'Helvetica Neue', Arial, sans-serif"


#: Shown with the others when the runs report it (a repeated cycle's last one).
LAST_CYCLE = "cart_err_max_last"


def label(key: str) -> tuple[str, float]:
    """Axis label of a metric with its unit, and the factor from SI to that unit (the
    compare table's; ``NAME_last``: NAME's, of the last cycle)."""
    from ..compare import COLUMNS

    for k, head, scale in COLUMNS:
        if k == key:
            return head, scale
    if key.endswith("_last"):
        head, scale = label(key[:-len("_last")])
        if head != key[:-len("_last")]:
            return f"{head}, last cycle", scale
    return key, 1.0


def colors(names: Sequence[str]) -> dict[str, str]:
    """One colour per controller, the compare report's (imported late: it brings
    matplotlib, which the workers never need)."""
    from ..report._style import colors as _colors

    return _colors(names)


def _num(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        return math.nan
    return float(v)


@dataclass
class SweepSummary:
    """Statistics of a sweep's stored cases (see the module doc).

    Attributes
    ----------
    meta : dict
        The store's ``sweep`` table (document, base scenario, versions, ...).
    rows : list of dict
        Every stored case (:func:`~deltarobot.sweeps.store.read_cases`).
    controllers : list of str
    counts : dict
        controller -> {cases, done, failed, diverged, unsettled}.
    stats : dict
        controller -> metric -> {n, min, median, p95, max} (SI), over the cases that
        ran and did not diverge.
    metric : str
        The ranking metric of the worst cases.
    worst : list of dict
        The worst done cases (diverged first, then by `metric`, largest first).
    failures : list of dict
        The failed cases (id, controller, error, settings).
    axis_keys : list of str
        The sweep's axes (control.controllers excluded).
    total : int
        Cases in the sweep (stored or not).
    """

    meta: dict[str, Any]
    rows: list[dict[str, Any]]
    controllers: list[str]
    counts: dict[str, dict[str, int]]
    stats: dict[str, dict[str, dict[str, float]]]
    metric: str
    worst: list[dict[str, Any]]
    failures: list[dict[str, Any]]
    axis_keys: list[str] = field(default_factory=list)
    total: int = 0

    def values(self, controller: str, key: str) -> np.ndarray:
        """The metric `key` (SI) of the done, not diverged cases of `controller`."""
        cols = self.__dict__.setdefault("_columns", {})
        if "" not in cols:  # which rows count, and whose they are: once
            cols[""] = (np.array([r["controller"] for r in self.rows], dtype=object),
                        np.array([r["status"] == "done" and not r["metrics"].get("diverged")
                                  for r in self.rows], dtype=bool))
        if key not in cols:  # one pass over the rows per metric
            cols[key] = np.array([_num(r["metrics"].get(key)) for r in self.rows],
                                 dtype=np.float64)
        who, ok = cols[""]
        a = cols[key][ok & (who == controller)] if len(who) else np.zeros(0)
        return a[np.isfinite(a)]

    def has(self, key: str) -> bool:
        """Whether any stored case reports metric `key`."""
        return any(key in r["metrics"] for r in self.rows)

    def to_dict(self) -> dict[str, Any]:
        return jsonable({"name": self.meta.get("name"), "total": self.total,
                          "stored": len(self.rows), "metric": self.metric,
                          "counts": self.counts, "stats": self.stats, "worst": self.worst,
                          "failures": self.failures})


def _settings_of(r: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in r["settings"].items() if k != "control.controllers"}


def summarize(db: str | Path, *, metric: str | None = None,
              worst: int | None = None) -> SweepSummary:
    """Read a sweep's store (its folder or results.sqlite) into a :class:`SweepSummary`.

    Parameters
    ----------
    metric : str, optional
        Rank the worst cases by this metric (default: the sweep's ``[summary] metric``).
    worst : int, optional
        How many worst cases to list (default: the sweep's ``[summary] worst``).
    """
    from ..errors import ConfigError
    from ..metrics import KEYS

    meta = read_meta(db)
    rows = read_cases(db)
    doc = meta.get("document") or {}
    summ = doc.get("summary") or {}
    metric = metric or summ.get("metric", "cart_err_max")
    n_worst = worst if worst is not None else int(summ.get("worst", 10))
    numeric = [k for k in KEYS if k not in ("diverged", "diverged_at")]
    if any(LAST_CYCLE in r["metrics"] for r in rows):
        numeric.append(LAST_CYCLE)
    if metric not in numeric:
        raise ConfigError(f"metric = {metric!r}; valid: {', '.join(numeric)}", source=str(db),
                          key="summary.metric")
    if isinstance(n_worst, bool) or not isinstance(n_worst, int) or n_worst < 1:
        raise ConfigError(f"worst = {n_worst!r}; valid: a whole number >= 1", source=str(db),
                          key="summary.worst")
    axes = [a["key"] for a in doc.get("axis", []) if a["key"] != "control.controllers"]
    order = [a for a in doc.get("axis", []) if a["key"] == "control.controllers"]
    declared = list(order[0].get("values") or []) if order else []
    seen = list(dict.fromkeys(r["controller"] for r in rows))
    controllers = [c for c in declared if c in seen] + [c for c in seen if c not in declared]
    counts: dict[str, dict[str, int]] = {}
    stats: dict[str, dict[str, dict[str, float]]] = {}
    summary = SweepSummary(meta=meta, rows=rows, controllers=controllers, counts=counts,
                           stats=stats, metric=metric, worst=[], failures=[], axis_keys=axes,
                           total=int(meta.get("n_cases") or len(rows)))
    for c in controllers:
        mine = [r for r in rows if r["controller"] == c]
        done = [r for r in mine if r["status"] == "done"]
        div = [r for r in done if r["metrics"].get("diverged")]
        unsettled = [r for r in done if not r["metrics"].get("diverged")
                     and not math.isfinite(_num(r["metrics"].get("settle_time")))]
        counts[c] = {"cases": len(mine), "done": len(done), "failed": len(mine) - len(done),
                     "diverged": len(div), "unsettled": len(unsettled)}
        stats[c] = {}
        for key in dict.fromkeys([*box_metrics(summary), metric]):
            v = summary.values(c, key)
            stats[c][key] = ({"n": int(v.size), "min": float(v.min()),
                              "median": float(np.median(v)),
                              "p95": float(np.percentile(v, 95)), "max": float(v.max())}
                             if v.size else {"n": 0, "min": math.nan, "median": math.nan,
                                             "p95": math.nan, "max": math.nan})
    done = [r for r in rows if r["status"] == "done"]

    def rank(r: Mapping[str, Any]) -> tuple[int, float]:
        m = r["metrics"]
        if m.get("diverged"):
            return (0, _num(m.get("diverged_at")))  # diverged: the earliest first
        v = _num(m.get(metric))
        return (1, -v if math.isfinite(v) else -math.inf)  # NaN (never settled) first

    for r in sorted(done, key=rank)[:n_worst]:
        summary.worst.append({"case_id": r["case_id"], "controller": r["controller"],
                              "sample": r["sample"], "seed": r["seed"],
                              "diverged_at": r["metrics"].get("diverged_at"),
                              "value": _num(r["metrics"].get(metric)),
                              "settings": _settings_of(r)})
    for r in rows:
        if r["status"] != "done":
            summary.failures.append({"case_id": r["case_id"], "controller": r["controller"],
                                     "error": r["error"], "attempts": r["attempts"],
                                     "settings": _settings_of(r)})
    return summary


def box_metrics(s: SweepSummary) -> tuple[str, ...]:
    """:data:`BOX_METRICS`, with :data:`LAST_CYCLE` after ``cart_err_max`` when the runs
    report it."""
    if not s.has(LAST_CYCLE):
        return BOX_METRICS
    i = BOX_METRICS.index("cart_err_max") + 1
    return (*BOX_METRICS[:i], LAST_CYCLE, *BOX_METRICS[i:])


# -- figures (matplotlib, Agg) -----------------------------------------------------------
def _tick(s: SweepSummary, c: str) -> str:
    k = s.counts[c]
    extra = [f"{k['diverged']} div." if k["diverged"] else "",
             f"{k['failed']} failed" if k["failed"] else ""]
    tail = ", ".join(e for e in extra if e)
    return f"{c}\n(n = {k['done'] - k['diverged']}{', ' + tail if tail else ''})"


def plot_distributions(s: SweepSummary, metrics: Sequence[str] | None = None) -> Any:
    """Box plots, one per metric (default :func:`box_metrics`), one box per controller
    (diverged runs counted under the boxes, not drawn). Returns a matplotlib Figure."""
    from matplotlib.figure import Figure

    metrics = box_metrics(s) if metrics is None else metrics

    col = colors(s.controllers)
    n = len(metrics)
    ncol = min(4, n)
    nrow = math.ceil(n / ncol)
    fig = Figure(figsize=(4.2 * ncol, 3.6 * nrow + 0.6), layout="constrained")
    axes = fig.subplots(nrow, ncol, squeeze=False).ravel()
    for ax, key in zip(axes, metrics, strict=False):
        head, scale = label(key)
        data = [s.values(c, key) * scale for c in s.controllers]
        keep = [i for i, d in enumerate(data) if d.size]
        if keep:
            bp = ax.boxplot([data[i] for i in keep], positions=[i + 1 for i in keep],
                            widths=0.6, patch_artist=True, showfliers=True,
                            medianprops={"color": "#222", "linewidth": 1.4},
                            flierprops={"markersize": 3, "alpha": 0.6})
            for patch, i in zip(bp["boxes"], keep, strict=True):
                patch.set_facecolor(col[s.controllers[i]])
                patch.set_alpha(0.75)
        pos = np.concatenate([d[d > 0] for d in data]) if data else np.array([])
        if key in _LOG and pos.size and pos.max() > 20 * pos.min():
            ax.set_yscale("log")
        ax.set_title(head, fontsize=10)
        ax.set_ylabel(head)
        ax.set_xticks(range(1, len(s.controllers) + 1),
                      [_tick(s, c) for c in s.controllers], fontsize=7)
        ax.grid(True, axis="y", alpha=0.3)
    for ax in axes[n:]:
        ax.set_visible(False)
    fig.suptitle(f"Sweep {s.meta.get('name', '')}: {len(s.rows)} of {s.total} cases stored, "
                 "distribution over the cases that did not diverge (box: quartiles, "
                 "whiskers: 1.5 IQR)", fontsize=10)
    return fig


def numeric_axes(s: SweepSummary) -> list[str]:
    """The axis keys whose values are numbers in every stored case."""
    out = []
    for k in s.axis_keys:
        vals = [r["settings"].get(k) for r in s.rows]
        if vals and all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals):
            out.append(k)
    return out


def plot_sensitivity(s: SweepSummary, metric: str | None = None) -> Any:
    """The metric against each numeric axis, one colour per controller (diverged runs
    as crosses at the top of the axis). Returns a matplotlib Figure."""
    from matplotlib.figure import Figure

    metric = metric or s.metric
    head, scale = label(metric)
    keys = numeric_axes(s)
    col = colors(s.controllers)
    n = max(1, len(keys))
    ncol = min(3, n)
    nrow = math.ceil(n / ncol)
    fig = Figure(figsize=(4.6 * ncol, 3.6 * nrow + 0.5), layout="constrained")
    axes = fig.subplots(nrow, ncol, squeeze=False).ravel()
    if not keys:
        axes[0].text(0.5, 0.5, "no numeric axis", ha="center", va="center",
                     transform=axes[0].transAxes)
        axes[0].set_axis_off()
    done = [r for r in s.rows if r["status"] == "done"]
    ys = np.array([_num(r["metrics"].get(metric)) * scale for r in done
                   if not r["metrics"].get("diverged")])
    ys = ys[np.isfinite(ys)]
    top = float(ys.max()) * 1.5 if ys.size else 1.0
    for ax, k in zip(axes, keys, strict=False):
        for c in s.controllers:
            mine = [r for r in done if r["controller"] == c]
            ok = [r for r in mine if not r["metrics"].get("diverged")]
            x = [r["settings"][k] for r in ok]
            y = [_num(r["metrics"].get(metric)) * scale for r in ok]
            ax.scatter(x, y, s=10, color=col[c], alpha=0.7, label=c, linewidths=0)
            bad = [r["settings"][k] for r in mine if r["metrics"].get("diverged")]
            if bad:
                ax.scatter(bad, [top] * len(bad), marker="x", s=25, color=col[c])
        if ys.size and ys.min() > 0 and ys.max() > 20 * ys.min() and metric in _LOG:
            ax.set_yscale("log")
        ax.set_xlabel(k + _axis_unit(k))
        ax.set_ylabel(head)
        ax.grid(True, alpha=0.3)
    for ax in axes[len(keys):]:
        ax.set_visible(False)
    if keys:
        axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{head} against each axis (x: diverged)", fontsize=10)
    return fig


def _axis_unit(key: str) -> str:
    from ..scenario import SCHEMA

    sec, _, k = key.partition(".")
    doc = SCHEMA.get(sec, {}).get(k)
    if doc is None or not doc.doc:
        return ""
    unit = doc.doc.split(",")[0].strip()
    return f" ({unit})" if unit in ("kg", "s", "m", "rad", "N", "Hz", "samples") else ""


# -- the page ------------------------------------------------------------------------------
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


def _plotly_boxes(s: SweepSummary) -> list[str]:
    import plotly.graph_objects as go

    col = colors(s.controllers)
    divs = []
    for key in box_metrics(s):
        head, scale = label(key)
        fig = go.Figure()
        for c in s.controllers:
            v = np.sort(s.values(c, key) * scale)
            if not v.size:
                continue
            q1, med, q3 = np.percentile(v, [25, 50, 75])
            iqr = q3 - q1
            lo = float(v[v >= q1 - 1.5 * iqr].min())
            hi = float(v[v <= q3 + 1.5 * iqr].max())
            # precomputed quartiles (exact for any number of cases); the outliers drawn
            fig.add_trace(go.Box(name=c, x=[c], q1=[q1], median=[med], q3=[q3], lowerfence=[lo],
                                 upperfence=[hi], mean=[float(v.mean())],
                                 marker={"color": col[c]}, line={"color": col[c]},
                                 boxpoints=False, hoverinfo="y"))
            out = v[(v < lo) | (v > hi)]
            if out.size:
                out = out[np.linspace(0, out.size - 1, min(out.size, 500)).astype(int)]
                fig.add_trace(go.Scatter(x=[c] * out.size, y=out, mode="markers",
                                         marker={"color": col[c], "size": 4, "opacity": 0.6},
                                         showlegend=False, hovertemplate="%{y:.4g}"))
        log = key in _LOG
        fig.update_layout(yaxis=_log_axis(s, key, scale) if log else {})
        fig.update_layout(title={"text": head, "x": 0.01, "font": {"size": 14}}, height=340,
                          template="plotly_white", font={"family": _FONT, "size": 12},
                          margin={"l": 70, "r": 20, "t": 50, "b": 40}, showlegend=False,
                          yaxis={"title": {"text": head}})
        divs.append(fig.to_html(full_html=False, include_plotlyjs=False,
                                div_id=f"box-{key}", config={"displaylogo": False}))
    return divs


def _plotly_scatter(s: SweepSummary) -> list[str]:
    import plotly.graph_objects as go

    col = colors(s.controllers)
    head, scale = label(s.metric)
    divs = []
    done = [r for r in s.rows if r["status"] == "done" and not r["metrics"].get("diverged")]
    stride = max(1, math.ceil(len(done) / _MAX_SCATTER))
    for k in numeric_axes(s):
        fig = go.Figure()
        for c in s.controllers:
            mine = [r for r in done if r["controller"] == c][::stride]
            fig.add_trace(go.Scatter(
                x=[r["settings"][k] for r in mine],
                y=[_num(r["metrics"].get(s.metric)) * scale for r in mine], name=c,
                mode="markers", marker={"color": col[c], "size": 5, "opacity": 0.7},
                text=[f"case {r['case_id']}" for r in mine],
                hovertemplate="%{text}: %{y:.4g} at %{x:.4g}"))
        fig.update_layout(title={"text": f"{head} against {k}", "x": 0.01,
                                 "font": {"size": 14}},
                          height=360, template="plotly_white",
                          font={"family": _FONT, "size": 12},
                          margin={"l": 70, "r": 20, "t": 50, "b": 50},
                          xaxis={"title": {"text": k + _axis_unit(k)}},
                          yaxis={"title": {"text": head}})
        if s.metric in _LOG:
            fig.update_layout(yaxis=_log_axis(s, s.metric, scale))
        divs.append(fig.to_html(full_html=False, include_plotlyjs=False,
                                div_id=f"scatter-{k}", config={"displaylogo": False}))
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
            f"{len(s.rows)} stored.")


def _png(path: Path) -> dict[str, str]:
    return {"name": path.name, "data": base64.b64encode(path.read_bytes()).decode("ascii")}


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
        cells = [fmt_number(_num(s.stats[c][key][q]), label(key)[1]) for key, q in stat_cols]
        rows.append({"name": c, "color": col[c], **k, "cells": cells})
    worst = []
    for w in s.worst:
        da = w.get("diverged_at")
        worst.append({"case_id": w["case_id"], "controller": w["controller"],
                      "value": fmt_number(_num(w["value"]), mscale), "seed": w["seed"],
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
        stat_heads=stat_heads, controller_rows=rows, boxes=_plotly_boxes(s),
        scatters=_plotly_scatter(s), metric_head=metric_head, worst=worst,
        axis_keys=s.axis_keys, failures=failures, figures=[_png(p) for p in figures],
        sweep_json=json.dumps(jsonable(s.meta.get("document")), indent=2),
        base_json=json.dumps(jsonable(s.meta.get("base_scenario")), indent=2),
        versions_json=json.dumps(jsonable(versions), indent=2))


def write_summary(folder: str | Path, *, out: str | Path | None = None,
                  metric: str | None = None, worst: int | None = None,
                  csv: bool = True) -> dict[str, Path]:
    """Write the summary of the sweep stored in `folder` (see the module doc).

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
    if s.rows:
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
