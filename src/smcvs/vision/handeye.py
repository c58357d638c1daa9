"""Hand-eye calibration with OpenCV: the camera mounting ``cMe`` (eye-in-hand) or ``F_M_C``.

Eye-in-hand PBVS (Sec. 8, eq. 58; :class:`~smcvs.vision.pbvs.PBVSTask`) needs ``cMe``, the pose
of the flange (end-effector) frame E in the camera frame C: ``F_M_C(q) = F_M_E(q) inv(cMe)``.
It is measured from *pairs*: the flange pose ``F_M_E`` read from the robot and the pose
``cMo`` of a calibration board fixed in the cell, estimated from an image (e.g. the ``poses``
of :func:`smcvs.vision.calibration.calibrate_camera`, or
:func:`~smcvs.vision.pose.estimate_pose`). With the board still, ``F_M_O = F_M_E_i eMc cMo_i`` is
the same for every pair: the ``AX = XB`` problem that ``cv2.calibrateHandEye`` solves by the
methods of Tsai-Lenz, Park-Martin, Horaud, Andreff and Daniilidis (:data:`METHODS`).

Eye-to-hand (the camera fixed in the cell, the board on the flange): OpenCV's recipe passes the
inverse flange poses ``E_M_F`` instead, and the result is the camera pose in the base frame
``F_M_C`` (:mod:`smcvs.vision.eye_to_hand`'s ``wMc``); here ``E_M_O = inv(F_M_E_i) F_M_C cMo_i``
is constant.

Residuals (:class:`HandEyeResult`): the spread of the constant transform over the pairs (the
board's pose in the base frame for eye-in-hand, in the flange frame for eye-to-hand): RMS and
largest distance of each pair's estimate to their mean (m) and angle (rad). They are the
method-independent check: each method is scored on the same pairs by the same residual.

Pairs files (:func:`read_pairs`, :func:`write_pairs`): JSON
``{"format": "smcvs-hand-eye-pairs", "version": 1, "pairs": [{"fMe": [x, y, z, a, b, g],
"cMo": [x, y, z, a, b, g]}, ...]}`` in the project's compact notation (m, rad; ``R = Rx(a)
Ry(b) Rz(g)``, :func:`smcvs.spatial.pose_to_matrix`); a pair may give ``"image": "file.png"``
(relative to the pairs file) instead of ``"cMo"``: the board pose is then estimated from the
image (needs the intrinsics and the board). CSV: a header line
``fMe_x,fMe_y,fMe_z,fMe_a,fMe_b,fMe_g,cMo_x,cMo_y,cMo_z,cMo_a,cMo_b,cMo_g`` and one pair per line.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .._io import write_text
from .._validate import as_transform, choice
from ..errors import ParameterError
from ..spatial import inv, matrix_to_pose, pose_to_matrix, thetau, thetau_to_rotation, transform
from .calibration import CalibrationError

__all__ = ["METHODS", "MODES", "HandEyePair", "HandEyeResult", "calibrate_hand_eye",
           "compare_methods", "read_pairs", "write_pairs", "write_hand_eye", "read_hand_eye",
           "CSV_HEADER", "MIN_PAIRS"]

#: OpenCV's hand-eye methods, by the names used on the command line.
METHODS = {"tsai": cv2.CALIB_HAND_EYE_TSAI, "park": cv2.CALIB_HAND_EYE_PARK,
           "horaud": cv2.CALIB_HAND_EYE_HORAUD, "andreff": cv2.CALIB_HAND_EYE_ANDREFF,
           "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS}

#: The two set-ups.
MODES = ("eye-in-hand", "eye-to-hand")

#: Fewest pairs accepted (3 is OpenCV's minimum; rotations about two non-parallel axes needed).
MIN_PAIRS = 3

#: The flange's rotations between pairs must span at least two axes: the second singular
#: value of the stacked relative rotation vectors ``theta u`` (rad) must reach this fraction
#: of the first. With rotations about one axis only, the translation of ``cMe`` along it is
#: unobservable (Tsai-Lenz 1989) and every method returns *some* answer with a small residual.
MIN_AXIS_SPREAD = 0.05

CSV_HEADER = [f"{m}_{k}" for m in ("fMe", "cMo") for k in "xyzabg"]


@dataclass(frozen=True)
class HandEyePair:
    """One measurement: the flange pose ``fMe`` (from the robot) and the board pose ``cMo``.

    Parameters
    ----------
    fMe : ndarray (4, 4)
        Pose of the flange frame E in the robot base frame F (m).
    cMo : ndarray (4, 4)
        Pose of the board frame O in the camera frame C (m).
    """

    fMe: np.ndarray
    cMo: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "fMe", as_transform("fMe", self.fMe))
        object.__setattr__(self, "cMo", as_transform("cMo", self.cMo))


@dataclass(frozen=True)
class HandEyeResult:
    """A hand-eye solution and its residuals.

    Parameters
    ----------
    mode : str
        ``'eye-in-hand'`` or ``'eye-to-hand'``.
    method : str
        Key of :data:`METHODS`.
    transform : ndarray (4, 4)
        Eye-in-hand: ``cMe`` (flange in camera). Eye-to-hand: ``fMc`` (camera in base).
    constant : ndarray (4, 4)
        The mean of the transform that must be constant: ``fMo`` (eye-in-hand) or ``eMo``.
    rms_translation, max_translation : float
        RMS and largest distance of the per-pair ``constant`` to the mean (m).
    rms_rotation, max_rotation : float
        RMS and largest angle of the per-pair ``constant`` to the mean (rad).
    """

    mode: str
    method: str
    transform: np.ndarray
    constant: np.ndarray
    rms_translation: float
    max_translation: float
    rms_rotation: float
    max_rotation: float

    @property
    def cMe(self) -> np.ndarray:
        """``cMe`` (eye-in-hand only)."""
        if self.mode != "eye-in-hand":
            raise ParameterError("mode", self.mode, "cMe is the eye-in-hand result")
        return self.transform

    @property
    def fMc(self) -> np.ndarray:
        """Camera pose in the base frame (eye-to-hand only)."""
        if self.mode != "eye-to-hand":
            raise ParameterError("mode", self.mode, "fMc is the eye-to-hand result")
        return self.transform


def _check_pairs(pairs) -> list:
    pairs = list(pairs)
    for i, p in enumerate(pairs):
        if not isinstance(p, HandEyePair):
            raise ParameterError(f"pairs[{i}]", p, "must be a HandEyePair")
    if len(pairs) < MIN_PAIRS:
        raise CalibrationError(f"{len(pairs)} pair(s) given; hand-eye calibration needs at "
                               f"least {MIN_PAIRS} (more, with varied rotations, is better)")
    return pairs


def calibrate_hand_eye(pairs, mode: str = "eye-in-hand", method: str = "tsai") -> HandEyeResult:
    """Solve ``AX = XB`` with ``cv2.calibrateHandEye`` and score the solution.

    Parameters
    ----------
    pairs : sequence of HandEyePair
        At least :data:`MIN_PAIRS` pairs with rotations about non-parallel axes.
    mode : {'eye-in-hand', 'eye-to-hand'}
        Camera on the flange (result ``cMe``) or fixed in the cell (result ``fMc``).
    method : str
        A key of :data:`METHODS` (default ``'tsai'``).

    Returns
    -------
    HandEyeResult

    Raises
    ------
    ParameterError
        If ``mode`` or ``method`` is unknown or a pair is not a :class:`HandEyePair`.
    CalibrationError
        If there are too few pairs, the flange rotates about one axis only (see
        :data:`MIN_AXIS_SPREAD`), or OpenCV returns no finite solution.
    """
    choice("mode", mode, MODES)
    choice("method", method, tuple(METHODS))
    pairs = _check_pairs(pairs)
    _check_rotations(pairs)
    if mode == "eye-in-hand":
        robot = [p.fMe for p in pairs]
    else:
        robot = [inv(p.fMe) for p in pairs]
    R_r = [m[:3, :3] for m in robot]
    t_r = [m[:3, 3].reshape(3, 1) for m in robot]
    R_c = [p.cMo[:3, :3] for p in pairs]
    t_c = [p.cMo[:3, 3].reshape(3, 1) for p in pairs]
    try:
        R, t = cv2.calibrateHandEye(R_r, t_r, R_c, t_c, method=METHODS[method])
    except cv2.error as exc:
        raise CalibrationError(f"cv2.calibrateHandEye ({method}) failed: {exc.err}") from None
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(t))):
        raise CalibrationError(f"cv2.calibrateHandEye ({method}) returned a non-finite result: "
                               "are the rotations varied enough (two non-parallel axes)?")
    U, _, Vt = np.linalg.svd(R)  # re-orthonormalize (some methods return a near-rotation)
    R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    X = transform(R, np.ravel(t))  # eye-in-hand: eMc (cam2gripper); eye-to-hand: fMc
    if mode == "eye-in-hand":
        consts = [p.fMe @ X @ p.cMo for p in pairs]
        result = inv(X)
    else:
        consts = [inv(p.fMe) @ X @ p.cMo for p in pairs]
        result = X
    mean, dts, drs = _spread(consts)
    return HandEyeResult(mode, method, result, mean, float(np.sqrt(np.mean(dts ** 2))),
                         float(dts.max()), float(np.sqrt(np.mean(drs ** 2))), float(drs.max()))


def _check_rotations(pairs) -> None:
    """Raise :class:`CalibrationError` if the flange rotates about (nearly) one axis only."""
    tus = np.array([thetau(a.fMe[:3, :3].T @ b.fMe[:3, :3])
                    for i, a in enumerate(pairs) for b in pairs[i + 1:]])
    s = np.linalg.svd(tus, compute_uv=False)
    if s[0] < 1e-3 or s[1] < MIN_AXIS_SPREAD * s[0]:
        raise CalibrationError(
            "the flange rotates about a single axis between the pairs (spread "
            f"{(s[1] / s[0]) if s[0] > 0 else 0.0:.3f} < {MIN_AXIS_SPREAD}): cMe is not "
            "observable; add poses rotated about two other axes")


def _spread(Ms):
    """Mean of transforms (chordal mean of rotations) and each one's distance and angle to it."""
    t = np.array([m[:3, 3] for m in Ms])
    U, _, Vt = np.linalg.svd(sum(m[:3, :3] for m in Ms))
    R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    mean = transform(R, t.mean(axis=0))
    dts = np.linalg.norm(t - mean[:3, 3], axis=1)
    drs = np.array([np.linalg.norm(thetau(R.T @ m[:3, :3])) for m in Ms])
    return mean, dts, drs


