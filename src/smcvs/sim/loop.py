"""The fixed-step closed loop: true task -> measurement -> controller -> actuation -> plant.

At every sample ``t_k = k Ts`` the oracle evaluates the true task, the controller's *belief*
turns it into a :class:`~smcvs.control.laws.Measurement` (with an ideal belief this is the truth; the
modelling errors of Sec. 10.3 corrupt it), the controller computes its command, and an
*actuation* executes it: the kinematic plant's low-level hook and forward Euler (eqs. 7-9,
:func:`simulate`), or the torque-driven plant of eq. 50
(:func:`smcvs.sim.dynamic_loop.simulate_dynamic`). Both are one :class:`FixedStepLoop`, a
:class:`~smcvs.sim.closed_loop.ClosedLoop`. The run stops with a clear status if the state or
command becomes non-finite, the controller meets a singular Jacobian, or the arm reaches a
singular configuration (leaves its workspace).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import positive
from ..control.laws import Measurement
from ..errors import SimulationError, SingularityError
from ..spatial import thetau
from .closed_loop import FIXED_STEP_STATUSES, ClosedLoop, Recorder, Stop, jacobian_stop, state_stop

__all__ = ["IdealBelief", "SimResult", "FixedStepLoop", "KinematicActuation", "simulate",
           "STATUSES"]

#: How a run of the fixed-step loops can end (``SimResult.status``).
STATUSES = FIXED_STEP_STATUSES


class IdealBelief:
    """The controller knows the true ``J_s``, ``J_s' q'`` and target motion."""

    def describe(self) -> dict:
        """The belief's modelling errors, for the record of a run.

        Returns
        -------
        dict
            ``{}``: none.
        """
        return {}

    def measurement(self, truth, q, qd, qdd, t) -> Measurement:
        """The controller's measurement: the truth, unchanged.

        Parameters
        ----------
        truth : TaskState
            Exact task quantities from :meth:`smcvs.sim.oracle.TaskOracle.evaluate`.
        q : ndarray, shape (n,)
            Joint positions (rad); unused (``truth`` is already evaluated there).
        qd : ndarray, shape (n,)
            Joint velocities (rad/s), passed on as ``q_dot``.
        qdd : ndarray, shape (n,)
            Joint accelerations (rad/s^2), passed on as ``q_ddot``.
        t : float
            Time (s); unused.

        Returns
        -------
        Measurement
            ``e``, ``J``, ``e_dot``, ``e_ddot``, ``de_dt``, ``dde_dt`` and ``Jdot_qdot`` of
            ``truth``.
        """
        return Measurement(e=truth.e, J=truth.J, e_dot=truth.e_dot, e_ddot=truth.e_ddot,
                           q_dot=qd, q_ddot=qdd, de_dt=truth.de_dt, dde_dt=truth.dde_dt,
                           Jdot_qdot=truth.Jdot_qdot)


@dataclass
class SimResult:
    """Recorded signals of one run (one row per sample ``t_k``).

    A run that stops early keeps only the samples before the stop.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample instants ``t_k = k Ts`` (s).
    q, qd, qdd : ndarray, shape (N, n)
        Joint positions (rad), velocities (rad/s) and accelerations (rad/s^2) at ``t_k``; in
        the kinematic loop the executed command of ``t_k`` is already in them (the held
        velocity of a velocity law, the held acceleration of an acceleration law).
    camera : ndarray, shape (N, 6)
        Camera pose ``F_M_C`` as ``[x, y, z]`` (m) and ``thetau`` (rad) (the marker frame for
        an eye-to-hand task).
    target : ndarray, shape (N, 3)
        Position of the desired camera frame ``F_M_C*`` (m) (the desired marker position for
        an eye-to-hand task).
    e, e_dot : ndarray, shape (N, m)
        Task error (eq. 23) and its time derivative (the multi-rate loop records them as the
        controller saw them).
    phi : ndarray, shape (N, m)
        The controller's constraint function vector (eqs. 23, 29, 35), ``phi(Measurement)``.
    command : ndarray, shape (N, n)
        The controller's command ``u_c``, before the low-level loop's errors.
    status : str, optional
        How the run ended: ``'ok'`` (full length), ``'non-finite'``, ``'singular'`` or
        ``'left-workspace'`` (``STATUSES``; the multi-rate loop adds
        ``'tracking-lost'``).
    message : str, optional
        Why it stopped, with the time; empty for ``'ok'``.
    wall_time : float, optional
        Wall-clock duration of the run (s).
    extra : dict, optional
        Loop-specific signals and facts (e.g. ``engine``, ``tau``, ``e_true``); empty by
        default.
    reason : str, optional
        The stop reason, a key of :data:`smcvs.sim.closed_loop.STOP_REASONS` (e.g.
        ``'joint-speed'`` for a ``'left-workspace'`` status); empty for ``'ok'``.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    camera: np.ndarray          # [x, y, z, thetau] of F_M_C
    target: np.ndarray          # [x, y, z] of F_M_C* (the desired camera position)
    e: np.ndarray
    e_dot: np.ndarray
    phi: np.ndarray
    command: np.ndarray
    status: str = "ok"
    message: str = ""
    wall_time: float = 0.0
    extra: dict = field(default_factory=dict)
    reason: str = ""

    def arrays(self) -> dict:
        """The recorded signals by name, without the status fields and ``extra``.

        Returns
        -------
        dict of str to ndarray
            ``t``, ``q``, ``qd``, ``qdd``, ``camera``, ``target``, ``e``, ``e_dot``, ``phi``
            and ``command`` (the arrays themselves, not copies).
        """
        return {k: getattr(self, k) for k in ("t", "q", "qd", "qdd", "camera", "target", "e",
                                              "e_dot", "phi", "command")}


