"""Closed-form second-order terms of the fast path (Numba): ``J_s' q'`` (eq. 4, the target
frozen) and the target partials ``de/dt``, ``de'/dt = 2 l_qt q' + l_tt`` of the tracking task.

The reference (:meth:`smcvs.vision.pbvs.PBVSTask.jdot_qdot`,
:meth:`smcvs.sim.model_errors.ModelBelief.jdot_qdot`, :meth:`smcvs.sim.oracle.TaskOracle.
evaluate`) takes them by central differences: of ``J_s`` along ``q'`` (step ``1e-6 / |q'|``) and
of the feature in t (step ``h_t = 1e-4``), which costs four to six more Jacobians a step and
carries an O(h^2) truncation and an O(eps / h) (O(eps / h_t^2) for ``l_tt``) rounding error.
Here they are exact formulas of the same functions, from quantities the step has already
computed (the joint frames ``F_M_i`` in the workspace's M4 slots 0..6, ``C*_M_C``, ``e``):

* the tool's body twist ``nu = eJe q' = [R^T v_e; R^T w_e]`` and its rate at ``q'' = 0``,
  ``nu' = eJe' q'``, from the serial chain (:func:`chain_rates`): with ``w_i = sum_{k<i} q'_k
  z_k`` the angular velocity of link i, ``z_i' = w_i x z_i``, ``p_i' = w_i x p_i - sum_{k<i} q'_k
  z_k x p_k``, ``a_e = sum_i q'_i (z_i' x (p_e - p_i) - z_i x p_i') + w_e x v_e`` and ``nu' =
  [R^T a_e - (R^T w_e) x (R^T v_e); R^T sum_i q'_i z_i']``; the camera's twist ``xi = cVe nu``,
  ``xi' = cVe nu'`` (``cVe`` is constant);
* the relative motion of ``M = C*_M_C = [R, t]``: ``M' = M [xi] - [xi*] M`` with ``xi* =
  [v*; w*]`` the body twist of the desired camera frame ``C*`` (``target_twist`` of
  :mod:`smcvs.sim._fast_target`, from the closed form of Sec. 10.1 v), so ``t' = R v - w* x t -
  v*`` and ``R' = R [Om]x``, ``Om = w - R^T w*``; the feature's ``(theta u)' = L_thetau Om``
  (eq. 58's interaction) and, differentiated once more, ``t'' = R (Om x v + v') - w*' x t - w*
  x t' - v*'``, ``Om' = w' + Om x (R^T w*) - R^T w*'``, ``(theta u)'' = L_thetau'[(theta u)']
  Om + L_thetau Om'``;
* ``L_thetau = I + [tu]x / 2 + f(theta) [tu]x^2`` with ``f = (1 - (theta/2) cot(theta/2)) /
  theta^2`` (the ``(1 - sinc(theta) / sinc^2(theta/2)) / theta^2`` of
  :func:`smcvs.vision.pbvs.interaction_thetau`) and its directional derivative ``L'[a] b = (a x
  b) / 2 + g (tu . a) tu x (tu x b) + f (a x (tu x b) + tu x (a x b))``, ``g = f'(theta) /
  theta`` (:func:`ltheta_coefficients`: closed forms, their series below ``theta = 0.25``).

``J_s' q'`` is ``e''`` with ``q'' = 0`` and the target frozen; ``de'/dt`` is ``e''`` (``q'' =
0``) with both motions minus ``J_s' q'``. The controller's belief under modelling errors
differentiates its own ``J_s = L_s(s(q_hat)) cVe_hat eJe_hat(q_hat)`` (:func:`belief_rates`):
``L_s`` moves with the true camera at ``q_hat``, ``eJe_hat`` with the controller's chain, and
the Jacobian error ``J + j_e P o |J|`` of Sec. 11.3 has the rate ``J' + j_e P o sign(J) o J'``
(the full matrices, :func:`chain_jacobian_rate`).

Accuracy (tests/test_fast_second_order.py): these agree with Richardson-extrapolated
differences of the reference's functions to 2e-12 relative (``J_s' q'``, ``de/dt``) and 3e-11
(``de'/dt``, the limit of the extrapolation itself); the reference's own central differences
are off by up to 8e-10 (``J_s' q'``), 2e-9 (``de/dt``) and 7e-7 (``de'/dt``).
"""