def compare_methods(pairs, mode: str = "eye-in-hand", methods=None) -> dict:
    """Every method of :data:`METHODS` (or ``methods``) on the same pairs.

    Parameters
    ----------
    pairs : sequence of HandEyePair
    mode : {'eye-in-hand', 'eye-to-hand'}
    methods : sequence of str, optional
        Keys of :data:`METHODS`; default all.

    Returns
    -------
    dict
        ``{method: HandEyeResult or CalibrationError}``: a method that fails is reported, not
        raised, so that the others are still compared.
    """
    out = {}
    for m in (tuple(METHODS) if methods is None else methods):
        try:
            out[m] = calibrate_hand_eye(pairs, mode, m)
        except CalibrationError as exc:
            out[m] = exc
    return out


def read_pairs(path, pose_from_image=None) -> list:
    """Read a pairs file (JSON or CSV, see the module notes).

    Parameters
    ----------
    path : str or Path
        ``.json`` or ``.csv`` file.
    pose_from_image : callable, optional
        ``f(image_path) -> cMo`` (4x4) for JSON pairs that give ``"image"`` instead of
        ``"cMo"``; it may raise an :class:`~smcvs.errors.SmcvsError` for an image without a
        board, which is re-raised naming the pair.

    Returns
    -------
    list of HandEyePair

    Raises
    ------
    ParameterError
        If the file is missing or malformed (the message names the pair and the field).
    """
    path = Path(path)
    if not path.is_file():
        raise ParameterError("pairs", str(path), "no such file")
    text = path.read_text()
    if path.suffix.lower() == ".csv":
        rows = list(csv.reader(io.StringIO(text)))
        if not rows or [c.strip() for c in rows[0]] != CSV_HEADER:
            raise ParameterError("pairs", str(path), f"CSV header must be {','.join(CSV_HEADER)}")
        out = []
        for i, row in enumerate(rows[1:], start=2):
            if not row:
                continue
            try:
                vals = [float(c) for c in row]
            except ValueError:
                raise ParameterError(f"pairs line {i}", row, "must be 12 numbers") from None
            if len(vals) != 12:
                raise ParameterError(f"pairs line {i}", row, "must be 12 numbers")
            out.append(HandEyePair(pose_to_matrix(vals[:6]), pose_to_matrix(vals[6:])))
        return out
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ParameterError("pairs", str(path), f"is not JSON: {exc}") from None
    if not isinstance(data, dict) or data.get("format") != "smcvs-hand-eye-pairs":
        raise ParameterError("pairs", str(path), "must be a JSON object with "
                             "\"format\": \"smcvs-hand-eye-pairs\"")
    out = []
    for i, item in enumerate(data.get("pairs", [])):
        fMe = _compact(f"pairs[{i}].fMe", item.get("fMe") if isinstance(item, dict) else None)
        if "cMo" in item:
            cMo = _compact(f"pairs[{i}].cMo", item["cMo"])
        elif "image" in item:
            if pose_from_image is None:
                raise ParameterError(f"pairs[{i}].image", item["image"],
                                     "needs the intrinsics and the board to estimate cMo")
            cMo = pose_from_image(path.parent / str(item["image"]))
        else:
            raise ParameterError(f"pairs[{i}]", item, "needs \"cMo\" or \"image\"")
        out.append(HandEyePair(fMe, cMo))
    return out


