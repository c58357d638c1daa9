"""Torque-level control of the tracking task (Sec. 7.4): runs, metrics, figures, claims.

Controllers (:data:`TORQUE_CONTROLLERS`, dispatched by ``smcvs run --controller``):

``smc-torque-pinv``
    eq. 53, ``tau = -Ka^-1 M_hat J_s^+ sign(e + Ka e') u+``: the whole torque is switching;
    gravity, Coriolis and friction are unknown to the controller.
``smc-torque-rate-pinv``
    eq. 57, ``tau' = -Kj2^-1 M_hat J_s^+ sign(phi_j) u+`` integrated to ``tau`` (the integrator
    builds up the gravity torque). Its initial torque ``tau0`` is ``'hold'`` (default: the
    torque the drives apply to hold the arm at rest when the servo starts, ``G(q0)`` of the
    *true* arm - a measurement, not a model) or ``'zero'``.
``smc-acc-pinv-computed-torque``, ``smc-jerk-pinv-computed-torque``
    the paper's kinematic law (eq. 34, eq. 40 integrated to an acceleration) through a
    computed-torque inner loop ``tau = M_hat q''_c + n_hat(q, q')`` with ``n_hat`` chosen by
    ``nle`` ('full' by default: the controller's model of the non-linear effects).

Gains: eq. 53/57 use :data:`TORQUE_GAINS` (``u+ = 15``: 1.5 times the largest
``||L_f phi_a||_inf`` of eq. 52, about 10, evaluated along the kinematic smc-acc-pinv tracking
run with the packaged KR6 R900 estimates; each run also reports the bound it actually met,
``needed_gain``); the computed-torque variants use the paper's gain of Sec. 10.1 iv
(0.5 with ``J_s^+``).

The controller's inertia is ``M_hat`` of :class:`smcvs.sim.dynamic_loop.DynamicsBelief`:
``(1 + m) M`` (``pattern='uniform'``) or the per-joint pattern ``S M S``; the true plant is
the full eq. 50 (:class:`smcvs.sim.dynamic_plant.DynamicPlant`, 10 sub-steps a period).
"""

from __future__ import annotations

import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .._validate import choice, nonnegative
from ..control.adaptive import AdaptiveGain, attach, make_adaptive_gain
from ..control.laws import make_controller
from ..control.registry import torque_table
from ..control.torque import ComputedTorqueVS, SmcTorque, SmcTorqueRate
from ..errors import ParameterError
from ..robot import KukaKR6R900
from ..robot.dynamics import RobotDynamics, load_parameters
from ..scenarios.paper import Scenario, get_scenario, initial_state, make_oracle, refine_q0, \
    scenario_from_dict
from ..sim.dynamic_loop import DynamicsBelief, simulate_dynamic
from ..sim.dynamic_plant import DynamicPlant
from ..sim.model_errors import ModelBelief, ModelErrors
from ..sim.loop import IdealBelief
from .adaptive import ADAPTIVE_PARAMS, needed_gain
from .metrics import summarize
from .._io import write_text
from .claims import jsonable
from .runner import ENGINES, save_run

__all__ = ["TORQUE_CONTROLLERS", "TORQUE_GAINS", "PLANT_FRICTION", "TorqueSetup",
           "build_torque_run", "run_torque", "torque_metrics", "sliding_metrics", "torque_study",
           "QUICK_DURATION"]

#: name -> (kind, kinematic law for the computed-torque variants, description)
TORQUE_CONTROLLERS = torque_table()
#: Switching gains of the torque laws (see the module notes).
TORQUE_GAINS = {"smc-torque-pinv": 15.0, "smc-torque-rate-pinv": 15.0}
#: What the true plant's friction contains.
PLANT_FRICTION = ("full", "viscous", "none")
#: Length of the --quick runs (s).
QUICK_DURATION = 0.4
#: Cases drawn by ``--quick`` (every case is drawn by the full study).
QUICK_FIGURES = ("eq53-gravity-unknown", "eq57-no-coulomb", "ct-acc-exact")


