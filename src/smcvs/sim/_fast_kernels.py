"""Compiled kernels of the fast path (Numba): kinematics, the PBVS feature, the task oracle, the
modelling errors, the control laws and the fixed-step loop, with no allocation per step.

Every kernel mirrors one function of the reference (NumPy) path, formula for formula and in the
same order of floating-point operations. The scalar formulas that both paths evaluate element by
element are not rewritten here: the kernels compile the reference's own functions
(:func:`smcvs.spatial.sinc`, :func:`~smcvs.spatial.rate_step` and
:func:`~smcvs.spatial.rate_points` of ``J_s' q'``,
:func:`smcvs.sim.targets.ellipsoidal_compact_pose`, :func:`smcvs.sim.model_errors.signed_error` and
:func:`~smcvs.sim.model_errors.executed_command`) with Numba.

============================  =================================================================
kernel                        reference
============================  =================================================================
:func:`fkine_all`             :meth:`smcvs.robot.dh.DHRobot.fkine_all`
:func:`kinematics`            ``DHRobot.fkine``, ``DHRobot.jacobe`` and ``PBVSTask.camera_pose``
:func:`thetau`                :func:`smcvs.spatial.thetau` (with its near-pi branch)
:func:`feature`               :class:`smcvs.vision.pbvs.FeaturePBVS` (``s``, eq. 58)
:func:`interaction`           ``FeaturePBVS.interaction`` and ``interaction_thetau``
:func:`task_jacobian`         ``J_s = L_s cVe eJe`` (eq. 3, ``PBVSTask.jacobian``)
:func:`oracle_eval`           :meth:`smcvs.sim.oracle.TaskOracle.evaluate` (eqs. 2, 4); its
                              second-order terms in closed form: :mod:`smcvs.sim._fast_rates`
:func:`belief_eval`           :class:`smcvs.sim.model_errors.ModelBelief` (eqs. 61-64, Sec. 11.3)
:func:`control`               :mod:`smcvs.control.laws` (eqs. 27-28, 33-34, 39-40, 43-47)
:func:`step`, :func:`run_one` :func:`smcvs.sim.loop.simulate`, plant of eqs. 7-9 (forward Euler)
============================  =================================================================

Model and data
--------------
As in Pinocchio, the immutable model (DH table ``DH``, flags ``ip``, parameters ``fp``, and the
model's matrices and vectors, copied into reserved slots) is kept apart from the workspace. The
workspace is four arrays of named slots, ``M4`` (4x4), ``M6`` (6x6), ``M3`` (3x3) and ``V``
(vectors of 6); kernels address slots by index (``M4[M4_FE, i, j]``) rather than by views,
because every view costs a reference count (about 10 ns) and a step makes hundreds of them.

The parts: :mod:`smcvs.sim._fast_layout` (the model's and workspace's slots),
:mod:`smcvs.sim._fast_blas` (FMA and the products in the rounding of NumPy's BLAS, which
:func:`smcvs.sim.fast.blas_compatible` checks), :mod:`smcvs.sim._fast_linalg` (singular values,
the law's inverse, the singularity check), :mod:`smcvs.sim._fast_adaptive` (the adaptive gains of
:mod:`smcvs.control.adaptive`), :mod:`smcvs.sim._fast_hosm` (the higher-order laws of
:mod:`smcvs.control.hosm`, eqs. H1-H2), :mod:`smcvs.sim._fast_target` (the desired camera pose
``F_M_C*(t)``, ``TaskOracle.desired_pose``, and its twist), :mod:`smcvs.sim._fast_rates` (``J_s'
q'`` and the target partials in closed form: the exception to the rule below, the reference
takes them by central differences, which ``derivatives="difference"`` keeps) and this module
(everything else, and the loop). Everything keeps the reference's order of operations (no
fast-math: LLVM neither reorders nor contracts). ``x ** 2`` on a NumPy scalar is libm's ``pow``
(not always correctly rounded): :func:`thetau` calls ``pow`` with a run-time exponent
(``fp[F_TWO]``) so that LLVM keeps the call.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

from .. import spatial
from . import _fast_adaptive, _fast_blas, _fast_hosm, _fast_layout, _fast_linalg, _fast_rates
from . import _fast_target
from . import model_errors as _errors
from . import targets as _targets
from ._fast_cache import flush_stale_cache
from ._fast_blas import dot6, fma, gemv6, gemv6_t, mm3, mm4, mm4h, mm6, square  # noqa: F401
from ._fast_layout import *  # noqa: F403 (the slot constants, frozen into the kernels)
from ._fast_adaptive import adaptive_gain
from ._fast_hosm import hosm_control
from ._fast_linalg import apply_inverse, singular_configuration
from ._fast_rates import belief_rates, chain_jacobian_rate, chain_rates, oracle_rates
from ._fast_target import desired_pose, ellipsoidal_compact_pose, oracle_target  # noqa: F401

# The scalar formulas the reference path also calls (plain Python there), compiled here: one
# source for both paths, the same IEEE operations in the same order.
_shared = njit(cache=True, inline="always")
rate_step = _shared(spatial.rate_step)               # J_s' q' (eq. 4): step and denominator
rate_points = _shared(spatial.rate_points)           # J_s' q': q +- d q'
signed_error = _shared(_errors.signed_error)         # x + c p o |x| (eqs. 61, Sec. 11.3)
executed_command = _shared(_errors.executed_command)  # u + c_e p o |u| + c_g p o u (59-60)

# --------------------------------------------------------------------------------------------
# Spatial maths (smcvs.spatial)
# --------------------------------------------------------------------------------------------
#: ``sin(x)/x`` with its series near 0: :func:`smcvs.spatial.sinc`, compiled.
sinc = _shared(spatial.sinc)


@njit(cache=True, inline="always")
def inv_transform(M, src, dst):
    """``M[dst] = inv(M[src]) = [R^T, (-R^T) t]`` (:func:`smcvs.spatial.inv`)."""
    for i in range(3):
        for j in range(3):
            M[dst, i, j] = M[src, j, i]
    t0, t1, t2 = M[src, 0, 3], M[src, 1, 3], M[src, 2, 3]
    for i in range(3):
        M[dst, i, 3] = fma(-M[src, 2, i], t2, fma(-M[src, 1, i], t1, fma(-M[src, 0, i], t0, 0.0)))
    M[dst, 3, 0] = 0.0
    M[dst, 3, 1] = 0.0
    M[dst, 3, 2] = 0.0
    M[dst, 3, 3] = 1.0


@njit(cache=True, inline="always")
def thetau(M, r, two, M3):
    """Angle-axis ``theta u`` (``theta`` in [0, pi]) of the rotation block of ``M[r]``.

    :func:`smcvs.spatial.thetau`: ``w / sinc(theta)`` for ``c > -0.9``, else the axis from the
    symmetric part (largest diagonal entry), its sign from ``w = sin(theta) u``.
    """
    c = 0.5 * (M[r, 0, 0] + M[r, 1, 1] + M[r, 2, 2] - 1.0)
    w0 = 0.5 * (M[r, 2, 1] - M[r, 1, 2])
    w1 = 0.5 * (M[r, 0, 2] - M[r, 2, 0])
    w2 = 0.5 * (M[r, 1, 0] - M[r, 0, 1])
    s = math.sqrt(square(w0, two) + square(w1, two) + square(w2, two))
    theta = math.atan2(s, c)
    if c > -0.9:
        sc = sinc(theta)
        return w0 / sc, w1 / sc, w2 / sc
    omc = 1.0 - c
    for i in range(3):
        for j in range(3):
            M3[M3_B, i, j] = (0.5 * (M[r, i, j] + M[r, j, i]) - c * (1.0 if i == j else 0.0)) / omc
    k = 0
    for i in range(1, 3):
        if M3[M3_B, i, i] > M3[M3_B, k, k]:
            k = i
    den = math.sqrt(max(M3[M3_B, k, k], 1e-300))
    u0, u1, u2 = M3[M3_B, 0, k] / den, M3[M3_B, 1, k] / den, M3[M3_B, 2, k] / den
    if fma(u2, w2, fma(u1, w1, fma(u0, w0, 0.0))) < 0.0:
        u0, u1, u2 = -u0, -u1, -u2
    nrm = math.sqrt(fma(u2, u2, fma(u1, u1, fma(u0, u0, 0.0))))
    return theta * (u0 / nrm), theta * (u1 / nrm), theta * (u2 / nrm)


# --------------------------------------------------------------------------------------------
# Robot kinematics (smcvs.robot.dh.DHRobot)
# --------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def fkine_all(V, qr, DH, d, M4):
    """Frames ``F_M_i`` (i = 0..6) of joints ``V[qr]`` into slots 0..6 (``fkine_all``):
    ``F_M_0 = base``, ``F_M_i = F_M_{i-1} A_i``, ``A_i = Rz(th) Tz(d) Tx(a) Rx(alpha)`` =
    ``[[ct, -st ca, st sa, a ct], [st, ct ca, -ct sa, a st], [0, sa, ca, d], [0, 0, 0, 1]]``.
    The FMA chains skip the trailing zero entries of ``A_i``: ``fma(x, 0, acc) = acc``, so the
    result is NumPy's (up to the sign of an exact zero)."""
    for i in range(4):
        for j in range(4):
            M4[0, i, j] = M4[M4_BASE, i, j]
    for i in range(6):
        th = V[qr, i] + DH[d, i, 2]
        ct, st = math.cos(th), math.sin(th)
        ca, sa = DH[d, i, 3], DH[d, i, 4]
        a, dd = DH[d, i, 1], DH[d, i, 0]
        a01, a02, a03 = -st * ca, st * sa, a * ct
        a11, a12, a13 = ct * ca, -ct * sa, a * st
        for r in range(3):
            t0, t1, t2, t3 = M4[i, r, 0], M4[i, r, 1], M4[i, r, 2], M4[i, r, 3]
            M4[i + 1, r, 0] = fma(t1, st, fma(t0, ct, 0.0))
            M4[i + 1, r, 1] = fma(t2, sa, fma(t1, a11, fma(t0, a01, 0.0)))
            M4[i + 1, r, 2] = fma(t2, ca, fma(t1, a12, fma(t0, a02, 0.0)))
            M4[i + 1, r, 3] = fma(t3, 1.0, fma(t2, dd, fma(t1, a13, fma(t0, a03, 0.0))))
        M4[i + 1, 3, 0] = 0.0
        M4[i + 1, 3, 1] = 0.0
        M4[i + 1, 3, 2] = 0.0
        M4[i + 1, 3, 3] = 1.0


