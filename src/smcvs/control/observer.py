"""A Kalman observer of the visual error with the measured joints as its input (beyond the paper).

The estimators of :mod:`smcvs.control.estimators` filter and differentiate the pose signal
alone; :class:`~smcvs.control.estimators.ModelBasedDerivative` takes ``e'`` from the joints
(``J_s q'``, eq. 2) but keeps the image's noise in ``e`` itself, where ``phi_a = e + Ka e'``
(eq. 29) passes it to the law unattenuated. The joints are measured far more precisely than the
pose and the robot's own motion moves ``e`` by ``J_s dq`` (eq. 2): an observer that predicts
``e`` from the joints' displacement and corrects it by the image averages the pose noise over
many frames without lagging behind the robot's motion (the complementary-filter idea of the
Kalman-filtered PBVS of Wilson, Hulls & Bell 1996, IEEE Trans. Robot. Autom. 12(5), 684-696,
with the robot's velocity as a known input instead of a motion model of the camera).

Model, one filter per component ``i`` of ``e`` (``tau_k = t_k - t_{k-1}``, ``dq_k = q_k -
q_{k-1}`` the joints' displacement between the two samples, ``J_s`` the controller's Jacobian at
the sample; with ``moving=True`` the state also holds the target's part ``d = de/dt`` of eq. 44
and its rate ``d'``, a constant-acceleration model that follows a target moving on a curve
without a steady lag: on the surface ``phi_a = e + Ka e'`` a lag ``delta`` of ``d`` leaves a
tracking error ``Ka delta``)::

    e_k  = e_{k-1} + (J_s dq_k)_i + tau d_{k-1} + tau^2/2 d'_{k-1} + w_e,  E w_e^2 = q_e tau
    d_k  = d_{k-1} + tau d'_{k-1},   d'_k = d'_{k-1}      (+ white jerk of density q_d:  (O1)
    Q_d = q_d [[tau^5/20, tau^4/8, tau^3/6], [tau^4/8, tau^3/3, tau^2/2], [tau^3/6, tau^2/2, tau]],
    Bar-Shalom, Li & Kirubarajan 2001, Sec. 6.2.3)
    y_k  = e_k + v,  E v^2 = r_i^2

the standard Kalman predict / update (the state ``e`` alone for a still target). Outputs::

    e_hat = e_k|k,   e'_hat = (J_s q'_k)_i + d_k|k (eq. 2 with eq. 44's estimate),
    e''_hat = J_s q''_k + J_s' q'_k  with the joints' accelerations, else the backward
    difference of e'_hat                                                                (O2)

Correlated noise (``R``, eq. O4): the components of a planar target's pose error are not
independent. IPPE trades a lateral translation for a tilt (the square's image moves the same
either way), so on the Sec. 11 twin ``e_x`` and ``e_theta_y``, ``e_y`` and ``e_theta_x`` are
correlated at -/+0.9996 and their well-measured combinations have a noise 40 times below each
component's (:data:`smcvs.scenarios.observer_noise.OBSERVER_POSE_COVARIANCE`). Given the full
covariance ``R = W^T diag(lam) W`` (``W`` orthogonal, its rows the eigenvectors), the filter
runs eq. O1 per component on ``z = W e`` with the variances ``lam``::

    z = W e,  (J_s dq)_z = W J_s dq,  E v_z^2 = lam;   e_hat = W^T z_hat,  d = W^T d_z   (O4)

which is the exact Kalman filter of the correlated measurement, because eq. O1's ``F``,
``Q`` and initial ``P`` (``R`` for ``e``, ``p_d0`` for ``d`` and ``d'``) are the same for
every component and an orthogonal ``W`` leaves them so. The target's motion appears mostly in
the well-measured combinations, so ``d`` is learnt several times faster: on the tracking twin
(0.25 px, seeds 0-23, ``ista-acc-pinv``) the largest true ``e_T,i`` falls from 7.8 to 4.5 mm
(median; 10.2 to 6.0 mm worst) and the three Sec. 11 claims hold on 24 of 24 seeds instead of
21.

The error of the model (the Jacobian's, the joints' small noise, the feature frozen in
``L_s`` over a step) enters through ``q_e``; a Jacobian error proportional to the robot's
velocity is absorbed by ``d`` on a moving target.

Latency compensation (``predict=True``, :meth:`JointKalmanObserver.predict`): the estimate
above is that of the image's instant ``t_k``; the controller acts ``s = t - t_k`` later (the
processing delay of Sec. 11.1 ii, plus the control steps between two images). Eq. O1's
prediction carries it to the control instant ``t`` by the joints measured *then*
(``q(t)``, ``q'(t)``, ``J_s`` at ``q(t)``), without a correction::

    e_hat(t)  = e_k|k + J_s (q(t) - q_k) + s d_k|k + s^2/2 d'_k|k,
    e'_hat(t) = J_s q'(t) + d_k|k + s d'_k|k,     e''_hat(t) = e''_hat of eq. O2       (O3)

(the ``d`` terms with ``moving=True`` only): on a still target it is exact to first order in
the joints' displacement ``q(t) - q_k`` (eq. 2), the standard latency compensation of a
delayed measurement by a known input. It leaves the filter's state alone: the next image
updates from ``e_k|k`` as before.

Measured on the Sec. 11 twin (0.25 px, seeds 0-7, the compiled twin; median [min, max] of
seeds 0-2 / 3-7), eq. O3 against the image instant's estimate: on the positioning twin the
TV ratio of ``smc-acc-pinv`` over ``ista-acc-pinv`` goes from x4.3 to x37.3 [35.0, 37.6] /
x36.7 [36.2, 38.5] (ista's TV 0.28 -> 0.065 /s: its deadbeat inner band no longer acts on a
sample one delay old; the sign law's TV doubles, 1.2 -> 2.4 /s, as it now sees the current
``phi``), at an e_T ratio of 0.23 / 0.15; on the tracking twin x1.4 -> x2.4 (the noise of
``d`` dominates there). No configuration loses a seed of the paper's three Sec. 11 claims
(``smcvs.study.beyond.all_three``): smc-acc-pinv 0 -> 1 of 8, sta- and ista-acc-pinv 8 -> 8,
qc2-acc-pinv 0 -> 0 (positioning 2 -> 4, the Jacobian-error task 0 -> 0).
"""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix, as_vector, nonnegative, positive
from ..errors import ParameterError

