"""The ``smcvs servo`` and ``smcvs rsi-emulator`` commands (registered by :mod:`smcvs.cli`).

``register(subparsers)`` adds both subcommands; each sets ``func`` to a handler that returns
the exit status (0 success, 1 the run failed, 2 bad input). The module also runs standalone:
``python -m smcvs.cli.servo servo ...``.

Controllers for ``servo``: ``test-joint-pd`` and ``test-joint-sweep`` (built-in stand-ins for
tests and benchmarks); every other name is looked up through
``smcvs.scenarios.build_rsi_setup(scenario, controller, ts) -> smcvs.rsi.ServoSetup``, which
builds the controller with the period ``--ts`` (one source for every period).

``smcvs servo`` exits 0 when the run ended as asked (duration, cycles, Ctrl-C, a stop request),
1 when it failed (the robot stopped sending, was not at the start position, never came; the
reason is printed), 2 on bad input.
"""

from __future__ import annotations

import json
import logging
import sys
import threading

import numpy as np

from ..errors import ParameterError
from ._common import read_toml

__all__ = ["register", "main", "TEST_CONTROLLERS"]

#: Controllers available without the scenario hook (tests and benchmarks only).
TEST_CONTROLLERS = ("test-joint-pd", "test-joint-sweep")


def register(subparsers) -> None:
    """Add ``servo`` and ``rsi-emulator`` to an argparse ``subparsers`` object.

    ``servo`` runs the RSI servo runner (the external PC of paper Sec. 11) and sets ``func`` to
    ``servo_command``; ``rsi-emulator`` emulates the KUKA controller's RSI side on loopback
    and sets ``func`` to ``emulator_command``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers()`` returned; the two subparsers are added to it.
    """
    p = subparsers.add_parser(
        "servo", help="run the RSI servo runner (the external PC of paper Sec. 11)",
        description="Bind the configured UDP port, wait for the KUKA controller (or the "
                    "emulator) and servo: server thread every RSI cycle, control thread every "
                    "Ts, vision thread. Ctrl-C stops cleanly.")
    p.add_argument("--rsi-config", required=True, metavar="XML",
                   help="the controller's RSI EthernetConfig.xml")
    p.add_argument("--scenario", default="none",
                   help="positioning, tracking, experiment-positioning or experiment-tracking "
                        "(none for the test controllers)")
    p.add_argument("--controller", required=True,
                   help=f"controller name ({', '.join(TEST_CONTROLLERS)} or a paper controller)")
    p.add_argument("--config", metavar="TOML",
                   help="scenario overrides, as smcvs run --config (gains, q0, csMo, and for "
                        "the experiment scenarios derivative and derivative_options, e.g. the "
                        "observer's R of smcvs calibrate pose-noise)")
    p.add_argument("--goal-deg", type=float, nargs=6, metavar=("A1", "A2", "A3", "A4", "A5", "A6"),
                   help="goal posture of test-joint-pd (deg)")
    p.add_argument("--bind", default=None, metavar="IP", help="listen address (default: IP_NUMBER)")
    p.add_argument("--port", type=int, default=None, help="listen port (default: PORT)")
    p.add_argument("--correction-mode", choices=("absolute", "relative"), default="absolute",
                   help="as started on the controller by RSI_ON(#ABSOLUTE|#RELATIVE)")
    p.add_argument("--correction-element", default=None, metavar="NAME",
                   help="RECEIVE group with A1..A6 to use when there are several (e.g. AKorr)")
    p.add_argument("--cycle-ms", type=float, default=4.0,
                   help="configured RSI cycle (ms); the robot's cycle is measured from its IPOC "
                        "and integrated with (a warning says when they differ)")
    p.add_argument("--ts", type=float, default=None,
                   help="control period Ts (s of robot time) the controller is built with; default "
                        "the scenario's servo period (0.02 for positioning and tracking), 0.1 for the "
                        "test controllers")
    p.add_argument("--vision-period", type=float, default=None, help="vision period (s); default Ts")
    p.add_argument("--max-step-deg", type=float, default=0.1,
                   help="maximum correction per cycle (deg), bounds the joint speed")
    p.add_argument("--margin-deg", type=float, default=2.0, help="distance kept from the joint limits (deg)")
    p.add_argument("--qdd-max", type=float, default=5.0, help="largest accepted acceleration (rad/s^2)")
    p.add_argument("--brake-accel", type=float, default=5.0, help="deceleration when holding (rad/s^2)")
    p.add_argument("--stale-after", type=float, default=None,
                   help="control values older than this (s of robot time) are stale: hold "
                        "(default 3 Ts)")
    p.add_argument("--idle-timeout", type=float, default=1.0,
                   help="end the run (exit 1) when no valid robot datagram came for this long (s)")
    p.add_argument("--duration", type=float, default=None,
                   help="stop cleanly after this long (s of robot time)")
    p.add_argument("--max-cycles", type=int, default=None, help="stop cleanly after this many cycles")
    p.add_argument("--wait", type=float, default=None, help="give up waiting for the robot after (s)")
    p.add_argument("--realtime", action="store_true", help="try SCHED_FIFO thread priorities")
    p.add_argument("--stats-json", default=None, metavar="PATH", help="write the run report as JSON")
    p.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    from .servo_camera import add_camera_arguments
    add_camera_arguments(p)
    p.set_defaults(func=servo_command)

    e = subparsers.add_parser(
        "rsi-emulator", help="emulate the KUKA controller's RSI side on loopback",
        description="Send the configured state every cycle to IP_NUMBER:PORT, apply the "
                    "corrections to a simulated KR6 R900, validate every reply and break the "
                    "connection after the timeout budget of faulty cycles.")
    e.add_argument("--rsi-config", required=True, metavar="XML", help="RSI EthernetConfig.xml")
    e.add_argument("--cycle-ms", type=float, default=4.0, help="interpolation cycle (ms)")
    e.add_argument("--correction-element", default=None, metavar="NAME",
                   help="RECEIVE group with A1..A6 to apply when there are several")
    e.add_argument("--host", default=None, metavar="IP", help="runner address (default: IP_NUMBER)")
    e.add_argument("--port", type=int, default=None, help="runner port (default: PORT)")
    e.add_argument("--q0-deg", type=float, nargs=6, default=None,
                   metavar=("A1", "A2", "A3", "A4", "A5", "A6"), help="start posture (deg)")
    e.add_argument("--lag-ms", type=float, default=12.0, help="time constant of the axes (ms)")
    e.add_argument("--timeout", type=int, default=100,
                   help="faulty cycles before the connection breaks (ETHERNET Timeout)")
    e.add_argument("--timeout-mode", choices=("total", "consecutive"), default="total")
    e.add_argument("--correction-mode", choices=("absolute", "relative"), default="absolute")
    e.add_argument("--precision", type=int, default=4, help="decimals of the state values")
    e.add_argument("--duration", type=float, default=None, help="run this long (s)")
    e.add_argument("--max-cycles", type=int, default=None, help="run this many cycles")
    e.add_argument("--ipoc-step", type=int, default=None,
                   help="IPOC increase per cycle (default: the cycle in ms, as KUKA's controllers)")
    e.add_argument("--record", action="store_true",
                   help="keep the axis trajectory (t, q, setpoint) in the --stats-json report")
    e.add_argument("--realtime", action="store_true", help="try SCHED_FIFO priority")
    e.add_argument("--stats-json", default=None, metavar="PATH", help="write the report as JSON")
    e.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    e.set_defaults(func=emulator_command)


