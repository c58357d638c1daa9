"""ArUco / AprilTag targets (smcvs.vision.aruco, observe, target_file): a rendered marker's
pose within 1 mm / 1 mrad through the same pose estimation as the dots, partial views rejected
with a reason, the target file."""

import numpy as np
import pytest

from smcvs.errors import ParameterError
from smcvs.spatial import pose_to_matrix
from smcvs.vision.aruco import (ARUCO_REJECT_REASONS, ArucoTarget, MarkerRejected, detect_aruco,
                                refine_corners)
from smcvs.vision.camera import CameraParameters
from smcvs.vision.markers import MarkerTarget, render_image
from smcvs.vision.observe import TargetPoseEstimator
from smcvs.vision.planar_render import render_planar
from smcvs.vision.pose import pose_error
from smcvs.vision.target_file import load_target, target_from_dict

CAM = CameraParameters.paper_experiment()
DISTORTED = CameraParameters(710.1, 709.8, 310.0, 247.0, 640, 480, (-0.25, 0.12, 0.001, -0.0005))
POSES = [[0, 0, 0.5, 0, 0, 0], [0.05, -0.03, 0.55, 0.3, -0.2, 0.4],
         [-0.02, 0.04, 0.45, -0.4, 0.3, -1.0], [0.08, 0.05, 0.6, 0.1, 0.5, 2.5]]


def _render(cam, target, cMo, **kw):
    tex, texel, origin = target.texture()
    kw.setdefault("blur_sigma", 0.7)
    return render_planar(cam, cMo, tex, texel, origin, **kw)


@pytest.mark.parametrize("dictionary", ["DICT_4X4_50", "DICT_APRILTAG_36h11"])
@pytest.mark.parametrize("cam", [CAM, DISTORTED], ids=["pinhole", "distorted"])
@pytest.mark.parametrize("p", POSES)
def test_marker_pose_within_1mm_and_1mrad_tilted_3mrad_frontal(dictionary, cam, p):
    """0.1 m marker at 0.45-0.6 m, 3 grey levels of noise, three noise draws. A frontal view
    (no tilt) fixes the rotation worst (four coplanar points with little perspective): over
    six draws its rotation error reaches 1.9 mrad, the tilted views' 0.5 mrad; translations
    stay below 0.12 mm."""
    target = ArucoTarget(0.1, 7, dictionary)
    cMo = pose_to_matrix(p)
    frontal = p[3] == 0 and p[4] == 0
    for seed in range(3):
        img = _render(cam, target, cMo, noise_sigma=3.0, rng=seed)
        est = TargetPoseEstimator(cam, target).estimate(img)
        dt, dr = pose_error(est, cMo)
        assert dt < 1e-3 and dr < (3e-3 if frontal else 1e-3), (seed, dt, dr)


def test_corners_are_in_model_order_and_sub_pixel():
    target = ArucoTarget(0.1, 3)
    cMo = pose_to_matrix(POSES[1])
    uv = detect_aruco(_render(CAM, target, cMo), target)
    np.testing.assert_allclose(uv, CAM.project_object(target.points, cMo), atol=0.05)
    # OpenCV's own sub-pixel corners are biased inwards by ~0.1-0.2 px: the edge refinement
    # is what brings them within 0.05 px
    raw = detect_aruco(_render(CAM, target, cMo), target, refine=False)
    assert np.abs(raw - CAM.project_object(target.points, cMo)).max() > 0.08
    assert np.array_equal(refine_corners(np.zeros((10, 10), np.uint8), raw[:4] * 0 + 1), raw * 0 + 1)


