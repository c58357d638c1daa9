"""The compiled torque-level loop (Sec. 7.4): the runs of
:func:`smcvs.sim.dynamic_loop.simulate_dynamic`, about 50 times faster.

:func:`simulate_dynamic_fast` takes the same arguments as the reference
:func:`~smcvs.sim.dynamic_loop.simulate_dynamic` and returns the same
:class:`~smcvs.sim.loop.SimResult` (fields, ``extra['tau']``, ``extra['u_plus']``, statuses and
messages). The kernels are ``smcvs.sim._fast_torque`` (the loop and the laws) and
``smcvs.sim._fast_dynamics`` (``M(q)``, ``n(q, q')``, ``G(q)`` and the plant's semi-implicit step
of eq. 50), on top of the kinematic fast path's true task, belief, law and gains
(:mod:`smcvs.sim.fast`). One source of truth: :func:`dynamics_arrays` reads the link inertias,
placements, armature, gravity and friction from the :class:`~smcvs.robot.dynamics.RobotDynamics`
(its Pinocchio model), and the task, belief and gains are read by
:func:`smcvs.sim.fast.fast_model` from a kinematic stand-in of the law (:func:`_stand_in`).

What it covers: :class:`~smcvs.control.torque.SmcTorque` (eq. 53) and
:class:`~smcvs.control.torque.SmcTorqueRate` (eq. 57) with ``J_s^+``, and
:class:`~smcvs.control.torque.ComputedTorqueVS` around a
:class:`~smcvs.control.laws.SlidingModeVS`, each with a fixed gain or a
:class:`~smcvs.control.adaptive.PlestanGain` / :class:`~smcvs.control.adaptive.HuangGain`; every
:class:`~smcvs.sim.dynamic_loop.DynamicsBelief`; the semi-implicit :class:`DynamicPlant` of a
6-joint revolute chain; the tasks, targets and beliefs of the kinematic fast path. Anything
else raises :class:`~smcvs.sim.fast.Unsupported` (:func:`supported_dynamic` says why).

Agreement: ``M`` and ``n`` agree with Pinocchio's to about 1e-14 (relative), not bit for bit,
so an SMC trajectory follows the reference's until the first sign of ``phi`` that differs, and
then stays within the spread the reference shows under rounding-level changes of ``q(0)``
(``tests/test_fast_torque.py``). The law objects and the plant are not advanced (as
:func:`~smcvs.sim.fast.simulate_fast` leaves ``setup.plant``); an attached adaptive gain is left
as the reference loop leaves it (its history and value).
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np

from .._validate import positive
from ..errors import ParameterError
from . import _fast_dynamics as FD
from . import _fast_torque as T
from .closed_loop import STOP_REASONS
from .fast import STOP_REASON_CODES, Unsupported, _message, fast_model, record_gain
from .loop import SimResult

__all__ = ["dynamics_arrays", "simulate_dynamic_fast", "supported_dynamic"]

_REASONS = {**STOP_REASON_CODES, T.ST_NONFINITE_PLANT: "non-finite-plant"}


def dynamics_arrays(dyn) -> np.ndarray:
    """The rows of ``smcvs.sim._fast_dynamics`` (``(6, N_DYN)``) of a 6-joint revolute chain.

    Parameters
    ----------
    dyn : RobotDynamics
        The dynamics (:class:`smcvs.robot.dynamics.RobotDynamics`): its Pinocchio model's
        joint placements, inertias, armature and gravity, and its friction coefficients.

    Returns
    -------
    ndarray, shape (6, N_DYN)
        One row a joint (layout ``D_*`` of ``smcvs.sim._fast_dynamics``).

    Raises
    ------
    Unsupported
        When the model is not a chain of 6 revolute ``RZ`` joints, each the child of the
        previous one, or carries its bodies through frames the kernels do not read.
    """
    import pinocchio as pin

    m = dyn.model
    if m.nq != 6 or m.nv != 6 or m.njoints != 7:
        raise Unsupported("a dynamic model other than 6 joints")
    D = np.zeros((6, FD.N_DYN))
    for i in range(6):
        if m.joints[i + 1].shortname() != pin.JointModelRZ().shortname() \
                or m.parents[i + 1] != i:
            raise Unsupported("a dynamic model other than a chain of RZ joints")
        pl, inertia = m.jointPlacements[i + 1], m.inertias[i + 1]
        D[i, FD.D_R:FD.D_R + 9] = np.asarray(pl.rotation).reshape(-1)
        D[i, FD.D_P:FD.D_P + 3] = pl.translation
        D[i, FD.D_MASS] = inertia.mass
        D[i, FD.D_COM:FD.D_COM + 3] = inertia.lever
        D[i, FD.D_INERTIA:FD.D_INERTIA + 9] = np.asarray(inertia.inertia).reshape(-1)
        D[i, FD.D_ARM] = m.armature[i]
        D[i, FD.D_FV], D[i, FD.D_FC] = dyn.viscous[i], dyn.coulomb[i]
        D[i, FD.D_G:FD.D_G + 3] = m.gravity.linear
        if np.any(m.gravity.angular != 0.0):
            raise Unsupported("a gravity with an angular part")
        D[i, FD.D_W] = dyn.coulomb_width
    return D


def _stand_in(law, plant, oracle, belief, qdd0):
    """A kinematic run whose controller, oracle, belief and initial state are those of the
    torque run, for :func:`smcvs.sim.fast.fast_model` (the task, the belief, ``J_s^+``, the
    surface and the gain are the same objects and numbers)."""
    from ..control.laws import SlidingModeVS
    from ..control.torque import ComputedTorqueVS, SmcTorque, SmcTorqueRate
    from .plant import KinematicPlant

    if type(law) is ComputedTorqueVS:
        ctrl = law.law
        if type(ctrl) is not SlidingModeVS:
            raise Unsupported(f"a computed-torque loop around a {type(ctrl).__name__}")
        kind = T.CT_ACC if law.order == "acc" else T.CT_JERK
        div = 1.0
    elif type(law) in (SmcTorque, SmcTorqueRate):
        if law._inv.kind != "pinv":
            raise Unsupported(f"inverse {law._inv.kind!r} in a torque law (the fast path has "
                              "J_s^+)")
        ctrl = SlidingModeVS(law.surface, law.u_plus, "pinv")
        ctrl.inverse_option = law._inv          # J_s^+ with the law's own rcond
        ctrl.u_plus_schedule = law.u_plus_schedule
        kind = T.EQ53 if type(law) is SmcTorque else T.EQ57
        div = law.Ka if kind == T.EQ53 else law.Kj2
    else:
        raise Unsupported(f"torque law of type {type(law).__name__}")
    order = ctrl.surface.order if ctrl.surface.order != "vel" else "acc"
    kin = KinematicPlant(order, plant.q, plant.qd, qdd0)
    return SimpleNamespace(controller=ctrl, oracle=oracle, belief=belief, plant=kin), kind, div


def torque_model(law, oracle, plant, ts: float, dynamics_belief=None, belief=None, qdd0=None,
                 min_sigma_ratio: float = 1e-6, speed_factor: float = 2.0):
    """The arrays of one compiled torque-level run (see :func:`simulate_dynamic_fast`).

    Returns
    -------
    tuple
        ``(FastModel, D, tip, tfp, tvec)``: the kinematic model of the task and the law
        (:func:`smcvs.sim.fast.fast_model`), the true and believed dynamics
        (:func:`dynamics_arrays`) and the torque loop's parameters.

    Raises
    ------
    Unsupported
        When the run uses something the compiled loop does not implement.
    """
    from .dynamic_loop import DynamicsBelief
    from .dynamic_plant import DynamicPlant
    from .loop import IdealBelief

    if type(plant) is not DynamicPlant or plant.method != "semi-implicit":
        raise Unsupported("a plant other than the semi-implicit DynamicPlant")
    dbel = dynamics_belief or DynamicsBelief(plant.dynamics)
    if type(dbel) is not DynamicsBelief:
        raise Unsupported(f"a dynamics belief of type {type(dbel).__name__}")
    n = plant.n
    qdd0 = np.zeros(n) if qdd0 is None else np.array(qdd0, dtype=float).reshape(n)
    proxy, kind, div = _stand_in(law, plant, oracle, belief or IdealBelief(), qdd0)
    # the reference's central differences for J_s' q' and the target partials: with the closed
    # forms the tracking task's phi(0) is exactly 0 where the reference's is its differences'
    # noise, so the SMC cases would part from it at the first sample (tests/test_fast_torque.py
    # asserts that no sign differs over the run; its tolerances are not re-derived for that yet)
    model = fast_model(proxy, ts, min_sigma_ratio, speed_factor, derivatives="difference")
    model.ip[T.K.I_SECOND] = int(bool(getattr(law, "needs_second_order", True)))
    same = dbel.model is plant.dynamics
    D = np.stack([dynamics_arrays(plant.dynamics),
                  dynamics_arrays(plant.dynamics if same else dbel.model)])
    tip = np.zeros(T.N_TIP, dtype=np.int64)
    tfp = np.zeros(T.N_TFP)
    tvec = np.zeros((T.N_TVEC, 6))
    tip[T.T_LAW], tip[T.T_SUBSTEPS], tip[T.T_SAME_MODEL] = kind, plant.substeps, int(same)
    tip[T.T_NLE] = ("none", "gravity", "rigid", "full").index(dbel.nle_model)
    if dbel.mass_error == 0.0:
        tip[T.T_MASS] = T.MASS_EXACT
    elif dbel.pattern == "uniform":
        tip[T.T_MASS] = T.MASS_UNIFORM
    else:
        tip[T.T_MASS] = T.MASS_JOINT
        tvec[T.TV_S] = dbel._s
    tfp[T.T_DIV], tfp[T.T_ONE_M] = div, 1.0 + dbel.mass_error
    if kind == T.EQ57:
        tvec[T.TV_TAU0] = np.zeros(n) if law.tau is None else law.tau
    if kind == T.CT_JERK:
        tvec[T.TV_QDDC0] = np.zeros(n) if law._qdd is None else law._qdd
    return model, D, tip, tfp, tvec


def supported_dynamic(law, oracle, plant, dynamics_belief=None, belief=None) -> tuple[bool, str]:
    """``(True, "")`` when :func:`simulate_dynamic_fast` can run these, else ``(False, why)``.

    Parameters
    ----------
    law, oracle, plant, dynamics_belief, belief
        As for :func:`simulate_dynamic_fast`.

    Returns
    -------
    ok : bool
        Whether the compiled loop implements everything the run uses.
    reason : str
        The :class:`~smcvs.sim.fast.Unsupported` message; empty when ``ok``.
    """
    try:
        torque_model(law, oracle, plant, plant.dt, dynamics_belief, belief)
    except Unsupported as exc:
        return False, str(exc)
    return True, ""


def simulate_dynamic_fast(law, oracle, plant, ts: float, duration: float,
                          dynamics_belief=None, belief=None, qdd0=None, progress=None,
                          min_sigma_ratio: float = 1e-6, speed_factor: float = 2.0) -> SimResult:
    """:func:`smcvs.sim.dynamic_loop.simulate_dynamic` on the compiled path.

    Parameters
    ----------
    law, oracle, plant, ts, duration, dynamics_belief, belief, qdd0, min_sigma_ratio, speed_factor
        As for :func:`~smcvs.sim.dynamic_loop.simulate_dynamic`.
    progress : callable, optional
        Called as ``progress(0, n)`` before and ``progress(n, n)`` after the compiled run.

    Returns
    -------
    SimResult
        As the reference's, ``extra`` with ``tau``, ``u_plus``, ``dynamics_belief`` and
        ``engine = 'fast'``.

    Raises
    ------
    Unsupported
        When the run uses something the compiled loop does not implement.
    ParameterError
        For ``ts``, ``duration`` not > 0 or a plant period other than ``ts``.
    """
    from .dynamic_loop import DynamicsBelief

    ts = positive("ts", ts)
    n_steps = int(round(positive("duration", duration) / ts))
    if abs(plant.dt - ts) > 1e-12 * ts:
        raise ParameterError("plant.dt", plant.dt, f"must equal ts = {ts}")
    dbel = dynamics_belief or DynamicsBelief(plant.dynamics)
    model, D, tip, tfp, tvec = torque_model(law, oracle, plant, ts, dbel, belief, qdd0,
                                            min_sigma_ratio, speed_factor)
    rec = np.empty((n_steps, T.N_REC_T))
    out = np.zeros(T.N_OUT_T)
    if progress is not None:
        progress(0, n_steps)
    start = time.perf_counter()
    code, k = T.run_torque(model.ip, model.fp, model.dh, model.mats, model.cve, model.vecs,
                           model.jepp, D, tip, tfp, tvec, n_steps, rec, out)
    wall = time.perf_counter() - start
    code, k = int(code), int(k)
    if progress is not None:
        progress(n_steps, n_steps)
    if code == T.ST_OK:
        k = n_steps
    schedule = getattr(getattr(law, "law", law), "u_plus_schedule", None)
    record_gain(schedule, rec, k, out)
    reason = _REASONS[code]
    if reason == "non-finite-plant":
        t_plant = 0.0
        for _ in range(k):
            t_plant += plant.dt
        message = (f"t = {(k - 1) * ts:.4f} s: non-finite state at t = {t_plant:.6g} s")
    else:
        message = _message(code, k, ts, model, out)
        if reason == "non-finite-command":
            message = message.replace("command", "torque")
    cols = {"q": (T.R_Q, 6), "qd": (T.R_QD, 6), "qdd": (T.R_QDD, 6), "camera": (T.R_CAM, 6),
            "target": (T.R_TGT, 3), "e": (T.R_E, 6), "e_dot": (T.R_EDOT, 6),
            "phi": (T.R_PHI, 6), "command": (T.R_CMD, 6)}
    arrays = {name: np.ascontiguousarray(rec[:k, c:c + w]) for name, (c, w) in cols.items()}
    extra = {"tau": np.ascontiguousarray(rec[:k, T.R_TAU:T.R_TAU + 6]),
             "u_plus": np.ascontiguousarray(rec[:k, T.R_UPLUS]),
             "dynamics_belief": dbel.describe(), "engine": "fast"}
    return SimResult(t=(np.arange(n_steps) * ts)[:k],
                     status=STOP_REASONS[reason] if reason else "ok", message=message,
                     wall_time=wall, extra=extra, reason=reason, **arrays)
