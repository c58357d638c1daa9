"""The vision chain offline: a pose per frame of a recorded video (or folder), as CSV.

:func:`poses_from_frames` runs a :class:`~smcvs.vision.observe.TargetPoseEstimator` over every
frame of a :class:`~smcvs.vision.frames.FrameSource` (e.g. a video of a run recorded by the
real camera) and returns one row per frame: its index, capture time, ``'ok'`` or the reason of
the rejection, and the pose ``cMo`` in the project's compact notation (m, rad; empty when
rejected). No frame is left out: a rejected frame is a row with its reason.
:func:`write_pose_csv` writes the rows atomically.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from .._io import write_text
from ..errors import ParameterError
from ..spatial import matrix_to_pose
from .aruco import MarkerRejected
from .frames import FrameSource
from .markers import DetectionError, TrackingLost
from .observe import TargetPoseEstimator
from .pose import PoseEstimationError

__all__ = ["poses_from_frames", "write_pose_csv", "POSE_CSV_HEADER"]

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
