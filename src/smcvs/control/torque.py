"""Torque-level sliding-mode laws for robots driven by joint torques (Sec. 7.4).

With the dynamics of eq. 50 substituted into the acceleration surface (eq. 29) and the jerk
surface (eq. 35), the control input becomes the torque (resp. its rate) and the input matrix
is ``L_g phi M^-1`` (eqs. 51, 55). The laws need only the inertia matrix (or an estimate
``M_hat``); Coriolis, friction, gravity and external forces are disturbances in ``L_f phi``
that the switching gain ``u+`` must dominate (eqs. 52, 56):

    tau     = -Ka^-1  M J_s^+ sign(e + Ka e')                u+          (eq. 53)
    tau'    = -Kj2^-1 M J_s^+ sign(e + Kj1 e' + Kj2 e'')     u+          (eq. 57)

``M J_s^+`` is a right inverse of ``J_s M^-1`` when ``J_s`` has full row rank (it is the
inverse when ``J_s`` is square), so ``L_g phi u = -sign(phi) u+`` exactly as with eq. 21 and the
gain condition is eq. 22, ``u+ > ||L_f phi||_1``, with ``L_f phi`` of eq. 52 / 56. With another
inverse ``J_s^#`` of :mod:`smcvs.control.inverses` (``inverse='transpose'``, ``'dls'``, ...) the
product becomes ``L_g phi u = -J_s J_s^# sign(phi) u+``, the same as the kinematic law with that
inverse (eqs. 33, 39), since ``M`` cancels ``M^-1``.

With an estimate ``M_hat`` the input matrix is ``J_s M^-1 M_hat J_s^+``: ``M_hat = (1 + m) M``
scales the effective gain by ``1 + m``; any other error couples the constraints.

A third way to drive a torque-controlled arm with the paper's laws is a computed-torque inner
loop (:class:`ComputedTorqueVS`): the acceleration law (eq. 34) gives ``q''_c`` and
``tau = M_hat q''_c + n_hat(q, q')``. With ``n_hat = 0`` this *is* eq. 53
(``M_hat q''_c = -Ka^-1 M_hat J_s^+ sign(phi_a) u+``); with ``n_hat`` the plant's non-linear
effects the arm behaves as the kinematic plant of eq. 8 with ``d_ca`` the model error.

The functions take arrays (``e``, ``e'``, ``e''`` of length m, ``J_s`` m x n, ``M`` n x n) and
return torques; nothing here depends on a simulator. The sliding surfaces are those of
:class:`smcvs.control.surfaces.SlidingSurface`, the inverses those of
:func:`smcvs.control.inverses.make_inverse` (one implementation of each formula).
"""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix, as_vector, positive
from ..errors import ParameterError
from .inverses import make_inverse
from .laws import Measurement
from .surfaces import SlidingSurface

__all__ = ["smc_torque", "smc_torque_rate", "computed_torque", "SmcTorque", "SmcTorqueRate",
           "ComputedTorqueVS"]


def _check(e, J_s, M):
    e = as_vector("e", e)
    J_s = as_matrix("J_s", J_s, (e.shape[0], None))
    M = as_matrix("M", M, (J_s.shape[1], J_s.shape[1]))
    return e, J_s, M


def _direction(phi, J_s, M, u_plus, inverse):
    """``M J_s^# sign(phi) u+`` (the common core of eqs. 53 and 57)."""
    inv = inverse if callable(inverse) else make_inverse(inverse)
    return M @ (inv(J_s) @ (np.sign(phi) * u_plus))


