"""A torque-driven robot plant: eq. 50 integrated over a zero-order-held control period.

The controller of Sec. 7.4 commands a torque every ``dt`` (1 ms in the paper's robot cell); the
plant holds it constant over the period and integrates

    M(q) qdd = tau - H(q, qd) qd - G(q) - F_v qd - F_s(qd) - J^T F_ee            (eq. 50)

with ``substeps`` sub-steps. Two integrators:

``"semi-implicit"`` (default)
    Per sub-step h: ``(M + h D) dqd = h (tau - H qd - G - F(qd) - J^T F_ee)``, ``qd += dqd``,
    ``q += h qd`` (new velocity), where ``D = dF/dqd`` is the friction slope. The friction is
    taken linearly implicit and the position update is symplectic Euler. Why: the switching
    torque ``sign(.) u+`` is piecewise constant over each period, so the discontinuities fall
    on period boundaries and do not call for a higher-order method; what is stiff is the
    smoothed static friction, whose slope ``F_c / coulomb_width`` over a small inertia (the
    wrist) gives time constants well below 1 ms. The implicit friction is unconditionally
    stable for any tanh width, costs one CRBA, one RNEA and one n x n solve per sub-step, and
    symplectic Euler keeps the energy of the conservative chain bounded (no secular drift).
``"rk4"``
    Classical Runge-Kutta on ``(q, qd)`` with ``qdd`` from the articulated-body algorithm,
    4 evaluations per sub-step. Accurate (4th order) for smooth cases and for checking the
    default (its energy error is ~1e-12 J where the default's is ~0.06 J, see the tests); but
    explicit: unless ``h < ~2.8 / max eig(M^-1 D)`` it limit-cycles around zero velocity
    where the arm should stick (tanh width 1e-4 rad/s: ``|qd| ~ 4e-3`` instead of 7e-5 rad/s).

The external wrench ``F_ee = [f; m]`` is the wrench exerted **by the tool on the environment**
(world frame F, moment about the tool-frame origin, as in
:mod:`smcvs.robot.dynamics`); an environment pushing on the robot with ``w`` is ``F_ee = -w``.
It may be a constant array or a callable ``f_ee(t, q, qd)`` evaluated at every sub-step.

The plant does not draw or print.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_vector, choice, positive
from ..errors import ParameterError, SimulationError
from ..robot.dynamics import RobotDynamics

__all__ = ["DynamicPlant", "METHODS"]

METHODS = ("semi-implicit", "rk4")


class DynamicPlant:
    """Rigid-body robot driven by joint torques (state ``q``, ``qd``, time ``t``).

    Parameters
    ----------
    dynamics : RobotDynamics
        The true robot (what the plant integrates; the controller may believe another).
    q0, qd0 : array_like, shape (n,)
        Initial state (rad, rad/s); ``qd0`` defaults to zero.
    dt : float
        Control period over which a commanded torque is held (s), default 1 ms.
    substeps : int
        Integration sub-steps per period (default 10, i.e. h = 0.1 ms).
    method : {"semi-implicit", "rk4"}
        See the module notes.

    Attributes
    ----------
    t : float
        Simulated time (s).
    nsteps, nsubsteps : int
        Counters of periods and sub-steps taken.
    status : str
        ``"running"`` or ``"failed"`` (non-finite state).

    Examples
    --------
    >>> import numpy as np
    >>> from smcvs.robot.dynamics import RobotDynamics
    >>> from smcvs.sim.dynamic_plant import DynamicPlant
    >>> dyn = RobotDynamics.from_dh()
    >>> plant = DynamicPlant(dyn, q0=[0, -1.57, 1.57, 0, 0, 0])
    >>> q, qd = plant.step(dyn.gravity(plant.q))    # gravity compensation: stays put
    >>> bool(np.abs(qd).max() < 1e-2)
    True
    """

    def __init__(self, dynamics: RobotDynamics, q0, qd0=None, *, dt: float = 1e-3,
                 substeps: int = 10, method: str = "semi-implicit"):
        if not isinstance(dynamics, RobotDynamics):
            raise ParameterError("dynamics", dynamics, "must be a RobotDynamics")
        self._dyn = dynamics
        n = dynamics.n
        self._q = as_vector("q0", q0, n).copy()
        self._qd = np.zeros(n) if qd0 is None else as_vector("qd0", qd0, n).copy()
        self._qdd = np.zeros(n)
        self.dt = positive("dt", dt)
        if not isinstance(substeps, (int, np.integer)) or substeps < 1:
            raise ParameterError("substeps", substeps, "must be an integer >= 1")
        self.substeps = int(substeps)
        self.method = choice("method", method, METHODS)
        self._M = np.empty((n, n))
        self.t = 0.0
        self.nsteps = 0
        self.nsubsteps = 0
        self.status = "running"

    @property
    def n(self) -> int:
        """Number of joints."""
        return self._dyn.n

    @property
    def q(self) -> np.ndarray:
        """Joint positions (rad), a copy."""
        return self._q.copy()

    @property
    def qd(self) -> np.ndarray:
        """Joint velocities (rad/s), a copy."""
        return self._qd.copy()

    @property
    def qdd(self) -> np.ndarray:
        """Joint accelerations of the last sub-step (rad/s^2), a copy."""
        return self._qdd.copy()

    @property
    def dynamics(self) -> RobotDynamics:
        """The true dynamics being integrated."""
        return self._dyn

    def reset(self, q0, qd0=None, t: float = 0.0) -> None:
        """Restart from a new state (counters are zeroed).

        The acceleration is set to zero and the status back to ``"running"``, so a failed
        plant can be reused.

        Parameters
        ----------
        q0 : array_like, shape (n,)
            New joint positions (rad).
        qd0 : array_like, shape (n,), optional
            New joint velocities (rad/s); default zero.
        t : float, optional
            New simulated time (s), default 0.

        Raises
        ------
        ParameterError
            If ``q0`` or ``qd0`` is not a finite vector of length ``n``.
        """
        n = self.n
        self._q[:] = as_vector("q0", q0, n)
        self._qd[:] = 0.0 if qd0 is None else as_vector("qd0", qd0, n)
        self._qdd[:] = 0.0
        self.t = float(t)
        self.nsteps = self.nsubsteps = 0
        self.status = "running"

    def energy(self) -> float:
        """Kinetic plus potential energy of the current state (J)."""
        return self._dyn.energy(self._q, self._qd)

    def step(self, tau, f_ee=None) -> tuple[np.ndarray, np.ndarray]:
        """Hold ``tau`` for one period ``dt`` and integrate.

        Parameters
        ----------
        tau : array_like, shape (n,)
            Commanded joint torques (N m).
        f_ee : array_like shape (6,) or callable ``(t, q, qd) -> (6,)``, optional
            Wrench exerted by the tool on the environment (world frame, about the tool origin).

        Returns
        -------
        q, qd : ndarray
            The state at the end of the period (copies).

        Raises
        ------
        SimulationError
            If the state becomes non-finite.
        """
        if self.status != "running":
            raise SimulationError("the plant has failed; call reset()")
        tau = as_vector("tau", tau, self.n)
        wrench = f_ee
        if f_ee is not None and not callable(f_ee):
            wrench = as_vector("f_ee", f_ee, 6)
        h = self.dt / self.substeps
        sub = self._semi_implicit if self.method == "semi-implicit" else self._rk4
        for k in range(self.substeps):
            sub(tau, wrench, self.t + k * h, h)
        self.nsubsteps += self.substeps
        self.nsteps += 1
        self.t += self.dt
        if not (np.all(np.isfinite(self._q)) and np.all(np.isfinite(self._qd))):
            self.status = "failed"
            raise SimulationError(f"non-finite state at t = {self.t:.6g} s")
        return self._q.copy(), self._qd.copy()

    # ---- integrators --------------------------------------------------------------------
    def _ext(self, wrench, t, q, qd):
        if wrench is None:
            return 0.0
        w = wrench(t, q, qd) if callable(wrench) else wrench
        return self._dyn._jacobian(q).T @ as_vector("f_ee", w, 6)

    def _semi_implicit(self, tau, wrench, t, h):
        dyn, q, qd, M = self._dyn, self._q, self._qd, self._M
        dyn._mass(q, out=M)
        rhs = tau - dyn._bias(q, qd) - dyn._friction(qd) - self._ext(wrench, t, q, qd)
        M[np.diag_indices_from(M)] += h * dyn._friction_slope(qd)
        dqd = np.linalg.solve(M, h * rhs)
        self._qdd[:] = dqd / h
        qd += dqd
        q += h * qd

    def _accel(self, tau, wrench, t, q, qd):
        dyn = self._dyn
        rhs = tau - dyn._friction(qd) - self._ext(wrench, t, q, qd)
        return np.array(dyn._aba(q, qd, rhs))

    def _rk4(self, tau, wrench, t, h):
        q, qd = self._q, self._qd
        a1 = self._accel(tau, wrench, t, q, qd)
        v2 = qd + 0.5 * h * a1
        a2 = self._accel(tau, wrench, t + 0.5 * h, q + 0.5 * h * qd, v2)
        v3 = qd + 0.5 * h * a2
        a3 = self._accel(tau, wrench, t + 0.5 * h, q + 0.5 * h * v2, v3)
        v4 = qd + h * a3
        a4 = self._accel(tau, wrench, t + h, q + h * v3, v4)
        q += (h / 6.0) * (qd + 2.0 * v2 + 2.0 * v3 + v4)
        qd += (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        self._qdd[:] = a4
