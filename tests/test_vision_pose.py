"""Pose estimation (smcvs.vision.pose): IPPE-square + LM from rendered images, accuracy, errors,
the fallbacks when OpenCV's IPPE or LM gives a non-finite or worse pose, a grid of views."""

import math

import cv2
import numpy as np
import pytest

from smcvs.errors import ParameterError
from smcvs.spatial import inv, pose_to_matrix, rotx, roty, rotz, transform
from smcvs.vision import pose as pose_module
from smcvs.vision.camera import CameraParameters
from smcvs.vision.markers import (MarkerTarget, detect_dots, dot_centroids, dots_in_view,
                                  order_square, render_image)
from smcvs.vision.pose import (IPPE_ORDER, REJECT_REASONS, PoseEstimationError, estimate_pose,
                               pose_error)

SETUPS = {"sim": (CameraParameters.paper_simulation(), MarkerTarget.paper_simulation()),
          "exp": (CameraParameters.paper_experiment(), MarkerTarget.paper_experiment())}
#: Poses near the paper's working distance: C*_M_O of Sec. 10.1 iii / 11.1 ix, then offset,
#: tilted and rotated ones (all four dots in view for both setups).
POSES = [[0, 0, 0.5, 0, 0, 0], [0.02, -0.01, 0.5, 0.05, -0.03, 0.2],
         [0.03, 0.02, 0.55, 0.3, -0.2, 0.4], [-0.02, 0.0, 0.5, -0.2, 0.25, -0.5],
         [0.0, 0.0, 0.6, 0.35, 0.0, 0.0]]
#: The experiment's initial feature s(0) of Sec. 11.1 viii read as C*_M_C, with C*_M_O above:
#: in view of the simulation camera only (two 0.17 m-target dots fall off the image edge).
S0_POSE = inv(pose_to_matrix([0.111, 0.006, 0.045, -0.049, -0.012, 0.014])) @ pose_to_matrix(
    [0, 0, 0.5, 0, 0, 0])


def _cases():
    for name, (cam, target) in SETUPS.items():
        for p in POSES:
            yield pytest.param(cam, target, pose_to_matrix(p), id=f"{name}-{p}")
    yield pytest.param(*SETUPS["sim"], S0_POSE, id="sim-s0")


@pytest.mark.parametrize("cam, target, cMo", list(_cases()))
def test_pose_from_noise_free_images_within_1mm_1mrad(cam, target, cMo):
    assert dots_in_view(cam, cMo, target, margin=3).all()
    uv = order_square(detect_dots(render_image(cam, cMo, target)))
    dt, dr = pose_error(estimate_pose(uv, cam, target), cMo)
    assert dt < 1e-3 and dr < 1e-3, (dt, dr)
    # in fact far better: 0.1 mm and 0.1 mrad
    assert dt < 1e-4 and dr < 1e-4, (dt, dr)


def test_exact_projections_give_the_exact_pose():
    cam, target = SETUPS["exp"]
    for p in POSES:
        cMo = pose_to_matrix(p)
        uv = cam.project_object(target.points, cMo)
        dt, dr = pose_error(estimate_pose(uv, cam, target, centroid_correction=False), cMo)
        assert dt < 1e-9 and dr < 1e-9


def test_centroid_correction_removes_the_perspective_bias():
    cam, target = SETUPS["exp"]
    cMo = pose_to_matrix(POSES[2])
    uv = order_square(detect_dots(render_image(cam, cMo, target)))
    raw = pose_error(estimate_pose(uv, cam, target, centroid_correction=False), cMo)
    corrected = pose_error(estimate_pose(uv, cam, target), cMo)
    assert corrected[0] < 0.2 * raw[0] and corrected[1] < 0.2 * raw[1]


def test_ippe_order_and_guess():
    assert IPPE_ORDER == (3, 2, 1, 0)
    cam, target = SETUPS["sim"]
    s = target.side / 2
    np.testing.assert_allclose(target.points[list(IPPE_ORDER)],  # OpenCV's required order
                               [[-s, s, 0], [s, s, 0], [s, -s, 0], [-s, -s, 0]])
    cMo = pose_to_matrix(POSES[3])
    uv = cam.project_object(target.points, cMo)
    M = estimate_pose(uv, cam, target, guess=cMo @ pose_to_matrix([0, 0, 0, 0.05, 0, 0]),
                      refine=False, centroid_correction=False)
    assert max(pose_error(M, cMo)) < 1e-9


