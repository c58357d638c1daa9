"""Dot centroids without an image: what :func:`~smcvs.vision.markers.detect_dots` would measure.

The image path of the twin (:func:`~smcvs.vision.markers.render_image` then
:class:`~smcvs.vision.markers.DotTracker`) spends its time drawing 640x480 images to measure four
numbers per dot. This module gives those numbers directly, for the fast vision mode of the
multi-rate loop (``Vision(mode='centroids')`` in :mod:`smcvs.sim.multirate`):

* **the centroid** of each dot's image: the image of a disc is an ellipse (the conic
  ``C = H^-T C_o H^-1``, ``H = K [r1 r2 t]``, as in :func:`~smcvs.vision.markers.dot_centroids`);
  its area centroid (the first image moment of the filled ellipse) is the ellipse centre
  ``c = -A^-1 b`` with ``A = C[:2, :2]``, ``b = C[:2, 2]`` -- *not* the projection of the disc
  centre (the perspective bias that :func:`~smcvs.vision.pose.estimate_pose` corrects). A
  Gaussian blur keeps the centroid; the intensity centroid of the rendered, noise-free image
  is this centre to about 1e-3 px (supersampled edges, uint8 rounding), which the tests check.
* **the centroid noise** that additive pixel noise of ``sigma`` grey levels gives the intensity
  centroid of :func:`~smcvs.vision.markers.detect_dots`: with weights ``w_j = bg - I_j`` over
  the window (the blob's bounding box grown by ``margin`` px) the centroid
  ``u = sum w_j j / W`` moves, to first order, by ``sum n_j (j - u) / W``, so

      Var(u) = s^2 sum_window (j - u)^2 / W^2,   Cov(u, v) = s^2 sum (j - u)(i - v) / W^2,

  ``W = contrast x area`` (the blur keeps the dot's total weight), ``s^2 = sigma^2 + 1/12``
  (the uint8 rounding adds a uniform error of variance 1/12 grey level^2 when the noise dithers
  it). The blob's bounding box is that of the pixel centres inside the ellipse grown by
  :data:`BLOB_GROW` (Otsu's threshold falls a little outside the blurred edge). Checked against
  300 rendered images a pose in the tests (the measured std within 10 % of this one).

Nothing here renders a pixel; the cost is a few 3x3 products per dot.
"""

from __future__ import annotations

import math

import numpy as np

from .._validate import as_transform, nonnegative
from ..errors import ParameterError
from .camera import CameraParameters
from .markers import DetectionError, MarkerTarget

__all__ = ["DiscImages", "disc_images", "centroid_covariance", "BLOB_GROW"]

#: Outward offset (px) of a detected blob's edge from the ellipse's: Otsu's threshold on the
#: renderer's images (dots 30, background 220, blur 1 px, noise 0-5) is 140-141, where the
#: blurred coverage is 0.42, about 0.2 px outside the edge (coverage 0.5).
BLOB_GROW = 0.2


class DiscImages:
    """The ellipses that the four dots of a target image to (one pose), from :func:`disc_images`.

    The three parameters are kept as attributes of the same names.

    Parameters
    ----------
    centres : ndarray, shape (4, 2)
        Ellipse centres = area centroids ``(u, v)`` (px), model order.
    half_extent : ndarray, shape (4, 2)
        Half-widths of each ellipse's bounding box along ``u`` and ``v`` (px).
    area : ndarray, shape (4,)
        Area of each ellipse (px^2).
    """

    __slots__ = ("centres", "half_extent", "area")

    def __init__(self, centres, half_extent, area):
        self.centres, self.half_extent, self.area = centres, half_extent, area

    def blob_boxes(self, grow: float = BLOB_GROW) -> np.ndarray:
        """Pixel bounding boxes ``[j_min, j_max, i_min, i_max]`` (inclusive) of the pixel
        centres inside each ellipse grown by ``grow`` px (:data:`BLOB_GROW`), shape (4, 4),
        int; ``j_max < j_min`` for a dot that covers no pixel centre.

        Parameters
        ----------
        grow : float, optional
            Outward offset (px) of the blob's edge from the ellipse's.

        Returns
        -------
        ndarray, shape (4, 4), dtype int64
        """
        lo = np.ceil(self.centres - self.half_extent - grow).astype(np.int64)
        hi = np.floor(self.centres + self.half_extent + grow).astype(np.int64)
        return np.column_stack((lo[:, 0], hi[:, 0], lo[:, 1], hi[:, 1]))


