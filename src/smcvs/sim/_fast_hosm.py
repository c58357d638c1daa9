"""The higher-order sliding-mode laws of :mod:`smcvs.control.hosm` on the compiled paths (Numba).

Two layers:

* plain functions of arrays, independent of any loop (for every compiled loop that runs the
  laws): :func:`sta_w` (eq. H1: ``w`` and the next ``v`` from ``phi``), :func:`ista_w` (eq.
  H3, the implicit discretization) and :func:`qc2_w` (eq. H2: ``w`` from ``e``, ``e'``), built
  on their scalar forms :func:`sta_component`, :func:`ista_component` and
  :func:`qc2_component`, and :func:`hosm_apply` (``u = -(1/c) J_s^# w``);
* :func:`hosm_control`, the law's step in the kinematic fast path's workspace
  (:func:`smcvs.sim._fast_kernels.control` calls it for the families ``STA`` and ``QC2``).

Semantics are exactly :class:`~smcvs.control.hosm.SuperTwistingVS`,
:class:`~smcvs.control.hosm.ImplicitSuperTwistingVS` and
:class:`~smcvs.control.hosm.QuasiContinuous2VS`, operation for operation:
``sign(0) = 0`` (and ``sign(NaN) = NaN``, as :func:`numpy.sign`), ``w = (k1 sqrt|phi|) sign(phi)
- v``, ``v_{k+1} = v_k - (ts k2) sign(phi_k)`` with the law's own ``ts``, eq. H2's ``w = 0``
where ``|e'| + beta |e|^(1/2) + eps = 0`` (or is NaN: NumPy's ``where=den > 0``), and the command
``-(1/c) (J_s^# w)`` with ``c`` the surface's ``lg_scale`` (1 for ``phi_v``, ``Ka`` for
``phi_a``, eqs. 25, 31). ``J_s^#`` is ``J_s^+`` by the fast path's rules
(:func:`smcvs.sim._fast_linalg.apply_inverse`: LU, Jacobi or LAPACK, the reference's ``rcond``) or
``J_s^T``; on a singular ``J_s`` the STA's ``v`` is left unchanged and the implicit STA's
advanced, as the reference's ``SingularityError`` leaves them (``SuperTwistingVS.command``
inverts before it advances ``v``, ``ImplicitSuperTwistingVS.command`` after).
"""

from __future__ import annotations

import math
import sys

from numba import njit

from . import _fast_blas, _fast_layout, _fast_linalg
from ._fast_blas import gemv6, gemv6_t
from ._fast_cache import flush_stale_cache
from ._fast_layout import (F_HBAND, F_HG1, F_HG2, F_HK1SQ, F_HTS, F_LG, I_FAMILY, I_INVERSE,
                           ISTA, M6_JB, STA, TRANSPOSE, V_EDOT, V_HCALLS, V_PHI, V_S, V_STA,
                           V_T1, V_U, V_W, V_X)
from ._fast_linalg import apply_inverse


