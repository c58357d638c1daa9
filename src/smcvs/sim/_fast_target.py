"""The desired camera pose ``F_M_C*(t)`` of the fast path's targets (Numba), and, for the
closed-form target partials of :mod:`smcvs.sim._fast_rates`, the body twist of ``C*`` and its
rate.

============================  =================================================================
kernel                        reference
============================  =================================================================
:func:`rot_xyz`               ``Rx(a) Ry(b) Rz(g)`` of :func:`smcvs.spatial.pose_to_matrix`
:func:`ellipsoidal_pose`      :meth:`smcvs.sim.targets.EllipsoidalTarget.pose` (Sec. 10.1 v)
:func:`desired_pose`          :meth:`smcvs.sim.oracle.TaskOracle.desired_pose`
:func:`ellipsoidal_compact_rates`  the time derivatives of
                              :func:`smcvs.sim.targets.ellipsoidal_compact_pose`
:func:`target_twist`          ``inv(F_M_C*) d/dt F_M_C*`` and its rate (closed form)
============================  =================================================================

The pose is the reference's floats (the same operations in the same order, the compact pose
compiled from the reference's own :func:`~smcvs.sim.targets.ellipsoidal_compact_pose`); the
twist is exact up to rounding (tests/test_fast_second_order.py).
"""

from __future__ import annotations

import math
import sys

from numba import njit

from . import _fast_blas, _fast_layout
from . import targets as _targets
from ._fast_blas import fma, mm3, mm4h
from ._fast_cache import flush_stale_cache
from ._fast_layout import *  # noqa: F403 (the slot constants, frozen into the kernels)

_shared = njit(cache=True, inline="always")
ellipsoidal_compact_pose = _shared(_targets.ellipsoidal_compact_pose)   # Sec. 10.1 v


@njit(cache=True, inline="always")
def cross(a0, a1, a2, b0, b1, b2):
    """``a x b``."""
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, inline="always")
def rot4_t(M4, r, x0, x1, x2):
    """``M4[r][:3, :3].T @ x``."""
    return (M4[r, 0, 0] * x0 + M4[r, 1, 0] * x1 + M4[r, 2, 0] * x2,
            M4[r, 0, 1] * x0 + M4[r, 1, 1] * x1 + M4[r, 2, 1] * x2,
            M4[r, 0, 2] * x0 + M4[r, 1, 2] * x1 + M4[r, 2, 2] * x2)


# --------------------------------------------------------------------------------------------
# Targets (smcvs.sim.targets) and the desired camera pose F_M_C*(t)
# --------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def rot_xyz(a, b, g, M3, M4, out):
    """``M4[out][:3, :3] = Rx(a) Ry(b) Rz(g)`` (:func:`smcvs.spatial.pose_to_matrix`)."""
    c, s = math.cos(a), math.sin(a)
    M3[M3_RX, 0, 0], M3[M3_RX, 0, 1], M3[M3_RX, 0, 2] = 1.0, 0.0, 0.0
    M3[M3_RX, 1, 0], M3[M3_RX, 1, 1], M3[M3_RX, 1, 2] = 0.0, c, -s
    M3[M3_RX, 2, 0], M3[M3_RX, 2, 1], M3[M3_RX, 2, 2] = 0.0, s, c
    c, s = math.cos(b), math.sin(b)
    M3[M3_RY, 0, 0], M3[M3_RY, 0, 1], M3[M3_RY, 0, 2] = c, 0.0, s
    M3[M3_RY, 1, 0], M3[M3_RY, 1, 1], M3[M3_RY, 1, 2] = 0.0, 1.0, 0.0
    M3[M3_RY, 2, 0], M3[M3_RY, 2, 1], M3[M3_RY, 2, 2] = -s, 0.0, c
    c, s = math.cos(g), math.sin(g)
    M3[M3_RZ, 0, 0], M3[M3_RZ, 0, 1], M3[M3_RZ, 0, 2] = c, -s, 0.0
    M3[M3_RZ, 1, 0], M3[M3_RZ, 1, 1], M3[M3_RZ, 1, 2] = s, c, 0.0
    M3[M3_RZ, 2, 0], M3[M3_RZ, 2, 1], M3[M3_RZ, 2, 2] = 0.0, 0.0, 1.0
    mm3(M3, M3_RX, M3_RY, M3_RXY)
    for i in range(3):
        x0, x1, x2 = M3[M3_RXY, i, 0], M3[M3_RXY, i, 1], M3[M3_RXY, i, 2]
        for j in range(3):
            M4[out, i, j] = fma(x2, M3[M3_RZ, 2, j], fma(x1, M3[M3_RZ, 1, j],
                                fma(x0, M3[M3_RZ, 0, j], 0.0)))