@njit(cache=True, _nrt=False)  # no reference counting: see _fast_layout
def kinematics(V, qr, DH, d, M4, M6, fmc, eje, want_pose, want_jac):
    """Tool pose ``F_M_E`` (``M4_FE``), camera pose ``F_M_C = F_M_E eMc`` (``M4[fmc]``,
    ``PBVSTask.camera_pose``) and ``eJe`` (``M6[eje]``, ``DHRobot.jacobe``: ``R^T`` applied to
    the columns ``[z_i x (p_e - p_i); z_i]`` of ``jacob0``)."""
    fkine_all(V, qr, DH, d, M4)
    mm4h(M4, 6, M4_TOOL, M4_FE)
    if want_pose:
        mm4h(M4, M4_FE, M4_EMC, fmc)
    if want_jac:
        for i in range(6):
            z0, z1, z2 = M4[i, 0, 2], M4[i, 1, 2], M4[i, 2, 2]
            d0 = M4[M4_FE, 0, 3] - M4[i, 0, 3]
            d1 = M4[M4_FE, 1, 3] - M4[i, 1, 3]
            d2 = M4[M4_FE, 2, 3] - M4[i, 2, 3]
            M6[M6_J0, 0, i] = z1 * d2 - z2 * d1
            M6[M6_J0, 1, i] = z2 * d0 - z0 * d2
            M6[M6_J0, 2, i] = z0 * d1 - z1 * d0
            M6[M6_J0, 3, i] = z0
            M6[M6_J0, 4, i] = z1
            M6[M6_J0, 5, i] = z2
        for r in range(3):  # [R^T J0[:3]; R^T J0[3:]]
            r0, r1, r2 = M4[M4_FE, 0, r], M4[M4_FE, 1, r], M4[M4_FE, 2, r]
            for c in range(6):
                M6[eje, r, c] = fma(r2, M6[M6_J0, 2, c], fma(r1, M6[M6_J0, 1, c],
                                    fma(r0, M6[M6_J0, 0, c], 0.0)))
                M6[eje, 3 + r, c] = fma(r2, M6[M6_J0, 5, c], fma(r1, M6[M6_J0, 4, c],
                                        fma(r0, M6[M6_J0, 3, c], 0.0)))


