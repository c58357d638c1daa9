"""What a worker process executes for one run of a sweep.

This module is all a worker (local process or Dask worker) needs: it imports the run function
by its dotted path, calls it, and turns the outcome into a plain result dict. It imports only
the standard library, so shipping it to a cluster costs nothing beyond having ``smcvs`` (and
the module of the run function) installed on the workers.

The run function contract
-------------------------
``run_one(params: dict) -> Mapping[str, scalar]``: ``params`` is a run's parameter dict (see
:mod:`smcvs.study.spec`); the result maps metric names to ``int``, ``float`` (NaN and inf are
kept), ``bool``, ``str`` or ``None``; NumPy scalars are accepted and converted. A run *fails* by
raising any :class:`Exception` (for a diverged simulation or one that left the workspace, raise
:class:`~smcvs.errors.SimulationError` with a short message): the failure is recorded with the
reason ``"<ExceptionType>: <message>"`` and the sweep goes on. The function must be a pure
function of ``params`` (seeded by ``params["seed"]``) so that reruns give the same table.
"""

from __future__ import annotations

import importlib
import os
import socket
import time
from typing import Callable, Mapping

__all__ = ["resolve", "execute"]

#: Longest failure reason kept (characters).
MAX_REASON = 500


def resolve(path: str) -> Callable:
    """Import and return the function named ``"package.module:function"``.

    Parameters
    ----------
    path : str
        Dotted module path and function name separated by a colon, e.g.
        ``"smcvs.study.runner:run_one"``.

    Returns
    -------
    callable
        The function.

    Raises
    ------
    ImportError, AttributeError
        When the module or the function does not exist.
    TypeError
        When the name exists but is not callable.
    """
    module_name, _, func_name = path.partition(":")
    func = getattr(importlib.import_module(module_name), func_name)
    if not callable(func):
        raise TypeError(f"{path} is not callable")
    return func


def execute(run_function: str, params: dict) -> dict:
    """Run ``run_function(params)`` and return the outcome as a plain dict.

    Parameters
    ----------
    run_function : str
        ``"package.module:function"`` of the run function (see the module notes for its
        contract), imported with :func:`resolve` in the worker.
    params : dict
        One run's parameters (``params`` of a :class:`smcvs.study.spec.Run`), passed unchanged.

    Returns
    -------
    dict
        ``status`` (``"ok"`` or ``"failed"``), ``reason`` (``None`` or the failure), ``metrics``
        (dict), ``elapsed`` (seconds in the run function) and ``worker`` (``host:pid``).

    Notes
    -----
    Only exceptions raised *by the run function* become failed runs. Failing to import the run
    function propagates: it is a broken installation, not a result, and must not be stored.
    """
    func = resolve(run_function)
    start = time.perf_counter()
    try:
        metrics, status, reason = _clean(func(params)), "ok", None
    except Exception as exc:  # the run failed: record it, the sweep goes on
        metrics, status = {}, "failed"
        reason = f"{type(exc).__name__}: {exc}"[:MAX_REASON]
    return {"status": status, "reason": reason, "metrics": metrics,
            "elapsed": time.perf_counter() - start,
            "worker": f"{socket.gethostname()}:{os.getpid()}"}


def _clean(result) -> dict:
    """Check the run function's result and convert it to JSON-ready scalars."""
    if not isinstance(result, Mapping):
        raise TypeError(f"run function returned {type(result).__name__}, not a mapping of "
                        "metrics")
    out = {}
    for key, value in result.items():
        if not isinstance(key, str) or not key:
            raise TypeError(f"metric name {key!r} is not a non-empty string")
        if hasattr(value, "item") and getattr(value, "shape", None) == ():
            value = value.item()  # NumPy scalar
        if value is not None and not isinstance(value, (bool, int, float, str)):
            raise TypeError(f"metric {key!r} is a {type(value).__name__}, not a scalar")
        out[key] = value
    return dict(sorted(out.items()))
