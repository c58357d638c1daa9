"""The compiled path of the Sec. 11 twin's multi-rate runs (exact dots with centroid noise, and
the fast twin's disc centroids).

:func:`simulate_twin_fast` takes the arguments of :func:`smcvs.sim.multirate.simulate_multirate`
and returns the same :class:`~smcvs.sim.loop.SimResult` (same fields, ``extra`` arrays,
statuses and messages), with ``extra['engine'] = 'fast'``; the kernel is
``smcvs.sim._fast_twin.run_twin``, the pose ``smcvs.sim._fast_pose``.

What it covers (the ``beyond`` study's twin runs and the experiment part's, whose vision is
:data:`smcvs.study.experiment.REPRODUCTION_VISION` = ``'centroids'``):
:class:`~smcvs.sim.camera_tasks.EyeInHandPBVS` on a 6-joint :class:`~smcvs.robot.dh.DHRobot`, a
:class:`~smcvs.sim.targets.StaticTarget` or a :class:`~smcvs.sim.camera_tasks.ScreenCircleTarget`,
the square four-dot target seen by an undistorted camera, in ``Vision(mode='exact')`` with any
``centroid_noise`` (the pose then estimated as :func:`smcvs.vision.pose.estimate_pose` does
without the centroid correction) or ``Vision(mode='centroids')`` (the discs' centroids of
``smcvs.sim._fast_discs``, the pixel noise's centroid noise, the pose with its two
centroid-correction steps, no prior pose at the first frame); any server / control / vision
periods and processing delay (up to 7 vision periods), the IIR pole, the estimators
``backward-euler``, ``levant``, ``kalman``, ``model`` and ``observer`` (with or without its
latency compensation, ``predict``, eq. O3) of :mod:`smcvs.control.estimators`; the Jacobian error of Sec. 11.3 (no other modelling error); the laws ``SlidingModeVS``
(velocity or acceleration surface, ``pinv``, fixed ``u+``), ``SuperTwistingVS`` and
``ImplicitSuperTwistingVS`` (velocity or acceleration, ``pinv``), ``QuasiContinuous2VS``
(``pinv``) and
``ContinuousVS`` of velocity order with ``pinv`` (the eq. 44 estimate or the feed-forward of
the target's known motion, ``task.target_rate``).
Anything else raises :class:`~smcvs.sim.fast.Unsupported` (an estimator name added later
included: it is never replaced by another); :func:`twin_supported` says why, and callers fall
back to :func:`~smcvs.sim.multirate.simulate_multirate`. A frame for which the compiled IPPE
finds no usable pose (the reference would try its fallback solvers), or whose centroid
correction meets a dot the reference's ``disc_images`` refuses, makes the whole run go to the
reference loop (``extra['engine'] = 'reference'``, ``extra['engine_note']`` says why).

Agreement with the reference: the same noise draws (drawn here with the pipeline's generator,
in its order), the floats to rounding and the poses to OpenCV's own reproducibility
(tests/test_fast_twin_pose.py); a sliding-mode law's ``sign(phi)`` flips at other steps once
``phi`` is at that level, so whole runs agree in their metrics (tests/test_fast_twin_engine.py).
"""

from __future__ import annotations

import math
import time

import numpy as np

from .._validate import positive
from . import _fast_twin as K
from .closed_loop import STOP_REASONS
from .fast import Unsupported, _dh_table
from .loop import SimResult

__all__ = ["TwinModel", "twin_model", "twin_supported", "simulate_twin_fast"]

_REASONS = {K.ST_OK: "", K.ST_BEHIND: "tracking-lost", K.ST_OUTSIDE: "tracking-lost",
            K.ST_LOST: "tracking-lost", K.ST_SINGULAR_CONFIG: "singular-configuration",
            K.ST_SINGULAR: "singular-jacobian", K.ST_NONFINITE_CMD: "non-finite-command",
            K.ST_NONFINITE_STATE: "non-finite-state", K.ST_SPEED: "joint-speed",
            K.ST_DOTS: "tracking-lost"}


class TwinModel:
    """The arrays of one run for ``run_twin`` (built by :func:`twin_model`) and the reference
    objects the stop messages are built from.

    Parameters
    ----------
    **kw
        ``ip``, ``fp``, ``dh``, ``mats``, ``six``, ``cp``, ``points``, ``obj``, ``lam``, ``q0``,
        ``qd0``, ``qdstop``, ``noise``, ``n_steps``, ``task``, ``vision``, ``controller``,
        ``qd_max``, ``speed_factor``, ``args``.
    """

    def __init__(self, **kw):
        self.__dict__.update(kw)


