"""Reproduction of the paper (Secs. 7.3-11): runs, figures, claims.

``reproduce(out, quick=False)`` runs the parts of :data:`PARTS`. Its own part (Secs. 9 and
10.1-10.2) runs the six controllers of the comparison on the positioning and tracking tasks for
every member of an ensemble (:mod:`smcvs.study.claims`: q(0) perturbed at the 1e-9 rad level),
stores the nominal member's runs (``runs/<scenario>/<controller>/``), draws the equivalents of
Figs. 2-9, and judges each quantitative statement of those sections on the whole ensemble. The
claims table of every part is written as ``claims.md`` and ``claims.json`` (deterministic), the
wall times as ``timing.json``. Claims are judged on our numbers as they come out; nothing is
tuned toward the paper.
"""

from __future__ import annotations

import gc
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from .._io import write_text
from ..scenarios.paper import get_scenario, scenario_from_dict
from .comparison import COMPARISON
from .runner import load_signals

__all__ = ["COMPARISON", "PARTS", "PART_ORDER", "reproduce", "QUICK_DURATIONS"]

#: Shortened run lengths of ``--quick`` (s).
QUICK_DURATIONS = {"positioning": 6.0, "tracking": 4.0}


def member_scenario(sc, delta):
    """``sc`` with ``q(0)`` moved by ``delta`` (rad) from the nominal one (refined when ``sc``
    asks for it), for an ensemble member; ``sc`` itself when ``delta`` is zero."""
    delta = np.asarray(delta, dtype=float)
    if not delta.any():
        return sc
    from ..scenarios.paper import make_oracle, refine_q0
    q0 = np.array(sc.q0)
    if sc.refine_q0:
        q0 = refine_q0(make_oracle(sc), q0)
    return scenario_from_dict(sc, {"q0": tuple(float(x) for x in q0 + delta), "refine_q0": False})


def _base_scenarios(quick: bool) -> dict:
    out = {}
    for name in ("positioning", "tracking"):
        sc = get_scenario(name)
        out[name] = scenario_from_dict(sc, {"duration": QUICK_DURATIONS[name]}) if quick else sc
    return out


#: The signals an ensemble member keeps in memory for the claims.
_KEEP = ("t", "q", "qd", "qdd", "camera", "e", "phi")


def run_all(out: Path, quick: bool, workers: int | None = None, log=print,
            members: int | None = None) -> tuple[dict, list]:
    """Run every (scenario, controller) pair for each ensemble member.

    Member 0 is the nominal run: each of its runs is summarised and saved
    (``runs/<scenario>/<controller>/``) as soon as it is done. The other members start from
    ``q(0)`` perturbed by :func:`smcvs.study.claims.perturbations` and are kept in memory
    only. The runs of a member are advanced together on the fast path
    (:func:`smcvs.sim.fast.simulate_batch`, ``workers`` parallel runs, default one per core).

    Returns
    -------
    summaries : dict
        The nominal member's summaries by scenario and controller.
    ensemble : list of (summaries, signals)
        One entry a member: summaries and kept signals (``_KEEP``) by scenario, controller.
    """
    from concurrent.futures import ThreadPoolExecutor

    from ..robot import KukaKR6R900
    from ..scenarios.paper import build_run
    from ..sim.fast import simulate_batch
    from .claims import ENSEMBLE, QUICK_ENSEMBLE, perturbations
    from .metrics import summarize
    from .runner import save_run

    members = members or (QUICK_ENSEMBLE if quick else ENSEMBLE)
    robot = KukaKR6R900()
    base = _base_scenarios(quick)
    deltas = perturbations(members)
    ensemble = []
    start = time.perf_counter()
    for m in range(members):
        jobs = []
        for name, sc0 in base.items():
            sc = member_scenario(sc0, deltas[m])
            for c in COMPARISON:
                jobs.append((name, c, out / "runs" / name / c))
        setups = [build_run(member_scenario(base[n], deltas[m]), c, robot=robot)
                  for n, c, _ in jobs]
        job_of = {id(s): j for s, j in zip(setups, jobs)}
        summ: dict = {"positioning": {}, "tracking": {}}
        sig: dict = {"positioning": {}, "tracking": {}}
        saving: list = []

        def finish(result, setup):
            name, c, path = job_of[id(setup)]
            summary = summarize(result, setup, robot)
            if m == 0:
                saving.append(savers.submit(save_run, path, summary, result))
            s = {k: v for k, v in summary.items() if k != "parameters"}
            summ[name][c] = s
            sig[name][c] = {k: getattr(result, k) for k in _KEEP}
            if m == 0:
                log(f"[{len(saving)}/{len(jobs)}] {name:<11} {c:<19} {s['status']:<6} "
                    f"max|e|={s['max_error_norm']:.3e} final|e|={s['final_error_norm']:.3e}")

        with ThreadPoolExecutor(max_workers=2) as savers:  # zlib releases the GIL
            simulate_batch(setups, reduce=finish, threads=workers)
            for f in saving:
                f.result()
        ensemble.append((summ, sig))
        log(f"[ensemble] member {m + 1}/{members} done ({time.perf_counter() - start:.0f} s)")
    return ensemble[0][0], ensemble


