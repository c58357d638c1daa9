"""The results store of a sweep: one SQLite file, one row a finished run.

Why SQLite (in WAL mode, one transaction per finished run)
-----------------------------------------------------------
- *Crash-safe for free.* A committed transaction survives the process being killed at any
  instant (``kill -9``, Ctrl-C, a full disk aborts the transaction as a whole); with
  ``synchronous=FULL`` it also survives a power cut. A run is either fully stored or absent:
  no half-written line as with an appended CSV, and no temporary-file/rename/fsync/index dance
  as with one file per run, whose index can disagree with the files after a crash.
- *No duplicates by construction.* ``run_id`` is the primary key; a second result for a run that
  is already ``ok`` is ignored, so a run retried after a killed worker is stored once.
- *One writer, many readers.* Only the sweep's parent process writes (the executors send the
  results back to it), so there is never write contention; WAL lets a notebook read the file
  while the sweep writes.
- Standard library, one portable file, queryable with any SQLite client.

Table ``runs``: ``run_id`` (text, key), ``params`` (canonical JSON), ``status`` (``ok`` or
``failed``), ``reason`` (failure reason or null), ``metrics`` (JSON), ``elapsed`` (seconds in
the run function), ``worker`` (``host:pid``), ``finished_at`` (UTC, ISO 8601). Table ``meta``:
key/value (``schema``, ``run_function``).

The results table (:meth:`Store.export_csv`) holds only what the runs determine -- parameters,
status, reason, metrics -- in the order asked for, so a resumed sweep writes exactly the bytes
of an uninterrupted one; timings and worker names stay in the store.
"""

from __future__ import annotations

import csv
import datetime as _dt
import io
import json
import sqlite3
from pathlib import Path
from typing import Iterable, Mapping

from .._io import write_text
from ..errors import ParameterError

__all__ = ["Store", "PARAM_COLUMNS"]

SCHEMA = "1"
#: Leading columns of the results table, before ``error.*``, ``gain.*`` and ``metric.*``.
PARAM_COLUMNS = ("run_id", "status", "reason", "scenario", "controller", "ts", "duration", "seed")

