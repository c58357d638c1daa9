"""Compiled pose of the four-dot square target: IPPE (two closed-form poses) + Levenberg-Marquardt.

The hot loop of the noisy Sec. 11 twin (:mod:`smcvs.sim.fast_twin`) estimates a pose every
vision frame; :func:`smcvs.vision.pose.estimate_pose` (``cv2.solvePnPGeneric`` with
``SOLVEPNP_IPPE_SQUARE``, then ``cv2.solvePnPRefineLM``) stays the reference and the default
everywhere else. :func:`estimate_square` reproduces its steps for ``centroid_correction=False``:

1. **IPPE** (Collins & Bartoli 2014, "Infinitesimal Plane-based Pose Estimation", IJCV 109:
   252-286): the homography ``H`` (``H_22 = 1``) of the canonical square
   ``(-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2)`` onto the normalised image points
   (exact for four points); its Jacobian at the square's centre ``J = [[h00 - h20 h02,
   h01 - h21 h02], [h10 - h20 h12, h11 - h21 h12]]`` and the image ``v = (h02, h12)`` of the
   centre; ``R_v`` the rotation taking the line of sight ``(v, 1)`` to the optical axis,
   ``A = B^-1 J`` with ``B`` the first two columns of ``R_v^T`` minus ``v`` times its third
   row (IPPE eq. 22); ``gamma`` the largest singular value of ``A``, ``R~ = A / gamma`` and the
   two completions ``b = +-(sqrt(1 - |R~ col 0|^2), sign sqrt(1 - |R~ col 1|^2))`` of its
   columns to unit vectors (IPPE eqs. 25-29; as OpenCV, no clamp of the square roots: a view
   with an edge parallel to the image plane can give NaN, see :mod:`smcvs.vision.pose`); the
   rotations ``R_v [r1 r2 r1 x r2]`` and, for each, the least-squares translation of the
   normalised reprojection (IPPE Sec. 6). The two poses are ordered as ``solvePnPGeneric``
   returns them: by their float32 RMS error in normalised coordinates.
2. **Selection** as ``vision.pose._solve`` / ``_closed_form`` / ``_usable``: the finite poses with
   the target's centre in front of the camera; of those the one whose rotation is the closest
   to the guess (``acos((tr(R_a^T R_b) - 1) / 2)``, the first on a tie); none usable: the
   reference would try its fallbacks (generic IPPE, SQPnP), the kernel says
   :data:`POSE_FALLBACK` and its caller runs the reference instead; a quadrilateral of
   (numerically) zero area -- OpenCV's ``|det| < 1e-9`` of its closed-form square homography,
   ``det = (s/2) sum_i x_i x x_{i+1}``, twice the area in normalised units -- or a zero
   ``gamma`` (below float32 epsilon), where IPPE-square raises: :data:`POSE_DEGENERATE`, the
   reference's ``'degenerate'`` rejection.
3. **Levenberg-Marquardt** of the pixel reprojection error (8 residuals) in the parameters
   ``p = [v, t]`` (rotation vector, translation) as OpenCV 5's ``LevMarq`` runs it for
   ``solvePnPRefineLM`` (its settings: at most 100 iterations, step tolerance ``1e-14`` on
   ``||x||^2``, small energy ``1e-28``, geodesic acceleration on; its defaults otherwise):
   ``lambda`` from ``1e-4``, the damping ``lambda diag(J^T J)`` clamped to ``[1e-6, 1e32]``,
   ``(J^T J + D) x = -J^T b``; the geodesic correction ``x_geo`` from the second directional
   difference at ``hGeo = 1e-4`` (added at half weight when ``|x_geo| < |x|``); a step that
   raises the energy ``||b||^2`` multiplies ``lambda`` by a doubling factor (2, 4, 8, ...), an
   accepted one by ``max(1/3, 1 - (2 q - 1)^3)`` with ``q`` the ratio of the actual to the
   predicted decrease; stop after an accepted step whose gradient is below 1e-6, whose
   ``||x||^2`` is below 1e-14 or whose relative energy decrease is below 1e-6, or after 100
   attempts. The Jacobian is ``cv2.projectPoints``'s (Rodrigues' derivative in the closed form
   of Gallego & Yezzi 2015). The refined pose is kept when it is finite, in front of the
   camera and its RMS pixel error is not above the closed form's (``_solve``).

Agreement with OpenCV (tests/test_fast_twin_pose.py), over 1000-1500 noisy views of the twin:
the closed form to 1e-10 m / rad (so the same IPPE choice); the refined pose to a median of
1e-8 and at most 2e-6 m / 2e-5 rad. That is OpenCV's own reproducibility: its stopping rule
(relative energy decrease 1e-6) leaves the minimum unreached, and its geodesic step divides
rounding errors by ``hGeo^2 = 1e-8``, so that the same loop moves by 4e-8 (median) and 3e-7
(max) when the image points move by 1e-13 px; four orders below the pose noise itself
(5e-3 rad at 0.25 px). The same rejections ('degenerate'); where OpenCV would go on to its
fallback solvers, :data:`POSE_FALLBACK`.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

from ._fast_cache import flush_stale_cache

__all__ = ["POSE_OK", "POSE_DEGENERATE", "POSE_FALLBACK", "estimate_square", "ippe_square",
           "lm_refine", "LM_MAX_ITER", "LM_EPS"]

#: statuses of :func:`estimate_square`
POSE_OK, POSE_DEGENERATE, POSE_FALLBACK = 0, 1, 2
#: the reference's LM criteria (``vision.pose._LM_CRITERIA``)
LM_MAX_ITER, LM_EPS = 100, 1e-14
#: OpenCV 5's ``LevMarq::Settings`` defaults that ``solvePnPRefineLM`` keeps: initial lambda,
#: its up and down factors, the geodesic acceleration's step and scale
LM_LAMBDA0, LM_UP, LM_DOWN, LM_HGEO, LM_GEOSCALE = 1e-4, 2.0, 3.0, 1e-4, 0.5
_FLT_EPS = 1.1920928955078125e-07


@njit(cache=True)
def _rotation_to_z(ax, ay, az, Ra):
    """``Ra`` (3x3): the rotation taking the direction ``(ax, ay, az)`` to ``+z`` (the rotation
    about ``a x z``; a half turn about x for ``a = -z``)."""
    nrm = math.sqrt(ax * ax + ay * ay + az * az)
    ax, ay, az = ax / nrm, ay / nrm, az / nrm
    Ra[:, :] = 0.0
    if abs(1.0 + az) < _FLT_EPS:
        Ra[0, 0], Ra[1, 1], Ra[2, 2] = 1.0, 1.0, -1.0
        return
    d = 1.0 / (1.0 + az)
    Ra[0, 0], Ra[0, 1], Ra[0, 2] = 1.0 - ax * ax * d, -ax * ay * d, -ax
    Ra[1, 0], Ra[1, 1], Ra[1, 2] = -ax * ay * d, 1.0 - ay * ay * d, -ay
    Ra[2, 0], Ra[2, 1], Ra[2, 2] = ax, ay, 1.0 - (ax * ax + ay * ay) * d


@njit(cache=True)
def _square_homography(xn, half, H):
    """``H`` (``H_22 = 1``) of the canonical square's corners (``half`` = s/2) onto ``xn``
    (4x2, IPPE order); returns False for a quadrilateral of zero area (``|det| < 1e-9``)."""
    area2 = 0.0
    for i in range(4):
        j = (i + 1) % 4
        area2 += xn[i, 0] * xn[j, 1] - xn[j, 0] * xn[i, 1]
    if abs(half * area2) < 1e-9:
        return False
    # unit square (0,0),(1,0),(1,1),(0,1) -> corners 0..3 (Heckbert 1989, square to quad)
    dx1, dx2 = xn[1, 0] - xn[2, 0], xn[3, 0] - xn[2, 0]
    dy1, dy2 = xn[1, 1] - xn[2, 1], xn[3, 1] - xn[2, 1]
    sx = xn[0, 0] - xn[1, 0] + xn[2, 0] - xn[3, 0]
    sy = xn[0, 1] - xn[1, 1] + xn[2, 1] - xn[3, 1]
    den = dx1 * dy2 - dy1 * dx2
    if den == 0.0:
        return False
    g = (sx * dy2 - sy * dx2) / den
    h = (dx1 * sy - dy1 * sx) / den
    a, b, c = xn[1, 0] - xn[0, 0] + g * xn[1, 0], xn[3, 0] - xn[0, 0] + h * xn[3, 0], xn[0, 0]
    d, e, f = xn[1, 1] - xn[0, 1] + g * xn[1, 1], xn[3, 1] - xn[0, 1] + h * xn[3, 1], xn[0, 1]
    # compose with (x, y) -> (u, v) = ((x + half) / (2 half), (half - y) / (2 half))
    k = 0.5 / half
    Hq = ((a, b, c), (d, e, f), (g, h, 1.0))
    for r in range(3):
        H[r, 0] = Hq[r][0] * k
        H[r, 1] = -Hq[r][1] * k
        H[r, 2] = 0.5 * Hq[r][0] + 0.5 * Hq[r][1] + Hq[r][2]
    s = H[2, 2]
    for r in range(3):
        for cc in range(3):
            H[r, cc] /= s
    return True


@njit(cache=True)
def _float32_rms(obj, xn, R, t):
    """IPPE's ordering error: the float32 RMS of the normalised reprojection (``K = I``)."""
    err = np.float32(0.0)
    for i in range(4):
        X = R[0, 0] * obj[i, 0] + R[0, 1] * obj[i, 1] + R[0, 2] * obj[i, 2] + t[0]
        Y = R[1, 0] * obj[i, 0] + R[1, 1] * obj[i, 1] + R[1, 2] * obj[i, 2] + t[1]
        Z = R[2, 0] * obj[i, 0] + R[2, 1] * obj[i, 1] + R[2, 2] * obj[i, 2] + t[2]
        dx = np.float32(X / Z - xn[i, 0])
        dy = np.float32(Y / Z - xn[i, 1])
        err += dx * dx + dy * dy
    return math.sqrt(np.float32(err / np.float32(8.0)))


