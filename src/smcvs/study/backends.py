"""Where the runs of a sweep execute: local worker processes or a Dask cluster.

Both backends offer the same small interface to :func:`smcvs.study.sweep.run_sweep`:
``capacity`` (how many runs to keep in flight), ``submit(run, attempt)``, ``wait(futures,
timeout)`` (the futures that finished), ``outcome(future)`` and ``close(kill)``.
``outcome`` gives ``("done", result_dict)`` or ``("retry", why)`` when the worker died under the
run; any other exception (say the run function cannot be imported on the workers) propagates
and stops the sweep without storing anything for that run.

Local: :class:`concurrent.futures.ProcessPoolExecutor`
------------------------------------------------------
The embedded default. Chosen over a local Dask cluster because it is in the standard library,
starts in a fraction of a second, opens no ports and runs no scheduler or nanny: nothing to set
up and nothing to leave behind. Processes are started with ``spawn`` (the run function is
imported by its dotted path, exactly as on a Dask worker, and no state of the parent -- open
database, threads -- leaks into the workers); they ignore SIGINT, so Ctrl-C is handled once, by
the parent, and exit when the parent dies. At most ``workers`` runs are in flight, so when a
worker dies (the pool is then "broken" and every pending future fails) only the runs that were
really running are retried, on a fresh pool. Which of them the dead worker was running is not
known: each is charged an attempt.

Dask: :class:`distributed.Client`
---------------------------------
Up to ``DASK_IN_FLIGHT`` (10 000) runs are submitted at once and the scheduler balances them
(the address is checked first, and an unreachable scheduler fails after ``timeout`` seconds).
A worker that dies is handled by Dask itself: its tasks, and the results it held that were not
yet fetched, are recomputed on the other workers. A task that has killed
``distributed.scheduler.allowed-failures`` workers (3 by default) errs with ``KilledWorker``:
that run is recorded as failed, the sweep goes on.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import re
import signal
import socket
import threading
import time
import uuid
from concurrent.futures.process import BrokenProcessPool

from ..errors import ParameterError
from .worker import execute

__all__ = ["LocalBackend", "DaskBackend", "check_scheduler"]

#: Schemes of a Dask scheduler address.
SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")
_ADDRESS = re.compile(r"^(?P<scheme>[a-z]+)://(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+)"
                      r"(?::(?P<port>[0-9]{1,5}))?/?$")
#: Most runs a Dask sweep keeps submitted at a time (the rest are generated as they finish).
DASK_IN_FLIGHT = 10_000


def check_scheduler(address) -> tuple[str, str, int | None]:
    """Check a Dask scheduler address (``tcp://HOST:8786``) before connecting to it.

    Parameters
    ----------
    address : str
        ``SCHEME://HOST[:PORT]`` with a scheme among :data:`SCHEMES`.

    Returns
    -------
    tuple
        ``(scheme, host, port or None)``.

    Raises
    ------
    ParameterError
        ``name='--scheduler'`` when the address is not of that form.
    """
    m = _ADDRESS.match(address) if isinstance(address, str) and address.isascii() else None
    if m is None or m["scheme"] not in SCHEMES:
        raise ParameterError("--scheduler", address, "must be a Dask scheduler address "
                             f"SCHEME://HOST:PORT (scheme one of {', '.join(SCHEMES)}), e.g. "
                             "tcp://10.0.0.5:8786")
    port = int(m["port"]) if m["port"] else None
    if port is not None and not 0 < port < 65536:
        raise ParameterError("--scheduler", address, "has a port outside 1-65535")
    if m["scheme"] != "inproc" and port is None:
        raise ParameterError("--scheduler", address, "needs a port (the scheduler's is 8786 "
                             "by default): tcp://HOST:8786")
    return m["scheme"], m["host"].strip("[]"), port

#: Failure reason of a run after which Dask gave up (it killed ``allowed-failures`` workers).
KILLED_REASON = ("KilledWorker: the run killed its worker process repeatedly "
                 "(distributed.scheduler.allowed-failures)")


def _init_worker(parent_pid: int) -> None:
    """Set up a local worker: Ctrl-C is the parent's business, and the worker must not outlive
    the parent (after ``kill -9`` of the sweep its queue never closes: it would wait forever)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch():
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="smcvs-parent-watch", daemon=True).start()


