"""The ``deltarobot sweep``, ``sweep-summary`` and ``sweep-export`` commands.

The functions here are Typer commands that ``deltarobot.cli`` mounts; this module also
runs on its own (``python -m deltarobot.sweeps.cli sweep FILE ...``) with the same
error handling (bad input: one line, exit status 2).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from ..errors import ConfigError, DeltaError

__all__ = ["app", "main", "sweep", "sweep_export", "sweep_summary"]


def _folder(out: Path | None) -> Path:
    return out if out is not None else Path("deltarobot-out") / (
        f"sweep-{time.strftime('%Y%m%d-%H%M%S')}")


def _print_summary(s: Any) -> None:
    from rich.console import Console
    from rich.table import Table

    from .summary import label

    head, scale = label(s.metric)
    t = Table(title=f"sweep {s.meta.get('name', '')}: {s.stored} of {s.total} cases "
                    f"stored ({head}, over the cases that did not diverge)")
    for c in ("controller", "cases", "failed", "diverged", "median", "p95", "max"):
        t.add_column(c, justify="left" if c == "controller" else "right")
    for c in s.controllers:
        k, st = s.counts[c], s.stats[c][s.metric]

        def f(x: float) -> str:
            return f"{x * scale:.4g}" if math.isfinite(x) else "-"

        t.add_row(c, str(k["cases"]), str(k["failed"]), str(k["diverged"]), f(st["median"]),
                  f(st["p95"]), f(st["max"]))
    Console(width=max(120, Console().width)).print(t)


def sweep(
    file: Annotated[Path, typer.Argument(help="The sweep file (TOML).")],
    jobs: Annotated[int | None, typer.Option(
        "--jobs", "-j", help="Worker processes (default: the number of CPUs).")] = None,
    dask: Annotated[str | None, typer.Option(
        "--dask", help="Run on Dask: 'local' (a LocalCluster of --jobs workers) or a "
                       "scheduler address tcp://HOST:PORT.")] = None,
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="Output folder (default ./deltarobot-out/sweep-<timestamp>/); "
                            "results in OUT/results.sqlite.")] = None,
    resume: Annotated[bool, typer.Option(
        "--resume", help="Continue the sweep in --out: skip the cases already done "
                         "(failed ones run again).")] = False,
    cases: Annotated[int | None, typer.Option(
        "--cases", help="Monte-Carlo samples instead of the file's 'cases'.")] = None,
    batch: Annotated[int | None, typer.Option(
        "--batch", help="Cases per task (default: one Monte-Carlo sample's cases, at "
                        "least 4, at most 64); 1 stores each case as it finishes.")] = None,
    case: Annotated[int | None, typer.Option(
        "--case", help="Run this one case alone, here, and print its settings and metrics "
                       "(JSON); nothing is stored.")] = None,
    summary: Annotated[bool, typer.Option(
        "--summary/--no-summary", help="Write the summary (PNG, summary.html) at the "
                                       "end.")] = True,
    as_json: Annotated[bool, typer.Option(
        "--json", help="Print the run's outcome as JSON (no progress bar).")] = False,
    sets: Annotated[list[str] | None, typer.Option(
        "--set", help="KEY=VALUE: set a dotted key of the base scenario (value as TOML, "
                      "e.g. robot.payload=2.0); repeatable.")] = None,
) -> None:
    """Run a sweep: many scenarios, each case one controller, resumable, stored in SQLite."""
    from ..scenario import parse_assignments
    from ..util import jsonable
    from .runner import run_case, run_sweep
    from .spec import load_sweep

    spec = load_sweep(file, cases=cases,  # every check before anything runs
                      values=parse_assignments(sets or []))
    if case is not None:
        c, result = run_case(spec, case)
        typer.echo(json.dumps(jsonable({"case": c.to_dict(), **result}), indent=2))
        if result["status"] != "done":
            raise typer.Exit(1)
        return
    if resume and out is None:
        raise ConfigError("--resume needs --out DIR, the folder of the sweep to continue",
                          source="--resume")
    folder = _folder(out)
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("{task.fields[failed]} failed"), TimeElapsedColumn(),
                  TextColumn("ETA"), TimeRemainingColumn(), disable=as_json) as bar:
        task: list[Any] = []

        def progress(done: int, total: int, failed: int) -> None:
            if not task:
                task.append(bar.add_task(f"sweep {spec.name}", total=total, completed=done,
                                         failed=failed))
            bar.update(task[0], completed=done, failed=failed)

        try:
            run = run_sweep(spec, folder, jobs=jobs, dask=dask, resume=resume,
                            progress=progress, batch=batch)
        except KeyboardInterrupt:
            bar.stop()
            typer.echo(f"interrupted; every finished case is in {folder / 'results.sqlite'}: "
                       f"deltarobot sweep {file} --out {folder} --resume continues", err=True)
            raise typer.Exit(130) from None
    files: dict[str, Path] = {}
    if summary:
        from .summary import summarize
        from .summary_page import write_summary

        files = write_summary(folder)
    outcome = {"out_dir": str(folder), "db": str(run.db), "total": run.total, "ran": run.ran,
               "failed": run.failed, "skipped": run.skipped, "wall_time_s": run.wall_time,
               "workers": run.workers, "executor": run.executor,
               "files": sorted(p.name for p in files.values())}
    if as_json:
        typer.echo(json.dumps(outcome, indent=2))
        return
    if summary:
        _print_summary(summarize(folder))
    typer.echo(f"{run.ran} cases run ({run.failed} failed, {run.skipped} already done) in "
               f"{run.wall_time:.1f} s on {run.workers} workers ({run.executor}); wrote "
               f"{folder}/ (results.sqlite, table cases"
               + (", summary.html" if summary else "") + ")")
    if run.failed:
        typer.echo(f"{run.failed} cases failed (their errors are in the table, column error); "
                   "--resume runs them again", err=True)


def sweep_summary(
    folder: Annotated[Path, typer.Argument(help="The sweep's output folder.")],
    metric: Annotated[str | None, typer.Option(
        "--metric", help="Rank the worst cases by this metric (default: the sweep's).")] = None,
    worst: Annotated[int | None, typer.Option("--worst", help="Worst cases to list.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print summary.json.")] = False,
) -> None:
    """Summarize a sweep (also while it runs): box plots, worst cases, summary.html."""
    from .summary import summarize
    from .summary_page import write_summary

    files = write_summary(folder, metric=metric, worst=worst)
    if as_json:
        typer.echo(files["summary.json"].read_text())
        return
    _print_summary(summarize(folder, metric=metric, worst=worst))
    typer.echo(f"wrote {', '.join(str(p) for p in files.values())}")


def sweep_export(
    folder: Annotated[Path, typer.Argument(help="The sweep's output folder.")],
    output: Annotated[Path, typer.Option("--output", "-o",
                                         help="File to write: .csv or .parquet.")],
) -> None:
    """Export a sweep's cases table to CSV or Parquet (Parquet needs pyarrow: the dask extra)."""
    from .store import export_csv, export_parquet

    if output.suffix == ".csv":
        path = export_csv(folder, output)
    elif output.suffix == ".parquet":
        path = export_parquet(folder, output)
    else:
        raise ConfigError(f"= {str(output)!r}; valid: a file name ending in .csv or .parquet",
                          source="--output")
    typer.echo(f"wrote {path}")


app = typer.Typer(name="deltarobot-sweep", no_args_is_help=True, add_completion=False,
                  pretty_exceptions_enable=False, help="Sweeps of deltarobot scenarios.")
app.command("sweep")(sweep)
app.command("sweep-summary")(sweep_summary)
app.command("sweep-export")(sweep_export)


def main(argv: list[str] | None = None) -> int:
    """Run the sweep commands; bad input prints one line and returns 2."""
    try:
        app(args=argv, standalone_mode=False)
    except typer.Exit as exc:
        return exc.exit_code
    except DeltaError as exc:
        typer.echo(f"error: {exc}", err=True)
        return 2
    except Exception as exc:
        fmt = getattr(exc, "format_message", None)
        if fmt is not None and hasattr(exc, "exit_code"):  # click usage errors
            typer.echo(f"error: {fmt()}", err=True)
            return int(exc.exit_code)
        if isinstance(exc, ValueError | OSError):
            typer.echo(f"error: {exc}", err=True)
            return 2
        raise
    return 0


if __name__ == "__main__":
    sys.exit(main())