from __future__ import annotations

import math
import sys

from numba import njit

from . import _fast_blas, _fast_layout, _fast_target
from ._fast_blas import gemv6
from ._fast_cache import flush_stale_cache
from ._fast_layout import *  # noqa: F403 (the slot constants, frozen into the kernels)
from ._fast_target import cross, rot4_t

#: below this angle (rad) ``f`` and ``g`` of :func:`ltheta_coefficients` are series
THETA_SERIES = 0.25


@njit(cache=True, inline="always")
def ltheta_coefficients(v0, v1, v2):
    """``f`` and ``g = f'(theta) / theta`` of ``L_thetau = I + [v]x / 2 + f [v]x^2``, ``v =
    theta u``: ``f = c / theta^2``, ``c = 1 - (theta/2) cot(theta/2)``, ``c' = (theta -
    sin(theta)) / (4 sin^2(theta/2))``, ``g = (c' - 2 c / theta) / theta^3``; their Taylor
    series (to theta^8, truncation < 1e-16 relative) below :data:`THETA_SERIES`."""
    th2 = v0 * v0 + v1 * v1 + v2 * v2
    theta = math.sqrt(th2)
    if theta < THETA_SERIES:
        f = 1.0 / 12.0 + th2 * (1.0 / 720.0 + th2 * (1.0 / 30240.0 + th2 * (
            1.0 / 1209600.0 + th2 * (1.0 / 47900160.0))))
        g = 1.0 / 360.0 + th2 * (1.0 / 7560.0 + th2 * (1.0 / 201600.0 + th2 * (
            1.0 / 5987520.0 + th2 * (691.0 / 130767436800.0))))
        return f, g
    h = 0.5 * theta
    sh, ch = math.sin(h), math.cos(h)
    c = 1.0 - h * ch / sh
    cp = (theta - 2.0 * sh * ch) / (4.0 * sh * sh)
    return c / th2, (cp - 2.0 * c / theta) / (th2 * theta)


@njit(cache=True, inline="always")
def ltheta(v0, v1, v2, f, x0, x1, x2):
    """``L_thetau x = x + (v x x) / 2 + f v x (v x x)``."""
    a0, a1, a2 = cross(v0, v1, v2, x0, x1, x2)
    b0, b1, b2 = cross(v0, v1, v2, a0, a1, a2)
    return x0 + 0.5 * a0 + f * b0, x1 + 0.5 * a1 + f * b1, x2 + 0.5 * a2 + f * b2


@njit(cache=True, inline="always")
def ltheta_rate(v0, v1, v2, f, g, a0, a1, a2, b0, b1, b2):
    """``L_thetau'[a] b``: the derivative of ``L_thetau(v) b`` along ``v' = a``, ``(a x b) / 2
    + g (v . a) v x (v x b) + f (a x (v x b) + v x (a x b))``."""
    ab0, ab1, ab2 = cross(a0, a1, a2, b0, b1, b2)
    vb0, vb1, vb2 = cross(v0, v1, v2, b0, b1, b2)
    vvb0, vvb1, vvb2 = cross(v0, v1, v2, vb0, vb1, vb2)
    avb0, avb1, avb2 = cross(a0, a1, a2, vb0, vb1, vb2)
    vab0, vab1, vab2 = cross(v0, v1, v2, ab0, ab1, ab2)
    k = g * (v0 * a0 + v1 * a1 + v2 * a2)
    return (0.5 * ab0 + k * vvb0 + f * (avb0 + vab0),
            0.5 * ab1 + k * vvb1 + f * (avb1 + vab1),
            0.5 * ab2 + k * vvb2 + f * (avb2 + vab2))


