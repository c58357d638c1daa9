"""The claims of the "beyond the paper" part (issue 16), from a ``beyond.json`` result.

:func:`beyond_claims` turns :func:`smcvs.study.beyond.beyond_study`'s ensembles into rows of
the claims table (:class:`smcvs.study.claims.Claim`), one a must-hold case of issue 16, each
judged member by member (noise seeds on the twin, ``q(0)`` perturbations on Sec. 10):

``beyond-tilt-noise-<sigma>px``
    the physics first: the per-frame tilt noise of the IPPE + LM pose against the issue's
    estimate (about 2, 5 and 11 mrad at 0.1, 0.25 and 0.5 px; within x1.5 either way);
``beyond-11.2-positioning-<configuration>``, ``beyond-11.2-tracking-*``, ``beyond-11.3-jacobian-*``
    the paper's three experimental claims (Secs. 11.2-11.3) at 0.25 px centroid noise, on the
    **true** error (the measured one beside it), for every law x estimator on the twin, the
    paper's configuration (``smc-acc-pinv`` + ``backward-euler``, IIR pole 0.4) among them;
``beyond-0.25px-one-configuration``
    at least one configuration meets all three on every seed: the configuration with the most
    seeds meeting all three (a fixed choice over the seeds, not one per seed);
``beyond-0.25px-one-configuration-held-out``
    that configuration, run again on fresh noise seeds it was not chosen on (the full study);
``beyond-degrade-<sigma>px-<law>-<estimator>``
    the same claims at 0.5 and 1 px: how far each configuration degrades;
``beyond-tv-sec10-<law>``, ``beyond-tv-twin-<task>-<law>-<estimator>``
    a higher-order law cuts the command's total variation at least x10 against the paper's
    sign law of the same order, with max ``||e_T||`` within x1.5 (Sec. 10 tracking; the twin
    at 0.25 px, same seed, same estimator); ``beyond-tv-twin-exact-*`` the same on the twin
    without noise (exact dots), the part of the row that the image noise does not decide;
    ``beyond-tv-sec9-<law>`` reports the same numbers and the reaching times on the Sec. 9
    positioning task (no criterion);
``beyond-tv-steady-sec10-<law>``, ``beyond-tv-steady-twin-[exact-]<task>-<law>-<estimator>``
    the same criterion on the steady window's total variation (``tv_steady_per_s``, the
    window of ``e_T``: :data:`smcvs.study.beyond.STEADY_FROM`), since chattering is a
    steady-state quantity. The whole-run rows stay, with their own verdicts: the whole run
    includes the commanded reaching motion, whose total variation a smooth law has too (on
    the positioning twin, noise-free, it is most of the higher-order laws' whole-run TV);
``beyond-robust-<law>-<case>``
    under each Sec. 10.3 error the law's max ``||e||`` stays within x3 of its error-free run.

A quick study's positioning runs are too short to converge: those rows are reported, not
judged. Nothing here is tuned toward a verdict.
"""

from __future__ import annotations

import math

from .beyond import (ACCURACY_FACTOR, JACOBIAN, JACOBIAN_ERROR, PAPER_NOISE, POSITIONING,
                     STEADY_FROM, TRACKING, TV_FACTOR, TWIN_LAWS, all_three, sign_law,
                     twin_key)
from .claims import Claim, Number

__all__ = ["beyond_claims", "ISSUE_TILT_NOISE", "PAPER_NOISE", "PAPER_CONFIGURATION"]

#: The issue's estimate of the per-frame tilt noise (rad) by centroid noise (px).
ISSUE_TILT_NOISE = {0.1: 2e-3, 0.25: 5e-3, 0.5: 11e-3}
#: The paper's own configuration on the twin (law, estimator).
PAPER_CONFIGURATION = ("smc-acc-pinv", "backward-euler")
_T, _P = "experiment-tracking", "experiment-positioning"
#: The two TV measures of the TV rows: (metric of :func:`smcvs.study.beyond.run_metrics`, row
#: prefix, what it covers). The whole run's keeps its rows; the steady window's has its own.
_TV_METRICS = (("tv_per_s", "tv-", ""), ("tv_steady_per_s", "tv-steady-", "steady window"))


def _tv_unit(law: str) -> str:
    """The unit of a law's command total variation per second (``q'_c`` or ``q''_c``)."""
    return "rad/s per s" if law.split("-")[1] == "vel" else "rad/s^2 per s"


