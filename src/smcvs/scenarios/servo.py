"""The paper's controllers on a real (or emulated) KUKA: the setup of ``smcvs servo``.

:func:`build_rsi_setup` turns a scenario and a controller name into a
:class:`smcvs.rsi.ServoSetup` with the structure of Sec. 11.1: a vision thread that measures
the object pose ``cMo``, and a control thread at ``Ts`` that forms the PBVS feature
``s = [c*t_c, thetau]`` from ``C*_M_C = C*_M_O inv(cMo)`` (eq. 58), low-passes it with the
first-order IIR filter (pole 0.4, Sec. 11.1 vii), differentiates it by backward Euler
(Sec. 7.1), computes ``J_s = L_s cVe eJe(q)`` (eq. 3) at the measured joints and returns the
SMC's joint accelerations (eq. 33/34), or integrates its jerks (eq. 39/40) to accelerations.
The runner double-integrates them into joint positions (Sec. 11.1 iii).

Periods. ``ts`` is the one source of the control period: the runner releases the control step
every ``ts`` of robot time, and the controller is built with the same value. Every difference
and integral, though, uses the robot time that really passed (the ``t`` of the runner's
snapshots, ``t_measurement`` of the vision samples), so a step released late (an overrun)
never integrates over a nominal period that was not met. The default period for the
simulated tasks of Secs. 9-10 is :data:`SERVO_TS` (20 ms), not their 1 ms simulation step: a
Python control thread next to the 4 ms RSI server cannot hold 1 ms, and the switching term's
chattering grows with ``u+ Ts``: with the gains of Secs. 9-10 (``u+`` = 1 and 0.5) a 20 ms
step follows the 1 ms simulation of the positioning task within 0.6 deg of joint distance to
the goal at 5, 10 and 20 s (of 42.4 deg) and keeps the tracking error near 5 mm, while
100 ms (the paper's experimental period, tuned with ``u+`` = 0.1 in Sec. 11.1 vi) leaves a
4 deg, 2 cm chattering band with those gains. 20 ms is five RSI cycles at 4 ms and four at
5 ms. The conditions of the experiments themselves (Sec. 11.1: ``experiment-positioning``,
``experiment-tracking`` of :mod:`smcvs.scenarios.experiment`, with their q(0), ``cMe``, gains
``Ka`` = 10, ``u+`` = 0.1 and filter) keep the paper's 100 ms control and vision periods.

The pose source here is a *simulated* camera: the exact ``cMo`` of the scenario's target at the
measured joints. On a real cell, replace ``setup.pose_source`` with an object whose
``measure(q, t)`` returns the estimated ``cMo`` (4x4, e.g. from
:func:`smcvs.vision.pose.estimate_pose`) or None when the target is not seen.
"""

from __future__ import annotations

import numpy as np

from .._validate import choice, positive
from ..control.derivatives import DerivativeEstimator
from ..control.estimators import make_estimator
from ..control.laws import ContinuousVS, Measurement, make_controller
from ..control.registry import names as controller_names
from ..errors import ParameterError
from ..spatial import inv, pose_to_matrix
from ..vision.pbvs import FeaturePBVS, PBVSTask
from .paper import SCENARIOS, get_scenario, make_oracle, refine_q0

__all__ = ["PBVSServoController", "SimulatedCamera", "build_rsi_setup", "SERVO_CONTROLLERS",
           "SERVO_TS"]

#: Controllers that command accelerations or jerks (the runner integrates accelerations).
SERVO_CONTROLLERS = controller_names(plant="kinematic", orders=("acc", "jerk"))

#: Default control (and vision) period of ``smcvs servo`` per scenario (s); see the module notes.
SERVO_TS = {"positioning": 0.02, "tracking": 0.02, "experiment-positioning": 0.1,
            "experiment-tracking": 0.1}


