"""Beyond the paper: higher-order sliding modes and derivative estimators against the sign law.

``beyond_study(out, quick=False)`` measures, for each law x estimator,

* on the **Secs. 9-10 tasks** (reference loop, exact measurements: the estimator plays no part
  there), the paper's sign laws ``smc-vel-*``, ``smc-acc-*`` against the higher-order laws of
  :mod:`smcvs.control.hosm` of the same command order (``sta-vel-*``; ``sta-acc-*``,
  ``ista-acc-*`` (implicit super-twisting, eq. H3), ``qc2-acc-*``), with ``J^+`` and ``J^T``
  (:data:`SEC10_PAIRS`): the Sec. 10 tracking task on an ensemble of ``members`` runs
  (``q(0)`` perturbed at the 1e-9 rad level, :func:`smcvs.study.claims.perturbations`), the
  Sec. 9 positioning task on the nominal run;
* on the **Sec. 11 twin** (``experiment-tracking`` and ``experiment-positioning``,
  :data:`TWIN_SCENARIOS`; the multi-rate loop at the paper's camera and rates, exact dot
  projections plus i.i.d. Gaussian centroid noise of sigma px, the pose by IPPE + LM), the
  laws of :data:`TWIN_LAWS` (acceleration: the paper's ``smc-acc-pinv``, ``sta-acc-pinv``,
  ``ista-acc-pinv``, ``qc2-acc-pinv``; velocity: the paper's ``smc-vel-pinv``,
  ``sta-vel-pinv``, ``ista-vel-pinv``; each compared with the sign law of its order,
  :func:`sign_law`) x the estimators of :data:`ESTIMATOR_NAMES` (with a velocity law only
  their filtered ``e`` enters ``phi_v = e``; ``backward-euler`` and ``model`` then give the
  same run, which runs once and is reported under both names)
  (``backward-euler``: the paper's, IIR pole 0.4; ``levant``, ``kalman``, ``model``:
  :mod:`smcvs.control.estimators`; ``observer``: :mod:`smcvs.control.observer`, with the
  defaults of :data:`smcvs.scenarios.experiment.DERIVATIVE_DEFAULTS`), for sigma in
  :data:`NOISE_PX`, over ``members`` noise seeds (one run for sigma = 0, which is
  deterministic); on the tracking twin also with the 30 % Jacobian error of Sec. 11.3
  (:data:`JACOBIAN_NOISE`);

the metrics of one run (:func:`run_metrics`):

* ``e_T``, ``e_R``: the largest ``||e_t||`` (m) and ``||e_theta||`` (rad) of the **true** error
  (from the simulated state; the twin's ``e_true``) over the steady window ``t >= t_steady``
  (:data:`STEADY_FROM`: 10 s on the tracking twin, after its reaching phase; the last 5 s of
  the positioning twin, whose error decays with ``Ka`` = 10 s, as
  :data:`smcvs.study.experiment.STEADY_WINDOW`; 2 s on Sec. 10, whose runs start on the
  surface), ``e_Ti``, ``e_Ri``: the same for the largest component ``|e_i|`` (the paper's
  Sec. 11 statements are per component), and over the whole run (``e_T_all``, ``e_R_all``,
  ``e_Ti_all``, ``e_Ri_all``); on the twin also the measured (filtered) error's
  ``e_Ti_meas``, ``e_Ri_meas``;
* ``tv_per_s``: the command's total variation per second over the whole run,
  ``sum_k ||u_k - u_{k-1}||_1 / T`` (rad/s^2 per s for an acceleration command, rad/s per s
  for a velocity one: a pair is always compared at the same command order). It counts the
  commanded reaching motion too: a smooth approach has a total variation of its own, which on
  the positioning twin (reaching over the first ~25 s) is most of a higher-order law's;
* ``tv_steady_per_s``: the same over the steady window of ``e_T`` (the steps ``k`` with
  ``t_{k-1} >= t_steady``, over ``t_end - t_steady``): chattering is a steady-state
  quantity, and this is its measure. On the tracking twin, whose reaching ends before 10 s,
  the two nearly agree; on the positioning twin they differ by the reaching motion. Both are
  kept, each with its own claim rows (:mod:`smcvs.study.beyond_claims`);
* ``reaching_time``: the first time after which the true ``||e||`` stays below
  ``1.2 x`` its steady-window maximum (s);
* on the twin, ``tilt_noise``: the per-frame noise of the estimated pose's rotation, the RMS
  of the rotation angle of the pose-estimation error over ``sqrt(2)`` (the per-axis standard
  deviation of the two tilt axes that dominate it);

and, on the Sec. 10 task, the robustness of every higher-order law (:func:`robustness_rows`):
its max ``||e||`` under each modelling error of Sec. 10.3 alone at the paper's magnitudes
(:data:`smcvs.study.robustness.CASES`) against its error-free run, the issue-16 must-hold
"within x3", on every member of the Sec. 10 ensemble (the same ``q(0)`` perturbations with and
without the error: the quasi-continuous runs are chaotic, one run would decide by chance).

An ensemble is summarised per metric as ``[median, min, max]`` and kept member by member
(``values``). The claims of the part (:func:`smcvs.study.beyond_claims.beyond_claims`) are
judged on those ensembles; nothing is tuned toward them. The result is ``out/beyond.json``
(written atomically); ``smcvs reproduce --parts beyond`` runs it, draws its figures and adds
its claims.
"""

