"""Planar phase portraits (the lecture's ``phase_portrait`` helper), computed, not drawn.

:func:`phase_portrait` evaluates a closed-loop field ``f(x, t)`` on a grid and integrates
trajectories from a set of initial conditions with a fixed step
(:func:`smcvs.sim.integrators.fixed_step`). The field may itself contain ``sign``: across a
switching line RK4 then degrades to first order but, having no step-size control, cannot stall
as adaptive solvers do. Draw the result with
:func:`smcvs.plots.lecture.draw_phase_portrait`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .. import _validate as v
from ..errors import ParameterError
from .integrators import METHODS, fixed_step, time_grid

__all__ = ["PhasePortrait", "phase_portrait"]


@dataclass(frozen=True)
class PhasePortrait:
    """Arrays of a planar phase portrait (see :func:`phase_portrait`).

    Parameters
    ----------
    x, y : ndarray, shape (n_grid,)
        Grid coordinates (first and second state).
    U, V : ndarray, shape (n_grid, n_grid)
        Field components at ``t0`` on ``meshgrid(x, y)`` (rows follow ``y``), as ``streamplot``
        wants them.
    t : ndarray, shape (N + 1,)
        Time grid of the trajectories.
    trajectories : ndarray, shape (n_ic, N + 1, 2)
        Trajectories; after leaving the escape box (100 times the plotted box) a trajectory is
        NaN.
    initial_conditions : ndarray, shape (n_ic, 2)
        Starting point of each trajectory (first and second state).
    x_range : tuple of float
        Half-widths of the box ``[-x_range[0], x_range[0]] x [-x_range[1], x_range[1]]``.
    """

    x: np.ndarray
    y: np.ndarray
    U: np.ndarray
    V: np.ndarray
    t: np.ndarray
    trajectories: np.ndarray
    initial_conditions: np.ndarray
    x_range: tuple

    def final_norms(self) -> np.ndarray:
        """Euclidean norm of each trajectory's final state (inf if it escaped)."""
        fin = self.trajectories[:, -1, :]
        out = np.linalg.norm(fin, axis=1)
        return np.where(np.isfinite(out), out, np.inf)



def _boundary_points(x_range, n_per_side: int) -> np.ndarray:
    a, b = x_range
    s = np.linspace(-1.0, 1.0, n_per_side + 1)[:-1]
    pts = [(a * c, -b) for c in s] + [(a, b * c) for c in s] + \
          [(-a * c, b) for c in s] + [(-a, -b * c) for c in s]
    return np.array(pts, dtype=float)



def phase_portrait(f: Callable, x_range, initial_conditions=None, n_grid: int = 25,
                   tf: float = 10.0, dt: float = 1e-3, t0: float = 0.0, method: str = "rk4",
                   vectorized: bool = True, n_per_side: int = 4) -> PhasePortrait:
    """Compute a planar phase portrait of ``x' = f(x, t)`` (the lecture's ``phase_portrait``).

    Evaluates the field on a grid at ``t0`` and integrates trajectories from a set of initial
    conditions with a fixed-step method. Computes arrays only; draw with
    :func:`smcvs.plots.lecture.draw_phase_portrait`.

    Parameters
    ----------
    f : callable
        ``f(x, t)`` returning ``(x1', x2')``; with ``vectorized=True`` it receives arrays of
        shape ``(2, k)`` and must work column-wise (``np.sign``, ``np.cos``, no ``if``).
    x_range : sequence of two floats
        Half-widths ``(a, b)`` of the box ``[-a, a] x [-b, b]``, both > 0 (the lecture's
        ``x_range=[4, 3]``).
    initial_conditions : array_like, shape (n_ic, 2), optional
        Starting points; by default ``4 * n_per_side`` points evenly spread on the box boundary.
    n_grid : int, optional
        Field grid points per axis (>= 2).
    tf, dt : float, optional
        Duration and fixed step (s) of the trajectories.
    t0 : float, optional
        Time at which the field is drawn and the trajectories start.
    method : {"rk4", "euler"}
        Integration method.
    vectorized : bool, optional
        Whether ``f`` accepts column-stacked states; if False it is called point by point.
    n_per_side : int, optional
        Default initial conditions per box side.

    Returns
    -------
    PhasePortrait

    Raises
    ------
    ParameterError
        On a non-positive ``x_range`` component, ``n_grid`` < 2, bad ``tf``/``dt``/``method``.
    """
    xr = v.as_vector("x_range", x_range, 2)
    for i, name in enumerate(("x_range[0]", "x_range[1]")):
        v.positive(name, xr[i])
    if int(n_grid) != n_grid or n_grid < 2:
        raise ParameterError("n_grid", n_grid, "must be an integer >= 2")
    if int(n_per_side) != n_per_side or n_per_side < 1:
        raise ParameterError("n_per_side", n_per_side, "must be an integer >= 1")
    t0 = v.finite("t0", t0)
    t = time_grid(tf, dt, t0)
    v.choice("method", method, set(METHODS))
    if initial_conditions is None:
        ics = _boundary_points(xr, int(n_per_side))
    else:
        ics = v.as_matrix("initial_conditions", initial_conditions, (None, 2))

    if vectorized:
        field_f = f
    else:
        def field_f(x, tt):
            cols = [np.asarray(f(x[:, i], tt), dtype=float) for i in range(x.shape[1])]
            return np.stack(cols, axis=1)

    gx = np.linspace(-xr[0], xr[0], int(n_grid))
    gy = np.linspace(-xr[1], xr[1], int(n_grid))
    X, Y = np.meshgrid(gx, gy)
    UV = np.asarray(field_f(np.stack([X.ravel(), Y.ravel()]), t0), dtype=float)
    U, V = UV[0].reshape(X.shape), UV[1].reshape(X.shape)

    escape = 100.0 * float(np.max(xr))
    x = ics.T.copy()                                  # shape (2, n_ic)
    out = np.empty((t.size, 2, x.shape[1]))
    out[0] = x
    with np.errstate(all="ignore"):
        for j in range(t.size - 1):
            x = fixed_step(field_f, x, t[j], t[j + 1] - t[j], method)
            gone = ~np.all(np.isfinite(x) & (np.abs(x) < escape), axis=0)
            x[:, gone] = np.nan
            out[j + 1] = x
    traj = np.transpose(out, (2, 0, 1))
    return PhasePortrait(gx, gy, U, V, t, traj, ics, (float(xr[0]), float(xr[1])))

