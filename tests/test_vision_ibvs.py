"""IBVS point feature (smcvs.vision.ibvs): values, interaction matrix against finite differences."""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from smcvs.errors import ParameterError
from smcvs.spatial import inv, pose_to_matrix, skew
from smcvs.vision.camera import CameraParameters, transform_points
from smcvs.vision.ibvs import FeaturePoints
from smcvs.vision.markers import MarkerTarget


def _twist_matrix(xi):
    T = np.zeros((4, 4))
    T[:3, :3] = skew(xi[3:])
    T[:3, 3] = xi[:3]
    return T


def _feature_after_camera_motion(cP, xi, dt):
    """Feature of still points after the camera moved with twist xi (in C) for dt."""
    cMc2 = expm(_twist_matrix(xi) * dt)  # new camera frame in the old one
    return FeaturePoints.from_points(transform_points(inv(cMc2), cP)).s


def test_values_and_shapes():
    f = FeaturePoints([0.1, -0.2], [0.3, 0.0], [0.5, 2.0])
    np.testing.assert_array_equal(f.s, [0.1, 0.3, -0.2, 0.0])
    L = f.interaction()
    assert L.shape == (4, 6)
    x, y, Z = 0.1, 0.3, 0.5
    np.testing.assert_allclose(L[:2], [[-1 / Z, 0, x / Z, x * y, -(1 + x * x), y],
                                       [0, -1 / Z, y / Z, 1 + y * y, -x * y, -x]])
    np.testing.assert_allclose(f.error([0.0, 0.0, 0.0, 0.0]), f.s)
    np.testing.assert_allclose(f.error(f), 0.0)


@pytest.mark.parametrize("seed", range(5))
def test_interaction_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    target = MarkerTarget.paper_experiment()
    cMo = pose_to_matrix([*rng.uniform(-0.1, 0.1, 2), rng.uniform(0.4, 0.8),
                          *rng.uniform(-0.4, 0.4, 3)])
    cP = transform_points(cMo, target.points)
    L = FeaturePoints.from_points(cP).interaction()
    h = 1e-6
    for k in range(6):  # one camera velocity component at a time, then a mixed twist
        xi = np.eye(6)[k]
        ds = (_feature_after_camera_motion(cP, xi, h) - _feature_after_camera_motion(cP, xi, -h))
        np.testing.assert_allclose(ds / (2 * h), L @ xi, rtol=0, atol=1e-7)
    xi = rng.normal(size=6)
    ds = _feature_after_camera_motion(cP, xi, h) - _feature_after_camera_motion(cP, xi, -h)
    np.testing.assert_allclose(ds / (2 * h), L @ xi, rtol=0, atol=1e-7)


def test_constructors_agree():
    cam = CameraParameters.paper_experiment()
    target = MarkerTarget.paper_simulation()
    cMo = pose_to_matrix([0.02, -0.01, 0.5, 0.1, -0.05, 0.3])
    f1 = FeaturePoints.from_pose(target.points, cMo)
    Z = transform_points(cMo, target.points)[:, 2]
    f2 = FeaturePoints.from_pixels(cam.project_object(target.points, cMo), cam, Z)
    np.testing.assert_allclose(f1.s, f2.s, atol=1e-12)
    np.testing.assert_allclose(f1.interaction(), f2.interaction(), atol=1e-10)
    assert f1.n_points == 4 and f1.s.shape == (8,)


def test_bad_input():
    with pytest.raises(ParameterError) as info:
        FeaturePoints([0.1], [0.1], [0.0])
    assert info.value.name == "Z"
    with pytest.raises(ParameterError):
        FeaturePoints([0.1], [0.1], [-1.0])
    with pytest.raises(ParameterError) as info:
        FeaturePoints([0.1, math.nan], [0.1, 0.2], [1.0, 1.0])
    assert info.value.name == "x"
    with pytest.raises(ParameterError) as info:
        FeaturePoints([0.1, 0.2], [0.1], [1.0, 1.0])
    assert info.value.name == "y"
    with pytest.raises(ParameterError):
        FeaturePoints([], [], [])
    f = FeaturePoints([0.1, 0.2], [0.1, 0.0], [1.0, 1.0])
    with pytest.raises(ParameterError) as info:
        f.error([0.0, 0.0])
    assert info.value.name == "s_ref"
    with pytest.raises(ParameterError, match="in front"):
        FeaturePoints.from_points([[0.0, 0.0, -0.5]])


def test_camera_task_feature_needs_intrinsics_with_pixels():
    from smcvs.robot import KukaKR6R900
    from smcvs.sim.camera_tasks import EyeInHandIBVS
    from smcvs.sim.targets import StaticTarget

    pts = MarkerTarget(0.17).points
    task = EyeInHandIBVS(KukaKR6R900(), np.eye(4), StaticTarget(np.eye(4)),
                         pose_to_matrix([0, 0, 0.5, 0, 0, 0]), pts)
    cMo = pose_to_matrix([0.01, 0, 0.5, 0, 0, 0])
    assert task.feature(cMo).s.shape == (8,)
    with pytest.raises(ParameterError, match="camera"):
        task.feature(cMo, uv=np.zeros((4, 2)))