# --------------------------------------------------------------------------------------------
# PBVS feature and task Jacobian (smcvs.vision.pbvs)
# --------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def feature(M4, inv, fmc, two, M3, V, s):
    """``V[s] = [c*t_c, thetau(c*R_c)]`` (eq. 58) of ``C*_M_C = inv(F_M_C*) F_M_C``
    (``M4_CSMC``), with ``M4[inv] = inv(F_M_C*)`` and ``M4[fmc] = F_M_C``."""
    mm4h(M4, inv, fmc, M4_CSMC)
    V[s, 0] = M4[M4_CSMC, 0, 3]
    V[s, 1] = M4[M4_CSMC, 1, 3]
    V[s, 2] = M4[M4_CSMC, 2, 3]
    V[s, 3], V[s, 4], V[s, 5] = thetau(M4, M4_CSMC, two, M3)


@njit(cache=True, inline="always")
def interaction(M4, V, s, M3, M6, out):
    """``M6[out] = L_s = [[c*R_c, 0], [0, L_thetau]]`` for the feature ``V[s]`` of ``M4_CSMC``,
    ``L_thetau = I + (theta/2)[u]x + (1 - sinc(theta)/sinc^2(theta/2))[u]x^2``."""
    for i in range(6):
        for j in range(6):
            M6[out, i, j] = 0.0
    for i in range(3):
        for j in range(3):
            M6[out, i, j] = M4[M4_CSMC, i, j]
    tu0, tu1, tu2 = V[s, 3], V[s, 4], V[s, 5]
    theta = math.sqrt(fma(tu2, tu2, fma(tu1, tu1, fma(tu0, tu0, 0.0))))
    if theta < 1e-12:
        for i in range(3):
            M6[out, 3 + i, 3 + i] = 1.0
        return
    x, y, z = tu0 / theta, tu1 / theta, tu2 / theta
    S = M3_S
    M3[S, 0, 0], M3[S, 0, 1], M3[S, 0, 2] = 0.0, -z, y
    M3[S, 1, 0], M3[S, 1, 1], M3[S, 1, 2] = z, 0.0, -x
    M3[S, 2, 0], M3[S, 2, 1], M3[S, 2, 2] = -y, x, 0.0
    half = sinc(theta / 2.0)
    mm3(M3, S, S, M3_SS)
    h2 = theta / 2.0
    coef = 1.0 - sinc(theta) / (half * half)
    for i in range(3):
        for j in range(3):
            M6[out, 3 + i, 3 + j] = ((1.0 if i == j else 0.0) + h2 * M3[S, i, j]) \
                + coef * M3[M3_SS, i, j]


