"""Stand-ins for tests and benchmarks of the RSI link ONLY (not the paper's controllers).

:class:`JointPDTestController` is a joint-space PD acceleration law toward a goal posture; it
exercises the runner's threads, integration and safety without the visual-servoing stack.
Use the paper's sliding-mode controllers (through :class:`~smcvs.rsi.setup.ServoSetup`) for
anything else.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_vector, positive

__all__ = ["JointPDTestController", "SweepTestController"]


class JointPDTestController:
    """``qdd = kp (q_goal - q) - kd qd`` (rad/s^2). For tests and benchmarks only.

    Parameters
    ----------
    q_goal : array_like (6,)
        Goal joint positions (rad).
    kp, kd : float
        Gains (1/s^2, 1/s); the defaults (9, 6) are critically damped at 3 rad/s.
    """

    def __init__(self, q_goal, kp: float = 9.0, kd: float = 6.0):
        self.q_goal = as_vector("q_goal", q_goal, 6)
        self.kp = positive("kp", kp)
        self.kd = positive("kd", kd)
        self.steps = 0

    def reset(self, q0, t0) -> None:
        """Start a session: zero the step counter ``steps``.

        Parameters
        ----------
        q0 : array_like (6,)
            The adopted start position (rad); unused by the fixed-goal law.
        t0 : float
            Start time (s); unused.
        """
        self.steps = 0

    def step(self, q, qd, t, measurement=None) -> np.ndarray:
        """The PD acceleration toward ``q_goal``; counts the call in ``steps``.

        Parameters
        ----------
        q : array_like (6,)
            Measured joint positions (rad).
        qd : array_like (6,)
            Joint velocities (rad/s): the runner's commanded ones.
        t : float
            Time (s); unused by the fixed-goal law.
        measurement : object, optional
            Vision measurement; ignored.

        Returns
        -------
        ndarray (6,)
            ``kp (q_goal - q) - kd qd`` (rad/s^2).
        """
        self.steps += 1
        return self.kp * (self.q_goal - np.asarray(q)) - self.kd * np.asarray(qd)


class SweepTestController(JointPDTestController):
    """A PD law toward a goal that sweeps sinusoidally around the start (benchmark load).

    ``q_goal(t) = q0 + amplitude * sin(2 pi t / period)`` on every joint. For tests and
    benchmarks only.

    Parameters
    ----------
    amplitude : float
        Amplitude of the goal's sweep on every joint (rad); default 5 deg.
    period : float
        Period of the sweep (s); default 8.
    kp, kd : float
        PD gains (1/s^2, 1/s), as in :class:`JointPDTestController`.
    """

    def __init__(self, amplitude: float = np.deg2rad(5.0), period: float = 8.0,
                 kp: float = 9.0, kd: float = 6.0):
        super().__init__(np.zeros(6), kp, kd)
        self.amplitude = float(amplitude)
        self.period = positive("period", period)
        self.q0 = None

    def reset(self, q0, t0) -> None:
        """Start a session: the sweep is centred on ``q0``.

        Parameters
        ----------
        q0 : array_like (6,)
            The adopted start position (rad), centre of the sweep.
        t0 : float
            Start time (s); unused (the sweep's phase is the runner's ``t``).
        """
        super().reset(q0, t0)
        self.q0 = np.asarray(q0, dtype=float).copy()

    def step(self, q, qd, t, measurement=None) -> np.ndarray:
        """The PD acceleration toward the swept goal ``q_goal(t)``.

        Parameters
        ----------
        q : array_like (6,)
            Measured joint positions (rad); the first one becomes the sweep's centre when
            :meth:`reset` was not called.
        qd : array_like (6,)
            Joint velocities (rad/s): the runner's commanded ones.
        t : float
            Time since the session's start (s): the sweep's phase.
        measurement : object, optional
            Vision measurement; ignored.

        Returns
        -------
        ndarray (6,)
            ``kp (q_goal(t) - q) - kd qd`` (rad/s^2).
        """
        if self.q0 is None:
            self.q0 = np.asarray(q, dtype=float).copy()
        self.q_goal = self.q0 + self.amplitude * np.sin(2 * np.pi * t / self.period)
        return super().step(q, qd, t, measurement)