#: The signals of :class:`SimResult` recorded by every fixed-step loop, with their row widths
#: (``n`` stands for the number of joints, ``m`` for the task dimension).
_CORE = (("q", "n"), ("qd", "n"), ("qdd", "n"), ("camera", 6), ("target", 3), ("e", "m"),
         ("e_dot", "m"), ("phi", "m"), ("command", "n"))


class KinematicActuation:
    """The kinematic plant of eqs. 7-9 under a command law (the actuation of :func:`simulate`).

    Parameters
    ----------
    controller : object
        ``command(Measurement) -> u`` and ``phi(Measurement)``.
    plant : smcvs.sim.plant.KinematicPlant
        The true arm and its low-level loop; its order must match the controller's.
    ts : float
        Sampling time (s): the forward-Euler step.
    """

    command_name = "command"
    extra_shapes: dict = {}

    def __init__(self, controller, plant, ts: float):
        self.controller, self.plant, self.ts = controller, plant, ts
        self.n = plant.q.shape[0]
        self.needs_second_order = bool(getattr(controller, "needs_second_order", True))
        self._applied = None

    def measured(self):
        """The joint state at the sample.

        Returns
        -------
        tuple of 3 ndarrays
            ``(q, q', q'')`` of the plant (its arrays, not copies).
        """
        p = self.plant
        return p.q, p.qd, p.qdd

    def decide(self, meas, q, qd):
        """The controller's command and constraint vector.

        Parameters
        ----------
        meas : Measurement
            What the controller sees at this sample.
        q, qd : ndarray, shape (n,)
            The measured joint state (unused by a kinematic law).

        Returns
        -------
        u : ndarray, shape (n,)
            The command ``u_c``.
        phi : ndarray, shape (m,)
            The constraint vector.

        Raises
        ------
        SingularityError
            When the law's inverse meets a singular ``J_s``.
        """
        u = self.controller.command(meas)
        return u, self.controller.phi(meas)

    def commit(self, rec: Recorder, k: int, truth, u, phi, q, qd) -> None:
        """Execute ``u`` (low-level hook, hold) and record row ``k``'s joint signals.

        Parameters
        ----------
        rec : Recorder
            The loop's recorder.
        k : int
            The sample's row.
        truth : TaskState
            The true task at the sample.
        u : ndarray, shape (n,)
            The command.
        phi : ndarray, shape (m,)
            The constraint vector (recorded by the loop).
        q, qd : ndarray, shape (n,)
            The measured joint state.
        """
        plant = self.plant
        self._applied = plant.apply(u)
        plant.hold(self._applied)
        rec.write(k, q=plant.q, qd=plant.qd, qdd=plant.qdd, command=u,
                  e_dot=truth.J @ plant.qd + truth.de_dt)

    def advance(self) -> None:
        """Forward Euler over the period with the executed command."""
        self.plant.step(self._applied, self.ts)

    def extra(self, arrays: dict) -> dict:
        """The loop-specific signals of the result.

        Parameters
        ----------
        arrays : dict of str to ndarray
            The recorded (truncated) signals.

        Returns
        -------
        dict
            ``{}``: none.
        """
        return {}