@dataclass
class TorqueSetup:
    """Everything a torque-level run needs (see :func:`build_torque_run`).

    Parameters
    ----------
    scenario : Scenario
        The task conditions (:class:`smcvs.scenarios.paper.Scenario`); ``ts`` is also the
        torque period.
    controller_name : str
        One of :data:`TORQUE_CONTROLLERS`.
    law : object
        The torque law: ``SmcTorque`` (eq. 53), ``SmcTorqueRate`` (eq. 57) or
        ``ComputedTorqueVS`` (a kinematic SMC through computed torque), from
        :mod:`smcvs.control.torque`.
    oracle : TaskOracle
        The true task (:class:`smcvs.sim.oracle.TaskOracle`): e, J_s and their derivatives
        against the true target.
    plant : DynamicPlant
        The true arm (:class:`smcvs.sim.dynamic_plant.DynamicPlant`, eq. 50) at q(0), q'(0).
    dynamics_belief : DynamicsBelief
        The controller's ``M_hat`` and ``n_hat``
        (:class:`smcvs.sim.dynamic_loop.DynamicsBelief`).
    belief : object
        The controller's kinematic belief: a :class:`smcvs.sim.model_errors.ModelBelief` when
        ``errors`` are active, else an ideal one.
    q0 : ndarray (n,)
        The initial configuration used (rad), refined when the scenario asks for it.
    errors : ModelErrors
        Kinematic modelling errors of Sec. 10.3 (:class:`smcvs.sim.model_errors.ModelErrors`);
        default none.
    gamma : float or None
        The scalar input gain of ``L_g phi u = -gamma u+ sign(phi)`` (``1 + m`` with
        ``M_hat = (1 + m) M``), or None when the input matrix is not a scalar (per-joint
        pattern, unknown payload, inexact computed-torque inner loop, kinematic errors);
        default 1.
    qdd0 : ndarray (n,) or None
        The initial measured joint acceleration (rad/s^2) for the jerk-level
        computed-torque variant (on its sliding surface), else None.
    parameters : dict
        JSON-ready record of the run's inputs (scenario, controller, gain, errors, dynamics
        belief, friction, ``tau0``, q(0), q'(0), ...) for ``summary.json``.
    """

    scenario: Scenario
    controller_name: str
    law: object
    oracle: object
    plant: DynamicPlant
    dynamics_belief: DynamicsBelief
    belief: object
    q0: np.ndarray
    errors: ModelErrors = field(default_factory=ModelErrors)
    gamma: float | None = 1.0
    qdd0: np.ndarray | None = None
    parameters: dict = field(default_factory=dict)


def _plant_dynamics(friction: str, params=None) -> RobotDynamics:
    params = params or load_parameters()
    if friction == "viscous":
        params = replace(params, coulomb=np.zeros(params.n))
    elif friction == "none":
        params = params.without_friction()
    return RobotDynamics.from_dh(KukaKR6R900(), params)