def _compact(name, value) -> np.ndarray:
    try:
        vals = [float(v) for v in value]
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a compact pose [x, y, z, a, b, g] (m, rad)") \
            from None
    if len(vals) != 6 or not np.all(np.isfinite(vals)):
        raise ParameterError(name, value, "must be a compact pose [x, y, z, a, b, g] (m, rad)")
    return pose_to_matrix(vals)


def write_pairs(path, pairs) -> Path:
    """Write pairs as JSON (``.json``) or CSV (``.csv``) in compact notation, atomically.

    Parameters
    ----------
    path : str or Path
    pairs : sequence of HandEyePair

    Returns
    -------
    Path
    """
    path = Path(path)
    rows = [(matrix_to_pose(p.fMe).tolist(), matrix_to_pose(p.cMo).tolist()) for p in pairs]
    if path.suffix.lower() == ".csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(CSV_HEADER)
        for a, b in rows:
            w.writerow([repr(v) for v in a + b])
        return write_text(path, buf.getvalue())
    if path.suffix.lower() != ".json":
        raise ParameterError("pairs", str(path), "must end in .json or .csv")
    doc = {"format": "smcvs-hand-eye-pairs", "version": 1,
           "units": "m, rad; compact pose [x, y, z, a, b, g], R = Rx(a) Ry(b) Rz(g)",
           "pairs": [{"fMe": a, "cMo": b} for a, b in rows]}
    return write_text(path, json.dumps(doc, indent=1) + "\n")


