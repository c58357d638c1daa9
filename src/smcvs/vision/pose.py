"""Pose of the four-marker target from its image: OpenCV IPPE-square, then Levenberg-Marquardt.

This is the *pose estimation* part of the computer vision algorithm of Sec. 2 (PBVS only): from
the pixel coordinates of the four dots, in model order ``O_p1..O_p4``, it returns ``cMo``, the
pose of the object frame O in the camera frame C; the PBVS feature of Sec. 8, eq. (58), is then
built from ``C*_M_C = C*_M_O @ inv(cMo)``.

Steps: ``cv2.solvePnPGeneric(..., SOLVEPNP_IPPE_SQUARE)`` (which wants the corners in its own
order, see :data:`IPPE_ORDER`) gives the two planar solutions; the one closest to a prior pose,
or with the smaller reprojection error, is refined by ``cv2.solvePnPRefineLM``. Optionally the
perspective bias of dot centroids (the image of a tilted disc is an ellipse whose centre is not
the projection of the disc centre, see :func:`~smcvs.vision.markers.dot_centroids`) is removed
by a short fixed-point iteration.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .._validate import as_matrix, as_transform
from ..errors import ParameterError, SmcvsError
from ..spatial import thetau, thetau_to_rotation, transform
from .camera import CameraParameters
from .markers import MarkerTarget, dot_centroids

__all__ = ["IPPE_ORDER", "PoseEstimationError", "estimate_pose", "pose_error"]

#: ``SOLVEPNP_IPPE_SQUARE`` wants ``(-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2)``, that is
#: ``O_p4, O_p3, O_p2, O_p1`` of Sec. 9.1 iv: the model order reversed.
IPPE_ORDER = (3, 2, 1, 0)

_LM_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-14)


class PoseEstimationError(SmcvsError, RuntimeError):
    """OpenCV could not compute a pose from the given points (degenerate configuration)."""


def estimate_pose(uv, camera: CameraParameters, target: MarkerTarget, *, guess=None,
                  refine: bool = True, centroid_correction: bool = True,
                  iterations: int = 2) -> np.ndarray:
    """Pose ``cMo`` (4x4) of the square target from the pixels of its four dots.

    Parameters
    ----------
    uv : array_like, shape (4, 2)
        Pixel coordinates of the dots in model order ``O_p1..O_p4`` (as returned by
        :class:`~smcvs.vision.markers.DotTracker`).
    camera : CameraParameters
        Intrinsics of the camera that took the image (no distortion).
    target : MarkerTarget
        Gives the side of the square and the dot radius.
    guess : ndarray, shape (4, 4), optional
        A prior pose (e.g. the previous frame's): of the two IPPE solutions the one whose
        rotation is closer to it is kept. Without it, the one with the smaller reprojection
        error.
    refine : bool, optional
        Refine with ``cv2.solvePnPRefineLM`` (minimum reprojection error), default True.
    centroid_correction : bool, optional
        Subtract the perspective bias of the dot centroids predicted at the current estimate
        (``iterations`` fixed-point steps). Right for dots measured by their centroid, as
        :func:`~smcvs.vision.markers.detect_dots` does; turn off for exact point projections.
    iterations : int, optional
        Number of bias-correction steps (2 suffice: the bias varies slowly with the pose).

    Returns
    -------
    ndarray, shape (4, 4)
        Pose ``cMo`` of the target's object frame O in the camera frame C (translation in m).

    Raises
    ------
    ParameterError
        If ``uv`` is not a finite (4, 2) array or ``guess`` is not a transform.
    PoseEstimationError
        If OpenCV finds no solution (collinear or coincident points).
    """
    uv = as_matrix("uv", uv, (4, 2))
    if guess is not None:
        guess = as_transform("guess", guess)
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) \
            or iterations < 0:
        raise ParameterError("iterations", iterations, "must be an integer >= 0")
    cMo = _solve(uv, camera, target, guess, refine)
    if centroid_correction:
        for _ in range(int(iterations)):
            bias = dot_centroids(camera, cMo, target) - camera.project_object(target.points, cMo)
            cMo = _solve(uv - bias, camera, target, cMo, refine)
    return cMo


def _solve(uv, camera, target, guess, refine) -> np.ndarray:
    obj = np.ascontiguousarray(target.points[list(IPPE_ORDER)])
    img = np.ascontiguousarray(uv[list(IPPE_ORDER)])
    K, dist = camera.K, np.zeros(5)
    try:
        n, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj, img, K, dist,
                                                    flags=cv2.SOLVEPNP_IPPE_SQUARE)
    except cv2.error as exc:
        raise PoseEstimationError(f"solvePnP (IPPE_SQUARE) failed: {exc.err}") from None
    if n < 1:
        raise PoseEstimationError("solvePnP (IPPE_SQUARE) returned no solution")
    if guess is None:
        k = int(np.argmin(np.ravel(errs)))
    else:
        k = int(np.argmin([_angle(thetau_to_rotation(np.ravel(r)), guess[:3, :3]) for r in rvecs]))
    rvec, tvec = rvecs[k].reshape(3, 1).astype(float), tvecs[k].reshape(3, 1).astype(float)
    if refine:
        rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec, criteria=_LM_CRITERIA)
    cMo = transform(thetau_to_rotation(rvec.ravel()), tvec.ravel())
    if not np.all(np.isfinite(cMo)):
        raise PoseEstimationError("solvePnP returned a non-finite pose")
    return cMo


def _angle(Ra, Rb) -> float:
    c = 0.5 * (np.trace(Ra.T @ Rb) - 1.0)
    return math.acos(min(1.0, max(-1.0, c)))


def pose_error(cMo_est, cMo_true) -> tuple[float, float]:
    """Translation error (m) and rotation error (rad) of an estimated pose.

    Returns ``(|t_est - t_true|, |theta u(R_true^T R_est)|)``: the distance between the two
    origins and the angle of the rotation that takes the true orientation to the estimated one.

    Parameters
    ----------
    cMo_est : array_like, shape (4, 4)
        Estimated pose of the object frame O in the camera frame C (e.g. from
        :func:`estimate_pose`).
    cMo_true : array_like, shape (4, 4)
        True pose of O in C.

    Returns
    -------
    dt : float
        Distance between the estimated and the true origin of O (m).
    dr : float
        Angle of ``R_true^T R_est`` (rad), in ``[0, pi]``.

    Raises
    ------
    ParameterError
        If either pose is not a homogeneous transform.
    """
    A = as_transform("cMo_est", cMo_est)
    B = as_transform("cMo_true", cMo_true)
    dt = float(np.linalg.norm(A[:3, 3] - B[:3, 3]))
    dr = float(np.linalg.norm(thetau(B[:3, :3].T @ A[:3, :3])))
    return dt, dr
