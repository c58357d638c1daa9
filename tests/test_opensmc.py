"""External reference: our Levant differentiator and super-twisting law against OpenSMC's.

OpenSMC (PyPI ``opensmc`` 2.0.0, NumPy only; an optional test dependency, the tests are
skipped without it) implements Levant's differentiator in the *recursive* continuous form
integrated by forward Euler (``opensmc.estimators.LevantDifferentiator``) and the
super-twisting reaching law ``u = -k1 |s|^(1/2) sign(s) + z``, ``z' = -k2 sign(s)``
(``opensmc.reaching.SuperTwisting``). The agreement stated here:

* Differentiator of order 1: the recursive and the non-recursive forms coincide
  (``lam~_1 = lam_1``, ``lam~_0 = lam_0``, and the Euler step of the recursive form is eq. D1
  with its single Taylor term), so from the same initial state and samples the two agree to
  rounding (1e-9 relative) until the first sign of ``sigma`` differs; we assert the first
  200 samples to 1e-9 and the whole run within the discrete accuracy (eq. D2) of each other.
* Differentiator of order 2: different discrete forms (ours with the Taylor terms of Livne &
  Levant 2014, OpenSMC's plain Euler); both converge, and their errors on a noisy sine are of
  the same size (each within 3x of the other's).
* Super-twisting on the scalar plant ``x' = u + d(t)`` with the same gains and step: ours
  (:class:`smcvs.control.hosm.SuperTwistingVS` with ``J = 1``) is algebraically OpenSMC's; the
  trajectories agree to 1e-9 until the first sign flip and within the second-order sliding
  band ``O(Ts^2)`` after it; same reaching time to one step.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

opensmc = pytest.importorskip(
    "opensmc", reason="OpenSMC (PyPI 'opensmc', the external reference) is not installed: "
    "pip install opensmc")

from opensmc.estimators.levant import LevantDifferentiator as OsmcLevant  # noqa: E402
from opensmc.reaching.super_twisting import SuperTwisting as OsmcSTA  # noqa: E402

from smcvs.control.estimators import LevantDifferentiator  # noqa: E402
from smcvs.control.hosm import SuperTwistingVS  # noqa: E402
from smcvs.control.laws import Measurement  # noqa: E402
from smcvs.control.surfaces import SlidingSurface  # noqa: E402


def _signal(t, rng, eps):
    return math.sin(t) + 0.5 * math.sin(3 * t) + eps * rng.uniform(-1, 1)


def _compare_differentiators(order, L, tau, T, eps, seed=0):
    rng = np.random.default_rng(seed)
    ours = LevantDifferentiator(tau, L=L, order=order)
    ours.reset(z=np.zeros((order + 1, 1)))            # OpenSMC starts at z = 0
    theirs = OsmcLevant(order=order, L=L, dt=tau)
    rows = []
    for k in range(int(T / tau)):
        t = k * tau
        f = _signal(t, rng, eps)
        z_ours = ours.update([f], t)
        z_theirs = theirs.derivatives                  # the state before this sample's step
        theirs.estimate(t, None, None, y=f)
        exact = (math.sin(t) + 0.5 * math.sin(3 * t), math.cos(t) + 1.5 * math.cos(3 * t),
                 -math.sin(t) - 4.5 * math.sin(3 * t))
        rows.append((t, *[z_ours[j][0] for j in range(order + 1)], *z_theirs, *exact[:order + 1]))
    return np.array(rows)


def test_first_order_differentiator_matches_opensmc():
    order, L, tau = 1, 20.0, 1e-3                      # |f''| <= 5.5 < L
    r = _compare_differentiators(order, L, tau, 5.0, eps=0.0)
    ours, theirs = r[:, 1:3], r[:, 3:5]
    assert np.allclose(ours[:200], theirs[:200], rtol=1e-9, atol=1e-12)
    # afterwards both chatter in the discrete sliding band: within mu L tau^(2-j) of each other
    late = r[:, 0] > 1.0
    assert np.abs(ours[late, 0] - theirs[late, 0]).max() < 10 * L * tau ** 2
    assert np.abs(ours[late, 1] - theirs[late, 1]).max() < 10 * L * tau


def test_second_order_differentiators_have_the_same_accuracy():
    order, L, tau = 2, 50.0, 1e-3                      # |f'''| <= 14.5 < L
    r = _compare_differentiators(order, L, tau, 6.0, eps=1e-4, seed=2)
    late = r[:, 0] > 3.0
    ours, theirs, exact = r[late, 1:4], r[late, 4:7], r[late, 7:10]
    e_ours = np.abs(ours - exact).max(axis=0)
    e_theirs = np.abs(theirs - exact).max(axis=0)
    assert np.all(e_ours < 3 * e_theirs) and np.all(e_theirs < 3 * e_ours), (e_ours, e_theirs)
    assert e_ours[1] < 0.05                            # and both actually differentiate


def test_super_twisting_matches_opensmc_on_a_scalar_plant():
    ts, T, k1, k2 = 1e-3, 5.0, 3.0, 2.0                # |d'| <= 1 < k2
    ours = SuperTwistingVS(SlidingSurface.velocity(), k1, k2, ts)
    theirs = OsmcSTA(k1=k1, k2=k2, dt=ts)
    xa = xb = 1.0
    rows = []
    for k in range(int(T / ts)):
        t = k * ts
        d = 0.5 * math.sin(2 * t) + 0.2
        ua = ours.command(Measurement(e=np.array([xa]), J=np.array([[1.0]])))[0]
        ub = theirs.compute(xb, t)
        rows.append((t, xa, xb, ua, ub))
        xa += ts * (ua + d)
        xb += ts * (ub + d)
    r = np.array(rows)
    first = np.flatnonzero(np.sign(r[:, 1]) != np.sign(r[:, 1][0]))[0]   # first sign change
    assert np.allclose(r[:first, 1], r[:first, 2], rtol=1e-9, atol=1e-12)
    assert np.allclose(r[:first, 3], r[:first, 4], rtol=1e-9, atol=1e-12)
    late = r[:, 0] > 2.5
    band = np.abs(r[late, 1]).max()
    assert band < 1e-4                                 # second-order sliding, O(Ts^2)
    assert np.abs(r[late, 1] - r[late, 2]).max() <= 2 * band
    reach_a = np.argmax(np.abs(r[:, 1]) < 1e-4)
    reach_b = np.argmax(np.abs(r[:, 2]) < 1e-4)
    assert abs(int(reach_a) - int(reach_b)) <= 1
