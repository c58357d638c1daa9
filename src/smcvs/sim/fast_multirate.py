"""The compiled path of the camera tasks' exact-vision multi-rate runs (the 1 kHz IBVS and
eye-to-hand runs of the reproduction, Secs. 6.1, 8, 9.1).

:func:`simulate_multirate_fast` takes the arguments of
:func:`smcvs.sim.multirate.simulate_multirate` and returns the same
:class:`~smcvs.sim.loop.SimResult` (same fields, ``extra`` arrays, statuses and messages), with
``extra['engine'] = 'fast'``; the kernels are in ``smcvs.sim._fast_camera_tasks``.

What it covers: the tasks :class:`~smcvs.sim.camera_tasks.EyeInHandIBVS` (four image points),
:class:`~smcvs.sim.camera_tasks.EyeToHandPBVS` and :class:`~smcvs.sim.camera_tasks.EyeInHandPBVS`
(the last two eq. 58 of ``C*_M_C = c*M_o inv(cMo)``) on a 6-joint
:class:`~smcvs.robot.dh.DHRobot`, with a :class:`~smcvs.sim.targets.StaticTarget` for the
eye-in-hand tasks; ``Vision(mode='exact')`` without centroid noise; one period for the server,
the control and the vision threads, no processing delay, no IIR filter (pole 0 or None), the
backward-Euler derivatives of the paper (``derivative='backward-euler'`` without options), no
modelling error, no server record; the laws ``SlidingModeVS`` (``pinv`` or ``transpose``, any
surface, fixed ``u+``) and ``ContinuousVS`` (``pinv``, ``estimate`` or the feed-forward of the
still target). Anything else raises :class:`~smcvs.sim.fast.Unsupported`;
:func:`multirate_supported` says why, and callers fall back to
:func:`~smcvs.sim.multirate.simulate_multirate`.

Agreement with the reference: the products are plain loops, not NumPy's BLAS, so the floats
agree to rounding; an SMC's ``sign(phi)`` then flips at other steps once ``phi`` is at
rounding level, and whole runs agree in their summary metrics rather than bit for bit
(tests/test_fast_camera_tasks.py).
"""

from __future__ import annotations

import math
import time

import numpy as np

from .._validate import positive
from ..control.inverses import singular_message
from . import _fast_camera_tasks as K
from .closed_loop import STOP_REASONS
from .fast import Unsupported, _dh_table
from .loop import SimResult

__all__ = ["MultirateModel", "multirate_model", "multirate_supported", "simulate_multirate_fast"]

_REASONS = {K.ST_OK: "", K.ST_BEHIND: "tracking-lost", K.ST_OUTSIDE: "tracking-lost",
            K.ST_SINGULAR_CONFIG: "singular-configuration", K.ST_SINGULAR: "singular-jacobian",
            K.ST_NONFINITE_CMD: "non-finite-command", K.ST_NONFINITE_STATE: "non-finite-state",
            K.ST_SPEED: "joint-speed"}
_ORDER = {"vel": K.VEL, "acc": K.ACC, "jerk": K.JERK}


class MultirateModel:
    """The arrays of one run for ``smcvs.sim._fast_camera_tasks.run_one`` (built by
    :func:`multirate_model`): flags ``ip``, parameters ``fp``, DH table ``dh`` (rows
    ``[d, a, offset, cos alpha, sin alpha]``), the 4x4 matrices ``mats`` (base, tool, eMc,
    ``F_M_O``, cMf, eMo, ``c*M_o``), the twist transform ``six`` (``cVe`` or ``cV_F``), the
    projected and the feature points, ``s_ref``, ``q0``, ``qd0``, the speed stop, the step
    count, and the reference objects that the stop messages are built from.

    Parameters
    ----------
    **kw
        The arrays and objects above, by name (``ip``, ``fp``, ``dh``, ``mats``, ``six``,
        ``points_vis``, ``points_task``, ``sref``, ``q0``, ``qd0``, ``qdstop``, ``n_steps``,
        ``task``, ``vision``, ``controller``, ``qd_max``, ``speed_factor``).
    """

    def __init__(self, **kw):
        self.__dict__.update(kw)


