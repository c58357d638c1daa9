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
  projections and the pose is the true one. ``mode='centroids'`` (the fast twin) skips the
  image but not the measurement: each dot's centroid is the area centroid of its projected disc
  (:mod:`smcvs.vision.disc_centroids`), plus the Gaussian centroid noise that the image's pixel
  noise gives the intensity centroid (its first-order covariance), and the pose is estimated
  from them as in ``'image'`` mode.
* **control** (every ``Timing.control`` = Ts): with the latest *available* vision sample the
  controller gets ``e`` low-passed by the first-order IIR filter of Sec. 11.1 vii (pole 0.4)
  and ``e'`` (``e''``) by backward Euler of the filtered signal (Sec. 7.1,
  :class:`~smcvs.control.derivatives.DerivativeEstimator`); the filter and derivatives are updated once per
  new vision sample, with the vision period as their step (equal to Ts in the paper);
  ``derivative=`` selects another estimator of :mod:`smcvs.control.estimators` instead
  (Levant's differentiator, a Kalman filter, or the model-based ``J_s q'`` from the joints at
  the capture instant, beyond the paper; the observer's ``predict=True`` carries its
  ``e``, ``e'`` from the capture to the control instant by the joints measured then, eq. O3
  of :mod:`smcvs.control.observer`, and ``q'`` is then the one measured at that instant).
  ``J_s``
  comes from the controller's own model (``task.model``, modelling errors applied as in
  :class:`~smcvs.sim.model_errors.ModelBelief`) at the current joint reading and the latest feature.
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

:func:`simulate_multirate` runs a :class:`MultirateLoop`, a
:class:`~smcvs.sim.closed_loop.ClosedLoop` whose :meth:`~MultirateLoop.step` is one server tick.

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
from ..control.estimators import make_estimator
from ..control.laws import Measurement
from ..errors import ParameterError, SingularityError
from ..spatial import jacobian_rate, thetau
from ..vision.markers import DetectionError
from ..vision.pose import REJECT_REASONS, PoseEstimationError, pose_error
from .closed_loop import STATUSES, ClosedLoop, Recorder, Stop
from .model_errors import ModelErrors
from .loop import SimResult
from .vision_thread import VISION_MODES, Vision, VisionPipeline, _project

__all__ = ["Timing", "Vision", "VisionPipeline", "MultirateLoop", "simulate_multirate",
           "MULTIRATE_STATUSES", "MAX_REJECTED_IN_A_ROW", "VISION_MODES"]

#: How a multi-rate run can end: every status of :data:`smcvs.sim.closed_loop.STATUSES`.
MULTIRATE_STATUSES = STATUSES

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


@dataclass
class _Sample:
    t: float
    feature: object
    e: np.ndarray
    q: np.ndarray
    cMo: np.ndarray
    qd: np.ndarray | None = None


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


