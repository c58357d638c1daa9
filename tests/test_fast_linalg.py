"""The law's inverse on the fast path (``smcvs.sim._fast_linalg.apply_inverse``) against NumPy.

``apply_inverse`` solves ``J_B^+ x`` by Gaussian elimination (:func:`gauss_solve`) when the
singular-value bounds left by the step's singularity check certify ``sigma_min / sigma_max > 2
rcond`` (:func:`certified_regular`, Weyl's inequality with ``|J_B - J|_F``); otherwise the old
path (LU inverse with its condition bound, then an exact SVD) decides. Checked here: the solve
against ``np.linalg.solve``, the certificate never certifying a matrix that the reference's rule
(``sigma_min <= rcond sigma_max``, :func:`smcvs.control.inverses.pinv`) calls singular, and the
decision and the result of ``apply_inverse`` with and without the bounds.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from smcvs.control.inverses import pinv
from smcvs.errors import SingularityError
from smcvs.sim import _fast_linalg as L
from smcvs.sim._fast_layout import (F_RCOND, I_ANY_MODEL, M6_J, M6_JB, N_FP, N_IP, N_M6, N_V,
                                    V_CHECK, V_SGN, V_X)

RCOND = 1e-10


@njit(cache=False, _nrt=False)
def _solve(M6, V):
    return L.gauss_solve(M6, M6_JB, V, V_SGN, V_X)


@njit(cache=False, _nrt=False)
def _certified(ip, fp, M6, V):
    return L.certified_regular(ip, fp, M6, V)


@njit(cache=False, _nrt=False)
def _apply(ip, fp, M6, V):
    return L.apply_inverse(ip, fp, M6, V, V_SGN, V_X)


def _workspace(J, JB, x, bounds, model):
    M6, V = np.zeros((N_M6, 6, 6)), np.zeros((N_V, 6))
    ip, fp = np.zeros(N_IP, np.int64), np.zeros(N_FP)
    fp[F_RCOND] = RCOND
    ip[I_ANY_MODEL] = int(model)
    M6[M6_J], M6[M6_JB], V[V_SGN] = J, JB, x
    if bounds:  # as singular_configuration leaves them: the exact extreme singular values of J
        S = np.linalg.svd(J, compute_uv=False)
        V[V_CHECK, 4], V[V_CHECK, 5] = S[-1], S[0]
    return ip, fp, M6, V


def _with_singular_values(rng, S):
    U, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    W, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    return U @ np.diag(S) @ W.T


def test_gaussian_elimination_solves_like_numpy():
    rng = np.random.default_rng(0)
    M6, V = np.zeros((N_M6, 6, 6)), np.zeros((N_V, 6))
    worst = 0.0
    for t in range(2000):
        A = rng.standard_normal((6, 6)) * 10.0 ** rng.uniform(-3, 3, 6)
        if t % 3 == 0:  # a zero first column entry and a zero row above: pivoting is needed
            A[0, 0] = 0.0
            A[rng.integers(6)] *= 1e-6
        b = rng.standard_normal(6)
        M6[M6_JB], V[V_SGN] = A, b
        assert _solve(M6, V)
        x = np.linalg.solve(A, b)
        worst = max(worst, np.linalg.norm(V[V_X] - x) / (np.linalg.norm(x) * np.linalg.cond(A)))
    assert worst < 1e-14                     # measured: 4e-17
    M6[M6_JB] = 0.0
    assert not _solve(M6, V)                 # an exact zero pivot


@pytest.mark.parametrize("model", [False, True])
def test_the_certificate_never_certifies_what_the_reference_calls_singular(model):
    rng = np.random.default_rng(1)
    certified = 0
    for t in range(400):
        ratio = 10.0 ** rng.uniform(-12, -6)                   # around rcond and 2 rcond
        S = np.sort(np.concatenate(([1.0, ratio], rng.uniform(ratio, 1.0, 4))))[::-1]
        J = _with_singular_values(rng, S)
        JB = J + (rng.standard_normal((6, 6)) * 10.0 ** rng.uniform(-13, -9) if model else 0.0)
        ip, fp, M6, V = _workspace(J, JB, rng.standard_normal(6), True, model)
        if _certified(ip, fp, M6, V):
            certified += 1
            SB = np.linalg.svd(JB, compute_uv=False)
            assert SB[-1] > RCOND * SB[0]
            pinv(JB, RCOND)                                   # the reference does not raise
    assert certified > 50                                     # it does decide most cases


@pytest.mark.parametrize("bounds", [True, False])
@pytest.mark.parametrize("model", [False, True])
def test_apply_inverse_decides_and_solves_as_the_reference(bounds, model):
    rng = np.random.default_rng(2)
    for ratio in (1e-2, 1e-6, 3e-10, 5e-11, 1e-13, 0.0):
        S = np.array([2.0, 1.5, 1.0, 0.7, 0.5, 2.0 * ratio])
        J = _with_singular_values(rng, S)
        JB = J * (1.0 + 1e-12 * model)
        x = rng.standard_normal(6)
        ip, fp, M6, V = _workspace(J, JB, x, bounds, model)
        try:
            ref = pinv(JB, RCOND) @ x
        except SingularityError:
            ref = None
        ok = _apply(ip, fp, M6, V)
        assert ok == (ref is not None), ratio
        if ok:
            kappa = 1.0 / ratio
            assert np.allclose(V[V_X], ref, rtol=0.0, atol=1e-13 * kappa * np.abs(ref).max())