def test_pose_error():
    A = pose_to_matrix([0.1, 0.2, 0.5, 0.1, 0.2, 0.3])
    B = A.copy()
    B[:3, :3] = B[:3, :3] @ rotx(0.01)
    B[:3, 3] += [0.003, -0.004, 0.0]
    dt, dr = pose_error(B, A)
    assert math.isclose(dt, 0.005, abs_tol=1e-15) and math.isclose(dr, 0.01, abs_tol=1e-12)
    assert pose_error(A, A) == (0.0, 0.0)


def test_bad_input():
    cam, target = SETUPS["sim"]
    uv = cam.project_object(target.points, pose_to_matrix(POSES[0]))
    with pytest.raises(ParameterError) as info:  # fewer than four dots
        estimate_pose(uv[:3], cam, target)
    assert info.value.name == "uv"
    bad = uv.copy()
    bad[1, 0] = math.nan
    with pytest.raises(ParameterError, match="finite"):
        estimate_pose(bad, cam, target)
    with pytest.raises(ParameterError) as info:
        estimate_pose(uv, cam, target, guess=np.ones((4, 4)))
    assert info.value.name == "guess"
    with pytest.raises(PoseEstimationError) as info:  # coincident dots
        estimate_pose(np.full((4, 2), 100.0), cam, target)
    assert info.value.reason == "degenerate"
    with pytest.raises(PoseEstimationError) as info:  # collinear dots: no homography either
        estimate_pose(100.0 + 50.0 * np.arange(4.0)[:, None] * [1.0, 1.0], cam, target)
    assert info.value.reason == "degenerate"
    with pytest.raises(ParameterError):
        estimate_pose(uv, cam, target, iterations=-1)
    with pytest.raises(ParameterError):
        PoseEstimationError("x", "nope")  # reason codes are a closed set


# --- the grid of views: distances 0.3..1.2 m, the target out to the edge of the field of view,
# plane tilts up to 1 rad, in-plane rotations over the whole turn

#: (distance along the line of sight, m), (fraction of the half field of view in u, in v),
#: (tilt axis, angle), in-plane rotation about the target's normal (rad)
DISTANCES = (0.3, 0.5, 0.8, 1.2)
DIRECTIONS = ((0, 0), (0.6, 0), (0, 0.6), (0.6, 0.6), (-0.85, 0), (0, -0.85), (0.85, 0.85),
              (0.95, 0), (0, 0.95))
TILTS = ((rotx, 0.0), (rotx, 0.35), (roty, 0.35), (rotx, 0.7), (roty, -0.7), (rotx, 1.0))
SPINS = (0.0, 0.3, math.pi / 2, 2.0, math.pi)


def _view(cam, d, fu, fv, tilt, psi):
    """``cMo``: the target's centre at distance ``d`` seen at fractions ``fu, fv`` of the half
    field of view, its plane tilted by ``tilt = (axis, angle)`` and turned by ``psi``."""
    a = fu * math.atan2(cam.width / 2, cam.px)
    b = fv * math.atan2(cam.height / 2, cam.py)
    los = np.array([math.tan(a), math.tan(b), 1.0])
    axis, angle = tilt
    return transform(axis(angle) @ rotz(psi), d * los / np.linalg.norm(los))


def _grid(cam, target, distances=DISTANCES, directions=DIRECTIONS, tilts=TILTS, spins=SPINS):
    """The views of the grid whose four dots are wholly in the image (3 px margin)."""
    views = [_view(cam, d, fu, fv, tilt, psi) for d in distances for fu, fv in directions
             for tilt in tilts for psi in spins]
    return [cMo for cMo in views if dots_in_view(cam, cMo, target, margin=3).all()]


@pytest.mark.parametrize("setup", ["sim", "exp"])
def test_every_view_of_the_grid_from_exact_projections(setup):
    cam, target = SETUPS[setup]
    views = _grid(cam, target)
    assert len(views) > 200  # the grid is not filtered away
    # it reaches the edge of the field of view: views with a dot less than 15 px from the border
    assert sum(not dots_in_view(cam, cMo, target, margin=15).all() for cMo in views) > 10
    worst = 0.0
    for cMo in views:
        uv = cam.project_object(target.points, cMo)
        worst = max(worst, *pose_error(estimate_pose(uv, cam, target, centroid_correction=False),
                                       cMo))
    assert worst < 1e-9, worst