@njit(cache=True)
def ippe_square(obj, xn, half, Rs, ts):
    """The two IPPE poses of the square (module notes, step 1) into ``Rs`` (2, 3, 3) and
    ``ts`` (2, 3), ordered by their float32 reprojection error.

    Parameters
    ----------
    obj : ndarray (4, 3)
        The corners in IPPE order (``z = 0``).
    xn : ndarray (4, 2)
        Their normalised image points ``((u - u0) / px, (v - v0) / py)``.
    half : float
        Half the side (m).
    Rs, ts : ndarray
        Outputs.

    Returns
    -------
    bool
        False where IPPE-square raises (degenerate quadrilateral or ``gamma`` = 0).
    """
    H = np.empty((3, 3))
    if not _square_homography(xn, half, H):
        return False
    j00, j01 = H[0, 0] - H[2, 0] * H[0, 2], H[0, 1] - H[2, 1] * H[0, 2]
    j10, j11 = H[1, 0] - H[2, 0] * H[1, 2], H[1, 1] - H[2, 1] * H[1, 2]
    p, q = H[0, 2], H[1, 2]
    Ra = np.empty((3, 3))
    _rotation_to_z(p, q, 1.0, Ra)
    Rv = Ra.T
    b00, b01 = Rv[0, 0] - p * Rv[2, 0], Rv[0, 1] - p * Rv[2, 1]
    b10, b11 = Rv[1, 0] - q * Rv[2, 0], Rv[1, 1] - q * Rv[2, 1]
    di = 1.0 / (b00 * b11 - b01 * b10)
    a00 = di * (b11 * j00 - b01 * j10)
    a01 = di * (b11 * j01 - b01 * j11)
    a10 = di * (-b10 * j00 + b00 * j10)
    a11 = di * (-b10 * j01 + b00 * j11)
    s00, s01, s11 = a00 * a00 + a01 * a01, a00 * a10 + a01 * a11, a10 * a10 + a11 * a11
    g2 = 0.5 * (s00 + s11 + math.sqrt((s00 - s11) * (s00 - s11) + 4.0 * s01 * s01))
    if not g2 >= 0.0:
        return False
    gamma = math.sqrt(g2)
    if gamma < _FLT_EPS:
        return False
    r00, r01, r10, r11 = a00 / gamma, a01 / gamma, a10 / gamma, a11 / gamma
    x0 = 1.0 - r00 * r00 - r10 * r10
    x1 = 1.0 - r01 * r01 - r11 * r11
    c0 = math.sqrt(x0) if x0 >= 0.0 else math.nan  # OpenCV: no clamp (module notes)
    c1 = math.sqrt(x1) if x1 >= 0.0 else math.nan
    if -r00 * r01 - r10 * r11 < 0.0:
        c1 = -c1
    M = np.empty((3, 3))
    err = np.empty(2)
    for k in range(2):
        sg = 1.0 if k == 0 else -1.0
        b0, b1 = sg * c0, sg * c1
        M[0, 0], M[1, 0], M[2, 0] = r00, r10, b0
        M[0, 1], M[1, 1], M[2, 1] = r01, r11, b1
        M[0, 2] = r10 * b1 - b0 * r11
        M[1, 2] = b0 * r01 - r00 * b1
        M[2, 2] = r00 * r11 - r01 * r10
        for i in range(3):
            for j in range(3):
                Rs[k, i, j] = Rv[i, 0] * M[0, j] + Rv[i, 1] * M[1, j] + Rv[i, 2] * M[2, j]
        _translation(obj, xn, Rs[k], ts[k])
        err[k] = _float32_rms(obj, xn, Rs[k], ts[k])
    if not err[0] < err[1]:  # solvePnPGeneric's order: the smaller float32 error first
        for i in range(3):
            ts[0, i], ts[1, i] = ts[1, i], ts[0, i]
            for j in range(3):
                Rs[0, i, j], Rs[1, i, j] = Rs[1, i, j], Rs[0, i, j]
    return True