from __future__ import annotations

import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from .._io import write_json

__all__ = ["beyond_study", "run_metrics", "must_hold_rows", "robustness_rows", "NOISE_PX",
           "TWIN_SCENARIOS", "TWIN_LAWS", "QUICK", "JACOBIAN_ERROR", "JACOBIAN_NOISE",
           "SEC10_PAIRS", "ESTIMATOR_NAMES", "STEADY_FROM", "twin_key", "all_three", "sign_law",
           "HELD_OUT_FACTOR",
           "best_configuration", "POSITIONING", "TRACKING", "JACOBIAN", "PAPER_NOISE"]

#: The twin's scenarios (Sec. 11.1 ix tracking, viii positioning).
TWIN_SCENARIOS = ("experiment-tracking", "experiment-positioning")
#: Centroid noise levels of the twin (px).
NOISE_PX = (0.0, 0.1, 0.25, 0.5, 1.0)
#: The twin's laws: the paper's acceleration SMC and the higher-order laws of the same order.
#: Velocity laws too (issue 16: the laws at the velocity and acceleration levels where they
#: apply): ``phi_v = e`` (eq. 20) takes no derivative of the image, so ``Ka`` does not multiply
#: the noise of the estimated ``e'`` there.
TWIN_LAWS = ("smc-acc-pinv", "sta-acc-pinv", "ista-acc-pinv", "qc2-acc-pinv",
             "smc-vel-pinv", "sta-vel-pinv", "ista-vel-pinv")


def sign_law(law: str) -> str:
    """The paper's sign law of the same command order and inverse as ``law``.

    Parameters
    ----------
    law : str
        A controller name ``family-order-inverse`` (e.g. ``"ista-vel-pinv"``).

    Returns
    -------
    str
        ``"smc-order-inverse"`` (e.g. ``"smc-vel-pinv"``).
    """
    return "smc-" + law.split("-", 1)[1]


#: The estimators compared on the twin.
ESTIMATOR_NAMES = ("backward-euler", "levant", "kalman", "model", "observer")
#: (higher-order law, the paper's sign law of the same command order) on the Sec. 10 task.
SEC10_PAIRS = (("sta-vel-pinv", "smc-vel-pinv"), ("sta-vel-transpose", "smc-vel-transpose"),
               ("sta-acc-pinv", "smc-acc-pinv"), ("sta-acc-transpose", "smc-acc-transpose"),
               ("ista-vel-pinv", "smc-vel-pinv"), ("ista-vel-transpose", "smc-vel-transpose"),
               ("ista-acc-pinv", "smc-acc-pinv"), ("ista-acc-transpose", "smc-acc-transpose"),
               ("qc2-acc-pinv", "smc-acc-pinv"), ("qc2-acc-transpose", "smc-acc-transpose"))
#: Start of the steady window (s) by task; a negative value counts from the run's end.
STEADY_FROM = {"experiment-tracking": 10.0, "experiment-positioning": -5.0, "sec10": 2.0,
               "sec9": -5.0}
