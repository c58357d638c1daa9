"""Compiled dot centroids of the fast twin (``Vision(mode='centroids')``), as
:mod:`smcvs.vision.disc_centroids` computes them (Numba).

* :func:`disc_images`: each dot's image, the ellipse of the conic ``C = G^T C_o G`` with
  ``G = (K [r1 r2 t])^-1``: centre (the area centroid, ``-A^-1 b``), bounding-box half-widths
  and area; the statuses where the reference raises (a disc not wholly in front of the
  camera, a singular homography, an image that is not an ellipse);
* :func:`centroids`: ``VisionPipeline._centroids``: the lost-blob test (a blob touching the image
  border or smaller than ``_MIN_AREA``), the first-order centroid covariance of the pixel noise
  (``centroid_covariance``: window moments, ``s^2 = sigma^2 + 1/12``, ``W = contrast x area``)
  and its Cholesky factor applied to the pre-drawn normals, then the i.i.d. ``centroid_noise``.

The same formulas in the same order; the 3x3 inverse by the adjugate (NumPy's ``inv`` is LU),
so the floats agree to rounding.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

from ._fast_cache import flush_stale_cache

#: statuses of :func:`disc_images` / :func:`centroids`
D_OK, D_BEHIND, D_SINGULAR, D_NOT_ELLIPSE, D_LOST = 0, 1, 2, 3, 4
#: ``disc_centroids.BLOB_GROW`` and ``vision_thread._MIN_AREA``
BLOB_GROW, MIN_AREA = 0.2, 8


@njit(cache=True)
def disc_images(cam, cMo, points, r, centres, half, area):
    """The ellipses of the four dots at ``cMo`` into ``centres`` (4, 2), ``half`` (4, 2) and
    ``area`` (4); ``cam = [px, py, u0, v0]``, ``r`` the dot radius. Returns a ``D_*`` status."""
    reach = r * math.hypot(cMo[2, 0], cMo[2, 1])
    for p in range(4):
        z = points[p, 0] * cMo[2, 0] + points[p, 1] * cMo[2, 1] + points[p, 2] * cMo[2, 2] \
            + cMo[2, 3]
        if z - reach <= 1e-9:
            return D_BEHIND
    H = np.empty((3, 3))
    for i in range(3):
        for j, c in enumerate((0, 1, 3)):
            H[i, j] = cMo[i, c]
    for j in range(3):  # K @ [r1 r2 t]
        h0, h1, h2 = H[0, j], H[1, j], H[2, j]
        H[0, j] = cam[0] * h0 + cam[2] * h2
        H[1, j] = cam[1] * h1 + cam[3] * h2
        H[2, j] = h2
    det = (H[0, 0] * (H[1, 1] * H[2, 2] - H[1, 2] * H[2, 1])
           - H[0, 1] * (H[1, 0] * H[2, 2] - H[1, 2] * H[2, 0])
           + H[0, 2] * (H[1, 0] * H[2, 1] - H[1, 1] * H[2, 0]))
    if det == 0.0 or not math.isfinite(det):
        return D_SINGULAR
    G = np.empty((3, 3))
    G[0, 0] = (H[1, 1] * H[2, 2] - H[1, 2] * H[2, 1]) / det
    G[0, 1] = (H[0, 2] * H[2, 1] - H[0, 1] * H[2, 2]) / det
    G[0, 2] = (H[0, 1] * H[1, 2] - H[0, 2] * H[1, 1]) / det
    G[1, 0] = (H[1, 2] * H[2, 0] - H[1, 0] * H[2, 2]) / det
    G[1, 1] = (H[0, 0] * H[2, 2] - H[0, 2] * H[2, 0]) / det
    G[1, 2] = (H[0, 2] * H[1, 0] - H[0, 0] * H[1, 2]) / det
    G[2, 0] = (H[1, 0] * H[2, 1] - H[1, 1] * H[2, 0]) / det
    G[2, 1] = (H[0, 1] * H[2, 0] - H[0, 0] * H[2, 1]) / det
    G[2, 2] = (H[0, 0] * H[1, 1] - H[0, 1] * H[1, 0]) / det
    a = np.empty(3)
    b = np.empty(3)
    C = np.empty((3, 3))
    for p in range(4):
        for k in range(3):
            a[k] = G[0, k] - points[p, 0] * G[2, k]
            b[k] = G[1, k] - points[p, 1] * G[2, k]
        for i in range(3):
            for j in range(3):
                C[i, j] = a[i] * a[j] + b[i] * b[j] - (r * r) * (G[2, i] * G[2, j])
        A00, A01, A11 = C[0, 0], C[0, 1], C[1, 1]
        b0, b1, f = C[0, 2], C[1, 2], C[2, 2]
        d = A00 * A11 - A01 * A01
        if d <= 0.0:
            return D_NOT_ELLIPSE
        u = (-A11 * b0 + A01 * b1) / d
        v = (A01 * b0 - A00 * b1) / d
        k = abs(-(f + b0 * u + b1 * v))
        centres[p, 0], centres[p, 1] = u, v
        half[p, 0], half[p, 1] = math.sqrt(k * A11 / d), math.sqrt(k * A00 / d)
        area[p] = math.pi * k / math.sqrt(d)
    return D_OK


@njit(cache=True)
def _moments(a, b, c):
    """``sum (j - c)``, ``sum (j - c)^2`` and the count for the integers ``j = a..b``."""
    n = b - a + 1.0
    s1 = 0.5 * n * (a + b)
    s2 = (b * (b + 1.0) * (2.0 * b + 1.0) - (a - 1.0) * a * (2.0 * a - 1.0)) / 6.0
    return s1 - n * c, s2 - 2.0 * c * s1 + n * c * c, n


@njit(cache=True)
def centroids(cam, wh, cMo, points, r, noise_sigma, contrast, margin, cn, z, zc, uv, lost):
    """``VisionPipeline._centroids(cMo)`` into ``uv`` (4, 2): the discs' centres, refused
    (``D_LOST``, ``lost`` (4) flags the dots) as ``detect_dots`` refuses a blob, plus the
    pixel noise's centroid noise (``z`` (4, 2) normals, with ``noise_sigma > 0``) and
    ``cn`` times ``zc`` (the i.i.d. ``centroid_noise``). ``wh = (width, height)``."""
    c = np.empty((4, 2))
    h = np.empty((4, 2))
    area = np.empty(4)
    st = disc_images(cam, cMo, points, r, c, h, area)
    if st != D_OK:
        return st
    box = np.empty((4, 4))
    any_lost = False
    for p in range(4):
        box[p, 0] = math.ceil(c[p, 0] - h[p, 0] - BLOB_GROW)
        box[p, 1] = math.floor(c[p, 0] + h[p, 0] + BLOB_GROW)
        box[p, 2] = math.ceil(c[p, 1] - h[p, 1] - BLOB_GROW)
        box[p, 3] = math.floor(c[p, 1] + h[p, 1] + BLOB_GROW)
        lost[p] = (box[p, 0] <= 0 or box[p, 2] <= 0 or box[p, 1] >= wh[0] - 1
                   or box[p, 3] >= wh[1] - 1 or area[p] < MIN_AREA)
        any_lost = any_lost or lost[p]
        uv[p, 0], uv[p, 1] = c[p, 0], c[p, 1]
    if any_lost:
        return D_LOST
    if noise_sigma > 0.0:
        s2 = noise_sigma * noise_sigma + 1.0 / 12.0
        for p in range(4):
            j0 = float(max(0.0, box[p, 0] - margin))
            j1 = float(min(wh[0] - 1, box[p, 1] + margin))
            i0 = float(max(0.0, box[p, 2] - margin))
            i1 = float(min(wh[1] - 1, box[p, 3] + margin))
            su1, su2, nu = _moments(j0, j1, c[p, 0])
            sv1, sv2, nv = _moments(i0, i1, c[p, 1])
            scale = s2 / (contrast * area[p]) ** 2
            c00, c11, c01 = scale * nv * su2, scale * nu * sv2, scale * su1 * sv1
            l00 = math.sqrt(c00)
            l10 = c01 / (l00 if l00 > 0.0 else 1.0)
            l11 = math.sqrt(max(c11 - l10 * l10, 0.0))
            uv[p, 0] = uv[p, 0] + l00 * z[p, 0]
            uv[p, 1] = uv[p, 1] + (l10 * z[p, 0] + l11 * z[p, 1])
    if cn > 0.0:
        for p in range(4):
            uv[p, 0] = uv[p, 0] + cn * zc[p, 0]
            uv[p, 1] = uv[p, 1] + cn * zc[p, 1]
    return D_OK


# Numba's cache: this module's kernels are keyed on this file only (see _fast_cache); the twin's
# kernel lists it in its own digest (_fast_twin._MODULES).
SHARED_FORMULAS = ()
_MODULES = ()
_FLUSH = (sys.modules[__name__],)
run_one = disc_images       # the kernel whose cache directory holds the digest stamp
flush_stale_cache(sys.modules[__name__])
