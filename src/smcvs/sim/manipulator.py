"""Manipulator plants of the lecture's robust inverse-dynamics examples.

:class:`ManipulatorPlant` is ``M(q) q'' + nle(q, q') + delta(t) = u`` as a right-hand side
``plant(x, t, u)`` for :func:`smcvs.sim.integrators.simulate_controller` (RK4, the two-link
arm); :func:`simulate_torque_plant` runs the same sampled controller on the rigid-body
:class:`~smcvs.sim.dynamic_plant.DynamicPlant` (semi-implicit, the six-joint KR6 R900), through
the same :class:`~smcvs.sim.integrators.SampledLoop`.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .integrators import SampledLoop, Simulation, time_grid

__all__ = ["ManipulatorPlant", "HeldTorquePlant", "simulate_torque_plant"]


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



class HeldTorquePlant:
    """A :class:`~smcvs.sim.dynamic_plant.DynamicPlant` as the plant of a
    :class:`~smcvs.sim.integrators.SampledLoop`: state ``[q, q']``, the torque ``u`` and the
    disturbance ``delta(t)`` sampled at each grid time and held over the period.

    Parameters
    ----------
    plant : DynamicPlant
        The rigid-body plant; its period is the sampling period.
    disturbance : callable
        ``delta(t)`` returning the n disturbance torques (N m), on the left-hand side as in
        the lecture (the plant is driven by ``u - delta``).
    """

    def __init__(self, plant, disturbance: Callable):
        self.plant, self.disturbance = plant, disturbance

    def state(self) -> np.ndarray:
        """``[q, q']`` of the plant (a new array)."""
        return np.concatenate([self.plant.q, self.plant.qd])

    def advance(self, u, t0: float, t1: float) -> None:
        """Hold ``u - delta(t0)`` over the plant's period.

        Parameters
        ----------
        u : ndarray, shape (n,)
            The joint torques (N m).
        t0, t1 : float
            Start and end of the period (s); ``t1`` is the plant's (its ``dt``).

        Raises
        ------
        SimulationError
            If the state becomes non-finite.
        """
        self.plant.step(u - self.disturbance(t0))


def simulate_torque_plant(dyn, control: Callable, q0, tf: float, dt: float,
                          disturbance: Callable) -> Simulation:
    """Like :func:`~smcvs.sim.integrators.simulate_controller`, on a
    :class:`~smcvs.sim.dynamic_plant.DynamicPlant` (semi-implicit, 10 sub-steps a period).

    Parameters
    ----------
    dyn : RobotDynamics
        The true arm.
    control : callable
        ``control(x, t)`` returning the joint torques for ``x = [q, q']``.
    q0 : array_like, shape (n,)
        Initial joint positions (rad), at rest.
    tf, dt : float
        Duration and sampling period (s), as :func:`~smcvs.sim.integrators.time_grid`.
    disturbance : callable
        ``delta(t)``, n torques (N m) on the left-hand side of the dynamics.

    Returns
    -------
    Simulation
        ``(x, u, t)`` with ``x`` of shape (1, N + 1, 2 n) and ``u`` (1, N + 1, n).

    Raises
    ------
    SimulationError
        If the torque or the state becomes non-finite.
    """
    from .dynamic_plant import DynamicPlant
    t = time_grid(tf, dt)
    plant = DynamicPlant(dyn, q0, dt=float(t[1] - t[0]), substeps=10)
    return SampledLoop(HeldTorquePlant(plant, disturbance), control, t).run()
