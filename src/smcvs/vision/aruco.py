"""ArUco / AprilTag square markers as the target: model, printed pattern, corner detection.

The paper's target is four dots on a square (Sec. 9.1 iv, 11.1 v; :mod:`smcvs.vision.markers`).
A fiducial marker (``cv2.aruco``: ArUco dictionaries such as ``DICT_4X4_50``, or AprilTag
``DICT_APRILTAG_36h11``) gives the same four points, the corners of its outer black square, with
an identity, so a real cell is robust to lighting and other blobs, and a partial view is
*rejected with a reason* instead of measured wrong.

Frame and order: the marker's frame O is the paper's target frame, centred on the marker, x to
the right and y down on the printed marker (z into it, away from a camera that faces it: at
``cRo = I`` the marker is seen upright). ArUco returns the corners clockwise from the top-left
of the printed marker, which is the model order ``O_p1..O_p4`` of
:class:`~smcvs.vision.markers.MarkerTarget` with ``side`` the marker's side: the pose comes from
the same :func:`~smcvs.vision.pose.estimate_pose` (without the dot-centroid correction: corners
are points). OpenCV's own marker frame (z out of the marker, y up) is this one turned by pi
about x.

Corner accuracy: OpenCV's sub-pixel refinement (``cornerSubPix`` on the marker's convex
corners) is biased towards the inside of the marker by about 0.1-0.2 px with a blurred image
(measured on the renderer of :mod:`smcvs.vision.planar_render`: 1.3 mm of depth error at
0.5 m for a 0.1 m marker). :func:`refine_corners` therefore refines each corner as the
intersection of the two adjacent edges, each a total-least-squares line through the sub-pixel
mid-level crossings of intensity profiles across the edge (unbiased for a straight edge under a
symmetric blur); with the camera given, the edge points are undistorted first, so that the
edges are straight lines, and the corners distorted back.

Rejection reasons (:data:`ARUCO_REJECT_REASONS`): ``'not-found'`` (no square candidate with this
id), ``'undecoded'`` (no marker decoded, but square candidates were found: occluded, blurred,
damaged; a view with other markers decoded is ``'not-found'``), ``'duplicate'`` (the id seen twice: ambiguous), ``'at-border'`` (a corner
within ``border`` pixels of the image edge: the marker is cut by it).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .._validate import positive
from ..errors import ParameterError
from .markers import DetectionError, MarkerTarget, check_image

__all__ = ["ArucoTarget", "MarkerRejected", "ARUCO_REJECT_REASONS", "detect_aruco",
           "refine_corners", "ARUCO_DICTIONARIES"]

#: OpenCV's predefined dictionaries by name (``DICT_4X4_50``, ``DICT_APRILTAG_36h11``, ...).
ARUCO_DICTIONARIES = {name: getattr(cv2.aruco, name) for name in dir(cv2.aruco)
                      if name.startswith("DICT_")}

#: Why a marker view is rejected (see the module notes).
ARUCO_REJECT_REASONS = ("not-found", "undecoded", "duplicate", "at-border")


class MarkerRejected(DetectionError):
    """The marker was not measured in this image; ``reason`` is one of
    :data:`ARUCO_REJECT_REASONS`.

    Parameters
    ----------
    message : str
        What was seen.
    reason : str
        The rejection code.
    """

    def __init__(self, message: str, reason: str):
        if reason not in ARUCO_REJECT_REASONS:
            raise ParameterError("reason", reason, f"must be one of {ARUCO_REJECT_REASONS}")
        self.reason = reason
        super().__init__(f"{message} [{reason}]", found=0, expected=1)


@dataclass(frozen=True)
class ArucoTarget:
    """One square fiducial marker of an OpenCV dictionary.

    Parameters
    ----------
    side : float
        Side of the marker's outer black square (m), > 0 (OpenCV's ``markerLength``).
    marker_id : int, optional
        Identity of the marker in the dictionary, default 0.
    dictionary : str, optional
        OpenCV dictionary name, default ``'DICT_4X4_50'`` (``'DICT_APRILTAG_36h11'`` for
        AprilTags).
    """

    side: float
    marker_id: int = 0
    dictionary: str = "DICT_4X4_50"

    def __post_init__(self):
        object.__setattr__(self, "side", positive("side", self.side))
        if self.dictionary not in ARUCO_DICTIONARIES:
            raise ParameterError("dictionary", self.dictionary,
                                 "must be an OpenCV ArUco dictionary, e.g. DICT_4X4_50 or "
                                 "DICT_APRILTAG_36h11")
        size = self._dict().bytesList.shape[0]
        mid = self.marker_id
        if isinstance(mid, bool) or not isinstance(mid, (int, np.integer)) or not 0 <= mid < size:
            raise ParameterError("marker_id", mid, f"must be an integer in 0..{size - 1} "
                                 f"for {self.dictionary}")
        object.__setattr__(self, "marker_id", int(mid))

    def _dict(self):
        return cv2.aruco.getPredefinedDictionary(ARUCO_DICTIONARIES[self.dictionary])

    @property
    def square(self) -> MarkerTarget:
        """The square of the four corners as a :class:`MarkerTarget` (for the pose)."""
        return MarkerTarget(self.side)

    @property
    def points(self) -> np.ndarray:
        """The corners ``O_p1..O_p4`` in the marker frame, shape (4, 3) (m)."""
        return self.square.points

    def texture(self, texels: int = 10) -> tuple[np.ndarray, float, tuple]:
        """The printed marker with a white quiet zone of one cell on each side.

        Parameters
        ----------
        texels : int, optional
            Texels per marker cell (bit), default 10.

        Returns
        -------
        texture, texel, origin
            For :func:`smcvs.vision.planar_render.render_planar`.
        """
        d = self._dict()
        cells = d.markerSize + 2  # with the one-bit black border
        n = cells * int(texels)
        img = cv2.aruco.generateImageMarker(d, self.marker_id, n, borderBits=1)
        q = int(texels)
        tex = np.full((n + 2 * q, n + 2 * q), 255, np.uint8)
        tex[q:-q, q:-q] = img
        texel = self.side / n
        return tex, texel, (-self.side / 2 - q * texel, -self.side / 2 - q * texel)

    def detector(self) -> "cv2.aruco.ArucoDetector":
        """OpenCV's detector for this dictionary, with sub-pixel corner refinement."""
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        params.cornerRefinementWinSize = 5
        params.cornerRefinementMaxIterations = 100
        params.cornerRefinementMinAccuracy = 0.001
        return cv2.aruco.ArucoDetector(self._dict(), params)


