"""A run folder on disk: ``summary.json`` + ``signals.npz`` (+ figures), written as a whole.

:func:`save_run` writes the folder through a :class:`smcvs._io.FolderTransaction`: its files
appear together with their ``manifest.json`` (names, sizes, SHA-256), written last, and the
files of an earlier run that this one does not have are removed. :func:`load_signals`,
:func:`load_summary` and :func:`load_run` check the files against the manifest and refuse,
with a :class:`~smcvs.errors.ParameterError`, a folder that is incomplete, mixed, changed or
damaged. This module imports neither the simulator nor the plots.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np

from . import _io
from .errors import ParameterError

__all__ = ["RUN_KIND", "save_run", "load_signals", "load_summary", "load_run", "parse_signals",
           "parse_summary"]

#: Kind of a run folder in its manifest.
RUN_KIND = "run"


def save_run(out, summary: dict, result, extra: dict | None = None, figures=None) -> Path:
    """Write a run's ``summary.json`` and ``signals.npz`` into the directory ``out``, as a whole.

    The folder's previous content is replaced (files of an earlier run that this one does not
    have, say ``animation.gif``, are removed) and ``manifest.json`` is written last
    (:class:`smcvs._io.FolderTransaction`). Inside a transaction on ``out`` already open in
    this process (``smcvs run`` opens one to add ``run.png``), the files join it.

    Parameters
    ----------
    out : str or Path
        The run's directory (created with its parents if absent).
    summary : dict
        The run's summary; NumPy arrays and scalars in it are written as JSON lists and
        numbers (indented, one key a line).
    result : SimResult
        The recorded signals; :meth:`smcvs.sim.loop.SimResult.arrays` (``t``, ``q``, ``qd``,
        ``qdd``, ``camera``, ``target``, ``e``, ``e_dot``, ``phi``, ``command``, one row a
        sample) go to the archive, stored without deflate: recorded doubles deflate by ~10 %
        only, at 20x the write time (0.3 s of a 15 s run).
    extra : dict of str to ndarray, optional
        More arrays for the archive (a study's own signals).
    figures : callable, optional
        ``figures(folder)``, called to draw figures into the staging folder before the
        commit (their files become part of the run folder).

    Returns
    -------
    Path
        ``out``.
    """
    out = Path(out)
    with _io.folder_transaction(out, RUN_KIND) as stage:
        _io.write_json(stage / "summary.json", summary)
        _io.write_npz(stage / "signals.npz", {**result.arrays(), **(extra or {})},
                      compressed=False)
        if figures is not None:
            figures(stage)
    return out


def _read(path, names, name="run_dir") -> dict:
    path = Path(path)
    if not path.is_dir():
        raise ParameterError(name, str(path), "is not a directory")
    return _io.read_files(path, names, name=name, kinds=(RUN_KIND,), what="run folder")


def parse_signals(data: bytes, where: str = "signals.npz") -> dict:
    """Decode the bytes of a ``signals.npz`` archive (no pickled objects).

    Parameters
    ----------
    data : bytes
        The archive.
    where : str
        Its name, for messages.

    Returns
    -------
    dict
        ``{name: ndarray}``.

    Raises
    ------
    ParameterError
        If the bytes are not a NumPy archive of plain arrays.
    """
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            if not isinstance(z, np.lib.npyio.NpzFile):
                raise ValueError("a single array, not an archive of named arrays")
            return {k: z[k] for k in z.files}
    except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile,
            zipfile.LargeZipFile, NotImplementedError) as exc:
        raise ParameterError(where, f"{len(data)} bytes", "is not a readable NumPy archive "
                             f"(.npz) of plain arrays: {exc}") from None


def parse_summary(data: bytes, where: str = "summary.json") -> dict:
    """Decode the bytes of a ``summary.json`` (UTF-8 JSON object).

    Parameters
    ----------
    data : bytes
        The file's content.
    where : str
        Its name, for messages.

    Returns
    -------
    dict
        The summary.

    Raises
    ------
    ParameterError
        If the bytes are not UTF-8 JSON holding an object.
    """
    try:
        summary = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ParameterError(where, f"{len(data)} bytes", f"is not UTF-8 JSON: {exc}") from None
    if not isinstance(summary, dict):
        raise ParameterError(where, type(summary).__name__, "must hold a JSON object "
                             "(the run's summary), not a " + type(summary).__name__)
    return summary


def load_signals(path) -> dict:
    """Read the ``signals.npz`` of a run directory written by :func:`save_run`.

    The archive is checked against the folder's ``manifest.json`` first.

    Parameters
    ----------
    path : str or Path
        The run's directory (not the archive itself).

    Returns
    -------
    dict
        ``{name: ndarray}`` for every array of the archive (``t``, ``q``, ``e``, ``phi``, ...
        and any extra arrays a study added), loaded into memory.

    Raises
    ------
    ParameterError
        If the folder is not a complete run folder (no manifest, a file missing or not the one
        the manifest lists) or the archive cannot be read.
    """
    return parse_signals(_read(path, ["signals.npz"])["signals.npz"], f"{path}/signals.npz")


def load_summary(path) -> dict:
    """Read the ``summary.json`` of a run directory written by :func:`save_run`.

    The file is checked against the folder's ``manifest.json`` first.

    Parameters
    ----------
    path : str or Path
        The run's directory.

    Returns
    -------
    dict
        The summary, as :func:`run` returned it (arrays as lists).

    Raises
    ------
    ParameterError
        If the folder is not a complete run folder or the summary is not a JSON object.
    """
    return parse_summary(_read(path, ["summary.json"])["summary.json"], f"{path}/summary.json")


def load_run(path, name: str = "run_dir") -> tuple[dict, dict]:
    """Read a run folder's summary and signals together (one consistent version).

    Parameters
    ----------
    path : str or Path
        The run's directory.
    name : str
        The parameter's name in error messages.

    Returns
    -------
    summary : dict
        As :func:`load_summary`.
    signals : dict
        As :func:`load_signals`.

    Raises
    ------
    ParameterError
        As :func:`load_summary` and :func:`load_signals`.
    """
    got = _read(path, ["summary.json", "signals.npz"], name)
    return (parse_summary(got["summary.json"], f"{path}/summary.json"),
            parse_signals(got["signals.npz"], f"{path}/signals.npz"))
