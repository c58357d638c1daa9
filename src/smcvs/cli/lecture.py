"""The ``smcvs lecture`` subcommand: run the Lecture 6 sliding-mode examples.

``smcvs lecture NAME --out DIR`` runs one example (or ``all``) and writes into ``DIR`` its
figures (``*.png``), its parameters and key numbers (``<name>.json``) and its arrays
(``<name>.npz``). ``smcvs lecture --list`` prints the example names. Parameters are changed
with ``--set KEY=VALUE`` (repeatable; tuples as comma-separated numbers), ``--tf`` and ``--dt``.

:mod:`smcvs.cli` calls :func:`register`; ``python -m smcvs.cli.lecture ...`` runs the
subcommand alone.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import fields
from pathlib import Path

from ..errors import ParameterError, SmcvsError

__all__ = ["register", "run", "main"]


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``lecture`` subcommand to an argparse ``subparsers`` object.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers()`` returned.

    Returns
    -------
    argparse.ArgumentParser
        The new subparser; its ``func`` default is :func:`run`.
    """
    p = subparsers.add_parser(
        "lecture", help="run the Lecture 6 sliding-mode examples",
        description="Run a Lecture 6 sliding-mode example and save its figures (PNG), "
                    "parameters and numbers (JSON) and arrays (NPZ).")
    p.add_argument("name", nargs="?", help="example name (see --list) or 'all'")
    p.add_argument("--list", action="store_true", help="print the example names and exit")
    p.add_argument("--out", help="output directory (created if missing)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="override a parameter (repeatable), e.g. --set k=20 --set deltas=0.2,1.1")
    p.add_argument("--tf", help="simulated duration (s), > 0")
    p.add_argument("--dt", help="fixed integration step and sampling period (s), > 0")
    p.add_argument("--no-figures", action="store_true", help="save numbers only")
    p.set_defaults(func=run)
    return p


def _overrides(args) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in args.overrides or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ParameterError("--set", item, "must be KEY=VALUE")
        out[key.strip()] = value.strip()
    for key in ("tf", "dt"):
        if getattr(args, key, None) is not None:
            out[key] = getattr(args, key)
    return out


def run(args) -> int:
    """Handle ``smcvs lecture``: run one Lecture 6 example (or all) and save its outputs.

    Every parameter set is validated before any example runs. Each example writes its
    ``<name>.json`` and ``<name>.npz`` (and, unless ``--no-figures``, its PNG figures) into
    ``args.out`` and prints the written paths and a one-line JSON digest of its key numbers.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of the ``lecture`` subparser made by :func:`register`: ``name``
        (an example name of ``smcvs.study.lecture.EXAMPLES`` or ``"all"``), ``list``
        (bool: print the names and return), ``out`` (output directory), ``overrides`` (list of
        ``"KEY=VALUE"`` strings from ``--set``), ``tf`` and ``dt`` (strings, simulated duration
        and fixed step in s, or ``None``) and ``no_figures`` (bool).

    Returns
    -------
    int
        The exit status: 0 success, 2 bad input (unknown example or parameter, missing
        ``--out``, invalid value), 1 a failure while running or saving. Errors are printed
        on standard error rather than raised.
    """
    from ..study import lecture as L
    from ..study.lecture_result import json_default

    if args.list:
        width = max(len(n) for n in L.EXAMPLES)
        for name, ex in L.EXAMPLES.items():
            print(f"{name:<{width}}  {ex.description}")
        return 0
    try:
        if not args.name:
            raise ParameterError("name", args.name, "an example name or 'all' is required "
                                                    "(see --list)")
        names = list(L.EXAMPLES) if args.name == "all" else [args.name]
        if args.name != "all" and args.name not in L.EXAMPLES:
            raise ParameterError("name", args.name,
                                 f"must be one of {sorted(L.EXAMPLES)} or 'all'")
        if not args.out:
            raise ParameterError("--out", args.out, "an output directory is required")
        overrides = _overrides(args)
        known = {f.name for name in names for f in fields(L.EXAMPLES[name].params)}
        for key, val in overrides.items():
            if key not in known:
                raise ParameterError(key, val, f"is not a parameter of {args.name}; "
                                               f"known: {sorted(known)}")
        # validate every parameter set before running anything; with 'all' each example
        # takes the overrides it knows
        params = {}
        for name in names:
            cls = L.EXAMPLES[name].params
            own = {k: val for k, val in overrides.items()
                   if k in {f.name for f in fields(cls)}}
            params[name] = cls.from_overrides(own)
        from .._io import check_out_dir
        check_out_dir(args.out, "--out")  # an existing file or an unwritable path: now
    except ParameterError as exc:
        print(f"smcvs lecture: error: {exc}", file=sys.stderr)
        return 2

    out = Path(args.out)
    try:
        for name in names:
            result = L.EXAMPLES[name].run(params[name])
            paths = result.save(out)
            if not args.no_figures:
                from ..plots.lecture import save_figures
                paths += save_figures(result, out)
            print(f"{name}: " + ", ".join(str(pth) for pth in paths))
            print(json.dumps(_headline(result), default=json_default))
    except ParameterError as exc:
        print(f"smcvs lecture: error: {exc}", file=sys.stderr)
        return 2
    except (SmcvsError, OSError) as exc:
        print(f"smcvs lecture: failed: {exc}", file=sys.stderr)
        return 1
    return 0


def _headline(result) -> dict:
    """A one-line digest of the summary, printed after each run."""
    s = result.summary
    if result.name == "rotation":
        return {f"delta={c['delta']:g}": f"{c['n_converged']}/{c['n_trajectories']} converged"
                for c in s["cases"]}
    if result.name == "second-order":
        return {"portrait_converged": s["portrait"]["n_converged"],
                "t_reach": s["trajectory"]["constant"]["t_reach"]}
    if result.name == "underwater":
        return {"switching_max_abs_e_settled": s["switching"].get("max_abs_e_settled"),
                "switching_sign_changes": s["switching"].get("switching_sign_changes_after_reach"),
                "boundary_max_abs_e_settled": s["boundary_layer"].get("max_abs_e_settled"),
                "epsilon": s["boundary_layer"].get("epsilon"),
                "precision_holds": s["boundary_layer"].get("precision_holds_settled")}
    if result.name == "gain-bound":
        return {"k": s["k"], **{f"{key}_max": s[key]["max"]
                                for key in ("k_printed", "k_derived", "k_true", "k_exact")}}
    if result.name in ("two-link", "kr6"):
        return {name: s[name]["max_err_norm_last_1s"]
                for name in ("switching", "smoothed", "computed-torque")}
    return {}


def main(argv=None) -> int:
    """Run ``lecture`` as a standalone command (``python -m smcvs.cli.lecture``).

    Parameters
    ----------
    argv : list of str, optional
        The arguments, starting with the subcommand name (``["lecture", "rotation", "--out",
        "DIR"]``); ``None`` (the default) reads ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status of :func:`run`.
    """
    from ._common import standalone
    return standalone(register, argv)


if __name__ == "__main__":
    sys.exit(main())
