"""The higher-order sliding-mode laws (eqs. H1, H2) on the compiled fast path.

1. The plain kernels of ``smcvs.sim._fast_hosm`` against :mod:`smcvs.control.hosm`, call by call:
   ``w`` and the super-twisting ``v`` bit for bit (the same IEEE operations in the same order,
   ``sign(0) = 0``, eq. H2's 0 where the denominator is 0), the command ``-(1/c) J^# w`` to
   rounding (the product's order of summation differs from BLAS).
2. The six laws in the kinematic fast path (:func:`smcvs.sim.fast.simulate_fast`) against the
   reference loop on the Sec. 10 tracking task: trajectories over a short window, the
   summary metrics of a full run, under Sec. 10.3 errors; the STA's ``v`` left in the law
   object as the reference leaves it; a wrongly wired law (``k1``/``k2`` swapped) is caught.
"""

from __future__ import annotations

import numpy as np
import pytest

from smcvs.control.hosm import QuasiContinuous2VS, SuperTwistingVS
from smcvs.control.inverses import pinv
from smcvs.control.laws import Measurement
from smcvs.control.surfaces import SlidingSurface
from smcvs.sim import _fast_hosm as H

RNG = np.random.default_rng(17)


def _vectors(n_steps, m=6):
    """Random vectors with exact zeros (+0 and -0) mixed in, one row per call."""
    x = RNG.standard_normal((n_steps, m)) * 10.0 ** RNG.uniform(-8, 0, (n_steps, m))
    x[RNG.random((n_steps, m)) < 0.15] = 0.0
    x[RNG.random((n_steps, m)) < 0.1] = -0.0
    return x


def test_sign_is_numpy_sign():
    for x in (-2.5, -0.0, 0.0, 1e-300, -1e-300, 3.0, np.inf, -np.inf):
        assert H.sign(x) == np.sign(x) and np.signbit(H.sign(x)) == np.signbit(np.sign(x))
    assert np.isnan(H.sign(np.nan))


@pytest.mark.parametrize("order", ["vel", "acc"])
@pytest.mark.parametrize("inverse", ["pinv", "transpose"])
def test_super_twisting_kernel_is_the_law_call_by_call(order, inverse):
    surface = SlidingSurface.velocity() if order == "vel" else SlidingSurface.acceleration(0.7)
    law = SuperTwistingVS(surface, 1.3, 0.45, 2e-3, inverse)
    e, ed = _vectors(40), _vectors(40)
    v, w, u = np.zeros(6), np.zeros(6), np.zeros(6)
    for k in range(40):
        J = RNG.standard_normal((6, 6)) + 3 * np.eye(6)
        m = Measurement(e=e[k], J=J, e_dot=ed[k])
        phi = law.phi(m)
        ref = law.command(m)
        v_before = v.copy()
        H.sta_w(phi, v, law.k1, law.k2, law.ts, w)
        assert np.array_equal(w, law.k1 * np.sqrt(np.abs(phi)) * np.sign(phi) - v_before)
        assert np.array_equal(v, law.v)                      # bit for bit, every call
        Jinv = pinv(J) if inverse == "pinv" else np.ascontiguousarray(J.T)
        H.hosm_apply(Jinv, w, surface.lg_scale, u)
        np.testing.assert_allclose(u, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_super_twisting_w_is_eq_H1_bit_for_bit():
    phi, v0 = _vectors(1)[0], RNG.standard_normal(6)
    k1, k2, ts = 2.1, 0.7, 1e-3
    v, w = v0.copy(), np.zeros(6)
    H.sta_w(phi, v, k1, k2, ts, w)
    s = np.sign(phi)
    assert np.array_equal(w, k1 * np.sqrt(np.abs(phi)) * s - v0)
    assert np.array_equal(v, v0 - ts * k2 * s)
    assert np.all(v[phi == 0.0] == v0[phi == 0.0])          # sign(0) = 0: v holds


@pytest.mark.parametrize("inverse", ["pinv", "transpose"])
def test_quasi_continuous_kernel_is_the_law_call_by_call(inverse):
    law = QuasiContinuous2VS(0.9, 0.6, 1e-3, inverse)
    e, ed = _vectors(60), _vectors(60)
    e[:5, :3] = 0.0
    ed[:5, :3] = 0.0                                         # e = e' = 0: w = 0 (den = 0)
    w, u = np.zeros(6), np.zeros(6)
    for k in range(60):
        J = RNG.standard_normal((6, 6)) + 3 * np.eye(6)
        m = Measurement(e=e[k], J=J, e_dot=ed[k])
        ref = law.command(m)
        H.qc2_w(e[k], ed[k], law.alpha, law.beta, w)
        r = law.beta * np.sqrt(np.abs(e[k]))
        num, den = ed[k] + r * np.sign(e[k]), np.abs(ed[k]) + r
        expect = law.alpha * np.divide(num, den, out=np.zeros(6), where=den > 0)
        assert np.array_equal(w, expect)
        if k < 5:
            assert np.all(w[:3] == 0.0)
        assert np.all(np.abs(w) <= law.alpha)
        Jinv = pinv(J) if inverse == "pinv" else np.ascontiguousarray(J.T)
        H.hosm_apply(Jinv, w, 1.0, u)
        np.testing.assert_allclose(u, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