def _controller(controller, ip, fp):
    from ..control.hosm import ImplicitSuperTwistingVS, QuasiContinuous2VS, SuperTwistingVS
    from ..control.laws import SlidingModeVS
    kind = getattr(getattr(controller, "inverse_option", None), "kind", None)
    if type(controller) in (SlidingModeVS, SuperTwistingVS, ImplicitSuperTwistingVS,
                            QuasiContinuous2VS) and kind != "pinv":
        raise Unsupported(f"inverse {kind!r} (the compiled twin has pinv)")
    from ..control.laws import ContinuousVS
    if type(controller) is ContinuousVS and controller.order == "vel" \
            and controller.inverse_option.kind == "pinv":
        ip[K.I_LAW], ip[K.I_ORDER] = K.CONT, K.VEL
        ip[K.I_FF] = int(controller.target_motion == "given")
        fp[K.F_K1] = controller.surface.K1
        fp[K.F_LG] = controller.surface.lg_scale
        fp[K.F_RCOND] = controller.inverse_option.rcond
        return
    order = getattr(controller, "order", None)
    if getattr(controller, "needs_second_order", False) or order not in ("vel", "acc") \
            or (order == "vel" and type(controller) is QuasiContinuous2VS):
        raise Unsupported("a law that is not of velocity or acceleration order (or needs "
                          "e'')")
    ip[K.I_ORDER] = K.VEL if order == "vel" else K.ACC
    if type(controller) is SlidingModeVS:
        if controller.u_plus_schedule is not None:
            raise Unsupported("an adaptive switching gain (u_plus_schedule)")
        ip[K.I_LAW] = K.SMC
        fp[K.F_UPLUS] = controller.u_plus
    elif type(controller) is SuperTwistingVS:
        if controller.v is not None and np.any(controller.v != 0.0):
            raise Unsupported("a super-twisting law with a state v from an earlier run")
        ip[K.I_LAW] = K.STA
        fp[K.F_SK1], fp[K.F_SK2], fp[K.F_STS] = controller.k1, controller.k2, controller.ts
    elif type(controller) is ImplicitSuperTwistingVS:
        if controller.v is not None and np.any(controller.v != 0.0):
            raise Unsupported("an implicit super-twisting law with a state v from an earlier "
                              "run")
        ip[K.I_LAW] = K.ISTA
        h, k1, k2 = controller.ts, controller.k1, controller.k2
        fp[K.F_SK1], fp[K.F_SK2], fp[K.F_STS] = k1, k2, h
        fp[K.F_K1SQH2], fp[K.F_BAND] = h * h * k1 ** 2, h * h * k2  # as the reference's floats
    elif type(controller) is QuasiContinuous2VS:
        ip[K.I_LAW] = K.QC2
        fp[K.F_ALPHA], fp[K.F_BETA] = controller.alpha, controller.beta
        fp[K.F_BAND] = controller.eps  # eq. H2's regularization, in the ISTA band's slot
    else:
        raise Unsupported(f"controller of type {type(controller).__name__}")
    if ip[K.I_LAW] != K.QC2 and controller.surface.order != order:
        raise Unsupported(f"surface {controller.surface.order!r} with a command of order "
                          f"{order!r}")
    fp[K.F_K1] = controller.surface.K1
    fp[K.F_LG] = controller.surface.lg_scale
    fp[K.F_RCOND] = controller.inverse_option.rcond


