"""Four-marker target (smcvs.vision.markers): rendering, detection, ordering, tracking, errors."""

import math
import time

import numpy as np
import pytest

from smcvs.errors import ParameterError, SmcvsError
from smcvs.spatial import pose_to_matrix
from smcvs.vision.camera import CameraParameters
from smcvs.vision.markers import (DetectionError, DotTracker, MarkerTarget, TrackingLost,
                                  detect_dots, dot_centroids, dots_in_view, order_square,
                                  render_image)

SIM = (CameraParameters.paper_simulation(), MarkerTarget.paper_simulation())
EXP = (CameraParameters.paper_experiment(), MarkerTarget.paper_experiment())
POSES = [[0, 0, 0.5, 0, 0, 0], [0.02, -0.01, 0.5, 0.05, -0.03, 0.2],
         [0.03, 0.02, 0.55, 0.3, -0.2, 0.4]]


def test_target_points_in_paper_order():
    np.testing.assert_allclose(MarkerTarget.paper_simulation().points,  # Sec. 9.1 iv
                               [[-0.05, -0.05, 0], [0.05, -0.05, 0], [0.05, 0.05, 0],
                                [-0.05, 0.05, 0]])
    t = MarkerTarget.paper_experiment()  # Sec. 11.1 v
    assert t.side == 0.17 and math.isclose(t.dot_radius, 0.017)
    with pytest.raises(ParameterError):
        MarkerTarget(0.1, dot_radius=0.05)
    with pytest.raises(ParameterError):
        MarkerTarget(-0.1)


@pytest.mark.parametrize("setup", [SIM, EXP], ids=["sim", "exp"])
@pytest.mark.parametrize("pose", POSES)
def test_noise_free_centroids_are_the_ellipse_centres(setup, pose):
    cam, target = setup
    cMo = pose_to_matrix(pose)
    img = render_image(cam, cMo, target)
    assert img.shape == (480, 640) and img.dtype == np.uint8
    uv = order_square(detect_dots(img))
    np.testing.assert_allclose(uv, dot_centroids(cam, cMo, target), rtol=0, atol=3e-3)
    blurred = order_square(detect_dots(render_image(cam, cMo, target, blur_sigma=1.0), margin=5))
    np.testing.assert_allclose(blurred, uv, rtol=0, atol=3e-3)


def test_dot_centroid_bias():
    cam, target = EXP
    front = pose_to_matrix([0.01, 0.02, 0.5, 0, 0, 0.3])  # parallel to the image: no bias
    np.testing.assert_allclose(dot_centroids(cam, front, target),
                               cam.project_object(target.points, front), atol=1e-9)
    tilted = pose_to_matrix(POSES[2])  # tilted: the ellipse centre moves by a fraction of a px
    bias = np.abs(dot_centroids(cam, tilted, target) - cam.project_object(target.points, tilted))
    assert 0.05 < bias.max() < 0.5


def test_render_levels_noise_and_occlusion():
    cam, target = SIM
    cMo = pose_to_matrix(POSES[0])
    img = render_image(cam, cMo, target)
    assert img[0, 0] == 220 and img.min() == 30
    uv = cam.project_object(target.points, cMo).round().astype(int)
    assert all(img[v, u] == 30 for u, v in uv)
    noisy = render_image(cam, cMo, target, noise_sigma=5.0, rng=3)
    assert 4.5 < np.std(noisy[:50, :50].astype(float)) < 5.5
    np.testing.assert_array_equal(noisy, render_image(cam, cMo, target, noise_sigma=5.0, rng=3))
    occluded = render_image(cam, cMo, target, occlude=2)
    assert detect_dots(occluded).shape == (3, 2)
    u, v = uv[2]
    assert occluded[v, u] == 220


def test_detection_edge_cases():
    cam, target = SIM
    assert detect_dots(np.full((48, 64), 200, np.uint8)).shape == (0, 2)
    rng = np.random.default_rng(0)
    noise = np.clip(200 + 2 * rng.standard_normal((48, 64)), 0, 255).astype(np.uint8)
    assert detect_dots(noise).shape == (0, 2)  # no Otsu split of pure noise
    # a dot cut by the image border is dropped (its centroid would be biased)
    cut = pose_to_matrix([-0.43, 0.0, 0.8, 0, 0, 0])
    assert not dots_in_view(cam, cut, target).all()
    assert detect_dots(render_image(cam, cut, target)).shape[0] == dots_in_view(cam, cut,
                                                                                 target).sum()
    bright = render_image(cam, pose_to_matrix(POSES[1]), target, background=30, foreground=220)
    np.testing.assert_allclose(order_square(detect_dots(bright, dark=False)),
                               dot_centroids(cam, pose_to_matrix(POSES[1]), target), atol=3e-3)


