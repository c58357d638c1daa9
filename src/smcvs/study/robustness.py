"""The robustness study of Sec. 10.3: Figs. 10-12 and their claims.

Tracking task, the six controllers of the comparison, each modelling error alone at the
paper's magnitudes (Figs. 10-11), the printed and the gain reading of the low-level error
(docs/conventions.md sec. 4), and every error combined at Ts = 1 ms and 0.1 ms (Fig. 12), for every member
of an ensemble (:mod:`smcvs.study.claims`). Each statement gets a verdict per controller and per
error (both readings of eq. 59). The claims are judged on our numbers; nothing is tuned toward
the paper.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ..scenarios.paper import get_scenario, scenario_from_dict
from ..sim.model_errors import ModelErrors
from .comparison import COMPARISON
from .runner import load_signals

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
#: Run length of ``--quick`` (s). At 2 s the J^T SMCs under the printed low-level error sit
#: in their transient (jerk J^T: x8.8 to x9.9 against the criterion's x10: a verdict that
#: another draw of the ensemble, or another CPU, turns to "mixed"); from 3 s on they have lost
#: the sliding mode (x22 to x42), as in the full runs (x290 and more).
QUICK_DURATION = 3.0


def _jobs(quick: bool, delta):
    """(kind, key, controller, scenario, errors) of one ensemble member."""
    from .reproduce import member_scenario
    base = get_scenario("tracking")
    if quick:
        base = scenario_from_dict(base, {"duration": QUICK_DURATION})
    base = member_scenario(base, delta)
    jobs = []
    for case, errors in CASES.items():
        for c in COMPARISON:
            jobs.append(("single", case, c, base, errors))
    for ts in (1e-3, 1e-4):
        sc = scenario_from_dict(base, {"ts": ts})
        for c in COMPARISON:
            jobs.append(("combined", ts, c, sc, COMBINED))
    return jobs


def _ratio(a, b):
    return a / b if b > 0 else math.inf


#: The errors of Figs. 10-11 (b)-(f), with both readings of eq. 59 for the low-level one.
ERROR_CASES = ("low-level", "low-level-gain", "target-motion", "camera", "dh", "joint")
_LABEL = {"low-level": "low-level error, printed eq. 59 (c_e p o |q''|)",
          "low-level-gain": "low-level error, gain reading of eq. 59 (c_e p o q'')",
          "target-motion": "target-motion error t_e = 40 %",
          "camera": "camera error m_de = 0.05 m, m_re = 0.35 rad",
          "dh": "DH error 20 %", "joint": "joint error q_e = 0.175 rad"}


def claims(members: list) -> list:
    """Claims of Sec. 10.3 over the ensemble.

    Parameters
    ----------
    members : list of (S, C)
        One a member (member 0 the nominal run): the single-error summaries
        ``S[case][controller]`` and the combined ones ``C[ts][controller]``.

    Returns
    -------
    list of Claim
    """
    from .claims import Claim, Number
    rows = []
    n = len(members)
    ens = f"Ensemble of {n} runs (q(0) perturbed at the 1e-9 rad level)."
    me = lambda S, case, c: S[case][c]["max_error_norm"] if S[case][c]["status"] == "ok" \
        else math.inf
    ratio = lambda k, c: [_ratio(me(S, k, c), me(S, "ideal", c)) for S, _ in members]
    ideal = lambda c: Number(f"ideal max||e||, {c}", [me(S, "ideal", c) for S, _ in members],
                             fmt=".2e")
    for c in ("continuous-vel", "continuous-acc"):
        for k in ERROR_CASES:
            r = ratio(k, c)
            rows.append(Claim(
                f"10.3-continuous-orders-{c}-{k}", "10.3 / Figs. 10-11",
                "the equivalent continuous control has very small tracking errors in the ideal "
                "case, but this value dramatically increases (around three orders of magnitude) "
                "in the presence of modeling errors",
                [Number(f"max||e|| with / without the error, {c}, {_LABEL[k]}", r, fmt=".3g"),
                 ideal(c)],
                "each member: the error raises max||e|| by >= 100 x (2 orders; 'around three' "
                "means ratios near 1000)", [x >= 100 for x in r], ens))
    for c in ("smc-acc-pinv", "smc-jerk-pinv"):
        for k in ERROR_CASES:
            r = ratio(k, c)
            rows.append(Claim(
                f"10.3-smc-pinv-same-{c}-{k}", "10.3 / Figs. 10-11",
                "the tracking error for the SMC using J+ approximately remains the same "
                "regardless the considered modeling errors",
                [Number(f"max||e|| with / without the error, {c}, {_LABEL[k]}", r, fmt=".3g"),
                 ideal(c)],
                "each member: ratio <= 3 ('approximately the same')", [x <= 3 for x in r],
                ens + (" The two readings of eq. 59 are judged separately (docs/conventions.md sec. 4)."
                       if k.startswith("low-level") else "")))
    for c, cont in (("smc-acc-transpose", "continuous-vel"),
                    ("smc-jerk-transpose", "continuous-acc")):
        for k in ERROR_CASES:
            r, rc = ratio(k, c), ratio(k, cont)
            rows.append(Claim(
                f"10.3-transpose-{c}-{k}", "10.3 / Figs. 10-11",
                "with J^T the tracking error may be larger, but this increment is significantly "
                "lower (up to one order of magnitude) than the one experienced by the "
                "continuous equivalent",
                [Number(f"max||e|| with / without the error, {c}, {_LABEL[k]}", r, fmt=".3g"),
                 Number(f"the same for {cont}", rc, fmt=".3g"), ideal(c)],
                f"each member: ratio <= 10 and below {cont}'s ratio of the same member",
                [a <= 10 and a < b for a, b in zip(r, rc)], ens))
    for c in COMPARISON:
        a = [S["low-level"][c]["max_error_norm"] for S, _ in members]
        b = [S["low-level-gain"][c]["max_error_norm"] for S, _ in members]
        st = lambda k: "/".join(sorted({S[k][c]["status"] for S, _ in members}))
        rows.append(Claim(
            f"10.3-low-level-readings-{c}", "10.3 eq. 59",
            "low-level controller error c_e = 20 % (eq. 59: c_e p o |q''|; alternative: "
            "c_e p o q'')",
            [Number(f"max||e|| printed reading, {c}", a, fmt=".3e"),
             Number("max||e|| gain reading", b, fmt=".3e")], "", None,
            f"both readings reported (docs/conventions.md sec. 4); statuses: printed {st('low-level')}, "
            f"gain {st('low-level-gain')}. {ens}"))
    ms = lambda C, ts, c: C[ts][c]["max_error_norm"] if C[ts][c]["status"] == "ok" else math.inf
    for c in ("smc-jerk-pinv", "smc-jerk-transpose", "smc-acc-pinv", "smc-acc-transpose"):
        r = [_ratio(ms(C, 1e-3, c), ms(C, 1e-4, c)) for _, C in members]
        rows.append(Claim(
            f"10.3-ts-smc-{c}", "10.3 / Fig. 12",
            "with every error combined, reducing Ts one order of magnitude reduces the SMC "
            "tracking error around one order of magnitude",
            [Number(f"max||e|| at Ts = 1 ms / at 0.1 ms, {c}", r, fmt=".3g"),
             Number("max||e|| at 1 ms", [ms(C, 1e-3, c) for _, C in members], fmt=".3e"),
             Number("max||e|| at 0.1 ms", [ms(C, 1e-4, c) for _, C in members], fmt=".3e")],
            "each member: ratio >= 5 ('around one order')", [x >= 5 for x in r], ens))
    for c in ("continuous-acc", "continuous-vel"):
        r = [_ratio(ms(C, 1e-3, c), ms(C, 1e-4, c)) for _, C in members]
        rows.append(Claim(
            f"10.3-ts-continuous-{c}", "10.3 / Fig. 12",
            "... whereas that value for the continuous equivalent basically remains the same",
            [Number(f"max||e|| at Ts = 1 ms / at 0.1 ms, {c}", r, fmt=".3g"),
             Number("max||e|| at 1 ms", [ms(C, 1e-3, c) for _, C in members], fmt=".3e"),
             Number("max||e|| at 0.1 ms", [ms(C, 1e-4, c) for _, C in members], fmt=".3e")],
            "each member: ratio within [0.5, 2]", [0.5 <= x <= 2.0 for x in r], ens))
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


def robustness_study(out, quick: bool = False, workers: int | None = None, log=print,
                     members: int | None = None) -> dict:
    """Run the Sec. 10.3 study into ``out``; return ``{"claims", "single", "combined"}``.

    Runs the tracking task with every controller of
    :data:`smcvs.study.comparison.COMPARISON` under each case of :data:`CASES` (Figs. 10-11)
    and under :data:`COMBINED` at Ts = 1 ms and 0.1 ms (Fig. 12), for every member of the
    ensemble (:mod:`smcvs.study.claims`), all advanced together on the fast path
    (:func:`smcvs.sim.fast.simulate_batch`). The nominal member's runs are stored in
    ``out/robustness/<case>/<controller>/`` and ``out/robustness/combined-ts<Ts>/<controller>/``;
    the figures ``out/figures/fig10_robustness.png``, ``fig11_robustness.png`` and
    ``fig12_sampling_time.png`` are drawn from them.

    Parameters
    ----------
    out : str or Path
        The reproduction's output directory.
    quick : bool
        Shorten every run to :data:`QUICK_DURATION` s (for tests); the claims are then judged on short runs.
    workers : int, optional
        Parallel runs; default one a core.
    log : callable
        ``log(message)``, called with a progress line as each nominal run finishes; default
        :func:`print`.
    members : int, optional
        Ensemble size; default :data:`smcvs.study.claims.ENSEMBLE` (``QUICK_ENSEMBLE`` when
        ``quick``).

    Returns
    -------
    dict
        ``claims``: the :class:`~smcvs.study.claims.Claim` rows of Sec. 10.3; ``single``:
        the nominal summaries by case, then controller; ``combined``: the nominal summaries
        by Ts (as a string, ``"0.001"``, ``"0.0001"``), then controller.
    """
    from concurrent.futures import ThreadPoolExecutor

    from ..robot import KukaKR6R900
    from ..scenarios.paper import build_run
    from ..sim.fast import simulate_batch
    from .claims import ENSEMBLE, QUICK_ENSEMBLE, perturbations
    from .metrics import summarize
    from .runner import save_run

    out = Path(out)
    members = members or (QUICK_ENSEMBLE if quick else ENSEMBLE)
    robot = KukaKR6R900()
    jobs, setups = [], []
    for m, delta in enumerate(perturbations(members)):
        for kind, key, c, sc, errors in _jobs(quick, delta):
            jobs.append((m, kind, key, c))
            setups.append(build_run(sc, c, robot=robot, errors=ModelErrors.from_mapping(errors)))
    job_of = {id(s): j for s, j in zip(setups, jobs)}
    res = [({case: {} for case in CASES}, {1e-3: {}, 1e-4: {}}) for _ in range(members)]
    start = time.perf_counter()
    saving: list = []

    def finish(result, setup):
        m, kind, key, c = job_of[id(setup)]
        summary = summarize(result, setup, robot)
        s = {k: v for k, v in summary.items() if k != "parameters"}
        res[m][0 if kind == "single" else 1][key][c] = s
        if m == 0:
            folder = key if kind == "single" else f"combined-ts{key:g}"
            saving.append(savers.submit(save_run, out / "robustness" / folder / c, summary,
                                        result))
            log(f"[{len(saving)}/{len(jobs) // members}] robustness {kind} {key} {c:<19} "
                f"{s['status']:<6} max|e|={s['max_error_norm']:.3e} "
                f"({time.perf_counter() - start:.0f} s)")
        return None

    with ThreadPoolExecutor(max_workers=2) as savers:  # zlib releases the GIL
        simulate_batch(setups, reduce=finish, threads=workers, max_rows=600_000)
        for f in saving:
            f.result()
    log(f"[robustness] {len(jobs)} runs ({members} members) in "
        f"{time.perf_counter() - start:.0f} s")
    figures(out)
    S, C = res[0]
    return {"claims": claims(res), "single": S, "combined": {str(k): v for k, v in C.items()}}
