"""The vision chain offline: a pose per frame of a recorded video (or folder), as CSV.

:func:`poses_from_frames` runs a :class:`~smcvs.vision.observe.TargetPoseEstimator` over every
frame of a :class:`~smcvs.vision.frames.FrameSource` (e.g. a video of a run recorded by the
real camera) and returns one row per frame: its index, capture time, ``'ok'`` or the reason of
the rejection, and the pose ``cMo`` in the project's compact notation (m, rad; empty when
rejected). No frame is left out: a rejected frame is a row with its reason.
:func:`write_pose_csv` writes the rows atomically and :func:`read_pose_csv` reads them back
(e.g. for :func:`smcvs.vision.pose_noise.measure_pose_noise`).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from .._io import write_text
from ..errors import ParameterError
from ..spatial import matrix_to_pose, pose_to_matrix
from .aruco import MarkerRejected
from .frames import FrameSource
from .markers import DetectionError, TrackingLost
from .observe import TargetPoseEstimator
from .pose import PoseEstimationError

__all__ = ["poses_from_frames", "write_pose_csv", "read_pose_csv", "POSE_CSV_HEADER"]

POSE_CSV_HEADER = ["index", "t", "status", "x", "y", "z", "a", "b", "g"]


def poses_from_frames(frames: FrameSource, estimator: TargetPoseEstimator) -> list:
    """One row per frame: ``[index, t, status, x, y, z, a, b, g]``.

    Parameters
    ----------
    frames : FrameSource
        The recording (read to its end, then closed).
    estimator : TargetPoseEstimator
        Camera and target.

    Returns
    -------
    list of list
        ``status`` is ``'ok'`` or the rejection reason (``'tracking-lost'``, ``'detection'``,
        a :data:`~smcvs.vision.aruco.ARUCO_REJECT_REASONS` or
        :data:`~smcvs.vision.pose.REJECT_REASONS` code); the pose entries are None when
        rejected.
    """
    if not isinstance(frames, FrameSource):
        raise ParameterError("frames", frames, "must be a FrameSource")
    rows = []
    with frames:
        for frame in frames:
            try:
                cMo = estimator.estimate(frame.image)
            except MarkerRejected as exc:
                status = exc.reason
            except TrackingLost:
                status = "tracking-lost"
                estimator.reset()
            except DetectionError:
                status = "detection"
                estimator.reset()
            except PoseEstimationError as exc:
                status = exc.reason
            else:
                rows.append([frame.index, frame.t, "ok", *matrix_to_pose(cMo).tolist()])
                continue
            rows.append([frame.index, frame.t, status] + [None] * 6)
    return rows


def write_pose_csv(path, rows) -> Path:
    """Write the rows of :func:`poses_from_frames` as CSV (header :data:`POSE_CSV_HEADER`).

    Parameters
    ----------
    path : str or Path
        Output file.
    rows : list of list
        From :func:`poses_from_frames`.

    Returns
    -------
    Path
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(POSE_CSV_HEADER)
    for r in rows:
        w.writerow(["" if v is None else (repr(v) if isinstance(v, float) else v) for v in r])
    return write_text(path, buf.getvalue())


def read_pose_csv(path):
    """Read a file of :func:`write_pose_csv` back.

    Parameters
    ----------
    path : str or Path
        A CSV file with the header :data:`POSE_CSV_HEADER`.

    Returns
    -------
    rows : list of list
        As :func:`poses_from_frames` returned them: ``[index (int), t (float), status, x, y, z,
        a, b, g]``, the pose entries floats for ``'ok'`` rows and None for rejected ones.
    cMo : ndarray (n, 4, 4)
        The poses of the ``'ok'`` rows, in file order (``n`` may be 0).

    Raises
    ------
    smcvs.errors.ParameterError
        If the file is missing, not UTF-8, its header is not :data:`POSE_CSV_HEADER`, or a
        row is malformed (wrong length, an index or time that is not a number, an ``'ok'`` row
        whose pose is not 6 finite numbers, a rejected row with a pose): the error names
        the line.
    """
    path = Path(path)
    if not path.is_file():
        raise ParameterError("path", str(path), "file not found")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError("path", str(path), f"is not UTF-8 text: {exc}") from None
    lines = list(csv.reader(io.StringIO(text)))
    if not lines or lines[0] != POSE_CSV_HEADER:
        found = ",".join(lines[0]) if lines else "nothing"
        raise ParameterError("path", str(path), "its first line must be the header "
                             f"{','.join(POSE_CSV_HEADER)} (found {found})")
    rows, poses = [], []
    for no, line in enumerate(lines[1:], start=2):
        if not line:
            continue
        where = f"{path}:{no}"
        if len(line) != len(POSE_CSV_HEADER):
            raise ParameterError("row", where, f"has {len(line)} fields, expected "
                                 f"{len(POSE_CSV_HEADER)}")
        try:
            index, t = int(line[0]), float(line[1])
        except ValueError:
            raise ParameterError("row", where, f"index {line[0]!r} and t {line[1]!r} must be "
                                 "an integer and a number") from None
        status, values = line[2], line[3:]
        if status == "ok":
            try:
                pose = [float(v) for v in values]
            except ValueError:
                raise ParameterError("row", where, f"an 'ok' row needs 6 numbers, got "
                                     f"{values}") from None
            if not all(math.isfinite(v) for v in pose):
                raise ParameterError("row", where, f"pose {pose} is not finite")
            rows.append([index, t, status, *pose])
            poses.append(pose_to_matrix(pose))
        else:
            if not status or any(values):
                raise ParameterError("row", where, f"a rejected row needs a reason and no pose, "
                                     f"got status {status!r} and {values}")
            rows.append([index, t, status] + [None] * 6)
    cMo = np.array(poses, dtype=float).reshape(len(poses), 4, 4)
    return rows, cMo
