"""The report's learning curve: the largest Cartesian error of each cycle of a run on
a periodic reference (:mod:`deltarobot.cycle_metrics`), one line per controller."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..cycle_metrics import compute as cycle_metrics
from ..simresult import SimResult

__all__ = ["learning_curves", "plot_learning_curve"]


def learning_curves(results: Mapping[str, SimResult]) -> dict[str, list[float]]:
    """Controller name -> cart_err_max per cycle (m), for the runs with a period."""
    out = {}
    for name, r in results.items():
        per = cycle_metrics(r)["cycle_cart_err_max"]
        if per is not None:
            out[name] = per
    return out


def plot_learning_curve(results: Mapping[str, SimResult], col: Mapping[str, str],
                        layout: dict[str, Any]) -> Any:
    """The plotly figure (cart_err_max per cycle, mm, log scale), or None when no run
    has more than one cycle.

    Parameters
    ----------
    results : mapping
        Controller name -> SimResult.
    col : mapping
        Controller name -> line colour.
    layout : dict
        The report's base layout (title, size, fonts), completed here.
    """
    import plotly.graph_objects as go

    curves = learning_curves(results)
    if not any(len(v) > 1 for v in curves.values()):
        return None
    fig = go.Figure()
    for name, per in curves.items():
        fig.add_trace(go.Scatter(x=list(range(1, len(per) + 1)), y=[v * 1e3 for v in per],
                                 name=name, mode="lines+markers",
                                 line={"color": col[name], "width": 1.6},
                                 hovertemplate="%{y:.4g} mm"))
    layout["xaxis"] = {"title": {"text": "cycle"}, "dtick": 1}
    layout["yaxis"] = {"title": {"text": "cart_err_max (mm)"}, "type": "log",
                       "exponentformat": "power"}
    layout["hovermode"] = "x unified"
    fig.update_layout(**layout)
    return fig
