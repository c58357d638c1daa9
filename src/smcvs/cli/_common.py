"""Helpers shared by the subcommands of :mod:`smcvs.cli`: option readers and notes."""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

from ..errors import ParameterError

__all__ = ["read_toml", "parse_errors", "print_notes", "size_arg", "standalone"]


def read_toml(option: str, path_text: str) -> dict:
    """The TOML file named by a command-line option.

    Parameters
    ----------
    option : str
        The option, named in errors (``--config``).
    path_text : str
        The path as given.

    Returns
    -------
    dict
        The parsed file.

    Raises
    ------
    smcvs.errors.ParameterError
        When the file is missing, unreadable, not UTF-8 or not valid TOML.
    """
    path = Path(path_text)
    if not path.is_file():
        raise ParameterError(option, path_text, "file not found")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError(option, path_text, f"is not UTF-8 text: {exc}") from None
    except OSError as exc:
        raise ParameterError(option, path_text, f"cannot be read: {exc.strerror}") from None
    try:
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise ParameterError(option, path_text, f"is not valid TOML: {exc}") from None


def parse_errors(texts) -> dict:
    """``--error NAME=VALUE`` options as ``{name: magnitude}``.

    Parameters
    ----------
    texts : iterable of str
        The options' values (``low-level=0.2``, ``dh=20%``).

    Returns
    -------
    dict
        ``{error name: magnitude}``.

    Raises
    ------
    smcvs.errors.ParameterError
        For a non-ASCII or malformed value, an unknown name or a repeated name.
    """
    from ..sim.model_errors import parse_error
    out: dict = {}
    for text in texts:
        if not text.isascii():
            raise ParameterError("--error", text, "must be ASCII: NAME=VALUE with a number "
                                 "such as 0.2 or 20%")
        name, value = parse_error(text)
        if name in out:
            raise ParameterError("--error", text, f"repeats {name} (given {out[name]:g} "
                                 "before): give each error once")
        out[name] = value
    return out


def print_notes(txn) -> None:
    """Print the notes of a folder transaction (files removed, ...) on standard error.

    Parameters
    ----------
    txn : smcvs._io.FolderTransaction
        The finished transaction.
    """
    for note in txn.notes:
        print(f"smcvs: note: {note}", file=sys.stderr)


def size_arg(text: str) -> float:
    """argparse type of ``--max-memory``: a size such as ``2G`` or ``inf``.

    Parameters
    ----------
    text : str
        The option's value.

    Returns
    -------
    float
        The size in bytes.

    Raises
    ------
    argparse.ArgumentTypeError
        When ``text`` is not a size.
    """
    from .._validate import parse_size
    try:
        return parse_size("--max-memory", text)
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(exc.reason) from None


def standalone(register, argv) -> int:
    """Run a subcommand module on its own (``python -m smcvs.cli.lecture ...``).

    Parameters
    ----------
    register : callable
        The module's ``register(subparsers)``.
    argv : list of str
        The arguments, starting with the subcommand's name.

    Returns
    -------
    int
        The exit status of the subcommand's handler.
    """
    parser = argparse.ArgumentParser(prog="smcvs")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)