#: The Jacobian error of Sec. 11.3 (30 %, signed pattern of :mod:`smcvs.study.experiment`).
JACOBIAN_ERROR = 0.3
#: Centroid noise (px) of the twin runs with the Jacobian error (the paper's claim's setting).
JACOBIAN_NOISE = (0.25,)
#: The must-hold's factors.
TV_FACTOR, ACCURACY_FACTOR = 10.0, 1.5
#: The paper's experimental bounds (Secs. 11.2-11.3), (translation m, rotation rad): positioning
#: (last 5 s), tracking and tracking with the 30 % Jacobian error (whole run).
POSITIONING, TRACKING, JACOBIAN = (5e-3, 2e-3), (0.01, 0.01), (0.010, 0.020)
#: The centroid noise (px) at which the paper's claims are judged.
PAPER_NOISE = 0.25
#: Held-out noise seeds per seed of the study: the chosen configuration runs again on seeds
#: ``seeds .. (1 + HELD_OUT_FACTOR) seeds - 1`` (16 with the 8 of the full study), so that a
#: per-seed success rate near 90 % shows as such and not as one seed of 8.
HELD_OUT_FACTOR = 2
#: ``--quick``: run lengths (s), noise levels, estimators, the Sec. 10 pairs (J+ only).
QUICK = {"sec10": 1.5, "twin": 15.0, "noise": (0.0, 0.25),
         "estimators": ("backward-euler", "observer"), "inverses": ("pinv",),
         "twin_scenarios": ("experiment-tracking",)}


def twin_key(scenario: str, law: str, estimator: str, sigma: float,
             jacobian: bool = False) -> str:
    """The key of a twin ensemble in ``beyond.json``: ``"scenario[+jacobian]|law|est|sigma"``.

    Parameters
    ----------
    scenario, law, estimator : str
        Twin scenario, control law, derivative estimator.
    sigma : float
        Centroid noise (px).
    jacobian : bool
        With the 30 % Jacobian error.

    Returns
    -------
    str
    """
    return f"{scenario}{'+jacobian' if jacobian else ''}|{law}|{estimator}|{float(sigma):g}"


def all_three(twin: dict, law: str, estimator: str, sigma: float = PAPER_NOISE) -> dict:
    """Per seed, whether a configuration meets each of the paper's three Sec. 11 claims.

    Parameters
    ----------
    twin : dict
        ``{twin_key: ensemble summary}`` (the ``twin`` entry of :func:`beyond_study`).
    law, estimator : str
        The configuration.
    sigma : float
        Centroid noise (px).

    Returns
    -------
    dict
        ``positioning`` (true ``e_T,i``, ``e_R,i`` over the last 5 s below
        :data:`POSITIONING`), ``tracking`` (whole run, :data:`TRACKING`), ``jacobian`` (whole
        run with the 30 % Jacobian error, :data:`JACOBIAN`), each a list of bool by seed
        (status ok included), and ``all`` (the three on the same seed). A task that did not
        run is left out.
    """
    def passes(key, m1, m2, bound):
        v = twin[key]["values"]
        return [st == "ok" and a < bound[0] and b < bound[1]
                for st, a, b in zip(twin[key]["status_each"], v[m1], v[m2])]

    out = {}
    tasks = (("positioning", twin_key(TWIN_SCENARIOS[1], law, estimator, sigma), "e_Ti", "e_Ri",
              POSITIONING),
             ("tracking", twin_key(TWIN_SCENARIOS[0], law, estimator, sigma), "e_Ti_all",
              "e_Ri_all", TRACKING),
             ("jacobian", twin_key(TWIN_SCENARIOS[0], law, estimator, sigma, True), "e_Ti_all",
              "e_Ri_all", JACOBIAN))
    for name, key, m1, m2, bound in tasks:
        if key in twin:
            out[name] = passes(key, m1, m2, bound)
    if out:
        out["all"] = [all(x) for x in zip(*out.values())]
    return out


def best_configuration(twin: dict, laws, estimators) -> tuple[str, str]:
    """The configuration with the most seeds meeting all three claims (:func:`all_three`).

    Parameters
    ----------
    twin : dict
        ``{twin_key: ensemble summary}``.
    laws, estimators : sequence of str
        The candidates, in order (the first in ``laws x estimators`` order wins a tie).

    Returns
    -------
    tuple of str
        ``(law, estimator)``: one choice for every seed.
    """
    configs = [(law, est) for law in laws for est in estimators]
    score = {cfg: sum(all_three(twin, *cfg).get("all", [])) for cfg in configs}
    return max(configs, key=lambda cfg: (score[cfg], -configs.index(cfg)))