def disc_images(camera: CameraParameters, cMo, target: MarkerTarget,
                check: bool = True) -> DiscImages:
    """The images of the target's dots at pose ``cMo``: ellipse centres, extents and areas.

    Parameters
    ----------
    camera : CameraParameters
        Intrinsics (no distortion: the ellipse is the pinhole image of the disc).
    cMo : array_like, shape (4, 4)
        Pose of the object frame O in the camera frame C.
    target : MarkerTarget
        Side of the square and dot radius.
    check : bool, optional
        Validate ``cMo`` (default True; the multi-rate loop's hot path passes False).

    Returns
    -------
    DiscImages
        ``centres`` equal to :func:`~smcvs.vision.markers.dot_centroids` (to rounding).

    Raises
    ------
    ParameterError
        If ``cMo`` is not a transform, or the camera centre lies in the target plane.
    DetectionError
        If a dot is not wholly in front of the camera (its image is not an ellipse).
    """
    if check:
        cMo = as_transform("cMo", cMo)
    R, t = cMo[:3, :3], cMo[:3, 3]
    r = target.dot_radius
    cP = target.points @ R.T + t
    # the disc lies in front of the camera iff its nearest point does: depth of the centre
    # minus r times the in-plane extent of the depth axis
    reach = r * math.hypot(R[2, 0], R[2, 1])
    if np.any(cP[:, 2] - reach <= 1e-9):
        bad = list(np.flatnonzero(cP[:, 2] - reach <= 1e-9))
        raise DetectionError(f"dot(s) {bad} (0-based) not wholly in front of the camera",
                             found=4 - len(bad), expected=4)
    H = camera.K @ np.column_stack((R[:, 0], R[:, 1], t))
    try:
        G = np.linalg.inv(H)
    except np.linalg.LinAlgError:
        raise ParameterError("cMo", cMo, "puts the camera centre in the target plane "
                             "(singular homography: the dots have no image)") from None
    # C = G^T Co G with Co = [[1, 0, -cx], [0, 1, -cy], [-cx, -cy, cx^2 + cy^2 - r^2]]:
    # (x - cx)^2 + (y - cy)^2 - r^2 with (x, y, 1) ~ G (u, v, 1)
    g0, g1, g2 = G[0], G[1], G[2]
    cx, cy = target.points[:, 0], target.points[:, 1]
    a = g0[None, :] - cx[:, None] * g2[None, :]  # (4, 3): x - cx w  (homogeneous)
    b = g1[None, :] - cy[:, None] * g2[None, :]
    C = (a[:, :, None] * a[:, None, :] + b[:, :, None] * b[:, None, :]
         - (r * r) * (g2[None, :, None] * g2[None, None, :]))
    A00, A01, A11 = C[:, 0, 0], C[:, 0, 1], C[:, 1, 1]
    b0, b1, f = C[:, 0, 2], C[:, 1, 2], C[:, 2, 2]
    det = A00 * A11 - A01 * A01
    if np.any(det <= 0.0):
        raise DetectionError("a dot's image is not an ellipse (the disc crosses the plane at "
                             "infinity of the image)", found=None, expected=4)
    u = (-A11 * b0 + A01 * b1) / det
    v = (A01 * b0 - A00 * b1) / det
    k = -(f + b0 * u + b1 * v)  # (x - c)^T A (x - c) = k on the edge
    k = np.abs(k)
    half = np.column_stack((np.sqrt(k * A11 / det), np.sqrt(k * A00 / det)))
    area = math.pi * k / np.sqrt(det)
    return DiscImages(np.column_stack((u, v)), half, area)


def centroid_covariance(discs: DiscImages, camera: CameraParameters, noise_sigma: float,
                        contrast: float = 190.0, margin: int = 5) -> np.ndarray:
    """Covariance (px^2) of each dot's intensity centroid under additive pixel noise.

    The first-order model of the module notes for :func:`~smcvs.vision.markers.detect_dots`:
    window = the blob's bounding box (:meth:`DiscImages.blob_boxes`) grown by ``margin`` and
    clipped to the image, ``W = contrast x area``, ``s^2 = noise_sigma^2 + 1/12``.

    Parameters
    ----------
    discs : DiscImages
        The dots' ellipses (:func:`disc_images`).
    camera : CameraParameters
        Gives the image size (the clipping of the window).
    noise_sigma : float
        Standard deviation of the additive Gaussian pixel noise (grey levels, >= 0); 0 gives
        zero covariances (the uint8 rounding is then deterministic, not noise).
    contrast : float, optional
        Background minus dot grey level (220 - 30 = 190, the renderer's defaults).
    margin : int, optional
        The tracker's margin (``ceil(3 blur) + 2``: 5 px for a blur of 1 px).

    Returns
    -------
    ndarray, shape (4, 2, 2)
        ``[[Var u, Cov uv], [Cov uv, Var v]]`` of each dot.
    """
    noise_sigma = nonnegative("noise_sigma", noise_sigma)
    if noise_sigma == 0.0:
        return np.zeros((4, 2, 2))
    s2 = noise_sigma * noise_sigma + 1.0 / 12.0
    box = discs.blob_boxes()
    j0 = np.maximum(0, box[:, 0] - margin).astype(float)
    j1 = np.minimum(camera.width - 1, box[:, 1] + margin).astype(float)
    i0 = np.maximum(0, box[:, 2] - margin).astype(float)
    i1 = np.minimum(camera.height - 1, box[:, 3] + margin).astype(float)
    su1, su2, nu = _moments(j0, j1, discs.centres[:, 0])
    sv1, sv2, nv = _moments(i0, i1, discs.centres[:, 1])
    scale = s2 / (contrast * discs.area) ** 2
    out = np.empty((4, 2, 2))
    out[:, 0, 0] = scale * nv * su2
    out[:, 1, 1] = scale * nu * sv2
    out[:, 0, 1] = out[:, 1, 0] = scale * su1 * sv1
    return out


def _moments(a, b, c):
    """``sum (j - c)``, ``sum (j - c)^2`` and the count for the integers ``j = a..b``."""
    n = b - a + 1.0
    s1 = 0.5 * n * (a + b)
    s2 = (b * (b + 1.0) * (2.0 * b + 1.0) - (a - 1.0) * a * (2.0 * a - 1.0)) / 6.0
    return s1 - n * c, s2 - 2.0 * c * s1 + n * c * c, n