def build_torque_run(scenario: Scenario, controller: str, *, errors: ModelErrors | None = None,
                     mass_error: float = 0.0, pattern: str = "uniform", nle: str = "full",
                     payload_known: bool = True, plant_friction: str = "full",
                     tau0: str = "hold", u_plus: float | None = None,
                     adaptive: AdaptiveGain | str | None = None, substeps: int = 10,
                     robot=None) -> TorqueSetup:
    """Law, true task, dynamic plant and the controller's beliefs for one torque-level run.

    Parameters
    ----------
    scenario : Scenario
        Task conditions (Sec. 10.1 for ``tracking``); ``ts`` is also the torque period.
    controller : str
        One of :data:`TORQUE_CONTROLLERS`.
    errors : ModelErrors, optional
        Kinematic modelling errors of Sec. 10.3 (the low-level ones do not apply: there is no
        low-level loop).
    mass_error : float
        The controller's relative inertia error ``m`` (0.2 is +20 %, > -1).
    pattern : {'uniform', 'joint'}
        How ``m`` enters ``M_hat``: ``(1 + m) M``, or ``S M S`` joint by joint
        (:class:`smcvs.sim.dynamic_loop.DynamicsBelief`).
    nle : {'none', 'gravity', 'rigid', 'full'}
        ``n_hat`` of the computed-torque variants (ignored by eqs. 53/57, which use none).
    payload_known : bool
        False: the controller's dynamic model lacks the 6 kg payload (a parametric error).
    plant_friction : {'full', 'viscous', 'none'}
        The true plant's friction: the packaged model, without its static (Coulomb) part, or
        none.
    tau0 : {'hold', 'zero'}
        Initial torque of eq. 57 (see the module notes).
    u_plus : float, optional
        Switching gain (default :data:`TORQUE_GAINS`, or the scenario's for computed torque).
    adaptive : AdaptiveGain or str, optional
        An adaptive gain (or a name of :mod:`smcvs.control.adaptive`, built from ``u_plus``
        and :data:`smcvs.study.adaptive.ADAPTIVE_PARAMS`).
    substeps : int
        Plant integration sub-steps per period.
    robot : KukaKR6R900, optional
        The kinematic model of the true task; default a new :class:`smcvs.robot.KukaKR6R900`.
        The dynamic plant always uses the packaged KR6 R900 parameters.

    Returns
    -------
    TorqueSetup
        The law, oracle, plant, beliefs, initial state, input gain ``gamma`` and the record of
        parameters.

    Raises
    ------
    ParameterError
        For an unknown ``controller``, ``plant_friction``, ``tau0``, ``pattern`` or ``nle``,
        ``mass_error <= -1``, a negative ``u_plus``, or low-level errors in ``errors``
        (there is no low-level loop).
    """
    kind, kin, _ = TORQUE_CONTROLLERS[choice("controller", controller, TORQUE_CONTROLLERS)]
    choice("plant_friction", plant_friction, PLANT_FRICTION)
    choice("tau0", tau0, ("hold", "zero"))
    errors = errors or ModelErrors()
    if errors.low_level or errors.low_level_gain:
        raise ParameterError("errors", errors.active(),
                             "low-level errors do not apply to torque control (no low-level loop)")
    robot = robot or KukaKR6R900()
    oracle = make_oracle(scenario, robot)
    q0 = np.array(scenario.q0)
    if scenario.refine_q0:
        q0 = refine_q0(oracle, q0)
    true_dyn = _plant_dynamics(plant_friction)
    model = true_dyn
    if not payload_known:
        model = RobotDynamics.from_dh(KukaKR6R900(), load_parameters().with_payload(0.0))
    dbel = DynamicsBelief(model, mass_error, pattern, nle if kind == "ct" else "none")
    sc = scenario
    if kind == "ct":
        gain = sc.u_plus(kin) if u_plus is None else nonnegative("u_plus", u_plus)
        order = "acc" if "-acc-" in kin else "jerk"
        qd0, qdd0 = initial_state(oracle, order, sc, q0)
        law = ComputedTorqueVS(make_controller(kin, sc.Ka, sc.Kj1, sc.Kj2, gain),
                               ts=sc.ts, qdd0=qdd0)
        tau_hold = None
        qdd_meas0 = qdd0 if order == "jerk" else None
    else:
        gain = TORQUE_GAINS[controller] if u_plus is None else nonnegative("u_plus", u_plus)
        order = "acc" if kind == "eq53" else "jerk"
        qd0, _ = initial_state(oracle, order, sc, q0)
        qdd_meas0 = None
        tau_hold = true_dyn.inverse_dynamics(q0, qd0, np.zeros_like(q0))
        if kind == "eq53":
            law = SmcTorque(sc.Ka, gain)
        else:
            law = SmcTorqueRate(sc.Kj1, sc.Kj2, gain, sc.ts,
                                tau0=tau_hold if tau0 == "hold" else np.zeros_like(q0))
    if isinstance(adaptive, str):
        adaptive = make_adaptive_gain(adaptive, ts=sc.ts, u_plus0=gain, **ADAPTIVE_PARAMS)
    if adaptive is not None:
        attach(law, adaptive)
    plant = DynamicPlant(true_dyn, q0, qd0, dt=sc.ts, substeps=substeps)
    belief = ModelBelief(oracle, errors) if errors.active() else IdealBelief()
    # the scalar input gain gamma of L_g phi u = -gamma u+ sign(phi), when there is one
    exact_inner = kind != "ct" or (nle == "full" and payload_known and plant_friction == "full")
    gamma = (1.0 + mass_error) if (pattern == "uniform" and payload_known and exact_inner
                                   and not errors.any_model) else None
    params = {"scenario": sc.to_dict(), "controller": controller, "kind": kind,
              "kinematic_law": kin, "u_plus": gain, "errors": errors.active(),
              "dynamics_belief": dbel.describe(), "payload_known": payload_known,
              "plant_friction": plant_friction, "tau0": tau0 if kind == "eq57" else None,
              "tau_hold": None if tau_hold is None else tau_hold.tolist(),
              "adaptive": None if adaptive is None else adaptive.describe(),
              "substeps": substeps, "q0_used": q0.tolist(), "qd0": qd0.tolist()}
    return TorqueSetup(sc, controller, law, oracle, plant, dbel, belief, q0, errors, gamma,
                       qdd_meas0, params)


