"""The summary of a sweep: per-controller distributions, the worst cases, summary.html.

:func:`summarize` reads a results store into a :class:`SweepSummary`: per controller,
how many cases ran, failed, diverged or never settled, and the distribution (min,
median, 95th percentile, max) of each key metric over the cases that did not diverge
(a diverged run's numbers only cover the run until it stopped, so they are counted,
not mixed in). The worst cases are ranked by the sweep's ``[summary] metric``
(default ``cart_err_max``, the precision goal), diverged ones first.

:func:`~.summary_page.write_summary` writes, next to ``results.sqlite``:

- ``distributions.png``: box plots per controller of the key metrics (units on the axes);
- ``sensitivity.png``: the ranking metric against each numeric axis, per controller;
- ``summary.json``: the statistics and the worst cases;
- ``summary.html``: one self-contained page (plotly inlined, the PNGs embedded; opens
  offline) with the tables, interactive box plots and scatter plots, the failures and
  the sweep's settings (:mod:`.summary_page`).

The cases are read as columns with one query (:func:`~.store.read_columns`); every
statistic is a numpy reduction over a column, every figure draws one artist per
controller and metric, whatever the number of cases.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..util import jsonable
from .store import read_cases, read_meta

__all__ = ["BOX_METRICS", "LAST_CYCLE", "SweepSummary", "axis_values", "box_metrics",
           "numeric_axes", "plot_distributions", "plot_sensitivity", "summarize"]

#: The metrics shown as distributions (keys of ``SimResult.metrics()``).
BOX_METRICS = ("cart_err_max", "cart_err_rms", "path_dev_max", "joint_err_max",
               "settle_time", "torque_peak", "saturation_frac", "energy")
#: Metrics drawn on a log axis (positive and spanning decades across controllers).
_LOG = {"cart_err_max", "cart_err_rms", "path_dev_max", "joint_err_max", "joint_err_rms",
        "cart_err_max_last"}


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


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


#: The columns of ``cases`` the summary reads as they are (ids and seeds exact: a seed
#: has up to 64 bits) besides the metrics (read as float64) and the axes
_OBJECT_COLUMNS = ("case_id", "sample", "seed", "attempts", "status", "controller", "error",
                   "settings")


class _Columns:
    """The stored cases as columns (see :func:`~deltarobot.sweeps.store.read_columns`),
    with the masks every statistic uses."""

    def __init__(self, db: Path, axis_keys: Sequence[str], metrics: Sequence[str]) -> None:
        from .store import read_columns

        numbers = ("diverged", "diverged_at", *metrics)
        self.data = read_columns(db, (*_OBJECT_COLUMNS, *axis_keys, *numbers), numbers=numbers)
        self.n = len(self.data["case_id"])
        self.controller = self.data["controller"]
        self.done = self.data["status"] == "done"
        dv = self.data["diverged"]
        self.diverged = self.done & np.isfinite(dv) & (dv != 0)
        self.ok = self.done & ~self.diverged  # ran and did not diverge

    def number(self, key: str) -> np.ndarray:
        """A numeric column (NaN where NULL, or where the table has no such column)."""
        v = self.data.get(key)
        return v if v is not None else np.full(self.n, np.nan)

    def settings(self, i: int) -> dict[str, Any]:
        """Row `i`'s settings (axis key -> value), control.controllers left out."""
        text = self.data["settings"][i]
        return {k: v for k, v in (json.loads(text) if text else {}).items()
                if k != "control.controllers"}