def multirate_model(controller, task, q0, duration, timing=None, vision=None, errors=None,
                    filter_pole=0.4, speed_factor=2.0, min_sigma_ratio=1e-6, qd0=None,
                    record_server=False, derivative="backward-euler",
                    derivative_options=None) -> MultirateModel:
    """Read the arrays of one run (the arguments of
    :func:`~smcvs.sim.multirate.simulate_multirate`).

    Parameters
    ----------
    controller, task, q0, duration, timing, vision, errors, filter_pole
        As :func:`~smcvs.sim.multirate.simulate_multirate` (the task one of the three of
        :mod:`smcvs.sim.camera_tasks`, ``vision`` a :class:`~smcvs.sim.multirate.Vision`).
    speed_factor, min_sigma_ratio, qd0, record_server, derivative, derivative_options
        As :func:`~smcvs.sim.multirate.simulate_multirate`.

    Returns
    -------
    MultirateModel

    Raises
    ------
    Unsupported
        When the run uses something the compiled path does not implement (the message says
        what).
    ParameterError
        For the arguments the reference loop refuses (e.g. ``duration`` shorter than a
        control period).
    """
    from ..control.laws import ContinuousVS, SlidingModeVS
    from ..robot.dh import DHRobot
    from .camera_tasks import EyeInHandIBVS, EyeInHandPBVS, EyeToHandPBVS
    from .model_errors import ModelErrors
    from .multirate import MultirateLoop, Timing, Vision
    from .targets import StaticTarget

    timing = timing or Timing()
    if not isinstance(vision, Vision):
        MultirateLoop(controller, task, q0, duration, timing, vision)  # its ParameterError
    duration = positive("duration", duration)
    errors = errors or ModelErrors()
    # --- what the loop does
    if vision.mode != "exact" or vision.centroid_noise != 0.0:
        raise Unsupported(f"vision mode {vision.mode!r} (the compiled path has exact vision "
                          "without centroid noise)")
    if not (timing.control_ticks == 1 and timing.vision_ticks == 1 and timing.delay_ticks == 0):
        raise Unsupported("server, control and vision periods that differ, or a processing delay")
    if filter_pole:
        raise Unsupported(f"an IIR filter (pole {filter_pole})")
    if derivative != "backward-euler" or derivative_options:
        raise Unsupported(f"the derivative estimator {derivative!r} with options "
                          f"{derivative_options!r}")
    if errors.active():
        raise Unsupported(f"modelling errors {errors.active()}")
    if record_server:
        raise Unsupported("record_server=True")
    if duration < timing.control:
        MultirateLoop(controller, task, q0, duration, timing, vision)  # its ParameterError
    ip = np.zeros(K.N_IP, dtype=np.int64)
    fp = np.zeros(K.N_FP)
    # --- controller
    if type(controller) is SlidingModeVS:
        kind = controller.inverse_option.kind
        if kind not in ("pinv", "transpose"):
            raise Unsupported(f"inverse {kind!r} (the compiled path has pinv and transpose)")
        if controller.u_plus_schedule is not None:
            raise Unsupported("an adaptive switching gain (u_plus_schedule)")
        ip[K.I_FAMILY] = K.SMC
        ip[K.I_INVERSE] = K.PINV if kind == "pinv" else K.TRANSPOSE
        fp[K.F_UPLUS], fp[K.F_LG] = controller.u_plus, controller.surface.lg_scale
    elif type(controller) is ContinuousVS:
        if controller.inverse_option.kind != "pinv":
            raise Unsupported(f"inverse {controller.inverse_option.kind!r} in a continuous law")
        ip[K.I_FAMILY], ip[K.I_INVERSE] = K.CONTINUOUS, K.PINV
        ip[K.I_ESTIMATE] = int(controller.target_motion == "estimate")
        if controller.order == "acc" and not ip[K.I_ESTIMATE]:
            MultirateLoop(controller, task, q0, duration, timing, vision)  # its ParameterError
    else:
        raise Unsupported(f"controller of type {type(controller).__name__}")
    ip[K.I_ORDER] = _ORDER[controller.order]
    ip[K.I_SURF] = _ORDER[controller.surface.order]
    fp[K.F_K1], fp[K.F_K2] = controller.surface.K1, controller.surface.K2
    fp[K.F_RCOND] = controller.inverse_option.rcond
    ip[K.I_SECOND] = int(bool(getattr(controller, "needs_second_order", False))
                         or controller.order == "jerk")
    # --- task
    robot = task.robot
    if type(robot) is not DHRobot or robot.n != 6:
        raise Unsupported("a robot other than a 6-joint DHRobot")
    mats = np.zeros((K.N_M, 4, 4))
    mats[:] = np.eye(4)
    mats[K.M_BASE], mats[K.M_TOOL] = robot.base, robot.tool
    if type(task) in (EyeInHandIBVS, EyeInHandPBVS):
        if type(task.target) is not StaticTarget:
            raise Unsupported(f"target of type {type(task.target).__name__}")
        mats[K.M_EMC], mats[K.M_FMO] = task.pbvs.eMc, task.target.fMo
        six = task.pbvs.cVe
        ip[K.I_TASK] = K.IBVS if type(task) is EyeInHandIBVS else K.PBVS_EYE_IN_HAND
    elif type(task) is EyeToHandPBVS:
        if task.eth.robot is not robot:
            raise Unsupported("an EyeToHand of another robot")
        mats[K.M_CMF], mats[K.M_EMO] = task.eth.cMf, task.eth.eMo
        six = task.eth.cVf
        ip[K.I_TASK] = K.PBVS_EYE_TO_HAND
    else:
        raise Unsupported(f"task of type {type(task).__name__}")
    mats[K.M_DCMO] = task.desired_cMo
    for name, M in (("base", robot.base), ("tool", robot.tool), ("the task's poses", mats)):
        if not np.array_equal(np.asarray(M)[..., 3, :], np.broadcast_to(
                [0.0, 0.0, 0.0, 1.0], np.asarray(M)[..., 3, :].shape)):
            raise Unsupported(f"{name}: a bottom row other than exactly [0, 0, 0, 1]")
    if ip[K.I_TASK] == K.IBVS:
        points_task, sref = np.asarray(task.points, float), np.asarray(task.s_ref, float)
    else:
        points_task, sref = np.zeros((0, 3)), np.zeros(6)
    points_vis = np.ascontiguousarray(vision.markers.points, dtype=float)
    cam = vision.camera
    fp[K.F_DT], fp[K.F_TV] = timing.server, timing.vision
    fp[K.F_MINSIG], fp[K.F_H] = min_sigma_ratio, 1e-6
    fp[K.F_ALPHA] = 1.0 if timing.axis_tau == 0.0 else 1.0 - math.exp(-timing.server
                                                                      / timing.axis_tau)
    fp[K.F_PX], fp[K.F_PY], fp[K.F_U0], fp[K.F_V0] = cam.px, cam.py, cam.u0, cam.v0
    fp[K.F_W], fp[K.F_HI] = cam.width, cam.height
    q0 = np.array(q0, dtype=float)
    qd0 = np.zeros(6) if qd0 is None else np.array(qd0, dtype=float)
    if q0.shape != (6,) or qd0.shape != (6,):
        raise Unsupported("q0 / qd0 not of 6 joints")
    qd_max = getattr(robot, "qd_max", None)
    ip[K.I_SPEED] = int(qd_max is not None)
    qdstop = np.zeros(6) if qd_max is None else speed_factor * np.asarray(qd_max, float)
    return MultirateModel(
        ip=ip, fp=fp, dh=_dh_table(robot), mats=np.ascontiguousarray(mats),
        six=np.ascontiguousarray(six, dtype=float), points_vis=points_vis,
        points_task=np.ascontiguousarray(points_task), sref=np.ascontiguousarray(sref),
        q0=q0, qd0=qd0, qdstop=qdstop, n_steps=int(round(duration / timing.server)),
        task=task, vision=vision, controller=controller, qd_max=qd_max,
        speed_factor=float(speed_factor))