class SimulatedCamera:
    """Pose source of a perfect camera: ``cMo`` of the scenario's target at the joints ``q``.

    It stands in for the vision thread's pose estimator in emulated runs: no noise, no
    latency beyond the vision period, the target always seen.

    Parameters
    ----------
    task : smcvs.vision.pbvs.PBVSTask
        The true robot and camera mounting ``cMe``, giving the camera pose ^FM_C(q).
    target : object
        The true target motion, with ``pose(t) -> F_M_O`` (4x4), e.g. a
        ``smcvs.sim.targets.StaticTarget`` or ``EllipsoidalTarget`` (Sec. 10.1 v).
    """

    def __init__(self, task: PBVSTask, target):
        self.task, self.target = task, target

    def measure(self, q, t):
        """The exact object pose in the camera frame at joints ``q`` and time ``t``.

        Parameters
        ----------
        q : array_like, shape (6,)
            The robot's measured joint positions (rad).
        t : float
            Time since the start of the run (s), at which the target pose is taken.

        Returns
        -------
        numpy.ndarray, shape (4, 4)
            ``cMo = inv(F_M_C(q)) F_M_O(t)``.
        """
        return inv(self.task.camera_pose(q)) @ self.target.pose(t)


class PBVSServoController:
    """``step(q, qd, t, cMo) -> qdd`` for the runner, on top of a law of :mod:`smcvs.control`.

    Every step takes its time step from the times it is given: the backward-Euler derivatives
    of ``e`` use the time between two vision samples (``t_measurement``), the measured joint
    accelerations and a jerk law's integration the time between two steps (``t``). A sample
    seen again (vision slower than control, or late) does not update the derivatives.

    Parameters
    ----------
    controller : object
        A law from :func:`smcvs.control.make_controller` of order 'acc' or 'jerk', or
        ``continuous-acc`` (which then estimates the target motion by eq. 47).
    task : PBVSTask
        The controller's model of the robot and ``cMe``.
    csMo : ndarray (4, 4)
        Desired object pose in the desired camera frame (the taught reference).
    ts : float
        Nominal control and vision period T_s (s): the time step of the very first
        derivative, and the sampling period the IIR filter's pole refers to (with samples
        ``dt`` apart the pole used is ``pole ** (dt / ts)``, the same time constant).
    pole : float, optional
        Pole of the first-order IIR filter on the feature error (Sec. 11.1 vii). Default 0.4.
    derivative : str, optional
        ``'backward-euler'`` (the paper's, default) or an estimator of
        :mod:`smcvs.control.estimators` (``'levant'``, ``'kalman'``: the sample times are
        their steps; ``'model'``: ``J_s q'`` with the joints of the step; ``'observer'``: the
        joint Kalman observer of :mod:`smcvs.control.observer`, with ``predict=True`` carried
        from the sample's step to every later step by the joints, eq. O3), beyond the paper.
    derivative_options : dict, optional
        Options of :func:`smcvs.control.estimators.make_estimator`.

    Raises
    ------
    smcvs.errors.ParameterError
        If ``ts`` is not positive, ``pole`` is not in [0, 1), or the estimator or one of its
        options is invalid.
    """

    def __init__(self, controller, task: PBVSTask, csMo, ts: float, pole: float = 0.4,
                 derivative: str = "backward-euler", derivative_options: dict | None = None):
        self.controller, self.task, self.csMo = controller, task, np.asarray(csMo)
        self.ts = positive("ts", ts)
        self.pole = float(pole)
        self.deriv = DerivativeEstimator(self.ts, pole)
        self.derivative = derivative
        self.estimator = (None if derivative == "backward-euler" and not derivative_options
                          else make_estimator(derivative, self.ts, pole,
                                              **(derivative_options or {})))
        self._jdot = isinstance(controller, ContinuousVS) and controller.order == "acc"
        self.reset(None, 0.0)

    def reset(self, q0, t0):
        """Forget the filter, derivative and integrator state before a new run.

        The runner calls it once with the position of the first control snapshot; the
        commanded acceleration restarts from zero.

        Parameters
        ----------
        q0 : array_like, shape (6,)
            The start joint positions (rad); not used.
        t0 : float
            The start time (s); not used.
        """
        self.deriv.reset()
        if self.estimator is not None:
            self.estimator.reset()
        self.qdd = np.zeros(self.task.robot.n)
        self.qd_prev = None
        self.t_prev = None
        self.u_prev = None
        self._t_sample = None
        self._derivs = None

    def _derivatives(self, e, t_sample, J=None, qd=None, q=None):
        """``(e, e', e'')`` of the filtered error, updated once per new sample."""
        if self._derivs is not None and t_sample <= self._t_sample:
            return self._derivs
        if self.estimator is not None:  # beyond the paper: its own time steps
            kw = {"J": J, "q_dot": qd} if self.derivative == "model" else \
                {"J": J, "q": q, "q_dot": qd} if self.derivative == "observer" else {}
            self._t_sample = t_sample
            self._derivs = self.estimator.update(e, t_sample, **kw)
            return self._derivs
        if self._t_sample is not None:
            dt = t_sample - self._t_sample
            self.deriv.d1.ts = self.deriv.d2.ts = dt
            if self.deriv.filter is not None:
                self.deriv.filter.pole = self.pole ** (dt / self.ts)
        self._t_sample = t_sample
        self._derivs = self.deriv.update(e)
        return self._derivs

    def step(self, q, qd, t, cMo, t_measurement=None):
        """One control step: the commanded joint accelerations from the latest pose.

        Parameters
        ----------
        q : array_like, shape (6,)
            The robot's measured joint positions (rad).
        qd : array_like, shape (6,)
            The commanded joint velocities of the runner's integrator (rad/s); their
            backward difference over the time since the last step stands for the measured
            joint accelerations.
        t : float
            Robot time of this step (s); it must increase from step to step.
        cMo : array_like, shape (4, 4) or None
            The latest object pose in the camera frame from the pose source.
        t_measurement : float, optional
            Robot time at which ``cMo`` was measured (s); default ``t``. A value not newer
            than the previous one means the same sample: the derivatives are not updated.

        Returns
        -------
        numpy.ndarray, shape (6,)
            The commanded joint accelerations (rad/s^2): the law's output (eqs. 33/34) or,
            for a jerk law (eqs. 39/40), the acceleration reached by integrating the previous
            step's jerk over the time since that step (forward Euler, as the simulator's
            plant).

        Raises
        ------
        smcvs.errors.ParameterError
            If ``cMo`` is None (the target is not seen), or ``t`` does not increase.
        """
        if cMo is None:
            raise ParameterError("measurement", None, "no pose: the target is not seen")
        dt = None if self.t_prev is None else float(t) - self.t_prev
        if dt is not None and not dt > 0.0:
            raise ParameterError("t", t, f"must increase from step to step (previous {self.t_prev})")
        qd = np.array(qd, dtype=float)
        jerk = self.controller.order == "jerk"
        if jerk and self.u_prev is not None:
            self.qdd = self.qdd + dt * self.u_prev
        qdd_meas = self.qdd if self.qd_prev is None else (qd - self.qd_prev) / dt
        feat = FeaturePBVS(self.csMo @ inv(np.asarray(cMo, dtype=float)))
        J = self.task.jacobian(q, feature=feat)
        e, e_dot, e_ddot = self._derivatives(feat.error(), float(t if t_measurement is None
                                                                   else t_measurement), J, qd,
                                             np.asarray(q, dtype=float))
        if getattr(self.estimator, "predict_to_control", False):  # eq. O3, to this step
            e, e_dot, e_ddot = self.estimator.predict(float(t), J, q, qd)
        jdq = (self.task.jdot_qdot(q, qd, inv(feat.csMc) @ self.task.camera_pose(q))
               if self._jdot else None)
        m = Measurement(e=e, J=J, e_dot=e_dot, e_ddot=e_ddot, q_dot=qd, q_ddot=qdd_meas,
                        Jdot_qdot=jdq)
        u = self.controller.command(m)
        self.t_prev, self.qd_prev = float(t), qd
        if jerk:
            self.u_prev = np.asarray(u, dtype=float)
            return self.qdd.copy()
        return u