def run_metrics(t, e_true, command, steady_from: float, e_meas=None) -> dict:
    """The metrics of one run (see the module notes).

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times (s).
    e_true : ndarray, shape (N, 6)
        The true PBVS error ``[t (m), theta-u (rad)]``.
    command : ndarray, shape (N, n)
        The commands.
    steady_from : float
        Start of the steady window (s); negative: that many seconds before the run's end. A
        run shorter than that uses its second half.
    e_meas : ndarray, shape (N, 6), optional
        The error the controller saw.

    Returns
    -------
    dict
        ``e_T``, ``e_R``, ``e_Ti``, ``e_Ri`` (steady window), ``e_T_all``, ``e_R_all``,
        ``e_Ti_all``, ``e_Ri_all`` (whole run), ``tv_per_s`` (whole run), ``tv_steady_per_s``
        (steady window), ``reaching_time`` (and ``e_T_meas``, ``e_R_meas``, ``e_Ti_meas``,
        ``e_Ri_meas`` with ``e_meas``).
    """
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        return {k: math.nan for k in ("e_T", "e_R", "e_Ti", "e_Ri", "e_T_all", "e_R_all",
                                      "e_Ti_all", "e_Ri_all", "tv_per_s", "tv_steady_per_s",
                                      "reaching_time")}
    if steady_from < 0:
        steady_from = t[-1] + steady_from
    start = steady_from if t[0] < steady_from < t[-1] else 0.5 * (t[0] + t[-1])
    sel = t >= start
    e_true = np.asarray(e_true, dtype=float)
    eT, eR = np.linalg.norm(e_true[:, :3], axis=1), np.linalg.norm(e_true[:, 3:], axis=1)
    cT, cR = np.abs(e_true[:, :3]).max(axis=1), np.abs(e_true[:, 3:]).max(axis=1)
    en = np.linalg.norm(e_true, axis=1)
    du = np.abs(np.diff(np.asarray(command, dtype=float), axis=0)).sum(axis=1)
    tv = float(du.sum() / (t[-1] - t[0]))
    # the steps inside the steady window: both ends at t >= start
    tv_steady = float(du[sel[:-1]].sum() / (t[-1] - t[sel][0])) if sel.sum() > 1 else math.nan
    level = 1.2 * en[sel].max()
    above = np.flatnonzero(en > level)
    reach = float(t[0] if not above.size else t[min(above[-1] + 1, len(t) - 1)])
    out = {"e_T": float(eT[sel].max()), "e_R": float(eR[sel].max()),
           "e_Ti": float(cT[sel].max()), "e_Ri": float(cR[sel].max()),
           "e_T_all": float(eT.max()), "e_R_all": float(eR.max()),
           "e_Ti_all": float(cT.max()), "e_Ri_all": float(cR.max()), "tv_per_s": tv,
           "tv_steady_per_s": tv_steady, "reaching_time": reach}
    if e_meas is not None:
        e_meas = np.asarray(e_meas, dtype=float)
        out["e_T_meas"] = float(np.linalg.norm(e_meas[sel, :3], axis=1).max())
        out["e_R_meas"] = float(np.linalg.norm(e_meas[sel, 3:], axis=1).max())
        out["e_Ti_meas"] = float(np.abs(e_meas[sel, :3]).max())
        out["e_Ri_meas"] = float(np.abs(e_meas[sel, 3:]).max())
    return out


def _stands_for(law: str, estimator: str, estimators) -> str:
    """The estimator whose twin run is also ``(law, estimator)``'s: a velocity law's ``model``
    run is its ``backward-euler`` run (``phi_v = e`` reads only the filtered ``e``, the same IIR
    sample in both; :class:`~smcvs.control.estimators.ModelBasedDerivative`'s ``J_s q'`` enters
    ``e'`` alone), so it runs once; ``estimator`` itself otherwise."""
    if estimator == "model" and "-vel-" in law and "backward-euler" in estimators:
        return "backward-euler"
    return estimator


def _job_id(job) -> tuple:
    return tuple(job[k] for k in ("scenario", "jacobian", "sigma", "law", "estimator", "seed"))


