"""Draw figures in a second process that imports Matplotlib while the caller simulates.

A short ``smcvs run`` spends about as long importing Matplotlib and warming its fonts as
simulating (about 0.5 s each on the 2-core reference machine). :class:`FigureProcess` forks a
child before the simulation starts; the child imports the figure module and renders a tiny
warm-up figure (fonts, the Agg canvas) while the parent loads the compiled kernels and runs,
then draws what the parent sends it. The parent waits for each figure's answer, so a figure's
file exists (or its error is raised) when :meth:`FigureProcess.draw` returns, exactly as when
drawn in-process.

Off Linux (no ``fork`` on Windows; on macOS a forked child must not use the system's
Accelerate BLAS or Objective-C frameworks), with ``SMCVS_INLINE_FIGURES=1`` in the
environment, or when the child is gone, the figures are drawn in the calling process: the
same files, only later. Nothing is drawn twice and no error is swallowed: an exception in the
child comes back as :class:`FigureError` with the child's traceback.
"""

from __future__ import annotations

import importlib
import multiprocessing
import os
import sys
import traceback

from ..errors import SmcvsError

__all__ = ["FigureProcess", "FigureError"]


class FigureError(SmcvsError, RuntimeError):
    """A figure failed in the figure process (the message carries its traceback)."""


def _call(module: str, name: str, args, kwargs):
    return getattr(importlib.import_module(module), name)(*args, **kwargs)


def _warm_up():
    import io

    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    fig = Figure(figsize=(1, 1), dpi=20)
    ax = fig.add_subplot()
    ax.plot([0, 1], [0, 1])
    # a mathtext label and a legend: their parser and layout are built here, while the parent
    # still simulates, instead of in the first figure (about 50 ms of a run's figure)
    ax.set_title(r"warm-up $\dot q\ \phi$")
    ax.legend(["q1"], fontsize=7)
    fig.savefig(io.BytesIO(), format="png")


def _serve(conn, modules) -> None:  # the child: import, warm up, then draw on request
    try:
        for m in modules:
            importlib.import_module(m)
        _warm_up()
    except Exception:  # noqa: BLE001 - reported with the first request
        failure = traceback.format_exc()
    else:
        failure = None
    while True:
        try:
            job = conn.recv()
        except EOFError:
            return
        if job is None:
            return
        if failure is not None:
            conn.send((False, failure))
            continue
        try:
            out = _call(*job)
        except Exception:  # noqa: BLE001 - sent back to the parent, raised there
            conn.send((False, traceback.format_exc()))
        else:
            conn.send((True, out))


class FigureProcess:
    """A forked figure process (see the module notes); use as a context manager.

    Parameters
    ----------
    modules : sequence of str
        Modules the child imports at once (e.g. ``["smcvs.plots.figures"]``).
    enabled : bool, optional
        False: draw in the calling process (the fallback). Default True.
    """

    def __init__(self, modules=("smcvs.plots.figures",), enabled: bool = True):
        self._conn = self._proc = None
        if not enabled or os.environ.get("SMCVS_INLINE_FIGURES") == "1" \
                or not sys.platform.startswith("linux"):
            return
        try:
            ctx = multiprocessing.get_context("fork")
        except ValueError:  # no fork on this platform
            return
        parent, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, tuple(modules)), daemon=True,
                                 name="smcvs-figures")
        self._proc.start()
        child.close()
        self._conn = parent

    @property
    def forked(self) -> bool:
        """Whether a child process draws (else the caller does)."""
        return self._proc is not None

    def draw(self, module: str, name: str, *args, **kwargs):
        """Call ``module.name(*args, **kwargs)`` in the figure process and wait for it.

        Parameters
        ----------
        module, name : str
            The figure function, e.g. ``"smcvs.plots.figures"``, ``"run_figure"``.
        *args, **kwargs
            Its arguments (picklable: arrays, strings, paths).

        Returns
        -------
        object
            What the function returned.

        Raises
        ------
        FigureError
            When the function raised in the child (its traceback in the message).
        """
        job = (module, name, args, kwargs)
        if self._conn is not None:
            try:
                self._conn.send(job)
                ok, out = self._conn.recv()
            except (EOFError, OSError, BrokenPipeError):  # the child is gone: draw here
                self.close()
            else:
                if not ok:
                    raise FigureError(f"{module}.{name} failed in the figure process:\n{out}")
                return out
        return _call(*job)

    def close(self) -> None:
        """Stop the child (idempotent)."""
        conn, proc = self._conn, self._proc
        self._conn = self._proc = None
        if conn is not None:
            try:
                conn.send(None)
            except (OSError, BrokenPipeError):
                pass
            conn.close()
        if proc is not None:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.terminate()
                proc.join()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
