"""``smcvs servo`` through a camera: the setup of :func:`build_rsi_setup` with a real pose source.

:func:`build_camera_setup` takes the setup of a scenario and controller
(:func:`smcvs.scenarios.servo.build_rsi_setup`: the control thread of Sec. 11.1, its gains,
desired pose ``csMo``, filter and q(0)) and replaces its simulated camera with a
:class:`~smcvs.vision.camera_pose_source.CameraPoseSource` on a frame source:

* the camera's intrinsics and distortion from ``smcvs calibrate camera`` (OpenCV YAML/XML);
* the controller's camera mounting ``cMe`` from ``smcvs calibrate hand-eye --eye-in-hand``
  (the scenario's ``cMe`` when none is given);
* the target (dots or an ArUco marker) from a target file;
* without files, the scenario's own camera and target: for the Sec. 11 scenarios those of the
  twin (:meth:`~smcvs.scenarios.experiment.ExperimentScenario.camera_parameters` and
  :meth:`~smcvs.scenarios.experiment.ExperimentScenario.markers`: the Sec. 11.1 iv camera and
  the 0.17 m square of Sec. 11.1 v with the twin's 4 mm dots), for the Sec. 10 tracking task
  the Sec. 9.1 i camera and the 0.1 m square of Sec. 9.1 iv;
* the frames from a device, a video, a folder, or ``'virtual'``: a
  :class:`~smcvs.vision.virtual_camera.VirtualCamera` that renders the scenario's true target
  from the joints the runner last measured (``CameraPoseSource.last_q``, one vision period old
  at most), on the host's monotonic clock: the emulated cell without hardware.

The wiring of these options into the ``smcvs servo`` command (``--camera``, ``--intrinsics``,
``--hand-eye``, ``--target``) is left to the command-line package.
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import ParameterError
from ..vision.calibration import read_intrinsics
from ..vision.camera import CameraParameters
from ..vision.camera_pose_source import CameraPoseSource
from ..vision.frames import FrameSource, open_source
from ..vision.handeye import read_hand_eye
from ..vision.markers import MarkerTarget
from ..vision.observe import TargetPoseEstimator
from ..vision.pbvs import PBVSTask
from ..vision.target_file import load_target
from ..vision.virtual_camera import VirtualCamera
from .servo import build_rsi_setup

__all__ = ["build_camera_setup"]


def build_camera_setup(scenario: str, controller: str, camera="virtual", *, intrinsics=None,
                       hand_eye=None, target=None, ts: float | None = None,
                       overrides: dict | None = None, vision_period: float | None = None,
                       rate: float = 30.0, noise_sigma: float = 2.0, blur_sigma: float = 1.0,
                       latency: float = 0.0, max_age: float | None = None, max_jump=(0.05, 0.2),
                       start: bool = True, jitter_sigma: float = 0.0, hidden=(), frozen=(),
                       joints=None, hold_on_reject: bool = True, clock=None, sleep=None):
    """The servo setup of a scenario with the pose measured by a camera.

    Parameters
    ----------
    scenario, controller : str
        As for :func:`~smcvs.scenarios.servo.build_rsi_setup` (an eye-in-hand PBVS scenario).
    camera : str, int or FrameSource, optional
        ``'virtual'`` (default), a device index, a video file, a URL, a folder, or a source.
    intrinsics : str, Path or CameraParameters, optional
        The camera file (``smcvs calibrate camera --out``); default the scenario's camera
        (Sec. 11.1 iv for the Sec. 11 scenarios, Sec. 9.1 i for ``tracking``).
    hand_eye : str, Path or ndarray (4, 4), optional
        ``cMe``: a ``smcvs calibrate hand-eye --eye-in-hand`` file or the matrix; default the
        scenario's.
    target : str, Path, MarkerTarget or ArucoTarget, optional
        The target file or object; default the scenario's (the twin's dots for the Sec. 11
        scenarios: side 0.17 m, radius 4 mm).
    ts, overrides, vision_period : optional
        Passed to :func:`~smcvs.scenarios.servo.build_rsi_setup`.
    rate, noise_sigma, blur_sigma, latency : float, optional
        The virtual camera's frame rate (Hz), image noise (grey levels), blur (px) and
        latency (s).
    max_age : float, optional
        Oldest pose handed to the controller (s); default twice the vision period.
    max_jump : (float, float) or None, optional
        Largest accepted pose change between frames (m, rad).
    jitter_sigma : float, optional
        The virtual camera's random displacement of each dot's image (px); default 0.
    hidden, frozen : sequence of (float, float), optional
        The virtual camera's fault intervals (s since its first frame): target out of view,
        no frames (:class:`~smcvs.vision.virtual_camera.VirtualCamera`). Default none.
    joints : callable, optional
        ``joints(t) -> q`` the virtual camera renders from (e.g. an emulator's arm at capture
        time); default the joints the runner measured last (at most a vision period old).
    clock, sleep : callable, optional
        The virtual camera's and the pose source's clock (``clock() -> s``) and
        ``sleep(s)``; default ``time.monotonic`` and ``time.sleep``. An emulated cell may run
        them on the emulated robot's time, so that the camera, the target's motion and the
        robot keep in step when the emulator runs slower than the wall clock.
    hold_on_reject : bool, optional
        The pose source returns no pose once a frame newer than its pose is rejected, and
        the runner holds at its next control step (``ServoSetup.hold_without_pose``);
        default True. False keeps the newest pose until ``max_age``.
    start : bool, optional
        Start the vision thread now (default True); call ``setup.pose_source.close()`` at the
        end.

    Returns
    -------
    smcvs.rsi.runner.ServoSetup
        Its ``pose_source`` is the :class:`CameraPoseSource` (``stats()`` for the report)
        and its controller uses the calibrated ``cMe``.

    Raises
    ------
    ParameterError
        If a file is missing or malformed, the hand-eye file is not eye-in-hand, the
        frame source cannot be opened (:class:`~smcvs.vision.frames.FrameSourceError`), or
        the scenario's desired pose cannot be seen by a camera (``positioning``: Sec. 9.1 v
        puts the desired camera at the object's origin, ``C*_M_O = I``).
    """
    setup = build_rsi_setup(scenario, controller, ts=ts, overrides=overrides,
                            vision_period=vision_period)
    truth = setup.pose_source  # SimulatedCamera: the scenario's true mounting and target
    default_cam, default_target = _scenario_camera(scenario, overrides, setup.controller.csMo)
    if intrinsics is None:
        cam = default_cam
    elif isinstance(intrinsics, CameraParameters):
        cam = intrinsics
    else:
        cam = read_intrinsics(intrinsics)
    if hand_eye is None:
        cMe = truth.task.cMe
    elif isinstance(hand_eye, (str, bytes)) or hasattr(hand_eye, "__fspath__"):
        mode, cMe = read_hand_eye(hand_eye)
        if mode != "eye-in-hand":
            raise ParameterError("hand-eye", str(hand_eye), "must be an eye-in-hand result (cMe)")
    else:
        cMe = np.asarray(hand_eye, dtype=float)
    if target is None:
        target = default_target
    elif not hasattr(target, "points"):
        target = load_target(target)
    ctrl = setup.controller
    ctrl.task = PBVSTask(ctrl.task.robot, cMe)
    estimator = TargetPoseEstimator(cam, target, blur_sigma=blur_sigma)
    max_age = 2.0 * setup.vision_period if max_age is None else max_age
    holder = {}
    q_start = np.array(setup.q_start, dtype=float)
    if isinstance(camera, FrameSource):
        frames = camera
    elif camera == "virtual":
        def measured_joints(t):
            src = holder.get("src")
            return q_start if src is None or src.last_q is None else src.last_q

        # the target moves from the camera's first frame on (its t0, on the monotonic clock)
        frames = VirtualCamera(cam, target, joints or measured_joints, truth.task.camera_pose,
                               lambda t: truth.target.pose(t - frames.t0), rate=rate,
                               latency=latency, noise_sigma=noise_sigma, blur_sigma=blur_sigma,
                               jitter_sigma=jitter_sigma, hidden=hidden, frozen=frozen,
                               clock=clock or time.monotonic, sleep=sleep)
    else:
        frames = open_source(camera, rate=rate)
    try:
        src = CameraPoseSource(frames, estimator, max_age=max_age, max_jump=max_jump,
                               hold_on_reject=hold_on_reject, clock=clock)
    except BaseException:
        frames.close()
        raise
    holder["src"] = src
    setup.pose_source = src
    setup.hold_without_pose = bool(hold_on_reject)
    if start:
        src.start()
    return setup


def _scenario_camera(scenario: str, overrides, csMo):
    """The camera and the target a scenario's twin sees (the defaults of the camera setup).

    The Sec. 11 scenarios: the twin's (:class:`~smcvs.scenarios.experiment.ExperimentScenario`
    with the same overrides). The paper gives no dot radius; the twin's is 4 mm because at the
    paper's q(0) (Sec. 11.1 viii, s(0) read as C*_M_C(0)) the left dots' centres are 9 and
    18 px from the image's left edge: ``MarkerTarget.paper_experiment()``'s default radius
    (side / 10 = 17 mm, 26 px there) would cut them. The Sec. 9-10 scenarios: the Sec. 9.1 i
    camera and the 0.1 m square of Sec. 9.1 iv.
    """
    from .experiment import EXPERIMENTS, experiment_from_dict, get_experiment
    if scenario in EXPERIMENTS:
        extra = {k: v for k, v in (overrides or {}).items() if k not in ("ts", "vision_period")}
        sc = experiment_from_dict(get_experiment(scenario), extra)
        return sc.camera_parameters(), sc.markers()
    if float(np.asarray(csMo)[2, 3]) <= 0.0:
        raise ParameterError("scenario", scenario,
                             "its desired object pose C*_M_O puts the object at or behind the "
                             "desired camera (Sec. 9.1 v: C*_M_O = I): no camera can see it; "
                             "use experiment-positioning")
    return CameraParameters.paper_simulation(), MarkerTarget.paper_simulation()