def _paper_job(job) -> dict:
    """One run of a Sec. 9 / Sec. 10 task (reference loop or fast path), with its metrics."""
    from ..scenarios.paper import get_scenario, scenario_from_dict
    from ..sim.model_errors import ModelErrors
    from .claims import perturbations
    from .reproduce import member_scenario
    from .runner import run
    over = {} if job["duration"] is None else {"duration": job["duration"]}
    sc = scenario_from_dict(get_scenario(job["task"]), over)
    if job.get("member", 0):
        sc = member_scenario(sc, perturbations(job["member"] + 1)[job["member"]])
    errors = ModelErrors.from_mapping(job["errors"]) if job.get("errors") else None
    summary, res = run(sc, job["law"], errors=errors)
    m = run_metrics(res.t, res.e, res.command,
                    STEADY_FROM["sec9" if job["task"] == "positioning" else "sec10"])
    return {**job, **m, "status": summary["status"], "engine": summary["engine"],
            "max_error_norm": summary["max_error_norm"]}


def _twin_job(job) -> dict:
    """One twin run (:func:`smcvs.study.experiment.run_experiment`), with its metrics."""
    from .experiment import run_experiment
    over = {"vision": "exact", "centroid_noise": job["sigma"], "seed": job["seed"],
            "derivative": job["estimator"]}
    if job["duration"] is not None:
        over["duration"] = job["duration"]
    errors = {"jacobian": JACOBIAN_ERROR} if job["jacobian"] else None
    summary, res = run_experiment(job["scenario"], job["law"], errors=errors, overrides=over)
    m = run_metrics(res.t, res.extra["e_true"], res.command, STEADY_FROM[job["scenario"]], res.e)
    pe = np.asarray(res.extra["pose_error"], dtype=float)
    tilt = float(np.sqrt(np.mean(pe[:, 1] ** 2) / 2.0)) if len(pe) and job["sigma"] else 0.0
    return {**job, **m, "status": summary["status"], "tilt_noise": tilt,
            "pose_rotation_std": summary["pose_estimation_error"]["rotation_std"]}


def _summarise(rows, keys) -> dict:
    out = {"values": {}}
    for k in keys:
        v = np.array([r.get(k, math.nan) for r in rows], dtype=float)
        out[k] = [float(np.median(v)), float(v.min()), float(v.max())]
        out["values"][k] = [float(x) for x in v]
    out["seeds"] = [r.get("seed", r.get("member", 0)) for r in rows]
    out["statuses"] = sorted({r["status"] for r in rows})
    out["status_each"] = [r["status"] for r in rows]
    return out


def must_hold_rows(sec10: dict, twin: dict) -> list[dict]:
    """The TV must-hold, judged per pair, estimator and noise on the medians, with its numbers.

    The claims (:mod:`smcvs.study.beyond_claims`) judge it member by member; these rows are
    the study's own summary in ``beyond.json``.

    Parameters
    ----------
    sec10 : dict
        ``{law: metrics}`` of the Sec. 10 runs (medians, or one run's numbers).
    twin : dict
        ``{twin_key: summary}`` of the twin ensembles.

    Returns
    -------
    list of dict
        One row per comparison: ``task``, ``law``, ``sign_law``, ``estimator``, ``sigma``,
        ``tv_ratio`` (sign law's TV over the law's, whole run), ``eT_ratio`` (law's e_T over
        the sign law's; medians on the twin), ``holds``, and ``tv_steady_ratio``,
        ``holds_steady`` (the same on the steady window's TV; NaN / False when absent).
    """
    med = lambda x: x[0] if isinstance(x, list) else x

    def ratio(b, a, key):  # the sign law's median over the law's
        x, y = med(a.get(key, math.nan)), med(b.get(key, math.nan))
        return y / x if x > 0 else (math.inf if x == 0 else math.nan)
    rows = []
    for hosm, sign in SEC10_PAIRS:
        a, b = sec10.get(hosm), sec10.get(sign)
        if a is None or b is None:
            continue
        tva, tvb = med(a["tv_per_s"]), med(b["tv_per_s"])
        ea, eb = med(a["e_T_all"]), med(b["e_T_all"])
        tv_ratio = tvb / tva if tva > 0 else math.inf
        e_ratio = ea / eb if eb > 0 else math.inf
        ok = all(x.get("statuses", [x.get("status")]) == ["ok"] for x in (a, b))
        tvs = ratio(b, a, "tv_steady_per_s")
        rows.append({"task": "sec10-tracking", "law": hosm, "sign_law": sign, "estimator": "exact",
                     "sigma": 0.0, "tv_ratio": tv_ratio, "eT_ratio": e_ratio,
                     "holds": bool(ok and tv_ratio >= TV_FACTOR and e_ratio <= ACCURACY_FACTOR),
                     "tv_steady_ratio": tvs,
                     "holds_steady": bool(ok and tvs >= TV_FACTOR and e_ratio <= ACCURACY_FACTOR)})
    for key, s in twin.items():
        scen, law, est, sigma = key.split("|")
        if law.startswith("smc-"):
            continue
        b = twin.get(f"{scen}|{sign_law(law)}|{est}|{sigma}")
        if b is None:
            continue
        tv_ratio = b["tv_per_s"][0] / s["tv_per_s"][0] if s["tv_per_s"][0] > 0 else math.inf
        e_ratio = s["e_T"][0] / b["e_T"][0] if b["e_T"][0] > 0 else math.inf
        ok = s["statuses"] == b["statuses"] == ["ok"]
        tvs = ratio(b, s, "tv_steady_per_s")
        rows.append({"task": "twin-" + scen.split("-", 1)[1], "law": law,
                     "sign_law": sign_law(law),
                     "estimator": est, "sigma": float(sigma), "tv_ratio": tv_ratio,
                     "eT_ratio": e_ratio,
                     "holds": bool(ok and tv_ratio >= TV_FACTOR and e_ratio <= ACCURACY_FACTOR),
                     "tv_steady_ratio": tvs,
                     "holds_steady": bool(ok and tvs >= TV_FACTOR and e_ratio <= ACCURACY_FACTOR)})
    return rows


