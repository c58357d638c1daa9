"""The ``smcvs`` command: thin; it parses, validates and calls study/sim/rsi.

Exit status: 0 success, 1 a run that did not finish (status other than ok), 2 bad input.

One module a subcommand (each with ``register(subparsers)`` and the function it sets as the
subcommand's ``func``): :mod:`~smcvs.cli.run`, :mod:`~smcvs.cli.reproduce`,
:mod:`~smcvs.cli.report`, :mod:`~smcvs.cli.sweep`, :mod:`~smcvs.cli.lecture`,
:mod:`~smcvs.cli.servo` (``servo`` and ``rsi-emulator``) and :mod:`~smcvs.cli.animate`.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import sys

from ..control import registry
from ..errors import ParameterError, SmcvsError

__all__ = ["main", "console", "build_parser", "SUBCOMMANDS"]

#: The subcommand modules, in the order ``smcvs --help`` lists them.
SUBCOMMANDS = ("run", "reproduce", "report", "sweep", "lecture", "servo", "calibrate", "animate")


def build_parser() -> argparse.ArgumentParser:
    """Build the ``smcvs`` argument parser with all its subcommands.

    Each module of :data:`SUBCOMMANDS` (``smcvs.cli.<name>``) adds its own subcommands with
    ``register(subparsers)``: ``run`` (one closed-loop simulation of a Sec. 9-10 scenario or a
    Sec. 11 experiment), ``reproduce`` (the paper's simulations, Secs. 9-10), ``report``,
    ``sweep``, ``lecture``, ``servo`` and ``rsi-emulator``, ``calibrate`` (camera, hand-eye),
    ``animate``.

    Returns
    -------
    argparse.ArgumentParser
        The parser; each subcommand sets a ``func`` default that takes the parsed
        ``argparse.Namespace`` and returns an exit status.
    """
    p = argparse.ArgumentParser(prog="smcvs", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    for name in SUBCOMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return p


def main(argv=None) -> int:
    """Run the ``smcvs`` command and return its exit status.

    Parameters
    ----------
    argv : list of str, optional
        The command-line arguments without the program name; ``None`` (the default) reads
        ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: 0 success, 1 a run that did not finish or failed with an
        :class:`smcvs.errors.SmcvsError`, 2 bad input (an unknown ``--controller`` or a
        :class:`smcvs.errors.ParameterError`), 130 interrupted with Ctrl-C. Errors are
        printed on standard error rather than raised.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "run" and args.controller not in registry.REGISTRY:
        print(f"smcvs: error: invalid --controller={args.controller!r}: must be one of "
              f"{', '.join(registry.names())}", file=sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except ParameterError as exc:
        print(f"smcvs: error: {exc}", file=sys.stderr)
        return 2
    except SmcvsError as exc:
        print(f"smcvs: failed: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # the machine, not the input: a full disk, a lost mount
        print(f"smcvs: failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("smcvs: interrupted", file=sys.stderr)
        return 130


def console() -> int:
    """The ``smcvs`` program (console script, ``python -m smcvs``): :func:`main`, then a quick
    exit.

    The interpreter's shutdown runs a last cyclic garbage collection over every object alive,
    and Numba's type registries and compiled kernels, Matplotlib and SciPy leave a few hundred
    thousand: about 0.3-0.4 s of a 2 s ``smcvs run`` on the 2-core reference machine. The
    command has finished (its files are written and closed, its figure process joined), so
    the objects alive are frozen (:func:`gc.freeze`): the collection skips them and the process
    ends, flushing its streams and running its ``atexit`` handlers as before. :func:`main`
    itself does not freeze, so that calling it in-process (tests, scripts) keeps collecting.

    Returns
    -------
    int
        :func:`main`'s exit status.
    """
    status = main()
    gc.freeze()
    return status


if __name__ == "__main__":
    sys.exit(console())
