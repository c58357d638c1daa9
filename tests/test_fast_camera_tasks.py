"""The compiled path of the exact-vision multi-rate runs (:mod:`smcvs.sim.fast_multirate`)
against the Python reference (:mod:`smcvs.sim.camera_tasks`, :mod:`smcvs.sim.multirate`).

* the compiled feature, error, ``L_s``-based ``J_s`` and ``J_s' q'`` equal the Python task
  classes' at random joint states (1e-10), and ``J_s`` is the finite-difference derivative of
  the error along the joints (the exact vision's feature is a function of ``q``);
* whole 1.5 s runs (the reproduction's quick length) of the IBVS and eye-to-hand scenarios,
  five laws: the trajectories agree to 1e-7 of their range (q' and the command 1e-5) up to the
  first step where ``sign(phi)`` differs (rounding differences flip a sign once ``phi`` is at
  rounding level; none does within 1.5 s), and the claim metrics (max / final ``||e||``, the
  ``phi`` band) within 3 %; same statuses, lengths and ``extra`` fields; at the full 30 s
  (``slow``) the claim metrics within 5 %;
* a run that stops (joint speed; dots outside the image) stops at the same step with the same
  status and message;
* the Jacobi SVD of ``J_s`` against LAPACK's singular values and pseudoinverse;
* what the compiled path does not cover falls back (``multirate_supported`` gives the reason)
  and ``run_experiment`` records the engine that ran (``'fast'`` for the two exact-vision
  scenarios of the reproduction, ``'reference'`` with an ``engine_note`` otherwise).
"""

import numpy as np
import pytest

from smcvs.scenarios.experiment import build_experiment, experiment_from_dict, get_experiment
from smcvs.sim import _fast_camera_tasks as K
from smcvs.sim.fast_multirate import (multirate_model, multirate_supported,
                                     simulate_multirate_fast)
from smcvs.sim.model_errors import ModelErrors
from smcvs.sim.multirate import simulate_multirate
from smcvs.spatial import jacobian_rate
from smcvs.study.experiment import EXPERIMENT_RUNS, QUICK_OVERRIDES, _one, run_experiment

SCENARIOS = ("ibvs-positioning", "eye-to-hand-positioning")


def _args(name, ctrl="smc-acc-pinv", **over):
    sc = experiment_from_dict(get_experiment(name), over)
    s = build_experiment(sc, ctrl)
    args = (s.controller, s.task, s.q0, sc.duration, s.timing, s.vision, s.errors,
            sc.filter_pole)
    return s, args, dict(qd0=s.qd0, derivative=sc.derivative,
                         derivative_options=sc.derivative_kwargs())


def _states(q0, n=12, seed=3):
    """Random joint states within 0.15 rad of q(0) (every dot stays in front of the camera)."""
    rng = np.random.default_rng(seed)
    return [q0 + rng.uniform(-0.15, 0.15, 6) for _ in range(n)]


@pytest.mark.parametrize("name", SCENARIOS + ("experiment-positioning",))
def test_feature_error_jacobian_match_the_task_classes(name):
    over = {"vision": "exact", "server_period": 1e-3, "ts": 1e-3, "vision_period": 1e-3,
            "delay": 0.0, "filter_pole": 0.0} if name == "experiment-positioning" else {}
    s, args, kw = _args(name, **over)
    model = multirate_model(*args, **kw)
    task = s.task
    jac = task.model(ModelErrors())
    for q in _states(s.q0):
        cMo, fMe, J0, fm = K.poses(model.ip, q, model.dh, model.mats)
        assert np.allclose(cMo, task.cMo(q, 0.0), rtol=0, atol=1e-12)
        assert np.allclose(fm, task.moving_pose(q), rtol=0, atol=1e-12)
        feat = task.feature(task.cMo(q, 0.0))
        e, aux, code = K.feature(model.ip, cMo, model.points_task, model.sref, model.mats)
        assert code == K.ST_OK
        np.testing.assert_allclose(e, task.error(feat), rtol=0, atol=1e-10)
        L = K.interaction(model.ip, aux)
        np.testing.assert_allclose(L, feat.interaction(), rtol=0, atol=1e-10)
        J = K.task_jacobian(model.ip, q, L, model.dh, model.mats, model.six)
        J_ref = jac(q, feat)
        np.testing.assert_allclose(J, J_ref, rtol=0, atol=1e-10)
        qd = np.random.default_rng(1).standard_normal(6)
        jdq = K.jacobian_rate(model.ip, model.fp, q, qd, L, model.dh, model.mats, model.six)
        np.testing.assert_allclose(jdq, jacobian_rate(lambda x: jac(x, feat), q, qd),
                                   rtol=0, atol=1e-8)
        # J_s is de/dq: central differences of the compiled error along each joint
        h = 1e-6
        fd = np.empty_like(J)
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = h
            ep = K.feature(model.ip, K.poses(model.ip, q + dq, model.dh, model.mats)[0],
                           model.points_task, model.sref, model.mats)[0]
            em = K.feature(model.ip, K.poses(model.ip, q - dq, model.dh, model.mats)[0],
                           model.points_task, model.sref, model.mats)[0]
            fd[:, j] = (ep - em) / (2 * h)
        np.testing.assert_allclose(fd, J, rtol=0, atol=1e-7 * max(1.0, np.abs(J).max()))


