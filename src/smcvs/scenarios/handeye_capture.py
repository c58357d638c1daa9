"""Hand-eye capture over RSI: record (flange pose, image) pairs while the robot moves.

``smcvs calibrate hand-eye --eye-in-hand`` (:mod:`smcvs.vision.handeye`) needs pairs of the
flange pose ``F_M_E`` and the board pose ``cMo`` (or an image of the board). A
:class:`HandEyeCapture` records them on the RSI link, with the servo runner
(:class:`smcvs.rsi.ServoRunner`) driving the arm:

* it is the runner's *controller*: a joint-space PD law in accelerations (the runner
  double-integrates them, Sec. 11.1 iii) brings the arm to each posture of a list in turn
  (``postures``, e.g. :func:`capture_postures`: turns of the wrist about three axes around the
  start posture); with no posture list it holds still (zero corrections) and captures every
  ``every`` seconds while the robot's own program (or the operator) moves it;
* it is the runner's *pose source*: on each vision step, once the arm has been still for
  ``settle_time`` (commanded speed below ``still_speed``), it reads a frame, finds the board
  (:func:`board_pose`: OpenCV's corners and ``solvePnP``), and records the pair: ``F_M_E`` =
  ``robot.fkine(q)`` of the robot's *measured* joints (``AIPos`` of the RSI datagram, the model
  smcvs servos with; never the pendant's ``$POS_ACT``), the board pose, and the image (written
  to ``out_dir`` as ``pairNN.png``). A view where the board is not found is counted by reason
  and the capture moves on.

A capture blocks the runner's vision thread for a few frames: run it with
``RunnerOptions(vision_stale_after=...)`` of a few seconds (the samples only report progress;
the PD law does not use them). :meth:`HandEyeCapture.write` writes ``pairs.json`` in the format
:func:`smcvs.vision.handeye.read_pairs` reads (``fMe``, ``cMo`` and ``image`` per pair).
"""

from __future__ import annotations

import threading
from collections import Counter
from pathlib import Path

import cv2
import numpy as np

from .._io import write_text
from .._validate import as_vector, nonnegative, positive
from ..errors import ParameterError
from ..spatial import matrix_to_pose, thetau_to_rotation, transform
from ..vision.calibration import Board, find_board
from ..vision.camera import CameraParameters
from ..vision.frames import FrameSource

__all__ = ["HandEyeCapture", "board_pose", "capture_postures"]

#: Wrist offsets (deg, joints A4, A5, A6) of :func:`capture_postures`: turns about three axes.
#: A4 and A5 turn the view by about 10 cm per 9 deg at 0.5 m (the wrist centre is behind the
#: camera): 9 deg alone, 3 deg together, keep a 0.25 m board (with its margin) in the
#: 640x480, 710 px view of Sec. 11.1 iv at 0.5 m.
WRIST_OFFSETS_DEG = ((0, 0, 0), (9, 0, 0), (-9, 0, 0), (0, 9, 0), (0, -9, 0), (0, 0, 30),
                     (0, 0, -30), (3, 3, 15), (-3, 3, -15), (3, -3, -15), (-3, -3, 15),
                     (0, 0, 45))


def capture_postures(q0, scale: float = 1.0) -> list:
    """Postures around ``q0`` turning the flange about three axes (for a board in view at q0).

    Parameters
    ----------
    q0 : array_like (6,)
        The start posture (rad), looking at the board.
    scale : float, optional
        Factor on :data:`WRIST_OFFSETS_DEG` (default 1: turns of 3-9 deg about the wrist's
        first two axes and up to 45 deg about the flange axis).

    Returns
    -------
    list of ndarray (6,)
    """
    q0 = as_vector("q0", q0, 6)
    out = []
    for d in WRIST_OFFSETS_DEG:
        q = q0.copy()
        q[3:] += np.deg2rad(np.asarray(d, dtype=float) * positive("scale", scale))
        out.append(q)
    return out


