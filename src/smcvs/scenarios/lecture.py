"""The sliding-mode examples of Lecture 6 ("Uncertainty, Sliding Mode, and Robust Control").

Each example of the lecture is a parameter set (a frozen dataclass, the lecture's numbers as
defaults) and a ``run_*`` function returning a :class:`LectureResult` (parameters, summary
numbers, arrays) that :mod:`smcvs.plots.lecture` draws and :meth:`LectureResult.save` stores.
Nothing here draws.

Examples (``EXAMPLES``, also ``smcvs lecture --list``):

``rotation``
    phi'' = -sign(k phi + phi') + delta, phase portraits for delta = 0, 0.2, 1.1 (lecture, first
    section and "Imaging now somebody have added the disturbance torque").
``second-order``
    y'' + a(t) y'^2 cos 3y = u with 1 <= a <= 2, nominal model, sliding controller, phase portrait
    and trajectory (lecture, "Robust Control via Sliding Mode").
``gain-bound``
    ``k >= (H/h_min)(eta + F + H|u_hat|)`` ("Bounds on Sliding Gain") evaluated along the underwater
    vehicle trajectory and compared with the lecture's k = 15.
``underwater``
    ``m y'' + b y'|y'| + c g = u`` tracking y_d = sin t: switching controller, its chattering,
    the boundary-layer version (Phi = 0.05) and the precision ``|y~| <= Phi/lambda^(n-1)``
    ("Chattering", "Continuous Approximations of Switching Control Laws").
``two-link``
    robust inverse dynamics with s = q~' + Lambda q~, ``v_s = rho s/||s||`` and its
    epsilon-smoothed form ("Robust Inverse Dynamics over Mechanical System via Sliding Mode
    Control") on a planar two-link arm with parametric error and a disturbance.
``kr6``
    the same on the six-joint KR6 R900 model (packaged inertial estimates), with a wrong
    inertial model, the payload and friction unknown to the controller and a disturbance.

Integration
-----------
All simulations use **fixed-step classical Runge-Kutta 4** (forward Euler on request).
:func:`simulate_controller` samples the controller once per step and holds it over the step
(zero-order hold, as a digital controller does), so the plant's right-hand side is smooth inside
each step and RK4 keeps its order; the discontinuity of ``sign(s)`` only acts at the sample
instants, and the chattering seen is the sampled-data chattering of period ``dt``.
:func:`phase_portrait` integrates a closed-loop field ``f(x, t)`` that may itself contain
``sign``; across a switching line RK4 then degrades to first order but, having no step-size
control, cannot stall as adaptive solvers do.

Sign conventions
----------------
The lecture defines the tracking error as ``y~ = y_d - y`` and ``s = (d/dt + lambda)^(n-1) y~``;
this module uses that definition everywhere (the lecture's code uses ``y - y_d``, i.e. ``-s``).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from itertools import product
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

from .. import _validate as v
from ..errors import ParameterError, SimulationError

__all__ = [
    # integration helpers (the lecture's ``simulate_controller`` and ``phase_portrait``)
    "integrate", "simulate_controller", "Simulation", "closed_loop", "phase_portrait",
    "PhasePortrait",
    # sliding-mode pieces
    "sat", "switching", "sign_changes", "sliding_gain_bound",
    # systems and controllers
    "rotation_field", "SecondOrderParams", "second_order_plant", "second_order_controller",
    "UnderwaterParams", "sine_trajectory", "underwater_plant", "underwater_controller",
    "underwater_bounds", "TwoLinkArm", "ManipulatorPlant", "RobustInverseDynamics",
    "robust_inverse_dynamics", "sinusoid_joint_trajectory", "sliding_requirement",
    # examples
    "RotationParams", "GainBoundParams", "TwoLinkParams", "KR6Params", "LectureResult",
    "Example", "EXAMPLES", "run_example", "run_rotation", "run_second_order", "run_gain_bound",
    "run_underwater", "run_two_link", "run_kr6",
]

INTEGRATOR_NOTE = ("fixed-step classical RK4; controller sampled once per step and held "
                   "(zero-order hold); phase portraits integrate the closed-loop field directly")


# --------------------------------------------------------------------------------------------
# Integration helpers
# --------------------------------------------------------------------------------------------

def _time_grid(tf: float, dt: float, t0: float = 0.0) -> np.ndarray:
    """Uniform grid from ``t0`` to ``t0 + tf`` with a step as close to ``dt`` as divides ``tf``."""
    tf = v.positive("tf", tf)
    dt = v.positive("dt", dt)
    if dt > tf:
        raise ParameterError("dt", dt, f"must be <= tf={tf}")
    n = max(1, int(round(tf / dt)))
    return t0 + np.linspace(0.0, tf, n + 1)


def _step(f, x, t, h, method):
    if method == "euler":
        return x + h * np.asarray(f(x, t), dtype=float)
    k1 = np.asarray(f(x, t), dtype=float)
    k2 = np.asarray(f(x + 0.5 * h * k1, t + 0.5 * h), dtype=float)
    k3 = np.asarray(f(x + 0.5 * h * k2, t + 0.5 * h), dtype=float)
    k4 = np.asarray(f(x + h * k3, t + h), dtype=float)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def integrate(f: Callable, x0, t, method: str = "rk4") -> np.ndarray:
    """Integrate ``x' = f(x, t)`` on a given time grid with a fixed-step method.

    Parameters
    ----------
    f : callable
        ``f(x, t)`` returning ``dx/dt`` (any sequence of the same shape as ``x``; a tuple
        ``(dy, ddy)`` as in the lecture is fine). With ``x0`` of shape ``(n, k)`` the ``k``
        columns are integrated together, so ``f`` must then work column-wise (the lecture's
        ``x[0]``, ``x[1]``, ``np.sign`` style does).
    x0 : array_like, shape (n,) or (n, k)
        Initial state(s).
    t : array_like, shape (N + 1,)
        Increasing time grid; the steps are its differences.
    method : {"rk4", "euler"}
        Classical Runge-Kutta 4 or forward Euler.

    Returns
    -------
    ndarray, shape (N + 1, ``*x0.shape``)
        The state at each grid time.

    Raises
    ------
    ParameterError
        On a bad method or a non-increasing grid.
    """
    v.choice("method", method, {"rk4", "euler"})
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise ParameterError("t", t, "must be an increasing 1-D grid of at least two times")
    x = np.array(x0, dtype=float)
    out = np.empty((t.size,) + x.shape)
    out[0] = x
    for j in range(t.size - 1):
        x = _step(f, x, t[j], t[j + 1] - t[j], method)
        out[j + 1] = x
    return out


class Simulation(NamedTuple):
    """Result of :func:`simulate_controller`; unpacks as ``x_sol, u_sol, t`` like the lecture's.

    Parameters
    ----------
    x : ndarray, shape (n_ic, N + 1, n_x)
        States, one block per initial condition.
    u : ndarray, shape (n_ic, N + 1) or (n_ic, N + 1, n_u)
        Control sampled at each grid time; ``u[i, j]`` is applied over ``[t_j, t_{j+1})``
        (the last sample is the control at the final state, never applied).
    t : ndarray, shape (N + 1,)
        Time grid.
    """

    x: np.ndarray
    u: np.ndarray
    t: np.ndarray


def simulate_controller(plant: Callable, control: Callable, x0, tf: float, dt: float = 1e-3,
                        t0: float = 0.0, method: str = "rk4") -> Simulation:
    """Simulate ``x' = plant(x, t, u)`` under a sampled controller ``u = control(x, t)``.

    The lecture's ``simulate_controller(f, control, [[y0, dy0]], tf=...)`` helper (sections
    "Robust Control via Sliding Mode" and "Bounds on Sliding Gain"), without drawing. The
    controller is evaluated at the start of every step and held over the step (zero-order hold);
    the plant is integrated over the step with ``method`` (see the module notes).

    Parameters
    ----------
    plant : callable
        ``plant(x, t, u)`` returning ``dx/dt``.
    control : callable
        ``control(x, t)`` returning a scalar or a vector ``u``.
    x0 : array_like, shape (n_x,) or (n_ic, n_x)
        One initial state or a list of them (``[[1, 1]]`` as in the lecture).
    tf : float
        Duration (s), > 0.
    dt : float, optional
        Step and sampling period (s), > 0; adjusted so that it divides ``tf``.
    t0 : float, optional
        Initial time (s).
    method : {"rk4", "euler"}
        Integration method inside a step.

    Returns
    -------
    Simulation
        ``(x, u, t)``, see :class:`Simulation`.

    Raises
    ------
    ParameterError
        On bad ``x0``, ``tf``, ``dt`` or ``method``.
    SimulationError
        If the state or the control becomes non-finite.

    Examples
    --------
    >>> sim = simulate_controller(lambda x, t, u: (x[1], u), lambda x, t: -x[0] - 2 * x[1],
    ...                           [[1.0, 0.0]], tf=10.0, dt=1e-2)
    >>> bool(abs(sim.x[0, -1, 0]) < 1e-2)
    True
    """
    v.choice("method", method, {"rk4", "euler"})
    t = _time_grid(tf, dt, v.finite("t0", t0))
    x0 = np.asarray(x0, dtype=float)
    if x0.ndim == 1:
        x0 = x0[None, :]
    if x0.ndim != 2 or x0.shape[1] == 0 or not np.all(np.isfinite(x0)):
        raise ParameterError("x0", x0, "must be a finite state or a list of finite states")
    xs, us = [], []
    for x in x0:
        x = x.copy()
        xi = np.empty((t.size, x.size))
        ui = []
        for j in range(t.size):
            xi[j] = x
            u = np.asarray(control(x, t[j]), dtype=float)
            if not np.all(np.isfinite(u)) or not np.all(np.isfinite(x)):
                raise SimulationError(f"non-finite state or control at t={t[j]:.6g}: "
                                      f"x={x}, u={u}")
            ui.append(u)
            if j + 1 < t.size:
                x = _step(lambda xx, tt, u=u: plant(xx, tt, u), x, t[j], t[j + 1] - t[j], method)
        xs.append(xi)
        us.append(np.array(ui))
    return Simulation(np.array(xs), np.array(us), t)


def closed_loop(plant: Callable, control: Callable) -> Callable:
    """Return the closed-loop field ``f(x, t) = plant(x, t, control(x, t))`` (for portraits).

    Unlike :func:`simulate_controller`, the control is not sampled and held: it is evaluated
    wherever the integrator evaluates the field (continuous-time feedback).

    Parameters
    ----------
    plant : callable
        ``plant(x, t, u)`` returning ``dx/dt``.
    control : callable
        ``control(x, t)`` returning ``u``; to feed :func:`phase_portrait` with
        ``vectorized=True`` both must work column-wise on states of shape ``(2, k)``.

    Returns
    -------
    callable
        ``f(x, t)`` returning ``dx/dt`` of the closed loop.
    """
    return lambda x, t: plant(x, t, control(x, t))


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
    t = _time_grid(tf, dt, t0)
    v.choice("method", method, {"rk4", "euler"})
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
            x = _step(field_f, x, t[j], t[j + 1] - t[j], method)
            gone = ~np.all(np.isfinite(x) & (np.abs(x) < escape), axis=0)
            x[:, gone] = np.nan
            out[j + 1] = x
    traj = np.transpose(out, (2, 0, 1))
    return PhasePortrait(gx, gy, U, V, t, traj, ics, (float(xr[0]), float(xr[1])))


# --------------------------------------------------------------------------------------------
# Sliding-mode pieces
# --------------------------------------------------------------------------------------------

def sat(z):
    """Saturation ``sat(z) = clip(z, -1, 1)`` (the lecture's boundary-layer smoothing).

    Parameters
    ----------
    z : float or array_like
        Argument, typically ``s / Phi``; arrays are saturated element-wise.

    Returns
    -------
    float or ndarray
        ``z`` clipped to [-1, 1].
    """
    return np.clip(z, -1.0, 1.0)


def switching(s, phi: float | None = None):
    """``sign(s)``, or ``sat(s / phi)`` inside a boundary layer of thickness ``phi`` > 0.

    Lecture, "Continuous Approximations of Switching Control Laws": ``B(t) = {x : |s| <= Phi}``.

    Parameters
    ----------
    s : float or array_like
        Sliding variable(s); arrays are handled element-wise.
    phi : float, optional
        Boundary-layer thickness Phi (same unit as ``s``); None or 0 (the default None) gives
        the discontinuous ``sign(s)``.

    Returns
    -------
    float or ndarray
        ``sign(s)`` or ``sat(s / phi)``, in [-1, 1].
    """
    if phi is None or phi == 0:
        return np.sign(s)
    return sat(np.asarray(s, dtype=float) / phi)


def sign_changes(z) -> int:
    """Number of strict sign changes of the sequence ``z`` (zeros are skipped).

    Used as a count of chattering switches of a sampled switching term.

    Parameters
    ----------
    z : array_like
        The samples; flattened first.

    Returns
    -------
    int
        How many times consecutive non-zero samples differ in sign.
    """
    sg = np.sign(np.asarray(z, dtype=float).ravel())
    sg = sg[sg != 0]
    return int(np.count_nonzero(sg[1:] != sg[:-1]))


def sliding_gain_bound(eta, F, H, u_hat, h_min, h_hat=None, form: str = "printed"):
    """Sliding gain that satisfies the sliding condition (lecture, "Bounds on Sliding Gain").

    For ``y^(n) = f + h u`` with ``|f^ - f| <= F``, ``|h^ - h| <= H``, ``0 < h_min <= h`` and the
    control ``u = u^ + (k/h^) sign(s)``:

    * ``form="printed"`` (the lecture's boxed result): ``k >= (H / h_min) (eta + F + H |u^|)``;
    * ``form="derived"`` (the lecture's preceding line ``k >= (h^/h)(eta + |f~| + |h~||u^|)``
      taken at its worst case ``h = h_min``): ``k >= (h^ / h_min) (eta + F + H |u^|)``.

    The two differ only by the leading factor. The printed one cannot be sufficient in general:
    with an exactly known ``h`` (``H = 0``) it asks ``k >= 0`` whatever ``F``, whereas the
    sliding condition needs ``k >= eta + F``. It is kept as the default because it is what the
    lecture prints; use ``form="derived"`` for a gain that provably satisfies the condition.

    Parameters
    ----------
    eta : float or array_like
        Reaching rate eta > 0 of the sliding condition ``(1/2) d(s^2)/dt <= -eta |s|``.
    F, H : float or array_like
        Bounds on the errors of f^ and h^ (>= 0); arrays are evaluated element-wise.
    u_hat : float or array_like
        Nominal control u^.
    h_min : float
        Lower bound of h (> 0).
    h_hat : float, optional
        Estimate h^ (> 0), required for ``form="derived"``.
    form : {"printed", "derived"}
        Which bound, see above; default ``"printed"``.

    Returns
    -------
    float or ndarray
        The minimal gain.

    Examples
    --------
    >>> float(sliding_gain_bound(0.1, 2.0, 0.5, 3.0, h_min=0.5))
    3.6
    >>> float(sliding_gain_bound(0.1, 2.0, 0.5, 3.0, h_min=0.5, h_hat=1.0, form="derived"))
    7.2
    """
    v.choice("form", form, {"printed", "derived"})
    h_min = v.positive("h_min", h_min)
    eta_a, F_a, H_a = (np.asarray(z, dtype=float) for z in (eta, F, H))
    for name, z in (("eta", eta_a), ("F", F_a), ("H", H_a)):
        if not np.all(np.isfinite(z)) or np.any(z < 0):
            raise ParameterError(name, z if z.ndim else float(z), "must be finite and >= 0")
    if np.any(eta_a <= 0):
        raise ParameterError("eta", eta, "must be > 0")
    core = eta_a + F_a + H_a * np.abs(np.asarray(u_hat, dtype=float))
    if form == "printed":
        return H_a / h_min * core
    if h_hat is None:
        raise ParameterError("h_hat", h_hat, "is required for form='derived'")
    return v.positive("h_hat", h_hat) / h_min * core


# --------------------------------------------------------------------------------------------
# Parameters as data
# --------------------------------------------------------------------------------------------

class _Params:
    """Mixin: validation, JSON-friendly dict and ``KEY=VALUE`` overrides for parameter sets."""

    #: fields that must be > 0 / >= 0 / finite (tuples are checked element-wise)
    _positive: tuple = ()
    _nonnegative: tuple = ()

    def __post_init__(self):
        for f_ in fields(self):
            val = getattr(self, f_.name)
            vals = val if isinstance(val, tuple) else (val,)
            for i, x in enumerate(vals):
                name = f_.name if not isinstance(val, tuple) else f"{f_.name}[{i}]"
                if isinstance(x, str):
                    continue
                if f_.name in self._positive:
                    v.positive(name, x)
                elif f_.name in self._nonnegative:
                    v.nonnegative(name, x)
                else:
                    v.finite(name, x)
        if hasattr(self, "dt") and self.dt > self.tf:
            raise ParameterError("dt", self.dt, f"must be <= tf={self.tf}")
        self._check()

    def _check(self):
        """Cross-field checks of a concrete parameter set."""

    def to_dict(self) -> dict:
        """Parameters as a JSON-friendly dict (tuples become lists)."""
        return {k: (list(x) if isinstance(x, tuple) else x) for k, x in asdict(self).items()}

    @classmethod
    def from_overrides(cls, overrides: dict[str, str] | None = None):
        """Defaults with string overrides (``{"k": "20", "deltas": "0.2,1.1"}``) applied.

        Raises
        ------
        ParameterError
            On an unknown key, a value that does not parse, or a value failing validation.
        """
        overrides = overrides or {}
        defaults = cls()
        kw = {}
        names = {f_.name for f_ in fields(cls)}
        for key, text in overrides.items():
            if key not in names:
                raise ParameterError(key, text, f"is not a parameter of this example; "
                                                f"known: {sorted(names)}")
            cur = getattr(defaults, key)
            try:
                if isinstance(cur, tuple):
                    kw[key] = tuple(float(p) for p in str(text).split(",") if p.strip())
                elif isinstance(cur, str):
                    kw[key] = str(text)
                else:
                    kw[key] = float(text)
            except ValueError:
                raise ParameterError(key, text, "must be a number (or comma-separated numbers)") \
                    from None
            if isinstance(cur, tuple) and len(kw[key]) != len(cur) and key not in cls._free_len:
                raise ParameterError(key, text, f"must have {len(cur)} comma-separated numbers")
        return cls(**kw)

    _free_len: tuple = ()


# --------------------------------------------------------------------------------------------
# Example 1: phi'' = -sign(k phi + phi') + delta
# --------------------------------------------------------------------------------------------

def rotation_field(k: float = 1.0, delta: float = 0.0) -> Callable:
    """Closed-loop field of phi'' = -sign(k phi + phi') + delta (lecture, first section).

    Returns ``f(x, t) -> (phi', phi'')`` (column-wise). On the line ``s = k phi + phi' = 0``
    the switching keeps the state sliding where ``-(1 + delta) < k phi' < 1 - delta``. For
    ``|delta| < 1`` that segment contains the origin, which the state then reaches along
    phi' = -k phi. For ``delta > 1`` it does not: off the line phi'' >= delta - 1 > 0 and on the
    segment (phi' < 0) the sliding motion has phi'' = -k phi' > 0, so phi' never decreases, the
    state leaves the segment at phi' = (1 - delta)/k and the angle cannot converge.

    Parameters
    ----------
    k : float, optional
        Slope k > 0 of the switching line s = k phi + phi' (1/s). Default 1, the lecture's.
    delta : float, optional
        Constant disturbance torque delta (normalised, rad/s^2). Default 0.

    Returns
    -------
    callable
        ``f(x, t)`` returning ``(phi', phi'')`` for a state ``x = (phi, phi')``, also for
        column-stacked states of shape ``(2, k)``.

    Raises
    ------
    ParameterError
        If ``k`` is not positive or ``delta`` is not finite.
    """
    k = v.positive("k", k)
    delta = v.finite("delta", delta)

    def f(x, t):
        phi, dphi = x[0], x[1]
        return dphi, -np.sign(k * phi + dphi) + delta
    return f


@dataclass(frozen=True)
class RotationParams(_Params):
    """Parameters of the ``rotation`` example (lecture's values as defaults).

    ``x_range`` is (4, 3) for every delta (the lecture's second call prints ``[-4, 4]``,
    read as a half-width typo). ``tol`` is the final-state norm counted as converged.

    Parameters
    ----------
    k : float, optional
        Slope k > 0 of the switching line s = k phi + phi' (1/s). Default 1.
    deltas : tuple of float, optional
        The disturbances delta, one phase portrait each (any number, at least one). Default
        ``(0, 0.2, 1.1)``.
    x_range : tuple of 2 floats, optional
        Half-widths (phi in rad, phi' in rad/s), both > 0, of the portrait's box. Default
        ``(4, 3)``.
    tf : float, optional
        Duration of each trajectory (s), > 0. Default 20.
    dt : float, optional
        Fixed RK4 step (s), > 0 and <= ``tf``. Default 1e-3.
    n_grid : float, optional
        Field grid points per axis, an integer >= 2. Default 25.
    n_per_side : float, optional
        Initial conditions per side of the box, an integer >= 1. Default 4.
    tol : float, optional
        A trajectory counts as converged when its final-state norm is below this (> 0).
        Default 0.05.

    Raises
    ------
    ParameterError
        If a value is out of range, an integer field is not a whole number or ``deltas`` is
        empty.
    """

    k: float = 1.0
    deltas: tuple = (0.0, 0.2, 1.1)
    x_range: tuple = (4.0, 3.0)
    tf: float = 20.0
    dt: float = 1e-3
    n_grid: float = 25
    n_per_side: float = 4
    tol: float = 0.05
    _positive = ("k", "x_range", "tf", "dt", "n_grid", "n_per_side", "tol")
    _free_len = ("deltas",)

    def _check(self):
        for name, low in (("n_grid", 2), ("n_per_side", 1)):
            val = getattr(self, name)
            if int(val) != val or val < low:
                raise ParameterError(name, val, f"must be an integer >= {low}")
        if not self.deltas:
            raise ParameterError("deltas", self.deltas, "must hold at least one value")


def run_rotation(p: RotationParams | None = None) -> "LectureResult":
    """Phase portraits of phi'' = -sign(k phi + phi') + delta for each ``p.deltas``.

    Parameters
    ----------
    p : RotationParams, optional
        The parameters; default ``RotationParams()`` (the lecture's values).

    Returns
    -------
    LectureResult
        Named ``"rotation"``; ``summary["cases"]`` holds, for each delta, the number of
        converged trajectories and the sliding segment of phi'; the arrays hold each portrait
        under the prefix ``"d<i>_"`` (see :meth:`LectureResult.portrait`).
    """
    p = p or RotationParams()
    arrays, cases = {"deltas": np.array(p.deltas)}, []
    for i, delta in enumerate(p.deltas):
        pp = phase_portrait(rotation_field(p.k, delta), p.x_range, n_grid=int(p.n_grid),
                            tf=p.tf, dt=p.dt, n_per_side=int(p.n_per_side))
        fin = pp.final_norms()
        conv = fin < p.tol
        lo, hi = -(1.0 + delta) / p.k, (1.0 - delta) / p.k
        cases.append({
            "delta": float(delta),
            "n_trajectories": int(fin.size),
            "n_converged": int(conv.sum()),
            "all_converged": bool(conv.all()),
            "max_final_norm": float(np.max(fin)),
            "min_final_norm": float(np.min(fin)),
            "min_final_dphi": float(np.nanmin(pp.trajectories[:, -1, 1])),
            "sliding_segment_dphi": [lo, hi] if hi > lo else None,
            "origin_in_sliding_segment": bool(lo < 0.0 < hi),
        })
        _store_portrait(arrays, f"d{i}_", pp)
    summary = {"cases": cases, "tol": p.tol,
               "note": "converged = final-state norm < tol at tf; for delta >= 1 the sliding "
                       "segment excludes the origin and phi' never decreases"}
    return LectureResult("rotation", p.to_dict(), summary, arrays)


def _store_portrait(arrays: dict, prefix: str, pp: PhasePortrait) -> None:
    for key in ("x", "y", "U", "V", "t", "trajectories", "initial_conditions"):
        arrays[prefix + key] = getattr(pp, key)
    arrays[prefix + "x_range"] = np.array(pp.x_range)


def _load_portrait(arrays: dict, prefix: str) -> PhasePortrait:
    a = {k: arrays[prefix + k] for k in ("x", "y", "U", "V", "t", "trajectories",
                                         "initial_conditions")}
    return PhasePortrait(x_range=tuple(float(z) for z in arrays[prefix + "x_range"]), **a)


# --------------------------------------------------------------------------------------------
# Example 2: y'' + a(t) y'^2 cos 3y = u
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SecondOrderParams(_Params):
    """Parameters of the ``second-order`` example (lecture, "Robust Control via Sliding Mode").

    The nominal model is f^ = -a_hat y'^2 cos 3y with a_hat = (a_min + a_max)/2 = 1.5, so
    ``F = max(a_max - a_hat, a_hat - a_min) y'^2 |cos 3y| = 0.5 y'^2 |cos 3y|``. The lecture
    simulates a constant ``a_true = 1.2``; the example also runs a time-varying
    ``a(t) = a_hat + a_amp sin(a_freq t)`` spanning the whole interval.

    Parameters
    ----------
    a_min, a_max : float, optional
        Bounds 0 < a_min <= a_max of the uncertain coefficient a(t). Defaults 1 and 2.
    a_hat : float, optional
        The nominal model's a, in [a_min, a_max]. Default 1.5.
    a_true : float, optional
        The constant a of the plant in the portrait and the ``constant`` trajectory, in
        [a_min, a_max]. Default 1.2, the lecture's.
    a_amp : float, optional
        Amplitude (>= 0) of the ``varying`` trajectory's a(t); a_hat +- a_amp must stay in
        [a_min, a_max]. Default 0.5.
    a_freq : float, optional
        Angular frequency (> 0) of a(t) (rad/s). Default 2.
    lam : float, optional
        Surface slope lambda > 0 of s = y' + lambda y (1/s). Default 1.
    k : float, optional
        Switching gain k > 0 of u = u^ - k sign(s). Default 10.
    eta : float, optional
        Reaching rate eta > 0 of the sliding condition, used to report where k >= F + eta
        guarantees it. Default 0.1.
    y0, dy0 : float, optional
        Initial state y(0), y'(0) of the trajectories. Defaults 1 and 1.
    x_range : tuple of 2 floats, optional
        Half-widths (y, y') of the portrait's box, both > 0. Default ``(5, 6)``.
    tf : float, optional
        Duration of the trajectories (s), > 0. Default 10.
    dt : float, optional
        Fixed step and sampling period of the trajectories (s), > 0 and <= ``tf``.
        Default 1e-3.
    portrait_tf : float, optional
        Duration of the portrait's trajectories (s), > 0. Default 10.
    portrait_dt : float, optional
        Fixed step of the portrait's trajectories (s), > 0. Default 2e-3.
    tol : float, optional
        Final-state norm below which a portrait trajectory counts as converged (> 0).
        Default 0.05.

    Raises
    ------
    ParameterError
        If a value is out of range or the a-interval conditions above fail.
    """

    a_min: float = 1.0
    a_max: float = 2.0
    a_hat: float = 1.5
    a_true: float = 1.2
    a_amp: float = 0.5
    a_freq: float = 2.0
    lam: float = 1.0
    k: float = 10.0
    eta: float = 0.1
    y0: float = 1.0
    dy0: float = 1.0
    x_range: tuple = (5.0, 6.0)
    tf: float = 10.0
    dt: float = 1e-3
    portrait_tf: float = 10.0
    portrait_dt: float = 2e-3
    tol: float = 0.05
    _positive = ("a_min", "a_max", "a_hat", "a_true", "a_freq", "lam", "k", "eta", "x_range",
                 "tf", "dt", "portrait_tf", "portrait_dt", "tol")
    _nonnegative = ("a_amp",)

    def _check(self):
        if not self.a_min <= self.a_max:
            raise ParameterError("a_max", self.a_max, f"must be >= a_min={self.a_min}")
        for name in ("a_hat", "a_true"):
            val = getattr(self, name)
            if not self.a_min <= val <= self.a_max:
                raise ParameterError(name, val, f"must lie in [a_min, a_max]=[{self.a_min}, "
                                                f"{self.a_max}]")
        if self.a_hat - self.a_amp < self.a_min - 1e-12 or \
                self.a_hat + self.a_amp > self.a_max + 1e-12:
            raise ParameterError("a_amp", self.a_amp, "a_hat +- a_amp must stay in [a_min, a_max]")

    def F(self, y, dy):
        """Bound ``|f^ - f| <= F(y, y')`` of the nominal-model error.

        Parameters
        ----------
        y : float or array_like
            Position y.
        dy : float or array_like
            Velocity y', broadcast against ``y``.

        Returns
        -------
        float or ndarray
            ``max(a_max - a_hat, a_hat - a_min) y'^2 |cos 3y|``.
        """
        half = max(self.a_max - self.a_hat, self.a_hat - self.a_min)
        return half * np.asarray(dy) ** 2 * np.abs(np.cos(3.0 * np.asarray(y)))


def second_order_plant(a: float | Callable = 1.2) -> Callable:
    """Plant y'' = -a(t) y'^2 cos 3y + u as ``plant(x, t, u)``; ``a`` is a number or ``a(t)``.

    Parameters
    ----------
    a : float or callable, optional
        The coefficient: a constant, or a function ``a(t)`` of time (s). Default 1.2, the
        lecture's ``a_true``.

    Returns
    -------
    callable
        ``plant(x, t, u)`` returning ``(y', y'')`` for the state ``x = (y, y')``
        (column-wise on stacked states).
    """
    a_of_t = a if callable(a) else (lambda t, a=float(a): a)

    def plant(x, t, u):
        y, dy = x[0], x[1]
        return dy, -a_of_t(t) * dy ** 2 * np.cos(3.0 * y) + u
    return plant


def second_order_controller(p: SecondOrderParams) -> Callable:
    """Sliding controller of the lecture's second-order example, ``control(x, t)``.

    ``s = y' + lambda y`` (regulation, y_d = 0), ``u^ = -f^ - lambda y' = a_hat y'^2 cos 3y -
    lambda y'`` and ``u = u^ - k sign(s)``, exactly the lecture's code. (The lecture's printed
    ``s' = a y'^2 cos 3y + u - lambda y'`` has its signs flipped; with the plant as written
    s' = -a y'^2 cos 3y + u + lambda y', which is what ``u^`` cancels.) The sliding condition
    holds wherever ``k >= F(y, y') + eta``.

    Parameters
    ----------
    p : SecondOrderParams
        The example's parameters; ``a_hat``, ``lam`` and ``k`` are used.

    Returns
    -------
    callable
        ``control(x, t)`` returning u for the state ``x = (y, y')`` (column-wise on stacked
        states).
    """
    def control(x, t):
        y, dy = x[0], x[1]
        s = dy + p.lam * y
        u_hat = p.a_hat * dy ** 2 * np.cos(3.0 * y) - p.lam * dy
        return u_hat - p.k * np.sign(s)
    return control


def _reaching_index(s) -> int | None:
    """First sample where ``s`` changes sign or is zero (the surface is reached)."""
    s = np.asarray(s)
    idx = np.nonzero(np.sign(s) != np.sign(s[0]))[0]
    if s[0] == 0:
        return 0
    return int(idx[0]) if idx.size else None


def run_second_order(p: SecondOrderParams | None = None) -> "LectureResult":
    """Phase portrait (a = a_true) and trajectories (a = a_true and time-varying a(t)).

    Parameters
    ----------
    p : SecondOrderParams, optional
        The parameters; default ``SecondOrderParams()`` (the lecture's values).

    Returns
    -------
    LectureResult
        Named ``"second-order"``; ``summary["portrait"]`` counts converged and escaped
        trajectories, ``summary["trajectory"]`` gives for the ``constant`` and ``varying``
        cases the reaching time and its bound ``|s(0)|/eta``. The arrays hold the portrait
        (prefix ``"portrait_"``) and each case's ``t``, ``x``, ``u`` and ``s``.
    """
    p = p or SecondOrderParams()
    ctrl = second_order_controller(p)
    arrays: dict = {}
    pp = phase_portrait(closed_loop(second_order_plant(p.a_true), ctrl), p.x_range,
                        tf=p.portrait_tf, dt=p.portrait_dt)
    _store_portrait(arrays, "portrait_", pp)
    fin = pp.final_norms()
    # where the sliding condition is guaranteed along the box: k >= F + eta
    ok = p.k >= p.F(pp.initial_conditions[:, 0], pp.initial_conditions[:, 1]) + p.eta
    portrait_summary = {
        "a": p.a_true, "n_trajectories": int(fin.size),
        "n_converged": int((fin < p.tol).sum()),
        "n_escaped": int(np.isinf(fin).sum()),
        "n_start_where_sliding_condition_guaranteed": int(ok.sum()),
        # F <= half y'^2 (|cos 3y| <= 1): the condition holds for any y when |y'| <= this
        "dy_limit_for_guarantee": math.sqrt((p.k - p.eta)
                                            / max(p.a_max - p.a_hat, p.a_hat - p.a_min)),
    }
    runs = {}
    cases = {"constant": p.a_true,
             "varying": lambda t: p.a_hat + p.a_amp * np.sin(p.a_freq * t)}
    for name, a in cases.items():
        sim = simulate_controller(second_order_plant(a), ctrl, [[p.y0, p.dy0]], p.tf, p.dt)
        y, dy = sim.x[0, :, 0], sim.x[0, :, 1]
        s = dy + p.lam * y
        ir = _reaching_index(s)
        eta_margin = p.k - p.F(y, dy)          # guaranteed reaching rate along the path
        pre = slice(0, (ir or len(s)) + 1)
        eta_min = float(np.min(eta_margin[pre]))
        runs[name] = {
            "t_reach": None if ir is None else float(sim.t[ir]),
            "t_reach_bound": abs(s[0]) / eta_min if eta_min > 0 else None,
            "min_guaranteed_eta_before_reach": eta_min,
            "final_abs_y": float(abs(y[-1])), "final_abs_dy": float(abs(dy[-1])),
            "max_abs_s_after_reach": None if ir is None else float(np.max(np.abs(s[ir:]))),
        }
        arrays[f"{name}_t"] = sim.t
        arrays[f"{name}_x"] = sim.x[0]
        arrays[f"{name}_u"] = sim.u[0]
        arrays[f"{name}_s"] = s
    summary = {"portrait": portrait_summary, "trajectory": runs,
               "F": "F = 0.5 y'^2 |cos 3y|; sliding condition guaranteed where k >= F + eta",
               "integrator": INTEGRATOR_NOTE}
    return LectureResult("second-order", p.to_dict(), summary, arrays)


# --------------------------------------------------------------------------------------------
# Example 3 and 4: the underwater vehicle
# --------------------------------------------------------------------------------------------

def sine_trajectory(t):
    """Desired trajectory of the underwater example: ``(y_d, y_d', y_d'') = (sin t, cos t, -sin t)``.

    Parameters
    ----------
    t : float or array_like
        Time(s) (s).

    Returns
    -------
    tuple of 3 floats or ndarrays
        ``(sin t, cos t, -sin t)``, shaped like ``t``.
    """
    return np.sin(t), np.cos(t), -np.sin(t)


@dataclass(frozen=True)
class UnderwaterParams(_Params):
    """Underwater vehicle ``m y'' + b y'|y'| + c g = u`` (lecture, "Bounds on Sliding Gain").

    True parameters ``m = m0 + m1 sin t``, ``b = b0 + b1 sin t``, ``c = c0 + c1 sin t``; guesses
    ``m_hat, b_hat, c_hat``; surface s = y~' + lam y~ (n = 2), gain ``k``, reaching rate ``eta``,
    boundary layer ``Phi``; y_d = sin t. Values from DESIGN.md sec. 5 (the lecture's code).

    ``u_hat_form`` selects the nominal control: ``"consistent"`` (default) is the lecture's
    formula u^ = h^-1 (-f^ + y_d'' + lam y~'), i.e. a term -lam (y' - y_d'); ``"lecture-code"``
    is the lecture's code, which uses +lam (y' - y_d') (DESIGN.md sec. 5).

    Parameters
    ----------
    m0, m1 : float, optional
        True mass m(t) = m0 + m1 sin t, with m0 > 0 and 0 <= m1 < m0. Defaults 1.2 and 0.5.
    b0, b1 : float, optional
        True drag coefficient b(t) = b0 + b1 sin t (b0 > 0, b1 >= 0). Defaults 1.9 and 0.5.
    c0, c1 : float, optional
        True coefficient c(t) = c0 + c1 sin t of the c g term (c0 > 0, c1 >= 0). Defaults 5.2
        and 0.2.
    g : float, optional
        Gravitational acceleration (m/s^2), > 0. Default 9.81.
    m_hat, b_hat, c_hat : float, optional
        The controller's guesses of m, b and c, > 0. Defaults 1, 2 and 5.
    lam : float, optional
        Surface slope lambda > 0 of s = y~' + lambda y~ (1/s). Default 1.
    k : float, optional
        Switching gain k > 0 of u = u^ + (k/h^) sign(s). Default 15.
    eta : float, optional
        Reaching rate eta > 0 of the sliding condition (reaching-time bound ``|s(0)|/eta`` and
        the gain bounds). Default 0.1.
    Phi : float, optional
        Boundary-layer thickness Phi > 0 of the smoothed law, in units of s. Default 0.05.
    y0, dy0 : float, optional
        Initial state y(0), y'(0). Defaults -1 and 0.
    tf : float, optional
        Simulated duration (s), > 0. Default 15.
    dt : float, optional
        Fixed RK4 step and sampling period (s), > 0 and <= ``tf``. Default 1e-3.
    settle : float, optional
        The "settled" statistics start this many time constants 1/lambda after the surface
        (or the boundary layer) is reached (>= 0). Default 5.
    u_hat_form : {"consistent", "lecture-code"}, optional
        The sign of the lambda term of the nominal control, see above. Default
        ``"consistent"``.

    Raises
    ------
    ParameterError
        If a value is out of range, ``m1 >= m0`` or ``u_hat_form`` is unknown.
    """

    m0: float = 1.2
    m1: float = 0.5
    b0: float = 1.9
    b1: float = 0.5
    c0: float = 5.2
    c1: float = 0.2
    g: float = 9.81
    m_hat: float = 1.0
    b_hat: float = 2.0
    c_hat: float = 5.0
    lam: float = 1.0
    k: float = 15.0
    eta: float = 0.1
    Phi: float = 0.05
    y0: float = -1.0
    dy0: float = 0.0
    tf: float = 15.0
    dt: float = 1e-3
    settle: float = 5.0
    u_hat_form: str = "consistent"
    _positive = ("m0", "b0", "c0", "g", "m_hat", "b_hat", "c_hat", "lam", "k", "eta", "Phi",
                 "tf", "dt")
    _nonnegative = ("m1", "b1", "c1", "settle")

    def _check(self):
        if self.m1 >= self.m0:
            raise ParameterError("m1", self.m1, f"must be < m0={self.m0} (mass stays > 0)")
        v.choice("u_hat_form", self.u_hat_form, {"consistent", "lecture-code"})

    def true_params(self, t):
        """``(m, b, c)`` at time ``t``.

        Parameters
        ----------
        t : float or array_like
            Time(s) (s).

        Returns
        -------
        tuple of 3 floats or ndarrays
            ``(m0 + m1 sin t, b0 + b1 sin t, c0 + c1 sin t)``, shaped like ``t``.
        """
        st = np.sin(t)
        return self.m0 + self.m1 * st, self.b0 + self.b1 * st, self.c0 + self.c1 * st


def underwater_plant(p: UnderwaterParams) -> Callable:
    """``plant(x, t, u)``: ``y'' = (-b y'|y'| - c g + u)/m`` with the time-varying m, b, c.

    (The lecture's printed reformulation ``(b/m) y'|y'| - (b/c) g`` has typos; its code, used
    here, is right.)

    Parameters
    ----------
    p : UnderwaterParams
        The true parameters ``m0, m1, b0, b1, c0, c1`` and ``g`` are used.

    Returns
    -------
    callable
        ``plant(x, t, u)`` returning ``(y', y'')`` for the state ``x = (y, y')``.
    """
    def plant(x, t, u):
        y, dy = x[0], x[1]
        m, b, c = p.true_params(t)
        return dy, (-b * dy * np.abs(dy) - c * p.g + u) / m
    return plant


def _underwater_terms(p: UnderwaterParams, x, t):
    """s, u^ and the nominal model at state ``x`` and time ``t`` (column-wise)."""
    y, dy = x[0], x[1]
    yd, dyd, ddyd = sine_trajectory(t)
    e, de = yd - y, dyd - dy                      # y~ = y_d - y and its derivative
    s = de + p.lam * e
    f_hat = (-p.b_hat * dy * np.abs(dy) - p.c_hat * p.g) / p.m_hat
    h_hat = 1.0 / p.m_hat
    lam_term = p.lam * de if p.u_hat_form == "consistent" else -p.lam * de
    u_hat = (-f_hat + ddyd + lam_term) / h_hat
    return s, u_hat, f_hat, h_hat


def underwater_controller(p: UnderwaterParams, Phi: float | None = None) -> Callable:
    """Sliding controller of the underwater vehicle, ``control(x, t)``.

    ``u = u^ + (k/h^) sign(s)`` (switching) or ``u = u^ + (k/h^) sat(s/Phi)`` (boundary layer,
    ``Phi`` > 0), with s = y~' + lam y~, y~ = y_d - y and
    ``u^ = h^-1 (-f^ + y_d'' + lam y~')`` (lecture, "Sliding mode for N-Dimensional Companion
    Form"). With ``p.u_hat_form == "consistent"`` (default) the lambda term is
    ``-lam (y' - y_d')``, consistent with the lecture's definition of y~; the lecture's code
    writes ``+lam (y' - y_d')`` (``u_hat_form="lecture-code"``). Both converge because k = 15
    dominates (DESIGN.md sec. 5). The code's ``-k m_hat sign(y - y_d + ...)`` equals
    ``(k/h^) sign(s)`` here.

    Parameters
    ----------
    p : UnderwaterParams
        The guesses ``m_hat, b_hat, c_hat``, ``g``, ``lam``, ``k`` and ``u_hat_form`` are
        used.
    Phi : float, optional
        Boundary-layer thickness (> 0, units of s); None (the default) gives the switching
        law. ``p.Phi`` is not used here.

    Returns
    -------
    callable
        ``control(x, t)`` returning u for the state ``x = (y, y')`` at time ``t`` (s).

    Raises
    ------
    ParameterError
        If ``Phi`` is given and not positive.
    """
    if Phi is not None:
        Phi = v.positive("Phi", Phi)

    def control(x, t):
        s, u_hat, _, h_hat = _underwater_terms(p, x, t)
        return u_hat + p.k / h_hat * switching(s, Phi)
    return control


def underwater_bounds(p: UnderwaterParams, dy):
    """Model-error bounds of the underwater vehicle over the parameter box.

    The box is ``m in [m0 - m1, m0 + m1]``, ``b in [b0 - b1, b0 + b1]``, ``c in [c0 - c1, c0 + c1]``
    (everything the sine variation reaches, treated as independent). ``f`` is monotone in b, c
    and 1/m, so the extremes of ``|f^ - f|`` and ``|h^ - h|`` sit at the box corners.

    Parameters
    ----------
    p : UnderwaterParams
    dy : float or array_like
        Velocity y'.

    Returns
    -------
    dict
        ``F`` (array like ``dy``) with ``|f^ - f| <= F``, ``H`` with ``|h^ - h| <= H``, ``h_min``,
        ``h_max`` and ``h_hat``. These use the lecture's guesses (not the box midpoints the
        lecture's derivation assumes).
    """
    dy = np.asarray(dy, dtype=float)
    f_hat = (-p.b_hat * dy * np.abs(dy) - p.c_hat * p.g) / p.m_hat
    F = np.zeros_like(dy)
    for m, b, c in product((p.m0 - p.m1, p.m0 + p.m1), (p.b0 - p.b1, p.b0 + p.b1),
                           (p.c0 - p.c1, p.c0 + p.c1)):
        F = np.maximum(F, np.abs(f_hat - (-b * dy * np.abs(dy) - c * p.g) / m))
    h_hat = 1.0 / p.m_hat
    h_min, h_max = 1.0 / (p.m0 + p.m1), 1.0 / (p.m0 - p.m1)
    return {"F": F, "H": max(abs(h_hat - h_min), abs(h_hat - h_max)), "h_min": h_min,
            "h_max": h_max, "h_hat": h_hat}


def _run_underwater_sim(p: UnderwaterParams, Phi):
    sim = simulate_controller(underwater_plant(p), underwater_controller(p, Phi),
                              [[p.y0, p.dy0]], p.tf, p.dt)
    x, t = sim.x[0], sim.t
    s, u_hat, _, h_hat = _underwater_terms(p, x.T, t)
    yd, dyd, _ = sine_trajectory(t)
    return {"t": t, "x": x, "u": sim.u[0], "s": s, "u_hat": u_hat,
            "u_s": sim.u[0] - u_hat, "e": yd - x[:, 0], "de": dyd - x[:, 1]}


def _tracking_summary(p: UnderwaterParams, r: dict, Phi) -> dict:
    t, s, e, de = r["t"], r["s"], r["e"], r["de"]
    if Phi is None:
        ir = _reaching_index(s)
    else:
        inside = np.nonzero(np.abs(s) <= Phi)[0]
        ir = int(inside[0]) if inside.size else None
    out = {"t_reach": None if ir is None else float(t[ir]),
           "t_reach_bound": float(abs(s[0]) / p.eta)}
    if ir is None:
        return out
    after = slice(ir, None)
    settled = t >= t[ir] + p.settle / p.lam
    out.update({
        "max_abs_s_after_reach": float(np.max(np.abs(s[after]))),
        "max_abs_e_after_reach": float(np.max(np.abs(e[after]))),
        "max_abs_e_settled": float(np.max(np.abs(e[settled]))) if settled.any() else None,
        "rms_e_settled": float(np.sqrt(np.mean(e[settled] ** 2))) if settled.any() else None,
        "max_abs_de_settled": float(np.max(np.abs(de[settled]))) if settled.any() else None,
        "t_settled_from": float(t[ir] + p.settle / p.lam),
        "switching_sign_changes_after_reach": sign_changes(r["u_s"][after]),
        "u_total_variation_per_s": float(np.sum(np.abs(np.diff(r["u"][after])))
                                         / max(t[-1] - t[ir], 1e-12)),
        "max_abs_u": float(np.max(np.abs(r["u"]))),
    })
    if Phi is not None:
        # |y~| <= Phi/lam^(n-1) once in the layer: the exact envelope of y~' + lam y~ = s, |s|<=Phi
        dt_r = t[after] - t[ir]
        decay = np.exp(-p.lam * dt_r)
        env = decay * abs(e[ir]) + Phi / p.lam * (1.0 - decay)
        eps = Phi / p.lam                              # n = 2
        out.update({
            "epsilon": eps, "epsilon_dot_bound": 2.0 * p.lam * eps,
            "layer_invariant": bool(np.all(np.abs(s[after]) <= Phi * (1 + 1e-9))),
            "envelope_holds": bool(np.all(np.abs(e[after]) <= env + 1e-9)),
            "max_excess_over_envelope": float(np.max(np.abs(e[after]) - env)),
            "abs_e_at_reach": float(abs(e[ir])),
            "precision_holds_settled": bool(settled.any()
                                            and np.max(np.abs(e[settled])) <= eps),
            "derivative_bound_holds_settled": bool(settled.any() and np.max(
                np.abs(de[settled])) <= 2.0 * p.lam * eps),
        })
    return out


def run_underwater(p: UnderwaterParams | None = None) -> "LectureResult":
    """Switching and boundary-layer controllers on the underwater vehicle, precision check.

    Runs ``u_hat_form`` as given, plus the other form for comparison (only its numbers).

    Parameters
    ----------
    p : UnderwaterParams, optional
        The parameters; default ``UnderwaterParams()`` (the lecture's values).

    Returns
    -------
    LectureResult
        Named ``"underwater"``; ``summary["switching"]`` and ``summary["boundary_layer"]``
        give the reaching time, the settled tracking error and the sign changes of the
        switching term, plus for the boundary layer the precision epsilon = Phi/lambda and
        whether ``|y~| <= epsilon`` holds. The arrays hold each run's ``t``, ``x``, ``u``, ``s``,
        ``e`` (prefixes ``"switching_"`` and ``"boundary_"``).
    """
    p = p or UnderwaterParams()
    sw, bl = _run_underwater_sim(p, None), _run_underwater_sim(p, p.Phi)
    other = "lecture-code" if p.u_hat_form == "consistent" else "consistent"
    q = UnderwaterParams(**{**asdict(p), "u_hat_form": other})
    summary = {
        "switching": _tracking_summary(p, sw, None),
        "boundary_layer": _tracking_summary(p, bl, p.Phi),
        f"other_u_hat_form_{other}": {
            "switching": _tracking_summary(q, _run_underwater_sim(q, None), None),
            "boundary_layer": _tracking_summary(q, _run_underwater_sim(q, p.Phi), p.Phi)},
        "precision_claim": "|y~| <= Phi/lam^(n-1) (n = 2) after the reaching phase; checked "
                           "as the exact envelope after |s| first enters the layer and as "
                           "max |y~| after settle/lam more seconds",
        "integrator": INTEGRATOR_NOTE,
    }
    arrays = {f"{pre}_{k}": val for pre, r in (("switching", sw), ("boundary", bl))
              for k, val in r.items()}
    return LectureResult("underwater", p.to_dict(), summary, arrays)


@dataclass(frozen=True)
class GainBoundParams(UnderwaterParams):
    """Parameters of the ``gain-bound`` example: the underwater vehicle's (same fields).

    See :class:`UnderwaterParams` for the model; ``Phi`` and ``settle`` are not used by this
    example.

    Parameters
    ----------
    m0, m1 : float, optional
        True mass m(t) = m0 + m1 sin t, with m0 > 0 and 0 <= m1 < m0. Defaults 1.2 and 0.5.
    b0, b1 : float, optional
        True drag coefficient b(t) = b0 + b1 sin t (b0 > 0, b1 >= 0). Defaults 1.9 and 0.5.
    c0, c1 : float, optional
        True coefficient c(t) = c0 + c1 sin t of the c g term (c0 > 0, c1 >= 0). Defaults 5.2
        and 0.2.
    g : float, optional
        Gravitational acceleration (m/s^2), > 0. Default 9.81.
    m_hat, b_hat, c_hat : float, optional
        The controller's guesses of m, b and c, > 0. Defaults 1, 2 and 5.
    lam : float, optional
        Surface slope lambda > 0 of s = y~' + lambda y~ (1/s). Default 1.
    k : float, optional
        Switching gain k > 0 of u = u^ + (k/h^) sign(s). Default 15.
    eta : float, optional
        Reaching rate eta > 0 of the sliding condition (reaching-time bound ``|s(0)|/eta`` and
        the gain bounds). Default 0.1.
    Phi : float, optional
        Boundary-layer thickness Phi > 0 of the smoothed law, in units of s. Default 0.05.
    y0, dy0 : float, optional
        Initial state y(0), y'(0). Defaults -1 and 0.
    tf : float, optional
        Simulated duration (s), > 0. Default 15.
    dt : float, optional
        Fixed RK4 step and sampling period (s), > 0 and <= ``tf``. Default 1e-3.
    settle : float, optional
        The "settled" statistics start this many time constants 1/lambda after the surface
        (or the boundary layer) is reached (>= 0). Default 5.
    u_hat_form : {"consistent", "lecture-code"}, optional
        The sign of the lambda term of the nominal control, see above. Default
        ``"consistent"``.

    Raises
    ------
    ParameterError
        If a value is out of range, ``m1 >= m0`` or ``u_hat_form`` is unknown.
    """


def run_gain_bound(p: UnderwaterParams | None = None) -> "LectureResult":
    """Sliding-gain bounds along the switching underwater trajectory against the chosen ``k``.

    Along the trajectory of the switching controller it evaluates

    * ``k_printed = (H/h_min)(eta + F + H|u^|)`` (the lecture's boxed formula),
    * ``k_derived = (h^/h_min)(eta + F + H|u^|)`` (its worst case as derived),
    * ``k_true = (h^/h)(eta + |f~| + |h~||u^|)`` with the true parameters at that time
      (the lecture's ``k_min`` line), and
    * ``k_exact = (h^/h)(eta + |f~ + h~ u^|)``, the smallest k for which the sliding condition
      holds at that state whatever the sign of s (no triangle inequality).

    Parameters
    ----------
    p : UnderwaterParams, optional
        The parameters; default ``GainBoundParams()`` (the lecture's values, k = 15).

    Returns
    -------
    LectureResult
        Named ``"gain-bound"``; the summary gives min, max, mean and the fraction of time
        ``k`` satisfies each bound; the arrays hold the bounds along the trajectory.
    """
    p = p or GainBoundParams()
    r = _run_underwater_sim(p, None)
    t, x, u_hat = r["t"], r["x"], r["u_hat"]
    dy = x[:, 1]
    bnd = underwater_bounds(p, dy)
    k_pr = sliding_gain_bound(p.eta, bnd["F"], bnd["H"], u_hat, bnd["h_min"], form="printed")
    k_de = sliding_gain_bound(p.eta, bnd["F"], bnd["H"], u_hat, bnd["h_min"],
                              h_hat=bnd["h_hat"], form="derived")
    m, b, c = p.true_params(t)
    f = (-b * dy * np.abs(dy) - c * p.g) / m
    h = 1.0 / m
    _, _, f_hat, h_hat = _underwater_terms(p, x.T, t)
    f_t, h_t = f_hat - f, h_hat - h
    k_true = h_hat / h * (p.eta + np.abs(f_t) + np.abs(h_t) * np.abs(u_hat))
    k_exact = h_hat / h * (p.eta + np.abs(f_t + h_t * u_hat))

    def stats(z):
        return {"min": float(np.min(z)), "max": float(np.max(z)), "mean": float(np.mean(z)),
                "fraction_of_time_k_satisfies": float(np.mean(p.k >= z))}
    summary = {
        "k": p.k, "H": bnd["H"], "h_min": bnd["h_min"], "h_max": bnd["h_max"],
        "h_hat": bnd["h_hat"], "F_max": float(np.max(bnd["F"])), "F_min": float(np.min(bnd["F"])),
        "abs_u_hat_max": float(np.max(np.abs(u_hat))),
        "k_printed": stats(k_pr), "k_derived": stats(k_de), "k_true": stats(k_true),
        "k_exact": stats(k_exact),
        "note": "k_printed uses the lecture's boxed H/h_min, k_derived the derived h_hat/h_min; "
                "k_true/k_exact use the true parameters along the trajectory",
        "integrator": INTEGRATOR_NOTE,
    }
    arrays = {"t": t, "x": x, "u_hat": u_hat, "F": bnd["F"], "k_printed": k_pr,
              "k_derived": k_de, "k_true": k_true, "k_exact": k_exact}
    return LectureResult("gain-bound", p.to_dict(), summary, arrays)


# --------------------------------------------------------------------------------------------
# Example 5: robust inverse dynamics of a manipulator
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class TwoLinkArm:
    """Planar two-link arm in a vertical plane, revolute joints, analytic dynamics.

    ``M(q) q'' + c(q, q') + g(q) + F_v q' = tau``, joint angles from the horizontal (q1) and
    relative to link 1 (q2); link i has mass ``m_i``, length ``l_i``, centre of mass at
    ``lc_i`` from its joint, inertia ``I_i`` about that centre, viscous friction ``fv_i``.
    With ``a1 = I1 + I2 + m1 lc1^2 + m2 (l1^2 + lc2^2)``, ``a2 = m2 l1 lc2``,
    ``a3 = I2 + m2 lc2^2``::

        M = [[a1 + 2 a2 cos q2, a3 + a2 cos q2], [a3 + a2 cos q2, a3]]
        c = [-a2 sin q2 (2 q1' q2' + q2'^2), a2 sin q2 q1'^2]
        g = g0 [(m1 lc1 + m2 l1) cos q1 + m2 lc2 cos(q1 + q2), m2 lc2 cos(q1 + q2)]

    Defaults: uniform rods of 2 kg / 0.5 m and 1.5 kg / 0.4 m (I = m l^2 / 12), friction
    0.5 and 0.3 N m s/rad. Any object with ``M(q)`` and ``nle(q, qd)`` can replace it in
    :class:`ManipulatorPlant` and :class:`RobustInverseDynamics`.

    Parameters
    ----------
    m1, m2 : float, optional
        Link masses (kg), > 0. Defaults 2 and 1.5.
    l1, l2 : float, optional
        Link lengths (m), > 0. Defaults 0.5 and 0.4.
    lc1, lc2 : float, optional
        Distance of each link's centre of mass from its joint (m), >= 0. Defaults 0.25 and
        0.2 (mid-link).
    I1, I2 : float, optional
        Inertia of each link about its centre of mass (kg m^2), > 0. Defaults m l^2 / 12 of
        the uniform rods.
    fv1, fv2 : float, optional
        Viscous friction of each joint (N m s/rad), >= 0. Defaults 0.5 and 0.3.
    g0 : float, optional
        Gravitational acceleration (m/s^2), >= 0. Default 9.81.

    Raises
    ------
    ParameterError
        If a mass, length or inertia is not positive, or another field is negative.
    """

    m1: float = 2.0
    m2: float = 1.5
    l1: float = 0.5
    l2: float = 0.4
    lc1: float = 0.25
    lc2: float = 0.2
    I1: float = 2.0 * 0.5 ** 2 / 12.0
    I2: float = 1.5 * 0.4 ** 2 / 12.0
    fv1: float = 0.5
    fv2: float = 0.3
    g0: float = 9.81

    def __post_init__(self):
        for name in ("m1", "m2", "l1", "l2", "I1", "I2"):
            v.positive(name, getattr(self, name))
        for name in ("lc1", "lc2", "fv1", "fv2", "g0"):
            v.nonnegative(name, getattr(self, name))

    n = 2

    def _a(self):
        a1 = self.I1 + self.I2 + self.m1 * self.lc1 ** 2 + self.m2 * (self.l1 ** 2 + self.lc2 ** 2)
        return a1, self.m2 * self.l1 * self.lc2, self.I2 + self.m2 * self.lc2 ** 2

    def M(self, q) -> np.ndarray:
        """Inertia matrix (2x2, kg m^2).

        Parameters
        ----------
        q : array_like, shape (2,)
            Joint angles (rad); only q2 matters.

        Returns
        -------
        ndarray, shape (2, 2)
            M(q), symmetric positive definite.
        """
        a1, a2, a3 = self._a()
        c2 = math.cos(q[1])
        return np.array([[a1 + 2.0 * a2 * c2, a3 + a2 * c2], [a3 + a2 * c2, a3]])

    def coriolis(self, q, qd) -> np.ndarray:
        """Coriolis and centrifugal torques c(q, q') (N m).

        Parameters
        ----------
        q : array_like, shape (2,)
            Joint angles (rad).
        qd : array_like, shape (2,)
            Joint velocities (rad/s).

        Returns
        -------
        ndarray, shape (2,)
            c(q, q').
        """
        _, a2, _ = self._a()
        s2 = math.sin(q[1])
        return np.array([-a2 * s2 * (2.0 * qd[0] * qd[1] + qd[1] ** 2), a2 * s2 * qd[0] ** 2])

    def gravity(self, q) -> np.ndarray:
        """Gravity torques g(q) (N m).

        Parameters
        ----------
        q : array_like, shape (2,)
            Joint angles (rad), q1 from the horizontal.

        Returns
        -------
        ndarray, shape (2,)
            g(q).
        """
        c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
        return self.g0 * np.array([(self.m1 * self.lc1 + self.m2 * self.l1) * c1
                                   + self.m2 * self.lc2 * c12, self.m2 * self.lc2 * c12])

    def nle(self, q, qd) -> np.ndarray:
        """Non-linear effects c(q, q') + g(q) + F_v q' (N m).

        Parameters
        ----------
        q : array_like, shape (2,)
            Joint angles (rad).
        qd : array_like, shape (2,)
            Joint velocities (rad/s).

        Returns
        -------
        ndarray, shape (2,)
            The torques that ``M(q) q''`` must be added to, to give the joint torques.
        """
        return self.coriolis(q, qd) + self.gravity(q) + np.array([self.fv1, self.fv2]) * qd

    def scaled(self, mass=(1.0, 1.0), inertia=(1.0, 1.0), friction=1.0) -> "TwoLinkArm":
        """A copy with masses, inertias and friction multiplied (a parametric model error).

        Lengths, centres of mass and ``g0`` are kept.

        Parameters
        ----------
        mass : tuple of 2 floats, optional
            Factors on ``m1`` and ``m2``. Default ``(1, 1)``.
        inertia : tuple of 2 floats, optional
            Factors on ``I1`` and ``I2``. Default ``(1, 1)``.
        friction : float, optional
            Factor on both ``fv1`` and ``fv2`` (0 ignores friction). Default 1.

        Returns
        -------
        TwoLinkArm
            The scaled arm.
        """
        return TwoLinkArm(self.m1 * mass[0], self.m2 * mass[1], self.l1, self.l2, self.lc1,
                          self.lc2, self.I1 * inertia[0], self.I2 * inertia[1],
                          self.fv1 * friction, self.fv2 * friction, self.g0)


class ManipulatorPlant:
    """``plant(x, t, u)`` of M(q) q'' + nle(q, q') + delta(t) = u with x = [q, q'] (lecture's
    "Robust Inverse Dynamics" model; delta is on the left-hand side as printed).

    Parameters
    ----------
    arm : object
        Any object with ``M(q)`` (n x n) and ``nle(q, qd)`` (n,).
    disturbance : callable, optional
        ``delta(t)`` returning an n-vector of torques (N m); zero when omitted.
    """

    def __init__(self, arm, disturbance: Callable | None = None):
        self.arm = arm
        self.disturbance = disturbance

    def delta(self, t) -> np.ndarray | float:
        """The disturbance torques delta(t).

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        ndarray, shape (n,), or float
            ``disturbance(t)`` (N m), or 0.0 without a disturbance.
        """
        return 0.0 if self.disturbance is None else np.asarray(self.disturbance(t), dtype=float)

    def __call__(self, x, t, u):
        n = x.size // 2
        q, qd = x[:n], x[n:]
        qdd = np.linalg.solve(self.arm.M(q), u - self.arm.nle(q, qd) - self.delta(t))
        return np.concatenate([qd, qdd])


def robust_inverse_dynamics(model, q, qd, q_d, qd_d, qdd_d, Lambda, rho: float,
                            epsilon: float = 0.0, K=None):
    """Robust inverse-dynamics torque (lecture, "Robust Controller" and its smoothed form).

    ::

        q~ = q_d - q,  s = q~' + Lambda q~
        v  = q_d'' + Lambda q~' + v_s,   v_s = rho s/||s||   (||s|| > epsilon)
                                         v_s = rho s/epsilon (||s|| <= epsilon)
        u  = M^(q) v + nle^(q, q')

    ``epsilon = 0`` gives the discontinuous law. ``K`` (not in the lecture) adds a linear term
    ``K s`` to v_s; ``rho = 0, K = Lambda`` is computed torque with Kp = Lambda^2, Kd = 2 Lambda,
    used as a baseline. The lecture writes
    ``v_s = (k/sigma_max) M^-1 s/||s||`` and then ``= rho s/||s||``; the scalar ``rho`` form
    (the boxed controller) is used. With B = M^-1 M^ and w = (I - B) v_n - M^-1 (nle^ - nle -
    delta), the sliding condition ``s^T s' <= -eta ||s||`` holds when
    ``rho * lambda_min(sym B) >= ||w|| + eta`` (see :func:`sliding_requirement`).

    Parameters
    ----------
    model : object
        The controller's model, with ``M(q)`` and ``nle(q, qd)``.
    q, qd : ndarray, shape (n,)
        Measured joint positions and velocities.
    q_d, qd_d, qdd_d : ndarray, shape (n,)
        Desired position, velocity, acceleration.
    Lambda : ndarray, shape (n, n)
        Positive-definite surface matrix.
    rho : float
        Robust gain (rad/s^2), >= 0 (0 is plain inverse dynamics with a PD-like outer loop).
    epsilon : float, optional
        Boundary-layer radius on ``||s||`` (rad/s), >= 0.
    K : ndarray, shape (n, n), optional
        Linear gain on s (1/s); none by default.

    Returns
    -------
    u : ndarray, shape (n,)
        Joint torques.
    s : ndarray, shape (n,)
        Sliding variable.
    v_s : ndarray, shape (n,)
        Robust term.
    """
    e, de = q_d - q, qd_d - qd
    s = de + Lambda @ e
    v_n = qdd_d + Lambda @ de
    ns = float(np.linalg.norm(s))
    if epsilon > 0.0 and ns <= epsilon:
        v_s = rho * s / epsilon
    elif ns > 0.0:
        v_s = rho * s / ns
    else:
        v_s = np.zeros_like(s)
    if K is not None:
        v_s = v_s + K @ s
    u = model.M(q) @ (v_n + v_s) + model.nle(q, qd)
    return u, s, v_s


def sinusoid_joint_trajectory(center, amplitude, omega: float) -> Callable:
    """``q_d(t) = center + amplitude sin(omega t)`` with its derivatives, ``t -> (q, q', q'')``.

    Parameters
    ----------
    center : array_like, shape (n,)
        Mean joint positions (rad).
    amplitude : array_like, shape (n,)
        Amplitude of each joint's sinusoid (rad).
    omega : float
        Angular frequency (rad/s), shared by all joints.

    Returns
    -------
    callable
        ``traj(t)`` returning ``(q_d, q_d', q_d'')``, three arrays of shape (n,).

    Raises
    ------
    ParameterError
        If ``amplitude`` does not match ``center`` or a value is not finite.
    """
    center = v.as_vector("center", center)
    amplitude = v.as_vector("amplitude", amplitude, center.size)
    omega = v.finite("omega", omega)

    def traj(t):
        st, ct = math.sin(omega * t), math.cos(omega * t)
        return (center + amplitude * st, amplitude * omega * ct, -amplitude * omega ** 2 * st)
    return traj


def _pd_matrix(name: str, value) -> np.ndarray:
    """A positive-definite matrix from a matrix or a vector (the diagonal)."""
    arr = np.asarray(value, dtype=float)
    arr = np.diag(v.as_vector(name, arr)) if arr.ndim == 1 else v.as_matrix(name, arr,
                                                                              (None, None))
    if arr.shape[0] != arr.shape[1] or np.min(np.linalg.eigvalsh(0.5 * (arr + arr.T))) <= 0:
        raise ParameterError(name, arr, "must be a square positive-definite matrix")
    return arr


class RobustInverseDynamics:
    """Controller ``control(x, t)`` wrapping :func:`robust_inverse_dynamics` for a trajectory.

    Parameters
    ----------
    model : object
        The controller's dynamics model (``M(q)``, ``nle(q, qd)``); any number of joints.
    trajectory : callable
        ``t -> (q_d, qd_d, qdd_d)``.
    Lambda : array_like, shape (n, n) or (n,)
        Surface matrix (a vector means a diagonal); must be positive definite.
    rho : float
        Robust gain, >= 0.
    epsilon : float, optional
        Boundary-layer radius, >= 0 (0: discontinuous law).
    K : array_like, shape (n, n) or (n,), optional
        Linear gain on s (not in the lecture; for a computed-torque baseline).
    """

    def __init__(self, model, trajectory: Callable, Lambda, rho: float, epsilon: float = 0.0,
                 K=None):
        self.model, self.trajectory = model, trajectory
        self.Lambda = _pd_matrix("Lambda", Lambda)
        self.K = None if K is None else _pd_matrix("K", K)
        self.rho = v.nonnegative("rho", rho)
        self.epsilon = v.nonnegative("epsilon", epsilon)

    def terms(self, x, t):
        """``(u, s, v_s)`` at state ``x = [q, q']`` and time ``t``.

        Parameters
        ----------
        x : ndarray, shape (2 n,)
            Joint positions (rad) followed by joint velocities (rad/s).
        t : float
            Time (s) at which the desired trajectory is taken.

        Returns
        -------
        u : ndarray, shape (n,)
            Joint torques (N m).
        s : ndarray, shape (n,)
            Sliding variable s = q~' + Lambda q~ (rad/s).
        v_s : ndarray, shape (n,)
            Robust term (rad/s^2).
        """
        n = x.size // 2
        q_d, qd_d, qdd_d = self.trajectory(t)
        return robust_inverse_dynamics(self.model, x[:n], x[n:], q_d, qd_d, qdd_d,
                                       self.Lambda, self.rho, self.epsilon, self.K)

    def __call__(self, x, t):
        return self.terms(x, t)[0]


def sliding_requirement(plant: ManipulatorPlant, controller: RobustInverseDynamics, x, t,
                        eta: float):
    """Gain the sliding condition needs at each sample, ``(||w|| + eta) / lambda_min(sym B)``.

    With B = M^-1 M^, v_n = q_d'' + Lambda q~' and w = (I - B) v_n - M^-1 (nle^ - nle - delta),
    s' = w - B v_s (lecture, "Sliding condition"), so ``rho * lambda_min(sym B) >= ||w|| + eta``
    guarantees ``s^T s' <= -eta ||s||`` outside the boundary layer.

    Parameters
    ----------
    plant : ManipulatorPlant
        The true plant: its ``arm`` gives M and nle, its ``delta(t)`` the disturbance.
    controller : RobustInverseDynamics
        The controller: its ``model`` gives M^ and nle^, with its ``trajectory`` and
        ``Lambda``.
    x : ndarray, shape (N, 2 n)
        States ``[q, q']`` at the samples (rad, rad/s).
    t : array_like, shape (N,)
        Sample times (s).
    eta : float
        Reaching rate eta > 0 of the condition ``s^T s' <= -eta ||s||``.

    Returns
    -------
    rho_req : ndarray, shape (N,)
        The gain rho needed at each sample (rad/s^2); inf where sym B is not positive
        definite.
    w_norm : ndarray, shape (N,)
        ``||w||`` at each sample.
    lam_min_B : ndarray, shape (N,)
        Smallest eigenvalue of sym B = (B + B^T)/2 at each sample.
    """
    n = x.shape[1] // 2
    rho_req, w_norm, lam_b = (np.empty(len(t)) for _ in range(3))
    for j, (xj, tj) in enumerate(zip(x, t)):
        q, qd = xj[:n], xj[n:]
        q_d, qd_d, qdd_d = controller.trajectory(tj)
        v_n = qdd_d + controller.Lambda @ (qd_d - qd)
        M = plant.arm.M(q)
        B = np.linalg.solve(M, controller.model.M(q))
        f = np.linalg.solve(M, controller.model.nle(q, qd) - plant.arm.nle(q, qd)
                            - plant.delta(tj))
        w = (np.eye(n) - B) @ v_n - f
        w_norm[j] = np.linalg.norm(w)
        lam_b[j] = np.min(np.linalg.eigvalsh(0.5 * (B + B.T)))
        rho_req[j] = (w_norm[j] + eta) / lam_b[j] if lam_b[j] > 0 else np.inf
    return rho_req, w_norm, lam_b


@dataclass(frozen=True)
class TwoLinkParams(_Params):
    """Parameters of the ``two-link`` example (ours; the lecture gives none).

    True arm: :class:`TwoLinkArm` defaults. Controller model: masses and inertias scaled by
    ``mass_scale`` (link 1, link 2) and friction by ``friction_scale`` (0: ignored).
    Disturbance delta(t) = [d1 sin(w t), d2 cos(w t)] with ``delta_amp`` = (d1, d2) N m and
    ``delta_freq`` = w. Desired q_d = q_center + q_amp sin(omega t); q(0) = q_d(0) + q0_offset,
    q'(0) = 0. Surface Lambda = diag(lam); gain rho (rad/s^2), boundary layer epsilon (rad/s).
    rho = 40 exceeds the requirement ``(||w|| + eta)/lambda_min(sym B)``, about 36 at most along the
    smoothed run (reported as ``rho_required_max``).

    Parameters
    ----------
    mass_scale : tuple of 2 floats, optional
        Factors (> 0) on the model's mass and inertia of link 1 and link 2. Default
        ``(0.8, 1.3)``.
    friction_scale : float, optional
        Factor (>= 0) on the model's viscous friction; 0 (the default) ignores it.
    delta_amp : tuple of 2 floats, optional
        Disturbance amplitudes (d1, d2) on joints 1 and 2 (N m), >= 0. Default ``(1, 0.5)``.
    delta_freq : float, optional
        Disturbance angular frequency w (rad/s). Default 3.
    q_center : tuple of 2 floats, optional
        Mean desired joint positions (rad). Default ``(-0.5, 1)``.
    q_amp : tuple of 2 floats, optional
        Amplitudes of the desired sinusoids (rad). Default ``(0.5, 0.4)``.
    omega : float, optional
        Angular frequency of the desired trajectory (rad/s). Default 1.
    q0_offset : tuple of 2 floats, optional
        Initial position error q(0) - q_d(0) (rad). Default ``(0.3, -0.3)``.
    lam : tuple of 2 floats, optional
        Diagonal of the surface matrix Lambda (1/s), > 0. Default ``(5, 5)``.
    rho : float, optional
        Robust gain (rad/s^2), > 0. Default 40.
    epsilon : float, optional
        Boundary-layer radius on ``||s||`` of the smoothed law (rad/s), > 0. Default 0.05.
    eta : float, optional
        Reaching rate eta > 0 used for the reported gain requirement. Default 0.1.
    tf : float, optional
        Simulated duration (s), > 0. Default 5.
    dt : float, optional
        Fixed RK4 step and controller sampling period (s), > 0 and <= ``tf``. Default 1e-3.

    Raises
    ------
    ParameterError
        If a value is out of range.
    """

    mass_scale: tuple = (0.8, 1.3)
    friction_scale: float = 0.0
    delta_amp: tuple = (1.0, 0.5)
    delta_freq: float = 3.0
    q_center: tuple = (-0.5, 1.0)
    q_amp: tuple = (0.5, 0.4)
    omega: float = 1.0
    q0_offset: tuple = (0.3, -0.3)
    lam: tuple = (5.0, 5.0)
    rho: float = 40.0
    epsilon: float = 0.05
    eta: float = 0.1
    tf: float = 5.0
    dt: float = 1e-3
    _positive = ("mass_scale", "lam", "rho", "epsilon", "eta", "tf", "dt")
    _nonnegative = ("friction_scale", "delta_amp")

    def disturbance(self) -> Callable:
        """The disturbance torques delta(t) = [d1 sin(w t), d2 cos(w t)] (N m).

        Returns
        -------
        callable
            ``delta(t)`` returning an ndarray of shape (2,).
        """
        d1, d2, w = self.delta_amp[0], self.delta_amp[1], self.delta_freq
        return lambda t: np.array([d1 * math.sin(w * t), d2 * math.cos(w * t)])


def _rid_stats(t, e, s, u, rho: float, eps: float):
    """Key numbers of a robust-inverse-dynamics run (errors and ``s`` over the last second,
    reaching time, chattering of ``s`` and ``u``); returns ``(info, ||e||, last-second mask)``."""
    en, sn = np.linalg.norm(e, axis=1), np.linalg.norm(s, axis=1)
    last = t >= t[-1] - 1.0
    below = np.nonzero(en < 1e-2)[0]
    ir = np.nonzero(sn <= max(eps, 0.0) + 1e-12)[0] if eps > 0 else \
        np.nonzero(np.any(np.sign(s) != np.sign(s[0]), axis=1))[0]
    info = {
        "rho": rho, "epsilon": eps,
        "max_err_norm_last_1s": float(np.max(en[last])),
        "max_abs_err_last_1s": [float(z) for z in np.max(np.abs(e[last]), axis=0)],
        "t_err_below_1e-2": float(t[below[0]]) if below.size else None,
        "t_reach": float(t[ir[0]]) if ir.size else None,
        "max_s_norm_last_1s": float(np.max(sn[last])),
        "sign_changes_s_last_1s": [sign_changes(s[last, i]) for i in range(s.shape[1])],
        "u_total_variation_per_s_last_1s": float(np.sum(np.abs(np.diff(u[last], axis=0)))
                                                 / 1.0),
        "max_abs_u": [float(z) for z in np.max(np.abs(u), axis=0)],
    }
    return info, en, last


def run_two_link(p: TwoLinkParams | None = None) -> "LectureResult":
    """Robust inverse dynamics on the two-link arm: switching, smoothed, computed torque.

    The baseline ``computed-torque`` is the same inverse dynamics with rho = 0 and K = Lambda
    (Kp = Lambda^2, Kd = 2 Lambda). Precision of the smoothed law once ``||s|| <= epsilon``:
    ``|q~_i| <= epsilon/lambda_i``, so ``||q~|| <= epsilon/min(lam)`` (``err_bound``).

    Parameters
    ----------
    p : TwoLinkParams, optional
        The parameters; default ``TwoLinkParams()``.

    Returns
    -------
    LectureResult
        Named ``"two-link"``; the summary has, for ``switching``, ``smoothed`` and
        ``computed-torque``, the error over the last second, the reaching time and the
        chattering of s and u (for ``smoothed`` also the gain requirement of
        :func:`sliding_requirement`); the arrays hold each variant's ``t``, ``x``, ``u``,
        ``e`` and ``s`` and the desired positions ``q_desired``.
    """
    p = p or TwoLinkParams()
    arm = TwoLinkArm()
    model = arm.scaled(mass=p.mass_scale, inertia=p.mass_scale, friction=p.friction_scale)
    plant = ManipulatorPlant(arm, p.disturbance())
    traj = sinusoid_joint_trajectory(p.q_center, p.q_amp, p.omega)
    q0 = traj(0.0)[0] + np.array(p.q0_offset)
    x0 = np.concatenate([q0, np.zeros(2)])
    variants = {"switching": (p.rho, 0.0, None), "smoothed": (p.rho, p.epsilon, None),
                "computed-torque": (0.0, 0.0, p.lam)}
    arrays, summary = {}, {"err_bound": p.epsilon / min(p.lam)}
    for name, (rho, eps, K) in variants.items():
        ctrl = RobustInverseDynamics(model, traj, p.lam, rho, eps, K)
        sim = simulate_controller(plant, ctrl, x0, p.tf, p.dt)
        x, t, u = sim.x[0], sim.t, sim.u[0]
        qd_all = np.array([traj(tj)[0] for tj in t])
        dqd_all = np.array([traj(tj)[1] for tj in t])
        e = qd_all - x[:, :2]
        s = dqd_all - x[:, 2:] + e @ ctrl.Lambda.T
        info, en, last = _rid_stats(t, e, s, u, rho, eps)
        if K is not None:
            info["K"] = list(K)
        if name == "smoothed":
            stride = max(1, len(t) // 500)
            rho_req, w_norm, lam_b = sliding_requirement(plant, ctrl, x[::stride], t[::stride],
                                                         p.eta)
            info.update({"rho_required_max": float(np.max(rho_req)),
                         "w_norm_max": float(np.max(w_norm)),
                         "lambda_min_symB_min": float(np.min(lam_b)),
                         "rho_satisfies_requirement_fraction": float(np.mean(rho >= rho_req)),
                         "err_within_bound_last_1s": bool(np.max(en[last])
                                                          <= p.epsilon / min(p.lam))})
            arrays["rho_required"], arrays["rho_required_t"] = rho_req, t[::stride]
        summary[name] = info
        for key, val in (("t", t), ("x", x), ("u", u), ("e", e), ("s", s)):
            arrays[f"{name.replace('-', '_')}_{key}"] = val
    arrays["q_desired"] = qd_all
    summary["arm"] = asdict(arm)
    summary["model"] = asdict(model)
    summary["integrator"] = INTEGRATOR_NOTE
    return LectureResult("two-link", p.to_dict(), summary, arrays)


@dataclass(frozen=True)
class KR6Params(_Params):
    """Parameters of the ``kr6`` example (ours; the lecture gives none): the same robust inverse
    dynamics on the six-joint KUKA KR6 R900 model of :mod:`smcvs.robot.dynamics` (packaged
    inertial **estimates**, 6 kg payload, viscous and smoothed static friction).

    True arm: the packaged model. Controller model: link masses and inertias (not the rotor
    armatures, motor data) scaled by ``model_mass_scale``, payload ``model_payload`` kg instead
    of 6 kg, friction scaled by ``friction_scale`` (0: ignored). Disturbance delta(t) =
    ``delta_amp`` o sin(``delta_freq`` t + i pi/3) N m on joint i (left-hand side, as in the
    lecture). Desired q_d = q_center + q_amp o sin(omega t) (q_center: the tracking task's
    q(0), Sec. 10.1 ii, clear of the wrist singularity q5 = 0 and of the joint limits);
    q(0) = q_d(0) + q0_offset, q'(0) = 0. Surface Lambda = diag(lam); gain rho (rad/s^2),
    boundary layer epsilon (rad/s). rho = 60 exceeds the requirement
    ``(||w|| + eta)/lambda_min(sym B)``, about 46 at most along the smoothed run (reported as
    ``rho_required_max``).

    Integration: :class:`smcvs.sim.dynamic_plant.DynamicPlant` (semi-implicit, 10 sub-steps a
    period, stable with the stiff static friction), the torque and delta sampled every ``dt``
    and held (zero-order hold, as :func:`simulate_controller` does).

    Parameters
    ----------
    model_mass_scale : float, optional
        Factor (> 0) on the controller model's link masses and inertias. Default 0.8.
    model_payload : float, optional
        Payload mass the controller assumes (kg), >= 0; the true one is 6 kg. Default 4.5.
    friction_scale : float, optional
        Factor (>= 0) on the model's viscous and Coulomb friction; 0 (the default) ignores
        friction.
    delta_amp : tuple of 6 floats, optional
        Disturbance amplitude on each joint (N m), >= 0. Default
        ``(5, 10, 5, 0.5, 0.5, 0.2)``.
    delta_freq : float, optional
        Disturbance angular frequency (rad/s). Default 3.
    q_center : tuple of 6 floats, optional
        Mean desired joint positions (rad); default the tracking task's q(0),
        ``(0, 0.17, -1.22, 0, -0.52, -1.57)`` (Sec. 10.1 ii).
    q_amp : tuple of 6 floats, optional
        Amplitudes of the desired sinusoids (rad). Default ``(0.4, 0.3, 0.3, 0.5, 0.3, 0.6)``.
    omega : float, optional
        Angular frequency of the desired trajectory (rad/s). Default 1.
    q0_offset : tuple of 6 floats, optional
        Initial position error q(0) - q_d(0) (rad). Default ``(0.1, -0.1, 0.1, -0.1, 0.1,
        -0.1)``.
    lam : tuple of 6 floats, optional
        Diagonal of the surface matrix Lambda (1/s), > 0. Default all 5.
    rho : float, optional
        Robust gain (rad/s^2), > 0. Default 60.
    epsilon : float, optional
        Boundary-layer radius on ``||s||`` of the smoothed law (rad/s), > 0. Default 0.05.
    eta : float, optional
        Reaching rate eta > 0 used for the reported gain requirement. Default 0.1.
    tf : float, optional
        Simulated duration (s), > 0. Default 4.
    dt : float, optional
        Control sampling period and plant step (s), > 0 and <= ``tf``. Default 1e-3.

    Raises
    ------
    ParameterError
        If a value is out of range.
    """

    model_mass_scale: float = 0.8
    model_payload: float = 4.5
    friction_scale: float = 0.0
    delta_amp: tuple = (5.0, 10.0, 5.0, 0.5, 0.5, 0.2)
    delta_freq: float = 3.0
    q_center: tuple = (0.0, 0.17, -1.22, 0.0, -0.52, -1.57)
    q_amp: tuple = (0.4, 0.3, 0.3, 0.5, 0.3, 0.6)
    omega: float = 1.0
    q0_offset: tuple = (0.1, -0.1, 0.1, -0.1, 0.1, -0.1)
    lam: tuple = (5.0, 5.0, 5.0, 5.0, 5.0, 5.0)
    rho: float = 60.0
    epsilon: float = 0.05
    eta: float = 0.1
    tf: float = 4.0
    dt: float = 1e-3
    _positive = ("model_mass_scale", "lam", "rho", "epsilon", "eta", "tf", "dt")
    _nonnegative = ("model_payload", "friction_scale", "delta_amp")

    def disturbance(self) -> Callable:
        """The disturbance torques delta_i(t) = delta_amp_i sin(delta_freq t + i pi/3) (N m).

        Returns
        -------
        callable
            ``delta(t)`` returning an ndarray of shape (6,), joint i = 0..5.
        """
        amp, w = np.array(self.delta_amp), self.delta_freq
        phase = np.arange(amp.size) * math.pi / 3.0
        return lambda t: amp * np.sin(w * t + phase)

    def models(self):
        """``(true, controller's)`` :class:`~smcvs.robot.dynamics.RobotDynamics`."""
        from dataclasses import replace
        from ..robot.dynamics import RigidBody, RobotDynamics, load_parameters
        true = load_parameters()
        k, f = self.model_mass_scale, self.friction_scale
        links = tuple(RigidBody(b.mass * k, b.com, b.inertia * k) for b in true.links)
        pay = true.payload
        ratio = self.model_payload / pay.mass if pay.mass > 0 else 0.0
        model = replace(true, links=links, viscous=true.viscous * f, coulomb=true.coulomb * f,
                        payload=RigidBody(self.model_payload, pay.com, pay.inertia * ratio))
        return RobotDynamics.from_dh(params=true), RobotDynamics.from_dh(params=model)


def _simulate_torque_plant(dyn, control: Callable, q0, tf: float, dt: float,
                           disturbance: Callable) -> Simulation:
    """Like :func:`simulate_controller`, on a :class:`~smcvs.sim.dynamic_plant.DynamicPlant`:
    the torque ``control(x, t)`` and ``delta(t)`` sampled at each grid time and held."""
    from ..sim.dynamic_plant import DynamicPlant
    t = _time_grid(tf, dt)
    plant = DynamicPlant(dyn, q0, dt=float(t[1] - t[0]), substeps=10)
    n = plant.n
    x = np.empty((t.size, 2 * n))
    u = np.empty((t.size, n))
    for j, tj in enumerate(t):
        x[j] = np.concatenate([plant.q, plant.qd])
        u[j] = control(x[j], tj)
        if not np.all(np.isfinite(u[j])):
            raise SimulationError(f"non-finite torque at t={tj:.6g}")
        if j + 1 < t.size:
            plant.step(u[j] - disturbance(tj))
    return Simulation(x[None], u[None], t)


def run_kr6(p: KR6Params | None = None) -> "LectureResult":
    """Robust inverse dynamics on the KR6 R900 model: switching, smoothed, computed torque.

    As :func:`run_two_link` (same controller, same summary keys, ``computed-torque`` the
    rho = 0, K = Lambda baseline) with six joints, a wrong inertial model, unknown payload and
    friction, and the disturbance delta.

    Parameters
    ----------
    p : KR6Params, optional
        The parameters; default ``KR6Params()``.

    Returns
    -------
    LectureResult
        Named ``"kr6"``, with the summary keys and arrays of :func:`run_two_link`.

    Raises
    ------
    ParameterError
        If ``q_center`` does not have one value a joint.
    """
    p = p or KR6Params()
    true, model = p.models()
    n = true.n
    if len(p.q_center) != n:
        raise ParameterError("q_center", p.q_center, f"must have {n} values")
    delta = p.disturbance()
    plant = ManipulatorPlant(true, delta)         # for the sliding requirement only
    traj = sinusoid_joint_trajectory(p.q_center, p.q_amp, p.omega)
    q0 = traj(0.0)[0] + np.array(p.q0_offset)
    variants = {"switching": (p.rho, 0.0, None), "smoothed": (p.rho, p.epsilon, None),
                "computed-torque": (0.0, 0.0, p.lam)}
    arrays, summary = {}, {"err_bound": p.epsilon / min(p.lam)}
    for name, (rho, eps, K) in variants.items():
        ctrl = RobustInverseDynamics(model, traj, p.lam, rho, eps, K)
        sim = _simulate_torque_plant(true, ctrl, q0, p.tf, p.dt, delta)
        x, t, u = sim.x[0], sim.t, sim.u[0]
        qd_all = np.array([traj(tj)[0] for tj in t])
        dqd_all = np.array([traj(tj)[1] for tj in t])
        e = qd_all - x[:, :n]
        s = dqd_all - x[:, n:] + e @ ctrl.Lambda.T
        info, en, last = _rid_stats(t, e, s, u, rho, eps)
        if K is not None:
            info["K"] = list(K)
        if name == "smoothed":
            stride = max(1, len(t) // 500)
            rho_req, w_norm, lam_b = sliding_requirement(plant, ctrl, x[::stride], t[::stride],
                                                         p.eta)
            info.update({"rho_required_max": float(np.max(rho_req)),
                         "w_norm_max": float(np.max(w_norm)),
                         "lambda_min_symB_min": float(np.min(lam_b)),
                         "rho_satisfies_requirement_fraction": float(np.mean(rho >= rho_req)),
                         "err_within_bound_last_1s": bool(np.max(en[last])
                                                          <= p.epsilon / min(p.lam))})
            arrays["rho_required"], arrays["rho_required_t"] = rho_req, t[::stride]
        summary[name] = info
        for key, val in (("t", t), ("x", x), ("u", u), ("e", e), ("s", s)):
            arrays[f"{name.replace('-', '_')}_{key}"] = val
    arrays["q_desired"] = qd_all
    summary["arm"] = "KUKA KR6 R900, packaged inertial estimates (smcvs/data/kr6r900_inertia.toml)"
    summary["model"] = {"mass_scale": p.model_mass_scale, "payload_kg": p.model_payload,
                        "friction_scale": p.friction_scale}
    summary["integrator"] = ("DynamicPlant semi-implicit, 10 sub-steps a period; torque and delta "
                             "sampled and held (zero-order hold)")
    return LectureResult("kr6", p.to_dict(), summary, arrays)


# --------------------------------------------------------------------------------------------
# Results and the example registry
# --------------------------------------------------------------------------------------------

@dataclass
class LectureResult:
    """Outcome of one lecture example.

    Parameters
    ----------
    name : str
        Example name (``EXAMPLES`` key).
    params : dict
        Parameters used (JSON-friendly).
    summary : dict
        Key numbers (JSON-friendly).
    arrays : dict of str to ndarray, optional
        Time series and grids for the figures; default empty.
    """

    name: str
    params: dict
    summary: dict
    arrays: dict = field(default_factory=dict)

    def portrait(self, prefix: str) -> PhasePortrait:
        """Rebuild a stored :class:`PhasePortrait` (``prefix`` such as ``"d0_"``).

        Parameters
        ----------
        prefix : str
            Key prefix of the portrait's arrays: ``"d<i>_"`` for the i-th delta of
            ``rotation``, ``"portrait_"`` for ``second-order``.

        Returns
        -------
        PhasePortrait
            The portrait.

        Raises
        ------
        KeyError
            If no portrait is stored under ``prefix``.
        """
        return _load_portrait(self.arrays, prefix)

    def save(self, out_dir) -> list[Path]:
        """Write ``<name>.json`` (params, summary) and ``<name>.npz`` (arrays) into ``out_dir``.

        Dashes of the name become underscores in the file names.

        Parameters
        ----------
        out_dir : str or path-like
            Output directory, created if missing.

        Returns
        -------
        list of pathlib.Path
            The JSON and NPZ paths written.
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        stem = self.name.replace("-", "_")
        js, npz = out / f"{stem}.json", out / f"{stem}.npz"
        js.write_text(json.dumps({"example": self.name, "params": self.params,
                                  "summary": self.summary}, indent=2, default=_json_default))
        np.savez_compressed(npz, **self.arrays)
        return [js, npz]

    @classmethod
    def load(cls, out_dir, name: str) -> "LectureResult":
        """Read back what :meth:`save` wrote.

        Parameters
        ----------
        out_dir : str or path-like
            The directory :meth:`save` wrote into.
        name : str
            The example name (``EXAMPLES`` key, e.g. ``"two-link"``).

        Returns
        -------
        LectureResult
            The stored result, arrays loaded into memory.

        Raises
        ------
        FileNotFoundError
            If the JSON or NPZ file is missing.
        """
        stem = Path(out_dir) / name.replace("-", "_")
        meta = json.loads(stem.with_suffix(".json").read_text())
        with np.load(stem.with_suffix(".npz")) as z:
            arrays = {k: z[k] for k in z.files}
        return cls(meta["example"], meta["params"], meta["summary"], arrays)


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


@dataclass(frozen=True)
class Example:
    """A lecture example: its parameter class, its runner and a one-line description.

    Parameters
    ----------
    name : str
        The example's name, its ``EXAMPLES`` key and ``smcvs lecture`` argument.
    params : type
        Its parameter dataclass (e.g. :class:`RotationParams`), built by
        ``params.from_overrides(overrides)``.
    run : callable
        Its runner, ``run(params) -> LectureResult``.
    description : str
        One line shown by ``smcvs lecture --list``.
    """

    name: str
    params: type
    run: Callable
    description: str


EXAMPLES: dict[str, Example] = {e.name: e for e in (
    Example("rotation", RotationParams, run_rotation,
            "phase portraits of phi'' = -sign(k phi + phi') + delta, delta = 0, 0.2, 1.1"),
    Example("second-order", SecondOrderParams, run_second_order,
            "y'' + a(t) y'^2 cos 3y = u, 1 <= a <= 2: sliding controller, portrait, trajectory"),
    Example("gain-bound", GainBoundParams, run_gain_bound,
            "k >= (H/h_min)(eta + F + H|u^|) along the underwater trajectory vs k = 15"),
    Example("underwater", UnderwaterParams, run_underwater,
            "underwater vehicle tracking sin t: switching, chattering, boundary layer Phi=0.05"),
    Example("two-link", TwoLinkParams, run_two_link,
            "robust inverse dynamics (s = q~' + Lambda q~, rho s/||s||) on a two-link arm"),
    Example("kr6", KR6Params, run_kr6,
            "the same robust inverse dynamics on the KR6 R900 model (6 joints, wrong inertias, "
            "payload and friction unknown, disturbance)"),
)}


def run_example(name: str, overrides: dict[str, str] | None = None) -> LectureResult:
    """Run the example ``name`` with its default parameters updated by ``overrides``.

    Parameters
    ----------
    name : str
        An ``EXAMPLES`` key: ``"rotation"``, ``"second-order"``, ``"gain-bound"``,
        ``"underwater"``, ``"two-link"`` or ``"kr6"``.
    overrides : dict of str to str, optional
        ``{field: text}`` parsed as by ``smcvs lecture --set`` (numbers, tuples as
        comma-separated numbers), e.g. ``{"k": "20"}``; default none.

    Returns
    -------
    LectureResult
        What the example's runner returns.

    Raises
    ------
    ParameterError
        On an unknown example or a bad parameter.
    """
    v.choice("example", name, set(EXAMPLES))
    ex = EXAMPLES[name]
    return ex.run(ex.params.from_overrides(overrides))
