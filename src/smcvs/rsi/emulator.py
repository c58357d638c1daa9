"""A KUKA KR C4 RSI emulator: the controller's side of the link, on loopback.

It plays what the real controller does during ``RSI_MOVECORR()``:

* it owns the IPOC clock and, every cycle (4 ms), sends the configured state to the PC
  (``AIPos``/``ASPos`` of the simulated arm, ``RIst``/``RSol`` from the KR6 R900 model,
  ``Delay``, zeros for other configured elements);
* it waits for the reply until the next cycle and validates it: well-formed, ``<Sen
  Type=SENTYPE>``, the IPOC of the current cycle, every configured element present with a
  finite value, nothing unconfigured, the corrected setpoint inside the joint limits and
  reachable at the axes' rated speed;
* a valid reply sets the correction (absolute: offset from the start position, relative:
  increment); a late, missing or invalid one counts in ``Delay`` and the configured
  ``HOLDON`` applies (hold the last value, else 0);
* after ``timeout`` faulty cycles it breaks the connection, as the real controller does
  (the ETHERNET object's ``Timeout`` parameter); a reply with ``Stop`` set ends the run;
* the six axes are position-controlled with a first-order lag and the rated speed limits.

Cartesian corrections (``RKorr``) are validated but not applied (joint corrections only).
"""

from __future__ import annotations

import logging
import math
import select
import threading
import time
from collections import Counter
from dataclasses import asdict, dataclass, field

import numpy as np

from .._validate import as_vector, choice, positive
from ..errors import ParameterError
from ..robot.kuka import QD_MAX_DEG, QLIM_DEG, KukaKR6R900
from ..spatial import inv
from ._udp import check_address, open_udp, recv_stamped
from .config import RsiConfig
from .messages import RsiCodec, RsiMessageError
from .timing import LatencyStats, fast_thread_switching, frozen_gc, try_realtime_priority

__all__ = ["EmulatorCore", "RsiEmulator", "EmulatorReport", "HOME_DEG", "kuka_abc"]

log = logging.getLogger("smcvs.rsi.emulator")

#: KUKA's usual home posture (deg).
HOME_DEG = np.array([0.0, -90.0, 90.0, 0.0, 90.0, 0.0])


def kuka_abc(T: np.ndarray) -> np.ndarray:
    """``[x, y, z, A, B, C]`` (m, rad) of a transform, with KUKA's R = Rz(A) Ry(B) Rx(C).

    This is the convention of the controller's ``RIst`` / ``RSol`` (A about z, B about y, C
    about x), not the compact ``[x, y, z, a, b, g]`` of docs/conventions.md sec. 3 (R = Rx Ry Rz).

    Parameters
    ----------
    T : ndarray (4, 4)
        Homogeneous transform (translation in m), e.g. the flange pose in the robot's base
        frame.

    Returns
    -------
    ndarray (6,)
        Translation (m) and the angles A, B, C (rad), B in [-pi/2, pi/2].
    """
    R = T[:3, :3]
    b = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    a = math.atan2(R[1, 0], R[0, 0])
    c = math.atan2(R[2, 1], R[2, 2])
    return np.array([T[0, 3], T[1, 3], T[2, 3], a, b, c])


