"""The paper's simulated tasks as data (Secs. 9.1 and 10.1), and the builder of a run.

A :class:`Scenario` holds every condition of a task; a user overrides any field from a TOML
file or from flags (:func:`scenario_from_dict`). :func:`build_run` turns a scenario and a
controller name into the controller, the true task (oracle), and the plant with its initial
conditions on the sliding surface (docs/conventions.md sec. 4, Sec. 9.1 vii).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ._exact_solve import solve
from .._validate import as_vector, choice, positive, replace_fields
from ..control import registry as controller_registry
from ..control.laws import CONTROLLERS, controller_order, make_controller
from ..errors import ParameterError
from ..robot import KukaKR6R900
from ..sim.model_errors import ModelBelief, ModelErrors
from ..sim.loop import IdealBelief
from ..sim.oracle import TaskOracle
from ..sim.plant import KinematicPlant
from ..sim.targets import EllipsoidalTarget, StaticTarget
from ..spatial import pose_to_matrix
from ..vision.pbvs import PBVSTask

__all__ = ["Scenario", "SCENARIOS", "get_scenario", "scenario_from_dict", "build_run",
           "refine_q0", "RunSetup"]


@dataclass(frozen=True)
class Scenario:
    """Conditions of one simulated task (all SI units, radians).

    The fields are validated on construction; the pose and joint fields are stored as tuples
    of 6 floats. The embedded instances are ``POSITIONING`` (Sec. 9.1) and ``TRACKING``
    (Sec. 10.1), both on the KUKA KR6 R900 of Table I.

    Parameters
    ----------
    name : str
        Scenario name, used in result files and figure titles (``"positioning"``,
        ``"tracking"``).
    ts : float
        Sampling (control) period T_s in s, > 0 (Sec. 9.1 viii: 1e-3).
    duration : float
        Simulated time in s, >= ``ts`` (30 s for positioning; 15 s for tracking, since the
        moving target leaves the workspace after about 17 s).
    q0 : tuple of 6 floats
        Initial joint configuration q(0) in rad (Secs. 9.1 iii and 10.1 ii).
    cMe : tuple of 6 floats, optional
        End-effector pose in the camera frame ^cM_e, compact notation ``[x, y, z, a, b, g]``
        in m and rad; default the identity (Sec. 9.1 i).
    target : {'static', 'ellipsoidal'}, optional
        Target motion: ``'static'`` holds the object at ``fMo`` (Sec. 9.1); ``'ellipsoidal'``
        is the moving object ^FM_O(t) of Sec. 10.1 v (``fMo`` is then unused). Default
        ``'static'``.
    fMo : tuple of 6 floats, optional
        Pose of the static object in the base frame F, compact notation (m, rad); with
        ``csMo`` it fixes the desired camera pose ^FM_C* = ^FM_O inv(^C*M_O). The positioning
        task uses the desired camera pose of Sec. 9.1 v with ``csMo`` the identity. Default
        zeros.
    csMo : tuple of 6 floats, optional
        Desired pose of the object in the desired camera frame ^C*M_O, compact notation (m,
        rad); ``[0, 0, 0.5, 0, 0, 0]`` for tracking (Sec. 10.1 iii). Default zeros (identity).
    Ka : float, optional
        Coefficient K_a > 0 of the first-order error equation (1/s), used by the
        acceleration-level laws (Secs. 9.1 ii, 10.1 i: 5 and 0.4). Default 5.
    Kj1 : float, optional
        Coefficient K_j1 > 0 of the second-order error equation (1/s), 3 sqrt(K_j2), i.e. a
        damping ratio of 1.5 (Secs. 9.1 ii, 10.1 i). Default 3 sqrt(5).
    Kj2 : float, optional
        Coefficient K_j2 > 0 of the second-order error equation (1/s^2), used by the jerk-level
        laws (Secs. 9.1 ii, 10.1 i: 5 and 0.4). Default 5.
    u_plus_pinv : float, optional
        Switching gain u^+ > 0 of an SMC that uses the pseudoinverse J_s^+ (Secs. 9.1 vi,
        10.1 iv: 1 and 0.5). Default 1.
    u_plus_transpose : float, optional
        Switching gain u^+ > 0 of an SMC that uses the transpose J_s^T (Secs. 9.1 vi,
        10.1 iv: 3 and 2). Default 3.
    refine_q0 : bool, optional
        Refine ``q0`` by Newton steps (:func:`smcvs.scenarios.paper.refine_q0`) so that
        e(0) = 0 exactly, as the tracking task needs (docs/conventions.md sec. 4); the printed q(0) is
        rounded to 0.01 rad. Default False.
    section : str, optional
        The paper section the conditions come from (``"9.1"``, ``"10.1"``), for reports.
        Default ``""``.

    Raises
    ------
    smcvs.errors.ParameterError
        If a time or gain is not a positive number (a bool is not one), ``duration < ts``, a
        pose or ``q0`` does not have 6 finite entries, ``q0`` lies outside the KR6 R900's joint
        limits (:data:`smcvs.robot.kuka.QLIM_DEG`), ``target`` is unknown or ``refine_q0`` is
        not a bool.
    """

    name: str
    ts: float
    duration: float
    q0: tuple
    cMe: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    target: str = "static"
    fMo: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    csMo: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    Ka: float = 5.0
    Kj1: float = 3.0 * math.sqrt(5.0)
    Kj2: float = 5.0
    u_plus_pinv: float = 1.0
    u_plus_transpose: float = 3.0
    refine_q0: bool = False
    section: str = ""

    def __post_init__(self):
        positive("ts", self.ts)
        positive("duration", self.duration)
        if self.duration < self.ts:
            raise ParameterError("duration", self.duration, f"must be >= ts = {self.ts}")
        for key in ("Ka", "Kj1", "Kj2", "u_plus_pinv", "u_plus_transpose"):
            positive(key, getattr(self, key))
        for key in ("q0", "cMe", "fMo", "csMo"):
            object.__setattr__(self, key, tuple(float(x) for x in as_vector(key, getattr(self, key), 6)))
        _check_joint_limits("q0", self.q0)
        for key in ("name", "section"):
            if not isinstance(getattr(self, key), str):
                raise ParameterError(key, getattr(self, key), "must be a string")
        if not isinstance(self.target, str):
            raise ParameterError("target", self.target, "must be 'static' or 'ellipsoidal'")
        choice("target", self.target, ("static", "ellipsoidal"))
        if not isinstance(self.refine_q0, bool):
            raise ParameterError("refine_q0", self.refine_q0, "must be true or false")

    def to_dict(self) -> dict:
        """The fields as a plain dict, as :func:`scenario_from_dict` and the results store use.

        Returns
        -------
        dict
            ``{field name: value}`` with the poses and ``q0`` as tuples of 6 floats.
        """
        return dataclasses.asdict(self)

    def u_plus(self, controller: str) -> float:
        """The switching gain the paper uses with this controller's inverse.

        Parameters
        ----------
        controller : str
            A controller name of ``smcvs.control.laws.CONTROLLERS`` (docs/conventions.md sec. 3), e.g.
            ``"smc-acc-pinv"``.

        Returns
        -------
        float
            ``u_plus_transpose`` if the controller uses J_s^T, else ``u_plus_pinv``.

        Raises
        ------
        smcvs.errors.ParameterError
            If ``controller`` is not a known name.
        """
        inv = CONTROLLERS[choice("controller", controller, CONTROLLERS)][2]
        return self.u_plus_transpose if inv == "transpose" else self.u_plus_pinv


def _check_joint_limits(name: str, q) -> None:
    """Refuse a joint configuration outside the KR6 R900's joint limits (rad)."""
    from ..robot.kuka import QLIM_DEG

    lo, hi = np.deg2rad(QLIM_DEG)
    for i, (v, a, b) in enumerate(zip(q, lo, hi)):
        if not a <= v <= b:
            raise ParameterError(name, list(q), f"joint {i + 1} = {v:.4g} rad is outside the "
                                 f"KR6 R900's limits [{a:.4g}, {b:.4g}] rad "
                                 f"([{np.rad2deg(a):g}, {np.rad2deg(b):g}] deg)")


