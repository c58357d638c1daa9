"""Beyond the paper: higher-order sliding modes and derivative estimators against the sign law.

``beyond_study(out, quick=False)`` measures, for each law x estimator,

* on the **Sec. 10 tracking task** (reference loop, exact measurements: the estimator plays no
  part there), the paper's sign laws ``smc-vel-*``, ``smc-acc-*`` against the higher-order laws
  of :mod:`smcvs.control.hosm` of the same command order (``sta-vel-*``; ``sta-acc-*``,
  ``qc2-acc-*``), with ``J^+`` and ``J^T``;
* on the **Sec. 11 twin** (``experiment-tracking`` and ``experiment-positioning``,
  :data:`TWIN_SCENARIOS`; the multi-rate loop at the paper's camera
  and rates, exact dot projections plus i.i.d. Gaussian centroid noise of sigma px, the pose by
  IPPE + LM), the acceleration laws ``smc-acc-pinv`` (the paper's), ``sta-acc-pinv`` and
  ``qc2-acc-pinv`` x the estimators ``backward-euler`` (the paper's, IIR pole 0.4), ``levant``,
  ``kalman``, ``model`` (:mod:`smcvs.control.estimators`), for sigma in ``NOISE_PX``, over
  ``seeds`` noise seeds (one run for sigma = 0, which is deterministic);

the metrics of one run (:func:`run_metrics`):

* ``e_T``, ``e_R``: the largest ``||e_t||`` (m) and ``||e_theta||`` (rad) of the **true** error
  (from the simulated state; the twin's ``e_true``) over the steady window ``t >= t_steady``
  (:data:`STEADY_FROM`: 10 s on the tracking twin, after its reaching phase; the last 5 s of
  the positioning twin, whose error decays with ``Ka`` = 10 s, as
  :data:`smcvs.study.experiment.STEADY_WINDOW`; 2 s on Sec. 10, whose runs start on the
  surface), and the same over the whole run (``e_T_all``, ``e_R_all``); on the
  twin also the measured (filtered) error's ``e_T_meas``, ``e_R_meas``;
* ``tv_per_s``: the command's total variation per second, ``sum_k ||u_k - u_{k-1}||_1 / T``
  (the chattering measure; rad/s^2 per s for an acceleration command);
* ``reaching_time``: the first time after which the true ``||e||`` stays below
  ``1.2 x`` its steady-window maximum (s).

and, on the Sec. 10 task, the robustness of every higher-order law (:func:`robustness_rows`):
its max ``||e||`` under each modelling error of Sec. 10.3 alone at the paper's magnitudes
(:data:`smcvs.study.robustness.CASES`) against its error-free run, the issue-16 must-hold
"within x3".

An ensemble is summarised per metric as ``[median, min, max]`` over the seeds. The issue-16
must-hold "a higher-order law reduces the command's total variation at least tenfold against
the paper's sign law of the same order at equal or better accuracy (max e_T within 1.5x)" is
checked for every pair, estimator and noise (:func:`must_hold_rows`), with the numbers; nothing
is tuned toward it. The result is ``out/beyond.json`` (written atomically).

Not yet wired into ``smcvs reproduce`` (the lead wires it).
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from .._io import write_json

__all__ = ["beyond_study", "run_metrics", "must_hold_rows", "robustness_rows", "NOISE_PX",
           "TWIN_SCENARIOS", "TWIN_LAWS",
           "SEC10_PAIRS", "ESTIMATOR_NAMES", "STEADY_FROM"]

#: The twin's scenarios (Sec. 11.1 ix tracking, viii positioning).
TWIN_SCENARIOS = ("experiment-tracking", "experiment-positioning")
#: Centroid noise levels of the twin (px).
NOISE_PX = (0.0, 0.25, 0.5)
#: The twin's laws: the paper's acceleration SMC and the higher-order laws of the same order.
TWIN_LAWS = ("smc-acc-pinv", "sta-acc-pinv", "qc2-acc-pinv")
#: The estimators compared on the twin.
ESTIMATOR_NAMES = ("backward-euler", "levant", "kalman", "model")
#: (higher-order law, the paper's sign law of the same command order) on the Sec. 10 task.
SEC10_PAIRS = (("sta-vel-pinv", "smc-vel-pinv"), ("sta-vel-transpose", "smc-vel-transpose"),
               ("sta-acc-pinv", "smc-acc-pinv"), ("sta-acc-transpose", "smc-acc-transpose"),
               ("qc2-acc-pinv", "smc-acc-pinv"), ("qc2-acc-transpose", "smc-acc-transpose"))
#: Start of the steady window (s) by task; a negative value counts from the run's end.
STEADY_FROM = {"experiment-tracking": 10.0, "experiment-positioning": -5.0, "sec10": 2.0}
#: The must-hold's factors.
TV_FACTOR, ACCURACY_FACTOR = 10.0, 1.5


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
        ``e_T``, ``e_R``, ``e_T_all``, ``e_R_all``, ``tv_per_s``, ``reaching_time`` (and
        ``e_T_meas``, ``e_R_meas`` with ``e_meas``).
    """
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        return {k: math.nan for k in ("e_T", "e_R", "e_T_all", "e_R_all", "tv_per_s",
                                      "reaching_time")}
    if steady_from < 0:
        steady_from = t[-1] + steady_from
    start = steady_from if t[0] < steady_from < t[-1] else 0.5 * (t[0] + t[-1])
    sel = t >= start
    eT, eR = np.linalg.norm(e_true[:, :3], axis=1), np.linalg.norm(e_true[:, 3:], axis=1)
    en = np.linalg.norm(e_true, axis=1)
    tv = float(np.abs(np.diff(command, axis=0)).sum() / (t[-1] - t[0]))
    level = 1.2 * en[sel].max()
    above = np.flatnonzero(en > level)
    reach = float(t[0] if not above.size else t[min(above[-1] + 1, len(t) - 1)])
    out = {"e_T": float(eT[sel].max()), "e_R": float(eR[sel].max()),
           "e_T_all": float(eT.max()), "e_R_all": float(eR.max()), "tv_per_s": tv,
           "reaching_time": reach}
    if e_meas is not None:
        out["e_T_meas"] = float(np.linalg.norm(e_meas[sel, :3], axis=1).max())
        out["e_R_meas"] = float(np.linalg.norm(e_meas[sel, 3:], axis=1).max())
    return out


