"""Compiled torque-level loop of Sec. 7.4: the laws of :mod:`smcvs.control.torque` on the plant
of eq. 50, one call a run (the reference: :func:`smcvs.sim.dynamic_loop.simulate_dynamic`).

A sample is the reference's :class:`~smcvs.sim.loop.FixedStepLoop` step with a
:class:`~smcvs.sim.dynamic_loop.TorqueActuation`, in the same order: the state checks, the true
task (``oracle_eval`` of ``smcvs.sim._fast_kernels`` at ``q``, ``q'`` and the measured
``q''(t_k^-)``), the singularity check, the controller's belief (``belief_eval``), the law, the
non-finite check of the torque, the record and the plant's period. The kinematic kernels' law
(``control``: ``phi``, ``J_s^+``, the fixed or adaptive gain and ``sign(phi)``) is shared; on it:

``EQ53``
    ``tau = -(M_hat (J_s^+ (sign(phi_a) u+))) / Ka`` (eq. 53, :func:`~smcvs.control.torque.smc_torque`).
``EQ57``
    ``tau' = -(M_hat (J_s^+ (sign(phi_j) u+))) / Kj2``, ``tau += Ts tau'`` (eq. 57 and the
    integrator of :class:`~smcvs.control.torque.SmcTorqueRate`).
``CT_ACC``, ``CT_JERK``
    ``tau = M_hat q''_c + n_hat`` with ``q''_c`` the kinematic law's command (eq. 34), or its
    jerk integrated (``q''_c += Ts q'''_c``, eq. 40): :class:`~smcvs.control.torque.ComputedTorqueVS`.

``M_hat`` and ``n_hat`` are :class:`~smcvs.sim.dynamic_loop.DynamicsBelief`'s (``(1 + m) M`` or
``S M S``; none, ``G``, ``H q' + G`` or the full ``n``) from the controller's model ``D[1]``; the
plant integrates the true model ``D[0]`` with the semi-implicit step of
:class:`~smcvs.sim.dynamic_plant.DynamicPlant` (``substeps`` a period). The rigid-body kernels are
``smcvs.sim._fast_dynamics``.
"""

from __future__ import annotations

import sys

import numpy as np
from numba import njit

from . import _fast_dynamics, _fast_kernels as K
from ._fast_cache import flush_stale_cache
from ._fast_linalg import inverse
from ._fast_dynamics import bias, cholesky_solve, crba, frames, friction, friction_slope, \
    new_dyn_workspace
from ._fast_layout import (F_TS, F_UPLUS, I_ADAPT, ADAPT_NONE, M4_FMC, M4_FMCS, M6_JINV, R_CAM,
                           R_CMD, R_E, R_EDOT, R_PHI, R_Q, R_QD, R_QDD, R_TGT, R_UPLUS, ST_OK,
                           I_INVERSE, TRANSPOSE,
                           ST_NONFINITE_CMD, ST_NONFINITE_STATE, ST_SINGULAR, ST_SINGULAR_CONFIG,
                           ST_SPEED, I_SPEED, V_ADAPT, V_EDOT, V_PHI, V_Q, V_QD, V_QDD, V_QDSTOP,
                           V_S, V_SGN, V_U, F_TWO)