#: Sec. 9.1: the desired camera pose of item v is the object pose with C*_M_O = I
#: (docs/conventions.md sec. 4: the pose printed in item iv is a copy error and is not needed).
POSITIONING = Scenario(
    name="positioning", section="9.1", ts=1e-3, duration=30.0,
    q0=(0.0, -0.82, 0.79, -0.35, -1.57, -2.09),
    target="static", fMo=(0.624, 0.001, 0.377, math.pi, 0.0, math.pi / 2),
    Ka=5.0, Kj2=5.0, Kj1=3.0 * math.sqrt(5.0), u_plus_pinv=1.0, u_plus_transpose=3.0)

#: Sec. 10.1: the moving object of item v, C*_M_O = [0, 0, 0.5, 0, 0, 0]; 15 s because the
#: target leaves the workspace after about 17 s (docs/conventions.md sec. 4).
TRACKING = Scenario(
    name="tracking", section="10.1", ts=1e-3, duration=15.0,
    q0=(0.0, 0.17, -1.22, 0.0, -0.52, -1.57),
    target="ellipsoidal", csMo=(0.0, 0.0, 0.5, 0.0, 0.0, 0.0),
    Ka=0.4, Kj2=0.4, Kj1=3.0 * math.sqrt(0.4), u_plus_pinv=0.5, u_plus_transpose=2.0,
    refine_q0=True)

