"""The servo runner: the external PC's side of the RSI link (paper Sec. 11).

Three periodic threads, as in the paper, from highest to lowest priority:

* **server** (every RSI cycle, 4 ms): receives the controller's datagram, double-integrates the
  latest commanded joint acceleration into the commanded joint position
  (:class:`~smcvs.rsi.safety.CommandIntegrator`, Sec. 11.1 iii), and answers at once with the
  correction. It never waits for the other threads: they exchange immutable snapshots by
  reference.
* **control** (every ``Ts``, 100 ms in the paper): calls the controller's
  ``step(q, qd, t, measurement)`` and publishes its joint accelerations. It shares the
  interpreter with the server, which needs it for well under a millisecond per datagram and
  gets it back within the switch interval (0.2 ms,
  :class:`~smcvs.rsi.timing.fast_thread_switching`); ``benchmarks/bench_rsi.py`` shows no
  difference in reply latency between the paper's law and a trivial one.
* **vision** (every vision period): calls the pose source's ``measure(q, t)``.

One clock: the robot's. The server reads the robot's time from the IPOC of each datagram
(:class:`~smcvs.rsi.timing.RobotClock`: KUKA's IPOC counts milliseconds; the robot's cycle is
measured from it during the first 25 cycles, whatever ``RunnerOptions.cycle`` says, and only an
IPOC that disagrees with that setting is checked against the arrival times; the arm holds
meanwhile). It integrates with that measured cycle, and it releases the
vision and control jobs on the robot's time grid: vision at ``T0 + k Tv``, control one robot
cycle later at ``T0 + cycle + k Ts``, so that the control uses the image of the cycle before.
A job that is still busy at its next tick skips that tick (counted as an *overrun*); the
controller gets the robot time ``t`` of each snapshot (and, if its ``step`` takes it, the
robot time ``t_measurement`` of the vision sample), so derivatives and integrations use the
time that really passed, never a nominal period that was not met. The commands age in robot
time too: a command older than ``stale_after`` makes the server hold.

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

import inspect
import logging
import math
import signal
import socket
import threading
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Protocol

import numpy as np

from .._validate import as_vector, choice, positive
from ..errors import ParameterError
from ..robot.kuka import QD_MAX_DEG, QLIM_DEG
from ._udp import check_address, open_udp, recv_stamped
from .config import RsiConfig
from .messages import AXES, ROBOT_TYPE, RsiCodec, RsiMessageError
from .safety import CommandIntegrator, SafetyLimits
from .timing import (LatencyStats, RobotClock, Trigger, fast_thread_switching, frozen_gc,
                     try_realtime_priority)

__all__ = ["ServoController", "PoseSource", "ServoSetup", "RunnerOptions", "ServoCore",
           "ServoRunner", "RunReport", "Snapshot", "CLEAN_STOPS"]

#: Stop reasons of a run that ended as asked (``smcvs servo`` exits 0); any other reason (the
#: robot stopped sending, it was not at the start position, it never came) exits 1.
CLEAN_STOPS = ("finished", "stop requested", "interrupted", "max_cycles reached",
               "duration reached")
#: Hold reasons that are part of a normal run (not counted as holds in the report).
_ROUTINE_HOLDS = ("waiting", "stop requested", "calibrating")

log = logging.getLogger("smcvs.rsi")


class ServoController(Protocol):
    """What the control thread calls (the hook for the paper's controllers).

    ``reset`` is optional. ``step`` returns the commanded joint accelerations (rad/s^2, six).
    Any object with these methods will do (structural typing); nothing derives from this class.
    A ``step`` that has a parameter ``t_measurement`` (or ``**kwargs``) also gets the robot time
    of the vision sample it is given, for derivatives taken over the time that really passed
    between two samples.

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
        """One control step, every ``ServoSetup.control_period`` (``Ts``) of robot time.

        Parameters
        ----------
        q : ndarray (6,)
            The robot's measured axis positions (``AIPos``, rad) of the snapshot the step was
            released with.
        qd : ndarray (6,)
            The commanded joint velocities of the runner's integrator (rad/s): the state the
            commanded accelerations are integrated from (the measured velocity is not sent by
            the controller).
        t : float
            Robot time of that snapshot (s since the session's first datagram, from the IPOC).
            Consecutive steps are ``Ts`` apart, or a multiple of it after an overrun: use the
            difference, not ``Ts``, for anything integrated or differentiated.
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
        """One vision sample, every ``ServoSetup.vision_period`` of robot time.

        Parameters
        ----------
        q : ndarray (6,)
            The robot's measured axis positions (``AIPos``, rad) of the snapshot the sample
            was released with, e.g. to render or to transform a camera image for a simulated
            target.
        t : float
            Robot time of that snapshot (s since the session's first datagram).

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
        (rad/s), ``t`` the robot time (s since the first datagram) and ``measurement`` the
        latest fresh value of the pose source (None without one); a ``step`` with a
        ``t_measurement`` parameter also gets the robot time of that sample. Optional
        ``reset(q0, t0)`` is called once with the position of the first control snapshot.
    pose_source : PoseSource or callable, optional
        ``measure(q, t)`` (or a plain callable ``f(q, t)``) run by the vision thread.
    control_period : float
        ``Ts`` (s of robot time), the period of the control thread: 0.1 s in the paper's
        experiments (Sec. 11.1 ii), the default. Build the controller with the same value
        (:func:`smcvs.scenarios.build_rsi_setup` does): it is the one source of the period.
    vision_period : float, optional
        Period of the vision thread (s of robot time); default ``control_period``.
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
    vision_period: float | None = None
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
        if self.vision_period is None:
            self.vision_period = self.control_period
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
        The RSI cycle (s) the link is configured for: 0.004 on a KR C4 (the controller's
        ``RSI_ON`` with the 4 ms IPO cycle). The runner measures the robot's actual cycle
        (:class:`~smcvs.rsi.timing.RobotClock`) during the first ``calibration_cycles`` and
        integrates with the measured one; it warns when they differ by more than 10 %.
    correction_mode : {"absolute", "relative"}
        As started on the controller by ``RSI_ON(#ABSOLUTE)`` / ``RSI_ON(#RELATIVE)``:
        absolute corrections are offsets from the start position (``ASPos`` of the first
        datagram, else ``AIPos``), relative ones are increments per cycle.
    limits : SafetyLimits
        Joint range, maximum correction per cycle, accepted acceleration and braking
        deceleration of the command; default :meth:`SafetyLimits.kr6r900() <smcvs.rsi.safety.SafetyLimits.kr6r900>`.
    stale_after : float, optional
        Age (s of robot time, from the snapshot it was computed with) after which the control
        thread's last command is stale and the runner holds; default 3 control periods.
    vision_stale_after : float, optional
        Age (s of robot time) after which the last vision sample is stale (the control thread
        then holds instead of calling the controller); default 3 vision periods.
    late_after : float, optional
        Reply latency (s, from the datagram's arrival to the reply's send) counted as late in
        the report; default one cycle (the measured one once calibrated).
    idle_timeout : float
        Once started, stop (reason ``"robot stopped sending"``, exit status 1) when no *valid*
        robot datagram came for this long (s, wall clock): invalid datagrams, other senders and
        replayed IPOCs do not keep a dead session alive.
    wait_timeout : float, optional
        Give up waiting for the first datagram after this long (s); None waits forever.
    max_cycles : int, optional
        Stop (cleanly) after this many answered cycles.
    duration : float, optional
        Stop (cleanly) after this long since the first datagram (s of robot time).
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
    robot_type : str or None
        The ``Type`` the controller's ``<Rob>`` must carry (default ``"KUKA"``, what KUKA's
        controllers send); other datagrams are refused as ``wrong_type``. None accepts any.
    calibration_cycles : int
        Datagram intervals that calibrate the robot's clock at the start (default 25, 0.1 s
        at 4 ms); the arm holds meanwhile.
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
    robot_type: str | None = ROBOT_TYPE
    calibration_cycles: int = 25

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
        if not isinstance(self.calibration_cycles, int) or self.calibration_cycles < 3:
            raise ParameterError("calibration_cycles", self.calibration_cycles,
                                 "must be an integer >= 3")
        if not isinstance(self.limits, SafetyLimits):
            raise ParameterError("limits", self.limits, "must be a SafetyLimits")


@dataclass(frozen=True)
class Snapshot:
    """What the server publishes each cycle for the other threads (never mutated).

    Parameters
    ----------
    t : float
        Robot time of the datagram (s since the session's first one, from its IPOC).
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
    stamp: float  # robot time of the snapshot the command was computed with


@dataclass(frozen=True)
class _Sample:
    value: Any
    stamp: float  # robot time of the snapshot the sample was taken with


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
        ``Ts`` of the control thread (s of robot time): its release period, and the default
        staleness of its commands (3 periods).
    q_start, start_tolerance : optional
        See :class:`ServoSetup`.
    vision_period : float, optional
        Release period of the vision thread (s of robot time); default ``control_period``.
    vision : bool
        Whether there is a vision thread to release (default True; False without a pose
        source).

    Attributes
    ----------
    accel : object or None
        The control thread's latest command: joint accelerations (rad/s^2) with the robot time
        of the snapshot they were computed with; None before the first.
    hold_request : str or None
        Set by the control thread to make the server hold at once (the reason, e.g. a
        controller error), None to resume.
    snapshot : Snapshot or None
        The latest :class:`~smcvs.rsi.runner.Snapshot` the server published; None before the
        session starts.
    clock : RobotClock
        The robot's time and measured cycle (:class:`~smcvs.rsi.timing.RobotClock`).
    control_trigger, vision_trigger : Trigger
        Where :meth:`dispatch` hands the snapshots due for control and vision
        (:class:`~smcvs.rsi.timing.Trigger`; their ``overruns`` count the skipped ticks).
    control_latency : LatencyStats
        Robot time from a command's snapshot to the first reply that used it (s).
    lost_replies : int
        Replies the controller counted as late or missing (increments of its ``Delay``).

    Raises
    ------
    ParameterError
        If the configuration cannot drive the arm (see ``codec``).
    """

    def __init__(self, codec: RsiCodec, options: RunnerOptions, control_period: float = 0.1,
                 q_start=None, start_tolerance: float = float(np.deg2rad(2.0)),
                 vision_period: float | None = None, vision: bool = True):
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
        self.control_period = positive("control_period", control_period)
        self.vision_period = positive("vision_period", vision_period or control_period)
        self.vision = bool(vision)
        self.integrator = CommandIntegrator(options.limits, options.cycle)
        self.clock = RobotClock(options.cycle, options.calibration_cycles)
        self.stale_after = options.stale_after or 3.0 * self.control_period
        self.q_start = q_start
        self.start_tolerance = start_tolerance
        self.anomalies = _Anomalies()
        self.started = threading.Event()
        self.stop_requested = threading.Event()
        self.accel: _Accel | None = None
        self.hold_request: str | None = None
        self.snapshot: Snapshot | None = None
        self.control_trigger = Trigger()
        self.vision_trigger = Trigger()
        self.control_latency = LatencyStats(self.control_period, capacity=1 << 14)
        self.finished = False
        self.finish_reason = ""
        self.peer = None
        self.last_ipoc: int | None = None
        self.t0 = None
        self.cycles = 0
        self.received = 0
        self.lost_replies = 0
        self.holding: str | None = None
        self.holds: list[tuple[float, str]] = []
        self.stop_sent = 0
        self._ref_deg = np.zeros(6)
        self._q_prev = None
        self._delay_prev = None
        # Corrections (deg, as offsets from _ref_deg): the one the robot applies (of the last
        # reply that reached it) and the one of the last reply sent (not known to be received).
        self._applied = np.zeros(6)
        self._pending: np.ndarray | None = None
        self._ipoc_answered: int | None = None  # IPOC of the last datagram integrated
        self.catch_up = 0  # replies whose step was bounded by max_step while catching up
        self._next_vision: float | None = None  # robot times of the next releases
        self._next_control: float | None = None
        self._due: list = []  # (trigger, snapshot) to hand over after the reply is sent
        self._used: _Accel | None = None  # the command the last reply integrated
        tol = np.deg2rad(5.0)
        lo, hi = np.deg2rad(QLIM_DEG)
        self._q_ok = (np.minimum(lo, options.limits.q_min) - tol, np.maximum(hi, options.limits.q_max) + tol)
        self._set_jump(options.cycle)

    def _set_jump(self, cycle: float) -> None:
        # A measured joint cannot move faster than 1.5x its rated speed between two datagrams.
        self._q_jump = 1.5 * np.deg2rad(QD_MAX_DEG) * cycle + np.deg2rad(0.01)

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

    def handle(self, data: bytes, addr, now: float, t_arrival: float | None = None) -> bytes | None:
        """Process one received datagram at monotonic time ``now``; return the reply or None.

        The first valid datagram starts the session: the sender becomes the peer, the measured
        position is adopted (and checked against ``q_start``). Every later valid one advances
        the robot clock and the integrator by one cycle and is answered with the correction.
        The vision and control snapshots that fall due are queued for :meth:`dispatch`.

        Parameters
        ----------
        data : bytes
            The UDP payload received.
        addr : tuple
            The sender's ``(host, port)``; datagrams from another sender than the session's
            peer are ignored.
        now : float
            Time the datagram is handled, on the monotonic clock (s, ``time.monotonic()``).
        t_arrival : float, optional
            Its arrival time (s; the kernel's receive time stamp when there is one), for the
            calibration of the robot clock; default ``now``.

        Returns
        -------
        bytes or None
            The ``<Sen>`` reply to send back at once, or None when the datagram is not
            answered: malformed or of another ``Type``, foreign sender, IPOC not increasing or
            jumping by more than ``max_ipoc_jump``, implausible before the start, robot not at
            the start position, or session finished.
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
        t_arr = now if t_arrival is None else t_arrival
        if not self.started.is_set():
            if not self._start(state, addr, now):
                return None
            self.clock.start(state.ipoc, t_arr)
        elif self.clock.update(state.ipoc, t_arr):
            self._calibrated(state.ipoc)
        self.last_ipoc = state.ipoc
        if plausible:
            self._q_prev = q
        return self._answer(state, self.clock.time(state.ipoc), plausible)

    def dispatch(self) -> None:
        """Hand the snapshots that fell due to the vision and control threads (server thread,
        after the reply is sent, so that waking them never delays a reply)."""
        due, self._due = self._due, []
        for trigger, snap in due:
            trigger.fire(snap)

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
        self._applied = np.zeros(6)
        self._pending = None
        self._ipoc_answered = None
        self._delay_prev = state.delay
        self.integrator.reset(q)
        self.peer = addr
        self.t0 = now
        self.snapshot = Snapshot(0.0, q.copy(), q.copy(), np.zeros(6), state.ipoc)
        log.info("robot connected from %s:%s; adopted q = %s deg", addr[0] if addr else "?",
                 addr[1] if addr else "?", np.round(np.rad2deg(q), 4).tolist())
        self.started.set()
        return True

    def _calibrated(self, ipoc: int) -> None:
        clock = self.clock
        self.integrator.set_cycle(clock.cycle)
        self._set_jump(clock.cycle)
        t = clock.time(ipoc)
        self._next_vision = t
        self._next_control = t + clock.cycle
        nominal = self.options.cycle
        r_min, r_med = clock.arrival_ratio
        msg = (f"robot cycle {clock.cycle * 1e3:.3f} ms from the {clock.source}"
               f" (configured {nominal * 1e3:.3f} ms; arrival / IPOC interval: smallest "
               f"{r_min:.2f}, median {r_med:.2f})")
        if abs(clock.cycle - nominal) > 0.1 * nominal:
            log.warning("%s: integrating with the measured cycle", msg)
        else:
            log.info(msg)
        if clock.source == "IPOC (ms)" and not (r_min < 1.25 and r_med > 0.8):
            log.warning("datagrams do not arrive at the pace of their IPOC (smallest ratio %.2f, "
                        "median %.2f): robot time follows the IPOC (a robot side running late, or "
                        "a PC reading late)", r_min, r_med)

    def _hold_reason(self, t: float, plausible: bool) -> str | None:
        if self.stop_requested.is_set():
            return "stop requested"
        if not plausible:
            return "implausible robot datagram"
        if not self.clock.calibrated:
            return "calibrating the robot clock"
        request = self.hold_request
        if request:
            return request
        cmd = self.accel
        if cmd is None:
            return "waiting for the first control command"
        if t - cmd.stamp > self.stale_after:
            return "control stale"
        return None

    def _release(self, t: float, snap: Snapshot) -> None:
        """Queue the vision / control snapshots due at robot time ``t`` (their grids)."""
        eps = 1e-9
        if self.vision and self._next_vision is not None and t >= self._next_vision - eps:
            self._due.append((self.vision_trigger, snap))
            self._next_vision = _next_tick(self._next_vision, self.vision_period, t)
        if self._next_control is not None and t >= self._next_control - eps:
            self._due.append((self.control_trigger, snap))
            self._next_control = _next_tick(self._next_control, self.control_period, t)

    def _answer(self, state, t: float, plausible: bool) -> bytes:
        opts = self.options
        if not self.stop_requested.is_set():
            if opts.max_cycles is not None and self.cycles >= opts.max_cycles:
                self.request_stop("max_cycles reached")
            elif opts.duration is not None and t >= opts.duration:
                self.request_stop("duration reached")
        reason = self._hold_reason(t, plausible)
        if reason != self.holding:
            if reason:
                level = logging.INFO if reason.startswith(_ROUTINE_HOLDS) else logging.WARNING
                log.log(level, "holding position: %s (t = %.3f s)", reason, t)
            elif self.holding:
                log.info("resuming after hold (%s), t = %.3f s", self.holding, t)
            self.holding = reason
            self.holds.append((round(t, 4), reason or "resumed"))
        # Robot cycles since the last datagram integrated (more than one when datagrams were
        # lost on the way): the commanded trajectory follows the robot's time (Sec. 11.1 iii).
        n = 1
        if self._ipoc_answered is not None:
            step_ipoc = self.clock.cycle / self.clock.unit
            n = int(min(25, max(1, round((state.ipoc - self._ipoc_answered) / step_ipoc))))
        self._ipoc_answered = state.ipoc
        cmd = self.accel
        qdd = None if reason or cmd is None else cmd.qdd
        if qdd is not None and cmd is not self._used:
            self._used = cmd
            self.control_latency.add(t - cmd.stamp)
        for _ in range(n):
            q_c = self.integrator.step(qdd, hold=reason is not None)
        target = np.rad2deg(q_c) - self._ref_deg

        # The controller's Delay counter grows for every cycle without a valid reply: cycles we
        # never saw (n - 1 of them) and our last reply if it came too late. The robot then kept
        # the correction of the last reply it did get; from there this reply catches up with
        # the trajectory, at most max_step per cycle.
        delay = state.delay
        missed = 0 if delay is None or self._delay_prev is None else max(0, delay - self._delay_prev)
        self._delay_prev = delay if delay is not None else self._delay_prev
        if missed:
            self.lost_replies += missed
            self.anomalies.note("lost_reply", f"the controller counted {missed} more missed "
                                f"cycles (Delay = {delay})", logging.INFO)
        if self._pending is not None and missed - (n - 1) <= 0:
            self._applied = self._pending  # our last reply reached the robot
        self._pending = None
        step_max = np.rad2deg(self.integrator.limits.max_step)
        corr = self._applied + np.clip(target - self._applied, -step_max, step_max)
        if np.any(np.abs(target - self._applied) > step_max + 1e-9):
            self.catch_up += 1
        if opts.correction_mode == "relative":
            wire = np.array([float(f"{c:.{opts.decimals}f}") for c in corr - self._applied])
            corr = self._applied + wire
        else:
            wire = corr
        if not np.all(np.isfinite(wire)):
            self.anomalies.note("non_finite_command", "refused a non-finite correction", logging.ERROR)
            corr = self._applied
            wire = corr if opts.correction_mode == "absolute" else np.zeros(6)
        # Stop only once the arm is at rest where the trajectory ended: the command at rest and
        # the correction the robot applies already the final one.
        at_target = bool(np.all(np.abs(self._applied - target) <= 10.0 ** -opts.decimals))
        stopping = self.stop_requested.is_set() and self.integrator.at_rest and at_target
        try:
            reply = self.codec.build_reply(state.ipoc, axis_correction_deg=wire, stop=stopping,
                                           extra=opts.extra)
        except RsiMessageError as exc:  # out-of-range correction: keep the applied one
            self.anomalies.note("bad_command", exc.detail, logging.ERROR)
            corr = self._applied
            wire = corr if opts.correction_mode == "absolute" else np.zeros(6)
            reply = self.codec.build_reply(state.ipoc, axis_correction_deg=wire, stop=stopping)
        self._pending = corr
        self.cycles += 1
        if plausible:
            self.snapshot = Snapshot(t, state.q, q_c.copy(), self.integrator.qd.copy(), state.ipoc)
            if not self.stop_requested.is_set():
                self._release(t, self.snapshot)
        if stopping:
            self.stop_sent += 1
            if self.stop_sent >= opts.stop_cycles:
                self.finished = True
        return reply


def _next_tick(tick: float, period: float, t: float) -> float:
    """The first point of the grid ``tick + k period`` (k >= 1) after robot time ``t``."""
    tick += period
    if tick <= t + 1e-9:  # the robot clock jumped past several ticks
        tick += period * (math.floor((t - tick) / period + 1e-9) + 1)
    return tick


@dataclass
class RunReport:
    """What happened during a run (also printed by ``smcvs servo``).

    Returned by :meth:`ServoRunner.run`.

    Parameters
    ----------
    started : bool
        A robot datagram was accepted and the session started (the robot's position adopted).
    stop_reason : str
        Why the run ended: one of :data:`CLEAN_STOPS` (``"finished"``, ``"stop requested"``,
        ``"interrupted"``, ``"max_cycles reached"``, ``"duration reached"``) or a failure:
        ``"robot stopped sending"``, ``"robot stopped sending valid datagrams"``, ``"no robot
        datagram within wait_timeout"``, ``"robot is not at the scenario's start position"``.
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
        Every change of the hold state as ``(t, reason)``: ``t`` in s of robot time,
        ``reason`` why it held, or ``"resumed"``.
    control_steps : int
        Controller steps whose command was used.
    control_overruns : int
        Control ticks skipped because the previous step was still running (or its thread had
        not yet taken it): the next step then integrates over the longer, measured interval.
    vision_samples : int
        Measurements (not None) the pose source returned.
    vision_errors : int
        Exceptions raised by the pose source.
    clamps : dict
        How many times each bound of the integrator acted (``accel``, ``speed``,
        ``brake_envelope``, ``limit``; see :class:`~smcvs.rsi.safety.CommandIntegrator`), and
        ``catch_up``: replies whose step was bounded by ``max_step`` while the robot caught up
        with the commanded trajectory after a missed cycle.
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
    robot_cycle_ms : float or None
        The robot's cycle measured by the robot clock (ms); None if it was never calibrated.
    robot_clock : str
        Where the robot time came from: ``"IPOC (ms)"``, ``"arrival times"`` or
        ``"uncalibrated"``.
    control_period : dict
        The robot time between consecutive control steps (``median_ms``, ``max_ms``, ...;
        :meth:`~smcvs.rsi.timing.LatencyStats.summary`, late beyond 1.5 ``Ts``).
    control_latency : dict
        Robot time from a command's snapshot to the first reply that used it (same format,
        late beyond one ``Ts``).
    vision_overruns : int
        Vision ticks skipped because the previous sample was still being taken.
    lost_replies : int
        Replies the controller counted as missing or late (increments of its ``Delay``).
    hold_counts : dict
        How many times the runner began to hold, by reason, leaving out the routine ones
        (waiting for the first values, calibrating, stopping); ``"control stale"`` counts the
        stale-control events.
    control_compute : dict
        Wall-clock time of the controller's ``step`` calls (same format, late beyond one
        ``Ts``): the headroom of the control period on this machine.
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
    robot_cycle_ms: float | None = None
    robot_clock: str = "uncalibrated"
    control_period: dict = field(default_factory=dict)
    control_latency: dict = field(default_factory=dict)
    vision_overruns: int = 0
    lost_replies: int = 0
    hold_counts: dict = field(default_factory=dict)
    control_compute: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when the run started and ended for one of the :data:`CLEAN_STOPS` reasons."""
        return self.started and self.stop_reason in CLEAN_STOPS

    def to_dict(self) -> dict:
        """The report as a plain dict of its fields (written by ``smcvs servo --stats-json``).

        Returns
        -------
        dict
            ``{field: value}`` for every field, nested dicts and lists copied, plus ``ok``.
        """
        return {**asdict(self), "ok": self.ok}

    def format(self) -> str:
        """The report as the lines ``smcvs servo`` prints.

        Returns
        -------
        str
            Stop reason; cycles answered and the robot's measured cycle; reply latency (ms)
            and late replies; control steps, their measured period and latency, vision
            samples; the timing counts (overruns, holds, stale-control events, late and lost
            replies); then, when there are any, anomalies, holds (the first ten), safety
            clamps, the final axis positions (deg) and the final task error.
        """
        lat = self.latency
        cyc = "not measured" if self.robot_cycle_ms is None else \
            f"{self.robot_cycle_ms:.3f} ms from the {self.robot_clock}"
        lines = [f"stop: {self.stop_reason}",
                 f"cycles answered: {self.cycles} of {self.received} datagrams received "
                 f"(robot cycle {cyc})",
                 f"reply latency: median {lat['median_ms']:.3f} ms, p99 {lat['p99_ms']:.3f} ms, "
                 f"max {lat['max_ms']:.3f} ms; late (> {lat['late_after_ms']:.1f} ms): {lat['late']}"]
        per, cl = self.control_period, self.control_latency
        ctl = f"control steps: {self.control_steps}"
        if per.get("count"):
            ctl += f", period median {per['median_ms']:.1f} ms (max {per['max_ms']:.1f} ms)"
        if cl.get("count"):
            ctl += f", latency median {cl['median_ms']:.1f} ms (max {cl['max_ms']:.1f} ms)"
        cc = self.control_compute
        if cc.get("count"):
            ctl += f", compute median {cc['median_ms']:.2f} ms (p99 {cc['p99_ms']:.2f} ms)"
        lines.append(ctl + f"; vision samples: {self.vision_samples} (errors {self.vision_errors})")
        holds = sum(self.hold_counts.values())
        lines.append(f"overruns: control {self.control_overruns}, vision {self.vision_overruns}; "
                     f"holds: {holds} (stale control {self.hold_counts.get('control stale', 0)}); "
                     f"late replies: {lat['late']} (runner), {self.lost_replies} (robot's Delay)")
        if self.anomalies:
            lines.append("anomalies: " + ", ".join(f"{k}={v}" for k, v in sorted(self.anomalies.items())))
        held = [h for h in self.holds if h[1] != "resumed" and not h[1].startswith(_ROUTINE_HOLDS)]
        if held:
            lines.append("held: " + "; ".join(f"t={t:.3f}s {r}" for t, r in held[:10]))
        if any(self.clamps.values()):
            lines.append("safety clamps: " + ", ".join(f"{k}={v}" for k, v in self.clamps.items() if v))
        if self.q_measured_deg is not None:
            lines.append("final q (deg): " + " ".join(f"{v:.4f}" for v in self.q_measured_deg))
        if self.task_error is not None:
            lines.append("final task error: " + " ".join(f"{v:.5f}" for v in self.task_error))
        return "\n".join(lines)


def _accepts(fn, name: str) -> bool:
    """Whether ``fn`` takes a keyword argument ``name`` (or ``**kwargs``)."""
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False
    return name in params or any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())


def _warm_up(codec: RsiCodec, options: RunnerOptions) -> None:
    """Run the per-datagram path a few times on a throwaway core, so that the robot's first
    datagrams do not pay for first calls (imports, caches) and are answered in time."""
    core = ServoCore(codec, options)
    q = np.deg2rad([0.0, -90.0, 90.0, 0.0, 90.0, 0.0])
    logger, level = log, log.level
    log.setLevel(logging.ERROR)
    try:
        n = options.calibration_cycles + 5
        for k in range(n):
            data = codec.build_state(1000 + 4 * k, q=q, q_setpoint=q, pose=np.zeros(6),
                                     pose_setpoint=np.zeros(6))
            core.accel = _Accel(np.zeros(6), 0.004 * k)
            core.handle(data, ("127.0.0.1", 1), 0.004 * k)
            core.dispatch()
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
                              axis_element=self.options.axis_element,
                              robot_type=self.options.robot_type)
        self.core = ServoCore(self.codec, self.options, setup.control_period, setup.q_start,
                              setup.start_tolerance, vision_period=setup.vision_period,
                              vision=setup.pose_source is not None)
        host, port = bind if bind is not None else (config.ip, config.port)
        check_address("bind" if bind is not None else "IP_NUMBER", host)
        self.sock, self.kernel_timestamps = open_udp(host, port)
        self.address = self.sock.getsockname()
        self.latency = LatencyStats(self.options.late_after or self.options.cycle)
        self.control_period = LatencyStats(1.5 * setup.control_period, capacity=1 << 14)
        self.control_compute = LatencyStats(setup.control_period, capacity=1 << 14)
        _warm_up(self.codec, self.options)
        self._stop = threading.Event()
        self._vision: _Sample | None = None
        self._vision_stale = self.options.vision_stale_after or 3.0 * setup.vision_period
        self._timed = _accepts(setup.controller.step, "t_measurement")
        self.control_steps = 0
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
        t_valid = None  # when the last valid robot datagram came (answered)
        invalid = 0  # datagrams received since then that were not valid
        calibrated = False
        while not core.finished:
            if self._stop.is_set() and not core.started.is_set():
                return
            now = time.monotonic()
            # Checked on every datagram, not only when the socket is silent: junk arriving
            # every few ms must not keep a dead session alive.
            if not core.started.is_set():
                if opts.wait_timeout is not None and now - t_wait > opts.wait_timeout:
                    core.finish_reason = "no robot datagram within wait_timeout"
                    log.warning("no valid robot datagram within %.2f s (%d invalid received)",
                                opts.wait_timeout, core.received)
                    return
            elif t_valid is not None and core.stop_sent and now - t_valid > 10 * core.clock.cycle:
                return  # the controller ended RSI after our Stop
            elif t_valid is not None and now - t_valid > opts.idle_timeout:
                core.finish_reason = "robot stopped sending" + (" valid datagrams" if invalid else "")
                log.warning("no valid robot datagram for %.2f s (%d invalid datagram%s received "
                            "meanwhile): the robot ended the session", now - t_valid, invalid,
                            "" if invalid == 1 else "s")
                return
            try:
                data, addr, t_kernel = recv_stamped(sock, self.kernel_timestamps)
            except socket.timeout:
                continue
            except OSError as exc:
                core.anomalies.note("socket_error", str(exc))
                continue
            t_recv_ns = time.time_ns()
            now = time.monotonic()
            kernel_ok = t_kernel is not None and 0 <= t_recv_ns - t_kernel < 10**9
            start_ns = t_kernel if kernel_ok else t_recv_ns
            reply = core.handle(data, addr, now, t_arrival=start_ns * 1e-9)
            if reply is None:
                invalid += 1
                continue
            try:
                sock.sendto(reply, addr)
            except OSError as exc:
                core.anomalies.note("socket_error", str(exc))
                continue
            t_valid = now
            invalid = 0
            self.latency.add(max(0, time.time_ns() - start_ns) * 1e-9)
            core.dispatch()
            if not calibrated and core.clock.calibrated:
                calibrated = True
                if opts.late_after is None:
                    self.latency.late_after = core.clock.cycle
        if not core.finish_reason:
            core.finish_reason = "finished"

    def _control_loop(self):
        if self.options.realtime:
            self.realtime["control"] = try_realtime_priority(70)
        core, setup = self.core, self.setup
        trigger = core.control_trigger
        reset = getattr(setup.controller, "reset", None)
        first, t_last = True, None
        while not core.finished and not self._stop.is_set():
            snap = trigger.take(0.05)
            if snap is None:
                continue
            try:
                if first:
                    first = False
                    if callable(reset):
                        try:
                            reset(snap.q.copy(), snap.t)
                        except Exception as exc:  # a broken controller must not take the link down
                            core.hold_request = f"controller reset failed: {type(exc).__name__}: {exc}"
                            log.exception("controller reset failed; holding")
                            return
                reason, sample = None, None
                if setup.pose_source is not None:
                    sample = self._vision
                    if sample is None:
                        reason = "waiting for vision"
                    elif snap.t - sample.stamp > self._vision_stale:
                        reason = "vision stale"
                if reason is None:
                    kwargs = {"t_measurement": sample.stamp} if self._timed and sample is not None else {}
                    try:
                        t_compute = time.perf_counter()
                        qdd = np.asarray(setup.controller.step(
                            snap.q.copy(), snap.qd_command.copy(), snap.t,
                            None if sample is None else sample.value, **kwargs),
                            dtype=float).reshape(-1)
                        self.control_compute.add(time.perf_counter() - t_compute)
                        if qdd.shape != (6,) or not np.all(np.isfinite(qdd)):
                            reason = "controller returned a non-finite or mis-shaped command"
                    except Exception as exc:
                        reason = f"controller error: {type(exc).__name__}: {exc}"
                if reason is None:
                    core.accel = _Accel(qdd, snap.t)
                    core.hold_request = None
                    self.control_steps += 1
                    if t_last is not None:
                        self.control_period.add(snap.t - t_last)
                    t_last = snap.t
                else:
                    if not reason.startswith("waiting"):
                        core.anomalies.note("control_fault", reason)
                    core.hold_request = reason
            finally:
                trigger.done()

    def _vision_loop(self):
        if self.options.realtime:
            self.realtime["vision"] = try_realtime_priority(60)
        src = self.setup.pose_source
        measure = src.measure if callable(getattr(src, "measure", None)) else src
        trigger = self.core.vision_trigger
        while not self.core.finished and not self._stop.is_set():
            snap = trigger.take(0.05)
            if snap is None:
                continue
            try:
                value = measure(snap.q.copy(), snap.t)
            except Exception as exc:
                self.vision_errors += 1
                self.core.anomalies.note("vision_error", f"{type(exc).__name__}: {exc}")
                value = None
            finally:
                trigger.done()
            if value is not None:
                self._vision = _Sample(value, snap.t)
                self.vision_samples += 1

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
        counts = Counter(r for _, r in core.holds
                         if r != "resumed" and not r.startswith(_ROUTINE_HOLDS))
        clock = core.clock
        return RunReport(
            started=core.started.is_set(), stop_reason=core.finish_reason or "finished",
            cycles=core.cycles, received=core.received, latency=self.latency.summary(),
            anomalies=dict(core.anomalies.counts), holds=list(core.holds),
            control_steps=self.control_steps, control_overruns=core.control_trigger.overruns,
            vision_samples=self.vision_samples, vision_errors=self.vision_errors,
            clamps={**core.integrator.clamps, "catch_up": core.catch_up},
            q_measured_deg=None if snap is None else np.rad2deg(snap.q).tolist(),
            q_command_deg=None if snap is None else np.rad2deg(snap.q_command).tolist(),
            task_error=err, kernel_timestamps=self.kernel_timestamps, realtime=dict(self.realtime),
            robot_cycle_ms=clock.cycle * 1e3 if clock.calibrated else None,
            robot_clock=clock.source, control_period=self.control_period.summary(),
            control_latency=core.control_latency.summary(),
            vision_overruns=core.vision_trigger.overruns, lost_replies=core.lost_replies,
            hold_counts=dict(counts), control_compute=self.control_compute.summary())
