"""The ``smcvs sweep`` subcommand.

``smcvs sweep SPEC.toml --out DIR [--scheduler ADDRESS] [--workers N]`` runs a sweep
(:mod:`smcvs.study.sweep`) and writes into ``DIR``: ``runs.sqlite`` (the store), ``results.csv``
(one row a run) and ``robustness_<metric>.png`` (one figure a numeric metric,
:mod:`smcvs.plots.sweep`). Rerun the same command to resume an interrupted sweep.

Exit status: 0 when the sweep completed (failed runs are results, counted in the summary),
1 when it could not run (scheduler unreachable, run function broken on the workers), 2 for a
bad spec or option (the message names the key), 130 after Ctrl-C or SIGTERM.

The spec is read, counted and checked before ``DIR`` is touched: more than ``--max-runs``
runs (100 000) is refused, and so is a ``run_function`` that is not registered (a spec names
code to run: give ``--run-function MODULE:FUNC`` or ``--trust-run-function`` to run another).
``results.csv`` and the figures are written as a whole with ``DIR/manifest.json``
(:mod:`smcvs._io`): figures of an earlier sweep that this one does not draw are removed.

:mod:`smcvs.cli` calls :func:`register`; ``python -m smcvs.cli.sweep ...`` works
the same.
"""

from __future__ import annotations

import argparse
import signal
import sys

from ..errors import ParameterError

__all__ = ["register", "main"]

