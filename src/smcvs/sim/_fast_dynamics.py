"""Compiled rigid-body dynamics of a 6-joint revolute chain (eq. 50): ``M(q)``, ``n(q, q')``,
``G(q)``, the friction and the semi-implicit step of :class:`smcvs.sim.dynamic_plant.DynamicPlant`.

The model is the one Pinocchio is loaded with (:class:`smcvs.robot.dynamics.RobotDynamics`):
:func:`smcvs.sim.fast_dynamic.dynamics_arrays` reads, per joint, the joint placement
(``model.jointPlacements``, parent frame -> joint frame at ``q = 0``), the link inertia
(``model.inertias``: mass, centre of mass and rotational inertia about it, in the joint
frame), the armature and the friction coefficients, into one row of :data:`N_DYN` floats.
The algorithms are the textbook ones in world coordinates (spatial vectors ``[v; w]`` at the
world origin; Featherstone, *Rigid Body Dynamics Algorithms*, 2008, chs. 5-6):

* joint frames: ``oMi = oM(i-1) jointPlacement_i Rz(q_i)``, axis ``z_i`` through ``p_i``,
  motion subspace ``S_i = [p_i x z_i; z_i]``;
* a body's spatial inertia about the origin: ``m``, ``h = m c``, ``I_O = R I_c R^T +
  m (|c|^2 1 - c c^T)``; it maps a motion ``[v; w]`` to ``[m v - h x w; I_O w + h x v]``;
* CRBA: composite inertias from the tip, ``M_ij = S_i . (Y^c_j S_j)`` for ``i <= j``, plus the
  armature on the diagonal (as ``pinocchio.crba``);
* RNEA with ``q'' = 0``: ``v_i = v_(i-1) + S_i q'_i``, ``a_i = a_(i-1) + (v_i x S_i) q'_i``
  from ``a_0 = [-g; 0]``, ``f_i = Y_i a_i + v_i x* Y_i v_i``, ``tau_i = S_i . sum_(j>=i) f_j``
  (``H q' + G``, ``pinocchio.nonLinearEffects``; with ``q' = 0`` it is ``G``).

Checked against Pinocchio (``crba``, ``nonLinearEffects``, ``computeGeneralizedGravity``,
``aba``) over random states in ``tests/test_fast_torque.py``. The operations do not follow
Pinocchio's order, so the results agree to rounding (about 1e-13 relative), not bit for bit.
No allocation per call: the workspace arrays come from :func:`new_dyn_workspace`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Row layout of one joint in the model array ``D`` (shape ``(models, 6, N_DYN)``):
#: placement rotation (row-major, 9) and translation (3), mass, centre of mass (3), rotational
#: inertia about it (row-major, 9), armature, viscous and static friction, gravity (3), the
#: tanh width of the static friction.
D_R, D_P, D_MASS, D_COM, D_INERTIA, D_ARM, D_FV, D_FC, D_G, D_W = 0, 9, 12, 13, 16, 25, 26, \
    27, 28, 31
N_DYN = 32

# slots of the vector workspace DV (rows of 6)
DV_S0 = 0                   # 0..5: motion subspaces S_i
DV_F0 = 6                   # 6..11: body forces f_i of the RNEA
DV_V, DV_A, DV_T, DV_F, DV_Y, DV_X = 12, 13, 14, 15, 16, 17
N_DV = 18


@njit(cache=True)
def new_dyn_workspace():
    """``(R, P, BM, BH, BI, DV)``: joint frames (6, 3, 3), origins (6, 3), body masses (6,),
    first moments (6, 3), inertias about the origin (6, 3, 3) and the vector slots."""
    return (np.zeros((6, 3, 3)), np.zeros((6, 3)), np.zeros(6), np.zeros((6, 3)),
            np.zeros((6, 3, 3)), np.zeros((N_DV, 6)))


@njit(cache=True)
def frames(D, b, q, W):
    """Joint frames ``oMi`` (``W[0]``, ``W[1]``), ``S_i`` (``DV_S0 + i``) and each body's
    spatial inertia about the world origin (``W[2..4]``) at ``q``, for model ``D[b]``."""
    R, P, BM, BH, BI, DV = W
    for i in range(6):
        c, s = math.cos(q[i]), math.sin(q[i])
        for r in range(3):
            if i == 0:
                x0, x1, x2 = D[b, 0, D_R + 3 * r], D[b, 0, D_R + 3 * r + 1], D[b, 0, D_R + 3 * r + 2]
                pr = D[b, 0, D_P + r]
            else:
                g0, g1, g2 = R[i - 1, r, 0], R[i - 1, r, 1], R[i - 1, r, 2]
                x0 = g0 * D[b, i, D_R] + g1 * D[b, i, D_R + 3] + g2 * D[b, i, D_R + 6]
                x1 = g0 * D[b, i, D_R + 1] + g1 * D[b, i, D_R + 4] + g2 * D[b, i, D_R + 7]
                x2 = g0 * D[b, i, D_R + 2] + g1 * D[b, i, D_R + 5] + g2 * D[b, i, D_R + 8]
                pr = P[i - 1, r] + (g0 * D[b, i, D_P] + g1 * D[b, i, D_P + 1]
                                    + g2 * D[b, i, D_P + 2])
            R[i, r, 0] = c * x0 + s * x1
            R[i, r, 1] = c * x1 - s * x0
            R[i, r, 2] = x2
            P[i, r] = pr
        z0, z1, z2 = R[i, 0, 2], R[i, 1, 2], R[i, 2, 2]
        p0, p1, p2 = P[i, 0], P[i, 1], P[i, 2]
        DV[DV_S0 + i, 0] = p1 * z2 - p2 * z1
        DV[DV_S0 + i, 1] = p2 * z0 - p0 * z2
        DV[DV_S0 + i, 2] = p0 * z1 - p1 * z0
        DV[DV_S0 + i, 3], DV[DV_S0 + i, 4], DV[DV_S0 + i, 5] = z0, z1, z2
        # the body: c = p + R com, h = m c, I_O = R Ic R^T + m (|c|^2 1 - c c^T)
        m = D[b, i, D_MASS]
        c0 = P[i, 0] + (R[i, 0, 0] * D[b, i, D_COM] + R[i, 0, 1] * D[b, i, D_COM + 1]
                        + R[i, 0, 2] * D[b, i, D_COM + 2])
        c1 = P[i, 1] + (R[i, 1, 0] * D[b, i, D_COM] + R[i, 1, 1] * D[b, i, D_COM + 1]
                        + R[i, 1, 2] * D[b, i, D_COM + 2])
        c2 = P[i, 2] + (R[i, 2, 0] * D[b, i, D_COM] + R[i, 2, 1] * D[b, i, D_COM + 1]
                        + R[i, 2, 2] * D[b, i, D_COM + 2])
        BM[i] = m
        BH[i, 0], BH[i, 1], BH[i, 2] = m * c0, m * c1, m * c2
        cc = c0 * c0 + c1 * c1 + c2 * c2
        for r in range(3):      # T = R Ic, kept in BI[i] row by row, then T R^T
            t0 = R[i, r, 0] * D[b, i, D_INERTIA] + R[i, r, 1] * D[b, i, D_INERTIA + 3] \
                + R[i, r, 2] * D[b, i, D_INERTIA + 6]
            t1 = R[i, r, 0] * D[b, i, D_INERTIA + 1] + R[i, r, 1] * D[b, i, D_INERTIA + 4] \
                + R[i, r, 2] * D[b, i, D_INERTIA + 7]
            t2 = R[i, r, 0] * D[b, i, D_INERTIA + 2] + R[i, r, 1] * D[b, i, D_INERTIA + 5] \
                + R[i, r, 2] * D[b, i, D_INERTIA + 8]
            cr = c0 if r == 0 else (c1 if r == 1 else c2)
            for k in range(3):
                ck = c0 if k == 0 else (c1 if k == 1 else c2)
                BI[i, r, k] = (t0 * R[i, k, 0] + t1 * R[i, k, 1] + t2 * R[i, k, 2]) \
                    + m * ((cc if r == k else 0.0) - cr * ck)


@njit(cache=True, inline="always")
def inertia_apply(W, i, DV, src, dst):
    """``DV[dst] = Y_i DV[src]`` (body ``i``) as ``[m v - h x w; I_O w + h x v]``."""
    BM, BH, BI = W[2], W[3], W[4]
    v0, v1, v2 = DV[src, 0], DV[src, 1], DV[src, 2]
    w0, w1, w2 = DV[src, 3], DV[src, 4], DV[src, 5]
    m, h0, h1, h2 = BM[i], BH[i, 0], BH[i, 1], BH[i, 2]
    DV[dst, 0] = m * v0 - (h1 * w2 - h2 * w1)
    DV[dst, 1] = m * v1 - (h2 * w0 - h0 * w2)
    DV[dst, 2] = m * v2 - (h0 * w1 - h1 * w0)
    for r in range(3):
        DV[dst, 3 + r] = BI[i, r, 0] * w0 + BI[i, r, 1] * w1 + BI[i, r, 2] * w2
    DV[dst, 3] += h1 * v2 - h2 * v1
    DV[dst, 4] += h2 * v0 - h0 * v2
    DV[dst, 5] += h0 * v1 - h1 * v0


@njit(cache=True)
def crba(D, b, W, M):
    """``M = M(q)`` (6 x 6, symmetric, armature on the diagonal) from :func:`frames`'s state:
    composite inertias ``(cm, ch, cI)`` accumulated from the tip, ``M_ij = S_i . (Y^c_j S_j)``
    for ``i <= j``."""
    BM, BH, BI, DV = W[2], W[3], W[4], W[5]
    cm = h0 = h1 = h2 = 0.0
    i00 = i01 = i02 = i10 = i11 = i12 = i20 = i21 = i22 = 0.0
    for j in range(5, -1, -1):
        cm += BM[j]
        h0 += BH[j, 0]
        h1 += BH[j, 1]
        h2 += BH[j, 2]
        i00 += BI[j, 0, 0]
        i01 += BI[j, 0, 1]
        i02 += BI[j, 0, 2]
        i10 += BI[j, 1, 0]
        i11 += BI[j, 1, 1]
        i12 += BI[j, 1, 2]
        i20 += BI[j, 2, 0]
        i21 += BI[j, 2, 1]
        i22 += BI[j, 2, 2]
        s = DV_S0 + j
        v0, v1, v2 = DV[s, 0], DV[s, 1], DV[s, 2]
        w0, w1, w2 = DV[s, 3], DV[s, 4], DV[s, 5]
        f0 = cm * v0 - (h1 * w2 - h2 * w1)
        f1 = cm * v1 - (h2 * w0 - h0 * w2)
        f2 = cm * v2 - (h0 * w1 - h1 * w0)
        n0 = i00 * w0 + i01 * w1 + i02 * w2 + (h1 * v2 - h2 * v1)
        n1 = i10 * w0 + i11 * w1 + i12 * w2 + (h2 * v0 - h0 * v2)
        n2 = i20 * w0 + i21 * w1 + i22 * w2 + (h0 * v1 - h1 * v0)
        for i in range(j + 1):
            si = DV_S0 + i
            x = (DV[si, 0] * f0 + DV[si, 1] * f1 + DV[si, 2] * f2
                 + DV[si, 3] * n0 + DV[si, 4] * n1 + DV[si, 5] * n2)
            M[i, j] = x
            M[j, i] = x
        M[j, j] += D[b, j, D_ARM]


@njit(cache=True)
def bias(D, b, qd, W, with_velocity, out):
    """``out = H(q, q') q' + G(q)`` (RNEA with ``q'' = 0``, from :func:`frames`'s state); only
    ``G(q)`` when ``with_velocity`` is False."""
    DV = W[5]
    for r in range(6):
        DV[DV_V, r] = 0.0
        DV[DV_A, r] = 0.0
    for r in range(3):
        DV[DV_A, r] = -D[b, 0, D_G + r]
    for i in range(6):
        s = DV_S0 + i
        qi = qd[i] if with_velocity else 0.0
        for r in range(6):
            DV[DV_V, r] += DV[s, r] * qi
        # a += (v x S_i) q'_i, (v, w) x (sv, sw) = (w x sv + v x sw, w x sw)
        v0, v1, v2 = DV[DV_V, 0], DV[DV_V, 1], DV[DV_V, 2]
        w0, w1, w2 = DV[DV_V, 3], DV[DV_V, 4], DV[DV_V, 5]
        a0, a1, a2 = DV[s, 0], DV[s, 1], DV[s, 2]
        b0, b1, b2 = DV[s, 3], DV[s, 4], DV[s, 5]
        DV[DV_A, 0] += ((w1 * a2 - w2 * a1) + (v1 * b2 - v2 * b1)) * qi
        DV[DV_A, 1] += ((w2 * a0 - w0 * a2) + (v2 * b0 - v0 * b2)) * qi
        DV[DV_A, 2] += ((w0 * a1 - w1 * a0) + (v0 * b1 - v1 * b0)) * qi
        DV[DV_A, 3] += (w1 * b2 - w2 * b1) * qi
        DV[DV_A, 4] += (w2 * b0 - w0 * b2) * qi
        DV[DV_A, 5] += (w0 * b1 - w1 * b0) * qi
        f = DV_F0 + i
        inertia_apply(W, i, DV, DV_A, f)
        if with_velocity:
            inertia_apply(W, i, DV, DV_V, DV_Y)      # momentum Y v
            f0, f1, f2 = DV[DV_Y, 0], DV[DV_Y, 1], DV[DV_Y, 2]
            n0, n1, n2 = DV[DV_Y, 3], DV[DV_Y, 4], DV[DV_Y, 5]
            # (v, w) x* (f, n) = (w x f, w x n + v x f)
            DV[f, 0] += w1 * f2 - w2 * f1
            DV[f, 1] += w2 * f0 - w0 * f2
            DV[f, 2] += w0 * f1 - w1 * f0
            DV[f, 3] += (w1 * n2 - w2 * n1) + (v1 * f2 - v2 * f1)
            DV[f, 4] += (w2 * n0 - w0 * n2) + (v2 * f0 - v0 * f2)
            DV[f, 5] += (w0 * n1 - w1 * n0) + (v0 * f1 - v1 * f0)
    for r in range(6):
        DV[DV_F, r] = 0.0
    for i in range(5, -1, -1):
        f, s = DV_F0 + i, DV_S0 + i
        x = 0.0
        for r in range(6):
            DV[DV_F, r] += DV[f, r]
            x += DV[s, r] * DV[DV_F, r]
        out[i] = x


@njit(cache=True, inline="always")
def friction(D, b, qd, i):
    """``F_v q'_i + F_c tanh(q'_i / w)`` of joint ``i`` (``RobotDynamics._friction``)."""
    return D[b, i, D_FV] * qd[i] + D[b, i, D_FC] * math.tanh(qd[i] / D[b, i, D_W])


@njit(cache=True, inline="always")
def friction_slope(D, b, qd, i):
    """``F_v + (F_c / w)(1 - tanh^2(q'_i / w))`` (``RobotDynamics._friction_slope``)."""
    t = math.tanh(qd[i] / D[b, i, D_W])
    return D[b, i, D_FV] + (D[b, i, D_FC] / D[b, i, D_W]) * (1.0 - t * t)


@njit(cache=True)
def cholesky_solve(A, x):
    """Solve ``A y = x`` in place (``x`` becomes ``y``) for a symmetric positive definite
    6 x 6 ``A``, overwritten by its Cholesky factor. Returns False when ``A`` is not
    positive definite (or not finite)."""
    n = 6
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    for i in range(n):
        s = x[i]
        for k in range(i):
            s -= A[i, k] * x[k]
        x[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= A[k, i] * x[k]
        x[i] = s / A[i, i]
    return True
