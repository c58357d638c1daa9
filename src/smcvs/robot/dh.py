"""Serial chains with standard Denavit-Hartenberg parameters.

``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` with ``theta_i = q_i + offset_i`` and
``0M_n = base @ A_1 ... A_n @ tool``. Method names follow the Robotics Toolbox for Python
(``fkine``, ``jacob0``, ``jacobe``), which users know.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._validate import as_transform, as_vector
from ..errors import ParameterError
from ..spatial import cross, skew

__all__ = ["DHRobot"]


@dataclass(frozen=True)
class DHRobot:
    """An n-joint revolute serial chain with standard DH parameters (immutable model).

    Parameters
    ----------
    d, a, alpha, offset : array_like, shape (n,)
        DH link parameters (m, m, rad) and joint offsets (rad): ``theta = q + offset``.
    base, tool : ndarray, shape (4, 4)
        ``F_M_0`` (world to DH frame 0) and ``n_M_tool``.
    qlim : ndarray, shape (2, n), optional
        Lower and upper joint limits (rad) in the convention of ``q``.
    qd_max : ndarray, shape (n,), optional
        Maximum joint speeds (rad/s).
    name : str
        Human-readable name of the chain (default ``"robot"``), copied into the Pinocchio model
        by :func:`smcvs.robot.dynamics.build_pinocchio_model`.
    """

    d: np.ndarray
    a: np.ndarray
    alpha: np.ndarray
    offset: np.ndarray
    base: np.ndarray = field(default_factory=lambda: np.eye(4))
    tool: np.ndarray = field(default_factory=lambda: np.eye(4))
    qlim: np.ndarray | None = None
    qd_max: np.ndarray | None = None
    name: str = "robot"

    def __post_init__(self):
        n = len(np.atleast_1d(self.d))
        for key in ("d", "a", "alpha", "offset"):
            object.__setattr__(self, key, as_vector(key, getattr(self, key), n))
        object.__setattr__(self, "base", as_transform("base", self.base))
        object.__setattr__(self, "tool", as_transform("tool", self.tool))
        if self.qlim is not None:
            qlim = np.asarray(self.qlim, dtype=float)
            if qlim.shape != (2, n) or np.any(qlim[0] >= qlim[1]):
                raise ParameterError("qlim", self.qlim, f"must be (2, {n}) with lower < upper")
            object.__setattr__(self, "qlim", qlim)
        if self.qd_max is not None:
            object.__setattr__(self, "qd_max", as_vector("qd_max", self.qd_max, n))

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.d.shape[0]

    def with_lengths(self, d=None, a=None) -> "DHRobot":
        """A copy with other link lengths (used to model DH errors, eq. 63).

        Parameters
        ----------
        d : array_like, shape (n,), optional
            New DH offsets ``d_i`` (m); the current ones when omitted.
        a : array_like, shape (n,), optional
            New DH lengths ``a_i`` (m); the current ones when omitted.

        Returns
        -------
        DHRobot
            The same chain (angles, offsets, base, tool, limits, name) with these lengths.
        """
        return DHRobot(self.d if d is None else d, self.a if a is None else a, self.alpha,
                       self.offset, self.base, self.tool, self.qlim, self.qd_max, self.name)

    def _q(self, q) -> np.ndarray:
        return as_vector("q", q, self.n)

    def link_transform(self, i: int, qi: float) -> np.ndarray:
        """``A_i`` of link ``i`` (0-based) at joint value ``qi``.

        Parameters
        ----------
        i : int
            Link index, 0-based (``i = 0`` is the paper's joint 1 / KUKA's A1).
        qi : float
            Joint angle (rad) in the convention of ``q``; ``theta_i = qi + offset[i]``.

        Returns
        -------
        ndarray, shape (4, 4)
            ``Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``, DH frame ``i+1`` in DH frame ``i``.
        """
        th = qi + self.offset[i]
        ct, st = math.cos(th), math.sin(th)
        ca, sa = math.cos(self.alpha[i]), math.sin(self.alpha[i])
        return np.array([[ct, -st * ca, st * sa, self.a[i] * ct],
                         [st, ct * ca, -ct * sa, self.a[i] * st],
                         [0.0, sa, ca, self.d[i]],
                         [0.0, 0.0, 0.0, 1.0]])

    def fkine_all(self, q) -> np.ndarray:
        """Frames ``F_M_i`` for i = 0..n (shape (n+1, 4, 4)); the last one excludes the tool.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).

        Returns
        -------
        ndarray, shape (n+1, 4, 4)
            ``F_M_0 = base``, then ``F_M_i = base A_1 ... A_i``.
        """
        q = self._q(q)
        T = np.empty((self.n + 1, 4, 4))
        T[0] = self.base
        for i in range(self.n):
            T[i + 1] = T[i] @ self.link_transform(i, q[i])
        return T

    def fkine(self, q) -> np.ndarray:
        """Pose of the tool frame in the world frame, ``F_M_E`` (4x4).

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).

        Returns
        -------
        ndarray, shape (4, 4)
            ``base A_1(q_1) ... A_n(q_n) tool``.
        """
        return self.fkine_all(q)[-1] @ self.tool

    def jacob0(self, q) -> np.ndarray:
        """Geometric Jacobian (6xn) of the tool frame in the world frame, rows ``[v; w]``.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).

        Returns
        -------
        ndarray, shape (6, n)
            ``[v; w] = J0 @ qd`` with ``v`` the velocity of the tool-frame origin and ``w``
            the angular velocity, both in the world frame F.
        """
        return self._jacob0(self.fkine_all(q))

    def _jacob0(self, T) -> np.ndarray:
        p_e = (T[-1] @ self.tool)[:3, 3]
        J = np.empty((6, self.n))
        for i in range(self.n):
            z = T[i][:3, 2]
            J[:3, i] = cross(z, p_e - T[i][:3, 3])
            J[3:, i] = z
        return J

    def jacobe(self, q) -> np.ndarray:
        """Geometric Jacobian (6xn) expressed in the tool frame, ``eJe``.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).

        Returns
        -------
        ndarray, shape (6, n)
            :meth:`jacob0` with both row blocks rotated into the tool frame by ``R^T``
            (``R`` the rotation of ``F_M_E``); the ``eJe`` of ``J_s = L_s cVe eJe``.
        """
        T = self.fkine_all(q)
        R = (T[-1] @ self.tool)[:3, :3]
        J0 = self._jacob0(T)
        return np.vstack((R.T @ J0[:3], R.T @ J0[3:]))

    def jacob0_dot(self, q, qd) -> np.ndarray:
        """Time derivative of :meth:`jacob0` along the joint velocity ``qd`` (6xn).

        Column i of ``J0`` is ``[z_i x (p_e - p_i); z_i]``; with ``w_i`` the angular velocity
        of frame i and ``v_i`` the velocity of its origin, ``dz_i = w_i x z_i`` and
        ``d(p_e - p_i) = v_e - v_i``.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).
        qd : array_like, shape (n,)
            Joint velocities (rad/s) along which the derivative is taken.

        Returns
        -------
        ndarray, shape (6, n)
            ``dJ0/dt``, so that ``J0 qdd + dJ0/dt qd`` is ``[a; alpha]``, the acceleration of
            the tool-frame origin and the angular acceleration, in the world frame F.
        """
        q, qd = self._q(q), as_vector("qd", qd, self.n)
        T = self.fkine_all(q)
        p = [Ti[:3, 3] for Ti in T]
        z = [Ti[:3, 2] for Ti in T]
        p_e = (T[-1] @ self.tool)[:3, 3]
        w = [np.zeros(3)]
        v = [np.zeros(3)]
        for i in range(self.n):  # frame i+1 moves with joints 1..i+1
            w.append(w[i] + z[i] * qd[i])
            v.append(v[i] + cross(w[i + 1], p[i + 1] - p[i]))
        v_e = v[-1] + cross(w[-1], p_e - p[-1])
        Jd = np.empty((6, self.n))
        for i in range(self.n):
            dz = cross(w[i], z[i])
            Jd[:3, i] = cross(dz, p_e - p[i]) + cross(z[i], v_e - v[i])
            Jd[3:, i] = dz
        return Jd

    def jacobe_dot(self, q, qd) -> np.ndarray:
        """Time derivative of :meth:`jacobe` along ``qd``: ``d(R^T J0)/dt = R^T (dJ0 - [w]x J0)``.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).
        qd : array_like, shape (n,)
            Joint velocities (rad/s) along which the derivative is taken.

        Returns
        -------
        ndarray, shape (6, n)
            ``d(eJe)/dt``, each row block computed as above with ``w = J0[3:] @ qd`` the tool's
            angular velocity in F.
        """
        q, qd = self._q(q), as_vector("qd", qd, self.n)
        R = self.fkine(q)[:3, :3]
        J0 = self.jacob0(q)
        W = skew(J0[3:] @ qd)
        Jd = self.jacob0_dot(q, qd)
        return np.vstack((R.T @ (Jd[:3] - W @ J0[:3]), R.T @ (Jd[3:] - W @ J0[3:])))

    def within_limits(self, q) -> bool:
        """True when ``q`` lies within ``qlim`` (always True without limits).

        Parameters
        ----------
        q : array_like, shape (n,) or (N, n)
            Joint angles (rad) in the convention of ``qlim``, or ``N`` such rows (a recorded
            run: every row is checked); the limits are inclusive.

        Returns
        -------
        bool
            Whether every joint (of every row) satisfies ``qlim[0] <= q <= qlim[1]``.
        """
        if self.qlim is None:
            return True
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.qlim[0]) and np.all(q <= self.qlim[1]))

    def within_speed_limits(self, qd) -> bool:
        """True when ``|qd| <= qd_max`` (always True without speed limits).

        Parameters
        ----------
        qd : array_like, shape (n,) or (N, n)
            Joint velocities (rad/s), or ``N`` such rows (every row is checked).

        Returns
        -------
        bool
            Whether every joint (of every row) satisfies ``|qd_i| <= qd_max_i``.
        """
        if self.qd_max is None:
            return True
        return bool(np.all(np.abs(np.asarray(qd, dtype=float)) <= self.qd_max))