def _sec10_job(job) -> dict:
    from ..scenarios.paper import get_scenario, scenario_from_dict
    from .runner import run
    over = {} if job["duration"] is None else {"duration": job["duration"]}
    sc = scenario_from_dict(get_scenario("tracking"), over)
    summary, res = run(sc, job["law"])
    m = run_metrics(res.t, res.e, res.command, STEADY_FROM["sec10"])
    return {**job, **m, "status": summary["status"], "engine": summary["engine"]}


def _twin_job(job) -> dict:
    from .experiment import run_experiment
    over = {"vision": "exact", "centroid_noise": job["sigma"], "seed": job["seed"],
            "derivative": job["estimator"]}
    if job["duration"] is not None:
        over["duration"] = job["duration"]
    summary, res = run_experiment(job["scenario"], job["law"], overrides=over)
    m = run_metrics(res.t, res.extra["e_true"], res.command, STEADY_FROM[job["scenario"]], res.e)
    return {**job, **m, "status": summary["status"],
            "pose_rotation_noise": summary["pose_estimation_error"]["rotation_std"]}


def _summarise(rows, keys) -> dict:
    out = {}
    for k in keys:
        v = np.array([r[k] for r in rows], dtype=float)
        out[k] = [float(np.median(v)), float(v.min()), float(v.max())]
    out["seeds"] = len(rows)
    out["statuses"] = sorted({r["status"] for r in rows})
    return out