def torque_metrics(tau, ts: float) -> dict:
    """Torque size and chattering.

    Parameters
    ----------
    tau : array_like (N, n)
        The applied joint torques (N m), one row a control period.
    ts : float
        The control period (s).

    Returns
    -------
    dict
        The fields below; empty for fewer than two samples.

    Notes
    -----
    ``max_abs_torque`` (N m, overall and per joint); ``torque_rms`` per joint;
    ``torque_chattering`` = max over joints of the mean ``|tau_k+1 - tau_k|`` over the last
    quarter (N m a sample; the switching amplitude of eq. 53 is twice the torque) and the same
    per joint; ``torque_total_variation_per_s`` over the last quarter (N m/s, summed joints).
    """
    tau = np.asarray(tau, dtype=float)
    if len(tau) < 2:
        return {}
    q = max(2, len(tau) // 4)
    d = np.abs(np.diff(tau[-q:], axis=0))
    return {
        "max_abs_torque": float(np.abs(tau).max()),
        "max_abs_torque_joint": np.abs(tau).max(axis=0).tolist(),
        "torque_rms_joint": np.sqrt((tau ** 2).mean(axis=0)).tolist(),
        "torque_chattering": float(d.mean(axis=0).max()),
        "torque_chattering_joint": d.mean(axis=0).tolist(),
        "torque_total_variation_per_s": float(d.sum() / ((q - 1) * ts)),  # q-1 steps
    }


def sliding_metrics(t, phi, u_plus, ts: float, gamma: float | None = 1.0) -> dict:
    """Is the sliding mode kept? ``band = 2 Ts gamma u+`` (eq. 41's ``Ts u+`` plus a drift of at
    most ``Ts |L_f phi| < Ts gamma u+`` per step while the gain is sufficient).

    Parameters
    ----------
    t : array_like (N,)
        Sample times (s).
    phi : array_like (N, m)
        The recorded constraint ``phi``.
    u_plus : float or array_like (N,)
        The switching gain, fixed or at each sample.
    ts : float
        Sampling time ``Ts`` (s).
    gamma : float or None
        The law's scalar input gain (:class:`TorqueSetup`); None when there is none, then
        the band is taken with gamma = 1 and ``needed_gain_max`` is not computed.

    Returns
    -------
    dict
        The fields below (only ``sliding_kept`` = False for fewer than two samples).

    Notes
    -----
    Returns ``band`` (at the run's median gain), ``t_reach`` (first sample with
    ``||phi||_inf <= band``), ``phi_max_after_reach``, ``sliding_kept`` (never above the band
    after reaching, the band taken at each sample's gain), ``t_last_exit`` (the last sample
    above the band after reaching, None if none), ``kept_second_half`` (inside the band over
    the whole second half of the run) and, when ``gamma`` is known, ``needed_gain_max`` (max
    ``|L_f phi|`` met after reaching, :func:`~smcvs.study.adaptive.needed_gain`).
    """
    t, phi = np.asarray(t), np.asarray(phi)
    u = np.broadcast_to(np.asarray(u_plus, dtype=float), t.shape)
    g = 1.0 if gamma is None else gamma
    if len(t) < 2:
        return {"sliding_kept": False}
    pn = np.abs(phi).max(axis=1)
    band_k = 2.0 * ts * g * u * (1 + 1e-9)
    outside = pn > band_k
    inside = np.nonzero(~outside)[0]
    out = {"band": float(2.0 * ts * g * np.median(u)), "gamma": gamma, "phi_max": float(pn.max()),
           "kept_second_half": bool(not outside[len(t) // 2:].any())}
    if inside.size == 0:
        out.update({"t_reach": None, "phi_max_after_reach": None, "sliding_kept": False,
                    "t_last_exit": None})
        return out
    k = int(inside[0])
    exits = np.nonzero(outside[k:])[0]
    out.update({"t_reach": float(t[k]), "phi_max_after_reach": float(pn[k:].max()),
                "sliding_kept": bool(exits.size == 0),
                "t_last_exit": float(t[k + exits[-1]]) if exits.size else None,
                "fraction_outside_band_after_reach": float(np.mean(outside[k:]))})
    if gamma is not None:
        need = needed_gain(phi[k:], u[k:], ts, gamma)
        out["needed_gain_max"] = float(need.max()) if need.size else None
    return out


def run_torque(scenario: Scenario, controller: str, errors: ModelErrors | None = None,
               mass_error: float = 0.0, out=None, progress=None, engine: str = "fast",
               **options):
    """Simulate a torque-level controller on ``scenario``; return ``(summary, result)``.

    Parameters
    ----------
    scenario : Scenario
        The task conditions (:class:`smcvs.scenarios.paper.Scenario`, Sec. 10.1 for
        ``tracking``); its ``ts`` is also the torque period.
    controller : str
        One of :data:`TORQUE_CONTROLLERS`.
    errors : ModelErrors, optional
        Kinematic modelling errors (Sec. 10.3) in the controller's belief.
    mass_error : float
        The controller's inertia error ``m`` (``M_hat = (1 + m) M`` by default).
    out : path, optional
        Write ``summary.json`` and ``signals.npz`` (the core arrays plus ``tau`` and ``u_plus``).
    progress : callable, optional
        ``progress(k, n)``, passed to :func:`smcvs.sim.dynamic_loop.simulate_dynamic` (every
        500 steps).
    engine : {'fast', 'reference'}
        ``'fast'`` (default): the compiled loop
        (:func:`smcvs.sim.fast_dynamic.simulate_dynamic_fast`), falling back to the reference
        when the run is not supported; ``'reference'``:
        :func:`smcvs.sim.dynamic_loop.simulate_dynamic`. The summary's ``engine`` says which
        ran (and ``engine_note`` why the fast one did not).
    **options
        Of :func:`build_torque_run` (``pattern``, ``nle``, ``payload_known``,
        ``plant_friction``, ``tau0``, ``u_plus``, ``adaptive``, ``substeps``).

    Returns
    -------
    summary : dict
        The core fields of :func:`smcvs.study.metrics.summarize` plus ``torque``
        (:func:`torque_metrics`) and ``sliding`` (:func:`sliding_metrics`).
    result : SimResult
        ``extra["tau"]``, ``extra["u_plus"]`` hold the applied torques and gains.
    """
    setup = build_torque_run(scenario, controller, errors=errors, mass_error=mass_error,
                             **options)
    run = simulate_dynamic
    used, note = "reference", ""
    if choice("engine", engine, ENGINES) == "fast":
        from ..sim.fast_dynamic import simulate_dynamic_fast, supported_dynamic
        ok, note = supported_dynamic(setup.law, setup.oracle, setup.plant,
                                     setup.dynamics_belief, setup.belief)
        if ok:
            run, used = simulate_dynamic_fast, "fast"
    result = run(setup.law, setup.oracle, setup.plant, scenario.ts, scenario.duration,
                 dynamics_belief=setup.dynamics_belief, belief=setup.belief, qdd0=setup.qdd0,
                 progress=progress)
    robot = setup.oracle.task.robot
    summary = summarize(result, setup, robot)
    summary["engine"] = used
    if note:
        summary["engine_note"] = f"fast path not supported: {note}"
    summary["chattering_band_eq41"] = scenario.ts * setup.parameters["u_plus"] * (setup.gamma or 1.0)
    summary["torque"] = torque_metrics(result.extra["tau"], scenario.ts)
    summary["sliding"] = sliding_metrics(result.t, result.phi, result.extra["u_plus"],
                                         scenario.ts, setup.gamma)
    if out is not None:
        save_run(out, summary, result,
                 extra={"tau": result.extra["tau"], "u_plus": result.extra["u_plus"]})
    return summary, result


# --------------------------------------------------------------------------------------------
# The study
# --------------------------------------------------------------------------------------------

#: (case, controller, options) of :func:`torque_study`.
CASES = (
    ("eq53-gravity-unknown", "smc-torque-pinv", {}),
    ("eq53-mass+20", "smc-torque-pinv", {"mass_error": 0.2}),
    ("eq53-mass-20", "smc-torque-pinv", {"mass_error": -0.2}),
    ("eq53-mass-joint20", "smc-torque-pinv", {"mass_error": 0.2, "pattern": "joint"}),
    ("eq53-adaptive", "smc-torque-pinv", {"adaptive": "plestan2010"}),
    ("eq57-full-friction", "smc-torque-rate-pinv", {}),
    ("eq57-no-coulomb", "smc-torque-rate-pinv", {"plant_friction": "viscous"}),
    ("eq57-no-coulomb-tau0-zero", "smc-torque-rate-pinv",
     {"plant_friction": "viscous", "tau0": "zero"}),
    ("ct-acc-exact", "smc-acc-pinv-computed-torque", {}),
    ("ct-acc-mass+20", "smc-acc-pinv-computed-torque", {"mass_error": 0.2}),
    ("ct-acc-friction-unknown", "smc-acc-pinv-computed-torque", {"nle": "rigid"}),
)


def _job(job):
    scenario, name, controller, options, out = job
    if controller == "kinematic":
        from .runner import run
        summary, result = run(scenario, "smc-acc-pinv", out=out)
        arrays = {"t": result.t, "e": result.e, "phi": result.phi}     # no torques
        return name, {k: v for k, v in summary.items() if k != "parameters"}, arrays
    opts = dict(options)
    mass = opts.pop("mass_error", 0.0)
    summary, result = run_torque(scenario, controller, mass_error=mass, out=out, **opts)
    arrays = {"t": result.t, "u_plus": result.extra["u_plus"]}
    if out is not None:  # the nominal member: its figures
        arrays.update({"e": result.e, "phi": result.phi, "tau": result.extra["tau"]})
    s = {k: v for k, v in summary.items() if k != "parameters"}
    s["options"] = {k: v for k, v in options.items()}
    return name, s, arrays


def _member_job(job):
    m, inner = job
    return (m, *_job(inner))


def torque_study(out, quick: bool = False, workers: int | None = None, log=None,
                 members: int | None = None) -> list:
    """Torque-level control of the tracking task; return the claim rows.

    Runs ``CASES`` (and the kinematic smc-acc-pinv run for comparison) into
    ``out/runs/torque/<case>/``, writes ``out/torque.json`` (all summaries) and the figures
    ``out/figures/torque_<case>.png`` (errors, phi with its band, torques and their last 50 ms)
    and ``torque_errors.png``. ``quick`` shortens the runs to :data:`QUICK_DURATION` s.

    Parameters
    ----------
    out : str or Path
        The reproduction's output directory.
    quick : bool
        Run :data:`QUICK_DURATION` s instead of the tracking task's 15 s and draw only
        three of the case figures (for tests).
    workers : int, optional
        Parallel processes; default ``min(2, cores)``; 1 runs in this process.
    log : callable, optional
        ``log(message)``, called with a progress line as each run finishes; default silent.
    members : int, optional
        Ensemble size (:mod:`smcvs.study.claims`: q(0) perturbed at the 1e-9 rad level for
        the members after the nominal one, which alone is stored and drawn); default
        :data:`~smcvs.study.claims.ENSEMBLE` (``QUICK_ENSEMBLE`` when ``quick``).

    Returns
    -------
    list of Claim
        The claims (:class:`smcvs.study.claims.Claim`) of Sec. 7.4 on the dynamic plant.
    """
    from ..plots import torque as P   # plots read recorded arrays only

    log = log or (lambda msg: None)
    out = Path(out)
    sc = get_scenario("tracking")
    if quick:
        sc = scenario_from_dict(sc, {"duration": QUICK_DURATION})
    from .claims import ENSEMBLE, QUICK_ENSEMBLE, perturbations
    from .reproduce import member_scenario
    members = members or (QUICK_ENSEMBLE if quick else ENSEMBLE)
    jobs = []
    for m, delta in enumerate(perturbations(members)):
        scm = member_scenario(sc, delta)
        where = (lambda name: out / "runs" / "torque" / name) if m == 0 else (lambda name: None)
        jobs += [(m, (scm, name, c, opts, where(name))) for name, c, opts in CASES]
        jobs.append((m, (scm, "kinematic-smc-acc-pinv", "kinematic", {},
                         where("kinematic-smc-acc-pinv"))))
    workers = workers or min(2, os.cpu_count() or 1)
    start = time.perf_counter()
    ens = [{} for _ in range(members)]

    def note(m, name, s):
        ens[m][name] = s
        log(f"[torque] member {m} {name}: {s[0]['status']} max||e||={s[0]['max_error_norm']:.3e} "
            f"({time.perf_counter() - start:.0f} s)")

    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for m, name, s, a in pool.map(_member_job, jobs):
                note(m, name, (s, a))
    else:
        for job in jobs:
            m, name, s, a = _member_job(job)
            note(m, name, (s, a))
    res = ens[0]
    write_text(out / "torque.json", json.dumps({k: v[0] for k, v in res.items()}, indent=2,
                                               default=jsonable) + "\n")
    fig = out / "figures"
    for name, _, _ in CASES:
        if quick and name not in QUICK_FIGURES:
            continue
        s, a = res[name]
        P.torque_run_figure(a, f"tracking on the dynamic KR6 R900: {name} ({s['controller']})",
                            fig / f"torque_{name}.png",
                            band=(s.get("sliding") or {}).get("band"))
    P.error_comparison_figure({n: res[n][1] for n in ("kinematic-smc-acc-pinv",
                                                      "eq53-gravity-unknown", "eq53-adaptive",
                                                      "eq57-no-coulomb", "ct-acc-exact")},
                              "tracking: ||e|| and torques, torque-level laws vs the kinematic "
                              "plant", fig / "torque_errors.png")
    return _rows(ens, sc, quick)


def _describe(s) -> str:
    sl, tq = s.get("sliding", {}), s.get("torque", {})
    txt = (f"{s['status']}; max||e|| {s['max_error_norm']:.3e} (e_T {1e3 * s['max_translation_error']:.3g} mm, "
           f"e_R {1e3 * s['max_rotation_error']:.3g} mrad), final {s['final_error_norm']:.2e}; ")
    if sl.get("t_reach") is None:
        txt += f"||phi||_inf never inside the band {sl.get('band', math.nan):.3g} (max {sl.get('phi_max', math.nan):.3g}); "
    else:
        txt += (f"phi: band 2Ts*gamma*u+ = {sl['band']:.3g}, reached at {sl['t_reach']:.3g} s, max "
                f"after {sl['phi_max_after_reach']:.3g}, outside {100 * sl['fraction_outside_band_after_reach']:.1f} % "
                f"of samples{'' if sl.get('t_last_exit') is None else ', last exit at %.3g s' % sl['t_last_exit']}, "
                f"steady max|phi_i| {s['phi_band']:.3g}; ")
        if sl.get("needed_gain_max") is not None:
            txt += f"|L_f phi| met max {sl['needed_gain_max']:.3g} vs gamma*u+ {sl['band'] / 2 / s['ts']:.3g}; "
    if tq:
        txt += (f"max|tau_j| " + "/".join(f"{x:.0f}" for x in tq["max_abs_torque_joint"]) +
                f" N m; torque chattering (mean |dtau| a sample, last quarter) max "
                f"{tq['torque_chattering']:.3g} N m (joints " +
                "/".join(f"{x:.2g}" for x in tq["torque_chattering_joint"]) + ")")
    return txt


#: Margin of the sliding criterion: ||phi||_inf after reaching at most this times the band.
BAND_MARGIN = 1.1


def _rows(ens, sc, quick) -> list:
    """The Claims of Sec. 7.4 from each member's ``{case: (summary, arrays)}``."""
    from .claims import Claim, Number
    S = [{k: v[0] for k, v in res.items()} for res in ens]
    nom = S[0]
    n = len(S)
    ens_txt = f" Ensemble of {n} runs (q(0) perturbed at the 1e-9 rad level)."
    qnote = f" (--quick: {sc.duration:g} s runs)" if quick else ""
    rows = []

    def ratio(s):  # max ||phi||_inf after reaching / the band (inf when never reached)
        sl = s.get("sliding", {})
        if sl.get("phi_max_after_reach") is None or not sl.get("band"):
            return math.inf
        return sl["phi_max_after_reach"] / sl["band"]

    kept = lambda s: s["status"] == "ok" and ratio(s) <= BAND_MARGIN
    sec = "7.4 (tracking, Sec. 10.1, on the dynamic plant)"
    robust = ("only the inertia matrix M is required ... this SMC is robust against the remaining "
              "terms of the robot dynamic model (centrifugal/Coriolis torques, viscous and static "
              "friction, gravity force, external forces) and its derivatives")
    crit = (f"each member: status ok and sliding kept - ||phi||_inf after reaching at most "
            f"{BAND_MARGIN:g} x the band 2 Ts gamma u+ (a 10 % margin; gamma = 1 + m the input "
            "gain with M_hat = (1+m) M)")

    def nums(name, extra=()):
        v = lambda f: [f(s[name]) for s in S]
        return ([Number(f"max ||phi||_inf after reaching / band, {name}", v(ratio), fmt=".3g"),
                 Number("max||e||", v(lambda s: s["max_error_norm"]), fmt=".3e"),
                 Number("max ||e_T||", v(lambda s: s["max_translation_error"]), "mm", 1e3,
                        ".3g")] + list(extra))

    def case(cid, name, paper, label, criterion=crit, passes=None, extra=(), note=""):
        rows.append(Claim(cid, sec, paper, nums(name, extra), criterion,
                          [kept(s[name]) for s in S] if passes is None else passes,
                          (note + " " if note else "") + f"Nominal run ({label}): "
                          + _describe(nom[name]) + "." + ens_txt + qnote))

    kin = nom["kinematic-smc-acc-pinv"]
    ref = (f"kinematic plant, smc-acc-pinv u+=0.5: max||e|| {kin['max_error_norm']:.3e} "
           f"(e_T {1e3 * kin['max_translation_error']:.3g} mm; the paper: < 0.7 mm)")
    case("torque-eq53-gravity-unknown", "eq53-gravity-unknown", "eq. 53: " + robust,
         f"smc-torque-pinv, u+ = {TORQUE_GAINS['smc-torque-pinv']:g}, M_hat = M, no "
         "gravity/Coriolis/friction in the controller",
         note=f"For reference, {ref}. The error is O(Ts u+): the whole torque switches, u+ must "
              "dominate gravity and the wrist's static friction seen through J M^-1.")
    for name, label in (("eq53-mass+20", "M_hat = 1.2 M"), ("eq53-mass-20", "M_hat = 0.8 M"),
                        ("eq53-mass-joint20", "M_hat = S M S, S = diag(sqrt(1 + 0.2 p)), "
                                              "p = [-1, 1, -1, -1, -1, 1]")):
        case(f"torque-{name}", name,
             "eq. 53 uses only M (or an estimate of it): robust to an inertia error",
             f"smc-torque-pinv, {label}",
             note="Per-joint pattern: gamma not scalar, band taken with gamma = 1."
             if "joint" in name else "")
    # the adaptive gain against the fixed one, member by member
    ad, fx = "eq53-adaptive", "eq53-gravity-unknown"
    tc = lambda s: s.get("torque", {}).get("torque_chattering", math.nan)
    late = []
    for res in ens:
        u, t = np.asarray(res[ad][1]["u_plus"]), np.asarray(res[ad][1]["t"])
        late.append(u[t >= min(1.0, t[-1] / 2)] if len(t) else np.array([np.nan]))
    rows.append(Claim(
        "torque-eq53-adaptive", "7.3 + 7.4 (beyond the paper)",
        "Sec. 7.3: an adaptive u+(t) would minimise the chattering amplitude online (further work)",
        [Number("steady max|phi_i| adaptive / fixed", [s[ad]["phi_band"] / s[fx]["phi_band"]
                                                       for s in S], fmt=".3g"),
         Number("torque chattering adaptive / fixed", [tc(s[ad]) / tc(s[fx]) for s in S],
                fmt=".3g"),
         Number("median u+ after 1 s", [float(np.median(x)) for x in late], fmt=".3g"),
         Number("max||e|| adaptive", [s[ad]["max_error_norm"] for s in S], fmt=".3e")],
        "each member: status ok, smaller steady band and smaller torque chattering than the "
        "fixed gain of the same member (both ratios < 1)",
        [s[ad]["status"] == "ok" and s[ad]["phi_band"] < s[fx]["phi_band"]
         and tc(s[ad]) < tc(s[fx]) for s in S],
        "smc-torque-pinv with the Plestan et al. 2010 gain from u+ = 15 (adaptation parameters "
        "of smcvs.study.adaptive). The fixed u+ = 15 is only ~1.5 times the |L_f phi| met, so "
        "the gain has little to remove; Plestan's law keeps ||phi||_inf near eps(t) = 4 u+ Ts "
        "instead of chattering about 0, which is wider than the fixed gain's band here. "
        "Nominal run: " + _describe(nom[ad]) + "." + ens_txt + qnote))
    case("torque-eq57-full-friction", "eq57-full-friction", "eq. 57: " + robust,
         "smc-torque-rate-pinv, u+ = 15, tau0 = holding torque G(q0)",
         note="L_f phi_j of eq. 56 contains the derivative of the static friction, F_c/w "
              "sech^2(q'/w) q'' (w = 0.01 rad/s in the packaged model): at the wrist's velocity "
              "reversals it exceeds u+ (the |L_f phi| met), and it scales with the chattering of "
              "q'' that u+ itself causes, so a larger fixed gain does not dominate it (compare "
              "eq57-no-coulomb).")
    case("torque-eq57-no-coulomb", "eq57-no-coulomb", "eq. 57: " + robust,
         "smc-torque-rate-pinv, u+ = 15, tau0 = G(q0), plant without static friction (viscous "
         "kept)")
    name = "eq57-no-coulomb-tau0-zero"
    case("torque-eq57-tau0-zero", name,
         "eq. 57 integrated from tau = 0 (gravity wholly unknown, Sec. 3.3)",
         "as above with tau0 = 0: the arm sags until the integrator holds it",
         criterion="each member: status ok and ||phi||_inf inside 2 Ts u+ over the whole second "
                   "half of the run (the sliding mode re-established after the sag)",
         passes=[s[name]["status"] == "ok" and bool(s[name]["sliding"].get("kept_second_half"))
                 for s in S])
    name = "ct-acc-exact"
    r = [s[name]["max_error_norm"] / s["kinematic-smc-acc-pinv"]["max_error_norm"] for s in S]
    case("torque-ct-acc-exact", name,
         "the paper's acceleration SMC (eq. 34, u+ = 0.5) on the dynamic plant through a "
         "computed-torque inner loop tau = M q''_c + n(q, q')", "exact M and n",
         criterion=crit + "; and max||e|| within a factor 2 of the kinematic plant's (same member)",
         passes=[kept(s[name]) and x < 2.0 for s, x in zip(S, r)],
         extra=[Number("max||e|| / kinematic run's", r, fmt=".2f")])
    case("torque-ct-acc-mass+20", "ct-acc-mass+20",
         "computed-torque inner loop with an inertia error", "M_hat = 1.2 M, n exact")
    case("torque-ct-acc-friction-unknown", "ct-acc-friction-unknown",
         "computed-torque inner loop with friction unknown (n_hat = H q' + G)",
         "n_hat = H q' + G",
         note="With u+ = 0.5 the commanded torque M q''_c on the wrist is far below its static "
              "friction (0.5-0.8 N m): the residual L_f phi exceeds u+ and sliding is lost.")
    return rows
