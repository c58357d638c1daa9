"""Camera calibration with OpenCV: boards, corner detection, intrinsics and distortion, YAML files.

The paper (Sec. 11.1 iv) gives the intrinsics of its camera; a real cell must measure its own.
:func:`calibrate_camera` finds a calibration board in each image (a chessboard with
``cv2.findChessboardCorners`` + ``cv2.cornerSubPix``, or a ChArUco board with
``cv2.aruco.CharucoDetector``) and runs ``cv2.calibrateCamera`` (Zhang's method: closed form
from the plane homographies, then Levenberg-Marquardt on the reprojection error). The result is
a :class:`~smcvs.vision.camera.CameraParameters` with OpenCV's distortion coefficients
``(k1, k2, p1, p2, k3)``, the RMS reprojection error over all corners, the per-image RMS and the
board pose ``cMo`` of every view. Images where the board is not found are listed with a reason,
never fatal (unless fewer than :data:`MIN_VIEWS` remain).

Files: :func:`write_intrinsics` writes OpenCV's YAML (or XML, by the file suffix) with the keys
of OpenCV's own calibration sample, readable by ``cv2.FileStorage``: ``image_width``,
``image_height``, ``camera_matrix`` (3x3), ``distortion_coefficients`` (1xN), ``rms``
(``avg_reprojection_error`` too) and ``nr_of_frames``; :func:`read_intrinsics` reads it back.

Board frame: OpenCV's, corner ``(i, j)`` (row ``i``, column ``j`` of inner corners) at
``(j s, i s, 0)``, ``s`` the square side (m).
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .._io import write_text
from .._validate import positive
from ..errors import ParameterError, SmcvsError
from ..spatial import thetau_to_rotation, transform
from .camera import CameraParameters

__all__ = ["Board", "parse_board", "find_board", "calibrate_camera", "calibrate_from_points",
           "CameraCalibration", "CalibrationError", "write_intrinsics", "read_intrinsics",
           "board_texture", "MIN_VIEWS"]

#: Fewest usable views ``calibrate_camera`` accepts (OpenCV needs 3 planar views in theory;
#: fewer than 5 leaves the distortion poorly determined).
MIN_VIEWS = 5

_ARUCO_DICTS = {name: getattr(cv2.aruco, name) for name in dir(cv2.aruco)
                if name.startswith("DICT_")}


class CalibrationError(SmcvsError, RuntimeError):
    """A calibration could not be computed (too few usable views or pairs, solver failure)."""


@dataclass(frozen=True)
class Board:
    """A planar calibration board.

    Parameters
    ----------
    kind : {'chessboard', 'charuco'}
        Plain chessboard (inner corners found by ``cv2.findChessboardCorners``) or ChArUco
        board (chessboard with ArUco markers in its white squares).
    cols, rows : int
        Chessboard: inner corners per row and per column (9x6 has 9 x 6 = 54 corners).
        ChArUco: squares along x and y (as ``cv2.aruco.CharucoBoard``).
    square : float
        Side of a square (m), > 0.
    marker : float, optional
        ChArUco only: side of the markers (m), ``0 < marker < square``.
    dictionary : str, optional
        ChArUco only: OpenCV dictionary name, default ``'DICT_4X4_50'``.
    """

    kind: str
    cols: int
    rows: int
    square: float
    marker: float | None = None
    dictionary: str = "DICT_4X4_50"

    def __post_init__(self):
        if self.kind not in ("chessboard", "charuco"):
            raise ParameterError("board", self.kind, "kind must be 'chessboard' or 'charuco'")
        for key in ("cols", "rows"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 2:
                raise ParameterError(f"board.{key}", v, "must be an integer >= 2")
        positive("board.square", self.square)
        if self.kind == "charuco":
            if self.marker is None or not 0.0 < positive("board.marker", self.marker) < self.square:
                raise ParameterError("board.marker", self.marker,
                                     f"must be in (0, square = {self.square:g}) m")
            if self.dictionary not in _ARUCO_DICTS:
                raise ParameterError("board.dictionary", self.dictionary,
                                     "must be an OpenCV ArUco dictionary name, e.g. DICT_4X4_50")

    @property
    def object_points(self) -> np.ndarray:
        """Inner corners in the board frame ``(N, 3)`` (m), in detection order (id order)."""
        if self.kind == "charuco":
            return np.asarray(self._charuco().getChessboardCorners(), dtype=float)
        j, i = np.meshgrid(np.arange(self.cols), np.arange(self.rows))
        return np.column_stack((j.ravel() * self.square, i.ravel() * self.square,
                                np.zeros(self.cols * self.rows)))

    def _charuco(self):
        return cv2.aruco.CharucoBoard((int(self.cols), int(self.rows)), float(self.square),
                                      float(self.marker),
                                      cv2.aruco.getPredefinedDictionary(_ARUCO_DICTS[self.dictionary]))

    def spec(self) -> str:
        """The ``--board`` text of this board (see :func:`parse_board`)."""
        if self.kind == "chessboard":
            return f"chessboard:{self.cols}x{self.rows}:{self.square:g}"
        return f"charuco:{self.cols}x{self.rows}:{self.square:g}:{self.marker:g}:{self.dictionary}"


def parse_board(text: str) -> Board:
    """Parse ``chessboard:COLSxROWS:SQUARE`` or ``charuco:COLSxROWS:SQUARE:MARKER[:DICT]``.

    Sizes are in metres; COLSxROWS counts inner corners for a chessboard and squares for a
    ChArUco board (OpenCV's conventions).

    Parameters
    ----------
    text : str
        E.g. ``'chessboard:9x6:0.025'`` or ``'charuco:7x5:0.04:0.03:DICT_4X4_50'``.

    Returns
    -------
    Board

    Raises
    ------
    ParameterError
        If the text does not follow either form.
    """
    m = re.fullmatch(r"\s*(chessboard|charuco):(\d+)x(\d+):([^:]+)(?::([^:]+))?(?::(\w+))?\s*",
                     str(text))
    if not m:
        raise ParameterError("board", text, "must be chessboard:COLSxROWS:SQUARE or "
                             "charuco:COLSxROWS:SQUARE:MARKER[:DICT] (sizes in m)")
    kind, cols, rows, square, marker, dictionary = m.groups()
    try:
        square = float(square)
        marker = None if marker is None else float(marker)
    except ValueError:
        raise ParameterError("board", text, "sizes must be numbers (m)") from None
    if kind == "chessboard" and (marker is not None or dictionary is not None):
        raise ParameterError("board", text, "a chessboard takes COLSxROWS:SQUARE only")
    if kind == "charuco" and marker is None:
        raise ParameterError("board", text, "a ChArUco board needs the marker side: "
                             "charuco:COLSxROWS:SQUARE:MARKER[:DICT]")
    return Board(kind, int(cols), int(rows), square, marker, dictionary or "DICT_4X4_50")


def board_texture(board: Board, texels_per_square: int = 20) -> tuple[np.ndarray, float, tuple]:
    """A printable image of the board and where it lies in the board frame.

    Returns ``(texture, texel, origin)`` for :func:`smcvs.vision.planar_render.render_planar`:
    a chessboard of ``(cols + 1) x (rows + 1)`` squares (its first inner corner at the board
    origin) with a white margin of one square, or OpenCV's ChArUco image.

    Parameters
    ----------
    board : Board
        The board to draw.
    texels_per_square : int, optional
        Resolution of the texture (texels per square side), default 20.

    Returns
    -------
    texture : ndarray, uint8
    texel : float
        Texel side (m).
    origin : tuple of float
        Board-frame ``(x, y)`` (m) of the texture's top-left corner.
    """
    k = int(texels_per_square)
    s = board.square
    if board.kind == "charuco":
        size = (board.cols * k, board.rows * k)
        img = board._charuco().generateImage(size, marginSize=0, borderBits=1)
        pad = np.full((img.shape[0] + 2 * k, img.shape[1] + 2 * k), 255, np.uint8)
        pad[k:-k, k:-k] = img
        return pad, s / k, (-s, -s)
    nx, ny = board.cols + 1, board.rows + 1
    tex = np.full(((ny + 2) * k, (nx + 2) * k), 255, np.uint8)
    for i in range(ny):
        for j in range(nx):
            if (i + j) % 2 == 0:
                tex[(i + 1) * k:(i + 2) * k, (j + 1) * k:(j + 2) * k] = 0
    return tex, s / k, (-2.0 * s, -2.0 * s)


def find_board(image, board: Board):
    """Sub-pixel inner corners of ``board`` in a grey image, or a reason why not.

    Parameters
    ----------
    image : ndarray, shape (H, W), dtype uint8 (or BGR, converted to grey)
        The image.
    board : Board
        The board to look for.

    Returns
    -------
    (object_points, image_points) : tuple of ndarray (N, 3) and (N, 2), or None
        Matching board-frame and pixel coordinates (a ChArUco board may be partly seen).
    reason : str or None
        Why the board was not found (None when it was).
    """
    grey = _grey(image)
    if board.kind == "chessboard":
        size = (int(board.cols), int(board.rows))
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        ok, corners = cv2.findChessboardCorners(grey, size, flags=flags)
        if not ok:
            return None, f"no {size[0]}x{size[1]} chessboard found"
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
        corners = cv2.cornerSubPix(grey, corners, (5, 5), (-1, -1), crit)
        return (board.object_points, corners.reshape(-1, 2).astype(float)), None
    det = cv2.aruco.CharucoDetector(board._charuco())
    corners, ids, _, _ = det.detectBoard(grey)
    if ids is None or len(ids) < 6:
        return None, f"{0 if ids is None else len(ids)} ChArUco corners found (6 needed)"
    obj = board.object_points[np.ravel(ids)]
    # a 7x7 px window: the markers sit close to the ChArUco corners, and a larger window takes
    # their edges in (11x11 biased fx, fy by -0.4 % on rendered boards at 0.5 m; 7x7: 0.04 %)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
    corners = cv2.cornerSubPix(grey, np.ascontiguousarray(corners, np.float32), (3, 3), (-1, -1),
                               crit)
    return (obj, corners.reshape(-1, 2).astype(float)), None


def _grey(image) -> np.ndarray:
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim not in (2, 3):
        raise ParameterError("image", getattr(image, "shape", image), "must be a uint8 image")
    return image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


@dataclass
class CameraCalibration:
    """The result of :func:`calibrate_camera`.

    Parameters
    ----------
    camera : CameraParameters
        Intrinsics ``px, py, u0, v0``, resolution and distortion ``(k1, k2, p1, p2, k3)``.
    rms : float
        RMS reprojection error over every corner of every used view (pixels; OpenCV's
        ``calibrateCamera`` return value: ``sqrt(sum |d|^2 / N)``).
    per_image : dict
        ``{name: RMS reprojection error (px)}`` of each used view.
    poses : dict
        ``{name: cMo}``, the board pose (4x4) in each used view.
    rejected : dict
        ``{name: reason}`` of the images where the board was not found.
    """

    camera: CameraParameters
    rms: float
    per_image: dict = field(default_factory=dict)
    poses: dict = field(default_factory=dict)
    rejected: dict = field(default_factory=dict)


def calibrate_camera(images, board: Board, names=None, flags: int = 0) -> CameraCalibration:
    """Intrinsics and distortion from images of a calibration board (``cv2.calibrateCamera``).

    Parameters
    ----------
    images : sequence of ndarray
        Grey (or BGR) ``uint8`` images, all of the same size.
    board : Board
        The board in the images.
    names : sequence of str, optional
        A name per image (file names) for the per-image report; default ``'0', '1', ...``.
    flags : int, optional
        ``cv2.CALIB_*`` flags passed to ``cv2.calibrateCamera`` (default 0: five distortion
        coefficients, free aspect ratio and principal point).

    Returns
    -------
    CameraCalibration

    Raises
    ------
    ParameterError
        If the images differ in size or ``names`` does not match them.
    CalibrationError
        If the board is found in fewer than :data:`MIN_VIEWS` images.
    """
    images = list(images)
    names = [str(i) for i in range(len(images))] if names is None else [str(n) for n in names]
    if len(names) != len(images):
        raise ParameterError("names", len(names), f"must give one name per image ({len(images)})")
    sizes = {img.shape[:2] for img in images if isinstance(img, np.ndarray)}
    if len(sizes) > 1:
        raise ParameterError("images", sorted(sizes), "must all have the same size")
    obj, pix, used, rejected = [], [], [], {}
    for name, img in zip(names, images):
        found, reason = find_board(img, board)
        if found is None:
            rejected[name] = reason
            continue
        obj.append(found[0])
        pix.append(found[1])
        used.append(name)
    if not images:
        raise CalibrationError("no image given")
    h, w = images[0].shape[:2]
    cal = calibrate_from_points(obj, pix, (w, h), names=used, flags=flags)
    cal.rejected = rejected
    return cal


def calibrate_from_points(object_points, image_points, image_size, names=None,
                          flags: int = 0) -> CameraCalibration:
    """``cv2.calibrateCamera`` on matched board corners (the core of :func:`calibrate_camera`).

    Parameters
    ----------
    object_points : sequence of ndarray (N_i, 3)
        Board-frame corners of each view (m), ``z = 0``.
    image_points : sequence of ndarray (N_i, 2)
        Their pixels in each view.
    image_size : (int, int)
        Image ``(width, height)`` (pixels).
    names : sequence of str, optional
        One name per view.
    flags : int, optional
        ``cv2.CALIB_*`` flags.

    Returns
    -------
    CameraCalibration

    Raises
    ------
    CalibrationError
        If fewer than :data:`MIN_VIEWS` views are given or OpenCV fails.
    """
    obj = [np.ascontiguousarray(o, dtype=np.float32).reshape(-1, 1, 3) for o in object_points]
    pix = [np.ascontiguousarray(p, dtype=np.float32).reshape(-1, 1, 2) for p in image_points]
    names = [str(i) for i in range(len(obj))] if names is None else list(names)
    if len(obj) < MIN_VIEWS:
        raise CalibrationError(f"the board was found in {len(obj)} view(s); at least "
                               f"{MIN_VIEWS} are needed")
    w, h = (int(s) for s in image_size)
    try:
        rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj, pix, (w, h), None, None,
                                                         flags=int(flags))
    except cv2.error as exc:
        raise CalibrationError(f"cv2.calibrateCamera failed: {exc.err}") from None
    dist = np.ravel(dist)[:8] if dist.size > 5 else np.ravel(dist)
    camera = CameraParameters(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]),
                              w, h, tuple(float(d) for d in dist))
    per, poses = {}, {}
    for name, o, p, r, t in zip(names, obj, pix, rvecs, tvecs):
        proj, _ = cv2.projectPoints(o, r, t, K, dist)
        per[name] = float(np.sqrt(np.mean(np.sum((proj - p).reshape(-1, 2) ** 2, axis=1))))
        poses[name] = transform(thetau_to_rotation(np.ravel(r)), np.ravel(t))
    return CameraCalibration(camera, float(rms), per, poses)


def write_intrinsics(path, calibration: CameraCalibration) -> Path:
    """Write the intrinsics in OpenCV's YAML (``.yml``/``.yaml``) or XML (``.xml``), atomically.

    Keys (OpenCV's calibration sample): ``calibration_time``, ``nr_of_frames``,
    ``image_width``, ``image_height``, ``camera_matrix``, ``distortion_coefficients``,
    ``rms``, ``avg_reprojection_error``.

    Parameters
    ----------
    path : str or Path
        Output file; its suffix picks the format.
    calibration : CameraCalibration
        From :func:`calibrate_camera` (a bare :class:`CameraParameters` is accepted too: its
        RMS is written as -1, unknown).

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    ParameterError
        If the suffix is not ``.yml``, ``.yaml`` or ``.xml``.
    """
    path = Path(path)
    if path.suffix.lower() not in (".yml", ".yaml", ".xml"):
        raise ParameterError("out", str(path), "must end in .yml, .yaml or .xml")
    if isinstance(calibration, CameraParameters):
        calibration = CameraCalibration(calibration, -1.0)
    cam = calibration.camera
    fs = cv2.FileStorage("mem" + (".xml" if path.suffix.lower() == ".xml" else ".yml"),
                         cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY)
    fs.write("calibration_time", time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
    fs.write("nr_of_frames", len(calibration.per_image))
    fs.write("image_width", cam.width)
    fs.write("image_height", cam.height)
    fs.write("camera_matrix", cam.K)
    fs.write("distortion_coefficients", cam.dist_coeffs.reshape(1, -1))
    fs.write("rms", float(calibration.rms))
    fs.write("avg_reprojection_error", float(calibration.rms))
    return write_text(path, fs.releaseAndGetString())


def read_intrinsics(path) -> CameraParameters:
    """Read a camera written by :func:`write_intrinsics` (or OpenCV's calibration sample).

    Parameters
    ----------
    path : str or Path
        An OpenCV YAML or XML file with ``camera_matrix``, ``distortion_coefficients``,
        ``image_width`` and ``image_height``.

    Returns
    -------
    CameraParameters

    Raises
    ------
    ParameterError
        If the file is missing or a key is absent or malformed.
    """
    path = Path(path)
    if not path.is_file():
        raise ParameterError("intrinsics", str(path), "no such file")
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    try:
        if not fs.isOpened():
            raise ParameterError("intrinsics", str(path), "is not an OpenCV YAML/XML file")
        K = fs.getNode("camera_matrix").mat()
        dist = fs.getNode("distortion_coefficients").mat()
        w, h = fs.getNode("image_width").real(), fs.getNode("image_height").real()
    finally:
        fs.release()
    if K is None or K.shape != (3, 3):
        raise ParameterError("intrinsics", str(path), "camera_matrix missing or not 3x3")
    if not (w > 0 and h > 0 and math.isfinite(w) and math.isfinite(h)):
        raise ParameterError("intrinsics", str(path), "image_width / image_height missing")
    dist = () if dist is None else tuple(float(d) for d in np.ravel(dist))
    return CameraParameters(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]),
                            int(w), int(h), dist)
