"""Figures of the Lecture 6 sliding-mode examples, drawn from stored results.

Nothing here simulates: every function reads a :class:`smcvs.study.lecture_result.LectureResult`
(fresh, or read back with ``LectureResult.load``). Figures are plain
:class:`matplotlib.figure.Figure` objects on an Agg canvas (no pyplot, no GUI).

Sign convention: tracking errors are the lecture's ``y~ = y_d - y``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .._io import save_figure
from ..errors import ParameterError

__all__ = ["draw_phase_portrait", "figures", "save_figures"]


def _figure(nrows: int = 1, ncols: int = 1, size=(6.4, 4.8)):
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def _grid(ax):
    ax.grid(True, color="black", linestyle="--", linewidth=1.0, alpha=0.3)


def draw_phase_portrait(ax, pp, title: str | None = None, surface_slope: float | None = None,
                        labels=(r"$x_1$", r"$x_2$")):
    """Draw a :class:`~smcvs.sim.phase_portrait.PhasePortrait` on ``ax``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes to draw on; limits are set to the portrait's box.
    pp : PhasePortrait
        Field on a grid and trajectories.
    title : str, optional
        Axes title; none by default.
    surface_slope : float, optional
        Draw the sliding line ``x2 = -surface_slope * x1`` (s = 0).
    labels : tuple of str, optional
        Labels of the x and y axes. Default ``("$x_1$", "$x_2$")``.
    """
    a, b = pp.x_range
    speed = np.hypot(pp.U, pp.V)
    ax.streamplot(pp.x, pp.y, pp.U, pp.V, color=speed, cmap="Greys", density=1.0,
                  linewidth=0.6, arrowsize=0.8)
    for tr in pp.trajectories:
        ax.plot(tr[:, 0], tr[:, 1], linewidth=1.2)
    ax.plot(pp.initial_conditions[:, 0], pp.initial_conditions[:, 1], "k.", markersize=4)
    if surface_slope is not None:
        xs = np.array([-a, a])
        ax.plot(xs, -surface_slope * xs, "k--", linewidth=1.0, label="s = 0")
        ax.legend(loc="upper right", fontsize=8)
    ax.set_xlim(-a, a)
    ax.set_ylim(-b, b)
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    if title:
        ax.set_title(title, fontsize=10)
    _grid(ax)


def _rotation(res) -> dict:
    out = {}
    k = res.params["k"]
    for i, case in enumerate(res.summary["cases"]):
        fig, ax = _figure()
        title = (rf"$\ddot\varphi = -\mathrm{{sign}}({k:g}\varphi + \dot\varphi) + \delta$, "
                 rf"$\delta = {case['delta']:g}$: {case['n_converged']}/"
                 rf"{case['n_trajectories']} converge")
        draw_phase_portrait(ax[0, 0], res.portrait(f"d{i}_"), title, surface_slope=k,
                            labels=(r"$\varphi$ (rad)", r"$\dot\varphi$ (rad/s)"))
        out[f"rotation_delta_{case['delta']:g}"] = fig
    return out


def _second_order(res) -> dict:
    p = res.params
    fig, ax = _figure()
    draw_phase_portrait(ax[0, 0], res.portrait("portrait_"),
                        rf"$\ddot y + a\dot y^2\cos 3y = u$, $a = {p['a_true']:g}$, "
                        rf"$k = {p['k']:g}$, $\lambda = {p['lam']:g}$",
                        surface_slope=p["lam"], labels=(r"$y$", r"$\dot y$"))
    out = {"second_order_portrait": fig}
    fig, ax = _figure(1, 3, size=(12, 3.8))
    for name, lab in (("constant", rf"$a = {p['a_true']:g}$"),
                      ("varying", rf"$a(t) = {p['a_hat']:g} + {p['a_amp']:g}"
                                  rf"\sin {p['a_freq']:g}t$")):
        t, x, u = (res.arrays[f"{name}_{k}"] for k in ("t", "x", "u"))
        ax[0, 0].plot(x[:, 0], x[:, 1], label=lab)
        ax[0, 1].plot(t, x[:, 0], label=lab)
        ax[0, 2].plot(t, u, label=lab, linewidth=0.8)
    ax[0, 0].set(xlabel=r"$y$", ylabel=r"$\dot y$", title="trajectory from (1, 1)")
    ax[0, 1].set(xlabel=r"Time $t$ (s)", ylabel=r"Output $y$")
    ax[0, 2].set(xlabel=r"Time $t$ (s)", ylabel=r"Control $u$")
    for a in ax[0]:
        _grid(a)
        a.legend(fontsize=8)
    out["second_order_trajectory"] = fig
    return out


def _underwater(res) -> dict:
    A, p, S = res.arrays, res.params, res.summary
    t = A["switching_t"]
    yd = np.sin(t)
    out = {}
    fig, ax = _figure()
    ax[0, 0].plot(t, A["switching_x"][:, 0], label="switching")
    ax[0, 0].plot(t, A["boundary_x"][:, 0], label=rf"boundary layer $\Phi = {p['Phi']:g}$")
    ax[0, 0].plot(t, yd, "k--", label=r"$y_d = \sin t$")
    ax[0, 0].set(xlim=(t[0], t[-1]), xlabel=r"Time $t$ (s)", ylabel=r"Output $y$")
    ax[0, 0].legend(fontsize=8)
    _grid(ax[0, 0])
    out["underwater_tracking"] = fig

    fig, ax = _figure()
    ax[0, 0].plot(A["switching_e"], A["switching_de"], label="switching", linewidth=0.8)
    ax[0, 0].plot(A["boundary_e"], A["boundary_de"], label="boundary layer", linewidth=0.8)
    ax[0, 0].set(xlabel=r"$\tilde y = y_d - y$", ylabel=r"$\dot{\tilde y}$",
                 title="tracking error phase plane")
    ax[0, 0].legend(fontsize=8)
    _grid(ax[0, 0])
    out["underwater_error_phase"] = fig

    fig, ax = _figure(2, 1, size=(6.4, 6.4))
    for a in ax[:, 0]:
        a.plot(t, A["switching_u"], label="switching", linewidth=0.6)
        a.plot(t, A["boundary_u"], label="boundary layer", linewidth=1.0)
        a.set(xlabel=r"Time $t$ (s)", ylabel=r"Control $u$ (N)")
        _grid(a)
    ax[0, 0].set_xlim(t[0], t[-1])
    ax[0, 0].legend(fontsize=8)
    z0 = min(5.0, t[-1] - 0.2)
    ax[1, 0].set_xlim(z0, z0 + 0.1)
    ax[1, 0].set_title(f"zoom: {S['switching'].get('switching_sign_changes_after_reach')} "
                       "switching sign changes after reaching", fontsize=9)
    out["underwater_control"] = fig

    fig, ax = _figure(2, 1, size=(6.4, 6.4))
    eps = p["Phi"] / p["lam"]
    ax[0, 0].semilogy(t, np.abs(A["switching_e"]) + 1e-12, label="switching", linewidth=0.6)
    ax[0, 0].semilogy(t, np.abs(A["boundary_e"]) + 1e-12, label="boundary layer")
    ax[0, 0].axhline(eps, color="k", linestyle="--",
                     label=rf"$\Phi/\lambda^{{n-1}} = {eps:g}$")
    ax[0, 0].set(xlabel=r"Time $t$ (s)", ylabel=r"$|\tilde y|$")
    ax[0, 0].legend(fontsize=8)
    ax[1, 0].plot(t, A["switching_s"], label="switching", linewidth=0.6)
    ax[1, 0].plot(t, A["boundary_s"], label="boundary layer")
    for sg in (-1, 1):
        ax[1, 0].axhline(sg * p["Phi"], color="k", linestyle="--")
    ax[1, 0].set(xlabel=r"Time $t$ (s)", ylabel=r"$s$", ylim=(-3 * p["Phi"], 3 * p["Phi"]))
    ax[1, 0].legend(fontsize=8)
    for a in ax[:, 0]:
        _grid(a)
    out["underwater_precision"] = fig
    return out


def _gain_bound(res) -> dict:
    A, S = res.arrays, res.summary
    fig, ax = _figure()
    t = A["t"]
    for key, lab in (("k_printed", r"printed $(H/h_{min})(\eta + F + H|\hat u|)$"),
                     ("k_derived", r"derived $(\hat h/h_{min})(\eta + F + H|\hat u|)$"),
                     ("k_true", r"true params $(\hat h/h)(\eta + |\tilde f| + |\tilde h||\hat u|)$"),
                     ("k_exact", r"exact $(\hat h/h)(\eta + |\tilde f + \tilde h\hat u|)$")):
        ax[0, 0].semilogy(t, A[key], label=lab, linewidth=1.0)
    ax[0, 0].axhline(S["k"], color="k", linestyle="--", label=f"k = {S['k']:g} (lecture)")
    ax[0, 0].set(xlabel=r"Time $t$ (s)", ylabel="sliding gain", xlim=(t[0], t[-1]),
                 title="gain bounds along the underwater trajectory")
    ax[0, 0].legend(fontsize=7)
    _grid(ax[0, 0])
    return {"gain_bound": fig}


def _arm_error_and_torque(res, stem: str, joint: int, floor: float, zoom_title: str) -> dict:
    """The error-norm / gain-requirement figure and the torque figure of a robust
    inverse-dynamics result (``two-link``, ``kr6``): ``{stem_error, stem_torque}``."""
    A, S = res.arrays, res.summary
    out = {}
    t = A["smoothed_t"]
    fig, ax = _figure(2, 1, size=(6.4, 6.4))
    for name in ("switching", "smoothed", "computed_torque"):
        ax[0, 0].semilogy(A[f"{name}_t"], np.maximum(np.linalg.norm(A[f"{name}_e"], axis=1), floor),
                          label=name.replace("_", " "), linewidth=0.8)
    ax[0, 0].axhline(S["err_bound"], color="k", linestyle="--",
                     label=rf"$\epsilon/\lambda_{{min}} = {S['err_bound']:g}$")
    ax[0, 0].set(xlabel=r"Time $t$ (s)", ylabel=r"$\|\tilde q\|$ (rad)")
    ax[0, 0].legend(fontsize=8)
    ax[1, 0].plot(A["rho_required_t"], A["rho_required"], label=r"required $\rho$")
    ax[1, 0].axhline(S["smoothed"]["rho"], color="k", linestyle="--", label=r"$\rho$ used")
    ax[1, 0].set(xlabel=r"Time $t$ (s)", ylabel=r"$(\|w\| + \eta)/\lambda_{min}(B)$")
    ax[1, 0].legend(fontsize=8)
    for a in ax[:, 0]:
        _grid(a)
    out[f"{stem}_error"] = fig

    fig, ax = _figure(2, 1, size=(6.4, 6.4))
    for a in ax[:, 0]:
        for name in ("switching", "smoothed"):
            a.plot(A[f"{name}_t"], A[f"{name}_u"][:, joint], label=rf"$u_{joint + 1}$ {name}",
                   linewidth=0.7)
        a.set(xlabel=r"Time $t$ (s)", ylabel="torque (N m)")
        _grid(a)
    ax[0, 0].legend(fontsize=8)
    z0 = min(3.0, t[-1] - 0.2)
    ax[1, 0].set_xlim(z0, z0 + 0.1)
    ax[1, 0].set_title(zoom_title, fontsize=9)
    out[f"{stem}_torque"] = fig
    return out


def _two_link(res) -> dict:
    A = res.arrays
    t = A["smoothed_t"]
    fig, ax = _figure()
    for i in range(2):
        ax[0, 0].plot(t, A["smoothed_x"][:, i], label=rf"$q_{i + 1}$ (smoothed)")
        ax[0, 0].plot(t, A["q_desired"][:, i], "k--", linewidth=0.8)
    ax[0, 0].set(xlabel=r"Time $t$ (s)", ylabel="joint angle (rad)", xlim=(t[0], t[-1]),
                 title="two-link arm, robust inverse dynamics (dashed: desired)")
    ax[0, 0].legend(fontsize=8)
    _grid(ax[0, 0])
    return {"two_link_tracking": fig, **_arm_error_and_torque(
        res, "two_link", 0, 1e-12, "zoom: chattering of the switching law")}


def _kr6(res) -> dict:
    A = res.arrays
    t = A["smoothed_t"]
    n = A["q_desired"].shape[1]
    fig, ax = _figure(2, 1, size=(7.5, 6.4))
    for i in range(n):
        line, = ax[0, 0].plot(t, A["smoothed_x"][:, i], label=rf"$q_{i + 1}$", linewidth=1.0)
        ax[0, 0].plot(t, A["q_desired"][:, i], "--", color=line.get_color(), linewidth=0.7)
        ax[1, 0].plot(t, A["smoothed_e"][:, i] * 1e3, color=line.get_color(), linewidth=0.8,
                      label=rf"$\tilde q_{i + 1}$")
    ax[0, 0].set(ylabel="joint angle (rad)", xlim=(t[0], t[-1]),
                 title="KR6 R900, robust inverse dynamics, smoothed (dashed: desired)")
    ax[1, 0].set(xlabel=r"Time $t$ (s)", ylabel=r"$\tilde q$ (mrad)", xlim=(t[0], t[-1]))
    for a in ax[:, 0]:
        a.legend(fontsize=7, ncol=3)
        _grid(a)
    return {"kr6_tracking": fig, **_arm_error_and_torque(
        res, "kr6", 1, 1e-7, "zoom: chattering of the switching law (joint 2)")}


_DRAW = {"rotation": _rotation, "second-order": _second_order, "underwater": _underwater,
         "gain-bound": _gain_bound, "two-link": _two_link, "kr6": _kr6}


def figures(result) -> dict:
    """All figures of a lecture result, ``{file stem: Figure}``.

    Parameters
    ----------
    result : LectureResult
        A result of :func:`smcvs.study.lecture.run_example` (or read back from disk).

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        File stem (e.g. ``"rotation_delta_0.2"``) -> figure.

    Raises
    ------
    smcvs.errors.ParameterError
        If the result's example has no figures.
    """
    try:
        draw = _DRAW[result.name]
    except KeyError:
        raise ParameterError("result.name", result.name,
                             f"has no figures; known: {sorted(_DRAW)}") from None
    return draw(result)


def save_figures(result, out_dir, dpi: int = 120) -> list[Path]:
    """Draw :func:`figures` and write each as ``<stem>.png`` into ``out_dir``; return the paths.

    Parameters
    ----------
    result : smcvs.study.lecture_result.LectureResult
        A lecture result, fresh or read back with ``LectureResult.load``.
    out_dir : str or path-like
        Output directory, created if missing.
    dpi : int, optional
        Resolution of the PNGs (dots per inch). Default 120.

    Returns
    -------
    list of pathlib.Path
        The written PNGs, one per figure.

    Raises
    ------
    smcvs.errors.ParameterError
        If the result's example has no figures.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for stem, fig in figures(result).items():
        path = out / f"{stem}.png"
        save_figure(fig, path, dpi=dpi)
        paths.append(path)
    return paths