def must_hold_rows(sec10: dict, twin: dict) -> list[dict]:
    """The must-hold, judged per pair, estimator and noise, with its numbers.

    Parameters
    ----------
    sec10 : dict
        ``{law: metrics}`` of the Sec. 10 runs.
    twin : dict
        ``{"scenario|law|estimator|sigma": summary}`` of the twin ensembles.

    Returns
    -------
    list of dict
        One row per comparison: ``task``, ``law``, ``sign_law``, ``estimator``, ``sigma``,
        ``tv_ratio`` (sign law's TV over the law's), ``eT_ratio`` (law's e_T over the sign
        law's; medians on the twin), ``holds``.
    """
    rows = []
    for hosm, sign in SEC10_PAIRS:
        a, b = sec10.get(hosm), sec10.get(sign)
        if a is None or b is None:
            continue
        tv_ratio = b["tv_per_s"] / a["tv_per_s"] if a["tv_per_s"] > 0 else math.inf
        e_ratio = a["e_T_all"] / b["e_T_all"] if b["e_T_all"] > 0 else math.inf
        rows.append({"task": "sec10-tracking", "law": hosm, "sign_law": sign, "estimator": "exact",
                     "sigma": 0.0, "tv_ratio": tv_ratio, "eT_ratio": e_ratio,
                     "holds": bool(a["status"] == b["status"] == "ok" and tv_ratio >= TV_FACTOR
                                   and e_ratio <= ACCURACY_FACTOR)})
    for key, s in twin.items():
        scen, law, est, sigma = key.split("|")
        if law == "smc-acc-pinv":
            continue
        b = twin.get(f"{scen}|smc-acc-pinv|{est}|{sigma}")
        if b is None:
            continue
        tv_ratio = b["tv_per_s"][0] / s["tv_per_s"][0] if s["tv_per_s"][0] > 0 else math.inf
        e_ratio = s["e_T"][0] / b["e_T"][0] if b["e_T"][0] > 0 else math.inf
        rows.append({"task": "twin-" + scen.split("-", 1)[1], "law": law,
                     "sign_law": "smc-acc-pinv",
                     "estimator": est, "sigma": float(sigma), "tv_ratio": tv_ratio,
                     "eT_ratio": e_ratio,
                     "holds": bool(s["statuses"] == b["statuses"] == ["ok"]
                                   and tv_ratio >= TV_FACTOR and e_ratio <= ACCURACY_FACTOR)})
    return rows


def _robust_job(job) -> dict:
    from ..scenarios.paper import get_scenario, scenario_from_dict
    from ..sim.model_errors import ModelErrors
    from .runner import run
    over = {} if job["duration"] is None else {"duration": job["duration"]}
    sc = scenario_from_dict(get_scenario("tracking"), over)
    summary, _ = run(sc, job["law"], errors=ModelErrors.from_mapping(job["errors"]))
    return {**job, "status": summary["status"], "max_error_norm": summary["max_error_norm"]}


def robustness_rows(results) -> list[dict]:
    """Max ``||e||`` under each Sec. 10.3 error against the law's error-free run (x3 rule).

    Parameters
    ----------
    results : list of dict
        ``_robust_job`` outputs: ``law``, ``case``, ``status``, ``max_error_norm``.

    Returns
    -------
    list of dict
        One row per law and error case: ``law``, ``case``, ``max_error_norm``, ``ideal``,
        ``ratio`` and ``holds`` (status ok and ratio <= 3).
    """
    ideal = {r["law"]: r for r in results if r["case"] == "ideal"}
    rows = []
    for r in results:
        if r["case"] == "ideal" or r["law"] not in ideal:
            continue
        i = ideal[r["law"]]
        ratio = r["max_error_norm"] / i["max_error_norm"] if i["max_error_norm"] > 0 else math.inf
        rows.append({"law": r["law"], "case": r["case"], "max_error_norm": r["max_error_norm"],
                     "ideal": i["max_error_norm"], "ratio": ratio,
                     "holds": bool(r["status"] == i["status"] == "ok" and ratio <= 3.0)})
    return rows


