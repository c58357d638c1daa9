"""The servo's pose source from a camera: frames -> detection -> pose, with typed rejections.

:class:`CameraPoseSource` is what ``smcvs.rsi.ServoSetup.pose_source`` takes on a real cell (the
:class:`~smcvs.scenarios.servo.SimulatedCamera` stands in for it in emulated runs): a vision
thread grabs the frames of a :class:`~smcvs.vision.frames.FrameSource` at the camera's rate,
turns each into a pose ``cMo`` (:class:`~smcvs.vision.observe.TargetPoseEstimator`) and keeps
the newest accepted one; the runner's ``measure(q, t)`` returns it, or None with a counted
reason, and the runner then holds the arm once its sample is stale.

A frame's pose is *rejected* (counted by reason in :attr:`CameraPoseSource.rejected`) when the
target is not measured (``'not-found'``, ``'undecoded'``, ``'duplicate'``, ``'at-border'``
for a marker; ``'tracking-lost'``, ``'detection'`` for the dots; the pose solver's
``'degenerate'``, ``'non-finite'``, ``'behind-camera'``) or when it jumps from the previous
accepted pose by more than ``max_jump`` (``'jump'``; after ``jump_resume`` jumps in a row the
new place is taken as the truth, counted in ``jumps_accepted``: a target moved while lost). A
``measure`` call gets None (counted in :attr:`CameraPoseSource.no_pose`) when the newest pose
is older than ``max_age`` (``'stale'``: target lost, camera slow), when there is none yet
(``'no-pose-yet'``), or when the camera stopped (``'camera-stopped'``: a
:class:`~smcvs.vision.frames.FrameSourceError` or the end of the stream). With
``hold_on_reject`` it also gets None (``'rejected'``) as soon as a frame newer than the newest
accepted pose was rejected: the newest image says the target is not (reliably) seen, so the
arm must not keep servoing on the older pose until it is ``max_age`` old.

Accounting. Every frame taken from the source is counted in ``frames_grabbed`` before it is
processed, and ends as exactly one of ``poses_estimated`` (accepted, including the jumps
accepted after ``jump_resume``) or a rejection reason: ``frames_grabbed = poses_estimated +
sum(rejected) + in_flight``, ``in_flight`` being 1 while the vision thread processes a frame
and 0 once it is closed (:meth:`CameraPoseSource.stats`).
"""

from __future__ import annotations

import threading
import time
from collections import Counter

import numpy as np

from .._validate import positive
from ..errors import ParameterError, SmcvsError
from .aruco import MarkerRejected
from .frames import Frame, FrameSource, FrameSourceError
from .markers import DetectionError, TrackingLost
from .observe import TargetPoseEstimator
from .pose import PoseEstimationError, pose_error

__all__ = ["CameraPoseSource"]


