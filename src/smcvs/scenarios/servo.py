"""The paper's controllers on a real (or emulated) KUKA: the setup of ``smcvs servo``.

:func:`build_rsi_setup` turns a scenario and a controller name into a
:class:`smcvs.rsi.ServoSetup` with the structure of Sec. 11.1: a vision thread that measures
the object pose ``cMo``, and a control thread at ``Ts`` that forms the PBVS feature
``s = [c*t_c, thetau]`` from ``C*_M_C = C*_M_O inv(cMo)`` (eq. 58), low-passes it with the
first-order IIR filter (pole 0.4, Sec. 11.1 vii), differentiates it by backward Euler
(Sec. 7.1), computes ``J_s = L_s cVe eJe(q)`` (eq. 3) at the measured joints and returns the
SMC's joint accelerations (eq. 33/34), or integrates its jerks (eq. 39/40) to accelerations.
The runner double-integrates them into joint positions (Sec. 11.1 iii).

The pose source here is a *simulated* camera: the exact ``cMo`` of the scenario's target at the
measured joints. On a real cell, replace ``setup.pose_source`` with an object whose
``measure(q, t)`` returns the estimated ``cMo`` (4x4, e.g. from
:func:`smcvs.vision.pose.estimate_pose`) or None when the target is not seen.
"""

from __future__ import annotations

import numpy as np

from .._validate import choice
from ..control.derivatives import DerivativeEstimator
from ..control.laws import CONTROLLERS, Measurement, make_controller
from ..errors import ParameterError
from ..spatial import inv, pose_to_matrix
from ..vision.pbvs import FeaturePBVS, PBVSTask
from .paper import SCENARIOS, get_scenario, make_oracle, refine_q0

__all__ = ["PBVSServoController", "SimulatedCamera", "build_rsi_setup", "SERVO_CONTROLLERS"]