@njit(cache=True, inline="always")
def task_jacobian(M6, l, cve, eje, out, ur_zero):
    """``M6[out] = J_s = (L_s cVe) eJe`` (eq. 3).

    The FMA chains of the two products skip the structural zeros: the off-diagonal blocks of
    ``L_s`` and the lower-left block of ``cVe`` (exact zeros, checked when the model is built),
    and with ``ur_zero`` its upper-right block ``[t]x R`` (``cMe`` without translation). A
    leading zero term leaves an FMA chain bit for bit, a trailing one up to the sign of an
    exact zero: the result is NumPy's.
    """
    LC = M6_LC
    for i in range(3):
        r0, r1, r2 = M6[l, i, 0], M6[l, i, 1], M6[l, i, 2]
        g0, g1, g2 = M6[l, 3 + i, 3], M6[l, 3 + i, 4], M6[l, 3 + i, 5]
        for j in range(6):
            M6[LC, i, j] = fma(r2, M6[cve, 2, j], fma(r1, M6[cve, 1, j], fma(r0, M6[cve, 0, j],
                                                                           0.0)))
        for j in range(3):
            M6[LC, 3 + i, j] = 0.0
            M6[LC, 3 + i, 3 + j] = fma(g2, M6[cve, 5, 3 + j], fma(g1, M6[cve, 4, 3 + j],
                                       fma(g0, M6[cve, 3, 3 + j], 0.0)))
    for i in range(3):
        a0, a1, a2 = M6[LC, i, 0], M6[LC, i, 1], M6[LC, i, 2]
        a3, a4, a5 = M6[LC, i, 3], M6[LC, i, 4], M6[LC, i, 5]
        b3, b4, b5 = M6[LC, 3 + i, 3], M6[LC, 3 + i, 4], M6[LC, 3 + i, 5]
        for j in range(6):
            top = fma(a2, M6[eje, 2, j], fma(a1, M6[eje, 1, j], fma(a0, M6[eje, 0, j], 0.0)))
            if not ur_zero:
                top = fma(a5, M6[eje, 5, j], fma(a4, M6[eje, 4, j], fma(a3, M6[eje, 3, j], top)))
            M6[out, i, j] = top
            M6[out, 3 + i, j] = fma(b5, M6[eje, 5, j], fma(b4, M6[eje, 4, j],
                                    fma(b3, M6[eje, 3, j], 0.0)))


# --------------------------------------------------------------------------------------------
# Task Jacobians at a configuration (PBVSTask.jacobian, ModelBelief.jacobian)
# --------------------------------------------------------------------------------------------
@njit(cache=True, _nrt=False)  # no reference counting: see _fast_layout
def jacobian_at(V, qr, inv, ip, fp, DH, dh_jac, cve, M3, M4, M6, out):
    """``M6[out] = J_s`` at joints ``V[qr]`` for the desired pose ``inv(M4[inv])``: ``L_s`` of
    the true kinematics' feature, ``eJe`` of the chain ``DH[dh_jac]``, ``cVe = M6[cve]``."""
    two = fp[F_TWO]
    if dh_jac == DH_TRUE or ip[I_DH_ERR] == 0:
        kinematics(V, qr, DH, DH_TRUE, M4, M6, M4_FMC_H, M6_EJE_H, True, True)
    else:
        kinematics(V, qr, DH, DH_TRUE, M4, M6, M4_FMC_H, M6_EJE_H, True, False)
        kinematics(V, qr, DH, dh_jac, M4, M6, M4_FMC_H, M6_EJE_H, False, True)
    feature(M4, inv, M4_FMC_H, two, M3, V, V_X)
    interaction(M4, V, V_X, M3, M6, M6_L)
    ur0 = ip[I_CVE_UR0] != 0 if cve == M6_CVE else ip[I_CVEB_UR0] != 0
    task_jacobian(M6, M6_L, cve, M6_EJE_H, out, ur0)


@njit(cache=True, _nrt=False)  # no reference counting: see _fast_layout
def belief_jacobian(V, qr, inv, truth_feature, ip, fp, DH, M3, M4, M6, out):
    """The controller's ``J_s`` at the true joints ``V[qr]`` (``ModelBelief.jacobian``).

    ``J_s = L_s(s_hat) cVe_hat eJe_hat(q_hat)`` with the joint reading ``q_hat = q + q_e p``
    (eq. 64), the controller's DH lengths (eq. 63) and ``cMe`` (eq. 62), ``s_hat`` the true
    feature at ``q_hat``; then ``J + j_e P o |J|`` (Sec. 11.3). With ``truth_feature`` and an
    exact joint reading, ``L_s`` is the truth's (``M6_LT``), as the reference passes it.
    """
    joint = ip[I_JOINT_ERR] != 0
    if truth_feature and not joint:
        if ip[I_DH_ERR] == 0:
            task_jacobian(M6, M6_LT, M6_CVE_B, M6_EJE, out, ip[I_CVEB_UR0] != 0)
        else:
            kinematics(V, qr, DH, DH_MODEL, M4, M6, M4_FMC_H, M6_EJE_H, False, True)
            task_jacobian(M6, M6_LT, M6_CVE_B, M6_EJE_H, out, ip[I_CVEB_UR0] != 0)
    else:
        for i in range(6):
            V[V_QH, i] = V[qr, i] + V[V_QEP, i] if joint else V[qr, i]
        jacobian_at(V, V_QH, inv, ip, fp, DH, DH_MODEL, M6_CVE_B, M3, M4, M6, out)
    if ip[I_JAC_ERR] != 0:
        for i in range(6):
            for j in range(6):
                M6[out, i, j] = signed_error(M6[out, i, j], M6[M6_JEPP, i, j])


