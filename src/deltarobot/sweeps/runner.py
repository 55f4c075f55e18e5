"""Running a sweep: local processes by default, a Dask cluster when asked.

One code path serves both: a ``concurrent.futures.Executor`` (a
``ProcessPoolExecutor`` of "spawn" processes, or ``distributed.Client.get_executor()``)
receives the cases a few at a time (tasks of ``batch`` cases, by default one
Monte-Carlo sample's; at most two tasks per worker in flight, so a sweep of millions of
cases does not queue them all), and the parent writes each result to the store as it
comes back, committing the rows in batches (every ``COMMIT_SECONDS`` at most). Workers
never touch the store, and nothing keeps a run's time histories: a worker returns a
case's metrics only.

Every worker runs with one BLAS/OpenMP/numba thread (``OMP_NUM_THREADS``,
``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS``, ``NUMBA_NUM_THREADS`` = 1, set in the
environment the workers start with, before they import numpy): the cases are the
parallelism, and threads inside them would only compete for the cores.

A case that raises is a ``"failed"`` row with its error; the sweep goes on. A worker
process that dies (a crash, the OOM killer) breaks a local pool: its cases in flight
run again one at a time on a fresh pool; the one that kills its worker alone is
recorded as failed.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import itertools
import logging
import os
import socket
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .spec import Case, SweepSpec, load_sweep
from .store import DB_NAME, MissingExtraError, ResultStore

__all__ = ["THREAD_ENV", "SweepRun", "auto_batch", "execute_case", "run_case", "run_sweep"]

#: The environment every worker starts with: one thread per library.
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "NUMBA_NUM_THREADS": "1"}

#: progress(done, total, failed): cases stored so far (including those a resumed run
#: found done), of how many, and how many of them failed
ProgressFn = Callable[[int, int, int], None]
CONNECT_TIMEOUT = 30.0  #: s to reach a Dask scheduler
#: The parent commits the stored rows in batches: at most this many rows, or this many
#: seconds, pending (one disk sync a batch instead of one a row)
COMMIT_ROWS, COMMIT_SECONDS = 1000, 0.5
_log = logging.getLogger(__name__)


@dataclass
class SweepRun:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    out_dir, db : Path
        The output folder and its ``results.sqlite``.
    total : int
        Cases in the sweep.
    ran, failed : int
        Cases run by this call, and how many of them failed.
    skipped : int
        Cases already done (``resume=True``), not run again.
    wall_time : float
        s, this call from start to end, worker start-up included.
    workers : int
        Worker processes (or Dask worker threads).
    executor : str
        ``"processes"`` or ``"dask"`` (with its address).
    """

    out_dir: Path
    db: Path
    total: int
    ran: int
    failed: int
    skipped: int
    wall_time: float
    workers: int
    executor: str


# -- the work of one case (runs in a worker) -------------------------------------------
def _init_worker() -> None:
    """Pin the worker's libraries to one thread (for a process started without
    :data:`THREAD_ENV`, e.g. a remote Dask worker: numba's pool; BLAS keeps the count it
    started with, which Dask's nanny sets to 1 by default)."""
    os.environ.update(THREAD_ENV)
    try:
        import numba

        numba.set_num_threads(1)
    except Exception:  # noqa: BLE001 - no threading layer: nothing to pin
        pass


