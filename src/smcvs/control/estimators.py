"""Derivative estimators of ``e'`` and ``e''`` beside the paper's backward Euler (beyond it).

The paper differentiates the IIR-filtered pose signal by backward Euler (Sec. 7.1, Sec. 11.1 vii;
:class:`smcvs.control.derivatives.DerivativeEstimator`), and the derivative enters the sliding
variable ``phi_a = e + Ka e'`` (eq. 29) multiplied by ``Ka``: every pixel of centroid noise is
differentiated and amplified. Three alternatives, each with one small interface,
``reset()`` and ``update(x, t) -> (x_hat, x_dot, x_ddot)`` (arrays of the length of ``x``,
one filter per component):

* :class:`LevantDifferentiator` -- Levant's robust exact differentiator of order ``n`` in the
  homogeneous discrete form of Livne & Levant (2014), with the accuracy of eq. (D2) below;
* :class:`KalmanCA` -- a Kalman filter on a constant-acceleration (white-jerk) model;
* :class:`ModelBasedDerivative` -- ``e' = J_s q'`` from the measured joints (eq. 2 with the
  target at rest), plus, for a moving target, a low-passed estimate of the target motion
  ``de/dt = e' - J_s q'`` (eq. 44) from backward Euler of ``e``;
* :class:`smcvs.control.observer.JointKalmanObserver` -- a Kalman observer that predicts ``e``
  from the joints' displacement and corrects it by the image: it filters ``e`` itself
  (eqs. O1-O2 of :mod:`smcvs.control.observer`); the loops carry its estimate on to the
  control instant by the joints (eq. O3, its ``predict`` option, on by default).

:func:`make_estimator` builds any of them, or the paper's backward Euler, by name
(:data:`ESTIMATORS`); the name ``'backward-euler'`` keeps the paper's numbers unchanged.

Levant's differentiator (discrete, non-recursive form; ``tau_k = t_k - t_{k-1}``, ``f_k`` the
sample, ``sigma_k = z_0,k - f_k``)::

    z_j,k+1 = z_j,k + sum_{s=1}^{n-j} tau^s / s! z_{j+s},k
              - tau lam_{n-j} L^{(j+1)/(n+1)} |sigma_k|^{(n-j)/(n+1)} sign(sigma_k),  j < n  (D1)
    z_n,k+1 = z_n,k - tau lam_0 L sign(sigma_k)

``z_j`` estimates ``f^(j)``; ``L`` bounds ``|f^(n+1)|``. Livne & Levant (2014, Automatica 50,
1076-1081, Theorem 1): with sampling steps ``tau`` and measurement noise ``|eta| <= eps``, after
a finite transient::

    |z_j - f^(j)| <= mu_j L rho^{n+1-j},   rho = max(tau, (eps / L)^{1/(n+1)})               (D2)

i.e. ``O(eps^{(n+1-j)/(n+1)})`` in the noise and ``O(tau^{n+1-j})`` in the step, the best
possible orders (Levant 2003, Int. J. Control 76, 924-941). Exact (after the transient) on a
polynomial of degree ``<= n`` without noise. The gains ``lam_i`` are Levant's recursive
``(1.1, 1.5, 2, 3, 5, 8, 12, 20)`` turned into the non-recursive form
``lam~_n = lam_n``, ``lam~_i = lam_i lam~_{i+1}^{i/(i+1)}`` (Levant 2018, "Sliding-mode
differentiation and filtering", Int. J. Control 91(9)).

Kalman filter on the constant-acceleration model (per component; Bar-Shalom, Li & Kirubarajan
2001, Sec. 6.2.3, the continuous white-noise jerk model)::

    x_k = F x_{k-1} + w,  F = [[1, tau, tau^2/2], [0, 1, tau], [0, 0, 1]],
    Q = q [[tau^5/20, tau^4/8, tau^3/6], [tau^4/8, tau^3/3, tau^2/2], [tau^3/6, tau^2/2, tau]]
    y_k = [1, 0, 0] x_k + v,  E v^2 = r^2                                                  (K1)

the standard predict / update equations; the state is ``[f, f', f'']``.
"""

