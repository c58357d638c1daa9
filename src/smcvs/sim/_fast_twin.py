"""Compiled kernel of the Sec. 11 twin's multi-rate loop with exact dots and centroid noise (Numba).

One run of :class:`smcvs.sim.multirate.MultirateLoop` for the eye-in-hand PBVS twin in
``Vision(mode='exact')`` (the ``beyond`` study's runs) or ``Vision(mode='centroids')`` (the
experiment part's): :func:`run_twin` takes every server tick
(``MultirateLoop._step``: poses, capture, release, control, serve) in the reference's order;
:mod:`smcvs.sim.fast_twin` builds its inputs, checks that a run is one of those it covers and
turns its records into the reference's :class:`~smcvs.sim.loop.SimResult`.

============================  =================================================================
piece                         reference
============================  =================================================================
server tick                   ``MultirateLoop._serve`` (semi-implicit Euler of the held
                              command, Sec. 11.1 iii; first-order axis lag)
vision thread                 ``VisionPipeline.observe``: exact mode, the dots' projections and
                              the i.i.d. Gaussian centroid noise; ``'centroids'``, the discs'
                              centroids and the pixel noise's centroid noise
                              (``smcvs.sim._fast_discs``); the normals drawn beforehand by the
                              caller with the pipeline's generator, in its order; the pose by
                              :func:`measure_pose` (``estimate_pose``: IPPE + LM, and in
                              ``'centroids'`` mode its centroid correction) from the previous
                              estimate; ``MAX_REJECTED_IN_A_ROW``; the processing delay
target                        ``StaticTarget`` or ``ScreenCircleTarget`` (Sec. 11.1 ix)
feature, ``L_s``, ``J_s``     eq. 58 and ``J_s = L_s cVe eJe`` (eq. 3) of
                              :mod:`smcvs.sim._fast_camera_tasks`; Sec. 11.3's ``J + j_e P o |J|``
estimators                    IIR (pole, Sec. 11.1 vii) + backward Euler (Sec. 7.1); Levant's
                              eq. D1, the Kalman filter of eq. K1, the model-based ``J_s q'``
                              (eq. 2) with the eq. 44 residual (:mod:`smcvs.control.estimators`),
                              the joint Kalman observer (eqs. O1-O2, ``control.observer``)
                              and its latency compensation to the control instant (eq. O3,
                              :func:`observer_predict`)
laws                          ``smc-acc-*`` (eqs. 33-34), ``sta-acc-*`` (eq. H1), ``ista-acc-*``
                              (eq. H3), ``qc2-acc-*``
                              (eq. H2, :mod:`smcvs.sim._fast_hosm`), ``continuous-vel`` (eq. 43
                              with eq. 44 or the target's known motion)
============================  =================================================================

As in :mod:`smcvs.sim._fast_camera_tasks`, the products are plain loops and the SVD a Jacobi one:
the floats agree with the reference to rounding, not bit for bit.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

from . import _fast_camera_tasks as _C
from . import _fast_discs as _D
from . import _fast_hosm as _H
from . import _fast_pose as _P
from ._fast_cache import flush_stale_cache
from ._fast_camera_tasks import finite as _finite
from ._fast_camera_tasks import (fkine_jacob0, interaction, inv_transform, mm, mv,
                                 pinv_from_jacobi, svd_jacobi, thetau)

# laws, estimators, targets
SMC, STA, QC2, CONT, ISTA = 0, 1, 2, 3, 4
BE, LEVANT, KALMAN, MODEL, OBSERVER = 0, 1, 2, 3, 4
STATIC, CIRCLE = 0, 1
EXACT, CENTROIDS = 0, 1
VEL, ACC = 0, 1
# integer parameters
(I_LAW, I_EST, I_TARGET, I_NV, I_NC, I_ND, I_NOISE, I_SPEED, I_LORDER, I_MOVING,
 I_JERR, I_MODE, I_ORDER, I_FF, I_ITER, I_PREDICT) = range(16)
N_IP = 16
# float parameters
(F_DT, F_TV, F_POLE, F_UPLUS, F_K1, F_LG, F_SK1, F_SK2, F_STS, F_ALPHA, F_BETA, F_RCOND,
 F_MINSIG, F_AXIS, F_RAD, F_SPEED, F_ACC, F_TRAMP, F_STOP, F_PX, F_PY, F_U0, F_V0, F_W,
 F_HI, F_HALF, F_L, F_KQ, F_KR, F_P00, F_P11, F_P22, F_TPOLE, F_NSIG, F_CN, F_MARGIN,
 F_DOTR, F_CONTRAST, F_K1SQH2, F_BAND, F_QE, F_QD, F_PD0) = range(43)
N_FP = 43
# 4x4 matrices
M_BASE, M_TOOL, M_EMC, M_FMO0, M_CSMO, M_OMCS = range(6)
N_M = 6
# statuses (the reference's stop reasons; ST_FALLBACK: run the reference instead)
(ST_OK, ST_BEHIND, ST_OUTSIDE, ST_LOST, ST_SINGULAR_CONFIG, ST_SINGULAR, ST_NONFINITE_CMD,
 ST_NONFINITE_STATE, ST_SPEED, ST_FALLBACK, ST_DOTS) = range(11)
#: ``multirate.MAX_REJECTED_IN_A_ROW``
MAX_REJECTED_IN_A_ROW = 3
#: pending vision samples kept (the delay in vision periods, plus one)
N_PENDING = 8
#: control record columns: t, q, qd, qdd, camera(6), target(3), e, e_dot, phi, command,
#: e_true, e_raw, sample_age, q_c
N_REC = 1 + 6 * 3 + 6 + 3 + 6 * 6 + 1 + 6
#: vision record columns: t, uv (8), uv_true (8), pose_error (2)
N_VREC = 19


@njit(cache=True)
def target_pose(ip, fp, mats, t):
    """``F_M_O(t)``: still, or ``ScreenCircleTarget.pose`` (``F_M_O(0) Trans(r (cos th - 1),
    r sin th, 0)`` with the trapezoidal ``th(t)``)."""
    if ip[I_TARGET] == STATIC:
        return mats[M_FMO0].copy()
    a, w, ta, stop = fp[F_ACC], fp[F_SPEED], fp[F_TRAMP], fp[F_STOP]
    if t <= 0.0:
        th = 0.0
    elif stop >= 0.0 and t >= stop - ta:
        t0 = stop - ta
        base = 0.5 * a * ta * ta + w * (t0 - ta)
        tau = min(t, stop) - t0
        th = base + w * tau - 0.5 * a * tau * tau
    elif t < ta:
        th = 0.5 * a * t * t
    else:
        th = 0.5 * a * ta * ta + w * (t - ta)
    T = np.eye(4)
    T[0, 3] = fp[F_RAD] * (math.cos(th) - 1.0)
    T[1, 3] = fp[F_RAD] * math.sin(th)
    return mm(mats[M_FMO0], T)


@njit(cache=True)
def pbvs_error(cMo, mats):
    """``e = [c*t_c, thetau(c*R_c)]`` of ``C*_M_C = c*M_o inv(cMo)`` (eq. 58) and ``L_s``'s
    input (``_fast_camera_tasks.feature``, PBVS)."""
    csMc = mm(mats[M_CSMO], inv_transform(cMo))
    e = np.zeros(6)
    e[0], e[1], e[2] = csMc[0, 3], csMc[1, 3], csMc[2, 3]
    e[3:] = thetau(csMc)
    aux = np.zeros((4, 3))
    aux[:3, :3] = csMc[:3, :3]
    aux[3, :] = e[3:]
    return e, aux


@njit(cache=True)
def model_jacobian(ip, fMe, J0, aux, six, cp):
    """The controller's ``J_s(q, feature)`` (``task.model(errors)``) from the kinematics at
    ``q`` (``F_M_E``, ``jacob0``): ``L_s cVe eJe(q)`` (eq. 3), then the Jacobian error
    ``J + j_e P o |J|`` (Sec. 11.3)."""
    ipc = np.zeros(_C.N_IP, dtype=np.int64)
    ipc[_C.I_TASK] = _C.PBVS_EYE_IN_HAND
    L = interaction(ipc, aux)
    J = mm(L, _C.twist_jacobian(ipc, fMe, J0, np.zeros((7, 4, 4)), six))
    if ip[I_JERR]:
        for i in range(6):
            for j in range(6):
                J[i, j] = J[i, j] + cp[i, j] * abs(J[i, j])
    return J


@njit(cache=True)
def _iir(y, x, pole, first):
    """``LowPassIIR.update``: ``y = x`` at the first sample, then ``y = p y + (1 - p) x``."""
    if first:
        y[:] = x
    else:
        for k in range(y.shape[0]):
            y[k] = y[k] * pole + (1.0 - pole) * x[k]


@njit(cache=True)
def be_update(x, pole, ts, st, n):
    """``DerivativeEstimator(ts, pole).update(x)``: ``(x_f, x', x'')``; ``st`` (4, m) holds the
    filter, the two previous samples and ``n`` the samples taken so far."""
    if pole > 0.0:
        _iir(st[0], x, pole, n == 0)
        xf = st[0].copy()
    else:
        xf = x.copy()
    d1 = np.zeros_like(x) if n == 0 else (xf - st[1]) / ts
    d2 = np.zeros_like(x) if n == 0 else (d1 - st[2]) / ts
    st[1] = xf
    st[2] = d1
    return xf, d1, d2


@njit(cache=True)
def levant_update(x, tau, n, lam, L, z, sig, z1p, first):
    """``LevantDifferentiator.update`` (eq. D1, explicit): advance ``z`` (n + 1, m) over ``tau``
    with the previous ``sigma``, then ``sigma = z_0 - x``; ``x''`` is ``z_2`` or, for order 1,
    the backward difference of ``z_1`` (zero at the first samples)."""
    if first:
        z[:, :] = 0.0
        z[0] = x
    else:
        new = np.empty_like(z)
        for j in range(n + 1):
            tay = z[j].copy()
            fact = 1.0
            for k in range(1, n - j + 1):
                fact *= k
                tay += tau ** k / fact * z[j + k]
            ce = lam[n - j] * L ** ((j + 1) / (n + 1))
            ex = (n - j) / (n + 1)
            for c in range(x.shape[0]):
                s = sig[c]
                sg = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
                new[j, c] = tay[c] - tau * (ce * abs(s) ** ex * sg)
        z[:, :] = new
    sig[:] = z[0] - x
    if n >= 2:
        xdd = z[2].copy()
    else:
        xdd = np.zeros_like(x) if first else (z[1] - z1p) / tau
        z1p[:] = z[1]
    return z[0].copy(), z[1].copy(), xdd


@njit(cache=True)
def kalman_update(x, tau, q, r, X, P, first, p0):
    """``KalmanCA.update`` (eq. K1): predict over ``tau``, update with ``x``; ``X`` (3, m) and
    the shared covariance ``P`` (3x3)."""
    m = x.shape[0]
    if first:
        X[:, :] = 0.0
        X[0] = x
        P[:, :] = 0.0
        for i in range(3):
            P[i, i] = p0[i] * p0[i]
        P[0, 0] = r * r
        return x.copy(), np.zeros(m), np.zeros(m)
    F = np.array([[1.0, tau, tau * tau / 2], [0.0, 1.0, tau], [0.0, 0.0, 1.0]])
    Q = np.array([[tau ** 5 / 20, tau ** 4 / 8, tau ** 3 / 6],
                  [tau ** 4 / 8, tau ** 3 / 3, tau ** 2 / 2],
                  [tau ** 3 / 6, tau ** 2 / 2, tau]])
    Xp = mm(F, X)
    Pp = mm(mm(F, P), F.T) + q * Q
    S = Pp[0, 0] + r ** 2
    K = Pp[:, 0] / S
    for i in range(3):
        for c in range(m):
            X[i, c] = Xp[i, c] + K[i] * (x[c] - Xp[0, c])
    Pn = Pp.copy()
    for i in range(3):
        for j in range(3):
            Pn[i, j] = Pp[i, j] - K[i] * Pp[0, j]
    for i in range(3):
        for j in range(3):
            P[i, j] = 0.5 * (Pn[i, j] + Pn[j, i])
    return X[0].copy(), X[1].copy(), X[2].copy()


@njit(cache=True)
def model_update(x, tau, J, qd, pole, tpole, moving, st, n):
    """``ModelBasedDerivative.update(x, t, J=J, q_dot=qd)``: ``e' = J q'`` (eq. 2) plus, for a
    moving target, the IIR-filtered eq. 44 residual ``e'_BE - J q'``; ``e''`` by backward
    Euler of ``e'``. ``st`` (4, m): the filter on e, the target filter, previous ``e_f``,
    previous ``e'``."""
    if pole > 0.0:
        _iir(st[0], x, pole, n == 0)
        ef = st[0].copy()
    else:
        ef = x.copy()
    ed = mv(J, qd)
    if moving:
        raw = np.zeros_like(x) if n == 0 else (ef - st[2]) / tau - ed
        _iir(st[1], raw, tpole, n == 0)
        ed = ed + st[1]
    st[2] = ef
    edd = np.zeros_like(x) if n == 0 else (ed - st[3]) / tau
    st[3] = ed
    return ef, ed, edd


@njit(cache=True)
def _rot(lam, v, back):
    """The observer's coordinates (eq. O4): ``W v`` (``back``: ``W^T v``) with ``W`` the rows
    ``lam[6:42]`` (a full covariance ``R``), ``v`` itself without (``lam`` of length 6)."""
    if lam.shape[0] == 6:
        return v
    m = v.shape[0]
    out = np.zeros(m)
    for i in range(m):
        for j in range(m):
            out[i] += (lam[6 + j * m + i] if back else lam[6 + i * m + j]) * v[j]
    return out


@njit(cache=True)
def observer_update(y, tau, J, q, qd, r2, q_e, q_d, p_d0, moving, x, P, qp, edp, first):
    """``JointKalmanObserver.update(y, t, J=J, q=q, q_dot=qd)`` (eqs. O1-O2): the state ``x``
    (m, 3: ``e`` and, with ``moving``, the target's part ``d``, ``d'``) predicted by the
    joints' displacement ``J (q - q_prev)``, corrected by ``y``; ``e' = J q' + d``, ``e''`` the
    backward difference of ``e'``. ``P`` (m, 3, 3), ``qp`` (previous ``q``), ``edp``
    (previous ``e'``) are the state; ``r2`` the measurement variances (the first 6), then,
    with a full covariance ``R``, its eigenvectors ``W`` (eq. O4): ``x`` and ``P`` are then in
    the coordinates ``W e``."""
    m = y.shape[0]
    ns = 3 if moving else 1
    y = _rot(r2, y, False)
    if first:
        x[:, :] = 0.0
        P[:, :, :] = 0.0
        for i in range(m):
            x[i, 0] = y[i]
            P[i, 0, 0] = r2[i]
            if moving:
                P[i, 1, 1] = P[i, 2, 2] = p_d0
    else:
        de = _rot(r2, mv(J, q - qp), False)
        if moving:
            F = np.array([[1.0, tau, tau ** 2 / 2], [0.0, 1.0, tau], [0.0, 0.0, 1.0]])
            Qm = np.array([[tau ** 5 / 20, tau ** 4 / 8, tau ** 3 / 6],
                           [tau ** 4 / 8, tau ** 3 / 3, tau ** 2 / 2],
                           [tau ** 3 / 6, tau ** 2 / 2, tau]])
            Q = q_d * Qm
            Q[0, 0] += q_e * tau
            for i in range(m):
                xi = mv(F, x[i, :3].copy())
                x[i, :3] = xi
                x[i, 0] += de[i]
                P[i] = mm(mm(F, P[i].copy()), F.T.copy()) + Q
        else:
            for i in range(m):
                x[i, 0] += de[i]
                P[i, 0, 0] += q_e * tau
        for i in range(m):
            S = P[i, 0, 0] + r2[i]
            K = np.empty(ns)
            for a in range(ns):
                K[a] = P[i, a, 0] / S
            innov = y[i] - x[i, 0]
            for a in range(ns):
                x[i, a] += K[a] * innov
            P0 = P[i, 0, :ns].copy()
            for a in range(ns):
                for b in range(ns):
                    P[i, a, b] = P[i, a, b] - K[a] * P0[b]
    qp[:] = q
    e_hat = _rot(r2, x[:, 0].copy(), True)
    ed = mv(J, qd)
    if moving:
        ed = ed + _rot(r2, x[:, 1].copy(), True)
    edd = np.zeros(m) if first else (ed - edp) / tau
    edp[:] = ed
    return e_hat, ed, edd


@njit(cache=True)
def observer_predict(x, qp, J, q, qd, s, moving, lam):
    """``JointKalmanObserver.predict(t, J, q, qd)`` (eq. O3): the observer's ``e``, ``e'`` of
    the last sample (state ``x``, its joints ``qp``; ``lam`` as in :func:`observer_update`)
    carried ``s = t - t_k`` seconds on to the control instant by the joints measured there:
    ``e + J (q - qp) (+ s d + s^2/2 d')``, ``J q' (+ d + s d')``."""
    m = x.shape[0]
    e = _rot(lam, x[:, 0].copy(), True) + mv(J, q - qp)
    ed = mv(J, qd)
    if moving:
        d = _rot(lam, x[:, 1].copy(), True)
        dd = _rot(lam, x[:, 2].copy(), True)
        for i in range(m):
            e[i] += s * d[i] + 0.5 * s * s * dd[i]
            ed[i] += d[i] + s * dd[i]
    return e, ed


@njit(cache=True)
def measure_pose(ip, fp, points, obj, uv, guess, use_guess, cMo):
    """``estimate_pose`` of the vision thread into ``cMo``: IPPE + LM from ``uv`` (exact mode:
    no centroid correction), then (``centroids`` mode) ``I_ITER`` fixed-point steps that
    subtract the perspective bias of the dot centroids predicted at the estimate (the discs'
    centres minus the projected dot centres). Returns a ``POSE_*`` status, or ``-1`` where the
    reference's ``disc_images`` raises inside the correction (the caller hands the run over)."""
    cam = fp[F_PX:F_V0 + 1]
    trial = np.empty((4, 4))
    status = _P.estimate_square(uv, obj, cam, fp[F_HALF], guess, use_guess, True, trial)
    if status != _P.POSE_OK or ip[I_MODE] == EXACT:
        if status == _P.POSE_OK:
            cMo[:, :] = trial
        return status
    c = np.empty((4, 2))
    h = np.empty((4, 2))
    area = np.empty(4)
    uvc = np.empty((4, 2))
    for _ in range(ip[I_ITER]):
        if _D.disc_images(cam, trial, points, fp[F_DOTR], c, h, area) != _D.D_OK:
            return -1
        for p in range(4):
            X = points[p, 0] * trial[0, 0] + points[p, 1] * trial[0, 1] \
                + points[p, 2] * trial[0, 2] + trial[0, 3]
            Y = points[p, 0] * trial[1, 0] + points[p, 1] * trial[1, 1] \
                + points[p, 2] * trial[1, 2] + trial[1, 3]
            Z = points[p, 0] * trial[2, 0] + points[p, 1] * trial[2, 1] \
                + points[p, 2] * trial[2, 2] + trial[2, 3]
            uvc[p, 0] = uv[p, 0] - (c[p, 0] - (cam[2] + cam[0] * X / Z))
            uvc[p, 1] = uv[p, 1] - (c[p, 1] - (cam[3] + cam[1] * Y / Z))
        prev = trial.copy()
        status = _P.estimate_square(uvc, obj, cam, fp[F_HALF], prev, True, True, trial)
        if status != _P.POSE_OK:
            return status
    cMo[:, :] = trial
    return _P.POSE_OK


@njit(cache=True)
def target_rate(ip, fp, mats, cMo, t, h):
    """``task.target_rate(cMo, t)``: ``de/dt`` of the displayed target's known motion at the
    measured pose (central difference of half-width ``h``)."""
    m = mm(cMo, inv_transform(target_pose(ip, fp, mats, t)))
    ep = pbvs_error(mm(m, target_pose(ip, fp, mats, t + h)), mats)[0]
    em = pbvs_error(mm(m, target_pose(ip, fp, mats, t - h)), mats)[0]
    return (ep - em) / (2.0 * h)


@njit(cache=True, nogil=True)
def run_twin(ip, fp, dh, mats, six, cp, points, obj, lam, q0, qd0, qdstop, noise, n_srv,
             rec, vrec, rejected, sta_v, out):
    """The twin's multi-rate loop (module notes) for ``n_srv`` server ticks.

    ``rec`` (control rows, :data:`N_REC`) and ``vrec`` (vision rows, :data:`N_VREC`) receive the
    records, ``rejected`` (3) the rejected frames by reason (``REJECT_REASONS`` order),
    ``sta_v`` (6) the super-twisting integral at the end, ``out`` the state at a stop (``q``,
    ``qd``, the singular values of ``J_s``, the stop frame's ``uv``, the rejections in a row).

    Returns
    -------
    code, tick, rows, vrows, frames : int
        The status (``ST_*``), the tick it ended at, the control and vision rows, the frames.
    """
    dt, tv, pole, axis = fp[F_DT], fp[F_TV], fp[F_POLE], fp[F_AXIS]
    vel = ip[I_ORDER] == VEL
    nv, nc, nd = ip[I_NV], ip[I_NC], ip[I_ND]
    law, est = ip[I_LAW], ip[I_EST]
    q, qd = q0.copy(), qd0.copy()
    qdd = np.zeros(6)
    q_c, qd_c = q.copy(), qd.copy()
    u = np.zeros(6)
    uv = np.zeros((4, 2))
    uvt = np.zeros((4, 2))
    cMo_est = np.eye(4)
    have_est = False
    # pending samples (ring): release tick, t, e, aux, q, qd
    p_rel = np.zeros(N_PENDING, dtype=np.int64)
    p_t = np.zeros(N_PENDING)
    p_e = np.zeros((N_PENDING, 6))
    p_aux = np.zeros((N_PENDING, 4, 3))
    p_q = np.zeros((N_PENDING, 6))
    p_qd = np.zeros((N_PENDING, 6))
    p_cmo = np.zeros((N_PENDING, 4, 4))
    l_cmo = np.eye(4)
    lost = np.zeros(4, dtype=np.bool_)
    head, count = 0, 0
    # latest sample and its filtered signals
    have_latest = False
    l_t = 0.0
    l_e = np.zeros(6)
    l_aux = np.zeros((4, 3))
    ef, ed, edd = np.zeros(6), np.zeros(6), np.zeros(6)
    st_e = np.zeros((4, 6))
    st_q = np.zeros((4, 6))
    n_rel = 0
    t_prev = 0.0
    lz = np.zeros((ip[I_LORDER] + 1, 6))
    lsig = np.zeros(6)
    lz1 = np.zeros(6)
    ox = np.zeros((6, 3))
    oP = np.zeros((6, 3, 3))
    oq = np.zeros(6)
    oed = np.zeros(6)
    KX = np.zeros((3, 6))
    KP = np.zeros((3, 3))
    p0 = np.array([fp[F_P00], fp[F_P11], fp[F_P22]])
    v_sta = np.zeros(6)
    w = np.zeros(6)
    qdf = np.zeros(6)
    cMo_true = np.eye(4)
    fm = np.eye(4)
    fMe, J0 = fkine_jacob0(q, dh, mats[M_BASE], mats[M_TOOL])
    Vj = np.eye(6)
    rows, vrows, frames, in_a_row = 0, 0, 0, 0
    for i in range(n_srv):
        t = i * dt
        is_v = i % nv == 0
        is_c = i % nc == 0
        if is_v or is_c:
            fMe, J0 = fkine_jacob0(q, dh, mats[M_BASE], mats[M_TOOL])
            fm = mm(fMe, mats[M_EMC])
            cMo_true = mm(inv_transform(fm), target_pose(ip, fp, mats, t))
        # --- vision thread
        if is_v:
            frames += 1
            code = _C.project_pixels(points, cMo_true, fp[F_U0], fp[F_V0], fp[F_PX], fp[F_PY],
                                       fp[F_W], fp[F_HI], uvt)
            if ip[I_MODE] == CENTROIDS:
                st = _D.centroids(fp[F_PX:F_V0 + 1], fp[F_W:F_HI + 1], cMo_true, points,
                                  fp[F_DOTR], fp[F_NSIG], fp[F_CONTRAST], fp[F_MARGIN],
                                  fp[F_CN], noise[frames - 1, 0], noise[frames - 1, 1], uv,
                                  lost)
                if st != _D.D_OK:
                    out[:6], out[6:12] = q, qd
                    return ST_DOTS, i, rows, vrows, frames
            elif code != ST_OK:
                out[:6], out[6:12] = q, qd
                return code, i, rows, vrows, frames
            else:
                uv[:, :] = uvt
                if ip[I_NOISE]:
                    for p in range(4):
                        uv[p, 0] += noise[frames - 1, 0, p, 0]
                        uv[p, 1] += noise[frames - 1, 0, p, 1]
            estimated = ip[I_MODE] == CENTROIDS or ip[I_NOISE] == 1
            ok = True
            if estimated:
                if ip[I_MODE] == EXACT:  # exact mode: the true pose guides the first frame
                    guess = cMo_est.copy() if have_est else cMo_true
                    status = measure_pose(ip, fp, points, obj, uv, guess, True, cMo_est)
                else:  # as the image path: no prior pose at the first frame
                    status = measure_pose(ip, fp, points, obj, uv, cMo_est.copy(), have_est,
                                          cMo_est)
                if status == _P.POSE_FALLBACK or status < 0:
                    return ST_FALLBACK, i, rows, vrows, frames
                if status == _P.POSE_DEGENERATE:  # rejected: the control keeps its sample
                    rejected[0] += 1
                    in_a_row += 1
                    if in_a_row > MAX_REJECTED_IN_A_ROW:
                        out[18:26] = uv.ravel()
                        out[26] = in_a_row
                        return ST_LOST, i, rows, vrows, frames
                    ok = False
                else:
                    have_est = True
            if ok:
                cMo_s = cMo_est if estimated else cMo_true
                in_a_row = 0
                e_m, aux_m = pbvs_error(cMo_s, mats)
                k = (head + count) % N_PENDING
                p_rel[k], p_t[k] = i + nd, t
                p_e[k], p_aux[k], p_q[k], p_qd[k] = e_m, aux_m, q, qd
                p_cmo[k] = cMo_s
                count += 1
                r = vrec[vrows]
                r[0] = t
                r[1:9] = uv.ravel()
                if estimated:
                    r[9:17] = uvt.ravel()
                    r[17] = math.sqrt((cMo_est[0, 3] - cMo_true[0, 3]) ** 2
                                      + (cMo_est[1, 3] - cMo_true[1, 3]) ** 2
                                      + (cMo_est[2, 3] - cMo_true[2, 3]) ** 2)
                    dtu = thetau(mm(cMo_true[:3, :3].T.copy(), cMo_est[:3, :3].copy()))
                    r[18] = math.sqrt(dtu[0] ** 2 + dtu[1] ** 2 + dtu[2] ** 2)
                else:
                    r[9:17] = uv.ravel()
                    r[17] = r[18] = 0.0
                vrows += 1
        # --- release of the samples whose processing is done
        while count > 0 and p_rel[head] <= i:
            k = head
            head = (head + 1) % N_PENDING
            count -= 1
            have_latest = True
            l_t, l_e[:], l_aux[:, :], l_cmo[:, :] = p_t[k], p_e[k], p_aux[k], p_cmo[k]
            tau = p_t[k] - t_prev
            if est == BE:
                ef, ed, edd = be_update(l_e, pole, tv, st_e, n_rel)
            elif est == LEVANT:
                ef, ed, edd = levant_update(l_e, tau, ip[I_LORDER], lam, fp[F_L], lz, lsig,
                                            lz1, n_rel == 0)
            elif est == KALMAN:
                ef, ed, edd = kalman_update(l_e, tau, fp[F_KQ], fp[F_KR], KX, KP, n_rel == 0,
                                            p0)
            else:
                fMe_k, J0_k = fkine_jacob0(p_q[k], dh, mats[M_BASE], mats[M_TOOL])
                Jc = model_jacobian(ip, fMe_k, J0_k, l_aux, six, cp)
                if est == MODEL:
                    ef, ed, edd = model_update(l_e, tau, Jc, p_qd[k], pole, fp[F_TPOLE],
                                               ip[I_MOVING] == 1, st_e, n_rel)
                else:
                    ef, ed, edd = observer_update(l_e, tau, Jc, p_q[k], p_qd[k], lam,
                                                  fp[F_QE], fp[F_QD], fp[F_PD0],
                                                  ip[I_MOVING] == 1, ox, oP, oq, oed,
                                                  n_rel == 0)
            _, qdf, qddf = be_update(p_q[k], pole, tv, st_q, n_rel)
            t_prev = p_t[k]
            n_rel += 1
        # --- control thread
        if is_c and have_latest:
            J = model_jacobian(ip, fMe, J0, l_aux, six, cp)
            if not _finite(J):
                out[:6], out[6:12] = q, qd
                return ST_SINGULAR_CONFIG, i, rows, vrows, frames
            if rows % 1000 == 0:  # warm starts from the previous V; a cold one now and then
                Vj = np.eye(6)
            W, S, Vj = svd_jacobi(J, Vj)
            out[12:18] = S
            smax, smin = S.max(), S.min()
            if not _finite(S) or smin < fp[F_MINSIG] * smax:
                return ST_SINGULAR_CONFIG, i, rows, vrows, frames
            if smin <= fp[F_RCOND] * smax:
                return ST_SINGULAR, i, rows, vrows, frames
            Jinv = pinv_from_jacobi(W, S, Vj)
            if ip[I_PREDICT]:  # eq. O3: the observer's e, e' at this instant, q' measured now
                ec, edc = observer_predict(ox, oq, J, q, qd, t - l_t, ip[I_MOVING] == 1,
                                           lam)
                qdc = qd.copy()
            else:
                ec, edc, qdc = ef, ed, qdf
            if law == CONT:  # eq. 43 with the eq. 44 estimate, or the known target motion
                phi = ec + fp[F_K1] * edc
                if ip[I_FF]:
                    de_dt = target_rate(ip, fp, mats, l_cmo, t, 1e-3)
                else:
                    de_dt = edc - mv(J, qdc)
                u[:] = -mv(Jinv, ec / fp[F_K1] + de_dt)
            elif law == QC2:
                phi = ec.copy()
                _H.qc2_w(ec, edc, fp[F_ALPHA], fp[F_BETA], fp[F_BAND], w)  # F_BAND: eps
                _H.hosm_apply(Jinv, w, 1.0, u)
            else:  # phi_v = e (eq. 20) with a velocity command, phi_a = e + Ka e' (eq. 29)
                phi = ec.copy() if vel else ec + fp[F_K1] * edc
                if law == STA:
                    _H.sta_w(phi, v_sta, fp[F_SK1], fp[F_SK2], fp[F_STS], w)
                    _H.hosm_apply(Jinv, w, fp[F_LG], u)
                elif law == ISTA:
                    _H.ista_w(phi, v_sta, fp[F_SK1], fp[F_SK2], fp[F_STS], fp[F_K1SQH2],
                              fp[F_BAND], w)
                    _H.hosm_apply(Jinv, w, fp[F_LG], u)
                else:
                    sg = np.sign(phi)
                    u[:] = -(fp[F_UPLUS] / fp[F_LG]) * mv(Jinv, sg)
            if not _finite(u):
                return ST_NONFINITE_CMD, i, rows, vrows, frames
            r = rec[rows]
            r[0] = t
            r[1:7], r[7:13], r[13:19] = q, qd, qdd
            r[19:22] = fm[:3, 3]
            r[22:25] = thetau(fm)
            r[25:28] = mm(target_pose(ip, fp, mats, t), mats[M_OMCS])[:3, 3]
            r[28:34], r[34:40], r[40:46], r[46:52] = ec, edc, phi, u
            r[52:58] = pbvs_error(cMo_true, mats)[0]
            r[58:64] = l_e
            r[64] = t - l_t
            r[65:71] = q_c
            rows += 1
        # --- server thread: the held command, double-integrated; the axes follow (in place:
        # every record above copies)
        finite = True
        for j in range(6):
            qd_c[j] = u[j] if vel else qd_c[j] + dt * u[j]
            q_c[j] = q_c[j] + dt * qd_c[j]
            q_new = q[j] + axis * (q_c[j] - q[j])
            qd_new = (q_new - q[j]) / dt
            qdd[j] = (qd_new - qd[j]) / dt
            q[j], qd[j] = q_new, qd_new
            finite = finite and math.isfinite(q_new) and math.isfinite(qd_new)
        if not finite:
            out[:6], out[6:12] = q, qd
            return ST_NONFINITE_STATE, i, rows, vrows, frames
        if ip[I_SPEED]:
            for j in range(6):
                if abs(qd[j]) > qdstop[j]:
                    out[:6], out[6:12] = q, qd
                    sta_v[:] = v_sta
                    return ST_SPEED, i, rows, vrows, frames
    sta_v[:] = v_sta
    return ST_OK, n_srv, rows, vrows, frames


SHARED_FORMULAS = _C.SHARED_FORMULAS  # sinc (thetau), compiled from smcvs.spatial
#: the kernel modules these kernels call: a change to one makes them stale too
_MODULES = tuple(dict.fromkeys((_C, _C._K, _D, _H, _P) + _C._K._MODULES + _H._MODULES))
_FLUSH = (sys.modules[__name__],)
run_one = run_twin          # the kernel whose cache directory holds the digest stamp
flush_stale_cache(sys.modules[__name__])
