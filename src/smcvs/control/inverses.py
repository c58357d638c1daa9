"""Generalised inverses of the task Jacobian (Secs. 3.1 and 7.2).

Every option maps an m x n matrix ``J`` to an n x m matrix used in place of ``J^+`` in the
sliding-mode laws (eqs. 21, 28, 34, 40) or the continuous laws (eqs. 43, 46):

``pinv``
    Moore-Penrose pseudoinverse (eq. 21); raises :class:`~smcvs.errors.SingularityError` when
    ``J`` loses rank (smallest/largest singular value below ``rcond``).
``transpose``
    ``J^T`` (eq. 12): no inversion at all, never singular.
``dls``
    damped least squares ``J^T (J J^T + lambda^2 I)^-1`` (eq. 48), norm <= 1/(2 lambda).
``adjugate``
    ``J^T adj(J J^T) sat(det(J J^T)^-1, eps)`` (eq. 49): keeps the direction of the
    pseudoinverse, saturates its magnitude.
``tsvd``
    truncated SVD: singular values below ``tol`` are dropped, norm <= 1/tol.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_matrix, choice, positive
from ..errors import SingularityError

__all__ = ["pinv", "transpose", "dls", "adjugate_saturated", "tsvd", "InverseOption",
           "make_inverse", "singular_message", "INVERSES"]


def singular_message(S, rcond: float) -> str:
    """The message of the :class:`~smcvs.errors.SingularityError` of :func:`pinv`.

    Parameters
    ----------
    S : ndarray, shape (k,)
        Singular values of ``J``, largest first.
    rcond : float
        The ``rcond`` that ``S[-1] / S[0]`` fell below.

    Returns
    -------
    str
        ``"J is singular (sigma_min/sigma_max = ... < rcond = ...): use ..."``.
    """
    return (f"J is singular (sigma_min/sigma_max = "
            f"{S[-1] / S[0] if S[0] > 0 else 0.0:.3g} < rcond = {rcond:g}): "
            "use inverse='dls', 'adjugate', 'tsvd' or 'transpose'")


def pinv(J, rcond: float = 1e-10) -> np.ndarray:
    """Moore-Penrose pseudoinverse (eq. 21), refusing rank-deficient matrices.

    Parameters
    ----------
    J : array_like, shape (m, n)
        Matrix to invert, typically the task Jacobian ``J_s`` (eq. 3) or ``L_g phi``.
    rcond : float, optional
        Smallest accepted ratio ``sigma_min / sigma_max`` of the singular values; default 1e-10.

    Returns
    -------
    ndarray, shape (n, m)
        ``J^+ = V diag(1/sigma) U^T``.

    Raises
    ------
    SingularityError
        When ``sigma_min / sigma_max < rcond`` (the pseudoinverse would silently drop a
        direction or blow up).
    """
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    if S[-1] <= rcond * S[0]:
        raise SingularityError(singular_message(S, rcond))
    return (Vt.T / S) @ U.T


def transpose(J) -> np.ndarray:
    """Jacobian transpose, the inversion-free option of Theorem 1 (eq. 12).

    Parameters
    ----------
    J : array_like, shape (m, n)
        Matrix used in place of its inverse, typically ``J_s`` (eqs. 27, 33, 39).

    Returns
    -------
    ndarray, shape (n, m)
        ``J^T`` (a view when ``J`` is already an ndarray).
    """
    return np.asarray(J).T


def dls(J, damping: float = 0.01) -> np.ndarray:
    """Damped least-squares inverse ``J^T (J J^T + lambda^2 I)^-1`` (eq. 48).

    Its 2-norm is at most ``1 / (2 lambda)`` at any configuration.

    Parameters
    ----------
    J : array_like, shape (m, n)
        Matrix to invert, typically the task Jacobian ``J_s``.
    damping : float, optional
        Damping factor ``lambda`` of eq. 48 (same units as the singular values of ``J``);
        default 0.01.

    Returns
    -------
    ndarray, shape (n, m)
        The damped least-squares inverse.
    """
    J = np.asarray(J)
    m = J.shape[0]
    return J.T @ np.linalg.inv(J @ J.T + damping ** 2 * np.eye(m))


def adjugate_saturated(J, eps: float = 1e6) -> np.ndarray:
    """Adjugate form with saturated inverse determinant (eq. 49).

    ``J^T adj(A) sat(det(A)^-1, eps)`` with ``A = J J^T``. ``A`` is symmetric positive
    semi-definite, ``A = U diag(s) U^T``, so ``adj(A) = U diag(prod_{j != i} s_j) U^T`` exists
    and is computed stably even where ``det(A) = 0``; ``det(A) >= 0`` and the saturation clips
    ``1/det`` to ``eps``. Away from singularities it equals the pseudoinverse.

    Parameters
    ----------
    J : array_like, shape (m, n)
        Matrix to invert, typically the task Jacobian ``J_s``.
    eps : float, optional
        Saturation level of ``1 / det(J J^T)`` (the ``eps`` of eq. 49): where
        ``det(J J^T) <= 1 / eps`` the factor is held at ``eps``; default 1e6.

    Returns
    -------
    ndarray, shape (n, m)
        ``J^T adj(J J^T) sat(det(J J^T)^-1, eps)``; bounded at singular configurations.
    """
    J = np.asarray(J)
    A = J @ J.T
    s, U = np.linalg.eigh(A)
    s = np.clip(s, 0.0, None)
    m = s.shape[0]
    cof = np.array([np.prod(np.delete(s, i)) for i in range(m)])
    adj = (U * cof) @ U.T
    det = float(np.prod(s))
    inv_det = eps if det <= 1.0 / eps else 1.0 / det
    return J.T @ adj * inv_det


def tsvd(J, tol: float = 1e-3) -> np.ndarray:
    """Pseudoinverse by truncated SVD: singular values ``< tol`` are set to zero (Sec. 7.2).

    Its 2-norm is at most ``1 / tol``.

    Parameters
    ----------
    J : array_like, shape (m, n)
        Matrix to invert, typically the task Jacobian ``J_s``.
    tol : float, optional
        Absolute threshold on the singular values of ``J`` (not relative to the largest);
        default 1e-3.

    Returns
    -------
    ndarray, shape (n, m)
        ``V diag(1/sigma_i if sigma_i >= tol else 0) U^T``.
    """
    U, S, Vt = np.linalg.svd(np.asarray(J), full_matrices=False)
    Sinv = np.where(S >= tol, 1.0 / np.where(S >= tol, S, 1.0), 0.0)
    return (Vt.T * Sinv) @ U.T


#: Names accepted by :func:`make_inverse` (and by the ``inverse`` argument of the laws).
INVERSES = ("pinv", "transpose", "dls", "adjugate", "tsvd")
#: The option each inverse uses (the transpose has none).
_OPTION = {"pinv": "rcond", "dls": "damping", "adjugate": "eps", "tsvd": "tol"}


@dataclass(frozen=True)
class InverseOption:
    """An inverse option of :data:`INVERSES` with its parameter: a callable ``J -> J^#``.

    Only the field of its ``kind`` is used (and validated); the others keep their defaults.

    Parameters
    ----------
    kind : {'pinv', 'transpose', 'dls', 'adjugate', 'tsvd'}, optional
        :func:`pinv` (eq. 21), :func:`transpose` (eq. 12), :func:`dls` (eq. 48),
        :func:`adjugate_saturated` (eq. 49) or :func:`tsvd`; default ``'pinv'``.
    rcond : float, optional
        Of ``pinv``: smallest accepted ``sigma_min / sigma_max``; default 1e-10.
    damping : float, optional
        Of ``dls``: the lambda of eq. 48; default 0.01.
    eps : float, optional
        Of ``adjugate``: the saturation of eq. 49; default 1e6.
    tol : float, optional
        Of ``tsvd``: the absolute singular-value threshold; default 1e-3.

    Raises
    ------
    smcvs.errors.ParameterError
        When ``kind`` is unknown or its option is not a finite number > 0.
    """

    kind: str = "pinv"
    rcond: float = 1e-10
    damping: float = 0.01
    eps: float = 1e6
    tol: float = 1e-3

    def __post_init__(self):
        choice("inverse", self.kind, INVERSES)
        name = _OPTION.get(self.kind)
        if name is not None:
            object.__setattr__(self, name, positive(name, getattr(self, name)))

    def __call__(self, J) -> np.ndarray:
        """``J^#``.

        Parameters
        ----------
        J : array_like, shape (m, n)
            The matrix to invert, typically ``J_s``.

        Returns
        -------
        ndarray, shape (n, m)
            The inverse of this option.

        Raises
        ------
        smcvs.errors.SingularityError
            With ``kind='pinv'`` when ``J`` loses rank.
        """
        kind = self.kind
        if kind == "pinv":
            return pinv(J, self.rcond)
        if kind == "transpose":
            return transpose(J)
        if kind == "dls":
            return dls(J, self.damping)
        if kind == "adjugate":
            return adjugate_saturated(J, self.eps)
        return tsvd(J, self.tol)


def make_inverse(kind: str = "pinv", **options) -> InverseOption:
    """Return the inverse option ``J -> J^#`` of one of :data:`INVERSES`.

    Parameters
    ----------
    kind : {'pinv', 'transpose', 'dls', 'adjugate', 'tsvd'}
        Which inverse: :func:`pinv` (eq. 21), :func:`transpose` (eq. 12), :func:`dls`
        (eq. 48), :func:`adjugate_saturated` (eq. 49) or :func:`tsvd`; default ``'pinv'``.
    **options
        ``rcond`` (pinv), ``damping`` (dls, the lambda of eq. 48), ``eps`` (adjugate, eq. 49),
        ``tol`` (tsvd). Options of the other kinds are ignored.

    Returns
    -------
    InverseOption
        Callable ``J -> J^#``, mapping an (m, n) array to an (n, m) array, with its ``kind``
        and option as attributes.

    Raises
    ------
    smcvs.errors.ParameterError
        When ``kind`` is unknown or the option it uses is not a finite number > 0.
    """
    choice("inverse", kind, INVERSES)
    name = _OPTION.get(kind)
    return InverseOption(kind, **({name: options[name]} if name in options else {}))
