"""Robust inverse dynamics of a manipulator by sliding mode (Lecture 6, "Robust Inverse Dynamics
over Mechanical System via Sliding Mode Control").

``s = q~' + Lambda q~``, ``v = q_d'' + Lambda q~' + v_s`` with ``v_s = rho s/||s||`` (or its
epsilon-smoothed form), ``u = M^(q) v + nle^(q, q')``; and the gain the sliding condition needs
along a run. The model and the plant are duck-typed (``M(q)``, ``nle(q, qd)``; the plant's
``arm`` and ``delta(t)``): the law never knows about the simulator.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .. import _validate as v
from ..errors import ParameterError

__all__ = ["robust_inverse_dynamics", "RobustInverseDynamics", "sliding_requirement"]


def robust_inverse_dynamics(model, q, qd, q_d, qd_d, qdd_d, Lambda, rho: float,
                            epsilon: float = 0.0, K=None):
    """Robust inverse-dynamics torque (lecture, "Robust Controller" and its smoothed form).

    ::

        q~ = q_d - q,  s = q~' + Lambda q~
        v  = q_d'' + Lambda q~' + v_s,   v_s = rho s/||s||   (||s|| > epsilon)
                                         v_s = rho s/epsilon (||s|| <= epsilon)
        u  = M^(q) v + nle^(q, q')

    ``epsilon = 0`` gives the discontinuous law. ``K`` (not in the lecture) adds a linear term
    ``K s`` to v_s; ``rho = 0, K = Lambda`` is computed torque with Kp = Lambda^2, Kd = 2 Lambda,
    used as a baseline. The lecture writes
    ``v_s = (k/sigma_max) M^-1 s/||s||`` and then ``= rho s/||s||``; the scalar ``rho`` form
    (the boxed controller) is used. With B = M^-1 M^ and w = (I - B) v_n - M^-1 (nle^ - nle -
    delta), the sliding condition ``s^T s' <= -eta ||s||`` holds when
    ``rho * lambda_min(sym B) >= ||w|| + eta`` (see :func:`sliding_requirement`).

    Parameters
    ----------
    model : object
        The controller's model, with ``M(q)`` and ``nle(q, qd)``.
    q, qd : ndarray, shape (n,)
        Measured joint positions and velocities.
    q_d, qd_d, qdd_d : ndarray, shape (n,)
        Desired position, velocity, acceleration.
    Lambda : ndarray, shape (n, n)
        Positive-definite surface matrix.
    rho : float
        Robust gain (rad/s^2), >= 0 (0 is plain inverse dynamics with a PD-like outer loop).
    epsilon : float, optional
        Boundary-layer radius on ``||s||`` (rad/s), >= 0.
    K : ndarray, shape (n, n), optional
        Linear gain on s (1/s); none by default.

    Returns
    -------
    u : ndarray, shape (n,)
        Joint torques.
    s : ndarray, shape (n,)
        Sliding variable.
    v_s : ndarray, shape (n,)
        Robust term.
    """
    e, de = q_d - q, qd_d - qd
    s = de + Lambda @ e
    v_n = qdd_d + Lambda @ de
    ns = float(np.linalg.norm(s))
    if epsilon > 0.0 and ns <= epsilon:
        v_s = rho * s / epsilon
    elif ns > 0.0:
        v_s = rho * s / ns
    else:
        v_s = np.zeros_like(s)
    if K is not None:
        v_s = v_s + K @ s
    u = model.M(q) @ (v_n + v_s) + model.nle(q, qd)
    return u, s, v_s



def _pd_matrix(name: str, value) -> np.ndarray:
    """A positive-definite matrix from a matrix or a vector (the diagonal)."""
    arr = np.asarray(value, dtype=float)
    arr = np.diag(v.as_vector(name, arr)) if arr.ndim == 1 else v.as_matrix(name, arr,
                                                                              (None, None))
    if arr.shape[0] != arr.shape[1] or np.min(np.linalg.eigvalsh(0.5 * (arr + arr.T))) <= 0:
        raise ParameterError(name, arr, "must be a square positive-definite matrix")
    return arr



class RobustInverseDynamics:
    """Controller ``control(x, t)`` wrapping :func:`robust_inverse_dynamics` for a trajectory.

    Parameters
    ----------
    model : object
        The controller's dynamics model (``M(q)``, ``nle(q, qd)``); any number of joints.
    trajectory : callable
        ``t -> (q_d, qd_d, qdd_d)``.
    Lambda : array_like, shape (n, n) or (n,)
        Surface matrix (a vector means a diagonal); must be positive definite.
    rho : float
        Robust gain, >= 0.
    epsilon : float, optional
        Boundary-layer radius, >= 0 (0: discontinuous law).
    K : array_like, shape (n, n) or (n,), optional
        Linear gain on s (not in the lecture; for a computed-torque baseline).
    """

    def __init__(self, model, trajectory: Callable, Lambda, rho: float, epsilon: float = 0.0,
                 K=None):
        self.model, self.trajectory = model, trajectory
        self.Lambda = _pd_matrix("Lambda", Lambda)
        self.K = None if K is None else _pd_matrix("K", K)
        self.rho = v.nonnegative("rho", rho)
        self.epsilon = v.nonnegative("epsilon", epsilon)

    def terms(self, x, t):
        """``(u, s, v_s)`` at state ``x = [q, q']`` and time ``t``.

        Parameters
        ----------
        x : ndarray, shape (2 n,)
            Joint positions (rad) followed by joint velocities (rad/s).
        t : float
            Time (s) at which the desired trajectory is taken.

        Returns
        -------
        u : ndarray, shape (n,)
            Joint torques (N m).
        s : ndarray, shape (n,)
            Sliding variable s = q~' + Lambda q~ (rad/s).
        v_s : ndarray, shape (n,)
            Robust term (rad/s^2).
        """
        n = x.size // 2
        q_d, qd_d, qdd_d = self.trajectory(t)
        return robust_inverse_dynamics(self.model, x[:n], x[n:], q_d, qd_d, qdd_d,
                                       self.Lambda, self.rho, self.epsilon, self.K)

    def __call__(self, x, t):
        return self.terms(x, t)[0]



def sliding_requirement(plant, controller: "RobustInverseDynamics", x, t,
                        eta: float):
    """Gain the sliding condition needs at each sample, ``(||w|| + eta) / lambda_min(sym B)``.

    With B = M^-1 M^, v_n = q_d'' + Lambda q~' and w = (I - B) v_n - M^-1 (nle^ - nle - delta),
    s' = w - B v_s (lecture, "Sliding condition"), so ``rho * lambda_min(sym B) >= ||w|| + eta``
    guarantees ``s^T s' <= -eta ||s||`` outside the boundary layer.

    Parameters
    ----------
    plant : smcvs.sim.manipulator.ManipulatorPlant
        The true plant: its ``arm`` gives M and nle, its ``delta(t)`` the disturbance.
    controller : RobustInverseDynamics
        The controller: its ``model`` gives M^ and nle^, with its ``trajectory`` and
        ``Lambda``.
    x : ndarray, shape (N, 2 n)
        States ``[q, q']`` at the samples (rad, rad/s).
    t : array_like, shape (N,)
        Sample times (s).
    eta : float
        Reaching rate eta > 0 of the condition ``s^T s' <= -eta ||s||``.

    Returns
    -------
    rho_req : ndarray, shape (N,)
        The gain rho needed at each sample (rad/s^2); inf where sym B is not positive
        definite.
    w_norm : ndarray, shape (N,)
        ``||w||`` at each sample.
    lam_min_B : ndarray, shape (N,)
        Smallest eigenvalue of sym B = (B + B^T)/2 at each sample.
    """
    n = x.shape[1] // 2
    rho_req, w_norm, lam_b = (np.empty(len(t)) for _ in range(3))
    for j, (xj, tj) in enumerate(zip(x, t)):
        q, qd = xj[:n], xj[n:]
        q_d, qd_d, qdd_d = controller.trajectory(tj)
        v_n = qdd_d + controller.Lambda @ (qd_d - qd)
        M = plant.arm.M(q)
        B = np.linalg.solve(M, controller.model.M(q))
        f = np.linalg.solve(M, controller.model.nle(q, qd) - plant.arm.nle(q, qd)
                            - plant.delta(tj))
        w = (np.eye(n) - B) @ v_n - f
        w_norm[j] = np.linalg.norm(w)
        lam_b[j] = np.min(np.linalg.eigvalsh(0.5 * (B + B.T)))
        rho_req[j] = (w_norm[j] + eta) / lam_b[j] if lam_b[j] > 0 else np.inf
    return rho_req, w_norm, lam_b

