"""The joint Kalman observer (smcvs.control.observer, eqs. O1-O2).

* Without noise and with an exact Jacobian, a still target: ``e_hat`` follows ``e`` exactly
  (the robot's part comes from the joints), ``e' = J q'``.
* A moving target (constant-acceleration part): ``d`` converges to the target's part of ``e'``
  without a steady lag.
* With white measurement noise on a still target, the observer's ``e`` is several times less
  noisy than the measurement and unbiased; more process noise ``q_e`` passes more noise.
* Bad input: typed errors naming the parameter.
"""

from __future__ import annotations

import numpy as np
import pytest

from smcvs.control.estimators import ESTIMATORS, make_estimator
from smcvs.control.observer import JointKalmanObserver
from smcvs.errors import ParameterError

TS = 0.1


def _robot_motion(n=300, seed=0):
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(6, 6))
    t = np.arange(n) * TS
    q = np.stack([0.3 * np.sin(0.5 * t + k) for k in range(6)], axis=1)
    qd = np.stack([0.15 * np.cos(0.5 * t + k) for k in range(6)], axis=1)
    return J, t, q, qd


def test_noise_free_still_target_is_followed_exactly():
    J, t, q, qd = _robot_motion()
    e = (q - q[0]) @ J.T + 0.01                       # e moves only with the robot (J dq)
    obs = JointKalmanObserver(TS, r=1e-3, q_e=1e-6)
    for k in range(len(t)):
        e_hat, ed, _ = obs.update(e[k], t[k], J=J, q=q[k], q_dot=qd[k])
        np.testing.assert_allclose(e_hat, e[k], atol=1e-12)
        np.testing.assert_allclose(ed, J @ qd[k], atol=1e-12)


def test_moving_target_rate_is_estimated_without_lag():
    J, t, q, qd = _robot_motion(600)
    a, b = np.linspace(-2e-3, 2e-3, 6), np.linspace(1e-4, -1e-4, 6)
    target = a * t[:, None] + 0.5 * b * t[:, None] ** 2           # de/dt = a + b t
    e = (q - q[0]) @ J.T + target
    obs = JointKalmanObserver(TS, r=1e-3, q_e=1e-8, q_d=1e-6, moving=True)
    for k in range(len(t)):
        e_hat, ed, _ = obs.update(e[k], t[k], J=J, q=q[k], q_dot=qd[k])
    np.testing.assert_allclose(ed - J @ qd[-1], a + b * t[-1], atol=1e-6)
    np.testing.assert_allclose(e_hat, e[-1], atol=1e-8)


def test_noise_is_averaged_and_unbiased_on_a_still_target():
    J, t, q, qd = _robot_motion(2000, seed=1)
    rng = np.random.default_rng(2)
    e = (q - q[0]) @ J.T + 0.02
    sig = 3e-3
    y = e + rng.normal(0.0, sig, e.shape)

    def err(q_e):
        obs = JointKalmanObserver(TS, r=sig, q_e=q_e)
        out = np.array([obs.update(y[k], t[k], J=J, q=q[k], q_dot=qd[k])[0]
                        for k in range(len(t))])
        return (out - e)[200:]

    low, high = err(1e-7), err(1e-4)
    assert low.std() < sig / 4                       # ~sqrt(K/(2-K)) of the noise
    assert abs(low.mean()) < 3 * sig / np.sqrt(len(low) / 50)
    assert high.std() > 2 * low.std()                # a less confident model passes more noise


def test_observer_by_name_and_bad_input():
    assert "observer" in ESTIMATORS
    obs = make_estimator("observer", TS, r=(1e-3,) * 6, q_e=1e-6, moving=True)
    assert isinstance(obs, JointKalmanObserver) and obs.moving
    with pytest.raises(ParameterError) as info:
        make_estimator("observer", TS, q_e=1e-6)
    assert info.value.name == "r"
    with pytest.raises(ParameterError) as info:
        make_estimator("observer", TS, r=1e-3, q_e=1e-6, L=1.0)
    assert info.value.name == "L"
    for kw, name in (({"r": -1.0, "q_e": 1e-6}, "r"), ({"r": np.nan, "q_e": 1e-6}, "r"),
                     ({"r": 1e-3, "q_e": -1.0}, "q_e"), ({"r": 1e-3, "q_e": 1.0, "moving": 1},
                                                          "moving")):
        with pytest.raises(ParameterError) as info:
            JointKalmanObserver(TS, **kw)
        assert info.value.name == name
    obs = JointKalmanObserver(TS, r=(1e-3,) * 6, q_e=1e-6)
    J = np.eye(6)
    with pytest.raises(ParameterError) as info:
        obs.update(np.zeros(6), 0.0, J=J, q_dot=np.zeros(6))
    assert info.value.name == "q"
    obs.update(np.zeros(6), 0.0, J=J, q=np.zeros(6), q_dot=np.zeros(6))
    with pytest.raises(ParameterError) as info:
        obs.update(np.zeros(6), 0.0, J=J, q=np.zeros(6), q_dot=np.zeros(6))
    assert info.value.name == "t"
    bad = JointKalmanObserver(TS, r=(1e-3,) * 4, q_e=1e-6)
    with pytest.raises(ParameterError) as info:
        bad.update(np.zeros(6), 0.0, J=J, q=np.zeros(6), q_dot=np.zeros(6))
    assert info.value.name == "r"
