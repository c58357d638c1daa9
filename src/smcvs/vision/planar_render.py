"""Images of a flat printed pattern (texture) as a camera with lens distortion sees it.

The four-dot renderer of :func:`smcvs.vision.markers.render_image` draws exact discs through a
distortion-free camera. Calibration boards and ArUco markers are printed patterns, and the
cameras they calibrate distort: :func:`render_planar` draws any grey texture lying on the plane
``z_O = 0`` of an object frame O, through OpenCV's distortion model.

Method (inverse mapping): every output sub-pixel ``(u, v)`` of the *distorted* image is mapped
to its ideal normalized ray ``(x, y, 1)`` (``cv2.undistortPoints``, iterated to 1e-12; computed
once per camera and cached), the ray is intersected with the pattern's plane through the
normalized plane-to-image homography ``[r1 r2 t]``, and the texture is sampled there (bilinear,
``cv2.remap``). ``supersample**2`` sub-pixels are averaged per pixel (box filter), then an
optional Gaussian blur and additive Gaussian noise are applied, as in ``render_image``.

Texture convention: texel ``(i, j)`` of a ``(rows, cols)`` texture covers
``x in [x0 + j s, x0 + (j + 1) s]``, ``y in [y0 + i s, y0 + (i + 1) s]`` of the plane, ``s`` the
texel size (m) and ``(x0, y0)`` the plane position of the texture's top-left corner; outside
the texture the plane shows ``background``.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

from .._validate import as_transform, finite, nonnegative, positive
from ..errors import ParameterError
from .camera import CameraParameters

__all__ = ["render_planar"]


@lru_cache(maxsize=2)
def _rays(camera: CameraParameters, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Ideal normalized coordinates ``(x, y)`` of the ``n x n`` sub-pixel centres, each
    ``(height * n, width * n)`` float64 (cached per camera and supersampling)."""
    off = (np.arange(n) + 0.5) / n - 0.5
    u = (np.arange(camera.width)[:, None] + off[None]).ravel()
    v = (np.arange(camera.height)[:, None] + off[None]).ravel()
    U, V = np.meshgrid(u, v)
    if camera.has_distortion:
        uv = camera.undistort_pixels(np.column_stack((U.ravel(), V.ravel())))
        U, V = uv[:, 0].reshape(U.shape), uv[:, 1].reshape(V.shape)
    x = (U - camera.u0) / camera.px
    y = (V - camera.v0) / camera.py
    x.setflags(write=False)
    y.setflags(write=False)
    return x, y


def render_planar(camera: CameraParameters, cMo, texture, texel: float, origin=(0.0, 0.0), *,
                  background: float = 255.0, supersample: int = 3, blur_sigma: float = 0.0,
                  noise_sigma: float = 0.0, rng=None) -> np.ndarray:
    """Grey image of a planar texture at pose ``cMo`` seen by ``camera`` (with its distortion).

    Parameters
    ----------
    camera : CameraParameters
        Intrinsics, resolution and distortion of the image.
    cMo : array_like, shape (4, 4)
        Pose of the pattern's frame O (pattern on its plane ``z_O = 0``) in the camera frame C.
    texture : ndarray, shape (rows, cols), dtype uint8
        The printed pattern (grey levels).
    texel : float
        Side of one texel on the plane (m), > 0.
    origin : (float, float), optional
        Plane coordinates ``(x0, y0)`` (m) of the texture's top-left corner; default (0, 0).
    background : float, optional
        Grey level seen outside the texture (and behind the camera), 0..255; default 255.
    supersample : int, optional
        Sub-pixels per axis averaged per pixel, 1..8; default 3.
    blur_sigma : float, optional
        Standard deviation (pixels) of a Gaussian blur (0: none).
    noise_sigma : float, optional
        Standard deviation (grey levels) of additive white Gaussian noise (0: none).
    rng : numpy.random.Generator or int, optional
        Source of the noise (a seed is accepted).

    Returns
    -------
    ndarray, shape (camera.height, camera.width), dtype uint8

    Raises
    ------
    ParameterError
        If ``cMo`` is not a transform, ``texture`` not a 2-D uint8 array, or an option is out
        of range.
    """
    cMo = as_transform("cMo", cMo)
    if not isinstance(texture, np.ndarray) or texture.dtype != np.uint8 or texture.ndim != 2:
        raise ParameterError("texture", getattr(texture, "shape", texture),
                             "must be a 2-D uint8 array")
    texel = positive("texel", texel)
    try:
        x0, y0 = (finite("origin", o) for o in origin)
    except TypeError:
        raise ParameterError("origin", origin, "must be a pair of numbers (m)") from None
    if not 0.0 <= finite("background", background) <= 255.0:
        raise ParameterError("background", background, "must be a grey level in [0, 255]")
    if isinstance(supersample, bool) or not isinstance(supersample, (int, np.integer)) \
            or not 1 <= supersample <= 8:
        raise ParameterError("supersample", supersample, "must be an integer in 1..8")
    blur_sigma = nonnegative("blur_sigma", blur_sigma)
    noise_sigma = nonnegative("noise_sigma", noise_sigma)
    n = int(supersample)
    x, y = _rays(camera, n)
    A = np.column_stack((cMo[:3, 0], cMo[:3, 1], cMo[:3, 3]))  # (x, y, 1) ~ A (X, Y, 1)
    if abs(np.linalg.det(A)) < 1e-12 * max(1.0, np.linalg.norm(A)) ** 3:
        img = np.full((camera.height * n, camera.width * n), float(background), np.float32)
    else:
        G = np.linalg.inv(A)
        w0 = G[0, 0] * x + G[0, 1] * y + G[0, 2]
        w1 = G[1, 0] * x + G[1, 1] * y + G[1, 2]
        w2 = G[2, 0] * x + G[2, 1] * y + G[2, 2]
        front = w2 > 1e-12
        w2 = np.where(front, w2, 1.0)
        mx = ((w0 / w2 - x0) / texel - 0.5).astype(np.float32)
        my = ((w1 / w2 - y0) / texel - 0.5).astype(np.float32)
        mx[~front] = -1e6
        img = cv2.remap(texture.astype(np.float32), mx, my, cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=float(background))
    if n > 1:
        img = cv2.resize(img, (camera.width, camera.height), interpolation=cv2.INTER_AREA)
    if blur_sigma > 0.0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma, borderType=cv2.BORDER_REPLICATE)
    if noise_sigma > 0.0:
        gen = np.random.default_rng(rng)
        img = img + gen.normal(0.0, noise_sigma, img.shape).astype(np.float32)
    np.clip(img, 0.0, 255.0, out=img)
    return cv2.convertScaleAbs(img)