@njit(cache=True)
def _translation(obj, xn, R, t):
    """Least-squares ``t`` of ``x_i (R p_i + t)_z = (R p_i + t)_x`` (and y), the normal
    equations of IPPE Sec. 6 solved by the adjugate."""
    A00 = A11 = 4.0
    A02 = A12 = A22 = 0.0
    b0 = b1 = b2 = 0.0
    for i in range(4):
        rx = R[0, 0] * obj[i, 0] + R[0, 1] * obj[i, 1]
        ry = R[1, 0] * obj[i, 0] + R[1, 1] * obj[i, 1]
        rz = R[2, 0] * obj[i, 0] + R[2, 1] * obj[i, 1]
        u, v = -xn[i, 0], -xn[i, 1]
        A02 += u
        A12 += v
        A22 += u * u + v * v
        bx, by = -u * rz - rx, -v * rz - ry
        b0 += bx
        b1 += by
        b2 += u * bx + v * by
    det = A00 * A11 * A22 - A00 * A12 * A12 - A02 * A11 * A02
    inv = 1.0 / det
    t[0] = inv * ((A11 * A22 - A12 * A12) * b0 + A02 * A12 * b1 - A02 * A11 * b2)
    t[1] = inv * (A12 * A02 * b0 + (A00 * A22 - A02 * A02) * b1 - A00 * A12 * b2)
    t[2] = inv * (-A11 * A02 * b0 - A00 * A12 * b1 + A00 * A11 * b2)


