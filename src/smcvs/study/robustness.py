"""The robustness study of Sec. 10.3: Figs. 10-12 and their claims.

Tracking task, the six controllers of the comparison, each modelling error alone at the
paper's magnitudes (Figs. 10-11), the printed and the gain reading of the low-level error
(DESIGN.md sec. 4), and every error combined at Ts = 1 ms and 0.1 ms (Fig. 12). The claims are
judged on our numbers; nothing is tuned toward the paper.
"""

from __future__ import annotations

import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from ..scenarios.paper import get_scenario, scenario_from_dict
from ..sim.model_errors import ModelErrors
from .reproduce import COMPARISON, _claim
from .runner import load_signals, run

__all__ = ["CASES", "COMBINED", "robustness_study"]

#: Figs. 10-11 (a)-(f): the ideal case and each error alone at the paper's magnitudes.
CASES = {
    "ideal": {},
    "low-level": {"low-level": 0.2},
    "target-motion": {"target-motion": 0.4},
    "camera": {"camera-translation": 0.05, "camera-rotation": 0.35},
    "dh": {"dh": 0.2},
    "joint": {"joint": 0.175},
    "low-level-gain": {"low-level-gain": 0.2},  # the alternative reading of eq. 59
}
#: Fig. 12: every error combined.
COMBINED = {"low-level": 0.2, "target-motion": 0.2, "camera-translation": 0.02,
            "camera-rotation": 0.2, "dh": 0.1, "joint": 0.1}
QUICK_DURATION = 3.0


def _one(job):
    scenario, controller, errors, out = job
    summary, _ = run(scenario, controller, out=out, errors=ModelErrors.from_mapping(errors))
    return {k: v for k, v in summary.items() if k != "parameters"}


def _jobs(out: Path, quick: bool):
    base = get_scenario("tracking")
    if quick:
        base = scenario_from_dict(base, {"duration": QUICK_DURATION})
    jobs = []
    for case, errors in CASES.items():
        for c in COMPARISON:
            jobs.append((("single", case, c), (base, c, errors, out / "robustness" / case / c)))
    for ts in (1e-3, 1e-4):
        sc = scenario_from_dict(base, {"ts": ts})
        for c in COMPARISON:
            jobs.append((("combined", ts, c), (sc, c, COMBINED, out / "robustness" / f"combined-ts{ts:g}" / c)))
    return jobs


def _ratio(a, b):
    return a / b if b > 0 else math.inf


def claims(S: dict, C: dict) -> list:
    """Claim rows of Sec. 10.3 from the single-error summaries ``S[case][controller]`` and the
    combined ones ``C[ts][controller]``."""
    rows = []
    err_cases = ("low-level", "target-motion", "camera", "dh", "joint")
    me = lambda case, c: S[case][c]["max_error_norm"] if S[case][c]["status"] == "ok" else math.inf
    for c in ("continuous-vel", "continuous-acc"):
        r = {k: _ratio(me(k, c), me("ideal", c)) for k in err_cases}
        rows.append(_claim(
            f"10.3-continuous-orders-{c}", "10.3 / Figs. 10-11",
            "the equivalent continuous control has very small tracking errors in the ideal case, "
            "but this value dramatically increases (around three orders of magnitude) in the "
            "presence of modeling errors",
            f"{c}: ideal max||e|| {me('ideal', c):.2e}; ratio with error: "
            + ", ".join(f"{k} {v:.3g}" for k, v in r.items()),
            all(v >= 100 for v in r.values()),
            "criterion: every error raises max||e|| by >= 2 orders; 'around three' means "
            "ratios near 1000"))
    for c in ("smc-acc-pinv", "smc-jerk-pinv"):
        r = {k: _ratio(me(k, c), me("ideal", c)) for k in err_cases}
        rows.append(_claim(
            f"10.3-smc-pinv-same-{c}", "10.3 / Figs. 10-11",
            "the tracking error for the SMC using J+ approximately remains the same regardless "
            "the considered modeling errors",
            f"{c}: ideal {me('ideal', c):.2e}; ratio with error: "
            + ", ".join(f"{k} {v:.3g}" for k, v in r.items()),
            all(r[k] <= 3 for k in ("target-motion", "camera", "dh", "joint")),
            "criterion: within 3x for the target-motion, camera, DH and joint errors; the "
            "low-level error is reported as it comes out"))
    for c, cont in (("smc-acc-transpose", "continuous-vel"), ("smc-jerk-transpose", "continuous-acc")):
        r = {k: _ratio(me(k, c), me("ideal", c)) for k in err_cases}
        rc = {k: _ratio(me(k, cont), me("ideal", cont)) for k in err_cases}
        rows.append(_claim(
            f"10.3-transpose-{c}", "10.3 / Figs. 10-11",
            "with J^T the tracking error may be larger, but this increment is significantly lower "
            "(up to one order of magnitude) than the one experienced by the continuous equivalent",
            f"{c}: ratio with error " + ", ".join(f"{k} {v:.3g}" for k, v in r.items())
            + f" (continuous: " + ", ".join(f"{k} {v:.3g}" for k, v in rc.items()) + ")",
            all(r[k] <= 10 and r[k] < rc[k] for k in err_cases),
            "criterion: every ratio <= 10 and below the continuous law's"))
    for c in COMPARISON:
        a, b = S["low-level"][c], S["low-level-gain"][c]
        rows.append(_claim(
            f"10.3-low-level-readings-{c}", "10.3 eq. 59",
            "low-level controller error c_e = 20 % (eq. 59: c_e p o |q''|; alternative: c_e p o q'')",
            f"{c}: printed reading max||e|| {a['max_error_norm']:.3e} ({a['status']}), "
            f"gain reading {b['max_error_norm']:.3e} ({b['status']})", None,
            "both readings reported (DESIGN.md sec. 4)"))
    ms = lambda ts, c: C[ts][c]["max_error_norm"] if C[ts][c]["status"] == "ok" else math.inf
    for c in ("smc-jerk-pinv", "smc-jerk-transpose", "smc-acc-pinv", "smc-acc-transpose"):
        r = _ratio(ms(1e-3, c), ms(1e-4, c))
        rows.append(_claim(
            f"10.3-ts-smc-{c}", "10.3 / Fig. 12",
            "with every error combined, reducing Ts one order of magnitude reduces the SMC "
            "tracking error around one order of magnitude",
            f"{c}: max||e|| at 1 ms {ms(1e-3, c):.3e}, at 0.1 ms {ms(1e-4, c):.3e} (ratio {r:.3g})",
            r >= 5 if c == "smc-jerk-pinv" else None,
            "criterion (jerk J+): >= 5x; the others reported"))
    for c in ("continuous-acc", "continuous-vel"):
        r = _ratio(ms(1e-3, c), ms(1e-4, c))
        rows.append(_claim(
            f"10.3-ts-continuous-{c}", "10.3 / Fig. 12",
            "... whereas that value for the continuous equivalent basically remains the same",
            f"{c}: max||e|| at 1 ms {ms(1e-3, c):.3e}, at 0.1 ms {ms(1e-4, c):.3e} (ratio {r:.3g})",
            0.5 <= r <= 2.0, "criterion: within 2x"))
    return rows


