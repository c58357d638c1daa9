"""Figures of the torque-level runs (Sec. 7.4) and of the adaptive switching gain (Sec. 7.3).

Nothing here simulates: every function takes recorded arrays (``t``, ``e``, ``phi``, ``tau``,
``u_plus``, ``eps`` as stored in ``signals.npz`` by :mod:`smcvs.study.torque` and
:mod:`smcvs.study.adaptive`) and writes a PNG. Long signals are drawn as their min-max
:func:`~smcvs.plots.envelope.envelope` (the same band and peaks; the chattering torques of a
full-length run drawn sample by sample took about 1 s a figure). Figures are
:class:`matplotlib.figure.Figure` objects on an Agg canvas (no pyplot, no GUI).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .._io import save_figure
from .envelope import envelope

__all__ = ["torque_run_figure", "error_comparison_figure", "gain_history_figure"]

_XYZ = ("x", "y", "z")


def _figure(nrows, ncols, size):
    # fixed margins: a layout engine costs more than drawing these figures
    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.06, top=0.90, hspace=0.45, wspace=0.25)
    return fig, axes


def _save(fig, path, dpi: int = 110) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=dpi)
    return path


def _grid(ax):
    ax.grid(True, linestyle="--", linewidth=0.6, alpha=0.4)


def _zoom(t, width: float = 0.05):
    """Index window of the last ``width`` seconds."""
    t = np.asarray(t)
    return t >= (t[-1] - width) if len(t) else np.zeros(0, bool)


def torque_run_figure(arrays: dict, title: str, path, band: float | None = None) -> Path:
    """Errors, phi and torques of one torque-level run.

    Panels: translation error (mm), rotation error (mrad), phi with the band ``+-band``
    (e.g. ``2 Ts u+``), ``||phi||_inf`` (log), the joint torques and a zoom on the last 50 ms
    of the torques (the chattering).

    Parameters
    ----------
    arrays : dict
        ``t``, ``e`` (N, 6), ``phi`` (N, 6), ``tau`` (N, n).
    title : str
        Figure title.
    path : str or path-like
        Where the PNG is written (parent directories are created).
    band : float, optional
        Half-width of the expected chattering band of phi, drawn as dashed lines at
        ``+-band``; none by default.

    Returns
    -------
    pathlib.Path
        The written PNG.
    """
    t, e, phi, tau = (np.asarray(arrays[k]) for k in ("t", "e", "phi", "tau"))
    fig, ax = _figure(3, 2, (11, 9))
    ax[0, 0].plot(*envelope(t, e[:, :3] * 1e3))
    ax[0, 0].set(title=r"translation error $e_T$", ylabel="mm")
    ax[0, 0].legend(_XYZ, fontsize=7)
    ax[0, 1].plot(*envelope(t, e[:, 3:] * 1e3))
    ax[0, 1].set(title=r"rotation error $e_R$ ($\theta u$)", ylabel="mrad")
    ax[1, 0].plot(*envelope(t, phi), linewidth=0.6)
    ax[1, 0].set(title=r"constraint function $\phi$")
    pn = np.abs(phi).max(axis=1) if len(phi) else np.zeros(0)
    ax[1, 1].semilogy(*envelope(t, np.maximum(pn, 1e-7)), linewidth=0.6,
                      label=r"$\|\phi\|_\infty$")
    if band is not None:
        for a in (ax[1, 0],):
            a.axhline(band, color="k", linestyle="--", linewidth=0.8)
            a.axhline(-band, color="k", linestyle="--", linewidth=0.8)
        ax[1, 1].axhline(band, color="k", linestyle="--", linewidth=0.8,
                         label=f"band {band:.3g}")
    ax[1, 1].legend(fontsize=7)
    ax[1, 1].set(title=r"$\|\phi\|_\infty$")
    ax[2, 0].plot(*envelope(t, tau), linewidth=0.5)
    ax[2, 0].set(title=r"joint torques $\tau$", ylabel="N m", xlabel="t (s)")
    ax[2, 0].legend([f"q{i + 1}" for i in range(tau.shape[1])], fontsize=7, ncol=3)
    z = _zoom(t)
    ax[2, 1].step(t[z], tau[z], where="post", linewidth=0.7)
    ax[2, 1].set(title="torques, last 50 ms (zero-order hold)", ylabel="N m", xlabel="t (s)")
    for a in ax.ravel():
        _grid(a)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def error_comparison_figure(runs: dict, title: str, path) -> Path:
    """``||e||`` (log) and ``max_j |tau_j|`` over a sliding 50 ms window for several runs.

    Parameters
    ----------
    runs : dict
        label -> ``{"t", "e", "tau"?}``: times (s), the task error e (N, 6), and optionally
        the joint torques (N, n) in N m.
    title : str
        Figure title.
    path : str or path-like
        Where the PNG is written (parent directories are created).

    Returns
    -------
    pathlib.Path
        The written PNG.
    """
    fig, ax = _figure(2, 1, (9, 7))
    for label, a in runs.items():
        t = np.asarray(a["t"])
        ax[0, 0].semilogy(*envelope(t, np.maximum(np.linalg.norm(a["e"], axis=1), 1e-7)),
                          linewidth=0.8,
                          label=label)
        if "tau" in a and len(t):
            tau = np.abs(np.asarray(a["tau"])).max(axis=1)
            w = max(1, int(round(0.05 / max(t[1] - t[0], 1e-9)))) if len(t) > 1 else 1
            env = np.array([tau[max(0, i - w):i + 1].max() for i in range(0, len(t), w)])
            ax[1, 0].plot(t[::w][:len(env)], env, linewidth=0.8, label=label)
    ax[0, 0].set(title=r"$\|e\|$ (m and rad mixed, as Figs. 10-12)", ylabel=r"$\|e\|$")
    ax[1, 0].set(title=r"$\max_j |\tau_j|$ over 50 ms windows", ylabel="N m", xlabel="t (s)")
    for a in ax.ravel():
        _grid(a)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def gain_history_figure(runs: dict, title: str, path) -> Path:
    """The switching gain's time history and ``||phi||_inf`` against the adaptive band.

    Parameters
    ----------
    runs : dict
        label -> ``{"t", "phi", "u_plus", "eps"?, "need"?}`` (a fixed-gain run has a constant
        ``u_plus`` and no ``eps``; ``need`` is the post-hoc ``|L_f phi|`` of
        :func:`smcvs.study.adaptive.needed_gain`).
    title : str
        Figure title.
    path : str or path-like
        Where the PNG is written (parent directories are created).

    Returns
    -------
    pathlib.Path
        The written PNG.
    """
    fig, ax = _figure(3, 1, (9, 9.5))
    for label, a in runs.items():
        t, phi, u = np.asarray(a["t"]), np.asarray(a["phi"]), np.asarray(a["u_plus"])
        pn = np.abs(phi).max(axis=1)
        line, = ax[0, 0].plot(*envelope(t, u[:len(t)]), linewidth=0.9, label=label)
        if "need" in a:
            need = np.asarray(a["need"])
            ax[0, 0].plot(*envelope(t[:len(need)], need), linewidth=0.4, alpha=0.6,
                          color=line.get_color(),
                          label=rf"needed $|L_f\phi|$ (post hoc) {label}")
        ax[1, 0].semilogy(*envelope(t, np.maximum(pn, 1e-7)), linewidth=0.5,
                          color=line.get_color(), label=rf"$\|\phi\|_\infty$ {label}")
        z = _zoom(t)
        ax[2, 0].step(t[z], pn[z], where="post", linewidth=0.8, color=line.get_color(),
                      label=label)
        if "eps" in a:
            eps = np.asarray(a["eps"])[:len(t)]
            ax[1, 0].semilogy(*envelope(t, eps), "--", linewidth=0.8, color=line.get_color(),
                              label=rf"$\varepsilon(t) = 4u^+T_s$ {label}")
            ax[2, 0].step(t[z], eps[z], "--", where="post", linewidth=0.8,
                          color=line.get_color())
    ax[0, 0].set(title=r"switching gain $u^+(t)$", ylabel=r"$u^+$")
    ax[1, 0].set(title=r"$\|\phi\|_\infty = \max_i|\phi_i|$")
    ax[2, 0].set(title=r"$\|\phi\|_\infty$, last 50 ms", xlabel="t (s)")
    for a in ax.ravel():
        _grid(a)
        a.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)