@njit(cache=True)
def rodrigues(v, R):
    """``R`` (3x3) of the rotation vector ``v``: :func:`smcvs.spatial.thetau_to_rotation`
    (Rodrigues' formula, its second-order series below ``theta = 1e-8``)."""
    th = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if th < 1e-8:
        a, b = 1.0, 0.5
    else:
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / (th * th)
    K = ((0.0, -v[2], v[1]), (v[2], 0.0, -v[0]), (-v[1], v[0], 0.0))
    for i in range(3):
        for j in range(3):
            k2 = K[i][0] * K[0][j] + K[i][1] * K[1][j] + K[i][2] * K[2][j]
            R[i, j] = (1.0 if i == j else 0.0) + a * K[i][j] + b * k2


@njit(cache=True)
def rot2vec(R, v):
    """The rotation vector of ``R`` as IPPE returns it: ``theta = acos((tr R - 1) / 2)`` (NaN
    outside [-1, 1], as OpenCV's ``acos``), ``v = theta / (2 sin theta) vee(R - R^T)``, zero
    below float32 epsilon."""
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    w = math.acos(c) if -1.0 <= c <= 1.0 else math.nan
    d = 1.0 / (2.0 * math.sin(w)) * w
    if w < _FLT_EPS:
        v[0] = v[1] = v[2] = 0.0
        return
    v[0] = d * (R[2, 1] - R[1, 2])
    v[1] = d * (R[0, 2] - R[2, 0])
    v[2] = d * (R[1, 0] - R[0, 1])