@njit(cache=True, _nrt=False)  # no reference counting: see _fast_layout
def belief_rate(V, inv, ip, fp, DH, M3, M4, M6, out):
    """The controller's ``J_s' q'`` in closed form (``ModelBelief.jdot_qdot``, eq. 4): the true
    camera at ``q_hat`` (the oracle's chain and feature without a joint error), the controller's
    chain at ``q_hat`` (the true one without DH and Jacobian errors), then
    :func:`smcvs.sim._fast_rates.belief_rates`."""
    r, s, nut, nudt = M3_CSR, V_S, V_NU, V_NUD      # left by oracle_rates (truth at q)
    qh = V_Q
    if ip[I_JOINT_ERR] != 0:
        qh = V_QH
        for i in range(6):
            V[V_QH, i] = V[V_Q, i] + V[V_QEP, i]
        kinematics(V, V_QH, DH, DH_TRUE, M4, M6, M4_FMC_H, M6_EJE_H, True, False)
        feature(M4, inv, M4_FMC_H, fp[F_TWO], M3, V, V_SH)
        for i in range(3):
            for j in range(3):
                M3[M3_CSRB, i, j] = M4[M4_CSMC, i, j]
        chain_rates(V, V_QD, M4, V_NUB, V_NUDB)
        r, s, nut, nudt = M3_CSRB, V_SH, V_NUB, V_NUDB
    num, nudm = nut, nudt
    jac = ip[I_JAC_ERR] != 0
    if ip[I_DH_ERR] != 0 or jac:
        kinematics(V, qh, DH, DH_MODEL, M4, M6, M4_FMC_H, M6_EJE_H, False, jac)
        if jac:
            chain_jacobian_rate(V, V_QD, M4, M6, M6_EJED)
        else:
            chain_rates(V, V_QD, M4, V_NUM, V_NUDM)
            num, nudm = V_NUM, V_NUDM
    belief_rates(ip, M3, M4, M6, V, r, s, nut, num, nudm, out)


@njit(cache=True, _nrt=False)  # no reference counting: see _fast_layout
def jdot_qdot(V, qr, qdr, inv, belief, ip, fp, DH, M3, M4, M6, out):
    """``V[out] = J_s' q'`` with the target frozen (eq. 4), ``PBVSTask.jdot_qdot`` (the true
    task; ``oracle_eval`` calls it with ``derivatives="difference"`` only) or, with
    ``belief``, ``ModelBelief.jdot_qdot``. ``ip[I_DERIV]``: ``DIFFERENCE``, the reference's
    central difference of ``J_s`` along ``q'``, step ``h / |q'|``, ``h = 1e-6``
    (:func:`smcvs.spatial.jacobian_rate`'s :func:`~smcvs.spatial.rate_step` and
    :func:`~smcvs.spatial.rate_points`, with ``|q'|`` and the product in the rounding of
    NumPy's BLAS: :func:`dot6`, :func:`gemv6`); ``ANALYTIC``, the closed form of
    :func:`smcvs.sim._fast_rates.belief_rates` (:func:`belief_rate`)."""
    if belief and ip[I_DERIV] == ANALYTIC:
        belief_rate(V, inv, ip, fp, DH, M3, M4, M6, out)
        return
    nrm = math.sqrt(dot6(V, qdr, qdr))
    if nrm == 0.0:
        for i in range(6):
            V[out, i] = 0.0
        return
    dt, den = rate_step(fp[F_HJ], nrm)
    for i in range(6):
        V[V_QP, i], V[V_QM, i] = rate_points(V[qr, i], V[qdr, i], dt)
    if belief:
        belief_jacobian(V, V_QP, inv, False, ip, fp, DH, M3, M4, M6, M6_JP)
        belief_jacobian(V, V_QM, inv, False, ip, fp, DH, M3, M4, M6, M6_JM)
    else:
        jacobian_at(V, V_QP, inv, ip, fp, DH, DH_TRUE, M6_CVE, M3, M4, M6, M6_JP)
        jacobian_at(V, V_QM, inv, ip, fp, DH, DH_TRUE, M6_CVE, M3, M4, M6, M6_JM)
    for i in range(6):
        for j in range(6):
            M6[M6_D, i, j] = M6[M6_JP, i, j] - M6[M6_JM, i, j]
    gemv6(M6, M6_D, V, qdr, out)
    for i in range(6):
        V[out, i] = V[out, i] / den


# --------------------------------------------------------------------------------------------
# The true task (smcvs.sim.oracle.TaskOracle) and the controller's belief (ModelBelief)
# --------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def oracle_differences(t, ip, fp, DH, M3, M4, M6, V):
    """``V_JDQ`` (:func:`jdot_qdot`), ``V_DEDT`` and ``V_DDEDT`` as the reference takes them
    (``derivatives="difference"``): central differences in t of the feature and of ``J_s``
    (step ``h_t``, ``l_tt`` the second difference), exact zeros for a still target, NaN for
    the second-order terms when they are not needed."""
    second = ip[I_SECOND] != 0
    two = fp[F_TWO]
    if second:
        jdot_qdot(V, V_Q, V_QD, M4_INV, False, ip, fp, DH, M3, M4, M6, V_JDQ)
    else:
        for i in range(6):
            V[V_JDQ, i] = np.nan
    if ip[I_TARGET] != STATIC:
        h = fp[F_HT]
        desired_pose(ip, t + h, M3, M4, M4_FMCS_P)
        desired_pose(ip, t - h, M3, M4, M4_FMCS_M)
        inv_transform(M4, M4_FMCS_P, M4_INV_P)
        inv_transform(M4, M4_FMCS_M, M4_INV_M)
        # s(q, t +- h) and, for the second order, J_s(q, t +- h) (sharing eJe(q))
        feature(M4, M4_INV_P, M4_FMC, two, M3, V, V_SP)
        if second:
            interaction(M4, V, V_SP, M3, M6, M6_L)
            task_jacobian(M6, M6_L, M6_CVE, M6_EJE, M6_JP, ip[I_CVE_UR0] != 0)
        feature(M4, M4_INV_M, M4_FMC, two, M3, V, V_SM)
        if second:
            interaction(M4, V, V_SM, M3, M6, M6_L)
            task_jacobian(M6, M6_L, M6_CVE, M6_EJE, M6_JM, ip[I_CVE_UR0] != 0)
        for i in range(6):
            V[V_DEDT, i] = (V[V_SP, i] - V[V_SM, i]) / (2 * h)
        if second:  # dde/dt = 2 l_qt q' + l_tt
            for i in range(6):
                for j in range(6):
                    M6[M6_D, i, j] = M6[M6_JP, i, j] - M6[M6_JM, i, j]
            gemv6(M6, M6_D, V, V_QD, V_X)
            for i in range(6):
                l_tt = (V[V_SP, i] - 2 * V[V_S, i] + V[V_SM, i]) / (h * h)
                V[V_DDEDT, i] = 2.0 * (V[V_X, i] / (2 * h)) + l_tt
        else:
            for i in range(6):
                V[V_DDEDT, i] = np.nan
    else:
        for i in range(6):
            V[V_DEDT, i] = 0.0
            V[V_DDEDT, i] = 0.0