SCENARIOS = {"positioning": POSITIONING, "tracking": TRACKING}


def get_scenario(name: str) -> Scenario:
    """One of the embedded scenarios by name.

    Parameters
    ----------
    name : {'positioning', 'tracking'}
        The scenario: the positioning task of Sec. 9.1 or the tracking task of Sec. 10.1.

    Returns
    -------
    Scenario
        The embedded (immutable) scenario.

    Raises
    ------
    smcvs.errors.ParameterError
        If ``name`` is not a key of ``SCENARIOS``.
    """
    return SCENARIOS[choice("scenario", name, SCENARIOS)]


def scenario_from_dict(base: Scenario, overrides: dict) -> Scenario:
    """``base`` with the fields of ``overrides`` replaced; unknown keys are rejected.

    Parameters
    ----------
    base : Scenario
        The scenario to start from, e.g. ``get_scenario("tracking")``.
    overrides : dict
        ``{field name: value}`` to replace, e.g. from a TOML file or the ``--ts`` and
        ``--duration`` flags; values are validated as in :class:`Scenario`.

    Returns
    -------
    Scenario
        A new scenario; ``base`` is unchanged.

    Raises
    ------
    smcvs.errors.ParameterError
        If a key is not a field of :class:`Scenario` or a value is invalid (including a
        value of the wrong type).
    """
    return replace_fields(Scenario, base, overrides, "a scenario parameter")


