"""The ``smcvs calibrate`` subcommand: camera intrinsics and hand-eye calibration of a real cell.

``smcvs calibrate camera IMAGES... --board chessboard:9x6:0.025 --out camera.yml`` finds the
board in each image (files or folders of images), prints the per-image RMS reprojection error
(and the images where the board was not found, with the reason), the intrinsics, the
distortion and the overall RMS, and writes OpenCV's YAML (or XML) for ``cv2.FileStorage``.
A ChArUco board is given as ``--board charuco:COLSxROWS:SQUARE:MARKER[:DICT]``
(:func:`smcvs.vision.calibration.parse_board`).

``smcvs calibrate hand-eye --capture DIR --eye-in-hand --rsi-config XML --camera SOURCE
--intrinsics FILE --board SPEC`` first records the pairs over RSI (:mod:`smcvs.cli._capture`,
:class:`smcvs.scenarios.handeye_capture.HandEyeCapture`), then calibrates them as below.

``smcvs calibrate hand-eye PAIRS --eye-in-hand|--eye-to-hand [--out hand_eye.json]`` reads
the pairs (:func:`smcvs.vision.handeye.read_pairs`; pairs with images need ``--intrinsics``
and ``--board``), runs every OpenCV method (or ``--method NAME``), prints each one's result
and residuals, and writes the chosen method's (``--method``, default ``tsai``) with the
comparison.

``smcvs calibrate pose-noise INPUT [--scenario NAME] [--config FILE] [--out noise.toml]``
measures the pose noise of a still camera and target for the joint Kalman observer
(:mod:`smcvs.vision.pose_noise`): INPUT is a pose CSV (``index,t,status,x,y,z,a,b,g``) or the
frames themselves (a video or a folder of images, with ``--intrinsics`` and ``--target``; the
per-frame poses go to ``--poses-out``). It prints the mean, standard deviations and strong
correlations of the PBVS error ``e`` of the scenario's task and the drift check, and writes
``derivative = "observer"`` with ``R`` as a ``--config`` file for ``smcvs run`` and
``smcvs servo`` (followed by ``--config``'s own overrides when given).

:mod:`smcvs.cli` calls :func:`register`; ``python -m smcvs.cli.calibrate calibrate ...`` runs
the subcommand alone. Exit status: 0 done, 2 bad input, 1 a calibration that failed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ParameterError, SmcvsError

__all__ = ["register", "run", "main"]


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``calibrate`` subcommand (``camera``, ``hand-eye``) to argparse subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers()`` returned.

    Returns
    -------
    argparse.ArgumentParser
        The new subparser; its ``func`` default is :func:`run`.
    """
    p = subparsers.add_parser("calibrate", help="calibrate the camera or the hand-eye transform",
                              description="Calibrate a real cell's camera (intrinsics and "
                                          "distortion) or its hand-eye transform (cMe).")
    kinds = p.add_subparsers(dest="kind", required=True)
    cam = kinds.add_parser("camera", help="intrinsics and distortion from board images")
    cam.add_argument("images", nargs="+", help="image files or folders of images")
    cam.add_argument("--board", required=True,
                     help="chessboard:COLSxROWS:SQUARE (inner corners, m) or "
                          "charuco:COLSxROWS:SQUARE:MARKER[:DICT] (squares, m)")
    cam.add_argument("--out", required=True, help="output OpenCV file (.yml, .yaml or .xml)")
    cam.add_argument("--fix-k3", action="store_true",
                     help="keep k3 = 0 (narrow lenses, few views)")
    he = kinds.add_parser("hand-eye", help="cMe (eye-in-hand) or the camera pose (eye-to-hand)")
    he.add_argument("pairs", nargs="?", default=None,
                    help="pairs file (.json or .csv, see docs/real_cell.md); not with --capture")
    mode = he.add_mutually_exclusive_group(required=True)
    mode.add_argument("--eye-in-hand", dest="mode", action="store_const", const="eye-in-hand",
                      help="camera on the flange: gives cMe")
    mode.add_argument("--eye-to-hand", dest="mode", action="store_const", const="eye-to-hand",
                      help="camera fixed in the cell: gives its pose in the base frame")
    he.add_argument("--method", default="tsai",
                    help="method whose result is written: tsai, park, horaud, andreff, "
                         "daniilidis (all are compared); default tsai")
    he.add_argument("--intrinsics", help="camera file, for pairs given by an image")
    he.add_argument("--board", help="board, for pairs given by an image")
    he.add_argument("--out", help="output JSON file (with --capture: default DIR/hand_eye.json)")
    cap = he.add_argument_group("capture the pairs over RSI (then calibrate them)")
    cap.add_argument("--capture", metavar="DIR", default=None,
                     help="record pairs into DIR (pairNN.png, pairs.json) while smcvs moves the "
                          "robot over RSI through --postures, or holds it (zero corrections) "
                          "and captures every --every s while the robot's program moves it")
    cap.add_argument("--rsi-config", metavar="XML", help="RSI EthernetConfig.xml")
    cap.add_argument("--camera", default=None, metavar="SOURCE",
                     help="'virtual' (a board 0.5 m in front of the camera at the start, "
                          "the Sec. 11.1 iv mounting), a device index, a video or a folder")
    cap.add_argument("--camera-rate", type=float, default=30.0, help="camera rate (Hz)")
    cap.add_argument("--postures", default="auto",
                     help="'auto' (turns of the wrist about three axes around the start "
                          "posture) or 'none' (hold still, capture every --every s)")
    cap.add_argument("--every", type=float, default=2.0, help="seconds between captures "
                     "with --postures none")
    cap.add_argument("--count", type=int, default=12, help="captures with --postures none")
    cap.add_argument("--bind", default=None, metavar="IP", help="listen address")
    cap.add_argument("--port", type=int, default=None, help="listen port")
    cap.add_argument("--duration", type=float, default=120.0,
                     help="give up after this long (s of robot time)")
    cap.add_argument("--wait", type=float, default=None,
                     help="give up waiting for the robot after (s)")
    pn = kinds.add_parser("pose-noise", help="the observer's R from poses of a still camera "
                          "and target", description="Measure the noise of the PBVS error e "
                          "(eq. 58) over frames of a still camera and target: the joint Kalman "
                          "observer's R (derivative = 'observer').")
    pn.add_argument("input", help="a pose CSV (index,t,status,x,y,z,a,b,g) or the frames: "
                                  "a video file or a folder of images")
    pn.add_argument("--scenario", default="experiment-positioning",
                    help="the eye-in-hand PBVS task whose desired pose C*_M_O defines e: "
                         "experiment-positioning (default) or experiment-tracking")
    pn.add_argument("--config", help="TOML scenario overrides (as smcvs run --config); copied "
                                     "after R into --out")
    pn.add_argument("--intrinsics", help="camera file, for frames (default the scenario's)")
    pn.add_argument("--target", help="target file, for frames (default the scenario's)")
    pn.add_argument("--rate", type=float, default=30.0, help="frame rate of a folder (Hz)")
    pn.add_argument("--poses-out", help="write the per-frame poses of frames as CSV")
    pn.add_argument("--out", help="write the --config TOML (derivative = 'observer', R)")
    p.set_defaults(func=run)
    return p