def smc_torque(e, e_dot, J_s, M, Ka: float, u_plus: float, inverse="pinv") -> np.ndarray:
    """Sliding-mode joint torque, eq. 53: ``tau = -Ka^-1 M J_s^+ sign(e + Ka e') u+``.

    Parameters
    ----------
    e, e_dot : array_like, shape (m,)
        Task error and its time derivative.
    J_s : array_like, shape (m, n)
        Task Jacobian (eq. 3), full row rank.
    M : array_like, shape (n, n)
        Inertia matrix, or the controller's estimate of it.
    Ka : float
        Time constant of the surface ``e + Ka e' = 0`` (s), > 0.
    u_plus : float
        Switching gain (> 0), larger than ``||L_f phi_a||_1`` of eq. 52.
    inverse : str or callable
        ``J_s^+`` by default (``'pinv'``); any option of
        :func:`~smcvs.control.inverses.make_inverse`, or ``J -> J^#``.

    Returns
    -------
    tau : ndarray, shape (n,)
        Joint torques (N m).

    Examples
    --------
    >>> import numpy as np
    >>> smc_torque([0.1], [0.0], np.eye(1), 2 * np.eye(1), Ka=0.5, u_plus=3.0)
    array([-12.])
    """
    e, J_s, M = _check(e, J_s, M)
    Ka, u_plus = positive("Ka", Ka), positive("u_plus", u_plus)
    phi = SlidingSurface.acceleration(Ka).phi(e, e_dot)
    return -_direction(phi, J_s, M, u_plus, inverse) / Ka


def smc_torque_rate(e, e_dot, e_ddot, J_s, M, Kj1: float, Kj2: float,
                    u_plus: float, inverse="pinv") -> np.ndarray:
    """Sliding-mode torque rate, eq. 57: ``tau' = -Kj2^-1 M J_s^+ sign(e + Kj1 e' + Kj2 e'') u+``.

    Parameters
    ----------
    e, e_dot, e_ddot : array_like, shape (m,)
        Task error and its first two time derivatives.
    J_s : array_like, shape (m, n)
        Task Jacobian (eq. 3), full row rank.
    M : array_like, shape (n, n)
        Inertia matrix or its estimate.
    Kj1, Kj2 : float
        Coefficients of ``e + Kj1 e' + Kj2 e'' = 0`` (``Kj1 = Ka + Kj``, ``Kj2 = Ka Kj``,
        eq. 35), > 0.
    u_plus : float
        Switching gain (> 0), larger than ``||L_f phi_j||_1`` of eq. 56.
    inverse : str or callable
        As in :func:`smc_torque`.

    Returns
    -------
    tau_dot : ndarray, shape (n,)
        Joint torque rate (N m / s); integrate it to obtain the torque (Sec. 3.3).
    """
    e, J_s, M = _check(e, J_s, M)
    Kj1, Kj2 = positive("Kj1", Kj1), positive("Kj2", Kj2)
    u_plus = positive("u_plus", u_plus)
    phi = SlidingSurface.jerk(Kj1, Kj2).phi(e, e_dot, e_ddot)
    return -_direction(phi, J_s, M, u_plus, inverse) / Kj2


def computed_torque(qdd_c, M, n=None) -> np.ndarray:
    """Computed-torque inner loop ``tau = M q''_c + n`` (``n`` the estimated non-linear effects).

    Parameters
    ----------
    qdd_c : array_like, shape (n,)
        Commanded joint accelerations (e.g. eq. 34).
    M : array_like, shape (n, n)
        Inertia matrix or its estimate.
    n : array_like, shape (n,), optional
        Estimate of ``H q' + F_v q' + F_s + G`` (eq. 50), in N m; none (zero) by default.

    Returns
    -------
    tau : ndarray, shape (n,)
        Joint torques (N m).
    """
    qdd_c = as_vector("qdd_c", qdd_c)
    M = as_matrix("M", M, (qdd_c.shape[0], qdd_c.shape[0]))
    tau = M @ qdd_c
    return tau if n is None else tau + as_vector("n", n, qdd_c.shape[0])


class _TorqueLaw:
    """Shared parts of the torque-level SMCs: the surface, the inverse, the gain hook.

    ``u_plus_schedule`` is the same optional hook as in :class:`smcvs.control.laws.SlidingModeVS`:
    a callable ``phi -> u+`` evaluated once per :meth:`torque` call (adaptive gains,
    :mod:`smcvs.control.adaptive`).
    """

    surface: SlidingSurface

    def __init__(self, u_plus: float, inverse: str = "pinv", **inverse_options):
        self.u_plus = positive("u_plus", u_plus)
        self.inverse = inverse
        self._inv = make_inverse(inverse, **inverse_options)
        self.u_plus_schedule = None
        self.last_u_plus = self.u_plus
        self.last_command = None

    @property
    def needs_second_order(self) -> bool:
        return self.surface.order == "jerk"

    def phi(self, m: Measurement) -> np.ndarray:
        """The constraint vector at this measurement (eq. 29 or 35)."""
        return self.surface.phi(m.e, m.e_dot, m.e_ddot)

    def _gain(self, phi, u_plus):
        if u_plus is None:
            u_plus = self.u_plus if self.u_plus_schedule is None else self.u_plus_schedule(phi)
        self.last_u_plus = float(u_plus)
        return self.last_u_plus


