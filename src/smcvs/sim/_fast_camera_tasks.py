"""Compiled kernels of the camera tasks' exact-vision multi-rate loop (Numba).

The kernels mirror :mod:`smcvs.sim.camera_tasks` and the special case of
:class:`smcvs.sim.multirate.MultirateLoop` that the reproduction's 1 kHz runs use (server =
control = vision period, no processing delay, no IIR filter, backward-Euler derivatives, exact
vision, no modelling error); :mod:`smcvs.sim.fast_multirate` builds their inputs and checks
that a run is one of those.

============================  =================================================================
kernel                        reference
============================  =================================================================
:func:`fkine_jacob0`          ``DHRobot.fkine_all``, ``fkine`` and ``jacob0``
:func:`thetau`                :func:`smcvs.spatial.thetau` (with its near-pi branch)
:func:`poses`                 ``task.poses(q, t)`` of the three tasks (``cMo`` and the recorded
                              frame)
:func:`project`               ``vision_thread._project`` and ``CameraParameters.contains``
:func:`feature`               ``task.feature(cMo)`` and ``task.error``: the points of
                              ``FeaturePoints`` (IBVS, Sec. 6.1) or eq. 58 of
                              ``C*_M_C = c*M_o inv(cMo)`` (PBVS)
:func:`interaction`           ``FeaturePoints.interaction`` (Chaumette & Hutchinson eq. 11) and
                              ``FeaturePBVS.interaction`` (``interaction_thetau``)
:func:`task_jacobian`         ``J_s = L_s cVe eJe`` (eye-in-hand, eq. 3) and
                              ``J_s = -L_s cV_F J_O`` (``EyeToHand.jacobian``)
:func:`jacobian_rate`         :func:`smcvs.spatial.jacobian_rate` with ``L_s`` frozen (eq. 46)
:func:`control`               :mod:`smcvs.control.laws` (eqs. 27-28, 33-34, 39-40, 43-47)
:func:`run_one`               ``MultirateLoop._step``: capture, release, control, serve
============================  =================================================================

The products are plain loops (not NumPy's BLAS), so the floats agree with the reference to
rounding, not bit for bit. The singular values and the pseudoinverse of ``J_s`` (the loop's
singularity check and :func:`smcvs.control.inverses.pinv`) come from a one-sided Jacobi SVD
(:func:`svd_jacobi`), not LAPACK's ``gesdd``: the same to rounding, and 9 us a step cheaper.
Small arrays are allocated per step (tens of nanoseconds each).
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

from .. import spatial
from ._fast_cache import flush_stale_cache
from . import _fast_kernels as _K
from ._fast_kernels import rate_points, rate_step, sinc  # the reference's formulas, compiled

# task kinds
IBVS, PBVS_EYE_TO_HAND, PBVS_EYE_IN_HAND = 0, 1, 2
# law families, inverses, orders
SMC, CONTINUOUS = 0, 1
PINV, TRANSPOSE = 0, 1
VEL, ACC, JERK = 0, 1, 2
# integer parameters
I_TASK, I_FAMILY, I_ORDER, I_SURF, I_INVERSE, I_ESTIMATE, I_SECOND, I_SPEED = range(8)
N_IP = 8
# float parameters
(F_DT, F_TV, F_UPLUS, F_K1, F_K2, F_LG, F_RCOND, F_MINSIG, F_H, F_ALPHA, F_PX, F_PY, F_U0,
 F_V0, F_W, F_HI) = range(16)
N_FP = 16
# 4x4 matrices
M_BASE, M_TOOL, M_EMC, M_FMO, M_CMF, M_EMO, M_DCMO = range(7)
N_M = 7
# 6x6 matrices: cVe (eye-in-hand) or cV_F (eye-to-hand)
# status codes (sim.closed_loop.STOP_REASONS)
ST_OK, ST_BEHIND, ST_OUTSIDE, ST_SINGULAR_CONFIG, ST_SINGULAR, ST_NONFINITE_CMD, \
    ST_NONFINITE_STATE, ST_SPEED = range(8)


@njit(cache=True)
def mm(A, B):
    """``A @ B`` of two small matrices (plain loop, left-to-right sums)."""
    n, k = A.shape
    m = B.shape[1]
    C = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for r in range(k):
                s += A[i, r] * B[r, j]
            C[i, j] = s
    return C


@njit(cache=True)
def mv(A, x):
    """``A @ x``."""
    n, k = A.shape
    y = np.zeros(n)
    for i in range(n):
        s = 0.0
        for r in range(k):
            s += A[i, r] * x[r]
        y[i] = s
    return y


@njit(cache=True)
def inv_transform(M):
    """``inv(M) = [R^T, -R^T t]`` (:func:`smcvs.spatial.inv`)."""
    out = np.zeros((4, 4))
    for i in range(3):
        for j in range(3):
            out[i, j] = M[j, i]
        out[i, 3] = -(M[0, i] * M[0, 3] + M[1, i] * M[1, 3] + M[2, i] * M[2, 3])
    out[3, 3] = 1.0
    return out


@njit(cache=True)
def fkine_jacob0(q, dh, base, tool):
    """``F_M_E(q)`` and ``jacob0(q)`` (``DHRobot``: ``A_i = Rz(th) Tz(d) Tx(a) Rx(alpha)``,
    columns ``[z_i x (p_e - p_i); z_i]``); ``dh`` rows ``[d, a, offset, cos alpha, sin alpha]``."""
    T = np.zeros((7, 4, 4))
    T[0] = base
    A = np.zeros((4, 4))
    A[3, 3] = 1.0
    for i in range(6):
        th = q[i] + dh[i, 2]
        ct, st = math.cos(th), math.sin(th)
        ca, sa = dh[i, 3], dh[i, 4]
        a, d = dh[i, 1], dh[i, 0]
        A[0, 0], A[0, 1], A[0, 2], A[0, 3] = ct, -st * ca, st * sa, a * ct
        A[1, 0], A[1, 1], A[1, 2], A[1, 3] = st, ct * ca, -ct * sa, a * st
        A[2, 0], A[2, 1], A[2, 2], A[2, 3] = 0.0, sa, ca, d
        T[i + 1] = mm(T[i], A)
    fMe = mm(T[6], tool)
    J = np.zeros((6, 6))
    for i in range(6):
        z0, z1, z2 = T[i, 0, 2], T[i, 1, 2], T[i, 2, 2]
        d0 = fMe[0, 3] - T[i, 0, 3]
        d1 = fMe[1, 3] - T[i, 1, 3]
        d2 = fMe[2, 3] - T[i, 2, 3]
        J[0, i] = z1 * d2 - z2 * d1
        J[1, i] = z2 * d0 - z0 * d2
        J[2, i] = z0 * d1 - z1 * d0
        J[3, i], J[4, i], J[5, i] = z0, z1, z2
    return fMe, J


@njit(cache=True)
def thetau(R):
    """Angle-axis ``theta u`` of the rotation block of ``R`` (:func:`smcvs.spatial.thetau`)."""
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    w = np.array([0.5 * (R[2, 1] - R[1, 2]), 0.5 * (R[0, 2] - R[2, 0]),
                  0.5 * (R[1, 0] - R[0, 1])])
    s = math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
    theta = math.atan2(s, c)
    if c > -0.9:
        return w / sinc(theta)
    B = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            B[i, j] = (0.5 * (R[i, j] + R[j, i]) - (c if i == j else 0.0)) / (1.0 - c)
    k = 0
    for i in range(1, 3):
        if B[i, i] > B[k, k]:
            k = i
    u = B[:3, k] / math.sqrt(max(B[k, k], 1e-300))
    if u[0] * w[0] + u[1] * w[1] + u[2] * w[2] < 0.0:
        u = -u
    u = u / math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    return theta * u


@njit(cache=True)
def poses(ip, q, dh, mats):
    """``(cMo, F_M_E, J0, recorded frame)`` at ``q`` (``task.poses``): eye-in-hand
    ``cMo = inv(F_M_E eMc) F_M_O`` and the camera; eye-to-hand ``cMo = cMf F_M_E eMo`` and the
    marker frame."""
    fMe, J0 = fkine_jacob0(q, dh, mats[M_BASE], mats[M_TOOL])
    if ip[I_TASK] == PBVS_EYE_TO_HAND:
        fm = mm(fMe, mats[M_EMO])
        return mm(mats[M_CMF], fm), fMe, J0, fm
    fm = mm(fMe, mats[M_EMC])
    return mm(inv_transform(fm), mats[M_FMO]), fMe, J0, fm


@njit(cache=True)
def project_pixels(points, cMo, u0, v0, px, py, width, height, uv):
    """Pixels ``u = u0 + px X / Z``, ``v = v0 + py Y / Z`` of ``points`` (N, 3) at ``cMo`` into
    ``uv`` (N, 2), for the camera tasks and the Sec. 11 twin alike; the status ``ST_BEHIND`` (a
    dot at or behind the camera plane), ``ST_OUTSIDE`` (a pixel outside ``[-0.5, width - 0.5] x
    [-0.5, height - 0.5]``, ``CameraParameters.contains``) or ``ST_OK``."""
    n = points.shape[0]
    Z = np.zeros(n)
    for p in range(n):
        X = points[p, 0] * cMo[0, 0] + points[p, 1] * cMo[0, 1] + points[p, 2] * cMo[0, 2] \
            + cMo[0, 3]
        Y = points[p, 0] * cMo[1, 0] + points[p, 1] * cMo[1, 1] + points[p, 2] * cMo[1, 2] \
            + cMo[1, 3]
        Z[p] = points[p, 0] * cMo[2, 0] + points[p, 1] * cMo[2, 1] + points[p, 2] * cMo[2, 2] \
            + cMo[2, 3]
        uv[p, 0] = u0 + px * X / Z[p]
        uv[p, 1] = v0 + py * Y / Z[p]
    for p in range(n):
        if Z[p] <= 0.0:
            return ST_BEHIND
    for p in range(n):
        u, v = uv[p, 0], uv[p, 1]
        if not (u >= -0.5 and u <= width - 0.5 and v >= -0.5 and v <= height - 0.5):
            return ST_OUTSIDE
    return ST_OK


@njit(cache=True)
def project(fp, points, cMo, uv):
    """Pixels of ``points`` at ``cMo`` into ``uv`` (N, 2) with this module's camera slots of
    ``fp``: :func:`project_pixels`."""
    return project_pixels(points, cMo, fp[F_U0], fp[F_V0], fp[F_PX], fp[F_PY], fp[F_W],
                          fp[F_HI], uv)


@njit(cache=True)
def feature(ip, cMo, points, sref, mats):
    """``(e, aux, status)``: the error ``e = s - s_ref`` and what ``L_s`` needs (``aux``): for IBVS
    the rows ``[x, y, Z]`` of the points (``FeaturePoints``, ``s = [x_1, y_1, ...]``), for PBVS
    ``C*_M_C = c*M_o inv(cMo)`` and ``s`` (eq. 58, ``s_ref = 0``)."""
    if ip[I_TASK] == IBVS:
        n = points.shape[0]
        aux = np.zeros((n, 3))
        e = np.zeros(2 * n)
        for p in range(n):
            X = points[p, 0] * cMo[0, 0] + points[p, 1] * cMo[0, 1] \
                + points[p, 2] * cMo[0, 2] + cMo[0, 3]
            Y = points[p, 0] * cMo[1, 0] + points[p, 1] * cMo[1, 1] \
                + points[p, 2] * cMo[1, 2] + cMo[1, 3]
            Z = points[p, 0] * cMo[2, 0] + points[p, 1] * cMo[2, 1] \
                + points[p, 2] * cMo[2, 2] + cMo[2, 3]
            if Z <= 0.0:
                return e, aux, ST_BEHIND
            aux[p, 0], aux[p, 1], aux[p, 2] = X / Z, Y / Z, Z
            e[2 * p] = aux[p, 0] - sref[2 * p]
            e[2 * p + 1] = aux[p, 1] - sref[2 * p + 1]
        return e, aux, ST_OK
    csMc = mm(mats[M_DCMO], inv_transform(cMo))
    e = np.zeros(6)
    e[0], e[1], e[2] = csMc[0, 3], csMc[1, 3], csMc[2, 3]
    e[3:] = thetau(csMc)
    aux = np.zeros((4, 3))
    aux[:3, :3] = csMc[:3, :3]
    aux[3, :] = e[3:]
    return e, aux, ST_OK


@njit(cache=True)
def interaction(ip, aux):
    """``L_s``: of the image points (Chaumette & Hutchinson 2006 eq. 11, ``FeaturePoints``) or of
    the PBVS feature, ``[[c*R_c, 0], [0, L_thetau]]`` (``FeaturePBVS``, ``interaction_thetau``)."""
    if ip[I_TASK] == IBVS:
        n = aux.shape[0]
        L = np.zeros((2 * n, 6))
        for p in range(n):
            x, y, iZ = aux[p, 0], aux[p, 1], 1.0 / aux[p, 2]
            L[2 * p, 0] = -iZ
            L[2 * p, 2] = x * iZ
            L[2 * p, 3] = x * y
            L[2 * p, 4] = -(1.0 + x * x)
            L[2 * p, 5] = y
            L[2 * p + 1, 1] = -iZ
            L[2 * p + 1, 2] = y * iZ
            L[2 * p + 1, 3] = 1.0 + y * y
            L[2 * p + 1, 4] = -x * y
            L[2 * p + 1, 5] = -x
        return L
    L = np.zeros((6, 6))
    L[:3, :3] = aux[:3, :3]
    tu = aux[3]
    theta = math.sqrt(tu[0] * tu[0] + tu[1] * tu[1] + tu[2] * tu[2])
    for i in range(3):
        L[3 + i, 3 + i] = 1.0
    if theta < 1e-12:
        return L
    u = tu / theta
    S = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    half = sinc(theta / 2.0)
    b = 1.0 - sinc(theta) / (half * half)
    S2 = mm(S, S)
    for i in range(3):
        for j in range(3):
            L[3 + i, 3 + j] += (theta / 2.0) * S[i, j] + b * S2[i, j]
    return L


@njit(cache=True)
def twist_jacobian(ip, fMe, J0, mats, six):
    """The camera's twist Jacobian in C: ``cVe eJe`` (eye-in-hand; ``eJe = R^T jacob0``) or
    ``-cV_F [[I, [F_p_O]x], [0, I]] jacob0_O`` (``EyeToHand.twist_jacobian``)."""
    W = np.zeros((6, 6))
    if ip[I_TASK] != PBVS_EYE_TO_HAND:
        for r in range(3):
            for c in range(6):
                W[r, c] = fMe[0, r] * J0[0, c] + fMe[1, r] * J0[1, c] + fMe[2, r] * J0[2, c]
                W[3 + r, c] = fMe[0, r] * J0[3, c] + fMe[1, r] * J0[4, c] \
                    + fMe[2, r] * J0[5, c]
        return mm(six, W)
    eMo = mats[M_EMO]
    lv = np.zeros(3)
    for r in range(3):
        lv[r] = fMe[r, 0] * eMo[0, 3] + fMe[r, 1] * eMo[1, 3] + fMe[r, 2] * eMo[2, 3]
    po = np.zeros(3)
    for r in range(3):
        po[r] = fMe[r, 0] * eMo[0, 3] + fMe[r, 1] * eMo[1, 3] + fMe[r, 2] * eMo[2, 3] + fMe[r, 3]
    for c in range(6):  # jacob0 of O: v_O = v_E - [lever]x w, then the reference point F
        w0, w1, w2 = J0[3, c], J0[4, c], J0[5, c]
        v0 = J0[0, c] - (lv[1] * w2 - lv[2] * w1)
        v1 = J0[1, c] - (lv[2] * w0 - lv[0] * w2)
        v2 = J0[2, c] - (lv[0] * w1 - lv[1] * w0)
        W[0, c] = v0 + (po[1] * w2 - po[2] * w1)
        W[1, c] = v1 + (po[2] * w0 - po[0] * w2)
        W[2, c] = v2 + (po[0] * w1 - po[1] * w0)
        W[3, c], W[4, c], W[5, c] = w0, w1, w2
    return -mm(six, W)


@njit(cache=True)
def task_jacobian(ip, q, L, dh, mats, six):
    """The controller's ``J_s(q)`` with the feature's ``L_s`` (``task.model(errors)`` without
    modelling errors): ``L_s`` times :func:`twist_jacobian` at ``q``."""
    fMe, J0 = fkine_jacob0(q, dh, mats[M_BASE], mats[M_TOOL])
    return mm(L, twist_jacobian(ip, fMe, J0, mats, six))


@njit(cache=True)
def jacobian_rate(ip, fp, q, qd, L, dh, mats, six):
    """``J_s' q'`` by the central difference of :func:`smcvs.spatial.jacobian_rate` along ``q'``
    with ``L_s`` frozen (the multi-rate loop's eq. 46 term)."""
    nrm = math.sqrt(np.sum(qd * qd))
    if nrm == 0.0:
        return np.zeros(L.shape[0])
    d, den = rate_step(fp[F_H], nrm)
    qp, qm = rate_points(q, qd, d)
    Jd = task_jacobian(ip, qp, L, dh, mats, six) - task_jacobian(ip, qm, L, dh, mats, six)
    return mv(Jd, qd) / den


@njit(cache=True)
def surface_phi(ip, fp, e, ed, edd):
    """``phi_v = e``, ``phi_a = e + K1 e'`` or ``phi_j = e + K1 e' + K2 e''`` (eqs. 23, 29, 35)."""
    if ip[I_SURF] == VEL:
        return e.copy()
    if ip[I_SURF] == ACC:
        return e + fp[F_K1] * ed
    return e + fp[F_K1] * ed + fp[F_K2] * edd


@njit(cache=True)
def control(ip, fp, J, Jinv, e, ed, edd, qdf, qddf, jdq):
    """``(u, phi)`` of the law (:mod:`smcvs.control.laws`): the SMC
    ``-(u+ / c) J_s^# sign(phi)`` or the continuous eqs. 43-47 (``de/dt`` from eq. 44 / 47, or
    the feed-forward of a still target, zero)."""
    phi = surface_phi(ip, fp, e, ed, edd)
    if ip[I_FAMILY] == SMC:
        return -(fp[F_UPLUS] / fp[F_LG]) * mv(Jinv, np.sign(phi)), phi
    if ip[I_ORDER] == VEL:
        de_dt = ed - mv(J, qdf) if ip[I_ESTIMATE] else np.zeros(e.shape[0])
        return -mv(Jinv, e / fp[F_K1] + de_dt), phi
    K1, K2 = fp[F_K1], fp[F_K2]
    dde_dt = edd - mv(J, qddf) - jdq
    return -mv(Jinv, e / K2 + (K1 / K2) * ed + jdq + dde_dt), phi


@njit(cache=True)
def svd_jacobi(J, V0):
    """``(W, S, V)`` with ``J = W V^T`` and ``W = U diag(S)``: the one-sided
    (Hestenes) Jacobi SVD of ``J`` (m x n, m >= n): plane rotations of the columns until they
    are orthogonal to ``1e-15`` (relative), accumulated in ``V``; ``S`` the column norms
    (unsorted). The rotations start from ``W = J V0, V = V0`` (``V0`` orthogonal: the identity,
    or the previous step's ``V``, which leaves a sweep or two to do). Accurate to a few ulps of
    ``sigma_max`` per singular value, and cheaper than LAPACK's ``gesdd`` on these small
    matrices (no workspace query)."""
    m, n = J.shape
    W = mm(J, V0)
    V = V0.copy()
    for _ in range(60):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                a = b = g = 0.0
                for i in range(m):
                    a += W[i, p] * W[i, p]
                    b += W[i, q] * W[i, q]
                    g += W[i, p] * W[i, q]
                if g == 0.0 or abs(g) <= 1e-15 * math.sqrt(a * b):
                    continue
                rotated = True
                z = (b - a) / (2.0 * g)
                t = (1.0 if z >= 0.0 else -1.0) / (abs(z) + math.sqrt(1.0 + z * z))
                c = 1.0 / math.sqrt(1.0 + t * t)
                sn = c * t
                for i in range(m):
                    wp, wq = W[i, p], W[i, q]
                    W[i, p], W[i, q] = c * wp - sn * wq, sn * wp + c * wq
                for i in range(n):
                    vp, vq = V[i, p], V[i, q]
                    V[i, p], V[i, q] = c * vp - sn * vq, sn * vp + c * vq
        if not rotated:
            break
    S = np.zeros(n)
    for j in range(n):
        acc = 0.0
        for i in range(m):
            acc += W[i, j] * W[i, j]
        S[j] = math.sqrt(acc)
    return W, S, V


@njit(cache=True)
def pinv_from_jacobi(W, S, V):
    """``J^+ = V diag(1/S) U^T = V diag(1/S^2) W^T`` (``W = U diag(S)``), all ``S > 0``."""
    m, n = W.shape
    P = np.zeros((n, m))
    for i in range(n):
        for k in range(m):
            acc = 0.0
            for j in range(n):
                acc += V[i, j] * (W[k, j] / (S[j] * S[j]))
            P[i, k] = acc
    return P


@njit(cache=True)
def finite(x):
    for v in x.ravel():
        if not math.isfinite(v):
            return False
    return True


@njit(cache=True, nogil=True)
def run_one(ip, fp, dh, mats, six, points_vis, points_task, sref, q0, qd0, qdstop, n_steps,
            rec, uvrec, out):
    """The exact-vision multi-rate loop with all three periods equal and no delay
    (``MultirateLoop._step`` per tick: poses, capture, release, control, server step).

    ``rec`` (n_steps, 36 + 3 m) gets one control row a tick: ``q, qd, qdd, camera (6), e,
    e_dot, phi, command, q_c``; ``uvrec`` (n_steps, 2 N) the dot pixels of each capture;
    ``out`` the state at a stop (``q``, ``qd``, the singular values of ``J_s``).

    Returns
    -------
    code, ticks, rows, frames : int
        The status (``ST_*``), the ticks taken, the control rows and the vision rows recorded.
    """
    dt, tv, alpha = fp[F_DT], fp[F_TV], fp[F_ALPHA]
    order = ip[I_ORDER]
    q, qd = q0.copy(), qd0.copy()
    qdd = np.zeros(6)
    q_c, qd_c, qdd_c = q.copy(), qd.copy(), np.zeros(6)
    m = sref.shape[0]
    npts = points_vis.shape[0]
    uv = np.zeros((npts, 2))
    e_prev, ed_prev = np.zeros(m), np.zeros(m)
    q_prev, qdf_prev = np.zeros(6), np.zeros(6)
    frames, rows = 0, 0
    for i in range(n_steps):
        cMo, fMe, J0, fm = poses(ip, q, dh, mats)
        # --- vision thread (exact): the dots' projections, then the feature
        frames += 1
        code = project(fp, points_vis, cMo, uv)
        if code != ST_OK:
            out[:6], out[6:12] = q, qd
            return code, i, rows, frames
        e, aux, code = feature(ip, cMo, points_task, sref, mats)
        if code != ST_OK:
            out[:6], out[6:12] = q, qd
            return code, i, rows, frames
        for p in range(npts):
            uvrec[frames - 1, 2 * p] = uv[p, 0]
            uvrec[frames - 1, 2 * p + 1] = uv[p, 1]
        # --- release: backward Euler of e and of q (no filter), zero at the first sample
        if i == 0:
            ed, edd = np.zeros(m), np.zeros(m)
            qdf, qddf = np.zeros(6), np.zeros(6)
        else:
            ed = (e - e_prev) / tv
            edd = (ed - ed_prev) / tv
            qdf = (q - q_prev) / tv
            qddf = (qdf - qdf_prev) / tv
        e_prev, ed_prev, q_prev, qdf_prev = e, ed, q.copy(), qdf
        # --- control thread
        L = interaction(ip, aux)
        J = mm(L, twist_jacobian(ip, fMe, J0, mats, six))
        if not finite(J):
            return ST_SINGULAR_CONFIG, i, rows, frames
        if i % 1000 == 0:  # warm starts from the previous V; a cold one now and then
            Vj = np.eye(6)
        W, S, Vj = svd_jacobi(J, Vj)
        out[12:18] = S
        smax, smin = S.max(), S.min()
        if not finite(S) or smin < fp[F_MINSIG] * smax:
            return ST_SINGULAR_CONFIG, i, rows, frames
        if ip[I_INVERSE] == PINV:
            if smin <= fp[F_RCOND] * smax:
                return ST_SINGULAR, i, rows, frames
            Jinv = pinv_from_jacobi(W, S, Vj)
        else:
            Jinv = J.T.copy()
        jdq = jacobian_rate(ip, fp, q, qdf, L, dh, mats, six) if ip[I_SECOND] \
            else np.zeros(m)
        u, phi = control(ip, fp, J, Jinv, e, ed, edd, qdf, qddf, jdq)
        if not finite(u):
            return ST_NONFINITE_CMD, i, rows, frames
        r = rec[rows]
        r[0:6], r[6:12], r[12:18] = q, qd, qdd
        r[18:21] = fm[:3, 3]
        r[21:24] = thetau(fm)
        r[24:24 + m], r[24 + m:24 + 2 * m], r[24 + 2 * m:24 + 3 * m] = e, ed, phi
        r[24 + 3 * m:30 + 3 * m], r[30 + 3 * m:36 + 3 * m] = u, q_c
        rows += 1
        # --- server thread: integrate the held command (semi-implicit Euler), the axes follow
        if order == VEL:
            qd_c = u.copy()
        elif order == ACC:
            qdd_c = u.copy()
            qd_c = qd_c + dt * qdd_c
        else:
            qdd_c = qdd_c + dt * u
            qd_c = qd_c + dt * qdd_c
        q_c = q_c + dt * qd_c
        q_new = q + alpha * (q_c - q)
        qd_new = (q_new - q) / dt
        qdd = (qd_new - qd) / dt
        q, qd = q_new, qd_new
        if not (finite(q) and finite(qd)):
            out[:6], out[6:12] = q, qd
            return ST_NONFINITE_STATE, i, rows, frames
        if ip[I_SPEED]:
            for j in range(6):
                if abs(qd[j]) > qdstop[j]:
                    out[:6], out[6:12] = q, qd
                    return ST_SPEED, i, rows, frames
    return ST_OK, n_steps, rows, frames


SHARED_FORMULAS = (spatial.sinc, spatial.rate_step, spatial.rate_points)
#: the kernel module whose compiled formulas these kernels call: a change to it makes them
#: stale too; only this module's own cache is emptied then (``_FLUSH``)
_MODULES = (_K,)
_FLUSH = (sys.modules[__name__],)
flush_stale_cache(sys.modules[__name__])