def write_hand_eye(path, result: HandEyeResult, comparison: dict | None = None) -> Path:
    """Write a hand-eye result as JSON, atomically (``format: smcvs-hand-eye``).

    Keys: ``mode``, ``method``, ``transform`` (the name: ``cMe`` or ``fMc``), ``pose`` (compact
    ``[x, y, z, a, b, g]``, m and rad), ``matrix`` (4x4), ``residuals`` (m, rad) and, with
    ``comparison``, the same per method (a failed method as ``{"error": text}``).

    Parameters
    ----------
    path : str or Path
        Output ``.json`` file.
    result : HandEyeResult
        The chosen solution.
    comparison : dict, optional
        :func:`compare_methods`' output.

    Returns
    -------
    Path
    """
    def entry(r):
        if not isinstance(r, HandEyeResult):
            return {"error": str(r)}
        return {"pose": matrix_to_pose(r.transform).tolist(), "matrix": r.transform.tolist(),
                "residuals": {"rms_translation": r.rms_translation,
                              "max_translation": r.max_translation,
                              "rms_rotation": r.rms_rotation, "max_rotation": r.max_rotation}}

    doc = {"format": "smcvs-hand-eye", "version": 1, "mode": result.mode,
           "method": result.method,
           "transform": "cMe" if result.mode == "eye-in-hand" else "fMc",
           "units": "m, rad; compact pose [x, y, z, a, b, g], R = Rx(a) Ry(b) Rz(g)",
           **entry(result)}
    if comparison:
        doc["methods"] = {m: entry(r) for m, r in comparison.items()}
    return write_text(path, json.dumps(doc, indent=1) + "\n")


def read_hand_eye(path) -> tuple[str, np.ndarray]:
    """Read a file of :func:`write_hand_eye`: ``(mode, transform)``.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    mode : str
        ``'eye-in-hand'`` (``transform`` is ``cMe``) or ``'eye-to-hand'`` (``fMc``).
    transform : ndarray (4, 4)

    Raises
    ------
    ParameterError
        If the file is missing or not a hand-eye result.
    """
    path = Path(path)
    if not path.is_file():
        raise ParameterError("hand-eye", str(path), "no such file")
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ParameterError("hand-eye", str(path), f"is not JSON: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != "smcvs-hand-eye":
        raise ParameterError("hand-eye", str(path), "is not an smcvs-hand-eye file")
    mode = choice("hand-eye mode", doc.get("mode"), MODES)
    return mode, _compact("hand-eye pose", doc.get("pose"))


def perturb(M, rng, sigma_t: float, sigma_r: float) -> np.ndarray:
    """``M`` times a random small motion (translation ``N(0, sigma_t)`` m per axis, rotation
    vector ``N(0, sigma_r)`` rad per axis): the pose noise of synthetic pairs."""
    return M @ transform(thetau_to_rotation(rng.normal(0.0, sigma_r, 3)),
                         rng.normal(0.0, sigma_t, 3))
