"""Turning commanded joint accelerations into safe joint positions, one RSI cycle at a time.

The paper (Sec. 11 iii) double-integrates the controller's joint accelerations into the joint
positions sent to the robot. :class:`CommandIntegrator` does that at the RSI cycle with the
latest acceleration held between control steps (exact for piecewise-constant accelerations)
and enforces, in this order:

1. the acceleration bound ``qdd_max`` (larger commands are clipped);
2. the speed bound ``max_step / cycle`` (the maximum correction per cycle);
3. a braking envelope: near a joint limit the speed is reduced so that the joint can stop
   at ``brake_accel`` before the limit;
4. the joint limits themselves (a joint that reaches its limit stops there).

When told to *hold*, it brakes at ``brake_accel`` to rest and then keeps the position.
Non-finite input never reaches the state: a NaN acceleration is treated as a hold request.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_vector, positive
from ..errors import ParameterError
from ..robot.kuka import QLIM_DEG

__all__ = ["SafetyLimits", "CommandIntegrator"]


@dataclass(frozen=True)
class SafetyLimits:
    """Bounds enforced on the commanded joint motion (radians, seconds).

    The values are validated and stored as float arrays of six (a scalar ``max_step`` or
    ``qdd_max`` applies to every joint). :meth:`kr6r900` builds the defaults of the runner.

    Parameters
    ----------
    q_min, q_max : array_like (6,)
        Joint position bounds of the command (rad), ``q_min < q_max`` on every joint.
    max_step : float or array_like (6,)
        Largest change of the commanded position per RSI cycle (rad, > 0): the speed bound
        ``max_step / cycle``.
    qdd_max : float or array_like (6,)
        Largest commanded acceleration accepted from the controller (rad/s^2, > 0); larger
        commands are clipped.
    brake_accel : float
        Deceleration used to hold and near the joint limits (rad/s^2, > 0).

    Raises
    ------
    ParameterError
        If a bound has the wrong length, ``q_min >= q_max`` on a joint, or ``max_step``,
        ``qdd_max`` or ``brake_accel`` is not positive.
    """

    q_min: np.ndarray
    q_max: np.ndarray
    max_step: np.ndarray
    qdd_max: np.ndarray
    brake_accel: float

    def __post_init__(self):
        q_min = as_vector("q_min", self.q_min, 6)
        q_max = as_vector("q_max", self.q_max, 6)
        if np.any(q_min >= q_max):
            raise ParameterError("q_min", q_min, "must be below q_max for every joint")
        step = as_vector("max_step", np.broadcast_to(self.max_step, (6,)), 6)
        qdd = as_vector("qdd_max", np.broadcast_to(self.qdd_max, (6,)), 6)
        if np.any(step <= 0):
            raise ParameterError("max_step", step, "must be > 0")
        if np.any(qdd <= 0):
            raise ParameterError("qdd_max", qdd, "must be > 0")
        object.__setattr__(self, "q_min", q_min)
        object.__setattr__(self, "q_max", q_max)
        object.__setattr__(self, "max_step", step.copy())
        object.__setattr__(self, "qdd_max", qdd.copy())
        object.__setattr__(self, "brake_accel", positive("brake_accel", self.brake_accel))

    @classmethod
    def kr6r900(cls, margin_deg: float = 2.0, max_step_deg: float = 0.1,
                qdd_max: float = 5.0, brake_accel: float = 5.0) -> "SafetyLimits":
        """Limits for the KR6 R900: its joint range shrunk by ``margin_deg``.

        Parameters
        ----------
        margin_deg : float
            Distance kept from the manufacturer's joint limits (deg).
        max_step_deg : float
            Maximum correction per cycle (deg); 0.1 deg per 4 ms is 25 deg/s.
        qdd_max : float
            Maximum accepted commanded acceleration (rad/s^2).
        brake_accel : float
            Braking deceleration (rad/s^2).

        Returns
        -------
        SafetyLimits
            ``q_min``/``q_max`` the KR6 R900's joint range (``smcvs.robot.kuka.QLIM_DEG``)
            shrunk by ``margin_deg`` at both ends; the same ``max_step`` and ``qdd_max`` on
            every joint.

        Raises
        ------
        ParameterError
            If ``margin_deg`` is negative or leaves no range, or a value is not positive.
        """
        margin = np.deg2rad(float(margin_deg))
        lo, hi = np.deg2rad(QLIM_DEG)
        if not np.isfinite(margin) or margin < 0 or np.any(lo + margin >= hi - margin):
            raise ParameterError("margin_deg", margin_deg, "must be >= 0 and leave a joint range")
        return cls(q_min=lo + margin, q_max=hi - margin,
                   max_step=np.full(6, np.deg2rad(positive("max_step_deg", max_step_deg))),
                   qdd_max=np.full(6, positive("qdd_max", qdd_max)), brake_accel=brake_accel)


class CommandIntegrator:
    """Double integrator of commanded joint accelerations with the bounds of :class:`SafetyLimits`.

    Parameters
    ----------
    limits : SafetyLimits
        The bounds enforced on every step.
    cycle : float
        The RSI cycle (s), 0.004 on the KR C4: the integration step.

    Attributes
    ----------
    q, qd : ndarray (6,)
        Commanded position (rad) and velocity (rad/s).
    clamps : dict
        How many times each bound acted (``accel``, ``speed``, ``brake_envelope``, ``limit``).
    """

    def __init__(self, limits: SafetyLimits, cycle: float):
        self.limits = limits
        self.cycle = positive("cycle", cycle)
        self.q = np.zeros(6)
        self.qd = np.zeros(6)
        self._lo = limits.q_min.copy()
        self._hi = limits.q_max.copy()
        self._vmax = limits.max_step / self.cycle
        self.clamps = {"accel": 0, "speed": 0, "brake_envelope": 0, "limit": 0}

    def set_cycle(self, cycle: float) -> None:
        """Integrate with another cycle from now on (the robot's measured one).

        Parameters
        ----------
        cycle : float
            The new integration step (s, > 0); the speed bound becomes ``max_step / cycle``.
        """
        self.cycle = positive("cycle", cycle)
        self._vmax = self.limits.max_step / self.cycle

    def reset(self, q0) -> None:
        """Start at rest at ``q0``. A joint already beyond a bound may not move further out.

        Parameters
        ----------
        q0 : array_like (6,)
            The start position (rad): the robot's measured position when the session starts.
            The bounds are widened to include it, so a joint that starts outside
            ``[q_min, q_max]`` can only move back inside.
        """
        q0 = as_vector("q0", q0, 6)
        self.q = q0.copy()
        self.qd = np.zeros(6)
        self._lo = np.minimum(self.limits.q_min, q0)
        self._hi = np.maximum(self.limits.q_max, q0)

    @property
    def at_rest(self) -> bool:
        """True when the commanded velocity is zero."""
        return not np.any(self.qd)

    def step(self, qdd=None, hold: bool = False) -> np.ndarray:
        """Advance one cycle with acceleration ``qdd`` (or brake when ``hold``); return ``q``.

        The bounds act in the order of the module notes (acceleration, speed, braking
        envelope, joint limits); each one that acts is counted in ``clamps``.

        Parameters
        ----------
        qdd : array_like (6,), optional
            Commanded joint accelerations (rad/s^2), held constant over the cycle (the position
            is integrated with the trapezoidal rule of the velocity). None or a non-finite entry
            brakes, as ``hold`` does.
        hold : bool
            Brake at ``brake_accel`` to rest (then keep the position), ignoring ``qdd``.

        Returns
        -------
        ndarray (6,)
            The new commanded position ``q`` (rad); ``qd`` is updated too.
        """
        dt = self.cycle
        if hold or qdd is None or not np.all(np.isfinite(qdd)):
            a = np.clip(-self.qd / dt, -self.limits.brake_accel, self.limits.brake_accel)
        else:
            a = np.asarray(qdd, dtype=float)
            clipped = np.clip(a, -self.limits.qdd_max, self.limits.qdd_max)
            if np.any(clipped != a):
                self.clamps["accel"] += 1
            a = clipped
        qd_new = self.qd + a * dt
        # Speed bound = maximum correction per cycle.
        v = np.clip(qd_new, -self._vmax, self._vmax)
        if np.any(v != qd_new):
            self.clamps["speed"] += 1
        # Braking envelope: able to stop before the limit at brake_accel.
        room_up = np.maximum(self._hi - self.q, 0.0)
        room_down = np.maximum(self.q - self._lo, 0.0)
        b = self.limits.brake_accel
        v_up = np.sqrt(2.0 * b * room_up)
        v_down = np.sqrt(2.0 * b * room_down)
        v_env = np.clip(v, -v_down, v_up)
        if np.any(v_env != v):
            self.clamps["brake_envelope"] += 1
        q_new = self.q + 0.5 * (self.qd + v_env) * dt
        step = np.clip(q_new - self.q, -self.limits.max_step, self.limits.max_step)
        q_new = self.q + step
        outside = (q_new < self._lo) | (q_new > self._hi)
        if np.any(outside):
            self.clamps["limit"] += 1
            q_new = np.clip(q_new, self._lo, self._hi)
            v_env = np.where(outside, 0.0, v_env)
        if np.all(np.isfinite(q_new)) and np.all(np.isfinite(v_env)):
            self.q = q_new
            self.qd = v_env
        else:  # cannot happen with finite state; never let NaN in
            self.qd = np.zeros(6)
        if hold and np.all(np.abs(self.qd) < 1e-12):
            self.qd = np.zeros(6)
        return self.q
