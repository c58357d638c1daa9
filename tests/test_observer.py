"""The joint Kalman observer (smcvs.control.observer, eqs. O1-O3).

* Without noise and with an exact Jacobian, a still target: ``e_hat`` follows ``e`` exactly
  (the robot's part comes from the joints), ``e' = J q'``.
* A moving target (constant-acceleration part): ``d`` converges to the target's part of ``e'``
  without a steady lag.
* With white measurement noise on a still target, the observer's ``e`` is several times less
  noisy than the measurement and unbiased; more process noise ``q_e`` passes more noise.
* The latency compensation (eq. O3, ``predict``): on noise-free robot motion and a still
  target the estimate carried to a later instant by the joints is the true ``e`` there, exactly
  for a linear ``e(q)`` and to second order in the joints' displacement for a curved one; on a
  moving target it adds the target's drift over the delay; it leaves the filter's state alone.
  On the Python multi-rate loop it also holds with the IBVS task's ``J_s``.
* A full noise covariance ``R`` (eq. O4): a diagonal ``R`` is the per-component filter of
  ``r`` (to rounding); on noise correlated as a planar target's pose (a translation and a tilt
  at +-0.9996), the filter that knows the correlation tracks a moving target's part ``d``
  better and its ``e`` is less noisy than the per-component filter's; the moving-target and
  prediction results above hold in the rotated coordinates too.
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


def test_prediction_to_a_later_instant_is_exact_on_a_still_target():
    """``e(t) = e_k + J (q(t) - q_k)`` (eq. O3) between samples, for a linear ``e(q)``."""
    J, t, q, qd = _robot_motion(60)
    e = (q - q[0]) @ J.T + 0.01
    obs = JointKalmanObserver(TS, r=1e-3, q_e=1e-6, predict=True)
    assert obs.predict_to_control
    for k in range(0, len(t) - 3):
        obs.update(e[k], t[k], J=J, q=q[k], q_dot=qd[k])
        j = k + 2                                     # two samples later (the delay)
        e_p, ed_p, _ = obs.predict(t[j], J, q[j], qd[j])
        np.testing.assert_allclose(e_p, e[j], atol=1e-12)
        np.testing.assert_allclose(ed_p, J @ qd[j], atol=1e-12)
        assert np.abs(e_p - obs.x[:, 0]).max() > 1e-4  # the stale estimate was off


def test_prediction_is_first_order_in_the_joints_displacement():
    """A curved ``e(q)`` (``J_s`` its Jacobian at the control instant): the error of eq. O3
    is the second-order remainder, a quarter for half the displacement."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(6, 6))
    f = lambda x: np.sin(A @ x)
    jac = lambda x: np.cos(A @ x)[:, None] * A
    q0 = rng.normal(scale=0.3, size=6)
    step = rng.normal(size=6)

    def error(h):
        obs = JointKalmanObserver(TS, r=1e-3, q_e=1e-6, predict=True)
        obs.update(f(q0), 0.0, J=jac(q0), q=q0, q_dot=np.zeros(6))
        q1 = q0 + h * step
        e_p, _, _ = obs.predict(0.2, jac(q1), q1, np.zeros(6))
        return np.abs(e_p - f(q1)).max(), np.abs(f(q0) - f(q1)).max()

    (big, moved), (small, _) = error(0.02), error(0.01)
    assert big < 0.05 * moved                         # the prediction removes the motion
    assert small == pytest.approx(big / 4, rel=0.1)   # second-order remainder


def test_prediction_adds_the_targets_drift_and_leaves_the_state_alone():
    J, t, q, qd = _robot_motion(600)
    a, b = np.linspace(-2e-3, 2e-3, 6), np.linspace(1e-4, -1e-4, 6)
    target = lambda s: a * s + 0.5 * b * s * s
    e = (q - q[0]) @ J.T + target(t[:, None])
    obs = JointKalmanObserver(TS, r=1e-3, q_e=1e-8, q_d=1e-6, moving=True, predict=True)
    twin = JointKalmanObserver(TS, r=1e-3, q_e=1e-8, q_d=1e-6, moving=True)
    for k in range(len(t) - 2):
        out = obs.update(e[k], t[k], J=J, q=q[k], q_dot=qd[k])
        ref = twin.update(e[k], t[k], J=J, q=q[k], q_dot=qd[k])
        s = t[k] + 0.15                                # 1.5 periods on, between samples
        qs, qds = q[k] + 0.15 * qd[k], qd[k]
        e_p, ed_p, _ = obs.predict(s, J, qs, qds)
        for x, y in zip(out, ref):                     # predict changed nothing
            np.testing.assert_array_equal(x, y)
    true = (qs - q[0]) @ J.T + target(s)
    np.testing.assert_allclose(e_p, true, atol=1e-7)
    np.testing.assert_allclose(ed_p, J @ qds + a + b * s, atol=1e-6)


