"""Sweeps: many scenarios, locally or on a Dask cluster, without losing a result.

>>> from deltarobot.sweeps import load_sweep, run_sweep, write_summary
>>> spec = load_sweep("examples/sweep_robustness.toml", cases=20)   # doctest: +SKIP
>>> run = run_sweep(spec, "out/robustness", jobs=2)                  # doctest: +SKIP
>>> write_summary("out/robustness")                                  # doctest: +SKIP

Modules: :mod:`.spec` (sweep files, axes, cases and their seeds), :mod:`.store` (the
SQLite results store, CSV/Parquet export), :mod:`.runner` (processes or Dask, resume),
:mod:`.summary` (per-controller distributions, worst cases, the figures),
:mod:`.summary_page` (summary.html), :mod:`.cli` (the ``deltarobot sweep`` and
``sweep-summary`` commands).
"""

from __future__ import annotations

from .runner import THREAD_ENV, SweepRun, execute_case, run_case, run_sweep
from .spec import Axis, Case, SweepSpec, load_sweep
from .store import (
    DB_NAME,
    MissingExtraError,
    ResultStore,
    export_csv,
    export_parquet,
    read_cases,
    read_columns,
    read_meta,
)
from .summary import SweepSummary, summarize
from .summary_page import write_summary

__all__ = ["DB_NAME", "THREAD_ENV", "Axis", "Case", "MissingExtraError", "ResultStore",
           "SweepRun", "SweepSpec", "SweepSummary", "execute_case", "export_csv",
           "export_parquet", "load_sweep", "read_cases", "read_columns", "read_meta", "run_case",
           "run_sweep", "summarize", "write_summary"]
