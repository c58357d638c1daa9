"""Hand-eye calibration (smcvs.vision.handeye): the issue-15 must-hold (15 pairs with 0.5 mm /
0.5 mrad pose noise recover cMe within 2 mm / 5 mrad), eye-to-hand, the five OpenCV methods
compared, residuals, pairs files."""

import json

import numpy as np
import pytest

from smcvs.errors import ParameterError
from smcvs.spatial import inv, pose_to_matrix
from smcvs.vision.calibration import CalibrationError
from smcvs.vision.handeye import (METHODS, HandEyePair, calibrate_hand_eye, compare_methods,
                                  perturb, read_pairs, write_pairs)
from smcvs.vision.pbvs import PBVSTask
from smcvs.vision.pose import pose_error

#: A camera 8 cm off the flange axis, looking along it, turned 90 deg about it.
CME = pose_to_matrix([0.03, -0.08, 0.05, 0.02, -0.03, 1.5708])
#: The board, fixed in the base frame, 0.9 m in front of the robot.
FMO = pose_to_matrix([0.9, 0.1, 0.2, 0.0, 1.5708, 0.0])


def _camera_poses(n, rng):
    """Camera poses looking at the board from 0.4-0.6 m, tilted up to 0.6 rad (34 deg) and
    turned up to 1.2 rad (69 deg) about the optical axis: the varied rotations a hand-eye
    session needs (with tilts of 0.4 rad and turns of 0.8 rad, 1 set in 60 misses 2 mm)."""
    out = []
    for _ in range(n):
        cMo = pose_to_matrix([rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05),
                              rng.uniform(0.4, 0.6), *rng.uniform(-0.6, 0.6, 2),
                              rng.uniform(-1.2, 1.2)])
        out.append(FMO @ inv(cMo))
    return out


def _pairs(n=15, noise=(5e-4, 5e-4), seed=0):
    rng = np.random.default_rng(seed)
    pairs = []
    for fMc in _camera_poses(n, rng):
        fMe = fMc @ CME              # F_M_C = F_M_E inv(cMe)
        cMo = inv(fMc) @ FMO
        pairs.append(HandEyePair(perturb(fMe, rng, *noise), perturb(cMo, rng, *noise)))
    return pairs


@pytest.mark.parametrize("method", list(METHODS))
def test_noise_free_pairs_give_cMe_exactly(method):
    res = calibrate_hand_eye(_pairs(noise=(0.0, 0.0)), "eye-in-hand", method)
    dt, dr = pose_error(res.cMe, CME)
    assert dt < 1e-6 and dr < 1e-6
    assert res.rms_translation < 1e-6 and res.rms_rotation < 1e-6
    np.testing.assert_allclose(res.constant, FMO, atol=1e-6)


#: The must-hold is checked on ten sets of 15 noisy pairs, not on one draw.
PAIR_SETS = range(10)


def test_must_hold_15_pairs_0p5mm_0p5mrad_within_2mm_5mrad():
    """Tsai, Park, Horaud and Daniilidis hold on every set (on 60 of 60 sets in a longer run,
    worst 1.7 mm); Andreff's linear method does not: see the next test."""
    for k in PAIR_SETS:
        results = compare_methods(_pairs(seed=k), "eye-in-hand",
                                  methods=("tsai", "park", "horaud", "daniilidis"))
        for method, res in results.items():
            dt, dr = pose_error(res.cMe, CME)
            print(f"set {k} {method:10s} cMe error {dt * 1e3:.3f} mm {dr * 1e3:.3f} mrad; "
                  f"residual rms {res.rms_translation * 1e3:.3f} mm "
                  f"{res.rms_rotation * 1e3:.3f} mrad")
            assert dt < 2e-3 and dr < 5e-3, (k, method, dt, dr)
            # the residual sees the pose noise (about 1 mm here) and no more
            assert 2e-4 < res.rms_translation < 5e-3 and res.rms_rotation < 5e-3


def test_andreff_misses_the_2mm_must_hold_on_some_sets():
    """Andreff's method (linear, translation solved with the rotation) is the noisiest: on 49
    of 60 sets within 2 mm in a longer run, worst 3.5 mm. Its rotation holds everywhere."""
    within, worst = 0, 0.0
    for k in PAIR_SETS:
        dt, dr = pose_error(calibrate_hand_eye(_pairs(seed=k), method="andreff").cMe, CME)
        within += dt < 2e-3
        worst = max(worst, dt)
        assert dr < 5e-3 and dt < 5e-3, (k, dt, dr)
    print(f"andreff: within 2 mm on {within} of {len(PAIR_SETS)} sets, worst {worst * 1e3:.2f} mm")
    assert within >= 5


def test_the_result_is_the_cMe_of_PBVSTask():
    """Pairs made by a PBVSTask (flange poses from fkine, camera at task.camera_pose(q)): the
    calibrated cMe is the task's, and a task built with it puts the camera where it is."""
    from smcvs.robot import KukaKR6R900
    true = PBVSTask(KukaKR6R900(), CME)
    rng = np.random.default_rng(2)
    q0 = np.array([0.0, -1.2, 1.6, 0.0, 0.9, 0.0])
    pairs = []
    for _ in range(10):
        q = q0 + rng.uniform(-0.3, 0.3, 6)
        fMc = true.camera_pose(q)
        pairs.append(HandEyePair(true.robot.fkine(q), inv(fMc) @ FMO))
    res = calibrate_hand_eye(pairs)
    np.testing.assert_allclose(res.cMe, CME, atol=1e-6)
    built = PBVSTask(KukaKR6R900(), res.cMe)
    np.testing.assert_allclose(built.camera_pose(q0), true.camera_pose(q0), atol=1e-6)