def build_rsi_setup(scenario: str, controller: str, ts: float | None = None,
                    overrides: dict | None = None, vision_period: float | None = None):
    """The :class:`smcvs.rsi.ServoSetup` of ``smcvs servo --scenario NAME --controller NAME``.

    ``overrides`` replaces scenario parameters (gains, ``q0``, ...) as in ``smcvs run --config``.

    The law is built with ``target_motion='estimate'`` (eqs. 44/47 from the measured error
    derivatives) and the pose source is a :class:`SimulatedCamera` of the scenario's target.
    The period is the one source of every period: the runner's control period, the
    controller's ``ts`` (its first derivative step and its filter's reference) and, unless
    given, the vision period.

    Parameters
    ----------
    scenario : {'positioning', 'tracking', 'experiment-positioning', 'experiment-tracking'}
        The paper scenario whose target, gains, ``cMe``, ``csMo`` and q(0) are used: the
        simulated tasks of Secs. 9.1 and 10.1, or the conditions of the experiments of
        Sec. 11.1 (the twins of :mod:`smcvs.scenarios.experiment`, their camera exact here).
    controller : str
        One of ``SERVO_CONTROLLERS``: an acceleration or jerk law (``smc-acc-pinv``,
        ``smc-acc-transpose``, ``smc-jerk-pinv``, ``smc-jerk-transpose``,
        ``continuous-acc``).
    ts : float, optional
        Control period T_s (s); default ``overrides["ts"]`` when given, else
        :data:`SERVO_TS` of the scenario (20 ms; the scenarios' own ``ts`` is their 1 ms
        simulation step, see the module notes).
    overrides : dict, optional
        ``{field name: value}`` replacing fields of the scenario (see
        :func:`smcvs.scenarios.paper.scenario_from_dict` and
        :func:`smcvs.scenarios.experiment.experiment_from_dict`).
    vision_period : float, optional
        Period of the vision thread (s); default ``ts``.

    Returns
    -------
    smcvs.rsi.setup.ServoSetup
        A :class:`PBVSServoController`, the simulated camera, the periods, the start posture
        q(0) (refined when the scenario asks for it) and a ``task_error(q)`` reporter.

    Raises
    ------
    smcvs.errors.ParameterError
        If ``scenario`` or ``controller`` is not accepted, an override is invalid, or a
        period is not positive.
    """
    from ..rsi.setup import ServoSetup
    from .paper import scenario_from_dict

    choice("scenario", scenario, SERVO_TS)
    if controller not in SERVO_CONTROLLERS:
        raise ParameterError("controller", controller,
                             f"smcvs servo needs an acceleration or jerk law: {', '.join(SERVO_CONTROLLERS)}")
    overrides = dict(overrides or {})
    if ts is None:
        ts = overrides.get("ts", SERVO_TS[scenario])
    ts = positive("ts", ts)
    vision_period = ts if vision_period is None else positive("vision_period", vision_period)
    if scenario not in SCENARIOS:
        return _experiment_setup(scenario, controller, ts, vision_period, overrides)
    overrides.setdefault("duration", max(get_scenario(scenario).duration, ts))
    overrides["ts"] = ts
    sc = scenario_from_dict(get_scenario(scenario), overrides)
    oracle = make_oracle(sc)
    q0 = refine_q0(oracle, sc.q0) if sc.refine_q0 else np.array(sc.q0)
    law = make_controller(controller, sc.Ka, sc.Kj1, sc.Kj2, sc.u_plus(controller),
                          target_motion="estimate", ts=ts)
    csMo = pose_to_matrix(sc.csMo)
    ctrl = PBVSServoController(law, oracle.task, csMo, ts)
    camera = SimulatedCamera(oracle.task, oracle.target)
    zero = np.zeros(6)
    return ServoSetup(ctrl, pose_source=camera, control_period=ts, vision_period=vision_period,
                      q_start=q0, name=f"{scenario}/{controller}",
                      task_error=lambda q: oracle.evaluate(q, zero, zero, 0.0, second_order=False).e)