class FixedStepLoop(ClosedLoop):
    """The fixed-step closed loop of :func:`simulate` and
    :func:`~smcvs.sim.dynamic_loop.simulate_dynamic`, one sample per :meth:`step`.

    Parameters
    ----------
    actuation : object
        :class:`KinematicActuation` or :class:`~smcvs.sim.dynamic_loop.TorqueActuation`: the
        law and the plant (``measured``, ``decide``, ``commit``, ``advance``, ``extra``,
        ``n``, ``needs_second_order``, ``command_name``, ``extra_shapes``).
    oracle : smcvs.sim.oracle.TaskOracle
        The true task.
    ts, duration : float
        Sampling time and length of the run (s), > 0.
    belief : object, optional
        ``measurement(truth, q, qd, qdd, t) -> Measurement``; :class:`IdealBelief` by default.
    progress : callable, optional
        ``progress(k, n)`` every 500 samples.
    min_sigma_ratio, speed_factor : float, optional
        The stop rules (see :func:`simulate`); defaults 1e-6 and 2.

    Raises
    ------
    ParameterError
        If ``ts`` or ``duration`` is not a finite number > 0.
    """

    def __init__(self, actuation, oracle, ts: float, duration: float, belief=None,
                 progress=None, min_sigma_ratio: float = 1e-6, speed_factor: float = 2.0):
        ts = positive("ts", ts)
        duration = positive("duration", duration)
        n_steps = int(round(duration / ts))
        super().__init__(n_steps, progress)
        self.actuation, self.oracle, self.ts = actuation, oracle, ts
        self.belief = belief or IdealBelief()
        self.min_sigma_ratio, self.speed_factor = min_sigma_ratio, speed_factor
        self.qd_max = getattr(oracle.task.robot, "qd_max", None)
        widths = {"n": actuation.n, "m": 6}
        self.rec = Recorder(n_steps, {**{k: widths.get(w, w) for k, w in _CORE},
                                      **actuation.extra_shapes})
        self.t_grid = np.arange(n_steps) * ts

    def _step(self, k: int) -> Stop | None:
        t = self.t_grid[k]
        act = self.actuation
        q, qd, qdd = act.measured()
        stop = state_stop(t, q, qd, qdd, self.qd_max, self.speed_factor)
        if stop is None:
            truth = self.oracle.evaluate(q, qd, qdd, t, act.needs_second_order)
            stop = jacobian_stop(t, truth.J, self.min_sigma_ratio)
        if stop is not None:
            return stop
        meas = self.belief.measurement(truth, q, qd, qdd, t)
        try:
            u, phi = act.decide(meas, q, qd)
        except SingularityError as exc:
            return Stop("singular-jacobian", f"t = {t:.4f} s: {exc}")
        if not np.all(np.isfinite(u)):
            return Stop("non-finite-command", f"non-finite {act.command_name} at t = {t:.4f} s")
        rec = self.rec
        act.commit(rec, k, truth, u, phi, q, qd)
        rec["camera"][k, :3] = truth.fMc[:3, 3]
        rec["camera"][k, 3:] = thetau(truth.fMc[:3, :3])
        rec.write(k, target=self.oracle.desired_pose(t)[:3, 3], e=truth.e, phi=phi)
        try:
            act.advance()
        except SimulationError as exc:
            return Stop("non-finite-plant", f"t = {t:.4f} s: {exc}", recorded=True)
        return None

    def result(self) -> SimResult:
        """The recorded run: every sample, or the samples before the stop.

        Returns
        -------
        SimResult
            With ``extra`` from the actuation.
        """
        arrays = self.rec.truncated(self.k)
        extra = self.actuation.extra(arrays)
        return SimResult(t=self.t_grid[:self.k], status=self.status, message=self.message,
                         wall_time=self.wall_time, extra=extra, reason=self.reason,
                         **{key: arrays[key] for key, _ in _CORE})


def simulate(controller, oracle, plant, ts: float, duration: float, belief=None,
             progress=None, min_sigma_ratio: float = 1e-6, speed_factor: float = 2.0) -> SimResult:
    """Run the closed loop for ``duration`` seconds at sampling time ``ts``.

    Parameters
    ----------
    controller : object
        ``command(Measurement) -> u`` and ``phi(Measurement)`` (a law of :mod:`smcvs.control`).
    oracle : smcvs.sim.oracle.TaskOracle
        The true task.
    plant : smcvs.sim.plant.KinematicPlant
        The true arm and its low-level loop; its order must match the controller's.
    ts, duration : float
        Sampling time and length of the run (s).
    belief : object, optional
        ``measurement(truth, q, qd, qdd, t) -> Measurement``; :class:`IdealBelief` by default.
    progress : callable, optional
        Called as ``progress(k, n)`` every few hundred steps.
    min_sigma_ratio : float, optional
        The run stops with status ``left-workspace`` when the true ``J_s`` has
        ``sigma_min / sigma_max`` below this (a singular configuration); default 1e-6.
    speed_factor : float, optional
        ... or when a joint speed exceeds ``speed_factor`` times the arm's limit (the target is
        out of reach: near the workspace boundary the law demands motions the arm cannot make).
        The limits come from ``oracle.task.robot.qd_max`` (none: no check); default 2.

    Returns
    -------
    SimResult
        One row per sample; ``status`` one of ``STATUSES``, with the samples up to the
        stop when the run ends early.

    Raises
    ------
    ParameterError
        If ``ts`` or ``duration`` is not a finite number > 0.
    """
    ts = positive("ts", ts)
    loop = FixedStepLoop(KinematicActuation(controller, plant, ts), oracle, ts, duration, belief,
                         progress, min_sigma_ratio, speed_factor)
    return loop.run()