def _maxnorm(a, b=None):
    d = a if b is None else a - b
    return float(np.linalg.norm(d, axis=1).max())


_PINV_T = {"acc": ("smc-acc-pinv", "smc-acc-transpose", "continuous-vel", "qd"),
           "jerk": ("smc-jerk-pinv", "smc-jerk-transpose", "continuous-acc", "qdd")}


def member_metrics(summ: dict, sig: dict) -> dict:
    """The numbers of the Secs. 9.2-10.2 claims for one ensemble member (a flat dict)."""
    P, T = summ["positioning"], summ["tracking"]
    sp, st = sig["positioning"], sig["tracking"]
    m = {}
    for c in COMPARISON:
        m[f"dev/{c}"] = P[c]["path_deviation"]
        m[f"conv/{c}"] = P[c]["final_error_norm"] / P[c]["initial_error_norm"]
        m[f"ok/{c}"] = P[c]["status"] == "ok"
        m[f"e0/{c}"] = T[c]["initial_error_norm"]
        m[f"eT/{c}"] = T[c]["max_translation_error"] if T[c]["status"] == "ok" else math.inf
    for o, (p, t_, c, key) in _PINV_T.items():
        m[f"rel_u/{o}"] = _maxnorm(sp[p][key], sp[t_][key]) / _maxnorm(sp[p][key])
        m[f"rel_e/{o}"] = _maxnorm(sp[p]["e"], sp[t_]["e"]) / _maxnorm(sp[p]["e"])
        m[f"pband_p/{o}"], m[f"pband_t/{o}"] = P[p]["phi_band"], P[t_]["phi_band"]
        m[f"eq41/{o}"] = P[p]["chattering_band_eq41"]
        m[f"equiv/{o}"] = _maxnorm(sp[p][key], sp[c][key]) / _maxnorm(sp[c][key])
        m[f"de_p/{o}"] = _maxnorm(sp[p]["e"], sp[c]["e"])
        m[f"de_t/{o}"] = _maxnorm(sp[t_]["e"], sp[c]["e"])
        m[f"tband_p/{o}"], m[f"tband_t/{o}"] = T[p]["phi_band"], T[t_]["phi_band"]
        m[f"teq41/{o}"] = T[p]["chattering_band_eq41"]
        m[f"dq/{o}"] = _maxnorm(st[p][key], st[c][key])
    return m


