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

Fallbacks (a good view never gives an error):

* OpenCV's IPPE computes the out-of-plane components of the rotation's first two columns as
  ``sqrt(1 - r00^2 - r10^2)`` without clamping the argument. For a view where a target edge is
  parallel to the image plane (e.g. a pure tilt about the target's x axis, centred in the
  image) that argument is 0 in exact arithmetic and rounding makes it about -1e-16 about as
  often as +1e-16: then IPPE returns NaN (in about 1 of 10 inputs perturbed by 1e-11 px around
  such a view; PhotonVision met the same, PhotonVision/photonvision#874). Non-finite IPPE-square
  solutions are dropped; if none is left, OpenCV's generic planar IPPE (homography by DLT: other
  rounding), then SQPnP give the closed-form pose.
* The LM refinement is kept only when it is finite and does not raise the RMS reprojection
  error; otherwise the closed-form pose is returned unrefined.
* Only a view with no usable closed-form pose raises :class:`PoseEstimationError`, whose
  ``reason`` (one of :data:`REJECT_REASONS`) lets a caller reject the frame and count it.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .._validate import as_matrix, as_transform
from ..errors import ParameterError, SmcvsError
from ..spatial import thetau, thetau_to_rotation, transform
from .camera import CameraParameters
from .disc_centroids import disc_images
from .markers import MarkerTarget, dot_centroids

__all__ = ["IPPE_ORDER", "REJECT_REASONS", "PoseEstimationError", "estimate_pose",
           "pose_error"]

#: ``SOLVEPNP_IPPE_SQUARE`` wants ``(-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2)``, that is
#: ``O_p4, O_p3, O_p2, O_p1`` of Sec. 9.1 iv: the model order reversed.
IPPE_ORDER = (3, 2, 1, 0)

_LM_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-14)

#: Why a frame has no pose: ``'degenerate'`` (the dots do not span a quadrilateral, e.g. they
#: coincide or are collinear: IPPE-square finds no homography), ``'non-finite'`` (every
#: closed-form solver returned a non-finite pose), ``'behind-camera'`` (the only poses found put
#: the target behind the camera).
REJECT_REASONS = ("degenerate", "non-finite", "behind-camera")

#: Closed-form solvers tried in turn when the previous one gave no finite pose.
_FALLBACKS = (cv2.SOLVEPNP_IPPE, cv2.SOLVEPNP_SQPNP)


class PoseEstimationError(SmcvsError, RuntimeError):
    """No usable pose from the given points; ``reason`` says why (one of :data:`REJECT_REASONS`).

    Parameters
    ----------
    message : str
        What failed.
    reason : str
        Code of the failure, one of :data:`REJECT_REASONS`; callers that reject the frame
        count frames by it.
    """

    def __init__(self, message: str, reason: str):
        if reason not in REJECT_REASONS:
            raise ParameterError("reason", reason, f"must be one of {REJECT_REASONS}")
        self.reason = reason
        super().__init__(f"{message} [{reason}]")


def estimate_pose(uv, camera: CameraParameters, target: MarkerTarget, *, guess=None,
                  refine: bool = True, centroid_correction: bool = True,
                  iterations: int = 2, check: bool = True) -> np.ndarray:
    """Pose ``cMo`` (4x4) of the square target from the pixels of its four dots.

    Parameters
    ----------
    uv : array_like, shape (4, 2)
        Pixel coordinates of the dots in model order ``O_p1..O_p4`` (as returned by
        :class:`~smcvs.vision.markers.DotTracker`).
    camera : CameraParameters
        Intrinsics of the camera that took the image. With lens distortion, ``uv`` (measured
        in the real image) is first mapped to ideal pinhole pixels
        (:meth:`~smcvs.vision.camera.CameraParameters.undistort_pixels`); everything after
        works with the pinhole model.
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
    check : bool, optional
        Validate ``uv``, ``guess`` and ``iterations`` (default True). ``False`` is for hot loops
        that pass a finite float (4, 2) array and a transform: the steps are the same, the
        centroid bias then comes from :func:`~smcvs.vision.disc_centroids.disc_images` (equal
        to :func:`~smcvs.vision.markers.dot_centroids` to rounding, 1e-13 px).

    Returns
    -------
    ndarray, shape (4, 4)
        Pose ``cMo`` of the target's object frame O in the camera frame C (translation in m).

    Raises
    ------
    ParameterError
        If ``uv`` is not a finite (4, 2) array or ``guess`` is not a transform.
    PoseEstimationError
        If no closed-form solver gives a finite pose in front of the camera (collinear or
        coincident points); its ``reason`` is one of :data:`REJECT_REASONS`.
    """
    if check:
        uv = as_matrix("uv", uv, (4, 2))
        if guess is not None:
            guess = as_transform("guess", guess)
        if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) \
                or iterations < 0:
            raise ParameterError("iterations", iterations, "must be an integer >= 0")
    if camera.has_distortion:
        uv = camera.undistort_pixels(uv)
    cMo = _solve(uv, camera, target, guess, refine)
    if centroid_correction:
        for _ in range(int(iterations)):
            if check:
                bias = dot_centroids(camera, cMo, target) \
                    - camera.project_object(target.points, cMo)
            else:
                cP = target.points @ cMo[:3, :3].T + cMo[:3, 3]
                bias = disc_images(camera, cMo, target, check=False).centres - np.column_stack(
                    (camera.u0 + camera.px * cP[:, 0] / cP[:, 2],
                     camera.v0 + camera.py * cP[:, 1] / cP[:, 2]))
            cMo = _solve(uv - bias, camera, target, cMo, refine)
    return cMo