@njit(cache=True, inline="always")
def rot(M3, r, x0, x1, x2):
    """``M3[r] @ x``."""
    return (M3[r, 0, 0] * x0 + M3[r, 0, 1] * x1 + M3[r, 0, 2] * x2,
            M3[r, 1, 0] * x0 + M3[r, 1, 1] * x1 + M3[r, 1, 2] * x2,
            M3[r, 2, 0] * x0 + M3[r, 2, 1] * x1 + M3[r, 2, 2] * x2)


@njit(cache=True, inline="always")
def rot_t(M3, r, x0, x1, x2):
    """``M3[r].T @ x``."""
    return (M3[r, 0, 0] * x0 + M3[r, 1, 0] * x1 + M3[r, 2, 0] * x2,
            M3[r, 0, 1] * x0 + M3[r, 1, 1] * x1 + M3[r, 2, 1] * x2,
            M3[r, 0, 2] * x0 + M3[r, 1, 2] * x1 + M3[r, 2, 2] * x2)


# --------------------------------------------------------------------------------------------
# The serial chain: eJe q' and eJe' q'
# --------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def chain_rates(V, qdr, M4, nu, nud):
    """``V[nu] = eJe q'`` and ``V[nud] = eJe' q'`` (``q'' = 0``) of the chain whose frames
    ``F_M_0..F_M_5`` are in M4 slots 0..5 and tool frame in ``M4_FE`` (after
    ``kinematics``): the recursion of the module notes, O(n)."""
    pe0, pe1, pe2 = M4[M4_FE, 0, 3], M4[M4_FE, 1, 3], M4[M4_FE, 2, 3]
    w0 = w1 = w2 = 0.0          # angular velocity of link i (base frame)
    s0 = s1 = s2 = 0.0          # sum_{k<i} q'_k z_k x p_k
    l0 = l1 = l2 = 0.0          # sum_i q'_i (z_i' x (p_e - p_i) - z_i x p_i')
    r0 = r1 = r2 = 0.0          # sum_i q'_i z_i'
    for i in range(6):
        z0, z1, z2 = M4[i, 0, 2], M4[i, 1, 2], M4[i, 2, 2]
        p0, p1, p2 = M4[i, 0, 3], M4[i, 1, 3], M4[i, 2, 3]
        qd = V[qdr, i]
        zd0, zd1, zd2 = cross(w0, w1, w2, z0, z1, z2)
        c0, c1, c2 = cross(w0, w1, w2, p0, p1, p2)
        pd0, pd1, pd2 = c0 - s0, c1 - s1, c2 - s2
        a0, a1, a2 = cross(zd0, zd1, zd2, pe0 - p0, pe1 - p1, pe2 - p2)
        b0, b1, b2 = cross(z0, z1, z2, pd0, pd1, pd2)
        l0 += qd * (a0 - b0)
        l1 += qd * (a1 - b1)
        l2 += qd * (a2 - b2)
        r0 += qd * zd0
        r1 += qd * zd1
        r2 += qd * zd2
        w0 += qd * z0
        w1 += qd * z1
        w2 += qd * z2
        c0, c1, c2 = cross(z0, z1, z2, p0, p1, p2)
        s0 += qd * c0
        s1 += qd * c1
        s2 += qd * c2
    c0, c1, c2 = cross(w0, w1, w2, pe0, pe1, pe2)
    ve0, ve1, ve2 = c0 - s0, c1 - s1, c2 - s2
    c0, c1, c2 = cross(w0, w1, w2, ve0, ve1, ve2)
    l0 += c0
    l1 += c1
    l2 += c2
    vE0, vE1, vE2 = rot4_t(M4, M4_FE, ve0, ve1, ve2)
    wE0, wE1, wE2 = rot4_t(M4, M4_FE, w0, w1, w2)
    a0, a1, a2 = rot4_t(M4, M4_FE, l0, l1, l2)
    c0, c1, c2 = cross(wE0, wE1, wE2, vE0, vE1, vE2)
    V[nu, 0], V[nu, 1], V[nu, 2], V[nu, 3], V[nu, 4], V[nu, 5] = vE0, vE1, vE2, wE0, wE1, wE2
    V[nud, 0], V[nud, 1], V[nud, 2] = a0 - c0, a1 - c1, a2 - c2
    V[nud, 3], V[nud, 4], V[nud, 5] = rot4_t(M4, M4_FE, r0, r1, r2)


