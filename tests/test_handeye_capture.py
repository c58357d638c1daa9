"""Hand-eye capture over RSI (issue 15, item 3): the RSI emulator's arm moved through
postures by the runner, the virtual camera showing a chessboard fixed in the cell, pairs
(fMe = fkine(AIPos), board image) recorded, and the captured pairs calibrated back to the
true cMe (Sec. 11.1 iv) within the must-hold 2 mm / 5 mrad."""

import threading
import time

import numpy as np
import pytest

from smcvs.errors import ParameterError
from smcvs.robot import KukaKR6R900
from smcvs.rsi import (RsiEmulator, RunnerOptions, ServoRunner, ServoSetup, default_config_path,
                       load_config)
from smcvs.scenarios.experiment import get_experiment
from smcvs.scenarios.handeye_capture import HandEyeCapture, board_pose, capture_postures
from smcvs.spatial import inv, pose_to_matrix, transl
from smcvs.vision.calibration import parse_board
from smcvs.vision.camera import CameraParameters
from smcvs.vision.handeye import compare_methods, read_pairs
from smcvs.vision.pose import pose_error
from smcvs.vision.virtual_camera import VirtualCamera

CYCLE = 0.004
BOARD = parse_board("chessboard:8x5:0.025")
CAM = CameraParameters.paper_experiment()
SC = get_experiment("experiment-positioning")
CME = pose_to_matrix(SC.cMe)
Q0 = np.array(SC.q0)
ROBOT = KukaKR6R900()


def camera_pose(q):
    return ROBOT.fkine(q) @ inv(CME)


#: the board fixed in the cell, centred 0.5 m in front of the camera at q(0)
FMO = camera_pose(Q0) @ transl(-3.5 * 0.025, -2.0 * 0.025, 0.5)


class RobotTime:
    """The emulated robot's time as the camera's clock (see test_real_cell_e2e)."""

    def __init__(self):
        self.emu = None

    def __call__(self):
        return 0.0 if self.emu is None else self.emu.core.cycles * CYCLE

    def sleep(self, dt):
        end = self() + dt
        while self() < end:
            time.sleep(0.0005)


def test_board_pose_and_postures_in_view():
    frames = VirtualCamera(CAM, BOARD, lambda t: Q0, camera_pose, FMO, noise_sigma=2.0,
                           blur_sigma=0.7)
    for q in capture_postures(Q0):
        cMo, reason = board_pose(frames.render(inv(camera_pose(q)) @ FMO), CAM, BOARD)
        assert reason == "ok"
        dt, dr = pose_error(cMo, inv(camera_pose(q)) @ FMO)
        assert dt < 1e-3 and dr < 2e-3
    assert board_pose(frames.background(), CAM, BOARD)[0] is None
    with pytest.raises(ParameterError, match="postures"):
        HandEyeCapture(ROBOT, frames, CAM, BOARD, postures=[])