def test_partly_occluded_marker_is_rejected_with_a_reason():
    target = ArucoTarget(0.1, 3)
    cMo = pose_to_matrix(POSES[0])
    img = _render(CAM, target, cMo)
    uv = CAM.project_object(target.points, cMo)
    occluded = img.copy()
    # a grey bar (a cable, a hand) across the marker's middle: the square is still there, the
    # code is not
    i0, i1 = int(uv[:, 1].min()) + 25, int(uv[:, 1].min()) + 55
    occluded[i0:i1, int(uv[:, 0].min()) - 20:int(uv[:, 0].max()) + 20] = 128
    with pytest.raises(MarkerRejected) as info:
        TargetPoseEstimator(CAM, target).estimate(occluded)
    print("occluded:", info.value)
    assert info.value.reason == "undecoded"
    assert "[undecoded]" in str(info.value)
    # a corner cut off by the image edge
    shifted = pose_to_matrix([0.19, 0.0, 0.5, 0, 0, 0])
    with pytest.raises(MarkerRejected) as info:
        detect_aruco(_render(CAM, target, shifted), target)
    assert info.value.reason == "undecoded"  # OpenCV drops candidates 3 px from the edge
    # a corner 3.5 px from the edge: decoded by OpenCV, rejected here (default border 4 px)
    x = (636.0 - CAM.u0) / CAM.px * 0.5 - 0.05
    img = _render(CAM, target, pose_to_matrix([x, 0.0, 0.5, 0, 0, 0]))
    with pytest.raises(MarkerRejected) as info:
        detect_aruco(img, target)
    assert info.value.reason == "at-border"
    detect_aruco(img, target, border=2.0)  # accepted with a smaller border


def test_wrong_id_duplicate_and_empty_image():
    target = ArucoTarget(0.1, 3)
    img = _render(CAM, target, pose_to_matrix(POSES[0]))
    with pytest.raises(MarkerRejected, match=r"other ids seen: \[3\]") as info:
        detect_aruco(img, ArucoTarget(0.1, 4))
    assert info.value.reason == "not-found"
    with pytest.raises(MarkerRejected) as info:
        detect_aruco(np.full((480, 640), 200, np.uint8), target)
    assert info.value.reason == "not-found"
    left = _render(CAM, target, pose_to_matrix([-0.08, 0, 0.5, 0, 0, 0]))
    right = _render(CAM, target, pose_to_matrix([0.08, 0, 0.5, 0, 0, 0]))
    with pytest.raises(MarkerRejected) as info:
        detect_aruco(np.minimum(left, right), target)
    assert info.value.reason == "duplicate"
    assert set(ARUCO_REJECT_REASONS) == {"not-found", "undecoded", "duplicate", "at-border"}


def test_dots_through_the_same_estimator():
    target = MarkerTarget.paper_experiment()
    cMo = pose_to_matrix([0.01, -0.02, 0.5, 0.1, -0.05, 0.2])
    est = TargetPoseEstimator(CAM, target)
    for k in range(3):
        img = render_image(CAM, cMo, target, blur_sigma=1.0, noise_sigma=2.0, rng=k)
        dt, dr = pose_error(est.estimate(img), cMo)
        assert dt < 1e-3 and dr < 2e-3


@pytest.mark.parametrize("bad, name", [({"side": 0.1, "marker_id": 50}, "marker_id"),
                                       ({"side": 0.1, "dictionary": "DICT_9X9"}, "dictionary"),
                                       ({"side": -0.1}, "side")])
def test_bad_marker_parameters(bad, name):
    with pytest.raises(ParameterError, match=name):
        ArucoTarget(**bad)


def test_target_file(tmp_path):
    path = tmp_path / "target.toml"
    path.write_text('[target]\ntype = "aruco"\nside = 0.12\ndictionary = "DICT_APRILTAG_36h11"\n'
                    'id = 5\n')
    assert load_target(path) == ArucoTarget(0.12, 5, "DICT_APRILTAG_36h11")
    path.write_text('[target]\ntype = "dots"\nside = 0.17\n')
    assert load_target(path) == MarkerTarget.paper_experiment()
    with pytest.raises(ParameterError, match="target.type"):
        target_from_dict({"type": "qr", "side": 0.1})
    with pytest.raises(ParameterError, match="target.colour"):
        target_from_dict({"type": "dots", "side": 0.1, "colour": "red"})
    with pytest.raises(ParameterError, match="target.side"):
        target_from_dict({"type": "aruco"})
    path.write_text("side = 0.1\n")
    with pytest.raises(ParameterError, match="no \\[target\\]"):
        load_target(path)