def _image_files(items) -> list[Path]:
    from ..vision.frames import IMAGE_SUFFIXES, _natural_key
    files = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            found = sorted((f for f in path.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES),
                           key=_natural_key)
            if not found:
                raise ParameterError("images", str(path), "folder holds no image")
            files.extend(found)
        elif path.is_file():
            files.append(path)
        else:
            raise ParameterError("images", str(path), "no such file or folder")
    return files


def _camera(args) -> int:
    import cv2

    from ..vision.calibration import calibrate_camera, parse_board, write_intrinsics

    board = parse_board(args.board)
    out = Path(args.out)
    if out.suffix.lower() not in (".yml", ".yaml", ".xml"):
        raise ParameterError("--out", args.out, "must end in .yml, .yaml or .xml")
    files = _image_files(args.images)
    images, names, unreadable = [], [], {}
    for f in files:
        img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        if img is None:
            unreadable[str(f)] = "not a readable image"
        else:
            images.append(img)
            names.append(str(f))
    flags = cv2.CALIB_FIX_K3 if args.fix_k3 else 0
    cal = calibrate_camera(images, board, names=names, flags=flags)
    rejected = {**unreadable, **cal.rejected}
    print(f"board {board.spec()}: found in {len(cal.per_image)} of {len(files)} image(s)")
    for name in names:
        if name in cal.per_image:
            print(f"  {name}: rms {cal.per_image[name]:.3f} px")
    for name, reason in rejected.items():
        print(f"  {name}: not used: {reason}")
    c = cal.camera
    print(f"fx {c.px:.3f} px  fy {c.py:.3f} px  cx {c.u0:.3f} px  cy {c.v0:.3f} px  "
          f"({c.width}x{c.height})")
    print("distortion (k1, k2, p1, p2, k3): " + ", ".join(f"{d:.6g}" for d in c.dist_coeffs))
    print(f"RMS reprojection error {cal.rms:.4f} px over {len(cal.per_image)} view(s)")
    path = write_intrinsics(out, cal)
    print(f"wrote {path}")
    return 0