def test_projection_matches_the_vision_thread():
    from smcvs.sim.vision_thread import _project
    s, args, kw = _args("ibvs-positioning")
    model = multirate_model(*args, **kw)
    for q in _states(s.q0, n=5):
        cMo = s.task.cMo(q, 0.0)
        uv = np.zeros((4, 2))
        code = K.project(model.fp, model.points_vis, cMo, uv)
        ref = _project(s.vision.camera, s.vision.markers.points, cMo)
        np.testing.assert_allclose(uv, ref, rtol=0, atol=1e-9)
        assert (code == K.ST_OK) == bool(np.all(s.vision.camera.contains(ref)))


def _first_flip(a, b):
    flip = np.flatnonzero((np.sign(a.phi) != np.sign(b.phi)).any(axis=1))
    return int(flip[0]) if len(flip) else len(a.t)


@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("ctrl", ["smc-acc-pinv", "smc-jerk-pinv", "smc-vel-transpose",
                                  "continuous-vel", "continuous-acc"])
def test_whole_runs_agree_with_the_reference_loop(name, ctrl):
    s, args, kw = _args(name, ctrl, duration=QUICK_OVERRIDES[name]["duration"])
    assert multirate_supported(*args, **kw) == (True, "")
    f = simulate_multirate_fast(*args, **kw)
    r = simulate_multirate(*args, **kw)
    assert (f.status, f.reason, f.message) == (r.status, r.reason, r.message)
    assert f.extra["engine"] == "fast"
    assert len(f.t) == len(r.t)  # 1500, or a stop at the same step (ibvs smc-vel-transpose)
    np.testing.assert_array_equal(f.t, r.t)
    k = _first_flip(f, r)
    # relative to the signal's range; measured up to 2e-10 (q, IBVS smc-acc-pinv: J_s has a
    # condition number ~1500 and the 8 features chatter from the start), 4e-7 (q', command)
    for key, tol in (("q", 1e-7), ("camera", 1e-7), ("e", 1e-7), ("qd", 1e-5),
                     ("command", 1e-5)):
        a, b = getattr(f, key), getattr(r, key)
        np.testing.assert_allclose(a[:k], b[:k], rtol=0, atol=tol * np.abs(b).max(),
                                   err_msg=key)
    np.testing.assert_allclose(f.target, r.target, rtol=0, atol=1e-15)
    for key in r.extra:
        if isinstance(r.extra[key], np.ndarray):
            assert f.extra[key].shape == r.extra[key].shape, key
        else:
            assert f.extra[key] == r.extra[key], key
    np.testing.assert_allclose(f.extra["uv"][:k], r.extra["uv"][:k], rtol=0, atol=1e-5)
    en_f, en_r = np.linalg.norm(f.e, axis=1), np.linalg.norm(r.e, axis=1)
    q = len(f.t) // 4
    band = lambda x: np.abs(x.phi[-q:]).max()
    for a, b in ((en_f.max(), en_r.max()), (en_f[-1], en_r[-1]), (band(f), band(r))):
        assert abs(a - b) <= 0.03 * abs(b)


def test_a_stop_matches_the_reference():
    # u+ far too large for the 1 kHz velocity law: a joint exceeds twice its speed limit
    s, args, kw = _args("ibvs-positioning", "smc-vel-pinv", duration=0.2, u_plus=50.0)
    f = simulate_multirate_fast(*args, **kw)
    r = simulate_multirate(*args, **kw)
    assert r.reason == "joint-speed"
    assert (f.status, f.reason, f.message) == (r.status, r.reason, r.message)
    assert len(f.t) == len(r.t) and f.extra["frames"] == r.extra["frames"]


