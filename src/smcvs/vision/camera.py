"""Pinhole camera, optionally with lens distortion: intrinsics, pixel <-> normalized, projection.

The model is the one of the paper's Sec. 2 ("coordinate transformation" step of the computer
vision algorithm) and Sec. 11.1 iv ("perspective camera model without distortion"). Names follow
ViSP's ``vpCameraParameters``: ``px = f / l_x`` and ``py = f / l_y`` are the focal length over
the pixel size (pixels) and ``(u0, v0)`` is the principal point (pixels), so that

    u = u0 + px * x,    v = v0 + py * y,    with (x, y) = (X / Z, Y / Z)

for a point ``(X, Y, Z)`` in the camera frame C (z along the optical axis, x right, y down).

Point arrays are ``(N, 2)`` (pixels or normalized) and ``(N, 3)`` (3D points), float64.

Lens distortion (for real cameras, from :mod:`smcvs.vision.calibration`) uses OpenCV's model and
coefficient order ``(k1, k2, p1, p2[, k3[, k4, k5, k6]])``. It is kept apart from the pinhole
methods above, which stay distortion-free: a measured (distorted) pixel is first mapped to its
ideal pinhole pixel by :meth:`CameraParameters.undistort_pixels`, and detection and pose
estimation then work with the pinhole model. With the default (no coefficients) nothing changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .._validate import as_matrix, as_transform, finite, positive
from ..errors import ParameterError

__all__ = ["CameraParameters", "transform_points"]


@dataclass(frozen=True)
class CameraParameters:
    """Intrinsics of a distortion-free pinhole camera (immutable).

    Parameters
    ----------
    px, py : float
        Focal length divided by the pixel width / height (pixels), > 0.
    u0, v0 : float
        Principal point (pixels).
    width, height : int, optional
        Image resolution (pixels), > 0; default 640 x 480.
    distortion : tuple of float, optional
        OpenCV's distortion coefficients ``(k1, k2, p1, p2[, k3[, k4, k5, k6]])`` (4, 5 or 8
        values, dimensionless); default ``()``: no distortion (the paper's model).

    Examples
    --------
    >>> cam = CameraParameters.paper_experiment()
    >>> cam.project([[0.0, 0.0, 0.5]])
    array([[310., 247.]])
    """

    px: float
    py: float
    u0: float
    v0: float
    width: int = 640
    height: int = 480
    distortion: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "px", positive("px", self.px))
        object.__setattr__(self, "py", positive("py", self.py))
        object.__setattr__(self, "u0", finite("u0", self.u0))
        object.__setattr__(self, "v0", finite("v0", self.v0))
        for key in ("width", "height"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
                raise ParameterError(key, value, "must be a positive integer (pixels)")
            object.__setattr__(self, key, int(value))
        try:
            dist = tuple(float(c) for c in np.ravel(np.asarray(self.distortion, dtype=float)))
        except (TypeError, ValueError):
            raise ParameterError("distortion", self.distortion, "must be numbers") from None
        if len(dist) not in (0, 4, 5, 8) or not all(np.isfinite(dist)):
            raise ParameterError("distortion", self.distortion,
                                 "must be 0, 4, 5 or 8 finite OpenCV coefficients "
                                 "(k1, k2, p1, p2[, k3[, k4, k5, k6]])")
        object.__setattr__(self, "distortion", () if not any(dist) else dist)

    # --- the paper's two parameter sets -------------------------------------------------------
    @classmethod
    def paper_simulation(cls) -> "CameraParameters":
        """Sec. 9.1 i: ``f_x = 640``, ``f_y = 480`` px, ``(u0, v0) = (320, 240)``, 640x480.

        The paper gives no resolution for the simulation; 640x480 (twice the principal point)
        is assumed.
        """
        return cls(640.0, 480.0, 320.0, 240.0, 640, 480)

    @classmethod
    def paper_experiment(cls) -> "CameraParameters":
        """Sec. 11.1 iv: ``[F_u, F_v] = [710.1, 709.8]`` px, 640x480, ``(u0, v0) = (310, 247)``."""
        return cls(710.1, 709.8, 310.0, 247.0, 640, 480)

    def scaled(self, factor: float) -> "CameraParameters":
        """The same field of view on an image resampled by ``factor`` (0.5: half resolution).

        Pixel centres sit at integer coordinates, so ``u' = factor * (u + 1/2) - 1/2``. Useful
        for fast tests on small images.

        Parameters
        ----------
        factor : float
            Ratio of the new image side to the old one, > 0 (0.5: half the width and height,
            2: twice). ``px`` and ``py`` are multiplied by it and the resolution becomes
            ``round(factor * width) x round(factor * height)``.

        Returns
        -------
        CameraParameters
            The intrinsics of the resampled image.

        Raises
        ------
        ParameterError
            If ``factor`` is not a finite number > 0, or leaves an image with no pixel.
        """
        k = positive("factor", factor)
        w, h = round(self.width * k), round(self.height * k)
        if w < 1 or h < 1:
            raise ParameterError("factor", factor, "leaves an empty image")
        return CameraParameters(self.px * k, self.py * k, k * (self.u0 + 0.5) - 0.5,
                                k * (self.v0 + 0.5) - 0.5, w, h, self.distortion)

    # --- matrices for OpenCV ------------------------------------------------------------------
    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix ``[[px, 0, u0], [0, py, v0], [0, 0, 1]]`` (3x3)."""
        return np.array([[self.px, 0.0, self.u0], [0.0, self.py, self.v0], [0.0, 0.0, 1.0]])

    @property
    def dist_coeffs(self) -> np.ndarray:
        """OpenCV's distortion vector: :attr:`distortion`, or five zeros without distortion."""
        return np.array(self.distortion if self.distortion else (0.0,) * 5)

    @property
    def has_distortion(self) -> bool:
        """True when a distortion coefficient is non-zero."""
        return bool(self.distortion)

    def undistort_pixels(self, uv) -> np.ndarray:
        """Measured (distorted) pixels ``(N, 2)`` to the ideal pinhole pixels ``u0 + px x``.

        Inverts OpenCV's distortion model (``cv2.undistortPoints`` with ``P = K``, iterated to
        1e-12 in normalized coordinates); without distortion ``uv`` is returned unchanged.

        Parameters
        ----------
        uv : array_like, shape (N, 2) or (2,)
            Pixel coordinates in the real (distorted) image (pixels).

        Returns
        -------
        ndarray, shape (N, 2)
            The pixels of the same rays through the distortion-free pinhole camera.

        Raises
        ------
        ParameterError
            If ``uv`` is not a finite array of pairs.
        """
        uv = as_matrix("uv", np.atleast_2d(uv), (None, 2))
        if not self.distortion:
            return uv
        crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
        out = cv2.undistortPoints(uv.reshape(-1, 1, 2), self.K, self.dist_coeffs, None, self.K,
                                  criteria=crit)
        return out.reshape(-1, 2).astype(float)

    def distort_normalized(self, xy) -> np.ndarray:
        """Pixels ``(N, 2)`` of normalized coordinates through the lens (OpenCV's model).

        Parameters
        ----------
        xy : array_like, shape (N, 2) or (2,)
            Ideal normalized image coordinates ``(X/Z, Y/Z)``.

        Returns
        -------
        ndarray, shape (N, 2)
            Pixel coordinates in the real (distorted) image; equal to
            :meth:`normalized_to_pixel` without distortion.
        """
        xy = as_matrix("xy", np.atleast_2d(xy), (None, 2))
        if not self.distortion:
            return self.normalized_to_pixel(xy)
        pts = np.column_stack((xy, np.ones(len(xy))))
        out, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), self.K,
                                   self.dist_coeffs)
        return out.reshape(-1, 2).astype(float)

    @property
    def shape(self) -> tuple[int, int]:
        """Image shape ``(height, width)`` as NumPy sees it."""
        return (self.height, self.width)

    # --- conversions --------------------------------------------------------------------------
    def pixel_to_normalized(self, uv) -> np.ndarray:
        """Pixel coordinates ``(N, 2)`` to normalized image coordinates ``(x, y)`` (Sec. 2).

        This is the *coordinate transformation* step of the paper's computer vision algorithm:
        ``x = (u - u0) / px``, ``y = (v - v0) / py``.

        Parameters
        ----------
        uv : array_like, shape (N, 2) or (2,)
            Pixel coordinates ``(u, v)`` of N points (pixels); a single point may be given as a
            pair.

        Returns
        -------
        ndarray, shape (N, 2)
            Normalized image coordinates ``(x, y)`` (dimensionless, ``X/Z`` and ``Y/Z``).

        Raises
        ------
        ParameterError
            If ``uv`` is not a finite array of pairs.
        """
        uv = as_matrix("uv", np.atleast_2d(uv), (None, 2))
        return np.column_stack(((uv[:, 0] - self.u0) / self.px, (uv[:, 1] - self.v0) / self.py))

    def normalized_to_pixel(self, xy) -> np.ndarray:
        """Normalized image coordinates ``(N, 2)`` to pixel coordinates ``(u, v)``.

        The inverse of :meth:`pixel_to_normalized`: ``u = u0 + px x``, ``v = v0 + py y``.

        Parameters
        ----------
        xy : array_like, shape (N, 2) or (2,)
            Normalized image coordinates ``(x, y) = (X/Z, Y/Z)`` of N points (dimensionless); a
            single point may be given as a pair.

        Returns
        -------
        ndarray, shape (N, 2)
            Pixel coordinates ``(u, v)`` (pixels).

        Raises
        ------
        ParameterError
            If ``xy`` is not a finite array of pairs.
        """
        xy = as_matrix("xy", np.atleast_2d(xy), (None, 2))
        return np.column_stack((self.u0 + self.px * xy[:, 0], self.v0 + self.py * xy[:, 1]))

    def project_normalized(self, cP) -> np.ndarray:
        """Normalized coordinates ``(X/Z, Y/Z)`` of points ``(N, 3)`` in the camera frame.

        Parameters
        ----------
        cP : array_like, shape (N, 3) or (3,)
            Points ``(X, Y, Z)`` expressed in the camera frame C (m), z along the optical axis.

        Returns
        -------
        ndarray, shape (N, 2)
            Normalized image coordinates ``(x, y)`` (dimensionless).

        Raises
        ------
        ParameterError
            If ``cP`` is not a finite array of 3-vectors, or a point is not strictly in front
            of the camera (``Z <= 0``).
        """
        cP = as_matrix("cP", np.atleast_2d(cP), (None, 3))
        Z = cP[:, 2]
        if np.any(Z <= 0.0):
            raise ParameterError("cP", cP, "points must lie in front of the camera (Z > 0)")
        return cP[:, :2] / Z[:, None]

    def project(self, cP) -> np.ndarray:
        """Pixel coordinates ``(N, 2)`` of points ``(N, 3)`` in the camera frame.

        Pinhole projection without distortion: ``u = u0 + px X/Z``, ``v = v0 + py Y/Z``.

        Parameters
        ----------
        cP : array_like, shape (N, 3) or (3,)
            Points ``(X, Y, Z)`` expressed in the camera frame C (m).

        Returns
        -------
        ndarray, shape (N, 2)
            Pixel coordinates ``(u, v)`` (pixels); points outside the image are not clipped
            (see :meth:`contains`).

        Raises
        ------
        ParameterError
            If a point is not strictly in front of the camera (``Z <= 0``).
        """
        return self.normalized_to_pixel(self.project_normalized(cP))

    def project_object(self, oP, cMo) -> np.ndarray:
        """Pixel coordinates of points ``oP`` ``(N, 3)`` of an object at pose ``cMo`` (4x4).

        Parameters
        ----------
        oP : array_like, shape (N, 3) or (3,)
            Points expressed in the object frame O (m), e.g. ``MarkerTarget.points``.
        cMo : array_like, shape (4, 4)
            Pose of the object frame O in the camera frame C (homogeneous transform, m).

        Returns
        -------
        ndarray, shape (N, 2)
            Pixel coordinates ``(u, v)`` of the points (pixels).

        Raises
        ------
        ParameterError
            If ``cMo`` is not a homogeneous transform, ``oP`` not an array of 3-vectors, or
            a point lies at or behind the camera plane.
        """
        return self.project(transform_points(cMo, oP, names=("cMo", "oP")))

    def back_project(self, uv, Z) -> np.ndarray:
        """3D points ``(N, 3)`` in the camera frame at depths ``Z`` seen at pixels ``uv``.

        The inverse of :meth:`project` once the depth is known: ``(x Z, y Z, Z)`` with
        ``(x, y)`` from :meth:`pixel_to_normalized`.

        Parameters
        ----------
        uv : array_like, shape (N, 2) or (2,)
            Pixel coordinates ``(u, v)`` of the points (pixels).
        Z : float or array_like, shape (N,)
            Depth of each point along the optical axis (m), > 0; a scalar applies to every
            point.

        Returns
        -------
        ndarray, shape (N, 3)
            Points ``(X, Y, Z)`` in the camera frame C (m).

        Raises
        ------
        ParameterError
            If ``uv`` is not an array of pairs, or a depth is not finite and > 0.
        """
        xy = self.pixel_to_normalized(uv)
        Z = np.broadcast_to(np.asarray(Z, dtype=float), (xy.shape[0],))
        if not np.all(np.isfinite(Z)) or np.any(Z <= 0.0):
            raise ParameterError("Z", Z, "depths must be finite and > 0")
        return np.column_stack((xy * Z[:, None], Z))

    def contains(self, uv, margin: float = 0.0) -> np.ndarray:
        """Boolean mask of the pixels ``uv`` lying in the image, at least ``margin`` px inside.

        Pixel ``(i, j)`` of the array covers ``[j - 0.5, j + 0.5] x [i - 0.5, i + 0.5]``.

        Parameters
        ----------
        uv : array_like, shape (N, 2) or (2,)
            Pixel coordinates ``(u, v)`` to test (pixels).
        margin : float, optional
            Minimum distance (pixels) from the image border, default 0 (anywhere on the
            image, edges included); a negative margin accepts points just outside.

        Returns
        -------
        ndarray of bool, shape (N,)
            True where ``-0.5 + margin <= u <= width - 0.5 - margin`` and likewise for ``v``
            with ``height``.
        """
        uv = as_matrix("uv", np.atleast_2d(uv), (None, 2))
        lo = -0.5 + margin
        return ((uv[:, 0] >= lo) & (uv[:, 0] <= self.width - 0.5 - margin)
                & (uv[:, 1] >= lo) & (uv[:, 1] <= self.height - 0.5 - margin))


def transform_points(aMb, bP, names=("aMb", "bP")) -> np.ndarray:
    """Points ``bP`` ``(N, 3)`` expressed in frame b, re-expressed in frame a (``aMb @ bP``).

    Parameters
    ----------
    aMb : array_like, shape (4, 4)
        Pose of frame b in frame a (homogeneous transform; translation in m).
    bP : array_like, shape (N, 3) or (3,)
        Points expressed in frame b (m).
    names : tuple of str, optional
        Names given to ``aMb`` and ``bP`` in the :class:`~smcvs.errors.ParameterError` raised
        for a bad input (so that callers report their own argument names); default
        ``("aMb", "bP")``.

    Returns
    -------
    ndarray, shape (N, 3)
        The points in frame a, ``R bP_i + t`` with ``aMb = [[R, t], [0, 1]]``.

    Raises
    ------
    ParameterError
        If ``aMb`` is not a homogeneous transform (orthonormal ``R``, det +1) or ``bP`` not a
        finite array of 3-vectors.
    """
    aMb = as_transform(names[0], aMb)
    bP = as_matrix(names[1], np.atleast_2d(bP), (None, 3))
    return bP @ aMb[:3, :3].T + aMb[:3, 3]
