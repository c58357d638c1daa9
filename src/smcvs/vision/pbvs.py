"""Position-based visual servoing: the feature ``s = [c*t_c, thetau]`` (eq. 58) and its task.

The feature is taken from ``C*_M_C``, the current camera pose in the desired camera frame
(docs/conventions.md sec. 4). For a camera twist ``[v; w]`` expressed in the current camera frame C,

    s' = L_s [v; w],   L_s = [[c*R_c, 0], [0, L_thetau]],
    L_thetau = I + (theta/2) [u]x + (1 - sinc(theta) / sinc^2(theta/2)) [u]x^2,

and for an eye-in-hand robot ``J_s = L_s cVe eJe(q)`` (eq. 3).
"""

from __future__ import annotations

import numpy as np

from .._validate import as_transform, as_vector
from ..spatial import inv, jacobian_rate, sinc, skew, thetau, twist_transform

__all__ = ["FeaturePBVS", "PBVSTask", "interaction_thetau"]


def interaction_thetau(tu) -> np.ndarray:
    """``L_thetau`` such that ``d(thetau)/dt = L_thetau w`` for ``R = c*R_c``, ``w`` in C.

    ``L_thetau = I + (theta/2) [u]x + (1 - sinc(theta) / sinc^2(theta/2)) [u]x^2`` (plus sign,
    docs/conventions.md sec. 4), the rotation block of the interaction matrix of the PBVS feature of
    eq. 58.

    Parameters
    ----------
    tu : array_like, shape (3,)
        The rotation ``c*R_c`` as the vector ``theta u`` (rad): unit axis ``u`` times angle
        ``theta``.

    Returns
    -------
    ndarray, shape (3, 3)
        ``L_thetau``; the identity for ``theta < 1e-12`` rad (its limit at zero rotation).
    """
    tu = np.asarray(tu, dtype=float)
    theta = float(np.sqrt(tu @ tu))
    if theta < 1e-12:
        return np.eye(3)
    u = tu / theta
    S = skew(u)
    half = sinc(theta / 2.0)
    return np.eye(3) + (theta / 2.0) * S + (1.0 - sinc(theta) / (half * half)) * (S @ S)


class FeaturePBVS:
    """PBVS feature ``s = [c*t_c, thetau(c*R_c)]`` (eq. 58), ViSP-style.

    Parameters
    ----------
    csMc : ndarray (4, 4)
        Pose of the current camera C in the desired camera frame C*.
    check : bool, optional
        Validate ``csMc`` as a homogeneous transform (default True). The loops pass False
        for a product of poses they built themselves, to skip the check on the hot path.
    """

    def __init__(self, csMc, check: bool = True):
        self.csMc = as_transform("csMc", csMc) if check else csMc
        self.s = np.concatenate((self.csMc[:3, 3], thetau(self.csMc[:3, :3])))

    def error(self, s_ref=None) -> np.ndarray:
        """``e = s - s_ref`` (eq. 23); ``s_ref`` defaults to 0 (C = C*).

        Parameters
        ----------
        s_ref : array_like, shape (6,), optional
            Reference feature ``[t (m), thetau (rad)]``; None (default) is the zero reference
            of the paper's PBVS task, reached when the camera is at the desired pose.

        Returns
        -------
        ndarray, shape (6,)
            The error ``[c*t_c - t_ref, thetau - thetau_ref]`` (a new array).

        Raises
        ------
        ParameterError
            If ``s_ref`` is not a finite vector of length 6.
        """
        return self.s.copy() if s_ref is None else self.s - as_vector("s_ref", s_ref, 6)

    def interaction(self) -> np.ndarray:
        """Interaction matrix ``L_s`` (6x6) for a camera twist expressed in C."""
        L = np.zeros((6, 6))
        L[:3, :3] = self.csMc[:3, :3]
        L[3:, 3:] = interaction_thetau(self.s[3:])
        return L