__all__ = ["JointKalmanObserver"]


class JointKalmanObserver:
    """The Kalman observer of eqs. O1-O4: ``e`` predicted from the joints, corrected by the image.

    Parameters
    ----------
    ts : float
        Nominal sampling step (s, > 0), the step of the first sample.
    r : float or array_like, shape (m,), optional
        Standard deviation of the measured ``e``'s noise, per component or one for all (units
        of ``e``: m and rad; > 0); independent components. Give ``r`` or ``R``.
    q_e : float
        Spectral density of the model error ``w_e`` of eq. O1 ((units of e)^2 / s, >= 0).
    q_d : float
        Spectral density of the white jerk of the target's part of ``e`` ((units of e / s^3)^2
        s, >= 0); used with ``moving=True``.
    moving : bool, optional
        Estimate the target's part ``d`` of ``e'`` (tracking); default False (a still target,
        ``d = 0``).
    p_d0 : float, optional
        Initial variance of ``d`` ((units of e / s)^2, > 0; that of ``d'`` is ``p_d0`` per
        s^2); default 1e-4.
    predict : bool, optional
        Latency compensation (eq. O3): the loops that use the observer (the multi-rate loop,
        the compiled twin, the real-arm servo) ask :meth:`predict` for ``e``, ``e'`` at the
        control instant instead of taking the image instant's :meth:`update`; default True
        (False: the estimate of the image's instant, as before eq. O3).
    R : array_like, shape (m, m), optional
        The full covariance of the measured ``e``'s noise (symmetric positive definite; units
        of ``e`` squared), instead of ``r``: correlated components, as a planar target's pose
        is (eq. O4).

    Raises
    ------
    smcvs.errors.ParameterError
        When a value is not finite or out of range, or ``moving`` or ``predict`` is not a
        bool.
    """

    def __init__(self, ts: float, r=None, q_e: float = None, q_d: float = 0.0,
                 moving: bool = False, p_d0: float = 1e-4, predict: bool = True, R=None):
        self.ts = positive("ts", ts)
        if (r is None) == (R is None):
            raise ParameterError("r", r, "give the noise as r (standard deviations) or as R "
                                 "(a covariance matrix), one of the two")
        if q_e is None:
            raise ParameterError("q_e", None, "is required by the joint Kalman observer")
        self.R = self.W = None
        if R is not None:  # eq. O4: filter in the eigenbasis of R
            R = as_matrix("R", R, (None, None))
            if R.shape[0] != R.shape[1] or not np.allclose(R, R.T, rtol=0.0,
                                                           atol=1e-12 * np.abs(R).max()):
                raise ParameterError("R", R.tolist(), "must be a symmetric square matrix")
            lam, V = np.linalg.eigh(0.5 * (R + R.T))
            if lam[0] <= 0.0:
                raise ParameterError("R", R.tolist(), f"must be positive definite (smallest "
                                     f"eigenvalue {lam[0]:.3g})")
            self.R, self.W, r_arr = R, np.ascontiguousarray(V.T), np.sqrt(lam)
        else:
            r_arr = np.atleast_1d(np.asarray(r, dtype=float))
            if r_arr.ndim != 1 or not np.all(np.isfinite(r_arr)) or np.any(r_arr <= 0):
                raise ParameterError("r", r, "must be a finite number > 0 or a vector of them")
        self.r = r_arr
        self.q_e = nonnegative("q_e", q_e)
        self.q_d = nonnegative("q_d", q_d)
        self.p_d0 = positive("p_d0", p_d0)
        if not isinstance(moving, bool):
            raise ParameterError("moving", moving, "must be true or false")
        self.moving = moving
        if not isinstance(predict, bool):
            raise ParameterError("predict", predict, "must be true or false")
        self.predict_to_control = predict
        self.reset()

    def reset(self):
        """Forget the state: the next sample starts the filter."""
        self.x = None          # (m, ns): e (, d, d') per component
        self.P = None          # (m, ns, ns)
        self._t = self._q = self._ed = self._edd = None

    def _r2(self, m: int) -> np.ndarray:
        if self.W is not None:
            if self.W.shape[0] != m:
                raise ParameterError("R", self.R.tolist(), f"must be {m} x {m}")
            return self.r ** 2
        if self.r.size not in (1, m):
            raise ParameterError("r", self.r.tolist(), f"must have 1 or {m} components")
        return np.broadcast_to(self.r ** 2, (m,))

    def _in(self, v: np.ndarray) -> np.ndarray:
        """``e``-space to the filter's coordinates (``W v`` with ``R``, eq. O4)."""
        return v if self.W is None else self.W @ v

    def _out(self, v: np.ndarray) -> np.ndarray:
        """The filter's coordinates to ``e``-space (``W^T v``)."""
        return v if self.W is None else self.W.T @ v

    def update(self, x, t=None, J=None, q=None, q_dot=None, q_ddot=None, Jdot_qdot=None):
        """``(e_hat, e_dot, e_ddot)`` from the sample ``e`` and the joints at its instant.

        Parameters
        ----------
        x : array_like, shape (m,)
            The measured ``e`` (the sample).
        t : float, optional
            Its time (s); default the previous plus ``ts``. Must increase.
        J : array_like, shape (m, n)
            The controller's ``J_s`` at the sample (required).
        q, q_dot : array_like, shape (n,)
            The measured joint positions (rad) and velocities (rad/s) at the sample (required).
        q_ddot : array_like, shape (n,), optional
            Measured joint accelerations; with ``Jdot_qdot`` they give ``e''`` of eq. O2.
        Jdot_qdot : array_like, shape (m,), optional
            ``J_s' q'`` of the controller's model.

        Returns
        -------
        e_hat, e_dot, e_ddot : ndarray, shape (m,)
            The observer's ``e``, ``e'`` and ``e''`` (eq. O2).

        Raises
        ------
        smcvs.errors.ParameterError
            When ``J``, ``q`` or ``q_dot`` is missing, a shape is wrong, a value is not finite
            or the time does not increase.
        """
        y = as_vector("x", x)
        for name, val in (("J", J), ("q", q), ("q_dot", q_dot)):
            if val is None:
                raise ParameterError(name, None, "is required by the joint Kalman observer")
        J = as_matrix("J", J, (y.shape[0], None))
        q = as_vector("q", q, J.shape[1])
        qd = as_vector("q_dot", q_dot, J.shape[1])
        r2 = self._r2(y.shape[0])
        if self.x is None:
            tau = self.ts
            ns = 3 if self.moving else 1
            self.x = np.zeros((y.shape[0], ns))
            self.x[:, 0] = self._in(y)
            self.P = np.zeros((y.shape[0], ns, ns))
            self.P[:, 0, 0] = r2
            if self.moving:
                self.P[:, 1, 1] = self.P[:, 2, 2] = self.p_d0
        else:
            tau = self.ts if t is None else float(t) - self._t
            if not np.isfinite(tau) or tau <= 0:
                raise ParameterError("t", t, f"must increase (previous sample at {self._t} s)")
            self._predict(self._in(J @ (q - self._q)), tau)
            self._correct(self._in(y), r2)
        self._t = (self._t + tau if self._t is not None else 0.0) if t is None else float(t)
        self._q = q.copy()
        e_hat = self._out(self.x[:, 0]).copy()
        ed = J @ qd + (self._out(self.x[:, 1]) if self.moving else 0.0)
        if q_ddot is not None and Jdot_qdot is not None:
            edd = J @ as_vector("q_ddot", q_ddot, J.shape[1]) + as_vector(
                "Jdot_qdot", Jdot_qdot, y.shape[0])
        else:
            edd = np.zeros_like(y) if self._ed is None else (ed - self._ed) / tau
        self._ed, self._edd = ed.copy(), edd.copy()
        return e_hat, ed, edd

    def predict(self, t, J, q, q_dot):
        """``(e_hat, e_dot, e_ddot)`` carried from the last sample to time ``t`` (eq. O3).

        Parameters
        ----------
        t : float
            The control instant (s), at or after the last sample's time.
        J : array_like, shape (m, n)
            The controller's ``J_s`` at ``q`` (and the last sample's feature).
        q, q_dot : array_like, shape (n,)
            The joints measured at ``t`` (rad, rad/s).

        Returns
        -------
        e_hat, e_dot, e_ddot : ndarray, shape (m,)
            ``e`` and ``e'`` at ``t`` by eq. O3; ``e''`` the last :meth:`update`'s (eq. O2).
            The filter's state is not changed.

        Raises
        ------
        smcvs.errors.ParameterError
            Before the first :meth:`update`, when a shape is wrong, a value is not finite or
            ``t`` is before the last sample.
        """
        if self.x is None:
            raise ParameterError("predict", t, "needs a first sample (call update first)")
        m = self.x.shape[0]
        J = as_matrix("J", J, (m, self._q.shape[0]))
        q = as_vector("q", q, J.shape[1])
        qd = as_vector("q_dot", q_dot, J.shape[1])
        s = float(t) - self._t
        if not np.isfinite(s) or s < 0.0:
            raise ParameterError("t", t, f"must be at or after the last sample ({self._t} s)")
        e_hat = self._out(self.x[:, 0]) + J @ (q - self._q)
        ed = J @ qd
        if self.moving:
            d, dd = self._out(self.x[:, 1]), self._out(self.x[:, 2])
            e_hat = e_hat + s * d + 0.5 * s * s * dd
            ed = ed + d + s * dd
        return e_hat, ed, self._edd.copy()

    def _predict(self, de_robot: np.ndarray, tau: float) -> None:
        """Eq. O1's prediction over ``tau`` with the robot's part ``J_s dq``."""
        if self.moving:
            F = np.array([[1.0, tau, tau ** 2 / 2], [0.0, 1.0, tau], [0.0, 0.0, 1.0]])
            Q = self.q_d * np.array([[tau ** 5 / 20, tau ** 4 / 8, tau ** 3 / 6],
                                     [tau ** 4 / 8, tau ** 3 / 3, tau ** 2 / 2],
                                     [tau ** 3 / 6, tau ** 2 / 2, tau]])
            Q[0, 0] += self.q_e * tau
            self.x = self.x @ F.T
            self.x[:, 0] += de_robot
            self.P = F @ self.P @ F.T + Q
        else:
            self.x[:, 0] += de_robot
            self.P[:, 0, 0] += self.q_e * tau

    def _correct(self, y: np.ndarray, r2: np.ndarray) -> None:
        """The Kalman update by the measured ``e``."""
        x, P = self.x, self.P
        S = P[:, 0, 0] + r2
        K = P[:, :, 0] / S[:, None]                      # (m, ns)
        innov = y - x[:, 0]
        x += K * innov[:, None]
        self.P = P - K[:, :, None] * P[:, None, 0, :]
