"""Modelling errors of Sec. 10.3 (eqs. 59-64) and Sec. 11.3, as named composable objects.

Each error corrupts only what the controller believes (docs/conventions.md sec. 4); the true plant and
the measured task error ``e`` (and its derivatives) stay exact. Sign patterns are the printed
ones, ``p = [-1, 1, -1, -1, -1, 1]``:

============================  ============================================================
name (CLI)                    effect on the controller's model
============================  ============================================================
``low-level`` c_e             executed command ``u + c_e p o |u|`` (eqs. 59, 60 and the velocity
                              analogue; docs/conventions.md sec. 4: eqs. 59/60 are the acceleration and jerk cases)
``low-level-gain`` c_e        the alternative reading ``u + c_e p o u`` (a per-joint gain error)
``target-motion`` t_e         ``de/dt + t_e p o |de/dt|`` (eq. 61), and the same on ``de'/dt``
``camera-translation`` m_de   controller's ``cMe`` = ``cMe + [m_de [1, -1, 1], 0]`` (eq. 62,
                              added to the compact pose)
``camera-rotation`` m_re      controller's ``cMe`` = ``cMe + [0, m_re [1, -1, -1]]`` (eq. 62)
``dh`` DH_e                   ``d + DH_e p_d o |d|``, ``a + DH_e p_a o |a|`` with
                              ``p_d = [-1, -1, 1, -1, 1, 1]``, ``p_a = [-1, 1, -1, 1, -1, 1]`` (eq. 63)
``joint`` q_e                 controller's reading ``q + q_e p`` (eq. 64): it enters ``eJe`` and,
                              through the feature predicted at that reading, ``L_s``
``jacobian`` j_e              ``J_s + j_e P o |J_s|`` with ``P = p p^T`` (Sec. 11.3; the paper's
                              formula is missing from the text: this signed pattern is our choice)
============================  ============================================================

The continuous laws' target-motion estimate is the only place ``t_e`` acts; the SMCs do not use
it (Sec. 6.4). Each error's ``low-level`` part is applied by the plant's low-level hook.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import finite, nonnegative
from ..control.laws import Measurement
from ..errors import ParameterError
from ..spatial import jacobian_rate, matrix_to_pose, pose_to_matrix

__all__ = ["ERROR_NAMES", "P_JOINT", "P_D", "P_A", "P_CAMERA_T", "P_CAMERA_R", "signed_error",
           "executed_command", "LowLevelError", "ModelErrors", "ModelBelief", "parse_error"]

P_JOINT = np.array([-1.0, 1.0, -1.0, -1.0, -1.0, 1.0])
P_D = np.array([-1.0, -1.0, 1.0, -1.0, 1.0, 1.0])
P_A = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0])
P_CAMERA_T = np.array([1.0, -1.0, 1.0])
P_CAMERA_R = np.array([1.0, -1.0, -1.0])

# The two formulas of the errors, plain Python on purpose: the reference path calls them on NumPy
# arrays, the compiled fast path (smcvs.sim._fast_kernels) compiles these same functions with
# Numba and calls them element by element, in the same order of IEEE operations.

def signed_error(x, cp):
    """``x + c p o |x|``: a magnitude ``c`` times a sign pattern ``p``, relative to ``|x|``.

    The form of eqs. 59-61 (``c_e``, ``t_e``), 63 (``DH_e``) and of the Jacobian error of
    Sec. 11.3 (``j_e P``).

    Parameters
    ----------
    x : float or ndarray
        The true value (element-wise).
    cp : float or ndarray
        ``c p`` (or ``j_e P``), broadcast against ``x``.

    Returns
    -------
    float or ndarray
        ``x + cp * |x|``.
    """
    return x + cp * abs(x)


def executed_command(u, cep, cgp):
    """The low-level loop's execution of a command: ``u + c_e p o |u| + c_g p o u`` (eqs. 59-60).

    Parameters
    ----------
    u : float or ndarray
        The commanded ``u_c`` (element-wise).
    cep, cgp : float or ndarray
        ``c_e p`` (the printed, sign-dependent error) and ``c_g p`` (the per-joint gain error).

    Returns
    -------
    float or ndarray
        The executed command.
    """
    return u + cep * abs(u) + cgp * u


@dataclass(frozen=True)
class LowLevelError:
    """The plant's low-level hook of eqs. 59-60: ``u -> u + c_e p o |u| + c_g p o u``.

    A callable object (:meth:`ModelErrors.lowlevel` builds it) whose magnitudes the fast path
    reads.

    Parameters
    ----------
    c_e : float, optional
        ``c_e`` of eqs. 59-60 as printed (``low-level``); default 0.
    c_g : float, optional
        ``c_e`` read as a per-joint gain error (``low-level-gain``); default 0.
    """

    c_e: float = 0.0
    c_g: float = 0.0

    def __call__(self, u) -> np.ndarray:
        """The executed command.

        Parameters
        ----------
        u : ndarray, shape (6,)
            The commanded ``u_c``.

        Returns
        -------
        ndarray, shape (6,)
            ``u + c_e p o |u| + c_g p o u`` (:func:`executed_command`).
        """
        return executed_command(u, self.c_e * P_JOINT, self.c_g * P_JOINT)


#: CLI name -> attribute of :class:`ModelErrors`.
ERROR_NAMES = {
    "low-level": "low_level", "low-level-gain": "low_level_gain", "target-motion": "target_motion",
    "camera-translation": "camera_translation", "camera-rotation": "camera_rotation",
    "dh": "dh", "joint": "joint", "jacobian": "jacobian",
}


@dataclass(frozen=True)
class ModelErrors:
    """The magnitudes of every modelling error (0 = absent).

    Fractions for the relative errors (``0.2`` is 20 %), metres for ``camera_translation``,
    radians for ``camera_rotation`` and ``joint``. The relative errors must be >= 0; the
    absolute ones may have either sign (the sign patterns ``p`` are fixed). Every field
    defaults to 0.

    Parameters
    ----------
    low_level : float, optional
        ``c_e`` of eqs. 59-60 as printed (and their velocity analogue): executed command
        ``u + c_e p o |u|``, applied by the plant's :meth:`lowlevel` hook.
    low_level_gain : float, optional
        ``c_e`` in the alternative reading, a per-joint gain error ``u + c_e p o u``.
    target_motion : float, optional
        ``t_e`` of eq. 61: ``de/dt + t_e p o |de/dt|`` (and the same on ``de'/dt``) in the
        continuous laws' target-motion estimate.
    camera_translation : float, optional
        ``m_de`` of eq. 62 (m), added as ``m_de [1, -1, 1]`` to the position of ``cMe``.
    camera_rotation : float, optional
        ``m_re`` of eq. 62 (rad), added as ``m_re [1, -1, -1]`` to the angles ``[a, b, g]``
        of ``cMe``'s compact pose.
    dh : float, optional
        ``DH_e`` of eq. 63: relative error of the DH lengths ``d`` and ``a``.
    joint : float, optional
        ``q_e`` of eq. 64 (rad): the controller reads ``q + q_e p``.
    jacobian : float, optional
        ``j_e`` of Sec. 11.3: ``J_s + j_e P o |J_s|`` with ``P = p p^T``.

    Raises
    ------
    ParameterError
        If a relative error is negative or any value is not finite.
    """

    low_level: float = 0.0
    low_level_gain: float = 0.0
    target_motion: float = 0.0
    camera_translation: float = 0.0
    camera_rotation: float = 0.0
    dh: float = 0.0
    joint: float = 0.0
    jacobian: float = 0.0

    def __post_init__(self):
        for name, attr in ERROR_NAMES.items():
            v = getattr(self, attr)
            if attr in ("camera_translation", "camera_rotation", "joint"):
                finite(name, v)
            else:
                nonnegative(name, v)
            object.__setattr__(self, attr, float(v))

    @classmethod
    def from_mapping(cls, values: dict) -> "ModelErrors":
        """Build from ``{cli name: magnitude}``, e.g. ``{"low-level": 0.2, "joint": 0.1}``.

        Parameters
        ----------
        values : dict of str to float
            Magnitudes keyed by the CLI names of :data:`ERROR_NAMES` (``low-level``,
            ``camera-translation``, ...); errors left out are 0.

        Returns
        -------
        ModelErrors

        Raises
        ------
        ParameterError
            If a name is unknown or a magnitude invalid.
        """
        kw = {}
        for name, v in values.items():
            if name not in ERROR_NAMES:
                raise ParameterError("error", name, f"unknown error; known: {', '.join(ERROR_NAMES)}")
            kw[ERROR_NAMES[name]] = v
        return cls(**kw)

    def active(self) -> dict:
        """``{cli name: magnitude}`` of the non-zero errors."""
        return {n: getattr(self, a) for n, a in ERROR_NAMES.items() if getattr(self, a) != 0.0}

    @property
    def any_model(self) -> bool:
        """True when the controller's kinematic model differs from the truth."""
        return any(getattr(self, a) != 0.0 for a in
                   ("camera_translation", "camera_rotation", "dh", "joint", "jacobian"))

    # --- the pieces -----------------------------------------------------------------------
    def lowlevel(self) -> LowLevelError | None:
        """The plant's low-level hook ``u -> u + c_e p o |u| + c_g p o u`` (or None).

        Returns
        -------
        LowLevelError or None
            The hook with ``c_e = low_level`` and ``c_g = low_level_gain``; None when both
            are 0 (an ideal low-level loop).
        """
        ce, cg = self.low_level, self.low_level_gain
        if ce == 0.0 and cg == 0.0:
            return None
        return LowLevelError(ce, cg)

    def corrupt_target_motion(self, x: np.ndarray) -> np.ndarray:
        """Eq. 61 on a target-motion estimate.

        Parameters
        ----------
        x : ndarray, shape (6,)
            True ``de/dt`` or ``de'/dt`` (the PBVS task: six components, one per entry of
            the sign pattern ``p``).

        Returns
        -------
        ndarray, shape (6,)
            ``x + t_e p o |x|``; ``x`` itself when ``target_motion`` is 0.
        """
        return x if self.target_motion == 0.0 else signed_error(x, self.target_motion * P_JOINT)

    def model_cMe(self, cMe: np.ndarray) -> np.ndarray:
        """Eq. 62 on the compact pose of ``cMe``.

        Parameters
        ----------
        cMe : ndarray, shape (4, 4)
            True camera mounting (pose of the end effector in the camera frame).

        Returns
        -------
        ndarray, shape (4, 4)
            The controller's ``cMe``: compact pose ``[x, y, z, a, b, g]`` plus
            ``[m_de [1, -1, 1], m_re [1, -1, -1]]``; ``cMe`` itself without camera errors.
        """
        if self.camera_translation == 0.0 and self.camera_rotation == 0.0:
            return cMe
        p = matrix_to_pose(cMe)
        p[:3] += self.camera_translation * P_CAMERA_T
        p[3:] += self.camera_rotation * P_CAMERA_R
        return pose_to_matrix(p)

    def model_robot(self, robot):
        """Eq. 63 on the controller's DH lengths.

        Parameters
        ----------
        robot : DHRobot
            The true arm (anything with ``d``, ``a`` and ``with_lengths(d=..., a=...)``).

        Returns
        -------
        DHRobot
            A copy with ``d + DH_e p_d o |d|`` and ``a + DH_e p_a o |a|``; ``robot`` itself
            when ``dh`` is 0.
        """
        if self.dh == 0.0:
            return robot
        return robot.with_lengths(d=signed_error(robot.d, self.dh * P_D),
                                  a=signed_error(robot.a, self.dh * P_A))

    def model_q(self, q: np.ndarray) -> np.ndarray:
        """Eq. 64 on the controller's joint reading.

        Parameters
        ----------
        q : ndarray, shape (6,)
            True joint positions (rad).

        Returns
        -------
        ndarray, shape (6,)
            The reading ``q + q_e p`` (rad); ``q`` itself when ``joint`` is 0.
        """
        return q if self.joint == 0.0 else q + self.joint * P_JOINT

    def corrupt_jacobian(self, J: np.ndarray) -> np.ndarray:
        """Sec. 11.3: ``J + j_e P o |J|`` with ``P = p p^T``.

        Parameters
        ----------
        J : ndarray, shape (6, 6)
            The ``J_s`` of the controller's (possibly already corrupted) model.

        Returns
        -------
        ndarray, shape (6, 6)
            The corrupted ``J_s``; ``J`` itself when ``jacobian`` is 0.
        """
        if self.jacobian == 0.0:
            return J
        return signed_error(J, self.jacobian * np.outer(P_JOINT, P_JOINT))


class ModelBelief:
    """The controller's view of the task under :class:`ModelErrors`.

    ``J_s = L_s(s_hat) cVe_hat eJe_hat(q_hat)`` where ``q_hat`` is the joint reading (eq. 64),
    ``eJe_hat`` uses the corrupted DH lengths (eq. 63), ``cVe_hat`` the corrupted ``cMe``
    (eq. 62), and ``s_hat`` is the feature of the true kinematics at ``q_hat`` (so that only the
    joint error reaches ``L_s``, as listed in Sec. 10.3); then the Jacobian error of Sec. 11.3.
    ``J_s' q'`` comes from the same corrupted model, and the target-motion estimate is eq. 61 on
    the true one. The measured ``e`` and its derivatives are exact.

    Parameters
    ----------
    oracle : TaskOracle
        The true task (its ``task`` gives the true robot and ``cMe`` the model is derived
        from; its ``desired_pose`` the desired camera pose).
    errors : ModelErrors
        The modelling errors of the controller's model.
    """

    def __init__(self, oracle, errors: ModelErrors):
        from ..vision.pbvs import PBVSTask
        self.oracle = oracle
        self.errors = errors
        true = oracle.task
        self.model_task = PBVSTask(errors.model_robot(true.robot), errors.model_cMe(true.cMe))

    def describe(self) -> dict:
        """The belief's modelling errors, for the record of a run.

        Returns
        -------
        dict
            ``{cli name: magnitude}`` of the non-zero errors (:meth:`ModelErrors.active`).
        """
        return self.errors.active()

    def jacobian(self, q, fMcs, feature=None) -> np.ndarray:
        """The controller's ``J_s`` at the true configuration ``q``.

        Parameters
        ----------
        q : array_like, shape (6,)
            True joint positions (rad); the model is evaluated at the reading ``q_hat``
            (eq. 64).
        fMcs : ndarray, shape (4, 4)
            Desired camera pose ``F_M_C*`` in F, used to predict the feature at ``q_hat``.
        feature : FeaturePBVS, optional
            The true feature at ``q``; its ``L_s`` is used when there is no joint error.
            Otherwise (or when None) ``L_s`` is that of the feature predicted at ``q_hat``.

        Returns
        -------
        ndarray, shape (6, 6)
            ``L_s(s_hat) cVe_hat eJe_hat(q_hat)`` with the Jacobian error of Sec. 11.3.
        """
        err = self.errors
        q_hat = err.model_q(q)
        if feature is None or err.joint != 0.0:
            feature = self.oracle.task.feature(q_hat, fMcs)
        return err.corrupt_jacobian(self.model_task.jacobian(q_hat, feature=feature))

    def jdot_qdot(self, q, qd, fMcs, h: float = 1e-6) -> np.ndarray:
        """The controller's ``J_s' q'``: central difference of its ``J_s`` along ``q'``.

        Parameters
        ----------
        q : array_like, shape (6,)
            True joint positions (rad).
        qd : array_like, shape (6,)
            Joint velocities ``q'`` (rad/s): the direction of the difference.
        fMcs : ndarray, shape (4, 4)
            Desired camera pose ``F_M_C*`` in F, held fixed (target frozen).
        h : float, optional
            Length (rad) of the joint-space step ``q +- h q'/|q'|``, default 1e-6.

        Returns
        -------
        ndarray, shape (6,)
            The model's ``J_s' q'`` (eq. 4); zeros when ``q' = 0``.
        """
        if not np.any(np.asarray(qd, dtype=float)):
            return np.zeros(6)
        return jacobian_rate(lambda x: self.jacobian(x, fMcs), q, qd, h)

    def measurement(self, truth, q, qd, qdd, t) -> Measurement:
        """The controller's measurement: the true errors with its own ``J_s`` and estimates.

        Parameters
        ----------
        truth : TaskState
            Exact task quantities from :meth:`smcvs.sim.oracle.TaskOracle.evaluate`.
        q : ndarray, shape (6,)
            True joint positions (rad).
        qd : ndarray, shape (6,)
            Joint velocities (rad/s), passed on as ``q_dot``.
        qdd : ndarray, shape (6,)
            Joint accelerations (rad/s^2), passed on as ``q_ddot``.
        t : float
            Time (s), for the desired camera pose.

        Returns
        -------
        Measurement
            ``e``, ``e_dot``, ``e_ddot`` of ``truth``; ``J`` and ``Jdot_qdot`` of the
            corrupted model (the true ones when no kinematic error is active;
            ``Jdot_qdot`` stays NaN when the truth's is, i.e. without second-order terms);
            ``de_dt``, ``dde_dt`` corrupted by eq. 61.
        """
        err = self.errors
        if err.any_model:
            fMcs = self.oracle.desired_pose(t)
            J = self.jacobian(q, fMcs, truth.feature)
            jdq = (self.jdot_qdot(q, qd, fMcs) if np.all(np.isfinite(truth.Jdot_qdot))
                   else truth.Jdot_qdot)
        else:
            J, jdq = truth.J, truth.Jdot_qdot
        return Measurement(e=truth.e, J=J, e_dot=truth.e_dot, e_ddot=truth.e_ddot, q_dot=qd,
                           q_ddot=qdd, de_dt=err.corrupt_target_motion(truth.de_dt),
                           dde_dt=err.corrupt_target_motion(truth.dde_dt), Jdot_qdot=jdq)


def parse_error(text: str) -> tuple[str, float]:
    """Parse ``NAME=VALUE`` (``VALUE`` a number, or a percentage such as ``20%``).

    Parameters
    ----------
    text : str
        One ``--error`` option of the CLI, e.g. ``"low-level=20%"`` or ``"joint=0.1"``;
        ``NAME`` is a key of :data:`ERROR_NAMES`, spaces around ``=`` are ignored.

    Returns
    -------
    name : str
        The CLI name of the error.
    value : float
        Its magnitude (a percentage divided by 100).

    Raises
    ------
    ParameterError
        If ``=`` is missing, the name is unknown or the value is not a number.
    """
    if "=" not in text:
        raise ParameterError("--error", text, "must be NAME=VALUE, e.g. low-level=0.2")
    name, value = (s.strip() for s in text.split("=", 1))
    if name not in ERROR_NAMES:
        raise ParameterError("--error", text, f"unknown error {name!r}; known: {', '.join(ERROR_NAMES)}")
    try:
        v = float(value[:-1]) / 100.0 if value.endswith("%") else float(value)
    except ValueError:
        raise ParameterError("--error", text, "VALUE must be a number or a percentage") from None
    return name, v