def board_pose(image, camera: CameraParameters, board: Board):
    """The board's pose ``cMo`` in a grey image, or None and the reason.

    Parameters
    ----------
    image : ndarray (H, W) uint8
    camera : CameraParameters
        Intrinsics and distortion.
    board : Board
        The calibration board (:func:`smcvs.vision.calibration.parse_board`).

    Returns
    -------
    (ndarray (4, 4) or None, str)
        The pose and ``"ok"``, or None and why (the board not found, ``solvePnP`` failed).
    """
    found, reason = find_board(image, board)
    if found is None:
        return None, reason
    ok, rvec, tvec = cv2.solvePnP(found[0], found[1], camera.K, camera.dist_coeffs,
                                  flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        return None, "solvePnP found no board pose"
    return transform(thetau_to_rotation(rvec.ravel()), tvec.ravel()), "ok"


class HandEyeCapture:
    """Controller and pose source of the runner that records hand-eye pairs (module notes).

    Parameters
    ----------
    robot : object
        The robot model with ``fkine(q) -> F_M_E`` (e.g. :class:`smcvs.robot.KukaKR6R900`).
    frames : FrameSource
        The camera.
    camera : CameraParameters
        Its intrinsics (``smcvs calibrate camera``).
    board : Board
        The board fixed in the cell.
    postures : sequence of array_like (6,), optional
        Where to take the pairs (rad); None: hold still and capture every ``every`` s.
    out_dir : str or Path, optional
        Where the images and ``pairs.json`` go; None keeps them in memory only.
    every : float, optional
        Without ``postures``: seconds between captures (robot time); default 2.
    settle_time : float, optional
        How long the arm must be still before a capture (s); default 0.3.
    still_speed : float, optional
        Commanded joint speed below which the arm counts as still (rad/s); default 1e-3.
    kp, kd : float, optional
        PD gains toward the posture (1/s^2, 1/s); default 25, 10 (critically damped).
    flush : int, optional
        Frames read and dropped before the one used (a live driver's buffer); default 1.

    Attributes
    ----------
    pairs : list of dict
        ``{"fMe": 4x4, "cMo": 4x4, "q": (6,), "t": s, "image": file name or None}``.
    rejected : collections.Counter
        Captures without a board pose, by reason.
    done : threading.Event
        Set when every posture was visited.
    """

    def __init__(self, robot, frames, camera, board, postures=None, out_dir=None, *,
                 every: float = 2.0, settle_time: float = 0.3, still_speed: float = 1e-3,
                 kp: float = 25.0, kd: float = 10.0, flush: int = 1):
        if not callable(getattr(robot, "fkine", None)):
            raise ParameterError("robot", robot, "must have fkine(q)")
        if not isinstance(frames, FrameSource):
            raise ParameterError("frames", frames, "must be a FrameSource")
        if not isinstance(camera, CameraParameters):
            raise ParameterError("camera", camera, "must be a CameraParameters")
        if not isinstance(board, Board):
            raise ParameterError("board", board, "must be a Board")
        self.robot, self.frames, self.camera, self.board = robot, frames, camera, board
        self.postures = None if postures is None else [as_vector("posture", q, 6) for q in postures]
        if self.postures is not None and not self.postures:
            raise ParameterError("postures", postures, "must not be empty")
        self.out_dir = None if out_dir is None else Path(out_dir)
        self.every = positive("every", every)
        self.settle_time = nonnegative("settle_time", settle_time)
        self.still_speed = positive("still_speed", still_speed)
        self.kp, self.kd = positive("kp", kp), positive("kd", kd)
        self.flush = int(nonnegative("flush", flush))
        self.pairs: list = []
        self.rejected: Counter = Counter()
        self.done = threading.Event()
        self._index = 0
        self._goal = None if self.postures is None else self.postures[0]
        self._still_since = None
        self._last_capture = None
        self._lock = threading.Lock()
        if self.out_dir is not None:
            self.out_dir.mkdir(parents=True, exist_ok=True)

    # --- controller (the runner's control thread) ----------------------------------------
    def reset(self, q0, t0) -> None:
        """Start of a session: without postures, hold where the robot is.

        Parameters
        ----------
        q0 : array_like (6,)
            The adopted start posture (rad).
        t0 : float
            Its robot time (s).
        """
        if self.postures is None:
            self._goal = np.array(q0, dtype=float)

    def step(self, q, qd, t, measurement=None) -> np.ndarray:
        """PD acceleration toward the current posture; tracks whether the arm is still.

        Parameters
        ----------
        q, qd : array_like (6,)
            Measured joints (rad) and commanded joint speeds (rad/s).
        t : float
            Robot time (s).
        measurement : object, optional
            Ignored (the pose source's status).

        Returns
        -------
        ndarray (6,)
            ``kp (goal - q) - kd qd`` (rad/s^2); zero without postures.
        """
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        with self._lock:
            goal = self._goal
            if goal is None or self.done.is_set():
                goal = q if goal is None else goal
            still = float(np.max(np.abs(qd))) < self.still_speed
            if self.postures is not None:
                still = still and float(np.max(np.abs(goal - q))) < 20 * self.still_speed
            if not still:
                self._still_since = None
            elif self._still_since is None:
                self._still_since = float(t)
        if self.postures is None:
            return np.zeros(6)
        return self.kp * (goal - q) - self.kd * qd

    # --- pose source (the runner's vision thread) ----------------------------------------
    def measure(self, q, t):
        """Capture a pair when the arm has been still long enough; the capture status.

        Parameters
        ----------
        q : array_like (6,)
            The robot's measured joints (rad, from ``AIPos``).
        t : float
            Robot time (s).

        Returns
        -------
        dict
            ``{"pairs": n, "index": posture index}`` (never None: the runner then steps).
        """
        with self._lock:
            since = self._still_since
        ready = since is not None and float(t) - since >= self.settle_time and not self.done.is_set()
        if ready and self.postures is None and self._last_capture is not None:
            ready = float(t) - self._last_capture >= self.every
        if ready:
            self._capture(np.array(q, dtype=float), float(t))
        return {"pairs": len(self.pairs), "index": self._index}

    def _capture(self, q, t):
        for _ in range(self.flush):
            self.frames.read()
        frame = self.frames.read()
        if frame is None:
            self.rejected["camera-stopped"] += 1
            self.done.set()
            return
        cMo, reason = board_pose(frame.image, self.camera, self.board)
        name = None
        if cMo is None:
            self.rejected[reason.split(":")[0][:60]] += 1
        else:
            if self.out_dir is not None:
                name = f"pair{len(self.pairs):02d}.png"
                if not cv2.imwrite(str(self.out_dir / name), frame.image):
                    raise ParameterError("out_dir", str(self.out_dir), "cannot write images")
            self.pairs.append({"fMe": self.robot.fkine(q), "cMo": cMo, "q": q, "t": t,
                               "image": name})
        self._last_capture = t
        with self._lock:
            self._still_since = None
            if self.postures is not None:
                self._index += 1
                if self._index >= len(self.postures):
                    self.done.set()
                else:
                    self._goal = self.postures[self._index]

    def write(self, path=None) -> Path:
        """Write the pairs as ``pairs.json`` (in ``out_dir`` by default), atomically.

        Parameters
        ----------
        path : str or Path, optional
            Where; default ``out_dir / "pairs.json"``.

        Returns
        -------
        Path
        """
        import json

        if path is None:
            if self.out_dir is None:
                raise ParameterError("path", None, "give a path or an out_dir")
            path = self.out_dir / "pairs.json"
        items = []
        for p in self.pairs:
            item = {"fMe": matrix_to_pose(p["fMe"]).tolist(),
                    "cMo": matrix_to_pose(p["cMo"]).tolist(),
                    "q": [float(v) for v in p["q"]], "t": p["t"]}
            if p["image"]:
                item["image"] = p["image"]
            items.append(item)
        doc = {"format": "smcvs-hand-eye-pairs", "version": 1,
               "units": "m, rad; compact pose [x, y, z, a, b, g], R = Rx(a) Ry(b) Rz(g)",
               "source": "smcvs calibrate hand-eye --capture: fMe = KukaKR6R900().fkine(AIPos)",
               "rejected": dict(self.rejected), "pairs": items}
        return write_text(Path(path), json.dumps(doc, indent=1) + "\n")