def execute_case(spec: SweepSpec, case: Case) -> dict[str, Any]:
    """Run one case (in this process) and return its result; never raises for a
    failing case.

    The case runs as :func:`deltarobot.compare.compare` runs one controller: the
    scenario is validated, then :meth:`~deltarobot.scenario.Scenario.run` checks it
    (reachability, feasibility, the controller's options) and simulates it.

    Returns
    -------
    dict
        ``status`` (``"done"`` or ``"failed"``), ``metrics`` (dict or None),
        ``error`` (``"Type: message"`` or None), ``traceback``, ``wall_time`` (s),
        ``worker`` (host:pid).
    """
    t0 = time.perf_counter()
    out: dict[str, Any] = {"case_id": case.case_id, "status": "failed", "metrics": None,
                           "error": None, "traceback": None,
                           "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        res = spec.scenario(case).run(case.controller)
        out["metrics"] = res.metrics()
        out["status"] = "done"
    except Exception as exc:  # noqa: BLE001 - a failing case is a result, recorded
        out["error"] = f"{type(exc).__name__}: {exc}"
        out["traceback"] = traceback.format_exc(limit=-8)
    out["wall_time"] = time.perf_counter() - t0
    return out


WorkFn = Callable[[SweepSpec, Case], dict[str, Any]]


def sample_setup(spec: SweepSpec, cases: list[Case]) -> dict[int, float]:
    """Prepare, once, what the cases of each Monte-Carlo sample in `cases` share (the
    validated scenario, robots, reference and feasibility check, kept in the process's
    memos) and return each sample's time (s) divided among its cases.

    A sample whose preparation fails is left to its cases (each records the error)."""
    groups: dict[int, list[Case]] = {}
    for c in cases:
        groups.setdefault(c.sample, []).append(c)
    share: dict[int, float] = {}
    for sample, group in groups.items():
        t0 = time.perf_counter()
        try:
            spec.scenario(group[0]).prepared  # noqa: B018 - builds and memoizes the run
        except Exception:  # noqa: BLE001 - the sample's cases record it
            pass
        share[sample] = (time.perf_counter() - t0) / len(group)
    return share


def _work_batch(spec: SweepSpec, cases: list[Case], work: WorkFn | None) -> list[dict[str, Any]]:
    """What a worker runs: the cases of one task, in order. With the default work, each
    case's ``wall_time`` includes its share of its sample's set-up
    (:func:`sample_setup`), which all of the sample's cases use."""
    if work is not None:
        return [work(spec, c) for c in cases]
    share = sample_setup(spec, cases)
    out = []
    for c in cases:
        r = execute_case(spec, c)
        r["wall_time"] += share[c.sample]
        out.append(r)
    return out


def run_case(spec: SweepSpec | str | Path, case_id: int, *,
             cases: int | None = None) -> tuple[Case, dict[str, Any]]:
    """Rebuild case `case_id` of a sweep from its file alone and run it here.

    Returns
    -------
    (Case, dict)
        The case (its values and seed) and its result (see :func:`execute_case`).
    """
    s = spec if isinstance(spec, SweepSpec) else load_sweep(spec, cases=cases)
    case = s.case(case_id)
    return case, execute_case(s, case)


# -- executors -------------------------------------------------------------------------
@contextlib.contextmanager
def _pinned_env() -> Iterator[None]:
    """THREAD_ENV in this process's environment while workers are started from it."""
    saved = {k: os.environ.get(k) for k in THREAD_ENV}
    os.environ.update(THREAD_ENV)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class _Pool:
    """A restartable local process pool, or a Dask client's executor."""

    def __init__(self, jobs: int, dask: str | None) -> None:
        self.jobs = jobs
        self.dask = dask
        self.client: Any = None
        self.cluster: Any = None
        self.executor: cf.Executor
        if dask is None:
            self.executor = self._local()
            self.workers = jobs
            self.kind = "processes"
            return
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise MissingExtraError("--dask needs dask.distributed: pip install "
                                    "'deltarobot[dask]'") from None
        if dask == "local":
            self.cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                                        host="127.0.0.1", dashboard_address=None,
                                        env=dict(THREAD_ENV), silence_logs=logging.WARNING)
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(dask, timeout=CONNECT_TIMEOUT)
            except (OSError, TimeoutError) as exc:
                raise ConfigError(f"cannot connect to the Dask scheduler at {dask!r}: {exc}; "
                                  "valid: 'local' or a running scheduler's address "
                                  "(tcp://HOST:8786)", source="--dask") from None
            self.client.run(_init_worker)
        n = sum(self.client.nthreads().values())
        if n < 1:
            raise ConfigError(f"the Dask cluster at {dask!r} has no workers", source="--dask")
        self.workers = n
        self.kind = f"dask ({self.client.scheduler.address})"
        self.executor = self.client.get_executor(pure=False)

    def _local(self) -> cf.Executor:
        import multiprocessing as mp

        # "spawn": fresh workers that import numpy and numba under THREAD_ENV (run_sweep
        # holds it in the environment while the pool lives)
        return cf.ProcessPoolExecutor(max_workers=self.jobs, mp_context=mp.get_context("spawn"),
                                      initializer=_init_worker)

    def restart(self) -> None:
        """A fresh local pool after a worker died."""
        self.executor.shutdown(wait=False, cancel_futures=True)
        self.executor = self._local()

    def close(self) -> None:
        if self.client is None:
            self.executor.shutdown(wait=True, cancel_futures=True)
            return
        with contextlib.suppress(Exception):
            self.executor.shutdown(wait=False)
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


