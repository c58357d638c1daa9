"""The servo runner: the external PC's side of the RSI link (paper Sec. 11).

Three periodic threads, as in the paper, from highest to lowest priority:

* **server** (every RSI cycle, 4 ms): receives the controller's datagram, double-integrates the
  latest commanded joint acceleration into the commanded joint position
  (:class:`~smcvs.rsi.safety.CommandIntegrator`), and answers at once with the correction. It
  never waits for the other threads: they exchange immutable snapshots by reference.
* **control** (every ``Ts``, 100 ms in the paper): calls the controller's
  ``step(q, qd, t, measurement)`` and publishes its joint accelerations.
* **vision** (every vision period): calls the pose source's ``measure(q, t)``.

Safety: on the first valid datagram the runner adopts the robot's measured position (and, if
the scenario says where the robot must start, refuses to start elsewhere); it holds (brakes
to rest and keeps the position) whenever the control or vision values are stale, the
controller fails or returns NaN, or a robot datagram is implausible; it enforces joint limits
and a maximum correction per cycle; it answers only the robot that started the session,
only with increasing IPOCs; it stops cleanly (brake, then ``Stop`` if configured) on a stop
request, Ctrl-C, or the end of the run.

The hook for controllers and scenarios is :class:`ServoSetup`.
"""

from __future__ import annotations

import logging
import signal
import socket
import threading
import time
from collections import Counter, deque
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Protocol

import numpy as np

from .._validate import as_vector, choice, positive
from ..errors import ParameterError
from ..robot.kuka import QD_MAX_DEG, QLIM_DEG
from ._udp import check_address, open_udp, recv_stamped
from .config import RsiConfig
from .messages import AXES, RsiCodec, RsiMessageError
from .safety import CommandIntegrator, SafetyLimits
from .timing import LatencyStats, Periodic, fast_thread_switching, frozen_gc, try_realtime_priority

__all__ = ["ServoController", "PoseSource", "ServoSetup", "RunnerOptions", "ServoCore",
           "ServoRunner", "RunReport", "Snapshot"]

log = logging.getLogger("smcvs.rsi")


class ServoController(Protocol):
    """What the control thread calls (the hook for the paper's controllers).

    ``reset`` is optional. ``step`` returns the commanded joint accelerations (rad/s^2, six).
    Any object with these methods will do (structural typing); nothing derives from this class.

    Parameters
    ----------
    *args, **kwargs
        Not used: a :class:`typing.Protocol` is never instantiated, it only describes the
        methods the runner calls.
    """

    def reset(self, q0: np.ndarray, t0: float) -> None:
        """Called once by the control thread when the session starts (optional method).

        Parameters
        ----------
        q0 : ndarray (6,)
            The start position the runner adopted: the robot's measured axis positions
            (``AIPos``, rad) of the first valid datagram.
        t0 : float
            Time of that position on the runner's clock (s since the first datagram, about 0).
        """
        ...

    def step(self, q: np.ndarray, qd: np.ndarray, t: float, measurement: Any) -> np.ndarray:
        """One control step, every ``ServoSetup.control_period`` (``Ts``).

        Parameters
        ----------
        q : ndarray (6,)
            The robot's latest measured axis positions (``AIPos``, rad).
        qd : ndarray (6,)
            The commanded joint velocities of the runner's integrator (rad/s): the state the
            commanded accelerations are integrated from (the measured velocity is not sent by
            the controller).
        t : float
            Time since the first datagram (s, monotonic clock) of the latest snapshot.
        measurement : object
            The latest fresh value of the pose source (e.g. ``cMo``), or None when the setup
            has no pose source.

        Returns
        -------
        ndarray (6,)
            The commanded joint accelerations (rad/s^2), held until the next step. A
            non-finite or mis-shaped result, or an exception, makes the runner hold.
        """
        ...


class PoseSource(Protocol):
    """What the vision thread calls: a measurement (e.g. ``cMo``) or None when nothing is seen.

    A plain callable ``f(q, t)`` is accepted in its place (see :class:`ServoSetup`).

    Parameters
    ----------
    *args, **kwargs
        Not used: a :class:`typing.Protocol` is never instantiated, it only describes the
        method the runner calls.
    """

    def measure(self, q: np.ndarray, t: float) -> Any:
        """One vision sample, every ``ServoSetup.vision_period``.

        Parameters
        ----------
        q : ndarray (6,)
            The robot's latest measured axis positions (``AIPos``, rad), e.g. to render or
            to transform a camera image for a simulated target.
        t : float
            Time since the first datagram (s) of the latest snapshot.

        Returns
        -------
        object or None
            The measurement handed to ``ServoController.step`` (e.g. the pose ``cMo`` of the
            object in the camera frame), or None when nothing is seen: the previous sample
            then ages and the runner holds once it is stale. An exception counts as a
            ``vision_error``.
        """
        ...


