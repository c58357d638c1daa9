"""``smcvs calibrate`` (smcvs.cli.calibrate): the camera command
on rendered images (with an image without the board), the hand-eye command on a pairs file,
bad input."""

import cv2
import numpy as np
import pytest

from smcvs.cli.calibrate import main
from smcvs.vision.calibration import board_texture, read_intrinsics
from smcvs.vision.handeye import read_hand_eye, write_pairs
from smcvs.vision.planar_render import render_planar
from smcvs.vision.pose import pose_error

from test_calibration import BOARD, TRUE, _views
from test_handeye import CME, _pairs


@pytest.fixture(scope="module")
def image_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("views")
    tex, texel, origin = board_texture(BOARD)
    for k, cMo in enumerate(_views(12, seed=4)):
        img = render_planar(TRUE, cMo, tex, texel, origin, supersample=2, blur_sigma=0.7,
                            noise_sigma=2.0, rng=k)
        cv2.imwrite(str(folder / f"view{k}.png"), img)
    cv2.imwrite(str(folder / "empty.png"), np.full((480, 640), 180, np.uint8))
    return folder


def test_calibrate_camera_prints_and_writes(image_dir, tmp_path, capsys):
    out = tmp_path / "camera.yml"
    assert main(["calibrate", "camera", str(image_dir), "--board", "chessboard:9x6:0.025",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "found in 12 of 13 image(s)" in text
    assert "empty.png: not used: no 9x6 chessboard found" in text
    assert "view10.png: rms" in text and "RMS reprojection error" in text
    cam = read_intrinsics(out)
    assert abs(cam.px / TRUE.px - 1) < 0.005 and abs(cam.u0 / TRUE.u0 - 1) < 0.005
    fs = cv2.FileStorage(str(out), cv2.FILE_STORAGE_READ)
    assert fs.getNode("rms").real() < 0.5
    fs.release()


def test_calibrate_camera_bad_input(image_dir, tmp_path, capsys):
    assert main(["calibrate", "camera", str(image_dir), "--board", "chess:9x6",
                 "--out", str(tmp_path / "c.yml")]) == 2
    assert "board" in capsys.readouterr().err
    assert main(["calibrate", "camera", str(tmp_path / "nothing"), "--board",
                 "chessboard:9x6:0.025", "--out", str(tmp_path / "c.yml")]) == 2
    assert main(["calibrate", "camera", str(image_dir / "empty.png"), "--board",
                 "chessboard:9x6:0.025", "--out", str(tmp_path / "c.yml")]) == 1
    assert "at least" in capsys.readouterr().err
    assert not (tmp_path / "c.yml").exists()


def test_calibrate_hand_eye(tmp_path, capsys):
    pairs = write_pairs(tmp_path / "pairs.json", _pairs())
    out = tmp_path / "he.json"
    assert main(["calibrate", "hand-eye", str(pairs), "--eye-in-hand", "--method", "park",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    for method in ("tsai", "park", "horaud", "andreff", "daniilidis"):
        assert method in text
    mode, cMe = read_hand_eye(out)
    dt, dr = pose_error(cMe, CME)
    assert mode == "eye-in-hand" and dt < 2e-3 and dr < 5e-3
    assert main(["calibrate", "hand-eye", str(pairs), "--eye-in-hand", "--method", "x"]) == 2
