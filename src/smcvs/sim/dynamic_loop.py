"""The fixed-step closed loop on the torque-driven plant (Sec. 7.4).

At every sample ``t_k = k Ts`` the oracle evaluates the true task at the plant's state
(``q``, ``q'`` and ``q''(t_k^-)``, the acceleration at the end of the previous period, which is
what differentiating a measured ``q'`` gives), the controller's belief turns it into a
:class:`~smcvs.control.laws.Measurement` (:class:`~smcvs.sim.loop.IdealBelief` or
:class:`~smcvs.sim.model_errors.ModelBelief` of Sec. 10.3), a :class:`DynamicsBelief` supplies what
the controller believes of the dynamics (``M_hat``, ``n_hat``), the torque law computes ``tau``
(eq. 53 directly, eq. 57 integrated, or a kinematic law through a computed-torque inner loop)
and :class:`~smcvs.sim.dynamic_plant.DynamicPlant` holds it over the period and integrates the
full eq. 50 - gravity, Coriolis/centrifugal terms and friction included, whatever the
controller believes.

:func:`simulate_dynamic` is the kinematic loop's :class:`~smcvs.sim.loop.FixedStepLoop` with a
:class:`TorqueActuation`: it returns the same :class:`~smcvs.sim.loop.SimResult`, with the same
stop statuses (``ok``, ``non-finite``, ``singular``, ``left-workspace``);
``command`` is the law's discontinuous action (``tau`` for eq. 53, ``tau'`` for eq. 57,
``q''_c`` or ``q'''_c`` for the computed-torque variant) and ``extra`` holds ``tau`` (the
applied torque, N m, one row per sample) and ``u_plus`` (the switching gain used).
"""

from __future__ import annotations

import numpy as np

from .._validate import choice, finite, positive
from ..errors import ParameterError
from ..robot.dynamics import RobotDynamics
from .dynamic_plant import DynamicPlant
from .model_errors import P_JOINT
from .loop import FixedStepLoop, SimResult

__all__ = ["DynamicsBelief", "TorqueActuation", "simulate_dynamic", "MASS_PATTERNS",
           "NLE_MODELS"]

#: How the controller's inertia error is spread over the joints.
MASS_PATTERNS = ("uniform", "joint")
#: What the controller's estimate of the non-linear effects contains.
NLE_MODELS = ("none", "gravity", "rigid", "full")


class DynamicsBelief:
    """What the controller believes of the arm's dynamics: ``M_hat(q)`` and ``n_hat(q, q')``.

    Parameters
    ----------
    model : RobotDynamics
        The controller's dynamic model (the true one, or e.g. one without the payload).
    mass_error : float, optional
        Relative inertia error ``m`` (``0.2`` is +20 %), > -1; default 0.
    pattern : {'uniform', 'joint'}, optional
        Default ``'uniform'``. ``'uniform'``: ``M_hat = (1 + m) M`` (every entry off by the same fraction: the
        effective switching gain of eq. 53/57 becomes ``(1 + m) u+``). ``'joint'``:
        ``M_hat = S M S`` with ``S = diag(sqrt(1 + m p))``, ``p = [-1, 1, -1, -1, -1, 1]`` the
        joint sign pattern of Sec. 10.3 (eq. 59): diagonal entries off by ``+-m`` joint by joint,
        still symmetric positive definite, and it couples the constraints (``|m| < 1``).
    nle : {'none', 'gravity', 'rigid', 'full'}, optional
        The estimate ``n_hat`` of ``H q' + F_v q' + F_s + G`` (eq. 50) given to a computed-torque
        inner loop: nothing (the SMC torque laws of eqs. 53/57 use none; the default), ``G``
        only, the rigid body terms ``H q' + G`` (friction unknown), or the model's full
        non-linear effects.

    Raises
    ------
    ParameterError
        If ``model`` is not a :class:`~smcvs.robot.dynamics.RobotDynamics`, ``mass_error``
        is ``<= -1`` (or outside ``(-1, 1)`` with ``pattern='joint'``), or ``pattern`` /
        ``nle`` is not one of the listed names.
    """

    def __init__(self, model: RobotDynamics, mass_error: float = 0.0, pattern: str = "uniform",
                 nle: str = "none"):
        if not isinstance(model, RobotDynamics):
            raise ParameterError("model", model, "must be a RobotDynamics")
        self.model = model
        self.mass_error = finite("mass_error", mass_error)
        self.pattern = choice("pattern", pattern, MASS_PATTERNS)
        self.nle_model = choice("nle", nle, NLE_MODELS)
        if self.mass_error <= -1.0:
            raise ParameterError("mass_error", mass_error, "must be > -1 (M_hat positive definite)")
        if pattern == "joint":
            if abs(self.mass_error) >= 1.0:
                raise ParameterError("mass_error", mass_error, "must be in (-1, 1) with pattern 'joint'")
            p = P_JOINT[: model.n] if model.n <= P_JOINT.size else np.ones(model.n)
            self._s = np.sqrt(1.0 + self.mass_error * p)

    def describe(self) -> dict:
        """The belief's parameters, for the record of a run.

        Returns
        -------
        dict
            ``mass_error``, ``pattern`` and ``nle`` as given at construction.
        """
        return {"mass_error": self.mass_error, "pattern": self.pattern, "nle": self.nle_model}

    def M(self, q) -> np.ndarray:
        """``M_hat(q)``.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint positions (rad) at which the controller evaluates its inertia.

        Returns
        -------
        ndarray, shape (n, n)
            The controller's joint-space inertia matrix (kg m^2): the model's ``M(q)``
            scaled by ``mass_error`` as ``pattern`` says.
        """
        M = self.model.M(q)
        if self.mass_error == 0.0:
            return M
        if self.pattern == "uniform":
            return (1.0 + self.mass_error) * M
        return self._s[:, None] * M * self._s[None, :]

    def nle(self, q, qd) -> np.ndarray | None:
        """``n_hat(q, q')``, or None for ``nle='none'``.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint positions (rad).
        qd : array_like, shape (n,)
            Joint velocities (rad/s).

        Returns
        -------
        ndarray, shape (n,), or None
            The controller's estimate of the non-linear joint torques (N m) of eq. 50: ``G(q)``
            for ``'gravity'``, ``H q' + G`` for ``'rigid'``, ``H q' + F_v q' + F_s + G`` for
            ``'full'``; None for ``'none'``. Not scaled by ``mass_error``.
        """
        kind = self.nle_model
        if kind == "none":
            return None
        if kind == "gravity":
            return self.model.gravity(q)
        if kind == "rigid":
            return self.model.nle(q, qd) - self.model.friction(qd)
        return self.model.nle(q, qd)