#: (setup, distance (m), rotation error bound (rad)); the translation bound is 1 mm throughout
RENDERED = [("sim", 0.3, 1e-3), ("sim", 0.6, 1e-3), ("sim", 1.2, 3e-3),
            ("exp", 0.6, 1e-3), ("exp", 1.2, 1e-3)]


@pytest.mark.parametrize("setup, d, dr_max", RENDERED)
def test_every_view_of_the_grid_from_rendered_images(setup, d, dr_max):
    """Noise-free rendered images over a coarser grid at distance ``d``: the pose within 1 mm and
    ``dr_max``. The dots are labelled by the nearest true centre (the tracker's guess), so that
    in-plane turns beyond the 45 deg of :func:`order_square`'s rule are tested too.

    The error comes from the rendering's area sampling of small dots and grows fast with the
    distance; measured worst here: simulation target (0.1 m) 0.016 / 0.089 / 1.2 mrad at
    0.3 / 0.6 / 1.2 m (53 px wide at 1.2 m, hence 3 mrad there), 0.17 mm at most; experiment
    target (0.17 m) 0.04 mrad and 0.02 mm at most (at 0.3 m it fills the image: no view)."""
    cam, target = SETUPS[setup]
    views = _grid(cam, target, distances=(d,),
                  directions=((0, 0), (0.6, 0.6), (-0.85, 0), (0, -0.85), (0.9, 0)),
                  tilts=((rotx, 0.0), (rotx, 0.35), (roty, -0.7), (rotx, 1.0)),
                  spins=(0.3, math.pi / 2 + 0.2))
    assert len(views) >= 8
    for cMo in views:
        found = detect_dots(render_image(cam, cMo, target))
        truth = dot_centroids(cam, cMo, target)
        label = [int(np.argmin(np.linalg.norm(found - c, axis=1))) for c in truth]
        assert sorted(label) == [0, 1, 2, 3]
        dt, dr = pose_error(estimate_pose(found[label], cam, target), cMo)
        assert dt < 1e-3 and dr < dr_max, (dt, dr, cMo)


@pytest.mark.parametrize("tilt", [(rotx, 0.35), (roty, 0.3), (rotx, -0.6)])
@pytest.mark.parametrize("psi", [0.0, math.pi / 2])
def test_views_with_an_edge_parallel_to_the_image_never_fail(tilt, psi):
    """A pure tilt about a target axis, centred in the image: OpenCV's IPPE takes the square root
    of ``1 - r00^2 - r10^2``, 0 in exact arithmetic here, and returns NaN when rounding makes it
    negative (about 1 in 10 inputs moved by 1e-11 px). 200 such rounding draws, on any CPU:
    never an error, and the pose exact to 1e-9."""
    cam, target = SETUPS["exp"]
    cMo = _view(cam, 0.6, 0.0, 0.0, tilt, psi)
    uv = cam.project_object(target.points, cMo)
    rng = np.random.default_rng(7)
    for _ in range(200):
        drawn = uv + 1e-11 * rng.standard_normal(uv.shape)
        M = estimate_pose(drawn, cam, target, centroid_correction=False)
        assert max(pose_error(M, cMo)) < 1e-9


def _nan_solver(flags_to_break):
    real = cv2.solvePnPGeneric

    def solver(obj, img, K, dist, flags):
        n, rvecs, tvecs, errs = real(obj, img, K, dist, flags=flags)
        if flags in flags_to_break:
            rvecs = tuple(np.full_like(r, np.nan) for r in rvecs)
        return n, rvecs, tvecs, errs
    return solver


def test_a_non_finite_ippe_square_pose_falls_back_to_ippe_then_sqpnp(monkeypatch):
    cam, target = SETUPS["exp"]
    cMo = pose_to_matrix(POSES[2])
    uv = cam.project_object(target.points, cMo)
    kinds = [cv2.SOLVEPNP_IPPE_SQUARE], [cv2.SOLVEPNP_IPPE_SQUARE, cv2.SOLVEPNP_IPPE]
    for broken in kinds:
        monkeypatch.setattr(cv2, "solvePnPGeneric", _nan_solver(broken))
        for refine in (True, False):
            M = estimate_pose(uv, cam, target, refine=refine, centroid_correction=False)
            assert max(pose_error(M, cMo)) < 1e-9
    monkeypatch.setattr(cv2, "solvePnPGeneric", _nan_solver(
        [cv2.SOLVEPNP_IPPE_SQUARE, cv2.SOLVEPNP_IPPE, cv2.SOLVEPNP_SQPNP]))
    with pytest.raises(PoseEstimationError) as info:
        estimate_pose(uv, cam, target, centroid_correction=False)
    assert info.value.reason == "non-finite"