def claims(ensemble: list, quick: bool) -> list:
    """The Claims of Secs. 9.2, 10.1 and 10.2 over the ensemble's members.

    Parameters
    ----------
    ensemble : list of (summaries, signals)
        As :func:`run_all` returns it (member 0 the nominal run).
    quick : bool
        Shortened runs: the claims that need converged runs are reported, not judged.

    Returns
    -------
    list of Claim
    """
    from .claims import Claim, Number
    M = [member_metrics(s, g) for s, g in ensemble]
    v = lambda key: [x[key] for x in M]
    n = len(M)
    ens = f" Ensemble of {n} runs (q(0) perturbed at the 1e-9 rad level)."
    out = []
    # --- Sec. 9.2, positioning
    for c in COMPARISON:
        out.append(Claim(
            f"9.2-straight-line-{c}", "9.2 / Fig. 2",
            "the resulting camera trajectory in the 3D space is a straight line from the initial "
            "to the desired camera pose (as expected in PBVS approaches)",
            [Number(f"path deviation, {c}", v(f"dev/{c}"), "mm", 1e3, rtol=0.25, atol=1e-6)],
            "each member: largest distance of the camera path from the straight segment < 1 mm",
            [d < 1e-3 for d in v(f"dev/{c}")],
            "the paper depicts the acc J+ SMC only; every controller gets its verdict." + ens))
    for c in COMPARISON:
        out.append(Claim(
            f"9.2-converges-{c}", "9.2 / Figs. 3-4",
            "every controller reaches the goal position",
            [Number(f"final/initial ||e||, {c}", v(f"conv/{c}"), "", fmt=".2e", rtol=1.0,
                    atol=1e-4)],
            "each member: status ok and final ||e|| < 1 % of the initial one",
            None if quick else [a < 1e-2 and ok for a, ok in zip(v(f"conv/{c}"), v(f"ok/{c}"))],
            ("not judged: --quick runs are too short to converge." if quick else "") + ens))
    for o, (p, t_, c, key) in _PINV_T.items():
        out.append(Claim(
            f"9.2-pinv-vs-transpose-{o}", "9.2 / Figs. 3-4",
            "the behavior of the position errors and joint velocities or accelerations is very "
            "similar when using J+ and J^T",
            [Number(f"max||{key}_pinv-{key}_T||/max||{key}_pinv||", v(f"rel_u/{o}"), fmt=".3f"),
             Number("max||e_pinv-e_T||/max||e||", v(f"rel_e/{o}"), fmt=".3f")],
            "each member: both relative differences < 0.10", 
            [a < 0.1 and b < 0.1 for a, b in zip(v(f"rel_u/{o}"), v(f"rel_e/{o}"))], ens.strip()))
        bp, bt, q = v(f"pband_p/{o}"), v(f"pband_t/{o}"), v(f"eq41/{o}")
        out.append(Claim(
            f"9.2-band-{o}", "9.2 / Figs. 3-4",
            "the difference in the chattering band is due to the value used for u+ "
            "(u+ = 1 with J+, 3 with J^T)",
            [Number("steady max|phi_i| J^T / J+", [b / a for a, b in zip(bp, bt)], fmt=".2f"),
             Number("steady max|phi_i| J+ / (Ts u+)", [a / x for a, x in zip(bp, q)], fmt=".2f"),
             Number(f"steady max|phi_i| J+, {o}", bp, fmt=".3e"),
             Number(f"steady max|phi_i| J^T, {o}", bt, fmt=".3e")],
            "each member: J^T band >= 1.1 x the J+ band (10 % margin), and the J+ band within "
            "[0.5, 2] x Ts u+ (eq. 41)",
            [b >= 1.1 * a and 0.5 <= a / x <= 2.0 for a, b, x in zip(bp, bt, q)],
            "max|phi_i| exceeds Ts*u+ by the drift term Ts*|L_f phi_i| of each step (eq. 15)."
            + ens))
        out.append(Claim(
            f"9.2-equivalence-{o}", "5.3 / Fig. 5",
            "in the SM phase, with the same initial conditions, the SMC and its continuous "
            "equivalent give the same joint velocities or accelerations",
            [Number(f"{p} vs {c}: max||{key}_sm-{key}_cont||/max||{key}_cont||", v(f"equiv/{o}"),
                    fmt=".2e")],
            "each member: < 0.05", [x < 0.05 for x in v(f"equiv/{o}")], ens.strip()))
        dp, dt_ = v(f"de_p/{o}"), v(f"de_t/{o}")
        out.append(Claim(
            f"9.2-transpose-order-{o}", "9.2 / Fig. 5",
            "the norm of the tracking error [difference to the continuous law] increases around "
            "one order of magnitude when the transpose is used instead of the pseudoinverse",
            [Number("max||e_sm-e_cont|| J^T / J+", [b / a for a, b in zip(dp, dt_)], fmt=".1f"),
             Number(f"max||e_sm-e_cont|| J+, {o}", dp, fmt=".2e"),
             Number(f"max||e_sm-e_cont|| J^T, {o}", dt_, fmt=".2e")],
            "each member: ratio in [3, 30] ('around one order')",
            [3.0 <= b / a <= 30.0 for a, b in zip(dp, dt_)], ens.strip()))
    ra = [a / b for a, b in zip(v("de_p/acc"), v("de_p/jerk"))]
    out.append(Claim(
        "9.2-acc-vs-jerk", "9.2 / Fig. 5",
        "the differences are similar for the SMC using joint accelerations and joint jerks",
        [Number("max||e_sm-e_cont|| with J+: acc / jerk", ra, fmt=".2f"),
         Number("max||e_sm-e_cont|| J+ acc", v("de_p/acc"), fmt=".2e"),
         Number("max||e_sm-e_cont|| J+ jerk", v("de_p/jerk"), fmt=".2e")],
        "each member: ratio within [1/3, 3]", [1 / 3 <= r <= 3 for r in ra], ens.strip()))
    # --- Secs. 10.1-10.2, tracking
    e0 = {c: M[0][f"e0/{c}"] for c in COMPARISON}
    out.append(Claim(
        "10.1-on-surface", "10.1 vi",
        "the SMC starts on the sliding surface: e(0) = 0, e'(0) = e''(0) = 0",
        [Number(f"||e(0)||, {c}", [e0[c]], fmt=".1e", rtol=0.0, atol=1e-10) for c in COMPARISON],
        "nominal run: ||e(0)|| < 1e-10 for every controller",
        [all(x < 1e-10 for x in e0.values())],
        "q(0) refined by Newton steps (docs/conventions.md sec. 4); judged on the nominal run only (a "
        "deterministic initial state: the ensemble's 1e-9 rad perturbation of q(0) itself "
        "moves e(0) off the surface by ~1e-9)"))
    for c in COMPARISON:
        out.append(Claim(
            f"10.2-below-0.7mm-{c}", "10.2 / Figs. 7-8",
            "the tracking errors are always lower than 0.7 millimeters",
            [Number(f"max ||e_T||, {c}", v(f"eT/{c}"), "mm", 1e3, fmt=".3f")],
            "each member: max over the run of ||e_T|| < 0.7 mm (run ok)",
            [x < 7e-4 for x in v(f"eT/{c}")], ens.strip()))
    for o, (p, t_, _, _) in _PINV_T.items():
        bp, bt = v(f"tband_p/{o}"), v(f"tband_t/{o}")
        out.append(Claim(
            f"10.2-band-{o}", "10.2 / Figs. 7-8",
            "the chattering band is greater when the transpose of the Jacobian is used",
            [Number("steady max|phi_i| J^T / J+", [b / a for a, b in zip(bp, bt)], fmt=".2f"),
             Number(f"steady max|phi_i| J+, {o}", bp, fmt=".2e"),
             Number(f"steady max|phi_i| J^T, {o}", bt, fmt=".2e")],
            "each member: J^T band >= 1.1 x the J+ band (10 % margin)",
            [b >= 1.1 * a for a, b in zip(bp, bt)],
            f"Ts*u+ (eq. 41) = {M[0][f'teq41/{o}']:.1e} for J+." + ens))
    r = [a / b for a, b in zip(v("dq/acc"), v("dq/jerk"))]
    out.append(Claim(
        "10.2-fig9-similar", "10.2 / Fig. 9",
        "the differences [SMC vs continuous, in q' or q''] are similar for the SMC using joint "
        "accelerations and joint jerks",
        [Number("max||q'_sm-q'_cont|| / max||q''_sm-q''_cont||, J+", r, fmt=".2f"),
         Number("max||q'_sm-q'_cont||, J+", v("dq/acc"), "rad/s", fmt=".2e"),
         Number("max||q''_sm-q''_cont||, J+", v("dq/jerk"), "rad/s^2", fmt=".2e")],
        "each member: ratio within [1/3, 3] (different units, as in the paper's figure)",
        [1 / 3 <= x <= 3 for x in r], ens.strip()))
    return out