@dataclass
class ServoSetup:
    """Everything a scenario gives the runner.

    Parameters
    ----------
    controller : ServoController
        ``step(q, qd, t, measurement) -> qdd`` with ``q`` the robot's measured joint positions
        (rad, from ``AIPos``), ``qd`` the commanded joint velocities of the runner's integrator
        (rad/s), ``t`` the time since the first datagram (s) and ``measurement`` the latest
        fresh value of the pose source (None without one). Optional ``reset(q0, t0)`` is
        called once with the adopted start position.
    pose_source : PoseSource or callable, optional
        ``measure(q, t)`` (or a plain callable ``f(q, t)``) run by the vision thread.
    control_period : float
        ``Ts`` (s), the period of the control thread: 0.1 s in the paper's experiments
        (Sec. 11), the default.
    vision_period : float
        Period of the vision thread (s); default 0.1.
    q_start : array_like (6,), optional
        Where the scenario expects the robot to start (rad); the runner refuses to start when
        the measured position is farther than ``start_tolerance`` on any joint.
    start_tolerance : float
        Largest accepted distance of each measured joint from ``q_start`` (rad); default
        2 deg.
    task_error : callable, optional
        ``task_error(q) -> e`` for reporting the final error (not used for control).
    name : str
        Label of the setup (scenario and controller) printed by ``smcvs servo``; default
        empty.

    Raises
    ------
    ParameterError
        If ``controller`` has no ``step`` method, ``pose_source`` is neither callable nor has
        ``measure``, a period or ``start_tolerance`` is not positive, or ``q_start`` does not
        have 6 entries.
    """

    controller: Any
    pose_source: Any = None
    control_period: float = 0.1
    vision_period: float = 0.1
    q_start: Any = None
    start_tolerance: float = float(np.deg2rad(2.0))
    task_error: Callable | None = None
    name: str = ""

    def __post_init__(self):
        if not callable(getattr(self.controller, "step", None)):
            raise ParameterError("controller", self.controller, "must have a step(q, qd, t, measurement) method")
        src = self.pose_source
        if src is not None and not callable(getattr(src, "measure", None)):
            if not callable(src):
                raise ParameterError("pose_source", src, "must have measure(q, t) or be callable")
        self.control_period = positive("control_period", self.control_period)
        self.vision_period = positive("vision_period", self.vision_period)
        if self.q_start is not None:
            self.q_start = as_vector("q_start", self.q_start, 6)
        self.start_tolerance = positive("start_tolerance", self.start_tolerance)


@dataclass(frozen=True)
class RunnerOptions:
    """Settings of the runner (defaults match a KR C4 at 4 ms).

    Parameters
    ----------
    cycle : float
        RSI cycle (s), used to integrate (one datagram = one cycle); 0.004 on a KR C4 (the
        controller's ``RSI_ON`` with the 4 ms IPO cycle).
    correction_mode : {"absolute", "relative"}
        As started on the controller by ``RSI_ON(#ABSOLUTE)`` / ``RSI_ON(#RELATIVE)``:
        absolute corrections are offsets from the start position (``ASPos`` of the first
        datagram, else ``AIPos``), relative ones are increments per cycle.
    limits : SafetyLimits
        Joint range, maximum correction per cycle, accepted acceleration and braking
        deceleration of the command; default :meth:`SafetyLimits.kr6r900() <smcvs.rsi.safety.SafetyLimits.kr6r900>`.
    stale_after : float, optional
        Age (s) after which the control thread's last command is stale and the runner holds;
        default 3 control periods.
    vision_stale_after : float, optional
        Age (s) after which the last vision sample is stale (the control thread then holds
        instead of calling the controller); default 3 vision periods.
    late_after : float, optional
        Reply latency (s, from the datagram's arrival to the reply's send) counted as late in
        the report; default one cycle.
    idle_timeout : float
        Once started, stop when the robot is silent this long (s).
    wait_timeout : float, optional
        Give up waiting for the first datagram after this long (s); None waits forever.
    max_cycles : int, optional
        Stop (cleanly) after this many answered cycles.
    duration : float, optional
        Stop (cleanly) after this long since the first datagram (s).
    stop_cycles : int
        Cycles answered at rest (with ``Stop`` set, if configured) before the runner quits.
    max_ipoc_jump : int
        Largest accepted IPOC increase between two datagrams.
    realtime : bool
        Try SCHED_FIFO priorities 80/70/60 for server/control/vision.
    extra : dict
        Values for other configured RECEIVE elements (by ``"Elem"`` or ``"Elem.Attr"``), in
        wire units, sent unchanged in every reply; default none (0).
    decimals : int
        Digits after the decimal point of the corrections on the wire (default 8: 1e-8 deg);
        relative increments are rounded to them before being summed, so that the sum the
        controller applies is exact.
    axis_element : str, optional
        The RECEIVE group carrying the axis corrections, when several have attributes A1..A6.
    """

    cycle: float = 0.004
    correction_mode: str = "absolute"
    limits: SafetyLimits = field(default_factory=SafetyLimits.kr6r900)
    stale_after: float | None = None
    vision_stale_after: float | None = None
    late_after: float | None = None
    idle_timeout: float = 1.0
    wait_timeout: float | None = None
    max_cycles: int | None = None
    duration: float | None = None
    stop_cycles: int = 25
    max_ipoc_jump: int = 1_000_000
    realtime: bool = False
    extra: dict = field(default_factory=dict)
    decimals: int = 8
    axis_element: str | None = None

    def __post_init__(self):
        positive("cycle", self.cycle)
        choice("correction_mode", self.correction_mode, ("absolute", "relative"))
        for name in ("stale_after", "vision_stale_after", "late_after", "wait_timeout", "duration"):
            if getattr(self, name) is not None:
                positive(name, getattr(self, name))
        positive("idle_timeout", self.idle_timeout)
        if self.max_cycles is not None and (not isinstance(self.max_cycles, int) or self.max_cycles < 1):
            raise ParameterError("max_cycles", self.max_cycles, "must be an integer >= 1")
        if not isinstance(self.stop_cycles, int) or self.stop_cycles < 1:
            raise ParameterError("stop_cycles", self.stop_cycles, "must be an integer >= 1")
        if not isinstance(self.limits, SafetyLimits):
            raise ParameterError("limits", self.limits, "must be a SafetyLimits")