class SmcTorque(_TorqueLaw):
    """Eq. 53 as a controller object (stateless; same ``step`` interface as :class:`SmcTorqueRate`).

    Parameters
    ----------
    Ka : float
        Time constant (s, > 0) of the surface ``phi_a = e + Ka e'`` (eq. 29).
    u_plus : float
        Switching gain ``u+`` (> 0), larger than ``||L_f phi_a||_1`` of eq. 52; replaced each
        step by ``u_plus_schedule(phi)`` when an adaptive gain is attached.
    inverse : str
        ``'pinv'`` (eq. 53 as printed) or another option of
        :func:`~smcvs.control.inverses.make_inverse`.
    **inverse_options
        Options of that inverse (``rcond``, ``damping``, ``eps``, ``tol``).
    """

    def __init__(self, Ka: float, u_plus: float, inverse: str = "pinv", **inverse_options):
        self.Ka = positive("Ka", Ka)
        self.surface = SlidingSurface.acceleration(self.Ka)
        super().__init__(u_plus, inverse, **inverse_options)

    def step(self, e, e_dot, e_ddot, J_s, M, u_plus: float | None = None) -> np.ndarray:
        """Torque for this sample (``e_ddot`` is ignored; accepted for a uniform interface).

        Parameters
        ----------
        e, e_dot : array_like, shape (m,)
            Task error and its time derivative.
        e_ddot : array_like, shape (m,) or None
            Ignored.
        J_s : array_like, shape (m, n)
            Task Jacobian (eq. 3) from the controller's model.
        M : array_like, shape (n, n)
            Inertia matrix or its estimate ``M_hat``.
        u_plus : float, optional
            Gain for this step only; default the fixed ``u_plus``, or the attached
            ``u_plus_schedule(phi)``.

        Returns
        -------
        ndarray, shape (n,)
            Joint torques (N m) of eq. 53; also stored in ``last_command``.
        """
        e = as_vector("e", e)
        gain = self._gain(self.surface.phi(e, e_dot), u_plus)
        tau = smc_torque(e, e_dot, J_s, M, self.Ka, gain, self._inv)
        self.last_command = tau
        return tau

    def torque(self, m: Measurement, M, n=None) -> np.ndarray:
        """Eq. 53 from a :class:`~smcvs.control.laws.Measurement` (``n`` is not used).

        Gravity, Coriolis and friction are disturbances the gain dominates, not compensated.

        Parameters
        ----------
        m : Measurement
            This step's measurement; ``e``, ``e_dot`` and ``J`` are used.
        M : array_like, shape (n, n)
            Inertia matrix or its estimate ``M_hat``.
        n : array_like, shape (n,), optional
            Non-linear effects estimate; ignored (accepted for the interface of
            :meth:`ComputedTorqueVS.torque`).

        Returns
        -------
        ndarray, shape (n,)
            Joint torques (N m).
        """
        return self.step(m.e, m.e_dot, None, m.J, M)


