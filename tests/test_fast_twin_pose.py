"""The compiled pose of the noisy twin (``smcvs.sim._fast_pose``) against OpenCV's path
(:func:`smcvs.vision.pose.estimate_pose`, the reference), on random noisy views at the twin's
geometry (the Sec. 11 camera, the 0.17 m square at about 0.5 m, 0.1-2 px of centroid noise).

* The closed form (IPPE, ``refine=False``): the same pose to 1e-10 m / rad and so the same choice
  of the two IPPE solutions (a wrong choice would differ by the whole ambiguity, 1e-2 rad and
  more), with the guess of the twin (the true pose) and with a guess 0.05 rad away.
* The refined pose (LM): OpenCV 5's ``LevMarq`` uses a geodesic acceleration whose finite
  difference divides rounding errors by ``hGeo^2 = 1e-8``: the reference itself moves by
  4e-8 (median) and 3e-7 (max) when its image points move by 1e-13 px (measured with a NumPy
  copy of its loop). The compiled LM follows the same schedule; it agrees with OpenCV to that
  level: median below 1e-7, max below 2e-6 m / 2e-5 rad -- four orders below the pose noise
  itself (5e-3 rad at 0.25 px).
* The error cases: a degenerate quadrilateral (coincident or collinear dots) is the
  reference's ``'degenerate'`` rejection; views where IPPE-square gives no usable pose (NaN
  within 1e-5 px of an edge-parallel view) ask for the reference's fallbacks
  (``POSE_FALLBACK``).
"""

import numpy as np
import pytest

from smcvs.scenarios.experiment import build_experiment, experiment_from_dict, get_experiment
from smcvs.sim import _fast_pose as FP
from smcvs.spatial import thetau_to_rotation, transform
from smcvs.vision.pose import IPPE_ORDER, PoseEstimationError, estimate_pose, pose_error


@pytest.fixture(scope="module")
def geometry():
    sc = experiment_from_dict(get_experiment("experiment-tracking"), {"vision": "exact"})
    st = build_experiment(sc, "smc-acc-pinv")
    cam, mk = st.vision.camera, st.vision.markers
    obj = np.ascontiguousarray(mk.points[list(IPPE_ORDER)])
    half = 0.5 * float(np.hypot(*(obj[1, :2] - obj[0, :2])))
    camv = np.array([cam.px, cam.py, cam.u0, cam.v0])
    return cam, mk, obj, half, camv, st.task.cMo(st.q0, 0.0)


def _views(geometry, n, seed=1):
    cam, mk, obj, half, camv, cMo0 = geometry
    rng = np.random.default_rng(seed)
    for k in range(n):
        cMo = transform(thetau_to_rotation(rng.normal(0, 0.15, 3)) @ cMo0[:3, :3],
                        cMo0[:3, 3] + rng.normal(0, 0.05, 3))
        cP = mk.points @ cMo[:3, :3].T + cMo[:3, 3]
        uv = np.column_stack((cam.u0 + cam.px * cP[:, 0] / cP[:, 2],
                              cam.v0 + cam.py * cP[:, 1] / cP[:, 2]))
        uv = uv + (0.1, 0.25, 0.5, 1.0, 2.0)[k % 5] * rng.standard_normal((4, 2))
        guess = cMo if k % 2 else transform(
            thetau_to_rotation(rng.normal(0, 0.05, 3)) @ cMo[:3, :3], cMo[:3, 3])
        yield uv, guess


def _compiled(geometry, uv, guess, refine=True):
    _, _, obj, half, camv, _ = geometry
    out = np.empty((4, 4))
    status = FP.estimate_square(np.ascontiguousarray(uv), obj, camv, half, guess, True, refine,
                                out)
    return status, out


def test_closed_form_is_opencv_ippe_and_the_same_choice(geometry):
    cam, mk = geometry[:2]
    worst = 0.0
    for uv, guess in _views(geometry, 1000):
        ref = estimate_pose(uv, cam, mk, guess=guess, refine=False, centroid_correction=False)
        status, out = _compiled(geometry, uv, guess, refine=False)
        assert status == FP.POSE_OK
        worst = max(worst, *pose_error(out, ref))
    assert worst < 1e-10


def test_refined_pose_agrees_with_opencv_to_its_own_reproducibility(geometry):
    cam, mk = geometry[:2]
    dt, dr = [], []
    for uv, guess in _views(geometry, 1500, seed=2):
        ref = estimate_pose(uv, cam, mk, guess=guess, centroid_correction=False)
        status, out = _compiled(geometry, uv, guess)
        assert status == FP.POSE_OK
        e = pose_error(out, ref)
        dt.append(e[0])
        dr.append(e[1])
    assert np.median(dt) < 1e-7 and np.median(dr) < 1e-6
    assert max(dt) < 2e-6 and max(dr) < 2e-5