@dataclass(frozen=True)
class Snapshot:
    """What the server publishes each cycle for the other threads (never mutated).

    Parameters
    ----------
    t : float
        Time of the datagram since the session's first one (s, monotonic clock).
    q : ndarray (6,)
        The robot's measured axis positions (``AIPos``, rad).
    q_command : ndarray (6,)
        The commanded axis positions the reply sent (rad), from the integrator.
    qd_command : ndarray (6,)
        The integrator's commanded joint velocities (rad/s).
    ipoc : int
        IPOC of the datagram answered.
    """

    t: float
    q: np.ndarray
    q_command: np.ndarray
    qd_command: np.ndarray
    ipoc: int


@dataclass(frozen=True)
class _Accel:
    qdd: np.ndarray
    stamp: float


@dataclass(frozen=True)
class _Sample:
    value: Any
    stamp: float


class _Anomalies:
    """Counts anomalies and logs the 1st, 10th, 100th, ... of each kind (bounded logging)."""

    def __init__(self):
        self.counts = Counter()

    def note(self, kind: str, detail: str = "", level=logging.WARNING):
        self.counts[kind] += 1
        n = self.counts[kind]
        if n & (n - 1) == 0 and (n == 1 or n >= 8):  # 1, 8, 16, 32, ...
            log.log(level, "%s (%d so far): %s", kind, n, detail[:200])


