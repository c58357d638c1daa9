"""The scalar formulas the reference path and the compiled fast path share give the same floats.

Each is one plain-Python function that the reference calls (on floats or NumPy arrays) and the
kernels compile with Numba (``smcvs.sim._fast_kernels``); compiled and interpreted, they must
agree to the last bit.
"""

import math

import numpy as np
import pytest

from smcvs import spatial
from smcvs.sim import model_errors as errors, targets

K = pytest.importorskip("smcvs.sim._fast_kernels")
from numba import njit  # noqa: E402

RNG = np.random.default_rng(7)


def test_the_kernels_compile_the_reference_functions():
    from smcvs.control import adaptive
    assert K.SHARED_FORMULAS == (spatial.sinc, spatial.rate_step, spatial.rate_points,
                                 targets.ellipsoidal_compact_pose, errors.signed_error,
                                 errors.executed_command, adaptive.plestan_rate,
                                 adaptive.huang_rate, adaptive.next_gain)
    assert K.ellipsoidal_compact_pose.py_func is targets.ellipsoidal_compact_pose
    assert K.sinc.py_func is spatial.sinc


def test_target_motion_bit_for_bit():
    ts = np.concatenate([np.arange(0.0, 20.0, 1e-3), RNG.uniform(0.0, 20.0, 2000)])
    compiled = njit(lambda t: K.ellipsoidal_compact_pose(t))
    for t in ts:
        assert compiled(t) == targets.ellipsoidal_compact_pose(t)
    fMo = targets.EllipsoidalTarget().pose(1.234)
    x, y, z = targets.ellipsoidal_compact_pose(1.234)[:3]
    assert fMo[:3, 3].tolist() == [x, y, z]


def test_sinc_and_the_central_difference_bit_for_bit():
    xs = np.concatenate([RNG.uniform(-4, 4, 3000), RNG.uniform(-2e-4, 2e-4, 1000)])
    sinc = njit(lambda x: K.sinc(x))
    assert all(sinc(x) == spatial.sinc(x) for x in xs)
    step = njit(lambda h, n: K.rate_step(h, n))
    points = njit(lambda q, qd, d: K.rate_points(q, qd, d))
    for _ in range(500):
        q, qd = RNG.standard_normal(6), RNG.standard_normal(6)
        nrm = float(np.linalg.norm(qd))
        d, den = spatial.rate_step(1e-6, nrm)
        assert step(1e-6, nrm) == (d, den)
        qp, qm = spatial.rate_points(q, qd, d)           # NumPy, element-wise
        for i in range(6):
            assert points(q[i], qd[i], d) == (qp[i], qm[i])


def test_modelling_error_formulas_bit_for_bit():
    signed = njit(lambda x, c: K.signed_error(x, c))
    executed = njit(lambda u, a, b: K.executed_command(u, a, b))
    for _ in range(200):
        u, c, g = RNG.standard_normal(6) * 10.0, RNG.uniform(0, 0.5), RNG.uniform(0, 0.5)
        hook = errors.LowLevelError(c, g)
        got = hook(u)                                     # the reference, on arrays
        cep, cgp = c * errors.P_JOINT, g * errors.P_JOINT
        assert [executed(u[i], cep[i], cgp[i]) for i in range(6)] == got.tolist()
        tm = errors.ModelErrors(target_motion=c).corrupt_target_motion(u)
        assert [signed(u[i], cep[i]) for i in range(6)] == tm.tolist()
    assert errors.ModelErrors().lowlevel() is None
    assert math.isclose(errors.signed_error(-2.0, 0.5), -1.0)