@njit(cache=True, _nrt=False)  # no reference counting: see _fast_layout
def oracle_eval(t, ip, fp, DH, M3, M4, M6, V):
    """Exact ``e, J_s, e', e''`` and target partials at ``(q, q', q'', t)`` (``TaskOracle.
    evaluate``, eqs. 2 and 4: ``e' = J_s q' + de/dt``, ``e'' = J_s q'' + J_s' q' + de'/dt``).

    Into the workspace: ``V_S`` (= ``e``), ``M6_J``, ``M6_LT`` (its ``L_s``), ``M6_EJE``,
    ``V_EDOT``, ``V_EDDOT``, ``V_DEDT``, ``V_DDEDT``, ``V_JDQ`` (NaN without second order),
    ``M4_FMC``, ``M4_FMCS`` (``F_M_C*(t)``) and ``M4_INV`` (its inverse). ``J_s' q'`` and the
    target partials by ``ip[I_DERIV]``: closed forms (``ANALYTIC``,
    :func:`smcvs.sim._fast_rates.oracle_rates`) or the reference's central differences
    (``DIFFERENCE``, :func:`oracle_differences`); static targets give exact zeros.
    """
    two = fp[F_TWO]
    oracle_target(ip, t, M3, M4, V, M4_FMCS)  # and, moving + ANALYTIC, V_TW, V_TWD
    inv_transform(M4, M4_FMCS, M4_INV)
    kinematics(V, V_Q, DH, DH_TRUE, M4, M6, M4_FMC, M6_EJE, True, True)
    feature(M4, M4_INV, M4_FMC, two, M3, V, V_S)
    interaction(M4, V, V_S, M3, M6, M6_LT)
    task_jacobian(M6, M6_LT, M6_CVE, M6_EJE, M6_J, ip[I_CVE_UR0] != 0)
    if ip[I_DERIV] == ANALYTIC:  # closed forms (smcvs.sim._fast_rates)
        oracle_rates(t, ip, M3, M4, M6, V)
    else:
        oracle_differences(t, ip, fp, DH, M3, M4, M6, V)
    gemv6(M6, M6_J, V, V_QD, V_EDOT)
    gemv6(M6, M6_J, V, V_QDD, V_EDDOT)
    for i in range(6):
        V[V_EDOT, i] = V[V_EDOT, i] + V[V_DEDT, i]
        V[V_EDDOT, i] = V[V_EDDOT, i] + V[V_JDQ, i] + V[V_DDEDT, i]


@njit(cache=True, _nrt=False)  # no reference counting: see _fast_layout
def belief_eval(ip, fp, DH, M3, M4, M6, V):
    """The controller's ``J_s`` (``M6_JB``), ``J_s' q'`` (``V_JDQB``) and target-motion
    estimates (``V_DEDTB``, ``V_DDEDTB``: eq. 61 on the true ones): the truth without model
    errors (``IdealBelief``), else ``ModelBelief.measurement``."""
    if ip[I_ANY_MODEL] != 0:
        belief_jacobian(V, V_Q, M4_INV, True, ip, fp, DH, M3, M4, M6, M6_JB)
        finite = True
        for i in range(6):
            if not np.isfinite(V[V_JDQ, i]):
                finite = False
        if finite:
            jdot_qdot(V, V_Q, V_QD, M4_INV, True, ip, fp, DH, M3, M4, M6, V_JDQB)
        else:
            for i in range(6):
                V[V_JDQB, i] = V[V_JDQ, i]
    else:
        for i in range(6):
            for j in range(6):
                M6[M6_JB, i, j] = M6[M6_J, i, j]
            V[V_JDQB, i] = V[V_JDQ, i]
    tm = ip[I_TM_ERR] != 0
    for i in range(6):
        x, y = V[V_DEDT, i], V[V_DDEDT, i]
        V[V_DEDTB, i] = signed_error(x, V[V_TMP, i]) if tm else x
        V[V_DDEDTB, i] = signed_error(y, V[V_TMP, i]) if tm else y


