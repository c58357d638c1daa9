"""Crash-safe outputs: files that are never half-written, folders that are consistent as a whole.

Every file smcvs writes goes through this module. It holds the folder transactions and the
readers; the atomic files and output-path checks live in :mod:`smcvs._atomic_files`, the
manifests, locks and commit/recovery steps in :mod:`smcvs._manifest` (all re-exported here).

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
import os
import shutil
import threading
import uuid
from pathlib import Path

from ._atomic_files import (_STAGE, _atomic, _fsync_dir, _staged, _umask, atomic_path,  # noqa: F401
                            check_out_dir, check_out_file, display_path, save_figure, write_bytes,
                            write_json, write_npz, write_text)
from ._manifest import (_COMMIT, _LOCK, _OWNER, FORMAT, MANIFEST, VERSION, _apply,  # noqa: F401
                        _clean_stages, _locks, _managed_ancestors, _manifest_digest,
                        _sha256_file, _units, _walk_files, read_manifest, recover)
from .errors import ParameterError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None


__all__ = ["MANIFEST", "atomic_path", "write_bytes", "write_text", "write_json", "write_npz",
           "save_figure", "FolderTransaction", "folder_transaction", "write_folder",
           "read_manifest", "read_files", "verify_folder", "check_out_dir", "check_out_file", "display_path",
           "recover"]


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
