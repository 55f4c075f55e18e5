"""The results store of a sweep: one SQLite file (WAL) that loses nothing.

``DIR/results.sqlite`` holds two tables:

``cases``, one row per case, written (and committed) by the parent process as each
case finishes:

=================  ==========================================================
``case_id``        INTEGER PRIMARY KEY, ``sample * n_grid + grid_index``
``sample``         Monte-Carlo sample; ``grid_index``: index into the grid
``status``         ``"done"`` (ran; its metrics may say it diverged) or ``"failed"``
``controller``     the controller the case ran
``seed``           the scenario seed of the run
``settings``       JSON: axis key -> value of this case
``"<axis key>"``   one column per axis key (e.g. ``"robot.payload"``), the same values
``metrics``        JSON of ``SimResult.metrics()`` (NaN as null)
``<metric key>``   one column per :data:`deltarobot.metrics.KEYS` entry (SI units;
                   ``diverged`` 0/1; NaN and None as NULL)
``error``          ``"Type: message"`` if it failed; ``traceback``: where
``wall_time``      s, the case's wall time in its worker, with its share of the set-up
                   its sample's cases share; ``worker``: host:pid
``attempts``       runs so far (a failed case is retried on resume)
``finished_at``    ISO 8601 UTC
``<other key>``    a metric a run reports beyond those keys (e.g. a per-cycle one)
                   gets a column when it first appears: ``REAL`` for a number,
                   ``TEXT`` (JSON) for a list or anything else
=================  ==========================================================

``sweep``, key/value text: the sweep document and its fingerprint, the base scenario,
the package versions, the case count, when it was created.

Writes use ``journal_mode = WAL`` and ``synchronous = FULL``: a committed row survives
the process being killed (and a power cut); readers (the summary, ``sqlite3``) can open
the file while a sweep is writing it. By default each :meth:`ResultStore.write` commits;
a sweep's store (``commit_rows``, ``commit_seconds``) commits its rows in batches (one
transaction, one disk sync a batch), so a kill loses at most the rows of the last
fraction of a second, which a resumed sweep runs again.
"""

from __future__ import annotations

import csv
import datetime as _dt
import json
import math
import sqlite3
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..metrics import KEYS
from ..util import MissingExtraError, jsonable

__all__ = ["DB_NAME", "MissingExtraError", "ResultStore", "export_csv", "export_parquet",
           "read_cases", "read_meta"]

DB_NAME = "results.sqlite"
_FIXED = ("case_id", "sample", "grid_index", "status", "controller", "seed", "settings")
_TAIL = ("metrics", "error", "traceback", "wall_time", "worker", "attempts", "finished_at")


def _q(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


def _sql_value(v: Any) -> Any:
    """A value for one column: numbers and text as they are, NaN/None as NULL, bools
    as 0/1, anything else (lists) as JSON text."""
    if v is None:
        return None
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, int | str):
        return v
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if hasattr(v, "item"):
        return _sql_value(v.item())
    return json.dumps(v)


def _connect(path: Path) -> sqlite3.Connection:
    con = sqlite3.connect(str(path), timeout=60.0, isolation_level=None)
    con.execute("PRAGMA journal_mode=WAL")
    con.execute("PRAGMA synchronous=FULL")
    return con


