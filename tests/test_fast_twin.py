"""The fast Sec. 11 twin (``Vision(mode='centroids')``) against the image path it replaces.

The image path renders every frame, finds the dots and takes their intensity centroids; the
fast twin takes each dot's centroid from its projected disc (the ellipse's area centroid,
:mod:`smcvs.vision.disc_centroids`) plus the centroid noise the pixel noise would cause. The
checks, each against the image path on the same poses and scenarios:

* the noise-free rendered centroid equals the analytic one to 0.005 px (measured 0.002 px:
  anti-aliasing and uint8 rounding), far below the centroid noise of 0.03-0.04 px that the
  5-grey-level pixel noise gives and the 0.1-1 px of the ``centroid_noise`` option;
* the predicted centroid noise is the one measured on rendered images (std within 12 %);
* the pose from the fast twin's centroids has the image path's noise (std within 25 %);
* the claims' metrics of short runs agree over an 8-seed ensemble (the pose-noise means within
  10 %, the run maxima within the image path's own seed-to-seed spread);
* the batched server ticks of :meth:`MultirateLoop.run` give the tick-by-tick loop's floats.
"""

import dataclasses

import numpy as np
import pytest

from smcvs.scenarios.experiment import build_experiment, experiment_from_dict, get_experiment
from smcvs.sim.multirate import MultirateLoop, Vision, VisionPipeline
from smcvs.spatial import pose_to_matrix, thetau
from smcvs.study.experiment import REPRODUCTION_VISION, run_experiment
from smcvs.vision.disc_centroids import centroid_covariance, disc_images
from smcvs.vision.markers import DotTracker, MarkerTarget, TrackingLost, dot_centroids, render_image
from smcvs.vision.pose import estimate_pose, pose_error


def _setup(name="experiment-tracking", ctrl="smc-acc-pinv", **over):
    sc = experiment_from_dict(get_experiment(name), over)
    return sc, build_experiment(sc, ctrl)


def _tilted_pose():
    """The positioning experiment's first view (tilted target, dots near the left border)."""
    _, st = _setup("experiment-positioning")
    return st, st.task.cMo(st.q0, 0.0)


# --- the centroid of a projected disc ------------------------------------------------------------
def test_disc_centres_are_the_ellipse_centres_not_the_projected_centres():
    st, cMo = _tilted_pose()
    cam, mk = st.vision.camera, st.vision.markers
    d = disc_images(cam, cMo, mk)
    np.testing.assert_allclose(d.centres, dot_centroids(cam, cMo, mk), atol=1e-9)
    bias = np.abs(d.centres - cam.project_object(mk.points, cMo)).max()
    assert 1e-3 < bias < 0.1  # the perspective bias: there, and small


def test_noise_free_rendered_centroid_equals_the_analytic_one():
    for st, cMo in (_tilted_pose(), (_setup()[1], None)):
        cMo = st.task.cMo(st.q0, 0.0) if cMo is None else cMo
        cam, mk = st.vision.camera, st.vision.markers
        d = disc_images(cam, cMo, mk)
        img = render_image(cam, cMo, mk, blur_sigma=1.0, noise_sigma=0.0)
        uv = DotTracker(4, margin=5).initialize(img, guess=d.centres)
        assert np.abs(uv - d.centres).max() < 5e-3  # px; measured 0.0019 and 0.0018
        # the area: the rendered dot's total contrast over 190 grey levels
        i, j = np.round(d.centres[0, 1]).astype(int), np.round(d.centres[0, 0]).astype(int)
        patch = 220.0 - img[max(0, i - 15):i + 16, max(0, j - 15):j + 16].astype(float)
        assert patch.sum() / 190.0 == pytest.approx(d.area[0], rel=5e-3)


def test_predicted_centroid_noise_is_the_rendered_images():
    st, cMo = _tilted_pose()
    cam, mk = st.vision.camera, st.vision.markers
    d = disc_images(cam, cMo, mk)
    tracker = DotTracker(4, margin=5)
    tracker.initialize(render_image(cam, cMo, mk, blur_sigma=1.0), guess=d.centres)
    rng = np.random.default_rng(7)
    err = np.array([tracker.track(render_image(cam, cMo, mk, blur_sigma=1.0, noise_sigma=5.0,
                                               rng=rng)) - d.centres for _ in range(250)])
    cov = centroid_covariance(d, cam, 5.0)
    pred = np.sqrt(np.stack((cov[:, 0, 0], cov[:, 1, 1]), axis=1))
    meas = err.std(axis=0)
    assert 0.02 < pred.min() and pred.max() < 0.05  # px: the 5-grey-level noise's centroid noise
    np.testing.assert_allclose(meas.mean(), pred.mean(), rtol=0.06)  # over the 8 coordinates
    np.testing.assert_allclose(meas, pred, rtol=0.15)  # each (SE of a std of 250: 4.5 %)
    assert np.abs(err.mean(axis=0)).max() < 0.012  # unbiased (SE 0.002 px)
    assert centroid_covariance(d, cam, 0.0).max() == 0.0


