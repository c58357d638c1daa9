"""Theorem 1 of the paper: the generic sliding-mode control action and its gain bounds (Sec. 3.1).

For ``x' = f(x, d) + g(x) u`` with constraints ``phi(x) = 0`` (eqs. 10-11):

* ``u = -(L_g phi)^T sign(phi) u+`` (eq. 12), converging in finite time when
  ``u+ > ||L_f phi||_1 / eig_min(L_g phi L_g phi^T)`` (eq. 13);
* ``u = -(L_g phi)^+ sign(phi) u+`` (eq. 21), when ``u+ > ||L_f phi||_1`` (eq. 22);
* the Euler discretisation at sampling time ``Ts`` leaves a chattering band
  ``Delta phi = Ts |L_g phi u| = Ts u+ 1`` (eq. 41, pseudoinverse case).

These functions work for any system, not only visual servoing.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix, as_vector, positive
from .inverses import make_inverse

__all__ = ["sign", "sliding_mode_action", "gain_bound_transpose", "gain_bound_pinv",
           "chattering_band"]


def sign(phi) -> np.ndarray:
    """Sign function of SMC, with ``sign(0) = 0``.

    Parameters
    ----------
    phi : array_like
        Constraint values (any shape), e.g. the sliding variable ``phi`` of eq. 12.

    Returns
    -------
    ndarray
        Element-wise sign of ``phi`` (-1, 0 or +1), same shape.
    """
    return np.sign(phi)


def sliding_mode_action(Lg_phi, phi, u_plus: float, inverse="transpose", **options) -> np.ndarray:
    """Discontinuous control ``u = -(L_g phi)^# sign(phi) u+`` (eq. 12 with ``#`` = T, eq. 21 with +).

    Parameters
    ----------
    Lg_phi : array_like, shape (N, n_u)
        Lie derivative of the constraints along the input fields (eq. 14).
    phi : array_like, shape (N,)
        Constraint values.
    u_plus : float
        Switching gain, > 0.
    inverse : str or callable
        ``'transpose'`` (eq. 12), ``'pinv'`` (eq. 21) or any option of
        :func:`smcvs.control.inverses.make_inverse`; or a callable ``J -> J^#``.
    **options
        Keyword options of the inverse when ``inverse`` is a name (``rcond``, ``damping``,
        ``eps``, ``tol``: see :func:`smcvs.control.inverses.make_inverse`); ignored for a
        callable.

    Returns
    -------
    ndarray, shape (n_u,)
        The control action ``u``.

    Raises
    ------
    smcvs.errors.ParameterError
        When the shapes disagree, an input is not finite, or ``u_plus <= 0``.
    smcvs.errors.SingularityError
        With ``inverse='pinv'`` when ``Lg_phi`` loses row rank.
    """
    Lg = as_matrix("Lg_phi", Lg_phi, (None, None))
    phi = as_vector("phi", phi, Lg.shape[0])
    u_plus = positive("u_plus", u_plus)
    inv = inverse if callable(inverse) else make_inverse(inverse, **options)
    return -inv(Lg) @ sign(phi) * u_plus


def gain_bound_transpose(Lf_phi, Lg_phi) -> float:
    """Lower bound of ``u+`` for the transpose law: ``||L_f phi||_1 / eig_min(L_g phi L_g phi^T)`` (eq. 13).

    Parameters
    ----------
    Lf_phi : array_like, shape (N,)
        Lie derivative of the constraints along the drift ``f`` (eq. 14), the part of ``phi'``
        the control does not act on (disturbances, target motion).
    Lg_phi : array_like, shape (N, n_u)
        Lie derivative of the constraints along the input fields (eq. 14).

    Returns
    -------
    float
        The bound; ``inf`` when ``L_g phi`` is not full row rank.
    """
    Lg = as_matrix("Lg_phi", Lg_phi, (None, None))
    Lf = as_vector("Lf_phi", Lf_phi, Lg.shape[0])
    lam = float(np.linalg.eigvalsh(Lg @ Lg.T)[0])
    num = float(np.abs(Lf).sum())
    return np.inf if lam <= 0.0 else num / lam


def gain_bound_pinv(Lf_phi) -> float:
    """Lower bound of ``u+`` for the pseudoinverse law: ``||L_f phi||_1`` (eq. 22).

    Parameters
    ----------
    Lf_phi : array_like, shape (N,)
        Lie derivative of the constraints along the drift ``f`` (eq. 14).

    Returns
    -------
    float
        ``sum_i |(L_f phi)_i|``.
    """
    return float(np.abs(as_vector("Lf_phi", Lf_phi)).sum())


def chattering_band(ts: float, u_plus: float, m: int = 1) -> np.ndarray:
    """Chattering band ``Delta phi = Ts u+ 1`` of the pseudoinverse law (eq. 41), length ``m``.

    Parameters
    ----------
    ts : float
        Sampling time ``Ts`` (s) of the Euler-discretised law, > 0.
    u_plus : float
        Switching gain ``u+`` of eq. 21, > 0.
    m : int, optional
        Number of constraints (length of ``phi``); default 1.

    Returns
    -------
    ndarray, shape (m,)
        The band of each constraint, all equal to ``Ts u+``.

    Raises
    ------
    smcvs.errors.ParameterError
        When ``ts`` or ``u_plus`` is not a finite number > 0.
    """
    return np.full(int(m), positive("ts", ts) * positive("u_plus", u_plus))
