"""What happened during a servo run: :class:`RunReport` (printed by ``smcvs servo``) and the
stop reasons that count as a clean end (:data:`CLEAN_STOPS`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from .timing import LatencyStats

__all__ = ["RunReport", "CLEAN_STOPS"]

#: Stop reasons of a run that ended as asked (``smcvs servo`` exits 0); any other reason (the
#: robot stopped sending, it was not at the start position, it never came) exits 1.
CLEAN_STOPS = ("finished", "stop requested", "interrupted", "max_cycles reached",
               "duration reached")
#: Hold reasons that are part of a normal run (not counted as holds in the report).
_ROUTINE_HOLDS = ("waiting", "stop requested", "calibrating")


@dataclass
class RunReport:
    """What happened during a run (also printed by ``smcvs servo``).

    Returned by :meth:`~smcvs.rsi.runner.ServoRunner.run`.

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
    control_held : dict
        Control ticks on which the control thread held instead of using a command, by reason
        (``"waiting for vision"``, ``"no pose"``, ``"vision stale"``, ``"controller error"``,
        ...): every control tick taken is a step or a held tick, ``control_steps +
        sum(control_held)``; the ticks skipped are the ``control_overruns``.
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
    control_held: dict = field(default_factory=dict)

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
        if self.control_held:
            lines.append(f"control ticks held: {sum(self.control_held.values())} ("
                         + ", ".join(f"{k} {v}" for k, v in sorted(self.control_held.items()))
                         + ")")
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
