"""The ``smcvs reproduce`` subcommand: the paper's simulations (Secs. 9-10), the robustness
study, the digital twin, the torque and adaptive studies, the study beyond the paper, and the
claims table."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import ParameterError
from ._common import print_notes

__all__ = ["register", "command", "compare_and_print"]


def register(subparsers):
    """Add the ``reproduce`` subcommand to ``subparsers``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``smcvs`` parser's subcommands.

    Returns
    -------
    argparse.ArgumentParser
        The subcommand's parser.
    """
    rp = subparsers.add_parser("reproduce", help="reproduce the paper's simulations (Secs. 9-10)")
    rp.add_argument("--quick", action="store_true", help="shortened runs (for CI)")
    rp.add_argument("--out", default="results/reproduce", help="output directory (checked "
                    "first; replaced as a whole when the reproduction ends)")
    rp.add_argument("--workers", type=int, default=None, help="parallel processes")
    rp.add_argument("--lanes", type=int, default=None, metavar="N",
                    help="parts run at the same time, each in its own process, the longest "
                    "first (default 2 on Linux, 1 elsewhere; 1: one after the other)")
    rp.add_argument("--parts", default=None, metavar="A,B",
                    help="comma-separated subset of: simulation (Secs. 9-10.2), robustness "
                    "(10.3), experiment (11), torque (7.4), adaptive (7.3), beyond (beyond the paper: "
                    "higher-order sliding modes and derivative estimators); default all")
    rp.add_argument("--compare", default=None, metavar="REF",
                    help="compare the claims with a reference claims.json (or a folder holding "
                    "one, e.g. docs/reference/quick): print every number that moved beyond its "
                    "tolerance and every verdict that changed; exit 1 when a verdict changed, "
                    "2 when REF is missing or not a claims table")
    rp.set_defaults(func=command)
    return rp


def command(args) -> int:
    """``smcvs reproduce``: the paper's simulations into ``--out``, then the claims table.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``smcvs reproduce``.

    Returns
    -------
    int
        The exit status: 0, or 1 when ``--compare`` found a changed verdict (bad input, a
        missing or malformed reference among it, raises ParameterError: exit 2).
    """
    from .._io import folder_transaction
    from ..study.reproduce import PARTS, reproduce
    parts = PARTS if args.parts is None else tuple(x.strip() for x in args.parts.split(","))
    for p in parts:
        if p not in PARTS:
            raise ParameterError("--parts", p, f"must be among {', '.join(PARTS)}")
    if args.workers is not None and args.workers < 1:
        raise ParameterError("--workers", args.workers, "must be >= 1")
    ref = None
    if args.compare is not None:  # checked before anything runs
        from ..study.claims import load_claims
        ref = load_claims(args.compare)
    out = Path(args.out)
    txn = folder_transaction(out, "reproduction", name="out")
    with txn as stage:  # the folder changes as a whole at the end, or not at all
        def log(msg):
            print(str(msg).replace(str(stage), str(out)), file=sys.stderr, flush=True)
        res = reproduce(stage, quick=args.quick, workers=args.workers, parts=parts, log=log,
                        lanes=args.lanes)
    print_notes(txn)
    bad = [r["id"] for r in res["claims"] if r["verdict"] in ("does not", "mixed")]
    print(f"claims table: {out / 'claims.md'}"
          + (f" (not reproduced or mixed: {', '.join(bad)})" if bad else ""))
    if ref is not None:
        return compare_and_print({"meta": res["meta"], "claims": res["claims"]}, ref, args.compare)
    return 0


def compare_and_print(new: dict, ref: dict, ref_name) -> int:
    """Print the comparison of a claims table with a reference (:func:`smcvs.study.claims.compare`).

    Parameters
    ----------
    new, ref : dict
        Claims tables (``{"meta": ..., "claims": [...]}``).
    ref_name : str or path-like
        How the reference is named in the output.

    Returns
    -------
    int
        1 when a verdict changed, else 0.
    """
    from ..study.claims import compare, format_comparison
    result = compare(new, ref)
    for line in format_comparison(result, str(ref_name)):
        print(line)
    return 1 if result["verdicts"] else 0