def test_lm_reaches_the_refined_minimum_from_the_closed_form(geometry):
    """The LM lowers the reprojection error, as the reference's acceptance test asks."""
    _, _, obj, half, camv, _ = geometry
    for uv, guess in _views(geometry, 200, seed=3):
        _, closed = _compiled(geometry, uv, guess, refine=False)
        _, refined = _compiled(geometry, uv, guess)
        img = np.ascontiguousarray(uv[list(IPPE_ORDER)])
        p = lambda M: np.concatenate((FP_rvec(M), M[:3, 3]))
        assert FP.rms_px(obj, img, camv, p(refined)) <= FP.rms_px(obj, img, camv, p(closed))


def FP_rvec(M):
    v = np.empty(3)
    FP.rot2vec(np.ascontiguousarray(M[:3, :3]), v)
    return v


@pytest.mark.parametrize("case", ["coincident", "collinear"])
def test_degenerate_views_are_the_references_degenerate_rejection(geometry, case):
    cam, mk, *_ , cMo0 = geometry
    if case == "coincident":
        uv = np.full((4, 2), 300.0)
    else:
        uv = np.column_stack((np.linspace(200, 400, 4), np.linspace(100, 300, 4)))
    with pytest.raises(PoseEstimationError) as err:
        estimate_pose(uv, cam, mk, guess=cMo0, centroid_correction=False)
    assert err.value.reason == "degenerate"
    assert _compiled(geometry, uv, cMo0)[0] == FP.POSE_DEGENERATE


def test_points_behind_the_camera_are_seen_as_their_mirror_image(geometry):
    """The image of a target behind the camera is that of its mirror image in front: both
    paths find that pose."""
    cam, mk, *_, cMo0 = geometry
    cMo = cMo0.copy()
    cMo[:3, 3] *= -1.0
    cMo[:3, :3] = np.diag([1.0, -1.0, -1.0]) @ cMo0[:3, :3]
    cP = mk.points @ cMo[:3, :3].T + cMo[:3, 3]
    uv = np.column_stack((cam.u0 + cam.px * cP[:, 0] / cP[:, 2],
                          cam.v0 + cam.py * cP[:, 1] / cP[:, 2]))
    status, out = _compiled(geometry, uv, cMo0)
    assert status == FP.POSE_OK and out[2, 3] > 0.0
    ref = estimate_pose(uv, cam, mk, guess=cMo0, centroid_correction=False)
    assert max(pose_error(out, ref)) < 1e-6


def test_edge_parallel_views_give_the_reference_or_ask_for_it(geometry):
    """Within 1e-5 px of a view where a target edge is parallel to the image plane (a tilt
    about the target's x axis, centred), IPPE's ``sqrt(1 - r00^2 - r10^2)`` is of a rounding
    error: OpenCV's and the compiled closed form may be NaN (each with its own rounding;
    measured: the compiled one within 1e-7 px always, OpenCV's within 1e-5 px now and then).
    The compiled pose then says ``POSE_FALLBACK`` (the caller runs the reference, which tries
    its fallback solvers); otherwise it is the reference's pose. Noisy frames (0.1 px and more)
    are 1e-4 and more away from such a view."""
    cam, mk, *_ = geometry
    cMo = transform(thetau_to_rotation([0.3, 0.0, 0.0]), [0.0, 0.0, 0.5])
    cP = mk.points @ cMo[:3, :3].T + cMo[:3, 3]
    uv0 = np.column_stack((cam.u0 + cam.px * cP[:, 0] / cP[:, 2],
                           cam.v0 + cam.py * cP[:, 1] / cP[:, 2]))
    rng = np.random.default_rng(0)
    seen = set()
    for eps in (1e-11, 1e-7, 1e-5, 1e-3):
        for _ in range(100):
            uv = uv0 + eps * rng.standard_normal((4, 2))
            status, out = _compiled(geometry, uv, cMo)
            seen.add(status)
            if status == FP.POSE_OK:
                ref = estimate_pose(uv, cam, mk, guess=cMo, centroid_correction=False)
                assert max(pose_error(out, ref)) < 1e-6
            else:
                assert status == FP.POSE_FALLBACK
    assert seen == {FP.POSE_OK, FP.POSE_FALLBACK}