def _hand_eye(args) -> int:
    from ..vision.handeye import METHODS, compare_methods, read_pairs, write_hand_eye

    if args.method not in METHODS:
        raise ParameterError("--method", args.method, f"must be one of {', '.join(METHODS)}")
    pose_from_image = None
    if getattr(args, "capture", None):
        from ._capture import capture_pairs
        if args.pairs is not None:
            raise ParameterError("pairs", args.pairs, "not with --capture (the pairs are captured)")
        args.pairs = capture_pairs(args)
        args.out = args.out or str(Path(args.capture) / "hand_eye.json")
    elif args.pairs is None:
        raise ParameterError("pairs", None, "give a pairs file, or --capture DIR")
    if args.intrinsics or args.board:
        pose_from_image = _board_pose_reader(args)
    pairs = read_pairs(args.pairs, pose_from_image=pose_from_image)
    comparison = compare_methods(pairs, args.mode)
    name = "cMe" if args.mode == "eye-in-hand" else "fMc (camera in base)"
    print(f"{len(pairs)} pair(s), {args.mode}: {name} [x y z (m), a b g (rad)] and residuals "
          "(spread of the board pose that must stay constant)")
    from ..spatial import matrix_to_pose
    for method, res in comparison.items():
        if isinstance(res, SmcvsError):
            print(f"  {method:10s} failed: {res}")
            continue
        pose = " ".join(f"{v:+.5f}" for v in matrix_to_pose(res.transform))
        print(f"  {method:10s} {pose}   rms {res.rms_translation * 1e3:.3f} mm "
              f"{res.rms_rotation * 1e3:.3f} mrad, max {res.max_translation * 1e3:.3f} mm "
              f"{res.max_rotation * 1e3:.3f} mrad")
    chosen = comparison[args.method]
    if isinstance(chosen, SmcvsError):
        print(f"smcvs calibrate: failed: {args.method}: {chosen}", file=sys.stderr)
        return 1
    if args.out:
        print(f"wrote {write_hand_eye(args.out, chosen, comparison)} ({args.method})")
    return 0


def _board_pose_reader(args):
    import cv2

    from ..vision.calibration import find_board, parse_board, read_intrinsics

    if not (args.intrinsics and args.board):
        raise ParameterError("--intrinsics/--board", (args.intrinsics, args.board),
                             "pairs given by images need both")
    camera = read_intrinsics(args.intrinsics)
    board = parse_board(args.board)

    def pose(path):
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise ParameterError("image", str(path), "not a readable image")
        found, reason = find_board(img, board)
        if found is None:
            raise ParameterError("image", str(path), reason)
        ok, rvec, tvec = cv2.solvePnP(found[0], found[1], camera.K, camera.dist_coeffs,
                                      flags=cv2.SOLVEPNP_ITERATIVE)
        if not ok:
            raise ParameterError("image", str(path), "solvePnP found no board pose")
        from ..spatial import thetau_to_rotation, transform
        return transform(thetau_to_rotation(rvec.ravel()), tvec.ravel())

    return pose


