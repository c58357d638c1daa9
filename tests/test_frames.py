"""Frame sources (smcvs.vision.frames, virtual_camera): a video written with cv2.VideoWriter
read back with its timestamps, a folder of images, typed errors, and the virtual camera: its
capture times, latency and missed frames on a fake clock, and the existing detection + pose
recovering the pose it rendered from the joints."""

import math

import cv2
import numpy as np
import pytest

from smcvs.errors import ParameterError
from smcvs.robot import KukaKR6R900
from smcvs.spatial import pose_to_matrix, transl
from smcvs.vision.aruco import ArucoTarget
from smcvs.vision.camera import CameraParameters
from smcvs.vision.frames import (Frame, FolderSource, FrameSource, FrameSourceError, VideoSource,
                                 open_source)
from smcvs.vision.markers import MarkerTarget
from smcvs.vision.observe import TargetPoseEstimator
from smcvs.vision.pbvs import PBVSTask
from smcvs.vision.pose import pose_error
from smcvs.vision.virtual_camera import VirtualCamera

#: The Sec. 11.1 camera mounting and a posture of the arm looking at the target.
TASK = PBVSTask(KukaKR6R900(), pose_to_matrix([0.0, 0.07, -0.05, 0.0, 0.0, -math.pi / 2]))
Q0 = np.array([0.0, -1.3, 1.9, 0.0, 1.0, 0.0])
FMO = TASK.camera_pose(Q0) @ transl(0.01, -0.02, 0.5)  # 0.5 m in front of the camera at Q0
CAM = CameraParameters.paper_experiment()


def _frames(n, h=48, w=64):
    return [np.full((h, w), 20 * k, np.uint8) for k in range(n)]


def test_video_file_round_trip(tmp_path):
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (64, 48), False)
    assert writer.isOpened()
    for img in _frames(6):
        writer.write(img)
    writer.release()
    with VideoSource(str(path)) as src:
        frames = list(src)
        assert src.frames_read == 6
    assert src.closed
    assert [f.index for f in frames] == list(range(6))
    np.testing.assert_allclose([f.t for f in frames], np.arange(6) / 30.0, atol=1e-6)
    assert all(f.image.shape == (48, 64) and f.image.dtype == np.uint8 for f in frames)
    # MJPG is lossy: the grey levels come back within a few units
    np.testing.assert_allclose([f.image.mean() for f in frames], 20.0 * np.arange(6), atol=3)
    with pytest.raises(FrameSourceError, match="after close"):
        src.read()
    assert isinstance(open_source(str(path)), VideoSource)


def test_video_errors_name_the_source(tmp_path):
    with pytest.raises(FrameSourceError, match="missing.avi"):
        VideoSource(str(tmp_path / "missing.avi"))
    bad = tmp_path / "bad.avi"
    bad.write_bytes(b"not a video")
    with pytest.raises(FrameSourceError, match="bad.avi"):
        VideoSource(str(bad))
    with pytest.raises(ParameterError, match="source"):
        VideoSource(1.5)
    with pytest.raises(ParameterError, match="timestamps"):
        VideoSource(str(bad), timestamps="wall")


def test_folder_source_natural_order_and_rate(tmp_path):
    for k, img in enumerate(_frames(12)):
        cv2.imwrite(str(tmp_path / f"img{k}.png"), img)
    (tmp_path / "notes.txt").write_text("ignored")
    src = FolderSource(tmp_path, rate=60.0)
    frames = list(src)
    assert [f.index for f in frames] == list(range(12))
    assert [int(f.image[0, 0]) for f in frames] == [20 * k for k in range(12)]  # img2 < img10
    np.testing.assert_allclose([f.t for f in frames], np.arange(12) / 60.0)
    assert src.read() is None
    assert isinstance(open_source(str(tmp_path)), FolderSource)
    colour = np.zeros((4, 5, 3), np.uint8)
    colour[..., 2] = 255
    cv2.imwrite(str(tmp_path / "img99.png"), colour)
    last = list(FolderSource(tmp_path))[-1]
    assert last.image.shape == (4, 5) and last.image[0, 0] == round(0.299 * 255)


def test_folder_source_errors(tmp_path):
    with pytest.raises(FrameSourceError, match="no such folder"):
        FolderSource(tmp_path / "none")
    with pytest.raises(FrameSourceError, match="no image"):
        FolderSource(tmp_path)
    (tmp_path / "a.png").write_bytes(b"broken")
    src = FolderSource(tmp_path)
    with pytest.raises(FrameSourceError, match="a.png"):
        src.read()
    with pytest.raises(ParameterError, match="rate"):
        FolderSource(tmp_path, rate=0)


def _virtual(target=None, **kw):
    calls = []

    def joints(t):
        calls.append(t)
        return Q0 + 0.02 * math.sin(t) * np.array([1, 0.5, -0.5, 0.3, 0.2, 0.1])

    cam = VirtualCamera(kw.pop("camera", CAM), target or MarkerTarget.paper_experiment(),
                        joints, TASK.camera_pose, FMO, **kw)
    return cam, calls