@njit(cache=True)
def _residuals(obj, uv, cam, p, b, J, with_jac, R, dR):
    """Pixel residuals ``b = proj - uv`` (8) at ``p = [v, t]`` (rotation vector, translation)
    and, with ``with_jac``, their Jacobian ``d b / d p`` (8x6), as ``cv2.projectPoints``:
    ``dR/dv_k = (v_k [v]x + [v x (I - R) e_k]x) R / theta^2`` (Gallego & Yezzi 2015, J. Math.
    Imaging Vis. 51: 378-384), ``[e_k]x`` at ``theta = 0``; ``R`` (3x3) and ``dR`` (3x3x3) are
    workspace."""
    fx, fy, cx, cy = cam[0], cam[1], cam[2], cam[3]
    rodrigues(p[:3], R)
    if with_jac:
        th2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2]
        for k in range(3):
            if th2 < 1e-30:
                s0, s1, s2 = (1.0 if k == 0 else 0.0), (1.0 if k == 1 else 0.0), \
                    (1.0 if k == 2 else 0.0)
                S = ((0.0, -s2, s1), (s2, 0.0, -s0), (-s1, s0, 0.0))
                for i in range(3):
                    for j in range(3):
                        dR[k, i, j] = S[i][j]
                continue
            # w = v x ((I - R) e_k)
            m0 = (1.0 if k == 0 else 0.0) - R[0, k]
            m1 = (1.0 if k == 1 else 0.0) - R[1, k]
            m2 = (1.0 if k == 2 else 0.0) - R[2, k]
            w0 = p[1] * m2 - p[2] * m1
            w1 = p[2] * m0 - p[0] * m2
            w2 = p[0] * m1 - p[1] * m0
            vk = p[k]
            S = ((0.0, -(vk * p[2] + w2), vk * p[1] + w1),
                 (vk * p[2] + w2, 0.0, -(vk * p[0] + w0)),
                 (-(vk * p[1] + w1), vk * p[0] + w0, 0.0))
            for i in range(3):
                for j in range(3):
                    dR[k, i, j] = (S[i][0] * R[0, j] + S[i][1] * R[1, j]
                                   + S[i][2] * R[2, j]) / th2
    for i in range(4):
        X = R[0, 0] * obj[i, 0] + R[0, 1] * obj[i, 1] + R[0, 2] * obj[i, 2] + p[3]
        Y = R[1, 0] * obj[i, 0] + R[1, 1] * obj[i, 1] + R[1, 2] * obj[i, 2] + p[4]
        Z = R[2, 0] * obj[i, 0] + R[2, 1] * obj[i, 1] + R[2, 2] * obj[i, 2] + p[5]
        iz = 1.0 / Z
        b[2 * i] = fx * X * iz + cx - uv[i, 0]
        b[2 * i + 1] = fy * Y * iz + cy - uv[i, 1]
        if with_jac:
            ux, uz = fx * iz, -fx * X * iz * iz
            vy, vz = fy * iz, -fy * Y * iz * iz
            for k in range(3):
                dX = dR[k, 0, 0] * obj[i, 0] + dR[k, 0, 1] * obj[i, 1] + dR[k, 0, 2] * obj[i, 2]
                dY = dR[k, 1, 0] * obj[i, 0] + dR[k, 1, 1] * obj[i, 1] + dR[k, 1, 2] * obj[i, 2]
                dZ = dR[k, 2, 0] * obj[i, 0] + dR[k, 2, 1] * obj[i, 1] + dR[k, 2, 2] * obj[i, 2]
                J[2 * i, k] = ux * dX + uz * dZ
                J[2 * i + 1, k] = vy * dY + vz * dZ
            J[2 * i, 3], J[2 * i, 4], J[2 * i, 5] = ux, 0.0, uz
            J[2 * i + 1, 3], J[2 * i + 1, 4], J[2 * i + 1, 5] = 0.0, vy, vz


@njit(cache=True)
def _sq8(b):
    s = 0.0
    for k in range(8):
        s += b[k] * b[k]
    return s


@njit(cache=True)
def _solve6(A, rhs, x, M, y):
    """``A x = rhs`` (6x6) by Gaussian elimination with partial pivoting (``M`` 6x6 and ``y``
    (6) workspace); False if singular."""
    M[:, :] = A
    y[:] = rhs
    for c in range(6):
        piv = c
        for r in range(c + 1, 6):
            if abs(M[r, c]) > abs(M[piv, c]):
                piv = r
        if M[piv, c] == 0.0 or not math.isfinite(M[piv, c]):
            return False
        if piv != c:
            for k in range(6):
                M[c, k], M[piv, k] = M[piv, k], M[c, k]
            y[c], y[piv] = y[piv], y[c]
        for r in range(c + 1, 6):
            f = M[r, c] / M[c, c]
            for k in range(c, 6):
                M[r, k] -= f * M[c, k]
            y[r] -= f * y[c]
    for c in range(5, -1, -1):
        s = y[c]
        for k in range(c + 1, 6):
            s -= M[c, k] * x[k]
        x[c] = s / M[c, c]
    return True