def test_bad_prediction_input_is_refused_by_name():
    with pytest.raises(ParameterError) as info:
        JointKalmanObserver(TS, r=1e-3, q_e=1e-6, predict="yes")
    assert info.value.name == "predict"
    with pytest.raises(ParameterError) as info:
        make_estimator("observer", TS, r=1e-3, q_e=1e-6, predict=1)
    assert info.value.name == "predict"
    assert make_estimator("observer", TS, r=1e-3, q_e=1e-6, predict=True).predict_to_control
    obs = JointKalmanObserver(TS, r=1e-3, q_e=1e-6, predict=True)
    J = np.eye(6)
    with pytest.raises(ParameterError) as info:
        obs.predict(0.0, J, np.zeros(6), np.zeros(6))   # no sample yet
    assert info.value.name == "predict"
    obs.update(np.zeros(6), 1.0, J=J, q=np.zeros(6), q_dot=np.zeros(6))
    with pytest.raises(ParameterError) as info:
        obs.predict(0.5, J, np.zeros(6), np.zeros(6))   # before the sample
    assert info.value.name == "t"
    with pytest.raises(ParameterError) as info:
        obs.predict(1.1, np.eye(5), np.zeros(6), np.zeros(6))
    assert info.value.name == "J"


def test_the_multirate_loop_predicts_on_the_ibvs_task_too():
    """Eq. O3 with the IBVS task's ``J_s`` (8 point coordinates) on the Python multi-rate
    loop, noise-free, the 0.1 s delay: the controller's ``e`` is the true one of the control
    instant within 2e-5 (normalized coordinates), where the image instant's is off by the
    motion over the delay (about 2e-3)."""
    from smcvs.study.experiment import run_experiment
    gap = {}
    for predict in (False, True):
        over = {"task": "ibvs-eye-in-hand", "vision": "exact", "centroid_noise": 0.0,
                "derivative": "observer", "duration": 4.0,
                "derivative_options": {"predict": predict}}
        summary, res = run_experiment("experiment-positioning", "ista-acc-pinv",
                                      overrides=over, figures=False)
        assert summary["status"] == "ok" and res.e.shape[1] == 8
        gap[predict] = np.abs(res.e - res.extra["e_true"]).max()
    assert gap[False] > 1e-3
    assert gap[True] < 2e-5


def _correlated(n, seed, rho=0.9996):
    """Noise like the twin's pose: e_x with e_theta_y, e_y with e_theta_x at -/+rho."""
    sd = np.array([3.2e-3, 3.0e-3, 0.37e-3, 5.9e-3, 6.2e-3, 0.72e-3])
    c = np.eye(6)
    c[0, 4] = c[4, 0] = -rho
    c[1, 3] = c[3, 1] = rho
    R = np.diag(sd) @ c @ np.diag(sd)
    # a Cholesky factor, unique (an SVD's signs, as multivariate_normal uses, vary by LAPACK)
    v = np.random.default_rng(seed).standard_normal((n, 6)) @ np.linalg.cholesky(R).T
    return R, sd, v


def test_a_diagonal_covariance_is_the_per_component_filter():
    J, t, q, qd = _robot_motion(300, seed=3)
    sd = np.array([1e-3, 2e-3, 3e-3, 4e-3, 5e-3, 6e-3])
    y = (q - q[0]) @ J.T + 0.01 * t[:, None] + np.random.default_rng(4).normal(0, sd, (300, 6))
    a = JointKalmanObserver(TS, r=sd, q_e=1e-6, q_d=1e-6, moving=True)
    b = JointKalmanObserver(TS, R=np.diag(sd ** 2), q_e=1e-6, q_d=1e-6, moving=True)
    for k in range(len(t)):
        ra = a.update(y[k], t[k], J=J, q=q[k], q_dot=qd[k])
        rb = b.update(y[k], t[k], J=J, q=q[k], q_dot=qd[k])
        for u, v in zip(ra, rb):
            np.testing.assert_allclose(u, v, rtol=1e-9, atol=1e-15)
    pa = a.predict(t[-1] + 0.03, J, q[-1], qd[-1])
    pb = b.predict(t[-1] + 0.03, J, q[-1], qd[-1])
    for u, v in zip(pa, pb):
        np.testing.assert_allclose(u, v, rtol=1e-9, atol=1e-15)