@dataclass
class RunSetup:
    """Everything a closed-loop run needs, as :func:`build_run` returns it.

    Parameters
    ----------
    scenario : Scenario
        The conditions of the task.
    controller_name : str
        The controller's name (docs/conventions.md sec. 3), e.g. ``"smc-jerk-pinv"``.
    controller : object
        The visual-servoing law built by ``smcvs.control.laws.make_controller`` from the
        scenario's gains (``SlidingModeVS`` or ``ContinuousVS``).
    oracle : smcvs.sim.oracle.TaskOracle
        The true task: the exact PBVS error e, Jacobian J_s and their derivatives against
        the true target.
    plant : smcvs.sim.plant.KinematicPlant
        The kinematic plant (eqs. 7-9) of the controller's order, holding the initial state
        and the low-level loop error of eqs. 59/60 if any.
    q0 : numpy.ndarray, shape (6,)
        The initial joint configuration actually used (rad): ``scenario.q0``, refined by
        :func:`smcvs.scenarios.paper.refine_q0` when ``scenario.refine_q0``.
    belief : object, optional
        What the controller believes of the task: a ``smcvs.sim.model_errors.ModelBelief`` when
        model errors are active, an ``smcvs.sim.loop.IdealBelief`` otherwise; ``None`` (the
        default) lets the loop use the truth.
    errors : smcvs.sim.model_errors.ModelErrors, optional
        The modelling errors of Sec. 10.3 applied to this run; default none.
    parameters : dict, optional
        A JSON-ready record of the run's inputs (scenario, controller, u^+, target-motion
        source, active errors, q(0), q'(0), q''(0)) for the results store; default empty.
    """

    scenario: Scenario
    controller_name: str
    controller: object
    oracle: TaskOracle
    plant: KinematicPlant
    q0: np.ndarray
    belief: object = None
    errors: ModelErrors = field(default_factory=ModelErrors)
    parameters: dict = field(default_factory=dict)


def make_oracle(scenario: Scenario, robot=None) -> TaskOracle:
    """The true task of a scenario."""
    robot = robot or KukaKR6R900()
    task = PBVSTask(robot, pose_to_matrix(scenario.cMe))
    if scenario.target == "static":
        target = StaticTarget(pose_to_matrix(scenario.fMo))
    else:
        target = EllipsoidalTarget()
    return TaskOracle(task, target, pose_to_matrix(scenario.csMo))


def refine_q0(oracle: TaskOracle, q0, iters: int = 20, tol: float = 1e-13) -> np.ndarray:
    """Newton steps ``q <- q - J_s^+ e`` on ``e(q, 0) = 0`` (docs/conventions.md sec. 4).

    The paper prints q(0) rounded to 0.01 rad, so the tracking task's e(0) is not exactly
    zero at the printed value; a few steps fix that with a change below 1e-3 rad.

    Parameters
    ----------
    oracle : smcvs.sim.oracle.TaskOracle
        The true task whose error e(q, t = 0) is driven to zero.
    q0 : array_like, shape (6,)
        Starting joint configuration (rad), e.g. the printed q(0) of Sec. 10.1 ii.
    iters : int, optional
        Maximum number of Newton steps. Default 20.
    tol : float, optional
        Stop when the Euclidean norm of e is below this (m and rad mixed, as e is).
        Default 1e-13.

    Returns
    -------
    numpy.ndarray, shape (6,)
        The refined joint configuration (rad).
    """
    q = np.array(q0, dtype=float)
    zero = np.zeros_like(q)
    for _ in range(iters):
        st = oracle.evaluate(q, zero, zero, 0.0)
        if np.linalg.norm(st.e) < tol:
            break
        q = q - solve(st.J, st.e, "J_s at the start")  # = pinv(J) e, in a fixed order
    return q


def initial_state(oracle: TaskOracle, order: str, scenario: Scenario, q0):
    """Initial ``(q', q'')`` on the sliding surface (Sec. 9.1 vii as settled in docs/conventions.md sec. 4).

    Acceleration order: ``q'(0) = J_s^+ (e'(0) - de/dt)`` with ``e'(0) = -e(0)/Ka``.
    Jerk order: ``e'(0) = 0`` and ``e''(0) = -e(0)/Kj2``, i.e. ``q'(0) = -J_s^+ de/dt`` and
    ``q''(0) = J_s^+ (e''(0) - J_s' q' - de'/dt)``. Velocity order: nothing to choose.
    With the tracking task's zero initial error and target at rest both are zero (Sec. 10.1 vi).
    """
    n = len(q0)
    zero = np.zeros(n)
    st = oracle.evaluate(q0, zero, zero, 0.0)
    J = st.J  # J_s^+ v = J_s^-1 v in a fixed order (_exact_solve): the same start on any BLAS
    if order == "acc":
        return solve(J, -st.e / scenario.Ka - st.de_dt, "J_s at q(0)"), zero
    if order == "jerk":
        qd = solve(J, -st.de_dt, "J_s at q(0)")
        st = oracle.evaluate(q0, qd, zero, 0.0)
        return qd, solve(J, -st.e / scenario.Kj2 - st.Jdot_qdot - st.dde_dt, "J_s at q(0)")
    return zero, zero