def multirate_supported(*args, **kwargs) -> tuple[bool, str]:
    """``(True, "")`` when :func:`simulate_multirate_fast` can run these arguments (those of
    :func:`~smcvs.sim.multirate.simulate_multirate`), else ``(False, reason)``.

    Parameters
    ----------
    *args, **kwargs
        The arguments of :func:`~smcvs.sim.multirate.simulate_multirate` (without
        ``progress``).

    Returns
    -------
    ok : bool
        Whether the compiled path implements everything the run uses.
    reason : str
        The message of the :class:`~smcvs.sim.fast.Unsupported` raised by
        :func:`multirate_model`; empty when ``ok``.
    """
    try:
        multirate_model(*args, **kwargs)
    except Unsupported as exc:
        return False, str(exc)
    return True, ""


def _message(model, code: int, i: int, out: np.ndarray) -> str:
    """The reference loop's stop message (same wording and numbers) for a kernel status."""
    from ..errors import ParameterError
    from ..vision.markers import DetectionError
    from .vision_thread import VisionPipeline
    dt = model.fp[K.F_DT]
    t = i * dt
    reason = _REASONS[code]
    if reason == "tracking-lost":  # the reference's exception at the stop state
        cMo = model.task.poses(out[:6].copy(), t)[0]
        try:
            VisionPipeline(model.vision).observe(cMo)
            model.task.feature(cMo)
        except (DetectionError, ParameterError) as exc:
            return f"vision at t = {t:.3f} s: {exc}"
        return f"vision at t = {t:.3f} s: a dot is behind the camera or outside the image"
    if reason == "singular-configuration":
        return f"singular J_s at t = {t:.3f} s"
    if reason == "singular-jacobian":
        S = np.sort(out[12:18])[::-1]  # largest first
        return f"t = {t:.3f} s: {singular_message(S, model.fp[K.F_RCOND])}"
    if reason == "non-finite-command":
        return f"non-finite command at t = {t:.3f} s"
    if reason == "non-finite-state":
        return f"non-finite joint state at t = {t + dt:.3f} s"
    if reason == "joint-speed":
        qd, qd_stop = np.abs(out[6:12]), model.qdstop
        j = int(np.argmax(qd / qd_stop))
        return (f"t = {t + dt:.3f} s: joint {j + 1} speed {qd[j]:.3g} rad/s exceeds "
                f"{model.speed_factor:g} x its limit {model.qd_max[j]:.3g} rad/s")
    return ""