class EmulatorCore:
    """The controller's cycle logic without sockets (tested directly).

    Parameters
    ----------
    codec : RsiCodec
        Built strict (unexpected reply elements are invalid).
    cycle : float
        Interpolation cycle (s).
    q0 : array_like (6,)
        Start position (rad).
    lag : float
        Time constant of the axes' first-order lag (s).
    timeout : int
        Budget of faulty cycles before the connection breaks.
    timeout_mode : {"total", "consecutive"}
        Whether the budget counts all faulty cycles or only consecutive ones.
    correction_mode : {"absolute", "relative"}
        How an axis correction is applied, as the program's ``RSI_ON(#ABSOLUTE)`` /
        ``RSI_ON(#RELATIVE)``: an offset from ``q0``, or an increment added every cycle.
    ipoc0 : int
        First IPOC.
    ipoc_step : int, optional
        IPOC increase per cycle; default the cycle in milliseconds (at least 1), as KUKA's
        controllers count. Another value emulates a robot side whose IPOC is not a
        millisecond clock (e.g. 1: a cycle counter).
    """

    def __init__(self, codec: RsiCodec, cycle: float = 0.004, q0=None, lag: float = 0.012,
                 timeout: int = 100, timeout_mode: str = "total",
                 correction_mode: str = "absolute", ipoc0: int = 1_000_000,
                 ipoc_step: int | None = None):
        if codec.axis_element is None:
            raise ParameterError("rsi_config", codec.config.source,
                                 "RECEIVE needs an axis-correction group A1..A6")
        self.codec = codec
        self.cycle = positive("cycle", cycle)
        self.lag = positive("lag", lag)
        if not isinstance(timeout, int) or timeout < 1:
            raise ParameterError("timeout", timeout, "must be an integer >= 1")
        self.timeout = timeout
        self.timeout_mode = choice("timeout_mode", timeout_mode, ("total", "consecutive"))
        self.correction_mode = choice("correction_mode", correction_mode, ("absolute", "relative"))
        q0 = np.deg2rad(HOME_DEG) if q0 is None else as_vector("q0", q0, 6)
        self.q_lo, self.q_hi = np.deg2rad(QLIM_DEG)
        if np.any(q0 < self.q_lo) or np.any(q0 > self.q_hi):
            raise ParameterError("q0", np.rad2deg(q0).tolist(), "must be inside the KR6 R900 joint limits (deg)")
        self.qd_max = np.deg2rad(QD_MAX_DEG)
        self.robot = KukaKR6R900()
        self._base_inv = inv(self.robot.base)
        self._fk = codec.config.send_element("RIst") is not None or \
            codec.config.send_element("RSol") is not None
        self.q_start = q0.copy()       # position at RSI start: reference of absolute corrections
        self.q = q0.copy()             # actual axis positions
        self.setpoint = q0.copy()      # commanded axis positions (start + correction)
        self.correction = np.zeros(6)  # current correction (rad), absolute or accumulated
        self.ipoc = int(ipoc0)
        if ipoc_step is None:
            ipoc_step = max(1, round(self.cycle * 1000))
        if isinstance(ipoc_step, bool) or not isinstance(ipoc_step, int) or ipoc_step < 1:
            raise ParameterError("ipoc_step", ipoc_step, "must be an integer >= 1")
        self._ipoc_step = ipoc_step
        self.cycles = 0
        self.accepted = 0
        self.faulty = 0
        self.consecutive_faulty = 0
        self.late = 0
        self.invalid = Counter()
        self.broken = False
        self.stopped_by_sensor = False
        self._answered = False
        self._closed = True
        self._cart_warned = False
        self._holdon = {f.attribute: f.holdon for f in
                        codec.config.receive_element(codec.axis_element).fields}

    @property
    def done(self) -> bool:
        """True once the connection is broken or the sensor asked to stop."""
        return self.broken or self.stopped_by_sensor

    def next_datagram(self) -> bytes:
        """Start a cycle: advance the IPOC and return the state datagram to send."""
        self.ipoc += self._ipoc_step
        self.cycles += 1
        self._answered = False
        self._closed = False
        pose = pose_set = None
        if self._fk:
            pose = kuka_abc(self._base_inv @ self.robot.fkine(self.q))
            pose_set = kuka_abc(self._base_inv @ self.robot.fkine(self.setpoint))
        return self.codec.build_state(self.ipoc, q=self.q, q_setpoint=self.setpoint, pose=pose,
                                      pose_setpoint=pose_set, delay=self.faulty)

    def offer_reply(self, data: bytes) -> bool:
        """Validate a reply received during the current cycle; True if it was accepted.

        An accepted reply sets the correction and the axis setpoint (``q_start`` plus the
        absolute correction, or the previous correction plus the increment); a ``Stop`` set
        in it ends the run after this cycle. A rejected one is counted in ``invalid`` by kind
        (the cycle then stays unanswered unless a valid reply follows in time).

        Parameters
        ----------
        data : bytes
            The UDP payload received before the cycle's deadline.

        Returns
        -------
        bool
            True when the reply was well-formed, answered the current IPOC for the first
            time, and its setpoint is inside the joint limits and at most one cycle at the
            axes' rated speed away from the previous setpoint; False otherwise (``late_reply``, ``bad_ipoc``,
            ``duplicate_reply``, ``out_of_range``, ``too_fast`` or a message error).
        """
        try:
            reply = self.codec.parse_reply(data)
        except RsiMessageError as exc:
            return self._reject(exc.kind, exc.detail)
        if self._closed and reply.ipoc <= self.ipoc:
            self.late += 1
            return self._reject("late_reply", f"IPOC {reply.ipoc} answered after its cycle ended")
        if reply.ipoc != self.ipoc:
            if reply.ipoc < self.ipoc:
                self.late += 1
                return self._reject("late_reply", f"IPOC {reply.ipoc} answered during {self.ipoc}")
            return self._reject("bad_ipoc", f"IPOC {reply.ipoc} not sent yet (current {self.ipoc})")
        if self._answered:
            return self._reject("duplicate_reply", f"second reply for IPOC {self.ipoc}")
        corr = reply.axis_correction
        new_corr = corr if self.correction_mode == "absolute" else self.correction + corr
        target = self.q_start + new_corr
        if np.any(target < self.q_lo) or np.any(target > self.q_hi):
            return self._reject("out_of_range", f"setpoint {np.round(np.rad2deg(target), 3).tolist()} "
                                "deg outside the joint limits")
        if np.any(np.abs(target - self.setpoint) > self.qd_max * self.cycle * 1.0001):
            return self._reject("too_fast", "correction step beyond the axes' rated speed")
        if reply.cartesian_correction is not None and np.any(reply.cartesian_correction) \
                and not self._cart_warned:
            self._cart_warned = True
            log.warning("Cartesian corrections are not applied by the emulator")
        self._answered = True
        self.accepted += 1
        self.correction = new_corr
        self.setpoint = target
        if reply.stop:
            self.stopped_by_sensor = True
        return True

    def offer_late(self, data: bytes) -> bool:
        """A reply that reached the machine after its cycle's deadline: counted, never applied.

        Parameters
        ----------
        data : bytes
            The UDP payload, received (kernel time stamp) after the deadline of its cycle.

        Returns
        -------
        bool
            Always False: the reply is counted in ``late`` and ``invalid["late_reply"]`` (or,
            if malformed or for an IPOC not sent yet, under that kind instead).
        """
        try:
            reply = self.codec.parse_reply(data)
        except RsiMessageError as exc:
            return self._reject(exc.kind, exc.detail)
        if reply.ipoc > self.ipoc:
            return self._reject("bad_ipoc", f"IPOC {reply.ipoc} not sent yet (current {self.ipoc})")
        self.late += 1
        return self._reject("late_reply", f"IPOC {reply.ipoc} arrived after its deadline")

    def end_cycle(self) -> None:
        """Close the cycle: count a missing reply, apply HOLDON, move the axes one cycle."""
        self._closed = True
        if not self._answered:
            self.faulty += 1
            self.consecutive_faulty += 1
            if self.correction_mode == "absolute":
                hold = np.array([self._holdon.get(f"A{i}", True) for i in range(1, 7)])
                self.correction = np.where(hold, self.correction, 0.0)
            # relative: a missing increment is simply not applied
            self.setpoint = self.q_start + self.correction
            budget = self.faulty if self.timeout_mode == "total" else self.consecutive_faulty
            if budget >= self.timeout and not self.broken:
                self.broken = True
                log.error("RSI connection broken: %d faulty cycles (timeout %d)", budget, self.timeout)
        else:
            self.consecutive_faulty = 0
        alpha = 1.0 - math.exp(-self.cycle / self.lag)
        step = np.clip((self.setpoint - self.q) * alpha, -self.qd_max * self.cycle, self.qd_max * self.cycle)
        self.q = self.q + step

    def _reject(self, kind: str, detail: str) -> bool:
        self.invalid[kind] += 1
        n = self.invalid[kind]
        if n & (n - 1) == 0:
            log.warning("invalid reply %s (%d so far): %s", kind, n, detail[:200])
        return False