def _solve(uv, camera, target, guess, refine) -> np.ndarray:
    obj = np.ascontiguousarray(target.points[list(IPPE_ORDER)])
    img = np.ascontiguousarray(uv[list(IPPE_ORDER)])
    K, dist = camera.K, np.zeros(5)
    cands = _closed_form(obj, img, K, dist)
    if guess is None:
        k = int(np.argmin([_rms(obj, img, K, dist, r, t) for r, t in cands]))
    else:
        k = int(np.argmin([_angle(thetau_to_rotation(np.ravel(r)), guess[:3, :3])
                           for r, _ in cands]))
    rvec, tvec = cands[k]
    if refine:
        r_lm, t_lm = cv2.solvePnPRefineLM(obj, img, K, dist, rvec.copy(), tvec.copy(),
                                          criteria=_LM_CRITERIA)
        if _usable(r_lm, t_lm) and \
                _rms(obj, img, K, dist, r_lm, t_lm) <= _rms(obj, img, K, dist, rvec, tvec):
            rvec, tvec = r_lm, t_lm
    return transform(thetau_to_rotation(rvec.ravel()), tvec.ravel())


def _closed_form(obj, img, K, dist) -> list:
    """The finite closed-form poses ``[(rvec, tvec), ...]`` in front of the camera: IPPE-square's,
    else those of the first of :data:`_FALLBACKS` that gives one."""
    try:
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, K, dist,
                                                 flags=cv2.SOLVEPNP_IPPE_SQUARE)
    except cv2.error as exc:
        raise PoseEstimationError(f"solvePnP (IPPE_SQUARE) failed: {exc.err}",
                                  "degenerate") from None
    if n < 1:
        raise PoseEstimationError("solvePnP (IPPE_SQUARE) found no homography of the square",
                                  "degenerate")
    finite = 0
    for flag in (None, *_FALLBACKS):
        if flag is not None:
            try:
                n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, K, dist, flags=flag)
            except cv2.error:
                continue
        sols = [(np.asarray(r, float).reshape(3, 1), np.asarray(t, float).reshape(3, 1))
                for r, t in zip(rvecs[:n], tvecs[:n])]
        sols = [(r, t) for r, t in sols if np.all(np.isfinite(r)) and np.all(np.isfinite(t))]
        finite += len(sols)
        sols = [(r, t) for r, t in sols if _usable(r, t)]
        if sols:
            return sols
    if finite:
        raise PoseEstimationError("every pose found puts the target behind the camera",
                                  "behind-camera")
    raise PoseEstimationError("IPPE-square and its fallbacks (IPPE, SQPnP) returned "
                              "non-finite poses", "non-finite")


def _usable(rvec, tvec) -> bool:
    """Finite, and the target's centre in front of the camera."""
    return bool(np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec)) and tvec[2, 0] > 0.0)


def _rms(obj, img, K, dist, rvec, tvec) -> float:
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    return float(np.sqrt(np.mean((proj.reshape(-1, 2) - img) ** 2)))


def _angle(Ra, Rb) -> float:
    c = 0.5 * (np.trace(Ra.T @ Rb) - 1.0)
    return math.acos(min(1.0, max(-1.0, c)))


def pose_error(cMo_est, cMo_true, check: bool = True) -> tuple[float, float]:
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
    check : bool, optional
        Validate both poses (default True; False for a hot loop that passes transforms).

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
    A = as_transform("cMo_est", cMo_est) if check else cMo_est
    B = as_transform("cMo_true", cMo_true) if check else cMo_true
    dt = float(np.linalg.norm(A[:3, 3] - B[:3, 3]))
    dr = float(np.linalg.norm(thetau(B[:3, :3].T @ A[:3, :3])))
    return dt, dr