def _experiment_setup(name: str, controller: str, ts: float, vision_period: float, overrides: dict):
    """The setup of a Sec. 11.1 scenario: its task, gains, filter pole and q(0); exact camera.
    The scenario's own periods belong to its multi-rate twin: the servo's are ``ts`` and
    ``vision_period``."""
    from ..rsi.setup import ServoSetup
    from .experiment import build_task, experiment_from_dict, get_experiment

    overrides.pop("ts", None)
    overrides.pop("vision_period", None)
    sc = experiment_from_dict(get_experiment(name), overrides)
    if sc.task != "pbvs-eye-in-hand":
        raise ParameterError("task", sc.task, "smcvs servo runs the eye-in-hand PBVS task")
    task = build_task(sc)
    law = make_controller(controller, sc.Ka, sc.Kj1, sc.Kj2, sc.u_plus, target_motion="estimate",
                          ts=ts)
    ctrl = PBVSServoController(law, task.pbvs, task.csMo, ts, pole=sc.filter_pole,
                               derivative=sc.derivative,
                               derivative_options=sc.derivative_kwargs())
    camera = SimulatedCamera(task.pbvs, task.target)
    return ServoSetup(ctrl, pose_source=camera, control_period=ts, vision_period=vision_period,
                      q_start=np.array(sc.q0), name=f"{name}/{controller}",
                      task_error=lambda q: task.error(task.feature(task.cMo(q, 0.0))))