def test_disc_behind_the_camera_is_a_detection_error():
    mk = MarkerTarget(0.17, 0.004)
    st, _ = _tilted_pose()
    cMo = pose_to_matrix((0.0, 0.0, 0.001, 0.0, 0.3, 0.0))  # the target crosses the camera plane
    with pytest.raises(Exception) as exc:
        disc_images(st.vision.camera, cMo, mk)
    assert type(exc.value).__name__ in ("DetectionError", "ParameterError")


# --- the pose from the centroids -----------------------------------------------------------------
def test_unchecked_pose_estimate_equals_the_checked_one():
    st, cMo = _tilted_pose()
    cam, mk = st.vision.camera, st.vision.markers
    uv = dot_centroids(cam, cMo, mk) + np.random.default_rng(1).normal(0.0, 0.05, (4, 2))
    a = estimate_pose(uv, cam, mk, guess=cMo)
    b = estimate_pose(uv, cam, mk, guess=cMo, check=False)
    np.testing.assert_allclose(a, b, atol=1e-9)
    assert pose_error(a, cMo, check=False) == pose_error(a, cMo)


@pytest.mark.parametrize("name", ["experiment-tracking", "experiment-positioning"])
def test_pose_noise_of_the_fast_twin_is_the_image_paths(name):
    _, st = _setup(name)
    cMo = st.task.cMo(st.q0, 0.0)
    stds = {}
    for mode in ("image", "centroids"):
        pipe = VisionPipeline(dataclasses.replace(st.vision, mode=mode, seed=3))
        err = []
        for _ in range(150):
            _, est = pipe.observe(cMo)
            err.append(np.concatenate((est[:3, 3] - cMo[:3, 3],
                                       thetau(cMo[:3, :3].T @ est[:3, :3]))))
        err = np.array(err)
        stds[mode] = err.std(axis=0)
        assert np.abs(err.mean(axis=0)).max() < 0.3 * stds[mode].max()
    # per axis (m, rad): SE of a std of 150 samples is 6 %
    np.testing.assert_allclose(stds["centroids"], stds["image"], rtol=0.25)


def test_centroids_mode_loses_a_dot_at_the_border_as_the_tracker_does():
    st, cMo = _tilted_pose()
    shifted = cMo.copy()
    shifted[0, 3] -= 0.0075  # about 10 px left: the left dots touch the border
    pipe = VisionPipeline(dataclasses.replace(st.vision, mode="centroids"))
    pipe.observe(cMo)
    with pytest.raises(TrackingLost) as exc:
        pipe.observe(shifted)
    assert set(exc.value.lost) <= {0, 3} and exc.value.lost


def test_vision_mode_is_validated():
    st, _ = _tilted_pose()
    with pytest.raises(Exception, match="vision"):
        Vision(st.vision.camera, st.vision.markers, mode="pixels")


# --- runs: the fast twin against the image twin --------------------------------------------------
def _metrics(mode, name, ctrl, seeds, **over):
    out = []
    for seed in seeds:
        s, r = run_experiment(name, ctrl, overrides=dict(over, vision=mode, seed=seed),
                              figures=False)
        assert s["status"] == "ok"
        out.append([s["max_abs_translation_component"], s["max_abs_rotation_component"],
                    s["true"]["max_abs_translation_component"],
                    s["pose_estimation_error"]["translation_mean"],
                    s["pose_estimation_error"]["rotation_mean"], s["phi_band"]])
    return np.array(out)


@pytest.mark.parametrize("ctrl", ["smc-acc-pinv", "continuous-vel"])
def test_tracking_metrics_of_the_fast_twin_are_the_image_twins(ctrl):
    """8 seeds of the quick tracking run (3 s), as the quick reproduction's ensemble: the
    pose-noise means within 10 %; max |e_T,i| (measured and true) and the band of phi within
    the committed reference's default tolerance, 25 %. The max |e_R,i| of the continuous law
    is noise-dominated (a tail statistic of 29 noisy samples): the image path's own 8-seed
    medians spread from 1.78 to 2.23 mrad over four groups of seeds, so it is compared on 32
    seeds in the slow test below."""
    a = _metrics("image", "experiment-tracking", ctrl, range(8), duration=3.0)
    b = _metrics("centroids", "experiment-tracking", ctrl, range(8), duration=3.0)
    ma, mb = np.median(a, axis=0), np.median(b, axis=0)
    np.testing.assert_allclose(mb[3:5], ma[3:5], rtol=0.10)  # pose error (m, rad)
    np.testing.assert_allclose(mb[[0, 2, 5]], ma[[0, 2, 5]], rtol=0.25)


