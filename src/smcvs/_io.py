"""Crash-safe outputs: files that are never half-written, folders that are consistent as a whole.

Every file smcvs writes goes through this module.

*Atomic files* (:func:`write_bytes`, :func:`write_text`, :func:`write_json`, :func:`write_npz`,
:func:`save_figure`): the data go to a temporary file in the same folder, are flushed to disk
(``fsync``) and the temporary file is renamed over the final name (``os.replace``, atomic on
POSIX). A reader sees the previous file or the new one, never a truncated one.

*Folder transactions* (:class:`FolderTransaction`): an output folder (a run, a reproduction,
a sweep's table and figures) is written as a whole. The new files go to a hidden staging folder
inside it (``DIR/.smcvs-stage-*``); when they are all there, a manifest (``manifest.json``:
each file's name, size and SHA-256) is added and the staging folder is renamed
``DIR/.smcvs-commit`` -- the commit point. The files are then moved into place, the files of
the previous content that the new one does not have are removed, and the manifest is moved
last. A process killed before the commit point leaves the previous content untouched (its
staging folder is removed by the next writer); killed after it, the next reader or writer of
the folder finishes the move first (a redo log). Either way a loader sees the previous complete
content or the new complete content.

*Loaders* (:func:`read_files`) complete a pending commit, take a shared lock, check every file
they read against the manifest and refuse an inconsistent folder with a
:class:`~smcvs.errors.ParameterError` (exit status 2 in the CLI) that says what is wrong.

Reusing an output folder
------------------------
A folder written again *replaces* its content: files listed by the previous manifest that the
new content does not have (say an ``animation.gif`` of an earlier run) are removed, and the
transaction's :attr:`~FolderTransaction.notes` say so. Files that no manifest lists (put there
by hand or by an older smcvs) are kept and named in the notes. An *update* transaction
(``update=True``: ``smcvs animate`` adding ``animation.gif``, ``smcvs report`` rewriting
``report.html``) keeps the current files and adds or replaces the ones it writes; it is refused
if the folder changed since the transaction began.

Nested folders (the runs of a reproduction) carry their own manifest; the outer manifest lists
them under ``"folders"``. Locks are POSIX advisory locks (``fcntl.flock``) on
``DIR/.smcvs-lock``; without ``fcntl`` (Windows) there is no locking.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import io
import json
import os
import shutil
import tempfile
import threading
import time
import uuid
from pathlib import Path, PurePosixPath

from .errors import ParameterError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None

__all__ = ["MANIFEST", "atomic_path", "write_bytes", "write_text", "write_json", "write_npz",
           "save_figure", "FolderTransaction", "folder_transaction", "write_folder",
           "read_manifest", "read_files", "verify_folder", "check_out_dir", "check_out_file", "display_path",
           "recover"]

#: Name of a folder's manifest (written last).
MANIFEST = "manifest.json"
FORMAT = "smcvs-folder"
VERSION = 1
_STAGE = ".smcvs-stage-"
_COMMIT = ".smcvs-commit"
_LOCK = ".smcvs-lock"
_OWNER = ".smcvs-owner"
_INTERNAL = (_STAGE, _COMMIT, _LOCK, _OWNER)
#: Longest wait for a lock held by another process (s).
LOCK_TIMEOUT = 60.0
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


# --- manifests -------------------------------------------------------------------------------

def _sha256_file(path: Path, sync: bool = True) -> tuple[int, str]:
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        while True:
            block = fh.read(1 << 20)
            if not block:
                break
            size += len(block)
            h.update(block)
        if sync:
            with contextlib.suppress(OSError):  # flush what another writer left in the cache
                _fsync(fh.fileno())
    return size, h.hexdigest()


def _internal(name: str) -> bool:
    return name.startswith(_INTERNAL) or (name.startswith(".") and ".tmp" in name)


def _safe_relpath(rel) -> bool:
    if not isinstance(rel, str) or not rel or "\\" in rel or "\x00" in rel:
        return False
    p = PurePosixPath(rel)
    return not p.is_absolute() and all(part not in ("", ".", "..") for part in p.parts) \
        and str(p) == rel


def read_manifest(folder, name: str = "dir") -> dict | None:
    """The manifest of ``folder``, checked for shape; ``None`` when it has none.

    Parameters
    ----------
    folder : str or Path
        The folder.
    name : str
        The parameter's name in error messages.

    Returns
    -------
    dict or None
        ``{"format", "version", "kind", "files": {relpath: {"bytes", "sha256"}},
        "folders": [relpath, ...], ...}``.

    Raises
    ------
    ParameterError
        If the manifest is not valid JSON or does not have the expected shape.
    """
    path = Path(folder) / MANIFEST
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return None
    except IsADirectoryError:
        raise ParameterError(name, str(folder), f"{MANIFEST} is a folder") from None
    try:
        m = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ParameterError(name, str(folder), f"has an unreadable {MANIFEST}: {exc}") from None
    ok = (isinstance(m, dict) and m.get("format") == FORMAT and m.get("version") == VERSION
          and isinstance(m.get("files"), dict) and isinstance(m.get("folders", []), list))
    if ok:
        for rel, entry in m["files"].items():
            if not (_safe_relpath(rel) and isinstance(entry, dict)
                    and isinstance(entry.get("bytes"), int) and not isinstance(entry["bytes"], bool)
                    and isinstance(entry.get("sha256"), str) and len(entry["sha256"]) == 64):
                ok = False
                break
        ok = ok and all(_safe_relpath(f) for f in m.get("folders", []))
    if not ok:
        raise ParameterError(name, str(folder), f"has a {MANIFEST} that is not an smcvs "
                             f"manifest ({FORMAT} version {VERSION})")
    m.setdefault("folders", [])
    return m


def _manifest_digest(m: dict | None) -> str | None:
    return None if m is None else hashlib.sha256(
        json.dumps(m, sort_keys=True).encode()).hexdigest()


# --- locks -----------------------------------------------------------------------------------

class _Lock:
    """An flock on ``folder/.smcvs-lock`` (shared or exclusive), waited for at most
    :data:`LOCK_TIMEOUT` seconds."""

    def __init__(self, folder: Path, exclusive: bool, create: bool):
        self.folder, self.exclusive, self.create = folder, exclusive, create
        self.fd = None

    def __enter__(self):
        if fcntl is None:
            return self
        path = self.folder / _LOCK
        try:
            self.fd = os.open(path, (os.O_RDWR | os.O_CREAT) if self.create else os.O_RDONLY,
                              0o666)
        except OSError:
            if self.exclusive and self.create:
                raise
            return self  # no lock file (never committed) or read-only: nothing to wait for
        mode = fcntl.LOCK_EX if self.exclusive else fcntl.LOCK_SH
        deadline = time.monotonic() + LOCK_TIMEOUT
        while True:
            try:
                fcntl.flock(self.fd, mode | fcntl.LOCK_NB)
                return self
            except BlockingIOError:
                if time.monotonic() > deadline:
                    os.close(self.fd)
                    self.fd = None
                    raise ParameterError("dir", str(self.folder), "is locked by another smcvs "
                                         f"process for more than {LOCK_TIMEOUT:g} s") from None
                time.sleep(0.02)

    def __exit__(self, *exc):
        if self.fd is not None:
            os.close(self.fd)  # releases the lock
            self.fd = None


def _managed_ancestors(folder: Path) -> list[Path]:
    """``folder``'s ancestors (outermost first) that hold a lock file or a pending commit."""
    out = []
    for anc in reversed(folder.absolute().parents):
        if (anc / _LOCK).exists() or (anc / _COMMIT).exists():
            out.append(anc)
    return out