@pytest.mark.parametrize("over, why", [
    ({"vision": "centroids"}, "vision mode"), ({"delay": 1e-3}, "delay"),
    ({"filter_pole": 0.4}, "IIR filter"), ({"derivative": "levant"}, "derivative")])
def test_unsupported_runs_fall_back_with_the_reason(over, why):
    _, args, kw = _args("ibvs-positioning", **over)
    ok, reason = multirate_supported(*args, **kw)
    assert not ok and why in reason


def test_the_reproduction_records_the_compiled_engine():
    for label, scen, ctrl, errs, over in EXPERIMENT_RUNS:
        if scen in SCENARIOS:
            over = {**over, **QUICK_OVERRIDES[scen]}
            _, _, summary, _ = _one((label, 0, scen, ctrl, errs, over, None))
            assert summary["engine"] == "fast", label
            assert "engine_note" not in summary
    summary, _ = run_experiment("ibvs-positioning", "smc-acc-pinv",
                                overrides={"duration": 0.05}, engine="reference")
    assert summary["engine"] == "reference" and "engine_note" not in summary
    summary, _ = run_experiment("experiment-positioning", "smc-acc-pinv",
                                overrides={"duration": 0.3, "vision": "centroids"})
    assert summary["engine"] == "fast"  # the compiled twin (smcvs.sim.fast_twin)
    summary, _ = run_experiment("experiment-positioning", "smc-acc-pinv",
                                overrides={"duration": 0.3, "vision": "image"})
    assert summary["engine"] == "reference"
    assert "vision mode 'image'" in summary["engine_note"]


@pytest.mark.parametrize("m", [6, 8])
def test_jacobi_svd_and_pseudoinverse_match_lapack(m):
    rng = np.random.default_rng(m)
    for k in range(20):
        J = rng.standard_normal((m, 6)) @ np.diag(np.logspace(0, -3 * (k % 4), 6))
        V0 = np.linalg.qr(rng.standard_normal((6, 6)))[0] if k % 2 else np.eye(6)
        W, S, V = K.svd_jacobi(J, V0)
        S_ref = np.linalg.svd(J, compute_uv=False)
        np.testing.assert_allclose(np.sort(S)[::-1], S_ref, rtol=0, atol=1e-14 * S_ref[0])
        P = np.linalg.pinv(J)  # both to rounding times the condition number
        tol = 100 * np.finfo(float).eps * (S_ref[0] / S_ref[-1]) * np.abs(P).max()
        np.testing.assert_allclose(K.pinv_from_jacobi(W, S, V), P, rtol=0, atol=tol)


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_full_length_claim_metrics_agree(name):
    # 30 s: the SMC's phi reaches rounding level and the two paths pick other signs; the
    # claim metrics stay (measured: final ||e|| within 0.9 %, the phi band within 3.7 %)
    f, _ = run_experiment(name, "smc-acc-pinv", figures=False)
    r, _ = run_experiment(name, "smc-acc-pinv", figures=False, engine="reference")
    assert (f["engine"], r["engine"], f["status"], r["status"]) == ("fast", "reference", "ok", "ok")
    for key in ("max_error_norm", "final_error_norm", "phi_band"):
        assert abs(f[key] - r[key]) <= 0.05 * abs(r[key]), key
    assert f["final_error_norm"] / f["initial_error_norm"] < 1e-2


@pytest.mark.parametrize("name", SCENARIOS)
def test_a_lost_dot_stops_as_the_reference(name):
    # a 200 x 200 image: dots outside it at the first capture (no control row, one frame)
    s, args, kw = _args(name, duration=0.5, camera=(640.0, 480.0, 100.0, 100.0, 200, 200))
    f = simulate_multirate_fast(*args, **kw)
    r = simulate_multirate(*args, **kw)
    assert r.status == "tracking-lost" and r.extra["frames"] == 1
    assert (f.status, f.reason, f.message) == (r.status, r.reason, r.message)
    assert len(f.t) == len(r.t) and f.extra["frames"] == r.extra["frames"]
    assert f.extra["uv"].shape == r.extra["uv"].shape
