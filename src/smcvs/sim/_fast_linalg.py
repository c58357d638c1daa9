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
def gauss_solve(M6, a, V, x, y):
    """``V[y] = A^-1 V[x]`` for ``A = M6[a]``: Gaussian elimination with partial pivoting on
    ``[A | x]`` (the largest ``|pivot|``, the first on a tie), unrolled on scalars that stay in
    registers (an in-place LU in the workspace costs a load and a store an update); the
    pivots' reciprocals multiply. False on an exact zero pivot. Writes only ``V[y]``.
    Generated (row swaps as tuple assignments): each ``if`` swaps the remaining entries of
    rows ``c`` and ``r`` and of the right-hand side."""
    a00, a01, a02 = M6[a, 0, 0], M6[a, 0, 1], M6[a, 0, 2]
    a03, a04, a05 = M6[a, 0, 3], M6[a, 0, 4], M6[a, 0, 5]
    a10, a11, a12 = M6[a, 1, 0], M6[a, 1, 1], M6[a, 1, 2]
    a13, a14, a15 = M6[a, 1, 3], M6[a, 1, 4], M6[a, 1, 5]
    a20, a21, a22 = M6[a, 2, 0], M6[a, 2, 1], M6[a, 2, 2]
    a23, a24, a25 = M6[a, 2, 3], M6[a, 2, 4], M6[a, 2, 5]
    a30, a31, a32 = M6[a, 3, 0], M6[a, 3, 1], M6[a, 3, 2]
    a33, a34, a35 = M6[a, 3, 3], M6[a, 3, 4], M6[a, 3, 5]
    a40, a41, a42 = M6[a, 4, 0], M6[a, 4, 1], M6[a, 4, 2]
    a43, a44, a45 = M6[a, 4, 3], M6[a, 4, 4], M6[a, 4, 5]
    a50, a51, a52 = M6[a, 5, 0], M6[a, 5, 1], M6[a, 5, 2]
    a53, a54, a55 = M6[a, 5, 3], M6[a, 5, 4], M6[a, 5, 5]
    b0, b1, b2 = V[x, 0], V[x, 1], V[x, 2]
    b3, b4, b5 = V[x, 3], V[x, 4], V[x, 5]
    # column 0
    if abs(a10) > abs(a00):
        a00, a01, a02, a03, a04, a05, b0, a10, a11, a12, a13, a14, a15, b1 = \
            a10, a11, a12, a13, a14, a15, b1, a00, a01, a02, a03, a04, a05, b0
    if abs(a20) > abs(a00):
        a00, a01, a02, a03, a04, a05, b0, a20, a21, a22, a23, a24, a25, b2 = \
            a20, a21, a22, a23, a24, a25, b2, a00, a01, a02, a03, a04, a05, b0
    if abs(a30) > abs(a00):
        a00, a01, a02, a03, a04, a05, b0, a30, a31, a32, a33, a34, a35, b3 = \
            a30, a31, a32, a33, a34, a35, b3, a00, a01, a02, a03, a04, a05, b0
    if abs(a40) > abs(a00):
        a00, a01, a02, a03, a04, a05, b0, a40, a41, a42, a43, a44, a45, b4 = \
            a40, a41, a42, a43, a44, a45, b4, a00, a01, a02, a03, a04, a05, b0
    if abs(a50) > abs(a00):
        a00, a01, a02, a03, a04, a05, b0, a50, a51, a52, a53, a54, a55, b5 = \
            a50, a51, a52, a53, a54, a55, b5, a00, a01, a02, a03, a04, a05, b0
    if a00 == 0.0:
        return False
    p0 = 1.0 / a00
    f = a10 * p0
    a11 -= f * a01
    a12 -= f * a02
    a13 -= f * a03
    a14 -= f * a04
    a15 -= f * a05
    b1 -= f * b0
    f = a20 * p0
    a21 -= f * a01
    a22 -= f * a02
    a23 -= f * a03
    a24 -= f * a04
    a25 -= f * a05
    b2 -= f * b0
    f = a30 * p0
    a31 -= f * a01
    a32 -= f * a02
    a33 -= f * a03
    a34 -= f * a04
    a35 -= f * a05
    b3 -= f * b0
    f = a40 * p0
    a41 -= f * a01
    a42 -= f * a02
    a43 -= f * a03
    a44 -= f * a04
    a45 -= f * a05
    b4 -= f * b0
    f = a50 * p0
    a51 -= f * a01
    a52 -= f * a02
    a53 -= f * a03
    a54 -= f * a04
    a55 -= f * a05
    b5 -= f * b0
    # column 1
    if abs(a21) > abs(a11):
        a11, a12, a13, a14, a15, b1, a21, a22, a23, a24, a25, b2 = \
            a21, a22, a23, a24, a25, b2, a11, a12, a13, a14, a15, b1
    if abs(a31) > abs(a11):
        a11, a12, a13, a14, a15, b1, a31, a32, a33, a34, a35, b3 = \
            a31, a32, a33, a34, a35, b3, a11, a12, a13, a14, a15, b1
    if abs(a41) > abs(a11):
        a11, a12, a13, a14, a15, b1, a41, a42, a43, a44, a45, b4 = \
            a41, a42, a43, a44, a45, b4, a11, a12, a13, a14, a15, b1
    if abs(a51) > abs(a11):
        a11, a12, a13, a14, a15, b1, a51, a52, a53, a54, a55, b5 = \
            a51, a52, a53, a54, a55, b5, a11, a12, a13, a14, a15, b1
    if a11 == 0.0:
        return False
    p1 = 1.0 / a11
    f = a21 * p1
    a22 -= f * a12
    a23 -= f * a13
    a24 -= f * a14
    a25 -= f * a15
    b2 -= f * b1
    f = a31 * p1
    a32 -= f * a12
    a33 -= f * a13
    a34 -= f * a14
    a35 -= f * a15
    b3 -= f * b1
    f = a41 * p1
    a42 -= f * a12
    a43 -= f * a13
    a44 -= f * a14
    a45 -= f * a15
    b4 -= f * b1
    f = a51 * p1
    a52 -= f * a12
    a53 -= f * a13
    a54 -= f * a14
    a55 -= f * a15
    b5 -= f * b1
    # column 2
    if abs(a32) > abs(a22):
        a22, a23, a24, a25, b2, a32, a33, a34, a35, b3 = \
            a32, a33, a34, a35, b3, a22, a23, a24, a25, b2
    if abs(a42) > abs(a22):
        a22, a23, a24, a25, b2, a42, a43, a44, a45, b4 = \
            a42, a43, a44, a45, b4, a22, a23, a24, a25, b2
    if abs(a52) > abs(a22):
        a22, a23, a24, a25, b2, a52, a53, a54, a55, b5 = \
            a52, a53, a54, a55, b5, a22, a23, a24, a25, b2
    if a22 == 0.0:
        return False
    p2 = 1.0 / a22
    f = a32 * p2
    a33 -= f * a23
    a34 -= f * a24
    a35 -= f * a25
    b3 -= f * b2
    f = a42 * p2
    a43 -= f * a23
    a44 -= f * a24
    a45 -= f * a25
    b4 -= f * b2
    f = a52 * p2
    a53 -= f * a23
    a54 -= f * a24
    a55 -= f * a25
    b5 -= f * b2
    # column 3
    if abs(a43) > abs(a33):
        a33, a34, a35, b3, a43, a44, a45, b4 = \
            a43, a44, a45, b4, a33, a34, a35, b3
    if abs(a53) > abs(a33):
        a33, a34, a35, b3, a53, a54, a55, b5 = \
            a53, a54, a55, b5, a33, a34, a35, b3
    if a33 == 0.0:
        return False
    p3 = 1.0 / a33
    f = a43 * p3
    a44 -= f * a34
    a45 -= f * a35
    b4 -= f * b3
    f = a53 * p3
    a54 -= f * a34
    a55 -= f * a35
    b5 -= f * b3
    # column 4
    if abs(a54) > abs(a44):
        a44, a45, b4, a54, a55, b5 = \
            a54, a55, b5, a44, a45, b4
    if a44 == 0.0:
        return False
    p4 = 1.0 / a44
    f = a54 * p4
    a55 -= f * a45
    b5 -= f * b4
    # column 5
    if a55 == 0.0:
        return False
    p5 = 1.0 / a55
    y5 = b5 * p5
    y4 = (b4 - a45 * y5) * p4
    y3 = (b3 - a34 * y4 - a35 * y5) * p3
    y2 = (b2 - a23 * y3 - a24 * y4 - a25 * y5) * p2
    y1 = (b1 - a12 * y2 - a13 * y3 - a14 * y4 - a15 * y5) * p1
    y0 = (b0 - a01 * y1 - a02 * y2 - a03 * y3 - a04 * y4 - a05 * y5) * p0
    V[y, 0], V[y, 1], V[y, 2] = y0, y1, y2
    V[y, 3], V[y, 4], V[y, 5] = y3, y4, y5
    return True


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

    ``pinv_method = 0``: Gaussian elimination (:func:`gauss_solve`) when
    :func:`certified_regular` (the singularity check of the same step) shows ``J_B`` regular;
    otherwise, and for methods 1 and 2, ``J^+`` of :func:`inverse` (which decides the rule), then the product (for
    ``pinv_method = 2`` the reference's ``pinv(J) @ x`` bit for bit).
    """
    if ip[I_PINV_METHOD] == 0 and certified_regular(ip, fp, M6, V) \
            and gauss_solve(M6, M6_JB, V, x, y):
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