def test_order_square_rule():
    base = np.array([[100, 100], [200, 100], [200, 200], [100, 200]], float)  # TL TR BR BL
    rng = np.random.default_rng(2)
    for angle in np.radians([-40, -20, 0, 15, 40]):
        c, s = math.cos(angle), math.sin(angle)
        pts = (base - 150) @ np.array([[c, s], [-s, c]]) + 150
        np.testing.assert_allclose(order_square(pts[rng.permutation(4)]), pts)


def _trapezoid_angle(t, w_nom=0.1, acc=1.0):
    """Angle of the circular target motion of Sec. 11.1 ix: 0 -> 0.1 rad/s at 1 rad/s^2."""
    t1 = w_nom / acc
    return np.where(t < t1, 0.5 * acc * t * t, 0.5 * acc * t1 * t1 + w_nom * (t - t1))


def _circle_pose(phi, spin=0.0):
    return pose_to_matrix([0.085 * math.cos(phi), 0.085 * math.sin(phi), 0.5, 0, 0, spin])


@pytest.mark.parametrize("scale", [0.5, pytest.param(1.0, marks=pytest.mark.slow)],
                         ids=["320x240", "640x480"])
def test_tracking_1000_frames_circle_noise(scale):
    """Sec. 11.1 ix motion (circle of 8.5 cm at 0.5 m, trapezoidal speed up to 0.1 rad/s,
    vision period 0.1 s: 1000 frames = 100 s, about 1.6 turns) seen by a static camera.

    The experiment camera at half resolution (320x240, same field of view, about 3 s) and, marked
    slow, at the paper's 640x480 (about 10 s); the 0.1 m target, since the 0.17 m one leaves the
    image at this distance on that circle. Pixel noise sigma = 1 grey level.
    """
    cam, target = CameraParameters.paper_experiment().scaled(scale), MarkerTarget(0.1)
    phi = _trapezoid_angle(np.arange(1000) * 0.1)
    rng = np.random.default_rng(7)
    tracker = DotTracker(shape=cam.shape)
    worst = 0.0
    start = time.perf_counter()
    for k in range(1000):
        cMo = _circle_pose(phi[k])
        img = render_image(cam, cMo, target, noise_sigma=1.0, rng=rng)
        uv = tracker.initialize(img) if k == 0 else tracker.track(img)  # raises if a dot is lost
        worst = max(worst, float(np.abs(uv - dot_centroids(cam, cMo, target)).max()))
    elapsed = time.perf_counter() - start
    assert tracker.frame == 999
    assert worst < 0.1, worst  # every dot within 0.1 px of its own true centre: no swap
    assert phi[-1] > 2 * math.pi  # more than one full turn
    print(f"1000 frames {cam.width}x{cam.height}: worst error {worst:.4f} px, {elapsed:.2f} s")


def test_render_jitter_displaces_each_dot_by_the_given_pixels():
    cam, target = CameraParameters.paper_experiment().scaled(0.5), MarkerTarget(0.1)
    cMo = _circle_pose(0.3)
    shift = np.array([[1.0, -0.5], [-1.0, 0.0], [0.3, 0.7], [0.0, -1.2]])
    uv = order_square(detect_dots(render_image(cam, cMo, target, jitter=shift)))
    np.testing.assert_allclose(uv, dot_centroids(cam, cMo, target) + shift, atol=0.02)


def test_tracking_1000_frames_with_1px_positional_noise():
    """The other reading of "pixel noise sigma = 1 px": every dot's image displaced by an
    independent N(0, 1 px^2) per axis in every frame (plus 1 grey level of image noise); the
    tracker must neither lose nor swap a dot: each one stays within 5 sigma of its own jittered
    centre, far below half the dot spacing."""
    cam, target = CameraParameters.paper_experiment().scaled(0.5), MarkerTarget(0.1)
    phi = _trapezoid_angle(np.arange(1000) * 0.1)
    rng = np.random.default_rng(11)
    tracker = DotTracker(shape=cam.shape)
    worst = 0.0
    for k in range(1000):
        cMo = _circle_pose(phi[k])
        shift = rng.normal(0.0, 1.0, (4, 2))
        img = render_image(cam, cMo, target, noise_sigma=1.0, rng=rng, jitter=shift)
        uv = tracker.initialize(img) if k == 0 else tracker.track(img)
        worst = max(worst, float(np.abs(uv - dot_centroids(cam, cMo, target) - shift).max()))
    assert tracker.frame == 999
    assert worst < 0.1, worst  # each dot measured at its own (jittered) centre: no swap


