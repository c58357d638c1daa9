"""The software a run was made with: the installed versions of smcvs's runtime dependencies.

A reproduction stores :func:`installed_versions` beside its numbers, so that a reference can be
compared with another machine's run knowing whether the two used the same NumPy, OpenCV, ...
In a checkout, ``requirements/run.txt`` pins the versions ``python3 dev.py reproduce`` installs
(:func:`read_lock`); :func:`lock_differences` names the packages installed otherwise.
"""

from __future__ import annotations

import re
from importlib import metadata
from pathlib import Path

from packaging.requirements import Requirement

__all__ = ["RUN_LOCK", "canonical_name", "runtime_closure", "installed_versions", "read_lock",
           "lock_differences"]

#: The runtime lock file of a source checkout (absent from an installed wheel).
RUN_LOCK = Path(__file__).resolve().parents[2] / "requirements" / "run.txt"


def canonical_name(name: str) -> str:
    """A distribution name in its normal form (PEP 503: lower case, runs of ``-_.`` as ``-``).

    Parameters
    ----------
    name : str
        A distribution name as written anywhere (``Jinja2``, ``opencv_python_headless``).

    Returns
    -------
    str
        The normalised name (``jinja2``, ``opencv-python-headless``).
    """
    return re.sub(r"[-_.]+", "-", name).lower()


def runtime_closure(dist: str = "smcvs") -> list[str]:
    """The distributions ``dist`` needs at run time, directly or through others (not ``dist``).

    Follows the installed metadata's ``Requires-Dist`` recursively, with the extras each
    requirement asks for (``dask[distributed]`` brings ``distributed``) and the environment
    markers evaluated for this interpreter; ``dist``'s own extras (``smcvs[test]``) are left out.

    Parameters
    ----------
    dist : str, optional
        The distribution whose dependencies are followed, default ``"smcvs"``.

    Returns
    -------
    list of str
        Canonical names (:func:`canonical_name`), sorted; a required distribution that is not
        installed is listed too (and followed no further).

    Raises
    ------
    importlib.metadata.PackageNotFoundError
        If ``dist`` itself is not installed.
    """
    root = canonical_name(dist)
    seen: dict[str, set] = {}
    todo = [(root, frozenset())]
    while todo:
        name, extras = todo.pop()
        try:
            requires = metadata.distribution(name).requires or []
        except metadata.PackageNotFoundError:
            if name == root:
                raise
            continue
        for spec in requires:
            req = Requirement(spec)
            if req.marker is not None and not any(
                    req.marker.evaluate({"extra": e}) for e in (extras or {""})):
                continue
            key = canonical_name(req.name)
            new = set(req.extras) - seen.get(key, set())
            if key not in seen or new:
                seen.setdefault(key, set()).update(req.extras)
                todo.append((key, frozenset(seen[key])))
    seen.pop(root, None)
    return sorted(seen)


def installed_versions(names=None) -> dict:
    """Installed version of each distribution (``"not installed"`` for a missing one).

    Parameters
    ----------
    names : iterable of str, optional
        Distribution names; default smcvs and its :func:`runtime_closure`.

    Returns
    -------
    dict
        ``{canonical name: version}``, smcvs first when included, the others sorted.
    """
    if names is None:
        names = ["smcvs", *runtime_closure()]
    out = {}
    for name in sorted({canonical_name(n) for n in names}, key=lambda n: (n != "smcvs", n)):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def read_lock(path=RUN_LOCK) -> dict:
    """The exact pins ``name==version`` of a lock file (comments and blank lines skipped).

    Parameters
    ----------
    path : str or pathlib.Path, optional
        The lock file, default :data:`RUN_LOCK`.

    Returns
    -------
    dict
        ``{canonical name: version}``.

    Raises
    ------
    ValueError
        If a line is not an exact ``name==version`` pin.
    OSError
        If the file cannot be read.
    """
    pins = {}
    for k, line in enumerate(Path(path).read_text(encoding="utf-8").splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        m = re.fullmatch(r"([A-Za-z0-9][A-Za-z0-9._-]*)==([^=\s;]+)", line)
        if m is None:
            raise ValueError(f"{path}:{k}: {line!r} is not an exact pin name==version")
        pins[canonical_name(m.group(1))] = m.group(2)
    return pins


def lock_differences(installed: dict, lock: dict) -> dict:
    """The packages of ``lock`` installed in another version (or not at all).

    Parameters
    ----------
    installed : dict
        ``{name: version}``, e.g. from :func:`installed_versions`.
    lock : dict
        ``{name: version}``, e.g. from :func:`read_lock`.

    Returns
    -------
    dict
        ``{name: {"locked": version, "installed": version or "not installed"}}`` for each
        differing package; empty when the installation matches the lock.
    """
    have = {canonical_name(k): v for k, v in installed.items()}
    return {name: {"locked": v, "installed": have.get(name, "not installed")}
            for name, v in sorted(lock.items()) if have.get(name) != v}
