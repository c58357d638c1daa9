"""The multi-rate loop of the paper's experiments (Sec. 11.1 ii, iii, vii): server, control, vision.

Three periodic activities on one clock, as the three threads of Sec. 11.1 ii:

* **server** (every ``Timing.server``, 4 ms: the RSI cycle): the commanded joint acceleration
  held since the last control step is double-integrated (semi-implicit Euler, as
  :class:`smcvs.rsi.safety.CommandIntegrator` does, without its safety clamps) into the
  commanded joint position ``q_c`` (Sec. 11.1 iii); a velocity command is integrated once, a
  jerk three times. The true arm is a set of position-controlled axes: ``q`` follows ``q_c``
  exactly (``axis_tau = 0``, the default: the paper's eqs. 7-9 assume a fast low-level loop) or
  through a first-order lag of time constant ``axis_tau``, discretised exactly at the server
  period.
* **vision** (every ``Timing.vision``): an image is rendered from the *true* pose at that
  instant (with pixel noise and blur), the four dots are tracked, the pose ``cMo`` is estimated
  (:mod:`smcvs.vision`), and the task builds its feature. The result becomes available to the
  control ``Timing.delay`` seconds later (the processing delay), at the first server tick at or
  after ``capture + delay``. ``mode='exact'`` skips the image: the dots are the exact
  projections and the pose is the true one.
* **control** (every ``Timing.control`` = Ts): with the latest *available* vision sample the
  controller gets ``e`` low-passed by the first-order IIR filter of Sec. 11.1 vii (pole 0.4)
  and ``e'`` (``e''``) by backward Euler of the filtered signal (Sec. 7.1,
  :class:`~smcvs.control.derivatives.DerivativeEstimator`); the filter and derivatives are updated once per
  new vision sample, with the vision period as their step (equal to Ts in the paper). ``J_s``
  comes from the controller's own model (``task.model``, modelling errors applied as in
  :class:`~smcvs.sim.errors.ModelBelief`) at the current joint reading and the latest feature.
  Before the first vision sample arrives the command is zero (the arm stays at rest).

The continuous laws get their target-motion term from eq. 44 / 47 (``target_motion='estimate'``
in :func:`~smcvs.control.laws.make_controller`: a real experiment has no oracle): ``q'`` (and ``q''``)
for that estimate are the joint positions read at the capture instants, passed through the same
IIR filter and backward Euler, so that ``e' - J_s q'`` compares signals of the same age and lag.
A controller built with ``target_motion='given'`` (continuous-vel only) instead gets the
feed-forward ``de/dt`` of the target's known motion at the measured pose
(``task.target_rate``): the experimenters display the target, so they know its motion.

Timing rule on a shared tick: vision capture, then release of finished vision samples, then
control, then the server step. With the default delay of one vision period and
``vision = control``, the control step at ``t_k`` uses the image captured at ``t_{k-1}``: the
fixed-priority schedule of Sec. 11.1 ii (control before vision when both are released together).

Recorded (one row per control step that had a measurement): the :class:`~smcvs.sim.loop.SimResult` signals with
``e``, ``e_dot``, ``phi`` as the controller saw them (the paper's plotted, measured signals),
plus in ``extra`` the true error ``e_true``, the unfiltered measured error ``e_raw``, the age of
the vision sample used (``sample_age``), the commanded joint positions ``q_c``, and per vision
sample the capture time ``vision_t``, the dot pixels ``uv`` (measured) and ``uv_true``, the
pose-estimation error ``pose_error`` (translation m, rotation rad), and ``uv_desired``, the dots
at the desired pose; ``frames`` counts the captured images and ``rejected_frames`` (reason ->
count, see :data:`MAX_REJECTED_IN_A_ROW`) those without a pose.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from .._validate import as_vector, choice, nonnegative, positive
from ..control.derivatives import DerivativeEstimator
from ..control.laws import Measurement
from ..errors import ParameterError, SingularityError
from ..spatial import thetau
from ..vision.camera import CameraParameters
from ..vision.markers import DetectionError, DotTracker, MarkerTarget, dot_centroids, render_image
from ..vision.pose import REJECT_REASONS, PoseEstimationError, estimate_pose, pose_error
from .errors import ModelErrors
from .loop import SimResult

__all__ = ["Timing", "Vision", "VisionPipeline", "simulate_multirate", "MULTIRATE_STATUSES",
           "MAX_REJECTED_IN_A_ROW"]

MULTIRATE_STATUSES = ("ok", "non-finite", "singular", "left-workspace", "tracking-lost")

#: A frame without a pose (:class:`~smcvs.vision.pose.PoseEstimationError`) is rejected: the
#: control keeps the latest vision sample, and the frame is counted by its reason in
#: ``extra["rejected_frames"]``. More rejected frames in a row than this end the run with
#: ``tracking-lost`` (the measurement would be older than this many vision periods).
MAX_REJECTED_IN_A_ROW = 3


def _ticks(name: str, period: float, server: float) -> int:
    k = period / server
    n = int(round(k))
    if n < 1 or abs(k - n) > 1e-6 * max(1.0, k):
        raise ParameterError(name, period, f"must be a whole multiple of the server period "
                             f"{server:g} s")
    return n


@dataclass(frozen=True)
class Timing:
    """Periods of the three threads (Sec. 11.1 ii), the processing delay and the axis lag (s).

    Parameters
    ----------
    server : float, optional
        Robot position-loop period (4 ms, the RSI cycle).
    control : float, optional
        Control period Ts (100 ms); a whole multiple of ``server``.
    vision : float, optional
        Vision period (100 ms); a whole multiple of ``server``.
    delay : float, optional
        Time from image capture to the result being available to the control (>= 0); rounded
        up to the server tick. Default one vision period (see the module notes).
    axis_tau : float, optional
        Time constant of the first-order lag of the position-controlled axes (0: ideal, the
        default).

    Raises
    ------
    ParameterError
        If a period is not > 0, ``delay`` or ``axis_tau`` is negative, or ``control`` or
        ``vision`` is not a whole multiple of ``server``.
    """

    server: float = 0.004
    control: float = 0.1
    vision: float = 0.1
    delay: float = 0.1
    axis_tau: float = 0.0

    def __post_init__(self):
        for key in ("server", "control", "vision"):
            object.__setattr__(self, key, positive(key, getattr(self, key)))
        object.__setattr__(self, "delay", nonnegative("delay", self.delay))
        object.__setattr__(self, "axis_tau", nonnegative("axis_tau", self.axis_tau))
        _ticks("control", self.control, self.server)
        _ticks("vision", self.vision, self.server)

    @property
    def control_ticks(self) -> int:
        """Server ticks per control period, ``control / server`` (25 by default)."""
        return _ticks("control", self.control, self.server)

    @property
    def vision_ticks(self) -> int:
        """Server ticks per vision period, ``vision / server`` (25 by default)."""
        return _ticks("vision", self.vision, self.server)

    @property
    def delay_ticks(self) -> int:
        """Processing delay in server ticks, ``delay / server`` rounded up (25 by default)."""
        return int(math.ceil(self.delay / self.server - 1e-9))


@dataclass(frozen=True)
class Vision:
    """The camera, the target and the image model of the vision thread.

    Parameters
    ----------
    camera : CameraParameters
        Intrinsics and resolution of the simulated camera (e.g.
        :meth:`CameraParameters.paper_experiment
        <smcvs.vision.camera.CameraParameters.paper_experiment>`).
    markers : MarkerTarget
        The four-dot target seen by the camera (side and dot radius).
    mode : {'image', 'exact'}, optional
        Render, track and estimate (``'image'``, the default), or exact projections (inside
        the image) and the true pose.
    noise_sigma : float, optional
        Standard deviation of the additive Gaussian pixel noise (grey levels), >= 0;
        default 5.
    blur_sigma : float, optional
        Standard deviation of the Gaussian blur of the rendered image (pixels), >= 0;
        default 1.
    seed : int, optional
        Seed of the image noise (runs are deterministic); default 0.

    Raises
    ------
    ParameterError
        If ``mode`` is unknown, a sigma is negative, or ``camera`` / ``markers`` has the
        wrong type.
    """

    camera: CameraParameters
    markers: MarkerTarget
    mode: str = "image"
    noise_sigma: float = 5.0
    blur_sigma: float = 1.0
    seed: int = 0

    def __post_init__(self):
        choice("vision", self.mode, ("image", "exact"))
        nonnegative("noise_sigma", self.noise_sigma)
        nonnegative("blur_sigma", self.blur_sigma)
        if not isinstance(self.camera, CameraParameters):
            raise ParameterError("camera", self.camera, "must be a CameraParameters")
        if not isinstance(self.markers, MarkerTarget):
            raise ParameterError("markers", self.markers, "must be a MarkerTarget")


class VisionPipeline:
    """Image -> dots -> pose (Sec. 2): ``observe(cMo_true) -> (uv, cMo_est)``.

    The dot tracker is initialised on the first image with the dots' true image positions as
    the guess (on the real set-up an operator clicks the dots, as ViSP's dot tracker needs); the
    pose estimate starts from the previous frame's (:func:`~smcvs.vision.pose.estimate_pose`).

    Parameters
    ----------
    vision : Vision
        Camera, markers and image model; its ``seed`` seeds the pipeline's noise generator
        and its ``blur_sigma`` sets the tracker's centroid margin (``ceil(3 sigma) + 2`` px).

    Raises
    ------
    DetectionError, TrackingLost
        When a dot is not found (left the image, too small, ...).
    PoseEstimationError
        When the pose cannot be computed.
    """

    def __init__(self, vision: Vision):
        self.vision = vision
        self.rng = np.random.default_rng(vision.seed)
        margin = int(math.ceil(3 * vision.blur_sigma)) + 2
        self.tracker = DotTracker(4, margin=margin)
        self._cMo = None
        self.frames = 0

    def observe(self, cMo_true):
        """One vision sample: the image at the true pose, its dots and the estimated pose.

        Parameters
        ----------
        cMo_true : ndarray, shape (4, 4)
            True pose of the object (marker) frame O in the camera frame C at the capture
            instant.

        Returns
        -------
        uv : ndarray, shape (4, 2)
            Dot pixels in model order: tracked in the rendered image (``mode='image'``) or the
            exact projections (``mode='exact'``).
        cMo_est : ndarray, shape (4, 4)
            The estimated pose (``cMo_true`` itself in ``'exact'`` mode).

        Raises
        ------
        DetectionError, TrackingLost
            When a dot is not found (in ``'exact'`` mode: a dot outside the image).
        PoseEstimationError
            When the pose cannot be computed.
        """
        v = self.vision
        cam, mk = v.camera, v.markers
        self.frames += 1
        if v.mode == "exact":
            uv = _project(cam, mk.points, cMo_true)
            out = ~cam.contains(uv)
            if np.any(out):
                raise DetectionError(f"dot(s) {list(np.flatnonzero(out))} (0-based) outside the "
                                     "image", found=int(4 - out.sum()), expected=4)
            return uv, cMo_true
        img = render_image(cam, cMo_true, mk, blur_sigma=v.blur_sigma,
                           noise_sigma=v.noise_sigma, rng=self.rng)
        if self._cMo is None:
            uv = self.tracker.initialize(img, guess=dot_centroids(cam, cMo_true, mk))
        else:
            uv = self.tracker.track(img)
        self._cMo = estimate_pose(uv, cam, mk, guess=self._cMo)
        return uv, self._cMo


def _project(cam: CameraParameters, points, cMo) -> np.ndarray:
    """Pixels of object points at pose ``cMo`` (no input checks: the hot loop's version of
    :meth:`CameraParameters.project_object`)."""
    cP = points @ cMo[:3, :3].T + cMo[:3, 3]
    if np.any(cP[:, 2] <= 0.0):
        raise ParameterError("cMo", cMo, "a dot is behind the camera")
    return np.column_stack((cam.u0 + cam.px * cP[:, 0] / cP[:, 2],
                            cam.v0 + cam.py * cP[:, 1] / cP[:, 2]))


@dataclass
class _Sample:
    t: float
    feature: object
    e: np.ndarray
    q: np.ndarray
    cMo: np.ndarray


def _integrate(order, u, q_c, qd_c, qdd_c, dt):
    """One server step of the commanded chain (semi-implicit Euler)."""
    if order == "vel":
        qd_c = u.copy()
    elif order == "acc":
        qdd_c = u.copy()
        qd_c = qd_c + dt * qdd_c
    else:
        qdd_c = qdd_c + dt * u
        qd_c = qd_c + dt * qdd_c
    return q_c + dt * qd_c, qd_c, qdd_c


def _jdot_qdot(jacobian, q, feature, qd, h: float = 1e-6) -> np.ndarray:
    """The controller's ``J_s' q'`` (eq. 46): central difference of its ``J_s`` along ``q'``
    with the feature (hence ``L_s``) frozen at the latest measurement."""
    from ..control.derivatives import jacobian_rate
    return jacobian_rate(lambda x: jacobian(x, feature), q, qd, h)


def simulate_multirate(controller, task, q0, duration: float, timing: Timing | None = None,
                       vision: Vision | None = None, errors: ModelErrors | None = None,
                       filter_pole: float | None = 0.4, progress=None,
                       speed_factor: float = 2.0, min_sigma_ratio: float = 1e-6,
                       qd0=None, record_server: bool = False) -> SimResult:
    """Run the multi-rate closed loop for ``duration`` seconds from rest at ``q0``.

    Parameters
    ----------
    controller : object
        A law of :mod:`smcvs.control` (``order``, ``command(Measurement)``, ``phi``); the
        continuous laws should be built with ``target_motion='estimate'`` (eq. 44).
    task : EyeInHandPBVS, EyeInHandIBVS or EyeToHandPBVS
        See :mod:`smcvs.sim.camera_tasks`.
    q0 : array_like (n,)
        Initial joint positions.
    duration : float
        Simulated time (s).
    timing : Timing, optional
        Server / control / vision periods, delay, axis lag (Sec. 11.1 ii defaults).
    vision : Vision
        Camera, markers and image model (required).
    errors : ModelErrors, optional
        Modelling errors of the controller's model and of the command execution.
    filter_pole : float or None
        Pole of the IIR filter on ``e`` (Sec. 11.1 vii: 0.4); ``None`` or 0: no filter.
    progress : callable, optional
        ``progress(k, n)`` every few hundred server ticks.
    speed_factor, min_sigma_ratio : float
        Stop with ``left-workspace`` when a joint speed exceeds ``speed_factor`` times its
        limit, or the controller's ``J_s`` has ``sigma_min/sigma_max < min_sigma_ratio``.
    qd0 : array_like (n,), optional
        Initial joint velocities (default: at rest); the commanded chain starts there.
    record_server : bool
        Also record, at every server tick, ``server_t``, the held command ``server_u`` and the
        commanded and true joint positions ``server_q_c``, ``server_q`` (for timing checks).

    Returns
    -------
    SimResult
        One row per control step with a measurement; ``status`` one of
        ``MULTIRATE_STATUSES``; the extra signals are listed in the module notes.

    Raises
    ------
    ParameterError
        If ``timing`` or ``vision`` has the wrong type, ``duration`` is shorter than one
        control period, the controller's ``order`` is unknown, the task does not model an
        active error, or a feed-forward of the target motion is asked of a second-order law.
    """
    timing = timing or Timing()
    if not isinstance(timing, Timing):
        raise ParameterError("timing", timing, "must be a Timing")
    if not isinstance(vision, Vision):
        raise ParameterError("vision", vision, "must be a Vision (camera, markers, image model)")
    duration = positive("duration", duration)
    if duration < timing.control:
        raise ParameterError("duration", duration,
                             f"must be >= the control period {timing.control}")
    errors = errors or ModelErrors()
    order = choice("controller order", getattr(controller, "order", None), ("vel", "acc", "jerk"))
    jacobian = task.model(errors)
    lowlevel = errors.lowlevel()
    pipe = VisionPipeline(vision)
    dt = timing.server
    nc, nv, nd = timing.control_ticks, timing.vision_ticks, timing.delay_ticks
    alpha = 1.0 if timing.axis_tau == 0.0 else 1.0 - math.exp(-dt / timing.axis_tau)
    n_srv = int(round(duration / dt))
    robot = task.robot
    qd_max = getattr(robot, "qd_max", None)
    qd_stop = None if qd_max is None else speed_factor * qd_max

    q = np.array(q0, dtype=float)
    n = q.shape[0]
    qd = np.zeros(n) if qd0 is None else as_vector("qd0", qd0, n).copy()
    qdd = np.zeros(n)
    q_c, qd_c, qdd_c = q.copy(), qd.copy(), np.zeros(n)
    u = np.zeros(n)
    est_e = DerivativeEstimator(timing.vision, filter_pole)
    est_q = DerivativeEstimator(timing.vision, filter_pole)
    pending: deque = deque()
    latest = None
    filt = None  # (e_f, e_d, e_dd, q_d, q_dd) of the latest sample
    second = bool(getattr(controller, "needs_second_order", False)) or order == "jerk"
    feedforward = getattr(controller, "target_motion", None) == "given"
    if feedforward and second:
        raise ParameterError("target_motion", "given", "the feed-forward of the target motion "
                             "is implemented for continuous-vel only (eq. 43)")

    rows = {k: [] for k in ("t", "q", "qd", "qdd", "camera", "target", "e", "e_dot", "phi",
                            "command", "e_true", "e_raw", "sample_age", "q_c")}
    vis = {k: [] for k in ("t", "uv", "uv_true", "pose_error")}
    srv = {k: [] for k in ("t", "u", "q_c", "q")}
    status, message = "ok", ""
    rejected = dict.fromkeys(REJECT_REASONS, 0)
    in_a_row = 0
    start = time.perf_counter()
    for i in range(n_srv):
        t = i * dt
        # --- vision thread: capture and process (result available nd ticks later)
        is_v = i % nv == 0
        if is_v or i % nc == 0:
            cMo_true, f_moving = task.poses(q, t)
        if is_v:
            try:
                uv, cMo_est = pipe.observe(cMo_true)
                feat = task.feature(cMo_est, uv if vision.mode == "image" else None,
                                    vision.camera)
            except PoseEstimationError as exc:
                rejected[exc.reason] += 1
                in_a_row += 1
                if in_a_row > MAX_REJECTED_IN_A_ROW:
                    status = "tracking-lost"
                    message = (f"vision at t = {t:.3f} s: {in_a_row} frames in a row without a "
                               f"pose: {exc}")
                    break
                feat = None
            except (DetectionError, ParameterError) as exc:
                status, message = "tracking-lost", f"vision at t = {t:.3f} s: {exc}"
                break
        if is_v and feat is not None:
            in_a_row = 0
            e_meas = task.error(feat)
            pending.append((i + nd, _Sample(t, feat, e_meas, q.copy(), cMo_est)))
            vis["t"].append(t)
            vis["uv"].append(uv)
            if vision.mode == "image":
                vis["uv_true"].append(_project(vision.camera, vision.markers.points, cMo_true))
                vis["pose_error"].append(pose_error(cMo_est, cMo_true))
            else:
                vis["uv_true"].append(uv)
                vis["pose_error"].append((0.0, 0.0))
        while pending and pending[0][0] <= i:
            latest = pending.popleft()[1]
            ef, ed, edd = est_e.update(latest.e)
            _, qdf, qddf = est_q.update(latest.q)
            filt = (ef, ed, edd, qdf, qddf)
        # --- control thread
        if i % nc == 0 and latest is not None:
            try:
                J = jacobian(q, latest.feature)
                sv = np.linalg.svd(J, compute_uv=False)
                if not np.all(np.isfinite(sv)) or sv[-1] < min_sigma_ratio * sv[0]:
                    status = "left-workspace"
                    message = f"singular J_s at t = {t:.3f} s"
                    break
                ef, ed, edd, qdf, qddf = filt
                jdq = _jdot_qdot(jacobian, q, latest.feature, qdf) if second else None
                de_dt = task.target_rate(latest.cMo, t) if feedforward else None
                m = Measurement(e=ef, J=J, e_dot=ed, e_ddot=edd if second else None,
                                q_dot=qdf, q_ddot=qddf if second else None, Jdot_qdot=jdq,
                                de_dt=de_dt)
                u_new = controller.command(m)
                phi = controller.phi(m)
            except SingularityError as exc:
                status, message = "singular", f"t = {t:.3f} s: {exc}"
                break
            if not np.all(np.isfinite(u_new)):
                status, message = "non-finite", f"non-finite command at t = {t:.3f} s"
                break
            u = np.asarray(u_new if lowlevel is None else lowlevel(u_new), dtype=float)
            fm = f_moving
            rows["t"].append(t)
            rows["q"].append(q.copy())
            rows["qd"].append(qd.copy())
            rows["qdd"].append(qdd.copy())
            rows["camera"].append(np.concatenate((fm[:3, 3], thetau(fm[:3, :3]))))
            rows["target"].append(task.desired_pose(t)[:3, 3])
            rows["e"].append(ef)
            rows["e_dot"].append(ed)
            rows["phi"].append(phi)
            rows["command"].append(np.asarray(u_new, dtype=float))
            rows["e_true"].append(e_meas if vision.mode == "exact" and is_v and nd == 0
                                  else task.error(task.feature(cMo_true)))
            rows["e_raw"].append(latest.e)
            rows["sample_age"].append(t - latest.t)
            rows["q_c"].append(q_c.copy())
        # --- server thread: integrate the held command, the axes follow
        if record_server:
            srv["t"].append(t)
            srv["u"].append(u.copy())
        q_c, qd_c, qdd_c = _integrate(order, u, q_c, qd_c, qdd_c, dt)
        q_new = q + alpha * (q_c - q)
        qd_new = (q_new - q) / dt
        qdd = (qd_new - qd) / dt
        q, qd = q_new, qd_new
        if record_server:
            srv["q_c"].append(q_c.copy())
            srv["q"].append(q.copy())
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            status, message = "non-finite", f"non-finite joint state at t = {t + dt:.3f} s"
            break
        if qd_stop is not None and np.any(np.abs(qd) > qd_stop):
            j = int(np.argmax(np.abs(qd) / qd_stop))
            status = "left-workspace"
            message = (f"t = {t + dt:.3f} s: joint {j + 1} speed {abs(qd[j]):.3g} rad/s exceeds "
                       f"{speed_factor:g} x its limit {qd_max[j]:.3g} rad/s")
            break
        if progress is not None and i % 500 == 0:
            progress(i, n_srv)

    def stack(key, width):
        return np.array(rows[key], dtype=float).reshape(-1, width)

    m_dim = task.m
    res = SimResult(
        t=np.array(rows["t"], dtype=float), q=stack("q", n), qd=stack("qd", n),
        qdd=stack("qdd", n), camera=stack("camera", 6), target=stack("target", 3),
        e=stack("e", m_dim), e_dot=stack("e_dot", m_dim), phi=stack("phi", m_dim),
        command=stack("command", n), status=status, message=message,
        wall_time=time.perf_counter() - start)
    res.extra = {
        "e_true": stack("e_true", m_dim), "e_raw": stack("e_raw", m_dim),
        "sample_age": np.array(rows["sample_age"], dtype=float), "q_c": stack("q_c", n),
        "vision_t": np.array(vis["t"], dtype=float),
        "uv": np.array(vis["uv"], dtype=float).reshape(-1, 4, 2),
        "uv_true": np.array(vis["uv_true"], dtype=float).reshape(-1, 4, 2),
        "pose_error": np.array(vis["pose_error"], dtype=float).reshape(-1, 2),
        "uv_desired": _project(vision.camera, vision.markers.points, task.desired_cMo),
        "frames": pipe.frames,
        "rejected_frames": rejected,
    }
    if record_server:
        k = len(srv["q"])
        res.extra.update({"server_t": np.array(srv["t"][:k]),
                          "server_u": np.array(srv["u"][:k]).reshape(-1, n),
                          "server_q_c": np.array(srv["q_c"]).reshape(-1, n),
                          "server_q": np.array(srv["q"]).reshape(-1, n)})
    return res