@njit(cache=True)
def rms_px(obj, uv, cam, p):
    """RMS pixel reprojection error over the 8 coordinates at ``p = [v, t]``
    (``vision.pose._rms``)."""
    b = np.empty(8)
    J = np.empty((8, 6))
    _residuals(obj, uv, cam, p, b, J, False, np.empty((3, 3)), np.empty((3, 3, 3)))
    return math.sqrt(_sq8(b) / 8.0)


@njit(cache=True)
def _normal(J, b, jtj, jtb):
    for i in range(6):
        for j in range(6):
            s = 0.0
            for k in range(8):
                s += J[k, i] * J[k, j]
            jtj[i, j] = s
        s = 0.0
        for k in range(8):
            s += J[k, i] * b[k]
        jtb[i] = s


@njit(cache=True)
def lm_refine(obj, uv, cam, p0, p):
    """Levenberg-Marquardt of the pixel reprojection error from ``p0 = [v, t]`` into ``p``
    (module notes, step 3: OpenCV 5's ``LevMarq`` with the settings of
    ``solvePnPRefineLM``); returns the iterations taken (-1: a non-finite energy, ``p`` is
    then the last accepted point, as the reference's)."""
    b = np.empty(8)
    J = np.empty((8, 6))
    jtj = np.empty((6, 6))
    A = np.empty((6, 6))
    jtb = np.empty(6)
    diag = np.empty(6)
    lmd = np.empty(6)
    x = np.zeros(6)
    xg = np.zeros(6)
    rhs = np.empty(6)
    q = np.empty(6)
    bv = np.empty(8)
    Jd = np.empty((8, 6))
    R = np.empty((3, 3))
    dR = np.empty((3, 3, 3))
    M = np.empty((6, 6))
    y = np.empty(6)
    p[:] = p0
    _residuals(obj, uv, cam, p, b, J, True, R, dR)
    energy = _sq8(b)
    old = energy
    up, lam = LM_UP, LM_LAMBDA0
    it = 0
    small = False
    xn = quality = 0.0
    while True:
        _normal(J, b, jtj, jtb)
        gmax = 0.0
        for i in range(6):
            gmax = max(gmax, abs(jtb[i]))
            diag[i] = jtj[i, i]
        while True:
            A[:, :] = jtj
            for i in range(6):
                lmd[i] = min(max(diag[i] * lam, 1e-6), 1e32)
                A[i, i] = lmd[i] + diag[i]
                rhs[i] = -jtb[i]
            solved = _solve6(A, rhs, x, M, y)
            cost = 0.0
            if solved:
                jac_cost = 0.0
                xn = 0.0
                for i in range(6):
                    jac_cost += x[i] * (jtb[i] - lmd[i] * x[i])
                    xn += x[i] * x[i]
                jac_cost *= -0.5
                # geodesic acceleration (hGeo, geoScale)
                for i in range(6):
                    q[i] = p[i] + LM_HGEO * x[i]
                _residuals(obj, uv, cam, q, bv, Jd, False, R, dR)
                for i in range(6):
                    s = 0.0
                    for k in range(8):
                        s += J[k, i] * bv[k]
                    rhs[i] = -((s + jtb[i] * (LM_HGEO - 1.0) + lmd[i] * x[i] * LM_HGEO)
                               / (LM_HGEO * LM_HGEO))
                if _solve6(A, rhs, xg, M, y):
                    num = den = 0.0
                    for i in range(6):
                        num += xg[i] * xg[i]
                        den += x[i] * x[i]
                    if math.sqrt(num / den) < 1.0:
                        for i in range(6):
                            x[i] += xg[i] * LM_GEOSCALE
                for i in range(6):
                    q[i] = p[i] + x[i]
                _residuals(obj, uv, cam, q, bv, Jd, False, R, dR)
                energy = _sq8(bv)
                if not (energy >= 0.0):  # NaN
                    return -1
                cost = old - energy
                quality = cost / jac_cost
            if not solved or cost < 0.0:
                lam *= up
                up *= 2.0
                accepted = False
            else:
                lam *= max(1.0 / LM_DOWN, 1.0 - (2.0 * quality - 1.0) ** 3)
                up = LM_UP
                small = (gmax < 1e-6 or xn < LM_EPS or cost / energy < 1e-6
                         or energy < LM_EPS * LM_EPS)
                p[:] = q
                old = energy
                accepted = True
            it += 1
            done = it >= LM_MAX_ITER or lam >= 1e32 or (accepted and small)
            if accepted or done:
                break
        if done:
            return it
        _residuals(obj, uv, cam, p, b, J, True, R, dR)