from __future__ import annotations

import math

import numpy as np

from .._validate import as_matrix, as_vector, choice, nonnegative, positive
from ..errors import ParameterError
from .derivatives import DerivativeEstimator, LowPassIIR

__all__ = ["LevantDifferentiator", "KalmanCA", "ModelBasedDerivative", "BackwardEulerIIR",
           "make_estimator", "ESTIMATORS", "levant_gains"]

#: Levant's recursive differentiator gains lam_0, lam_1, ... (Levant 2018, valid for n <= 7).
_LAMBDA_RECURSIVE = (1.1, 1.5, 2.0, 3.0, 5.0, 8.0, 12.0, 20.0)

#: Estimator names of :func:`make_estimator`.
ESTIMATORS = ("backward-euler", "levant", "kalman", "model", "observer")


def levant_gains(n: int) -> np.ndarray:
    """Gains ``lam~_0 .. lam~_n`` of the non-recursive differentiator of order ``n`` (eq. D1).

    Parameters
    ----------
    n : int
        Differentiator order, 1 <= n <= 7.

    Returns
    -------
    ndarray, shape (n + 1,)
        ``lam~[i]``; ``lam~[n - j]`` multiplies the correction of ``z_j``. For n = 2:
        ``(1.1, 2.12, 2)``; n = 3: ``(1.1, 3.06, 4.16, 3)`` (Levant 2018).

    Raises
    ------
    smcvs.errors.ParameterError
        When ``n`` is not an integer in [1, 7].
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= 7:
        raise ParameterError("order", n, "must be an integer in [1, 7]")
    n = int(n)
    lam = np.empty(n + 1)
    lam[n] = _LAMBDA_RECURSIVE[n]
    for i in range(n - 1, -1, -1):
        lam[i] = _LAMBDA_RECURSIVE[i] * lam[i + 1] ** (i / (i + 1))
    return lam


class _TimeSteps:
    """Shared bookkeeping of the sample times: the step ``tau`` since the previous sample."""

    def __init__(self, ts: float):
        self.ts = positive("ts", ts)
        self._t = None

    def reset(self):
        self._t = None

    def step(self, t) -> float | None:
        """``t - t_prev`` (None at the first sample); ``t=None`` means ``t_prev + ts``."""
        if t is None:
            t = (self._t + self.ts) if self._t is not None else 0.0
        t = float(t)
        if not math.isfinite(t):
            raise ParameterError("t", t, "must be finite")
        tau = None
        if self._t is not None:
            tau = t - self._t
            if not tau > 0.0:
                raise ParameterError("t", t, f"must increase from sample to sample "
                                     f"(previous {self._t})")
        self._t = t
        return tau


class LevantDifferentiator:
    """Levant's robust exact differentiator of order ``n``, homogeneous discrete form (eq. D1).

    Parameters
    ----------
    ts : float
        Nominal sampling step (s, > 0), used when :meth:`update` is given no time.
    L : float
        Bound (> 0) of ``|f^(n+1)|`` of every component, in (units of f) / s^(n+1).
    order : int, optional
        Differentiator order ``n`` in [1, 7] (default 2: ``f'`` and ``f''``).
    gains : sequence of float, optional
        ``lam~_0 .. lam~_n`` (default :func:`levant_gains`).

    Notes
    -----
    Starts at ``z_0 = f_0`` and ``z_j = 0`` (j >= 1); the transient lasts a time of order
    ``(|f'(0)| / L)^{1/n}``. Accuracy after it: eq. D2 of the module notes.

    Raises
    ------
    smcvs.errors.ParameterError
        When ``ts`` or ``L`` is not a finite number > 0, ``order`` is not in [1, 7], or
        ``gains`` has the wrong length or a non-positive entry.
    """

    def __init__(self, ts: float, L: float, order: int = 2, gains=None):
        self._time = _TimeSteps(ts)
        self.L = positive("L", L)
        self.lam = levant_gains(order)
        self.order = n = len(self.lam) - 1
        if gains is not None:
            g = as_vector("gains", gains, n + 1)
            if np.any(g <= 0):
                raise ParameterError("gains", list(gains), "must all be > 0")
            self.lam = g
        self._z = None  # shape (n + 1, m)
        self._init = None

    @property
    def ts(self) -> float:
        """The nominal step (s)."""
        return self._time.ts

    def reset(self, z=None):
        """Forget the state: the next sample restarts at ``z_0 = f``, ``z_j = 0``.

        Parameters
        ----------
        z : array_like, shape (n + 1, m), optional
            Start instead from this state ``[z_0, .., z_n]`` (its ``z_0`` replaces the first
            sample's value), e.g. the exact derivatives in a test.
        """
        self._time.reset()
        self._init = None if z is None else np.array(z, dtype=float)
        if self._init is not None and (self._init.ndim != 2 or self._init.shape[0] !=
                                       self.order + 1 or not np.all(np.isfinite(self._init))):
            raise ParameterError("z", z, f"must be a finite array of shape ({self.order + 1}, m)")
        self._z = None

    def update(self, x, t=None):
        """Take the sample ``f_k = x`` at time ``t``; return the estimates at ``t``.

        The state is advanced by eq. D1 from the previous sample over ``tau = t - t_prev``
        with the previous sample's error ``sigma``; the output is that ``z`` at ``t`` (the
        explicit scheme of Livne & Levant 2014: ``z_k`` uses ``f_0 .. f_{k-1}``, ``f_k``
        enters from the next step on).

        Parameters
        ----------
        x : array_like, shape (m,)
            The sample; its length must stay the same between resets.
        t : float, optional
            Its time (s), increasing; default the previous time plus ``ts``.

        Returns
        -------
        x_hat, x_dot, x_ddot : ndarray, shape (m,)
            ``z_0``, ``z_1`` and ``z_2`` (``x_ddot`` is the backward difference of ``z_1``
            when ``order`` is 1, zero at the first samples).
        """
        x = as_vector("x", x)
        tau = self._time.step(t)
        n = self.order
        if self._z is None:
            if self._init is not None:
                if self._init.shape[1] != x.shape[0]:
                    raise ParameterError("x", x, f"must have length {self._init.shape[1]} "
                                         "(the initial state's)")
                self._z = self._init.copy()
            else:
                self._z = np.zeros((n + 1, x.shape[0]))
                self._z[0] = x
            self._sigma = np.zeros_like(x)
            self._z1_prev = None
        elif x.shape[0] != self._z.shape[1]:
            raise ParameterError("x", x, f"must have length {self._z.shape[1]} (as before)")
        else:
            self._advance(tau)
        self._sigma = self._z[0] - x
        z = self._z
        if n >= 2:
            xdd = z[2].copy()
        else:
            xdd = (np.zeros_like(x) if self._z1_prev is None or tau is None
                   else (z[1] - self._z1_prev) / tau)
            self._z1_prev = z[1].copy()
        return z[0].copy(), z[1].copy(), xdd

    def _advance(self, tau: float) -> None:
        n, z, L, lam, s = self.order, self._z, self.L, self.lam, self._sigma
        sgn = np.sign(s)
        a = np.abs(s)
        new = np.empty_like(z)
        for j in range(n + 1):
            taylor = z[j].copy()
            fact = 1.0
            for k in range(1, n - j + 1):
                fact *= k
                taylor += tau ** k / fact * z[j + k]
            corr = lam[n - j] * L ** ((j + 1) / (n + 1)) * a ** ((n - j) / (n + 1)) * sgn
            new[j] = taylor - tau * corr
        self._z = new


class KalmanCA:
    """Kalman filter on a constant-acceleration model, one per component (eq. K1).

    Parameters
    ----------
    ts : float
        Nominal sampling step (s, > 0), used when :meth:`update` is given no time.
    q : float
        Spectral density (>= 0) of the white jerk, in (units of x)^2 / s^5.
    r : float
        Standard deviation (> 0) of the measurement noise, in units of x.
    p0 : sequence of 3 floats, optional
        Initial standard deviations of ``[x, x', x'']`` (default ``(r, 1, 1)``, the state
        starting at ``[x_0, 0, 0]``).

    Attributes
    ----------
    P : ndarray, shape (3, 3)
        The covariance after the last update (the same for every component: they share the
        model and the sampling times).

    Raises
    ------
    smcvs.errors.ParameterError
        When ``ts`` or ``r`` is not > 0, ``q`` is negative, or ``p0`` is invalid.
    """

    def __init__(self, ts: float, q: float, r: float, p0=None):
        self._time = _TimeSteps(ts)
        self.q = nonnegative("q", q)
        self.r = positive("r", r)
        p0 = (self.r, 1.0, 1.0) if p0 is None else p0
        p = as_vector("p0", p0, 3)
        if np.any(p <= 0):
            raise ParameterError("p0", list(p0), "must all be > 0")
        self.p0 = p
        self.reset()

    def reset(self):
        """Forget the state: the next sample restarts at ``[x, 0, 0]`` with covariance p0^2."""
        self._x = None
        self.P = np.diag(self.p0 ** 2)
        self._time.reset()

    @staticmethod
    def transition(tau: float):
        """``F`` and ``Q / q`` of eq. K1 for a step ``tau``.

        Parameters
        ----------
        tau : float
            The time step (s).

        Returns
        -------
        F, Q : ndarray (3, 3)
            The constant-acceleration transition matrix and the process-noise covariance per
            unit of the noise intensity ``q``.
        """
        F = np.array([[1.0, tau, tau * tau / 2], [0.0, 1.0, tau], [0.0, 0.0, 1.0]])
        Q = np.array([[tau ** 5 / 20, tau ** 4 / 8, tau ** 3 / 6],
                      [tau ** 4 / 8, tau ** 3 / 3, tau ** 2 / 2],
                      [tau ** 3 / 6, tau ** 2 / 2, tau]])
        return F, Q

    def update(self, x, t=None):
        """Predict to ``t`` and update with the sample ``x``.

        Parameters
        ----------
        x : array_like, shape (m,)
            The sample.
        t : float, optional
            Its time (s), increasing; default the previous time plus ``ts``.

        Returns
        -------
        x_hat, x_dot, x_ddot : ndarray, shape (m,)
            The filtered ``[x, x', x'']`` after the update.
        """
        x = as_vector("x", x)
        tau = self._time.step(t)
        if self._x is None:
            self._x = np.zeros((3, x.shape[0]))
            self._x[0] = x
            P = self.P.copy()
            P[0, 0] = self.r ** 2
            P[0, 1:] = P[1:, 0] = 0.0
            self.P = P
            return x.copy(), np.zeros_like(x), np.zeros_like(x)
        if x.shape[0] != self._x.shape[1]:
            raise ParameterError("x", x, f"must have length {self._x.shape[1]} (as before)")
        F, Q = self.transition(tau)
        X = F @ self._x
        P = F @ self.P @ F.T + self.q * Q
        S = P[0, 0] + self.r ** 2
        K = P[:, 0] / S
        X = X + np.outer(K, x - X[0])
        P = P - np.outer(K, P[0, :])
        self.P = 0.5 * (P + P.T)
        self._x = X
        return X[0].copy(), X[1].copy(), X[2].copy()


class BackwardEulerIIR:
    """The paper's estimator (Secs. 7.1, 11.1 vii) behind the ``update(x, t)`` interface.

    :class:`smcvs.control.derivatives.DerivativeEstimator` with a fixed step ``ts``: the
    times given to :meth:`update` are ignored, so the numbers are exactly the paper path's.

    Parameters
    ----------
    ts : float
        Sampling step (s, > 0).
    pole : float, optional
        IIR pole in [0, 1) (Sec. 11.1 vii: 0.4); None or 0 for no filter.
    """

    def __init__(self, ts: float, pole: float | None = None):
        self.inner = DerivativeEstimator(ts, pole)

    def reset(self):
        """Reset the filter and both differences."""
        self.inner.reset()

    def update(self, x, t=None):
        """Filter and differentiate one sample (:meth:`DerivativeEstimator.update`).

        Parameters
        ----------
        x : array_like
            The sample (the error ``e`` of this step).
        t : float, optional
            Its time (s); unused: backward Euler steps by the fixed ``ts``.

        Returns
        -------
        tuple of ndarray
            ``(x_filtered, x_dot, x_ddot)``.
        """
        return self.inner.update(x)


class ModelBasedDerivative:
    """``e' = J_s q'`` from the measured joints (eq. 2), with an eq. 44 target-motion estimate.

    ``e'`` of the paper's PBVS error is ``J_s q' + de/dt`` (eq. 2, eq. 24). The joints are
    measured far more precisely than the pose, so the robot's part ``J_s q'`` needs no
    differentiation of the image; the target's part is, for a static target, zero
    (``moving=False``), and for a moving one the eq. 44 residual ``e'_BE - J_s q'`` (backward
    Euler of the filtered ``e`` minus the model's part) low-passed by an IIR filter of pole
    ``target_pole``: the target moves slowly, the noise of ``e'_BE`` is white.

    Parameters
    ----------
    ts : float
        Nominal sampling step (s, > 0).
    pole : float, optional
        IIR pole on ``e`` itself (Sec. 11.1 vii: 0.4; None or 0 for none).
    moving : bool, optional
        Add the target-motion estimate (tracking); default False (a static target).
    target_pole : float, optional
        IIR pole in [0, 1) of the target-motion estimate; default 0.9.

    Raises
    ------
    smcvs.errors.ParameterError
        When ``ts`` is not > 0 or a pole is outside [0, 1).
    """

    def __init__(self, ts: float, pole: float | None = None, moving: bool = False,
                 target_pole: float = 0.9):
        self._time = _TimeSteps(ts)
        self.filter = LowPassIIR(pole) if pole else None
        if not isinstance(moving, bool):
            raise ParameterError("moving", moving, "must be true or false")
        self.moving = moving
        self.target = LowPassIIR(target_pole)
        self._prev = None
        self._ed_prev = None

    def reset(self):
        """Forget the filters and the previous sample."""
        self._time.reset()
        if self.filter is not None:
            self.filter.reset()
        self.target.reset()
        self._prev = self._ed_prev = None

    def update(self, x, t=None, J=None, q_dot=None, q_ddot=None, Jdot_qdot=None):
        """``(e_hat, e_dot, e_ddot)`` from the sample ``e`` and the joints at its instant.

        Parameters
        ----------
        x : array_like, shape (m,)
            The sample of ``e``.
        t : float, optional
            Its time (s); default the previous plus ``ts``.
        J : array_like, shape (m, n)
            The controller's ``J_s`` at the sample (required).
        q_dot : array_like, shape (n,)
            The measured joint velocities at the sample (rad/s, required).
        q_ddot : array_like, shape (n,), optional
            Measured joint accelerations; with ``Jdot_qdot`` they give
            ``e'' = J_s q'' + J_s' q'`` (eq. 4 without the target's part); otherwise ``e''``
            is the backward difference of ``e'``.
        Jdot_qdot : array_like, shape (m,), optional
            ``J_s' q'`` of the controller's model.

        Returns
        -------
        e_hat, e_dot, e_ddot : ndarray, shape (m,)
            Filtered ``e`` and the derivative estimates.

        Raises
        ------
        smcvs.errors.ParameterError
            When ``J`` or ``q_dot`` is missing or has the wrong shape.
        """
        x = as_vector("x", x)
        if J is None or q_dot is None:
            raise ParameterError("J" if J is None else "q_dot", None,
                                 "is required by the model-based derivative")
        J = as_matrix("J", J, (x.shape[0], None))
        qd = as_vector("q_dot", q_dot, J.shape[1])
        tau = self._time.step(t)
        ef = self.filter.update(x) if self.filter is not None else x.copy()
        ed = J @ qd
        if self.moving:
            raw = np.zeros_like(x) if self._prev is None else (ef - self._prev) / tau - ed
            ed = ed + self.target.update(raw)
        self._prev = ef.copy()
        if q_ddot is not None and Jdot_qdot is not None:
            edd = J @ as_vector("q_ddot", q_ddot, J.shape[1]) + as_vector(
                "Jdot_qdot", Jdot_qdot, x.shape[0])
        else:
            edd = np.zeros_like(x) if self._ed_prev is None else (ed - self._ed_prev) / tau
        self._ed_prev = ed.copy()
        return ef, ed, edd


def make_estimator(name: str, ts: float, pole: float | None = None, **options):
    """A derivative estimator by name (:data:`ESTIMATORS`).

    Parameters
    ----------
    name : {'backward-euler', 'levant', 'kalman', 'model', 'observer'}
        The paper's IIR + backward Euler (:class:`BackwardEulerIIR`), or
        :class:`LevantDifferentiator`, :class:`KalmanCA`, :class:`ModelBasedDerivative`,
        :class:`smcvs.control.observer.JointKalmanObserver`.
    ts : float
        Nominal sampling step (s, > 0).
    pole : float, optional
        IIR pole on ``e`` for 'backward-euler' and 'model' (Sec. 11.1 vii); ignored by the
        others (they filter by themselves).
    **options
        ``L``, ``order``, ``gains`` (levant); ``q``, ``r``, ``p0`` (kalman); ``moving``,
        ``target_pole`` (model); ``r``, ``q_e``, ``q_d``, ``moving``, ``p_d0``, ``predict``
        (observer, eq. O3). An option the estimator does not take is refused.

    Returns
    -------
    object
        With ``reset()`` and ``update(x, t, ...) -> (x_hat, x_dot, x_ddot)``.

    Raises
    ------
    smcvs.errors.ParameterError
        Unknown name, a missing required option (``L``; ``q`` and ``r``) or an unknown option.
    """
    name = choice("derivative", name, ESTIMATORS)
    allowed = {"backward-euler": (), "levant": ("L", "order", "gains"),
               "kalman": ("q", "r", "p0"), "model": ("moving", "target_pole"),
               "observer": ("r", "R", "q_e", "q_d", "moving", "p_d0", "predict")}[name]
    for key in options:
        if key not in allowed:
            raise ParameterError(key, options[key], f"is not an option of the '{name}' "
                                 f"derivative (options: {', '.join(allowed) or 'none'})")
    if name == "backward-euler":
        return BackwardEulerIIR(ts, pole)
    if name == "levant":
        if "L" not in options:
            raise ParameterError("L", None, "is required by the 'levant' derivative "
                                 "(bound of |f^(n+1)|)")
        return LevantDifferentiator(ts, **options)
    if name == "kalman":
        for key in ("q", "r"):
            if key not in options:
                raise ParameterError(key, None, "is required by the 'kalman' derivative")
        return KalmanCA(ts, **options)
    if name == "observer":
        for key in ("r", "q_e"):
            if key not in options and not (key == "r" and "R" in options):
                raise ParameterError(key, None, "is required by the 'observer' derivative")
        from .observer import JointKalmanObserver
        return JointKalmanObserver(ts, **options)
    return ModelBasedDerivative(ts, pole, **options)