def test_virtual_camera_times_and_latency_in_simulated_time():
    cam, calls = _virtual(rate=60.0, latency=0.035, n_frames=5, noise_sigma=0.0)
    frames = list(cam)
    assert isinstance(cam, FrameSource) and all(isinstance(f, Frame) for f in frames)
    np.testing.assert_allclose([f.t for f in frames], np.arange(5) / 60.0)
    np.testing.assert_allclose([f.t_available - f.t for f in frames], 0.035)
    np.testing.assert_allclose(calls, np.arange(5) / 60.0)  # joints read at capture time
    assert cam.read() is None


class FakeClock:
    def __init__(self, t=10.0):
        self.t, self.sleeps = t, []

    def __call__(self):
        return self.t

    def sleep(self, dt):
        assert dt > 0
        self.sleeps.append(dt)
        self.t += dt


def test_virtual_camera_real_time_waits_and_counts_missed_frames():
    clock = FakeClock()
    cam, calls = _virtual(rate=30.0, latency=0.02, clock=clock, sleep=clock.sleep)
    f0 = cam.read()
    assert f0.t == 10.0 and clock.t == pytest.approx(10.02)  # delivered after the latency
    f1 = cam.read()
    assert f1.t == pytest.approx(10.0 + 1 / 30) and clock.t == pytest.approx(f1.t + 0.02)
    clock.t += 0.1  # the consumer was busy for 0.1 s: three capture instants passed
    f2 = cam.read()
    assert cam.frames_missed == 3
    assert f2.t == pytest.approx(10.0 + 5 / 30) and f2.index == 2
    np.testing.assert_allclose(calls, [f0.t, f1.t, f2.t])


@pytest.mark.parametrize("target", [MarkerTarget.paper_experiment(), ArucoTarget(0.1, 2)],
                         ids=["dots", "aruco"])
@pytest.mark.parametrize("camera", [CAM, CameraParameters(710.1, 709.8, 310.0, 247.0, 640, 480,
                                                          (-0.2, 0.1, 0.0, 0.0))],
                         ids=["pinhole", "distorted"])
def test_virtual_camera_pose_recovered_by_detection_and_pose(target, camera):
    cam, _ = _virtual(target, camera=camera, rate=30.0, n_frames=6, noise_sigma=2.0,
                      blur_sigma=1.0)
    est = TargetPoseEstimator(camera, target)
    for frame in cam:
        dt, dr = pose_error(est.estimate(frame.image), cam.last_cMo)
        assert dt < 1e-3 and dr < 3e-3, (frame.index, dt, dr)


def test_virtual_camera_bad_arguments():
    with pytest.raises(ParameterError, match="rate"):
        _virtual(rate=0)
    with pytest.raises(ParameterError, match="latency"):
        _virtual(latency=-1)
    with pytest.raises(ParameterError, match="jitter_sigma"):
        _virtual(ArucoTarget(0.1), jitter_sigma=0.5)
    with pytest.raises(ParameterError, match="joints"):
        VirtualCamera(CAM, MarkerTarget(0.1), None, TASK.camera_pose, FMO)
    with pytest.raises(ParameterError, match="target_pose"):
        VirtualCamera(CAM, MarkerTarget(0.1), lambda t: Q0, TASK.camera_pose, np.eye(3))


def test_offline_poses_from_a_recorded_video(tmp_path):
    """The virtual camera's frames recorded to an MJPG video, read back, a pose per frame; a
    frame without the target is a row with its reason."""
    import csv

    from smcvs.vision.offline import poses_from_frames, write_pose_csv

    target = ArucoTarget(0.1, 2)
    cam, _ = _virtual(target, rate=30.0, n_frames=5, noise_sigma=1.0)
    path = tmp_path / "run.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (640, 480), False)
    truth = []
    for frame in cam:
        writer.write(frame.image)
        truth.append(cam.last_cMo)
    writer.write(np.full((480, 640), 255, np.uint8))  # the target gone
    writer.release()
    rows = poses_from_frames(VideoSource(str(path)), TargetPoseEstimator(CAM, target))
    assert [r[2] for r in rows] == ["ok"] * 5 + ["not-found"]
    for r, cMo in zip(rows, truth):
        dt, dr = pose_error(pose_to_matrix(r[3:]), cMo)
        assert dt < 2e-3 and dr < 5e-3  # MJPG's compression included
    out = write_pose_csv(tmp_path / "poses.csv", rows)
    back = list(csv.reader(out.open()))
    assert back[0] == ["index", "t", "status", "x", "y", "z", "a", "b", "g"]
    assert back[-1][:3] == ["5", repr(rows[-1][1]), "not-found"] and back[-1][3:] == [""] * 6
