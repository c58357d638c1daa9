"""The servo setup through a camera (smcvs.scenarios.servo_camera): the virtual camera at the
Sec. 11.1 experiment's q(0) measures the pose the simulated camera gives, the controller takes
the calibrated cMe, files are read, and a short run of the runner against the RSI emulator
gets its poses from the camera."""

import threading

import numpy as np
import pytest

from smcvs.errors import ParameterError
from smcvs.scenarios.servo import PBVSServoController
from smcvs.scenarios.servo_camera import build_camera_setup
from smcvs.spatial import pose_to_matrix
from smcvs.vision.aruco import ArucoTarget
from smcvs.vision.camera import CameraParameters
from smcvs.vision.camera_pose_source import CameraPoseSource
from smcvs.vision.handeye import HandEyeResult, write_hand_eye
from smcvs.vision.pose import pose_error


def _first_pose(setup):
    src = setup.pose_source
    q0 = np.array(setup.q_start)
    src.measure(q0, 0.0)          # the virtual camera renders from the joints measured last
    src.process(src.frames.read())
    return src.measure(q0, 0.0)


#: A wider camera (Sec. 9.1 i, 640 px) for the runs that do not need the paper's.
WIDER = CameraParameters.paper_simulation()


def test_at_the_papers_q0_all_four_dots_are_seen_and_the_pose_is_the_true_one():
    """Issue 15: at q(0) of Sec. 11.1 viii the Sec. 11.1 iv camera sees the left dots' centres
    9 and 18 px from the left edge (the twin's geometry, s(0) read as C*_M_C(0)); with the
    twin's 4 mm dots all four are inside (the old default, side/10 = 17 mm = 26 px, cut them)."""
    from smcvs.scenarios.experiment import build_task, get_experiment
    from smcvs.sim.multirate import _project
    from smcvs.vision.markers import detect_dots, dots_in_view, order_square
    sc = get_experiment("experiment-positioning")
    setup = build_camera_setup("experiment-positioning", "smc-acc-pinv", start=False)
    src = setup.pose_source
    cam, target = src.estimator.camera, src.estimator.target
    assert cam == sc.camera_parameters() == CameraParameters.paper_experiment()
    assert target == sc.markers() and target.side == 0.17 and target.dot_radius == 0.004
    q0 = np.array(setup.q_start)
    twin = build_task(sc)                        # the Sec. 11 twin's true task
    cMo_twin = twin.cMo(q0, 0.0)
    src.measure(q0, 0.0)
    frame = src.frames.read()
    # the virtual camera renders the twin's state: the same cMo (cMe, q(0), target placement)
    np.testing.assert_allclose(src.frames.last_cMo, cMo_twin, atol=1e-12)
    uv_twin = _project(cam, target.points, cMo_twin)
    assert 5 < uv_twin[:, 0].min() < 12 and dots_in_view(cam, cMo_twin, target).all()
    found = order_square(detect_dots(frame.image))
    assert found.shape == (4, 2)
    assert np.abs(found - uv_twin).max() < 0.5  # dot centroids at the twin's projections
    cMo = src.process(frame)
    assert cMo is not None, src.stats()
    dt, dr = pose_error(cMo, cMo_twin)
    assert dt < 1e-3 and dr < 3e-3, (dt, dr)
    src.close()


def test_the_old_default_dots_are_cut_by_the_left_edge_at_q0():
    from smcvs.vision.markers import MarkerTarget
    setup = build_camera_setup("experiment-positioning", "smc-acc-pinv", start=False,
                               target=MarkerTarget.paper_experiment())  # radius 17 mm
    assert _first_pose(setup) is None
    assert setup.pose_source.rejected == {"detection": 1}
    setup.pose_source.close()


def test_a_scenario_no_camera_can_see_is_refused():
    # Sec. 9.1 v: the desired camera pose is the object's (C*_M_O = I)
    with pytest.raises(ParameterError, match="no camera can see it"):
        build_camera_setup("positioning", "smc-acc-pinv", start=False)
    setup = build_camera_setup("tracking", "smc-acc-pinv", start=False)
    assert setup.pose_source.estimator.camera == WIDER
    assert _first_pose(setup) is not None
    setup.pose_source.close()


def test_virtual_camera_at_q0_measures_the_simulated_cameras_pose():
    from smcvs.scenarios.servo import build_rsi_setup
    scenario = "experiment-positioning"
    exact = build_rsi_setup(scenario, "smc-acc-pinv").pose_source
    setup = build_camera_setup(scenario, "smc-acc-pinv", intrinsics=WIDER, start=False)
    assert isinstance(setup.pose_source, CameraPoseSource)
    cMo = _first_pose(setup)
    assert cMo is not None, setup.pose_source.stats()
    dt, dr = pose_error(cMo, exact.measure(np.array(setup.q_start), 0.0))
    assert dt < 2e-3 and dr < 5e-3, (dt, dr)
    assert isinstance(setup.controller, PBVSServoController)
    setup.pose_source.close()