@njit(cache=True)
def _usable(p):
    """``vision.pose._usable``: finite, and the target's centre in front of the camera."""
    for i in range(6):
        if not math.isfinite(p[i]):
            return False
    return p[5] > 0.0


@njit(cache=True)
def estimate_square(uv, obj, cam, half, guess, use_guess, refine, cMo):
    """``estimate_pose(uv, camera, target, guess=guess, refine=refine,
    centroid_correction=False)`` for an undistorted camera (module notes).

    Parameters
    ----------
    uv : ndarray (4, 2)
        Dot pixels in model order ``O_p1..O_p4``.
    obj : ndarray (4, 3)
        The target's points in IPPE order (``target.points[IPPE_ORDER]``).
    cam : ndarray (4,)
        ``px, py, u0, v0``.
    half : float
        Half the side of the square (m).
    guess : ndarray (4, 4)
        The prior pose: with ``use_guess``, the IPPE solution whose rotation is the closest to
        its rotation is kept.
    use_guess : bool
        Select by the guess; False (the reference's ``guess=None``): the solution of the
        smaller RMS pixel reprojection error.
    refine : bool
        Run the LM refinement.
    cMo : ndarray (4, 4)
        Output: the pose.

    Returns
    -------
    int
        :data:`POSE_OK`, :data:`POSE_DEGENERATE` (the reference rejects the frame as
        ``'degenerate'``) or :data:`POSE_FALLBACK` (the reference would try its fallback
        solvers: run it).
    """
    img = np.empty((4, 2))
    xn = np.empty((4, 2))
    for i in range(4):  # IPPE order: the model order reversed
        img[i, 0], img[i, 1] = uv[3 - i, 0], uv[3 - i, 1]
        xn[i, 0] = (img[i, 0] - cam[2]) / cam[0]
        xn[i, 1] = (img[i, 1] - cam[3]) / cam[1]
    Rs = np.empty((2, 3, 3))
    ts = np.empty((2, 3))
    if not ippe_square(obj, xn, half, Rs, ts):
        return POSE_DEGENERATE
    ps = np.empty((2, 6))
    R = np.empty((3, 3))
    best, best_angle = -1, math.inf
    for k in range(2):
        rot2vec(Rs[k], ps[k, :3])
        ps[k, 3:] = ts[k]
        if not _usable(ps[k]):
            continue
        if use_guess:
            rodrigues(ps[k, :3], R)
            tr = 0.0
            for i in range(3):
                for j in range(3):
                    tr += R[i, j] * guess[i, j]
            ang = math.acos(min(1.0, max(-1.0, 0.5 * (tr - 1.0))))
        else:
            ang = rms_px(obj, img, cam, ps[k])
        if best < 0 or ang < best_angle:
            best, best_angle = k, ang
    if best < 0:
        return POSE_FALLBACK
    p = ps[best].copy()
    if refine:
        pl = np.empty(6)
        lm_refine(obj, img, cam, p, pl)
        if _usable(pl) and rms_px(obj, img, cam, pl) <= rms_px(obj, img, cam, p):
            p = pl
    rodrigues(p[:3], R)
    cMo[:, :] = 0.0
    for i in range(3):
        for j in range(3):
            cMo[i, j] = R[i, j]
        cMo[i, 3] = p[3 + i]
    cMo[3, 3] = 1.0
    return POSE_OK


# Numba's cache: this module's kernels are keyed on this file only (see _fast_cache); the twin's
# kernel lists it in its own digest (_fast_twin._MODULES).
SHARED_FORMULAS = ()
_MODULES = ()
_FLUSH = (sys.modules[__name__],)
run_one = estimate_square   # the kernel whose cache directory holds the digest stamp
flush_stale_cache(sys.modules[__name__])