def detect_aruco(image, target: ArucoTarget, detector=None, border: float = 4.0,
                 camera=None, refine: bool = True) -> np.ndarray:
    """The four corners of ``target`` in a grey image, in model order ``O_p1..O_p4``.

    Parameters
    ----------
    image : ndarray, shape (H, W), dtype uint8
        The grey image (as the camera gave it: distorted; the pose undistorts).
    target : ArucoTarget
        The marker to find.
    detector : cv2.aruco.ArucoDetector, optional
        A detector to reuse (default ``target.detector()``).
    border : float, optional
        Corners closer than this to the image edge (pixels) reject the view, default 4
        (OpenCV itself drops candidates within 3 px of it).
    camera : CameraParameters, optional
        The camera (its distortion straightens the edges for :func:`refine_corners`).
    refine : bool, optional
        Refine the corners by edge-line intersection (:func:`refine_corners`), default True.

    Returns
    -------
    ndarray, shape (4, 2)
        Pixel coordinates ``(u, v)`` of the corners.

    Raises
    ------
    MarkerRejected
        With ``reason`` in :data:`ARUCO_REJECT_REASONS`.
    ParameterError
        If ``image`` is not a 2-D uint8 array.
    """
    image = check_image(image)
    det = target.detector() if detector is None else detector
    corners, ids, rejected = det.detectMarkers(image)
    ids = np.array([], int) if ids is None else np.ravel(ids)
    hits = [c.reshape(4, 2).astype(float) for c, i in zip(corners, ids) if i == target.marker_id]
    if not hits:
        others = sorted(set(int(i) for i in ids))
        seen = f"; other ids seen: {others}" if others else ""
        if len(rejected) and not others:
            raise MarkerRejected(f"marker {target.marker_id} of {target.dictionary} not decoded: "
                                 f"{len(rejected)} square candidate(s) did not decode (occluded, "
                                 f"blurred or damaged?){seen}", "undecoded")
        raise MarkerRejected(f"marker {target.marker_id} of {target.dictionary} not found{seen}",
                             "not-found")
    if len(hits) > 1:
        raise MarkerRejected(f"marker {target.marker_id} seen {len(hits)} times", "duplicate")
    uv = hits[0]
    h, w = image.shape
    lo = border - 0.5
    if np.any(uv[:, 0] < lo) or np.any(uv[:, 1] < lo) or np.any(uv[:, 0] > w - 0.5 - border) \
            or np.any(uv[:, 1] > h - 0.5 - border):
        raise MarkerRejected(f"marker {target.marker_id} touches the image border", "at-border")
    if refine:
        uv = refine_corners(image, uv, cells=target._dict().markerSize + 2, camera=camera)
    return uv


