"""The servo's camera pose source (smcvs.vision.camera_pose_source) on the virtual camera:
poses from frames, rejections counted by reason (target out of view, jumps), stale and stopped
cameras, the vision thread."""

import math

import numpy as np
import pytest

from smcvs.errors import ParameterError
from smcvs.spatial import transl
from smcvs.vision.aruco import ArucoTarget
from smcvs.vision.camera_pose_source import CameraPoseSource
from smcvs.vision.markers import MarkerTarget
from smcvs.vision.observe import TargetPoseEstimator
from smcvs.vision.pose import pose_error
from smcvs.vision.virtual_camera import VirtualCamera

from test_frames import CAM, FMO, Q0, TASK


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _source(target, target_pose=FMO, **kw):
    cam = VirtualCamera(CAM, target, lambda t: Q0, TASK.camera_pose, target_pose, rate=30.0,
                        noise_sigma=2.0, blur_sigma=1.0, **kw)
    clock = Clock()
    return cam, CameraPoseSource(cam, TargetPoseEstimator(CAM, target), max_age=0.1,
                                 clock=clock), clock


@pytest.mark.parametrize("target", [MarkerTarget.paper_experiment(), ArucoTarget(0.1, 1)],
                         ids=["dots", "aruco"])
def test_poses_then_target_leaves_the_view_then_stale(target):
    # the target slides out of the image after 0.1 s
    def fMo(t):
        return FMO @ transl(0.0 if t < 0.1 else 0.6, 0.0, 0.0)

    cam, src, clock = _source(target, fMo)
    assert src.measure(Q0, 0.0) is None and src.no_pose["no-pose-yet"] == 1
    for _ in range(3):
        frame = cam.read()
        clock.t = frame.t
        src.process(frame)
        cMo = src.measure(Q0, frame.t)
        if frame.t < 0.1:
            dt, dr = pose_error(cMo, cam.last_cMo)
            assert dt < 1e-3 and dr < 3e-3
    assert src.poses_estimated == 3 and src.frames_grabbed == 3  # frames at 0, 1/30, 2/30
    for _ in range(5):
        frame = cam.read()
        clock.t = frame.t
        assert src.process(frame) is None
    assert sum(src.rejected.values()) == 5
    assert set(src.rejected) <= {"not-found", "undecoded", "tracking-lost", "detection"}
    # the last pose (captured at 2/30 s) is returned until it is max_age old, then None
    clock.t = 2 / 30 + 0.09
    assert src.measure(Q0, 0.0) is not None
    clock.t = 2 / 30 + 0.11
    assert src.measure(Q0, 0.0) is None and src.no_pose["stale"] == 1
    s = src.stats()
    assert s["frames_grabbed"] == 8 and s["poses_estimated"] == 3
    assert sum(s["poses_rejected"].values()) == 5


def test_a_jump_is_rejected_then_accepted_when_it_stays():
    jumped = {"on": False}

    def fMo(t):
        return FMO @ transl(0.08 if jumped["on"] else 0.0, 0.0, 0.0)

    cam, src, clock = _source(ArucoTarget(0.1, 1), fMo)
    src.process(cam.read())
    jumped["on"] = True
    results = [src.process(cam.read()) for _ in range(3)]
    assert results[0] is None and results[1] is None and results[2] is not None
    assert src.rejected["jump"] == 2 and src.jumps_accepted == 1
    dt, _ = pose_error(results[2], cam.last_cMo)
    assert dt < 1e-3


def test_the_vision_thread_and_a_camera_that_stops():
    cam, src, clock = _source(ArucoTarget(0.1, 1), n_frames=3)
    src.start()
    src._thread.join(timeout=30)
    assert not src._thread.is_alive()
    assert src.frames_grabbed == 3 and src.stopped == "end of stream"
    clock.t = 1.0
    assert src.measure(Q0, 1.0) is None and src.no_pose["camera-stopped"] == 1
    src.close()
    assert cam.closed


def test_bad_arguments():
    cam, src, _ = _source(ArucoTarget(0.1, 1))
    with pytest.raises(ParameterError, match="frames"):
        CameraPoseSource(None, src.estimator)
    with pytest.raises(ParameterError, match="max_jump"):
        CameraPoseSource(cam, src.estimator, max_jump=1.0)
    with pytest.raises(ParameterError, match="max_age"):
        CameraPoseSource(cam, src.estimator, max_age=0)
    assert math.isfinite(src.max_age)


def test_hidden_and_frozen_frames_and_hold_on_reject():
    target = MarkerTarget.paper_experiment()
    cam = VirtualCamera(CAM, target, lambda t: Q0, TASK.camera_pose, FMO, rate=30.0,
                        hidden=[(0.1, 0.2)], frozen=[(0.3, 0.4)])
    clock = Clock()
    src = CameraPoseSource(cam, TargetPoseEstimator(CAM, target), max_age=1.0, clock=clock,
                           hold_on_reject=True)
    seen = []
    for _ in range(12):
        frame = cam.read()
        clock.t = frame.t
        seen.append((round(frame.t * 30), src.process(frame) is not None,
                     src.measure(Q0, frame.t) is not None))
    idx = [k for k, _, _ in seen]
    assert 9 not in idx and 11 not in idx and 12 in idx      # frames 9-11 frozen (0.3-0.4 s)
    assert cam.frames_frozen == 3 and cam.frames_hidden == 3   # frames 3-5 hidden (0.1-0.2 s)
    for k, accepted, measured in seen:
        assert accepted == measured == (k not in (3, 4, 5)), seen  # no pose at once when hidden
    s = src.stats()
    assert s["frames_grabbed"] == s["poses_estimated"] + sum(s["poses_rejected"].values()) == 12
    assert src.no_pose["rejected"] == 3 and s["frames_in_flight"] == 0
    with pytest.raises(ParameterError, match="hidden"):
        VirtualCamera(CAM, target, lambda t: Q0, TASK.camera_pose, FMO, hidden=[(0.2, 0.1)])