def _ratio(a, b):
    return a / b if b > 0 else math.inf


def beyond_claims(res: dict) -> list:
    """The claims of the beyond part (see the module notes).

    Parameters
    ----------
    res : dict
        What :func:`smcvs.study.beyond.beyond_study` returned (or ``beyond.json`` read back).

    Returns
    -------
    list of Claim
    """
    quick, tw, n = bool(res["quick"]), res["twin"], res["seeds"]
    ests, scens, noise = res["estimators"], res["twin_scenarios"], res["noise_px"]
    laws = list(res.get("twin_laws", TWIN_LAWS))  # a beyond.json before the velocity laws
    configs = [(law, est) for law in laws for est in ests]
    qnote = " Not judged: --quick positioning runs (15 s) are too short to converge." \
        if quick else ""
    ens = f" Ensemble of {n} noise seeds (0-{n - 1}), the same seeds for every configuration."
    V = lambda key, m: tw[key]["values"][m]
    ok = lambda key: [s == "ok" for s in tw[key]["status_each"]]
    out = []
    # --- the physics first: tilt noise per frame
    ref_scen = _P if _P in scens else _T
    for s in [x for x in noise if x > 0]:
        key = twin_key(ref_scen, *PAPER_CONFIGURATION, s)
        tilt, est = V(key, "tilt_noise"), ISSUE_TILT_NOISE.get(s)
        out.append(Claim(
            f"beyond-tilt-noise-{s:g}px", "beyond / 11.1 (pose from IPPE + LM)",
            f"i.i.d. centroid noise of {s:g} px gives about "
            + (f"{est * 1e3:g} mrad" if est else "(no estimate in the issue)")
            + " of tilt noise per frame (the square of 0.17 m at about 0.5 m, Fu = 710 px)",
            [Number(f"tilt noise per frame at {s:g} px", tilt, "mrad", 1e3, ".2f"),
             Number("std of the pose's rotation-error angle", V(key, "pose_rotation_std"),
                    "mrad", 1e3, ".2f")],
            f"each seed: within x1.5 of {est * 1e3:g} mrad" if est else "",
            [est / 1.5 <= x <= 1.5 * est for x in tilt] if est else None,
            "tilt noise = RMS of the rotation angle of the pose-estimation error over sqrt(2) "
            f"(the per-axis std of the two tilt axes), over the frames of {ref_scen} with "
            f"{'+'.join(PAPER_CONFIGURATION)}." + ens))
    # --- the paper's claims at 0.25 px on the true error, every configuration
    s = PAPER_NOISE
    meets: dict = {}
    for law, est in configs:
        c = f"{law}-{est}"
        per_task = []
        if _P in scens:
            key = twin_key(_P, law, est, s)
            p = [a and t < POSITIONING[0] and r < POSITIONING[1]
                 for a, t, r in zip(ok(key), V(key, "e_Ti"), V(key, "e_Ri"))]
            per_task.append(None if quick else p)
            out.append(Claim(
                f"beyond-11.2-positioning-{c}", f"beyond / 11.2 ({s:g} px centroid noise)",
                "the robot goal position is reached with e_T,i < 5 mm and e_R,i < 0.002 rad",
                [Number(f"true steady max |e_T,i|, {law} + {est}", V(key, "e_Ti"), "mm", 1e3,
                        ".2f"),
                 Number("true steady max |e_R,i|", V(key, "e_Ri"), "mrad", 1e3, ".2f"),
                 Number("measured steady max |e_T,i|", V(key, "e_Ti_meas"), "mm", 1e3, ".2f"),
                 Number("measured steady max |e_R,i|", V(key, "e_Ri_meas"), "mrad", 1e3,
                        ".2f"),
                 Number("command TV", V(key, "tv_per_s"), _tv_unit(law), fmt=".3g")],
                "each seed: status ok, true max |e_T,i| < 5 mm and |e_R,i| < 2 mrad over the "
                f"last {-STEADY_FROM[_P]:g} s",
                None if quick else p,
                "true error from the simulated state; measured = the filtered error the "
                "controller saw." + ens + qnote))
        if _T in scens:
            key = twin_key(_T, law, est, s)
            p = [a and t < TRACKING[0] and r < TRACKING[1]
                 for a, t, r in zip(ok(key), V(key, "e_Ti_all"), V(key, "e_Ri_all"))]
            per_task.append(p)
            out.append(Claim(
                f"beyond-11.2-tracking-{c}", f"beyond / 11.2 ({s:g} px centroid noise)",
                "the tracking errors are relatively small: below 0.01 m or radians",
                [Number(f"true max |e_T,i|, {law} + {est}", V(key, "e_Ti_all"), "mm", 1e3,
                        ".2f"),
                 Number("true max |e_R,i|", V(key, "e_Ri_all"), "mrad", 1e3, ".2f"),
                 Number(f"true max |e_T,i| for t >= {STEADY_FROM[_T]:g} s", V(key, "e_Ti"),
                        "mm", 1e3, ".2f"),
                 Number(f"true max |e_R,i| for t >= {STEADY_FROM[_T]:g} s", V(key, "e_Ri"),
                        "mrad", 1e3, ".2f"),
                 Number(f"measured max |e_R,i| for t >= {STEADY_FROM[_T]:g} s",
                        V(key, "e_Ri_meas"), "mrad", 1e3, ".2f"),
                 Number("command TV", V(key, "tv_per_s"), _tv_unit(law), fmt=".3g")],
                "each seed: status ok, true max |e_T,i| < 0.01 m and |e_R,i| < 0.01 rad over "
                "the whole run (the paper: always)",
                p, "true error from the simulated state; measured = the filtered error the "
                "controller saw." + ens))
            key = twin_key(_T, law, est, s, jacobian=True)
            p = [a and t < JACOBIAN[0] and r < JACOBIAN[1]
                 for a, t, r in zip(ok(key), V(key, "e_Ti_all"), V(key, "e_Ri_all"))]
            per_task.append(p)
            out.append(Claim(
                f"beyond-11.3-jacobian-{c}", f"beyond / 11.3 ({s:g} px centroid noise)",
                f"with a {JACOBIAN_ERROR:.0%} signed error in the Jacobian the SMC tracking "
                "errors are always below 0.010 m and 0.020 rad",
                [Number(f"j_e = 30 %: true max |e_T,i|, {law} + {est}", V(key, "e_Ti_all"),
                        "mm", 1e3, ".2f"),
                 Number("j_e = 30 %: true max |e_R,i|", V(key, "e_Ri_all"), "mrad", 1e3,
                        ".2f"),
                 Number("j_e = 30 %: measured max |e_R,i|", V(key, "e_Ri_meas"), "mrad",
                        1e3, ".2f")],
                "each seed: status ok, true max |e_T,i| < 0.010 m and |e_R,i| < 0.020 rad "
                "over the whole run",
                p, "the Jacobian error of the Sec. 11 part (J + j_e P o |J|)." + ens))
        meets[(law, est)] = per_task
    if meets and not quick:
        allof = {cfg: [all(x) for x in zip(*pt)] for cfg, pt in meets.items()}
        best = max(configs, key=lambda cfg: (sum(allof[cfg]), -configs.index(cfg)))
        paper = PAPER_CONFIGURATION
        nums = []
        for cfg, tag in ((best, "best"), (paper, "the paper's")):
            lab = f"{cfg[0]} + {cfg[1]}"
            for scen, m1, m2, what in ((_P, "e_Ti", "e_Ri", "positioning steady"),
                                       (_T, "e_Ti_all", "e_Ri_all", "tracking"),
                                       (_T + "+j", "e_Ti_all", "e_Ri_all", "j_e = 30 %")):
                if scen == _P and _P not in scens:
                    continue
                key = (twin_key(_T, *cfg, s, jacobian=True) if scen.endswith("+j")
                       else twin_key(scen, *cfg, s))
                nums.append(Number(f"{tag} ({lab}): {what} true max |e_T,i|", V(key, m1),
                                   "mm", 1e3, ".2f"))
                nums.append(Number(f"{tag}: {what} true max |e_R,i|", V(key, m2), "mrad", 1e3,
                                   ".2f"))
        out.append(Claim(
            "beyond-0.25px-one-configuration", f"beyond / 11.2-11.3 ({s:g} px)",
            "(issue 16) at least one sliding-mode configuration meets all three experimental "
            "claims on the true error: positioning < 5 mm and < 2 mrad, tracking < 1 cm and "
            "< 0.01 rad, with the 30 % Jacobian error < 10 mm / 20 mrad",
            nums, "the configuration with the most seeds meeting all three, each seed: all "
            "three rows' criteria", allof[best],
            "seeds meeting all three, by configuration: " + ", ".join(
                f"{a} + {b} {sum(allof[(a, b)])}/{len(allof[(a, b)])}" for a, b in configs)
            + "." + ens))
    ho = res.get("held_out")
    if ho:
        law, est = ho["configuration"]
        tho, seeds = ho["twin"], ho["seeds"]
        per = all_three(tho, law, est)
        Vh = lambda key, m: tho[key]["values"][m]
        nums = [Number(f"held-out seeds, {law} + {est}: positioning steady true max |e_T,i|",
                       Vh(twin_key(_P, law, est, s), "e_Ti"), "mm", 1e3, ".2f"),
                Number("positioning steady true max |e_R,i|",
                       Vh(twin_key(_P, law, est, s), "e_Ri"), "mrad", 1e3, ".2f"),
                Number("tracking true max |e_T,i|", Vh(twin_key(_T, law, est, s), "e_Ti_all"),
                       "mm", 1e3, ".2f"),
                Number("tracking true max |e_R,i|", Vh(twin_key(_T, law, est, s), "e_Ri_all"),
                       "mrad", 1e3, ".2f"),
                Number("j_e = 30 % true max |e_T,i|",
                       Vh(twin_key(_T, law, est, s, True), "e_Ti_all"), "mm", 1e3, ".2f"),
                Number("j_e = 30 % true max |e_R,i|",
                       Vh(twin_key(_T, law, est, s, True), "e_Ri_all"), "mrad", 1e3, ".2f")]
        failed = {k: [sd for sd, x in zip(seeds, v) if not x]
                  for k, v in per.items() if k != "all"}
        out.append(Claim(
            "beyond-0.25px-one-configuration-held-out", f"beyond / 11.2-11.3 ({s:g} px)",
            "(issue 16) the same, for the configuration chosen on the study's seeds, on noise "
            "seeds it was not chosen on",
            nums, "each held-out seed: all three claims (the criteria of the rows above)",
            per["all"],
            f"{law} + {est}, chosen on seeds 0-{n - 1} (beyond-0.25px-one-configuration), run "
            f"again on seeds {seeds[0]}-{seeds[-1]}; seeds failing each claim: "
            + ", ".join(f"{k} {len(v)}" + (f" ({', '.join(map(str, v))})" if v else "")
                        for k, v in failed.items()) + "."))
    # --- degradation at 0.5 and 1 px
    for s in [x for x in noise if x > PAPER_NOISE]:
        for law, est in configs:
            nums, passes = [], None
            if _T in scens:
                key = twin_key(_T, law, est, s)
                nums += [Number(f"tracking true max |e_T,i|, {law} + {est}", V(key, "e_Ti_all"),
                                "mm", 1e3, ".2f"),
                         Number("tracking true max |e_R,i|", V(key, "e_Ri_all"), "mrad", 1e3,
                                ".2f")]
                passes = [a and t < TRACKING[0] and r < TRACKING[1]
                          for a, t, r in zip(ok(key), V(key, "e_Ti_all"), V(key, "e_Ri_all"))]
            if _P in scens:
                key = twin_key(_P, law, est, s)
                nums += [Number("positioning true steady max |e_T,i|", V(key, "e_Ti"), "mm",
                                1e3, ".2f"),
                         Number("positioning true steady max |e_R,i|", V(key, "e_Ri"), "mrad",
                                1e3, ".2f")]
                pp = [a and t < POSITIONING[0] and r < POSITIONING[1]
                      for a, t, r in zip(ok(key), V(key, "e_Ti"), V(key, "e_Ri"))]
                passes = pp if passes is None else [a and b for a, b in zip(passes, pp)]
            out.append(Claim(
                f"beyond-degrade-{s:g}px-{law}-{est}", f"beyond / 11.2 ({s:g} px centroid noise)",
                "(issue 16) at 0.5 and 1 px: how far each configuration degrades (the paper's "
                "tracking and positioning bounds)",
                nums, "each seed: tracking < 0.01 m and 0.01 rad over the run, positioning < 5 "
                "mm and 2 mrad over the last 5 s (true error)", None if quick else passes,
                ens.strip()))
    # --- total variation: higher-order law against the sign law of the same order; the whole
    # run's (tv_per_s) and, in rows of their own, the steady window's (tv_steady_per_s)
    for metric, pre, window in _TV_METRICS:
        for hosm, sign in res["pairs"]:
            a, b = res["sec10"][hosm], res["sec10"][sign]
            if metric not in a["values"] or metric not in b["values"]:
                continue  # a beyond.json from before the steady-window metric
            tv = [_ratio(y, x) for x, y in zip(a["values"][metric], b["values"][metric])]
            er = [_ratio(x, y) for x, y in zip(a["values"]["e_T_all"], b["values"]["e_T_all"])]
            good = [sa == sb == "ok" for sa, sb in zip(a["status_each"], b["status_each"])]
            out.append(Claim(
                f"beyond-{pre}sec10-{hosm}", "beyond / 10.2 (tracking, exact measurements)",
                f"(issue 16) {hosm} reduces the command's total variation at least "
                f"{TV_FACTOR:g}x against {sign}, at equal or better accuracy (max e_T within "
                f"{ACCURACY_FACTOR:g}x)",
                [Number(f"TV {sign} / TV {hosm}" + (f" ({window})" if window else ""), tv,
                        fmt=".3g"),
                 Number(f"max ||e_T|| {hosm} / {sign}", er, fmt=".3g"),
                 Number(f"TV {hosm}", a["values"][metric], "per s", fmt=".3g"),
                 Number(f"TV {sign}", b["values"][metric], "per s", fmt=".3g"),
                 Number(f"max ||e_T||, {hosm}", a["values"]["e_T_all"], "mm", 1e3, ".4f"),
                 Number(f"max ||e_T||, {sign}", b["values"]["e_T_all"], "mm", 1e3, ".4f")],
                f"each member: both runs ok, TV ratio >= {TV_FACTOR:g} and e_T ratio <= "
                f"{ACCURACY_FACTOR:g}",
                [g and t >= TV_FACTOR and e <= ACCURACY_FACTOR
                 for g, t, e in zip(good, tv, er)],
                "TV = sum_k ||u_k - u_(k-1)||_1 / T of the command"
                + (f" over the {window} (that of e_T)" if window else "")
                + f" (same order for both laws); ensemble of {len(tv)} runs (q(0) perturbed "
                "at the 1e-9 rad level)."))
    for hosm, sign in res["pairs"]:
        a, b = res.get("sec9", {}).get(hosm), res.get("sec9", {}).get(sign)
        if a is None or b is None:
            continue
        out.append(Claim(
            f"beyond-tv-sec9-{hosm}", "beyond / 9.2 (positioning, exact measurements)",
            f"(not a must-hold: the Sec. 9 positioning task) {hosm} against {sign}",
            [Number(f"TV {sign} / TV {hosm}", [_ratio(b["tv_per_s"], a["tv_per_s"])],
                    fmt=".3g"),
             Number(f"TV {hosm}", [a["tv_per_s"]], "per s", fmt=".3g"),
             Number(f"TV {sign}", [b["tv_per_s"]], "per s", fmt=".3g"),
             Number(f"reaching time {hosm}", [a["reaching_time"]], "s", fmt=".2f"),
             Number(f"reaching time {sign}", [b["reaching_time"]], "s", fmt=".2f"),
             Number(f"steady max ||e_T|| {hosm}", [a["e_T"]], "mm", 1e3, ".4f"),
             Number(f"steady max ||e_T|| {sign}", [b["e_T"]], "mm", 1e3, ".4f")], "", None,
            "reported; nominal run; steady = the last 5 s of the 30 s run; reaching time = "
            "the first time after which ||e|| stays below 1.2 x its steady maximum."))
    levels = [(PAPER_NOISE, "")] + ([(0.0, "exact-")] if 0.0 in noise else [])
    for (metric, pre, window), (sig, tag), scen, law, est in [
            (m, lv, sc, la, es) for m in _TV_METRICS for lv in levels for sc in scens
            for la in laws if not la.startswith("smc-") for es in ests]:
        sign = sign_law(law)
        unit = _tv_unit(law)
        a, b = tw[twin_key(scen, law, est, sig)], tw[twin_key(scen, sign, est, sig)]
        if metric not in a["values"] or metric not in b["values"]:
            continue  # a beyond.json from before the steady-window metric
        tv = [_ratio(y, x) for x, y in zip(a["values"][metric], b["values"][metric])]
        er = [_ratio(x, y) for x, y in zip(a["values"]["e_T"], b["values"]["e_T"])]
        good = [sa == sb == "ok" for sa, sb in zip(a["status_each"], b["status_each"])]
        task = scen.split("-", 1)[1]
        judged = not (quick and scen == _P)
        steady = f"t >= {STEADY_FROM[scen]:g} s" if STEADY_FROM[scen] >= 0 else \
            f"the last {-STEADY_FROM[scen]:g} s"
        out.append(Claim(
            f"beyond-{pre}twin-{tag}{task}-{law}-{est}",
            f"beyond / 11 ({task} twin, {sig:g} px"
            + (": exact dots, the noise-free part of the row)" if sig == 0 else ")"),
            f"(issue 16) {law} reduces the command's total variation at least "
            f"{TV_FACTOR:g}x against {sign} (same estimator, {est}), at equal or "
            f"better accuracy (max e_T within {ACCURACY_FACTOR:g}x)",
            [Number(f"TV {sign} / TV {law}, {est}" + (f" ({window})" if window else ""),
                    tv, fmt=".3g"),
             Number(f"steady max ||e_T|| {law} / {sign}", er, fmt=".3g"),
             Number(f"TV {law}", a["values"][metric], unit, fmt=".3g"),
             Number(f"TV {sign}", b["values"][metric], unit, fmt=".3g")],
            f"each seed: both runs ok, TV ratio >= {TV_FACTOR:g} and e_T ratio <= "
            f"{ACCURACY_FACTOR:g} (true error, steady window)",
            [g and t >= TV_FACTOR and e <= ACCURACY_FACTOR
             for g, t, e in zip(good, tv, er)] if judged else None,
            (f"TV over the {window} ({steady}, the window of e_T); " if window else "")
            + ("one deterministic run (no noise)." if sig == 0 else
               "paired by noise seed." + ens) + (qnote if not judged else "")))
    # --- robustness of every new law (Sec. 10.3 errors, x3)
    for r in res["robustness"]:
        out.append(Claim(
            f"beyond-robust-{r['law']}-{r['case']}", "beyond / 10.3 (tracking)",
            f"(issue 16) every new law keeps the paper's robustness result: under the "
            f"'{r['case']}' error its max ||e|| stays within x3 of its error-free run",
            [Number(f"max ||e|| with / without the error, {r['law']}", r["ratio"], fmt=".2f"),
             Number("max ||e|| with the error", r["max_error_norm"], "mm", 1e3, ".4f"),
             Number("max ||e|| without", r["ideal"], "mm", 1e3, ".4f")],
            "each member: both runs ok and ratio <= 3", r["holds"],
            "each error alone at the paper's magnitude (smcvs.study.robustness.CASES); "
            f"ensemble of {len(r['members'])} runs with q(0) perturbed at the 1e-9 rad level, "
            "each paired with its error-free run"
            + (f"; --quick: {res['conditions']['sec10']}" if quick else "") + "."))
    return out


def reproduce_beyond(out, quick: bool = False, workers: int | None = None, log=None) -> list:
    """The "beyond" part of ``smcvs reproduce``: the study, its figures, its claims.

    Parameters
    ----------
    out : str or Path
        The reproduction folder: ``beyond.json`` and ``figures/beyond_noise_*.png`` go there.
    quick : bool
        The quick study (:data:`smcvs.study.beyond.QUICK`).
    workers : int, optional
        Parallel processes (default one a core).
    log : callable, optional
        ``log(message)`` for progress.

    Returns
    -------
    list of Claim
        :func:`beyond_claims` of the study.
    """
    from pathlib import Path

    from ..plots.beyond import noise_chattering_figure, noise_error_figure  # stored numbers only
    from .beyond import beyond_study
    out = Path(out)
    res = beyond_study(out, quick=quick, workers=workers, log=log)
    twin = res["twin"]
    noise_error_figure(twin, out / "figures" / "beyond_noise_errors.png")
    noise_chattering_figure(twin, out / "figures" / "beyond_noise_chattering.png")
    return beyond_claims(res)