def write_claims(out: Path, rows: list, meta: dict, timing: dict):
    """``claims.json`` (deterministic: no timing, no machine), ``timing.json`` and
    ``claims.md``."""
    from .claims import count_verdicts
    write_text(out / "claims.json", json.dumps({"meta": meta, "claims": rows}, indent=2) + "\n")
    write_text(out / "timing.json", json.dumps(timing, indent=2) + "\n")
    n = count_verdicts(rows)
    mark = {"holds": "holds", "does not": "**does not**", "mixed": "**mixed**",
            "reported": "reported"}
    lines = ["# Claims of Secs. 7-11: the paper's words against our numbers", "",
             f"Generated by `smcvs reproduce{' --quick' if meta['quick'] else ''}` "
             f"(smcvs {meta['version']}; wall time in timing.json). "
             + ", ".join(f"{v} {k}" for k, v in n.items()) + ". Numbers: median [min, max] "
             "over the ensemble (`members` runs).", "",
             "| id | section | the paper says | we get | verdict | members passing | criterion "
             "| note |", "|---|---|---|---|---|---|---|---|"]
    cell = lambda x: str(x).replace("|", "\\|")
    for r in rows:
        passing = "-" if r["passing"] is None else f"{r['passing']}/{r['members']}"
        lines.append(f"| {r['id']} | {cell(r['section'])} | {cell(r['paper'])} | "
                     f"{cell(r['ours'])} | {mark[r['verdict']]} | {passing} | "
                     f"{cell(r['criterion'])} | {cell(r['note'])} |")
    write_text(out / "claims.md", "\n".join(lines) + "\n")