def test_files_and_the_calibrated_cMe(tmp_path):
    cMe = pose_to_matrix([0.001, 0.07, -0.05, 0.0, 0.0, -np.pi / 2])
    res = HandEyeResult("eye-in-hand", "tsai", cMe, np.eye(4), 0, 0, 0, 0)
    he = write_hand_eye(tmp_path / "he.json", res)
    target = tmp_path / "target.toml"
    target.write_text('[target]\ntype = "aruco"\nside = 0.1\nid = 3\n')
    setup = build_camera_setup("experiment-positioning", "smc-acc-pinv", hand_eye=he,
                               target=target, start=False)
    np.testing.assert_allclose(setup.controller.task.cMe, cMe, atol=1e-12)
    assert setup.pose_source.estimator.target == ArucoTarget(0.1, 3)
    eth = HandEyeResult("eye-to-hand", "tsai", cMe, np.eye(4), 0, 0, 0, 0)
    with pytest.raises(ParameterError, match="eye-in-hand"):
        build_camera_setup("experiment-positioning", "smc-acc-pinv",
                           hand_eye=write_hand_eye(tmp_path / "e2h.json", eth), start=False)


@pytest.mark.realtime
def test_runner_and_emulator_get_poses_from_the_virtual_camera():
    from smcvs.rsi import (RsiEmulator, RunnerOptions, SafetyLimits, ServoRunner,
                           default_config_path, load_config)
    setup = build_camera_setup("experiment-positioning", "smc-acc-pinv", intrinsics=WIDER,
                               rate=30.0)
    cfg = load_config(default_config_path())
    runner = ServoRunner(cfg, setup, RunnerOptions(duration=2.0,
                                                   limits=SafetyLimits.kr6r900(max_step_deg=0.1)),
                         bind=("127.0.0.1", 0))
    emulator = RsiEmulator(cfg, target=runner.address, q0=setup.q_start, max_cycles=800,
                           timeout=1000)
    out = {}
    th = threading.Thread(target=lambda: out.setdefault("r", runner.run(handle_signals=False)))
    th.start()
    emulator.run()
    th.join(10)
    setup.pose_source.close()
    rr, stats = out["r"], setup.pose_source.stats()
    print(rr.vision_samples, rr.vision_errors, rr.control_steps, stats)
    assert rr.started and rr.vision_errors == 0
    assert stats["frames_grabbed"] >= 20 and stats["poses_estimated"] >= 0.9 * stats["frames_grabbed"]
    assert rr.vision_samples >= 10 and rr.control_steps >= 10


def test_cli_options_build_the_camera_setup_and_format_the_counts():
    import argparse

    from smcvs.cli.servo_camera import add_camera_arguments, camera_setup, format_camera_stats
    p = argparse.ArgumentParser()
    p.add_argument("--scenario")
    p.add_argument("--controller")
    add_camera_arguments(p)
    args = p.parse_args(["--scenario", "experiment-positioning", "--controller", "smc-acc-pinv"])
    assert camera_setup(args) is None
    args = p.parse_args(["--scenario", "experiment-positioning", "--controller", "smc-acc-pinv",
                         "--camera", "virtual", "--camera-rate", "60", "--max-pose-jump",
                         "0.02", "0.1", "--camera-occlude", "1", "2", "--camera-occlude", "3",
                         "4", "--camera-freeze", "5", "6", "--camera-jitter", "0.5"])
    setup = camera_setup(args)
    try:
        src = setup.pose_source
        assert isinstance(src, CameraPoseSource)
        assert src.frames.rate == 60.0 and src.max_jump == (0.02, 0.1)
        assert src.frames.hidden == ((1.0, 2.0), (3.0, 4.0)) and src.frames.frozen == ((5.0, 6.0),)
        assert src.frames.jitter_sigma == 0.5 and src.hold_on_reject and setup.hold_without_pose
    finally:
        setup.pose_source.close()
    text = format_camera_stats({"frames_grabbed": 10, "poses_estimated": 8,
                                "poses_rejected": {"jump": 1, "not-found": 1},
                                "jumps_accepted": 0, "frames_missed": 2,
                                "measure_without_pose": {"stale": 3},
                                "camera_stopped": "end of stream"})
    assert "frames grabbed 10 = poses estimated 8 + rejected 2 + in flight 0; frames missed 2" in text
    assert "jump 1, not-found 1" in text and "stale 3" in text and "stopped: end of stream" in text


def test_the_camera_is_closed_when_the_runner_cannot_be_built(monkeypatch, tmp_path):
    """Issue 15 item 4: ``smcvs servo --camera`` opens the camera before the runner; a runner
    that fails (here its port is taken; also a bad option) must not leave the camera open."""
    import argparse
    import socket

    from smcvs.cli import servo as cli_servo
    from smcvs.rsi import default_config_path
    from smcvs.scenarios import servo_camera

    opened = []
    real = servo_camera.build_camera_setup

    def spy(*a, **kw):
        setup = real(*a, **kw)
        opened.append(setup.pose_source)
        return setup

    monkeypatch.setattr(servo_camera, "build_camera_setup", spy)
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))
    port = taken.getsockname()[1]
    parser = argparse.ArgumentParser()
    cli_servo.register(parser.add_subparsers(dest="cmd"))
    base = ["servo", "--rsi-config", str(default_config_path()), "--scenario",
            "experiment-positioning", "--controller", "smc-acc-pinv", "--camera", "virtual",
            "--bind", "127.0.0.1"]
    try:
        args = parser.parse_args(base + ["--port", str(port)])
        assert args.func(args) == 2  # "cannot bind UDP socket (Address already in use)"
        assert len(opened) == 1 and opened[0].frames.closed
        args = parser.parse_args(base + ["--port", "0", "--cycle-ms", "-1"])
        status = args.func(args)
        assert status == 2 and len(opened) == 2 and opened[1].frames.closed
    finally:
        taken.close()
