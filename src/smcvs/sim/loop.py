"""The fixed-step closed loop: true task -> measurement -> controller -> low-level loop -> plant.

At every sample ``t_k = k Ts`` the oracle evaluates the true task, the controller's *belief*
turns it into a :class:`~smcvs.control.laws.Measurement` (with an ideal belief this is the truth; the
modelling errors of Sec. 10.3 corrupt it), the controller computes its command, the low-level
hook executes it and the plant advances by forward Euler. The run stops with a clear status if
the state or command becomes non-finite, the controller meets a singular Jacobian, or the arm
reaches a singular configuration (leaves its workspace).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .._validate import positive
from ..control.laws import Measurement
from ..errors import SingularityError
from ..spatial import thetau

__all__ = ["IdealBelief", "SimResult", "simulate", "STATUSES"]

#: How a run of the fixed-step loops can end (``SimResult.status``).
STATUSES = ("ok", "non-finite", "singular", "left-workspace")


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


def state_stop(t, q, qd, qdd, qd_max, speed_factor):
    """``(status, message)`` when the joint state must stop a run (non-finite, or a joint speed
    beyond ``speed_factor`` times its limit: the target is out of reach), else None."""
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))):
        return "non-finite", f"non-finite joint state at t = {t:.4f} s"
    if qd_max is not None:
        ratio = np.abs(qd) / (speed_factor * qd_max)
        if np.any(ratio > 1.0):
            j = int(np.argmax(ratio))
            return "left-workspace", (f"t = {t:.4f} s: joint {j + 1} speed {abs(qd[j]):.3g} rad/s "
                                      f"exceeds {speed_factor:g} x its limit {qd_max[j]:.3g} rad/s "
                                      "(target out of reach)")
    return None


def jacobian_stop(t, J, min_sigma_ratio):
    """``(status, message)`` when the true ``J_s`` is singular (the arm left its workspace)."""
    sv = np.linalg.svd(J, compute_uv=False)
    if sv[-1] < min_sigma_ratio * sv[0]:
        return "left-workspace", f"singular configuration at t = {t:.4f} s (sigma ratio {sv[-1] / sv[0]:.2e})"
    return None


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
    duration = positive("duration", duration)
    belief = belief or IdealBelief()
    n_steps = int(round(duration / ts))
    n, m = plant.q.shape[0], 6
    rec = {k: np.full((n_steps, w), np.nan) for k, w in
           (("q", n), ("qd", n), ("qdd", n), ("camera", 6), ("target", 3), ("e", m),
            ("e_dot", m), ("phi", m), ("command", n))}
    t_arr = np.arange(n_steps) * ts
    status, message = "ok", ""
    start = time.perf_counter()
    second = bool(getattr(controller, "needs_second_order", True))
    qd_max = getattr(oracle.task.robot, "qd_max", None)
    k = 0
    for k in range(n_steps):
        t = t_arr[k]
        q, qd, qdd = plant.q, plant.qd, plant.qdd
        stop = state_stop(t, q, qd, qdd, qd_max, speed_factor)
        if stop is None:
            truth = oracle.evaluate(q, qd, qdd, t, second)
            stop = jacobian_stop(t, truth.J, min_sigma_ratio)
        if stop is not None:
            status, message = stop
            break
        meas = belief.measurement(truth, q, qd, qdd, t)
        try:
            u = controller.command(meas)
            phi = controller.phi(meas)
        except SingularityError as exc:
            status, message = "singular", f"t = {t:.4f} s: {exc}"
            break
        if not np.all(np.isfinite(u)):
            status, message = "non-finite", f"non-finite command at t = {t:.4f} s"
            break
        u_applied = plant.apply(u)
        plant.hold(u_applied)
        rec["q"][k], rec["qd"][k], rec["qdd"][k] = plant.q, plant.qd, plant.qdd
        rec["camera"][k, :3] = truth.fMc[:3, 3]
        rec["camera"][k, 3:] = thetau(truth.fMc[:3, :3])
        rec["target"][k] = oracle.desired_pose(t)[:3, 3]
        rec["e"][k], rec["phi"][k], rec["command"][k] = truth.e, phi, u
        rec["e_dot"][k] = truth.J @ plant.qd + truth.de_dt
        plant.step(u_applied, ts)
        if progress is not None and k % 500 == 0:
            progress(k, n_steps)
    else:
        k = n_steps
    if status != "ok":
        for key in rec:
            rec[key] = rec[key][:k]
        t_arr = t_arr[:k]
    return SimResult(t=t_arr, status=status, message=message,
                     wall_time=time.perf_counter() - start, **rec)