class PBVSTask:
    """Eye-in-hand PBVS task: a robot, the camera mounting ``cMe`` and the feature of eq. 58.

    Parameters
    ----------
    robot : object
        Anything with ``fkine(q)`` (``F_M_E``) and ``jacobe(q)`` (``eJe``), e.g. a
        :class:`~smcvs.robot.dh.DHRobot`.
    cMe : ndarray (4, 4)
        Pose of the end effector in the camera frame (Sec. 9.1 i, 11.1 iv).
    """

    def __init__(self, robot, cMe=None):
        self.robot = robot
        self.cMe = np.eye(4) if cMe is None else as_transform("cMe", cMe)
        self.eMc = inv(self.cMe)
        self.cVe = twist_transform(self.cMe)

    def camera_pose(self, q) -> np.ndarray:
        """``F_M_C = F_M_E(q) eMc``.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint positions (rad).

        Returns
        -------
        ndarray, shape (4, 4)
            Pose of the camera frame C in the robot base/world frame F.
        """
        return self.robot.fkine(q) @ self.eMc

    def feature(self, q, fMcs) -> FeaturePBVS:
        """The feature at ``q`` for the desired camera pose ``F_M_C*``.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint positions (rad).
        fMcs : ndarray, shape (4, 4)
            Desired camera pose ``F_M_C*`` in the base/world frame F.

        Returns
        -------
        FeaturePBVS
            The feature of ``C*_M_C = inv(F_M_C*) F_M_C(q)`` (eq. 58).
        """
        return self.feature_from_poses(self.camera_pose(q), fMcs)

    @staticmethod
    def feature_from_poses(fMc, fMcs) -> FeaturePBVS:
        """The feature of a camera at ``F_M_C`` for the desired camera pose ``F_M_C*``.

        Parameters
        ----------
        fMc : ndarray, shape (4, 4)
            Current camera pose ``F_M_C`` in the base/world frame F.
        fMcs : ndarray, shape (4, 4)
            Desired camera pose ``F_M_C*`` in F.

        Returns
        -------
        FeaturePBVS
            The feature of ``C*_M_C = inv(F_M_C*) F_M_C`` (eq. 58); the poses are not
            validated.
        """
        return FeaturePBVS(inv(fMcs) @ fMc, check=False)

    def jacobian(self, q, fMcs=None, feature: FeaturePBVS | None = None) -> np.ndarray:
        """``J_s = L_s cVe eJe(q)`` (eq. 3); ``L_s`` from ``feature`` if given, else from ``q``.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint positions (rad) at which ``eJe`` is evaluated.
        fMcs : ndarray, shape (4, 4), optional
            Desired camera pose ``F_M_C*`` in F; needed only when ``feature`` is None, to
            build the feature at ``q``.
        feature : FeaturePBVS, optional
            Feature whose interaction matrix ``L_s`` is used (e.g. the one already computed at
            ``q``, or a measured one); default: :meth:`feature` at ``(q, fMcs)``.

        Returns
        -------
        ndarray, shape (6, n)
            ``J_s``, mapping joint velocities (rad/s) to ``s'`` (m/s and rad/s).
        """
        if feature is None:
            feature = self.feature(q, fMcs)
        return feature.interaction() @ self.cVe @ self.robot.jacobe(q)

    def jdot_qdot(self, q, qd, fMcs, h: float = 1e-6) -> np.ndarray:
        """``J_s' q'`` along the joint motion with the target frozen (eq. 4).

        Central difference of the analytic ``J_s`` along ``q'`` (step ``h`` in joint space,
        truncation error O(h^2)).

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint positions (rad).
        qd : array_like, shape (n,)
            Joint velocities ``q'`` (rad/s): the direction of the difference.
        fMcs : ndarray, shape (4, 4)
            Desired camera pose ``F_M_C*`` in F, held fixed (target frozen).
        h : float, optional
            Length (rad) of the joint-space step ``q +- h q'/|q'|``, default 1e-6.

        Returns
        -------
        ndarray, shape (6,)
            ``J_s' q'`` (m/s^2 and rad/s^2); zeros when ``q' = 0``.
        """
        if not np.any(np.asarray(qd, dtype=float)):
            return np.zeros(6)
        return jacobian_rate(lambda x: self.jacobian(x, fMcs), q, qd, h)
