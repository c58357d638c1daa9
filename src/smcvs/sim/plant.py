"""Kinematic plant: the low-level joint loop of eqs. 7-9, integrated by forward Euler.

The state is ``(q, q', q'')``. A command of order 'vel', 'acc' or 'jerk' is executed as
``q^(k) = u_c + d_c`` where the inaccuracy ``d_c`` comes from an optional hook
``lowlevel(u_c) -> u_applied`` (the modelling errors of eqs. 59-60 plug in here).
"""

from __future__ import annotations

import numpy as np

from .._validate import as_vector, choice, positive

__all__ = ["KinematicPlant"]


class KinematicPlant:
    """Joint-space integrator chain with forward Euler at a fixed step.

    Parameters
    ----------
    order : {'vel', 'acc', 'jerk'}
        Order of the executed command: joint velocities (eq. 7), accelerations (eq. 8) or
        jerks (eq. 9).
    q, qd, qdd : array_like, shape (n,)
        Initial joint positions (rad), velocities (rad/s) and accelerations (rad/s^2);
        ``qd`` and ``qdd`` default to zero.
    lowlevel : callable, optional
        ``u_c -> u_applied``; identity when omitted (ideal low-level loop).
    """

    def __init__(self, order: str, q, qd=None, qdd=None, lowlevel=None):
        self.order = choice("order", order, ("vel", "acc", "jerk"))
        self.q = as_vector("q0", q).copy()
        n = self.q.shape[0]
        self.qd = np.zeros(n) if qd is None else as_vector("qd0", qd, n).copy()
        self.qdd = np.zeros(n) if qdd is None else as_vector("qdd0", qdd, n).copy()
        self.lowlevel = lowlevel

    def apply(self, u) -> np.ndarray:
        """The command as executed by the low-level loop (eqs. 7-9).

        Parameters
        ----------
        u : ndarray, shape (n,)
            Commanded ``u_c``: ``q'_c`` (rad/s), ``q''_c`` (rad/s^2) or ``q'''_c``
            (rad/s^3) for orders ``'vel'``, ``'acc'``, ``'jerk'``.

        Returns
        -------
        ndarray, shape (n,)
            ``u_applied = u_c + d_c``: ``u`` itself with an ideal loop, else ``lowlevel(u)``
            (e.g. the errors of eqs. 59-60).
        """
        return u if self.lowlevel is None else self.lowlevel(u)

    def hold(self, u_applied):
        """Make the executed command part of the state at the current sample: the joint velocity
        (order 'vel') or acceleration (order 'acc') held during the coming step.

        Parameters
        ----------
        u_applied : array_like, shape (n,)
            The executed command (from :meth:`apply`); copied into ``qd`` (order ``'vel'``) or
            ``qdd`` (order ``'acc'``), ignored for order ``'jerk'`` (the jerk is not a state).
        """
        if self.order == "vel":
            self.qd = np.array(u_applied, dtype=float)
        elif self.order == "acc":
            self.qdd = np.array(u_applied, dtype=float)

    def step(self, u_applied, ts: float):
        """Advance one step of ``ts`` seconds with the executed command (forward Euler).

        ``'vel'``: ``q += ts q'`` with ``q' = u``; ``'acc'``: ``q += ts q'``, ``q' += ts q''``
        with ``q'' = u``; ``'jerk'``: ``q += ts q'``, ``q' += ts q''``, ``q'' += ts u``. Each
        update uses the values before the step.

        Parameters
        ----------
        u_applied : array_like, shape (n,)
            The executed command (from :meth:`apply`), held over the step.
        ts : float
            Step length (s), the sampling time ``Ts``.
        """
        if self.order == "vel":
            self.qd = np.array(u_applied, dtype=float)
            self.q = self.q + ts * self.qd
        elif self.order == "acc":
            self.qdd = np.array(u_applied, dtype=float)
            self.q = self.q + ts * self.qd
            self.qd = self.qd + ts * self.qdd
        else:
            self.q = self.q + ts * self.qd
            self.qd = self.qd + ts * self.qdd
            self.qdd = self.qdd + ts * u_applied
