"""The observer's R from poses of a still camera (smcvs.vision.pose_noise), the pose CSV read
back (smcvs.vision.offline.read_pose_csv), ``smcvs calibrate pose-noise`` and ``--config`` on
``smcvs servo``.

References: e drawn from a known Gaussian and turned into poses (``pose_errors`` gives the
draws back; the sample covariance lies within its standard errors of the true one), and the
twin's own measurement of its camera (:data:`smcvs.scenarios.observer_noise.OBSERVER_POSE_STD`,
taken on the compiled twin's dot centroids): the same noise measured here through rendered
images, detection and pose estimation.
"""

import tomllib

import cv2
import numpy as np
import pytest

from smcvs.cli.calibrate import main
from smcvs.cli.servo import build_setup
from smcvs.errors import ParameterError
from smcvs.scenarios.experiment import build_task, experiment_from_dict, get_experiment
from smcvs.scenarios.observer_noise import (OBSERVER_POSE_CORRELATION, OBSERVER_POSE_COVARIANCE,
                                            OBSERVER_POSE_STD)
from smcvs.spatial import inv, pose_to_matrix, thetau_to_rotation, transform
from smcvs.vision.observe import TargetPoseEstimator
from smcvs.vision.offline import POSE_CSV_HEADER, poses_from_frames, read_pose_csv, write_pose_csv
from smcvs.vision.pose_noise import MIN_POSES, measure_pose_noise, pose_errors
from smcvs.vision.virtual_camera import VirtualCamera

SCENARIO = experiment_from_dict(get_experiment("experiment-positioning"), {})
CSMO = build_task(SCENARIO).csMo


def _poses_of(e, csMo=CSMO):
    """Poses cMo whose PBVS error is exactly ``e``: C*_M_C = [thetau^-1(e[3:]), e[:3]]."""
    return np.array([inv(transform(thetau_to_rotation(x[3:]), x[:3])) @ csMo for x in e])


def _draws(n, seed=0, R=OBSERVER_POSE_COVARIANCE):
    rng = np.random.default_rng(seed)
    mean = np.array([1e-3, -2e-3, 5e-4, 2e-3, -1e-3, 3e-4])
    return rng.multivariate_normal(mean, np.array(R), size=n), mean


def _still_frames(n, seed=3, jitter=0.25):
    """The twin's camera at the task's desired pose, still: rendered dots, jittered."""
    cam, target = SCENARIO.camera_parameters(), SCENARIO.markers()
    wMc = inv(CSMO)  # the target at the origin of F
    return VirtualCamera(cam, target, lambda t: np.zeros(6), lambda q: wMc, np.eye(4),
                         noise_sigma=0.0, blur_sigma=1.0, jitter_sigma=jitter, n_frames=n,
                         seed=seed), TargetPoseEstimator(cam, target, blur_sigma=1.0)


def test_pose_errors_give_back_the_error_of_each_pose():
    e, _ = _draws(200, seed=1)
    got = pose_errors(_poses_of(e), CSMO)
    assert np.max(np.abs(got - e)) < 1e-14


def test_measured_covariance_is_the_true_one_within_its_standard_errors():
    n = 4000
    e, mean = _draws(n, seed=2)
    noise = measure_pose_noise(_poses_of(e), CSMO)
    R = np.array(OBSERVER_POSE_COVARIANCE)
    assert noise.n == n
    assert np.allclose(noise.R, np.cov(e, rowvar=False), rtol=1e-9, atol=0.0)
    se_mean = np.sqrt(np.diag(R) / n)
    assert np.all(np.abs(noise.mean - mean) < 4.5 * se_mean)
    se_cov = np.sqrt((np.outer(np.diag(R), np.diag(R)) + R ** 2) / n)  # Gaussian: var of s_ij
    assert np.all(np.abs(noise.R - R) < 4.5 * se_cov)
    assert np.allclose(noise.std, np.sqrt(np.diag(noise.R)), rtol=1e-15)
    for (i, j), rho in OBSERVER_POSE_CORRELATION.items():
        assert noise.correlation[i, j] == pytest.approx(rho, abs=2e-4)
    assert np.all(np.abs(noise.std_successive / noise.std - 1) < 0.1)
    assert noise.drifting == ()


def test_a_slow_drift_is_reported_on_its_component_only():
    e, _ = _draws(600, seed=3)
    e[:, 0] += np.linspace(0.0, 6 * OBSERVER_POSE_STD[0], len(e))  # 6 sigma over the recording
    noise = measure_pose_noise(_poses_of(e), CSMO)
    assert noise.drifting == ("e_x",)  # e_theta_y, correlated with e_x, did not move
    assert "# WARNING: not still" in noise.to_toml()