@contextlib.contextmanager
def _locks(folder: Path, exclusive: bool):
    """Shared locks on the managed ancestors (outermost first), then ``folder``'s own lock."""
    with contextlib.ExitStack() as stack:
        for anc in _managed_ancestors(folder):
            stack.enter_context(_Lock(anc, exclusive=False, create=False))
        stack.enter_context(_Lock(folder, exclusive=exclusive, create=exclusive))
        yield


# --- commit and recovery ---------------------------------------------------------------------

def _walk_files(root: Path):
    """Relative POSIX paths of the regular files below ``root``, internal names skipped."""
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if not _internal(d))
        base = Path(dirpath)
        for f in sorted(filenames):
            if _internal(f):
                continue
            p = base / f
            if p.is_symlink() or not p.is_file():
                continue
            yield p.relative_to(root).as_posix()


def _units(root: Path) -> list[str]:
    """Relative paths of the folders below ``root`` that hold a manifest (deepest first)."""
    found = [PurePosixPath(rel).parent.as_posix() for rel in _walk_files(root)
             if PurePosixPath(rel).name == MANIFEST and "/" in rel]
    return sorted(found, key=lambda r: (-r.count("/"), r))


def _remove_unit(folder: Path) -> list[str]:
    """Remove the files a nested folder's manifest lists (and its manifest); return them."""
    try:
        m = read_manifest(folder)
    except ParameterError:
        m = None
    if m is None:
        return []
    removed = []
    for sub in m["folders"]:
        removed += [f"{sub}/{r}" for r in _remove_unit(folder / sub)]
    for rel in m["files"]:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(folder / rel)
            removed.append(rel)
    with contextlib.suppress(FileNotFoundError):
        os.unlink(folder / MANIFEST)
    _prune_empty(folder, folder.parent)
    return removed


