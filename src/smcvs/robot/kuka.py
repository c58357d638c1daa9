"""The KUKA KR6 R900 sixx (Agilus) of the paper: Table I with the conventions of docs/conventions.md sec. 4.

* Standard DH, Table I; joint offsets ``theta = q + [0, pi, -pi/2, 0, 0, 0]``.
* Ceiling mounting: ``F_M_0 = Trans(0, 0, 1.415 m)`` with no rotation (F is z-up).
* The flange (and the camera when ``cMe = I``) is DH frame 6.
* Joint limits and speeds of the real arm (manufacturer data, as in ROS-Industrial's
  kr6r900sixx description), expressed in the convention of ``q``: with these offsets ``q``
  equals KUKA's A1..A6 at the home posture (A2 = -90 deg, A3 = +90 deg). The axis signs
  against a real controller are not established by the paper: check them before driving an arm.
"""

from __future__ import annotations

import math

import numpy as np

from .dh import DHRobot

__all__ = ["KukaKR6R900", "DH_D", "DH_A", "DH_ALPHA", "DH_OFFSET", "BASE_HEIGHT",
           "QLIM_DEG", "QD_MAX_DEG"]

#: Table I of the paper (m, m, rad).
DH_D = np.array([-0.400, 0.0, 0.0, -0.420, 0.0, -0.080])
DH_A = np.array([0.025, -0.455, -0.035, 0.0, 0.0, 0.0])
DH_ALPHA = np.array([math.pi / 2, 0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, math.pi])
#: Joint offsets (docs/conventions.md sec. 4).
DH_OFFSET = np.array([0.0, math.pi, -math.pi / 2, 0.0, 0.0, 0.0])
#: Height of the ceiling above the world frame F (m).
BASE_HEIGHT = 1.415
#: Joint limits A1..A6 (deg), lower and upper.
QLIM_DEG = np.array([[-170.0, -190.0, -120.0, -185.0, -120.0, -350.0],
                     [170.0, 45.0, 156.0, 185.0, 120.0, 350.0]])
#: Maximum joint speeds A1..A6 (deg/s).
QD_MAX_DEG = np.array([360.0, 300.0, 360.0, 381.0, 388.0, 615.0])


def KukaKR6R900(d=None, a=None) -> DHRobot:
    """The KR6 R900 sixx model of the paper (optionally with other link lengths ``d``, ``a``).

    Parameters
    ----------
    d : array_like, shape (6,), optional
        DH offsets ``d_i`` (m); default Table I (``DH_D``). Pass perturbed values to model
        DH errors (eq. 63).
    a : array_like, shape (6,), optional
        DH lengths ``a_i`` (m); default Table I (``DH_A``).

    Returns
    -------
    DHRobot
        Table I with the joint offsets ``[0, pi, -pi/2, 0, 0, 0]``, the ceiling base
        ``F_M_0 = Trans(0, 0, 1.415 m)``, ``tool = I`` (the flange is DH frame 6) and the
        arm's joint and speed limits in rad and rad/s.

    Examples
    --------
    >>> import smcvs
    >>> robot = smcvs.KukaKR6R900()
    >>> robot.fkine([0, -0.82, 0.79, -0.35, -1.57, -2.09]).shape
    (4, 4)
    """
    base = np.eye(4)
    base[2, 3] = BASE_HEIGHT
    return DHRobot(d=DH_D.copy() if d is None else d, a=DH_A.copy() if a is None else a,
                   alpha=DH_ALPHA.copy(), offset=DH_OFFSET.copy(), base=base,
                   qlim=np.deg2rad(QLIM_DEG), qd_max=np.deg2rad(QD_MAX_DEG),
                   name="KUKA KR6 R900 sixx")