def test_rendered_still_frames_give_the_twins_measured_noise():
    frames, est = _still_frames(300)
    rows = poses_from_frames(frames, est)
    assert [r[2] for r in rows] == ["ok"] * 300
    noise = measure_pose_noise([pose_to_matrix(r[3:]) for r in rows], CSMO)
    # n = 300: a standard deviation's standard error is 4 %
    assert np.all(np.abs(noise.std / np.array(OBSERVER_POSE_STD) - 1) < 0.15), noise.std
    for (i, j), rho in OBSERVER_POSE_CORRELATION.items():
        assert noise.correlation[i, j] == pytest.approx(rho, abs=1e-3)
    assert noise.drifting == ()


def test_toml_reads_back_exactly_and_the_twin_takes_it():
    e, _ = _draws(100, seed=4)
    noise = measure_pose_noise(_poses_of(e), CSMO)
    text = noise.to_toml("a comment\non two lines")
    assert text.startswith("# a comment\n# on two lines\n")
    parsed = tomllib.loads(text)
    assert parsed["derivative"] == "observer"
    assert np.array_equal(np.array(parsed["derivative_options"]["R"]), noise.R)
    sc = experiment_from_dict(get_experiment("experiment-positioning"), parsed)
    assert np.array_equal(np.array(sc.derivative_kwargs()["R"]), noise.R)


def test_bad_input_is_refused_by_name():
    e, _ = _draws(MIN_POSES - 1, seed=5)
    with pytest.raises(ParameterError, match="at least 50 poses"):
        measure_pose_noise(_poses_of(e), CSMO)
    same = np.repeat(_poses_of(e[:1]), MIN_POSES, axis=0)
    with pytest.raises(ParameterError, match="not positive definite"):
        measure_pose_noise(same, CSMO)
    with pytest.raises(ParameterError, match=r"cMo.*\(n, 4, 4\)"):
        measure_pose_noise(np.zeros((60, 3, 4)), CSMO)
    bad = _poses_of(_draws(60, seed=6)[0])
    bad[7, 0, 3] = np.nan
    with pytest.raises(ParameterError, match="pose 7"):
        measure_pose_noise(bad, CSMO)
    with pytest.raises(ParameterError, match="csMo"):
        measure_pose_noise(bad[:50], np.eye(3))


def test_pose_csv_round_trip_and_malformed_rows(tmp_path):
    rows = [[0, 0.0, "ok", 0.01, -0.02, 0.5, 0.1, -0.2, 0.3],
            [1, 1 / 30, "tracking-lost"] + [None] * 6,
            [2, 2 / 30, "ok", 1e-17, 0.1 + 0.2, 0.5, 0.0, 0.0, -3.0]]
    path = write_pose_csv(tmp_path / "p.csv", rows)
    back, cMo = read_pose_csv(path)
    assert back == rows
    assert cMo.shape == (2, 4, 4)
    head = ",".join(POSE_CSV_HEADER)
    cases = {"first line must be the header": "index,t,x\n0,0,ok\n",
             "p.csv:3.*has 8 fields": f"{head}\n0,0,ok,0,0,0.5,0,0,0\n1,0.1,ok,0,0,0.5,0,0\n",
             "p.csv:2.*needs 6 numbers": f"{head}\n0,0,ok,0,,0.5,0,0,0\n",
             "p.csv:2.*not finite": f"{head}\n0,0,ok,0,nan,0.5,0,0,0\n",
             "p.csv:2.*no pose": f"{head}\n0,0,detection,0,0,0.5,0,0,0\n",
             "p.csv:2.*index": f"{head}\nx,0,ok,0,0,0.5,0,0,0\n"}
    for msg, text in cases.items():
        (tmp_path / "p.csv").write_text(text)
        with pytest.raises(ParameterError, match=msg):
            read_pose_csv(tmp_path / "p.csv")
    with pytest.raises(ParameterError, match="file not found"):
        read_pose_csv(tmp_path / "missing.csv")


@pytest.fixture(scope="module")
def frame_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("still")
    frames, _ = _still_frames(60, seed=8)
    with frames:
        for f in frames:
            cv2.imwrite(str(folder / f"frame{f.index:03d}.png"), f.image)
    return folder


