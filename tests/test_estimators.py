"""Derivative estimators (smcvs.control.estimators) against closed forms and finite differences.

* Levant's discrete differentiator (eq. D1): started at the exact derivatives of a polynomial
  of degree <= n (the scheme's fixed point) it stays within the discrete accuracy
  ``mu_j L tau^(n+1-j)`` (a rounding-level sigma flips sign(sigma): not bit-exact); from a cold
  start it converges on a polynomial to within that eq. D2 bound; on a noisy sine its error
  falls with the noise bound eps as ``eps^((n+1-j)/(n+1))`` (log-log slopes within 0.2).
* The constant-acceleration Kalman filter (eq. K1): exact on a noise-free constant-acceleration
  signal, and its steady covariance matches the empirical error on a noisy one.
* The model-based derivative: ``J_s q'`` of a real PBVS task against a central difference of
  the true error along a joint motion; its eq. 44 target-motion estimate on a drifting target.
* The ``derivative=`` option of the multi-rate twin (default unchanged; the model-based
  derivative far closer to the true e' under centroid noise) and of smcvs servo's controller.
* The paper's default is unchanged: 'backward-euler' gives the numbers of DerivativeEstimator.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcvs.control.derivatives import DerivativeEstimator
from smcvs.control.estimators import (ESTIMATORS, KalmanCA, LevantDifferentiator,
                                      ModelBasedDerivative, levant_gains, make_estimator)
from smcvs.errors import ParameterError, SmcvsError


def test_levant_gains_are_levants_table():
    assert np.allclose(levant_gains(1), [1.1, 1.5])
    assert np.allclose(levant_gains(2), [1.1, 2.12, 2.0], atol=0.005)
    assert np.allclose(levant_gains(3), [1.1, 3.06, 4.16, 3.0], atol=0.005)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_levant_started_exact_on_a_polynomial_stays_within_the_discrete_accuracy(n):
    # the exact derivatives are the scheme's fixed point (the Taylor terms of eq. D1 are exact
    # for degree <= n); a rounding-level sigma switches sign(sigma), so the state stays within
    # the discrete sliding accuracy mu_j L tau^(n+1-j) of eq. D2 (mu_j <= 20) -- not bit-exact
    c = np.array([0.3, -1.2, 0.7, 0.25])[: n + 1]           # f = sum c_i t^i, degree n
    f = np.polynomial.Polynomial(c)
    derivs = [f.deriv(j) if j else f for j in range(n + 1)]
    tau = 0.01
    d = LevantDifferentiator(tau, L=1.0, order=n)
    d.reset(z=[[p(0.0)] for p in derivs])
    worst = np.zeros(n + 1)
    for k in range(300):
        t = k * tau
        out = d.update([f(t)], t)
        for j in range(min(n, 2) + 1):
            worst[j] = max(worst[j], abs(out[j][0] - derivs[j](t)))
    bound = [20.0 * 1.0 * tau ** (n + 1 - j) for j in range(n + 1)]
    assert np.all(worst[:3] <= bound[:3]), (worst, bound)


@pytest.mark.parametrize("n", [1, 2])
def test_levant_converges_on_a_polynomial_within_its_tau_bound(n):
    # f of degree n (f^(n+1) = 0); from a cold start (z_j = 0 for j >= 1) after the
    # transient the error of z_j is within the discrete accuracy ~ L tau^(n+1-j) of eq. D2.
    f = np.polynomial.Polynomial([0.3, 1.0] + [0.0] * (n - 2) + [0.5] * (n > 1))
    L = 2.0
    errs = []
    for tau in (0.02, 0.01):
        d = LevantDifferentiator(tau, L=L, order=n)
        err = np.zeros(n + 1)
        for k in range(int(10.0 / tau)):
            t = k * tau
            out = d.update([f(t)], t)
            if t > 4.0:
                for j in range(n + 1):
                    err[j] = max(err[j], abs(out[j][0] - (f.deriv(j) if j else f)(t)))
        errs.append(err)
        assert np.all(err <= [10 * L * tau ** (n + 1 - j) + 1e-12 for j in range(n + 1)]), err
    assert errs[1][0] < errs[0][0]  # a finer step is more accurate


def _noisy_sine_errors(n, eps_values, L=2.0, tau=1e-3, T=8.0, seed=1):
    rng = np.random.default_rng(seed)
    out = []
    for eps in eps_values:
        d = LevantDifferentiator(tau, L=L, order=n)
        err = np.zeros(n + 1)
        for k in range(int(T / tau)):
            t = k * tau
            z = d.update([math.sin(t) + eps * rng.uniform(-1.0, 1.0)], t)
            if t > 4.0:
                exact = (math.sin(t), math.cos(t), -math.sin(t))
                for j in range(n + 1):
                    err[j] = max(err[j], abs(z[j][0] - exact[j]))
        out.append(err)
    return np.array(out)


@pytest.mark.parametrize("n,eps_values", [(1, (1e-5, 1e-4, 1e-3, 1e-2)),
                                          (2, (1e-6, 1e-5, 1e-4, 1e-3))])
def test_levant_accuracy_order_in_the_noise(n, eps_values):
    # eq. D2: |z_j - f^(j)| ~ eps^((n+1-j)/(n+1)) when (eps/L)^(1/(n+1)) >> tau
    err = _noisy_sine_errors(n, eps_values)
    logs = np.log10(err)
    x = np.log10(eps_values)
    for j in range(n + 1):
        slope = np.polyfit(x, logs[:, j], 1)[0]
        theory = (n + 1 - j) / (n + 1)
        assert abs(slope - theory) < 0.2, (j, slope, theory)
        # and the bound itself, with mu_j <= 10
        rho = np.maximum(1e-3, (np.array(eps_values) / 2.0) ** (1 / (n + 1)))
        assert np.all(err[:, j] <= 10 * 2.0 * rho ** (n + 1 - j)), (j, err[:, j])


def test_kalman_is_exact_on_a_noise_free_constant_acceleration_signal():
    a, v0, x0 = 0.8, -0.3, 0.1
    kf = KalmanCA(0.05, q=0.0, r=1e-3, p0=(1e-3, 10.0, 10.0))
    for k in range(400):
        t = 0.05 * k
        x, xd, xdd = kf.update([x0 + v0 * t + 0.5 * a * t * t], t)
    assert abs(xd[0] - (v0 + a * t)) < 1e-4
    assert abs(xdd[0] - a) < 1e-4
    assert abs(x[0] - (x0 + v0 * t + 0.5 * a * t * t)) < 1e-5


def test_kalman_covariance_matches_the_empirical_error():
    # truth drawn from the filter's own model (eq. K1: white jerk of density q, noise r): the
    # steady P[1,1] predicts the empirical variance of the velocity error (within 20 %, 8
    # components x 4000 samples)
    rng = np.random.default_rng(3)
    r, ts, q = 0.01, 0.01, 1e-2
    kf = KalmanCA(ts, q=q, r=r)
    F, Q = KalmanCA.transition(ts)
    C = np.linalg.cholesky(q * Q)
    x = np.zeros((3, 8))
    errs = []
    for k in range(6000):
        x = F @ x + C @ rng.standard_normal((3, 8))
        _, xd, _ = kf.update(x[0] + r * rng.standard_normal(8), k * ts)
        if k >= 2000:
            errs.append(xd - x[1])
    ratio = np.mean(np.square(errs)) / kf.P[1, 1]
    assert 0.8 < ratio < 1.2, ratio


def test_model_based_derivative_against_a_finite_difference():
    from smcvs.scenarios.paper import build_run, get_scenario
    setup = build_run(get_scenario("positioning"), "smc-acc-pinv")
    oracle = setup.oracle
    q = np.array(setup.q0)
    qd = np.array([0.1, -0.2, 0.15, 0.3, -0.1, 0.2])
    h = 1e-6
    e_plus = oracle.evaluate(q + h * qd, qd, np.zeros(6), 0.0).e
    e_minus = oracle.evaluate(q - h * qd, qd, np.zeros(6), 0.0).e
    fd = (e_plus - e_minus) / (2 * h)
    st = oracle.evaluate(q, qd, np.zeros(6), 0.0)
    est = ModelBasedDerivative(0.001)
    _, ed, _ = est.update(st.e, 0.0, J=st.J, q_dot=qd)
    assert np.allclose(ed, fd, atol=1e-6 * max(1.0, np.abs(fd).max()))


def test_model_based_target_motion_estimate_recovers_a_constant_drift():
    # e(t) = J q' t + d t (a target drifting at d): J q' from the model, d from eq. 44
    J = np.array([[1.0, 0.5], [0.0, 2.0]])
    qd = np.array([0.2, -0.1])
    d = np.array([0.03, -0.02])
    est = ModelBasedDerivative(0.1, moving=True, target_pole=0.8)
    for k in range(200):
        t = 0.1 * k
        _, ed, _ = est.update((J @ qd + d) * t, t, J=J, q_dot=qd)
    assert np.allclose(ed, J @ qd + d, atol=1e-9)
    static = ModelBasedDerivative(0.1)
    _, ed0, _ = static.update(np.zeros(2), 0.0, J=J, q_dot=qd)
    assert np.allclose(ed0, J @ qd)


def test_backward_euler_name_keeps_the_papers_numbers():
    rng = np.random.default_rng(0)
    a, b = make_estimator("backward-euler", 0.1, 0.4), DerivativeEstimator(0.1, 0.4)
    for k in range(50):
        x = rng.standard_normal(6)
        for u, v in zip(a.update(x, 0.1 * k), b.update(x)):
            assert np.array_equal(u, v)


@pytest.mark.parametrize("name,opts,param", [
    ("levant", {}, "L"), ("levant", {"L": -1.0}, "L"), ("levant", {"L": 1.0, "order": 9}, "order"),
    ("kalman", {"q": 1.0}, "r"), ("kalman", {"q": -1.0, "r": 1.0}, "q"),
    ("model", {"L": 1.0}, "L"), ("nope", {}, "derivative"), ("levant", {"L": 1, "gains": [1, 2]},
                                                             "gains")])
def test_bad_parameters_are_typed_errors_naming_them(name, opts, param):
    with pytest.raises(ParameterError) as info:
        make_estimator(name, 0.01, **opts)
    assert isinstance(info.value, SmcvsError) and info.value.name == param


def test_time_must_increase_and_lengths_stay():
    d = LevantDifferentiator(0.01, L=1.0)
    d.update([0.0, 1.0], 0.0)
    with pytest.raises(ParameterError, match="increase"):
        d.update([0.0, 1.0], 0.0)
    with pytest.raises(ParameterError, match="length"):
        d.update([0.0], 0.02)
    with pytest.raises(ParameterError) as info:
        ModelBasedDerivative(0.01).update([0.0], 0.0)
    assert info.value.name == "J"
    assert set(ESTIMATORS) == {"backward-euler", "levant", "kalman", "model", "observer"}


# --- the derivative option of the multi-rate twin (Sec. 11) ------------------------------------

def _twin(derivative, noise=0.25, duration=6.0, seed=0, controller="smc-acc-pinv", **extra):
    from smcvs.study.experiment import run_experiment
    over = {"duration": duration, "vision": "exact", "centroid_noise": noise, "seed": seed,
            "derivative": derivative, **extra}
    return run_experiment("experiment-positioning", controller, overrides=over)


def test_twin_default_derivative_is_the_papers_backward_euler():
    from smcvs.study.experiment import run_experiment
    a, ra = run_experiment("experiment-positioning", "smc-acc-pinv",
                           overrides={"duration": 2.0, "vision": "exact"})
    b, rb = _twin("backward-euler", noise=0.0, duration=2.0)
    assert np.array_equal(ra.e_dot, rb.e_dot) and np.array_equal(ra.command, rb.command)


def test_twin_estimators_against_the_true_derivative_under_centroid_noise():
    # e' of the true error by central differences of the recorded e_true (static target):
    # the model-based J_s q' is far closer to it than the paper's filtered backward Euler
    errs = {}
    for name in ("backward-euler", "model", "kalman", "levant"):
        s, r = _twin(name)
        assert s["status"] == "ok"
        et, t = r.extra["e_true"], r.t
        true_rate = np.gradient(et, t, axis=0)
        sel = t > 1.0
        errs[name] = float(np.sqrt(np.mean((r.e_dot[sel] - true_rate[sel]) ** 2)))
    assert errs["model"] < 0.2 * errs["backward-euler"], errs
    assert errs["kalman"] < errs["backward-euler"], errs


def test_twin_refuses_bad_derivative_options():
    from smcvs.scenarios.experiment import experiment_from_dict, get_experiment
    base = get_experiment("experiment-positioning")
    with pytest.raises(ParameterError) as info:
        experiment_from_dict(base, {"derivative": "levant", "derivative_options": {"L": -1}})
    assert info.value.name == "L"
    with pytest.raises(ParameterError) as info:
        experiment_from_dict(base, {"derivative": "spline"})
    assert info.value.name == "derivative"
    with pytest.raises(ParameterError) as info:
        experiment_from_dict(base, {"centroid_noise": -0.1})
    assert info.value.name == "centroid_noise"


def test_servo_controller_takes_the_derivative_option():
    # smcvs servo's controller (the RSI path): 'model' gives e' = J_s q' from the joints given
    from smcvs.control.estimators import ModelBasedDerivative
    from smcvs.scenarios.servo import build_rsi_setup
    setup = build_rsi_setup("experiment-positioning", "smc-acc-pinv",
                            overrides={"derivative": "model"})
    ctrl = setup.controller
    assert isinstance(ctrl.estimator, ModelBasedDerivative)
    q = np.array(setup.q_start)
    qd = np.array([0.01, -0.02, 0.01, 0.0, 0.02, -0.01])
    ctrl.reset(q, 0.0)
    ctrl.step(q, qd, 0.0, setup.pose_source.measure(q, 0.0))
    from smcvs.vision.pbvs import FeaturePBVS
    from smcvs.spatial import inv
    feat = FeaturePBVS(ctrl.csMo @ inv(setup.pose_source.measure(q, 0.0)))
    assert np.allclose(ctrl._derivs[1], ctrl.task.jacobian(q, feature=feat) @ qd)
    paper = build_rsi_setup("experiment-positioning", "smc-acc-pinv").controller
    assert paper.estimator is None                      # the paper's backward Euler
