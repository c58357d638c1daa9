"""Target motions: the object pose ``F_M_O(t)`` (Secs. 9.1 and 10.1 v)."""

from __future__ import annotations

import math

import numpy as np

from .._validate import as_transform
from ..spatial import pose_to_matrix

__all__ = ["StaticTarget", "EllipsoidalTarget", "ellipsoidal_compact_pose", "TARGETS"]


class StaticTarget:
    """A still object at ``F_M_O`` (the positioning task of Sec. 9).

    Parameters
    ----------
    fMo : array_like, shape (4, 4)
        Pose of the object frame O in the base/world frame F (homogeneous transform, m).
    """

    moving = False

    def __init__(self, fMo):
        self.fMo = as_transform("fMo", fMo)

    def pose(self, t: float) -> np.ndarray:
        """``F_M_O``, the same at every instant.

        Parameters
        ----------
        t : float
            Time (s); unused.

        Returns
        -------
        ndarray, shape (4, 4)
            The object pose given at construction (not a copy).
        """
        return self.fMo

    def describe(self) -> dict:
        """The target's parameters, for the record of a run.

        Returns
        -------
        dict
            ``{"kind": "static", "fMo": 4x4 nested list}``.
        """
        return {"kind": "static", "fMo": self.fMo.tolist()}


def ellipsoidal_compact_pose(t: float):
    """The compact pose ``[x, y, z, a, b, g]`` of the moving object of Sec. 10.1 v at ``t``.

    Plain Python on purpose: :class:`EllipsoidalTarget` calls it, and the compiled fast path
    (``smcvs.sim._fast_kernels``) compiles this same function with Numba, so both evaluate the
    same IEEE operations in the same order and give the same floats.

    Parameters
    ----------
    t : float
        Time (s) since the start of the tracking task.

    Returns
    -------
    tuple of 6 floats
        ``x, y, z`` (m) and ``a, b, g`` (rad) of ``F_M_O(t)`` (see :class:`EllipsoidalTarget`).
    """
    et, ct, st = math.exp(-t), math.cos(t), math.sin(t)
    r = t - 1.0 + et * ct
    return (0.542 + 0.1 * ct + 0.01 * t + et * (0.1 - 0.09 * ct),
            -0.15 * (st + et * ct - 1.0),
            0.105 + (t + et * ct) / 40.0,
            math.pi - 0.00763 * r,
            -0.00763 * r,
            math.pi / 2 + 0.061 * r)


class EllipsoidalTarget:
    """The moving object of Sec. 10.1 v: an ellipse in the horizontal plane plus linear drifts,
    with an ``e^-t`` transient so that velocity and acceleration start at zero.

    ``x = 0.542 + 0.1 cos t + 0.01 t + e^-t (0.1 - 0.09 cos t)``,
    ``y = -0.15 (sin t + e^-t cos t - 1)``, ``z = 0.105 + (t + e^-t cos t) / 40``,
    ``a = pi - 0.00763 r``, ``b = -0.00763 r``, ``g = pi/2 + 0.061 r`` with
    ``r = t - 1 + e^-t cos t``.
    """

    moving = True

    def pose(self, t: float) -> np.ndarray:
        """``F_M_O(t)`` from the compact pose ``[x, y, z, a, b, g]`` above.

        Parameters
        ----------
        t : float
            Time (s) since the start of the tracking task.

        Returns
        -------
        ndarray, shape (4, 4)
            Pose of the object frame O in the base/world frame F, with
            ``R = Rx(a) Ry(b) Rz(g)`` (docs/conventions.md sec. 3).
        """
        return pose_to_matrix(list(ellipsoidal_compact_pose(t)))

    def describe(self) -> dict:
        """The target's parameters, for the record of a run.

        Returns
        -------
        dict
            ``{"kind": "ellipsoidal", "section": "10.1 v"}`` (the motion has no parameters).
        """
        return {"kind": "ellipsoidal", "section": "10.1 v"}


TARGETS = ("static", "ellipsoidal")