class ServoCore:
    """The server thread's logic for one datagram, without sockets (tested directly).

    Parameters
    ----------
    codec : RsiCodec
        Codec of the link's configuration; it must receive an axis-correction group A1..A6,
        send ``DEF_AIPos``, and not be ``ONLYSEND``.
    options : RunnerOptions
        Cycle, correction mode, safety limits, stop rules.
    control_period : float
        ``Ts`` of the control thread (s): sets the default staleness of its commands
        (3 periods).
    q_start, start_tolerance : optional
        See :class:`ServoSetup`.

    Attributes
    ----------
    accel : object or None
        The control thread's latest command: joint accelerations (rad/s^2) with the monotonic
        time they were computed; None before the first.
    hold_request : str or None
        Set by the control thread to make the server hold at once (the reason, e.g. a
        controller error), None to resume.
    snapshot : Snapshot or None
        The latest :class:`~smcvs.rsi.runner.Snapshot` the server published; None before the session starts.

    Raises
    ------
    ParameterError
        If the configuration cannot drive the arm (see ``codec``).
    """

    def __init__(self, codec: RsiCodec, options: RunnerOptions, control_period: float = 0.1,
                 q_start=None, start_tolerance: float = float(np.deg2rad(2.0))):
        if codec.axis_element is None:
            raise ParameterError("rsi_config", codec.config.source,
                                 "RECEIVE needs an axis-correction group A1..A6 (e.g. AKorr.A1..A6)")
        aipos = codec.config.send_element("AIPos")
        if aipos is None or aipos.attributes != AXES or any(f.type != "DOUBLE" for f in aipos.fields):
            raise ParameterError("rsi_config", codec.config.source,
                                 "SEND needs DEF_AIPos (AIPos A1..A6, DOUBLE)")
        if codec.config.onlysend:
            raise ParameterError("rsi_config", codec.config.source,
                                 "ONLYSEND is TRUE: the controller takes no corrections")
        self.codec = codec
        self.options = options
        self.integrator = CommandIntegrator(options.limits, options.cycle)
        self.stale_after = options.stale_after or 3.0 * control_period
        self.q_start = q_start
        self.start_tolerance = start_tolerance
        self.anomalies = _Anomalies()
        self.started = threading.Event()
        self.stop_requested = threading.Event()
        self.accel: _Accel | None = None
        self.hold_request: str | None = None
        self.snapshot: Snapshot | None = None
        self.finished = False
        self.finish_reason = ""
        self.peer = None
        self.last_ipoc: int | None = None
        self.t0 = None
        self.cycles = 0
        self.received = 0
        self.holding: str | None = None
        self.holds: list[tuple[float, str]] = []
        self.stop_sent = 0
        self._ref_deg = np.zeros(6)
        self._sent_deg = np.zeros(6)
        self._last_corr = np.zeros(6)
        self._q_prev = None
        self._delay_prev = None
        self._recent = deque(maxlen=16)  # last relative increments sent (deg)
        tol = np.deg2rad(5.0)
        lo, hi = np.deg2rad(QLIM_DEG)
        self._q_ok = (np.minimum(lo, options.limits.q_min) - tol, np.maximum(hi, options.limits.q_max) + tol)
        # A measured joint cannot move faster than 1.5x its rated speed between two datagrams.
        self._q_jump = 1.5 * np.deg2rad(QD_MAX_DEG) * options.cycle + np.deg2rad(0.01)

    # ------------------------------------------------------------------ public
    def request_stop(self, reason: str = "stop requested") -> None:
        """Brake to rest, then stop (thread-safe).

        The server keeps answering while it brakes, then answers ``options.stop_cycles`` more
        cycles at rest (with ``Stop`` set, if configured) before it finishes. Later requests
        are ignored.

        Parameters
        ----------
        reason : str
            The stop reason of the report, unless one was already set.
        """
        if not self.stop_requested.is_set():
            self.finish_reason = self.finish_reason or reason
            self.stop_requested.set()

    def handle(self, data: bytes, addr, now: float) -> bytes | None:
        """Process one received datagram at monotonic time ``now``; return the reply or None.

        The first valid datagram starts the session: the sender becomes the peer, the measured
        position is adopted (and checked against ``q_start``). Every later valid one advances
        the integrator by one cycle and is answered with the correction.

        Parameters
        ----------
        data : bytes
            The UDP payload received.
        addr : tuple
            The sender's ``(host, port)``; datagrams from another sender than the session's
            peer are ignored.
        now : float
            Arrival time on the monotonic clock (s, ``time.monotonic()``).

        Returns
        -------
        bytes or None
            The ``<Sen>`` reply to send back at once, or None when the datagram is not
            answered: malformed, foreign sender, IPOC not increasing or jumping by more than
            ``max_ipoc_jump``, implausible before the start, robot not at the start position,
            or session finished.
        """
        self.received += 1
        if self.finished:
            return None
        try:
            state = self.codec.parse_state(data)
        except RsiMessageError as exc:
            self.anomalies.note(exc.kind, exc.detail)
            return None
        if self.peer is not None and addr != self.peer:
            self.anomalies.note("foreign_sender", f"datagram from {addr}, session is with {self.peer}")
            return None
        if self.last_ipoc is not None:
            if state.ipoc <= self.last_ipoc:
                self.anomalies.note("stale_ipoc", f"IPOC {state.ipoc} after {self.last_ipoc}")
                return None
            if state.ipoc - self.last_ipoc > self.options.max_ipoc_jump:
                self.anomalies.note("bad_ipoc", f"IPOC jumps from {self.last_ipoc} to {state.ipoc}")
                return None
        if state.unexpected:
            self.anomalies.note("unexpected_element", f"ignored: {list(state.unexpected)[:8]}", logging.INFO)
        q = state.q
        plausible = bool(np.all(q >= self._q_ok[0]) and np.all(q <= self._q_ok[1]))
        if plausible and self._q_prev is not None and np.any(np.abs(q - self._q_prev) > self._q_jump):
            plausible = False
        if not plausible:
            self.anomalies.note("out_of_range", f"implausible AIPos {np.round(np.rad2deg(q), 3).tolist()} deg")
            if not self.started.is_set():
                return None
        if not self.started.is_set() and not self._start(state, addr, now):
            return None
        self.last_ipoc = state.ipoc
        if plausible:
            self._q_prev = q
        return self._answer(state, now, plausible)

    # ------------------------------------------------------------------ internals
    def _start(self, state, addr, now) -> bool:
        q = state.q
        if self.q_start is not None and np.any(np.abs(q - self.q_start) > self.start_tolerance):
            self.anomalies.note("start_mismatch", "robot at "
                                f"{np.round(np.rad2deg(q), 2).tolist()} deg, scenario starts at "
                                f"{np.round(np.rad2deg(self.q_start), 2).tolist()} deg", logging.ERROR)
            self.finished = True
            self.finish_reason = "robot is not at the scenario's start position"
            return False
        raw = state.values
        aspos = raw.get("ASPos")
        ref = aspos if isinstance(aspos, dict) and all(a in aspos for a in AXES) else raw["AIPos"]
        self._ref_deg = np.array([ref[a] for a in AXES], dtype=float)
        self._sent_deg = np.zeros(6)
        self._delay_prev = state.delay
        self.integrator.reset(q)
        self.peer = addr
        self.t0 = now
        self.snapshot = Snapshot(0.0, q.copy(), q.copy(), np.zeros(6), state.ipoc)
        log.info("robot connected from %s:%s; adopted q = %s deg", addr[0] if addr else "?",
                 addr[1] if addr else "?", np.round(np.rad2deg(q), 4).tolist())
        self.started.set()
        return True

    def _hold_reason(self, now: float, plausible: bool) -> str | None:
        if self.stop_requested.is_set():
            return "stop requested"
        if not plausible:
            return "implausible robot datagram"
        request = self.hold_request
        if request:
            return request
        cmd = self.accel
        if cmd is None:
            return "waiting for the first control command"
        if now - cmd.stamp > self.stale_after:
            return "control stale"
        return None

    def _answer(self, state, now: float, plausible: bool) -> bytes:
        t = now - self.t0
        opts = self.options
        if not self.stop_requested.is_set():
            if opts.max_cycles is not None and self.cycles >= opts.max_cycles:
                self.request_stop("max_cycles reached")
            elif opts.duration is not None and t >= opts.duration:
                self.request_stop("duration reached")
        reason = self._hold_reason(now, plausible)
        if reason != self.holding:
            if reason:
                level = logging.INFO if reason.startswith(("waiting", "stop")) else logging.WARNING
                log.log(level, "holding position: %s (t = %.3f s)", reason, t)
            elif self.holding:
                log.info("resuming after hold (%s), t = %.3f s", self.holding, t)
            self.holding = reason
            self.holds.append((round(t, 4), reason or "resumed"))
        # The controller's Delay counter tells when our last reply missed its cycle: the arm
        # then held the previous correction, so this cycle repeats the missed command instead
        # of advancing (the arm's step per cycle stays within max_step).
        delay = state.delay
        lost = 0 if delay is None or self._delay_prev is None else max(0, delay - self._delay_prev)
        self._delay_prev = delay if delay is not None else self._delay_prev
        if lost:
            self.anomalies.note("lost_reply", f"the controller counted {lost} more late replies "
                                f"(Delay = {delay})", logging.INFO)
            if opts.correction_mode == "relative":
                for _ in range(min(lost, len(self._recent))):
                    self._sent_deg = self._sent_deg - self._recent.pop()
            q_c = self.integrator.q
        else:
            cmd = self.accel
            qdd = None if reason or cmd is None else cmd.qdd
            q_c = self.integrator.step(qdd, hold=reason is not None)

        q_c_deg = np.rad2deg(q_c)
        if opts.correction_mode == "absolute":
            corr = q_c_deg - self._ref_deg
        else:
            corr = (q_c_deg - self._ref_deg) - self._sent_deg
            corr = np.array([float(f"{c:.{opts.decimals}f}") for c in corr])
        if not np.all(np.isfinite(corr)):
            self.anomalies.note("non_finite_command", "refused a non-finite correction", logging.ERROR)
            corr = self._last_corr.copy() if opts.correction_mode == "absolute" else np.zeros(6)
        stopping = self.stop_requested.is_set() and self.integrator.at_rest
        try:
            reply = self.codec.build_reply(state.ipoc, axis_correction_deg=corr, stop=stopping,
                                           extra=opts.extra)
        except RsiMessageError as exc:  # out-of-range correction: keep the last one
            self.anomalies.note("bad_command", exc.detail, logging.ERROR)
            corr = self._last_corr.copy() if opts.correction_mode == "absolute" else np.zeros(6)
            reply = self.codec.build_reply(state.ipoc, axis_correction_deg=corr, stop=stopping)
        if opts.correction_mode == "relative":
            self._sent_deg = self._sent_deg + corr
            self._recent.append(corr)
        self._last_corr = corr
        self.cycles += 1
        if plausible:
            self.snapshot = Snapshot(t, state.q, q_c.copy(), self.integrator.qd.copy(), state.ipoc)
        if stopping:
            self.stop_sent += 1
            if self.stop_sent >= opts.stop_cycles:
                self.finished = True
        return reply