def _estimator(derivative, derivative_options, timing, filter_pole, ip, fp):
    from ..control.derivatives import DerivativeEstimator
    from ..control.estimators import (BackwardEulerIIR, KalmanCA, LevantDifferentiator,
                                      ModelBasedDerivative, make_estimator)
    from ..control.observer import JointKalmanObserver
    if derivative == "backward-euler" and not derivative_options:
        est = DerivativeEstimator(timing.vision, filter_pole)
    else:
        est = make_estimator(derivative, timing.vision, filter_pole, **(derivative_options or {}))
    lam = np.zeros(1)
    if type(est) in (DerivativeEstimator, BackwardEulerIIR):
        ip[K.I_EST] = K.BE
    elif type(est) is LevantDifferentiator:
        if est._init is not None:
            raise Unsupported("a Levant differentiator with an initial state")
        ip[K.I_EST], ip[K.I_LORDER], fp[K.F_L] = K.LEVANT, est.order, est.L
        lam = np.ascontiguousarray(est.lam, dtype=float)
    elif type(est) is KalmanCA:
        ip[K.I_EST], fp[K.F_KQ], fp[K.F_KR] = K.KALMAN, est.q, est.r
        fp[K.F_P00], fp[K.F_P11], fp[K.F_P22] = est.p0
    elif type(est) is JointKalmanObserver:
        ip[K.I_EST], ip[K.I_MOVING] = K.OBSERVER, int(est.moving)
        fp[K.F_QE], fp[K.F_QD], fp[K.F_PD0] = est.q_e, est.q_d, est.p_d0
        ip[K.I_PREDICT] = int(est.predict_to_control)  # eq. O3
        if est.r.size not in (1, 6):
            raise Unsupported(f"an observer r of {est.r.size} components")
        lam = np.ascontiguousarray(np.broadcast_to(est.r ** 2, (6,)), dtype=float)
        if est.W is not None:  # eq. O4: the variances, then the eigenvectors' rows
            lam = np.ascontiguousarray(np.concatenate([lam, est.W.ravel()]), dtype=float)
    elif type(est) is ModelBasedDerivative:
        ip[K.I_EST], ip[K.I_MOVING] = K.MODEL, int(est.moving)
        fp[K.F_TPOLE] = est.target.pole
    else:
        raise Unsupported(f"the derivative estimator {derivative!r} "
                          f"({type(est).__name__}: not compiled)")
    return lam