def simulate_multirate_fast(controller, task, q0, duration, timing=None, vision=None,
                            errors=None, filter_pole=0.4, progress=None, speed_factor=2.0,
                            min_sigma_ratio=1e-6, qd0=None, record_server=False,
                            derivative="backward-euler", derivative_options=None) -> SimResult:
    """:func:`smcvs.sim.multirate.simulate_multirate` on the compiled path (same arguments).

    Parameters
    ----------
    controller, task, q0, duration, timing, vision, errors, filter_pole
        As :func:`~smcvs.sim.multirate.simulate_multirate` (the task one of the three of
        :mod:`smcvs.sim.camera_tasks`, ``vision`` a :class:`~smcvs.sim.multirate.Vision`).
    speed_factor, min_sigma_ratio, progress, qd0, record_server, derivative, derivative_options
        As :func:`~smcvs.sim.multirate.simulate_multirate`.

    Returns
    -------
    SimResult
        As the reference's (one row a control step; ``extra`` with ``e_true``, ``e_raw``,
        ``sample_age``, ``q_c``, ``vision_t``, ``uv``, ``uv_true``, ``pose_error``,
        ``uv_desired``, ``frames``, ``rejected_frames``), plus ``extra['engine'] = 'fast'``.

    Raises
    ------
    Unsupported
        When the run uses something the compiled path does not implement (see
        :func:`multirate_supported`).
    """
    from ..vision.pose import REJECT_REASONS
    from .vision_thread import _project
    model = multirate_model(controller, task, q0, duration, timing, vision, errors, filter_pole,
                            speed_factor, min_sigma_ratio, qd0, record_server, derivative,
                            derivative_options)
    n, m = model.n_steps, model.sref.shape[0]
    npts = model.points_vis.shape[0]
    rec = np.empty((n, 36 + 3 * m))
    uvrec = np.empty((n, 2 * npts))
    out = np.zeros(18)
    if progress is not None:
        progress(0, n)
    start = time.perf_counter()
    code, ticks, rows, frames = K.run_one(
        model.ip, model.fp, model.dh, model.mats, model.six, model.points_vis,
        model.points_task, model.sref, model.q0, model.qd0, model.qdstop, n, rec, uvrec, out)
    wall = time.perf_counter() - start
    code, ticks, rows, frames = int(code), int(ticks), int(rows), int(frames)
    if progress is not None:
        progress(n, n)
    dt = model.fp[K.F_DT]
    R = rec[:rows]
    col = lambda a, w: np.ascontiguousarray(R[:, a:a + w])
    e = col(24, m)
    t = np.arange(rows) * dt
    target = np.broadcast_to(task.desired_pose(0.0)[:3, 3], (rows, 3)).copy()
    reason = _REASONS[code]
    res = SimResult(t=t, q=col(0, 6), qd=col(6, 6), qdd=col(12, 6), camera=col(18, 6),
                    target=target, e=e, e_dot=col(24 + m, m), phi=col(24 + 2 * m, m),
                    command=col(24 + 3 * m, 6),
                    status=STOP_REASONS[reason] if reason else "ok",
                    message=_message(model, code, ticks, out), wall_time=wall, reason=reason)
    nv = frames - (code in (K.ST_BEHIND, K.ST_OUTSIDE))  # vision rows recorded
    uv = uvrec[:nv].reshape(nv, npts, 2).copy()
    res.extra = {
        "e_true": e.copy(), "e_raw": e.copy(), "sample_age": np.zeros(rows),
        "q_c": col(30 + 3 * m, 6), "vision_t": np.arange(nv) * dt, "uv": uv,
        "uv_true": uv.copy(), "pose_error": np.zeros((nv, 2)),
        "uv_desired": _project(vision.camera, vision.markers.points, task.desired_cMo),
        "frames": frames, "rejected_frames": dict.fromkeys(REJECT_REASONS, 0),
        "engine": "fast",
    }
    return res
