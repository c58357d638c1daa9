"""The true task seen by the simulator: error, Jacobian and their time derivatives.

The visual feature is ``s = l(q, t)`` (eq. 1). Along a joint trajectory,

    e'  = J_s q' + de/dt                                  (eq. 2)
    e'' = J_s q'' + J_s' q' + de'/dt                      (eq. 4)

where ``J_s' q'`` is taken with the target frozen and ``de'/dt`` gathers every term due to the
target motion (``2 l_qt q' + l_tt``). ``J_s`` is analytic (eq. 3); the target partials are
central differences in time of the exact ``l(q, t)``, and ``J_s' q'`` a central difference of
``J_s`` along ``q'``. Static targets skip the time partials (they are exactly zero).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..spatial import inv

__all__ = ["TaskOracle", "TaskState"]


@dataclass
class TaskState:
    """Exact task quantities at one instant.

    Parameters
    ----------
    feature : FeaturePBVS
        The true feature ``s`` at ``(q, t)`` (eq. 58).
    e : ndarray, shape (m,)
        Task error ``s - s_ref`` (eq. 23).
    J : ndarray, shape (m, n)
        Analytic ``J_s = L_s cVe eJe(q)`` (eq. 3).
    e_dot : ndarray, shape (m,)
        ``e' = J_s q' + de/dt`` (eq. 2).
    e_ddot : ndarray, shape (m,)
        ``e'' = J_s q'' + J_s' q' + de'/dt`` (eq. 4); NaN when the second-order terms were
        not computed.
    de_dt : ndarray, shape (m,)
        Partial ``de/dt`` due to the target motion (zeros for a still target).
    dde_dt : ndarray, shape (m,)
        ``de'/dt = 2 l_qt q' + l_tt``, every second-order term due to the target motion
        (zeros for a still target, NaN when not computed).
    Jdot_qdot : ndarray, shape (m,)
        ``J_s' q'`` with the target frozen (NaN when not computed).
    fMc : ndarray, shape (4, 4)
        True camera pose ``F_M_C(q)``.
    """

    feature: object
    e: np.ndarray
    J: np.ndarray
    e_dot: np.ndarray
    e_ddot: np.ndarray
    de_dt: np.ndarray
    dde_dt: np.ndarray
    Jdot_qdot: np.ndarray
    fMc: np.ndarray


class TaskOracle:
    """Exact evaluation of an eye-in-hand task against a (possibly moving) target.

    Parameters
    ----------
    task : smcvs.vision.PBVSTask
        The true robot and camera mounting.
    target : object
        ``pose(t) -> F_M_O`` and ``moving``.
    csMo : ndarray (4, 4), optional
        Desired pose of the object in the desired camera frame (Sec. 10.1 iii); the desired
        camera pose is ``F_M_C*(t) = F_M_O(t) inv(C*_M_O)``. Default: identity.
    h_t : float, optional
        Time step of the central differences in t (s), default 1e-4.
    """

    def __init__(self, task, target, csMo=None, h_t: float = 1e-4):
        self.task = task
        self.target = target
        self.csMo = np.eye(4) if csMo is None else np.asarray(csMo, dtype=float)
        self.oMcs = inv(self.csMo)
        self.h_t = h_t

    def desired_pose(self, t: float) -> np.ndarray:
        """``F_M_C*(t)``.

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        ndarray, shape (4, 4)
            Desired camera pose in F, ``F_M_O(t) inv(C*_M_O)``.
        """
        return self.target.pose(t) @ self.oMcs

    def evaluate(self, q, qd, qdd, t: float, second_order: bool = True) -> TaskState:
        """Exact ``e, J_s, e', e''`` and target partials at ``(q, q', q'', t)``.

        ``e' = J_s q' + de/dt`` (eq. 2; eq. 24 as the derivative of ``phi_v = e``) and
        ``e'' = J_s q'' + J_s' q' + de'/dt`` (eq. 4).

        With ``second_order=False`` the second-order terms (``e''``, ``J_s' q'``, ``de'/dt``)
        are left as NaN, which saves three Jacobian evaluations per call.

        Parameters
        ----------
        q : array_like, shape (n,)
            True joint positions (rad).
        qd : array_like, shape (n,)
            True joint velocities (rad/s).
        qdd : array_like, shape (n,)
            True joint accelerations (rad/s^2); they enter only ``e''``.
        t : float
            Time (s).
        second_order : bool, optional
            Compute the second-order terms (default True); the velocity laws do not need
            them.

        Returns
        -------
        TaskState
            The exact task quantities at that instant (eqs. 2-4).
        """
        task = self.task
        fMcs = self.desired_pose(t)
        fMc = task.camera_pose(q)
        feat = task.feature_from_poses(fMc, fMcs)
        e = feat.error()
        J = task.jacobian(q, feature=feat)
        nan = np.full_like(e, np.nan)
        jdq = task.jdot_qdot(q, qd, fMcs) if second_order else nan
        if self.target.moving:
            h = self.h_t
            fp, fm = self.desired_pose(t + h), self.desired_pose(t - h)
            sp, sm = task.feature(q, fp).s, task.feature(q, fm).s
            de_dt = (sp - sm) / (2 * h)
            if second_order:
                l_tt = (sp - 2 * feat.s + sm) / (h * h)
                l_qt_qd = (task.jacobian(q, fp) - task.jacobian(q, fm)) @ qd / (2 * h)
                dde_dt = 2.0 * l_qt_qd + l_tt
            else:
                dde_dt = nan
        else:
            de_dt = np.zeros_like(e)
            dde_dt = np.zeros_like(e)
        e_dot = J @ qd + de_dt
        e_ddot = J @ qdd + jdq + dde_dt
        return TaskState(feat, e, J, e_dot, e_ddot, de_dt, dde_dt, jdq, fMc)
