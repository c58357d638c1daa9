"""Reproduction of the paper's simulations (Secs. 9 and 10.1-10.2): runs, figures, claims.

``reproduce(out, quick=False)`` runs the six controllers of the comparison on the positioning
and tracking tasks, stores each run (``runs/<scenario>/<controller>/``), draws the equivalents
of Figs. 2-9 and writes the claims table (``claims.md``, ``claims.json``): each quantitative
statement of those sections, the paper's words, our number, and whether it holds. Claims are
judged on our numbers as they come out; nothing is tuned toward the paper.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from .._io import write_text
from ..scenarios.paper import get_scenario, scenario_from_dict
from .runner import load_signals, run

__all__ = ["COMPARISON", "PARTS", "reproduce", "QUICK_DURATIONS"]

#: The six controllers of Figs. 3-12.
COMPARISON = ("smc-acc-pinv", "smc-acc-transpose", "continuous-vel",
              "smc-jerk-pinv", "smc-jerk-transpose", "continuous-acc")
#: Shortened run lengths of ``--quick`` (s).
QUICK_DURATIONS = {"positioning": 6.0, "tracking": 4.0}


def _one(job):
    scenario, controller, out = job
    summary, _ = run(scenario, controller, out=out)
    return scenario.name, controller, {k: v for k, v in summary.items() if k != "parameters"}


def run_all(out: Path, quick: bool, workers: int | None = None, log=print) -> dict:
    """Run every (scenario, controller) pair; return summaries by scenario.

    The runs are advanced together on the fast path (:func:`smcvs.sim.fast.simulate_batch`,
    ``workers`` parallel runs, default one per core); a run it does not support falls back to
    the reference loop. Each run is summarised and saved (``runs/<scenario>/<controller>/``)
    as soon as it is done.
    """
    from concurrent.futures import ThreadPoolExecutor

    from ..robot import KukaKR6R900
    from ..scenarios.paper import build_run
    from ..sim.fast import simulate_batch
    from .metrics import summarize
    from .runner import save_run

    jobs = []
    for name in ("positioning", "tracking"):
        sc = get_scenario(name)
        if quick:
            sc = scenario_from_dict(sc, {"duration": QUICK_DURATIONS[name]})
        for c in COMPARISON:
            jobs.append((sc, c, out / "runs" / name / c))
    robot = KukaKR6R900()
    setups = [build_run(sc, c, robot=robot) for sc, c, _ in jobs]
    job_of = {id(s): j for s, j in zip(setups, jobs)}
    summaries: dict = {"positioning": {}, "tracking": {}}
    start = time.perf_counter()
    done = []

    def finish(result, setup):
        sc, c, path = job_of[id(setup)]
        summary = summarize(result, setup, robot)
        saving.append(savers.submit(save_run, path, summary, result))
        s = {k: v for k, v in summary.items() if k != "parameters"}
        summaries[sc.name][c] = s
        done.append(c)
        i, el = len(done), time.perf_counter() - start
        log(f"[{i}/{len(jobs)}] {sc.name:<11} {c:<19} {s['status']:<6} "
            f"max|e|={s['max_error_norm']:.3e} final|e|={s['final_error_norm']:.3e} "
            f"({el:.0f} s elapsed, ~{el / i * (len(jobs) - i):.0f} s left)")

    saving: list = []
    with ThreadPoolExecutor(max_workers=2) as savers:  # zlib releases the GIL
        simulate_batch(setups, reduce=finish, threads=workers)
        for f in saving:
            f.result()
    return summaries


def _claim(cid, section, paper, ours, holds, note=""):
    return {"id": cid, "section": section, "paper": paper, "ours": ours,
            "holds": None if holds is None else bool(holds), "note": note}


def _maxnorm(a, b=None):
    d = a if b is None else a - b
    return float(np.linalg.norm(d, axis=1).max())


def claims(summaries: dict, sig: dict, quick: bool) -> list[dict]:
    """Evaluate the quantitative statements of Secs. 9.2 and 10.2 on our runs."""
    P, T = summaries["positioning"], summaries["tracking"]
    sp, st = sig["positioning"], sig["tracking"]
    out = []
    # --- Sec. 9.2, positioning
    dev = {c: P[c]["path_deviation"] for c in COMPARISON}
    pinv_like = ("smc-acc-pinv", "smc-jerk-pinv", "continuous-vel", "continuous-acc")
    out.append(_claim(
        "9.2-straight-line", "9.2 / Fig. 2",
        "the resulting camera trajectory in the 3D space is a straight line from the initial to "
        "the desired camera pose",
        "path deviation (mm): " + ", ".join(f"{c} {dev[c] * 1e3:.3g}" for c in COMPARISON),
        all(dev[c] < 1e-3 for c in pinv_like),
        "criterion: < 1 mm for the J+ laws and the continuous laws; J^T reported as it comes"))
    conv = {c: P[c]["final_error_norm"] / P[c]["initial_error_norm"] for c in COMPARISON}
    out.append(_claim(
        "9.2-converges", "9.2 / Figs. 3-4",
        "every controller reaches the goal position",
        "final/initial ||e||: " + ", ".join(f"{c} {conv[c]:.2e}" for c in COMPARISON),
        None if quick else all(conv[c] < 1e-2 and P[c]["status"] == "ok" for c in COMPARISON),
        "criterion: final ||e|| < 1 % of the initial one" +
        (" (not judged: --quick runs are too short to converge)" if quick else "")))
    for order, (p, t_, key) in {"acc": ("smc-acc-pinv", "smc-acc-transpose", "qd"),
                                "jerk": ("smc-jerk-pinv", "smc-jerk-transpose", "qdd")}.items():
        rel_u = _maxnorm(sp[p][key], sp[t_][key]) / _maxnorm(sp[p][key])
        rel_e = _maxnorm(sp[p]["e"], sp[t_]["e"]) / _maxnorm(sp[p]["e"])
        out.append(_claim(
            f"9.2-pinv-vs-transpose-{order}", "9.2 / Figs. 3-4",
            "the behavior of the position errors and joint velocities or accelerations is very "
            "similar when using J+ and J^T",
            f"{order}: max||{key}_pinv-{key}_T||/max||{key}_pinv|| = {rel_u:.3f}; "
            f"max||e_pinv-e_T||/max||e|| = {rel_e:.3f}",
            rel_u < 0.1 and rel_e < 0.1, "criterion: both relative differences < 10 %"))
        bp, bt = P[p]["phi_band"], P[t_]["phi_band"]
        out.append(_claim(
            f"9.2-band-{order}", "9.2 / Figs. 3-4",
            "the difference in the chattering band is due to the value used for u+ "
            "(u+ = 1 with J+, 3 with J^T)",
            f"{order}: steady max|phi_i| J+ {bp:.3e}, J^T {bt:.3e} (ratio {bt / bp:.2f}); "
            f"Ts*u+ (eq. 41) = {P[p]['chattering_band_eq41']:.1e} for J+",
            bt > bp and 0.5 <= bp / P[p]["chattering_band_eq41"] <= 2.0,
            "criterion: J^T band larger, J+ band within a factor 2 of Ts*u+. max|phi_i| exceeds "
            "Ts*u+ by the drift term Ts*|L_f phi_i| of each step (eq. 15)"))
    for order, (p, t_, c, key) in {"acc": ("smc-acc-pinv", "smc-acc-transpose", "continuous-vel", "qd"),
                                   "jerk": ("smc-jerk-pinv", "smc-jerk-transpose", "continuous-acc", "qdd")}.items():
        rel = _maxnorm(sp[p][key], sp[c][key]) / _maxnorm(sp[c][key])
        out.append(_claim(
            f"9.2-equivalence-{order}", "5.3 / Fig. 5",
            "in the SM phase, with the same initial conditions, the SMC and its continuous "
            "equivalent give the same joint velocities or accelerations",
            f"{p} vs {c}: max||{key}_sm-{key}_cont||/max||{key}_cont|| = {rel:.2e}",
            rel < 0.05, "criterion: < 5 %"))
    de = {o: (_maxnorm(sp[p]["e"], sp[c]["e"]), _maxnorm(sp[t_]["e"], sp[c]["e"]))
          for o, (p, t_, c) in {"acc": ("smc-acc-pinv", "smc-acc-transpose", "continuous-vel"),
                                "jerk": ("smc-jerk-pinv", "smc-jerk-transpose", "continuous-acc")}.items()}
    for o, (dp, dt_) in de.items():
        out.append(_claim(
            f"9.2-transpose-order-{o}", "9.2 / Fig. 5",
            "the norm of the tracking error [difference to the continuous law] increases around "
            "one order of magnitude when the transpose is used instead of the pseudoinverse",
            f"{o}: max||e_sm-e_cont|| J+ {dp:.2e}, J^T {dt_:.2e} (ratio {dt_ / dp:.1f})",
            3.0 <= dt_ / dp <= 30.0, "criterion: ratio in [3, 30]"))
    ra = de["acc"][0] / de["jerk"][0]
    out.append(_claim(
        "9.2-acc-vs-jerk", "9.2 / Fig. 5",
        "the differences are similar for the SMC using joint accelerations and joint jerks",
        f"max||e_sm-e_cont|| with J+: acc {de['acc'][0]:.2e}, jerk {de['jerk'][0]:.2e} "
        f"(ratio {ra:.2f})", 1 / 3 <= ra <= 3, "criterion: within a factor 3"))
    # --- Sec. 10.2, tracking
    e0 = {c: T[c]["initial_error_norm"] for c in COMPARISON}
    out.append(_claim(
        "10.1-on-surface", "10.1 vi",
        "the SMC starts on the sliding surface: e(0) = 0, e'(0) = e''(0) = 0",
        "||e(0)||: " + ", ".join(f"{c} {e0[c]:.1e}" for c in COMPARISON),
        all(v < 1e-10 for v in e0.values()), "q(0) refined by Newton steps (DESIGN.md sec. 4)"))
    mt = {c: T[c]["max_translation_error"] for c in COMPARISON}
    out.append(_claim(
        "10.2-below-0.7mm", "10.2 / Figs. 7-8",
        "the tracking errors are always lower than 0.7 millimeters",
        "max ||e_T|| (mm): " + ", ".join(f"{c} {mt[c] * 1e3:.3f}" for c in COMPARISON),
        mt["smc-acc-pinv"] < 7e-4 and mt["smc-jerk-pinv"] < 7e-4,
        "criterion: the J+ SMCs; J^T and continuous reported as they come out" +
        ("" if all(v < 7e-4 for v in mt.values()) else
         "; not every controller stays below 0.7 mm: see the numbers")))
    for o, (p, t_) in {"acc": ("smc-acc-pinv", "smc-acc-transpose"),
                       "jerk": ("smc-jerk-pinv", "smc-jerk-transpose")}.items():
        bp, bt = T[p]["phi_band"], T[t_]["phi_band"]
        out.append(_claim(
            f"10.2-band-{o}", "10.2 / Figs. 7-8",
            "the chattering band is greater when the transpose of the Jacobian is used",
            f"{o}: steady max|phi_i| J+ {bp:.2e} (Ts*u+ = {T[p]['chattering_band_eq41']:.1e}), "
            f"J^T {bt:.2e}", bt > bp))
    dq = {"acc": _maxnorm(st["smc-acc-pinv"]["qd"], st["continuous-vel"]["qd"]),
          "jerk": _maxnorm(st["smc-jerk-pinv"]["qdd"], st["continuous-acc"]["qdd"])}
    r = dq["acc"] / dq["jerk"]
    out.append(_claim(
        "10.2-fig9-similar", "10.2 / Fig. 9",
        "the differences [SMC vs continuous, in q' or q''] are similar for the SMC using joint "
        "accelerations and joint jerks",
        f"J+: max||q'_sm-q'_cont|| = {dq['acc']:.2e} rad/s, max||q''_sm-q''_cont|| = "
        f"{dq['jerk']:.2e} rad/s^2 (ratio {r:.2f})", 1 / 3 <= r <= 3,
        "criterion: within a factor 3 (different units, as in the paper's figure)"))
    return out


def write_claims(out: Path, rows: list[dict], meta: dict):
    write_text(out / "claims.json", json.dumps({"meta": meta, "claims": rows}, indent=2) + "\n")
    mark = {True: "yes", False: "**no**", None: "reported"}
    lines = ["# Claims of Secs. 9-11: the paper's words against our numbers", "",
             f"Generated by `smcvs reproduce{' --quick' if meta['quick'] else ''}` "
             f"(smcvs {meta['version']}, {meta['wall_time']:.0f} s: "
             + ", ".join(f"{k} {v:.0f} s" for k, v in meta.get("part_times", {}).items())
             + ").", "",
             "| id | section | the paper says | we get | holds | note |",
             "|---|---|---|---|---|---|"]
    cell = lambda x: str(x).replace("|", "\\|")
    for r in rows:
        lines.append(f"| {r['id']} | {cell(r['section'])} | {cell(r['paper'])} | "
                     f"{cell(r['ours'])} | {mark[r['holds']]} | {cell(r['note'])} |")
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


def _tagged(rows: list[dict], part: str) -> list[dict]:
    """Mark each claim row with the part of the reproduction that produced it."""
    for r in rows:
        r["part"] = part
    return rows


#: Parts of the reproduction, in order: Secs. 9-10.2, Sec. 10.3, Sec. 11, Sec. 7.4, Sec. 7.3.
PARTS = ("simulation", "robustness", "experiment", "torque", "adaptive")


def reproduce(out, quick: bool = False, workers: int | None = None, log=None,
              parts=PARTS) -> dict:
    """Run the reproduction into ``out``; return the claims table, summaries and metadata.

    ``parts`` selects among :data:`PARTS`; the claims table and ``meta.part_times`` (wall time
    of each part, s) cover the parts that ran.

    Parameters
    ----------
    out : str or Path
        Output directory (created if absent): ``runs/``, ``figures/``, ``claims.md``,
        ``claims.json`` and each part's summaries.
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
        ``"adaptive"``: Sec. 7.3); default all.

    Returns
    -------
    dict
        ``claims``: the claims-table rows (``id``, ``section``, ``paper``, ``ours``,
        ``holds``, ``note`` and the ``part`` that produced it); ``summaries``: the Secs.
        9-10.2 run summaries by scenario and controller (empty without ``"simulation"``);
        ``meta``: ``quick``, ``version``, ``wall_time``, ``parts``, ``part_times`` and the
        run ``durations``, among others.

    Raises
    ------
    ParameterError
        If a name in ``parts`` is not in :data:`PARTS` (before anything runs).
    """
    from .. import __version__
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for p in parts:
        if p not in PARTS:
            from ..errors import ParameterError
            raise ParameterError("parts", p, f"must be among {', '.join(PARTS)}")
    start = time.perf_counter()
    rows, times, summaries = [], {}, {}

    def timed(name, fn):
        t0 = time.perf_counter()
        result = fn()
        times[name] = time.perf_counter() - t0
        log(f"reproduce: {name} done in {times[name]:.0f} s")
        return result

    if "simulation" in parts:
        def simulation():
            summ = run_all(out, quick, workers, log)
            sig = {s: {c: load_signals(out / "runs" / s / c) for c in COMPARISON}
                   for s in ("positioning", "tracking")}
            got = claims(summ, sig, quick)
            from ..scenarios.paper import make_oracle
            from .theory import claim_rows as theory_rows
            scen = {s: get_scenario(s) for s in ("positioning", "tracking")}
            got += theory_rows({(s, c): sig[s][c] for s in scen
                                for c in ("smc-acc-pinv", "smc-jerk-pinv")},
                               scen, {s: make_oracle(scen[s]) for s in scen})
            figures(out, sig)
            write_text(out / "summaries.json", json.dumps(summ, indent=2) + "\n")
            return summ, got
        summaries, got = timed("simulation", simulation)
        rows += _tagged(got, "simulation")
    if "robustness" in parts:
        from .robustness import robustness_study
        robust = timed("robustness", lambda: robustness_study(out, quick=quick, workers=workers,
                                                              log=log))
        rows += _tagged(robust["claims"], "robustness")
        write_text(out / "robustness.json", json.dumps(
            {"single": robust["single"], "combined": robust["combined"]}, indent=2) + "\n")
    if "experiment" in parts:
        from .experiment import reproduce_experiments
        rows += _tagged(timed("experiment", lambda: reproduce_experiments(
            out, quick=quick, workers=workers, log=log)), "experiment")
    if "torque" in parts:
        from .torque import torque_study
        rows += _tagged(timed("torque", lambda: torque_study(
            out, quick=quick, workers=workers, log=log)), "torque")
    if "adaptive" in parts:
        from .adaptive import adaptive_study
        rows += _tagged(timed("adaptive", lambda: adaptive_study(
            out, quick=quick, workers=workers, log=log)), "adaptive")
    from .report import environment, write_report
    meta = {"quick": quick, "version": __version__, "wall_time": time.perf_counter() - start,
            "parts": list(parts), "part_times": times, "environment": environment(),
            "durations": {s: get_scenario(s).duration if not quick else QUICK_DURATIONS[s]
                          for s in ("positioning", "tracking")}}
    write_claims(out, rows, meta)
    log(f"report: {write_report(out)}")
    log(f"claims: {sum(r['holds'] is True for r in rows)} hold, "
        f"{sum(r['holds'] is False for r in rows)} do not, "
        f"{sum(r['holds'] is None for r in rows)} reported -> {out / 'claims.md'}")
    return {"claims": rows, "summaries": summaries, "meta": meta}
