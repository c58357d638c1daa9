"""The digital twin of the paper's experiments (Sec. 11) and two vision-in-the-loop positioning
runs (IBVS, eye-to-hand), as data, and the builder of a multi-rate run.

Experiment conditions (Sec. 11.1), all fields of :class:`ExperimentScenario`:

* i) SMC with joint accelerations and its continuous equivalent, both with ``J_s^+``
  (controllers ``smc-acc-pinv`` and ``continuous-vel``);
* ii) server 4 ms, control Ts = 100 ms, vision 100 ms; processing delay: one vision period
  (our choice, see :mod:`smcvs.sim.multirate`: with equal periods and the control thread's
  higher priority the control step uses the previous image);
* iii) commanded accelerations double-integrated into commanded positions at the server period;
* iv) camera ``[F_u, F_v] = [710.1, 709.8]``, 640x480, ``(u0, v0) = (310, 247)``, no distortion;
  ``cMe = [0, 0.07, -0.05, 0, 0, -pi/2]``;
* v) four markers on a square of side 0.17 m;
* vi) ``Ka = 10``, ``u+ = 0.1``;
* vii) first-order IIR filter with its pole at 0.4 on the pose signal before differentiation;
* viii) positioning: ``q(0) = [2.67, -1.80, 2.14, 0.79, -1.44, -0.97]``,
  ``s(0) = [0.111, 0.006, 0.045, -0.049, -0.012, 0.014]``;
* ix) tracking: same ``q(0)``, ``s_ref(t) = s(0) = [0, 0, 0.5, 0, 0, 0]`` ("the object is aligned
  with the camera optical axis at 0.5 m"), the target on a circle of radius 8.5 cm with a
  trapezoidal angular-velocity profile (from rest, 0.1 rad/s nominal, 1 rad/s^2).

Our reading of s, s_ref and the target pose (the paper is not self-consistent here):

* The feature is eq. 58 in both experiments, ``s = [c*t_c, thetau(c*R_c)]`` from ``C*_M_C``,
  with ``s_ref = 0`` (Sec. 8 says eq. 58 is used "for both simulations and experiments", and
  Fig. 15's straight 3D camera path is the eq. 58 behaviour).
* The vector of item ix, ``[0, 0, 0.5, 0, 0, 0]``, is read as the desired object pose in the
  desired camera frame, ``C*_M_O`` (the same as Sec. 10.1 iii); it is used in both experiments.
* Tracking: the screen is placed so that the camera starts at its desired pose,
  ``F_M_O(0) = F_M_C(q(0)) C*_M_O``, so ``e(0) = 0``; the markers then move on the circle in the
  screen plane (:class:`~smcvs.sim.camera_tasks.ScreenCircleTarget`).
* Positioning (``s0_reading='csMc'``, default): the printed ``s(0)`` is ``C*_M_C(0)`` (translation,
  theta-u), so ``F_M_O = F_M_C(q(0)) inv(C*_M_C(0)) C*_M_O``. The camera then sees the left dots
  ``O_p1``, ``O_p4`` about 9 px and 18 px from the left image border: dots of 1.7 cm (a tenth of
  the side) would be cut by the border, so the twin's dots have a radius of 4 mm (the paper does
  not give it). The alternative reading ``s0_reading='object-offset'`` takes the printed
  translation as ``c t_o(0) - c* t_o`` (ViSP's ``cMo`` translation feature, whose desired value
  would be item ix's ``[0, 0, 0.5]``) and ``thetau(c*R_c(0))``; it puts the target well inside
  the image. It changes only where the target is placed; the feature stays eq. 58.

The experiment's duration is not printed: 60 s for both (Fig. 17's "almost closed circle" is
0.1 rad/s x 60 s = 6 rad; for positioning, 60 s = 6 Ka).

Image model (ours): 640x480 rendering (``image_scale`` to shrink it), Gaussian blur 1 px,
additive Gaussian pixel noise 5 grey levels, seed 0. The arm starts at rest (``q'(0) = 0``,
a real robot), so the SMC has a reaching phase. The continuous law's target-motion term is
the eq. 44 estimate from measured ``e'`` and ``q'`` (``target_motion='estimate'``, default), or
the feed-forward of the displayed target's known motion (``'feedforward'``).

The two other scenarios reuse the conditions of the simulated positioning task (Sec. 9.1:
Ts = 1 ms, Ka = 5, u+ = 1, q(0) = [0, -0.82, 0.79, -0.35, -1.57, -2.09], the simulation camera
and the 0.1 m square) with exact vision (the dots' exact projections, the true pose: 1 kHz
images would be slow and are not the point), server = control = vision = 1 ms, no delay, no
filter, and the initial joint velocity on the sliding surface as in Sec. 9.1 vii
(``start_on_surface``; the experiments start at rest):

* ``ibvs-positioning``: the four dots as image points; the object faces the desired camera of
  Sec. 9.1 v at 0.5 m, ``F_M_O = [0.624, 0.001, 0.377, pi, 0, pi/2] C*_M_O`` with
  ``C*_M_O = [-0.1, -0.08, 0.5, 0, 0, 0]``: the offset keeps all four dots inside the initial
  camera's image (centred under C*, one dot would be 37 px beyond the right border of the image
  seen from q(0); with the offset every dot is at least 96 px inside both images).
* ``eye-to-hand-positioning``: the markers on the flange (``eMo = I``), a static camera on the
  floor looking up, ``F_M_C = [0.652, 0, 0.13, 0, 0, 0]``, the desired marker pose in that camera
  ``c*M_o = [0, 0, 0.5, pi, 0, pi/2]`` (the flange of Sec. 10.1's q(0), 0.5 m above the camera,
  facing it), PBVS on ``c*M_o inv(cMo)``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ._exact_solve import solve
from .._validate import as_vector, choice, nonnegative, positive, replace_fields
from ..control.estimators import ESTIMATORS, make_estimator
from ..control.laws import CONTROLLERS, make_controller
from ..errors import ParameterError
from ..robot import KukaKR6R900
from .observer_noise import (OBSERVER_POINT_NOISE, OBSERVER_POSE_CORRELATION,  # noqa: F401
                             OBSERVER_POSE_COVARIANCE, OBSERVER_POSE_NOISE, OBSERVER_POSE_STD)
from .paper import _check_joint_limits
from ..sim.camera_tasks import EyeInHandIBVS, EyeInHandPBVS, EyeToHandPBVS, ScreenCircleTarget
from ..sim.model_errors import ModelErrors
from ..sim.multirate import VISION_MODES, Timing, Vision
from ..sim.targets import StaticTarget
from ..spatial import inv, pose_to_matrix, thetau_to_rotation, transform
from ..vision.camera import CameraParameters
from ..vision.markers import MarkerTarget

__all__ = ["ExperimentScenario", "EXPERIMENTS", "get_experiment", "experiment_from_dict",
           "build_experiment", "ExperimentSetup", "object_pose", "TASKS"]

TASKS = ("pbvs-eye-in-hand", "ibvs-eye-in-hand", "pbvs-eye-to-hand")
#: Default options of the estimators beyond the paper (pose error in m and rad, sampled at the
#: vision period): Levant's first-order differentiator with ``L`` = 0.05 (bound of ``|e''|``;
#: the twin's ``|e''|`` stays below 0.01 outside the target's 0.1 s ramps) and a Kalman filter
#: with white jerk 1e-5 and a measurement noise of 2 mm / 2 mrad; the joint Kalman observer
#: (:mod:`smcvs.control.observer`) with the eye-in-hand PBVS pose noise's covariance
#: ``OBSERVER_POSE_COVARIANCE`` (eye-to-hand: per component, ``OBSERVER_POSE_NOISE``; both in
#: :mod:`smcvs.scenarios.observer_noise`),
#: model error ``q_e`` = 1e-6 per s and target jerk ``q_d`` = 1e-6.
#: Slower observers were measured against issue 16's TV row (tracking twin, 0.25 px, seeds
#: 0-2 / 3-7) and not adopted: (1e-8, 1e-8) lifts ista's TV ratio only 1.42 -> 2.56 / 2.63 and
#: doubles the steady e_T (4.4 -> 7.6 mm); smaller still saturates near x3.5 at 33-70 mm
#: (the target-rate estimate lags the circle; :mod:`smcvs.control.hosm`'s notes). The
#: observer's latency compensation (eq. O3, ``predict``) is its own default, True: measured in
#: :mod:`smcvs.control.observer`'s notes; ``derivative_options = {"predict": False}`` turns
#: it off.
DERIVATIVE_DEFAULTS = {"levant": {"order": 1, "L": 0.05}, "kalman": {"q": 1e-5, "r": 2e-3},
                       "observer": {"q_e": 1e-6, "q_d": 1e-6, "p_d0": 1e-5}}
# The observer's measured noise on the PBVS and IBVS tasks (OBSERVER_POSE_NOISE,
# OBSERVER_POSE_COVARIANCE, OBSERVER_POINT_NOISE): smcvs.scenarios.observer_noise, imported.
_ZERO6 = (0.0,) * 6


@dataclass(frozen=True)
class ExperimentScenario:
    """Every condition of one multi-rate run (SI units, radians; poses in compact notation).

    Compact notation is ``[x, y, z, a, b, g]`` in m and rad with R = Rx(a) Ry(b) Rz(g)
    (docs/conventions.md sec. 3). The defaults are the conditions of Sec. 11.1; the fields are validated
    on construction and the 6-vectors stored as tuples of floats.

    Parameters
    ----------
    name : str
        Non-empty scenario name, the key in ``EXPERIMENTS`` and in result files.
    duration : float
        Simulated time in s, > 0 and >= ``ts`` (60 s for the experiments: not printed in the
        paper, see the module notes).
    q0 : tuple of 6 floats
        Initial joint positions q(0) in rad (Sec. 11.1 viii:
        ``[2.67, -1.80, 2.14, 0.79, -1.44, -0.97]``); the arm starts at rest unless
        ``start_on_surface``. Refused outside the KR6 R900's joint limits (Table I).
    task : {'pbvs-eye-in-hand', 'ibvs-eye-in-hand', 'pbvs-eye-to-hand'}, optional
        The visual task: PBVS with the eq. 58 feature and the camera on the flange (the
        default, Sec. 11), IBVS on the four dots' image points (Sec. 6.1), or PBVS with a
        static camera watching markers on the flange.
    section : str, optional
        The paper sections the conditions come from, for reports. Default ``""``.
    cMe : tuple of 6 floats, optional
        Eye-in-hand camera mounting ^cM_e, compact (Sec. 11.1 iv:
        ``[0, 0.07, -0.05, 0, 0, -pi/2]``). Default zeros (identity).
    camera : tuple of 6 numbers, optional
        Intrinsics ``(px, py, u0, v0, width, height)`` in pixels: focal length over pixel
        size, principal point, and the integer resolution. Default the experiment's camera
        of Sec. 11.1 iv, ``(710.1, 709.8, 310, 247, 640, 480)``.
    image_scale : float, optional
        Render the images at this fraction (> 0) of the resolution with the same field of
        view (1, the default, renders as given; smaller is faster).
    marker_side : float, optional
        Side of the square of four markers in m (Sec. 11.1 v: 0.17, the default).
    dot_radius : float, optional
        Radius of each marker dot in m, < 0.4 ``marker_side``; the paper does not give it.
        Default 0.004 (see the module notes).
    target : {'static', 'circle'}, optional
        Eye-in-hand target: still (positioning, the default), or moving on the circle of
        Sec. 11.1 ix in the screen plane.
    csMo : tuple of 6 floats, optional
        Desired object pose in the desired camera frame ^C*M_O, compact (Sec. 11.1 ix read as
        in Sec. 10.1 iii). Default ``(0, 0, 0.5, 0, 0, 0)``.
    s0 : tuple of 6 floats or None, optional
        Initial feature s(0) that places a static target (Sec. 11.1 viii), read according to
        ``s0_reading``. Default None.
    s0_reading : {'csMc', 'object-offset'}, optional
        How ``s0`` places the target: ``'csMc'`` (the default) reads it as ^C*M_C(0)
        (translation, theta-u); ``'object-offset'`` reads its translation as
        ``c t_o(0) - c* t_o``. See the module notes.
    fMcs : tuple of 6 floats or None, optional
        Desired camera pose ^FM_C* that places a static target (``F_M_O = F_M_C* C*_M_O``),
        used when ``s0`` is None. Without ``s0`` and ``fMcs`` the object is placed so that
        the camera starts at its desired pose (tracking). Default None.
    circle_radius : float, optional
        Radius of the tracking target's circle in m (Sec. 11.1 ix: 0.085, the default).
    circle_speed : float, optional
        Nominal angular velocity of the trapezoidal profile in rad/s (Sec. 11.1 ix: 0.1, the
        default).
    circle_accel : float, optional
        Angular acceleration of the profile's ramps in rad/s^2 (Sec. 11.1 ix: 1, the default).
    circle_stop : float or None, optional
        Time in s at which the deceleration ramp brings the target to rest; None (the
        default) stops it at the run's end, ``duration``.
    fMc_static : tuple of 6 floats, optional
        Eye-to-hand only: pose of the static camera in the base frame F, compact. Default
        zeros.
    eMo : tuple of 6 floats, optional
        Eye-to-hand only: pose of the marker frame O in the flange frame E, compact. Default
        zeros (identity).
    cdMo : tuple of 6 floats, optional
        Eye-to-hand only: desired marker pose in the static camera's frame, compact. Default
        zeros.
    Ka : float, optional
        Coefficient K_a > 0 of the first-order error equation in 1/s (Sec. 11.1 vi: 10, the
        default).
    Kj1 : float, optional
        Coefficient K_j1 > 0 of the second-order error equation in 1/s; default
        3 sqrt(10), the damping ratio 1.5 of Sec. 9.1 ii with ``Kj2 = 10``.
    Kj2 : float, optional
        Coefficient K_j2 > 0 of the second-order error equation in 1/s^2; default 10.
    u_plus : float, optional
        Switching gain u^+ > 0 of the SMC (Sec. 11.1 vi: 0.1, the default).
    server_period : float, optional
        Period of the server thread, the robot's position loop (RSI cycle), in s
        (Sec. 11.1 ii: 0.004, the default).
    ts : float, optional
        Control period T_s in s, a whole multiple of ``server_period`` (Sec. 11.1 ii: 0.1, the
        default).
    vision_period : float, optional
        Period of the vision thread in s, a whole multiple of ``server_period``
        (Sec. 11.1 ii: 0.1, the default).
    delay : float, optional
        Time in s (>= 0) from image capture to the result being available to the control,
        rounded up to the server tick; default 0.1, one vision period (our choice, see
        :mod:`smcvs.sim.multirate`).
    axis_tau : float, optional
        Time constant in s (>= 0) of a first-order lag of the position-controlled axes; 0
        (the default) is ideal axes.
    filter_pole : float, optional
        Pole in [0, 1) of the first-order IIR filter on the pose signal before
        differentiation (Sec. 11.1 vii: 0.4, the default); 0 is no filter.
    vision : {'image', 'centroids', 'exact'}, optional
        ``'image'`` (the default) renders, tracks the dots and estimates the pose;
        ``'centroids'`` (the fast twin) measures the dot centroids from the projected discs
        with the centroid noise the pixel noise would give, then estimates the pose as
        ``'image'`` does (:class:`smcvs.sim.multirate.Vision`); ``'exact'`` uses the dots'
        exact projections and the true pose.
    noise_sigma : float, optional
        Standard deviation (>= 0) of the additive Gaussian pixel noise in grey levels;
        default 5.
    blur_sigma : float, optional
        Standard deviation (>= 0) of the Gaussian blur of the rendered image in pixels;
        default 1.
    seed : int, optional
        Seed (>= 0) of the image noise, so that runs are deterministic. Default 0.
    target_motion : {'estimate', 'feedforward'}, optional
        Target-motion term of the continuous laws: eq. 44 / 47 from the measurements
        (``'estimate'``, the default), or the feed-forward of the displayed target's known
        motion (``'feedforward'``, continuous-vel only).
    start_on_surface : bool, optional
        Start with ``q'(0) = J_s^+ (-e(0)/Ka)`` (Sec. 9.1 vii, from the true model) instead of
        at rest. Default False.
    centroid_noise : float, optional
        Standard deviation (px, >= 0) of i.i.d. Gaussian noise on each measured dot centroid
        (beyond the paper, :class:`smcvs.sim.multirate.Vision`); default 0.
    derivative : str, optional
        Estimator of ``e'`` (``e''``): ``'backward-euler'`` after the IIR filter (Sec. 7.1,
        11.1 vii; the default) or ``'levant'``, ``'kalman'``, ``'model'``
        (:mod:`smcvs.control.estimators`, beyond the paper).
    derivative_options : dict, optional
        Options of that estimator (:func:`smcvs.control.estimators.make_estimator`); the
        defaults of :data:`DERIVATIVE_DEFAULTS` fill the missing ones, and 'model' tracks the
        target motion (eq. 44) when the target moves.

    Raises
    ------
    smcvs.errors.ParameterError
        If a field is invalid: an unknown choice, a non-positive period, gain or size, a
        period that is not a whole multiple of ``server_period``, ``duration < ts``, a
        ``filter_pole`` outside [0, 1), a non-integer resolution or seed, or a dot radius too
        large for the square.
    """

    name: str
    duration: float
    q0: tuple
    task: str = "pbvs-eye-in-hand"
    section: str = ""
    cMe: tuple = _ZERO6
    camera: tuple = (710.1, 709.8, 310.0, 247.0, 640, 480)
    image_scale: float = 1.0
    marker_side: float = 0.17
    dot_radius: float = 0.004
    target: str = "static"
    csMo: tuple = (0.0, 0.0, 0.5, 0.0, 0.0, 0.0)
    s0: tuple | None = None
    s0_reading: str = "csMc"
    fMcs: tuple | None = None
    circle_radius: float = 0.085
    circle_speed: float = 0.1
    circle_accel: float = 1.0
    circle_stop: float | None = None
    fMc_static: tuple = _ZERO6
    eMo: tuple = _ZERO6
    cdMo: tuple = _ZERO6
    Ka: float = 10.0
    Kj1: float = 3.0 * math.sqrt(10.0)
    Kj2: float = 10.0
    u_plus: float = 0.1
    server_period: float = 0.004
    ts: float = 0.1
    vision_period: float = 0.1
    delay: float = 0.1
    axis_tau: float = 0.0
    filter_pole: float = 0.4
    vision: str = "image"
    noise_sigma: float = 5.0
    blur_sigma: float = 1.0
    seed: int = 0
    target_motion: str = "estimate"
    start_on_surface: bool = False
    centroid_noise: float = 0.0
    derivative: str = "backward-euler"
    derivative_options: dict | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ParameterError("name", self.name, "must be a non-empty string")
        choice("task", self.task, TASKS)
        choice("target", self.target, ("static", "circle"))
        choice("s0_reading", self.s0_reading, ("csMc", "object-offset"))
        choice("vision", self.vision, VISION_MODES)
        choice("target_motion", self.target_motion, ("estimate", "feedforward"))
        for key in ("duration", "image_scale", "marker_side", "dot_radius", "circle_radius",
                    "circle_speed", "circle_accel", "Ka", "Kj1", "Kj2", "u_plus"):
            object.__setattr__(self, key, positive(key, getattr(self, key)))
        for key in ("noise_sigma", "blur_sigma", "centroid_noise"):
            object.__setattr__(self, key, nonnegative(key, getattr(self, key)))
        pole = nonnegative("filter_pole", self.filter_pole)
        if pole >= 1.0:
            raise ParameterError("filter_pole", self.filter_pole, "must be in [0, 1)")
        object.__setattr__(self, "filter_pole", pole)
        for key in ("q0", "cMe", "csMo", "fMc_static", "eMo", "cdMo"):
            object.__setattr__(self, key, tuple(float(x) for x in
                                                as_vector(key, getattr(self, key), 6)))
        _check_joint_limits("q0", self.q0)
        for key in ("s0", "fMcs"):
            v = getattr(self, key)
            if v is not None:
                object.__setattr__(self, key, tuple(float(x) for x in as_vector(key, v, 6)))
        if self.circle_stop is not None:
            object.__setattr__(self, "circle_stop", positive("circle_stop", self.circle_stop))
        cam = as_vector("camera", self.camera, 6)
        if cam[4] != int(cam[4]) or cam[5] != int(cam[5]):
            raise ParameterError("camera", self.camera, "width and height must be integers")
        object.__setattr__(self, "camera", tuple(float(x) for x in cam[:4])
                           + (int(cam[4]), int(cam[5])))
        if not isinstance(self.start_on_surface, bool):
            raise ParameterError("start_on_surface", self.start_on_surface, "must be true or false")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or self.seed < 0:
            raise ParameterError("seed", self.seed, "must be an integer >= 0")
        self.timing()  # periods: positive, whole multiples of the server period
        if self.duration < self.ts:
            raise ParameterError("duration", self.duration, f"must be >= ts = {self.ts}")
        self.markers()  # dot radius vs side
        choice("derivative", self.derivative, ESTIMATORS)
        if self.derivative_options is not None and not isinstance(self.derivative_options, dict):
            raise ParameterError("derivative_options", self.derivative_options,
                                 "must be a table of estimator options")
        make_estimator(self.derivative, self.vision_period, self.filter_pole,
                       **self.derivative_kwargs())  # refuses bad options now

    def derivative_kwargs(self) -> dict:
        """The estimator options: ``derivative_options`` over :data:`DERIVATIVE_DEFAULTS`.

        Returns
        -------
        dict
            Keyword options of :func:`smcvs.control.estimators.make_estimator`.
        """
        out = dict(DERIVATIVE_DEFAULTS.get(self.derivative, {}))
        if self.derivative in ("model", "observer"):
            out["moving"] = self.target == "circle"
        if self.derivative == "observer" and self.task.startswith("ibvs"):
            out["r"] = OBSERVER_POINT_NOISE
        elif self.derivative == "observer" and self.task == "pbvs-eye-in-hand":
            out["R"] = OBSERVER_POSE_COVARIANCE  # measured on this camera's geometry
        elif self.derivative == "observer":
            out["r"] = OBSERVER_POSE_NOISE
        user = self.derivative_options or {}
        if self.derivative == "observer" and "r" in user:
            out.pop("R", None)  # the user's r replaces the default noise, R included
        elif self.derivative == "observer" and "R" in user:
            out.pop("r", None)
        out.update(user)
        return out

    def to_dict(self) -> dict:
        """The fields as a plain dict, as :func:`experiment_from_dict` and the results use.

        Returns
        -------
        dict
            ``{field name: value}``; 6-vectors as tuples, ``s0`` and ``fMcs`` possibly None.
        """
        return dataclasses.asdict(self)

    def timing(self) -> Timing:
        """The thread periods, processing delay and axis lag of the multi-rate loop.

        Returns
        -------
        smcvs.sim.multirate.Timing
            ``server_period``, ``ts``, ``vision_period``, ``delay`` and ``axis_tau`` (s).

        Raises
        ------
        smcvs.errors.ParameterError
            If a period is not positive or not a whole multiple of the server period.
        """
        return Timing(server=self.server_period, control=self.ts, vision=self.vision_period,
                      delay=self.delay, axis_tau=self.axis_tau)

    def camera_parameters(self) -> CameraParameters:
        """The camera intrinsics, scaled to the rendered resolution.

        Returns
        -------
        smcvs.vision.camera.CameraParameters
            The pinhole camera of ``camera``; if ``image_scale`` is not 1, the same field of
            view on an image resampled by ``image_scale``.
        """
        cam = CameraParameters(*self.camera)
        return cam if self.image_scale == 1.0 else cam.scaled(self.image_scale)

    def markers(self) -> MarkerTarget:
        """The four-dot target on a square of side ``marker_side`` (Secs. 9.1 iv, 11.1 v).

        Returns
        -------
        smcvs.vision.markers.MarkerTarget
            The markers with dots of radius ``dot_radius``.

        Raises
        ------
        smcvs.errors.ParameterError
            If ``dot_radius`` is not below 0.4 ``marker_side``.
        """
        return MarkerTarget(self.marker_side, self.dot_radius)

    def vision_model(self) -> Vision:
        """The vision thread's camera, markers and image model.

        Returns
        -------
        smcvs.sim.multirate.Vision
            :meth:`camera_parameters`, :meth:`markers`, the ``vision`` mode, ``noise_sigma``,
            ``blur_sigma`` and ``seed``.
        """
        return Vision(self.camera_parameters(), self.markers(), self.vision, self.noise_sigma,
                      self.blur_sigma, int(self.seed), self.centroid_noise)


_EXP_Q0 = (2.67, -1.80, 2.14, 0.79, -1.44, -0.97)
_EXP_CME = (0.0, 0.07, -0.05, 0.0, 0.0, -math.pi / 2)
_SIM_CAMERA = (640.0, 480.0, 320.0, 240.0, 640, 480)

#: Sec. 11.1 with item viii (see the module notes for the reading of s(0)).
EXPERIMENT_POSITIONING = ExperimentScenario(
    name="experiment-positioning", section="11.1 i-viii, 11.2", duration=60.0, q0=_EXP_Q0,
    cMe=_EXP_CME, s0=(0.111, 0.006, 0.045, -0.049, -0.012, 0.014))

#: Sec. 11.1 with item ix.
EXPERIMENT_TRACKING = ExperimentScenario(
    name="experiment-tracking", section="11.1 i-vii, ix, 11.2-11.3", duration=60.0, q0=_EXP_Q0,
    cMe=_EXP_CME, target="circle")

#: Sec. 9.1 conditions with the four dots as IBVS points (Sec. 6.1).
IBVS_POSITIONING = ExperimentScenario(
    name="ibvs-positioning", section="6.1, 9.1", task="ibvs-eye-in-hand", duration=30.0,
    q0=(0.0, -0.82, 0.79, -0.35, -1.57, -2.09), camera=_SIM_CAMERA, marker_side=0.1,
    dot_radius=0.01, fMcs=(0.624, 0.001, 0.377, math.pi, 0.0, math.pi / 2),
    csMo=(-0.1, -0.08, 0.5, 0.0, 0.0, 0.0),
    Ka=5.0, Kj2=5.0, Kj1=3.0 * math.sqrt(5.0), u_plus=1.0, server_period=1e-3, ts=1e-3,
    vision_period=1e-3, delay=0.0, filter_pole=0.0, vision="exact", start_on_surface=True)

#: Sec. 9.1 conditions with a static camera and the markers on the flange (Sec. 2, Fig. 1).
EYE_TO_HAND_POSITIONING = dataclasses.replace(
    IBVS_POSITIONING, name="eye-to-hand-positioning", section="2, 8, 9.1",
    task="pbvs-eye-to-hand", fMcs=None, fMc_static=(0.652, 0.0, 0.13, 0.0, 0.0, 0.0),
    cdMo=(0.0, 0.0, 0.5, math.pi, 0.0, math.pi / 2), csMo=(0.0, 0.0, 0.5, 0.0, 0.0, 0.0))

EXPERIMENTS = {s.name: s for s in (EXPERIMENT_POSITIONING, EXPERIMENT_TRACKING,
                                   IBVS_POSITIONING, EYE_TO_HAND_POSITIONING)}
from . import EXPERIMENT_NAMES as _NAMES  # noqa: E402 (the light list, kept equal)

if tuple(EXPERIMENTS) != _NAMES:  # pragma: no cover (a maintenance error)
    raise ImportError(f"smcvs.scenarios.EXPERIMENT_NAMES {_NAMES} != EXPERIMENTS {tuple(EXPERIMENTS)}")


def get_experiment(name: str) -> ExperimentScenario:
    """One of ``EXPERIMENTS`` by name (``ParameterError`` otherwise).

    Parameters
    ----------
    name : str
        ``"experiment-positioning"`` or ``"experiment-tracking"`` (the Sec. 11 digital twin
        of the positioning or tracking experiment), or ``"ibvs-positioning"`` or
        ``"eye-to-hand-positioning"`` (the two vision-in-the-loop positioning runs under the
        Sec. 9.1 conditions).

    Returns
    -------
    ExperimentScenario
        The embedded (immutable) scenario.

    Raises
    ------
    smcvs.errors.ParameterError
        If ``name`` is not a key of ``EXPERIMENTS``.
    """
    return EXPERIMENTS[choice("scenario", name, EXPERIMENTS)]


def experiment_from_dict(base: ExperimentScenario, overrides: dict | None) -> ExperimentScenario:
    """``base`` with the fields of ``overrides`` replaced; unknown keys are rejected.

    Parameters
    ----------
    base : ExperimentScenario
        The scenario to start from, e.g. ``get_experiment("experiment-tracking")``.
    overrides : dict or None
        ``{field name: value}`` to replace (e.g. from ``smcvs run --config``); None or empty
        returns an equal copy. Values are validated as in :class:`ExperimentScenario`.

    Returns
    -------
    ExperimentScenario
        A new scenario; ``base`` is unchanged.

    Raises
    ------
    smcvs.errors.ParameterError
        If a key is not a field of :class:`ExperimentScenario` or a value is invalid
        (including a value of the wrong type).
    """
    return replace_fields(ExperimentScenario, base, dict(overrides or {}),
                          "an experiment parameter")


def object_pose(sc: ExperimentScenario, fMc0) -> np.ndarray:
    """``F_M_O`` (at t = 0) of an eye-in-hand scenario, from the initial camera pose ``fMc0``.

    ``s0`` given: reading 'csMc' -> ``fMc0 inv(C*_M_C(0)) C*_M_O``; reading 'object-offset' ->
    ``cMo(0) = [(c*R_c(0))^T, c*t_o + s0[:3]]`` and ``F_M_O = fMc0 cMo(0)``. ``fMcs`` given:
    ``F_M_C* C*_M_O``. Neither: ``fMc0 C*_M_O`` (the camera starts at its desired pose).

    Parameters
    ----------
    sc : ExperimentScenario
        The scenario; its ``s0``, ``s0_reading``, ``fMcs`` and ``csMo`` are used.
    fMc0 : numpy.ndarray, shape (4, 4)
        The true initial camera pose ^FM_C(q(0)) in the base frame F.

    Returns
    -------
    numpy.ndarray, shape (4, 4)
        The object pose ^FM_O at t = 0 in the base frame F.
    """
    csMo = pose_to_matrix(sc.csMo)
    if sc.s0 is not None:
        s0 = np.array(sc.s0)
        R = thetau_to_rotation(s0[3:])
        if sc.s0_reading == "csMc":
            return fMc0 @ inv(transform(R, s0[:3])) @ csMo
        cMo0 = transform(R.T @ csMo[:3, :3], csMo[:3, 3] + s0[:3])
        return fMc0 @ cMo0
    if sc.fMcs is not None:
        return pose_to_matrix(sc.fMcs) @ csMo
    return fMc0 @ csMo


@dataclass
class ExperimentSetup:
    """Everything :func:`smcvs.sim.multirate.simulate_multirate` needs, plus the record.

    Built by :func:`build_experiment`.

    Parameters
    ----------
    scenario : ExperimentScenario
        The conditions of the run.
    controller_name : str
        The controller's name (docs/conventions.md sec. 3), e.g. ``"smc-acc-pinv"``.
    controller : object
        The visual-servoing law built by ``smcvs.control.laws.make_controller`` from the
        scenario's gains.
    task : object
        The true camera task of :mod:`smcvs.sim.camera_tasks` (``EyeInHandPBVS``,
        ``EyeInHandIBVS`` or ``EyeToHandPBVS``), holding the robot, the camera and the target.
    q0 : numpy.ndarray, shape (6,)
        Initial joint positions (rad).
    timing : smcvs.sim.multirate.Timing
        Thread periods, processing delay and axis lag (s).
    vision : smcvs.sim.multirate.Vision
        Camera, markers and image model of the vision thread.
    errors : smcvs.sim.model_errors.ModelErrors, optional
        Modelling errors of Sec. 10.3 applied to the controller's model; default none.
    parameters : dict, optional
        A JSON-ready record of the run's inputs (scenario, controller, u^+, target-motion
        source, active errors, q(0), q'(0), target description); default empty.
    qd0 : numpy.ndarray, shape (6,), or None, optional
        Initial joint velocities (rad/s); None (the default) starts at rest.
    """

    scenario: ExperimentScenario
    controller_name: str
    controller: object
    task: object
    q0: np.ndarray
    timing: Timing
    vision: Vision
    errors: ModelErrors = field(default_factory=ModelErrors)
    parameters: dict = field(default_factory=dict)
    qd0: np.ndarray | None = None


def build_task(sc: ExperimentScenario, robot=None):
    """The true task of a scenario (:mod:`smcvs.sim.camera_tasks`)."""
    robot = robot or KukaKR6R900()
    q0 = np.array(sc.q0)
    if sc.task == "pbvs-eye-to-hand":
        return EyeToHandPBVS(robot, pose_to_matrix(sc.fMc_static), pose_to_matrix(sc.eMo),
                             pose_to_matrix(sc.cdMo))
    cMe = pose_to_matrix(sc.cMe)
    fMc0 = robot.fkine(q0) @ inv(cMe)
    fMo0 = object_pose(sc, fMc0)
    if sc.target == "circle":
        target = ScreenCircleTarget(fMo0, sc.circle_radius, sc.circle_speed, sc.circle_accel,
                                    sc.circle_stop if sc.circle_stop is not None else sc.duration)
    else:
        target = StaticTarget(fMo0)
    if sc.task == "ibvs-eye-in-hand":
        return EyeInHandIBVS(robot, cMe, target, pose_to_matrix(sc.csMo), sc.markers().points)
    return EyeInHandPBVS(robot, cMe, target, pose_to_matrix(sc.csMo))


def build_experiment(sc: ExperimentScenario, controller: str, robot=None,
                     errors: ModelErrors | None = None) -> ExperimentSetup:
    """Controller (continuous laws with the eq. 44 / 47 target-motion estimate), true task,
    timing and vision model of a scenario.

    Parameters
    ----------
    sc : ExperimentScenario
        The conditions of the run.
    controller : str
        A controller name of ``smcvs.control.laws.CONTROLLERS``; the paper's experiment uses
        ``"smc-acc-pinv"`` and its continuous equivalent ``"continuous-vel"`` (Sec. 11.1 i).
    robot : smcvs.robot.KukaKR6R900, optional
        The true robot; default a new KR6 R900 with the DH table of Table I.
    errors : smcvs.sim.model_errors.ModelErrors, optional
        Modelling errors of Sec. 10.3 for the controller's model; default none. The
        target-motion error (eq. 61) is not modelled here.

    Returns
    -------
    ExperimentSetup
        The controller, task, q(0), q'(0) (zero, or on the sliding surface with
        ``start_on_surface``), timing, vision model, errors and a record of the parameters.

    Raises
    ------
    smcvs.errors.ParameterError
        If ``errors`` is not a ``ModelErrors``, ``controller`` is unknown, a target-motion
        error is set, the task does not model one of the errors, or
        ``target_motion='feedforward'`` is asked of ``continuous-acc``.
    """
    errors = errors or ModelErrors()
    if not isinstance(errors, ModelErrors):
        raise ParameterError("errors", errors, "must be a ModelErrors")
    choice("controller", controller, CONTROLLERS)
    if errors.target_motion != 0.0:
        raise ParameterError("error", "target-motion", "is not modelled in the multi-rate twin: "
                             "the continuous laws estimate de/dt from measurements (eq. 44)")
    task = build_task(sc, robot)
    task.model(errors)  # rejects the errors this task does not model
    if sc.target_motion == "feedforward" and controller == "continuous-acc":
        raise ParameterError("target_motion", sc.target_motion,
                             "the feed-forward is implemented for continuous-vel only")
    ctrl = make_controller(controller, sc.Ka, sc.Kj1, sc.Kj2, sc.u_plus,
                           target_motion="given" if sc.target_motion == "feedforward"
                           else "estimate", ts=sc.ts)
    target = getattr(task, "target", None)
    q0 = np.array(sc.q0)
    qd0 = np.zeros_like(q0)
    if sc.start_on_surface:  # Sec. 9.1 vii with the true model: e'(0) = -e(0)/Ka
        feat = task.feature(task.cMo(q0, 0.0))
        J = task.model(ModelErrors())(q0, feat)
        v = -task.error(feat) / sc.Ka
        # square J_s (PBVS): J_s^-1 v in a fixed order, the same start under any FMA BLAS
        # (smcvs.scenarios._exact_solve); a tall IBVS one: the least-squares pinv (its J_s,
        # NumPy's products of L_s, cVe, eJe, already differs in the last bits between BLAS
        # kernels, so a fixed-order solve would not make its start the same)
        qd0 = solve(J, v, "J_s at q(0)") if J.shape[0] == J.shape[1] else np.linalg.pinv(J) @ v
    params = {"scenario": sc.to_dict(), "controller": controller, "u_plus": sc.u_plus,
              "target_motion": ("eq. 44/47 estimate" if sc.target_motion == "estimate"
                                else "feed-forward of the known target motion"),
              "errors": errors.active(), "q0_used": q0.tolist(), "qd0": qd0.tolist(),
              "target": target.describe() if target is not None else {"kind": "flange"}}
    return ExperimentSetup(sc, controller, ctrl, task, q0, sc.timing(), sc.vision_model(),
                           errors, params, qd0)