@pytest.mark.e2e
@pytest.mark.slow
def test_capture_over_rsi_calibrates_back_to_the_true_cMe(tmp_path):
    clock = RobotTime()
    frames = VirtualCamera(CAM, BOARD, lambda t: Q0 if clock.emu is None else clock.emu.core.q,
                           camera_pose, FMO, rate=30.0, noise_sigma=2.0, blur_sigma=0.7,
                           clock=clock, sleep=clock.sleep)
    capture = HandEyeCapture(ROBOT, frames, CAM, BOARD, capture_postures(Q0), tmp_path / "pairs")
    setup = ServoSetup(capture, pose_source=capture, control_period=0.02, vision_period=0.1,
                       q_start=Q0)
    cfg = load_config(default_config_path())
    runner = ServoRunner(cfg, setup, RunnerOptions(duration=60.0, vision_stale_after=5.0), bind=("127.0.0.1", 0))
    emulator = RsiEmulator(cfg, target=runner.address, q0=Q0, timeout=1000, precision=4)
    clock.emu = emulator
    out = {}

    def serve():
        out["r"] = runner.run(handle_signals=False)

    def stop_when_done():
        capture.done.wait(60.0)
        runner.request_stop("capture done")

    threads = [threading.Thread(target=serve), threading.Thread(target=stop_when_done)]
    for th in threads:
        th.start()
    er = emulator.run()
    for th in threads:
        th.join(15)
    frames.close()
    rr = out["r"]
    print(rr.format(), capture.rejected, er.stop_reason)
    assert rr.started and capture.done.is_set() and rr.stop_reason == "capture done"
    assert len(capture.pairs) == 12 and not capture.rejected
    assert not rr.control_held, rr.control_held
    # each pair's flange pose is the model's at the measured joints, near the posture asked
    for p, q in zip(capture.pairs, capture_postures(Q0)):
        assert np.max(np.abs(p["q"] - q)) < 2e-3
        np.testing.assert_allclose(p["fMe"], ROBOT.fkine(p["q"]), atol=1e-12)
    path = capture.write()
    pairs = read_pairs(path)
    assert len(pairs) == 12 and all((tmp_path / "pairs" / f"pair{k:02d}.png").is_file()
                                    for k in range(12))
    rows = []
    for method, res in compare_methods(pairs, "eye-in-hand").items():
        if method == "andreff":  # docs/real_cell.md: Andreff's linear method does not hold it
            rows.append(f"andreff {res}" if isinstance(res, Exception) else
                        "andreff {:.3f} mm {:.3f} mrad".format(
                            *(1e3 * v for v in pose_error(res.transform, CME))))
            continue
        assert not isinstance(res, Exception), (method, res)
        dt, dr = pose_error(res.transform, CME)
        rows.append(f"{method} {1e3 * dt:.3f} mm {1e3 * dr:.3f} mrad")
        assert dt < 2e-3 and dr < 5e-3, rows
    print("cMe from the captured pairs:", "; ".join(rows))


def _intrinsics_file(path, cam):
    import cv2
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", cam.K)
    fs.write("distortion_coefficients", np.zeros((1, 5)))
    fs.write("image_width", cam.width)
    fs.write("image_height", cam.height)
    fs.release()
    return path


def test_capture_command_bad_input(tmp_path, capsys):
    from smcvs.cli.calibrate import main
    assert main(["calibrate", "hand-eye", "--eye-in-hand"]) == 2
    assert "--capture" in capsys.readouterr().err
    assert main(["calibrate", "hand-eye", "--capture", str(tmp_path), "--eye-in-hand",
                 "--camera", "virtual"]) == 2
    assert "--rsi-config" in capsys.readouterr().err
    assert main(["calibrate", "hand-eye", "--capture", str(tmp_path), "--eye-to-hand"]) == 2


@pytest.mark.e2e
@pytest.mark.slow
def test_capture_command_against_the_emulator(tmp_path, capsys):
    from _rsi_support import free_udp_port
    from smcvs.cli.calibrate import main
    from smcvs.vision.handeye import read_hand_eye
    port = free_udp_port()
    yml = _intrinsics_file(tmp_path / "camera.yml", CAM)
    argv = ["calibrate", "hand-eye", "--capture", str(tmp_path / "cap"), "--eye-in-hand",
            "--rsi-config", str(default_config_path()), "--camera", "virtual", "--intrinsics",
            str(yml), "--board", "chessboard:8x5:0.025", "--bind", "127.0.0.1", "--port",
            str(port), "--wait", "30"]
    out = {}
    th = threading.Thread(target=lambda: out.setdefault("status", main(argv)))
    th.start()
    time.sleep(1.0)  # the runner listens
    cfg = load_config(default_config_path())
    RsiEmulator(cfg, target=("127.0.0.1", port), q0=Q0, timeout=1000).run()
    th.join(30)
    text = capsys.readouterr().out
    print(text)
    assert out["status"] == 0, text
    assert "captured 12 pair(s); views without the board: none" in text
    mode, cMe = read_hand_eye(tmp_path / "cap" / "hand_eye.json")
    dt, dr = pose_error(cMe, CME)
    assert mode == "eye-in-hand" and dt < 2e-3 and dr < 5e-3, (dt, dr)