def beyond_study(out, quick: bool = False, seeds: int = 8, workers: int = 1,
                 noise=NOISE_PX, log=None, robustness: bool = True,
                 twin_scenarios=TWIN_SCENARIOS) -> dict:
    """Run the study and write ``out/beyond.json`` (see the module notes).

    Parameters
    ----------
    out : str or Path
        Output directory (created); ``beyond.json`` is written there atomically.
    quick : bool
        Shortened runs (Sec. 10: 3 s; twin: 20 s, 2 seeds, sigma <= 0.25 px), for CI.
    seeds : int
        Noise seeds per twin ensemble with sigma > 0 (>= 1; default 8).
    workers : int
        Parallel processes (default 1: the machine is shared).
    noise : sequence of float
        Centroid noise levels (px).
    log : callable, optional
        ``log(message)`` for progress.
    robustness : bool
        Also run the Sec. 10.3 robustness check of the higher-order laws (default True).
    twin_scenarios : sequence of str
        Twin scenarios to run (default :data:`TWIN_SCENARIOS`).

    Returns
    -------
    dict
        ``sec10`` (law -> metrics), ``twin`` ("scenario|law|estimator|sigma" ->
        ``[median, min, max]``
        per metric), ``must_hold`` (:func:`must_hold_rows`), ``holds_somewhere`` and the
        conditions.
    """
    from .._validate import positive
    from ..errors import ParameterError
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ParameterError("seeds", seeds, "must be an integer >= 1")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError("workers", workers, "must be an integer >= 1")
    noise = tuple(float(x) if x == 0 else positive("noise", x) for x in noise)
    if quick:
        seeds, noise = min(seeds, 2), tuple(x for x in noise if x <= 0.25)
    d10, dtw = (3.0, 20.0) if quick else (None, None)
    t0 = time.perf_counter()
    laws10 = sorted({x for pair in SEC10_PAIRS for x in pair})
    jobs10 = [{"law": law, "duration": d10} for law in laws10]
    from .robustness import CASES
    hosm_laws = [p[0] for p in SEC10_PAIRS]
    jobs_rb = [{"law": law, "case": case, "errors": errs, "duration": d10}
               for law in hosm_laws for case, errs in CASES.items()] if robustness else []
    for scen in twin_scenarios:
        if scen not in TWIN_SCENARIOS:
            raise ParameterError("twin_scenarios", scen, f"must be in {TWIN_SCENARIOS}")
    jobs_tw = [{"scenario": scen, "law": law, "estimator": est, "sigma": s, "seed": seed,
                "duration": dtw}
               for scen in twin_scenarios for s in noise for law in TWIN_LAWS
               for est in ESTIMATOR_NAMES
               for seed in (range(1) if s == 0.0 else range(seeds))]
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            r10 = list(pool.map(_sec10_job, jobs10))
            rtw = list(pool.map(_twin_job, jobs_tw, chunksize=4))
            rrb = list(pool.map(_robust_job, jobs_rb))
    else:
        r10 = []
        for j in jobs10:
            r10.append(_sec10_job(j))
            if log:
                log(f"sec10 {j['law']}: done")
        rtw = []
        for i, j in enumerate(jobs_tw):
            rtw.append(_twin_job(j))
            if log and i % 10 == 0:
                log(f"twin {i + 1}/{len(jobs_tw)}")
        rrb = []
        for i, j in enumerate(jobs_rb):
            rrb.append(_robust_job(j))
            if log and i % 10 == 0:
                log(f"robustness {i + 1}/{len(jobs_rb)}")
    sec10 = {r["law"]: r for r in r10}
    groups: dict = {}
    for r in rtw:
        groups.setdefault(f"{r['scenario']}|{r['law']}|{r['estimator']}|{r['sigma']:g}",
                          []).append(r)
    keys = ("e_T", "e_R", "e_T_all", "e_R_all", "e_T_meas", "e_R_meas", "tv_per_s",
            "reaching_time", "pose_rotation_noise")
    twin = {k: _summarise(v, keys) for k, v in groups.items()}
    rows = must_hold_rows(sec10, twin)
    robust = robustness_rows(rrb)
    result = {
        "what": "issue 16: higher-order sliding modes and derivative estimators vs the sign law",
        "quick": quick, "seeds": seeds, "noise_px": list(noise),
        "conditions": {"sec10": "tracking scenario (Sec. 10.1), reference loop, exact "
                                "measurements" + (f", {d10} s" if d10 else ""),
                       "twin": ", ".join(twin_scenarios) + " (Sec. 11.1), exact dot projections + "
                               "Gaussian centroid noise, IPPE + LM pose" +
                               (f", {dtw} s" if dtw else ", 60 s"),
                       "steady_from_s": STEADY_FROM,
                       "summary": "[median, min, max] over the seeds"},
        "sec10": sec10, "twin": twin, "must_hold": rows,
        "must_hold_statement": "a higher-order law reduces the command's total variation at "
                               f"least {TV_FACTOR:g}x against the paper's sign law of the same "
                               f"order at equal or better accuracy (max e_T within "
                               f"{ACCURACY_FACTOR:g}x)",
        "robustness": robust,
        "robustness_holds": {law: all(r["holds"] for r in robust if r["law"] == law)
                             for law in hosm_laws} if robust else {},
        "holds_somewhere": {task: any(r["holds"] for r in rows if r["task"] == task)
                            for task in ("sec10-tracking", "twin-tracking",
                                         "twin-positioning")},
        "wall_time": time.perf_counter() - t0,
    }
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "beyond.json", result)
    return result
