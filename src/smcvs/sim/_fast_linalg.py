"""Singular values, the inverse of the law and the loop's singularity check of the fast path.

The inverse of the law
----------------------
``J_s`` is square (6x6) and, past the loop's singularity check, nonsingular, so ``J_s^+ =
J_s^-1``: the default (``pinv_method = 0``) inverts it by LU with partial pivoting and decides
the reference's rule ``sigma_min / sigma_max <= rcond`` (``SingularityError``) from the bound
``sigma_min / sigma_max >= 1 / (|J|_F |J^-1|_F)``, with an exact SVD when the bound cannot
decide. ``pinv_method = 1`` uses the SVD (one-sided Jacobi, :func:`svd_jacobi`) every step,
``pinv_method = 2`` LAPACK's ``gesdd`` through ``np.linalg.svd``: the reference's own routine, bit
for bit, but it allocates. The three agree to rounding (about ``kappa * 1e-16``).

The loop's check ``sigma_min / sigma_max < min_sigma_ratio`` (``left-workspace``) runs on the
bounds of Weyl's inequality (``|sigma_i(J) - sigma_i(J_ref)| <= |J - J_ref|_F``)
relative to the last exact SVD, which is redone whenever they cannot decide: the same decision as
an SVD per step, for a Frobenius norm per step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._fast_blas import fma, gemv6
from ._fast_layout import (F_MINSIG, F_RCOND, I_ANY_MODEL, I_PINV_METHOD, M6_J, M6_JB, M6_JINV,
                           M6_JPREV, M6_LU, M6_SVV, M6_SVW, V_CHECK, V_PIV, V_SIG)


@njit(cache=True, _nrt=False)  # no reference counting: see _fast_layout
def svd_jacobi(M6, a, V):
    """One-sided (Hestenes) Jacobi SVD of ``M6[a]``: ``M6[a] M6_SVV = M6_SVW`` with orthogonal
    columns, ``V_SIG[j] = |M6_SVW[:, j]|`` (so ``U = W / sigma``). Rotations until every pair of
    columns is orthogonal to 1e-15 (relative). Returns ``(sigma_min, sigma_max)``."""
    W, Q = M6_SVW, M6_SVV
    for i in range(6):
        for j in range(6):
            M6[W, i, j] = M6[a, i, j]
            M6[Q, i, j] = 1.0 if i == j else 0.0
    for sweep in range(40):
        rotated = False
        for p in range(5):
            for r in range(p + 1, 6):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for i in range(6):
                    wp, wr = M6[W, i, p], M6[W, i, r]
                    alpha += wp * wp
                    beta += wr * wr
                    gamma += wp * wr
                if gamma == 0.0 or abs(gamma) <= 1e-15 * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                if abs(zeta) > 1e150:
                    tn = 0.5 / zeta
                else:
                    tn = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + tn * tn)
                s = c * tn
                for i in range(6):
                    wp, wr = M6[W, i, p], M6[W, i, r]
                    M6[W, i, p] = c * wp - s * wr
                    M6[W, i, r] = s * wp + c * wr
                    vp, vr = M6[Q, i, p], M6[Q, i, r]
                    M6[Q, i, p] = c * vp - s * vr
                    M6[Q, i, r] = s * vp + c * vr
        if not rotated:
            break
    lo, hi = np.inf, 0.0
    for j in range(6):
        acc = 0.0
        for i in range(6):
            acc += M6[W, i, j] * M6[W, i, j]
        V[V_SIG, j] = math.sqrt(acc)
        lo = min(lo, V[V_SIG, j])
        hi = max(hi, V[V_SIG, j])
    return lo, hi


@njit(cache=True, _nrt=False)  # no reference counting: see _fast_layout
def pinv_from_svd(M6, V, out):
    """``M6[out] = V diag(1/sigma) U^T`` from :func:`svd_jacobi` (the reference's
    ``(Vt.T / S) @ U.T`` with ``U = W / sigma``)."""
    for i in range(6):
        for l in range(6):
            acc = 0.0
            for j in range(6):
                sj = V[V_SIG, j]
                acc = fma(M6[M6_SVV, i, j] / sj, M6[M6_SVW, l, j] / sj, acc)
            M6[out, i, l] = acc


@njit(cache=True, _nrt=True)  # allocates (the callers, compiled without NRT, inherit theirs)
def svd_lapack(M6, a, out, want_pinv):
    """Singular values of ``M6[a]`` by LAPACK (``np.linalg.svd``, as the reference; allocates)
    and, with ``want_pinv``, ``M6[out] = (Vt.T / S) @ U.T`` bit for bit. Returns
    ``(sigma_min, sigma_max)``."""
    U, S, Vt = np.linalg.svd(np.ascontiguousarray(M6[a]), full_matrices=False)
    if want_pinv and S[5] > 0.0:
        for i in range(6):
            for l in range(6):
                acc = 0.0
                for j in range(6):
                    acc = fma(Vt[j, i] / S[j], U[l, j], acc)
                M6[out, i, l] = acc
    return S[5], S[0]


@njit(cache=True, _nrt=False)  # no reference counting: see _fast_layout
def lu_inverse(M6, a, out, V):
    """``M6[out] = M6[a]^-1`` by LU with partial pivoting (the pivots' reciprocals, kept on the
    diagonal of ``M6_LU``, multiply); returns ``(ok, |A|_F |A^-1|_F)``, ``ok`` False on an
    exact zero pivot. Touches no vector slot but ``V_PIV``."""
    LU = M6_LU
    nrm = 0.0
    for i in range(6):
        V[V_PIV, i] = i
        for j in range(6):
            x = M6[a, i, j]
            M6[LU, i, j] = x
            nrm += x * x
    for c in range(6):
        p, big = c, abs(M6[LU, c, c])
        for r in range(c + 1, 6):
            if abs(M6[LU, r, c]) > big:
                p, big = r, abs(M6[LU, r, c])
        if big == 0.0:
            return False, np.inf
        if p != c:
            for j in range(6):
                M6[LU, c, j], M6[LU, p, j] = M6[LU, p, j], M6[LU, c, j]
            V[V_PIV, c], V[V_PIV, p] = V[V_PIV, p], V[V_PIV, c]
        rp = 1.0 / M6[LU, c, c]
        M6[LU, c, c] = rp  # the reciprocal pivots, used by the back substitution
        for r in range(c + 1, 6):
            f = M6[LU, r, c] * rp
            M6[LU, r, c] = f
            for j in range(c + 1, 6):
                M6[LU, r, j] -= f * M6[LU, c, j]
    inrm = 0.0
    for col in range(6):  # L U x = P e_col: forward (into out[:, col]), then back substitution
        for r in range(6):
            y = 1.0 if V[V_PIV, r] == col else 0.0
            for k in range(r):
                y -= M6[LU, r, k] * M6[out, k, col]
            M6[out, r, col] = y
        for r in range(5, -1, -1):
            y = M6[out, r, col]
            for k in range(r + 1, 6):
                y -= M6[LU, r, k] * M6[out, k, col]
            y *= M6[LU, r, r]
            M6[out, r, col] = y
            inrm += y * y
    return True, math.sqrt(nrm) * math.sqrt(inrm)


@njit(cache=True, _nrt=False)  # no reference counting: see _fast_layout
def inverse(ip, fp, M6, V):
    """``M6_JINV = J_s^+`` of the believed ``M6_JB`` (eq. 21); False when the reference's
    ``pinv`` raises ``SingularityError`` (``sigma_min / sigma_max <= rcond``)."""
    rcond = fp[F_RCOND]
    method = ip[I_PINV_METHOD]
    if method == 0:
        ok, prod = lu_inverse(M6, M6_JB, M6_JINV, V)
        # sigma_min / sigma_max >= 1 / (|J|_F |J^-1|_F) > 2 rcond: certainly not singular
        if ok and np.isfinite(prod) and 1.0 / prod > 2.0 * rcond:
            return True
        method = 1
    if method == 1:
        lo, hi = svd_jacobi(M6, M6_JB, V)
        if lo <= rcond * hi:
            return False
        pinv_from_svd(M6, V, M6_JINV)
        return True
    lo, hi = svd_lapack(M6, M6_JB, M6_JINV, True)
    return not lo <= rcond * hi


@njit(cache=True, inline="always")
def lu_factor(M6, a, V):
    """``M6_LU`` = the LU factors of ``M6[a]`` with partial pivoting (the pivots and operations
    of :func:`lu_inverse`), the reciprocal pivots on its diagonal, the row permutation in
    ``V_PIV``; False on an exact zero pivot."""
    LU = M6_LU
    for i in range(6):
        V[V_PIV, i] = i
        for j in range(6):
            M6[LU, i, j] = M6[a, i, j]
    for c in range(6):
        p, big = c, abs(M6[LU, c, c])
        for r in range(c + 1, 6):
            if abs(M6[LU, r, c]) > big:
                p, big = r, abs(M6[LU, r, c])
        if big == 0.0:
            return False
        if p != c:
            for j in range(6):
                M6[LU, c, j], M6[LU, p, j] = M6[LU, p, j], M6[LU, c, j]
            V[V_PIV, c], V[V_PIV, p] = V[V_PIV, p], V[V_PIV, c]
        rp = 1.0 / M6[LU, c, c]
        M6[LU, c, c] = rp
        for r in range(c + 1, 6):
            f = M6[LU, r, c] * rp
            M6[LU, r, c] = f
            for j in range(c + 1, 6):
                M6[LU, r, j] -= f * M6[LU, c, j]
    return True


@njit(cache=True, inline="always")
def lu_solve(M6, V, x, y):
    """``V[y] = A^-1 V[x]`` from :func:`lu_factor`'s ``M6_LU`` and ``V_PIV`` (``x`` not ``y``):
    ``L z = P x``, then ``U y = z``."""
    LU = M6_LU
    for r in range(6):
        acc = V[x, int(V[V_PIV, r])]
        for k in range(r):
            acc -= M6[LU, r, k] * V[y, k]
        V[y, r] = acc
    for r in range(5, -1, -1):
        acc = V[y, r]
        for k in range(r + 1, 6):
            acc -= M6[LU, r, k] * V[y, k]
        V[y, r] = acc * M6[LU, r, r]


@njit(cache=True, inline="always")
def certified_regular(ip, fp, M6, V):
    """True when the bounds of this step's singularity check (``V_CHECK[4:6]``, for the true
    ``M6_J``) show ``sigma_min / sigma_max > 2 rcond`` for the believed ``M6_JB``: Weyl's
    inequality, ``|sigma_i(J_B) - sigma_i(J)| <= |J_B - J|_F`` (0 without modelling errors,
    where ``J_B`` is a copy of ``J``). False means undecided."""
    lo, hi = V[V_CHECK, 4], V[V_CHECK, 5]
    if not lo > 0.0:
        return False
    if ip[I_ANY_MODEL] != 0:
        dd = 0.0
        for i in range(6):
            for j in range(6):
                z = M6[M6_JB, i, j] - M6[M6_J, i, j]
                dd += z * z
        d = math.sqrt(dd) * (1.0 + 1e-12)
        lo, hi = lo - d, hi + d
    # 1e-12 hi: the rounding of the singular values the bounds start from
    return lo - 1e-12 * hi > 2.0 * fp[F_RCOND] * hi and hi < np.inf


@njit(cache=True, _nrt=False)  # no reference counting: see _fast_layout
def apply_inverse(ip, fp, M6, V, x, y):
    """``V[y] = J_B^+ V[x]`` for the believed ``M6_JB`` (eq. 21: the laws' ``J_s^+ w``);
    False when the reference's ``pinv`` raises ``SingularityError`` (``sigma_min / sigma_max
    <= rcond``). ``x`` is not ``y``.

    ``pinv_method = 0``: LU factorisation and one solve when :func:`certified_regular` (the
    singularity check of the same step) shows ``J_B`` regular; otherwise, and for methods 1
    and 2, ``J^+`` of :func:`inverse` (which decides the rule), then the product (for
    ``pinv_method = 2`` the reference's ``pinv(J) @ x`` bit for bit).
    """
    if ip[I_PINV_METHOD] == 0 and certified_regular(ip, fp, M6, V) \
            and lu_factor(M6, M6_JB, V):
        lu_solve(M6, V, x, y)
        return True
    if not inverse(ip, fp, M6, V):
        return False
    gemv6(M6, M6_JINV, V, x, y)
    return True


@njit(cache=True, _nrt=False)  # no reference counting: see _fast_layout
def singular_configuration(ip, fp, M6, V):
    """The loop's check ``sigma_min / sigma_max < min_sigma_ratio`` on the true ``M6_J``.

    Weyl's inequality bounds the singular values by those of the last exactly decomposed
    ``J_ref`` (``M6_JPREV``): ``|sigma_i(J) - sigma_i(J_ref)| <= |J - J_ref|_F``. When the bounds
    cannot decide with a margin of 4, an exact SVD (Jacobi, or LAPACK with ``pinv_method = 2``)
    decides and becomes the new reference.
    """
    ratio = fp[F_MINSIG]
    C = V_CHECK
    if V[C, 0] != 0.0:
        dd = 0.0
        for i in range(6):
            for j in range(6):
                x = M6[M6_J, i, j] - M6[M6_JPREV, i, j]
                dd += x * x
        d = math.sqrt(dd) * (1.0 + 1e-12)
        lo, hi = V[C, 1] - d, V[C, 2] + d
        if lo >= 4.0 * ratio * hi and hi < np.inf:
            V[C, 4], V[C, 5] = lo, hi  # bounds on this J's singular values (apply_inverse)
            return False
    if ip[I_PINV_METHOD] == 2:
        lo, hi = svd_lapack(M6, M6_J, M6_J, False)
    else:
        lo, hi = svd_jacobi(M6, M6_J, V)
    for i in range(6):
        for j in range(6):
            M6[M6_JPREV, i, j] = M6[M6_J, i, j]
    V[C, 0], V[C, 1], V[C, 2] = 1.0, lo, hi
    V[C, 3] += 1.0
    V[C, 4], V[C, 5] = lo, hi
    return lo < ratio * hi