#: Controllers that command accelerations or jerks (the runner integrates accelerations).
SERVO_CONTROLLERS = ("smc-acc-pinv", "smc-acc-transpose", "smc-jerk-pinv", "smc-jerk-transpose",
                     "continuous-acc")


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
        Control period T_s (s); also the step of the backward-Euler derivatives and of the
        integration of a jerk law's output.
    pole : float, optional
        Pole of the first-order IIR filter on the feature error (Sec. 11.1 vii). Default 0.4.
    """

    def __init__(self, controller, task: PBVSTask, csMo, ts: float, pole: float = 0.4):
        self.controller, self.task, self.csMo, self.ts = controller, task, np.asarray(csMo), ts
        self.deriv = DerivativeEstimator(ts, pole)
        self.qdd = np.zeros(task.robot.n)
        self.qd_prev = None

    def reset(self, q0, t0):
        """Forget the filter, derivative and integrator state before a new run.

        The runner calls it once with the adopted start position; the commanded acceleration
        restarts from zero.

        Parameters
        ----------
        q0 : array_like, shape (6,)
            The adopted start joint positions (rad); not used.
        t0 : float
            The start time (s); not used.
        """
        self.deriv.reset()
        self.qdd = np.zeros(self.task.robot.n)
        self.qd_prev = None

    def step(self, q, qd, t, cMo):
        """One control step: the commanded joint accelerations from the latest pose.

        Parameters
        ----------
        q : array_like, shape (6,)
            The robot's measured joint positions (rad).
        qd : array_like, shape (6,)
            The commanded joint velocities of the runner's integrator (rad/s); their
            backward difference stands for the measured joint accelerations.
        t : float
            Time since the first datagram (s); not used by the PBVS law.
        cMo : array_like, shape (4, 4) or None
            The latest object pose in the camera frame from the pose source.

        Returns
        -------
        numpy.ndarray, shape (6,)
            The commanded joint accelerations (rad/s^2): the law's output (eqs. 33/34) or,
            for a jerk law (eqs. 39/40), its output integrated over one period ``ts``.

        Raises
        ------
        smcvs.errors.ParameterError
            If ``cMo`` is None (the target is not seen).
        """
        if cMo is None:
            raise ParameterError("measurement", None, "no pose: the target is not seen")
        feat = FeaturePBVS(self.csMo @ inv(np.asarray(cMo, dtype=float)))
        e, e_dot, e_ddot = self.deriv.update(feat.error())
        J = self.task.jacobian(q, feature=feat)
        qdd_meas = self.qdd if self.qd_prev is None else (qd - self.qd_prev) / self.ts
        self.qd_prev = np.array(qd, dtype=float)
        m = Measurement(e=e, J=J, e_dot=e_dot, e_ddot=e_ddot, q_dot=qd, q_ddot=qdd_meas,
                        Jdot_qdot=self.task.jdot_qdot(q, qd, inv(feat.csMc) @ self.task.camera_pose(q)))
        u = self.controller.command(m)
        if self.controller.order == "jerk":
            self.qdd = self.qdd + self.ts * u
            return self.qdd.copy()
        return u


def build_rsi_setup(scenario: str, controller: str, ts: float | None = None,
                    overrides: dict | None = None):
    """The :class:`smcvs.rsi.ServoSetup` of ``smcvs servo --scenario NAME --controller NAME``.

    ``overrides`` replaces scenario parameters (gains, ``q0``, ...) as in ``smcvs run --config``.

    The law is built with ``target_motion='estimate'`` (eqs. 44/47 from the measured error
    derivatives), the pose source is a :class:`SimulatedCamera` of the scenario's target, and
    the vision period equals the control period.

    Parameters
    ----------
    scenario : {'positioning', 'tracking'}
        The paper scenario (Secs. 9.1, 10.1) whose target, gains, ``cMe`` and ``csMo`` are
        used.
    controller : str
        One of ``SERVO_CONTROLLERS``: an acceleration or jerk law (``smc-acc-pinv``,
        ``smc-acc-transpose``, ``smc-jerk-pinv``, ``smc-jerk-transpose``,
        ``continuous-acc``).
    ts : float, optional
        Control period T_s (s); default the scenario's ``ts``.
    overrides : dict, optional
        ``{field name: value}`` replacing fields of the scenario (see
        :func:`smcvs.scenarios.paper.scenario_from_dict`).

    Returns
    -------
    smcvs.rsi.runner.ServoSetup
        A :class:`PBVSServoController`, the simulated camera, the periods, the start posture
        q(0) (refined when the scenario asks for it) and a ``task_error(q)`` reporter.

    Raises
    ------
    smcvs.errors.ParameterError
        If ``scenario`` or ``controller`` is not accepted, or an override is invalid.
    """
    from ..rsi.runner import ServoSetup
    from .paper import scenario_from_dict

    choice("scenario", scenario, SCENARIOS)
    if controller not in SERVO_CONTROLLERS:
        raise ParameterError("controller", controller,
                             f"smcvs servo needs an acceleration or jerk law: {', '.join(SERVO_CONTROLLERS)}")
    sc = scenario_from_dict(get_scenario(scenario), overrides or {})
    ts = sc.ts if ts is None else ts
    oracle = make_oracle(sc)
    q0 = refine_q0(oracle, sc.q0) if sc.refine_q0 else np.array(sc.q0)
    law = make_controller(controller, sc.Ka, sc.Kj1, sc.Kj2, sc.u_plus(controller),
                          target_motion="estimate")
    csMo = pose_to_matrix(sc.csMo)
    ctrl = PBVSServoController(law, oracle.task, csMo, ts)
    camera = SimulatedCamera(oracle.task, oracle.target)
    zero = np.zeros(6)
    return ServoSetup(ctrl, pose_source=camera, control_period=ts, vision_period=ts,
                      q_start=q0, name=f"{scenario}/{controller}",
                      task_error=lambda q: oracle.evaluate(q, zero, zero, 0.0, second_order=False).e)