# -- the sweep -------------------------------------------------------------------------
def _meta(spec: SweepSpec) -> dict[str, Any]:
    from ..compare import versions

    return {"format": "deltarobot-sweep-1", "name": spec.name, "source": spec.source,
            "fingerprint": spec.fingerprint(), "document": spec.document,
            "base_scenario": spec.base.to_dict(), "axis_keys": list(spec.axis_keys),
            "n_cases": spec.n_cases, "n_grid": spec.n_grid, "versions": versions(),
            "created_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def auto_batch(spec: SweepSpec) -> int:
    """The default cases per task: one Monte-Carlo sample's (``n_grid``), at least 4
    and at most 64."""
    return max(4, min(64, spec.n_grid))


def _open_store(spec: SweepSpec, db: Path, resume: bool) -> ResultStore:
    fresh = not db.exists()
    store = ResultStore(db, spec.axis_keys, _meta(spec), commit_rows=COMMIT_ROWS,
                        commit_seconds=COMMIT_SECONDS)
    try:
        meta = store.meta()
        if not fresh and not resume and store.status():
            raise ConfigError(f"already holds a sweep ({sum(store.count().values())} cases "
                              "stored); pass --resume to continue it, or choose another --out",
                              source=str(db))
        if meta.get("fingerprint") != spec.fingerprint():
            raise ConfigError(
                f"holds another sweep (fingerprint {meta.get('fingerprint')}, from "
                f"{meta.get('source')!r}); this one ({spec.source!r}) has fingerprint "
                f"{spec.fingerprint()}: a resumed sweep must have the same base, axes, seed "
                "and pairing (only cases may change); choose another --out",
                source=str(db))
    except BaseException:
        store.close()
        raise
    store.set_meta("n_cases", spec.n_cases)
    return store


def run_sweep(spec: SweepSpec | str | Path, out_dir: str | Path, *, jobs: int | None = None,
              dask: str | None = None, resume: bool = False,
              progress: ProgressFn | None = None, cases: int | None = None,
              batch: int | None = None, work: WorkFn | None = None) -> SweepRun:
    """Run every case of a sweep and store each result as it finishes.

    Parameters
    ----------
    spec : SweepSpec, str or Path
        The sweep, or its file.
    out_dir : str or Path
        Output folder; the results go to ``out_dir/results.sqlite``.
    jobs : int, optional
        Local worker processes (default ``os.cpu_count()``), or with ``dask="local"``
        the LocalCluster's workers (one thread each).
    dask : str, optional
        ``"local"`` (start a LocalCluster) or a scheduler address (``tcp://host:8786``).
        Default: local processes (``concurrent.futures``).
    resume : bool
        Continue the sweep stored in `out_dir`: cases already ``done`` are skipped;
        ``failed`` ones are run again (their ``attempts`` grows). Without it, a folder
        that already holds results is an error (nothing is overwritten).
    progress : callable(done, total, failed), optional
        Called once at the start and after each stored case.
    cases : int, optional
        Monte-Carlo count instead of the sweep's.
    batch : int, optional
        Cases per task. Default :func:`auto_batch`: the cases of one Monte-Carlo sample
        (at least 4, at most 64), which keeps a sample's cases (one robot, one
        reference) in one process, where they share what they build (see
        :mod:`deltarobot.memo`), and amortizes the per-task cost (a fraction of a
        millisecond locally, milliseconds on Dask) over cases that take milliseconds.
        A task's cases are stored when the task returns, so a kill loses the cases of
        the tasks in flight (and the rows not yet committed: at most
        ``COMMIT_SECONDS``); 1 stores each case as soon as it finishes.
    work : callable(spec, case) -> dict, optional
        What a worker runs for a case (default :func:`execute_case`); must be
        importable by the workers.

    Returns
    -------
    SweepRun

    Notes
    -----
    Local workers are "spawn" processes: a script that calls this must guard its
    top level with ``if __name__ == "__main__":``.
    """
    t0 = time.perf_counter()
    s = spec if isinstance(spec, SweepSpec) else load_sweep(spec)
    if cases is not None:
        s = s.with_cases(cases)
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ConfigError(f"= {jobs!r}; valid: a whole number >= 1", source="--jobs")
    if dask is not None and (not isinstance(dask, str) or not dask):
        raise ConfigError(f"= {dask!r}; valid: 'local' or a scheduler address",
                          source="--dask")
    jobs = jobs or os.cpu_count() or 1
    batch = auto_batch(s) if batch is None else batch
    if isinstance(batch, bool) or not isinstance(batch, int) or not 1 <= batch <= 10_000:
        raise ConfigError(f"= {batch!r}; valid: a whole number in [1, 10000]", source="--batch")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    db = out / DB_NAME
    store = _open_store(s, db, resume)
    try:
        stored = store.status()
        done_ids = {i for i, (st, _) in stored.items() if st == "done"}
        n_done = sum(1 for i in done_ids if i < s.n_cases)
        pending = (c for c in s.iter_cases() if c.case_id not in done_ids)
        if progress is not None:
            progress(n_done, s.n_cases, 0)
        counts = {"ran": 0, "done": n_done, "failed": 0}

        def record(case: Case, result: dict[str, Any]) -> None:
            prev = stored.get(case.case_id, ("", 0))[1]
            store.write(case.to_dict(), result, attempts=prev + 1)
            counts["ran"] += 1
            counts["done"] += 1
            counts["failed"] += result["status"] != "done"
            if progress is not None:
                progress(counts["done"], s.n_cases, counts["failed"])

        with _pinned_env():  # the workers start with THREAD_ENV (restored afterwards)
            pool = _Pool(jobs, dask)
            try:
                _drive(pool, work, s, pending, batch, record, store.flush_due)
            finally:
                pool.close()
        return SweepRun(out_dir=out, db=db, total=s.n_cases, ran=counts["ran"],
                        failed=counts["failed"], skipped=n_done,
                        wall_time=time.perf_counter() - t0, workers=pool.workers,
                        executor=pool.kind)
    finally:
        store.close()


def _drive(pool: _Pool, work: WorkFn | None, spec: SweepSpec, pending: Iterator[Case],
           batch: int, record: Callable[[Case, dict[str, Any]], None],
           tick: Callable[[], None] = lambda: None) -> None:
    """Keep up to two tasks (of `batch` cases) per worker in flight; record each case's
    result as its task returns; call `tick` at least every ``COMMIT_SECONDS`` while
    waiting (it commits the rows pending, so that a long case does not hold back the
    rows finished before it).

    When a worker dies (the pool breaks), which of the cases in flight killed it is
    unknown: they run again one at a time on a fresh pool, and the one whose pool dies
    while it runs alone is recorded as failed; the others' results are kept."""
    window = 2 * pool.workers
    inflight: dict[cf.Future[list[dict[str, Any]]], list[Case]] = {}
    suspects: deque[Case] = deque()
    solo: Case | None = None  # a suspect running alone
    exhausted = False

    def submit(cases: list[Case]) -> None:
        inflight[pool.executor.submit(_work_batch, spec, cases, work)] = cases

    while True:
        if suspects and not inflight:
            solo = suspects.popleft()
            submit([solo])
        elif not suspects:
            while len(inflight) < window and not exhausted:
                task = list(itertools.islice(pending, batch))
                if len(task) < batch:
                    exhausted = True
                if task:
                    submit(task)
        if not inflight:
            return
        finished, _ = cf.wait(inflight, timeout=COMMIT_SECONDS, return_when=cf.FIRST_COMPLETED)
        tick()
        broken = False
        for fut in finished:
            cases = inflight.pop(fut)
            try:
                results = fut.result()
            except BrokenProcessPool:
                broken = True
                if len(cases) == 1 and cases[0] is solo:
                    record(cases[0], {"status": "failed", "metrics": None,
                                      "error": "WorkerDied: the worker process died while "
                                               "running this case (alone, after a first "
                                               "crash)"})
                else:
                    suspects.extend(cases)
                continue
            except Exception as exc:  # noqa: BLE001 - e.g. a Dask KilledWorker: recorded
                err = {"status": "failed", "metrics": None,
                       "error": f"{type(exc).__name__}: {exc}",
                       "traceback": "".join(traceback.format_exception(exc))}
                results = [err] * len(cases)
            for case, result in zip(cases, results, strict=True):
                record(case, result)
        solo = None
        if broken:
            for cases in inflight.values():
                suspects.extend(cases)
            inflight.clear()
            _log.warning("a worker process died; restarting the pool")
            pool.restart()