def twin_model(controller, task, q0, duration, timing=None, vision=None, errors=None,
               filter_pole=0.4, speed_factor=2.0, min_sigma_ratio=1e-6, qd0=None,
               record_server=False, derivative="backward-euler",
               derivative_options=None) -> TwinModel:
    """Read the arrays of one run (the arguments of
    :func:`~smcvs.sim.multirate.simulate_multirate`).

    Parameters
    ----------
    controller, task, q0, duration, timing, vision, errors, filter_pole
        As :func:`~smcvs.sim.multirate.simulate_multirate`.
    speed_factor, min_sigma_ratio, qd0, record_server, derivative, derivative_options
        As :func:`~smcvs.sim.multirate.simulate_multirate`.

    Returns
    -------
    TwinModel

    Raises
    ------
    Unsupported
        When the run uses something the compiled twin does not implement (the message says
        what).
    ParameterError
        For the arguments the reference loop refuses.
    """
    from ..robot.dh import DHRobot
    from ..vision.pose import IPPE_ORDER
    from .camera_tasks import EyeInHandPBVS, ScreenCircleTarget
    from .model_errors import P_JOINT, ModelErrors
    from .multirate import MultirateLoop, Timing, Vision
    from .targets import StaticTarget

    timing = timing or Timing()
    args = (controller, task, q0, duration, timing, vision, errors, filter_pole)
    if not isinstance(vision, Vision) or not isinstance(timing, Timing):
        MultirateLoop(*args)  # its ParameterError
    duration = positive("duration", duration)
    if duration < timing.control:
        MultirateLoop(*args)  # its ParameterError
    errors = errors or ModelErrors()
    if vision.mode not in ("exact", "centroids"):
        raise Unsupported(f"vision mode {vision.mode!r} (the compiled twin has exact dots with "
                          "centroid noise and the fast twin's disc centroids)")
    if vision.camera.has_distortion:
        raise Unsupported("a camera with lens distortion")
    if record_server:
        raise Unsupported("record_server=True")
    active = errors.active()
    if set(active) - {"jacobian"}:
        raise Unsupported(f"modelling errors {active} (the compiled twin has the Jacobian "
                          "error only)")
    if type(task) is not EyeInHandPBVS:
        raise Unsupported(f"task of type {type(task).__name__}")
    robot = task.robot
    if type(robot) is not DHRobot or robot.n != 6:
        raise Unsupported("a robot other than a 6-joint DHRobot")
    ip = np.zeros(K.N_IP, dtype=np.int64)
    fp = np.zeros(K.N_FP)
    mats = np.zeros((K.N_M, 4, 4))
    target = task.target
    if type(target) is StaticTarget:
        ip[K.I_TARGET], mats[K.M_FMO0] = K.STATIC, target.fMo
    elif type(target) is ScreenCircleTarget:
        ip[K.I_TARGET], mats[K.M_FMO0] = K.CIRCLE, target.fMo0
        fp[K.F_RAD], fp[K.F_SPEED], fp[K.F_ACC] = target.radius, target.speed, target.accel
        fp[K.F_TRAMP] = target.t_ramp
        fp[K.F_STOP] = -1.0 if target.stop is None else target.stop
    else:
        raise Unsupported(f"target of type {type(target).__name__}")
    _controller(controller, ip, fp)
    lam = _estimator(derivative, derivative_options, timing, filter_pole, ip, fp)
    if timing.delay_ticks > (K.N_PENDING - 1) * timing.vision_ticks:
        raise Unsupported(f"a processing delay of {timing.delay} s (more than "
                          f"{K.N_PENDING - 1} vision periods)")
    mats[K.M_BASE], mats[K.M_TOOL], mats[K.M_EMC] = robot.base, robot.tool, task.pbvs.eMc
    mats[K.M_CSMO], mats[K.M_OMCS] = task.csMo, task.oMcs
    for name, M in (("base", robot.base), ("tool", robot.tool), ("the task's poses", mats)):
        if not np.array_equal(np.asarray(M)[..., 3, :], np.broadcast_to(
                [0.0, 0.0, 0.0, 1.0], np.asarray(M)[..., 3, :].shape)):
            raise Unsupported(f"{name}: a bottom row other than exactly [0, 0, 0, 1]")
    points = np.ascontiguousarray(vision.markers.points, dtype=float)
    obj = np.ascontiguousarray(points[list(IPPE_ORDER)])
    half = 0.5 * float(np.hypot(*(obj[1, :2] - obj[0, :2])))
    square = np.array([[-half, half, 0.0], [half, half, 0.0], [half, -half, 0.0],
                       [-half, -half, 0.0]])
    if not np.allclose(obj, square, rtol=0.0, atol=1e-12):
        raise Unsupported("markers that are not the centred square of IPPE-square")
    cam = vision.camera
    ip[K.I_NV], ip[K.I_NC], ip[K.I_ND] = timing.vision_ticks, timing.control_ticks, \
        timing.delay_ticks
    ip[K.I_JERR] = int(errors.jacobian != 0.0)
    fp[K.F_DT], fp[K.F_TV] = timing.server, timing.vision
    fp[K.F_POLE] = float(filter_pole) if filter_pole else 0.0
    fp[K.F_MINSIG] = min_sigma_ratio
    fp[K.F_AXIS] = 1.0 if timing.axis_tau == 0.0 else 1.0 - math.exp(-timing.server
                                                                     / timing.axis_tau)
    fp[K.F_PX], fp[K.F_PY], fp[K.F_U0], fp[K.F_V0] = cam.px, cam.py, cam.u0, cam.v0
    fp[K.F_W], fp[K.F_HI], fp[K.F_HALF] = cam.width, cam.height, half
    q0 = np.array(q0, dtype=float)
    qd0 = np.zeros(6) if qd0 is None else np.array(qd0, dtype=float)
    if q0.shape != (6,) or qd0.shape != (6,):
        raise Unsupported("q0 / qd0 not of 6 joints")
    qd_max = getattr(robot, "qd_max", None)
    ip[K.I_SPEED] = int(qd_max is not None)
    qdstop = np.zeros(6) if qd_max is None else speed_factor * np.asarray(qd_max, float)
    n_steps = int(round(duration / timing.server))
    n_frames = -(-n_steps // timing.vision_ticks)
    sigma = float(vision.centroid_noise)
    ip[K.I_NOISE] = int(sigma > 0.0)
    # the pipeline's generator, its (4, 2) draws of a frame in its order: exact mode the
    # centroid noise; 'centroids' the pixel noise's normals (slot 0), then the centroid noise
    # (slot 1)
    centroids = vision.mode == "centroids"
    nsig = float(vision.noise_sigma) if centroids else 0.0
    draws = int(nsig > 0.0) + int(sigma > 0.0)
    z = np.random.default_rng(vision.seed).standard_normal((n_frames, draws, 4, 2))
    noise = np.zeros((n_frames, 2, 4, 2))
    if not centroids and sigma > 0.0:
        noise[:, 0] = sigma * z[:, 0]
    elif centroids:
        if nsig > 0.0:
            noise[:, 0] = z[:, 0]
        if sigma > 0.0:
            noise[:, 1] = z[:, draws - 1]
        ip[K.I_MODE], ip[K.I_ITER] = K.CENTROIDS, 2  # estimate_pose's default iterations
        fp[K.F_NSIG], fp[K.F_CN] = nsig, sigma
        fp[K.F_MARGIN] = int(math.ceil(3 * vision.blur_sigma)) + 2  # VisionPipeline.margin
        fp[K.F_DOTR], fp[K.F_CONTRAST] = vision.markers.dot_radius, 190.0
    cp = errors.jacobian * np.outer(P_JOINT, P_JOINT)
    return TwinModel(ip=ip, fp=fp, dh=_dh_table(robot), mats=np.ascontiguousarray(mats),
                     six=np.ascontiguousarray(task.pbvs.cVe, dtype=float),
                     cp=np.ascontiguousarray(cp), points=points, obj=obj, lam=lam, q0=q0,
                     qd0=qd0, qdstop=qdstop, noise=noise, n_steps=n_steps, task=task,
                     vision=vision, controller=controller, qd_max=qd_max,
                     speed_factor=float(speed_factor))


def twin_supported(*args, **kwargs) -> tuple[bool, str]:
    """``(True, "")`` when :func:`simulate_twin_fast` can run these arguments (those of
    :func:`~smcvs.sim.multirate.simulate_multirate`), else ``(False, reason)``.

    Parameters
    ----------
    *args, **kwargs
        The arguments of :func:`~smcvs.sim.multirate.simulate_multirate` (without
        ``progress``).

    Returns
    -------
    ok : bool
        Whether the compiled twin implements everything the run uses.
    reason : str
        The message of the :class:`~smcvs.sim.fast.Unsupported` raised by :func:`twin_model`.
    """
    try:
        twin_model(*args, **kwargs)
    except Unsupported as exc:
        return False, str(exc)
    return True, ""


def _message(model, code, i, out, frames) -> str:
    """The reference loop's stop message (same wording and numbers) for a kernel status."""
    from ..control.inverses import singular_message
    from ..errors import ParameterError
    from ..vision.markers import DetectionError
    from ..vision.pose import PoseEstimationError, estimate_pose
    from .vision_thread import VisionPipeline
    fp = model.fp
    dt = fp[K.F_DT]
    t = i * dt
    reason = _REASONS[code]
    if code == K.ST_LOST:
        uv = out[18:26].reshape(4, 2)
        try:
            estimate_pose(uv, model.vision.camera, model.vision.markers,
                          centroid_correction=False)
            exc = "no pose"
        except PoseEstimationError as err:
            exc = str(err)
        return f"vision at t = {t:.3f} s: {int(out[26])} frames in a row without a pose: {exc}"
    if code == K.ST_DOTS:  # 'centroids': the reference's refusal of this frame's blobs
        cMo = model.task.poses(out[:6].copy(), t)[0]
        pipe = VisionPipeline(model.vision)
        pipe.frames = frames
        try:
            pipe._centroids(cMo)
        except (DetectionError, ParameterError) as exc:
            return f"vision at t = {t:.3f} s: {exc}"
        return f"vision at t = {t:.3f} s: a dot's blob is lost"
    if code in (K.ST_BEHIND, K.ST_OUTSIDE):
        cMo = model.task.poses(out[:6].copy(), t)[0]
        try:
            VisionPipeline(model.vision).observe(cMo)
        except (DetectionError, ParameterError) as exc:
            return f"vision at t = {t:.3f} s: {exc}"
        return f"vision at t = {t:.3f} s: a dot is behind the camera or outside the image"
    if reason == "singular-configuration":
        return f"singular J_s at t = {t:.3f} s"
    if reason == "singular-jacobian":
        return f"t = {t:.3f} s: {singular_message(np.sort(out[12:18])[::-1], fp[K.F_RCOND])}"
    if reason == "non-finite-command":
        return f"non-finite command at t = {t:.3f} s"
    if reason == "non-finite-state":
        return f"non-finite joint state at t = {t + dt:.3f} s"
    if reason == "joint-speed":
        qd = np.abs(out[6:12])
        j = int(np.argmax(qd / model.qdstop))
        return (f"t = {t + dt:.3f} s: joint {j + 1} speed {qd[j]:.3g} rad/s exceeds "
                f"{model.speed_factor:g} x its limit {model.qd_max[j]:.3g} rad/s")
    return ""


def simulate_twin_fast(controller, task, q0, duration, timing=None, vision=None, errors=None,
                       filter_pole=0.4, progress=None, speed_factor=2.0, min_sigma_ratio=1e-6,
                       qd0=None, record_server=False, derivative="backward-euler",
                       derivative_options=None) -> SimResult:
    """:func:`smcvs.sim.multirate.simulate_multirate` of the twin on the compiled path.

    Parameters
    ----------
    controller, task, q0, duration, timing, vision, errors, filter_pole, progress
        As :func:`~smcvs.sim.multirate.simulate_multirate`.
    speed_factor, min_sigma_ratio, qd0, record_server, derivative, derivative_options
        As :func:`~smcvs.sim.multirate.simulate_multirate`.

    Returns
    -------
    SimResult
        As the reference's (one row a control step with a measurement; ``extra`` with
        ``e_true``, ``e_raw``, ``sample_age``, ``q_c``, ``vision_t``, ``uv``, ``uv_true``,
        ``pose_error``, ``uv_desired``, ``frames``, ``rejected_frames``), plus
        ``extra['engine']``: ``'fast'``, or ``'reference'`` when a frame asked for the
        reference's fallback pose solvers (then ``extra['engine_note']`` says where).

    Raises
    ------
    Unsupported
        When the run uses something the compiled twin does not implement
        (:func:`twin_supported`).
    """
    from ..vision.pose import REJECT_REASONS
    from .multirate import simulate_multirate
    from .vision_thread import _project
    kw = dict(filter_pole=filter_pole, speed_factor=speed_factor,
              min_sigma_ratio=min_sigma_ratio, qd0=qd0, record_server=record_server,
              derivative=derivative, derivative_options=derivative_options)
    model = twin_model(controller, task, q0, duration, timing, vision, errors, **kw)
    n = model.n_steps
    nv = -(-n // int(model.ip[K.I_NV]))
    rec = np.empty((-(-n // int(model.ip[K.I_NC])), K.N_REC))
    vrec = np.empty((nv, K.N_VREC))
    rejected = np.zeros(3, dtype=np.int64)
    sta_v = np.zeros(6)
    out = np.zeros(27)
    if progress is not None:
        progress(0, n)
    start = time.perf_counter()
    code, tick, rows, vrows, frames = (int(x) for x in K.run_twin(
        model.ip, model.fp, model.dh, model.mats, model.six, model.cp, model.points, model.obj,
        model.lam, model.q0, model.qd0, model.qdstop, model.noise, n, rec, vrec, rejected,
        sta_v, out))
    wall = time.perf_counter() - start
    if code == K.ST_FALLBACK:
        res = simulate_multirate(controller, task, q0, duration, timing, vision, errors,
                                 progress=progress, **kw)
        res.extra["engine"] = "reference"
        res.extra["engine_note"] = (f"the compiled IPPE found no usable pose at t = "
                                    f"{tick * model.fp[K.F_DT]:.3f} s: the reference's "
                                    "fallback solvers were needed")
        return res
    if progress is not None:
        progress(n, n)
    if model.ip[K.I_LAW] in (K.STA, K.ISTA):
        controller.v = sta_v.copy()  # the law's state after the run, as the reference's
    R = rec[:rows]
    col = lambda a, w: np.ascontiguousarray(R[:, a:a + w])
    reason = _REASONS[code]
    res = SimResult(t=col(0, 1)[:, 0].copy(), q=col(1, 6), qd=col(7, 6), qdd=col(13, 6),
                    camera=col(19, 6), target=col(25, 3), e=col(28, 6), e_dot=col(34, 6),
                    phi=col(40, 6), command=col(46, 6),
                    status=STOP_REASONS[reason] if reason else "ok",
                    message=_message(model, code, tick, out, frames), wall_time=wall, reason=reason)
    V = vrec[:vrows]
    res.extra = {
        "e_true": col(52, 6), "e_raw": col(58, 6), "sample_age": col(64, 1)[:, 0].copy(),
        "q_c": col(65, 6), "vision_t": V[:, 0].copy(),
        "uv": np.ascontiguousarray(V[:, 1:9]).reshape(vrows, 4, 2),
        "uv_true": np.ascontiguousarray(V[:, 9:17]).reshape(vrows, 4, 2),
        "pose_error": np.ascontiguousarray(V[:, 17:19]),
        "uv_desired": _project(vision.camera, vision.markers.points, task.desired_cMo),
        "frames": frames,
        "rejected_frames": dict(zip(REJECT_REASONS, (int(x) for x in rejected))),
        "engine": "fast",
    }
    return res