def _prune_empty(start: Path, stop: Path) -> None:
    """Remove empty folders from ``start`` up to (not including) ``stop``."""
    p = start
    while p != stop and stop in p.parents:
        try:
            p.rmdir()
        except OSError:
            return
        p = p.parent


def _apply(target: Path) -> list[str]:
    """Move a committed ``target/.smcvs-commit`` into place (idempotent); return the paths
    of the previous content that were removed."""
    commit = target / _COMMIT
    durable = not _staged(target)
    new_top = read_manifest(commit)
    if new_top is None:  # cannot happen: the manifest is written before the rename
        shutil.rmtree(commit, ignore_errors=True)
        return []
    removed: list[str] = []
    units = _units(commit)
    unit_manifests = {u: read_manifest(commit / u) for u in units}
    dirs = set()
    for rel in list(_walk_files(commit)):
        if PurePosixPath(rel).name == MANIFEST:
            continue
        dst = target / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        if dst.is_dir() and not dst.is_symlink():
            shutil.rmtree(dst)
        os.replace(commit / rel, dst)
        dirs.add(dst.parent)
    for d in dirs if durable else ():
        _fsync_dir(d)
    for unit in units + [""]:  # deepest first, the top folder last
        new = new_top if unit == "" else unit_manifests[unit]
        here = target / unit if unit else target
        old = None
        with contextlib.suppress(ParameterError):
            old = read_manifest(here)
        if old is not None:
            prefix = f"{unit}/" if unit else ""
            for rel in old["files"]:
                if rel not in new["files"]:
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(here / rel)
                        removed.append(prefix + rel)
                        _prune_empty((here / rel).parent, here)
            for sub in old["folders"]:
                if sub not in new["folders"]:
                    removed += [f"{prefix}{sub}/{r}" for r in _remove_unit(here / sub)]
        src = commit / unit / MANIFEST if unit else commit / MANIFEST
        if src.exists():
            here.mkdir(parents=True, exist_ok=True)
            os.replace(src, here / MANIFEST)
            if durable:
                _fsync_dir(here)
    shutil.rmtree(commit, ignore_errors=True)
    if durable:
        _fsync_dir(target)
    return removed


def recover(folder) -> None:
    """Finish any interrupted commit of ``folder`` or of one of its ancestors.

    Parameters
    ----------
    folder : str or Path
        A folder (need not exist).

    Raises
    ------
    ParameterError
        If a commit is pending but the folder cannot be written to finish it.
    """
    folder = Path(folder)
    for anc in [*_managed_ancestors(folder), folder]:
        if (anc / _COMMIT).is_dir():
            try:
                with contextlib.ExitStack() as stack:
                    for a in _managed_ancestors(anc):
                        stack.enter_context(_Lock(a, exclusive=False, create=False))
                    stack.enter_context(_Lock(anc, exclusive=True, create=True))
                    if (anc / _COMMIT).is_dir():
                        _apply(anc)
            except OSError as exc:
                raise ParameterError("dir", str(anc), "holds an interrupted write that cannot "
                                     f"be completed: {exc}") from None


def _stage_abandoned(stage: Path) -> bool:
    if fcntl is None:
        return False
    try:
        fd = os.open(stage / _OWNER, os.O_RDONLY)
    except FileNotFoundError:
        # the owner file is created right after the stage: give a new stage a moment
        try:
            return time.time() - stage.stat().st_mtime > 60
        except OSError:
            return False
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False
    finally:
        os.close(fd)


def _clean_stages(target: Path) -> None:
    """Remove the staging folders of writers that died before their commit."""
    try:
        entries = list(target.iterdir())
    except OSError:
        return
    for p in entries:
        if p.name.startswith(_STAGE) and p.is_dir() and _stage_abandoned(p):
            shutil.rmtree(p, ignore_errors=True)


# --- transactions ----------------------------------------------------------------------------

_ACTIVE: dict[str, "FolderTransaction"] = {}
_ACTIVE_LOCK = threading.Lock()