def _logging(level: str) -> None:
    root = logging.getLogger()
    if not root.handlers:
        logging.basicConfig(level=level, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    logging.getLogger("smcvs").setLevel(level)


def _fail(exc: ParameterError) -> int:
    print(f"smcvs: error: {exc}", file=sys.stderr)
    return 2


def _write_json(path: str | None, data: dict) -> None:
    if path:  # atomically: a killed run never leaves a half-written report
        from .._io import write_json
        write_json(path, json.loads(json.dumps(data, default=float)))


def build_setup(scenario: str, controller: str, goal_deg=None, ts: float | None = None,
                vision_period: float | None = None, overrides: dict | None = None):
    """The :class:`~smcvs.rsi.ServoSetup` for a scenario and controller name, built with its
    periods.

    Parameters
    ----------
    scenario : str
        ``"none"`` for the test controllers, else a scenario of
        :func:`smcvs.scenarios.build_rsi_setup`.
    controller : str
        One of :data:`TEST_CONTROLLERS` or a paper controller name.
    goal_deg : sequence of 6 floats, optional
        Goal posture of ``test-joint-pd`` (deg).
    ts : float, optional
        Control period (s): the controller and the runner's control thread both get it;
        default the scenario's servo period (0.1 s for the test controllers).
    vision_period : float, optional
        Vision period (s); default ``ts``.
    overrides : dict, optional
        Scenario parameters replaced (``smcvs servo --config``), as for
        :func:`smcvs.scenarios.build_rsi_setup`; not with the test controllers.

    Returns
    -------
    smcvs.rsi.ServoSetup
        The controller, pose source, periods and start posture.

    Raises
    ------
    smcvs.errors.ParameterError
        For an unknown or inconsistent name, a missing goal, or a non-positive period.
    """
    from ..rsi.setup import ServoSetup
    from ..rsi.testing import JointPDTestController, SweepTestController

    if ts is not None:
        ts = _positive("ts", ts)
    if vision_period is not None:
        vision_period = _positive("vision-period", vision_period)
    if controller in TEST_CONTROLLERS:
        if scenario not in ("none", "", None):
            raise ParameterError("scenario", scenario, f"must be 'none' with controller {controller}")
        if overrides:
            raise ParameterError("config", sorted(overrides), "scenario overrides do not apply "
                                 f"to controller {controller}")
        periods = {"control_period": 0.1 if ts is None else ts, "vision_period": vision_period}
        if controller == "test-joint-pd":
            if goal_deg is None:
                raise ParameterError("goal-deg", None, "is required by controller test-joint-pd")
            return ServoSetup(JointPDTestController(np.deg2rad(goal_deg)), name="test-joint-pd",
                              **periods)
        return ServoSetup(SweepTestController(), name="test-joint-sweep", **periods)
    try:
        from ..scenarios.servo import build_rsi_setup
    except ImportError:
        raise ParameterError("controller", controller,
                             "needs smcvs.scenarios.build_rsi_setup, which is not available yet; "
                             f"available now: {', '.join(TEST_CONTROLLERS)}") from None
    setup = build_rsi_setup(scenario, controller, ts, overrides=overrides,
                            vision_period=vision_period)
    if not isinstance(setup, ServoSetup):
        raise ParameterError("scenario", scenario, "build_rsi_setup did not return a ServoSetup")
    return setup


def servo_command(args) -> int:
    """Handler of ``smcvs servo``."""
    from ..rsi.config import load_config
    from ..rsi import RunnerOptions, ServoRunner
    from ..rsi.safety import SafetyLimits
    from .servo_camera import camera_setup, format_camera_stats

    _logging(args.log_level)
    setup = None
    try:
        config = load_config(args.rsi_config)
        overrides = read_toml("--config", args.config) if args.config else None
        setup = camera_setup(args, args.ts, args.vision_period, start=False,
                             overrides=overrides)
        if setup is None:  # the simulated camera of the scenario
            setup = build_setup(args.scenario, args.controller, args.goal_deg, args.ts,
                                args.vision_period, overrides)
        limits = SafetyLimits.kr6r900(margin_deg=args.margin_deg, max_step_deg=args.max_step_deg,
                                      qdd_max=args.qdd_max, brake_accel=args.brake_accel)
        options = RunnerOptions(cycle=_positive("cycle-ms", args.cycle_ms) / 1000.0,
                                correction_mode=args.correction_mode, limits=limits,
                                stale_after=args.stale_after, duration=args.duration,
                                idle_timeout=_positive("idle-timeout", args.idle_timeout),
                                max_cycles=args.max_cycles, wait_timeout=args.wait,
                                realtime=args.realtime, axis_element=args.correction_element)
        bind = None
        if args.bind is not None or args.port is not None:
            port = config.port if args.port is None else args.port
            if not 0 <= port <= 65535:
                raise ParameterError("port", port, "must be 0..65535")
            bind = (args.bind or config.ip, port)
        runner = ServoRunner(config, setup, options, bind=bind)
    except BaseException as exc:
        # the camera is open from camera_setup on: close it when the runner is not built
        # (bad options, a port in use, ...)
        close = getattr(getattr(setup, "pose_source", None), "close", None)
        if callable(close):
            close()
        if isinstance(exc, ParameterError):
            return _fail(exc)
        raise
    print(f"smcvs servo: listening on {runner.address[0]}:{runner.address[1]} "
          f"({setup.name or args.controller}, Ts = {setup.control_period:g} s, vision "
          f"{setup.vision_period:g} s); waiting for the robot, Ctrl-C to stop", flush=True)
    camera = getattr(setup.pose_source, "stats", None) and setup.pose_source
    ended = threading.Event()
    if camera:
        # the camera starts when the robot connects: a virtual camera's time (its target's
        # motion, --camera-occlude, --camera-freeze) then counts from the session's start
        def start_camera():
            while not runner.core.started.wait(0.05):
                if ended.is_set() or runner.core.finished:
                    return
            if not ended.is_set():
                camera.start()

        threading.Thread(target=start_camera, name="smcvs-camera-start", daemon=True).start()
    try:
        report = runner.run()
    finally:
        ended.set()
        if camera:
            camera.close()
    print(report.format(), flush=True)
    extra = {}
    if camera:
        print(format_camera_stats(camera.stats()), flush=True)
        extra = {"camera": camera.stats()}
    _write_json(args.stats_json, {**report.to_dict(), **extra, "setup": {
        "name": setup.name, "scenario": args.scenario, "controller": args.controller,
        "control_period": setup.control_period, "vision_period": setup.vision_period,
        "controller_ts": getattr(setup.controller, "ts", None),
        "configured_cycle": options.cycle, "correction_mode": options.correction_mode}})
    if not report.ok:
        print(f"smcvs servo: the run failed: {report.stop_reason}", file=sys.stderr, flush=True)
        return 1
    return 0


def emulator_command(args) -> int:
    """Handler of ``smcvs rsi-emulator``."""
    from ..rsi.config import load_config
    from ..rsi.emulator import RsiEmulator

    _logging(args.log_level)
    try:
        config = load_config(args.rsi_config)
        target = None
        if args.host is not None or args.port is not None:
            port = config.port if args.port is None else args.port
            if not 1 <= port <= 65535:
                raise ParameterError("port", port, "must be 1..65535")
            target = (args.host or config.ip, port)
        if not 0 <= args.precision <= 15:
            raise ParameterError("precision", args.precision, "must be 0..15")
        emulator = RsiEmulator(
            config, target=target, cycle=_positive("cycle-ms", args.cycle_ms) / 1000.0,
            q0=None if args.q0_deg is None else np.deg2rad(args.q0_deg),
            lag=_positive("lag-ms", args.lag_ms) / 1000.0, timeout=args.timeout,
            timeout_mode=args.timeout_mode, correction_mode=args.correction_mode,
            precision=args.precision, max_cycles=args.max_cycles, duration=args.duration,
            realtime=args.realtime, axis_element=args.correction_element,
            ipoc_step=args.ipoc_step, record=args.record)
    except ParameterError as exc:
        return _fail(exc)
    print(f"smcvs rsi-emulator: sending to {emulator.target[0]}:{emulator.target[1]} every "
          f"{args.cycle_ms:g} ms", flush=True)
    report = emulator.run()
    print(report.format(), flush=True)
    _write_json(args.stats_json, report.to_dict())
    return 1 if report.broken else 0


def _positive(name: str, value) -> float:
    from .._validate import positive
    return positive(name, value)


def main(argv=None) -> int:
    """Standalone entry point: ``python -m smcvs.cli.servo {servo,rsi-emulator} ...``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments, starting with the subcommand name (``servo`` or ``rsi-emulator``);
        ``None`` (the default) reads ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status of the subcommand's handler: 0 success, 1 the run failed, 2 bad input.
    """
    from ._common import standalone
    return standalone(register, argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