@pytest.mark.slow
def test_noise_dominated_maxima_agree_on_a_larger_ensemble():
    """32 seeds: the continuous law's max |e_R,i| (measured 2.09 mrad image, 2.30 fast)."""
    a = _metrics("image", "experiment-tracking", "continuous-vel", range(32), duration=3.0)
    b = _metrics("centroids", "experiment-tracking", "continuous-vel", range(32), duration=3.0)
    np.testing.assert_allclose(np.median(b, axis=0), np.median(a, axis=0), rtol=0.15)


def test_noise_free_fast_twin_is_the_image_twin_to_the_rendering_error():
    """Without pixel noise the image path's only measurement error is the renderer's (0.002
    px): its pose error is 1.7 um and 27 urad (the fast twin's: 0), 3 % of the pose
    noise of the noisy runs (50 um, 1 mrad); the run maxima agree to that error (< 50 um,
    50 urad; measured 9 um and 30 urad)."""
    a = _metrics("image", "experiment-positioning", "continuous-vel", [0], duration=3.0,
                 noise_sigma=0.0)[0]
    b = _metrics("centroids", "experiment-positioning", "continuous-vel", [0], duration=3.0,
                 noise_sigma=0.0)[0]
    np.testing.assert_allclose(b[:3], a[:3], rtol=0.0, atol=5e-5)
    assert a[3] < 5e-6 and a[4] < 1e-4  # m, rad: the renderer's pose error
    assert b[3] < 1e-9 and b[4] < 1e-9  # exact centroids, exact pose


def test_reproduction_uses_the_fast_twin(tmp_path):
    assert REPRODUCTION_VISION == "centroids"
    import json

    from smcvs.study.experiment import reproduce_experiments
    reproduce_experiments(tmp_path, quick=True, workers=2, log=lambda m: None, members=1)
    runs = json.loads((tmp_path / "experiment_summaries.json").read_text())["runs"]
    modes = {label: s["image"]["mode"] for label, s in runs.items()}
    assert modes["experiment-tracking/smc-acc-pinv"] == "centroids"
    assert modes["experiment-positioning/smc-acc-pinv-noise-free"] == "centroids"
    assert modes["ibvs-positioning/smc-acc-pinv"] == "exact"  # exact runs keep their mode
    with pytest.raises(Exception, match="vision"):
        reproduce_experiments(tmp_path, quick=True, vision="exact")


# --- batched server ticks ------------------------------------------------------------------------
def _loop(sc, st, **kw):
    return MultirateLoop(st.controller, st.task, st.q0, sc.duration, st.timing, st.vision,
                         st.errors, sc.filter_pole, qd0=st.qd0, **kw)


@pytest.mark.parametrize("ctrl, over", [
    ("smc-acc-pinv", {"vision": "centroids"}),
    ("continuous-vel", {"vision": "exact", "axis_tau": 0.01, "delay": 0.05}),
    ("smc-jerk-pinv", {"vision": "centroids", "vision_period": 0.04}),
    ("smc-acc-pinv", {"vision": "image", "duration": 1.0}),
])
def test_batched_server_ticks_give_the_tick_by_tick_floats(ctrl, over):
    sc, st = _setup(duration=over.pop("duration", 2.0), **over)
    a = _loop(sc, st).run()
    sc, st = _setup(duration=sc.duration, **over)
    loop = _loop(sc, st)
    while loop.status == "running":
        loop.step()
    b = loop.result()
    assert a.status == b.status == "ok"
    for key in ("t", "q", "qd", "qdd", "e", "e_dot", "phi", "command"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    assert np.array_equal(a.extra["q_c"], b.extra["q_c"])


def test_batched_server_ticks_stop_where_the_tick_by_tick_loop_stops():
    loops = []
    for batched in (True, False):
        sc, st = _setup("experiment-positioning", duration=3.0, vision="centroids")
        loop = _loop(sc, st, speed_factor=0.002)
        if batched:
            loop.run()
        else:
            while loop.status == "running":
                loop.step()
        loops.append(loop)
    a, b = (lp.result() for lp in loops)
    assert a.reason == b.reason == "joint-speed" and a.message == b.message
    assert loops[0].k == loops[1].k and loops[0].k % 25 != 0  # inside a batch of ticks
    assert np.array_equal(loops[0].q, loops[1].q) and np.array_equal(a.q, b.q)