# --- the compiled disc centroids (smcvs.sim._fast_discs) ------------------------------------------
def test_compiled_disc_images_and_centroid_noise_are_the_references(geometry):
    """``disc_images`` (centres and half-extents to 1e-9 px, areas to 1e-9 relative: an adjugate
    inverse against NumPy's LU), and the centroid noise that the pixel noise gives
    (``centroid_covariance``, Cholesky-applied to the same normals) to 1e-9 px, over random
    views; a disc behind the camera refused by both."""
    from smcvs.sim import _fast_discs as FD
    from smcvs.vision.disc_centroids import centroid_covariance, disc_images
    from smcvs.vision.markers import DetectionError
    cam, mk, *_, cMo0 = geometry
    camv = np.array([cam.px, cam.py, cam.u0, cam.v0])
    wh = np.array([float(cam.width), float(cam.height)])
    rng = np.random.default_rng(5)
    for k in range(300):
        cMo = transform(thetau_to_rotation(rng.normal(0, 0.2, 3)) @ cMo0[:3, :3],
                        cMo0[:3, 3] + rng.normal(0, 0.05, 3))
        ref = disc_images(cam, cMo, mk)
        c, h, a = np.empty((4, 2)), np.empty((4, 2)), np.empty(4)
        assert FD.disc_images(camv, cMo, mk.points, mk.dot_radius, c, h, a) == FD.D_OK
        np.testing.assert_allclose(c, ref.centres, rtol=0, atol=1e-9)
        np.testing.assert_allclose(h, ref.half_extent, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a, ref.area, rtol=1e-9)
        z, zc = rng.standard_normal((4, 2)), rng.standard_normal((4, 2))
        uv, lost = np.empty((4, 2)), np.zeros(4, dtype=bool)
        st = FD.centroids(camv, wh, cMo, mk.points, mk.dot_radius, 5.0, 190.0, 5, 0.25, z, zc,
                          uv, lost)
        box = ref.blob_boxes()
        ref_lost = ((box[:, 0] <= 0) | (box[:, 2] <= 0) | (box[:, 1] >= cam.width - 1)
                    | (box[:, 3] >= cam.height - 1) | (ref.area < 8))
        assert (st == FD.D_LOST) == bool(ref_lost.any())
        if st == FD.D_OK:
            cov = centroid_covariance(ref, cam, 5.0, margin=5)
            l00 = np.sqrt(cov[:, 0, 0])
            l10 = cov[:, 1, 0] / np.where(l00 > 0.0, l00, 1.0)
            l11 = np.sqrt(np.maximum(cov[:, 1, 1] - l10 * l10, 0.0))
            want = ref.centres + np.column_stack((l00 * z[:, 0], l10 * z[:, 0] + l11 * z[:, 1]))
            np.testing.assert_allclose(uv, want + 0.25 * zc, rtol=0, atol=1e-9)
    behind = cMo0.copy()
    behind[2, 3] = -0.5
    with pytest.raises(DetectionError):
        disc_images(cam, behind, mk)
    c, h, a = np.empty((4, 2)), np.empty((4, 2)), np.empty(4)
    assert FD.disc_images(camv, behind, mk.points, mk.dot_radius, c, h, a) == FD.D_BEHIND


def test_without_a_guess_the_smaller_reprojection_error_is_kept(geometry):
    """The reference's ``guess=None`` (the fast twin's first frame): of the two IPPE poses the
    one of the smaller RMS pixel error; the compiled choice is the same (closed form to 1e-10)."""
    cam, mk = geometry[:2]
    for uv, guess in _views(geometry, 300, seed=7):
        ref = estimate_pose(uv, cam, mk, refine=False, centroid_correction=False)
        _, _, obj, half, camv, _ = geometry
        out = np.empty((4, 4))
        assert FP.estimate_square(np.ascontiguousarray(uv), obj, camv, half, np.eye(4), False,
                                  False, out) == FP.POSE_OK
        assert max(pose_error(out, ref)) < 1e-10


def test_the_centroid_corrected_pose_is_the_references(geometry):
    """``estimate_pose`` with its two centroid-correction steps (the fast twin's pose, from the
    discs' centroids plus noise) against the compiled ``measure_pose``: within the LM's
    reproducibility (max 2e-6 m / 2e-5 rad)."""
    from smcvs.scenarios.experiment import build_experiment, experiment_from_dict, get_experiment
    from smcvs.sim import _fast_twin as K
    from smcvs.sim.fast_twin import twin_model
    from smcvs.vision.disc_centroids import disc_images
    sc = experiment_from_dict(get_experiment("experiment-positioning"), {"vision": "centroids"})
    st = build_experiment(sc, "smc-acc-pinv")
    model = twin_model(st.controller, st.task, st.q0, 1.0, st.timing, st.vision, st.errors, 0.4)
    cam, mk, *_, cMo0 = geometry
    rng = np.random.default_rng(11)
    worst = 0.0
    for k in range(300):
        cMo = transform(thetau_to_rotation(rng.normal(0, 0.1, 3)) @ cMo0[:3, :3],
                        cMo0[:3, 3] + rng.normal(0, 0.03, 3))
        uv = disc_images(cam, cMo, mk).centres + 0.3 * rng.standard_normal((4, 2))
        guess = None if k % 3 == 0 else cMo
        ref = estimate_pose(uv, cam, mk, guess=guess, check=False)
        out = np.empty((4, 4))
        status = K.measure_pose(model.ip, model.fp, model.points, model.obj, uv,
                                np.eye(4) if guess is None else guess, guess is not None, out)
        assert status == FP.POSE_OK
        worst = max(worst, *pose_error(out, ref))
    assert worst < 2e-5