@dataclass
class RunReport:
    """What happened during a run (also printed by ``smcvs servo``).

    Returned by :meth:`ServoRunner.run`.

    Parameters
    ----------
    started : bool
        A robot datagram was accepted and the session started (the robot's position adopted).
    stop_reason : str
        Why the run ended: ``"finished"``, ``"stop requested"``, ``"interrupted"``,
        ``"max_cycles reached"``, ``"duration reached"``, ``"robot stopped sending"``,
        ``"no robot datagram within wait_timeout"`` or ``"robot is not at the scenario's
        start position"``.
    cycles : int
        Datagrams answered.
    received : int
        Datagrams received, answered or not.
    latency : dict
        Reply latency, from the datagram's arrival (kernel time stamp when available) to the
        reply's send, as :meth:`~smcvs.rsi.timing.LatencyStats.summary` (``median_ms``,
        ``p99_ms``, ``max_ms``, ``late``, ...).
    anomalies : dict
        Counts by kind: message errors (:data:`~smcvs.rsi.messages.MESSAGE_ERRORS`),
        ``foreign_sender``, ``stale_ipoc``, ``lost_reply``, ``control_fault``,
        ``vision_error``, ``start_mismatch``, ``socket_error``, ...
    holds : list of tuple
        Every change of the hold state as ``(t, reason)``: ``t`` in s since the first
        datagram, ``reason`` why it held, or ``"resumed"``.
    control_steps : int
        Controller steps whose command was used.
    control_overruns : int
        Times a control step outlasted its period (the next one then started late, on the
        next period boundary).
    vision_samples : int
        Measurements (not None) the pose source returned.
    vision_errors : int
        Exceptions raised by the pose source.
    clamps : dict
        How many times each bound of the integrator acted (``accel``, ``speed``,
        ``brake_envelope``, ``limit``; see :class:`~smcvs.rsi.safety.CommandIntegrator`).
    q_measured_deg : list of float or None
        Last measured axis positions A1..A6 (deg); None if the session never started.
    q_command_deg : list of float or None
        Last commanded axis positions (deg); None if the session never started.
    task_error : list of float or None
        ``ServoSetup.task_error`` of the last measured position; None without one.
    kernel_timestamps : bool
        Whether the socket gave kernel receive time stamps (``SO_TIMESTAMPNS``) for the
        latency.
    realtime : dict
        With ``RunnerOptions.realtime``: ``{thread: bool}``, whether ``server``, ``control``
        and ``vision`` got their SCHED_FIFO priority; else empty.
    """

    started: bool
    stop_reason: str
    cycles: int
    received: int
    latency: dict
    anomalies: dict
    holds: list
    control_steps: int
    control_overruns: int
    vision_samples: int
    vision_errors: int
    clamps: dict
    q_measured_deg: list | None
    q_command_deg: list | None
    task_error: list | None
    kernel_timestamps: bool
    realtime: dict

    def to_dict(self) -> dict:
        """The report as a plain dict of its fields (written by ``smcvs servo --stats-json``).

        Returns
        -------
        dict
            ``{field: value}`` for every field, nested dicts and lists copied.
        """
        return asdict(self)

    def format(self) -> str:
        """The report as the lines ``smcvs servo`` prints.

        Returns
        -------
        str
            Stop reason; cycles answered; reply latency (ms) and late replies; control steps
            and vision samples; then, when there are any, anomalies, holds (the first ten),
            safety clamps, the final axis positions (deg) and the final task error.
        """
        lat = self.latency
        lines = [f"stop: {self.stop_reason}",
                 f"cycles answered: {self.cycles} of {self.received} datagrams received",
                 f"reply latency: median {lat['median_ms']:.3f} ms, p99 {lat['p99_ms']:.3f} ms, "
                 f"max {lat['max_ms']:.3f} ms; late (> {lat['late_after_ms']:.1f} ms): {lat['late']}",
                 f"control steps: {self.control_steps} (overruns {self.control_overruns}); "
                 f"vision samples: {self.vision_samples} (errors {self.vision_errors})"]
        if self.anomalies:
            lines.append("anomalies: " + ", ".join(f"{k}={v}" for k, v in sorted(self.anomalies.items())))
        held = [h for h in self.holds if h[1] not in ("resumed", "waiting for the first control command")]
        if held:
            lines.append("holds: " + "; ".join(f"t={t:.3f}s {r}" for t, r in held[:10]))
        if any(self.clamps.values()):
            lines.append("safety clamps: " + ", ".join(f"{k}={v}" for k, v in self.clamps.items() if v))
        if self.q_measured_deg is not None:
            lines.append("final q (deg): " + " ".join(f"{v:.4f}" for v in self.q_measured_deg))
        if self.task_error is not None:
            lines.append("final task error: " + " ".join(f"{v:.5f}" for v in self.task_error))
        return "\n".join(lines)