_EPILOG = """\
Spec format: see the docstring of smcvs.study.spec (python -m pydoc smcvs.study.spec).
A Dask cluster: 'dask scheduler' on one machine, 'dask worker tcp://HOST:8786 --nthreads 1'
on each worker machine (smcvs installed there too), then --scheduler tcp://HOST:8786.
"""


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to ``subparsers`` (from ``add_subparsers``).

    The parser's ``func`` default is the handler: ``args.func(args)`` returns the exit status.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers()`` returned.

    Returns
    -------
    argparse.ArgumentParser
        The new ``sweep`` subparser; its ``func`` default is ``handle``.
    """
    p = subparsers.add_parser(
        "sweep", help="run a parameter sweep (robustness map) from a TOML spec",
        description="Run the cartesian product and/or random samples of scenarios x "
                    "controllers x error magnitudes x sampling times x gains; crash-safe and "
                    "resumable (rerun the same command to resume).",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep specification")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask scheduler address (tcp://HOST:8786); default: local processes")
    p.add_argument("--workers", type=int, metavar="N",
                   help="local worker processes (default: one a core; ignored with --scheduler)")
    p.add_argument("--run-function", metavar="MODULE:FUNC",
                   help="run function (overrides the spec's sweep.run_function); this imports "
                   "MODULE and calls FUNC with each run's parameters")
    p.add_argument("--trust-run-function", action="store_true",
                   help="accept a sweep.run_function of the spec that is not registered (the "
                   "spec is then code: its module is imported and run)")
    p.add_argument("--max-runs", type=int, default=None, metavar="N",
                   help="refuse a spec with more than N runs (default 100000)")
    p.add_argument("--dry-run", action="store_true",
                   help="check and count the runs, run nothing, write nothing")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="seconds to wait for the Dask scheduler (default 10)")
    p.add_argument("--metric", action="append", metavar="NAME",
                   help="metric to map (repeatable; default: max_error_norm, phi_band and "
                   "final_error_norm when present, else every numeric metric)")
    p.add_argument("--retry-failed", action="store_true", help="run the failed runs again")
    p.add_argument("--no-progress", action="store_true", help="no progress line on stderr")
    p.set_defaults(func=handle)
    return p


def handle(args: argparse.Namespace) -> int:
    """Run the sweep described by the parsed ``args``; return the exit status.

    Loads the TOML spec, runs (or resumes) the sweep into ``args.out`` and draws one robustness
    map a metric next to the results table. SIGTERM is handled like Ctrl-C while the sweep runs.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of the ``sweep`` subparser made by :func:`register`: ``spec`` (path
        of the TOML spec), ``out`` (output directory), ``scheduler`` (Dask scheduler address or
        ``None`` for local processes), ``workers`` (int >= 1 or ``None``: one a core),
        ``run_function`` (``"MODULE:FUNC"`` overriding the spec's, or ``None``), ``metric``
        (list of metric names to map, or ``None`` for the defaults), ``retry_failed`` and
        ``no_progress`` (bool).

    Returns
    -------
    int
        The exit status: 0 the sweep completed (failed runs are results), 1 it could not run
        (scheduler unreachable, run function broken), 2 a bad spec or option, 130 interrupted
        by Ctrl-C or SIGTERM. Errors are printed on standard error rather than raised.
    """
    from .. import _io
    from ..study.spec import MAX_RUNS, load_spec
    from ..study.sweep import SWEEP_FILES, SWEEP_KIND, TABLE_NAME, check_run_function, run_spec

    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        max_runs = MAX_RUNS if args.max_runs is None else args.max_runs
        if max_runs < 1:
            raise ParameterError("--max-runs", max_runs, "must be >= 1")
        if args.workers is not None and args.workers < 1:
            raise ParameterError("--workers", args.workers, "must be >= 1")
        if not args.connect_timeout > 0 or args.connect_timeout == float("inf"):
            raise ParameterError("--connect-timeout", args.connect_timeout,
                                 "must be a finite number of seconds > 0")
        for metric in args.metric or ():
            if not metric or metric.startswith(".") or not all(
                    c.isascii() and (c.isalnum() or c in "_.-") for c in metric):
                raise ParameterError("--metric", metric, "must be a metric name (letters, "
                                     "digits, '_', '.', '-')")
        if args.scheduler is not None:
            from ..study.backends import check_scheduler
            check_scheduler(args.scheduler)
        spec = load_spec(args.spec, run_function=args.run_function,
                         trust_run_function=args.trust_run_function, max_runs=max_runs)
        check_run_function(spec.run_function)
        if args.dry_run:
            print(f"{len(spec.runs)} runs of {spec.run_function}; nothing run (--dry-run)")
            return 0
        txn = _io.folder_transaction(args.out, SWEEP_KIND, ignore=SWEEP_FILES, name="out")
        with txn as stage:  # the table and the figures change together
            report = run_spec(spec, args.out, workers=args.workers, scheduler=args.scheduler,
                              retry_failed=args.retry_failed, progress=not args.no_progress,
                              connect_timeout=args.connect_timeout)
            figures = _figures(stage / TABLE_NAME, args.metric)
    except ParameterError as exc:
        print(f"smcvs sweep: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"smcvs sweep: interrupted; finished runs are kept in {args.out}: rerun the same "
              "command to resume", file=sys.stderr)
        return 130
    except (OSError, ImportError, TimeoutError) as exc:
        print(f"smcvs sweep: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGTERM, previous)

    for note in txn.notes:
        print(f"smcvs sweep: note: {note}", file=sys.stderr)
    figures = [report.table.with_name(f.name) for f in figures]
    print(f"{report.total} runs: {report.ok} ok, {report.failed} failed "
          f"({report.skipped} already done before)\ntable: {report.table}", file=sys.stderr)
    for fig in figures:
        print(f"figure: {fig}", file=sys.stderr)
    return 0


def _figures(table, metrics) -> list:
    import matplotlib.pyplot as plt

    from ..plots.sweep import numeric_metrics, read_table, robustness_map

    rows = read_table(table)
    paths = []
    available = numeric_metrics(rows)
    default = [m for m in ("max_error_norm", "phi_band", "final_error_norm") if m in available]
    for metric in metrics or default or available:
        path = table.with_name(f"robustness_{metric}.png")
        try:
            fig = robustness_map(rows, metric, path)
        except KeyError as exc:
            print(f"smcvs sweep: no figure for {metric}: {exc.args[0]}", file=sys.stderr)
            continue
        if fig is not None:
            plt.close(fig)
            paths.append(path)
    return paths


def _terminate(signum, frame):
    raise KeyboardInterrupt


def main(argv=None) -> int:
    """Stand-alone entry point: ``python -m smcvs.cli.sweep SPEC.toml --out DIR``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments of ``sweep`` without the subcommand name (``["SPEC.toml", "--out",
        "DIR"]``); ``None`` (the default) reads ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status of ``handle``.
    """
    from ._common import standalone
    return standalone(register, ["sweep", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