@njit(cache=True, inline="always")
def ellipsoidal_pose(t, M3, M4, out):
    """``M4[out] = F_M_O(t)``, the moving object of Sec. 10.1 v (``EllipsoidalTarget.pose``,
    the compact pose from :func:`smcvs.sim.targets.ellipsoidal_compact_pose`)."""
    x, y, z, a, b, g = ellipsoidal_compact_pose(t)
    rot_xyz(a, b, g, M3, M4, out)
    M4[out, 0, 3] = x
    M4[out, 1, 3] = y
    M4[out, 2, 3] = z
    M4[out, 3, 0] = 0.0
    M4[out, 3, 1] = 0.0
    M4[out, 3, 2] = 0.0
    M4[out, 3, 3] = 1.0


@njit(cache=True, inline="always")
def desired_pose(ip, t, M3, M4, out):
    """``M4[out] = F_M_C*(t) = F_M_O(t) inv(C*_M_O)`` (``TaskOracle.desired_pose``)."""
    if ip[I_TARGET] == STATIC:
        for i in range(4):
            for j in range(4):
                M4[out, i, j] = M4[M4_FMCS0, i, j]  # fMo @ oMcs, computed once by NumPy
    else:
        ellipsoidal_pose(t, M3, M4, M4_POSE)
        mm4h(M4, M4_POSE, M4_OMCS, out)


# --------------------------------------------------------------------------------------------
# The moving target of Sec. 10.1 v: the body twist of C* and its rate
# --------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def ellipsoidal_compact_rates(t):
    """First and second time derivatives of :func:`smcvs.sim.targets.ellipsoidal_compact_pose`
    (``x, y, z`` in m/s, m/s^2; ``a, b, g`` in rad/s, rad/s^2): with ``E = e^-t cos t``,
    ``E' = -e^-t (cos t + sin t)``, ``E'' = 2 e^-t sin t``, ``r' = 1 + E'``, ``r'' = E''``."""
    et, ct, st = math.exp(-t), math.cos(t), math.sin(t)
    e1 = -et * (ct + st)
    e2 = 2.0 * et * st
    r1, r2 = 1.0 + e1, e2
    return ((-0.1 * st + 0.01 - 0.1 * et - 0.09 * e1, -0.15 * (ct + e1), (1.0 + e1) / 40.0,
             -0.00763 * r1, -0.00763 * r1, 0.061 * r1),
            (-0.1 * ct + 0.1 * et - 0.09 * e2, -0.15 * (-st + e2), e2 / 40.0,
             -0.00763 * r2, -0.00763 * r2, 0.061 * r2))


