"""Adaptive switching gain against the fixed gain of Sec. 10.1 iv (a result beyond the paper).

Sec. 7.3 names an adaptive ``u+(t)`` as further work. :func:`adaptive_study` runs the tracking
task with the SMCs using accelerations and jerks, with ``J_s^+`` and ``J_s^T``, once with the
paper's fixed gain (``u+ = 0.5`` with ``J_s^+``, ``2`` with ``J_s^T``) and once with the
Plestan et al. (2010) gain of :mod:`smcvs.control.adaptive` started from that same value, and
reports the steady chattering band, the errors and the gain's time history. One run of the
increase-only law of Huang et al. (2008) shows the overestimation the first law avoids.

Adaptation parameters (the same for every law; chosen on the tracking task among
``K_bar`` in {1e4, 3e4, 1e5} as the least aggressive that works with both inverses; larger
values gave the same band with ``J_s^+`` and a wider one with ``J_s^T``):
``K_bar = 1e4`` (1/s per unit of phi), ``eps(t) = 4 u+(t) Ts`` (Plestan et al.'s experimental
choice), ``mu = u_min = 1e-3 u+(0)``.

Metrics (per run): ``phi_band`` = ``max_i max |phi_i|`` over the last quarter (as in the core
summary); ``phi_median_last_quarter`` its typical value (median of ``||phi||_inf`` over the last
quarter); ``phi_max_after`` = ``max ||phi||_inf`` for t >= ``SETTLE`` (after the gain's first
descent; tracking starts on the surface, so there is no reaching phase);
``chattering_amplitude`` = mean over the last quarter of ``max_i |phi_i,k+1 - phi_i,k|`` (the
step of the switching, ~ ``Ts u+`` for ``J_s^+``); the gain's min / median / max after
``SETTLE``; ``needed_gain`` = ``max_k ||(phi_k+1 - phi_k)/Ts + u+_k sign(phi_k)||_inf``, the
disturbance ``|L_f phi|`` the gain had to dominate (exact for ``J_s^+``, where
``L_g phi u = -u+ sign(phi)``).
"""

from __future__ import annotations

import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from .._validate import choice
from ..control.adaptive import AdaptiveGain, attach, make_adaptive_gain
from ..robot import KukaKR6R900
from ..scenarios.paper import Scenario, build_run, get_scenario, scenario_from_dict
from ..sim.loop import simulate
from .metrics import summarize
from .._io import write_text
from .runner import ENGINES, save_run

__all__ = ["ADAPTIVE_PARAMS", "ADAPTIVE_CONTROLLERS", "SETTLE", "needed_gain", "gain_metrics",
           "run_adaptive", "adaptive_study", "QUICK_DURATION"]

#: Adaptation parameters of the study (see the module notes).
ADAPTIVE_PARAMS = {"rate": 1e4, "band_factor": 4.0}
#: The SMCs compared.
ADAPTIVE_CONTROLLERS = ("smc-acc-pinv", "smc-acc-transpose", "smc-jerk-pinv", "smc-jerk-transpose")
#: Start of the window in which "after the gain's first descent" metrics are taken (s).
SETTLE = 1.0
#: Length of the --quick runs (s).
QUICK_DURATION = 1.5


def needed_gain(phi, u_plus, ts: float, gamma: float = 1.0) -> np.ndarray:
    """``||(phi_k+1 - phi_k)/Ts + gamma u+_k sign(phi_k)||_inf`` for each step (length N - 1).

    For a law whose input term is ``L_g phi u = -gamma u+ sign(phi)`` (``J_s^+``: gamma = 1;
    eq. 53/57 with ``M_hat = (1 + m) M``: gamma = 1 + m) this is the drift ``|L_f phi|`` of the
    step: sliding holds while ``gamma u+`` exceeds it.

    Parameters
    ----------
    phi : array_like (N, m)
        The recorded constraint ``phi``, one row a sample.
    u_plus : float or array_like (N,)
        The switching gain ``u+``: fixed, or its value at each sample (an adaptive gain's
        history).
    ts : float
        Sampling time ``Ts`` of the run (s).
    gamma : float
        Scalar input gain of the law (see above); default 1.

    Returns
    -------
    ndarray (N - 1,)
        The infinity norm of the drift estimate at each step (empty for fewer than two
        samples).
    """
    phi = np.asarray(phi, dtype=float)
    u = np.broadcast_to(np.asarray(u_plus, dtype=float), (phi.shape[0],))
    if phi.shape[0] < 2:
        return np.zeros(0)
    d = np.diff(phi, axis=0) / ts + gamma * u[:-1, None] * np.sign(phi[:-1])
    return np.abs(d).max(axis=1)


