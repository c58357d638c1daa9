"""Eye-to-hand configuration: a static camera observing markers carried by the end effector.

The paper's experiments are eye-in-hand, but the method applies unchanged to a static camera
(Sec. 2, Fig. 1: frame C then replaced by the static camera frame; Sec. 8). Only the feature
Jacobian of eq. (3) changes. With the camera still and the target moving with the robot, the
camera's motion *relative to the target* is minus the target's motion, so
(Chaumette & Hutchinson 2007, Part II, Sec. "Eye-in-hand and eye-to-hand")

    J_s = -L_s  cV_F  J_O(q),

where ``L_s`` is the interaction matrix of any feature (PBVS or points) for a camera twist in C,
``cV_F`` is the twist transform from the world/base frame F to the static camera, and ``J_O`` is
the spatial Jacobian of the marker frame O in F (the twist referred to F's origin). ``J_O`` is
obtained from ``jacob0`` of the marker frame (velocity of O's origin) by moving the reference
point to F's origin: ``J_O = [[I, [F_p_O]x], [0, I]] jacob0_O``.

Features are formed from ``cMo``, the marker frame seen by the static camera:
``FeaturePoints.from_pose(target.points, cMo)`` for IBVS, or
``FeaturePBVS(cdMo @ inv(cMo))`` for PBVS, where ``cdMo`` is the desired ``cMo`` (the object
frame plays the role of the fixed frame and ``C*_M_C = c*M_o oM_c``).
"""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix, as_transform
from ..errors import ParameterError
from ..spatial import inv, skew, transform, twist_transform

__all__ = ["EyeToHand"]


class EyeToHand:
    """A robot carrying the target, watched by a static camera.

    Parameters
    ----------
    robot : object
        Anything with ``fkine(q)`` (``F_M_E``) and ``jacob0(q)`` (6xn, rows ``[v; w]``, ``v`` the
        velocity of E's origin), e.g. ``smcvs.KukaKR6R900()``.
    fMc : ndarray, shape (4, 4)
        Pose of the static camera in the world/base frame F.
    eMo : ndarray, shape (4, 4), optional
        Pose of the marker (object) frame O in the end-effector frame E; identity by default.

    Examples
    --------
    >>> import smcvs
    >>> from smcvs.spatial import pose_to_matrix
    >>> from smcvs.vision.ibvs import FeaturePoints
    >>> from smcvs.vision.markers import MarkerTarget
    >>> eth = EyeToHand(smcvs.KukaKR6R900(), pose_to_matrix([0.652, 0, 0.13, 0, 0, 0]))
    >>> q = [0, 0.17, -1.22, 0, -0.52, -1.57]
    >>> f = FeaturePoints.from_pose(MarkerTarget(0.1).points, eth.cMo(q))
    >>> eth.jacobian(f, q).shape
    (8, 6)
    """

    def __init__(self, robot, fMc, eMo=None):
        for attr in ("fkine", "jacob0"):
            if not callable(getattr(robot, attr, None)):
                raise ParameterError("robot", robot, f"must provide {attr}(q)")
        self.robot = robot
        self.fMc = as_transform("fMc", fMc)
        self.eMo = np.eye(4) if eMo is None else as_transform("eMo", eMo)
        self.cMf = inv(self.fMc)
        self.cVf = twist_transform(self.cMf)

    def fMo(self, q) -> np.ndarray:
        """Pose of the marker frame in F, ``F_M_E(q) eMo``.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint positions (rad).

        Returns
        -------
        ndarray, shape (4, 4)
            Pose of the marker (object) frame O in the world/base frame F.
        """
        return self.robot.fkine(q) @ self.eMo

    def cMo(self, q) -> np.ndarray:
        """Pose of the marker frame in the static camera, ``cMf F_M_E(q) eMo``.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint positions (rad).

        Returns
        -------
        ndarray, shape (4, 4)
            Pose of the marker frame O in the static camera frame C: what the camera sees,
            and what the features are built from.
        """
        return self.cMf @ self.fMo(q)

    def jacob0_marker(self, q) -> np.ndarray:
        """``jacob0`` of the marker frame O (6xn): velocity of O's origin and angular velocity, in F.

        From the flange's: ``v_O = v_E + w x (p_O - p_E)``.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint positions (rad).

        Returns
        -------
        ndarray, shape (6, n)
            Rows ``[v_O; w]`` (m/s and rad/s per rad/s of joint velocity), both expressed in F.
        """
        J = np.array(self.robot.jacob0(q), dtype=float)
        fMe = self.robot.fkine(q)
        lever = fMe[:3, :3] @ self.eMo[:3, 3]  # p_O - p_E in F
        J[:3] -= skew(lever) @ J[3:]
        return J

    def twist_jacobian(self, q) -> np.ndarray:
        """Jacobian (6xn) of the camera twist relative to the target, expressed in C.

        ``-cV_F [[I, [F_p_O]x], [0, I]] jacob0_O(q)``: multiplied by ``q'`` it gives the twist
        that an eye-in-hand camera would need to see the same image motion; hence any
        interaction matrix applies to it unchanged.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint positions (rad).

        Returns
        -------
        ndarray, shape (6, n)
            Rows ``[v; w]`` of the camera twist relative to the target, in C.
        """
        J0 = self.jacob0_marker(q)
        p_o = self.fMo(q)[:3, 3]
        return -self.cVf @ twist_transform(transform(t=p_o)) @ J0

    def jacobian(self, feature, q) -> np.ndarray:
        """Feature Jacobian ``J_s = -L_s cV_F J_O(q)`` (eq. 3 for a static camera).

        Parameters
        ----------
        feature : object with ``interaction()``, or ndarray (m, 6)
            The feature at ``q`` (built from :meth:`cMo`), or its interaction matrix ``L_s``.
        q : array_like, shape (n,)
            Joint positions (rad).

        Returns
        -------
        ndarray, shape (m, n)
            ``J_s``, mapping joint velocities to the feature rate ``s'``.

        Raises
        ------
        ParameterError
            If ``L_s`` is not a finite matrix with 6 columns.
        """
        L = feature.interaction() if hasattr(feature, "interaction") else feature
        L = as_matrix("L_s", L, (None, 6))
        return L @ self.twist_jacobian(q)