#: the torque laws
EQ53, EQ57, CT_ACC, CT_JERK = range(4)
#: n_hat of DynamicsBelief
NLE_NONE, NLE_GRAVITY, NLE_RIGID, NLE_FULL = range(4)
#: M_hat of DynamicsBelief: M, (1 + m) M, S M S
MASS_EXACT, MASS_UNIFORM, MASS_JOINT = range(3)
#: tip: int parameters of the torque loop
T_LAW, T_SUBSTEPS, T_MASS, T_NLE, T_SAME_MODEL = range(5)
N_TIP = 5
#: tfp: float parameters: the law's divisor (Ka or Kj2), 1 + m
T_DIV, T_ONE_M = range(2)
N_TFP = 2
#: tvec rows: S of the joint pattern, tau0 of eq. 57, q''_c(0) of the jerk law
TV_S, TV_TAU0, TV_QDDC0 = range(3)
N_TVEC = 3
#: the plant's state became non-finite (``non-finite-plant``; the sample is recorded)
ST_NONFINITE_PLANT = 6
#: record columns after the kinematic loop's 51 (the gain is at R_UPLUS = 51): tau
R_TAU = 53
N_REC_T = 59
#: torque-loop vector slots (rows of 6 of TV)
X_TAU, X_QDDC, X_N, X_B, X_RHS, X_Y, X_Z, X_QDD = range(8)
N_X = 8


@njit(cache=True)
def _mass_hat(tip, tfp, tvec, MT, MB, out):
    """``out = M_hat`` from the controller's model ``MB`` (DynamicsBelief.M)."""
    kind = tip[T_MASS]
    for i in range(6):
        for j in range(6):
            x = MB[i, j]
            if kind == MASS_UNIFORM:
                x = tfp[T_ONE_M] * x
            elif kind == MASS_JOINT:
                x = tvec[TV_S, i] * x * tvec[TV_S, j]
            out[i, j] = x


@njit(cache=True, inline="always")
def _gemv(A, X, src, dst):
    """``X[dst] = A @ X[src]`` (6 x 6)."""
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += A[i, j] * X[src, j]
        X[dst, i] = acc


@njit(cache=True)
def _period(D, qv, qdv, tau, n_sub, h, Wd, MS, X):
    """Hold ``tau`` over the period: ``n_sub`` semi-implicit sub-steps of eq. 50 on the true
    model ``D[0]`` (``DynamicPlant._semi_implicit``); ``X[X_QDD]`` is the last sub-step's
    acceleration. ``MS`` and ``X[X_B]`` hold ``M`` and ``H q' + G`` at the period's start
    state on entry (the sample's, same state: not evaluated again). False when the state
    becomes non-finite."""
    for sub in range(n_sub):
        if sub > 0:
            frames(D, 0, qv, Wd)
            crba(D, 0, Wd, MS)
            bias(D, 0, qdv, Wd, True, X[X_B])
        for i in range(6):
            X[X_RHS, i] = h * (((tau[i] - X[X_B, i]) - friction(D, 0, qdv, i)) - 0.0)
            MS[i, i] += h * friction_slope(D, 0, qdv, i)
        if not cholesky_solve(MS, X[X_RHS]):
            for i in range(6):
                X[X_RHS, i] = np.nan
        for i in range(6):
            dqd = X[X_RHS, i]
            X[X_QDD, i] = dqd / h
            qdv[i] += dqd
            qv[i] += h * qdv[i]
    for i in range(6):
        if not (np.isfinite(qv[i]) and np.isfinite(qdv[i])):
            return False
    return True


