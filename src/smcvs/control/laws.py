"""Visual-servoing control laws (Secs. 4 and 5): sliding-mode and classical continuous.

A controller sees only what a real robot provides, gathered in :class:`Measurement`: the task
error ``e`` and its derivatives, the task Jacobian ``J_s`` (eq. 3, from the controller's own
model), the joint velocities and accelerations, and, for the continuous laws, a target-motion
estimate. It returns the command of its order (joint velocity, acceleration or jerk) and knows
nothing about the simulator.

Sliding-mode laws (``u+`` the switching gain, ``#`` the chosen inverse):

* ``smc-vel-*``  : ``q'_c   = -J_s^# sign(e) u+``                           (eqs. 27, 28)
* ``smc-acc-*``  : ``q''_c  = -Ka^-1 J_s^# sign(e + Ka e') u+``             (eqs. 33, 34)
* ``smc-jerk-*`` : ``q'''_c = -Kj2^-1 J_s^# sign(e + Kj1 e' + Kj2 e'') u+`` (eqs. 39, 40)

With the transpose, eqs. 33 and 39 keep the printed factor ``K^-1`` (Theorem 1 applied
literally to ``L_g phi = K J_s`` would give ``K J_s^T``; the two differ by the constant factor
``K^2``, absorbed in ``u+``).

Continuous equivalents (the unknown low-level inaccuracies ``d_c`` are taken as zero):

* ``continuous-vel`` : ``q'_c  = -J_s^+ (Ka^-1 e + de/dt)``                          (eq. 43)
* ``continuous-acc`` : ``q''_c = -J_s^+ (Kj2^-1 e + Kj2^-1 Kj1 e' + J_s' q' + de'/dt)`` (eq. 46)

The target-motion terms come from a supplied estimate (``target_motion='given'``) or from
eqs. 44 and 47 with the measured derivatives (``target_motion='estimate'``).

Beyond the paper, :data:`CONTROLLERS` also names the higher-order sliding-mode laws of
:mod:`smcvs.control.hosm` (``sta-vel-*``, ``sta-acc-*``, ``qc2-acc-*``);
:data:`PAPER_CONTROLLERS` is the paper's eight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_matrix, as_vector, choice, positive
from ..errors import ParameterError
from .hosm import HOSM_CONTROLLERS, make_hosm_controller
from .inverses import make_inverse
from .registry import kinematic_table, paper_kinematic_table
from .surfaces import SlidingSurface
from .theorem import sign

__all__ = ["Measurement", "SlidingModeVS", "ContinuousVS", "CONTROLLERS", "PAPER_CONTROLLERS",
           "make_controller", "controller_order"]


@dataclass
class Measurement:
    """What the controller receives at one control step.

    Parameters
    ----------
    e : ndarray, shape (m,)
        Task error ``s - s_ref`` (eq. 23).
    J : ndarray, shape (m, n)
        Task Jacobian ``J_s`` from the controller's model (eq. 3).
    e_dot, e_ddot : ndarray, shape (m,), optional
        First and second time derivatives of ``e``; ``e_dot`` is needed by the 'acc' and
        'jerk' surfaces, ``e_ddot`` by the 'jerk' surface.
    q_dot, q_ddot : ndarray, shape (n,), optional
        Joint velocities (rad/s) and accelerations (rad/s^2), used by the continuous laws
        with ``target_motion='estimate'`` (eqs. 44, 47).
    de_dt, dde_dt : ndarray, shape (m,), optional
        Target-motion estimates ``de/dt`` and ``de'/dt`` (eqs. 2 and 4), used by the
        continuous laws with ``target_motion='given'``.
    Jdot_qdot : ndarray, shape (m,), optional
        ``J_s' q'`` from the controller's model (eq. 46).
    """

    e: np.ndarray
    J: np.ndarray
    e_dot: np.ndarray | None = None
    e_ddot: np.ndarray | None = None
    q_dot: np.ndarray | None = None
    q_ddot: np.ndarray | None = None
    de_dt: np.ndarray | None = None
    dde_dt: np.ndarray | None = None
    Jdot_qdot: np.ndarray | None = None

    def require(self, *names):
        """Check that the named fields are present and finite.

        Parameters
        ----------
        *names : str
            Field names, e.g. ``"e_dot"``, ``"q_dot"``.

        Raises
        ------
        smcvs.errors.ParameterError
            When a named field is ``None`` or holds NaN or inf.
        """
        for name in names:
            value = getattr(self, name)
            if value is None:
                raise ParameterError(name, None, "is required by this controller")
            if not np.all(np.isfinite(value)):
                raise ParameterError(name, value, "must be finite (no NaN or inf)")


class SlidingModeVS:
    """Sliding-mode visual-servoing law of one order (Secs. 4.2-4.4).

    Parameters
    ----------
    surface : SlidingSurface
        ``phi_v``, ``phi_a`` or ``phi_j``; its order is the order of the command.
    u_plus : float
        Switching gain ``u+`` > 0 (Sec. 7.3).
    inverse : str
        ``'pinv'`` (eqs. 28, 34, 40), ``'transpose'`` (eqs. 27, 33, 39) or a regularised
        option of Sec. 7.2 (``'dls'``, ``'adjugate'``, ``'tsvd'``).
    **inverse_options
        Options of :func:`smcvs.control.inverses.make_inverse`.

    Attributes
    ----------
    inverse_option : smcvs.control.inverses.InverseOption
        The inverse used in place of ``J_s^+``, with its kind and option.
    """

    def __init__(self, surface: SlidingSurface, u_plus: float, inverse: str = "pinv",
                 **inverse_options):
        self.surface = surface
        self.u_plus = positive("u_plus", u_plus)
        self.inverse = inverse
        self.inverse_option = make_inverse(inverse, **inverse_options)
        self.order = surface.order
        self.u_plus_schedule = None  # optional callable phi -> u+ (adaptive gains)

    @property
    def needs_second_order(self) -> bool:
        """True when the law uses ``e''`` (jerk surface)."""
        return self.order == "jerk"

    def phi(self, m: Measurement) -> np.ndarray:
        """The constraint vector at this measurement.

        Parameters
        ----------
        m : Measurement
            This step's measurement; ``e_dot`` (and ``e_ddot`` for the jerk surface) must be
            set for the acceleration and jerk laws.

        Returns
        -------
        ndarray
            ``phi_v``, ``phi_a`` or ``phi_j`` (eqs. 23, 29, 35), of the length of ``m.e``.
        """
        return self.surface.phi(m.e, m.e_dot, m.e_ddot)

    def command(self, m: Measurement) -> np.ndarray:
        """Commanded joint velocity, acceleration or jerk.

        ``-(u+ / c) J_s^# sign(phi)`` with ``c`` = 1, ``Ka`` or ``Kj2`` (eqs. 27-28, 33-34,
        39-40); ``u+`` comes from ``u_plus_schedule(phi)`` when an adaptive gain is attached
        (:func:`smcvs.control.adaptive.attach`).

        Parameters
        ----------
        m : Measurement
            This step's measurement: ``e``, ``J`` and the derivatives of ``e`` the surface needs.

        Returns
        -------
        ndarray, shape (n,)
            Joint velocity (rad/s), acceleration (rad/s^2) or jerk (rad/s^3), per ``order``.

        Raises
        ------
        smcvs.errors.ParameterError
            When ``J`` does not have ``len(e)`` rows or a needed derivative is missing.
        smcvs.errors.SingularityError
            With ``inverse='pinv'`` when ``J`` loses rank.
        """
        J = as_matrix("J", m.J, (m.e.shape[0], None))
        phi = self.phi(m)
        u_plus = self.u_plus if self.u_plus_schedule is None else self.u_plus_schedule(phi)
        return -(u_plus / self.surface.lg_scale) * (self.inverse_option(J) @ sign(phi))


class ContinuousVS:
    """Classical continuous law with joint velocities (eq. 43) or accelerations (eq. 46).

    Parameters
    ----------
    order : {'vel', 'acc'}
        Command joint velocities (eq. 43) or joint accelerations (eq. 46).
    Ka : float, optional
        Time constant (s, > 0) of ``e + Ka e' = 0``; required for order 'vel', unused for 'acc'.
    Kj1, Kj2 : float, optional
        Coefficients (s, s^2; > 0) of ``e + Kj1 e' + Kj2 e'' = 0``; required for order 'acc',
        unused for 'vel'.
    target_motion : {'given', 'estimate'}
        Use the measurement's ``de_dt`` / ``dde_dt`` ('given', the default), or estimate them
        by eq. 44 / eq. 47 from ``e_dot``, ``e_ddot``, ``q_dot``, ``q_ddot`` ('estimate').
    inverse : str
        Inverse option of :func:`smcvs.control.inverses.make_inverse` (default ``'pinv'``,
        the pseudoinverse of the paper).
    **inverse_options
        Options of that inverse (``rcond``, ``damping``, ``eps``, ``tol``).

    Attributes
    ----------
    inverse_option : smcvs.control.inverses.InverseOption
        The inverse used in place of ``J_s^+``, with its kind and option.
    """

    def __init__(self, order: str, Ka: float | None = None, Kj1: float | None = None,
                 Kj2: float | None = None, target_motion: str = "given", inverse: str = "pinv",
                 **inverse_options):
        self.order = choice("order", order, ("vel", "acc"))
        self.target_motion = choice("target_motion", target_motion, ("given", "estimate"))
        if order == "vel":
            self.surface = SlidingSurface.acceleration(Ka)
        else:
            self.surface = SlidingSurface.jerk(Kj1, Kj2)
        self.inverse = inverse
        self.inverse_option = make_inverse(inverse, **inverse_options)

    @property
    def needs_second_order(self) -> bool:
        """True when the law uses ``e''``, ``J_s' q'`` and ``de'/dt`` (eq. 46)."""
        return self.order == "acc"

    def phi(self, m: Measurement) -> np.ndarray:
        """The error-equation residual (the SMC's sliding variable, for comparison).

        Parameters
        ----------
        m : Measurement
            This step's measurement, with ``e_dot`` (and ``e_ddot`` for order 'acc').

        Returns
        -------
        ndarray
            ``e + Ka e'`` (order 'vel') or ``e + Kj1 e' + Kj2 e''`` (order 'acc'), of the
            length of ``m.e``; zero when the error equation holds.
        """
        return self.surface.phi(m.e, m.e_dot, m.e_ddot)

    def command(self, m: Measurement) -> np.ndarray:
        """Commanded joint velocity (eq. 43) or joint acceleration (eq. 46).

        Parameters
        ----------
        m : Measurement
            This step's measurement. Order 'vel' needs ``de_dt`` ('given') or ``e_dot`` and
            ``q_dot`` ('estimate', eq. 44); order 'acc' needs ``e_dot``, ``Jdot_qdot`` and
            ``dde_dt`` ('given') or ``e_ddot`` and ``q_ddot`` ('estimate', eq. 47).

        Returns
        -------
        ndarray, shape (n,)
            Joint velocity (rad/s) or joint acceleration (rad/s^2).

        Raises
        ------
        smcvs.errors.ParameterError
            When a needed field of ``m`` is missing or not finite, or ``J`` does not have
            ``len(e)`` rows.
        smcvs.errors.SingularityError
            With ``inverse='pinv'`` when ``J`` loses rank.
        """
        J = as_matrix("J", m.J, (m.e.shape[0], None))
        Jinv = self.inverse_option(J)
        if self.order == "vel":
            if self.target_motion == "given":
                m.require("de_dt")
                de_dt = m.de_dt
            else:  # eq. 44
                m.require("e_dot", "q_dot")
                de_dt = m.e_dot - J @ m.q_dot
            return -Jinv @ (m.e / self.surface.K1 + de_dt)
        K1, K2 = self.surface.K1, self.surface.K2
        m.require("e_dot", "Jdot_qdot")
        if self.target_motion == "given":
            m.require("dde_dt")
            dde_dt = m.dde_dt
        else:  # eq. 47
            m.require("e_ddot", "q_ddot")
            dde_dt = m.e_ddot - J @ m.q_ddot - m.Jdot_qdot
        return -Jinv @ (m.e / K2 + (K1 / K2) * m.e_dot + m.Jdot_qdot + dde_dt)