def _key(path: Path) -> str:
    return os.path.normcase(os.path.abspath(path))


class FolderTransaction:
    """Write a folder as a whole: ``with FolderTransaction(DIR) as stage: write into stage``.

    The files written under ``stage`` (any depth) become the folder's content when the block
    ends without an exception; an exception discards them (the folder is unchanged). Inside
    the block, another transaction on the same folder (or on ``stage``) in this process joins
    this one: it writes into the same ``stage`` and commits nothing itself.

    Parameters
    ----------
    target : str or Path
        The output folder (created if absent).
    kind : str
        What the folder holds (``"run"``, ``"reproduction"``, ``"sweep"``), recorded in the
        manifest.
    update : bool
        Keep the current files and add or replace only those written (default False: the
        written files replace the whole content). A folder without a manifest stays without
        one: the files are moved into place one by one.
    ignore : tuple of str
        Names in ``target`` that belong to it without being part of the manifest (a sweep's
        live ``runs.sqlite``); they are neither removed nor reported.
    name : str
        The parameter's name in error messages (``"out"``).

    Attributes
    ----------
    stage : Path
        Where to write (set on entry).
    notes : list of str
        After the commit: what happened to the previous content (files removed, files kept
        that no manifest lists).
    removed : list of str
        After the commit: the files of the previous content that were removed.
    """

    def __init__(self, target, kind: str = "output", *, update: bool = False,
                 ignore: tuple = (), name: str = "out"):
        self.target = Path(target)
        self.kind, self.update, self.ignore, self.name = kind, update, tuple(ignore), name
        self.stage: Path | None = None
        self.notes: list[str] = []
        self.removed: list[str] = []
        self._outer: FolderTransaction | None = None
        self._owner_fd = None
        self._created = False
        self._base = None

    # -- entry --------------------------------------------------------------------------------
    def __enter__(self) -> Path:
        with _ACTIVE_LOCK:
            outer = _ACTIVE.get(_key(self.target))
        if outer is not None:
            self._outer = outer
            return outer.stage
        check_out_dir(self.target, self.name)
        recover(self.target)
        try:
            self._created = not self.target.exists()
            self.target.mkdir(parents=True, exist_ok=True)
            _clean_stages(self.target)
            stage = self.target / f"{_STAGE}{os.getpid()}-{uuid.uuid4().hex[:8]}"
            stage.mkdir()
        except OSError as exc:
            raise ParameterError(self.name, str(self.target),
                                 f"cannot be written: {exc.strerror or exc}") from None
        if fcntl is not None:
            self._owner_fd = os.open(stage / _OWNER, os.O_RDWR | os.O_CREAT, 0o600)
            fcntl.flock(self._owner_fd, fcntl.LOCK_EX)
        if self.update:
            self._base = read_manifest(self.target, self.name)
        self.stage = stage
        with _ACTIVE_LOCK:
            _ACTIVE[_key(self.target)] = self
            _ACTIVE[_key(stage)] = self
        return stage

    # -- exit ---------------------------------------------------------------------------------
    def __exit__(self, exc_type, exc, tb):
        if self._outer is not None:
            return False
        with _ACTIVE_LOCK:
            _ACTIVE.pop(_key(self.target), None)
            _ACTIVE.pop(_key(self.stage), None)
        try:
            if exc_type is None:
                self._commit()
        finally:
            if self._owner_fd is not None:
                os.close(self._owner_fd)
                self._owner_fd = None
            if self.stage.exists():
                shutil.rmtree(self.stage, ignore_errors=True)
            if exc_type is not None and self._created:
                with contextlib.suppress(OSError):
                    (self.target / _LOCK).unlink(missing_ok=True)
                    self.target.rmdir()
        return False

    def _commit(self) -> None:
        target, stage = self.target, self.stage
        if self.update and self._base is None:  # an unmanaged folder stays unmanaged
            for rel in list(_walk_files(stage)):
                dst = target / rel
                dst.parent.mkdir(parents=True, exist_ok=True)
                os.replace(stage / rel, dst)
            _fsync_dir(target)
            return
        # inside another transaction's staging folder, that one's commit makes it all durable
        durable = not _staged(target)
        with _locks(target, exclusive=True):
            if (target / _COMMIT).exists():
                _apply(target)
            current = None
            with contextlib.suppress(ParameterError):
                current = read_manifest(target)
            if self.update and _manifest_digest(current) != _manifest_digest(self._base):
                raise ParameterError(self.name, str(target), "changed while this command ran "
                                     "(another smcvs wrote it): run the command again")
            files, folders = {}, set()
            units = _units(stage)
            for rel in _walk_files(stage):
                if rel == MANIFEST:
                    continue
                if any(rel == f"{u}/{MANIFEST}" or rel.startswith(f"{u}/") for u in units):
                    continue  # nested folders: their own manifests cover their files
                size, digest = _sha256_file(stage / rel, durable)
                files[rel] = {"bytes": size, "sha256": digest}
            # nested folders: the outermost ones are listed here
            for u in sorted(units, key=lambda r: r.count("/")):
                if not any(u.startswith(f"{v}/") for v in folders):
                    folders.add(u)
                for rel in _walk_files(stage / u) if durable else ():  # make them durable
                    _sha256_file(stage / u / rel)
            if self.update and current is not None:
                files = {**current["files"], **files}
                folders |= set(current["folders"])
            manifest = {"format": FORMAT, "version": VERSION, "kind": self.kind,
                        "written_by": _version(),
                        "written_at": _dt.datetime.now(_dt.timezone.utc).isoformat(
                            timespec="seconds"),
                        "files": dict(sorted(files.items())), "folders": sorted(folders)}
            if not self.update:
                self._note_foreign(current, manifest)
            write_json(stage / MANIFEST, manifest)
            if durable:
                _sha256_file(stage / MANIFEST)
                for dirpath, _, _ in os.walk(stage):  # the entries the redo log needs
                    _fsync_dir(Path(dirpath))
            os.rename(stage, target / _COMMIT)  # the commit point
            if durable:
                _fsync_dir(target)
            if self._owner_fd is not None:  # held until here: no cleaner takes the stage
                os.close(self._owner_fd)
                self._owner_fd = None
            self.removed = _apply(target)
        if self.removed:
            shown = ", ".join(self.removed[:5]) + (" ..." if len(self.removed) > 5 else "")
            self.notes.insert(0, f"{display_path(target)}: removed {len(self.removed)} file(s) "
                                 f"of its previous content that this one does not have: {shown}")

    def _note_foreign(self, current: dict | None, new: dict) -> None:
        """Name the files in the folder that neither manifest lists (kept as they are)."""
        listed = set(new["files"]) | set(current["files"] if current else ())
        units = set(new["folders"]) | set(current["folders"] if current else ())
        foreign = []
        for rel in _walk_files(self.target):
            top = rel.split("/", 1)[0]
            if rel == MANIFEST or rel in listed or top in self.ignore or rel in self.ignore:
                continue
            if any(rel.startswith(f"{u}/") for u in units):
                continue
            foreign.append(rel)
        if foreign:
            shown = ", ".join(foreign[:5]) + (" ..." if len(foreign) > 5 else "")
            self.notes.append(f"{display_path(self.target)}: kept {len(foreign)} file(s) that "
                              f"no smcvs manifest lists (not part of this output): {shown}")