def surface_order(controller: str) -> str:
    """Order of the sliding surface the controller's initial state must satisfy."""
    return controller_registry.get(controller).level  # continuous-vel ~ acc, continuous-acc ~ jerk


def build_run(scenario: Scenario, controller: str, robot=None, errors: ModelErrors | None = None,
              target_motion: str = "given") -> RunSetup:
    """Controller, true task, the controller's belief and the plant with its initial conditions.

    ``errors`` (Sec. 10.3) corrupt the controller's model and the low-level loop only; the
    initial conditions are computed from the true model (Sec. 9.1 vii), so that every run of a
    comparison starts from the same state.

    Parameters
    ----------
    scenario : Scenario
        The task conditions (Secs. 9.1, 10.1).
    controller : str
        A controller name of ``smcvs.control.laws.CONTROLLERS`` (docs/conventions.md sec. 3), e.g.
        ``"smc-acc-pinv"`` (eq. 34) or ``"continuous-vel"`` (eq. 43).
    robot : smcvs.robot.KukaKR6R900, optional
        The true robot; default a new KR6 R900 with the DH table of Table I.
    errors : smcvs.sim.model_errors.ModelErrors, optional
        The modelling errors of Sec. 10.3 (eqs. 59-64 and the Jacobian error); default none.
    target_motion : {'given', 'estimate'}, optional
        Source of the continuous laws' target-motion term de/dt: ``'given'`` (the default)
        takes it from the oracle (corrupted by eq. 61 when that error is set); ``'estimate'``
        computes it from eqs. 44/47 with the measured error derivatives.

    Returns
    -------
    RunSetup
        The controller, oracle, plant (with q(0), q'(0), q''(0) on the sliding surface),
        belief, errors and a record of the parameters.

    Raises
    ------
    smcvs.errors.ParameterError
        If ``controller`` or ``target_motion`` is not a known name.
    """
    errors = errors or ModelErrors()
    choice("controller", controller, CONTROLLERS)
    oracle = make_oracle(scenario, robot)
    q0 = np.array(scenario.q0)
    if scenario.refine_q0:
        q0 = refine_q0(oracle, q0)
    ctrl = make_controller(controller, scenario.Ka, scenario.Kj1, scenario.Kj2,
                           scenario.u_plus(controller), target_motion=target_motion,
                           ts=scenario.ts)
    order = controller_order(controller)
    qd0, qdd0 = initial_state(oracle, surface_order(controller), scenario, q0)
    if order == "vel":
        qd0 = np.zeros_like(q0)
    if order != "jerk":
        qdd0 = np.zeros_like(q0)
    plant = KinematicPlant(order, q0, qd0, qdd0, lowlevel=errors.lowlevel())
    belief = ModelBelief(oracle, errors) if errors.active() else IdealBelief()
    params = {"scenario": scenario.to_dict(), "controller": controller,
              "u_plus": scenario.u_plus(controller), "target_motion": target_motion,
              "errors": errors.active(),
              "q0_used": q0.tolist(), "qd0": qd0.tolist(), "qdd0": qdd0.tolist()}
    return RunSetup(scenario, controller, ctrl, oracle, plant, q0, belief, errors, params)
