"""The server thread's logic for one datagram, without sockets: :class:`ServoCore` (adopt the
robot's position, integrate the commanded accelerations, hold, brake, release the vision and
control jobs on the robot's time grid) and the immutable :class:`Snapshot` it publishes.
:class:`~smcvs.rsi.runner.ServoRunner` drives it from a UDP socket; the tests drive it directly."""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import positive
from ..errors import ParameterError
from ..robot.kuka import QD_MAX_DEG, QLIM_DEG
from .messages import AXES, RsiCodec, RsiMessageError
from .safety import CommandIntegrator
from .timing import LatencyStats, RobotClock, Trigger
from .report import _ROUTINE_HOLDS
from .setup import RunnerOptions, ServoSetup

__all__ = ["ServoCore", "Snapshot"]

log = logging.getLogger("smcvs.rsi")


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
        See :class:`~smcvs.rsi.setup.ServoSetup`.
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