@njit(cache=True)
def step(k, ip, fp, DH, M3, M4, M6, V, D, tip, tfp, tvec, Wd, MT, MB, MH, X, rec):
    """Sample ``t_k = k Ts`` of the torque loop (the order of ``FixedStepLoop._step``)."""
    ts = fp[F_TS]
    t = k * ts
    if not (K.finite_row(V, V_Q) and K.finite_row(V, V_QD) and K.finite_row(V, V_QDD)):
        return ST_NONFINITE_STATE
    if ip[I_SPEED] != 0:
        for i in range(6):
            if abs(V[V_QD, i]) > V[V_QDSTOP, i]:
                return ST_SPEED
    K.oracle_eval(t, ip, fp, DH, M3, M4, M6, V)
    if K.singular_configuration(ip, fp, M6, V):
        return ST_SINGULAR_CONFIG
    K.belief_eval(ip, fp, DH, M3, M4, M6, V)
    q, qd = V[V_Q], V[V_QD]
    # the true M(q) and H q' + G (the record's forward dynamics), the controller's model
    frames(D, 0, q, Wd)
    crba(D, 0, Wd, MT)
    bias(D, 0, qd, Wd, True, X[X_B])
    law = tip[T_LAW]
    nle = tip[T_NLE] if law >= CT_ACC else NLE_NONE
    if tip[T_SAME_MODEL] != 0:
        for i in range(6):
            for j in range(6):
                MB[i, j] = MT[i, j]
        if nle == NLE_RIGID or nle == NLE_FULL:
            for i in range(6):
                X[X_N, i] = X[X_B, i]
        elif nle == NLE_GRAVITY:
            bias(D, 0, qd, Wd, False, X[X_N])
    else:
        frames(D, 1, q, Wd)
        crba(D, 1, Wd, MB)
        if nle != NLE_NONE:
            bias(D, 1, qd, Wd, nle != NLE_GRAVITY, X[X_N])
    if nle == NLE_RIGID:      # model.nle - model.friction
        for i in range(6):
            fr = friction(D, 1, qd, i)
            X[X_N, i] = (X[X_N, i] + fr) - fr
    elif nle == NLE_FULL:
        for i in range(6):
            X[X_N, i] = X[X_N, i] + friction(D, 1, qd, i)
    _mass_hat(tip, tfp, tvec, MT, MB, MH)
    # the law: phi, J_s^+, the gain and sign(phi) (the kinematic law's command in V_U)
    if not K.control(ip, fp, M6, V):
        return ST_SINGULAR
    if (law == EQ53 or law == EQ57) and ip[I_INVERSE] != TRANSPOSE:
        # the laws' J_s^+ itself (K.control applies J_s^+ by an LU solve and leaves no inverse)
        if not inverse(ip, fp, M6, V):
            return ST_SINGULAR
    gain = fp[F_UPLUS] if ip[I_ADAPT] == ADAPT_NONE else V[V_ADAPT, 1]
    if law == EQ53 or law == EQ57:
        for i in range(6):
            X[X_Y, i] = V[V_SGN, i] * gain
        for i in range(6):
            acc = 0.0
            for j in range(6):
                acc += M6[M6_JINV, i, j] * X[X_Y, j]
            X[X_Z, i] = acc
        _gemv(MH, X, X_Z, X_Y)
        for i in range(6):
            rate = -X[X_Y, i] / tfp[T_DIV]
            X[X_Z, i] = rate            # the command (tau of eq. 53, tau' of eq. 57)
            if law == EQ53:
                X[X_TAU, i] = rate
            else:
                X[X_TAU, i] = X[X_TAU, i] + ts * rate
    else:
        for i in range(6):
            u = V[V_U, i]
            X[X_Z, i] = u               # the kinematic law's raw command
            if law == CT_JERK:
                X[X_QDDC, i] = X[X_QDDC, i] + ts * u
            else:
                X[X_QDDC, i] = u
        _gemv(MH, X, X_QDDC, X_TAU)
        if nle != NLE_NONE:
            for i in range(6):
                X[X_TAU, i] = X[X_TAU, i] + X[X_N, i]
    for i in range(6):
        if not np.isfinite(X[X_TAU, i]):
            return ST_NONFINITE_CMD
    # record: the state, q'' that tau produces (forward dynamics of the true arm), tau, u+
    # (MT and X_B, the true M and H q' + G at the sample, stay for the plant's first sub-step)
    for i in range(6):
        X[X_RHS, i] = ((X[X_TAU, i] - friction(D, 0, qd, i)) - 0.0) - X[X_B, i]
    for i in range(6):
        for j in range(6):
            MB[i, j] = MT[i, j]
    if not cholesky_solve(MB, X[X_RHS]):
        for i in range(6):
            X[X_RHS, i] = np.nan
    for i in range(6):
        rec[k, R_Q + i] = V[V_Q, i]
        rec[k, R_QD + i] = V[V_QD, i]
        rec[k, R_QDD + i] = X[X_RHS, i]
        rec[k, R_CMD + i] = X[X_Z, i]
        rec[k, R_E + i] = V[V_S, i]
        rec[k, R_PHI + i] = V[V_PHI, i]
        rec[k, R_EDOT + i] = V[V_EDOT, i]
        rec[k, R_TAU + i] = X[X_TAU, i]
    rec[k, R_UPLUS] = gain
    for i in range(3):
        rec[k, R_CAM + i] = M4[M4_FMC, i, 3]
        rec[k, R_TGT + i] = M4[M4_FMCS, i, 3]
    rec[k, R_CAM + 3], rec[k, R_CAM + 4], rec[k, R_CAM + 5] = K.thetau(M4, M4_FMC, fp[F_TWO],
                                                                          M3)
    # the plant's period; the measured q''(t_k+1^-) is its last sub-step's
    n_sub = tip[T_SUBSTEPS]
    ok = _period(D, V[V_Q], V[V_QD], X[X_TAU], n_sub, ts / n_sub, Wd, MT, X)
    for i in range(6):
        V[V_QDD, i] = X[X_QDD, i]
    return ST_OK if ok else ST_NONFINITE_PLANT