def refine_corners(image, uv, cells: int = 6, camera=None, max_shift: float = 1.5) -> np.ndarray:
    """Corners of a dark quadrilateral as the intersections of its sub-pixel edge lines.

    Along each side (the middle 70 %), intensity profiles across the edge (bilinear samples
    every 0.25 px, half-length ``min(3, 0.3 * cell)`` px with ``cell`` the side over ``cells``)
    give the sub-pixel crossing of the mid-level between their darkest and brightest values;
    a total-least-squares line through them (in ideal pinhole pixels when ``camera`` has
    distortion) and its neighbour's intersect at the corner.

    Parameters
    ----------
    image : ndarray, shape (H, W), dtype uint8
        The grey image.
    uv : ndarray, shape (4, 2)
        Initial corners, in order around the quadrilateral.
    cells : int, optional
        Cells across the marker (data bits + 2 border bits): bounds the profile length so
        that it stays within the black border and the white quiet zone.
    camera : CameraParameters, optional
        Camera whose distortion bends the edges (None: straight edges assumed).
    max_shift : float, optional
        A refined corner farther than this (px) from its initial value keeps the initial one.

    Returns
    -------
    ndarray, shape (4, 2)
        The refined corners (measured, distorted pixels).
    """
    img = image.astype(np.float32)
    lines = []
    dist = camera is not None and camera.has_distortion
    for k in range(4):
        P, Q = uv[k], uv[(k + 1) % 4]
        L = float(np.linalg.norm(Q - P))
        if L < 8.0:
            return uv
        d = (Q - P) / L
        n = np.array([-d[1], d[0]])
        half = min(3.0, 0.3 * L / max(int(cells), 1))
        offs = np.arange(-half, half + 1e-9, 0.25)
        fr = np.linspace(0.15, 0.85, max(8, int(L / 2)))
        base = P + fr[:, None] * (Q - P)
        pts = base[:, None, :] + offs[None, :, None] * n
        prof = cv2.remap(img, pts[..., 0].astype(np.float32), pts[..., 1].astype(np.float32),
                         cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        edge = []
        for row, b in zip(prof, base):
            lo, hi = float(row.min()), float(row.max())
            if hi - lo < 10.0:
                continue
            above = row >= 0.5 * (lo + hi)
            cross = np.flatnonzero(above[1:] != above[:-1])
            if cross.size != 1:
                continue
            i = int(cross[0])
            a, c = row[i] - 0.5 * (lo + hi), row[i + 1] - 0.5 * (lo + hi)
            o = offs[i] + 0.25 * a / (a - c)
            edge.append(b + o * n)
        if len(edge) < 4:
            return uv
        edge = np.array(edge)
        if dist:
            edge = camera.undistort_pixels(edge)
        c0 = edge.mean(axis=0)
        _, _, Vt = np.linalg.svd(edge - c0)
        lines.append((c0, Vt[0]))
    out = uv.copy()
    for k in range(4):
        (p1, d1), (p2, d2) = lines[k - 1], lines[k]
        A = np.column_stack((d1, -d2))
        if abs(np.linalg.det(A)) < 1e-6:
            continue
        s_ = np.linalg.solve(A, p2 - p1)
        corner = p1 + s_[0] * d1
        if dist:
            corner = camera.distort_normalized(camera.pixel_to_normalized(corner))[0]
        if np.linalg.norm(corner - uv[k]) <= max_shift:
            out[k] = corner
    return out
