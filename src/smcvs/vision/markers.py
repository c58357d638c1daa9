"""The four-marker square target: model, synthetic images, dot detection and tracking.

This is the *image processing* part of the computer vision algorithm of Sec. 2: it turns a grey
image into the pixel coordinates ``(u_i, v_i)`` of the four markers, always in the order of the
model points ``O_p1..O_p4`` of Sec. 9.1 iv. The paper used ViSP's dot tracker (Sec. 11); here
the dots are found with OpenCV (Otsu threshold + connected components) and located by their
intensity-weighted centroid, and they are followed from frame to frame by nearest-neighbour
association with the previous frame.

Conventions: images are ``(height, width)`` ``uint8`` arrays; pixel ``(i, j)`` is centred on
``(u, v) = (j, i)``; dots are dark on a bright background by default. A dot that cannot be found
is reported by :class:`TrackingLost` (or :class:`DetectionError` at initialisation), never
replaced by a guess.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .._validate import as_matrix, as_transform, finite, nonnegative, positive
from ..errors import ParameterError, SmcvsError
from .camera import CameraParameters

__all__ = ["MarkerTarget", "DetectionError", "TrackingLost", "render_image", "dots_in_view",
           "dot_centroids", "detect_dots", "order_square", "DotTracker", "check_image"]


class DetectionError(SmcvsError, RuntimeError):
    """The expected dots could not be found in an image.

    ``found`` and ``expected`` are kept as attributes of the same names.

    Parameters
    ----------
    message : str
        Human-readable description (the exception's text).
    found : int or None, optional
        Number of dots found (when the error is about the count).
    expected : int or None, optional
        Number of dots expected.
    """

    def __init__(self, message: str, found: int | None = None, expected: int | None = None):
        self.found = found
        self.expected = expected
        super().__init__(message)


class TrackingLost(DetectionError):
    """One or more tracked dots were not found near their previous position.

    The three parameters are kept as attributes of the same names (``lost`` as a tuple of
    int); ``found`` is ``n - len(lost)`` and ``expected`` is ``n``.

    Parameters
    ----------
    lost : sequence of int
        Indices (0-based, model order: 0 is ``O_p1``) of the dots that were lost.
    positions : ndarray, shape (n, 2)
        This frame's measurement (pixels): the dots still tracked, NaN rows for the lost ones.
    frame : int
        Index of the frame (number of :meth:`DotTracker.track` calls before this one).
    """

    def __init__(self, lost, positions: np.ndarray, frame: int):
        self.lost = tuple(int(i) for i in lost)
        self.positions = positions
        self.frame = frame
        super().__init__(f"frame {frame}: lost dot(s) {list(self.lost)} (0-based, model order)",
                         found=positions.shape[0] - len(self.lost), expected=positions.shape[0])


@dataclass(frozen=True)
class MarkerTarget:
    """Four circular dots on the vertices of a square of side ``side`` (object frame O).

    The dot centres are ``O_p1..O_p4 = (-s/2, -s/2, 0), (s/2, -s/2, 0), (s/2, s/2, 0),
    (-s/2, s/2, 0)`` (Sec. 9.1 iv); row ``i`` of :attr:`points` is ``O_p{i+1}``.

    Parameters
    ----------
    side : float
        Side of the square (m): 0.1 in simulation (Sec. 9.1 iv), 0.17 in the experiments
        (Sec. 11.1 v).
    dot_radius : float, optional
        Physical radius of each dot (m); default ``side / 10``. The paper does not give it.
    """

    side: float
    dot_radius: float | None = None

    def __post_init__(self):
        side = positive("side", self.side)
        r = side / 10.0 if self.dot_radius is None else positive("dot_radius", self.dot_radius)
        if r >= 0.4 * side:
            raise ParameterError("dot_radius", r, f"must be < 0.4 * side = {0.4 * side:g} m")
        object.__setattr__(self, "side", side)
        object.__setattr__(self, "dot_radius", r)

    @classmethod
    def paper_simulation(cls) -> "MarkerTarget":
        """The simulated target of Sec. 9.1 iv (side 0.1 m)."""
        return cls(0.1)

    @classmethod
    def paper_experiment(cls) -> "MarkerTarget":
        """The target displayed on the screen in the experiments, Sec. 11.1 v (side 0.17 m)."""
        return cls(0.17)

    @property
    def points(self) -> np.ndarray:
        """Dot centres ``O_p1..O_p4`` in the object frame, shape (4, 3)."""
        h = self.side / 2.0
        return np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])


# --------------------------------------------------------------------------------------------
# Synthetic images
# --------------------------------------------------------------------------------------------
def render_image(camera: CameraParameters, cMo, target: MarkerTarget, *, blur_sigma: float = 0.0,
                 noise_sigma: float = 0.0, occlude=(), rng=None, background: float = 220.0,
                 foreground: float = 30.0, supersample: int = 8, jitter_sigma: float = 0.0,
                 jitter=None) -> np.ndarray:
    """Grey image of the target at pose ``cMo`` as the camera sees it.

    Each dot is a disc of physical radius ``target.dot_radius`` on the plane ``z_O = 0``; pixels
    are back-projected onto that plane through the plane-to-image homography, so the dots are
    the exact perspective images of the discs (ellipses, not circles, when the target is
    tilted). Pixels crossed by an edge average ``supersample**2`` sub-samples, each
    anti-aliased by a linear ramp of the signed distance to the edge. A dot with a part behind
    the camera is not drawn; the target is drawn whichever side faces the camera.

    Parameters
    ----------
    camera : CameraParameters
        Intrinsics and resolution of the image (no distortion).
    cMo : ndarray, shape (4, 4)
        Pose of the object (target) frame O in the camera frame C.
    target : MarkerTarget
        Side of the square and radius of the dots.
    blur_sigma : float, optional
        Standard deviation (pixels) of a Gaussian blur applied before the noise (0: none).
    noise_sigma : float, optional
        Standard deviation (grey levels) of additive white Gaussian pixel noise (0: none).
    jitter_sigma : float, optional
        Standard deviation (pixels) of a random displacement of each dot's image, drawn per
        dot and per call (positional noise of the feature points; 0: none).
    jitter : array_like (4, 2), optional
        Explicit displacement (pixels) of each dot's image (instead of ``jitter_sigma``).
    occlude : int or sequence of int, optional
        Dots (0-based model order, 0 is ``O_p1``) left out of the image.
    rng : numpy.random.Generator or int, optional
        Source of the noise (a seed is accepted).
    background, foreground : float, optional
        Grey levels of the background and of the dots (0..255).
    supersample : int, optional
        Sub-samples per axis in the pixels crossed by a dot's edge (box-filter anti-aliasing);
        8 keeps the dot centroids within about 1e-3 pixel of the exact ellipse centres.

    Returns
    -------
    ndarray, shape (camera.height, camera.width), dtype uint8
    """
    cMo = as_transform("cMo", cMo)
    blur_sigma = nonnegative("blur_sigma", blur_sigma)
    noise_sigma = nonnegative("noise_sigma", noise_sigma)
    for name, level in (("background", background), ("foreground", foreground)):
        if not 0.0 <= finite(name, level) <= 255.0:
            raise ParameterError(name, level, "must be a grey level in [0, 255]")
    occluded = _indices("occlude", occlude, 4)
    if isinstance(supersample, bool) or not isinstance(supersample, (int, np.integer)) \
            or not 1 <= supersample <= 16:
        raise ParameterError("supersample", supersample, "must be an integer in 1..16")
    jitter_sigma = nonnegative("jitter_sigma", jitter_sigma)
    gen = np.random.default_rng(rng)
    if jitter is not None:
        shift = np.asarray(jitter, dtype=float)
        if shift.shape != (4, 2) or not np.all(np.isfinite(shift)):
            raise ParameterError("jitter", jitter, "must be a finite (4, 2) array of pixels")
    else:
        shift = gen.normal(0.0, jitter_sigma, (4, 2)) if jitter_sigma > 0 else np.zeros((4, 2))
    img = np.full(camera.shape, float(background), dtype=np.float32)
    # pixel -> target plane: G = (K [r1 r2 t])^-1 maps (u, v, 1) to (X, Y, 1) / depth
    H = camera.K @ np.column_stack((cMo[:3, 0], cMo[:3, 1], cMo[:3, 3]))
    if abs(np.linalg.det(H)) < 1e-12 * np.linalg.norm(H) ** 3:
        occluded = set(range(4))  # camera centre in the target plane: the target is a line
    else:
        G = np.linalg.inv(H)
    r = target.dot_radius
    square = r * np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
    pad = 2.0 + 4.0 * blur_sigma
    for k, centre in enumerate(target.points):
        if k in occluded:
            continue
        cP = (centre + 1.05 * square) @ cMo[:3, :3].T + cMo[:3, 3]
        if np.any(cP[:, 2] <= 1e-9):
            continue  # behind (or at) the camera: not seen
        uv = cP[:, :2] / cP[:, 2:] * [camera.px, camera.py] + [camera.u0, camera.v0] + shift[k]
        j0 = max(0, math.floor(uv[:, 0].min() - pad))
        j1 = min(camera.width - 1, math.ceil(uv[:, 0].max() + pad))
        i0 = max(0, math.floor(uv[:, 1].min() - pad))
        i1 = min(camera.height - 1, math.ceil(uv[:, 1].max() + pad))
        if j1 - j0 < 2 or i1 - i0 < 2:
            continue
        cover = _disc_coverage(G, centre[0], centre[1], r, np.arange(j0, j1 + 1.0) - shift[k, 0],
                               np.arange(i0, i1 + 1.0) - shift[k, 1], int(supersample))
        img[i0:i1 + 1, j0:j1 + 1] += cover * (float(foreground) - float(background))
    if blur_sigma > 0.0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma, borderType=cv2.BORDER_REPLICATE)
    if noise_sigma > 0.0:
        noise = gen.standard_normal(img.shape, dtype=np.float32)
        noise *= noise_sigma
        img += noise
    np.maximum(img, 0.0, out=img)
    return cv2.convertScaleAbs(img)  # rounds to nearest and saturates at 255


def dots_in_view(camera: CameraParameters, cMo, target: MarkerTarget,
                 margin: float = 1.0) -> np.ndarray:
    """Boolean mask (4,): dot ``k`` is wholly in front of the camera and inside the image.

    A dot counts as in view when the projection of the square circumscribing it lies at least
    ``margin`` pixels inside the image (conservative: the ellipse is inside that quadrilateral).

    Parameters
    ----------
    camera : CameraParameters
        Intrinsics and resolution of the image.
    cMo : array_like, shape (4, 4)
        Pose of the target's object frame O in the camera frame C.
    target : MarkerTarget
        Side of the square and radius of the dots.
    margin : float, optional
        Minimum distance (pixels) of the dot's circumscribed square from the image border,
        default 1 (see :meth:`~smcvs.vision.camera.CameraParameters.contains`).

    Returns
    -------
    ndarray of bool, shape (4,)
        Entry ``k`` (model order, 0 is ``O_p1``) is True when dot ``k`` is in view.

    Raises
    ------
    ParameterError
        If ``cMo`` is not a homogeneous transform.
    """
    cMo = as_transform("cMo", cMo)
    r = target.dot_radius
    square = r * np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]])
    out = np.zeros(4, dtype=bool)
    for k, centre in enumerate(target.points):
        cP = (centre + square) @ cMo[:3, :3].T + cMo[:3, 3]
        if np.all(cP[:, 2] > 1e-9):
            out[k] = bool(np.all(camera.contains(camera.project(cP), margin)))
    return out


def dot_centroids(camera: CameraParameters, cMo, target: MarkerTarget) -> np.ndarray:
    """Exact centres (pixels) of the perspective images of the dots, shape (4, 2).

    A tilted disc images as an ellipse whose centre (= area centroid) is not the projection of
    the disc centre. With ``H = K [r1 r2 t]`` the plane-to-image homography and ``C_o`` the
    conic of the disc edge, the image conic is ``H^-T C_o H^-1`` and its centre solves
    ``C[:2, :2] c = -C[:2, 2]``. This is what an intensity centroid measures; the difference
    with :meth:`~smcvs.vision.camera.CameraParameters.project_object` is the perspective bias
    of the dot centroids.

    Parameters
    ----------
    camera : CameraParameters
        Intrinsics of the camera (``K`` builds the homography).
    cMo : array_like, shape (4, 4)
        Pose of the target's object frame O in the camera frame C; the target plane must not
        contain the camera centre (the homography is then singular).
    target : MarkerTarget
        Side of the square and radius of the dots.

    Returns
    -------
    ndarray, shape (4, 2)
        Pixel coordinates ``(u, v)`` of the ellipse centres, in model order ``O_p1..O_p4``.

    Raises
    ------
    ParameterError
        If ``cMo`` is not a homogeneous transform, or the camera centre lies in the target
        plane (the plane-to-image homography is singular: the dots have no image).
    """
    cMo = as_transform("cMo", cMo)
    H = camera.K @ np.column_stack((cMo[:3, 0], cMo[:3, 1], cMo[:3, 3]))
    try:
        Hinv = np.linalg.inv(H)
    except np.linalg.LinAlgError:
        raise ParameterError("cMo", cMo, "puts the camera centre in the target plane "
                             "(singular homography: the dots have no image)") from None
    r2 = target.dot_radius ** 2
    out = np.empty((4, 2))
    for k, (cx, cy, _) in enumerate(target.points):
        Co = np.array([[1.0, 0.0, -cx], [0.0, 1.0, -cy], [-cx, -cy, cx * cx + cy * cy - r2]])
        C = Hinv.T @ Co @ Hinv
        out[k] = np.linalg.solve(C[:2, :2], -C[:2, 2])
    return out


def _disc_distance(G, cx, cy, r, U, V):
    """Signed distance (pixels, < 0 inside) from image points ``(U, V)`` to a disc's image edge.

    The distance to the edge is computed on the target plane, through the pixel-to-plane
    homography ``G``, and converted to pixels with the analytic gradient of that map (first
    order, exact on the edge). Points whose ray misses the plane's front side get ``+inf``.
    """
    w0 = G[0, 0] * U + G[0, 1] * V + G[0, 2]
    w1 = G[1, 0] * U + G[1, 1] * V + G[1, 2]
    w2 = G[2, 0] * U + G[2, 1] * V + G[2, 2]
    front = w2 > 0.0
    w2 = np.where(front, w2, 1.0)
    X, Y = w0 / w2, w1 / w2
    ox, oy = X - cx, Y - cy
    rho = np.hypot(ox, oy)
    # gradient of rho = |(X, Y) - c| with respect to (u, v), in metres per pixel
    gu = (ox * (G[0, 0] - X * G[2, 0]) + oy * (G[1, 0] - Y * G[2, 0])) / w2
    gv = (ox * (G[0, 1] - X * G[2, 1]) + oy * (G[1, 1] - Y * G[2, 1])) / w2
    grad = np.hypot(gu, gv) / np.maximum(rho, 1e-300)
    dist = (rho - r) / np.maximum(grad, 1e-300)
    return np.where(front, dist, np.inf)


def _disc_coverage(G, cx, cy, r, u, v, n):
    """Fraction of each pixel of the grid ``v x u`` covered by the image of a disc.

    Pixels whose centre lies more than one pixel from the edge are fully in or out; the others
    average ``n x n`` sub-samples, each a linear ramp of width ``1 / n`` across the edge.
    """
    U, V = np.meshgrid(u, v)
    dist = _disc_distance(G, cx, cy, r, U, V)
    cover = (dist < 0.0).astype(np.float64)
    edge = np.abs(dist) < 1.0
    if n == 1:
        cover[edge] = np.clip(0.5 - dist[edge], 0.0, 1.0)
    elif edge.any():
        off = (np.arange(n) + 0.5) / n - 0.5
        du, dv = (a.ravel() for a in np.meshgrid(off, off))
        d = _disc_distance(G, cx, cy, r, U[edge][:, None] + du, V[edge][:, None] + dv)
        cover[edge] = np.clip(0.5 - n * d, 0.0, 1.0).mean(axis=1)
    return cover


# --------------------------------------------------------------------------------------------
# Detection
# --------------------------------------------------------------------------------------------
def detect_dots(image, *, dark: bool = True, min_area: int = 8, max_area: int | None = None,
                min_contrast: float = 20.0, margin: int = 3,
                reject_border: bool = True) -> np.ndarray:
    """Sub-pixel centres of the dots (blobs) of a grey image, shape (M, 2), in raster order.

    Steps: the background level is the image median (the dots must cover less than half of
    the image); dots are the connected components
    (8-connectivity) of Otsu's threshold with an area in ``[min_area, max_area]``; each dot's
    centre is the centroid of the contrast ``background - I`` (``I - background`` for bright dots)
    over its bounding box grown by ``margin`` pixels (to include blurred, anti-aliased edges),
    other blobs' pixels excluded. Background pixels enter with zero-mean noise weights, which
    keeps the centroid unbiased under pixel noise.

    Parameters
    ----------
    image : ndarray, shape (H, W), dtype uint8
        The grey image to search.
    dark : bool, optional
        Dots darker (default) or brighter than the background.
    min_area, max_area : int, optional
        Accepted blob areas (pixels above threshold).
    min_contrast : float, optional
        Minimum grey-level difference between the background and the most contrasted pixel;
        below it the image is taken as empty (no Otsu split of pure noise).
    margin : int, optional
        Border (pixels) added around each blob for the centroid; use about ``3 * blur`` + 2.
    reject_border : bool, optional
        Drop blobs that touch the image border: a dot cut by the border has a biased
        centroid, so it is reported missing rather than measured wrong (default True).

    Returns
    -------
    ndarray, shape (M, 2)
        ``(u, v)`` of each dot; ``M`` may be 0.
    """
    image = check_image(image)
    min_area = int(positive("min_area", min_area))
    max_area = image.size if max_area is None else int(positive("max_area", max_area))
    margin = int(nonnegative("margin", margin))
    min_contrast = nonnegative("min_contrast", min_contrast)
    hist = np.bincount(image.ravel(), minlength=256)
    bg = float(np.searchsorted(np.cumsum(hist), image.size / 2.0))
    levels = np.flatnonzero(hist)
    extreme = float(levels[0] if dark else levels[-1])
    if abs(bg - extreme) < min_contrast:
        return np.empty((0, 2))
    kind = cv2.THRESH_BINARY_INV if dark else cv2.THRESH_BINARY
    _, mask = cv2.threshold(image, 0, 255, kind | cv2.THRESH_OTSU)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    sign = 1.0 if dark else -1.0
    h, w = image.shape
    found = []
    for lab in range(1, n):
        x, y, bw, bh, area = stats[lab]
        if not (min_area <= area <= max_area):
            continue
        if reject_border and (x == 0 or y == 0 or x + bw == w or y + bh == h):
            continue
        i0, i1 = max(0, y - margin), min(h, y + bh + margin)
        j0, j1 = max(0, x - margin), min(w, x + bw + margin)
        weight = sign * (bg - image[i0:i1, j0:j1].astype(np.float64))
        other = labels[i0:i1, j0:j1]
        weight[(other != 0) & (other != lab)] = 0.0
        total = weight.sum()
        if total <= 0.0:
            continue
        u = (weight.sum(axis=0) @ np.arange(j0, j1)) / total
        v = (weight.sum(axis=1) @ np.arange(i0, i1)) / total
        found.append((u, v))
    return np.array(found, dtype=float).reshape(-1, 2)


def order_square(uv) -> np.ndarray:
    """Put four image dots in the model order ``O_p1..O_p4`` (initial ordering rule).

    ``O_p1`` is the dot seen towards the top-left of the centroid (image direction closest to
    ``(-1, -1)``, v pointing down), then the others by increasing image angle (clockwise on the
    screen): top-right ``O_p2``, bottom-right ``O_p3``, bottom-left ``O_p4``. This matches the
    model when the target faces the camera with its x axis roughly along +u and y along +v
    (``cRo`` close to a rotation about the optical axis by less than 45 deg), as at the desired
    poses of Secs. 9-11 (``cRo = I``). Otherwise give :meth:`DotTracker.initialize` a guess.

    Parameters
    ----------
    uv : array_like, shape (4, 2)
        Pixel coordinates ``(u, v)`` of the four dots, in any order (e.g. the raster order of
        :func:`detect_dots`).

    Returns
    -------
    ndarray, shape (4, 2)
        The same points, reordered.

    Raises
    ------
    ParameterError
        If ``uv`` is not a finite (4, 2) array.
    """
    uv = as_matrix("uv", uv, (4, 2))
    d = uv - uv.mean(axis=0)
    ang = np.arctan2(d[:, 1], d[:, 0])
    start = int(np.argmin(np.abs(np.angle(np.exp(1j * (ang + 0.75 * math.pi))))))
    order = np.argsort(np.mod(ang - ang[start], 2.0 * math.pi), kind="stable")
    return uv[order]


# --------------------------------------------------------------------------------------------
# Tracking
# --------------------------------------------------------------------------------------------
class DotTracker:
    """Follow ``n_dots`` dots over a sequence of images, keeping their order.

    Each frame, the dots are detected (:func:`detect_dots`) and every tracked dot takes the
    nearest detection within ``gate`` pixels of its previous position. A dot with no detection
    inside its gate, or two dots claiming the same detection, raise :class:`TrackingLost`; the
    dots still found are updated, the lost ones keep their last position so that they are picked
    up again when they reappear nearby.

    Parameters
    ----------
    n_dots : int, optional
        Number of dots (4 for the paper's target).
    gate : float, optional
        Largest motion (pixels) of a dot between two frames. Default: half the smallest distance
        between two tracked dots, so that no detection can be claimed by two dots. Motion that
        carries every dot near a neighbour's old place within one frame (a quarter turn of the
        square) looks like no motion to any frame-to-frame association and goes unnoticed:
        the frame rate must keep the image motion per frame below the gate.
    shape : tuple of int, optional
        Expected image shape ``(height, width)``; default: the first image's.
    **detect_options
        Passed to :func:`detect_dots` (``dark``, ``min_area``, ``max_area``, ``margin`` ...).

    Examples
    --------
    >>> tracker = DotTracker()                                  # doctest: +SKIP
    >>> uv0 = tracker.initialize(first_image)                   # doctest: +SKIP
    >>> uv = tracker.track(next_image)  # (4, 2), model order   # doctest: +SKIP
    """

    def __init__(self, n_dots: int = 4, *, gate: float | None = None, shape=None,
                 **detect_options):
        if isinstance(n_dots, bool) or not isinstance(n_dots, (int, np.integer)) or n_dots < 1:
            raise ParameterError("n_dots", n_dots, "must be a positive integer")
        self.n_dots = int(n_dots)
        self.gate = None if gate is None else positive("gate", gate)
        self.shape = None if shape is None else _shape(shape)
        detect_dots(np.zeros((3, 3), np.uint8), **detect_options)  # validate the options now
        self.detect_options = detect_options
        self._uv: np.ndarray | None = None
        self.frame = 0

    @property
    def positions(self) -> np.ndarray | None:
        """Last known dot positions ``(n_dots, 2)`` (model order), ``None`` before initialising."""
        return None if self._uv is None else self._uv.copy()

    def initialize(self, image, guess=None) -> np.ndarray:
        """Detect the dots of the first image and fix their order.

        Parameters
        ----------
        image : ndarray, shape (H, W), dtype uint8
            The first grey image; it fixes the expected shape unless ``shape`` was given.
        guess : array_like, shape (n_dots, 2), optional
            Approximate positions in model order (e.g. the projection of the target at a rough
            pose); each is matched to a distinct detection (optimal assignment). Without a guess
            exactly ``n_dots`` = 4 dots must be found and :func:`order_square` orders them.

        Returns
        -------
        ndarray, shape (n_dots, 2)
            Pixel coordinates ``(u, v)`` of the dots in model order (a copy of the tracker's
            state). The frame counter restarts at 0.

        Raises
        ------
        DetectionError
            If the number of dots found does not fit.
        ParameterError
            If ``guess`` is missing while ``n_dots != 4``, or is not a finite (n_dots, 2)
            array.
        """
        image = self._check(image)
        dots = detect_dots(image, **self.detect_options)
        n = self.n_dots
        if guess is None:
            if n != 4:
                raise ParameterError("guess", guess, "is required unless n_dots == 4")
            if dots.shape[0] != 4:
                raise DetectionError(f"found {dots.shape[0]} dot(s), expected 4",
                                     found=dots.shape[0], expected=4)
            uv = order_square(dots)
        else:
            guess = as_matrix("guess", guess, (n, 2))
            if dots.shape[0] < n:
                raise DetectionError(f"found {dots.shape[0]} dot(s), expected {n}",
                                     found=dots.shape[0], expected=n)
            from scipy.optimize import linear_sum_assignment  # 0.7 s of import: on use
            rows, cols = linear_sum_assignment(np.linalg.norm(guess[:, None] - dots[None], axis=2))
            uv = dots[cols[np.argsort(rows)]]
        self._uv = uv
        self.frame = 0
        return uv.copy()

    def track(self, image) -> np.ndarray:
        """Dot positions ``(n_dots, 2)`` in model order in the next image.

        Parameters
        ----------
        image : ndarray, shape (H, W), dtype uint8
            The next grey image, of the same shape as the previous ones.

        Returns
        -------
        ndarray, shape (n_dots, 2)
            Pixel coordinates ``(u, v)`` of every dot, in model order.

        Raises
        ------
        TrackingLost
            If a dot is not found within its gate (occluded, out of the image, moved too far).
        DetectionError
            If the tracker was not initialised.
        """
        if self._uv is None:
            raise DetectionError("the tracker is not initialised: call initialize() first")
        image = self._check(image)
        prev = self._uv
        dots = detect_dots(image, **self.detect_options)
        gate = self.gate if self.gate is not None else 0.5 * _min_spacing(prev)
        new = np.full_like(prev, np.nan)
        if dots.shape[0] > 0:
            dist = np.linalg.norm(prev[:, None] - dots[None], axis=2)
            nearest = np.argmin(dist, axis=1)
            ok = dist[np.arange(prev.shape[0]), nearest] <= gate
            claims = np.bincount(nearest[ok], minlength=dots.shape[0])
            ok &= claims[nearest] == 1
            new[ok] = dots[nearest[ok]]
        frame = self.frame
        self.frame += 1
        lost = np.flatnonzero(np.isnan(new[:, 0]))
        self._uv = np.where(np.isnan(new), prev, new)
        if lost.size:
            raise TrackingLost(lost, new, frame)
        return new

    def _check(self, image) -> np.ndarray:
        image = check_image(image, self.shape)
        if self.shape is None:
            self.shape = image.shape
        return image


def check_image(image, shape=None) -> np.ndarray:
    """Return ``image`` if it is a 2-D ``uint8`` array (of ``shape`` when given).

    Parameters
    ----------
    image : ndarray
        The candidate grey image.
    shape : tuple of int, optional
        Required shape ``(height, width)``; None (default) accepts any 2-D shape.

    Returns
    -------
    ndarray, shape (height, width), dtype uint8
        ``image`` itself (not a copy).

    Raises
    ------
    ParameterError
        If ``image`` is not a NumPy array, not ``uint8``, not 2-D, or not of ``shape``.
    """
    if not isinstance(image, np.ndarray):
        raise ParameterError("image", type(image).__name__, "must be a NumPy array")
    if image.dtype != np.uint8:
        raise ParameterError("image", f"dtype {image.dtype}", "must be a uint8 grey image")
    if image.ndim != 2:
        raise ParameterError("image", f"shape {image.shape}",
                             "must be a 2-D grey image (height, width)")
    if shape is not None and image.shape != tuple(shape):
        raise ParameterError("image", f"shape {image.shape}", f"must have shape {tuple(shape)}")
    return image


def _shape(shape) -> tuple[int, int]:
    try:
        h, w = (int(s) for s in shape)
    except (TypeError, ValueError):
        raise ParameterError("shape", shape, "must be (height, width)") from None
    if h <= 0 or w <= 0:
        raise ParameterError("shape", shape, "must be positive")
    return (h, w)


def _indices(name: str, value, n: int) -> set[int]:
    items = [value] if isinstance(value, (int, np.integer)) else list(value)
    out = set()
    for i in items:
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < n:
            raise ParameterError(name, value, f"must be dot indices in 0..{n - 1}")
        out.add(int(i))
    return out


def _min_spacing(uv: np.ndarray) -> float:
    if uv.shape[0] < 2:
        return math.inf
    d = np.linalg.norm(uv[:, None] - uv[None], axis=2)
    return float(d[np.triu_indices(uv.shape[0], 1)].min())
