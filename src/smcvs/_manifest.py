"""Folder manifests, locks and the commit/recovery steps of a folder transaction (see
:mod:`smcvs._io`: the transaction itself, the readers, and the module notes)."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import time
from pathlib import Path, PurePosixPath

from ._atomic_files import _STAGE, _fsync, _fsync_dir, _staged
from .errors import ParameterError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None

__all__ = ["MANIFEST", "read_manifest", "recover"]

#: Name of a folder's manifest (written last).
MANIFEST = "manifest.json"
FORMAT = "smcvs-folder"
VERSION = 1
_COMMIT = ".smcvs-commit"
_LOCK = ".smcvs-lock"
_OWNER = ".smcvs-owner"
_INTERNAL = (_STAGE, _COMMIT, _LOCK, _OWNER)
#: Longest wait for a lock held by another process (s).
LOCK_TIMEOUT = 60.0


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
