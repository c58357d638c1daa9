"""The sweep executor: run every run of a spec once, in parallel, crash-safe and resumable.

:func:`run_spec` is the whole job of ``smcvs sweep SPEC.toml --out DIR``: it expands the spec
(:mod:`smcvs.study.spec`), runs what the store in ``DIR`` does not hold yet
(:func:`run_sweep`) and writes the results table ``DIR/results.csv``.

How it behaves
--------------
- *Parallel by default*: runs go to local worker processes, one a core
  (:class:`~smcvs.study.backends.LocalBackend`); ``scheduler="tcp://HOST:8786"`` sends the
  same runs to a Dask cluster instead (:class:`~smcvs.study.backends.DaskBackend`).
- *One writer*: workers only compute; each result comes back to this process, which stores it
  at once in its own SQLite transaction (:class:`~smcvs.study.store.Store`, ``DIR/runs.sqlite``).
- *Resumable*: rerunning the same spec skips every run already stored (``ok`` or ``failed``;
  ``retry_failed=True`` runs the failed ones again) and writes the same table, byte for byte:
  the table is ordered as the spec and holds no timings.
- *Crash-safe*: Ctrl-C (or SIGTERM, in the CLI) terminates the runs in flight and keeps every
  finished one; ``kill -9`` of this process loses at most the runs in flight. A worker that dies
  under a run makes that run start again elsewhere (up to ``max_attempts`` times locally; Dask's
  ``allowed-failures`` on a cluster), after which the run is recorded as failed.
- *Failures are results*: a run function that raises is recorded as failed with
  ``"<ExceptionType>: <message>"`` and the sweep goes on (see :mod:`smcvs.study.worker`).
- A progress line on stderr: runs done, failed, remaining and the estimated time left.

Running on a Dask cluster
-------------------------
Install ``smcvs`` (and the package of the run function) in the same environment on every
machine, then::

    # on the scheduler machine (port 8786; dashboard on :8787)
    dask scheduler
    # on each worker machine, one process per core, single-threaded (runs are CPU bound)
    dask worker tcp://SCHEDULER_HOST:8786 --nworkers auto --nthreads 1
    # anywhere that reaches the scheduler (the store and the table stay on this machine)
    smcvs sweep study.toml --out results/ --scheduler tcp://SCHEDULER_HOST:8786

For a one-machine test: ``python -c "from distributed import LocalCluster; c =
LocalCluster(n_workers=2, threads_per_worker=1); print(c.scheduler_address); input()"``.
Workers may come and go during a sweep: Dask reschedules the runs of a lost worker.

Examples
--------
>>> from smcvs.study.spec import load_spec
>>> spec = load_spec("study.toml")                                     # doctest: +SKIP
>>> report = run_spec(spec, "results/")                                # doctest: +SKIP
>>> report.ok, report.failed, report.table                             # doctest: +SKIP
(46, 2, PosixPath('results/results.csv'))
"""

from __future__ import annotations

import os
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from .. import _io
from ..errors import ParameterError
from .backends import DaskBackend, LocalBackend
from .progress import Progress
from .spec import Run, Spec
from .store import Store
from .worker import resolve

__all__ = ["SweepReport", "run_sweep", "run_spec", "default_workers", "check_run_function",
           "STORE_NAME", "TABLE_NAME", "SWEEP_KIND"]

STORE_NAME = "runs.sqlite"
TABLE_NAME = "results.csv"
#: Kind of a sweep folder in its manifest (which lists the table and the figures).
SWEEP_KIND = "sweep"
#: Files of a sweep folder that its manifest does not list: the live store and the lock.
SWEEP_FILES = (STORE_NAME, f"{STORE_NAME}-wal", f"{STORE_NAME}-shm", f"{STORE_NAME}-journal",
               ".lock")


@dataclass(frozen=True)
class SweepReport:
    """What a sweep did, as :func:`run_sweep` and :func:`run_spec` return it.

    Parameters
    ----------
    total : int
        Runs in the sweep.
    ok, failed : int
        Runs stored as ok / failed at the end (including those stored before).
    skipped : int
        Runs already stored when the sweep started (not run again).
    table : Path or None
        The results table, when one was written (:func:`run_spec` sets it; :func:`run_sweep`
        leaves None).
    """

    total: int
    ok: int
    failed: int
    skipped: int
    table: Path | None = None