def _pose_noise(args) -> int:
    import tomllib

    import numpy as np

    from .._io import write_text
    from ..scenarios.experiment import EXPERIMENTS, build_task, experiment_from_dict
    from ..scenarios.experiment import get_experiment
    from ..spatial import matrix_to_pose, pose_to_matrix
    from ..vision.offline import poses_from_frames, read_pose_csv, write_pose_csv
    from ..vision.pose_noise import DRIFT_RATIO, E_NAMES, OUTLIER_SIGMAS, measure_pose_noise
    from ._common import read_toml

    if args.scenario not in EXPERIMENTS:
        raise ParameterError("--scenario", args.scenario,
                             f"must be one of {', '.join(sorted(EXPERIMENTS))}")
    overrides = read_toml("--config", args.config) if args.config else {}
    for key in ("derivative", "derivative_options"):
        if key in overrides:
            raise ParameterError("--config", args.config, f"sets {key}, which pose-noise "
                                 "writes: remove it from the file")
    sc = experiment_from_dict(get_experiment(args.scenario), overrides)
    if sc.task != "pbvs-eye-in-hand":
        raise ParameterError("--scenario", args.scenario, f"its task is {sc.task}; the pose "
                             "noise is measured for the eye-in-hand PBVS task")
    csMo = build_task(sc).csMo
    source = Path(args.input)
    if source.suffix.lower() == ".csv":
        if args.intrinsics or args.target or args.poses_out:
            raise ParameterError("--intrinsics/--target/--poses-out", args.input,
                                 "apply to frames, not to a pose CSV")
        rows, cMo = read_pose_csv(source)
    else:
        from ..vision.calibration import read_intrinsics
        from ..vision.frames import open_source
        from ..vision.observe import TargetPoseEstimator
        from ..vision.target_file import load_target
        cam = read_intrinsics(args.intrinsics) if args.intrinsics else sc.camera_parameters()
        target = load_target(args.target) if args.target else sc.markers()
        rows = poses_from_frames(open_source(str(source), rate=args.rate),
                                 TargetPoseEstimator(cam, target))
        if args.poses_out:
            print(f"wrote {write_pose_csv(args.poses_out, rows)} ({len(rows)} frames)")
        cMo = np.array([pose_to_matrix(r[3:]) for r in rows if r[2] == "ok"]).reshape(-1, 4, 4)
    ok_index = [r[0] for r in rows if r[2] == "ok"]  # frame index of each pose
    rejected = {}
    for r in rows:
        if r[2] != "ok":
            rejected[r[2]] = rejected.get(r[2], 0) + 1
    print(f"{args.input}: {len(cMo)} pose(s) of {len(rows)} frame(s)"
          + (" (rejected: " + ", ".join(f"{k} {v}" for k, v in sorted(rejected.items())) + ")"
             if rejected else ""))
    noise = measure_pose_noise(cMo, csMo)
    names = E_NAMES
    print(f"e (eq. 58) of {args.scenario}, C*_M_O = "
          + " ".join(f"{v:+.4f}" for v in matrix_to_pose(csMo)) + " [m, rad]:")
    print(f"  {'':10s} {'mean':>11s} {'std':>11s} {'std of diff/sqrt2':>18s}")
    for k, name in enumerate(names):
        unit = "mm" if k < 3 else "mrad"
        print(f"  {name:10s} {noise.mean[k] * 1e3:+9.4f} {unit:4s} {noise.std[k] * 1e3:8.4f} "
              f"{unit:4s} {noise.std_successive[k] * 1e3:13.4f} {unit}")
    for i in range(6):
        for j in range(i + 1, 6):
            if abs(noise.correlation[i, j]) >= 0.5:
                print(f"  correlation {names[i]}/{names[j]}: {noise.correlation[i, j]:+.4f}")
    if noise.drifting:
        print("  WARNING: not still: " + ", ".join(noise.drifting) + " (the spread about the "
              f"mean exceeds {DRIFT_RATIO} x the spread of successive differences: the camera "
              "or the target moved, or the noise is not white)")
    if noise.outliers:
        at = [ok_index[k] for k in noise.outliers]
        print(f"  WARNING: {len(at)} outlier pose(s), over {OUTLIER_SIGMAS:g} robust sigmas from "
              "the median (a wrong detection or the planar pose's other solution), kept in R: "
              "frames " + ", ".join(map(str, at[:20])) + (", ..." if len(at) > 20 else ""))
    if args.out:
        text = noise.to_toml(f"smcvs calibrate pose-noise {args.input} --scenario "
                             f"{args.scenario}" + (f" --config {args.config}" if args.config
                                                   else ""))
        if args.config:
            text += f"\n# the overrides of {args.config}:\n" + Path(args.config).read_text(
                encoding="utf-8")
        parsed = tomllib.loads(text)  # what smcvs run --config will read
        experiment_from_dict(get_experiment(args.scenario), parsed)  # and accept
        print(f"wrote {write_text(args.out, text)} (derivative = observer with R; use it as "
              f"--config)")
    return 0


def run(args) -> int:
    """Handle ``smcvs calibrate camera|hand-eye|pose-noise``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of the subparser made by :func:`register`: ``kind``
        (``'camera'``, ``'hand-eye'`` or ``'pose-noise'``) and that kind's options.

    Returns
    -------
    int
        0 on success, 2 for bad input, 1 when the calibration failed.
    """
    try:
        return {"camera": _camera, "hand-eye": _hand_eye,
                "pose-noise": _pose_noise}[args.kind](args)
    except ParameterError as exc:
        print(f"smcvs calibrate: error: {exc}", file=sys.stderr)
        return 2
    except (SmcvsError, OSError) as exc:
        print(f"smcvs calibrate: failed: {exc}", file=sys.stderr)
        return 1


def main(argv=None) -> int:
    """Run ``calibrate`` as a standalone command (``python -m smcvs.cli.calibrate``).

    Parameters
    ----------
    argv : list of str, optional
        The arguments, starting with ``calibrate``; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status of :func:`run`.
    """
    from ._common import standalone
    return standalone(register, argv)


if __name__ == "__main__":
    sys.exit(main())