# --------------------------------------------------------------------------------------------
# The control laws (smcvs.control.laws)
# --------------------------------------------------------------------------------------------
@njit(cache=True, _nrt=False)  # no reference counting: see _fast_layout
def control(ip, fp, M6, V):
    """The command ``V_U`` and ``V_PHI`` of the law; False when the pseudoinverse meets a
    singular ``J_s`` (the reference's ``SingularityError``).

    ``phi`` = ``e``, ``e + Ka e'`` or ``e + Kj1 e' + Kj2 e''`` (eqs. 23, 29, 35). SMC: ``u =
    -(u+ / c) J_s^# sign(phi)``, ``c`` = 1, Ka, Kj2 (eqs. 27-28, 33-34, 39-40). Continuous:
    ``-J_s^+ (e / Ka + de/dt)`` (eq. 43), ``-J_s^+ (e / Kj2 + (Kj1 / Kj2) e' + J_s' q' + de'/dt)``
    (eq. 46), the target-motion terms given or estimated by eqs. 44 and 47. Super-twisting
    (and its implicit discretization) and quasi-continuous (eqs. H1-H3):
    :func:`smcvs.sim._fast_hosm.hosm_control`.
    """
    K1, K2 = fp[F_K1], fp[F_K2]
    surf = ip[I_SURFACE]
    for i in range(6):
        if surf == VEL:
            V[V_PHI, i] = V[V_S, i]
        elif surf == ACC:
            V[V_PHI, i] = V[V_S, i] + K1 * V[V_EDOT, i]
        else:
            V[V_PHI, i] = V[V_S, i] + K1 * V[V_EDOT, i] + K2 * V[V_EDDOT, i]
    if ip[I_FAMILY] >= STA:  # eqs. H1-H3 (smcvs.sim._fast_hosm)
        return hosm_control(ip, fp, M6, V)
    if ip[I_FAMILY] == SMC:
        for i in range(6):
            p = V[V_PHI, i]
            V[V_SGN, i] = 1.0 if p > 0.0 else (-1.0 if p < 0.0 else (0.0 if p == 0.0 else p))
        if ip[I_INVERSE] == TRANSPOSE:
            gemv6_t(M6, M6_JB, V, V_SGN, V_X)
        elif not apply_inverse(ip, fp, M6, V, V_SGN, V_X):
            return False
        gain = fp[F_UPLUS] if ip[I_ADAPT] == ADAPT_NONE else adaptive_gain(ip, fp, V, V_PHI)
        coef = -(gain / fp[F_LG])
        for i in range(6):
            V[V_U, i] = coef * V[V_X, i]
        return True
    if surf == ACC:  # continuous-vel (eq. 43)
        if ip[I_ESTIMATE] != 0:  # eq. 44: de/dt = e' - J_s q'
            gemv6(M6, M6_JB, V, V_QD, V_T2)
            for i in range(6):
                V[V_T2, i] = V[V_EDOT, i] - V[V_T2, i]
        else:
            for i in range(6):
                V[V_T2, i] = V[V_DEDTB, i]
        for i in range(6):
            V[V_X, i] = V[V_S, i] / K1 + V[V_T2, i]
    else:  # continuous-acc (eq. 46)
        if ip[I_ESTIMATE] != 0:  # eq. 47: de'/dt = e'' - J_s q'' - J_s' q'
            gemv6(M6, M6_JB, V, V_QDD, V_T2)
            for i in range(6):
                V[V_T2, i] = V[V_EDDOT, i] - V[V_T2, i] - V[V_JDQB, i]
        else:
            for i in range(6):
                V[V_T2, i] = V[V_DDEDTB, i]
        r = K1 / K2
        for i in range(6):
            V[V_X, i] = V[V_S, i] / K2 + r * V[V_EDOT, i] + V[V_JDQB, i] + V[V_T2, i]
    if not apply_inverse(ip, fp, M6, V, V_X, V_U):
        return False
    for i in range(6):
        V[V_U, i] = -V[V_U, i]
    return True


# --------------------------------------------------------------------------------------------
# The fixed-step loop (smcvs.sim.loop.simulate) with the plant of eqs. 7-9
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def new_workspace(mats, cve, jepp, vecs):
    """The workspace of one run (allocated once per run, never per step), with the model's
    matrices and vectors copied into their slots."""
    M4 = np.zeros((N_M4, 4, 4))
    M6 = np.zeros((N_M6, 6, 6))
    M3 = np.zeros((N_M3, 3, 3))
    V = np.zeros((N_V, 6))
    M4[M4_BASE:M4_BASE + N_MODEL_M4] = mats
    M6[M6_CVE] = cve[0]
    M6[M6_CVE_B] = cve[1]
    M6[M6_JEPP] = jepp
    V[:N_MODEL_V] = vecs
    V[V_Q] = vecs[V_Q0]
    V[V_QD] = vecs[V_QD0]
    V[V_QDD] = vecs[V_QDD0]
    return M3, M4, M6, V


@njit(cache=True, _nrt=False)  # no reference counting: see _fast_layout
def finite_row(V, r):
    for i in range(6):
        if not np.isfinite(V[r, i]):
            return False
    return True