class SmcTorqueRate(_TorqueLaw):
    """Eq. 57 with its integrator: holds the torque as state, ``tau_k = tau_{k-1} + Ts tau'_k``.

    Parameters
    ----------
    Kj1, Kj2 : float
        Surface coefficients (s, s^2; > 0) of ``phi_j = e + Kj1 e' + Kj2 e''`` (eq. 35).
    u_plus : float
        Switching gain ``u+`` (> 0), larger than ``||L_f phi_j||_1`` of eq. 56; replaced each
        step by ``u_plus_schedule(phi)`` when an adaptive gain is attached.
    ts : float
        Control period (s); the rate of eq. 57 is held over it (Euler integration, the exact
        integral of a zero-order-held rate).
    tau0 : array_like, shape (n,), optional
        Initial torque (e.g. a gravity estimate, or 0). Default: zeros, sized on first step.
    inverse : str
        ``'pinv'`` (eq. 57 as printed) or another option of
        :func:`~smcvs.control.inverses.make_inverse`.
    **inverse_options
        Options of that inverse (``rcond``, ``damping``, ``eps``, ``tol``).

    Notes
    -----
    :meth:`step` returns the updated torque, to be applied during the coming period;
    ``last_command`` holds the rate ``tau'`` of that step.
    """

    def __init__(self, Kj1: float, Kj2: float, u_plus: float, ts: float, tau0=None,
                 inverse: str = "pinv", **inverse_options):
        self.Kj1 = positive("Kj1", Kj1)
        self.Kj2 = positive("Kj2", Kj2)
        self.surface = SlidingSurface.jerk(self.Kj1, self.Kj2)
        super().__init__(u_plus, inverse, **inverse_options)
        self.ts = positive("ts", ts)
        self._tau = None if tau0 is None else as_vector("tau0", tau0).copy()

    @classmethod
    def from_time_constants(cls, Ka: float, Kj: float, u_plus: float, ts: float,
                            tau0=None, inverse: str = "pinv") -> "SmcTorqueRate":
        """Build from the two time constants: ``Kj1 = Ka + Kj``, ``Kj2 = Ka Kj`` (eq. 35).

        Parameters
        ----------
        Ka, Kj : float
            Time constants (s, > 0) of ``phi_j = phi_a + Kj phi_a'`` with
            ``phi_a = e + Ka e'``.
        u_plus : float
            Switching gain ``u+`` (> 0).
        ts : float
            Control period (s, > 0).
        tau0 : array_like, shape (n,), optional
            Initial torque (N m); default zeros, sized on the first step.
        inverse : str
            Option of :func:`~smcvs.control.inverses.make_inverse` (default ``'pinv'``); its
            options cannot be passed here and take their defaults.

        Returns
        -------
        SmcTorqueRate
            The torque-rate law with those coefficients.
        """
        s = SlidingSurface.from_time_constants(Ka, Kj)
        return cls(s.K1, s.K2, u_plus, ts, tau0, inverse)

    @property
    def tau(self) -> np.ndarray | None:
        """The torque held as state (a copy), None before the first step without ``tau0``."""
        return None if self._tau is None else self._tau.copy()

    def reset(self, tau0=None) -> None:
        """Set the integrator state (None: zeros on the next step).

        Parameters
        ----------
        tau0 : array_like, shape (n,), optional
            New held torque (N m); ``None`` (default) to size it as zeros on the next step.
        """
        self._tau = None if tau0 is None else as_vector("tau0", tau0).copy()

    def step(self, e, e_dot, e_ddot, J_s, M, u_plus: float | None = None) -> np.ndarray:
        """Integrate eq. 57 over one period and return the torque to apply (shape (n,)).

        Parameters
        ----------
        e, e_dot, e_ddot : array_like, shape (m,)
            Task error and its first two time derivatives.
        J_s : array_like, shape (m, n)
            Task Jacobian (eq. 3) from the controller's model.
        M : array_like, shape (n, n)
            Inertia matrix or its estimate ``M_hat``.
        u_plus : float, optional
            Gain for this step only; default the fixed ``u_plus``, or the attached
            ``u_plus_schedule(phi)``.

        Returns
        -------
        ndarray, shape (n,)
            The held torque ``tau_k = tau_{k-1} + Ts tau'_k`` (N m), a copy; the rate
            ``tau'_k`` is stored in ``last_command``.

        Raises
        ------
        smcvs.errors.ParameterError
            When ``tau0`` does not have length n, or an input is invalid.
        """
        e = as_vector("e", e)
        gain = self._gain(self.surface.phi(e, e_dot, e_ddot), u_plus)
        rate = smc_torque_rate(e, e_dot, e_ddot, J_s, M, self.Kj1, self.Kj2, gain, self._inv)
        if self._tau is None:
            self._tau = np.zeros_like(rate)
        elif self._tau.shape != rate.shape:
            raise ParameterError("tau0", self._tau, f"must have length {rate.shape[0]}")
        self._tau += self.ts * rate
        self.last_command = rate
        return self._tau.copy()

    def torque(self, m: Measurement, M, n=None) -> np.ndarray:
        """Eq. 57 integrated, from a :class:`~smcvs.control.laws.Measurement` (``n`` unused).

        Parameters
        ----------
        m : Measurement
            This step's measurement; ``e``, ``e_dot``, ``e_ddot`` and ``J`` are used.
        M : array_like, shape (n, n)
            Inertia matrix or its estimate ``M_hat``.
        n : array_like, shape (n,), optional
            Non-linear effects estimate; ignored (accepted for the interface of
            :meth:`ComputedTorqueVS.torque`).

        Returns
        -------
        ndarray, shape (n,)
            The held torque after this step (N m), as :meth:`step`.
        """
        return self.step(m.e, m.e_dot, m.e_ddot, m.J, M)


