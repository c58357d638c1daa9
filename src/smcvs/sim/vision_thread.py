"""The vision thread of the multi-rate loop (Sec. 11.1 ii): its model and its pipeline.

:class:`Vision` is the camera, the target and the measurement model; :class:`VisionPipeline`
turns the true pose at a capture instant into the measured dots and the estimated pose, in one
of :data:`VISION_MODES` (see :mod:`smcvs.sim.multirate`, which runs it, for the three modes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import choice, nonnegative
from ..errors import ParameterError
from ..vision.camera import CameraParameters
from ..vision.disc_centroids import centroid_covariance, disc_images
from ..vision.markers import (DetectionError, DotTracker, MarkerTarget, TrackingLost,
                              dot_centroids, render_image)
from ..vision.pose import estimate_pose

__all__ = ["Vision", "VisionPipeline", "VISION_MODES"]

#: The vision thread's measurement models (:class:`Vision`): rendered images, centroids without
#: an image (the fast twin), exact projections.
VISION_MODES = ("image", "centroids", "exact")


@dataclass(frozen=True)
class Vision:
    """The camera, the target and the image model of the vision thread.

    Parameters
    ----------
    camera : CameraParameters
        Intrinsics and resolution of the simulated camera (e.g.
        :meth:`CameraParameters.paper_experiment
        <smcvs.vision.camera.CameraParameters.paper_experiment>`).
    markers : MarkerTarget
        The four-dot target seen by the camera (side and dot radius).
    mode : {'image', 'centroids', 'exact'}, optional
        Render, track and estimate (``'image'``, the default); measure the dot centroids
        without an image, with the centroid noise the pixel noise would give, and estimate
        (``'centroids'``, the fast twin, see :mod:`smcvs.sim.multirate`); or exact
        projections (inside the image) and the true pose (``'exact'``).
    noise_sigma : float, optional
        Standard deviation of the additive Gaussian pixel noise (grey levels), >= 0;
        default 5.
    blur_sigma : float, optional
        Standard deviation of the Gaussian blur of the rendered image (pixels), >= 0;
        default 1.
    seed : int, optional
        Seed of the image noise (runs are deterministic); default 0.
    centroid_noise : float, optional
        Standard deviation (px, >= 0) of i.i.d. Gaussian noise added to each dot's measured
        pixel coordinates (beyond the paper: a direct model of centroid noise). In
        ``'exact'`` mode with ``centroid_noise > 0`` the pose is then estimated from the noisy
        exact projections (IPPE + LM, no centroid-bias correction) instead of taken as the
        true one. Default 0.

    Raises
    ------
    ParameterError
        If ``mode`` is unknown, a sigma is negative, or ``camera`` / ``markers`` has the
        wrong type.
    """

    camera: CameraParameters
    markers: MarkerTarget
    mode: str = "image"
    noise_sigma: float = 5.0
    blur_sigma: float = 1.0
    seed: int = 0
    centroid_noise: float = 0.0

    def __post_init__(self):
        choice("vision", self.mode, VISION_MODES)
        nonnegative("noise_sigma", self.noise_sigma)
        nonnegative("centroid_noise", self.centroid_noise)
        nonnegative("blur_sigma", self.blur_sigma)
        if not isinstance(self.camera, CameraParameters):
            raise ParameterError("camera", self.camera, "must be a CameraParameters")
        if not isinstance(self.markers, MarkerTarget):
            raise ParameterError("markers", self.markers, "must be a MarkerTarget")


class VisionPipeline:
    """Image -> dots -> pose (Sec. 2): ``observe(cMo_true) -> (uv, cMo_est)``.

    The dot tracker is initialised on the first image with the dots' true image positions as
    the guess (on the real set-up an operator clicks the dots, as ViSP's dot tracker needs); the
    pose estimate starts from the previous frame's (:func:`~smcvs.vision.pose.estimate_pose`).
    The ``'centroids'`` mode renders no image and needs no tracker: the model order is known.

    Parameters
    ----------
    vision : Vision
        Camera, markers and image model; its ``seed`` seeds the pipeline's noise generator
        and its ``blur_sigma`` sets the tracker's centroid margin (``ceil(3 sigma) + 2`` px).

    Raises
    ------
    DetectionError, TrackingLost
        When a dot is not found (left the image, too small, ...).
    PoseEstimationError
        When the pose cannot be computed.
    """

    def __init__(self, vision: Vision):
        self.vision = vision
        self.rng = np.random.default_rng(vision.seed)
        self.margin = margin = int(math.ceil(3 * vision.blur_sigma)) + 2
        self.tracker = DotTracker(4, margin=margin)
        self._cMo = None
        self.frames = 0

    def observe(self, cMo_true):
        """One vision sample: the image at the true pose, its dots and the estimated pose.

        Parameters
        ----------
        cMo_true : ndarray, shape (4, 4)
            True pose of the object (marker) frame O in the camera frame C at the capture
            instant.

        Returns
        -------
        uv : ndarray, shape (4, 2)
            Dot pixels in model order: tracked in the rendered image (``mode='image'``), the
            projected discs' centroids with their noise (``mode='centroids'``), or the exact
            projections (``mode='exact'``).
        cMo_est : ndarray, shape (4, 4)
            The estimated pose (``cMo_true`` itself in ``'exact'`` mode).

        Raises
        ------
        DetectionError, TrackingLost
            When a dot is not found (in ``'exact'`` mode: a dot outside the image; in
            ``'centroids'`` mode: a dot whose blob would touch the border or be too small).
        PoseEstimationError
            When the pose cannot be computed.
        """
        v = self.vision
        cam, mk = v.camera, v.markers
        self.frames += 1
        if v.mode == "exact":
            uv = _project(cam, mk.points, cMo_true)
            out = ~cam.contains(uv)
            if np.any(out):
                raise DetectionError(f"dot(s) {list(np.flatnonzero(out))} (0-based) outside the "
                                     "image", found=int(4 - out.sum()), expected=4)
            if v.centroid_noise == 0.0:
                return uv, cMo_true
            uv = uv + v.centroid_noise * self.rng.standard_normal(uv.shape)
            self._cMo = estimate_pose(uv, cam, mk, guess=cMo_true if self._cMo is None
                                      else self._cMo, centroid_correction=False)
            return uv, self._cMo
        if v.mode == "centroids":
            uv = self._centroids(cMo_true)  # as 'image': no prior pose at the first frame
            self._cMo = estimate_pose(uv, cam, mk, guess=self._cMo, check=False)
            return uv, self._cMo
        img = render_image(cam, cMo_true, mk, blur_sigma=v.blur_sigma,
                           noise_sigma=v.noise_sigma, rng=self.rng)
        if self._cMo is None:
            uv = self.tracker.initialize(img, guess=dot_centroids(cam, cMo_true, mk))
        else:
            uv = self.tracker.track(img)
        if v.centroid_noise > 0.0:
            uv = uv + v.centroid_noise * self.rng.standard_normal(uv.shape)
        self._cMo = estimate_pose(uv, cam, mk, guess=self._cMo)
        return uv, self._cMo

    def _centroids(self, cMo_true) -> np.ndarray:
        """The ``'centroids'`` measurement: what the tracker would return, without an image.

        The dots' area centroids, refused (``TrackingLost``) as :func:`detect_dots` refuses a
        blob touching the image border or smaller than its ``min_area``, plus the pixel-noise
        centroid noise and the i.i.d. ``centroid_noise``."""
        v = self.vision
        cam = v.camera
        discs = disc_images(cam, cMo_true, v.markers, check=False)
        box = discs.blob_boxes()
        lost = ((box[:, 0] <= 0) | (box[:, 2] <= 0) | (box[:, 1] >= cam.width - 1)
                | (box[:, 3] >= cam.height - 1) | (discs.area < _MIN_AREA))
        uv = discs.centres
        if np.any(lost):
            raise TrackingLost(np.flatnonzero(lost), np.where(lost[:, None], np.nan, uv),
                               self.frames - 1)
        if v.noise_sigma > 0.0:
            cov = centroid_covariance(discs, cam, v.noise_sigma, margin=self.margin)
            z = self.rng.standard_normal((4, 2))
            l00 = np.sqrt(cov[:, 0, 0])
            l10 = cov[:, 1, 0] / np.where(l00 > 0.0, l00, 1.0)
            l11 = np.sqrt(np.maximum(cov[:, 1, 1] - l10 * l10, 0.0))
            uv = uv + np.column_stack((l00 * z[:, 0], l10 * z[:, 0] + l11 * z[:, 1]))
        if v.centroid_noise > 0.0:
            uv = uv + v.centroid_noise * self.rng.standard_normal(uv.shape)
        return uv


#: Smallest blob (pixels) :class:`~smcvs.vision.markers.DotTracker` accepts (``detect_dots``'s
#: default ``min_area``); the ``'centroids'`` mode compares the dot's image area with it.
_MIN_AREA = 8


def _project(cam: CameraParameters, points, cMo) -> np.ndarray:
    """Pixels of object points at pose ``cMo`` (no input checks: the hot loop's version of
    :meth:`CameraParameters.project_object`)."""
    cP = points @ cMo[:3, :3].T + cMo[:3, 3]
    if np.any(cP[:, 2] <= 0.0):
        raise ParameterError("cMo", cMo, "a dot is behind the camera")
    return np.column_stack((cam.u0 + cam.px * cP[:, 0] / cP[:, 2],
                            cam.v0 + cam.py * cP[:, 1] / cP[:, 2]))
