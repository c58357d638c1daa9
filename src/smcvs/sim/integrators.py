"""Fixed-step integration of the lecture's examples: RK4 (or Euler) and a sampled controller.

:func:`simulate_controller` samples the controller once per step and holds it over the step
(zero-order hold, as a digital controller does), so the plant's right-hand side is smooth inside
each step and RK4 keeps its order; the discontinuity of ``sign(s)`` only acts at the sample
instants, and the chattering seen is the sampled-data chattering of period ``dt``. It is a
:class:`~smcvs.sim.closed_loop.ClosedLoop` (:class:`SampledLoop`), with its plant an ODE
integrated over each step; :func:`smcvs.sim.manipulator.simulate_torque_plant` is the same loop
on a torque-driven rigid-body plant. :func:`integrate` integrates a closed-loop field
``f(x, t)`` directly (continuous-time feedback, as :func:`smcvs.sim.phase_portrait.phase_portrait`
needs).
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from .. import _validate as v
from ..errors import ParameterError, SimulationError
from .closed_loop import ClosedLoop, Recorder, Stop

__all__ = ["time_grid", "fixed_step", "integrate", "Simulation", "SampledLoop", "OdePlant",
           "simulate_controller", "closed_loop", "METHODS", "INTEGRATOR_NOTE"]

#: The fixed-step methods: classical Runge-Kutta 4 and forward Euler.
METHODS = ("rk4", "euler")
#: How the lecture's examples are integrated, for the record of a result.
INTEGRATOR_NOTE = ("fixed-step classical RK4; controller sampled once per step and held "
                   "(zero-order hold); phase portraits integrate the closed-loop field directly")


def time_grid(tf: float, dt: float, t0: float = 0.0) -> np.ndarray:
    """Uniform grid from ``t0`` to ``t0 + tf`` with a step as close to ``dt`` as divides ``tf``.

    Parameters
    ----------
    tf : float
        Duration (s), > 0.
    dt : float
        Wanted step (s), > 0 and <= ``tf``.
    t0 : float, optional
        Initial time (s).

    Returns
    -------
    ndarray, shape (N + 1,)
        ``t0 + linspace(0, tf, N + 1)`` with ``N = max(1, round(tf / dt))``.

    Raises
    ------
    ParameterError
        If ``tf`` or ``dt`` is not > 0, or ``dt > tf``.
    """
    tf = v.positive("tf", tf)
    dt = v.positive("dt", dt)
    if dt > tf:
        raise ParameterError("dt", dt, f"must be <= tf={tf}")
    n = max(1, int(round(tf / dt)))
    return t0 + np.linspace(0.0, tf, n + 1)


def fixed_step(f, x, t, h, method: str = "rk4"):
    """One step of length ``h`` of ``x' = f(x, t)`` from ``(x, t)``.

    Parameters
    ----------
    f : callable
        ``f(x, t)`` returning ``dx/dt`` (any sequence shaped like ``x``).
    x : ndarray
        State at ``t``.
    t, h : float
        Time and step (s).
    method : {"rk4", "euler"}
        Classical Runge-Kutta 4 or forward Euler (not validated here).

    Returns
    -------
    ndarray
        The state at ``t + h``.
    """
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
    v.choice("method", method, set(METHODS))
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise ParameterError("t", t, "must be an increasing 1-D grid of at least two times")
    x = np.array(x0, dtype=float)
    out = np.empty((t.size,) + x.shape)
    out[0] = x
    for j in range(t.size - 1):
        x = fixed_step(f, x, t[j], t[j + 1] - t[j], method)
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


class OdePlant:
    """The plant ``x' = plant(x, t, u)`` of a :class:`SampledLoop`, integrated over each step
    with the control held.

    Parameters
    ----------
    plant : callable
        ``plant(x, t, u)`` returning ``dx/dt``.
    x0 : ndarray, shape (n_x,)
        Initial state (copied).
    method : {"rk4", "euler"}
        Integration method inside a step.
    """

    def __init__(self, plant: Callable, x0, method: str = "rk4"):
        self.plant, self.method = plant, method
        self.x = np.array(x0, dtype=float)

    def state(self) -> np.ndarray:
        """The current state ``x``."""
        return self.x

    def advance(self, u, t0: float, t1: float) -> None:
        """Integrate from ``t0`` to ``t1`` with ``u`` held (one step of ``method``).

        Parameters
        ----------
        u : float or ndarray
            The control, held over the step.
        t0, t1 : float
            Start and end of the step (s).
        """
        plant = self.plant
        self.x = fixed_step(lambda xx, tt: plant(xx, tt, u), self.x, t0, t1 - t0, self.method)


class SampledLoop(ClosedLoop):
    """A controller sampled on a time grid and held over each step (zero-order hold).

    At each grid time ``t_j`` the plant's state ``x_j`` is recorded, ``u_j = control(x_j, t_j)``
    is computed and recorded, and the plant advances to ``t_{j+1}`` with ``u_j`` held (not after
    the last sample). A non-finite state or control stops the run (status ``'non-finite'``).

    Parameters
    ----------
    plant : object
        ``state() -> x`` and ``advance(u, t0, t1)`` (:class:`OdePlant`, or
        :class:`smcvs.sim.manipulator.HeldTorquePlant`); ``advance`` may raise
        :class:`~smcvs.errors.SimulationError`.
    control : callable
        ``control(x, t)`` returning a scalar or a vector ``u``.
    t : ndarray, shape (N + 1,)
        The sampling grid.
    """

    def __init__(self, plant, control: Callable, t):
        self.plant, self.control, self.t_grid = plant, control, t
        super().__init__(t.size)
        self.rec = Recorder(t.size, {"x": np.shape(plant.state()), "u": None})

    def _step(self, j: int) -> Stop | None:
        t = self.t_grid
        x = self.plant.state()
        self.rec.write(j, x=x)
        u = np.asarray(self.control(x, t[j]), dtype=float)
        if not np.all(np.isfinite(u)) or not np.all(np.isfinite(x)):
            reason = "non-finite-command" if np.all(np.isfinite(x)) else "non-finite-state"
            return Stop(reason, f"non-finite state or control at t={t[j]:.6g}: x={x}, u={u}")
        self.rec.write(j, u=u)
        if j + 1 < t.size:
            try:
                self.plant.advance(u, t[j], t[j + 1])
            except SimulationError as exc:
                return Stop("non-finite-plant", str(exc), recorded=True)
        return None

    def result(self) -> "Simulation":
        """``(x, u, t)`` of the run (one initial condition).

        Returns
        -------
        Simulation
            ``x`` of shape (1, N + 1, n_x), ``u`` of shape (1, N + 1) or (1, N + 1, n_u).

        Raises
        ------
        SimulationError
            If the run stopped (a non-finite state or control).
        """
        if self.status != "ok":
            raise SimulationError(self.message)
        arrays = self.rec.truncated()
        return Simulation(arrays["x"][None], arrays["u"][None], self.t_grid)


def simulate_controller(plant: Callable, control: Callable, x0, tf: float, dt: float = 1e-3,
                        t0: float = 0.0, method: str = "rk4") -> Simulation:
    """Simulate ``x' = plant(x, t, u)`` under a sampled controller ``u = control(x, t)``.

    The lecture's ``simulate_controller(f, control, [[y0, dy0]], tf=...)`` helper (sections
    "Robust Control via Sliding Mode" and "Bounds on Sliding Gain"), without drawing. The
    controller is evaluated at the start of every step and held over the step (zero-order hold);
    the plant is integrated over the step with ``method`` (see the module notes): a
    :class:`SampledLoop` per initial state.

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
    v.choice("method", method, set(METHODS))
    t = time_grid(tf, dt, v.finite("t0", t0))
    x0 = np.asarray(x0, dtype=float)
    if x0.ndim == 1:
        x0 = x0[None, :]
    if x0.ndim != 2 or x0.shape[1] == 0 or not np.all(np.isfinite(x0)):
        raise ParameterError("x0", x0, "must be a finite state or a list of finite states")
    runs = [SampledLoop(OdePlant(plant, x, method), control, t).run() for x in x0]
    return Simulation(np.array([r.x[0] for r in runs]), np.array([r.u[0] for r in runs]), t)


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

