"""Figures of the experiment twin (Figs. 14-18) from recorded arrays only.

Every function takes a signals dict as saved by :func:`smcvs.study.experiment.save_experiment`
(``t``, ``e``, ``command``, ``phi``, ``camera``, ``target``, ``uv``, ...) and writes a PNG.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .figures import _save  # noqa: E402
from .envelope import envelope  # noqa: E402

__all__ = ["run_figure", "paths_figure", "path3d_figure", "comparison_figure"]

_COMMAND = {"acc": (r"commanded joint accelerations $\ddot q_c$", "rad/s²"),
            "vel": (r"commanded joint velocities $\dot q_c$", "rad/s"),
            "jerk": (r"commanded joint jerks", "rad/s³")}


def run_figure(sig: dict, title: str, path, order: str = "acc"):
    """Figs. 14/16: translation and rotation errors, the command, and phi (PBVS); for other
    features the error components and ``||e||``.

    Parameters
    ----------
    sig : dict of str to ndarray
        A run's signals: ``t`` (N,) in s, ``e`` (N, m) the measured feature error (m = 6 for
        PBVS: translation in m, theta-u in rad; otherwise IBVS point errors), ``command``
        (N, 6) the commanded joint quantity, ``phi`` (N, m) the constraint function, and
        optionally ``e_true`` (N, m), the true error drawn for non-PBVS features.
    title : str
        Figure title, e.g. ``"experiment-positioning: smc-acc-pinv"``.
    path : str or path-like
        Where the PNG is written (parent directories are created).
    order : {'acc', 'vel', 'jerk'}, optional
        What ``command`` holds: joint accelerations (rad/s^2, the default, Sec. 11.1 iii),
        velocities (rad/s) or jerks (rad/s^3); it only sets the panels' titles (``phi_a``,
        ``phi_v`` or ``phi_j``) and the unit.

    Returns
    -------
    pathlib.Path
        The written PNG.
    """
    t = sig["t"]
    e = sig["e"]
    fig, ax = plt.subplots(2, 2, figsize=(10, 6.5))
    if e.shape[1] == 6:
        te, ye = envelope(t, e)
        ax[0, 0].plot(te, ye[:, :3] * 1e3)
        ax[0, 0].set(title="translation errors $e_T$ (measured)", ylabel="mm")
        ax[0, 0].legend(("x", "y", "z"), fontsize=7)
        ax[0, 1].plot(te, ye[:, 3:])
        ax[0, 1].set(title=r"rotation errors $e_R$ (θu, measured)", ylabel="rad")
        ax[0, 1].legend(("x", "y", "z"), fontsize=7)
    else:
        ax[0, 0].plot(*envelope(t, e))
        ax[0, 0].set(title="feature errors e (measured)")
        ax[0, 1].semilogy(*envelope(t, np.maximum(np.linalg.norm(e, axis=1), 1e-16)),
                          label="measured")
        if "e_true" in sig:
            ax[0, 1].semilogy(*envelope(t, np.maximum(np.linalg.norm(sig["e_true"], axis=1),
                                                     1e-16)), "--", label="true")
        ax[0, 1].set(title="||e||")
        ax[0, 1].legend(fontsize=7)
    lab, unit = _COMMAND.get(order, _COMMAND["acc"])
    ax[1, 0].step(t, sig["command"], where="post")
    ax[1, 0].set(title=lab, ylabel=unit, xlabel="t (s)")
    ax[1, 0].legend([f"q{i + 1}" for i in range(sig["command"].shape[1])], fontsize=7, ncol=2)
    ax[1, 1].plot(*envelope(t, sig["phi"]))
    sub = {"vel": "v", "acc": "a", "jerk": "j"}.get(order, "a")  # phi_v, phi_a, phi_j
    ax[1, 1].set(title=rf"constraint function $\phi_{sub}$", xlabel="t (s)")
    fig.suptitle(title)
    return _save(fig, path)


def paths_figure(sig: dict, title: str, path, width: int = 640, height: int = 480):
    """Fig. 15: left, the markers' paths in the image plane (initial black, desired green);
    right, the 3D path of the recorded frame (camera, or markers for eye-to-hand) and its goal.

    Parameters
    ----------
    sig : dict of str to ndarray
        A run's signals: ``uv`` (K, 4, 2) the four markers' pixels in each processed image,
        optionally ``uv_desired`` (4, 2) their pixels at the desired pose, ``camera`` (N, 6)
        the recorded frame's position (m) and theta-u, ``target`` (N, 3) the desired
        position (m).
    title : str
        Figure title.
    path : str or path-like
        Where the PNG is written (parent directories are created).
    width : int, optional
        Image width in pixels, for the image-border outline and the axis limits. Default 640
        (Sec. 11.1 iv).
    height : int, optional
        Image height in pixels. Default 480.

    Returns
    -------
    pathlib.Path
        The written PNG.
    """
    fig = plt.figure(figsize=(11, 4.8))
    a = fig.add_subplot(1, 2, 1)
    uv = sig["uv"]
    if len(uv):
        for k in range(uv.shape[1]):
            a.plot(uv[:, k, 0], uv[:, k, 1], "m-", lw=1)
        a.plot(*_closed(uv[0]).T, "k-o", ms=4, label="initial")
        a.plot(uv[-1][:, 0], uv[-1][:, 1], "bx", ms=7, label="final")
    if "uv_desired" in sig:
        a.plot(*_closed(sig["uv_desired"]).T, "g--s", ms=4, lw=1, label="desired")
    a.plot([0, width, width, 0, 0], [0, 0, height, height, 0], color="0.6", lw=0.8)
    a.set(xlim=(-10, width + 10), ylim=(height + 10, -10), xlabel="u (px)", ylabel="v (px)",
          title="markers in the image plane")
    a.set_aspect("equal")
    a.legend(fontsize=7)
    b = fig.add_subplot(1, 2, 2, projection="3d")
    _path3d(b, sig)
    fig.suptitle(title)
    return _save(fig, path)


def path3d_figure(sig: dict, title: str, path):
    """Fig. 17: the 3D camera path and the desired camera path.

    Parameters
    ----------
    sig : dict of str to ndarray
        A run's signals: ``camera`` (N, 6), the camera position (m) then theta-u (only the
        position is drawn), and ``target`` (N, 3), the desired camera position (m).
    title : str
        Figure title.
    path : str or path-like
        Where the PNG is written (parent directories are created).

    Returns
    -------
    pathlib.Path
        The written PNG.
    """
    fig = plt.figure(figsize=(6.5, 5.5))
    _path3d(fig.add_subplot(projection="3d"), sig)
    fig.suptitle(title)
    return _save(fig, path)


def comparison_figure(runs: dict, title: str, path):
    """Fig. 18: translation and rotation error norms of several runs (label -> signals).

    Parameters
    ----------
    runs : dict of str to dict
        Legend label -> a run's signals with ``t`` (N,) in s and ``e`` (N, 6), the measured
        PBVS error (translation in m, drawn in mm; theta-u in rad).
    title : str
        Figure title.
    path : str or path-like
        Where the PNG is written (parent directories are created).

    Returns
    -------
    pathlib.Path
        The written PNG.
    """
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    styles = ["-", "-", "--", "--", ":", ":"]
    for i, (label, s) in enumerate(runs.items()):
        ls = styles[i % len(styles)]
        ax[0].plot(*envelope(s["t"], np.linalg.norm(s["e"][:, :3], axis=1) * 1e3), ls, label=label)
        ax[1].plot(*envelope(s["t"], np.linalg.norm(s["e"][:, 3:], axis=1)), ls, label=label)
    ax[0].set(title=r"$\|e_T\|$ (measured)", ylabel="mm", xlabel="t (s)")
    ax[1].set(title=r"$\|e_R\|$ (measured)", ylabel="rad", xlabel="t (s)")
    for a in ax:
        a.grid(True, alpha=0.3)
    ax[1].legend(fontsize=7)
    fig.suptitle(title)
    return _save(fig, path)


def _closed(P):
    return np.vstack((P, P[:1]))


def _path3d(ax, sig):
    P = sig["camera"][:, :3]
    if len(P):
        ax.plot(P[:, 0], P[:, 1], P[:, 2], "m-", label="path")
        ax.scatter(*P[0], marker="o", color="k", label="start")
        G = sig["target"]
        if np.ptp(G, axis=0).max() > 1e-9:
            ax.plot(G[:, 0], G[:, 1], G[:, 2], "g--", lw=0.8, label="desired")
        ax.scatter(*G[-1], marker="^", color="g", label="goal (end)")
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)")
    ax.legend(fontsize=7)