@pytest.mark.parametrize("seed", range(5))
def test_eye_to_hand_gives_the_camera_in_the_base_frame(seed):
    """Camera 0.5-0.8 m from the board, 1.4 m from the base: over 40 sets the worst error is
    3.4 mm (Daniilidis) / 3.3 mrad (Tsai); 5 mm / 5 mrad is asserted."""
    rng = np.random.default_rng(seed)
    fMc = pose_to_matrix([1.2, 0.0, 0.8, 3.0, 0.3, 0.1])   # camera fixed in the cell
    eMo = pose_to_matrix([0.0, 0.02, 0.06, 0.1, 0.0, 0.4])  # board on the flange
    pairs = []
    for _ in range(15):
        cMo = pose_to_matrix([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1),
                              rng.uniform(0.5, 0.8), *rng.uniform(-0.5, 0.5, 2),
                              rng.uniform(-1, 1)])
        fMe = fMc @ cMo @ inv(eMo)
        pairs.append(HandEyePair(perturb(fMe, rng, 5e-4, 5e-4), perturb(cMo, rng, 5e-4, 5e-4)))
    for method, res in compare_methods(pairs, "eye-to-hand").items():
        dt, dr = pose_error(res.fMc, fMc)
        assert dt < 5e-3 and dr < 5e-3, (method, dt, dr)
        dt, dr = pose_error(res.constant, eMo)
        assert dt < 5e-3 and dr < 5e-3, method
        with pytest.raises(ParameterError, match="mode"):
            res.cMe


def test_rotations_about_one_axis_are_refused_with_a_reason():
    fMc0 = FMO @ inv(pose_to_matrix([0, 0, 0.5, 0, 0, 0]))
    pairs = [HandEyePair(fMc0 @ pose_to_matrix([0.01 * k, 0, 0.01 * k, 0, 0, 0.3 * k]) @ CME,
                         inv(fMc0 @ pose_to_matrix([0.01 * k, 0, 0.01 * k, 0, 0, 0.3 * k])) @ FMO)
             for k in range(6)]
    for method, res in compare_methods(pairs).items():
        assert isinstance(res, CalibrationError) and "single axis" in str(res), method
    # one pose tilted about another axis is enough to make it observable
    extra = fMc0 @ pose_to_matrix([0, 0.02, 0, 0.4, 0.0, 0.0])
    pairs.append(HandEyePair(extra @ CME, inv(extra) @ FMO))
    pairs.append(HandEyePair(fMc0 @ pose_to_matrix([0, 0, 0, 0, 0.4, 0.2]) @ CME,
                             inv(fMc0 @ pose_to_matrix([0, 0, 0, 0, 0.4, 0.2])) @ FMO))
    dt, dr = pose_error(calibrate_hand_eye(pairs).cMe, CME)
    assert dt < 1e-6 and dr < 1e-6


def test_too_few_pairs_and_bad_names():
    with pytest.raises(CalibrationError, match="at least"):
        calibrate_hand_eye(_pairs(2))
    with pytest.raises(ParameterError, match="method"):
        calibrate_hand_eye(_pairs(4), method="magic")
    with pytest.raises(ParameterError, match="mode"):
        calibrate_hand_eye(_pairs(4), mode="eye-on-hand")


@pytest.mark.parametrize("suffix", [".json", ".csv"])
def test_pairs_file_round_trip(tmp_path, suffix):
    pairs = _pairs(6)
    path = write_pairs(tmp_path / f"pairs{suffix}", pairs)
    back = read_pairs(path)
    assert len(back) == 6
    for a, b in zip(pairs, back):
        np.testing.assert_allclose(a.fMe, b.fMe, atol=1e-12)
        np.testing.assert_allclose(a.cMo, b.cMo, atol=1e-12)


def test_pairs_file_errors_name_the_pair(tmp_path):
    doc = {"format": "smcvs-hand-eye-pairs", "version": 1,
           "pairs": [{"fMe": [0, 0, 0, 0, 0, 0], "cMo": [0, 0, 1, 0, 0, 0]},
                     {"fMe": [0, 0, 0, 0, 0], "cMo": [0, 0, 1, 0, 0, 0]}]}
    path = tmp_path / "p.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ParameterError, match=r"pairs\[1\]\.fMe"):
        read_pairs(path)
    doc["pairs"][1] = {"fMe": [0, 0, 0, 0, 0, 0], "image": "a.png"}
    path.write_text(json.dumps(doc))
    with pytest.raises(ParameterError, match=r"pairs\[1\]\.image"):
        read_pairs(path)
    seen = []
    got = read_pairs(path, pose_from_image=lambda p: seen.append(p.name) or np.eye(4))
    assert seen == ["a.png"] and len(got) == 2
    (tmp_path / "p.csv").write_text("a,b\n")
    with pytest.raises(ParameterError, match="header"):
        read_pairs(tmp_path / "p.csv")