def test_tracking_keeps_identity_through_a_large_rotation():
    """The target spins by 1.4 rad about its normal: the initial ordering rule would now give
    another order, the tracker keeps each dot's identity."""
    cam, target = CameraParameters.paper_experiment().scaled(0.5), MarkerTarget(0.1)
    rng = np.random.default_rng(8)
    tracker = DotTracker()
    n = 150
    for k in range(n):
        cMo = pose_to_matrix([0.0, 0.0, 0.5, 0.1 * math.sin(k / 20), 0.0, 1.4 * k / (n - 1)])
        img = render_image(cam, cMo, target, noise_sigma=3.0, blur_sigma=0.7, rng=rng)
        uv = tracker.initialize(img) if k == 0 else tracker.track(img)
        np.testing.assert_allclose(uv, dot_centroids(cam, cMo, target), atol=0.1)
    assert np.abs(order_square(uv) - uv).max() > 10.0


def test_occluded_dot_is_reported_then_recovered():
    cam, target = CameraParameters.paper_experiment().scaled(0.5), MarkerTarget(0.1)
    tracker = DotTracker()
    tracker.initialize(render_image(cam, _circle_pose(0.0), target))
    with pytest.raises(TrackingLost) as info:
        tracker.track(render_image(cam, _circle_pose(0.01), target, occlude=2))
    err = info.value
    assert err.lost == (2,) and err.frame == 0 and isinstance(err, SmcvsError)
    assert np.isnan(err.positions[2]).all() and np.isfinite(np.delete(err.positions, 2, 0)).all()
    with pytest.raises(TrackingLost) as info:  # still hidden: reported again, never replaced
        tracker.track(render_image(cam, _circle_pose(0.02), target, occlude=[2, 3]))
    assert info.value.lost == (2, 3)
    uv = tracker.track(render_image(cam, _circle_pose(0.03), target))  # back in view
    np.testing.assert_allclose(uv, dot_centroids(cam, _circle_pose(0.03), target), atol=0.01)


def test_jump_beyond_the_gate_is_lost_not_swapped():
    cam, target = CameraParameters.paper_experiment().scaled(0.5), MarkerTarget(0.1)
    tracker = DotTracker()
    tracker.initialize(render_image(cam, _circle_pose(0.0), target))
    # an eighth of a turn in one frame: each dot lands half-way between its old place and its
    # neighbour's, farther than the gate (half the dot spacing) from both
    with pytest.raises(TrackingLost) as info:
        tracker.track(render_image(cam, pose_to_matrix([0.085, 0, 0.5, 0, 0, math.pi / 4]),
                                   target))
    assert info.value.lost == (0, 1, 2, 3)
    assert np.isnan(info.value.positions).all()


def test_initialize_with_guess():
    cam, target = SIM
    cMo = pose_to_matrix([0.0, 0.0, 0.5, 0.0, 0.0, 2.5])  # rotated: the rule does not apply
    truth = dot_centroids(cam, cMo, target)
    img = render_image(cam, cMo, target)
    guess = cam.project_object(target.points, pose_to_matrix([0.005, 0, 0.52, 0, 0, 2.4]))
    np.testing.assert_allclose(DotTracker().initialize(img, guess=guess), truth, atol=3e-3)
    assert np.abs(DotTracker().initialize(img) - truth).max() > 10


def test_bad_input():
    cam, target = SIM
    cMo = pose_to_matrix(POSES[0])
    img = render_image(cam, cMo, target)
    tracker = DotTracker()
    with pytest.raises(DetectionError, match="initialize"):
        tracker.track(img)
    for bad in (img.astype(float), np.dstack([img] * 3), img.tolist()):
        with pytest.raises(ParameterError) as info:
            tracker.initialize(bad)
        assert info.value.name == "image"
    with pytest.raises(DetectionError) as info:  # fewer than four dots
        tracker.initialize(render_image(cam, cMo, target, occlude=(0, 1)))
    assert info.value.found == 2 and info.value.expected == 4
    assert not isinstance(info.value, TrackingLost)
    tracker.initialize(img)
    with pytest.raises(ParameterError, match="shape"):
        tracker.track(img[:-1])
    with pytest.raises(ParameterError) as info:
        DotTracker(gate=0)
    assert info.value.name == "gate"
    with pytest.raises(ParameterError):
        DotTracker(n_dots=0)
    with pytest.raises(ParameterError) as info:
        render_image(cam, cMo, target, occlude=4)
    assert info.value.name == "occlude"
    with pytest.raises(ParameterError) as info:
        render_image(cam, cMo, target, noise_sigma=-1)
    assert info.value.name == "noise_sigma"
    nan_pose = cMo.copy()
    nan_pose[0, 3] = math.nan
    with pytest.raises(ParameterError) as info:
        render_image(cam, nan_pose, target)
    assert info.value.name == "cMo"
    with pytest.raises(ParameterError):
        order_square(np.zeros((3, 2)))


def test_dot_centroids_with_the_camera_in_the_target_plane_names_cMo():
    cMo = np.eye(4)
    cMo[:3, 3] = [0.1, 0.0, 0.0]  # camera centre in the plane z_O = 0
    with pytest.raises(ParameterError, match="(?s)cMo.*target plane"):
        dot_centroids(CameraParameters.paper_experiment(), cMo, MarkerTarget(0.1))
