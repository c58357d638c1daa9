"""Atomic files and checked output paths (see :mod:`smcvs._io`, which re-exports them).

:func:`write_bytes`, :func:`write_text`, :func:`write_json`, :func:`write_npz` and
:func:`save_figure` write to a temporary file in the same folder, flush it (``fsync``) and
rename it over the final name (``os.replace``): a reader sees the previous file or the new one.
:func:`check_out_dir`, :func:`check_out_file` and :func:`display_path` check where an output
may go before anything runs.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
from pathlib import Path

from .errors import ParameterError

__all__ = ["atomic_path", "write_bytes", "write_text", "write_json", "write_npz", "save_figure",
           "check_out_dir", "check_out_file", "display_path"]

#: Prefix of a folder transaction's staging folder (files inside it are not yet committed).
_STAGE = ".smcvs-stage-"
#: Flush files and folders to the disk (``fsync``) before each rename. Off
#: (``SMCVS_FSYNC=0``) the outputs still survive a killed process -- the page cache does --
#: but not a power cut; the test suite turns it off where it writes thousands of folders.
FSYNC = os.environ.get("SMCVS_FSYNC", "1") != "0"


def _fsync(fd: int) -> None:
    if FSYNC:
        os.fsync(fd)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_MODE = 0o666 & ~_umask()


# --- atomic files --------------------------------------------------------------------------

def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. a platform without directory descriptors
        return
    try:
        _fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def _staged(path: Path) -> bool:
    """True inside a staging folder: the commit makes those files durable (one fsync each)."""
    return any(p.startswith(_STAGE) for p in path.parts)


@contextlib.contextmanager
def _atomic(path) -> "io.BufferedWriter":
    """Open a temporary file beside ``path``; on success fsync it and rename it to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    durable = not _staged(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            if durable:
                _fsync(fh.fileno())
        os.chmod(tmp, _MODE)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    if durable:
        _fsync_dir(path.parent)


@contextlib.contextmanager
def atomic_path(path):
    """A temporary path beside ``path`` (same suffix) for a writer that needs a file name;
    renamed to ``path`` (after an fsync) when the block ends without an exception.

    Parameters
    ----------
    path : str or Path
        The final file.

    Yields
    ------
    Path
        The temporary file to write.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}",
                               dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        with open(tmp, "rb") as fh:
            _fsync(fh.fileno())
        os.chmod(tmp, _MODE)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_dir(path.parent)


def write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, ``os.replace``).

    Parameters
    ----------
    path : str or Path
        The file; its folder is created if absent.
    data : bytes
        The content.

    Returns
    -------
    Path
        ``path``.
    """
    with _atomic(path) as fh:
        fh.write(data)
    return Path(path)


def write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically.

    Parameters
    ----------
    path : str or Path
        The file.
    text : str
        The content.

    Returns
    -------
    Path
        ``path``.
    """
    return write_bytes(path, text.encode("utf-8"))


def _jsonable(x):
    import numpy as np

    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def write_json(path, data, indent: int | None = 2) -> Path:
    """Write ``data`` as JSON (indented, a final newline) to ``path`` atomically.

    NumPy arrays and scalars are written as lists and numbers.

    Parameters
    ----------
    path : str or Path
        The file.
    data : object
        JSON-serialisable data.
    indent : int or None
        Indentation (default 2).

    Returns
    -------
    Path
        ``path``.
    """
    return write_text(path, json.dumps(data, indent=indent, default=_jsonable) + "\n")


def write_npz(path, arrays: dict, compressed: bool = True) -> Path:
    """Write NumPy arrays to an ``.npz`` archive atomically.

    Parameters
    ----------
    path : str or Path
        The archive.
    arrays : dict of str to array_like
        The arrays by name.
    compressed : bool
        Deflate the members (default, :func:`numpy.savez_compressed`).

    Returns
    -------
    Path
        ``path``.
    """
    import numpy as np

    save = np.savez_compressed if compressed else np.savez
    with _atomic(path) as fh:
        save(fh, **arrays)
    return Path(path)


def save_figure(fig, path, **kwargs) -> Path:
    """Save a Matplotlib figure atomically; the format follows the suffix of ``path``.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or Path
        The image file (``.png``, ``.pdf``, ``.svg``, ...).
    **kwargs
        Passed to :meth:`matplotlib.figure.Figure.savefig` (``dpi``, ...).

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    kwargs.setdefault("format", path.suffix.lstrip(".").lower() or "png")
    with _atomic(path) as fh:
        fig.savefig(fh, **kwargs)
    return path


# --- output paths ----------------------------------------------------------------------------

def check_out_dir(path, name: str = "out") -> Path:
    """Check, before any work, that ``path`` can be an output folder; return it.

    The folder need not exist; the nearest existing ancestor must be a writable folder.

    Parameters
    ----------
    path : str or Path
        The output folder.
    name : str
        The option's name in error messages (``"out"``).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ParameterError
        If ``path`` is an existing file, lies under a file, or cannot be written.
    """
    path = Path(path)
    if str(path) == "":
        raise ParameterError(name, str(path), "is empty")
    if path.exists() and not path.is_dir():
        raise ParameterError(name, str(path), "is an existing file, not a folder")
    probe = path
    while not probe.exists():
        if probe.is_symlink():
            raise ParameterError(name, str(path), f"{probe} is a dangling symbolic link")
        probe = probe.parent
    if not probe.is_dir():
        raise ParameterError(name, str(path), f"{probe} is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ParameterError(name, str(path), f"cannot be created: {probe} is not writable")
    return path


def check_out_file(path, name: str = "out") -> Path:
    """Check, before any work, that the file ``path`` can be written; return it.

    Parameters
    ----------
    path : str or Path
        The output file (its folder is created if absent).
    name : str
        The option's name in error messages.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ParameterError
        If ``path`` is a folder, or its folder cannot be created or written.
    """
    path = Path(path)
    if path.is_dir():
        raise ParameterError(name, str(path), "is a folder, not a file")
    check_out_dir(path.parent if str(path.parent) else Path("."), name)
    return path


def display_path(path) -> Path:
    """``path`` as the user will see it after the commit: without the staging folder.

    Parameters
    ----------
    path : str or Path
        A path, possibly inside a staging folder ``DIR/.smcvs-stage-*``.

    Returns
    -------
    Path
        The path with the staging component removed (``DIR/.smcvs-stage-1/a`` -> ``DIR/a``).
    """
    parts = [p for p in Path(path).parts if not p.startswith(_STAGE)]
    return Path(*parts) if parts else Path(path)
