"""Numba's on-disk cache of the fast path's kernels, kept in step with every source they use.

Numba keys a cached kernel on its own source file only: a change to a shared formula
(``SHARED_FORMULAS`` of :mod:`smcvs.sim._fast_kernels`, compiled from the reference path) or to
another kernel module would leave the kernels compiled with the old code. The digest of all of
them is kept beside the cache, and the kernels' cache indexes are emptied when it changes (they
then compile once again).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

__all__ = ["sources_digest", "flush_stale_cache"]


def sources_digest(kernels) -> str:
    """SHA-256 of the kernels' sources: the code (bytecode and constants) of
    ``kernels.SHARED_FORMULAS`` and the text of ``kernels`` and of ``kernels._MODULES``."""
    h = hashlib.sha256()
    for f in kernels.SHARED_FORMULAS:
        h.update(f.__code__.co_code)
        h.update(repr(f.__code__.co_consts).encode())
    for mod in kernels._MODULES + (kernels,):
        h.update(Path(mod.__file__).read_bytes())
    return h.hexdigest()


def flush_stale_cache(kernels) -> None:
    """Empty the cache indexes of every compiled function of ``kernels`` and of its
    ``_MODULES`` when :func:`sources_digest` differs from the one stored beside the cache."""
    dispatchers = [f for m in kernels._MODULES + (kernels,) for f in vars(m).values()]
    dispatchers = [f for f in dispatchers if hasattr(f, "_cache") and hasattr(f, "py_func")]
    try:
        name = kernels.__name__.rsplit(".", 1)[-1]  # one stamp a kernel module
        stamp = Path(kernels.run_one._cache.cache_path) / f"{name}.sources.sha256"
        digest = sources_digest(kernels)
        if stamp.exists() and stamp.read_text() == digest:
            return
        for f in dispatchers:
            f._cache.flush()
        stamp.write_text(digest)
    except (AttributeError, OSError):  # no cache (or not writable): nothing stale to keep
        pass
