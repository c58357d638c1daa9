"""A planar two-link arm with analytic dynamics (the lecture's robust inverse-dynamics example).

Any object with ``M(q)`` and ``nle(q, qd)`` can stand in for it in
:class:`smcvs.sim.manipulator.ManipulatorPlant` and
:class:`smcvs.control.inverse_dynamics.RobustInverseDynamics`, e.g. the KR6 R900 model of
:mod:`smcvs.robot.dynamics`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _validate as v

__all__ = ["TwoLinkArm"]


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
    :class:`~smcvs.sim.manipulator.ManipulatorPlant` and
    :class:`~smcvs.control.inverse_dynamics.RobustInverseDynamics`.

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

