"""The ``smcvs report`` subcommand: one offline HTML page from a stored reproduction."""

from __future__ import annotations

from pathlib import Path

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
    rr.add_argument("--compare", default=None, metavar="REF",
                    help="also compare DIR's claims with a reference claims.json (or folder): "
                    "exit 1 when a verdict changed, 2 for a bad reference")
    rr.add_argument("--markdown", default=None, metavar="FILE",
                    help="write DIR's claims table as a Markdown page to FILE instead of "
                    "DIR/report.html (docs/results.md is made so from docs/reference/full)")
    rr.add_argument("--merge-into", default=None, metavar="REF",
                    help="put the claims of the parts DIR ran into the reference folder REF "
                    "(its claims.json and timing.json; the other parts' rows are kept), e.g. "
                    "after 'smcvs reproduce --parts beyond --quick --out DIR' into "
                    "docs/reference/quick")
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
        The exit status: 0, or 1 when ``--compare`` found a changed verdict.
    """
    from .._io import write_text
    from ..study.claims import load_claims
    from ..study.report import results_markdown, write_report
    from .reproduce import compare_and_print
    ref = load_claims(args.compare) if args.compare is not None else None
    if args.merge_into is not None:
        return _merge(Path(args.dir), Path(args.merge_into))
    if args.markdown is not None:  # the Markdown claims page only, no report.html
        stored = load_claims(args.dir, name="DIR")
        page = write_text(Path(args.markdown), results_markdown(stored, _display(args.dir)))
        print(f"results page: {page}")
    else:
        print(f"report: {write_report(args.dir)}")
    if ref is not None:
        return compare_and_print(load_claims(args.dir, name="DIR"), ref, args.compare)
    return 0


def _display(path) -> str:
    """``path`` relative to the working directory when inside it (as the page cites it)."""
    p = Path(path)
    try:
        return p.resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return p.as_posix()


def _merge(src: Path, dest: Path) -> int:
    """``--merge-into``: ``src``'s parts into the reference folder ``dest`` (claims, timing)."""
    import json

    from .._io import write_text
    from ..study.claims import count_verdicts, load_claims, merge_claims
    new = load_claims(src, name="DIR")
    merged = merge_claims(load_claims(dest, name="--merge-into"), new)
    write_text(dest / "claims.json", json.dumps(merged, indent=2) + "\n")
    timing = {}
    for folder in (dest, src):
        try:
            timing.setdefault("list", []).append(json.loads(
                (folder / "timing.json").read_text(encoding="utf-8")))
        except (OSError, ValueError):
            timing.setdefault("list", []).append({})
    old, got = timing["list"]
    part_times = {**old.get("part_times", {}), **got.get("part_times", {})}
    out = {**old, "wall_time": sum(part_times.values()), "part_times": part_times}
    write_text(dest / "timing.json", json.dumps(out, indent=2) + "\n")
    n = count_verdicts(merged["claims"])
    print(f"merged the parts {', '.join(new['meta']['parts'])} of {src} into {dest}: "
          f"{len(merged['claims'])} claims (" + ", ".join(f"{v} {k}" for k, v in n.items())
          + ")")
    return 0