def folder_transaction(target, kind: str = "output", **options) -> FolderTransaction:
    """A :class:`FolderTransaction` on ``target`` (use it in a ``with`` statement).

    Parameters
    ----------
    target : str or Path
        The output folder.
    kind : str
        What it holds (``"run"``, ``"reproduction"``, ``"sweep"``).
    **options
        ``update``, ``ignore`` and ``name`` of :class:`FolderTransaction`.

    Returns
    -------
    FolderTransaction
        Entering it gives the staging folder to write into.
    """
    return FolderTransaction(target, kind, **options)


def write_folder(target, files: dict, kind: str = "output", **options) -> FolderTransaction:
    """Write ``files`` (``{relpath: bytes or str}``) as the content of ``target``.

    Parameters
    ----------
    target : str or Path
        The output folder.
    files : dict
        Relative path -> content (``str`` is written as UTF-8).
    kind : str
        What the folder holds.
    **options
        ``update``, ``ignore`` and ``name`` of :class:`FolderTransaction`.

    Returns
    -------
    FolderTransaction
        The committed transaction (its ``notes``).
    """
    txn = FolderTransaction(target, kind, **options)
    with txn as stage:
        for rel, data in files.items():
            write_bytes(stage / rel, data.encode("utf-8") if isinstance(data, str) else data)
    return txn


def _version() -> str:
    try:
        from . import __version__
        return f"smcvs {__version__}"
    except ImportError:  # pragma: no cover
        return "smcvs"


# --- reading ---------------------------------------------------------------------------------