def figures(out: Path, sig: dict):
    from ..plots import figures as F  # plots read stored results only
    fig = out / "figures"
    sp, st = sig["positioning"], sig["tracking"]
    F.path_figure({"smc-acc-pinv": sp["smc-acc-pinv"]["camera"][:, :3],
                   "smc-acc-transpose": sp["smc-acc-transpose"]["camera"][:, :3]},
                  "Fig. 2 - positioning: 3D camera path", fig / "fig02_positioning_path.png")
    for num, (scen, s) in {"03": ("positioning", sp), "07": ("tracking", st)}.items():
        for c in ("smc-acc-pinv", "smc-acc-transpose"):
            F.run_figure(s[c], f"Fig. {int(num)} - {scen}: {c}", fig / f"fig{num}_{scen}_{c}.png",
                         "acc", layout=scen)
    for num, (scen, s) in {"04": ("positioning", sp), "08": ("tracking", st)}.items():
        for c in ("smc-jerk-pinv", "smc-jerk-transpose"):
            F.run_figure(s[c], f"Fig. {int(num)} - {scen}: {c}", fig / f"fig{num}_{scen}_{c}.png",
                         "jerk", layout=scen)
    for num, (scen, s) in {"05": ("positioning", sp), "09": ("tracking", st)}.items():
        t = s["continuous-vel"]["t"]
        pairs = {}
        for inv in ("pinv", "transpose"):
            pairs[f"||q'_sm - q'_cont||, acc SMC with {inv}"] = (t, np.linalg.norm(
                s[f"smc-acc-{inv}"]["qd"] - s["continuous-vel"]["qd"], axis=1))
            pairs[f"||e_sm - e_cont||, acc SMC with {inv}"] = (t, np.linalg.norm(
                s[f"smc-acc-{inv}"]["e"] - s["continuous-vel"]["e"], axis=1))
        for inv in ("pinv", "transpose"):
            pairs[f"||q''_sm - q''_cont||, jerk SMC with {inv}"] = (t, np.linalg.norm(
                s[f"smc-jerk-{inv}"]["qdd"] - s["continuous-acc"]["qdd"], axis=1))
            pairs[f"||e_sm - e_cont||, jerk SMC with {inv}"] = (t, np.linalg.norm(
                s[f"smc-jerk-{inv}"]["e"] - s["continuous-acc"]["e"], axis=1))
        F.difference_figure(pairs, f"Fig. {int(num)} - {scen}: SMC minus continuous equivalent",
                            fig / f"fig{num}_{scen}_differences.png")
    F.path_figure({"camera, smc-acc-pinv": st["smc-acc-pinv"]["camera"][:, :3]},
                  "Fig. 6 - tracking: 3D camera and target paths", fig / "fig06_tracking_path.png",
                  target=st["smc-acc-pinv"]["target"])
    F.error_norm_figure({c: (st[c]["t"], np.linalg.norm(st[c]["e"], axis=1)) for c in COMPARISON},
                        "tracking: ||e|| (ideal case)", fig / "tracking_error_norm.png")


