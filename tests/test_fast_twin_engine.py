"""The compiled twin (:mod:`smcvs.sim.fast_twin`) against the Python multi-rate loop (the reference,
:func:`smcvs.sim.multirate.simulate_multirate`) on the ``beyond`` study's twin runs: exact dots
plus i.i.d. centroid noise, the pose by IPPE + LM, each law x estimator.

What is checked, on the same seed:

* without noise (sigma = 0: the true pose, no estimation) the runs are the reference's to
  rounding until ``sign(phi)`` first differs: ``q`` within 1e-10 rad, the commands within
  1e-9;
* with 0.25 px of noise, the pose agrees only to OpenCV's own reproducibility (about 1e-7,
  tests/test_fast_twin_pose.py), and the laws amplify it (the SMC's ``sign(phi)``): until the
  first step where ``sign(phi)`` differs between the two runs, ``q`` agrees within 1e-5 rad and
  ``e`` within 1e-5 (m, rad) (1e-3 for the implicit super-twisting law, whose band of eq. H3
  commands ``w = phi / h``: a gain of 1/h = 10 on the pose's differences, and a switch at the
  band's edge); the statuses, messages, frame counts and rejections are equal;
* the noise: the same draws (``uv - uv_true`` equal to 1e-9 px);
* ``beyond.run_metrics`` (``e_T``, ``e_R``, ``e_Ti``, ``e_Ri``, ``tv_per_s``) within 1 % on
  8 s runs, and (``slow``) over full 60 s runs and three seeds (0.1 %; 10 % and 15 % for the
  quasi-continuous and the implicit super-twisting laws, see there);
* the observer's latency compensation (eq. O3, its default) on both paths: without noise the
  ``e`` the controller sees is the true ``e`` at the control instant to second order in the
  joints' displacement (a sample one delay old without it); ``predict=False`` agrees too;
* what the compiled twin does not cover raises ``Unsupported`` (an estimator it does not know,
  e.g. one added later, included) and ``run_experiment`` then runs the reference.
"""

import numpy as np
import pytest

from smcvs.scenarios.experiment import build_experiment, experiment_from_dict, get_experiment
from smcvs.sim.fast import Unsupported
from smcvs.sim.fast_twin import simulate_twin_fast, twin_model, twin_supported
from smcvs.sim.model_errors import ModelErrors
from smcvs.sim.multirate import simulate_multirate
from smcvs.study.beyond import ESTIMATOR_NAMES, STEADY_FROM, TWIN_LAWS, run_metrics

METRICS = ("e_T", "e_R", "e_Ti", "e_Ri", "tv_per_s")


def _pair(scen, law, est, sigma, duration, seed=0, jacobian=False):
    sc = experiment_from_dict(get_experiment(scen), {
        "vision": "exact", "centroid_noise": sigma, "seed": seed, "derivative": est,
        "duration": duration})
    out = []
    for fn in (simulate_multirate, simulate_twin_fast):
        st = build_experiment(sc, law, errors=ModelErrors.from_mapping({"jacobian": 0.3})
                              if jacobian else None)
        out.append(fn(st.controller, st.task, st.q0, sc.duration, st.timing, st.vision,
                      st.errors, sc.filter_pole, qd0=st.qd0, derivative=sc.derivative,
                      derivative_options=sc.derivative_kwargs()))
    return out


def _metrics(res, scen):
    return run_metrics(res.t, res.extra["e_true"], res.command, STEADY_FROM[scen], res.e)


def _same_outcome(a, b):
    assert b.extra["engine"] == "fast"
    assert (a.status, a.reason, a.message) == (b.status, b.reason, b.message)
    assert len(a.t) == len(b.t) and a.extra["frames"] == b.extra["frames"]
    assert a.extra["rejected_frames"] == b.extra["rejected_frames"]
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.extra["sample_age"], b.extra["sample_age"])
    np.testing.assert_array_equal(a.extra["vision_t"], b.extra["vision_t"])


@pytest.mark.parametrize("est", ESTIMATOR_NAMES)
@pytest.mark.parametrize("law", TWIN_LAWS)
def test_noise_free_runs_are_the_references_to_rounding(law, est):
    """Positioning (the tracking twin starts on the goal, where ``sign(phi)`` is at rounding
    level from the first step), until the first step where ``sign(phi)`` differs."""
    a, b = _pair("experiment-positioning", law, est, 0.0, 4.0)
    _same_outcome(a, b)
    flip = np.flatnonzero((np.sign(a.phi) != np.sign(b.phi)).any(axis=1))
    n = flip[0] if flip.size else len(a.t)
    assert n > 10 or n == len(a.t)  # or no flip in a run that stops early (both alike)
    assert np.abs(a.q[:n] - b.q[:n]).max() < 1e-10
    assert np.abs(a.command[:n] - b.command[:n]).max() < 1e-9
    assert np.abs(a.extra["e_true"][:n] - b.extra["e_true"][:n]).max() < 1e-10
    assert np.abs(b.extra["pose_error"]).max() == 0.0