class CameraPoseSource:
    """``measure(q, t) -> cMo | None`` from a camera, for ``ServoSetup.pose_source``.

    Parameters
    ----------
    frames : FrameSource
        The camera (a live :class:`~smcvs.vision.frames.VideoSource`, or a
        :class:`~smcvs.vision.virtual_camera.VirtualCamera` with a clock).
    estimator : TargetPoseEstimator
        Camera model and target.
    max_age : float, optional
        Oldest pose returned (s since its capture, on ``clock``); default 0.2.
    max_jump : (float, float), optional
        Largest accepted change from the previous accepted pose: translation (m) and
        rotation (rad); default (0.05, 0.2). None disables the check.
    jump_resume : int, optional
        Jumps in a row after which the new pose is accepted (default 3).
    clock : callable, optional
        ``clock() -> s``, the clock of the frames' timestamps (default ``time.monotonic``).
    hold_on_reject : bool, optional
        Return None (reason ``'rejected'``) once a frame captured after the newest accepted
        pose is rejected, instead of that pose until ``max_age`` (default False).

    Attributes
    ----------
    frames_grabbed, poses_estimated : int
        Frames taken from the source, poses accepted.
    rejected : collections.Counter
        Rejected frames by reason.
    jumps_accepted : int
        Jumps taken as the truth after ``jump_resume`` in a row.
    no_pose : collections.Counter
        ``measure`` calls that returned None, by reason.
    last_q : ndarray or None
        The joints of the latest ``measure`` call (a virtual camera can render from them).
    """

    def __init__(self, frames: FrameSource, estimator: TargetPoseEstimator, *,
                 max_age: float = 0.2, max_jump=(0.05, 0.2), jump_resume: int = 3, clock=None,
                 hold_on_reject: bool = False):
        if not isinstance(frames, FrameSource):
            raise ParameterError("frames", frames, "must be a FrameSource")
        if not isinstance(estimator, TargetPoseEstimator):
            raise ParameterError("estimator", estimator, "must be a TargetPoseEstimator")
        self.frames, self.estimator = frames, estimator
        self.max_age = positive("max_age", max_age)
        if max_jump is None:
            self.max_jump = None
        else:
            try:
                jt, jr = max_jump
            except (TypeError, ValueError):
                raise ParameterError("max_jump", max_jump, "must be (metres, radians) or None") \
                    from None
            self.max_jump = (positive("max_jump[0]", jt), positive("max_jump[1]", jr))
        if isinstance(jump_resume, bool) or not isinstance(jump_resume, (int, np.integer)) \
                or jump_resume < 1:
            raise ParameterError("jump_resume", jump_resume, "must be an integer >= 1")
        self.jump_resume = int(jump_resume)
        self.clock = time.monotonic if clock is None else clock
        self.frames_grabbed = 0
        self.poses_estimated = 0
        self.rejected: Counter = Counter()
        self.no_pose: Counter = Counter()
        self.last_q = None
        self.stopped: str | None = None
        self.hold_on_reject = bool(hold_on_reject)
        self.process_time = 0.0  # longest processing of one frame (s, on clock)
        self._latest = None  # (cMo, t_capture)
        self._rejected_t = None  # capture time of the newest rejected frame
        self._in_flight = 0
        self._jumps = self._lost = 0
        self.jumps_accepted = 0
        self._lock = threading.Lock()
        self._thread = None
        self._stop = threading.Event()

    # --- the vision thread ---------------------------------------------------------------
    def process(self, frame: Frame) -> np.ndarray | None:
        """Turn one frame into a pose, accept or reject it (the vision thread's step).

        Parameters
        ----------
        frame : Frame
            The next camera frame.

        Returns
        -------
        ndarray (4, 4) or None
            The accepted pose, or None when the frame was rejected (its reason counted).
        """
        self._in_flight = 1
        self.frames_grabbed += 1
        t_start = self.clock()
        try:
            return self._process(frame)
        finally:
            self._in_flight = 0
            self.process_time = max(self.process_time, self.clock() - t_start)

    def _process(self, frame: Frame):
        try:
            cMo = self.estimator.estimate(frame.image)
        except MarkerRejected as exc:
            return self._reject(exc.reason, frame)
        except TrackingLost:
            # the tracker picks lost dots up where they were; after 3 frames it starts afresh
            self._lost += 1
            if self._lost >= 3:
                self.estimator.reset()
            return self._reject("tracking-lost", frame)
        except DetectionError:
            self.estimator.reset()
            return self._reject("detection", frame)
        except PoseEstimationError as exc:
            return self._reject(exc.reason, frame)
        self._lost = 0
        with self._lock:
            prev = None if self._latest is None else self._latest[0]
        if prev is not None and self.max_jump is not None:
            dt, dr = pose_error(cMo, prev)
            if dt > self.max_jump[0] or dr > self.max_jump[1]:
                self._jumps += 1
                if self._jumps < self.jump_resume:
                    self.estimator.set_prior(prev)
                    return self._reject("jump", frame)
                self.jumps_accepted += 1
        self._jumps = 0
        with self._lock:
            self._latest = (cMo, float(frame.t))
        self.poses_estimated += 1
        return cMo

    def _reject(self, reason: str, frame: Frame):
        with self._lock:
            self.rejected[reason] += 1
            self._rejected_t = float(frame.t)
        return None

    def start(self) -> "CameraPoseSource":
        """Start the vision thread (reads the frame source until :meth:`close`).

        Returns
        -------
        CameraPoseSource
            ``self``.
        """
        if self._thread is None:
            self._thread = threading.Thread(target=self._loop, name="camera-pose", daemon=True)
            self._thread.start()
        return self

    def _loop(self):
        try:
            while not self._stop.is_set():
                frame = self.frames.read()
                if frame is None:
                    self.stopped = "end of stream"
                    return
                self.process(frame)
        except FrameSourceError as exc:
            self.stopped = str(exc)
        except SmcvsError as exc:  # a bad frame must not kill the thread silently
            self.stopped = f"{type(exc).__name__}: {exc}"

    def close(self) -> None:
        """Stop the vision thread and close the frame source."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.frames.close()

    # --- the runner's side ---------------------------------------------------------------
    def measure(self, q, t):
        """The newest accepted pose if it is fresh, else None (reason counted).

        Parameters
        ----------
        q : array_like (6,)
            The robot's measured joints (rad); kept as :attr:`last_q`.
        t : float
            Robot time (s); not used (ages are measured on ``clock``).

        Returns
        -------
        ndarray (4, 4) or None
        """
        self.last_q = np.array(q, dtype=float)
        with self._lock:
            latest, rejected_t = self._latest, self._rejected_t
        if latest is None:
            reason = "camera-stopped" if self.stopped else "no-pose-yet"
        elif self.hold_on_reject and rejected_t is not None and rejected_t > latest[1]:
            reason = "rejected"
        elif self.clock() - latest[1] > self.max_age:
            reason = "camera-stopped" if self.stopped else "stale"
        else:
            return latest[0]
        self.no_pose[reason] += 1
        return None

    def stats(self) -> dict:
        """Counts for the end-of-run report.

        Returns
        -------
        dict
            ``frames_grabbed``, ``poses_estimated``, ``poses_rejected`` (by reason),
            ``jumps_accepted``, ``frames_missed`` (a virtual camera's frames that passed
            while the thread was busy; 0 for other sources, whose drivers do not say),
            ``measure_without_pose`` (by reason), ``camera_stopped`` (None or why),
            ``frames_in_flight`` (1 while a frame is being processed, else 0; see the module
            notes), ``process_time_max`` (s) and, from a virtual camera, ``frames_frozen``
            and ``frames_hidden``.
        """
        return {"frames_grabbed": self.frames_grabbed, "poses_estimated": self.poses_estimated,
                "poses_rejected": dict(self.rejected), "jumps_accepted": self.jumps_accepted,
                "frames_missed": int(getattr(self.frames, "frames_missed", 0)),
                "measure_without_pose": dict(self.no_pose),
                "camera_stopped": self.stopped, "frames_in_flight": self._in_flight,
                "process_time_max": self.process_time,
                **{k: int(getattr(self.frames, k)) for k in ("frames_frozen", "frames_hidden")
                   if hasattr(self.frames, k)}}
