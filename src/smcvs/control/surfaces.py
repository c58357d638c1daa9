"""Sliding surfaces built by higher-order invariance (Secs. 3.2, 4.2-4.4).

Starting from the tracking constraint ``phi_v = e`` (eq. 23), each application of
``phi <- phi + K phi'`` raises the order of the discontinuous action by one:

* ``phi_v = e``                                  -> joint velocities (eqs. 27-28)
* ``phi_a = e + Ka e'``                          -> joint accelerations (eq. 29)
* ``phi_j = e + Kj1 e' + Kj2 e''``               -> joint jerks (eq. 35),
  with ``Kj1 = Ka + Kj`` and ``Kj2 = Ka Kj`` from the two time constants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import as_vector, choice, positive
from ..errors import ParameterError

__all__ = ["SlidingSurface", "ORDERS"]

#: Order of the discontinuous action: number of derivatives of e in the surface.
ORDERS = {"vel": 0, "acc": 1, "jerk": 2}


@dataclass(frozen=True)
class SlidingSurface:
    """The constraint vector ``phi`` of one control order.

    Parameters
    ----------
    order : {'vel', 'acc', 'jerk'}
        Order of the discontinuous action: ``phi_v = e`` (eq. 23, joint velocities),
        ``phi_a`` (eq. 29, accelerations) or ``phi_j`` (eq. 35, jerks).
    K1 : float
        ``Ka`` (acc, s) or ``Kj1`` (jerk, s), > 0 for those orders; unused for 'vel'.
        Default 0.
    K2 : float
        ``Kj2`` (jerk only, s^2), > 0 for that order. Default 0.
    """

    order: str
    K1: float = 0.0
    K2: float = 0.0

    def __post_init__(self):
        choice("order", self.order, ORDERS)
        if self.order == "acc":
            object.__setattr__(self, "K1", positive("Ka", self.K1))
        if self.order == "jerk":
            object.__setattr__(self, "K1", positive("Kj1", self.K1))
            object.__setattr__(self, "K2", positive("Kj2", self.K2))

    @classmethod
    def velocity(cls) -> "SlidingSurface":
        """``phi_v = e`` (eq. 23)."""
        return cls("vel")

    @classmethod
    def acceleration(cls, Ka: float) -> "SlidingSurface":
        """``phi_a = e + Ka e'`` (eq. 29).

        Parameters
        ----------
        Ka : float
            Time constant (s, > 0) of the first-order error equation ``e + Ka e' = 0``.

        Returns
        -------
        SlidingSurface
            The 'acc' surface.
        """
        return cls("acc", Ka)

    @classmethod
    def jerk(cls, Kj1: float, Kj2: float) -> "SlidingSurface":
        """``phi_j = e + Kj1 e' + Kj2 e''`` from the coefficients directly (Sec. 9.1 ii).

        Parameters
        ----------
        Kj1 : float
            Coefficient of ``e'`` (s, > 0); ``Ka + Kj`` from the time constants (eq. 35).
        Kj2 : float
            Coefficient of ``e''`` (s^2, > 0); ``Ka Kj`` from the time constants (eq. 35).

        Returns
        -------
        SlidingSurface
            The 'jerk' surface.
        """
        return cls("jerk", Kj1, Kj2)

    @classmethod
    def from_time_constants(cls, Ka: float, Kj: float | None = None) -> "SlidingSurface":
        """Surface from the time constants: ``phi_a`` from ``Ka``; with ``Kj`` also,
        ``phi_j = phi_a + Kj phi_a'`` with ``Kj1 = Ka + Kj``, ``Kj2 = Ka Kj`` (eq. 35).

        Parameters
        ----------
        Ka : float
            Time constant (s, > 0) of ``phi_a = e + Ka e'`` (eq. 29).
        Kj : float, optional
            Second time constant (s, > 0) of ``phi_j = phi_a + Kj phi_a'`` (eq. 35); ``None``
            (default) gives the acceleration surface.

        Returns
        -------
        SlidingSurface
            The 'acc' surface without ``Kj``, the 'jerk' surface with it.

        Raises
        ------
        smcvs.errors.ParameterError
            When ``Ka`` or ``Kj`` is not a finite number > 0.
        """
        Ka = positive("Ka", Ka)
        if Kj is None:
            return cls.acceleration(Ka)
        Kj = positive("Kj", Kj)
        return cls.jerk(Ka + Kj, Ka * Kj)

    @property
    def lg_scale(self) -> float:
        """Scalar ``c`` with ``L_g phi = c J_s``: 1, ``Ka`` or ``Kj2`` (eqs. 25, 31, 37)."""
        return {"vel": 1.0, "acc": self.K1, "jerk": self.K2}[self.order]

    def time_constants(self) -> tuple[float, ...]:
        """Time constants of the error dynamics ``phi = 0`` (the roots' inverses), in s."""
        if self.order == "vel":
            return ()
        if self.order == "acc":
            return (self.K1,)
        disc = self.K1 ** 2 - 4.0 * self.K2
        if disc < 0:
            return (2.0 * self.K2 / self.K1,) * 2  # underdamped: envelope time constant
        r = np.sort([(-self.K1 + s * math.sqrt(disc)) / (2 * self.K2) for s in (1, -1)])
        return tuple(float(-1.0 / x) for x in r)

    def phi(self, e, e_dot=None, e_ddot=None) -> np.ndarray:
        """Evaluate ``phi`` (eqs. 23, 29, 35).

        Parameters
        ----------
        e : array_like, shape (m,)
            Task error ``s - s_ref`` (eq. 23).
        e_dot : array_like, shape (m,), optional
            First time derivative of ``e``; required by the 'acc' and 'jerk' surfaces.
        e_ddot : array_like, shape (m,), optional
            Second time derivative of ``e``; required by the 'jerk' surface.

        Returns
        -------
        ndarray, shape (m,)
            The constraint vector ``phi_v``, ``phi_a`` or ``phi_j`` (a new array).

        Raises
        ------
        smcvs.errors.ParameterError
            When a derivative the order needs is missing, or a length or value is invalid.
        """
        e = as_vector("e", e)
        if self.order == "vel":
            return e.copy()
        if e_dot is None:
            raise ParameterError("e_dot", None, f"is required by the '{self.order}' surface")
        e_dot = as_vector("e_dot", e_dot, e.shape[0])
        if self.order == "acc":
            return e + self.K1 * e_dot
        if e_ddot is None:
            raise ParameterError("e_ddot", None, "is required by the 'jerk' surface")
        e_ddot = as_vector("e_ddot", e_ddot, e.shape[0])
        return e + self.K1 * e_dot + self.K2 * e_ddot