@dataclass
class SweepSummary:
    """Statistics of a sweep's stored cases (see the module doc).

    Attributes
    ----------
    meta : dict
        The store's ``sweep`` table (document, base scenario, versions, ...).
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
    stored : int
        Cases stored.
    db : Path or None
        The results file read.
    """

    meta: dict[str, Any]
    controllers: list[str]
    counts: dict[str, dict[str, int]]
    stats: dict[str, dict[str, dict[str, float]]]
    metric: str
    worst: list[dict[str, Any]]
    failures: list[dict[str, Any]]
    axis_keys: list[str] = field(default_factory=list)
    total: int = 0
    stored: int = 0
    db: Path | None = None
    _columns: _Columns | None = field(default=None, repr=False)
    _metric_keys: frozenset[str] = field(default=frozenset(), repr=False)

    @property
    def rows(self) -> list[dict[str, Any]]:
        """Every stored case as a dict (:func:`~deltarobot.sweeps.store.read_cases`:
        read and decoded on first use; the statistics never need it)."""
        cache = self.__dict__.setdefault("_rows", [])
        if not cache and self.db is not None and self.stored:
            cache.extend(read_cases(self.db))
        return cache

    def values(self, controller: str, key: str) -> np.ndarray:
        """The metric `key` (SI) of the done, not diverged cases of `controller`
        (finite values, in id order)."""
        t = self._columns
        if t is None or not t.n:
            return np.zeros(0)
        a = t.number(key)[t.ok & (t.controller == controller)]
        return a[np.isfinite(a)]

    def has(self, key: str) -> bool:
        """Whether any stored case reports metric `key`."""
        return key in self._metric_keys

    def to_dict(self) -> dict[str, Any]:
        return jsonable({"name": self.meta.get("name"), "total": self.total,
                          "stored": self.stored, "metric": self.metric,
                          "counts": self.counts, "stats": self.stats, "worst": self.worst,
                          "failures": self.failures})


def _stats(v: np.ndarray) -> dict[str, float]:
    if not v.size:
        return {"n": 0, "min": math.nan, "median": math.nan, "p95": math.nan, "max": math.nan}
    return {"n": int(v.size), "min": float(v.min()), "median": float(np.median(v)),
            "p95": float(np.percentile(v, 95)), "max": float(v.max())}


def _worst_order(t: _Columns, metric: str) -> list[int]:
    """Row indices of the done cases, worst first: the diverged ones by when they
    diverged (earliest first), then by `metric`, largest first, NaN (never settled)
    first among those; ties in id order."""
    v = t.number(metric)
    key = np.where(t.diverged, t.number("diverged_at"),
                   np.where(np.isfinite(v), -v, -math.inf))
    rank = list(zip((~t.diverged).astype(int).tolist(), key.tolist(), strict=True))
    return sorted(np.flatnonzero(t.done).tolist(), key=rank.__getitem__)