@pytest.mark.parametrize("est", ESTIMATOR_NAMES)
@pytest.mark.parametrize("law", TWIN_LAWS)
@pytest.mark.parametrize("scen", ["experiment-tracking", "experiment-positioning"])
def test_noisy_runs_agree_until_a_sign_flips_and_in_their_metrics(scen, law, est):
    a, b = _pair(scen, law, est, 0.25, 8.0, seed=1, jacobian=(law == "smc-acc-pinv"))
    _same_outcome(a, b)
    flip = np.flatnonzero((np.sign(a.phi) != np.sign(b.phi)).any(axis=1))
    n = flip[0] if flip.size else len(a.t)
    assert n > 10 or n == len(a.t)  # or no flip in a run that stops early (both alike)
    tol = 1e-3 if law.startswith("ista") else 1e-5  # eq. H3's band: w = phi / h inside it
    if law.startswith("sta"):  # k1 = 5 sqrt(L) (input margin): measured 1.9e-5 (tracking,
        tol = 5e-5             # backward Euler; 1e-5 held with the former sqrt(12 L))
    assert np.abs(a.q[:n] - b.q[:n]).max() < tol
    assert np.abs(a.e[:n] - b.e[:n]).max() < tol
    np.testing.assert_allclose(a.extra["uv"] - a.extra["uv_true"],
                               b.extra["uv"] - b.extra["uv_true"], atol=1e-9)
    ma, mb = _metrics(a, scen), _metrics(b, scen)
    for k in METRICS:
        assert mb[k] == pytest.approx(ma[k], rel=1e-2), k


def test_a_lost_target_stops_both_runs_alike():
    """The super-twisting law with Levant's differentiator loses the tracking target at 7.5 s
    (dots 3 and 4 leave the image): the same status, tick and message."""
    a, b = _pair("experiment-tracking", "sta-acc-pinv", "levant", 0.25, 15.0)
    _same_outcome(a, b)
    assert a.reason == "tracking-lost" and "outside the image" in a.message


def test_unsupported_runs_say_why():
    sc = experiment_from_dict(get_experiment("experiment-tracking"),
                              {"vision": "exact", "centroid_noise": 0.25, "duration": 1.0})
    st = build_experiment(sc, "smc-acc-pinv")
    args = (st.controller, st.task, st.q0, 1.0, st.timing, st.vision, st.errors, 0.4)
    assert twin_supported(*args) == (True, "")
    img = build_experiment(experiment_from_dict(sc, {"vision": "image"}), "smc-acc-pinv")
    ok, why = twin_supported(img.controller, img.task, img.q0, 1.0, img.timing, img.vision,
                             img.errors, 0.4)
    assert not ok and "'image'" in why
    cont = build_experiment(sc, "continuous-acc")
    ok, why = twin_supported(cont.controller, *args[1:])
    assert not ok and "acceleration order" in why
    ok, why = twin_supported(*args[:6], ModelErrors.from_mapping({"dh": 0.1}), 0.4)
    assert not ok and "dh" in why


def test_an_estimator_it_does_not_know_is_refused_not_replaced(monkeypatch):
    """A new estimator name (say the lead adds one): the compiled twin refuses it, and
    ``run_experiment`` runs the reference with the reason."""
    import smcvs.control.estimators as E

    class NewEstimator(E.KalmanCA):
        pass

    real = E.make_estimator
    monkeypatch.setattr(E, "make_estimator", lambda name, *a, **k: NewEstimator(
        a[0], q=1e-5, r=2e-3) if name == "kalman" else real(name, *a, **k))
    sc = experiment_from_dict(get_experiment("experiment-tracking"), {
        "vision": "exact", "centroid_noise": 0.25, "duration": 1.0, "derivative": "kalman"})
    st = build_experiment(sc, "smc-acc-pinv")
    with pytest.raises(Unsupported, match="kalman.*NewEstimator"):
        twin_model(st.controller, st.task, st.q0, 1.0, st.timing, st.vision, st.errors, 0.4,
                   derivative="kalman", derivative_options=sc.derivative_kwargs())
    from smcvs.study.experiment import run_experiment
    summary, res = run_experiment("experiment-tracking", "smc-acc-pinv", overrides={
        "vision": "exact", "centroid_noise": 0.25, "duration": 1.0, "derivative": "kalman"},
        figures=False)
    assert summary["engine"] == "reference" and "NewEstimator" in summary["engine_note"]