#: Controller names -> (family, order, inverse), read from :data:`smcvs.control.registry.REGISTRY`:
#: the paper's laws and the higher-order sliding-mode laws of :mod:`smcvs.control.hosm`
#: (families 'sta', 'qc2').
CONTROLLERS = kinematic_table()
#: The paper's eight kinematic laws (Secs. 4-5), the ones the compiled fast path covers.
PAPER_CONTROLLERS = paper_kinematic_table()


def controller_order(name: str) -> str:
    """Order of the command of a named controller: 'vel', 'acc' or 'jerk'.

    The continuous-vel law commands velocities, continuous-acc accelerations.

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLERS`, e.g. ``'smc-acc-pinv'``.

    Returns
    -------
    str
        ``'vel'``, ``'acc'`` or ``'jerk'``.

    Raises
    ------
    smcvs.errors.ParameterError
        When ``name`` is not a known controller.
    """
    family, order, _ = CONTROLLERS[choice("controller", name, CONTROLLERS)]
    return order


#: The gains each law uses: (family, order) -> names (the others are checked but unused).
_USED_GAINS = {("smc", "vel"): ("u_plus",), ("smc", "acc"): ("Ka", "u_plus"),
               ("smc", "jerk"): ("Kj1", "Kj2", "u_plus"), ("continuous", "vel"): ("Ka",),
               ("continuous", "acc"): ("Kj1", "Kj2")}