@njit(cache=True, _nrt=False)  # no reference counting: see _fast_layout
def step(k, ip, fp, DH, M3, M4, M6, V, rec):
    """Sample ``t_k = k Ts`` (``simulate``'s order): state checks, oracle, singularity check,
    belief, law, low-level loop ``u + c_e p o |u| + c_g p o u`` (eqs. 59-60), hold, record
    sample ``k`` into ``rec`` (field-major, see :func:`run_one`), forward Euler. Returns a
    status."""
    ts = fp[F_TS]
    t = k * ts
    if not (finite_row(V, V_Q) and finite_row(V, V_QD) and finite_row(V, V_QDD)):
        return ST_NONFINITE_STATE
    if ip[I_SPEED] != 0:
        for i in range(6):
            if abs(V[V_QD, i]) > V[V_QDSTOP, i]:
                return ST_SPEED
    oracle_eval(t, ip, fp, DH, M3, M4, M6, V)
    if singular_configuration(ip, fp, M6, V):
        return ST_SINGULAR_CONFIG
    belief_eval(ip, fp, DH, M3, M4, M6, V)
    if not control(ip, fp, M6, V):
        return ST_SINGULAR
    if not finite_row(V, V_U):
        return ST_NONFINITE_CMD
    for i in range(6):
        u = V[V_U, i]
        V[V_UA, i] = executed_command(u, V[V_CEP, i], V[V_CGP, i]) if ip[I_LOWLEVEL] != 0 else u
    order = ip[I_ORDER]
    for i in range(6):  # hold: the executed command is the state during the coming step
        if order == VEL:
            V[V_QD, i] = V[V_UA, i]
        elif order == ACC:
            V[V_QDD, i] = V[V_UA, i]
    gemv6(M6, M6_J, V, V_QD, V_X)
    n = rec.shape[0] // N_REC  # field-major record (see run_one): column c, width w at n c
    k6 = 6 * k
    for i in range(6):
        rec[n * R_Q + k6 + i] = V[V_Q, i]
        rec[n * R_QD + k6 + i] = V[V_QD, i]
        rec[n * R_QDD + k6 + i] = V[V_QDD, i]
        rec[n * R_CMD + k6 + i] = V[V_U, i]
        rec[n * R_E + k6 + i] = V[V_S, i]
        rec[n * R_PHI + k6 + i] = V[V_PHI, i]
        rec[n * R_EDOT + k6 + i] = V[V_X, i] + V[V_DEDT, i]
    adapt = ip[I_ADAPT] != ADAPT_NONE
    rec[n * R_UPLUS + k] = V[V_ADAPT, 1] if adapt else fp[F_UPLUS]
    rec[n * R_EPS + k] = V[V_ADAPT, 3] if adapt else np.nan
    cam = n * R_CAM + k6
    for i in range(3):
        rec[cam + i] = M4[M4_FMC, i, 3]
        rec[n * R_TGT + 3 * k + i] = M4[M4_FMCS, i, 3]  # F_M_C*(t), as the oracle evaluated it
    rec[cam + 3], rec[cam + 4], rec[cam + 5] = thetau(M4, M4_FMC, fp[F_TWO], M3)
    for i in range(6):  # forward Euler (KinematicPlant.step), each state from the old ones
        V[V_Q, i] = V[V_Q, i] + ts * V[V_QD, i]
        if order != VEL:
            V[V_QD, i] = V[V_QD, i] + ts * V[V_QDD, i]
        if order != VEL and order != ACC:
            V[V_QDD, i] = V[V_QDD, i] + ts * V[V_UA, i]
    return ST_OK


@njit(cache=True, nogil=True)
def run_one(ip, fp, DH, mats, cve, vecs, jepp, n_steps, rec, out):
    """A whole fixed-step run (``simulate``): samples ``0..k-1`` are recorded into ``rec``
    (shape ``(n_steps * N_REC,)``), field-major: the signal of record columns ``c..c+w-1``
    (``R_Q``: 6 columns, ``R_TGT``: 3, ``R_UPLUS``: 1, ...) is the C-ordered ``(n_steps, w)``
    block ``rec[n_steps c : n_steps (c + w)]``, so that each signal is a view, not a copy.
    ``out`` (``N_OUT``) receives the joint state at the stop, the true and believed ``J_s`` of
    the last evaluated sample (for the stop message), the number of exact SVDs of the
    singularity check, the super-twisting ``v`` and the number of calls of a higher-order law
    (``N_OUT`` of ``_fast_layout``). Returns ``(status, k)``."""
    M3, M4, M6, V = new_workspace(mats, cve, jepp, vecs)
    V[V_ADAPT, 0] = fp[F_U0]
    for i in range(6):
        V[V_STA, i] = fp[F_V0 + i]
    status = ST_OK
    k = 0
    while k < n_steps:
        status = step(k, ip, fp, DH, M3, M4, M6, V, rec)
        if status != ST_OK:
            break
        k += 1
    for i in range(6):
        out[i] = V[V_Q, i]
        out[6 + i] = V[V_QD, i]
        out[12 + i] = V[V_QDD, i]
        for j in range(6):
            out[18 + 6 * i + j] = M6[M6_J, i, j]
            out[54 + 6 * i + j] = M6[M6_JB, i, j]
    out[90] = V[V_CHECK, 3]
    out[92] = V[V_ADAPT, 0]
    for i in range(6):
        out[93 + i] = V[V_STA, i]
    out[99] = V[V_HCALLS, 0]
    return status, k


# --------------------------------------------------------------------------------------------
# Numba's cache and the shared formulas
# --------------------------------------------------------------------------------------------
#: The reference's functions compiled into the kernels (see the module notes).
SHARED_FORMULAS = (spatial.sinc, spatial.rate_step, spatial.rate_points,
                   _targets.ellipsoidal_compact_pose, _errors.signed_error,
                   _errors.executed_command) + _fast_adaptive.SHARED_FORMULAS
#: The modules of the kernels; a kernel compiled from one of them inlines or links the others.
_MODULES = (_fast_layout, _fast_blas, _fast_linalg, _fast_adaptive, _fast_hosm, _fast_target,
            _fast_rates)


# Numba keys a cached kernel on its own source file only: see smcvs.sim._fast_cache.
flush_stale_cache(sys.modules[__name__])
