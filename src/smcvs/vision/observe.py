"""From a camera image to the target's pose ``cMo``: detection, then the pose of Sec. 2.

:class:`TargetPoseEstimator` is the vision step of a real (or virtual) camera, for either target:

* the paper's four dots (:class:`~smcvs.vision.markers.MarkerTarget`): a
  :class:`~smcvs.vision.markers.DotTracker` initialised on the first image (four dots ordered by
  :func:`~smcvs.vision.markers.order_square`, or matched to a guess), tracked afterwards; the
  pose with the dot-centroid correction;
* an ArUco / AprilTag marker (:class:`~smcvs.vision.aruco.ArucoTarget`): the corners detected in
  every image (the marker's id fixes their order: no tracking), the pose without it.

In both cases :func:`~smcvs.vision.pose.estimate_pose` undistorts the points with the camera's
distortion and starts from the previous pose. A frame without a pose raises a
:class:`~smcvs.vision.markers.DetectionError` (``TrackingLost``, ``MarkerRejected``) or a
:class:`~smcvs.vision.pose.PoseEstimationError`, each with its reason; nothing is guessed.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from .aruco import ArucoTarget, detect_aruco
from .camera import CameraParameters
from .markers import DotTracker, MarkerTarget
from .pose import estimate_pose

__all__ = ["TargetPoseEstimator"]


class TargetPoseEstimator:
    """``estimate(image) -> cMo`` for a dot target or a fiducial marker.

    Parameters
    ----------
    camera : CameraParameters
        Intrinsics and distortion of the camera.
    target : MarkerTarget or ArucoTarget
        What the camera looks at.
    blur_sigma : float, optional
        Expected image blur (pixels), sets the dot tracker's centroid margin
        (``ceil(3 sigma) + 2``, as the twin's pipeline); default 1.

    Attributes
    ----------
    last_uv : ndarray (4, 2) or None
        The image points of the last successful estimate (measured pixels).
    """

    def __init__(self, camera: CameraParameters, target, blur_sigma: float = 1.0):
        if not isinstance(camera, CameraParameters):
            raise ParameterError("camera", camera, "must be a CameraParameters")
        if not isinstance(target, (MarkerTarget, ArucoTarget)):
            raise ParameterError("target", target, "must be a MarkerTarget or an ArucoTarget")
        self.camera, self.target = camera, target
        if isinstance(target, ArucoTarget):
            self._detector = target.detector()
            self.tracker = None
        else:
            self.tracker = DotTracker(4, margin=int(math.ceil(3 * float(blur_sigma))) + 2)
        self._cMo = None
        self.last_uv = None

    def reset(self):
        """Forget the previous pose (and the dots' track): the next image starts afresh."""
        self._cMo = None
        if self.tracker is not None:
            self.tracker = DotTracker(4, **self.tracker.detect_options)

    def set_prior(self, cMo) -> None:
        """Use ``cMo`` as the previous pose (the IPPE solution closest to it is kept).

        Parameters
        ----------
        cMo : ndarray (4, 4) or None
            The prior pose; None forgets it.
        """
        self._cMo = None if cMo is None else np.asarray(cMo, dtype=float)

    def estimate(self, image, guess_uv=None) -> np.ndarray:
        """The pose ``cMo`` (4x4) of the target in this image.

        Parameters
        ----------
        image : ndarray, shape (H, W), dtype uint8
            The camera's grey image.
        guess_uv : array_like (4, 2), optional
            Dots only, first image: their approximate pixels in model order (e.g. clicked by
            an operator); default: the four dots found, ordered by ``order_square``.

        Returns
        -------
        ndarray, shape (4, 4)

        Raises
        ------
        DetectionError
            The target was not measured (``TrackingLost`` for dots, ``MarkerRejected`` with its
            reason for a marker).
        PoseEstimationError
            No pose from the measured points.
        """
        if self.tracker is None:
            uv = detect_aruco(image, self.target, self._detector, camera=self.camera)
            cMo = estimate_pose(uv, self.camera, self.target.square, guess=self._cMo,
                                centroid_correction=False)
        else:
            if self.tracker.positions is None:
                uv = self.tracker.initialize(image, guess=guess_uv)
            else:
                uv = self.tracker.track(image)
            cMo = estimate_pose(uv, self.camera, self.target, guess=self._cMo)
        self._cMo, self.last_uv = cMo, uv
        return cMo