_DDL = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    run_id      TEXT PRIMARY KEY,
    params      TEXT NOT NULL,
    status      TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    reason      TEXT,
    metrics     TEXT NOT NULL,
    elapsed     REAL,
    worker      TEXT,
    finished_at TEXT NOT NULL
);
"""


class Store:
    """A sweep's results on disk.

    Parameters
    ----------
    path : str or Path
        The SQLite file (created if absent).

    Examples
    --------
    >>> with Store(path) as store:                                       # doctest: +SKIP
    ...     store.record(run, {"status": "ok", "reason": None, "metrics": {"e_max": 1e-4}})
    ...     store.export_csv("results.csv", [run.run_id])
    """

    def __init__(self, path):
        self.path = Path(path)
        self._db = None
        try:
            self._db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.executescript(_DDL)
            self._db.execute("INSERT OR IGNORE INTO meta VALUES ('schema', ?)", (SCHEMA,))
            cols = [r[1] for r in self._db.execute("PRAGMA table_info(runs)")]
            if cols != list(_COLUMNS):
                raise sqlite3.DatabaseError(f"table runs has the columns {cols}, not {_COLUMNS}")
            check = self._db.execute("PRAGMA quick_check").fetchone()
            if check is None or check[0] != "ok":
                raise sqlite3.DatabaseError(f"quick_check: {check and check[0]}")
        except sqlite3.DatabaseError as exc:
            if self._db is not None:
                self._db.close()
            raise self._damaged(exc) from None

    def _damaged(self, exc) -> ParameterError:
        return ParameterError("out", str(self.path), f"is not a readable smcvs results store "
                              f"(SQLite: {exc}); move it away, or give another --out")

    # -- context manager ----------------------------------------------------------------------
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        """Close the database (everything recorded is already committed)."""
        if self._db is not None:
            self._db.close()

    # -- metadata -----------------------------------------------------------------------------
    def claim(self, run_function: str) -> None:
        """Tie the store to ``run_function``; refuse a store filled by another one.

        Parameters
        ----------
        run_function : str
            ``"package.module:function"`` of the sweep; recorded in table ``meta`` on the
            first claim, compared with the recorded one afterwards.

        Raises
        ------
        ParameterError
            ``name='run_function'`` if the store holds results of a different run function.
        """
        with self._db:
            self._db.execute("BEGIN IMMEDIATE")
            row = self._db.execute("SELECT value FROM meta WHERE key='run_function'").fetchone()
            if row is not None and not isinstance(row[0], str):
                raise self._damaged(f"meta.run_function is {row[0]!r}")
            if row is None:
                self._db.execute("INSERT INTO meta VALUES ('run_function', ?)", (run_function,))
            elif row[0] != run_function:
                raise ParameterError("run_function", run_function,
                                     f"{self.path} holds runs of {row[0]}: use another output "
                                     "directory")

    # -- runs ---------------------------------------------------------------------------------
    def statuses(self) -> dict[str, str]:
        """Return ``{run_id: status}`` of every stored run."""
        try:
            return dict(self._db.execute("SELECT run_id, status FROM runs"))
        except sqlite3.DatabaseError as exc:
            raise self._damaged(exc) from None

    def record(self, run_id: str, params: Mapping, result: Mapping) -> bool:
        """Store the result of one run, in its own committed transaction.

        Parameters
        ----------
        run_id : str
            The run's id.
        params : mapping
            Its parameters.
        result : mapping
            ``status``, ``reason``, ``metrics`` and optionally ``elapsed`` and ``worker``, as
            returned by :func:`smcvs.study.worker.execute`.

        Returns
        -------
        bool
            False when the run was already stored as ``ok`` (the new result is ignored).
        """
        row = (run_id, json.dumps(params, sort_keys=True, separators=(",", ":")),
               result["status"], result.get("reason"),
               json.dumps(result.get("metrics", {}), sort_keys=True, separators=(",", ":")),
               result.get("elapsed"), result.get("worker"),
               _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds"))
        with self._db:
            cur = self._db.execute(
                "INSERT INTO runs VALUES (?, ?, ?, ?, ?, ?, ?, ?) ON CONFLICT(run_id) DO UPDATE "
                "SET params=excluded.params, status=excluded.status, reason=excluded.reason, "
                "metrics=excluded.metrics, elapsed=excluded.elapsed, worker=excluded.worker, "
                "finished_at=excluded.finished_at WHERE runs.status = 'failed'", row)
        return cur.rowcount > 0

    def records(self, run_ids: Iterable[str] | None = None) -> list[dict]:
        """Return the stored runs as dicts (``params`` and ``metrics`` decoded).

        Parameters
        ----------
        run_ids : iterable of str, optional
            Which runs and in what order (ids not stored are skipped). Default: every stored
            run, by id.
        """
        try:
            rows = {r[0]: dict(zip(_COLUMNS, r))
                    for r in self._db.execute(f"SELECT {', '.join(_COLUMNS)} FROM runs")}
        except sqlite3.DatabaseError as exc:
            raise self._damaged(exc) from None
        order = sorted(rows) if run_ids is None else [i for i in run_ids if i in rows]
        out = []
        for rid in order:
            rec = rows[rid]
            for key, check in (("params", _check_params), ("metrics", _check_metrics)):
                try:
                    value = json.loads(rec[key])
                    check(value)
                except (TypeError, ValueError, RecursionError) as exc:
                    raise ParameterError(f"{self.path.name} run {rid} {key}", rec[key],
                                         f"is not a valid JSON record ({exc}): the store was "
                                         "changed by hand or damaged; move it away, or give "
                                         "another --out") from None
                rec[key] = value
            out.append(rec)
        return out

    def export_csv(self, path, run_ids: Iterable[str] | None = None) -> Path:
        """Write the results table as CSV, atomically (a temporary file renamed).

        Columns: :data:`PARAM_COLUMNS`, then ``error.<name>`` (0 when off), ``gain.<name>``
        (empty when the controller's default), ``metric.<name>`` (empty for failed runs), each
        group sorted by name over the exported runs. Floats are written with ``repr``.

        Parameters
        ----------
        path : str or Path
            The CSV file.
        run_ids : iterable of str, optional
            Rows and their order (see :meth:`records`).

        Returns
        -------
        Path
        """
        path = Path(path)
        recs = self.records(run_ids)
        errors = sorted({k for r in recs for k in r["params"]["errors"]})
        gains = sorted({k for r in recs for k in r["params"]["gains"]})
        metrics = sorted({k for r in recs for k in r["metrics"]})
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow([*PARAM_COLUMNS, *(f"error.{n}" for n in errors),
                         *(f"gain.{n}" for n in gains), *(f"metric.{n}" for n in metrics)])
        for r in recs:
            p = r["params"]
            writer.writerow([_cell(v) for v in (
                r["run_id"], r["status"], r["reason"], p["scenario"], p["controller"], p["ts"],
                p["duration"], p["seed"], *(p["errors"].get(n, 0.0) for n in errors),
                *(p["gains"].get(n) for n in gains), *(r["metrics"].get(n) for n in metrics))])
        write_text(path, buf.getvalue())
        return path


_COLUMNS = ("run_id", "params", "status", "reason", "metrics", "elapsed", "worker",
            "finished_at")


def _check_params(p) -> None:
    if not isinstance(p, dict):
        raise TypeError(f"a {type(p).__name__}, not an object")
    for key in ("scenario", "controller", "ts", "duration", "seed"):
        if key not in p:
            raise ValueError(f"no {key!r}")
    for key in ("errors", "gains"):
        if not isinstance(p.get(key), dict):
            raise TypeError(f"{key!r} is not an object")


def _check_metrics(m) -> None:
    if not isinstance(m, dict):
        raise TypeError(f"a {type(m).__name__}, not an object")


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)