@njit(cache=True)
def chain_jacobian_rate(V, qdr, M4, M6, out):
    """``M6[out] = eJe'`` (``q'' = 0``), column by column: ``d/dt [R^T (z_i x (p_e - p_i));
    R^T z_i] = R^T [z_i' x (p_e - p_i) + z_i x (v_e - p_i'); z_i'] - w_E x (the column)``, for
    the chain of :func:`chain_rates` (needed with a Jacobian error only)."""
    pe0, pe1, pe2 = M4[M4_FE, 0, 3], M4[M4_FE, 1, 3], M4[M4_FE, 2, 3]
    w0 = w1 = w2 = 0.0
    s0 = s1 = s2 = 0.0
    for i in range(6):
        z0, z1, z2 = M4[i, 0, 2], M4[i, 1, 2], M4[i, 2, 2]
        qd = V[qdr, i]
        c0, c1, c2 = cross(z0, z1, z2, M4[i, 0, 3], M4[i, 1, 3], M4[i, 2, 3])
        w0 += qd * z0
        w1 += qd * z1
        w2 += qd * z2
        s0 += qd * c0
        s1 += qd * c1
        s2 += qd * c2
    c0, c1, c2 = cross(w0, w1, w2, pe0, pe1, pe2)
    ve0, ve1, ve2 = c0 - s0, c1 - s1, c2 - s2
    wE0, wE1, wE2 = rot4_t(M4, M4_FE, w0, w1, w2)
    w0 = w1 = w2 = 0.0
    s0 = s1 = s2 = 0.0
    for i in range(6):
        z0, z1, z2 = M4[i, 0, 2], M4[i, 1, 2], M4[i, 2, 2]
        p0, p1, p2 = M4[i, 0, 3], M4[i, 1, 3], M4[i, 2, 3]
        qd = V[qdr, i]
        zd0, zd1, zd2 = cross(w0, w1, w2, z0, z1, z2)
        c0, c1, c2 = cross(w0, w1, w2, p0, p1, p2)
        pd0, pd1, pd2 = c0 - s0, c1 - s1, c2 - s2
        d0, d1, d2 = pe0 - p0, pe1 - p1, pe2 - p2
        a0, a1, a2 = cross(zd0, zd1, zd2, d0, d1, d2)
        b0, b1, b2 = cross(z0, z1, z2, ve0 - pd0, ve1 - pd1, ve2 - pd2)
        x0, x1, x2 = rot4_t(M4, M4_FE, a0 + b0, a1 + b1, a2 + b2)
        c0, c1, c2 = cross(z0, z1, z2, d0, d1, d2)
        y0, y1, y2 = rot4_t(M4, M4_FE, c0, c1, c2)
        c0, c1, c2 = cross(wE0, wE1, wE2, y0, y1, y2)
        M6[out, 0, i], M6[out, 1, i], M6[out, 2, i] = x0 - c0, x1 - c1, x2 - c2
        x0, x1, x2 = rot4_t(M4, M4_FE, zd0, zd1, zd2)
        y0, y1, y2 = rot4_t(M4, M4_FE, z0, z1, z2)
        c0, c1, c2 = cross(wE0, wE1, wE2, y0, y1, y2)
        M6[out, 3, i], M6[out, 4, i], M6[out, 5, i] = x0 - c0, x1 - c1, x2 - c2
        w0 += qd * z0
        w1 += qd * z1
        w2 += qd * z2
        c0, c1, c2 = cross(z0, z1, z2, p0, p1, p2)
        s0 += qd * c0
        s1 += qd * c1
        s2 += qd * c2