def test_cli_on_frames_and_on_their_csv(frame_dir, tmp_path, capsys):
    csv_path, out1, out2 = tmp_path / "poses.csv", tmp_path / "a.toml", tmp_path / "b.toml"
    assert main(["calibrate", "pose-noise", str(frame_dir), "--poses-out", str(csv_path),
                 "--out", str(out1)]) == 0
    text = capsys.readouterr().out
    assert "60 pose(s) of 60 frame(s)" in text and "correlation e_x/e_thetauy: -0.99" in text
    assert main(["calibrate", "pose-noise", str(csv_path), "--out", str(out2)]) == 0
    r1 = tomllib.loads(out1.read_text())["derivative_options"]["R"]
    r2 = tomllib.loads(out2.read_text())["derivative_options"]["R"]
    assert r1 == r2
    std = np.sqrt(np.diag(r1))
    assert np.all(np.abs(std / np.array(OBSERVER_POSE_STD) - 1) < 0.35)  # n = 60: 9 % a sigma
    rows, _ = read_pose_csv(csv_path)
    rows[10][6] += 0.3  # frame 10's angle a: a wrong pose
    write_pose_csv(csv_path, rows)
    capsys.readouterr()
    assert main(["calibrate", "pose-noise", str(csv_path)]) == 0
    text = capsys.readouterr().out
    assert "WARNING: 1 outlier pose(s)" in text and "kept in R: frames 10\n" in text


def test_cli_carries_the_config_and_refuses_conflicts(frame_dir, tmp_path, capsys):
    csv_path = tmp_path / "poses.csv"
    assert main(["calibrate", "pose-noise", str(frame_dir), "--poses-out", str(csv_path)]) == 0
    cfg, out = tmp_path / "cfg.toml", tmp_path / "n.toml"
    cfg.write_text("# the cell's gains\nKa = 2.0\nq0 = [0.1, -1.2, 1.5, 0.0, 1.2, 0.3]\n")
    assert main(["calibrate", "pose-noise", str(csv_path), "--config", str(cfg),
                 "--out", str(out)]) == 0
    parsed = tomllib.loads(out.read_text())
    assert parsed["Ka"] == 2.0 and parsed["q0"][1] == -1.2
    assert parsed["derivative"] == "observer" and len(parsed["derivative_options"]["R"]) == 6
    assert experiment_from_dict(get_experiment("experiment-positioning"), parsed).Ka == 2.0
    capsys.readouterr()
    out.unlink()
    cfg.write_text("no_such_field = 1\n")
    assert main(["calibrate", "pose-noise", str(csv_path), "--config", str(cfg),
                 "--out", str(out)]) == 2
    assert "no_such_field" in capsys.readouterr().err and not out.exists()
    cfg.write_text('derivative = "levant"\n')
    assert main(["calibrate", "pose-noise", str(csv_path), "--config", str(cfg)]) == 2
    assert "sets derivative" in capsys.readouterr().err
    assert main(["calibrate", "pose-noise", str(csv_path), "--intrinsics", "cam.yml"]) == 2
    assert "not to a pose CSV" in capsys.readouterr().err
    assert main(["calibrate", "pose-noise", str(csv_path), "--scenario",
                 "ibvs-positioning"]) == 2
    assert "eye-in-hand PBVS" in capsys.readouterr().err


def test_servo_setup_takes_the_observer_config(tmp_path):
    e, _ = _draws(100, seed=9)
    parsed = tomllib.loads(measure_pose_noise(_poses_of(e), CSMO).to_toml())
    setup = build_setup("experiment-positioning", "smc-acc-pinv", overrides=parsed)
    est = setup.controller.estimator
    assert type(est).__name__ == "JointKalmanObserver"
    assert np.array_equal(est.R, np.array(parsed["derivative_options"]["R"]))
    with pytest.raises(ParameterError, match="derivative"):
        build_setup("tracking", "smc-acc-pinv", overrides=parsed)  # e' exact: no estimator
    with pytest.raises(ParameterError, match="config"):
        build_setup("none", "test-joint-sweep", overrides={"Ka": 1.0})


def test_flipped_and_wrong_poses_are_reported_not_dropped():
    e, _ = _draws(500, seed=10)
    clean = measure_pose_noise(_poses_of(e), CSMO)
    assert clean.outliers == ()
    bad = e.copy()
    bad[[17, 250, 499], 3] += 0.2  # 0.2 rad of tilt: 30 sigmas (the planar pose's other side)
    noisy = measure_pose_noise(_poses_of(bad), CSMO)
    assert noisy.outliers == (17, 250, 499)
    assert noisy.n == 500 and noisy.std[3] > 2 * clean.std[3]  # kept in R, as said
    assert "# WARNING: 3 outlier pose(s)" in noisy.to_toml()