class ResultStore:
    """The store of one sweep (see the module doc); used by the parent process only.

    Parameters
    ----------
    path : Path
        The SQLite file (created with its tables if new).
    axis_keys : sequence of str
        The sweep's axis keys (one column each).
    meta : dict
        Written to the ``sweep`` table when the file is new.
    commit_rows : int
        Commit when this many rows are pending (default 1: every write commits).
    commit_seconds : float
        Also commit at the first write this long (s) after the last commit.
    """

    def __init__(self, path: str | Path, axis_keys: Sequence[str], meta: Mapping[str, Any],
                 *, commit_rows: int = 1, commit_seconds: float = 0.0):
        self.commit_rows = max(1, int(commit_rows))
        self.commit_seconds = float(commit_seconds)
        self._pending: list[list[Any]] = []
        self._last_commit = time.monotonic()
        self.path = Path(path)
        self.axis_keys = tuple(k for k in axis_keys if k != "control.controllers")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.con = _connect(self.path)
        cols = [("case_id", "INTEGER PRIMARY KEY"), ("sample", "INTEGER"),
                ("grid_index", "INTEGER"), ("status", "TEXT NOT NULL"), ("controller", "TEXT"),
                ("seed", "INTEGER"), ("settings", "TEXT")]
        cols += [(k, "") for k in self.axis_keys]
        cols += [("metrics", "TEXT")]
        cols += [(k, "INTEGER" if k == "diverged" else "REAL") for k in KEYS]
        cols += [("error", "TEXT"), ("traceback", "TEXT"), ("wall_time", "REAL"),
                 ("worker", "TEXT"), ("attempts", "INTEGER"), ("finished_at", "TEXT")]
        self.columns = tuple(c for c, _ in cols)
        body = ", ".join(f"{_q(c)} {t}".rstrip() for c, t in cols)
        with self.con:
            self.con.execute("BEGIN IMMEDIATE")
            self.con.execute(f"CREATE TABLE IF NOT EXISTS cases ({body})")
            self.con.execute("CREATE TABLE IF NOT EXISTS sweep (key TEXT PRIMARY KEY, "
                             "value TEXT)")
            for k, v in meta.items():
                self.con.execute("INSERT OR IGNORE INTO sweep VALUES (?, ?)",
                                 (k, v if isinstance(v, str) else json.dumps(jsonable(v))))
        have = [r[1] for r in self.con.execute("PRAGMA table_info(cases)")]
        if tuple(have[:len(self.columns)]) != self.columns:
            raise ConfigError(f"the table 'cases' has the columns {have}, not those of this "
                              f"sweep ({list(self.columns)}); it holds another sweep",
                              source=str(self.path))
        #: the columns of metrics beyond :data:`KEYS`, added as they appear
        self.extra = tuple(have[len(self.columns):])
        self._prepare_insert()

    def _prepare_insert(self) -> None:
        cols = (*self.columns, *self.extra)
        self._insert = (f"INSERT OR REPLACE INTO cases ({', '.join(map(_q, cols))}) "
                        f"VALUES ({', '.join('?' * len(cols))})")

    def _add_columns(self, metrics: Mapping[str, Any]) -> None:
        """A column for each metric of `metrics` not yet stored in one (REAL for a
        number, TEXT for anything else)."""
        known = set(self.columns) | set(self.extra)
        new = [k for k in metrics if k not in known]
        if not new:
            return
        self.flush()  # rows pending have the old width
        with self.con:
            for k in new:
                v = metrics[k]
                number = (isinstance(v, int | float) or hasattr(v, "item")) and not isinstance(
                    v, bool | str)
                kind = "REAL" if number or v is None else "TEXT"
                if isinstance(v, bool):
                    kind = "INTEGER"
                self.con.execute(f"ALTER TABLE cases ADD COLUMN {_q(k)} {kind}")
        self.extra = (*self.extra, *new)
        self._prepare_insert()

    def meta(self) -> dict[str, str]:
        return dict(self.con.execute("SELECT key, value FROM sweep").fetchall())

    def set_meta(self, key: str, value: Any) -> None:
        with self.con:
            self.con.execute("INSERT OR REPLACE INTO sweep VALUES (?, ?)",
                             (key, value if isinstance(value, str)
                              else json.dumps(jsonable(value))))

    def status(self) -> dict[int, tuple[str, int]]:
        """case_id -> (status, attempts) of every stored case."""
        self.flush()
        rows = self.con.execute("SELECT case_id, status, attempts FROM cases")
        return {int(i): (s, int(a or 0)) for i, s, a in rows}

    def write(self, case: Mapping[str, Any], result: Mapping[str, Any],
              attempts: int = 1) -> None:
        """Write (or replace) one case's row; commit it (with the rows pending) when
        ``commit_rows`` are pending or ``commit_seconds`` have passed since the last
        commit, else at :meth:`flush` or :meth:`close`.

        Parameters
        ----------
        case : dict
            :meth:`Case.to_dict` of the case.
        result : dict
            ``status``, ``metrics`` (dict or None), ``error``, ``traceback``,
            ``wall_time``, ``worker``.
        """
        values = case["values"]
        metrics = result.get("metrics") or {}
        row: dict[str, Any] = {
            "case_id": int(case["case_id"]), "sample": int(case["sample"]),
            "grid_index": int(case["grid_index"]), "status": result["status"],
            "controller": values.get("control.controllers"), "seed": int(case["seed"]),
            "settings": json.dumps(jsonable(values)),
            "metrics": json.dumps(jsonable(metrics)) if metrics else None,
            "error": result.get("error"), "traceback": result.get("traceback"),
            "wall_time": result.get("wall_time"), "worker": result.get("worker"),
            "attempts": int(attempts),
            "finished_at": _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds"),
        }
        for k in self.axis_keys:
            row[k] = _sql_value(values.get(k))
        self._add_columns(metrics)
        for k in (*KEYS, *self.extra):
            row[k] = _sql_value(metrics.get(k))
        self._pending.append([row.get(c) for c in (*self.columns, *self.extra)])
        if len(self._pending) >= self.commit_rows:
            self.flush()
        else:
            self.flush_due()

    def flush(self) -> None:
        """Commit the rows pending (one transaction)."""
        if self._pending:
            with self.con:
                self.con.executemany(self._insert, self._pending)
            self._pending.clear()
        self._last_commit = time.monotonic()

    def flush_due(self) -> None:
        """Commit the rows pending if ``commit_seconds`` have passed since the last
        commit (called by a sweep while it waits for results)."""
        if self._pending and time.monotonic() - self._last_commit >= self.commit_seconds:
            self.flush()

    def count(self) -> dict[str, int]:
        self.flush()
        return dict(self.con.execute("SELECT status, COUNT(*) FROM cases GROUP BY status"))

    def close(self) -> None:
        """Commit the rows pending and close the file."""
        try:
            self.flush()
        finally:
            self.con.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _db(path: str | Path) -> Path:
    p = Path(path)
    if p.is_dir():
        p = p / DB_NAME
    if not p.is_file():
        raise ConfigError(f"no sweep results here (no {DB_NAME}); run `deltarobot sweep "
                          "FILE --out DIR` first", source=str(path))
    return p