def gain_metrics(t, phi, u_plus, ts: float, settle: float = SETTLE, eps=None) -> dict:
    """Band, chattering amplitude and gain statistics of one run (see the module notes).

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
    settle : float
        Start of the "after" window (s), at most half the run; default :data:`SETTLE`.
    eps : array_like (N,), optional
        The adaptive law's target band ``eps(t)`` at each sample; adds
        ``fraction_outside_eps_after`` and ``max_phi_over_eps_after``.

    Returns
    -------
    dict
        ``phi_band``, ``phi_median_last_quarter``, ``phi_max_after``,
        ``chattering_amplitude``, ``u_plus_min_after`` / ``_median_after`` / ``_max_after``,
        ``t_u_plus_max_after``, ``u_plus_final``, ``needed_gain_max_after`` (with gamma = 1,
        so exact for ``J_s^+`` only) and ``settle`` (the window start used); empty for fewer
        than four samples.
    """
    t, phi = np.asarray(t), np.asarray(phi)
    u = np.broadcast_to(np.asarray(u_plus, dtype=float), t.shape)
    n = len(t)
    if n < 4:
        return {}
    quarter = max(2, n // 4)
    pn = np.abs(phi).max(axis=1)
    after = t >= min(settle, t[-1] / 2)
    steps = np.abs(np.diff(phi[-quarter:], axis=0)).max(axis=1)
    need = needed_gain(phi, u, ts)
    out = {
        "phi_band": float(pn[-quarter:].max()),
        "phi_median_last_quarter": float(np.median(pn[-quarter:])),
        "phi_max_after": float(pn[after].max()),
        "chattering_amplitude": float(steps.mean()),
        "u_plus_min_after": float(u[after].min()),
        "u_plus_median_after": float(np.median(u[after])),
        "u_plus_max_after": float(u[after].max()),
        "t_u_plus_max_after": float(t[after][int(np.argmax(u[after]))]),
        "u_plus_final": float(u[-1]),
        "needed_gain_max_after": float(need[after[:-1]].max()) if need.size else math.nan,
        "settle": float(min(settle, t[-1] / 2)),
    }
    if eps is not None:
        eps = np.asarray(eps, dtype=float)
        ratio = pn[after] / eps[after]
        out["fraction_outside_eps_after"] = float(np.mean(ratio > 1.0))
        out["max_phi_over_eps_after"] = float(ratio.max())
    return out


def run_adaptive(scenario: Scenario, controller: str, gain: AdaptiveGain | str | None = "plestan2010",
                 out=None, errors=None, robot=None, progress=None, engine: str = "fast",
                 **params):
    """One kinematic run with an adaptive switching gain: on the compiled fast path
    (:func:`smcvs.sim.fast.simulate_fast`) by default, else :func:`smcvs.sim.loop.simulate`.

    Parameters
    ----------
    scenario : Scenario
        The task conditions (:class:`smcvs.scenarios.paper.Scenario`): its ``ts`` and
        ``duration`` set the run, and its fixed gain for ``controller`` (Secs. 9.1 vi,
        10.1 iv) is the fixed-gain case and the start of a gain built from a name.
    controller : str
        An SMC of :data:`smcvs.control.laws.CONTROLLERS` (``smc-*``).
    gain : AdaptiveGain, str or None
        A built gain, a name of :data:`smcvs.control.adaptive.ADAPTIVE_GAINS` (built with
        ``u_plus0`` = the scenario's gain for this controller, ``ts`` = the scenario's, and
        ``params`` over :data:`ADAPTIVE_PARAMS`), or None for the fixed gain.
    out : path, optional
        Write ``summary.json`` and ``signals.npz`` (with ``u_plus`` and ``eps`` arrays).
    errors : ModelErrors, optional
        Modelling errors of Sec. 10.3 in the controller's belief
        (:class:`smcvs.sim.model_errors.ModelErrors`); default none.
    robot : KukaKR6R900, optional
        The true robot; default a new :class:`smcvs.robot.KukaKR6R900`.
    progress : callable, optional
        ``progress(k, n)``, passed to the loop.
    engine : {'fast', 'reference'}
        ``'fast'`` (default): the compiled loop (:mod:`smcvs.sim.fast`, the gain compiled by
        ``smcvs.sim._fast_adaptive``), falling back to the reference loop when the setup is
        not supported; ``'reference'``: :func:`smcvs.sim.loop.simulate`. The summary's
        ``engine`` says which ran.
    **params
        Adaptation parameters overriding :data:`ADAPTIVE_PARAMS` when ``gain`` is a name
        (``rate``, ``band_factor``, ``epsilon``, ``u_min``, ``u_max``, ``mu``; see
        :func:`smcvs.control.adaptive.make_adaptive_gain`); unused otherwise.

    Returns
    -------
    summary : dict
        The core summary plus ``adaptive`` (the gain's parameters, None for the fixed gain)
        and ``gain_metrics`` (:func:`gain_metrics`, plus ``max_error_last_quarter``).
    result : SimResult
        The recorded run; ``extra["u_plus"]`` (and ``extra["eps"]``) hold the gain history.
    gain : AdaptiveGain or None
        The gain used (built from its name if one was given).

    Raises
    ------
    ParameterError
        If ``controller`` is not an SMC.
    """
    robot = robot or KukaKR6R900()
    if not controller.startswith("smc-"):
        from ..errors import ParameterError
        raise ParameterError("controller", controller, "must be a sliding-mode law (smc-*)")
    setup = build_run(scenario, controller, robot=robot, errors=errors)
    if isinstance(gain, str):
        gain = make_adaptive_gain(gain, ts=scenario.ts, u_plus0=scenario.u_plus(controller),
                                  **{**ADAPTIVE_PARAMS, **params})
    if gain is not None:
        attach(setup.controller, gain)
    used = "reference"
    if choice("engine", engine, ENGINES) == "fast":
        from ..sim.fast import simulate_fast, supported
        if supported(setup)[0]:
            result = simulate_fast(setup, scenario.ts, scenario.duration, progress=progress)
            used = "fast"
    if used == "reference":
        result = simulate(setup.controller, setup.oracle, setup.plant, scenario.ts,
                          scenario.duration, belief=setup.belief, progress=progress)
    summary = summarize(result, setup, robot)
    summary["engine"] = used
    n = len(result.t)
    if gain is not None:
        h = gain.history
        u, eps = h["u_plus"][:n], h["eps"][:n]
        summary["adaptive"] = gain.describe()
    else:
        u, eps = np.full(n, scenario.u_plus(controller)), None
        summary["adaptive"] = None
    summary["gain_metrics"] = gain_metrics(result.t, result.phi, u, scenario.ts, eps=eps)
    if n >= 4:
        en = np.linalg.norm(result.e, axis=1)
        summary["gain_metrics"]["max_error_last_quarter"] = float(en[-max(2, n // 4):].max())
    result.extra["u_plus"] = np.asarray(u, dtype=float)
    if eps is not None:
        result.extra["eps"] = np.asarray(eps, dtype=float)
    if out is not None:
        save_run(out, summary, result, extra={
            k: v for k, v in result.extra.items() if isinstance(v, np.ndarray)})
    return summary, result, gain


# --------------------------------------------------------------------------------------------
# The study
# --------------------------------------------------------------------------------------------

def _cases():
    cases = []
    for c in ADAPTIVE_CONTROLLERS:
        cases.append((f"{c}-fixed", c, None, {}))
        cases.append((f"{c}-plestan2010", c, "plestan2010", {}))
    # the increase-only law, started low so that it has to find the gain (dead zone eps = 4 u+ Ts)
    cases.append(("smc-acc-pinv-huang2008", "smc-acc-pinv", "huang2008", {"u_plus0": 0.05}))
    return cases


def _job(job):
    m, scenario, name, controller, law, params, out = job
    gain = None
    if law is not None:
        p = dict(params)
        u0 = p.pop("u_plus0", scenario.u_plus(controller))
        gain = make_adaptive_gain(law, ts=scenario.ts, u_plus0=u0, **{**ADAPTIVE_PARAMS, **p})
    summary, result, _ = run_adaptive(scenario, controller, gain, out=out)
    arrays = {k: getattr(result, k) for k in ("t", "e", "phi")}
    arrays.update({k: v for k, v in result.extra.items() if isinstance(v, np.ndarray)})
    if controller.endswith("pinv") and law is not None:
        arrays["need"] = needed_gain(result.phi, arrays["u_plus"], scenario.ts)
    if out is None:  # an ensemble member after the nominal one: what the claims use
        arrays = {"u_plus": arrays["u_plus"]} if "u_plus" in arrays else {}
        arrays["phi_abs_max"] = np.array([np.abs(result.phi).max() if len(result.phi)
                                          else np.nan])
    return m, name, {k: v for k, v in summary.items() if k != "parameters"}, arrays


def adaptive_study(out, quick: bool = False, workers: int | None = None, log=None,
                   members: int | None = None) -> list:
    """Fixed vs adaptive switching gain on the tracking task; return the claim rows.

    Writes ``runs/adaptive/<case>/`` (summary.json, signals.npz), ``adaptive.json`` (all the
    summaries) and ``figures/adaptive_*.png`` (the gain's time history, ``||phi||_inf`` against
    ``eps(t)`` and the fixed gain's band) into ``out``. ``quick`` shortens the runs to
    :data:`QUICK_DURATION` seconds. Rows are marked "beyond the paper" in their section.

    Parameters
    ----------
    out : str or Path
        The reproduction's output directory.
    quick : bool
        Run :data:`QUICK_DURATION` s instead of the tracking task's 15 s (for tests).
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
        The claims (:class:`smcvs.study.claims.Claim`): one per SMC of
        :data:`ADAPTIVE_CONTROLLERS`, plus one (reported only) for the increase-only law.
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
        jobs += [(m, scm, name, c, law, params,
                  out / "runs" / "adaptive" / name if m == 0 else None)
                 for name, c, law, params in _cases()]
    workers = workers or min(2, os.cpu_count() or 1)
    start = time.perf_counter()
    ens = [{} for _ in range(members)]
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = pool.map(_job, jobs)
            for m, name, s, a in results:
                ens[m][name] = (s, a)
                log(f"[adaptive] member {m} {name}: {s['status']} "
                    f"({time.perf_counter() - start:.0f} s)")
    else:
        for job in jobs:
            m, name, s, a = _job(job)
            ens[m][name] = (s, a)
            log(f"[adaptive] member {m} {name}: {s['status']} ({time.perf_counter() - start:.0f} s)")
    res = ens[0]
    write_text(out / "adaptive.json", json.dumps({k: v[0] for k, v in res.items()}, indent=2,
                                                 default=float) + "\n")
    figdir = out / "figures"
    for c in ADAPTIVE_CONTROLLERS:
        fx, ad = res[f"{c}-fixed"][1], res[f"{c}-plestan2010"][1]
        P.gain_history_figure(
            {"fixed": fx, "plestan2010": ad},
            f"tracking, {c}: fixed u+ (Sec. 10.1 iv) vs adaptive u+(t) (Plestan et al. 2010)",
            figdir / f"adaptive_{c}.png")
    P.gain_history_figure({"huang2008 from u+=0.05": res["smc-acc-pinv-huang2008"][1],
                           "plestan2010 from u+=0.5": res["smc-acc-pinv-plestan2010"][1]},
                          "tracking, smc-acc-pinv: increase-only (Huang et al. 2008) vs "
                          "Plestan et al. 2010", figdir / "adaptive_huang_vs_plestan.png")
    return _rows(ens, sc, quick)


def _gamma_transpose(sc) -> float:
    """``max_i sum_j |(J_s J_s^T)_ij|`` at the scenario's (refined) q(0)."""
    from ..scenarios.paper import make_oracle, refine_q0
    oracle = make_oracle(sc)
    q0 = refine_q0(oracle, sc.q0) if sc.refine_q0 else np.array(sc.q0)
    z = np.zeros(len(q0))
    J = oracle.evaluate(q0, z, z, 0.0, False).J
    return float(np.abs(J @ J.T).sum(axis=1).max())


def _rows(ens, sc, quick) -> list:
    """The Claims of the adaptive-gain study from each member's ``{case: (summary, arrays)}``
    (member 0 the nominal run, with every array)."""
    from .claims import Claim, Number
    rows = []
    n = len(ens)
    res = ens[0]
    ens_txt = f" Ensemble of {n} runs (q(0) perturbed at the 1e-9 rad level)."
    qnote = f" (--quick: {sc.duration:g} s runs)" if quick else ""
    gamma_t = _gamma_transpose(sc)
    sec = "7.3 / 10.1 (beyond the paper)"
    paper = ("Sec. 7.3: an adaptive switching gain u+(t) would minimise the chattering amplitude "
             "online; out of the scope of the paper (further work) - fixed u+ of Sec. 10.1 iv "
             "as the reference")

    def fixed_max(a):
        if "phi_abs_max" in a:
            return float(a["phi_abs_max"][0])
        return float(np.abs(a["phi"]).max()) if len(a["phi"]) else math.nan

    for c in ADAPTIVE_CONTROLLERS:
        band_r, after_r, passes = [], [], []
        for res_m in ens:
            (sf, af), (sa, aa) = res_m[f"{c}-fixed"], res_m[f"{c}-plestan2010"]
            gf, ga = sf["gain_metrics"], sa["gain_metrics"]
            fm = fixed_max(af)
            band_r.append(ga.get("phi_band", math.inf) / gf.get("phi_band", math.nan))
            after_r.append(ga.get("phi_max_after", math.inf) / fm)
            passes.append(sf["status"] == "ok" and sa["status"] == "ok"
                          and band_r[-1] <= 0.9 and after_r[-1] <= 1.0)
        (sf, af), (sa, aa) = res[f"{c}-fixed"], res[f"{c}-plestan2010"]
        gf, ga = sf["gain_metrics"], sa["gain_metrics"]
        detail = (f"median ||phi||_inf (last quarter): fixed {gf['phi_median_last_quarter']:.3e}, "
                  f"adaptive {ga['phi_median_last_quarter']:.3e}; switching step (mean "
                  f"max_i|dphi_i|): fixed {gf['chattering_amplitude']:.2e}, adaptive "
                  f"{ga['chattering_amplitude']:.2e}; max||e|| (run / last quarter): fixed "
                  f"{sf['max_error_norm']:.3e} / {gf['max_error_last_quarter']:.3e}, adaptive "
                  f"{sa['max_error_norm']:.3e} / {ga['max_error_last_quarter']:.3e}; u+ after "
                  f"{ga['settle']:g} s: min {ga['u_plus_min_after']:.3g}, median "
                  f"{ga['u_plus_median_after']:.3g}, max {ga['u_plus_max_after']:.3g} at t = "
                  f"{ga['t_u_plus_max_after']:.3g} s (fixed {sc.u_plus(c):g}); ||phi||_inf > "
                  f"eps(t) {100 * ga.get('fraction_outside_eps_after', math.nan):.0f} % of "
                  f"samples, max ||phi||_inf/eps {ga.get('max_phi_over_eps_after', math.nan):.2f}")
        note = ("Plestan's law keeps ||phi||_inf around eps(t) = 4 u+ Ts by design (real sliding "
                "mode, accuracy delta > eps); with a gain close to |L_f phi| the dominant phi_i "
                "rests near eps(t) instead of chattering about 0, so e (a low-pass of phi) is not "
                "reduced by the smaller band")
        if c.endswith("transpose"):
            note += (f"; with J^T the input matrix is J J^T (max row sum of |J J^T| at q(0): "
                     f"{gamma_t:.2f}), which eps(t) = 4 u+ Ts does not account for (Plestan's "
                     f"eq. 31: eps = 2 Gamma_M u+ Ts); the band follows the need, which peaks "
                     f"where the gain does")
        if c.endswith("pinv"):
            note += (f"; needed gain |L_f phi| (post hoc) max {ga['needed_gain_max_after']:.3g} "
                     f"after {ga['settle']:g} s")
        rows.append(Claim(
            f"adaptive-{c}", sec, paper,
            [Number(f"steady band max|phi_i| adaptive / fixed, {c}", band_r, fmt=".2f"),
             Number(f"max||phi||_inf after {SETTLE:g} s (adaptive) / fixed run's max", after_r,
                    fmt=".2f"),
             Number("steady band, fixed", [r[f"{c}-fixed"][0]["gain_metrics"]["phi_band"]
                                           for r in ens], fmt=".3e"),
             Number("steady band, adaptive",
                    [r[f"{c}-plestan2010"][0]["gain_metrics"]["phi_band"] for r in ens],
                    fmt=".3e")],
            "each member: both runs ok, adaptive steady band at most 0.9 x fixed, and after the "
            "gain's first descent ||phi||_inf never leaves the band the fixed-gain run occupies "
            "(its max over the run; ratio <= 1)", passes,
            note + ". Nominal run: " + detail + "." + ens_txt + qnote))
    sh, ah = res["smc-acc-pinv-huang2008"]
    sp = res["smc-acc-pinv-plestan2010"][0]
    gh, gp = sh["gain_metrics"], sp["gain_metrics"]
    dec = []
    for r in ens:
        u = np.asarray(r["smc-acc-pinv-huang2008"][1]["u_plus"])
        dec.append(max(0.0, float(-np.diff(u).min())) if len(u) > 1 else 0.0)
    rows.append(Claim(
        "adaptive-huang2008", sec,
        "Sec. 7.3 (adaptive algorithms [51-56]); the increase-only law of Huang et al. 2008, "
        "which Plestan et al. 2010 review as overestimating the gain: it keeps the largest gain "
        "ever needed",
        [Number("final u+, huang2008 from u+(0) = 0.05",
                [r["smc-acc-pinv-huang2008"][0]["gain_metrics"]["u_plus_final"] for r in ens]),
         Number("largest step-to-step decrease of u+", dec, fmt=".1e", atol=1e-12),
         Number("needed max", [r["smc-acc-pinv-huang2008"][0]["gain_metrics"]
                               ["needed_gain_max_after"] for r in ens])], "", None,
        f"reported: dead zone eps = 4 u+ Ts added to the printed law (sampled time). It ends at "
        f"the run's peak need; on this task the need varies only within a factor ~3, so holding "
        f"the peak costs little, and a gain always above the need chatters about 0 (a band ~ "
        f"Ts(u+ + |L_f phi|)) where Plestan's law rests near eps(t). Nominal run: Plestan final "
        f"{gp['u_plus_final']:.3g}; steady band huang {gh['phi_band']:.3e}, plestan "
        f"{gp['phi_band']:.3e}; max||e|| huang {sh['max_error_norm']:.3e}." + ens_txt + qnote))
    return rows