# --------------------------------------------------------------------------------------------
# The true task's terms (TaskOracle.evaluate) and the belief's J_s' q' (ModelBelief.jdot_qdot)
# --------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def oracle_rates(t, ip, M3, M4, M6, V):
    """``V_JDQ = J_s' q'`` (NaN without second order), ``V_DEDT`` and ``V_DDEDT`` (zeros for a
    still target, the latter NaN without second order) in closed form (module notes), after
    ``oracle_eval`` has put the true chain at q in M4 slots 0..6, ``C*_M_C`` in ``M4_CSMC``,
    ``e`` in ``V_S`` and, for a moving target, ``F_M_O(t)`` in ``M4_POSE`` and the twist of
    ``C*`` and its rate in ``V_TW``, ``V_TWD`` (``oracle_target`` of :mod:`smcvs.sim._fast_target`).
    Leaves ``c*R_c`` in ``M3_CSR`` and ``nu``, ``nu'`` of the chain in ``V_NU``, ``V_NUD`` for the belief."""
    second = ip[I_SECOND] != 0
    if not second and ip[I_TARGET] == STATIC:  # the first-order laws' still target: nothing
        for i in range(6):
            V[V_JDQ, i] = math.nan
            V[V_DEDT, i] = 0.0
            V[V_DDEDT, i] = 0.0
        return
    R = M3_CSR
    for i in range(3):
        for j in range(3):
            M3[R, i, j] = M4[M4_CSMC, i, j]
    u0, u1, u2 = V[V_S, 3], V[V_S, 4], V[V_S, 5]
    f, g = ltheta_coefficients(u0, u1, u2)
    v0 = v1 = v2 = w0 = w1 = w2 = vd0 = vd1 = vd2 = wd0 = wd1 = wd2 = 0.0
    if second:
        chain_rates(V, V_QD, M4, V_NU, V_NUD)
        gemv6(M6, M6_CVE, V, V_NU, V_XI)
        gemv6(M6, M6_CVE, V, V_NUD, V_XID)
        v0, v1, v2, w0, w1, w2 = V[V_XI, 0], V[V_XI, 1], V[V_XI, 2], V[V_XI, 3], V[V_XI, 4], \
            V[V_XI, 5]
        vd0, vd1, vd2 = V[V_XID, 0], V[V_XID, 1], V[V_XID, 2]
        wd0, wd1, wd2 = V[V_XID, 3], V[V_XID, 4], V[V_XID, 5]
        c0, c1, c2 = cross(w0, w1, w2, v0, v1, v2)
        V[V_JDQ, 0], V[V_JDQ, 1], V[V_JDQ, 2] = rot(M3, R, c0 + vd0, c1 + vd1, c2 + vd2)
        a0, a1, a2 = ltheta(u0, u1, u2, f, w0, w1, w2)
        b0, b1, b2 = ltheta_rate(u0, u1, u2, f, g, a0, a1, a2, w0, w1, w2)
        c0, c1, c2 = ltheta(u0, u1, u2, f, wd0, wd1, wd2)
        V[V_JDQ, 3], V[V_JDQ, 4], V[V_JDQ, 5] = b0 + c0, b1 + c1, b2 + c2
    else:
        for i in range(6):
            V[V_JDQ, i] = math.nan
    if ip[I_TARGET] == STATIC:
        for i in range(6):
            V[V_DEDT, i] = 0.0
            V[V_DDEDT, i] = 0.0
        return
    t0, t1, t2 = V[V_S, 0], V[V_S, 1], V[V_S, 2]
    vs0, vs1, vs2, ws0, ws1, ws2 = V[V_TW, 0], V[V_TW, 1], V[V_TW, 2], V[V_TW, 3], \
        V[V_TW, 4], V[V_TW, 5]
    x0, x1, x2 = rot_t(M3, R, ws0, ws1, ws2)                       # R^T w*
    c0, c1, c2 = cross(ws0, ws1, ws2, t0, t1, t2)
    et0, et1, et2 = -c0 - vs0, -c1 - vs1, -c2 - vs2                 # de/dt, translation
    V[V_DEDT, 0], V[V_DEDT, 1], V[V_DEDT, 2] = et0, et1, et2
    a0, a1, a2 = ltheta(u0, u1, u2, f, -x0, -x1, -x2)
    V[V_DEDT, 3], V[V_DEDT, 4], V[V_DEDT, 5] = a0, a1, a2
    if not second:
        for i in range(6):
            V[V_DDEDT, i] = math.nan
        return
    # e'' (q'' = 0) with both motions, minus J_s' q'
    y0, y1, y2 = rot(M3, R, v0, v1, v2)
    td0, td1, td2 = y0 + et0, y1 + et1, y2 + et2                    # t'
    o0, o1, o2 = w0 - x0, w1 - x1, w2 - x2                          # Om = w - R^T w*
    c0, c1, c2 = cross(o0, o1, o2, v0, v1, v2)
    y0, y1, y2 = rot(M3, R, c0 + vd0, c1 + vd1, c2 + vd2)
    wsd0, wsd1, wsd2 = V[V_TWD, 3], V[V_TWD, 4], V[V_TWD, 5]
    c0, c1, c2 = cross(wsd0, wsd1, wsd2, t0, t1, t2)
    d0, d1, d2 = cross(ws0, ws1, ws2, td0, td1, td2)
    V[V_DDEDT, 0] = (y0 - c0 - d0 - V[V_TWD, 0]) - V[V_JDQ, 0]
    V[V_DDEDT, 1] = (y1 - c1 - d1 - V[V_TWD, 1]) - V[V_JDQ, 1]
    V[V_DDEDT, 2] = (y2 - c2 - d2 - V[V_TWD, 2]) - V[V_JDQ, 2]
    c0, c1, c2 = cross(o0, o1, o2, x0, x1, x2)
    d0, d1, d2 = rot_t(M3, R, wsd0, wsd1, wsd2)
    od0, od1, od2 = wd0 + c0 - d0, wd1 + c1 - d1, wd2 + c2 - d2     # Om'
    a0, a1, a2 = ltheta(u0, u1, u2, f, o0, o1, o2)                  # (theta u)'
    b0, b1, b2 = ltheta_rate(u0, u1, u2, f, g, a0, a1, a2, o0, o1, o2)
    c0, c1, c2 = ltheta(u0, u1, u2, f, od0, od1, od2)
    V[V_DDEDT, 3] = (b0 + c0) - V[V_JDQ, 3]
    V[V_DDEDT, 4] = (b1 + c1) - V[V_JDQ, 4]
    V[V_DDEDT, 5] = (b2 + c2) - V[V_JDQ, 5]