def test_a_diverged_or_worse_refinement_keeps_the_closed_form_pose(monkeypatch):
    cam, target = SETUPS["exp"]
    cMo = pose_to_matrix(POSES[1])
    uv = cam.project_object(target.points, cMo)
    unrefined = estimate_pose(uv, cam, target, refine=False, centroid_correction=False)

    def diverged(obj, img, K, dist, rvec, tvec, criteria):
        return np.full((3, 1), np.nan), tvec

    def worse(obj, img, K, dist, rvec, tvec, criteria):
        return rvec + 0.01, tvec

    for bad in (diverged, worse):
        monkeypatch.setattr(cv2, "solvePnPRefineLM", bad)
        M = estimate_pose(uv, cam, target, centroid_correction=False)
        assert np.array_equal(M, unrefined)
        assert max(pose_error(M, cMo)) < 1e-9


def test_a_pose_behind_the_camera_is_rejected_with_its_reason(monkeypatch):
    cam, target = SETUPS["exp"]
    uv = cam.project_object(target.points, pose_to_matrix(POSES[0]))
    real = cv2.solvePnPGeneric

    def mirrored(obj, img, K, dist, flags):
        n, rvecs, tvecs, errs = real(obj, img, K, dist, flags=flags)
        return n, rvecs, tuple(-t for t in tvecs), errs
    monkeypatch.setattr(cv2, "solvePnPGeneric", mirrored)
    with pytest.raises(PoseEstimationError) as info:
        estimate_pose(uv, cam, target)
    assert info.value.reason == "behind-camera"
    assert set(REJECT_REASONS) == {"degenerate", "non-finite", "behind-camera"}
    assert pose_module.REJECT_REASONS is REJECT_REASONS



# --- the multi-rate twin rejects a frame without a pose and counts it

def _twin(monkeypatch, fail_frames, duration=1.5):
    """The experiment's twin (rendered images) with the pose estimate failing on the frames
    ``fail_frames`` (0-based), each with a reason code."""
    from smcvs.scenarios.experiment import build_experiment, experiment_from_dict, get_experiment
    from smcvs.sim import multirate, vision_thread
    real, calls = estimate_pose, []

    def flaky(*args, **kw):
        calls.append(len(calls))
        if calls[-1] in fail_frames:
            raise PoseEstimationError("injected", fail_frames[calls[-1]])
        return real(*args, **kw)
    monkeypatch.setattr(vision_thread, "estimate_pose", flaky)  # the vision thread's call
    sc = experiment_from_dict(get_experiment("experiment-positioning"), {"duration": duration})
    st = build_experiment(sc, "smc-acc-pinv")
    return multirate.simulate_multirate(st.controller, st.task, st.q0, sc.duration, st.timing,
                                        st.vision, st.errors, sc.filter_pole, qd0=st.qd0)


def test_the_twin_rejects_frames_without_a_pose_and_counts_them(monkeypatch):
    from smcvs.sim.multirate import MAX_REJECTED_IN_A_ROW
    r = _twin(monkeypatch, {3: "non-finite", 4: "non-finite", 9: "behind-camera"})
    x = r.extra
    assert r.status == "ok"
    assert x["rejected_frames"] == {"degenerate": 0, "non-finite": 2, "behind-camera": 1}
    assert x["frames"] == len(x["vision_t"]) + 3  # captured = used + rejected
    # the control kept the latest sample meanwhile: two frames lost, its age grew by two periods
    vp = x["vision_t"][1] - x["vision_t"][0]
    assert x["sample_age"].max() == pytest.approx(x["sample_age"].min() + 2 * vp)
    # more rejected frames in a row than MAX_REJECTED_IN_A_ROW: the tracking is lost
    run = dict.fromkeys(range(5, 6 + MAX_REJECTED_IN_A_ROW), "degenerate")
    r = _twin(monkeypatch, run)
    assert r.status == "tracking-lost" and "in a row without a pose" in r.message
    assert r.extra["rejected_frames"]["degenerate"] == MAX_REJECTED_IN_A_ROW + 1
