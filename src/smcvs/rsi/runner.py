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
to rest and keeps the position) whenever the control or vision values are stale (or, with
``ServoSetup.hold_without_pose``, at the first control step after the pose source has no pose), the
controller fails or returns NaN, or a robot datagram is implausible; it enforces joint limits
and a maximum correction per cycle; it answers only the robot that started the session,
only with increasing IPOCs; it stops cleanly (brake, then ``Stop`` if configured) on a stop
request, Ctrl-C, or the end of the run.

"""

from __future__ import annotations

import inspect
import logging
import signal
import socket
import threading
import time
from collections import Counter

import numpy as np

from ..errors import ParameterError
from ._udp import check_address, open_udp, recv_stamped
from .config import RsiConfig
from .messages import RsiCodec, RsiMessageError
from .report import _ROUTINE_HOLDS, CLEAN_STOPS, RunReport  # noqa: F401 (CLEAN_STOPS: re-export)
from .servo_core import ServoCore, Snapshot, _Accel, _Sample  # noqa: F401 (Snapshot: re-export)
from .setup import PoseSource, RunnerOptions, ServoController, ServoSetup  # noqa: F401
from .timing import LatencyStats, fast_thread_switching, frozen_gc, try_realtime_priority

# The runner's parts (ServoSetup, RunnerOptions, ServoCore, RunReport, ...) live in their own
# modules and stay importable from here, as before the split.
__all__ = ["ServoRunner"]

log = logging.getLogger("smcvs.rsi")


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
        self.control_held: Counter = Counter()  # control ticks that held, by reason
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
        """Serve until the run ends; return the :class:`~smcvs.rsi.report.RunReport`.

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
                    elif sample.value is None:  # hold_without_pose: the source has no pose
                        reason = "no pose"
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
                    self.control_held[reason.split(":")[0]] += 1
                    if not reason.startswith(("waiting", "no pose")):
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
            elif self.setup.hold_without_pose and self._vision is not None:
                self._vision = _Sample(None, snap.t)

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
            hold_counts=dict(counts), control_compute=self.control_compute.summary(),
            control_held=dict(self.control_held))