@njit(cache=True, inline="always")
def target_twist(t, M4, V, tw, twd):
    """``V[tw] = [v*; w*]``, the body twist of the desired camera frame ``C*`` (``F_M_C*(t) =
    F_M_O(t) oMcs``, ``oMcs = [R_x, t_x]``: ``w* = R_x^T w_O``, ``v* = R_x^T (v_O + w_O x
    t_x)``), and ``V[twd]`` its rate, for the object of Sec. 10.1 v whose pose ``F_M_O(t) =
    [R_O, p_O]`` is in ``M4_POSE`` (``desired_pose`` at t): ``v_O = R_O^T p_O'``, ``v_O' = R_O^T
    p_O'' - w_O x v_O``, and for ``R_O = Rx(a) Ry(b) Rz(g)``, ``w_O = a' r_0 + b' (sin g, cos g,
    0) + g' e_z`` (``r_0`` the first row of ``R_O``, ``r_0' = r_0 x w_O``)."""
    _, _, _, _, _, g = ellipsoidal_compact_pose(t)
    d1, d2 = ellipsoidal_compact_rates(t)
    cg, sg = math.cos(g), math.sin(g)
    ad, bd, gd = d1[3], d1[4], d1[5]
    add, bdd, gdd = d2[3], d2[4], d2[5]
    P = M4_POSE
    q0, q1, q2 = M4[P, 0, 0], M4[P, 0, 1], M4[P, 0, 2]
    w0 = ad * q0 + bd * sg
    w1 = ad * q1 + bd * cg
    w2 = ad * q2 + gd
    c0, c1, c2 = cross(q0, q1, q2, w0, w1, w2)
    wd0 = add * q0 + ad * c0 + bdd * sg + bd * gd * cg
    wd1 = add * q1 + ad * c1 + bdd * cg - bd * gd * sg
    wd2 = add * q2 + ad * c2 + gdd
    v0, v1, v2 = rot4_t(M4, P, d1[0], d1[1], d1[2])
    a0, a1, a2 = rot4_t(M4, P, d2[0], d2[1], d2[2])
    c0, c1, c2 = cross(w0, w1, w2, v0, v1, v2)
    vd0, vd1, vd2 = a0 - c0, a1 - c1, a2 - c2
    X = M4_OMCS
    x0, x1, x2 = M4[X, 0, 3], M4[X, 1, 3], M4[X, 2, 3]
    c0, c1, c2 = cross(w0, w1, w2, x0, x1, x2)
    V[tw, 0], V[tw, 1], V[tw, 2] = rot4_t(M4, X, v0 + c0, v1 + c1, v2 + c2)
    V[tw, 3], V[tw, 4], V[tw, 5] = rot4_t(M4, X, w0, w1, w2)
    c0, c1, c2 = cross(wd0, wd1, wd2, x0, x1, x2)
    V[twd, 0], V[twd, 1], V[twd, 2] = rot4_t(M4, X, vd0 + c0, vd1 + c1, vd2 + c2)
    V[twd, 3], V[twd, 4], V[twd, 5] = rot4_t(M4, X, wd0, wd1, wd2)


@njit(cache=True, inline="always")
def oracle_target(ip, t, M3, M4, V, out):
    """``M4[out] = F_M_C*(t)`` (:func:`desired_pose`) and, for the moving object with the closed
    forms (``ip[I_DERIV] == ANALYTIC``), ``V_TW``, ``V_TWD`` (:func:`target_twist`) in the
    same straight-line code: the compiler then evaluates ``e^-t``, ``cos t``, ``sin t`` and
    ``cos g``, ``sin g``, which the pose and the twist share, once (the same floats as two
    evaluations)."""
    if ip[I_TARGET] != STATIC and ip[I_DERIV] == ANALYTIC:
        ellipsoidal_pose(t, M3, M4, M4_POSE)
        mm4h(M4, M4_POSE, M4_OMCS, out)
        target_twist(t, M4, V, V_TW, V_TWD)
    else:
        desired_pose(ip, t, M3, M4, out)


# Numba's cache: a kernel is keyed on its own file only (see _fast_cache). This module's are
# flushed when it or a module it calls changes; the kernels that call it list it in their own
# digest (_fast_kernels._MODULES).
SHARED_FORMULAS = (_targets.ellipsoidal_compact_pose,)
_MODULES = (_fast_layout, _fast_blas)
_FLUSH = (sys.modules[__name__],)
run_one = desired_pose      # the kernel whose cache directory holds the digest stamp
flush_stale_cache(sys.modules[__name__])
