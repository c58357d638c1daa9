"""What the servo runner is given (Sec. 11): the controller and pose-source protocols, the
scenario's :class:`ServoSetup` and the runner's :class:`RunnerOptions` (cycle, correction
mode, safety limits, stop rules). See :mod:`smcvs.rsi.runner` for how they are used."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

import numpy as np

from .._validate import as_vector, choice, positive
from ..errors import ParameterError
from .messages import ROBOT_TYPE
from .safety import SafetyLimits
from .timing import RobotClock

__all__ = ["ServoController", "PoseSource", "ServoSetup", "RunnerOptions"]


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
            then ages and the runner holds once it is stale (at the next control step with
            ``ServoSetup.hold_without_pose``). An exception counts as a ``vision_error``.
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
    hold_without_pose : bool
        Hold at the first control step after the pose source returned None (reason ``"no
        pose"``) instead of keeping the previous sample until it is stale; for pose sources
        that return None only when they have no valid current pose (a camera that lost the
        target). Default False.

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
    hold_without_pose: bool = False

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