def test_the_correlated_pose_noise_is_filtered_better_with_its_covariance():
    J, t, q, qd = _robot_motion(600, seed=5)
    speed = np.array([8.5e-3, -6e-3, 1e-3, 0.0, 0.0, 0.0])   # a target moving across
    e = (q - q[0]) @ J.T + speed * t[:, None]
    R, sd, v = _correlated(len(t), seed=6)
    y = e + v
    out = {}
    for name, kw in (("r", {"r": sd}), ("R", {"R": R})):
        obs = JointKalmanObserver(TS, q_e=1e-6, q_d=1e-6, p_d0=1e-5, moving=True, **kw)
        est = [obs.update(y[k], t[k], J=J, q=q[k], q_dot=qd[k]) for k in range(len(t))]
        e_hat = np.array([x[0] for x in est])
        d_hat = np.array([x[1] for x in est]) - qd @ J.T
        out[name] = (np.sqrt(np.mean((e_hat - e)[100:] ** 2, axis=0)),
                     np.abs(d_hat - speed)[10:60].mean(axis=0))
    # the translations, where the target moves: the start-up lag of d (mean |error|, 1-6 s) and
    # e's rms error; over noise seeds 5-14 the ratios are 0.48-0.71 and 0.83-0.92 (tilts
    # 0.972-0.989), so the bounds hold for any draw of this noise, not just this one
    assert np.all(out["R"][1][:2] < 0.75 * out["r"][1][:2])
    assert np.all(out["R"][0][:2] < 0.95 * out["r"][0][:2])
    # and the tilts' e is no worse (their noise is the pair's large one)
    assert np.all(out["R"][0][3:5] < 1.02 * out["r"][0][3:5])


def test_a_full_covariance_keeps_the_moving_target_and_prediction_results():
    J, t, q, qd = _robot_motion(600)
    a, b = np.linspace(-2e-3, 2e-3, 6), np.linspace(1e-4, -1e-4, 6)
    e = (q - q[0]) @ J.T + a * t[:, None] + 0.5 * b * t[:, None] ** 2
    R, _, _ = _correlated(1, seed=0)
    obs = JointKalmanObserver(TS, R=R, q_e=1e-8, q_d=1e-6, moving=True)
    for k in range(len(t)):
        e_hat, ed, _ = obs.update(e[k], t[k], J=J, q=q[k], q_dot=qd[k])
    np.testing.assert_allclose(ed - J @ qd[-1], a + b * t[-1], atol=1e-6)
    np.testing.assert_allclose(e_hat, e[-1], atol=1e-8)
    s = 0.04                                          # eq. O3 with the target's drift
    p_e, p_ed, _ = obs.predict(t[-1] + s, J, q[-1], qd[-1])
    d = a + b * t[-1]
    np.testing.assert_allclose(p_e, e_hat + s * d + 0.5 * s * s * b, atol=1e-8)
    np.testing.assert_allclose(p_ed, ed + s * b, atol=1e-6)


def test_bad_covariances_are_refused_by_name():
    R, sd, _ = _correlated(1, seed=0)
    for kw in ({}, {"r": sd, "R": R}):
        with pytest.raises(ParameterError) as info:
            JointKalmanObserver(TS, q_e=1e-6, **kw)
        assert info.value.name == "r"
    bad = R.copy()
    bad[0, 4] += 1e-6                                 # not symmetric
    neg = R.copy()
    neg[0, 4] = neg[4, 0] = -1.01 * sd[0] * sd[4]     # |rho| > 1: not positive definite
    for m in (bad, neg, R[:5], np.full((6, 6), np.nan)):
        with pytest.raises(ParameterError) as info:
            JointKalmanObserver(TS, R=m, q_e=1e-6)
        assert info.value.name == "R"
    obs = make_estimator("observer", TS, R=R, q_e=1e-6)
    with pytest.raises(ParameterError) as info:
        obs.update(np.zeros(4), 0.0, J=np.eye(4), q=np.zeros(4), q_dot=np.zeros(4))
    assert info.value.name == "R"