def summarize(db: str | Path, *, metric: str | None = None,
              worst: int | None = None) -> SweepSummary:
    """Read a sweep's store (its folder or results.sqlite) into a :class:`SweepSummary`.

    The cases are read as columns with one query (no per-row decoding): the statistics
    are numpy reductions over them.

    Parameters
    ----------
    metric : str, optional
        Rank the worst cases by this metric (default: the sweep's ``[summary] metric``).
    worst : int, optional
        How many worst cases to list (default: the sweep's ``[summary] worst``).
    """
    from ..errors import ConfigError
    from ..metrics import KEYS
    from .store import _db

    path = _db(db)
    meta = read_meta(path)
    doc = meta.get("document") or {}
    summ = doc.get("summary") or {}
    metric = metric or summ.get("metric", "cart_err_max")
    n_worst = worst if worst is not None else int(summ.get("worst", 10))
    numeric = [k for k in KEYS if k not in ("diverged", "diverged_at")]
    axes = [a["key"] for a in doc.get("axis", []) if a["key"] != "control.controllers"]
    t = _Columns(path, axes, [*numeric, LAST_CYCLE])
    reported = set(numeric) if t.done.any() else set()
    if LAST_CYCLE in t.data:  # a column of its own once a case reported it
        numeric.append(LAST_CYCLE)
        reported.add(LAST_CYCLE)
    if metric not in numeric:
        raise ConfigError(f"metric = {metric!r}; valid: {', '.join(numeric)}", source=str(db),
                          key="summary.metric")
    if isinstance(n_worst, bool) or not isinstance(n_worst, int) or n_worst < 1:
        raise ConfigError(f"worst = {n_worst!r}; valid: a whole number >= 1", source=str(db),
                          key="summary.worst")
    order = [a for a in doc.get("axis", []) if a["key"] == "control.controllers"]
    declared = list(order[0].get("values") or []) if order else []
    seen = list(dict.fromkeys(t.controller.tolist()))
    controllers = [c for c in declared if c in seen] + [c for c in seen if c not in declared]
    summary = SweepSummary(meta=meta, controllers=controllers, counts={}, stats={},
                           metric=metric, worst=[], failures=[], axis_keys=axes,
                           total=int(meta.get("n_cases") or t.n), stored=t.n, db=path,
                           _columns=t, _metric_keys=frozenset(reported))
    settle = t.number("settle_time")
    for c in controllers:
        mine = t.controller == c
        summary.counts[c] = {
            "cases": int(mine.sum()), "done": int((mine & t.done).sum()),
            "failed": int((mine & ~t.done).sum()), "diverged": int((mine & t.diverged).sum()),
            "unsettled": int((mine & t.ok & ~np.isfinite(settle)).sum())}
        summary.stats[c] = {key: _stats(summary.values(c, key))
                            for key in dict.fromkeys([*box_metrics(summary), metric])}
    value, at, d = t.number(metric), t.number("diverged_at"), t.data
    for i in _worst_order(t, metric)[:n_worst]:
        summary.worst.append({"case_id": d["case_id"][i], "controller": t.controller[i],
                              "sample": d["sample"][i], "seed": d["seed"][i],
                              "diverged_at": None if math.isnan(at[i]) else float(at[i]),
                              "value": float(value[i]), "settings": t.settings(i)})
    for i in np.flatnonzero(~t.done).tolist():
        summary.failures.append({"case_id": d["case_id"][i], "controller": t.controller[i],
                                 "error": d["error"][i], "attempts": d["attempts"][i],
                                 "settings": t.settings(i)})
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
    fig.suptitle(f"Sweep {s.meta.get('name', '')}: {s.stored} of {s.total} cases stored, "
                 "distribution over the cases that did not diverge (box: quartiles, "
                 "whiskers: 1.5 IQR)", fontsize=10)
    return fig


def numeric_axes(s: SweepSummary) -> list[str]:
    """The axis keys whose values are numbers in every stored case."""
    t = s._columns
    if t is None or not t.n:
        return []
    declared = {a["key"]: a.get("values") or []
                for a in (s.meta.get("document") or {}).get("axis", [])}
    # a stored number of an axis that declares booleans was a boolean (SQLite has none)
    return [k for k in s.axis_keys if k in t.data
            and not any(isinstance(v, bool) for v in declared.get(k, ()))
            and all(map(_is_number, t.data[k].tolist()))]


def axis_values(s: SweepSummary, key: str) -> np.ndarray:
    """The values of numeric axis `key` (:func:`numeric_axes`) of every stored case."""
    assert s._columns is not None
    return np.asarray(s._columns.data[key].tolist(), dtype=np.float64)


def plot_sensitivity(s: SweepSummary, metric: str | None = None) -> Any:
    """The metric against each numeric axis, one colour per controller (diverged runs
    as crosses at the top of the axis); one marker artist per controller and axis.
    Returns a matplotlib Figure."""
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
    t = s._columns
    y_all = t.number(metric) * scale if t is not None else np.zeros(0)
    ys = y_all[t.ok] if t is not None else y_all
    ys = ys[np.isfinite(ys)]
    top = float(ys.max()) * 1.5 if ys.size else 1.0
    for ax, k in zip(axes, keys, strict=False):
        assert t is not None
        x_all = axis_values(s, k)
        for c in s.controllers:
            mine = t.controller == c
            ok = mine & t.ok
            # markers of a line (drawn as one stamped path), the size of scatter's s=10
            ax.plot(x_all[ok], y_all[ok], linestyle="none", marker="o",
                    markersize=math.sqrt(10), markeredgewidth=0, color=col[c], alpha=0.7,
                    label=c)
            bad = x_all[mine & t.diverged]
            if bad.size:
                ax.plot(bad, np.full(bad.size, top), linestyle="none", marker="x",
                        markersize=5, color=col[c])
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