def _gain_used(law) -> float:
    """The switching gain the law used at its last step (adaptive or fixed)."""
    inner = getattr(law, "law", law)
    sched = getattr(inner, "u_plus_schedule", None)
    if sched is not None and hasattr(sched, "last"):
        return float(sched.last)
    for obj in (law, inner):
        val = getattr(obj, "last_u_plus", None)
        if val is not None:
            return float(val)
    return float(getattr(inner, "u_plus", np.nan))


class TorqueActuation:
    """A torque law driving the plant of eq. 50 (the actuation of :func:`simulate_dynamic`).

    Parameters
    ----------
    law : object
        ``torque(Measurement, M_hat, n_hat) -> tau``, ``phi(Measurement)``,
        ``needs_second_order`` and ``last_command``.
    plant : DynamicPlant
        The true arm; it holds ``tau`` over its period.
    dynamics_belief : DynamicsBelief
        The controller's ``M_hat`` and ``n_hat``.
    qdd0 : array_like, optional
        The measured ``q''(0^-)``; default zeros.
    """

    command_name = "torque"

    def __init__(self, law, plant: DynamicPlant, dynamics_belief: DynamicsBelief, qdd0=None):
        self.law, self.plant, self.dynamics_belief = law, plant, dynamics_belief
        self.n = n = plant.n
        self.needs_second_order = bool(getattr(law, "needs_second_order", True))
        self.extra_shapes = {"tau": n, "u_plus": ()}
        self.qdd_meas = np.zeros(n) if qdd0 is None else np.array(qdd0, dtype=float).reshape(n)
        self._tau = None

    def measured(self):
        """The joint state at the sample.

        Returns
        -------
        tuple of 3 ndarrays
            ``(q, q', q''(t_k^-))``: the plant's state and the acceleration at the end of the
            previous period (what differentiating a measured ``q'`` gives).
        """
        return self.plant.q, self.plant.qd, self.qdd_meas

    def decide(self, meas, q, qd):
        """The law's torque and constraint vector.

        Parameters
        ----------
        meas : Measurement
            What the controller sees at this sample.
        q, qd : ndarray, shape (n,)
            The measured joint state, where ``M_hat(q)`` and ``n_hat(q, q')`` are evaluated.

        Returns
        -------
        tau : ndarray, shape (n,)
            Joint torques (N m).
        phi : ndarray, shape (m,)
            The constraint vector.

        Raises
        ------
        SingularityError
            When the law's inverse meets a singular ``J_s``.
        """
        phi = self.law.phi(meas)
        dbel = self.dynamics_belief
        return self.law.torque(meas, dbel.M(q), dbel.nle(q, qd)), phi

    def commit(self, rec, k: int, truth, tau, phi, q, qd) -> None:
        """Record row ``k``: the state, the acceleration ``tau`` produces, ``tau`` and the gain.

        Parameters
        ----------
        rec : Recorder
            The loop's recorder.
        k : int
            The sample's row.
        truth : TaskState
            The true task at the sample.
        tau : ndarray, shape (n,)
            The torque, held over the coming period.
        phi : ndarray, shape (m,)
            The constraint vector (recorded by the loop).
        q, qd : ndarray, shape (n,)
            The measured joint state.
        """
        law = self.law
        self._tau = tau
        rec.write(k, q=q, qd=qd, qdd=self.plant.dynamics.forward_dynamics(q, qd, tau),
                  e_dot=truth.e_dot, tau=tau, u_plus=_gain_used(law),
                  command=law.last_command if law.last_command is not None else tau)

    def advance(self) -> None:
        """Hold ``tau`` over the period (:meth:`DynamicPlant.step`, which may raise
        :class:`~smcvs.errors.SimulationError`)."""
        self.plant.step(self._tau)
        self.qdd_meas = self.plant.qdd

    def extra(self, arrays: dict) -> dict:
        """The loop-specific signals of the result.

        Parameters
        ----------
        arrays : dict of str to ndarray
            The recorded (truncated) signals.

        Returns
        -------
        dict
            ``tau`` (N, n), ``u_plus`` (N,) and the dynamics belief's description.
        """
        return {"tau": arrays["tau"], "u_plus": arrays["u_plus"],
                "dynamics_belief": self.dynamics_belief.describe()}