class ComputedTorqueVS:
    """A kinematic visual-servoing law driven through a computed-torque inner loop.

    The law (e.g. the acceleration SMC of eq. 34, :class:`smcvs.control.laws.SlidingModeVS`)
    gives a joint acceleration; a jerk law's output is integrated to an acceleration
    (``q''_c,k = q''_c,k-1 + Ts q'''_c``, starting from ``qdd0``). The torque is
    ``tau = M_hat q''_c + n_hat`` (:func:`computed_torque`).

    Parameters
    ----------
    law : object
        ``command(Measurement) -> u`` and ``phi(Measurement)`` with ``order`` 'acc' or 'jerk'
        (the law's own ``u_plus_schedule`` hook still applies).
    ts : float, optional
        Control period (s), required for a jerk law.
    qdd0 : array_like, optional
        Initial commanded acceleration of a jerk law (default zeros).
    """

    def __init__(self, law, ts: float | None = None, qdd0=None):
        order = getattr(law, "order", None)
        if order not in ("acc", "jerk"):
            raise ParameterError("law", law, "must command joint accelerations or jerks "
                                 "(order 'acc' or 'jerk')")
        self.law = law
        self.order = order
        self.ts = None if ts is None else positive("ts", ts)
        if order == "jerk" and self.ts is None:
            raise ParameterError("ts", ts, "is required to integrate a jerk law")
        self._qdd = None if qdd0 is None else as_vector("qdd0", qdd0).copy()
        self.last_command = None

    @property
    def needs_second_order(self) -> bool:
        """True when the wrapped law uses ``e''`` (its own flag, else: it is a jerk law)."""
        return bool(getattr(self.law, "needs_second_order", self.order == "jerk"))

    @property
    def last_u_plus(self) -> float | None:
        """The wrapped law's last gain (``last_u_plus``, else its fixed ``u_plus``, else None)."""
        law = self.law
        return getattr(law, "last_u_plus", getattr(law, "u_plus", None))

    def phi(self, m: Measurement) -> np.ndarray:
        """The wrapped law's constraint vector at this measurement.

        Parameters
        ----------
        m : Measurement
            This step's measurement.

        Returns
        -------
        ndarray
            ``law.phi(m)`` (``phi_a`` or ``phi_j``, eqs. 29, 35).
        """
        return self.law.phi(m)

    def torque(self, m: Measurement, M, n=None) -> np.ndarray:
        """``tau = M q''_c + n`` for this measurement.

        Parameters
        ----------
        m : Measurement
            This step's measurement, passed to the law's ``command``.
        M : array_like, shape (n, n)
            Inertia matrix or its estimate ``M_hat``.
        n : array_like, shape (n,), optional
            Estimate ``n_hat`` of the non-linear effects ``H q' + F_v q' + F_s + G`` (eq. 50),
            e.g. :meth:`smcvs.robot.dynamics.RobotDynamics.nle`; zero by default.

        Returns
        -------
        ndarray, shape (n,)
            Joint torques (N m). The law's raw output (acceleration, or jerk before
            integration) is stored in ``last_command``.
        """
        u = self.law.command(m)
        self.last_command = u
        if self.order == "jerk":
            if self._qdd is None:
                self._qdd = np.zeros_like(u)
            self._qdd = self._qdd + self.ts * u
            u = self._qdd
        return computed_torque(u, M, n)