def _tagged(rows: list, part: str) -> list[dict]:
    """Each Claim as its JSON row, marked with the part of the reproduction that produced it."""
    out = []
    for r in rows:
        r.part = part
        out.append(r.to_dict())
    return out


#: Parts of the reproduction, in order: Secs. 9-10.2, Sec. 10.3, Sec. 11, Sec. 7.4, Sec. 7.3,
#: and beyond the paper (issue 16: higher-order sliding modes and derivative estimators).
PARTS = ("simulation", "robustness", "experiment", "torque", "adaptive", "beyond")


#: The order in which the lanes take the parts: the longest first (full run on the 2-core
#: reference machine: robustness 40 s, torque 21 s, beyond 15 s, simulation 14 s, experiment
#: 9 s, adaptive 4 s), so that the short ones fill the other lane's tail.
PART_ORDER = ("robustness", "torque", "beyond", "simulation", "experiment", "adaptive")


def _part(name: str, out: Path, quick: bool, workers, log) -> tuple[list, dict]:
    """Run one part; return its tagged claim rows and (for ``simulation``) the summaries."""
    if name == "simulation":
        summ, ensemble = run_all(out, quick, workers, log)
        got = claims(ensemble, quick)
        from ..scenarios.paper import make_oracle
        from .theory import claim_rows as theory_rows
        scen = _base_scenarios(quick)
        got += theory_rows([{(s, c): sig[s][c] for s in scen
                             for c in ("smc-acc-pinv", "smc-jerk-pinv")}
                            for _, sig in ensemble],
                           scen, {s: make_oracle(scen[s]) for s in scen})
        nominal = {s: {c: load_signals(out / "runs" / s / c) for c in COMPARISON}
                   for s in ("positioning", "tracking")}
        figures(out, nominal)
        write_text(out / "summaries.json", json.dumps(summ, indent=2) + "\n")
        return _tagged(got, name), summ
    if name == "robustness":
        from .robustness import robustness_study
        robust = robustness_study(out, quick=quick, workers=workers, log=log)
        write_text(out / "robustness.json", json.dumps(
            {"single": robust["single"], "combined": robust["combined"]}, indent=2) + "\n")
        return _tagged(robust["claims"], name), {}
    if name == "experiment":
        from .experiment import reproduce_experiments as fn
    elif name == "torque":
        from .torque import torque_study as fn
    elif name == "adaptive":
        from .adaptive import adaptive_study as fn
    else:
        from .beyond_claims import reproduce_beyond as fn
    return _tagged(fn(out, quick=quick, workers=workers, log=log), name), {}


def _timed_part(name, out, quick, workers, log):
    t0 = time.perf_counter()
    rows, summ = _part(name, out, quick, workers, log)
    dt = time.perf_counter() - t0
    log(f"reproduce: {name} done in {dt:.0f} s")
    return rows, dt, summ