def _warm_up(codec: RsiCodec, options: RunnerOptions) -> None:
    """Run the per-datagram path a few times on a throwaway core, so that the robot's first
    datagrams do not pay for first calls (imports, caches) and are answered in time."""
    core = ServoCore(codec, options)
    q = np.deg2rad([0.0, -90.0, 90.0, 0.0, 90.0, 0.0])
    logger, level = log, log.level
    log.setLevel(logging.ERROR)
    try:
        for k in range(5):
            data = codec.build_state(1000 + k, q=q, q_setpoint=q, pose=np.zeros(6),
                                     pose_setpoint=np.zeros(6))
            core.accel = _Accel(np.zeros(6), float(k))
            core.handle(data, ("127.0.0.1", 1), float(k) * options.cycle)
    except (RsiMessageError, ParameterError):  # pragma: no cover - layouts the runner refuses
        pass
    finally:
        logger.setLevel(level)


class ServoRunner:
    """The three-thread runner on a UDP socket.

    Parameters
    ----------
    config : RsiConfig
        The link's configuration (the controller's ``EthernetConfig.xml``).
    setup : ServoSetup
        The controller, pose source, periods and start position of the scenario.
    options : RunnerOptions, optional
        Runner settings; default ``RunnerOptions()`` (KR C4 at 4 ms, absolute corrections).
    bind : (host, port), optional
        Where to listen; default ``(IP_NUMBER, PORT)`` of the configuration. Port 0 picks a
        free port (then read it from the runner's ``address`` attribute).

    Examples
    --------
    Run in the calling thread (blocks until the run ends)::

        runner = ServoRunner(load_config("EthernetConfig.xml"), setup)
        report = runner.run()
        print(report.format())
    """

    def __init__(self, config: RsiConfig, setup: ServoSetup, options: RunnerOptions | None = None,
                 bind: tuple[str, int] | None = None):
        self.config = config
        self.setup = setup
        self.options = options or RunnerOptions()
        self.codec = RsiCodec(config, decimals=self.options.decimals,
                              axis_element=self.options.axis_element)
        self.core = ServoCore(self.codec, self.options, setup.control_period, setup.q_start,
                              setup.start_tolerance)
        host, port = bind if bind is not None else (config.ip, config.port)
        check_address("bind" if bind is not None else "IP_NUMBER", host)
        self.sock, self.kernel_timestamps = open_udp(host, port)
        self.address = self.sock.getsockname()
        self.latency = LatencyStats(self.options.late_after or self.options.cycle)
        _warm_up(self.codec, self.options)
        self._stop = threading.Event()
        self._vision: _Sample | None = None
        self._vision_stale = self.options.vision_stale_after or 3.0 * setup.vision_period
        self.control_steps = 0
        self.control_overruns = 0
        self.vision_samples = 0
        self.vision_errors = 0
        self.realtime: dict = {}

    def request_stop(self, reason: str = "stop requested") -> None:
        """Stop cleanly (thread-safe): brake to rest, answer ``stop_cycles`` more, then quit.

        Before the session starts it ends the wait for the robot at once.

        Parameters
        ----------
        reason : str
            The report's stop reason (unless one was already set).
        """
        if self.core.started.is_set():
            self.core.request_stop(reason)
        else:
            self.core.finish_reason = reason
            self._stop.set()

    def run(self, handle_signals: bool = True) -> RunReport:
        """Serve until the run ends; return the :class:`RunReport`.

        With ``handle_signals`` (and in the main thread) Ctrl-C and SIGTERM request a clean
        stop; a second Ctrl-C aborts at once.

        Parameters
        ----------
        handle_signals : bool
            Install SIGINT/SIGTERM handlers for the run (restored afterwards); ignored when
            not called from the main thread.

        Returns
        -------
        RunReport
            What happened; the socket is closed.
        """
        restore = self._install_signals() if handle_signals else None
        threads = [threading.Thread(target=self._control_loop, name="smcvs-rsi-control", daemon=True)]
        if self.setup.pose_source is not None:
            threads.append(threading.Thread(target=self._vision_loop, name="smcvs-rsi-vision", daemon=True))
        try:
            with fast_thread_switching(), frozen_gc():
                for th in threads:
                    th.start()
                self._server_loop()
        finally:
            self._stop.set()
            for th in threads:
                th.join(timeout=2.0)
            self.sock.close()
            if restore:
                restore()
        return self._report()

    # ------------------------------------------------------------------ threads
    def _server_loop(self):
        if self.options.realtime:
            self.realtime["server"] = try_realtime_priority(80)
        core, sock, opts = self.core, self.sock, self.options
        sock.settimeout(0.05)
        log.info("RSI server listening on %s:%d (SENTYPE %s, %s corrections)", self.address[0],
                 self.address[1], self.config.sentype, opts.correction_mode)
        t_wait = time.monotonic()
        t_last = None
        while not core.finished:
            if self._stop.is_set() and not core.started.is_set():
                return
            try:
                data, addr, t_kernel = recv_stamped(sock, self.kernel_timestamps)
            except socket.timeout:
                now = time.monotonic()
                if not core.started.is_set():
                    if opts.wait_timeout is not None and now - t_wait > opts.wait_timeout:
                        core.finish_reason = "no robot datagram within wait_timeout"
                        return
                elif core.stop_sent and t_last is not None and now - t_last > 10 * opts.cycle:
                    return  # the controller ended RSI after our Stop
                elif t_last is not None and now - t_last > opts.idle_timeout:
                    core.finish_reason = core.finish_reason or "robot stopped sending"
                    log.warning("no datagram for %.2f s: the robot ended the session", now - t_last)
                    return
                continue
            except OSError as exc:
                core.anomalies.note("socket_error", str(exc))
                continue
            t_recv_ns = time.time_ns()
            now = time.monotonic()
            reply = core.handle(data, addr, now)
            if reply is None:
                continue
            try:
                sock.sendto(reply, addr)
            except OSError as exc:
                core.anomalies.note("socket_error", str(exc))
                continue
            t_last = now
            t_sent_ns = time.time_ns()
            start_ns = t_kernel if t_kernel is not None and 0 <= t_recv_ns - t_kernel < 10**9 else t_recv_ns
            self.latency.add(max(0, t_sent_ns - start_ns) * 1e-9)
        if not core.finish_reason:
            core.finish_reason = "finished"

    def _wait_started(self) -> bool:
        while not self._stop.is_set():
            if self.core.started.wait(0.05):
                return True
        return False

    def _control_loop(self):
        if self.options.realtime:
            self.realtime["control"] = try_realtime_priority(70)
        if not self._wait_started():
            return
        core, setup = self.core, self.setup
        snap = core.snapshot
        reset = getattr(setup.controller, "reset", None)
        if callable(reset):
            try:
                reset(snap.q.copy(), snap.t)
            except Exception as exc:  # a broken controller must not take the link down
                core.hold_request = f"controller reset failed: {type(exc).__name__}: {exc}"
                log.exception("controller reset failed; holding")
                return
        timer = Periodic(setup.control_period, self._stop)
        while not core.finished:
            snap = core.snapshot
            reason = None
            measurement = None
            if setup.pose_source is not None:
                sample = self._vision
                if sample is None:
                    reason = "waiting for vision"
                elif time.monotonic() - sample.stamp > self._vision_stale:
                    reason = "vision stale"
                else:
                    measurement = sample.value
            if reason is None:
                try:
                    qdd = np.asarray(setup.controller.step(snap.q.copy(), snap.qd_command.copy(),
                                                           snap.t, measurement), dtype=float).reshape(-1)
                    if qdd.shape != (6,) or not np.all(np.isfinite(qdd)):
                        reason = "controller returned a non-finite or mis-shaped command"
                except Exception as exc:
                    reason = f"controller error: {type(exc).__name__}: {exc}"
            if reason is None:
                core.accel = _Accel(qdd, time.monotonic())
                core.hold_request = None
                self.control_steps += 1
            else:
                if not reason.startswith("waiting"):
                    core.anomalies.note("control_fault", reason)
                core.hold_request = reason
            if not timer.wait():
                break
        self.control_overruns = timer.overruns

    def _vision_loop(self):
        if self.options.realtime:
            self.realtime["vision"] = try_realtime_priority(60)
        if not self._wait_started():
            return
        src = self.setup.pose_source
        measure = src.measure if callable(getattr(src, "measure", None)) else src
        timer = Periodic(self.setup.vision_period, self._stop)
        while not self.core.finished:
            snap = self.core.snapshot
            try:
                value = measure(snap.q.copy(), snap.t)
            except Exception as exc:
                self.vision_errors += 1
                self.core.anomalies.note("vision_error", f"{type(exc).__name__}: {exc}")
                value = None
            if value is not None:
                self._vision = _Sample(value, time.monotonic())
                self.vision_samples += 1
            if not timer.wait():
                break

    # ------------------------------------------------------------------ helpers
    def _install_signals(self):
        if threading.current_thread() is not threading.main_thread():
            return None
        hits = [0]

        def on_signal(signum, _frame):
            hits[0] += 1
            if hits[0] > 1:
                raise KeyboardInterrupt
            log.warning("signal %d: stopping cleanly (again to abort)", signum)
            self.request_stop("interrupted")

        old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}

        def restore():
            for s, h in old.items():
                signal.signal(s, h)
        return restore

    def _report(self) -> RunReport:
        core = self.core
        snap = core.snapshot if core.started.is_set() else None
        err = None
        if snap is not None and self.setup.task_error is not None:
            try:
                err = [float(v) for v in np.asarray(self.setup.task_error(snap.q), dtype=float).reshape(-1)]
            except Exception as exc:  # reporting only
                log.warning("task_error failed: %s", exc)
        return RunReport(
            started=core.started.is_set(), stop_reason=core.finish_reason or "finished",
            cycles=core.cycles, received=core.received, latency=self.latency.summary(),
            anomalies=dict(core.anomalies.counts), holds=list(core.holds),
            control_steps=self.control_steps, control_overruns=self.control_overruns,
            vision_samples=self.vision_samples, vision_errors=self.vision_errors,
            clamps=dict(core.integrator.clamps),
            q_measured_deg=None if snap is None else np.rad2deg(snap.q).tolist(),
            q_command_deg=None if snap is None else np.rad2deg(snap.q_command).tolist(),
            task_error=err, kernel_timestamps=self.kernel_timestamps, realtime=dict(self.realtime))