def _in_stage(folder: Path) -> bool:
    with _ACTIVE_LOCK:
        keys = [k for k, t in _ACTIVE.items() if t.stage is not None and k == _key(t.stage)]
    f = _key(folder)
    return any(f == k or f.startswith(k + os.sep) for k in keys)


def read_files(folder, names, *, name: str = "dir", kinds=None, require_manifest: bool = True,
               what: str = "output folder") -> dict:
    """Read files of an output folder, each checked against the folder's manifest.

    A pending commit is finished first; the folder (and its managed ancestors) are share-locked
    while the files are read.

    Parameters
    ----------
    folder : str or Path
        The folder.
    names : iterable of str
        Relative paths of the files to read.
    name : str
        The parameter's name in error messages (``"run_dir"``, ``"dir"``).
    kinds : tuple of str, optional
        Accepted manifest kinds; default any.
    require_manifest : bool
        Refuse a folder without a manifest (default); with False such a folder is read as it
        is (nothing to check against).
    what : str
        What the folder should be, for the messages ("run folder").

    Returns
    -------
    dict
        ``{relpath: bytes}``, plus the key ``None`` -> the manifest (or ``None``).

    Raises
    ------
    ParameterError
        A file is missing, the manifest is missing (with ``require_manifest``) or unreadable,
        or a file's size or SHA-256 differs from the manifest's (a folder changed by hand or
        corrupted), or a file is not listed by the manifest.
    """
    folder = Path(folder)
    names = list(names)
    if _in_stage(folder) and not (folder / MANIFEST).exists():
        # our own transaction's files, not committed yet: nothing to check against
        return {**{n: _read_plain(folder, n, name) for n in names}, None: None}
    for _ in range(5):
        recover(folder)
        with _locks(folder, exclusive=False):
            if any((a / _COMMIT).exists() for a in [*_managed_ancestors(folder), folder]):
                continue  # a writer died after its commit point meanwhile: finish it first
            return _read_checked(folder, names, name, kinds, require_manifest, what)
    raise ParameterError(name, str(folder), "keeps changing while it is read")


def _read_checked(folder: Path, names, name, kinds, require_manifest, what) -> dict:
    manifest = read_manifest(folder, name)
    if manifest is None:
        if require_manifest:
            raise ParameterError(name, str(folder), f"has no {MANIFEST}: not a complete "
                                 f"smcvs {what} (a write that did not finish, or files "
                                 "copied by hand or from an older smcvs): write it again")
        return {**{n: _read_plain(folder, n, name) for n in names}, None: None}
    if kinds is not None and manifest.get("kind") not in kinds:
        raise ParameterError(name, str(folder), f"holds a {manifest.get('kind')!r} output, "
                             f"not a {what}")
    out = {None: manifest}
    for n in names:
        entry = manifest["files"].get(n)
        if entry is None:
            raise ParameterError(name, str(folder), f"{n} is not part of this {what} "
                                 f"(its {MANIFEST} does not list it)")
        data = _read_plain(folder, n, name)
        if len(data) != entry["bytes"] or hashlib.sha256(data).hexdigest() != entry["sha256"]:
            how = (f"{len(data)} bytes, {entry['bytes']} expected" if len(data) != entry["bytes"]
                   else "the same size, another SHA-256")
            raise ParameterError(name, str(folder), f"is inconsistent: {n} is not the file "
                                 f"its {MANIFEST} lists ({how}): changed or damaged since it "
                                 "was written; write it again")
        out[n] = data
    return out


def _read_plain(folder: Path, rel: str, name: str) -> bytes:
    path = folder / rel
    if path.is_symlink():
        raise ParameterError(name, str(folder), f"{rel} is a symbolic link, not a file")
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise ParameterError(name, str(folder), f"has no {rel}") from None
    except OSError as exc:
        raise ParameterError(name, str(folder), f"cannot read {rel}: "
                             f"{exc.strerror or exc}") from None


def verify_folder(folder, name: str = "dir") -> dict:
    """Check that every file (and nested folder) a manifest lists is there, unchanged.

    Parameters
    ----------
    folder : str or Path
        A folder written by a :class:`FolderTransaction`.
    name : str
        The parameter's name in error messages.

    Returns
    -------
    dict
        The manifest.

    Raises
    ------
    ParameterError
        If the folder has no manifest, or a file is missing or differs from it.
    """
    folder = Path(folder)
    got = read_files(folder, [], name=name)
    manifest = got[None]
    read_files(folder, list(manifest["files"]), name=name)
    for sub in manifest["folders"]:
        verify_folder(folder / sub, name)
    return manifest