def _lane(conn, name, out, quick, workers, log):  # a forked part: its result or its error
    try:
        conn.send((True, _timed_part(name, out, quick, workers, log)))
    except BaseException as exc:  # noqa: BLE001 - raised again in the parent
        import pickle
        import traceback
        tb = traceback.format_exc()
        try:  # the exception itself when it survives the pipe (its type, name and value)
            pickle.loads(pickle.dumps(exc))
        except Exception:  # noqa: BLE001 - e.g. an __init__ that pickle cannot call again
            exc = None
        conn.send((False, (exc, tb)))
    finally:
        conn.close()


def _settle_heap() -> None:
    """Prepare the process the parts run in (or fork from): Numba's CPU target context is
    initialised once, here (about 0.4 s a process, which every forked part then inherits
    instead of repeating), and the objects alive are frozen out of the cyclic garbage collector
    (:func:`gc.freeze`, after one collection). They are Numba's type registries, SciPy's and
    the study's modules: a few hundred thousand long-lived objects that every full collection
    would otherwise scan again and, in a forked part, copy page by page on write. In a
    one-lane ``--quick`` run the collections took 2.9 s, 2.3 s with the frozen heap; with two
    lanes the reproduction's CPU time fell by 5-15 % (docs/testing.md). Objects made later are
    collected as usual; :func:`_run_parts` unfreezes when the parts are done, so that a
    caller's process (a test, a notebook) collects as before."""
    from numba.core.registry import cpu_target
    cpu_target.target_context.refresh()
    gc.collect()
    gc.freeze()


def _run_parts(out, quick, workers, log, parts, lanes) -> dict:
    """``{part: (rows, wall time, summaries)}``: the parts one after the other, or ``lanes``
    at a time in forked processes (see :func:`reproduce`)."""
    import multiprocessing
    todo = [p for p in PART_ORDER if p in parts]
    if lanes is None:  # fork only on Linux (macOS: a forked child must not use Accelerate)
        lanes = 1 if (os.environ.get("SMCVS_LANES") == "1"
                      or not sys.platform.startswith("linux")) else 2
    try:
        ctx = multiprocessing.get_context("fork")
    except ValueError:
        ctx = None
    if isinstance(lanes, bool) or not isinstance(lanes, int) or lanes < 1:
        from ..errors import ParameterError
        raise ParameterError("lanes", lanes, "must be an integer >= 1")
    _settle_heap()
    try:
        return _run_lanes(out, quick, workers, log, todo, lanes, ctx)
    finally:
        gc.unfreeze()


def _run_lanes(out, quick, workers, log, todo, lanes, ctx) -> dict:
    """The parts of ``todo``: one after the other, or ``lanes`` at a time in processes forked
    from ``ctx`` (see :func:`_run_parts`)."""
    if lanes == 1 or ctx is None or len(todo) < 2:
        return {p: _timed_part(p, out, quick, workers, log) for p in todo}
    from multiprocessing.connection import wait
    done, running = {}, {}
    try:
        while todo or running:
            while todo and len(running) < lanes:
                name = todo.pop(0)
                parent, child = ctx.Pipe(duplex=False)
                proc = ctx.Process(target=_lane, args=(child, name, out, quick, workers, log),
                                   name=f"smcvs-{name}")
                proc.start()
                child.close()
                running[parent] = (name, proc)
            for conn in wait(list(running)):
                name, proc = running.pop(conn)
                try:
                    ok, payload = conn.recv()
                except EOFError:
                    proc.join()
                    raise RuntimeError(f"the {name} part's process ended without a result "
                                       f"(exit code {proc.exitcode})") from None
                proc.join()
                if not ok:
                    exc, tb = payload
                    log(f"reproduce: {name} failed:\n{tb}")
                    raise exc if exc is not None else RuntimeError(
                        f"the {name} part failed:\n{tb}")
                done[name] = payload
    finally:
        for _, proc in running.values():
            proc.terminate()
            proc.join()
    return done