def simulate_dynamic(law, oracle, plant: DynamicPlant, ts: float, duration: float,
                     dynamics_belief: DynamicsBelief | None = None, belief=None, qdd0=None,
                     progress=None, min_sigma_ratio: float = 1e-6, speed_factor: float = 2.0) -> SimResult:
    """Run the torque-level closed loop for ``duration`` seconds at sampling time ``ts``.

    Parameters
    ----------
    law : object
        ``torque(Measurement, M_hat, n_hat) -> tau``, ``phi(Measurement)`` and
        ``needs_second_order`` (:class:`smcvs.control.torque.SmcTorque`,
        :class:`~smcvs.control.torque.SmcTorqueRate`,
        :class:`~smcvs.control.torque.ComputedTorqueVS`).
    oracle : smcvs.sim.oracle.TaskOracle
        The true task.
    plant : DynamicPlant
        The true arm; its period ``dt`` must equal ``ts`` (the torque is held over a period).
    ts, duration : float
        Sampling time and run length (s).
    dynamics_belief : DynamicsBelief, optional
        The controller's ``M_hat``, ``n_hat``; default: the plant's true ``M``, no ``n_hat``.
    belief : object, optional
        The controller's kinematic belief (``measurement(truth, q, qd, qdd, t)``);
        :class:`~smcvs.sim.loop.IdealBelief` by default.
    qdd0 : array_like, optional
        The measured ``q''(0^-)``; default zeros (the arm held at rest before the start,
        Sec. 10.1 vi), whatever torque the law applies from ``t = 0``.
    progress : callable, optional
        ``progress(k, n)`` every 500 steps.
    min_sigma_ratio, speed_factor : float
        Stop with ``left-workspace`` at a singular ``J_s`` or a joint faster than
        ``speed_factor`` times its limit (as :func:`smcvs.sim.loop.simulate`).

    Returns
    -------
    SimResult
        ``qdd`` is the acceleration produced at the start of each period by the torque applied
        then; ``extra = {"tau": (N, n), "u_plus": (N,), "dynamics_belief": dict}``.
    """
    ts = positive("ts", ts)
    positive("duration", duration)
    if not isinstance(plant, DynamicPlant):
        raise ParameterError("plant", plant, "must be a DynamicPlant")
    if abs(plant.dt - ts) > 1e-12 * ts:
        raise ParameterError("plant.dt", plant.dt, f"must equal ts = {ts}")
    dbel = dynamics_belief or DynamicsBelief(plant.dynamics)
    loop = FixedStepLoop(TorqueActuation(law, plant, dbel, qdd0), oracle, ts, duration, belief,
                         progress, min_sigma_ratio, speed_factor)
    return loop.run()
