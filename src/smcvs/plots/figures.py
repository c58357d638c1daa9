"""Figures from stored results (signals dicts as saved by :mod:`smcvs.study.runner`).

Nothing here simulates: every function takes recorded arrays and writes a PNG.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .._io import save_figure  # noqa: E402
from .envelope import envelope  # noqa: E402

__all__ = ["run_figure", "path_figure", "difference_figure", "error_norm_figure",
           "error_norm_panels"]

_AXES = ("x", "y", "z")


#: fixed margins of the run figures (10 x 6.5 in; tight_layout's text measurement took 0.3 s
#: of a 2 s `smcvs run`)
_RUN_MARGINS = dict(left=0.075, right=0.985, bottom=0.085, top=0.9, wspace=0.3, hspace=0.32)


def _save(fig, path, tight: bool = True) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if tight:
        fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def run_figure(sig: dict, title: str, path, order: str = "acc",
               layout: str = "positioning") -> Path:
    """Figs. 3/4/7/8: translation and rotation errors, the integral of the command
    (joint speeds for 'acc' and 'vel', accelerations for 'jerk') and phi.

    The panels follow the paper: Figs. 3-4 (``layout='positioning'``) are a 2 x 2 grid of e_T,
    e_R, the integral of the command and phi; Figs. 7-8 (``layout='tracking'``) put the
    integral of the command on the left and the error e (all six components) and phi on the
    right.

    Parameters
    ----------
    sig : dict of str to ndarray
        A run's signals (``SimResult.arrays()``): ``t`` (N,) in s, ``e`` (N, 6) the PBVS
        error of eq. 58 (translation in m, drawn in mm; theta-u in rad), ``qd`` (N, 6) in
        rad/s or, for ``order='jerk'``, ``qdd`` (N, 6) in rad/s^2, and ``phi`` (N, 6).
    title : str
        Figure title, e.g. ``"Fig. 3 - positioning: smc-acc-pinv"``.
    path : str or path-like
        Where the PNG is written (parent directories are created).
    order : {'acc', 'vel', 'jerk'}, optional
        The controller's order: ``'jerk'`` draws the joint accelerations, the others (default
        ``'acc'``) the joint speeds.
    layout : {'positioning', 'tracking'}, optional
        The paper's panel layout: Figs. 3-4 (default) or Figs. 7-8.

    Returns
    -------
    pathlib.Path
        The written PNG.

    Raises
    ------
    ParameterError
        If ``layout`` is not one of the two.
    """
    t = sig["t"]
    # long runs are drawn as their min-max envelope (same band and peaks, ~10x faster)
    te, ye = envelope(t, sig["e"])
    tp, yp = envelope(t, sig["phi"])
    key, lab = ("qdd", r"$\ddot q$ (rad/s²)") if order == "jerk" else ("qd", r"$\dot q$ (rad/s)")
    if layout == "tracking":
        fig = plt.figure(figsize=(10, 6.5))
        grid = fig.add_gridspec(2, 2)
        left, top, bottom = (fig.add_subplot(grid[:, 0]), fig.add_subplot(grid[0, 1]),
                             fig.add_subplot(grid[1, 1]))
        tk, yk = envelope(t, sig[key])
        left.plot(tk, yk)
        left.set(title="joint " + ("accelerations" if order == "jerk" else "speeds"),
                 ylabel=lab, xlabel="t (s)")
        left.legend([f"q{i + 1}" for i in range(sig[key].shape[1])], fontsize=7, ncol=2)
        top.plot(te, ye)
        top.set(title="error e (m, rad)")
        top.legend(["x", "y", "z", "θu x", "θu y", "θu z"], fontsize=6, ncol=2)
        bottom.plot(tp, yp)
        bottom.set(title=r"constraint function $\phi$", xlabel="t (s)")
        fig.suptitle(title)
        fig.subplots_adjust(**_RUN_MARGINS)
        return _save(fig, path, tight=False)
    if layout != "positioning":
        from ..errors import ParameterError
        raise ParameterError("layout", layout, "must be 'positioning' or 'tracking'")
    fig, ax = plt.subplots(2, 2, figsize=(10, 6.5))
    ax[0, 0].plot(te, ye[:, :3] * 1e3)
    ax[0, 0].set(title="translation error $e_T$", ylabel="mm")
    ax[0, 0].legend(_AXES, fontsize=7)
    ax[0, 1].plot(te, ye[:, 3:])
    ax[0, 1].set(title="rotation error $e_R$ (θu)", ylabel="rad")
    ax[1, 0].plot(*envelope(t, sig[key]))
    ax[1, 0].set(title="joint " + ("accelerations" if order == "jerk" else "speeds"), ylabel=lab,
                 xlabel="t (s)")
    ax[1, 0].legend([f"q{i + 1}" for i in range(sig[key].shape[1])], fontsize=7, ncol=2)
    ax[1, 1].plot(tp, yp)
    ax[1, 1].set(title=r"constraint function $\phi$", xlabel="t (s)")
    fig.suptitle(title)
    fig.subplots_adjust(**_RUN_MARGINS)
    return _save(fig, path, tight=False)


def path_figure(paths: dict, title: str, path, target=None) -> Path:
    """Figs. 2/6: 3-D camera paths (``paths``: label -> (N, 3) positions), optional target path.

    Parameters
    ----------
    paths : dict of str to ndarray
        Legend label -> camera positions in the base frame F, shape (N, 3), in m; the start
        is marked with a circle and the end with a triangle.
    title : str
        Figure title.
    path : str or path-like
        Where the PNG is written (parent directories are created).
    target : ndarray, shape (M, 3), optional
        The desired camera path (m), drawn dashed; none by default.

    Returns
    -------
    pathlib.Path
        The written PNG.
    """
    fig = plt.figure(figsize=(6.5, 5.5))
    ax = fig.add_subplot(projection="3d")
    for label, P in paths.items():
        ax.plot(P[:, 0], P[:, 1], P[:, 2], label=label)
        ax.scatter(*P[0], marker="o", color="k")
        ax.scatter(*P[-1], marker="^", color="g")
    if target is not None:
        ax.plot(target[:, 0], target[:, 1], target[:, 2], "--", label="desired camera (target)")
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title=title)
    ax.legend(fontsize=7)
    return _save(fig, path)


def difference_figure(pairs: dict, title: str, path) -> Path:
    """Figs. 5/9: norms of SMC-minus-continuous differences.

    ``pairs``: label -> (t, series) with series the norm of the difference.

    Parameters
    ----------
    pairs : dict of str to tuple of 2 ndarrays
        Panel title -> ``(t, y)``: times (s) and the norm of an SMC-minus-continuous
        difference (e.g. of q' or e') at those times; one log-scale panel each.
    title : str
        Figure title.
    path : str or path-like
        Where the PNG is written (parent directories are created).

    Returns
    -------
    pathlib.Path
        The written PNG.
    """
    fig, ax = plt.subplots(len(pairs), 1, figsize=(8, 2.2 * len(pairs)), squeeze=False)
    for a, (label, (t, y)) in zip(ax[:, 0], pairs.items()):
        a.semilogy(*envelope(t, np.maximum(y, 1e-16)))
        a.set(title=label, xlabel="t (s)")
        a.grid(True, which="both", alpha=0.3)
    fig.suptitle(title)
    return _save(fig, path)


def error_norm_figure(series: dict, title: str, path) -> Path:
    """||e|| on a log scale, one line per controller (Figs. 10-12).

    Parameters
    ----------
    series : dict of str to tuple of 2 ndarrays
        Controller name -> ``(t, en)``: times (s) and the norm of the error e at those times
        (m and rad mixed, as in the paper); the y axis starts at 1e-7.
    title : str
        Figure title.
    path : str or path-like
        Where the PNG is written (parent directories are created).

    Returns
    -------
    pathlib.Path
        The written PNG.
    """
    fig, ax = plt.subplots(figsize=(8, 4))
    for label, (t, en) in series.items():
        ax.semilogy(*envelope(t, np.maximum(en, 1e-16)), label=label)
    ax.set_ylim(bottom=1e-7)
    ax.set(title=title, xlabel="t (s)", ylabel="||e||")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, path)


#: The paper's line styles of Figs. 10-12: continuous solid blue, J+ dashed magenta, J^T
#: dotted red.
_STYLE = {"continuous": ("-", "tab:blue"), "pinv": ("--", "m"), "transpose": (":", "r")}


def error_norm_panels(panels: dict, title: str, path) -> Path:
    """Draw Figs. 10-12: one panel per case, ``||e||`` on a log scale, in the paper's styles.

    Continuous laws solid blue, J+ SMCs dashed magenta, J^T SMCs dotted red; two panels a row.

    Parameters
    ----------
    panels : dict
        Case name (the panel title, e.g. ``"dh"`` or ``"jerk, all errors, Ts = 1 ms"``) ->
        ``{controller name: (t, ||e||)}`` with ``t`` in s and ``||e||`` the error norm at
        those times (arrays of equal length). The controller name picks the style.
    title : str
        Figure title.
    path : str or pathlib.Path
        PNG file to write (its folder is created).

    Returns
    -------
    pathlib.Path
        The written file.
    """
    n = len(panels)
    cols = 2 if n > 1 else 1
    rows = (n + cols - 1) // cols
    fig, ax = plt.subplots(rows, cols, figsize=(6 * cols, 2.6 * rows), squeeze=False)
    for a, (case, series) in zip(ax.flat, panels.items()):
        for label, (t, en) in series.items():
            kind = "continuous" if label.startswith("continuous") else label.rsplit("-", 1)[-1]
            style, colour = _STYLE.get(kind, ("-", None))
            a.semilogy(*envelope(t, np.maximum(en, 1e-16)), style, color=colour,
                       label=label)
        a.set_ylim(bottom=1e-7)  # e(0) = 0 exactly would squash the scale
        a.set(title=case, xlabel="t (s)", ylabel="||e||")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=6)
    for a in list(ax.flat)[n:]:
        a.set_visible(False)
    fig.suptitle(title)
    return _save(fig, path)