def reproduce(out, quick: bool = False, workers: int | None = None, log=None,
              parts=PARTS, lanes: int | None = None) -> dict:
    """Run the reproduction into ``out``; return the claims table, summaries and metadata.

    ``parts`` selects among :data:`PARTS`; the claims table covers the parts that ran. Every
    claim of a switching or noisy run is judged on an ensemble (:mod:`smcvs.study.claims`).

    Parameters
    ----------
    out : str or Path
        Output directory (created if absent): ``runs/``, ``figures/``, ``claims.md``,
        ``claims.json`` (deterministic: two reproductions on one machine give the same
        bytes), ``timing.json`` (wall times and the machine) and each part's summaries.
    quick : bool
        Shortened runs (:data:`QUICK_DURATIONS` for Secs. 9-10.2, and each part's own quick
        settings), for tests; claims that need converged runs are then reported, not judged.
    workers : int, optional
        Parallel runs (processes, or fast-path runs advanced together), passed to every
        part; default each part's own (one a core; at most two for torque and adaptive).
    log : callable, optional
        ``log(message)``, called with progress lines; default a line on stderr.
    parts : sequence of str
        Which parts run, among :data:`PARTS` (``"simulation"``: Secs. 9-10.2,
        ``"robustness"``: Sec. 10.3, ``"experiment"``: Sec. 11, ``"torque"``: Sec. 7.4,
        ``"adaptive"``: Sec. 7.3, ``"beyond"``: beyond the paper, issue 16); default all.
    lanes : int, optional
        How many parts run at the same time, each in its own forked process, the longest
        first (:data:`PART_ORDER`): the serial phases and tails of one part (its figures, its
        last runs) overlap another's runs. Default 2 on Linux (1 elsewhere, or with
        ``SMCVS_LANES=1``); 1 runs the parts one after the other in this process. The
        claims table is the same bytes either way (the rows are gathered in
        :data:`PARTS` order); ``timing.json``'s part times are each part's own wall time.

    Returns
    -------
    dict
        ``claims``: the claims-table rows (:meth:`smcvs.study.claims.Claim.to_dict`: ``id``,
        ``section``, ``paper``, ``ours``, ``verdict``, ``criterion``, ``members``,
        ``passes``, ``numbers``, ``note`` and the ``part`` that produced it); ``summaries``:
        the nominal Secs. 9-10.2 run summaries by scenario and controller (empty without
        ``"simulation"``); ``meta``: ``quick``, ``version``, ``parts``, ``ensemble``, the run
        ``durations`` and the ``environment`` (package versions); ``timing``: ``wall_time``,
        ``part_times`` and the machine.

    Raises
    ------
    ParameterError
        If a name in ``parts`` is not in :data:`PARTS` (before anything runs).
    """
    from .. import __version__
    from .claims import ENSEMBLE, Q0_PERTURBATION, QUICK_ENSEMBLE, count_verdicts
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for p in parts:
        if p not in PARTS:
            from ..errors import ParameterError
            raise ParameterError("parts", p, f"must be among {', '.join(PARTS)}")
    start = time.perf_counter()
    done = _run_parts(out, quick, workers, log, parts, lanes)
    rows, times, summaries = [], {}, {}
    for name in PARTS:  # the fixed order: claims.json does not depend on the schedule
        if name in done:
            got, times[name], summ = done[name]
            rows += got
            summaries = summ if name == "simulation" else summaries
    from .report import environment, write_report
    env = environment()
    members = QUICK_ENSEMBLE if quick else ENSEMBLE
    meta = {"quick": quick, "version": __version__, "parts": list(parts),
            "ensemble": {"members": members, "q0_perturbation": Q0_PERTURBATION,
                         "noise_seeds": list(range(members))},
            "durations": {s: get_scenario(s).duration if not quick else QUICK_DURATIONS[s]
                          for s in ("positioning", "tracking")},
            "environment": {"python": env["python"], "lock": env["lock"],
                            "packages": env["packages"]}}
    timing = {"wall_time": time.perf_counter() - start, "part_times": times,
              "machine": {k: v for k, v in env.items() if k not in ("packages", "lock")}}
    write_claims(out, rows, meta, timing)
    log(f"report: {write_report(out)}")
    n = count_verdicts(rows)
    log("claims: " + ", ".join(f"{v} {k}" for k, v in n.items()) + f" -> {out / 'claims.md'}")
    return {"claims": rows, "summaries": summaries, "meta": meta, "timing": timing}