def test_run_experiment_picks_the_compiled_twin():
    from smcvs.study.experiment import run_experiment
    over = {"vision": "exact", "centroid_noise": 0.25, "duration": 2.0, "seed": 3,
            "derivative": "model"}
    fast, rf = run_experiment("experiment-positioning", "qc2-acc-pinv", overrides=over,
                              figures=False)
    ref, rr = run_experiment("experiment-positioning", "qc2-acc-pinv", overrides=over,
                             figures=False, engine="reference")
    assert fast["engine"] == "fast" and ref["engine"] == "reference"
    assert "engine_note" not in fast
    assert set(rf.extra) - {"engine"} == set(rr.extra) - {"engine"}
    for k in ("max_error_norm", "final_error_norm"):
        assert fast[k] == pytest.approx(ref[k], rel=1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("est", ESTIMATOR_NAMES)
@pytest.mark.parametrize("law", TWIN_LAWS)
def test_full_runs_metrics_over_seeds(law, est):
    """60 s tracking runs at 0.25 px, seeds 0-2: each metric within 0.1 % run by run (measured
    below 1e-4: benchmarks/twin_compiled_vs_reference.py), 10 % for the quasi-continuous law,
    whose steady state sits at its discontinuity ``e = e' = 0``: there the runs drift apart
    from the pose's 1e-7 (1e-6 rad at 7 s, 1e-4 at 35 s with Levant's differentiator) and
    single runs differ by up to 3 % (without the Jacobian error; 25 % with it, as much as the
    reference's own seed-to-seed spread); 15 % for the implicit super-twisting law (eq. H3's
    band, see above): the reference itself, its q(0) moved by 1e-9 rad, drifts as far (1e-4
    rad at 22 s) and its metrics by 1 %, up to 10 % measured between the engines."""
    rel = {"qc2": 0.1, "ist": 0.15}.get(law[:3], 1e-3)
    for seed in range(3):
        a, b = _pair("experiment-tracking", law, est, 0.25, 60.0, seed=seed)
        _same_outcome(a, b)
        ma, mb = _metrics(a, "experiment-tracking"), _metrics(b, "experiment-tracking")
        for k in METRICS:
            assert mb[k] == pytest.approx(ma[k], rel=rel, nan_ok=True), (seed, k)


# --- the experiment part's fast twin (Vision(mode='centroids')) --------------------------------
def _experiment_runs():
    from smcvs.study.experiment import EXPERIMENT_RUNS
    return [r for r in EXPERIMENT_RUNS if get_experiment(r[1]).vision == "image"]


@pytest.mark.parametrize("run", _experiment_runs(), ids=lambda r: r[0])
def test_the_experiment_parts_centroid_runs_agree(run):
    """Each twin run of the reproduction (``REPRODUCTION_VISION = 'centroids'``: the discs'
    centroids, the pixel noise's centroid noise, the pose with its centroid correction),
    10 s, seed 1: the same outcome and noise draws, and the summary's numbers that the claims
    read within 0.5 % (measured: 1e-5 and below, 1.2e-3 for the continuous law with the
    Jacobian error, whose backward-Euler feed-back of ``e'`` amplifies the pose's 1e-7 most)."""
    from smcvs.study.experiment import run_experiment
    label, scen, ctrl, errs, over = run
    over = {**over, "vision": "centroids", "duration": 10.0, "seed": 1}
    fast, rf = run_experiment(scen, ctrl, errors=errs, overrides=over, figures=False)
    ref, rr = run_experiment(scen, ctrl, errors=errs, overrides=over, figures=False,
                             engine="reference")
    assert fast["engine"] == "fast" and ref["engine"] == "reference"
    _same_outcome(rr, rf)
    # the first frames (the runs then drift apart by rounding: the centroids' perspective bias
    # follows the pose)
    np.testing.assert_allclose(rf.extra["uv"][:10] - rf.extra["uv_true"][:10],
                               rr.extra["uv"][:10] - rr.extra["uv_true"][:10], atol=1e-6)
    for k in ("max_error_norm", "final_error_norm", "max_abs_rotation_component",
              "steady_max_abs_translation_component", "steady_max_abs_rotation_component"):
        assert fast[k] == pytest.approx(ref[k], rel=5e-3), k
    for k in ("max_abs_translation_component", "max_abs_rotation_component"):
        assert fast["true"][k] == pytest.approx(ref["true"][k], rel=5e-3), k
    for k, v in ref["pose_estimation_error"].items():
        assert fast["pose_estimation_error"][k] == pytest.approx(v, rel=5e-3), k


def test_a_lost_blob_stops_both_centroid_runs_alike():
    """Super-twisting with Levant's differentiator, 0.25 px: dots 3 and 4 are lost at 10.1 s
    (their blobs touch the border): the same status and message."""
    from smcvs.study.experiment import run_experiment
    over = {"vision": "centroids", "duration": 15.0, "centroid_noise": 0.25,
            "derivative": "levant"}
    res = [run_experiment("experiment-tracking", "sta-acc-pinv", overrides=over,
                          figures=False, engine=e)[1] for e in ("reference", "fast")]
    _same_outcome(*res)
    assert res[0].reason == "tracking-lost" and "lost dot(s)" in res[0].message


@pytest.mark.parametrize("over, est", [
    ({"ts": 0.2, "delay": 0.2}, "levant"), ({"vision_period": 0.2, "delay": 0.3}, "levant"),
    ({"delay": 0.0}, "levant"), ({"axis_tau": 0.02}, "levant"),
    ({"derivative_options": {"order": 2, "L": 0.05}}, "levant"),
    ({"derivative_options": {"q": 1e-4, "r": 1e-3, "p0": [0.01, 0.5, 0.5]}}, "kalman"),
    ({"derivative_options": {"predict": False}}, "observer")])
def test_other_timings_and_estimator_options_agree(over, est):
    """Control and vision periods that differ, other delays, an axis lag, Levant's
    second-order differentiator, a Kalman filter's own options: the same outcome, and ``q``
    within 1e-4 rad (the super-twisting law with Levant's second order: 1e-5 measured)."""
    from smcvs.study.experiment import run_experiment
    over = {**over, "vision": "exact", "centroid_noise": 0.25, "duration": 10.0,
            "derivative": est}
    res = [run_experiment("experiment-positioning", "sta-acc-pinv", overrides=over,
                          figures=False, engine=e) for e in ("reference", "fast")]
    assert res[1][0]["engine"] == "fast"
    _same_outcome(res[0][1], res[1][1])
    assert np.abs(res[0][1].q - res[1][1].q).max() < 1e-4


@pytest.mark.parametrize("engine", ["reference", "fast"])
def test_the_predicted_observer_sees_the_current_error(engine):
    """Eq. O3 on the noise-free positioning twin (a still target, the reaching motion, the
    0.1 s delay): the controller's ``e`` is the true ``e`` of the control instant within 1e-5
    (m, rad), where the image instant's estimate is off by the motion over the delay (about
    1 mm a step); the compiled twin and the reference give the same."""
    from smcvs.study.experiment import run_experiment
    gap = {}
    for predict in (False, True):
        over = {"vision": "exact", "centroid_noise": 0.0, "derivative": "observer",
                "duration": 4.0, "derivative_options": {"predict": predict}}
        res = run_experiment("experiment-positioning", "smc-acc-pinv", overrides=over,
                             figures=False, engine=engine)[1]
        assert res.extra.get("engine", "reference") == engine
        assert np.all(res.extra["sample_age"] == pytest.approx(0.1))
        gap[predict] = np.abs(res.e - res.extra["e_true"]).max()
    assert gap[False] > 5e-4
    assert gap[True] < 1e-5
    assert gap[True] < 0.02 * gap[False]


def test_the_kernels_cache_stamp_covers_what_they_call():
    """Numba keys a cached kernel on its own file: the twin's digest must cover the pose, the
    disc centroids, the laws and the camera-task kernels it calls (a change there flushes it)."""
    from smcvs.sim import _fast_camera_tasks, _fast_discs, _fast_hosm, _fast_pose, _fast_twin
    from smcvs.sim._fast_cache import sources_digest
    for mod in (_fast_camera_tasks, _fast_discs, _fast_hosm, _fast_pose):
        assert mod in _fast_twin._MODULES
    assert _fast_twin.run_one is _fast_twin.run_twin and _fast_pose.run_one is not None
    assert len(sources_digest(_fast_twin)) == 64