def robustness_rows(results) -> list[dict]:
    """Max ``||e||`` under each Sec. 10.3 error against the law's error-free run (x3 rule),
    member by member of the ensemble (``q(0)`` perturbations, as the Sec. 10 runs).

    Parameters
    ----------
    results : list of dict
        ``_paper_job`` outputs: ``law``, ``case``, ``member`` (0 when absent), ``status``,
        ``max_error_norm``; the ``case == 'ideal'`` runs are the error-free ones.

    Returns
    -------
    list of dict
        One row per law and error case, each value a list over the members that have both
        runs (in member order): ``members``, ``max_error_norm``, ``ideal``, ``ratio``,
        ``status`` and ``holds`` (both runs ok and ratio <= 3).
    """
    ideal = {(r["law"], r.get("member", 0)): r for r in results if r["case"] == "ideal"}
    groups: dict = {}
    for r in results:
        key = (r["law"], r.get("member", 0))
        if r["case"] == "ideal" or key not in ideal:
            continue
        groups.setdefault((r["law"], r["case"]), []).append((r.get("member", 0), r))
    rows = []
    for (law, case), members in groups.items():
        row = {"law": law, "case": case, "members": [], "max_error_norm": [], "ideal": [],
               "ratio": [], "status": [], "holds": []}
        for k, r in sorted(members, key=lambda x: x[0]):
            i = ideal[(law, k)]
            ratio = (r["max_error_norm"] / i["max_error_norm"] if i["max_error_norm"] > 0
                     else math.inf)
            row["members"].append(k)
            row["max_error_norm"].append(r["max_error_norm"])
            row["ideal"].append(i["max_error_norm"])
            row["ratio"].append(ratio)
            row["status"].append(r["status"])
            row["holds"].append(bool(r["status"] == i["status"] == "ok" and ratio <= 3.0))
        rows.append(row)
    return rows