class MultirateLoop(ClosedLoop):
    """The multi-rate closed loop, one server tick per :meth:`step` (see the module notes).

    The parameters are those of :func:`simulate_multirate`.

    Parameters
    ----------
    controller : object
        A law of :mod:`smcvs.control` (``order``, ``command(Measurement)``, ``phi``).
    task : EyeInHandPBVS, EyeInHandIBVS or EyeToHandPBVS
        See :mod:`smcvs.sim.camera_tasks`.
    q0 : array_like (n,)
        Initial joint positions.
    duration : float
        Simulated time (s).
    timing : Timing, optional
        Server / control / vision periods, delay, axis lag.
    vision : Vision
        Camera, markers and image model (required).
    errors : ModelErrors, optional
        Modelling errors of the controller's model and of the command execution.
    filter_pole : float or None
        Pole of the IIR filter on ``e``; ``None`` or 0: no filter.
    progress : callable, optional
        ``progress(k, n)`` every 500 server ticks.
    speed_factor, min_sigma_ratio : float
        The stop rules.
    qd0 : array_like (n,), optional
        Initial joint velocities.
    record_server : bool
        Also record every server tick.
    derivative : str, optional
        Estimator of ``e'`` and ``e''``: ``'backward-euler'`` (the paper's, default) or a
        name of :data:`smcvs.control.estimators.ESTIMATORS`.
    derivative_options : dict, optional
        Options of :func:`smcvs.control.estimators.make_estimator` (``L``, ``q``, ...).

    Raises
    ------
    ParameterError
        As :func:`simulate_multirate`.
    """

    def __init__(self, controller, task, q0, duration: float, timing: Timing | None = None,
                 vision: Vision | None = None, errors: ModelErrors | None = None,
                 filter_pole: float | None = 0.4, progress=None, speed_factor: float = 2.0,
                 min_sigma_ratio: float = 1e-6, qd0=None, record_server: bool = False,
                 derivative: str = "backward-euler", derivative_options: dict | None = None):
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
        self.order = choice("controller order", getattr(controller, "order", None),
                            ("vel", "acc", "jerk"))
        self.controller, self.task, self.timing, self.vision = controller, task, timing, vision
        self.jacobian = task.model(errors)
        self.lowlevel = errors.lowlevel()
        self.pipe = VisionPipeline(vision)
        self.dt = dt = timing.server
        self.nc, self.nv, self.nd = timing.control_ticks, timing.vision_ticks, timing.delay_ticks
        self.alpha = 1.0 if timing.axis_tau == 0.0 else 1.0 - math.exp(-dt / timing.axis_tau)
        n_srv = int(round(duration / dt))
        super().__init__(n_srv, progress)
        self.speed_factor, self.min_sigma_ratio = speed_factor, min_sigma_ratio
        self.qd_max = qd_max = getattr(task.robot, "qd_max", None)
        self.qd_stop = None if qd_max is None else speed_factor * qd_max

        self.q = q = np.array(q0, dtype=float)
        self.n = n = q.shape[0]
        self.qd = np.zeros(n) if qd0 is None else as_vector("qd0", qd0, n).copy()
        self.qdd = np.zeros(n)
        self.q_c, self.qd_c, self.qdd_c = q.copy(), self.qd.copy(), np.zeros(n)
        self.u = np.zeros(n)
        self.derivative = derivative
        if derivative == "backward-euler" and not derivative_options:
            self.est_e = DerivativeEstimator(timing.vision, filter_pole)  # the paper's path
        else:
            self.est_e = make_estimator(derivative, timing.vision, filter_pole,
                                        **(derivative_options or {}))
        self.est_q = DerivativeEstimator(timing.vision, filter_pole)
        self.predict = derivative == "observer" and self.est_e.predict_to_control
        self.pending: deque = deque()
        self.latest = None
        self.filt = None  # (e_f, e_d, e_dd, q_d, q_dd) of the latest sample
        self.second = bool(getattr(controller, "needs_second_order", False)) or self.order == "jerk"
        self.feedforward = getattr(controller, "target_motion", None) == "given"
        if self.feedforward and self.second:
            raise ParameterError("target_motion", "given", "the feed-forward of the target motion "
                                 "is implemented for continuous-vel only (eq. 43)")
        m = task.m
        self.control_rec = Recorder(-(-n_srv // self.nc), {
            "t": (), "q": n, "qd": n, "qdd": n, "camera": 6, "target": 3, "e": m, "e_dot": m,
            "phi": m, "command": n, "e_true": m, "e_raw": m, "sample_age": (), "q_c": n})
        self.vision_rec = Recorder(-(-n_srv // self.nv), {"t": (), "uv": (4, 2),
                                                          "uv_true": (4, 2), "pose_error": 2})
        self.server_rec = Recorder(n_srv, {"t": (), "u": n, "q_c": n, "q": n}) \
            if record_server else None
        self._cMo_true = self._f_moving = self._e_meas = None
        self.rejected = dict.fromkeys(REJECT_REASONS, 0)  # frames without a pose, by reason
        self._in_a_row = 0

    @property
    def counters(self) -> dict:
        """``steps`` (server ticks), ``control`` (control steps with a measurement) and
        ``vision`` (images processed)."""
        return {"steps": self.k, "control": self.control_rec.n, "vision": self.pipe.frames}

    def _step(self, i: int) -> Stop | None:
        t = i * self.dt
        task, vision = self.task, self.vision
        # --- vision thread: capture and process (result available nd ticks later)
        is_v = i % self.nv == 0
        is_c = i % self.nc == 0
        if is_v or is_c:
            self._cMo_true, self._f_moving = task.poses(self.q, t)
        if is_v:
            stop = self._capture(i, t)
            if stop is not None:
                return stop
        while self.pending and self.pending[0][0] <= i:
            self.latest = latest = self.pending.popleft()[1]
            if self.derivative == "backward-euler":
                ef, ed, edd = self.est_e.update(latest.e)
            elif self.derivative == "model":  # J_s q' at the capture instant (eq. 2)
                ef, ed, edd = self.est_e.update(latest.e, latest.t,
                                                J=self.jacobian(latest.q, latest.feature),
                                                q_dot=latest.qd)
            elif self.derivative == "observer":  # J_s dq between the captures (eq. O1)
                ef, ed, edd = self.est_e.update(latest.e, latest.t,
                                                J=self.jacobian(latest.q, latest.feature),
                                                q=latest.q, q_dot=latest.qd)
            else:
                ef, ed, edd = self.est_e.update(latest.e, latest.t)
            _, qdf, qddf = self.est_q.update(latest.q)
            self.filt = (ef, ed, edd, qdf, qddf)
        # --- control thread
        if is_c and self.latest is not None:
            stop = self._control(t, is_v)
            if stop is not None:
                return stop
        return self._serve(t)

    def _capture(self, i: int, t: float) -> Stop | None:
        """The vision thread at a capture instant: image, dots, pose, feature."""
        task, vision, cMo_true = self.task, self.vision, self._cMo_true
        try:
            uv, cMo_est = self.pipe.observe(cMo_true)
            feat = task.feature(cMo_est, uv if vision.mode != "exact" else None, vision.camera)
        except PoseEstimationError as exc:  # rejected and counted; the control keeps its sample
            self.rejected[exc.reason] += 1
            self._in_a_row += 1
            if self._in_a_row > MAX_REJECTED_IN_A_ROW:
                return Stop("tracking-lost", f"vision at t = {t:.3f} s: {self._in_a_row} frames "
                                             f"in a row without a pose: {exc}")
            return None
        except (DetectionError, ParameterError) as exc:
            return Stop("tracking-lost", f"vision at t = {t:.3f} s: {exc}")
        self._in_a_row = 0
        self._e_meas = task.error(feat)
        self.pending.append((i + self.nd, _Sample(t, feat, self._e_meas, self.q.copy(), cMo_est,
                                                  self.qd.copy())))
        if vision.mode != "exact" or vision.centroid_noise > 0.0:
            self.vision_rec.append(t=t, uv=uv,
                                   uv_true=_project(vision.camera, vision.markers.points, cMo_true),
                                   pose_error=pose_error(cMo_est, cMo_true, check=False))
        else:
            self.vision_rec.append(t=t, uv=uv, uv_true=uv, pose_error=(0.0, 0.0))
        return None

    def _control(self, t: float, is_v: bool) -> Stop | None:
        """The control thread: the controller's ``J_s``, the measurement, the command."""
        task, latest, q = self.task, self.latest, self.q
        try:
            J = self.jacobian(q, latest.feature)
            sv = np.linalg.svd(J, compute_uv=False)
            if not np.all(np.isfinite(sv)) or sv[-1] < self.min_sigma_ratio * sv[0]:
                return Stop("singular-configuration", f"singular J_s at t = {t:.3f} s")
            ef, ed, edd, qdf, qddf = self.filt
            if self.predict:  # eq. O3: the observer's e, e' carried to now by the joints
                ef, ed, edd = self.est_e.predict(t, J, q, self.qd)
                qdf = self.qd
            second = self.second
            # the controller's J_s' q' (eq. 46): its J_s along q', the feature (L_s) frozen
            jdq = jacobian_rate(lambda x: self.jacobian(x, latest.feature), q, qdf) \
                if second else None
            de_dt = task.target_rate(latest.cMo, t) if self.feedforward else None
            m = Measurement(e=ef, J=J, e_dot=ed, e_ddot=edd if second else None,
                            q_dot=qdf, q_ddot=qddf if second else None, Jdot_qdot=jdq,
                            de_dt=de_dt)
            u_new = self.controller.command(m)
            phi = self.controller.phi(m)
        except SingularityError as exc:
            return Stop("singular-jacobian", f"t = {t:.3f} s: {exc}")
        if not np.all(np.isfinite(u_new)):
            return Stop("non-finite-command", f"non-finite command at t = {t:.3f} s")
        lowlevel = self.lowlevel
        self.u = np.asarray(u_new if lowlevel is None else lowlevel(u_new), dtype=float)
        fm, vision = self._f_moving, self.vision
        exact_now = (vision.mode == "exact" and vision.centroid_noise == 0.0 and is_v
                     and self.nd == 0)
        self.control_rec.append(
            t=t, q=q.copy(), qd=self.qd.copy(), qdd=self.qdd.copy(),
            camera=np.concatenate((fm[:3, 3], thetau(fm[:3, :3]))),
            target=task.desired_pose(t)[:3, 3], e=ef, e_dot=ed, phi=phi,
            command=np.asarray(u_new, dtype=float),
            e_true=self._e_meas if exact_now else task.error(task.feature(self._cMo_true)),
            e_raw=latest.e, sample_age=t - latest.t, q_c=self.q_c.copy())
        return None

    def _serve(self, t: float) -> Stop | None:
        """The server thread: integrate the held command; the axes follow."""
        dt, q, qd = self.dt, self.q, self.qd
        self.q_c, self.qd_c, self.qdd_c = _integrate(self.order, self.u, self.q_c, self.qd_c,
                                                     self.qdd_c, dt)
        q_new = q + self.alpha * (self.q_c - q)
        qd_new = (q_new - q) / dt
        self.qdd = (qd_new - qd) / dt
        self.q, self.qd = q, qd = q_new, qd_new
        if self.server_rec is not None:
            self.server_rec.append(t=t, u=self.u, q_c=self.q_c, q=q)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            return Stop("non-finite-state", f"non-finite joint state at t = {t + dt:.3f} s")
        qd_stop = self.qd_stop
        if qd_stop is not None and np.any(np.abs(qd) > qd_stop):
            j = int(np.argmax(np.abs(qd) / qd_stop))
            return Stop("joint-speed", f"t = {t + dt:.3f} s: joint {j + 1} speed "
                                       f"{abs(qd[j]):.3g} rad/s exceeds {self.speed_factor:g} "
                                       f"x its limit {self.qd_max[j]:.3g} rad/s")
        return None

    def run(self) -> SimResult:
        """Step until the run ends, then return :meth:`result`.

        The server ticks between two events (a capture, a release of a vision sample, a
        control step) only integrate the held command: they are taken as one batch
        (:meth:`_serve_many`) that gives the same floats as one :meth:`step` a tick. A tick that
        would stop the run is left to :meth:`step`, which reports it as usual. With
        ``record_server`` every tick is stepped.

        Returns
        -------
        SimResult
            As :meth:`result`.
        """
        if self.server_rec is not None:
            return super().run()
        start = time.perf_counter()
        while self.status == "running":
            i = self.k
            nxt = min(-(-i // self.nv) * self.nv, -(-i // self.nc) * self.nc, self.n_steps)
            if self.pending:
                nxt = min(nxt, self.pending[0][0])
            if nxt - i > 1 and self._serve_many(i, nxt - i):
                continue
            self.step()
        self.wall_time = time.perf_counter() - start
        return self.result()

    def _serve_many(self, i0: int, n: int) -> bool:
        """``n`` event-free server ticks from tick ``i0``, as ``n`` calls of :meth:`_serve`.

        The commanded chain is a running sum of a held command (``numpy.add.accumulate`` adds
        in the loop's order), the axes' lag a short loop, the rates differences: the same
        floating-point operations as the tick-by-tick loop. Returns False (after committing
        the ticks before it) when a tick would stop the run (non-finite state or a joint
        speed beyond the stop), so that :meth:`step` takes that tick and reports the stop."""
        dt, u, nj = self.dt, self.u, self.n
        du = np.broadcast_to(dt * u, (n, nj))
        if self.order == "vel":
            qd_c = np.broadcast_to(u, (n, nj))
        elif self.order == "acc":
            qd_c = np.add.accumulate(np.vstack((self.qd_c, du)), axis=0)[1:]
        else:
            qdd_c = np.add.accumulate(np.vstack((self.qdd_c, du)), axis=0)[1:]
            qd_c = np.add.accumulate(np.vstack((self.qd_c, dt * qdd_c)), axis=0)[1:]
        q_c = np.add.accumulate(np.vstack((self.q_c, dt * qd_c)), axis=0)[1:]
        Q = np.empty((n + 1, nj))
        Q[0] = self.q
        alpha = self.alpha
        for k in range(n):
            Q[k + 1] = Q[k] + alpha * (q_c[k] - Q[k])
        QD = np.empty((n + 1, nj))
        QD[0] = self.qd
        QD[1:] = (Q[1:] - Q[:-1]) / dt
        bad = ~(np.isfinite(Q[1:]).all(axis=1) & np.isfinite(QD[1:]).all(axis=1))
        if self.qd_stop is not None:
            bad |= (np.abs(QD[1:]) > self.qd_stop).any(axis=1)
        m = int(np.argmax(bad)) if bad.any() else n  # ticks committed
        if m:
            last = m - 1
            self.q, self.qd = Q[m].copy(), QD[m].copy()
            self.qdd = (QD[m] - QD[m - 1]) / dt
            self.q_c, self.qd_c = q_c[last].copy(), np.array(qd_c[last])
            if self.order == "acc":
                self.qdd_c = u.copy()
            elif self.order == "jerk":
                self.qdd_c = qdd_c[last].copy()
            if self._progress is not None:
                for k in range(i0 + (-i0 % self._every), i0 + m, self._every):
                    self._progress(k, self.n_steps)
            self.k += m
            if self.k >= self.n_steps:
                self.status = "ok"
        return m == n

    def result(self) -> SimResult:
        """The recorded run (see the module notes for ``extra``).

        Returns
        -------
        SimResult
            One row per control step with a measurement.
        """
        rows, vis, vision = self.control_rec.truncated(), self.vision_rec.truncated(), self.vision
        res = SimResult(t=rows["t"], q=rows["q"], qd=rows["qd"], qdd=rows["qdd"],
                        camera=rows["camera"], target=rows["target"], e=rows["e"],
                        e_dot=rows["e_dot"], phi=rows["phi"], command=rows["command"],
                        status=self.status, message=self.message, wall_time=self.wall_time,
                        reason=self.reason)
        res.extra = {
            "e_true": rows["e_true"], "e_raw": rows["e_raw"], "sample_age": rows["sample_age"],
            "q_c": rows["q_c"], "vision_t": vis["t"], "uv": vis["uv"], "uv_true": vis["uv_true"],
            "pose_error": vis["pose_error"],
            "uv_desired": _project(vision.camera, vision.markers.points, self.task.desired_cMo),
            "frames": self.pipe.frames,
            "rejected_frames": dict(self.rejected),
        }
        if self.server_rec is not None:
            srv = self.server_rec.truncated()
            res.extra.update({"server_t": srv["t"], "server_u": srv["u"],
                              "server_q_c": srv["q_c"], "server_q": srv["q"]})
        return res


def simulate_multirate(controller, task, q0, duration: float, timing: Timing | None = None,
                       vision: Vision | None = None, errors: ModelErrors | None = None,
                       filter_pole: float | None = 0.4, progress=None,
                       speed_factor: float = 2.0, min_sigma_ratio: float = 1e-6,
                       qd0=None, record_server: bool = False,
                       derivative: str = "backward-euler",
                       derivative_options: dict | None = None) -> SimResult:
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
    derivative : str, optional
        Estimator of ``e'`` (``e''``): ``'backward-euler'`` (Sec. 7.1, the default, the
        paper's numbers), ``'levant'``, ``'kalman'``, ``'model'`` or ``'observer'``
        (:mod:`smcvs.control.estimators`).
    derivative_options : dict, optional
        Options of :func:`smcvs.control.estimators.make_estimator`.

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
    return MultirateLoop(controller, task, q0, duration, timing, vision, errors, filter_pole,
                         progress, speed_factor, min_sigma_ratio, qd0, record_server,
                         derivative, derivative_options).run()