def figures(out: Path):
    from ..plots.figures import error_norm_panels
    base = out / "robustness"
    names = {"continuous": "continuous (solid)", "pinv": "J+ (dashed)", "transpose": "J^T (dotted)"}
    for num, trio in (("10", ("continuous-vel", "smc-acc-pinv", "smc-acc-transpose")),
                      ("11", ("continuous-acc", "smc-jerk-pinv", "smc-jerk-transpose"))):
        panels = {}
        for case in ("ideal", "low-level", "target-motion", "camera", "dh", "joint"):
            panels[case] = {c: _norm(base / case / c) for c in trio}
        error_norm_panels(panels, f"Fig. {num} - tracking, ||e|| under modelling errors",
                          out / "figures" / f"fig{num}_robustness.png")
    panels = {}
    for ts in (1e-3, 1e-4):
        for trio_name, trio in (("jerk", ("continuous-acc", "smc-jerk-pinv", "smc-jerk-transpose")),
                                ("acc", ("continuous-vel", "smc-acc-pinv", "smc-acc-transpose"))):
            panels[f"{trio_name}, all errors, Ts = {ts * 1e3:g} ms"] = {
                c: _norm(base / f"combined-ts{ts:g}" / c) for c in trio}
    error_norm_panels(panels, "Fig. 12 - all errors combined: effect of the sampling time",
                      out / "figures" / "fig12_sampling_time.png")


def _norm(path):
    sig = load_signals(path)
    return sig["t"], np.linalg.norm(sig["e"], axis=1)


def robustness_study(out, quick: bool = False, workers: int | None = None, log=print) -> dict:
    """Run the Sec. 10.3 study into ``out``; return ``{"claims", "single", "combined"}``.

    Runs the tracking task with every controller of
    :data:`smcvs.study.reproduce.COMPARISON` under each case of :data:`CASES` (Figs. 10-11)
    and under :data:`COMBINED` at Ts = 1 ms and 0.1 ms (Fig. 12), into
    ``out/robustness/<case>/<controller>/`` and ``out/robustness/combined-ts<Ts>/<controller>/``,
    and draws ``out/figures/fig10_robustness.png``, ``fig11_robustness.png`` and
    ``fig12_sampling_time.png``.

    Parameters
    ----------
    out : str or Path
        The reproduction's output directory.
    quick : bool
        Shorten every run to 3 s (for tests); the claims are then judged on short runs.
    workers : int, optional
        Parallel processes; default one a core, at most one a run.
    log : callable
        ``log(message)``, called with a progress line as each run finishes; default
        :func:`print`.

    Returns
    -------
    dict
        ``claims``: the claims-table rows of Sec. 10.3 (format of
        :mod:`smcvs.study.reproduce`); ``single``: the summaries by case, then controller;
        ``combined``: the summaries by Ts (as a string, ``"0.001"``, ``"0.0001"``), then
        controller.
    """
    out = Path(out)
    jobs = _jobs(out, quick)
    S: dict = {case: {} for case in CASES}
    C: dict = {1e-3: {}, 1e-4: {}}
    start = time.perf_counter()
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for i, ((kind, key, c), s) in enumerate(zip((k for k, _ in jobs),
                                                     pool.map(_one, (j for _, j in jobs))), 1):
            (S if kind == "single" else C)[key][c] = s
            el = time.perf_counter() - start
            log(f"[{i}/{len(jobs)}] robustness {kind} {key} {c:<19} {s['status']:<6} "
                f"max|e|={s['max_error_norm']:.3e} ({el:.0f} s, ~{el / i * (len(jobs) - i):.0f} s left)")
    figures(out)
    return {"claims": claims(S, C), "single": S, "combined": {str(k): v for k, v in C.items()}}