def _read_only(path: Path) -> sqlite3.Connection:
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=60.0)
    return con


def read_meta(db: str | Path) -> dict[str, Any]:
    """The ``sweep`` table of a store (a results file or its folder), JSON decoded."""
    con = _read_only(_db(db))
    try:
        out: dict[str, Any] = {}
        for k, v in con.execute("SELECT key, value FROM sweep"):
            try:
                out[k] = json.loads(v)
            except (TypeError, ValueError):
                out[k] = v
        return out
    finally:
        con.close()


def read_cases(db: str | Path, *, status: str | None = None) -> list[dict[str, Any]]:
    """Every row of ``cases`` (a results file or its folder), as dicts, in id order,
    with ``settings`` and ``metrics`` decoded (metrics: None as NaN)."""
    con = _read_only(_db(db))
    con.row_factory = sqlite3.Row
    try:
        q = "SELECT * FROM cases"
        args: tuple[Any, ...] = ()
        if status is not None:
            q += " WHERE status = ?"
            args = (status,)
        rows = [dict(r) for r in con.execute(q + " ORDER BY case_id", args)]
    finally:
        con.close()
    for r in rows:
        r["settings"] = json.loads(r["settings"]) if r["settings"] else {}
        m = json.loads(r["metrics"]) if r["metrics"] else {}
        r["metrics"] = {k: (math.nan if v is None and k not in ("diverged_at",) else v)
                        for k, v in m.items()}
    return rows


def read_columns(db: str | Path, names: Sequence[str] | None = None, *,
                 numbers: Iterable[str] = ()) -> dict[str, np.ndarray]:
    """Columns of ``cases`` (a results file or its folder), in id order, read with one
    query and nothing decoded: what the summary of many cases reads instead of
    :func:`read_cases`.

    Parameters
    ----------
    names : sequence of str, optional
        The columns to read (default: every one); names the table does not have are
        left out of the result.
    numbers : iterable of str
        Columns to return as float64 arrays, NULL and anything not a number (text) as
        NaN; the others are object arrays of the stored values (NULL as None).

    Returns
    -------
    dict of str to ndarray
        Column name -> its values, shape ``(n_rows,)``, in the table's column order.
    """
    con = _read_only(_db(db))
    try:
        have = [r[1] for r in con.execute("PRAGMA table_info(cases)")]
        want = have if names is None else [c for c in have if c in set(names)]
        real = set(numbers)
        sel = [f"CASE WHEN typeof({_q(c)}) IN ('integer', 'real') THEN {_q(c)} END"
               if c in real else _q(c) for c in want]
        rows = (con.execute(f"SELECT {', '.join(sel)} FROM cases ORDER BY case_id").fetchall()
                if want else [])
    finally:
        con.close()
    columns = list(zip(*rows, strict=True)) if rows else [()] * len(want)
    out: dict[str, np.ndarray] = {}
    for c, vals in zip(want, columns, strict=True):
        if c in real:
            out[c] = np.array(vals, dtype=np.float64)  # None -> NaN
        else:
            a = np.empty(len(vals), dtype=object)
            a[:] = vals
            out[c] = a
    return out


def _columns_and_rows(db: str | Path) -> tuple[list[str], Iterable[Sequence[Any]]]:
    con = _read_only(_db(db))
    cur = con.execute("SELECT * FROM cases ORDER BY case_id")
    cols = [d[0] for d in cur.description]
    rows = cur.fetchall()
    con.close()
    return cols, rows


def export_csv(db: str | Path, path: str | Path) -> Path:
    """Write the ``cases`` table to CSV (header = the column names; NULL as empty).

    Parameters
    ----------
    db : str or Path
        The results file or its folder.
    path : str or Path
        The CSV file to write.
    """
    cols, rows = _columns_and_rows(db)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        w.writerows(rows)  # None as an empty field
    return out


def export_parquet(db: str | Path, path: str | Path) -> Path:
    """Write the ``cases`` table to Parquet (needs pyarrow: the ``[dask]`` extra).

    Raises
    ------
    MissingExtraError
        If pyarrow is not installed.
    """
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise MissingExtraError("export_parquet needs pyarrow: pip install 'deltarobot[dask]' "
                                "(or pip install pyarrow); export_csv needs nothing") from None
    cols, rows = _columns_and_rows(db)
    data: dict[str, list[Any]] = {c: [] for c in cols}
    for r in rows:
        for c, v in zip(cols, r, strict=True):
            data[c].append(v)
    arrays = {}
    for c, vals in data.items():
        kinds = {type(v) for v in vals if v is not None}
        if kinds <= {int}:
            arrays[c] = pa.array(vals, type=pa.int64())
        elif kinds <= {int, float}:
            arrays[c] = pa.array([None if v is None else float(v) for v in vals],
                                 type=pa.float64())
        else:
            arrays[c] = pa.array([None if v is None else str(v) for v in vals],
                                 type=pa.string())
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table(arrays), out)
    return out
