"""The manipulator examples of Lecture 6 (robust inverse dynamics by sliding mode), as data.

``two-link``
    robust inverse dynamics with s = q~' + Lambda q~, ``v_s = rho s/||s||`` and its
    epsilon-smoothed form ("Robust Inverse Dynamics over Mechanical System via Sliding Mode
    Control") on a planar two-link arm with parametric error and a disturbance.
``kr6``
    the same on the six-joint KR6 R900 model (packaged inertial estimates), with a wrong
    inertial model, the payload and friction unknown to the controller and a disturbance.

Each parameter set's ``setup()`` builds an :class:`ArmSetup` (the true plant, the controller's
model, the desired trajectory, the initial state and how to simulate a controller on it), the
one thing :func:`smcvs.study.lecture.run_two_link` and :func:`~smcvs.study.lecture.run_kr6`
differ by.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Callable, NamedTuple

import numpy as np

from .. import _validate as v
from ..errors import ParameterError
from ..robot.two_link import TwoLinkArm
from ..sim.integrators import INTEGRATOR_NOTE, simulate_controller
from ..sim.manipulator import ManipulatorPlant, simulate_torque_plant
from .lecture import LectureParams

__all__ = ["sinusoid_joint_trajectory", "ArmSetup", "TwoLinkParams", "KR6Params"]


def sinusoid_joint_trajectory(center, amplitude, omega: float) -> Callable:
    """``q_d(t) = center + amplitude sin(omega t)`` with its derivatives, ``t -> (q, q', q'')``.

    Parameters
    ----------
    center : array_like, shape (n,)
        Mean joint positions (rad).
    amplitude : array_like, shape (n,)
        Amplitude of each joint's sinusoid (rad).
    omega : float
        Angular frequency (rad/s), shared by all joints.

    Returns
    -------
    callable
        ``traj(t)`` returning ``(q_d, q_d', q_d'')``, three arrays of shape (n,).

    Raises
    ------
    ParameterError
        If ``amplitude`` does not match ``center`` or a value is not finite.
    """
    center = v.as_vector("center", center)
    amplitude = v.as_vector("amplitude", amplitude, center.size)
    omega = v.finite("omega", omega)

    def traj(t):
        st, ct = math.sin(omega * t), math.cos(omega * t)
        return (center + amplitude * st, amplitude * omega * ct, -amplitude * omega ** 2 * st)
    return traj



class ArmSetup(NamedTuple):
    """A robust-inverse-dynamics example, built from its parameters.

    Parameters
    ----------
    plant : ManipulatorPlant
        The true arm and the disturbance ``delta(t)`` (for the sliding requirement).
    model : object
        The controller's dynamics model (``M(q)``, ``nle(q, qd)``).
    trajectory : callable
        ``t -> (q_d, q_d', q_d'')``.
    simulate : callable
        ``simulate(controller) -> Simulation``: the run of a controller ``control(x, t)``
        from ``[q(0), 0]`` over the example's duration.
    arm : dict or str
        What the summary records of the true arm.
    model_record : dict
        What the summary records of the controller's model.
    integrator : str
        How the plant is integrated, for the summary.
    """

    plant: ManipulatorPlant
    model: object
    trajectory: Callable
    simulate: Callable
    arm: object
    model_record: dict
    integrator: str


@dataclass(frozen=True)
class TwoLinkParams(LectureParams):
    """Parameters of the ``two-link`` example (ours; the lecture gives none).

    True arm: :class:`TwoLinkArm` defaults. Controller model: masses and inertias scaled by
    ``mass_scale`` (link 1, link 2) and friction by ``friction_scale`` (0: ignored).
    Disturbance delta(t) = [d1 sin(w t), d2 cos(w t)] with ``delta_amp`` = (d1, d2) N m and
    ``delta_freq`` = w. Desired q_d = q_center + q_amp sin(omega t); q(0) = q_d(0) + q0_offset,
    q'(0) = 0. Surface Lambda = diag(lam); gain rho (rad/s^2), boundary layer epsilon (rad/s).
    rho = 40 exceeds the requirement ``(||w|| + eta)/lambda_min(sym B)``, about 36 at most along the
    smoothed run (reported as ``rho_required_max``).

    Parameters
    ----------
    mass_scale : tuple of 2 floats, optional
        Factors (> 0) on the model's mass and inertia of link 1 and link 2. Default
        ``(0.8, 1.3)``.
    friction_scale : float, optional
        Factor (>= 0) on the model's viscous friction; 0 (the default) ignores it.
    delta_amp : tuple of 2 floats, optional
        Disturbance amplitudes (d1, d2) on joints 1 and 2 (N m), >= 0. Default ``(1, 0.5)``.
    delta_freq : float, optional
        Disturbance angular frequency w (rad/s). Default 3.
    q_center : tuple of 2 floats, optional
        Mean desired joint positions (rad). Default ``(-0.5, 1)``.
    q_amp : tuple of 2 floats, optional
        Amplitudes of the desired sinusoids (rad). Default ``(0.5, 0.4)``.
    omega : float, optional
        Angular frequency of the desired trajectory (rad/s). Default 1.
    q0_offset : tuple of 2 floats, optional
        Initial position error q(0) - q_d(0) (rad). Default ``(0.3, -0.3)``.
    lam : tuple of 2 floats, optional
        Diagonal of the surface matrix Lambda (1/s), > 0. Default ``(5, 5)``.
    rho : float, optional
        Robust gain (rad/s^2), > 0. Default 40.
    epsilon : float, optional
        Boundary-layer radius on ``||s||`` of the smoothed law (rad/s), > 0. Default 0.05.
    eta : float, optional
        Reaching rate eta > 0 used for the reported gain requirement. Default 0.1.
    tf : float, optional
        Simulated duration (s), > 0. Default 5.
    dt : float, optional
        Fixed RK4 step and controller sampling period (s), > 0 and <= ``tf``. Default 1e-3.

    Raises
    ------
    ParameterError
        If a value is out of range.
    """

    mass_scale: tuple = (0.8, 1.3)
    friction_scale: float = 0.0
    delta_amp: tuple = (1.0, 0.5)
    delta_freq: float = 3.0
    q_center: tuple = (-0.5, 1.0)
    q_amp: tuple = (0.5, 0.4)
    omega: float = 1.0
    q0_offset: tuple = (0.3, -0.3)
    lam: tuple = (5.0, 5.0)
    rho: float = 40.0
    epsilon: float = 0.05
    eta: float = 0.1
    tf: float = 5.0
    dt: float = 1e-3
    _positive = ("mass_scale", "lam", "rho", "epsilon", "eta", "tf", "dt")
    _nonnegative = ("friction_scale", "delta_amp")

    def disturbance(self) -> Callable:
        """The disturbance torques delta(t) = [d1 sin(w t), d2 cos(w t)] (N m).

        Returns
        -------
        callable
            ``delta(t)`` returning an ndarray of shape (2,).
        """
        d1, d2, w = self.delta_amp[0], self.delta_amp[1], self.delta_freq
        return lambda t: np.array([d1 * math.sin(w * t), d2 * math.cos(w * t)])

    def setup(self) -> ArmSetup:
        """The true arm (:class:`~smcvs.robot.two_link.TwoLinkArm` defaults), the scaled model,
        the trajectory and the RK4 run of :func:`~smcvs.sim.integrators.simulate_controller`.

        Returns
        -------
        ArmSetup
        """
        arm = TwoLinkArm()
        model = arm.scaled(mass=self.mass_scale, inertia=self.mass_scale,
                           friction=self.friction_scale)
        plant = ManipulatorPlant(arm, self.disturbance())
        traj = sinusoid_joint_trajectory(self.q_center, self.q_amp, self.omega)
        q0 = traj(0.0)[0] + np.array(self.q0_offset)
        x0 = np.concatenate([q0, np.zeros(2)])
        return ArmSetup(plant, model, traj,
                        lambda ctrl: simulate_controller(plant, ctrl, x0, self.tf, self.dt),
                        asdict(arm), asdict(model), INTEGRATOR_NOTE)


@dataclass(frozen=True)
class KR6Params(LectureParams):
    """Parameters of the ``kr6`` example (ours; the lecture gives none): the same robust inverse
    dynamics on the six-joint KUKA KR6 R900 model of :mod:`smcvs.robot.dynamics` (packaged
    inertial **estimates**, 6 kg payload, viscous and smoothed static friction).

    True arm: the packaged model. Controller model: link masses and inertias (not the rotor
    armatures, motor data) scaled by ``model_mass_scale``, payload ``model_payload`` kg instead
    of 6 kg, friction scaled by ``friction_scale`` (0: ignored). Disturbance delta(t) =
    ``delta_amp`` o sin(``delta_freq`` t + i pi/3) N m on joint i (left-hand side, as in the
    lecture). Desired q_d = q_center + q_amp o sin(omega t) (q_center: the tracking task's
    q(0), Sec. 10.1 ii, clear of the wrist singularity q5 = 0 and of the joint limits);
    q(0) = q_d(0) + q0_offset, q'(0) = 0. Surface Lambda = diag(lam); gain rho (rad/s^2),
    boundary layer epsilon (rad/s). rho = 60 exceeds the requirement
    ``(||w|| + eta)/lambda_min(sym B)``, about 46 at most along the smoothed run (reported as
    ``rho_required_max``).

    Integration: :class:`smcvs.sim.dynamic_plant.DynamicPlant` (semi-implicit, 10 sub-steps a
    period, stable with the stiff static friction), the torque and delta sampled every ``dt``
    and held (zero-order hold, as :func:`~smcvs.sim.integrators.simulate_controller` does).

    Parameters
    ----------
    model_mass_scale : float, optional
        Factor (> 0) on the controller model's link masses and inertias. Default 0.8.
    model_payload : float, optional
        Payload mass the controller assumes (kg), >= 0; the true one is 6 kg. Default 4.5.
    friction_scale : float, optional
        Factor (>= 0) on the model's viscous and Coulomb friction; 0 (the default) ignores
        friction.
    delta_amp : tuple of 6 floats, optional
        Disturbance amplitude on each joint (N m), >= 0. Default
        ``(5, 10, 5, 0.5, 0.5, 0.2)``.
    delta_freq : float, optional
        Disturbance angular frequency (rad/s). Default 3.
    q_center : tuple of 6 floats, optional
        Mean desired joint positions (rad); default the tracking task's q(0),
        ``(0, 0.17, -1.22, 0, -0.52, -1.57)`` (Sec. 10.1 ii).
    q_amp : tuple of 6 floats, optional
        Amplitudes of the desired sinusoids (rad). Default ``(0.4, 0.3, 0.3, 0.5, 0.3, 0.6)``.
    omega : float, optional
        Angular frequency of the desired trajectory (rad/s). Default 1.
    q0_offset : tuple of 6 floats, optional
        Initial position error q(0) - q_d(0) (rad). Default ``(0.1, -0.1, 0.1, -0.1, 0.1,
        -0.1)``.
    lam : tuple of 6 floats, optional
        Diagonal of the surface matrix Lambda (1/s), > 0. Default all 5.
    rho : float, optional
        Robust gain (rad/s^2), > 0. Default 60.
    epsilon : float, optional
        Boundary-layer radius on ``||s||`` of the smoothed law (rad/s), > 0. Default 0.05.
    eta : float, optional
        Reaching rate eta > 0 used for the reported gain requirement. Default 0.1.
    tf : float, optional
        Simulated duration (s), > 0. Default 4.
    dt : float, optional
        Control sampling period and plant step (s), > 0 and <= ``tf``. Default 1e-3.

    Raises
    ------
    ParameterError
        If a value is out of range.
    """

    model_mass_scale: float = 0.8
    model_payload: float = 4.5
    friction_scale: float = 0.0
    delta_amp: tuple = (5.0, 10.0, 5.0, 0.5, 0.5, 0.2)
    delta_freq: float = 3.0
    q_center: tuple = (0.0, 0.17, -1.22, 0.0, -0.52, -1.57)
    q_amp: tuple = (0.4, 0.3, 0.3, 0.5, 0.3, 0.6)
    omega: float = 1.0
    q0_offset: tuple = (0.1, -0.1, 0.1, -0.1, 0.1, -0.1)
    lam: tuple = (5.0, 5.0, 5.0, 5.0, 5.0, 5.0)
    rho: float = 60.0
    epsilon: float = 0.05
    eta: float = 0.1
    tf: float = 4.0
    dt: float = 1e-3
    _positive = ("model_mass_scale", "lam", "rho", "epsilon", "eta", "tf", "dt")
    _nonnegative = ("model_payload", "friction_scale", "delta_amp")

    def disturbance(self) -> Callable:
        """The disturbance torques delta_i(t) = delta_amp_i sin(delta_freq t + i pi/3) (N m).

        Returns
        -------
        callable
            ``delta(t)`` returning an ndarray of shape (6,), joint i = 0..5.
        """
        amp, w = np.array(self.delta_amp), self.delta_freq
        phase = np.arange(amp.size) * math.pi / 3.0
        return lambda t: amp * np.sin(w * t + phase)

    def models(self):
        """``(true, controller's)`` :class:`~smcvs.robot.dynamics.RobotDynamics`."""
        from dataclasses import replace
        from ..robot.dynamics import RigidBody, RobotDynamics, load_parameters
        true = load_parameters()
        k, f = self.model_mass_scale, self.friction_scale
        links = tuple(RigidBody(b.mass * k, b.com, b.inertia * k) for b in true.links)
        pay = true.payload
        ratio = self.model_payload / pay.mass if pay.mass > 0 else 0.0
        model = replace(true, links=links, viscous=true.viscous * f, coulomb=true.coulomb * f,
                        payload=RigidBody(self.model_payload, pay.com, pay.inertia * ratio))
        return RobotDynamics.from_dh(params=true), RobotDynamics.from_dh(params=model)

    def setup(self) -> ArmSetup:
        """The packaged KR6 R900 model, the controller's model of :meth:`models`, the
        trajectory and the run of :func:`~smcvs.sim.manipulator.simulate_torque_plant`.

        Returns
        -------
        ArmSetup

        Raises
        ------
        ParameterError
            If ``q_center`` does not have one value a joint.
        """
        true, model = self.models()
        n = true.n
        if len(self.q_center) != n:
            raise ParameterError("q_center", self.q_center, f"must have {n} values")
        delta = self.disturbance()
        traj = sinusoid_joint_trajectory(self.q_center, self.q_amp, self.omega)
        q0 = traj(0.0)[0] + np.array(self.q0_offset)
        return ArmSetup(
            ManipulatorPlant(true, delta), model, traj,
            lambda ctrl: simulate_torque_plant(true, ctrl, q0, self.tf, self.dt, delta),
            "KUKA KR6 R900, packaged inertial estimates (smcvs/data/kr6r900_inertia.toml)",
            {"mass_scale": self.model_mass_scale, "payload_kg": self.model_payload,
             "friction_scale": self.friction_scale},
            "DynamicPlant semi-implicit, 10 sub-steps a period; torque and delta sampled and held "
            "(zero-order hold)")
