"""The ``smcvs report`` subcommand: one offline HTML page from a stored reproduction."""

from __future__ import annotations

__all__ = ["register", "command"]


def register(subparsers):
    """Add the ``report`` subcommand to ``subparsers``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``smcvs`` parser's subcommands.

    Returns
    -------
    argparse.ArgumentParser
        The subcommand's parser.
    """
    rr = subparsers.add_parser(
        "report", help="write DIR/report.html from a stored reproduction",
        description="Write DIR/report.html: one offline page with the claims, figures, commands, "
        "run parameters and versions stored by 'smcvs reproduce --out DIR' (nothing is re-run).")
    rr.add_argument("dir", metavar="DIR", help="folder written by smcvs reproduce --out")
    rr.set_defaults(func=command)
    return rr


def command(args) -> int:
    """``smcvs report DIR``: write ``DIR/report.html`` from a stored reproduction.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``smcvs report``.

    Returns
    -------
    int
        The exit status (0).
    """
    from ..study.report import write_report
    print(f"report: {write_report(args.dir)}")
    return 0