def make_controller(name: str, Ka: float, Kj1: float, Kj2: float, u_plus: float,
                    target_motion: str = "given", inverse: str | None = None,
                    ts: float | None = None, hosm: dict | None = None, **inverse_options):
    """Build a named controller (docs/conventions.md sec. 3) from the scenario's gains.

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLERS`.
    Ka, Kj1, Kj2 : float
        Error-equation coefficients (Secs. 9.1 ii, 10.1 i): ``Ka`` (s) of ``phi_a`` (eq. 29)
        and of eq. 43, ``Kj1`` (s) and ``Kj2`` (s^2) of ``phi_j`` (eq. 35) and of eq. 46.
        Each must be a finite number > 0; a coefficient the law does not use (``smc-vel-*``
        uses none, ``smc-acc-*`` and ``continuous-vel`` ``Ka``, ``smc-jerk-*`` and
        ``continuous-acc`` ``Kj1`` and ``Kj2``) may be ``None`` instead, but a bad value is
        refused all the same: it is a mistake that would otherwise pass unnoticed.
    u_plus : float
        Switching gain ``u+`` of the SMC (> 0; unused by the continuous laws, which accept
        ``None``).
    target_motion : {'given', 'estimate'}
        Source of the target-motion terms of the continuous laws (see :class:`ContinuousVS`);
        ignored by the SMC. Default ``'given'``.
    inverse : str, optional
        Override the name's inverse (e.g. ``'dls'`` for an SMC).
    ts : float, optional
        Control period (s): required by the higher-order laws (``sta-*``, ``qc2-*``: their
        state advances once per call), unused by the paper's.
    hosm : dict, optional
        Gain options of :func:`smcvs.control.hosm.make_hosm_controller` (``L``, ``rule``,
        ``alpha``, ``beta``) for the higher-order laws.
    **inverse_options
        Options of the inverse (``rcond``, ``damping``, ``eps``, ``tol``; see
        :func:`smcvs.control.inverses.make_inverse`).

    Returns
    -------
    SlidingModeVS, ContinuousVS, SuperTwistingVS or QuasiContinuous2VS
        The controller, with ``order`` as given by :func:`controller_order`.

    Raises
    ------
    smcvs.errors.ParameterError
        When ``name`` is unknown, a gain it uses is not a finite number > 0, or a gain it does
        not use is neither ``None`` nor a finite number > 0.
    """
    family, order, inv = CONTROLLERS[choice("controller", name, CONTROLLERS)]
    if name in HOSM_CONTROLLERS:
        if ts is None:
            raise ParameterError("ts", None, f"is required by {name} (its state advances "
                                 "once per control period)")
        return make_hosm_controller(name, Ka, u_plus, ts, inverse=inverse, **(hosm or {}),
                                    **inverse_options)
    used = _USED_GAINS[(family, order)]
    for key, value in (("Ka", Ka), ("Kj1", Kj1), ("Kj2", Kj2), ("u_plus", u_plus)):
        if key in used:
            continue  # checked where it is used, with the law's own message
        if value is not None:
            try:
                positive(key, value)
            except ParameterError as exc:
                raise ParameterError(key, value, f"{exc.reason} ({name} does not use {key}; "
                                     "pass None to leave it out)") from None
    inv = inverse or inv
    if family == "continuous":
        return ContinuousVS(order, Ka=Ka, Kj1=Kj1, Kj2=Kj2, target_motion=target_motion,
                            inverse=inv, **inverse_options)
    build = {"vel": SlidingSurface.velocity, "acc": lambda: SlidingSurface.acceleration(Ka),
             "jerk": lambda: SlidingSurface.jerk(Kj1, Kj2)}[order]  # only the gains it uses
    return SlidingModeVS(build(), u_plus, inv, **inverse_options)