@njit(cache=True, inline="always")
def sign(x):
    """:func:`numpy.sign` of a float: -1, 0 (for +-0), 1, or NaN for NaN."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else (0.0 if x == 0.0 else x))


@njit(cache=True, inline="always")
def sta_component(phi, v, k1, k2, ts):
    """One component of the super-twisting law (eq. H1).

    Parameters
    ----------
    phi : float
        The sliding variable's component (``phi_v`` or ``phi_a``).
    v : float
        The integral term before this call.
    k1, k2 : float
        Gains of eq. H1.
    ts : float
        The law's period (s): ``v`` advances by forward Euler.

    Returns
    -------
    w : float
        ``k1 |phi|^(1/2) sign(phi) - v``.
    v_next : float
        ``v - ts k2 sign(phi)``.
    """
    s = sign(phi)
    return k1 * math.sqrt(abs(phi)) * s - v, v - ts * k2 * s


@njit(cache=True, inline="always")
def ista_component(phi, v, k1, k2, h, k1sq_h2, band):
    """One component of the implicitly discretized super-twisting law (eq. H3).

    ``z = phi + h v``; inside the band ``|z| <= h^2 k2``: ``phi_next = 0``, ``s = z / (h^2
    k2)``; else ``s = sign(z)``, ``|phi_next|^(1/2) = (-h k1 + (h^2 k1^2 + 4 (|z| -
    h^2 k2))^(1/2)) / 2``; ``w = (phi - phi_next) / h``, ``v_next = v - h k2 s``
    (:meth:`smcvs.control.hosm.ImplicitSuperTwistingVS.step`, the same operations).

    Parameters
    ----------
    phi, v : float
        The sliding variable's component and the integral term before this call.
    k1, k2 : float
        Gains of eq. H3.
    h : float
        The law's period (s).
    k1sq_h2, band : float
        ``h * h * k1 ** 2`` and ``h * h * k2``, computed by the caller as the reference's
        Python floats do (``k1 ** 2`` is libm's ``pow`` there).

    Returns
    -------
    w : float
        ``(phi - phi_next) / h``.
    v_next : float
        ``v - h k2 s``.
    """
    z = phi + h * v
    az = abs(z)
    inside = az <= band
    s = z / band if inside else sign(z)
    d = az - band
    root = 0.5 * (-h * k1 + math.sqrt(k1sq_h2 + 4.0 * (0.0 if d <= 0.0 else d)))
    phi_next = 0.0 if inside else sign(z) * root * root
    return (phi - phi_next) / h, v - h * k2 * s


@njit(cache=True)
def ista_w(phi, v, k1, k2, h, k1sq_h2, band, w):
    """Eq. H3 on vectors: ``w[i]`` from ``phi[i]`` and ``v[i]``; advances ``v`` in place
    (:func:`ista_component`; ``k1sq_h2 = h * h * k1 ** 2`` and ``band = h * h * k2`` as
    Python computes them).

    Parameters
    ----------
    phi, v : ndarray, shape (m,)
        The sliding variable and the integral term (updated).
    k1, k2, h, k1sq_h2, band : float
        Gains, period (s) and the two constants of eq. H3.
    w : ndarray, shape (m,)
        Receives ``w``.
    """
    for i in range(phi.shape[0]):
        w[i], v[i] = ista_component(phi[i], v[i], k1, k2, h, k1sq_h2, band)


@njit(cache=True, inline="always")
def qc2_component(e, ed, alpha, beta, eps):
    """One component of the quasi-continuous second-order law (eq. H2).

    Parameters
    ----------
    e, ed : float
        The error's component and its derivative.
    alpha, beta : float
        Gains of eq. H2.
    eps : float
        The regularization (>= 0) of the denominator.

    Returns
    -------
    float
        ``alpha (e' + beta |e|^(1/2) sign e) / (|e'| + beta |e|^(1/2) + eps)``, 0 where the
        denominator is not > 0.
    """
    r = beta * math.sqrt(abs(e))
    num = ed + r * sign(e)
    den = abs(ed) + r + eps
    return alpha * (num / den if den > 0.0 else 0.0)


@njit(cache=True)
def sta_w(phi, v, k1, k2, ts, w):
    """Eq. H1 on vectors: ``w[i]`` from ``phi[i]`` and ``v[i]``; advances ``v`` in place.

    Parameters
    ----------
    phi : ndarray, shape (m,)
        The sliding variable.
    v : ndarray, shape (m,)
        The integral term (0 at the start of a run); updated to ``v - ts k2 sign(phi)``.
    k1, k2 : float
        Gains of eq. H1.
    ts : float
        The law's period (s).
    w : ndarray, shape (m,)
        Receives ``k1 |phi|^(1/2) sign(phi) - v`` (with ``v`` before the update).
    """
    for i in range(phi.shape[0]):
        w[i], v[i] = sta_component(phi[i], v[i], k1, k2, ts)


@njit(cache=True)
def qc2_w(e, e_dot, alpha, beta, eps, w):
    """Eq. H2 on vectors: ``w[i]`` from ``e[i]``, ``e_dot[i]``.

    Parameters
    ----------
    e, e_dot : ndarray, shape (m,)
        The error and its derivative.
    alpha, beta, eps : float
        Gains and regularization of eq. H2.
    w : ndarray, shape (m,)
        Receives ``w`` (0 where the denominator is 0: ``e = e' = 0`` with ``eps = 0``).
    """
    for i in range(e.shape[0]):
        w[i] = qc2_component(e[i], e_dot[i], alpha, beta, eps)


@njit(cache=True)
def hosm_apply(Jinv, w, lg_scale, u):
    """``u = -(1/c) (J^# w)`` (``_HOSMBase._apply``), ``Jinv`` the n x m inverse ``J^#`` (for
    the transpose pass ``J.T``); the product in the plain order ``sum_j Jinv[i, j] w[j]``.

    Parameters
    ----------
    Jinv : ndarray, shape (n, m)
        ``J_s^+`` or ``J_s^T``.
    w : ndarray, shape (m,)
        The law's ``w`` (:func:`sta_w`, :func:`qc2_w`).
    lg_scale : float
        ``c`` of ``L_g phi = c J_s`` (1 or ``Ka``).
    u : ndarray, shape (n,)
        Receives the command.
    """
    coef = -(1.0 / lg_scale)
    for i in range(Jinv.shape[0]):
        acc = 0.0
        for j in range(Jinv.shape[1]):
            acc += Jinv[i, j] * w[j]
        u[i] = coef * acc


@njit(cache=True, inline="always")  # inlined into control: no call (and no refcounts)
def hosm_control(ip, fp, M6, V):
    """The higher-order law's command ``V_U`` from ``V_PHI`` (``phi_v``/``phi_a``, written by
    the caller), ``V_S`` (``e``), ``V_EDOT`` and the believed ``M6_JB``; False when the
    pseudoinverse meets a singular ``J_s`` (then ``v`` is advanced by eq. H3, not by H1: the
    reference's order).

    Super-twisting (eq. H1) or its implicit discretization (eq. H3) on ``V_PHI`` with the
    state ``V_STA``; quasi-continuous (eq. H2, its ``eps`` in ``fp[F_HBAND]``) on ``e``, ``e'``;
    ``u = -(1/c) J_s^# w`` with
    ``c = fp[F_LG]``.
    """
    V[V_HCALLS, 0] += 1.0  # the reference sets v = 0 on its first call, even if J^+ raises
    transpose = ip[I_INVERSE] == TRANSPOSE
    g1, g2 = fp[F_HG1], fp[F_HG2]
    fam = ip[I_FAMILY]
    if fam == STA:  # SuperTwistingVS.command: J^+ before v advances (the next v kept aside)
        ts = fp[F_HTS]
        for i in range(6):
            V[V_W, i], V[V_T1, i] = sta_component(V[V_PHI, i], V[V_STA, i], g1, g2, ts)
    elif fam == ISTA:  # ImplicitSuperTwistingVS.command: v advances (step) before J^+
        ts, c, band = fp[F_HTS], fp[F_HK1SQ], fp[F_HBAND]
        for i in range(6):
            V[V_W, i], V[V_STA, i] = ista_component(V[V_PHI, i], V[V_STA, i], g1, g2, ts,
                                                    c, band)
    else:  # QC2: stateless (its eps in the slot of eq. H3's band)
        eps = fp[F_HBAND]
        for i in range(6):
            V[V_W, i] = qc2_component(V[V_S, i], V[V_EDOT, i], g1, g2, eps)
    if transpose:
        gemv6_t(M6, M6_JB, V, V_W, V_X)
    elif not apply_inverse(ip, fp, M6, V, V_W, V_X):
        return False
    if fam == STA:
        for i in range(6):
            V[V_STA, i] = V[V_T1, i]
    coef = -(1.0 / fp[F_LG])
    for i in range(6):
        V[V_U, i] = coef * V[V_X, i]
    return True


# Numba's cache: a kernel is keyed on its own file only (see _fast_cache). This module's are
# flushed when it or a module it calls changes; the kinematic kernels that call it list it in
# their own digest (_fast_kernels._MODULES).
SHARED_FORMULAS = ()
_MODULES = (_fast_layout, _fast_blas, _fast_linalg)
_FLUSH = (sys.modules[__name__],)
run_one = hosm_control      # the kernel whose cache directory holds the digest stamp
flush_stale_cache(sys.modules[__name__])
