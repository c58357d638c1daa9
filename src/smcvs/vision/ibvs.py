"""IBVS point feature: normalized image coordinates of N points and their interaction matrix.

The paper's method applies to IBVS as well as PBVS (Sec. 6.1); the feature here is the classical
one of Chaumette & Hutchinson (2006), eq. (11): for a point of normalized coordinates
``(x, y) = (X/Z, Y/Z)`` at depth ``Z`` in the camera frame,

    L_x = [[-1/Z,    0, x/Z,     x*y, -(1 + x^2),  y],
           [   0, -1/Z, y/Z, 1 + y^2,       -x*y, -x]],

so that ``s_dot = L_x @ v_c`` for a still point and a camera twist ``v_c = [v; w]`` expressed in
the camera frame. The same object shape as the PBVS feature (``s``, ``error``, ``interaction``):
the servo law of Sec. 4 sees only ``e`` and ``J_s = L_s cVe eJe`` (eq. 3).

The feature vector is stacked point by point: ``s = [x_1, y_1, x_2, y_2, ...]`` (2N,).
"""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix, as_vector
from ..errors import ParameterError
from .camera import CameraParameters, transform_points

__all__ = ["FeaturePoints"]


class FeaturePoints:
    """Image-point feature ``s = (x_i, y_i)``, i = 1..N, with the depths ``Z_i``.

    Parameters
    ----------
    x, y : array_like, shape (N,)
        Normalized image coordinates (not pixels: see :meth:`from_pixels`).
    Z : array_like, shape (N,)
        Depths of the points in the camera frame (m), > 0. In practice the current depths from
        a pose estimate, or the desired depths ``Z*`` (a common approximation).

    Examples
    --------
    >>> f = FeaturePoints([0.1, -0.1], [0.0, 0.05], [0.5, 0.5])
    >>> f.s
    array([ 0.1 ,  0.  , -0.1 ,  0.05])
    >>> f.interaction().shape
    (4, 6)
    """

    def __init__(self, x, y, Z):
        x = as_vector("x", x)
        n = x.shape[0]
        if n < 1:
            raise ParameterError("x", x, "needs at least one point")
        y = as_vector("y", y, n)
        Z = as_vector("Z", Z, n)
        if np.any(Z <= 0.0):
            raise ParameterError("Z", Z, "depths must be > 0 (points in front of the camera)")
        self.x, self.y, self.Z = x, y, Z

    # --- constructors -------------------------------------------------------------------------
    @classmethod
    def from_points(cls, cP) -> "FeaturePoints":
        """Feature of 3D points ``cP`` (N, 3) given in the camera frame.

        Parameters
        ----------
        cP : array_like, shape (N, 3) or (3,)
            Points ``(X, Y, Z)`` in the camera frame C (m); ``x = X/Z``, ``y = Y/Z`` and the
            depths are their ``Z``.

        Returns
        -------
        FeaturePoints
            The exact feature of the points, with their true depths.

        Raises
        ------
        ParameterError
            If ``cP`` is not a finite array of 3-vectors or a point has ``Z <= 0``.
        """
        cP = as_matrix("cP", np.atleast_2d(cP), (None, 3))
        if np.any(cP[:, 2] <= 0.0):
            raise ParameterError("cP", cP, "points must lie in front of the camera (Z > 0)")
        return cls(cP[:, 0] / cP[:, 2], cP[:, 1] / cP[:, 2], cP[:, 2])

    @classmethod
    def from_pose(cls, oP, cMo) -> "FeaturePoints":
        """Feature of the object points ``oP`` (N, 3) seen at pose ``cMo`` (e.g. the target).

        Parameters
        ----------
        oP : array_like, shape (N, 3) or (3,)
            Points in the object frame O (m), e.g. ``MarkerTarget.points``.
        cMo : array_like, shape (4, 4)
            Pose of the object frame O in the camera frame C.

        Returns
        -------
        FeaturePoints
            The exact feature of the points at that pose (true depths).

        Raises
        ------
        ParameterError
            If ``cMo`` is not a homogeneous transform or a point is not in front of the camera.
        """
        return cls.from_points(transform_points(cMo, oP, names=("cMo", "oP")))

    @classmethod
    def from_pixels(cls, uv, camera: CameraParameters, Z) -> "FeaturePoints":
        """Feature of pixel measurements ``uv`` (N, 2) (Sec. 2, coordinate transformation).

        ``Z`` gives the depths (N,) or one depth for all points.

        Parameters
        ----------
        uv : array_like, shape (N, 2)
            Measured pixel coordinates ``(u, v)`` of the points (pixels), e.g. from
            :class:`~smcvs.vision.markers.DotTracker`.
        camera : CameraParameters
            Intrinsics that convert pixels to normalized coordinates.
        Z : float or array_like, shape (N,)
            Depths of the points in the camera frame (m), > 0: e.g. from a pose estimate, or
            the desired depths ``Z*``; a scalar applies to every point.

        Returns
        -------
        FeaturePoints
            The measured feature.

        Raises
        ------
        ParameterError
            If ``uv`` is not an array of pairs or a depth is not finite and > 0.
        """
        xy = camera.pixel_to_normalized(uv)
        Z = np.broadcast_to(np.asarray(Z, dtype=float), (xy.shape[0],))
        return cls(xy[:, 0], xy[:, 1], Z)

    # --- the feature interface ----------------------------------------------------------------
    @property
    def n_points(self) -> int:
        """Number of points N."""
        return self.x.shape[0]

    @property
    def s(self) -> np.ndarray:
        """Feature vector ``[x_1, y_1, ..., x_N, y_N]`` (2N,)."""
        return np.column_stack((self.x, self.y)).ravel()

    def error(self, s_ref) -> np.ndarray:
        """Feature error ``e = s - s_ref`` (2N,), eq. (6).

        Parameters
        ----------
        s_ref : array_like, shape (2N,) or FeaturePoints
            Reference (desired) feature, stacked the same way.
        """
        if isinstance(s_ref, FeaturePoints):
            s_ref = s_ref.s
        return self.s - as_vector("s_ref", s_ref, 2 * self.n_points)

    def interaction(self) -> np.ndarray:
        """Interaction matrix ``L_s`` (2N x 6) for a camera twist ``[v; w]`` in the camera frame.

        Rows ``2i, 2i+1`` are Chaumette & Hutchinson (2006) eq. (11) at ``(x_i, y_i, Z_i)``.
        """
        x, y, iZ = self.x, self.y, 1.0 / self.Z
        L = np.zeros((2 * self.n_points, 6))
        Lx, Ly = L[0::2], L[1::2]
        Lx[:, 0] = -iZ
        Lx[:, 2] = x * iZ
        Lx[:, 3] = x * y
        Lx[:, 4] = -(1.0 + x * x)
        Lx[:, 5] = y
        Ly[:, 1] = -iZ
        Ly[:, 2] = y * iZ
        Ly[:, 3] = 1.0 + y * y
        Ly[:, 4] = -x * y
        Ly[:, 5] = -x
        return L

    def __repr__(self) -> str:
        return f"FeaturePoints(n_points={self.n_points})"
