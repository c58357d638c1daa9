"""The compiled fast path of the closed loop: the same runs as :func:`smcvs.sim.loop.simulate`,
in microseconds per step.

:func:`simulate_fast` takes exactly what :func:`smcvs.scenarios.paper.build_run` returns and gives
the same :class:`~smcvs.sim.loop.SimResult` as the reference loop (same fields, statuses and
messages); :func:`simulate_batch` advances many independent runs in parallel over the cores
(each run one compiled call of the whole loop, without the GIL). The kernels (``smcvs.sim._fast_kernels``) follow Pinocchio's
Model/Data split: :func:`fast_model` reads an immutable set of arrays from the reference objects
(the DH table, base and tool of the :class:`~smcvs.robot.dh.DHRobot`, ``cMe``, ``cVe``, the
gains, the error magnitudes: one source of truth), and each run gets its own preallocated
workspace; nothing is allocated per step.

What the fast path covers: every kinematic controller of :data:`smcvs.control.laws.CONTROLLERS`:
the paper's eight (``SlidingModeVS`` with ``pinv`` or ``transpose``, ``ContinuousVS`` with
``pinv``, target motion ``given`` or ``estimate``) and the higher-order sliding-mode laws of
:mod:`smcvs.control.hosm` (``SuperTwistingVS`` on ``phi_v`` or ``phi_a``, eq. H1, its implicit
discretization ``ImplicitSuperTwistingVS``, eq. H3, and ``QuasiContinuous2VS``, eq. H2, with
``pinv`` or ``transpose``; ``smcvs.sim._fast_hosm``: the gains, ``c``, the law's period and the
super-twisting ``v`` are read from the law object, and ``v`` is left in it as the reference loop
leaves it), 6-joint revolute :class:`~smcvs.robot.dh.DHRobot` arms, the PBVS task with
:class:`~smcvs.sim.targets.StaticTarget` or :class:`~smcvs.sim.targets.EllipsoidalTarget`,
:class:`~smcvs.sim.loop.IdealBelief` or :class:`~smcvs.sim.model_errors.ModelBelief` (every error
of Sec. 10.3) and the plant's low-level hook of
:meth:`~smcvs.sim.model_errors.ModelErrors.lowlevel`. An adaptive ``u+``
(:class:`~smcvs.control.adaptive.PlestanGain`, :class:`~smcvs.control.adaptive.HuangGain`,
``smcvs.sim._fast_adaptive``) runs compiled too, and the gain object is left as the reference loop
leaves it (its history and state). Anything else (another inverse, a user gain schedule, a user
controller, target or belief) raises :class:`Unsupported`; :func:`supported` says why, and callers
fall back to the reference loop.
The exact-vision multi-rate runs of the camera tasks (IBVS points, eye-to-hand PBVS) have their
own compiled path, :mod:`smcvs.sim.fast_multirate`.

Agreement with the reference: the kernels round like NumPy's OpenBLAS products (see
``smcvs.sim._fast_kernels``; :func:`blas_compatible` checks it on this machine), so the
trajectories are the reference's up to the inverse of the law and, by default
(``derivatives="analytic"``), the reference's numerical differentiation: ``J_s' q'`` and the
target partials of eqs. 2 and 4 are exact here. ``J_s`` is square and, past the
loop's singularity check, nonsingular: by default (``pinv="lu"``) the law's ``J_s^+ x =
J_s^-1 x`` is solved by Gaussian elimination with partial pivoting, the reference's rule
``sigma_min / sigma_max <= rcond`` decided from the singular-value bounds of that check (else
from a bound on the condition number of the LU inverse, else by an exact SVD:
``smcvs.sim._fast_linalg.apply_inverse``); ``pinv="jacobi"`` computes the
pseudoinverse by a Jacobi SVD every step, ``pinv="lapack"`` by LAPACK's ``gesdd`` as the
reference does (bit-for-bit trajectories, but it allocates and is slower). The three agree to
rounding; SMC trajectories, discontinuous in the sign of ``phi``, stay equal over short runs
and give the same summary metrics over full ones. So do the higher-order laws: the
super-twisting command is continuous (its ``v`` bit for bit the reference's), the
quasi-continuous one is discontinuous at ``e = e' = 0``, where the Sec. 10 run lives, and parts
from the reference after some 50 samples as the sign laws do (tests/test_fast_hosm.py).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..errors import SmcvsError
from .._validate import choice, positive
from ..control.inverses import singular_message
from . import _fast_kernels as K
from ._fast_probe import blas_compatible
from .closed_loop import STOP_REASONS, stop_message
from .loop import IdealBelief, SimResult

__all__ = ["Unsupported", "FastModel", "fast_model", "supported", "simulate_fast",
           "simulate_batch", "blas_compatible", "STATUS_CODES", "STOP_REASON_CODES"]

#: Kernel status code -> stop reason of :data:`smcvs.sim.closed_loop.STOP_REASONS` ("" for ok).
STOP_REASON_CODES = {K.ST_OK: "", K.ST_NONFINITE_STATE: "non-finite-state",
                     K.ST_SPEED: "joint-speed", K.ST_SINGULAR_CONFIG: "singular-configuration",
                     K.ST_SINGULAR: "singular-jacobian", K.ST_NONFINITE_CMD: "non-finite-command"}
#: Kernel status code -> status of :data:`smcvs.sim.closed_loop.STATUSES` (through the reason).
STATUS_CODES = {code: STOP_REASONS[r] if r else "ok" for code, r in STOP_REASON_CODES.items()}

_PINV = {"lu": 0, "jacobi": 1, "lapack": 2}
_DERIVATIVES = {"difference": K.DIFFERENCE, "analytic": K.ANALYTIC}


def _derivatives(derivatives: str | None, pinv: str) -> str:
    """The ``derivatives`` option: None is ``'difference'`` with ``pinv='lapack'`` (the
    reference's floats, bit for bit), else ``'analytic'``."""
    if derivatives is None:
        return "difference" if pinv == "lapack" else "analytic"
    choice("derivatives", derivatives, _DERIVATIVES)
    return derivatives
_ORDER = {"vel": K.VEL, "acc": K.ACC, "jerk": K.JERK}


class Unsupported(SmcvsError, ValueError):
    """The run uses something the fast path does not implement (the reason is the message)."""


@dataclass(frozen=True)
class FastModel:
    """The immutable model of one run, as arrays for the kernels (see ``_fast_kernels``).

    Built by :func:`fast_model`; the slot indices (``I_*``, ``F_*``, ``V_*``) are the
    constants of ``smcvs.sim._fast_kernels``.

    Parameters
    ----------
    ip : ndarray, shape (19,), dtype int64
        Integer flags: command order, law family, inverse, surface order, second-order terms,
        target kind, target-motion estimate, which modelling errors are active, speed check,
        ``pinv`` method, DH error, whether each ``cVe`` has a zero upper-right block, the
        adaptive gain, and how the second-order terms are computed (``derivatives``).
    fp : ndarray, shape (10,)
        Float parameters: ``Ts`` (s), ``u+``, the surface gains ``K1``, ``K2``, the scalar
        ``c`` of ``L_g phi = c J_s`` (1, ``Ka`` or ``Kj2``, eqs. 25, 31, 37; 1 for the
        continuous laws), ``rcond``, the time step of the oracle's differences ``h_t`` (s), the
        joint step of ``J_s' q'`` (rad), ``min_sigma_ratio``, and the exponent 2 of the
        ``pow`` call.
    dh : ndarray, shape (2, 6, 5)
        DH tables of the true robot and of the controller's robot, per joint
        ``[d, a, offset, cos alpha, sin alpha]`` (m, m, rad, -, -).
    mats : ndarray, shape (5, 4, 4)
        ``base``, ``tool``, ``eMc``, the static ``F_M_C*`` (identity for a moving target)
        and ``oMcs = inv(C*_M_O)``.
    cve : ndarray, shape (2, 6, 6)
        Twist transforms ``cVe`` of the true and of the controller's camera mounting.
    vecs : ndarray, shape (8, 6)
        Initial ``q``, ``q'``, ``q''``; the speed stop ``speed_factor * qd_max`` (rad/s);
        the sign patterns scaled by the errors, ``q_e p``, ``t_e p``, ``c_e p`` and ``c_g p``.
    jepp : ndarray, shape (6, 6)
        ``j_e P`` of the Jacobian error (Sec. 11.3), ``P = p p^T``.
    qd_max : ndarray, shape (6,), or None
        Joint speed limits of the true robot (rad/s); None: no speed check.
    speed_factor : float
        Multiple of ``qd_max`` beyond which a run stops with ``left-workspace``.
    """

    ip: np.ndarray
    fp: np.ndarray
    dh: np.ndarray
    mats: np.ndarray
    cve: np.ndarray
    vecs: np.ndarray
    jepp: np.ndarray
    qd_max: np.ndarray | None
    speed_factor: float

    @property
    def ts(self) -> float:
        """Sampling time ``Ts`` of the run (s)."""
        return float(self.fp[K.F_TS])

    @property
    def rcond(self) -> float:
        """``rcond`` of the law's pseudoinverse: ``J_s`` is singular when
        ``sigma_min / sigma_max <= rcond`` (1e-10 for the transpose, unused)."""
        return float(self.fp[K.F_RCOND])


def _adaptive_params(gain, ip: np.ndarray, fp: np.ndarray) -> None:
    """Write an adaptive gain's law, parameters and current value into ``ip``/``fp``
    (``I_ADAPT``, ``F_RATE`` .. ``F_U0``); nothing for None.

    Raises
    ------
    Unsupported
        For a schedule other than :class:`~smcvs.control.adaptive.PlestanGain` or
        :class:`~smcvs.control.adaptive.HuangGain` (e.g. a user callable).
    """
    from ..control.adaptive import HuangGain, PlestanGain

    if gain is None:
        return
    if type(gain) not in (PlestanGain, HuangGain):
        raise Unsupported("an adaptive switching gain (u_plus_schedule) other than "
                          "PlestanGain or HuangGain")
    ip[K.I_ADAPT] = K.ADAPT_PLESTAN if type(gain) is PlestanGain else K.ADAPT_HUANG
    fp[K.F_RATE], fp[K.F_BANDF] = gain.rate, gain.band_factor
    fp[K.F_EPS] = math.nan if gain.epsilon is None else gain.epsilon
    fp[K.F_UMIN], fp[K.F_UMAX] = gain.u_min, gain.u_max
    fp[K.F_MU] = getattr(gain, "mu", 0.0)
    fp[K.F_U0] = gain.value
    if gain.ts != fp[K.F_TS]:
        raise Unsupported(f"an adaptive gain of period {gain.ts} in a run of period "
                          f"{fp[K.F_TS]}")


def _hosm_params(ctrl, ip: np.ndarray, fp: np.ndarray) -> None:
    """Write a higher-order law's family, inverse, gains (``k1, k2`` of eqs. H1, H3 or
    ``alpha, beta`` and ``eps`` of eq. H2), ``c`` (the surface's ``lg_scale``), its own period
    and the STA's ``v`` at the start (0 when the law has none yet of 6 components, as its first
    call) into ``ip``/``fp``.

    Raises
    ------
    Unsupported
        For an inverse other than ``pinv`` and ``transpose``.
    """
    from ..control.hosm import ImplicitSuperTwistingVS, SuperTwistingVS

    kind = ctrl.inverse_option.kind
    if kind not in ("pinv", "transpose"):
        raise Unsupported(f"inverse {kind!r} (the fast path has pinv and transpose)")
    sta = type(ctrl) in (SuperTwistingVS, ImplicitSuperTwistingVS)
    ip[K.I_FAMILY] = (K.STA if type(ctrl) is SuperTwistingVS else K.ISTA) if sta else K.QC2
    ip[K.I_INVERSE] = K.PINV if kind == "pinv" else K.TRANSPOSE
    fp[K.F_LG] = ctrl.surface.lg_scale
    fp[K.F_HG1], fp[K.F_HG2] = (ctrl.k1, ctrl.k2) if sta else (ctrl.alpha, ctrl.beta)
    fp[K.F_HTS] = h = ctrl.ts
    if sta:  # eq. H3's constants, rounded as ImplicitSuperTwistingVS.step's Python floats
        fp[K.F_HK1SQ], fp[K.F_HBAND] = h * h * ctrl.k1 ** 2, h * h * ctrl.k2
    else:  # eq. H2's regularization, in the band's slot (a QC2 law has no band)
        fp[K.F_HBAND] = ctrl.eps
    v = getattr(ctrl, "v", None)
    if sta and v is not None and np.shape(v) == (6,):
        fp[K.F_V0:K.F_V0 + 6] = v


def record_hosm(ctrl, out: np.ndarray) -> None:
    """Leave a super-twisting law (eq. H1 or H3) as the reference loop would: ``v`` the
    kernel's final integral (``out[93:99]``) once the law was called (``out[99] > 0``), else
    untouched. Nothing for other laws."""
    from ..control.hosm import ImplicitSuperTwistingVS, SuperTwistingVS

    if type(ctrl) in (SuperTwistingVS, ImplicitSuperTwistingVS) and out[99] > 0:
        ctrl.v = out[93:99].copy()


#: The recorded signals of :class:`~smcvs.sim.loop.SimResult`: record column, width.
_SIGNALS = {"q": (K.R_Q, 6), "qd": (K.R_QD, 6), "qdd": (K.R_QDD, 6), "camera": (K.R_CAM, 6),
            "target": (K.R_TGT, 3), "e": (K.R_E, 6), "e_dot": (K.R_EDOT, 6),
            "phi": (K.R_PHI, 6), "command": (K.R_CMD, 6), "u_plus": (K.R_UPLUS, 1),
            "eps": (K.R_EPS, 1)}


def record_columns(rec: np.ndarray, n_steps: int) -> dict:
    """The signals of a kinematic run's record as views: ``rec`` of shape ``(n_steps *
    N_REC,)`` is field-major (``_fast_kernels.run_one``), the signal of columns ``c..c+w-1``
    the C-ordered ``(n_steps, w)`` block at ``n_steps c`` (``u_plus`` and ``eps``: shape
    ``(n_steps,)``)."""
    n = n_steps
    return {name: rec[n * c:n * (c + w)].reshape(n, w) if w > 1 else rec[n * c:n * (c + 1)]
            for name, (c, w) in _SIGNALS.items()}


def record_gain(gain, cols: dict, k: int, out: np.ndarray) -> None:
    """Leave an adaptive gain as the reference loop would: its history extended by the ``k``
    recorded steps (gain used, ``sigma = ||phi||_inf``, ``eps``) and its state at the
    kernel's final value. Nothing for a fixed gain.

    Parameters
    ----------
    gain : AdaptiveGain or None
        The controller's ``u_plus_schedule``.
    cols : dict or ndarray
        The record's signals (:func:`record_columns`; samples ``0..k-1`` valid), or a
        row-major record with the kinematic columns ``R_PHI``, ``R_UPLUS``, ``R_EPS`` (the
        torque path's, shape ``(n_steps, N_REC_T)``).
    k : int
        Number of recorded samples.
    out : ndarray (N_OUT,)
        The kernel's output (``out[92]``: the gain's next value).
    """
    if gain is None or k == 0:
        return
    if isinstance(cols, np.ndarray):
        cols = {"phi": cols[:, K.R_PHI:K.R_PHI + 6], "u_plus": cols[:, K.R_UPLUS],
                "eps": cols[:, K.R_EPS]}
    sigma = np.abs(cols["phi"][:k]).max(axis=1)
    gain._hist.extend(zip(cols["u_plus"][:k].tolist(), sigma.tolist(),
                          cols["eps"][:k].tolist()))
    gain.last = float(cols["u_plus"][k - 1])
    gain.value = float(out[92])


def _dh_table(robot) -> np.ndarray:
    """``[d, a, offset, cos alpha, sin alpha]`` per joint, read from the robot object (the
    cosines with ``math.cos`` as in ``DHRobot.link_transform``)."""
    return np.array([[robot.d[i], robot.a[i], robot.offset[i], math.cos(robot.alpha[i]),
                      math.sin(robot.alpha[i])] for i in range(robot.n)], dtype=float)


def fast_model(setup, ts: float, min_sigma_ratio: float = 1e-6, speed_factor: float = 2.0,
               pinv: str = "lu", derivatives: str | None = None) -> FastModel:
    """Read the model arrays of one run from a :class:`~smcvs.scenarios.paper.RunSetup`.

    Parameters
    ----------
    setup : smcvs.scenarios.paper.RunSetup
        What :func:`~smcvs.scenarios.paper.build_run` returns: its controller, oracle,
        belief and plant (initial state, low-level hook) are read, not modified.
    ts : float
        Sampling time (s), > 0.
    min_sigma_ratio : float, optional
        Stop with ``left-workspace`` when the true ``J_s`` has ``sigma_min / sigma_max``
        below this (as :func:`~smcvs.sim.loop.simulate`); default 1e-6.
    speed_factor : float, optional
        Stop with ``left-workspace`` when a joint is faster than ``speed_factor`` times its
        limit; default 2.
    pinv : {'lu', 'jacobi', 'lapack'}, optional
        How the kernels compute ``J_s^+`` (see :func:`simulate_fast`); default ``'lu'``.
    derivatives : {'analytic', 'difference'}, optional
        How the kernels compute ``J_s' q'`` and the target partials of eq. 4 (see
        :func:`simulate_fast`); default ``'difference'`` with ``pinv='lapack'``, else
        ``'analytic'``.

    Returns
    -------
    FastModel

    Raises
    ------
    Unsupported
        When the setup uses something the fast path does not implement.
    ParameterError
        If ``ts`` is not > 0, ``pinv`` not one of the three names or ``derivatives`` not
        one of the two.
    """
    from ..control.hosm import ImplicitSuperTwistingVS, QuasiContinuous2VS, SuperTwistingVS
    from ..control.laws import ContinuousVS, SlidingModeVS
    from ..robot.dh import DHRobot
    from ..vision.pbvs import PBVSTask
    from .model_errors import P_JOINT, LowLevelError, ModelBelief, ModelErrors
    from .oracle import TaskOracle
    from .plant import KinematicPlant
    from .targets import EllipsoidalTarget, StaticTarget

    ts = positive("ts", ts)
    choice("pinv", pinv, _PINV)
    derivatives = _derivatives(derivatives, pinv)
    ctrl, oracle, plant = setup.controller, setup.oracle, setup.plant
    ip = np.zeros(K.N_IP, dtype=np.int64)
    fp = np.zeros(K.N_FP)
    fp[K.F_TS] = ts
    # --- controller
    if type(ctrl) is SlidingModeVS:
        kind = ctrl.inverse_option.kind
        if kind not in ("pinv", "transpose"):
            raise Unsupported(f"inverse {kind!r} (the fast path has pinv and transpose)")
        _adaptive_params(ctrl.u_plus_schedule, ip, fp)
        ip[K.I_FAMILY] = K.SMC
        ip[K.I_INVERSE] = K.PINV if kind == "pinv" else K.TRANSPOSE
        fp[K.F_UPLUS] = ctrl.u_plus
        fp[K.F_LG] = ctrl.surface.lg_scale
    elif type(ctrl) is ContinuousVS:
        if ctrl.inverse_option.kind != "pinv":
            raise Unsupported(f"inverse {ctrl.inverse_option.kind!r} in a continuous law")
        ip[K.I_FAMILY] = K.CONTINUOUS
        ip[K.I_INVERSE] = K.PINV
        ip[K.I_ESTIMATE] = int(ctrl.target_motion == "estimate")
        fp[K.F_LG] = 1.0
    elif type(ctrl) in (SuperTwistingVS, ImplicitSuperTwistingVS, QuasiContinuous2VS):
        _hosm_params(ctrl, ip, fp)
    else:
        raise Unsupported(f"controller of type {type(ctrl).__name__}")
    surface = ctrl.surface
    ip[K.I_SURFACE] = _ORDER[surface.order]
    fp[K.F_K1], fp[K.F_K2] = surface.K1, surface.K2
    fp[K.F_RCOND] = ctrl.inverse_option.rcond if ip[K.I_INVERSE] == K.PINV else 1e-10
    ip[K.I_SECOND] = int(bool(getattr(ctrl, "needs_second_order", True)))
    ip[K.I_PINV_METHOD] = _PINV[pinv]
    ip[K.I_DERIV] = _DERIVATIVES[derivatives]
    # --- the true task
    if type(oracle) is not TaskOracle or type(oracle.task) is not PBVSTask:
        raise Unsupported("an oracle other than TaskOracle(PBVSTask)")
    task = oracle.task
    robot = task.robot
    if type(robot) is not DHRobot or robot.n != 6:
        raise Unsupported("a robot other than a 6-joint DHRobot")
    if type(oracle.target) is StaticTarget:
        ip[K.I_TARGET] = K.STATIC
    elif type(oracle.target) is EllipsoidalTarget:
        ip[K.I_TARGET] = K.ELLIPSOIDAL
    else:
        raise Unsupported(f"target of type {type(oracle.target).__name__}")
    fp[K.F_HT] = oracle.h_t
    fp[K.F_HJ] = 1e-6
    fp[K.F_TS] = ts
    fp[K.F_MINSIG] = min_sigma_ratio
    fp[K.F_TWO] = 2.0
    for name, M in (("base", robot.base), ("tool", robot.tool), ("eMc", task.eMc),
                    ("oMcs", oracle.oMcs)):
        if not np.array_equal(M[3], [0.0, 0.0, 0.0, 1.0]):
            raise Unsupported(f"{name} has a bottom row other than exactly [0, 0, 0, 1]")
    # base, tool, eMc, the static F_M_C* (= fMo @ oMcs, as TaskOracle.desired_pose) and oMcs
    mats = np.stack([robot.base, robot.tool, task.eMc,
                     oracle.desired_pose(0.0) if ip[K.I_TARGET] == K.STATIC else np.eye(4),
                     oracle.oMcs]).astype(float)
    # --- the controller's belief
    belief = setup.belief if setup.belief is not None else IdealBelief()
    if type(belief) is IdealBelief:
        errors = ModelErrors()
        model_robot, model_cVe = robot, task.cVe
    elif type(belief) is ModelBelief:
        if belief.oracle is not oracle:
            raise Unsupported("a ModelBelief of another oracle")
        errors = belief.errors
        model_robot, model_cVe = belief.model_task.robot, belief.model_task.cVe
        if type(model_robot) is not DHRobot or not all(
                np.array_equal(getattr(model_robot, k), getattr(robot, k))
                for k in ("alpha", "offset", "base", "tool")):
            raise Unsupported("a controller's robot that differs in more than d and a")
    else:
        raise Unsupported(f"belief of type {type(belief).__name__}")
    dh = np.stack([_dh_table(robot), _dh_table(model_robot)])
    same_dh = np.array_equal(dh[0], dh[1])
    ip[K.I_ANY_MODEL] = int(errors.any_model)
    ip[K.I_JOINT_ERR] = int(errors.joint != 0.0)
    ip[K.I_JAC_ERR] = int(errors.jacobian != 0.0)
    ip[K.I_TM_ERR] = int(errors.target_motion != 0.0)
    ip[K.I_DH_ERR] = int(not same_dh)
    cve = np.stack([task.cVe, model_cVe])
    if np.any(cve[:, 3:, :3] != 0.0):
        raise Unsupported("a twist transform cVe whose lower-left block is not exactly zero")
    ip[K.I_CVE_UR0] = int(np.all(cve[0, :3, 3:] == 0.0))
    ip[K.I_CVEB_UR0] = int(np.all(cve[1, :3, 3:] == 0.0))
    jepp = errors.jacobian * np.outer(P_JOINT, P_JOINT)
    # --- plant
    if type(plant) is not KinematicPlant or plant.q.shape != (6,):
        raise Unsupported("a plant other than the 6-joint KinematicPlant")
    ip[K.I_ORDER] = _ORDER[plant.order]
    hook = plant.lowlevel
    if hook is not None and type(hook) is not LowLevelError:
        raise Unsupported("the plant has a user low-level hook")
    ce, cg = (0.0, 0.0) if hook is None else (hook.c_e, hook.c_g)
    ip[K.I_LOWLEVEL] = int(hook is not None)
    vecs = np.zeros((K.N_MODEL_V, 6))
    vecs[K.V_Q0], vecs[K.V_QD0], vecs[K.V_QDD0] = plant.q, plant.qd, plant.qdd
    qd_max = getattr(robot, "qd_max", None)
    if qd_max is not None:
        ip[K.I_SPEED] = 1
        vecs[K.V_QDSTOP] = speed_factor * qd_max
    vecs[K.V_QEP] = errors.joint * P_JOINT
    vecs[K.V_TMP] = errors.target_motion * P_JOINT
    vecs[K.V_CEP] = ce * P_JOINT
    vecs[K.V_CGP] = cg * P_JOINT
    return FastModel(ip, fp, dh, mats, cve, vecs, jepp, qd_max, float(speed_factor))


def supported(setup) -> tuple[bool, str]:
    """``(True, "")`` when :func:`simulate_fast` can run ``setup``, else ``(False, reason)``.

    Parameters
    ----------
    setup : smcvs.scenarios.paper.RunSetup
        The run to check (as for :func:`fast_model`).

    Returns
    -------
    ok : bool
        Whether the fast path implements everything the setup uses.
    reason : str
        The message of the :class:`Unsupported` raised by :func:`fast_model`; empty when
        ``ok``.
    """
    scenario = getattr(setup, "scenario", None)
    try:
        fast_model(setup, getattr(scenario, "ts", 1e-3))
    except Unsupported as exc:
        return False, str(exc)
    return True, ""


def _message(code: int, k: int, ts: float, model: FastModel, out: np.ndarray) -> str:
    """The reference loop's stop message for a kernel status (the same functions, the same
    wording and numbers), from the state and Jacobians the kernel left in ``out``."""
    reason = STOP_REASON_CODES[code]
    if not reason:
        return ""
    t = (np.arange(k + 1) * ts)[k]
    n = 6
    if reason == "singular-jacobian":
        S = np.linalg.svd(out[3 * n + 36:3 * n + 72].reshape(6, 6), full_matrices=False)[1]
        return f"t = {t:.4f} s: {singular_message(S, model.rcond)}"
    return stop_message(reason, t, qd=out[n:2 * n], qd_max=model.qd_max,
                        speed_factor=model.speed_factor,
                        J=out[3 * n:3 * n + 36].reshape(6, 6))


def _result(model: FastModel, rec: np.ndarray, n_steps: int, code: int, k: int,
            out: np.ndarray, wall: float, pinv: str, copy: bool = False) -> SimResult:
    """The run's :class:`~smcvs.sim.loop.SimResult`: its signals are views of ``rec`` (each
    C-contiguous, :func:`record_columns`), or copies with ``copy`` (a reused buffer) and for a
    run that stopped early (so that its unused rows are not kept alive)."""
    ts = model.ts
    t_arr = np.arange(n_steps) * ts
    if code != K.ST_OK:
        t_arr = t_arr[:k]
        copy = True
    else:
        k = n_steps
    cols = record_columns(rec, n_steps)
    arrays = {name: cols[name][:k].copy() if copy else cols[name][:k]
              for name in _SIGNALS if name not in ("u_plus", "eps")}
    return SimResult(t=t_arr, status=STATUS_CODES[code], message=_message(code, k, ts, model, out),
                     wall_time=wall, extra={"engine": "fast", "pinv": pinv},
                     reason=STOP_REASON_CODES[code], **arrays)


def _n_steps(ts: float, duration: float) -> int:
    return int(round(positive("duration", duration) / positive("ts", ts)))


def simulate_fast(setup, ts: float | None = None, duration: float | None = None, *,
                  progress=None, min_sigma_ratio: float = 1e-6, speed_factor: float = 2.0,
                  pinv: str = "lu", derivatives: str | None = None) -> SimResult:
    """The closed loop of :func:`smcvs.sim.loop.simulate` on the compiled fast path.

    Parameters
    ----------
    setup : smcvs.scenarios.paper.RunSetup
        What :func:`~smcvs.scenarios.paper.build_run` returns (controller, oracle, belief,
        plant with its initial state and low-level hook). ``setup.plant`` is not advanced.
    ts, duration : float, optional
        Sampling time and run length (s); default: the setup's scenario.
    progress : callable, optional
        Called as ``progress(0, n)`` before and ``progress(n, n)`` after the compiled run.
    min_sigma_ratio, speed_factor : float
        The stop rules of :func:`~smcvs.sim.loop.simulate`.
    pinv : {'lu', 'jacobi', 'lapack'}
        How ``J_s^+`` is computed: ``J_s^-1 x`` by Gaussian elimination (LU) for the square
        nonsingular ``J_s`` (default), a Jacobi SVD, or LAPACK's SVD as the reference (bit for
        bit; allocates, slower).
    derivatives : {'analytic', 'difference'}, optional
        How the second-order terms of eq. 4 are computed (the jerk laws' ``e''``,
        continuous-acc's ``J_s' q'`` and ``de'/dt`` of eq. 46) and ``de/dt`` of a moving
        target (eq. 2): ``'analytic'``, closed forms (``smcvs.sim._fast_rates``: exact to
        rounding), or ``'difference'``, the reference's central differences (``J_s`` along
        ``q'``, step 1e-6 rad; the feature in t, step ``h_t``: up to six more Jacobians a
        step, errors up to 8e-10 relative for ``J_s' q'``, 2e-9 for ``de/dt`` and 7e-7 for
        ``de'/dt``, tests/test_fast_second_order.py). Default: ``'difference'`` with
        ``pinv='lapack'`` (so that it gives the reference bit for bit), else ``'analytic'``.

    Returns
    -------
    SimResult
        As the reference's, with ``extra = {'engine': 'fast', 'pinv': pinv}``.

    Raises
    ------
    Unsupported
        When the setup uses something the fast path does not implement (see :func:`supported`).
    """
    ts = setup.scenario.ts if ts is None else ts
    duration = setup.scenario.duration if duration is None else duration
    model = fast_model(setup, ts, min_sigma_ratio, speed_factor, pinv, derivatives)
    n_steps = _n_steps(ts, duration)
    rec = np.empty(n_steps * K.N_REC)
    out = np.zeros(K.N_OUT)
    if progress is not None:
        progress(0, n_steps)
    start = time.perf_counter()
    code, k = K.run_one(model.ip, model.fp, model.dh, model.mats, model.cve, model.vecs,
                        model.jepp, n_steps, rec, out)
    wall = time.perf_counter() - start
    record_gain(getattr(setup.controller, "u_plus_schedule", None),
                record_columns(rec, n_steps), int(k) if code else n_steps, out)
    record_hosm(setup.controller, out)
    if progress is not None:
        progress(n_steps, n_steps)
    return _result(model, rec, n_steps, int(code), int(k), out, wall, pinv)


def simulate_batch(setups, ts=None, duration=None, *, reduce=None, threads: int | None = None,
                   max_rows: int = 2_000_000, min_sigma_ratio: float = 1e-6,
                   speed_factor: float = 2.0, pinv: str = "lu", derivatives: str | None = None,
                   fallback: bool = True) -> list:
    """Many independent runs advanced in parallel on the fast path.

    Each run is one compiled call of the whole fixed-step loop that releases the GIL, so
    ``threads`` Python threads keep every core busy (dynamic scheduling: a thread takes the
    next run as soon as its own is done); no OpenMP runtime, so a process may fork afterwards.

    Parameters
    ----------
    setups : sequence of RunSetup
        The runs (different scenarios, controllers, errors, gains, initial states...).
    ts, duration : float or sequence of float, optional
        Per run or for all; default: each setup's scenario.
    reduce : callable, optional
        ``reduce(result, setup)`` is applied to each :class:`~smcvs.sim.loop.SimResult` as
        soon as its chunk is done and its value is returned instead of the result (e.g. a
        summary), so that the records of a large batch never sit in memory together.
    threads : int, optional
        Parallel runs (default: Numba's thread count, one per core).
    max_rows : int, optional
        Recorded samples (over all runs) held at once; larger batches run in chunks (51
        floats, 424 bytes, per sample). Default 2 000 000.
    min_sigma_ratio, speed_factor : float, optional
        The stop rules of :func:`~smcvs.sim.loop.simulate`, for every run (defaults 1e-6
        and 2).
    pinv : {'lu', 'jacobi', 'lapack'}, optional
        How ``J_s^+`` is computed, for every run (see :func:`simulate_fast`); default
        ``'lu'``.
    derivatives : {'analytic', 'difference'}, optional
        How the second-order terms are computed, for every run (see :func:`simulate_fast`).
    fallback : bool, optional
        Run setups the fast path does not support with the reference loop (their results
        have ``extra['engine'] = 'reference'``) instead of raising :class:`Unsupported`
        (default True).

    Returns
    -------
    list
        One :class:`~smcvs.sim.loop.SimResult` (or ``reduce`` value) per setup, in order.
        ``wall_time`` of a batched run is its own compiled call's.

    Raises
    ------
    Unsupported
        With ``fallback=False``, for the first setup the fast path does not implement.
    """
    from concurrent.futures import ThreadPoolExecutor

    import numba

    setups = list(setups)
    R = len(setups)
    threads = max(1, int(threads or numba.config.NUMBA_NUM_THREADS))
    tss = [ts] * R if ts is None or np.isscalar(ts) else list(ts)
    durs = [duration] * R if duration is None or np.isscalar(duration) else list(duration)
    tss = [s.scenario.ts if x is None else float(x) for s, x in zip(setups, tss)]
    durs = [s.scenario.duration if x is None else float(x) for s, x in zip(setups, durs)]
    results: list = [None] * R
    models: dict[int, FastModel] = {}
    for r, s in enumerate(setups):
        try:
            models[r] = fast_model(s, tss[r], min_sigma_ratio, speed_factor, pinv, derivatives)
        except Unsupported:
            if not fallback:
                raise
            from .loop import simulate
            res = simulate(s.controller, s.oracle, s.plant, tss[r], durs[r], belief=s.belief,
                           min_sigma_ratio=min_sigma_ratio, speed_factor=speed_factor)
            res.extra["engine"] = "reference"
            results[r] = res if reduce is None else reduce(res, s)
    todo = sorted(models)
    steps = {r: _n_steps(tss[r], durs[r]) for r in todo}

    def one(job):
        r, rec = job
        m = models[r]
        out = np.zeros(K.N_OUT)
        start = time.perf_counter()
        code, k = K.run_one(m.ip, m.fp, m.dh, m.mats, m.cve, m.vecs, m.jepp, steps[r], rec, out)
        res = _result(m, rec, steps[r], int(code), int(k), out, time.perf_counter() - start,
                      pinv, copy=True)
        res.extra["_out"] = out
        return res

    chunks = []
    while todo:
        chunk, rows = [], 0
        while todo and (not chunk or rows + steps[todo[0]] <= max_rows):
            rows += steps[todo[0]]
            chunk.append(todo.pop(0))
        chunks.append((chunk, rows))
    # one record buffer for every chunk: a fresh one a chunk (hundreds of MB) is paged in by
    # the kernel each time; the results copy their columns out of it (_result)
    whole = np.empty(max((rows for _, rows in chunks), default=0) * K.N_REC)
    with ThreadPoolExecutor(max_workers=threads) as pool:
        for chunk, rows in chunks:
            buf = whole[:rows * K.N_REC]
            offsets = np.concatenate(([0], np.cumsum([steps[r] for r in chunk])))
            jobs = [(r, buf[K.N_REC * offsets[i]:K.N_REC * offsets[i + 1]])
                    for i, r in enumerate(chunk)]
            for (r, rec), sim in zip(jobs, pool.map(one, jobs)):
                out = sim.extra.pop("_out")
                record_gain(getattr(setups[r].controller, "u_plus_schedule", None),
                            record_columns(rec, steps[r]), len(sim.t), out)
                record_hosm(setups[r].controller, out)
                results[r] = sim if reduce is None else reduce(sim, setups[r])
            del buf, jobs
    return results