def default_workers() -> int:
    """Cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def run_sweep(runs: Sequence[Run], store: Store, run_function: str, *,
              workers: int | None = None, scheduler: str | None = None,
              retry_failed: bool = False, progress: bool = True,
              max_attempts: int = 3, connect_timeout: float = 10.0) -> SweepReport:
    """Run every run not yet in ``store`` and record each result as it arrives.

    Parameters
    ----------
    runs : sequence of Run
        The runs (duplicated ids are run once).
    store : Store
        Where results go; runs already there are skipped.
    run_function : str
        ``"module:function"``, see :mod:`smcvs.study.worker` for its contract.
    workers : int, optional
        Local processes (default: one a core). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a Dask scheduler; default: local processes.
    retry_failed : bool
        Run again the runs stored as failed.
    progress : bool
        Show the progress line on stderr.
    max_attempts : int
        Local backend: times a run is started before a worker death under it counts as its
        failure.
    connect_timeout : float
        Dask: seconds to wait for the scheduler (default 10).

    Returns
    -------
    SweepReport

    Raises
    ------
    ParameterError
        For a bad ``run_function`` or ``workers``, before any run.
    KeyboardInterrupt
        After Ctrl-C, once the runs in flight are stopped (every finished run is stored).
    """
    _check_run_function(run_function)
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ParameterError("workers", workers, "must be an integer >= 1")
    if scheduler is not None:
        from .backends import check_scheduler
        check_scheduler(scheduler)

    ids = set()  # the ids only: the runs themselves are generated lazily, twice
    for run in runs:
        ids.add(run.run_id)
    stored = store.statuses()
    done = {i: s for i, s in stored.items() if i in ids and not (retry_failed and s == "failed")}

    def todo():
        seen = set()
        for run in runs:
            if run.run_id not in done and run.run_id not in seen:
                seen.add(run.run_id)
                yield run

    statuses = list(done.values())
    bar = Progress(len(ids), ok=statuses.count("ok"), failed=statuses.count("failed"),
                   enabled=progress)
    try:
        if len(done) < len(ids):
            backend = DaskBackend(run_function, scheduler, timeout=connect_timeout) \
                if scheduler else LocalBackend(run_function, workers or default_workers())
            try:
                _drive(todo(), backend, store, bar, max_attempts)
            except BaseException:  # Ctrl-C included: stop the runs in flight, keep the rest
                backend.close(kill=True)
                raise
            backend.close()
    finally:
        bar.close()
    final = [s for i, s in store.statuses().items() if i in ids]
    return SweepReport(total=len(ids), ok=final.count("ok"), failed=final.count("failed"),
                       skipped=len(done))


def check_run_function(path: str) -> None:
    """Import the run function ``"module:function"``; a ParameterError if that fails.

    Parameters
    ----------
    path : str
        The dotted path.

    Raises
    ------
    ParameterError
        ``name='run_function'`` when the module or the function cannot be loaded.
    """
    try:
        resolve(path)
    except (ImportError, AttributeError, TypeError, ValueError) as exc:
        raise ParameterError("run_function", path, f"cannot load it: {exc}") from None


_check_run_function = check_run_function


def _drive(todo, backend, store: Store, bar: Progress, max_attempts: int) -> None:
    """The loop: keep the backend busy, store each result, retry runs whose worker died.

    ``todo`` is an iterator (runs are drawn from it as capacity frees up, never all at once)."""
    attempts: dict[str, int] = {}
    inflight: dict = {}  # future -> Run
    retry: deque = deque()
    todo = iter(todo)
    exhausted = False
    while True:
        while len(inflight) < backend.capacity:
            if retry:
                run = retry.popleft()
            else:
                run = None if exhausted else next(todo, None)
                if run is None:
                    exhausted = True
                    break
            attempts[run.run_id] = attempts.get(run.run_id, 0) + 1
            inflight[backend.submit(run, attempts[run.run_id])] = run
        if not inflight:
            if exhausted and not retry:
                break
            continue
        for future in backend.wait(inflight, timeout=1.0):
            run = inflight.pop(future)
            kind, result = backend.outcome(future)
            if kind == "retry":
                if attempts[run.run_id] < max_attempts:
                    retry.append(run)
                    continue
                result = {"status": "failed", "metrics": {},
                          "reason": f"WorkerDied: {result} {attempts[run.run_id]} times "
                                    "while running it"}
            store.record(run.run_id, run.params, result)
            bar.add(result["status"])
        bar.refresh()


def run_spec(spec: Spec, out_dir, *, workers: int | None = None, scheduler: str | None = None,
             retry_failed: bool = False, progress: bool = True,
             connect_timeout: float = 10.0) -> SweepReport:
    """Run a spec into ``out_dir``: its store ``runs.sqlite`` and table ``results.csv``.

    The table is written through a :class:`smcvs._io.FolderTransaction` (kind ``"sweep"``):
    it appears with the folder's ``manifest.json``; inside a transaction on ``out_dir`` that
    is already open in this process (``smcvs sweep`` opens one to add the figures) it joins
    that one. The store is not in the manifest: it is the sweep's own journal, crash-safe by
    itself.

    Parameters
    ----------
    spec : Spec
        From :func:`smcvs.study.spec.load_spec`.
    out_dir : str or Path
        Created if absent. One sweep at a time may use it.
    workers, scheduler, retry_failed, progress, connect_timeout
        As in :func:`run_sweep`.

    Returns
    -------
    SweepReport
        With ``table`` set (its final place). The table lists the spec's runs in the spec's
        order.

    Raises
    ------
    ParameterError
        If ``out_dir`` holds runs of another run function, is busy with another sweep, or
        its store is not a readable SQLite database.
    """
    _check_run_function(spec.run_function)
    out = Path(out_dir)
    _io.check_out_dir(out)
    with _io.folder_transaction(out, SWEEP_KIND, ignore=SWEEP_FILES) as stage:
        with _exclusive(out), Store(out / STORE_NAME) as store:
            store.claim(spec.run_function)
            report = run_sweep(spec.runs, store, spec.run_function, workers=workers,
                               scheduler=scheduler, retry_failed=retry_failed,
                               progress=progress, connect_timeout=connect_timeout)
            store.export_csv(stage / TABLE_NAME, (r.run_id for r in spec.runs))
    return SweepReport(report.total, report.ok, report.failed, report.skipped, out / TABLE_NAME)


class _exclusive:
    """An advisory lock on ``DIR/.lock`` so that two sweeps never share a directory."""

    def __init__(self, directory: Path):
        self.path = directory / ".lock"

    def __enter__(self):
        self._fh = open(self.path, "a")
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock
            return self
        try:
            fcntl.flock(self._fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._fh.close()
            raise ParameterError("out", str(self.path.parent),
                                 "another sweep is running in this directory") from None
        return self

    def __exit__(self, *exc):
        self._fh.close()  # releases the lock