@njit(cache=True, inline="always")
def corrupted_rate(M6, V, out, i, j, x, xd, qd):
    """``V[out, i] += (x + P_ij |x|)' q'_j = (x' + P_ij sign(x) x') q'_j`` (Sec. 11.3's
    ``J + j_e P o |J|``, ``P = M6_JEPP``)."""
    sg = 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)
    V[out, i] += (xd + M6[M6_JEPP, i, j] * sg * xd) * qd


@njit(cache=True)
def belief_rates(ip, M3, M4, M6, V, r, s, nut, num, nudm, out):
    """The controller's ``J_s' q'`` into ``V[out]`` (``ModelBelief.jdot_qdot``, target frozen):
    the derivative of ``J = L_s(s) cVe_hat eJe_hat`` along the joint motion, ``L_s`` at the
    true feature ``V[s]`` (``c*R_c`` in ``M3[r]``) moving with the true tool twist ``V[nut]``
    (through the true ``cVe``), ``eJe_hat q' = V[num]``, ``eJe_hat' q' = V[nudm]``; with a
    Jacobian error, ``J' + j_e P o sign(J) o J'`` from the full matrices (``eJe_hat`` in
    ``M6_EJE_H``, ``eJe_hat'`` in ``M6_EJED``)."""
    u0, u1, u2 = V[s, 3], V[s, 4], V[s, 5]
    f, g = ltheta_coefficients(u0, u1, u2)
    gemv6(M6, M6_CVE, V, nut, V_XI)
    w0, w1, w2 = V[V_XI, 3], V[V_XI, 4], V[V_XI, 5]                 # true camera w
    a0, a1, a2 = ltheta(u0, u1, u2, f, w0, w1, w2)                  # (theta u)'
    if ip[I_JAC_ERR] == 0:
        gemv6(M6, M6_CVE_B, V, num, V_XI)
        gemv6(M6, M6_CVE_B, V, nudm, V_XID)
        c0, c1, c2 = cross(w0, w1, w2, V[V_XI, 0], V[V_XI, 1], V[V_XI, 2])
        V[out, 0], V[out, 1], V[out, 2] = rot(M3, r, c0 + V[V_XID, 0], c1 + V[V_XID, 1],
                                              c2 + V[V_XID, 2])
        b0, b1, b2 = ltheta_rate(u0, u1, u2, f, g, a0, a1, a2, V[V_XI, 3], V[V_XI, 4],
                                 V[V_XI, 5])
        c0, c1, c2 = ltheta(u0, u1, u2, f, V[V_XID, 3], V[V_XID, 4], V[V_XID, 5])
        V[out, 3], V[out, 4], V[out, 5] = b0 + c0, b1 + c1, b2 + c2
        return
    for i in range(6):
        V[out, i] = 0.0
    for j in range(6):      # column j of J and J'
        for i in range(6):
            V[V_XI, i] = M6[M6_EJE_H, i, j]
            V[V_XID, i] = M6[M6_EJED, i, j]
        gemv6(M6, M6_CVE_B, V, V_XI, V_T1)
        gemv6(M6, M6_CVE_B, V, V_XID, V_T2)
        y0, y1, y2, y3, y4, y5 = V[V_T1, 0], V[V_T1, 1], V[V_T1, 2], V[V_T1, 3], V[V_T1, 4], \
            V[V_T1, 5]
        j0, j1, j2 = rot(M3, r, y0, y1, y2)
        j3, j4, j5 = ltheta(u0, u1, u2, f, y3, y4, y5)
        c0, c1, c2 = cross(w0, w1, w2, y0, y1, y2)
        d0, d1, d2 = rot(M3, r, c0 + V[V_T2, 0], c1 + V[V_T2, 1], c2 + V[V_T2, 2])
        b0, b1, b2 = ltheta_rate(u0, u1, u2, f, g, a0, a1, a2, y3, y4, y5)
        c0, c1, c2 = ltheta(u0, u1, u2, f, V[V_T2, 3], V[V_T2, 4], V[V_T2, 5])
        qd = V[V_QD, j]
        corrupted_rate(M6, V, out, 0, j, j0, d0, qd)
        corrupted_rate(M6, V, out, 1, j, j1, d1, qd)
        corrupted_rate(M6, V, out, 2, j, j2, d2, qd)
        corrupted_rate(M6, V, out, 3, j, j3, b0 + c0, qd)
        corrupted_rate(M6, V, out, 4, j, j4, b1 + c1, qd)
        corrupted_rate(M6, V, out, 5, j, j5, b2 + c2, qd)


# Numba's cache: a kernel is keyed on its own file only (see _fast_cache). This module's are
# flushed when it or a module it calls changes; the kinematic kernels that call it list it in
# their own digest (_fast_kernels._MODULES).
SHARED_FORMULAS = _fast_target.SHARED_FORMULAS
_MODULES = (_fast_layout, _fast_blas, _fast_target)
_FLUSH = (sys.modules[__name__],)
run_one = chain_rates      # the kernel whose cache directory holds the digest stamp
flush_stale_cache(sys.modules[__name__])