@njit(cache=True, nogil=True)
def run_torque(ip, fp, DH, mats, cve, vecs, jepp, D, tip, tfp, tvec, n_steps, rec, out):
    """A whole torque-level run: rows ``0..k-1`` of ``rec`` (shape ``(n_steps, N_REC_T)``).
    ``out`` (``K.N_OUT``) as the kinematic ``run_one``'s, the final torque of eq. 57 / the
    integrated ``q''_c`` in ``out[93:105]``. Returns ``(status, k)``; after a plant failure
    the failing sample is recorded and ``k`` counts it."""
    M3, M4, M6, V = K.new_workspace(mats, cve, jepp, vecs)
    V[V_ADAPT, 0] = fp[K.F_U0]
    Wd = new_dyn_workspace()
    MT = np.zeros((6, 6))
    MB = np.zeros((6, 6))
    MH = np.zeros((6, 6))
    X = np.zeros((N_X, 6))
    for i in range(6):
        X[X_TAU, i] = tvec[TV_TAU0, i]
        X[X_QDDC, i] = tvec[TV_QDDC0, i]
    status = ST_OK
    k = 0
    while k < n_steps:
        status = step(k, ip, fp, DH, M3, M4, M6, V, D, tip, tfp, tvec, Wd, MT, MB, MH, X, rec)
        if status != ST_OK:
            if status == ST_NONFINITE_PLANT:
                k += 1
            break
        k += 1
    for i in range(6):
        out[i] = V[V_Q, i]
        out[6 + i] = V[V_QD, i]
        out[12 + i] = V[V_QDD, i]
        for j in range(6):
            out[18 + 6 * i + j] = M6[K.M6_J, i, j]
            out[54 + 6 * i + j] = M6[K.M6_JB, i, j]
        out[93 + i] = X[X_TAU, i]
        out[99 + i] = X[X_QDDC, i]
    out[90] = V[K.V_CHECK, 3]
    out[92] = V[V_ADAPT, 0]
    return status, k


#: length of ``out`` of :func:`run_torque`
N_OUT_T = 105
#: The reference's functions compiled into these kernels (those of the kinematic kernels).
SHARED_FORMULAS = K.SHARED_FORMULAS
#: The modules these kernels inline or link.
_MODULES = K._MODULES + (K, _fast_dynamics)
run_one = run_torque       # the kernel whose cache directory holds the digest stamp
#: What a change of the sources flushes: these kernels (the kinematic ones flush their own).
_FLUSH = (sys.modules[__name__],)

flush_stale_cache(sys.modules[__name__])