class LocalBackend:
    """Runs on ``workers`` local processes.

    Parameters
    ----------
    run_function : str
        ``"module:function"``.
    workers : int
        Number of processes.
    """

    def __init__(self, run_function: str, workers: int):
        self.run_function = run_function
        self.capacity = workers
        self._pool = self._new_pool()

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(max_workers=self.capacity,
                                      mp_context=multiprocessing.get_context("spawn"),
                                      initializer=_init_worker, initargs=(os.getpid(),))

    def submit(self, run, attempt: int) -> cf.Future:
        """Start ``run`` on a worker (on a fresh pool if a worker died and broke this one).

        Parameters
        ----------
        run : Run
            The run (:class:`smcvs.study.spec.Run`): its ``params`` are sent to
            :func:`smcvs.study.worker.execute` in the worker process.
        attempt : int
            How many times the run has been started, this one included (1 first); not used
            locally, part of the interface shared with :class:`DaskBackend`.

        Returns
        -------
        concurrent.futures.Future
            Resolves to the result dict of :func:`smcvs.study.worker.execute`.
        """
        try:
            return self._pool.submit(execute, self.run_function, run.params)
        except BrokenProcessPool:
            # the runs that were in flight come back from wait() as ("retry", ...)
            self._pool.shutdown(wait=True)
            self._pool = self._new_pool()
            return self._pool.submit(execute, self.run_function, run.params)

    def wait(self, futures, timeout: float) -> set:
        """Return the futures among ``futures`` that finish within ``timeout`` seconds.

        Parameters
        ----------
        futures : iterable of concurrent.futures.Future
            The runs in flight.
        timeout : float
            Longest wait (s); returns as soon as one of them finishes.

        Returns
        -------
        set of concurrent.futures.Future
            The finished ones (empty after a timeout).
        """
        done, _ = cf.wait(list(futures), timeout=timeout, return_when=cf.FIRST_COMPLETED)
        return done

    def outcome(self, future: cf.Future):
        """``("done", result)`` or ``("retry", why)`` when the worker process died.

        Parameters
        ----------
        future : concurrent.futures.Future
            A finished future of :meth:`submit`.

        Returns
        -------
        tuple of (str, object)
            ``("done", result_dict)``, or ``("retry", "worker process died")`` when the pool
            broke under the run.

        Raises
        ------
        Exception
            Any other exception of the future (e.g. the run function cannot be imported in
            the worker): a broken installation stops the sweep.
        """
        exc = future.exception()
        if exc is None:
            return "done", future.result()
        if isinstance(exc, BrokenProcessPool):
            return "retry", "worker process died"
        raise exc

    def close(self, kill: bool = False) -> None:
        """Shut the pool down; with ``kill``, terminate the runs in flight first.

        Parameters
        ----------
        kill : bool
            Terminate the worker processes (SIGTERM) before shutting down, so that Ctrl-C
            does not wait for the runs in flight; their pending futures are cancelled.
            Default False: wait for the workers to exit.
        """
        if kill:
            # ProcessPoolExecutor has no public way to stop running calls before Python 3.14
            # (terminate_workers); the workers hold no state worth keeping.
            for proc in list(getattr(self._pool, "_processes", {}).values()):
                proc.terminate()
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskBackend:
    """Runs on the Dask cluster whose scheduler is at ``address``.

    Parameters
    ----------
    run_function : str
        ``"module:function"``; its module and ``smcvs`` must be importable on the workers.
    address : str
        Scheduler address, e.g. ``"tcp://10.0.0.5:8786"`` (checked by
        :func:`check_scheduler`).
    timeout : float
        Seconds to wait for the connection (default 10): an unreachable scheduler is an
        ``OSError`` after that, not a minute's wait.
    """

    def __init__(self, run_function: str, address: str, timeout: float = 10.0):
        from distributed import Client, as_completed

        scheme, host, port = check_scheduler(address)
        if scheme in ("tcp", "tls", "ws", "wss"):  # fail fast, before Dask's own retries
            try:
                socket.create_connection((host, port), timeout=timeout).close()
            except OSError as exc:
                raise ConnectionError(f"cannot reach the Dask scheduler at {address}: "
                                      f"{exc.strerror or exc}") from None
        self.run_function = run_function
        self.capacity = DASK_IN_FLIGHT
        self.client = Client(address, set_as_default=False, timeout=timeout)
        self._completed = as_completed(loop=self.client.loop)
        self._token = uuid.uuid4().hex[:8]
        self._live = set()

    def submit(self, run, attempt: int):
        """Submit ``run`` to the scheduler (a fresh key for each attempt).

        Parameters
        ----------
        run : Run
            The run (:class:`smcvs.study.spec.Run`); its id and ``attempt`` name the task
            (``smcvs-run-<run_id>-<token>-<attempt>``), so that a retry is never mistaken for
            the earlier attempt's result.
        attempt : int
            How many times the run has been started, this one included (1 first).

        Returns
        -------
        distributed.Future
            Resolves to the result dict of :func:`smcvs.study.worker.execute`.
        """
        future = self.client.submit(execute, self.run_function, run.params, pure=False,
                                    key=f"smcvs-run-{run.run_id}-{self._token}-{attempt}")
        self._completed.add(future)
        self._live.add(future)
        return future

    def wait(self, futures, timeout: float) -> list:
        """Return the futures that finished (polling for at most ``timeout`` seconds).

        Parameters
        ----------
        futures : collection of distributed.Future
            The runs in flight; finished futures not among them are dropped.
        timeout : float
            Longest wait (s), polled every 50 ms.

        Returns
        -------
        list of distributed.Future
            The finished ones among ``futures`` (empty after a timeout).
        """
        deadline = time.monotonic() + timeout
        while not self._completed.has_ready() and time.monotonic() < deadline:
            time.sleep(0.05)
        return [f for f in self._completed.next_batch(block=False) if f in futures]

    def outcome(self, future):
        """``("done", result)``, or ``("done", failed result)`` after ``KilledWorker``, or
        ``("retry", why)`` for a cancelled or lost future.

        The future is released on the cluster in every case.

        Parameters
        ----------
        future : distributed.Future
            A finished future of :meth:`submit`.

        Returns
        -------
        tuple of (str, object)
            ``("done", result_dict)``; ``("done", failed)`` with the reason
            ``KILLED_REASON`` when Dask gave up on the run; ``("retry", "future
            cancelled")`` or ``("retry", "future lost")``.

        Raises
        ------
        Exception
            Any other error of the task (e.g. the run function cannot be imported on the
            workers).
        """
        from distributed import KilledWorker

        self._live.discard(future)
        try:
            if future.status == "error":
                exc = future.exception()
                if isinstance(exc, KilledWorker):
                    return "done", {"status": "failed", "metrics": {}, "reason": KILLED_REASON}
                raise exc
            if future.status in ("cancelled", "lost"):
                return "retry", f"future {future.status}"
            return "done", future.result()
        finally:
            future.release()

    def close(self, kill: bool = False) -> None:
        """Disconnect; with ``kill``, cancel the runs not finished (the cluster stays up).

        Parameters
        ----------
        kill : bool
            Cancel the tasks of this sweep that are still pending or running before
            disconnecting; default False.
        """
        try:
            if kill and self._live:
                self.client.cancel(list(self._live))
        finally:
            self._completed.clear()
            self.client.close()