def _map(fn, jobs, workers, log, label):
    if workers > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            out = list(pool.map(fn, jobs, chunksize=max(1, len(jobs) // (8 * workers))))
        if log:
            log(f"beyond: {label}: {len(jobs)} runs done")
        return out
    out = []
    for i, j in enumerate(jobs):
        out.append(fn(j))
        if log and (i + 1) % 20 == 0:
            log(f"beyond: {label} {i + 1}/{len(jobs)}")
    return out


def beyond_study(out, quick: bool = False, seeds: int | None = None,
                 workers: int | None = None, noise=NOISE_PX, log=None, robustness: bool = True,
                 twin_scenarios=TWIN_SCENARIOS) -> dict:
    """Run the study and write ``out/beyond.json`` (see the module notes).

    Parameters
    ----------
    out : str or Path
        Output directory (created); ``beyond.json`` is written there atomically.
    quick : bool
        Shortened runs (:data:`QUICK`: Sec. 10 1.5 s, no Sec. 9; the tracking twin only,
        15 s, sigma in {0, 0.25} px, the estimators ``backward-euler`` and ``model``; the J+
        pairs only), for CI.
    seeds : int, optional
        Members of each ensemble: noise seeds ``0..seeds-1`` of the twin with sigma > 0, and
        ``q(0)`` perturbations of the Sec. 10 runs (>= 1; default
        :data:`smcvs.study.claims.ENSEMBLE`, or ``QUICK_ENSEMBLE`` with ``quick``).
    workers : int, optional
        Parallel processes (default one a core).
    noise : sequence of float
        Centroid noise levels (px, >= 0).
    log : callable, optional
        ``log(message)`` for progress.
    robustness : bool
        Also run the Sec. 10.3 robustness check of the higher-order laws (default True).
    twin_scenarios : sequence of str
        Twin scenarios to run (default :data:`TWIN_SCENARIOS`).

    Returns
    -------
    dict
        ``sec10`` (law -> ensemble summary), ``sec9`` (law -> metrics), ``twin``
        (:func:`twin_key` -> ``[median, min, max]`` per metric and ``values`` member by
        member), ``robustness`` (:func:`robustness_rows`), ``must_hold``
        (:func:`must_hold_rows`), ``held_out`` (the configuration of
        :func:`best_configuration` run again at 0.25 px on the fresh noise seeds
        ``seeds..(1 + HELD_OUT_FACTOR) seeds - 1``: ``configuration``, ``seeds``, ``twin``;
        None with ``quick``),
        the conditions and the wall time.

    Raises
    ------
    smcvs.errors.ParameterError
        For ``seeds`` or ``workers`` < 1, a negative noise level or an unknown scenario.
    """
    from .._validate import positive
    from ..errors import ParameterError
    from .claims import ENSEMBLE, QUICK_ENSEMBLE
    if seeds is None:
        seeds = QUICK_ENSEMBLE if quick else ENSEMBLE
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ParameterError("seeds", seeds, "must be an integer >= 1")
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError("workers", workers, "must be an integer >= 1")
    noise = tuple(float(x) if x == 0 else positive("noise", x) for x in noise)
    for scen in twin_scenarios:
        if scen not in TWIN_SCENARIOS:
            raise ParameterError("twin_scenarios", scen, f"must be in {TWIN_SCENARIOS}")
    ests = ESTIMATOR_NAMES
    pairs = SEC10_PAIRS
    d10 = d9 = dtw = None
    if quick:
        noise = tuple(x for x in noise if x in QUICK["noise"])
        ests = QUICK["estimators"]
        pairs = tuple(p for p in SEC10_PAIRS if p[0].rsplit("-", 1)[1] in QUICK["inverses"])
        d10, dtw = QUICK["sec10"], QUICK["twin"]
        twin_scenarios = tuple(x for x in twin_scenarios if x in QUICK["twin_scenarios"])
    t0 = time.perf_counter()
    laws10 = sorted({x for pair in pairs for x in pair})
    hosm_laws = [p[0] for p in pairs]
    from .robustness import CASES
    jobs = [{"kind": "sec10", "task": "tracking", "law": law, "member": k, "duration": d10,
             "case": "ideal", "errors": {}} for law in laws10 for k in range(seeds)]
    if not quick:
        jobs += [{"kind": "sec9", "task": "positioning", "law": law, "member": 0,
                  "duration": d9, "case": "ideal", "errors": {}} for law in laws10]
    if robustness:
        jobs += [{"kind": "robust", "task": "tracking", "law": law, "member": k,
                  "duration": d10, "case": case, "errors": errs}
                 for law in hosm_laws for case, errs in CASES.items() if case != "ideal"
                 for k in range(seeds)]
    jobs_tw = [{"scenario": scen, "law": law, "estimator": est, "sigma": s, "seed": seed,
                "duration": dtw, "jacobian": jac}
               for scen in twin_scenarios for jac in (False, True) for s in noise
               if not jac or (scen == "experiment-tracking" and s in JACOBIAN_NOISE)
               for law in TWIN_LAWS for est in ests
               for seed in (range(1) if s == 0.0 else range(seeds))]
    # the slowest first (reference-loop HOSM runs), so that the pool's tail is short
    order = sorted(range(len(jobs)), key=lambda i: jobs[i]["law"].startswith("smc"))
    done = _map(_paper_job, [jobs[i] for i in order], workers, log, "Secs. 9-10")
    r_paper = [None] * len(jobs)
    for i, r in zip(order, done):
        r_paper[i] = r
    # a run that stands for another configuration's runs once and is reported under both
    own = [j for j in jobs_tw if _stands_for(j["law"], j["estimator"], ests) == j["estimator"]]
    ran = {_job_id(j): r for j, r in zip(own, _map(_twin_job, own, workers, log, "twin"))}
    rtw = [{**ran[_job_id({**j, "estimator": _stands_for(j["law"], j["estimator"], ests)})],
            "estimator": j["estimator"]} for j in jobs_tw]
    keys10 = ("e_T", "e_R", "e_T_all", "e_R_all", "tv_per_s", "tv_steady_per_s",
              "reaching_time", "max_error_norm")
    g10: dict = {}
    for r in r_paper:
        if r["kind"] == "sec10":
            g10.setdefault(r["law"], []).append(r)
    sec10 = {law: _summarise(v, keys10) for law, v in g10.items()}
    sec9 = {r["law"]: {k: r[k] for k in (*keys10, "status")} for r in r_paper
            if r["kind"] == "sec9"}
    robust = robustness_rows(
        [{**r, "case": "ideal"} for r in r_paper if r["kind"] == "sec10"
         and r["law"] in hosm_laws] + [r for r in r_paper if r["kind"] == "robust"])
    groups: dict = {}
    for r in rtw:
        groups.setdefault(twin_key(r["scenario"], r["law"], r["estimator"], r["sigma"],
                                   r["jacobian"]), []).append(r)
    keys = ("e_T", "e_R", "e_Ti", "e_Ri", "e_T_all", "e_R_all", "e_Ti_all", "e_Ri_all",
            "e_T_meas", "e_R_meas", "e_Ti_meas", "e_Ri_meas", "tv_per_s", "tv_steady_per_s",
            "reaching_time",
            "tilt_noise", "pose_rotation_std")
    twin = {k: _summarise(v, keys) for k, v in groups.items()}
    held_out = None
    if not quick and set(TWIN_SCENARIOS) <= set(twin_scenarios) and PAPER_NOISE in noise:
        # the configuration chosen on seeds 0..seeds-1, run again on fresh seeds
        best = best_configuration(twin, TWIN_LAWS, ests)
        jobs_ho = [{"scenario": scen, "law": best[0], "estimator": best[1],
                    "sigma": PAPER_NOISE, "seed": seed, "duration": dtw, "jacobian": jac}
                   for scen, jac in ((TWIN_SCENARIOS[0], False), (TWIN_SCENARIOS[0], True),
                                     (TWIN_SCENARIOS[1], False))
                   for seed in range(seeds, (1 + HELD_OUT_FACTOR) * seeds)]
        ho: dict = {}
        for r in _map(_twin_job, jobs_ho, workers, log, "held-out seeds"):
            ho.setdefault(twin_key(r["scenario"], r["law"], r["estimator"], r["sigma"],
                                   r["jacobian"]), []).append(r)
        held_out = {"configuration": list(best),
                    "seeds": list(range(seeds, (1 + HELD_OUT_FACTOR) * seeds)),
                    "twin": {k: _summarise(v, keys) for k, v in ho.items()}}
    result = {
        "what": "issue 16: higher-order sliding modes and derivative estimators vs the sign law",
        "quick": quick, "seeds": seeds, "noise_px": list(noise), "estimators": list(ests),
        "twin_laws": list(TWIN_LAWS), "pairs": [list(p) for p in pairs],
        "twin_scenarios": list(twin_scenarios), "jacobian_noise_px": list(JACOBIAN_NOISE),
        "conditions": {"sec10": "tracking scenario (Sec. 10.1), exact measurements, "
                                f"{seeds} runs with q(0) perturbed at the 1e-9 rad level"
                                + (f", {d10:g} s" if d10 else ", 15 s"),
                       "sec9": "positioning scenario (Sec. 9.1), nominal run, 30 s"
                               if not quick else "not run (--quick)",
                       "twin": ", ".join(twin_scenarios) + " (Sec. 11.1), exact dot projections"
                               " + Gaussian centroid noise, IPPE + LM pose, noise seeds "
                               f"0-{seeds - 1}" + (f", {dtw:g} s" if dtw else ", 60 s"),
                       "steady_from_s": STEADY_FROM,
                       "summary": "[median, min, max] over the members"},
        "sec10": sec10, "sec9": sec9, "twin": twin,
        "must_hold": must_hold_rows(sec10, {k: v for k, v in twin.items()
                                            if "+jacobian" not in k}),
        "robustness": robust,
        "held_out": held_out,
        "wall_time": time.perf_counter() - t0,
    }
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "beyond.json", result)
    return result