@dataclass
class EmulatorReport:
    """What the emulator saw (printed by ``smcvs rsi-emulator``).

    Returned by :meth:`RsiEmulator.run`.

    Parameters
    ----------
    stop_reason : str
        Why the run ended: ``"finished"``, ``"stop requested"``, ``"max_cycles reached"``,
        ``"duration reached"``, ``"interrupted"``, ``"stopped by the sensor (Stop)"`` or
        ``"connection broken: ..."``.
    cycles : int
        Interpolation cycles run (datagrams sent to the PC).
    accepted : int
        Valid replies applied.
    faulty : int
        Cycles that got no valid reply in time (the controller's ``Delay`` counter).
    late : int
        Replies that arrived after their cycle's deadline.
    invalid : dict
        Rejected replies by kind (:data:`~smcvs.rsi.messages.MESSAGE_ERRORS` and
        ``late_reply``, ``bad_ipoc``, ``duplicate_reply``, ``out_of_range``, ``too_fast``,
        ``socket_error``).
    broken : bool
        The faulty-cycle budget (``timeout``) was exhausted: the connection broke.
    stopped_by_sensor : bool
        A valid reply had ``Stop`` set.
    round_trip : dict
        Time from sending a datagram to the kernel's receipt of its valid reply, as
        :meth:`~smcvs.rsi.timing.LatencyStats.summary` (``median_ms``, ``p99_ms``,
        ``max_ms``, ...; late after one cycle).
    period : dict
        Time between two consecutive datagrams sent, same format (late after 1.5 cycles).
    q_deg : list of float
        Final actual axis positions A1..A6 (deg).
    overruns : int
        Cycles the emulator itself sent more than a quarter cycle late (it then re-anchors
        its clock).
    trajectory : dict
        With ``record=True``: ``t`` (s since the start, one per cycle), ``q`` and
        ``setpoint`` (rad, one row of six per cycle); else empty.
    """

    stop_reason: str
    cycles: int
    accepted: int
    faulty: int
    late: int
    invalid: dict
    broken: bool
    stopped_by_sensor: bool
    round_trip: dict
    period: dict
    q_deg: list
    overruns: int = 0
    trajectory: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The report as a plain dict of its fields (written by ``smcvs rsi-emulator --stats-json``).

        Returns
        -------
        dict
            ``{field: value}`` for every field, nested dicts and lists copied.
        """
        return asdict(self)

    def format(self) -> str:
        """The report as the lines ``smcvs rsi-emulator`` prints.

        Returns
        -------
        str
            Stop reason; cycles, valid replies, faulty cycles and late replies; the invalid
            replies by kind (if any); round-trip and cycle-period statistics (ms); the final
            axis positions (deg), one item a line.
        """
        rt = self.round_trip
        per = self.period
        lines = [f"stop: {self.stop_reason}",
                 f"cycles: {self.cycles}, valid replies: {self.accepted}, faulty cycles (Delay): {self.faulty}, "
                 f"late replies: {self.late}",
                 f"round trip: median {rt['median_ms']:.3f} ms, p99 {rt['p99_ms']:.3f} ms, max {rt['max_ms']:.3f} ms",
                 f"cycle period: median {per['median_ms']:.3f} ms, max {per['max_ms']:.3f} ms "
                 f"(emulator overruns: {self.overruns})",
                 "final q (deg): " + " ".join(f"{v:.4f}" for v in self.q_deg)]
        if self.invalid:
            lines.insert(2, "invalid replies: " + ", ".join(f"{k}={v}" for k, v in sorted(self.invalid.items())))
        return "\n".join(lines)


class RsiEmulator:
    """The emulator on a UDP socket, sending to the runner at ``target``.

    Parameters
    ----------
    config : RsiConfig
        The link's configuration (the same file as the PC's): what the emulator sends and
        expects back.
    target : (host, port), optional
        Where the PC listens; default ``(IP_NUMBER, PORT)``.
    bind : (host, port)
        The emulator's own address (default: loopback, any port).
    cycle, q0, lag, timeout, timeout_mode, correction_mode, ipoc_step :
        See :class:`EmulatorCore`.
    precision : int
        Digits after the decimal point in the state datagrams (the RSI ``Precision``).
    max_cycles : int, optional
        End the run after this many cycles (``"max_cycles reached"``); default no limit.
    duration : float, optional
        End the run after this long (s of the emulator's clock); default no limit.
    record : bool
        Keep the trajectory (time, q, setpoint) in the report.
    realtime : bool
        Try SCHED_FIFO for the emulator's loop.
    axis_element : str, optional
        The RECEIVE group carrying the axis corrections, when several have attributes A1..A6.
    """

    def __init__(self, config: RsiConfig, target: tuple[str, int] | None = None,
                 bind: tuple[str, int] = ("127.0.0.1", 0), cycle: float = 0.004, q0=None,
                 lag: float = 0.012, timeout: int = 100, timeout_mode: str = "total",
                 correction_mode: str = "absolute", precision: int = 4,
                 max_cycles: int | None = None, duration: float | None = None,
                 record: bool = False, realtime: bool = False, axis_element: str | None = None,
                 ipoc_step: int | None = None):
        self.codec = RsiCodec(config, state_decimals=precision, strict=True, axis_element=axis_element)
        self.core = EmulatorCore(self.codec, cycle=cycle, q0=q0, lag=lag, timeout=timeout,
                                 timeout_mode=timeout_mode, correction_mode=correction_mode,
                                 ipoc_step=ipoc_step)
        host, port = target if target is not None else (config.ip, config.port)
        check_address("target" if target is not None else "IP_NUMBER", host)
        self.target = (host, int(port))
        check_address("bind", bind[0])
        if max_cycles is not None and (not isinstance(max_cycles, int) or max_cycles < 1):
            raise ParameterError("max_cycles", max_cycles, "must be an integer >= 1")
        self.max_cycles = max_cycles
        self.duration = None if duration is None else positive("duration", duration)
        self.record = record
        self.realtime = realtime
        self.sock, self.stamped = open_udp(bind[0], bind[1])
        self.overruns = 0
        self._stop = threading.Event()

    def request_stop(self) -> None:
        """End the run after the current cycle (thread-safe)."""
        self._stop.set()

    def run(self) -> EmulatorReport:
        """Run cycles until the end; return the :class:`EmulatorReport`.

        A reply is on time when the kernel received it before the cycle's deadline (kernel
        timestamps), so that a late wake-up of the emulator itself is not blamed on the PC. If
        the emulator sends more than a quarter cycle late, it re-anchors its clock and counts
        an ``overrun`` (the PC then still gets a full cycle).
        """
        core, sock = self.core, self.sock
        cycle = core.cycle
        rtt = LatencyStats(late_after=cycle)
        period = LatencyStats(late_after=1.5 * cycle)
        traj_t, traj_q, traj_s = [], [], []
        reason = "finished"
        self.overruns = 0
        if self.realtime:
            try_realtime_priority(85)
        sock.setblocking(False)
        t_prev_send = None
        try:
            with fast_thread_switching(), frozen_gc():
                t_start = time.perf_counter()  # after the collection frozen_gc makes
                t_next = t_start
                while True:
                    if self._stop.is_set():
                        reason = "stop requested"
                        break
                    if self.max_cycles is not None and core.cycles >= self.max_cycles:
                        reason = "max_cycles reached"
                        break
                    if self.duration is not None and t_next - t_start >= self.duration:
                        reason = "duration reached"
                        break
                    self._drain(None)  # whatever arrives between cycles is late
                    datagram = core.next_datagram()
                    try:
                        sock.sendto(datagram, self.target)
                    except OSError as exc:
                        log.warning("send failed: %s", exc)
                    # Stamped after sendto: on loopback the datagram is queued at the PC by then,
                    # so a preemption of the emulator before the call is not charged to the PC.
                    t_send = time.perf_counter()
                    wall_send = time.time_ns()
                    if t_send - t_next > 0.25 * cycle:
                        self.overruns += 1
                        t_next = t_send
                    if t_prev_send is not None:
                        period.add(t_send - t_prev_send)
                    t_prev_send = t_send
                    deadline = t_next + cycle
                    wall_deadline = wall_send + int((deadline - t_send) * 1e9)
                    while True:
                        remaining = deadline - time.perf_counter()
                        if remaining <= 0:
                            break
                        ready, _, _ = select.select([sock], [], [], remaining)
                        if ready:
                            self._drain(wall_deadline, rtt, wall_send)
                    self._drain(wall_deadline, rtt, wall_send)  # arrived in time, read late
                    core.end_cycle()
                    if self.record:
                        traj_t.append(core.cycles * cycle)
                        traj_q.append(core.q.copy())
                        traj_s.append(core.setpoint.copy())
                    if core.broken:
                        reason = "connection broken: faulty-packet budget (timeout) exhausted"
                        break
                    if core.stopped_by_sensor:
                        reason = "stopped by the sensor (Stop)"
                        break
                    t_next = deadline
        except KeyboardInterrupt:
            reason = "interrupted"
        finally:
            sock.close()
        traj = {}
        if self.record and traj_t:
            traj = {"t": traj_t, "q": np.array(traj_q).tolist(), "setpoint": np.array(traj_s).tolist()}
        return EmulatorReport(stop_reason=reason, cycles=core.cycles, accepted=core.accepted,
                              faulty=core.faulty, late=core.late, invalid=dict(core.invalid),
                              broken=core.broken, stopped_by_sensor=core.stopped_by_sensor,
                              round_trip=rtt.summary(), period=period.summary(),
                              q_deg=np.rad2deg(core.q).tolist(), overruns=self.overruns,
                              trajectory=traj)

    def _drain(self, wall_deadline, rtt=None, wall_send=0) -> None:
        """Offer every datagram waiting in the socket; those the kernel received after
        ``wall_deadline`` (or all, when it is None: between cycles) are late."""
        while True:
            try:
                data, _addr, t_kernel = recv_stamped(self.sock, self.stamped)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                self.core._reject("socket_error", str(exc))
                return
            t_arrival = time.time_ns() if t_kernel is None else t_kernel
            if wall_deadline is None or t_arrival > wall_deadline:
                self.core.offer_late(data)
            elif self.core.offer_reply(data) and rtt is not None:
                rtt.add(max(0, t_arrival - wall_send) * 1e-9)
