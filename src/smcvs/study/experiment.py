"""The digital twin of the paper's experiments (Sec. 11): runs, figures, claims.

``run_experiment(name, controller, errors=None, overrides=None, out=None)`` runs one multi-rate
scenario of :mod:`smcvs.scenarios.experiment` and returns ``(summary, result)``; the summary has
the fields of :func:`smcvs.study.metrics.summarize` (computed on the error the controller saw,
the measured and filtered one, as the paper's figures show) plus the twin's own fields (the
true error, per-component steady errors, pose-estimation noise, timing). With ``out`` it writes
``summary.json``, ``signals.npz`` (the :class:`~smcvs.sim.loop.SimResult` arrays plus the twin's
extra arrays) and the run's figures.
The exact-vision 1 kHz runs (IBVS, eye-to-hand) run on the compiled path of
:mod:`smcvs.sim.fast_multirate` (``engine='fast'``, the default), the eye-in-hand PBVS twin in
the fast twin's vision (``'centroids'``, the reproduction's) or with exact dots and centroid
noise (the ``beyond`` study's runs) on that of :mod:`smcvs.sim.fast_twin`; the summary's
``engine`` says which loop ran, and ``engine_note`` why the compiled one did not.

``reproduce_experiments(out, quick=False)`` runs positioning and tracking x {smc-acc-pinv,
continuous-vel} x {no error, jacobian=0.3}, the continuous law also with the feed-forward of the
known target motion on the tracking task, the SMC positioning without pixel noise (a
sensitivity run), and the IBVS and eye-to-hand positioning runs; it
repeats each run for every member of an ensemble (pixel-noise seed and q(0) perturbed,
:mod:`smcvs.study.claims`), draws the equivalents of Figs. 14-18 into ``out/figures/`` from the
nominal member and returns the claims of Secs. 11.2-11.3 judged on the ensemble. Claims are judged on our numbers
as they come out; nothing is tuned toward the paper.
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
from .._validate import choice
from ..errors import ParameterError
from ..robot import KukaKR6R900
from ..scenarios.experiment import build_experiment, experiment_from_dict, get_experiment
from ..sim.model_errors import ModelErrors
from ..sim.fast_multirate import multirate_supported, simulate_multirate_fast
from ..sim.fast_twin import simulate_twin_fast, twin_supported
from ..sim.multirate import simulate_multirate
from .claims import jsonable
from .metrics import summarize

__all__ = ["run_experiment", "reproduce_experiments", "EXPERIMENT_RUNS", "QUICK_OVERRIDES",
           "load_experiment_signals", "REPRODUCTION_VISION"]

#: Engines of :func:`run_experiment`.
ENGINES = ("fast", "reference")
#: Shortened conditions of ``quick=True`` (the claims that need converged runs are not judged).
QUICK_OVERRIDES = {
    "experiment-positioning": {"duration": 3.0},
    "experiment-tracking": {"duration": 3.0},
    "ibvs-positioning": {"duration": 1.5},
    "eye-to-hand-positioning": {"duration": 1.5},
}
#: Vision mode of the reproduction's image runs: the fast twin (``'centroids'``: the dot
#: centroids from the projected discs with the pixel noise's centroid noise, no image; see
#: :class:`smcvs.sim.multirate.Vision`), checked against the image path in
#: tests/test_fast_twin.py; ``'image'`` renders, tracks and estimates every frame.
REPRODUCTION_VISION = "centroids"
#: Steady-state window (s) at the end of a run for the "goal reached" figures.
STEADY_WINDOW = 5.0
JACOBIAN_ERROR = 0.3

#: (label, scenario, controller, errors, overrides) of the reproduction.
EXPERIMENT_RUNS = tuple(
    [(f"{s}/{c}" + ("+jacobian" if j else ""), s, c, {"jacobian": JACOBIAN_ERROR} if j else {}, {})
     for s in ("experiment-positioning", "experiment-tracking")
     for c in ("smc-acc-pinv", "continuous-vel") for j in (False, True)]
    + [(f"experiment-tracking/continuous-vel-feedforward" + ("+jacobian" if j else ""),
        "experiment-tracking", "continuous-vel", {"jacobian": JACOBIAN_ERROR} if j else {},
        {"target_motion": "feedforward"}) for j in (False, True)]
    + [("experiment-positioning/smc-acc-pinv-noise-free", "experiment-positioning",
        "smc-acc-pinv", {}, {"noise_sigma": 0.0})]
    + [("ibvs-positioning/smc-acc-pinv", "ibvs-positioning", "smc-acc-pinv", {}, {}),
       ("eye-to-hand-positioning/smc-acc-pinv", "eye-to-hand-positioning", "smc-acc-pinv", {},
        {})])


def _errors(errors) -> ModelErrors:
    if errors is None:
        return ModelErrors()
    if isinstance(errors, ModelErrors):
        return errors
    if isinstance(errors, dict):
        return ModelErrors.from_mapping(errors)
    raise ParameterError("errors", errors, "must be a ModelErrors or a {name: value} mapping")


def _steady(x, t, window):
    sel = t >= t[-1] - window if len(t) else slice(0)
    return float(np.abs(x[sel]).max()) if len(t) else math.nan


def summarize_experiment(result, setup, robot) -> dict:
    """:func:`~smcvs.study.metrics.summarize` plus the twin's fields."""
    out = summarize(result, setup, robot)
    sc = setup.scenario
    x = result.extra
    t, e, et = result.t, result.e, x["e_true"]
    n = len(t)
    pbvs = setup.task.m == 6

    def comp(a, lo, hi):
        return _steady(a[:, lo:hi], t, STEADY_WINDOW) if n else math.nan

    pe = x["pose_error"]
    out.update({
        "task": sc.task,
        "section": sc.section,
        "target_motion": setup.parameters["target_motion"],
        "initial_time": float(t[0]) if n else math.nan,
        "max_abs_rotation_component": float(np.abs(e[:, 3:]).max()) if n and pbvs else None,
        "steady_window": STEADY_WINDOW,
        "steady_max_abs_translation_component": comp(e, 0, 3) if pbvs else None,
        "steady_max_abs_rotation_component": comp(e, 3, 6) if pbvs else None,
        "final_abs_error_components": np.abs(e[-1]).tolist() if n else [],
        "true": {
            "max_error_norm": float(np.linalg.norm(et, axis=1).max()) if n else math.nan,
            "final_error_norm": float(np.linalg.norm(et[-1])) if n else math.nan,
            "max_abs_translation_component": float(np.abs(et[:, :3]).max()) if n and pbvs else None,
            "max_abs_rotation_component": float(np.abs(et[:, 3:]).max()) if n and pbvs else None,
            "steady_max_abs_translation_component": comp(et, 0, 3) if pbvs else None,
            "steady_max_abs_rotation_component": comp(et, 3, 6) if pbvs else None,
        },
        "vision_frames": int(x["frames"]),
        "rejected_frames": dict(x.get("rejected_frames", {})),
        "pose_estimation_error": {
            "translation_mean": float(pe[:, 0].mean()) if len(pe) else math.nan,
            "translation_std": float(pe[:, 0].std()) if len(pe) else math.nan,
            "rotation_mean": float(pe[:, 1].mean()) if len(pe) else math.nan,
            "rotation_std": float(pe[:, 1].std()) if len(pe) else math.nan,
        },
        "min_dot_border_distance_px": _border_distance(x["uv"], setup.vision.camera),
        "timing": {"server": sc.server_period, "control": sc.ts, "vision": sc.vision_period,
                   "delay": sc.delay, "axis_tau": sc.axis_tau, "filter_pole": sc.filter_pole},
        "image": {"mode": sc.vision, "width": setup.vision.camera.width,
                  "height": setup.vision.camera.height, "noise_sigma": sc.noise_sigma,
                  "blur_sigma": sc.blur_sigma, "dot_radius": sc.dot_radius},
    })
    return out


def _border_distance(uv, cam) -> float:
    if not len(uv):
        return math.nan
    d = np.minimum.reduce([uv[..., 0], uv[..., 1], cam.width - 1 - uv[..., 0],
                           cam.height - 1 - uv[..., 1]])
    return float(np.nanmin(d))


def run_experiment(name: str, controller: str, errors=None, overrides: dict | None = None,
                   out=None, progress=None, robot=None, figures: bool = True,
                   engine: str = "fast"):
    """Run one scenario of the twin; return ``(summary, result)``.

    Parameters
    ----------
    name : str
        ``experiment-positioning``, ``experiment-tracking``, ``ibvs-positioning`` or
        ``eye-to-hand-positioning``.
    controller : str
        A controller name (docs/conventions.md sec. 3); the paper's experiments use ``smc-acc-pinv`` and
        ``continuous-vel``.
    errors : ModelErrors or dict, optional
        E.g. ``{"jacobian": 0.3}`` (Sec. 11.3).
    overrides : dict, optional
        Fields of :class:`~smcvs.scenarios.experiment.ExperimentScenario` to replace
        (``duration``, ``ts``, ``delay``, ``noise_sigma``, ``image_scale``, ...).
    out : path, optional
        Write ``summary.json``, ``signals.npz`` and (``figures=True``) ``run.png`` and
        ``paths.png`` there.
    progress : callable, optional
        ``progress(k, n)``, called by :func:`smcvs.sim.multirate.simulate_multirate` every
        few hundred server ticks.
    robot : KukaKR6R900, optional
        The true robot; default a new :class:`smcvs.robot.KukaKR6R900`.
    figures : bool
        With ``out``, also draw the run's figures (``run.png``: errors, ``phi`` and the
        commands; ``paths.png``: image-plane and camera paths); default True.
    engine : {'fast', 'reference'}
        ``'fast'`` (default): the compiled path of :mod:`smcvs.sim.fast_multirate` when it
        covers the run (the exact-vision 1 kHz runs), else that of :mod:`smcvs.sim.fast_twin`
        (the PBVS twin in ``'centroids'`` or ``'exact'`` vision), else the reference loop with the reasons in the
        summary's ``engine_note``; ``'reference'``:
        :func:`smcvs.sim.multirate.simulate_multirate` always. The summary's ``engine`` says
        which ran.

    Returns
    -------
    summary : dict
        :func:`smcvs.study.metrics.summarize` of the measured (filtered) error plus the
        twin's fields: ``true`` (the same maxima on the true error), steady per-component
        errors over the last ``STEADY_WINDOW`` (5 s), ``pose_estimation_error``,
        ``vision_frames``, ``min_dot_border_distance_px``, ``timing`` and ``image``.
    result : SimResult
        The recorded signals; ``extra`` holds the twin's arrays (``e_true``,
        ``pose_error``, ``uv``, ...).

    Raises
    ------
    ParameterError
        Unknown scenario, controller, error, or a bad override.
    """
    robot = robot or KukaKR6R900()
    sc = experiment_from_dict(get_experiment(name), overrides)
    setup = build_experiment(sc, controller, robot=robot, errors=_errors(errors))
    choice("engine", engine, ENGINES)
    args = (setup.controller, setup.task, setup.q0, sc.duration, setup.timing, setup.vision,
            setup.errors, sc.filter_pole)
    kw = dict(qd0=setup.qd0, derivative=sc.derivative, derivative_options=sc.derivative_kwargs())
    ok, note = multirate_supported(*args, **kw) if engine == "fast" else (False, None)
    twin = False
    if not ok and engine == "fast":
        twin, twin_note = twin_supported(*args, **kw)
        note = "" if twin else f"{note}; compiled twin: {twin_note}"
    if ok:
        result = simulate_multirate_fast(*args, progress=progress, **kw)
    elif twin:
        result = simulate_twin_fast(*args, progress=progress, **kw)
        note = result.extra.get("engine_note", "")
    else:
        result = simulate_multirate(*args, progress=progress, **kw)
        result.extra["engine"] = "reference"
    summary = summarize_experiment(result, setup, robot)
    if note:
        summary["engine_note"] = f"compiled path not supported: {note}"
    if out is not None:
        def draw(folder):  # into the run folder's staging area: committed with the run
            from ..plots import experiment as P  # plots read recorded arrays only
            from ..control.laws import controller_order
            sig = _arrays(result)
            P.run_figure(sig, f"{name}: {controller}" + _err_label(summary), folder / "run.png",
                         controller_order(controller))
            P.paths_figure(sig, f"{name}: {controller}", folder / "paths.png",
                           width=setup.vision.camera.width, height=setup.vision.camera.height)
        save_experiment(out, summary, result, figures=draw if figures else None)
    return summary, result


def _err_label(summary) -> str:
    e = summary.get("errors") or {}
    return "" if not e else " (" + ", ".join(f"{k}={v:g}" for k, v in e.items()) + ")"


def _arrays(result) -> dict:
    arrays = result.arrays()
    arrays.update({k: v for k, v in result.extra.items() if isinstance(v, np.ndarray)})
    return arrays


def save_experiment(out, summary: dict, result, figures=None) -> Path:
    """``summary.json`` and ``signals.npz`` (SimResult arrays + the twin's extra arrays),
    written as one run folder (:func:`smcvs.study.runner.save_run`); ``figures(folder)``
    draws more files into it before the commit."""
    from .runner import save_run
    extra = {k: v for k, v in result.extra.items() if isinstance(v, np.ndarray)}
    return save_run(out, summary, result, extra=extra, figures=figures)


def load_experiment_signals(path) -> dict:
    """Read the ``signals.npz`` of a twin run directory written by :func:`run_experiment`.

    Parameters
    ----------
    path : str or Path
        The run's directory (not the archive itself).

    Returns
    -------
    dict
        ``{name: ndarray}``: the :class:`smcvs.sim.loop.SimResult` arrays (``t``, ``q``,
        ``e``, ``phi``, ...) and the twin's extra arrays (``e_true``, ``pose_error``,
        ``uv``, ...), loaded into memory.
    """
    from .runner import load_signals
    return load_signals(path)


# ------------------------------------------------------------------------------------------
# Reproduction of Secs. 11.2-11.3
# ------------------------------------------------------------------------------------------
def _one(job):
    label, member, scen, ctrl, errs, over, out = job
    summary, result = run_experiment(scen, ctrl, errors=errs, overrides=over, out=out,
                                     figures=False)
    cam, tgt = result.camera[:, :3], result.target
    n = len(result.t)
    paths = {"path_length": float(np.linalg.norm(cam[-1] - cam[0])) if n else math.nan,
             "goal_distance": float(np.linalg.norm(tgt[-1] - cam[0])) if n else math.nan,
             "circle_radius": float(np.linalg.norm(cam - cam.mean(axis=0), axis=1).mean())
             if n else math.nan,
             "max_path_error": _maxnorm(cam - tgt)}
    return label, member, {k: v for k, v in summary.items() if k != "parameters"}, paths


def _ok(s) -> bool:
    return s["status"] == "ok"


def claims(members: list, quick: bool) -> list:
    """Claims of Secs. 11.2-11.3 and of the IBVS / eye-to-hand runs over the ensemble.

    Parameters
    ----------
    members : list of dict
        One ``{label: (summary, paths)}`` a member (member 0 the nominal run): the run's
        summary and its path metrics (``path_length``, ``goal_distance``,
        ``circle_radius``, ``max_path_error``).
    quick : bool
        Shortened runs: the claims that need converged runs are reported, not judged.

    Returns
    -------
    list of Claim
    """
    from .claims import Claim, Number
    rows = []
    n = len(members)
    ens = (f" Ensemble of {n} runs: pixel-noise seeds 0-{n - 1}, q(0) perturbed at the 1e-9 "
           "rad level.")
    ens_nf = f" Ensemble of {n} runs: q(0) perturbed at the 1e-9 rad level (no image noise)."
    qnote = " Not judged: quick runs are too short." if quick else ""
    P = "experiment-positioning/"
    T = "experiment-tracking/"
    S = lambda key: [m[key][0] for m in members]
    X = lambda key, f: [f(m[key][0]) for m in members]
    steady = lambda key: (X(key, lambda s: s["steady_max_abs_translation_component"]),
                          X(key, lambda s: s["steady_max_abs_rotation_component"]))
    judged = lambda key, fn: None if quick else [_ok(s) and fn(s) for s in S(key)]
    nom = members[0][P + "smc-acc-pinv"][0]
    pe, im = nom["pose_estimation_error"], nom["image"]
    # --- 11.2 positioning
    for key, cid, sec, paper, extra in (
            (P + "smc-acc-pinv", "11.2-positioning-goal", "11.2 / Fig. 14",
             "even with noisy signals and a sampling period of 0.1 s, the robot goal position is "
             "reached with e_T,i < 5 mm and e_R,i < 0.002 rad",
             " Measured (filtered) error, as the paper's figure; pose-estimation noise of the "
             f"nominal run {pe['translation_std'] * 1e3:.3f} mm / "
             f"{pe['rotation_std'] * 1e3:.2f} mrad (std of the error norm) with "
             f"{im['width']}x{im['height']} images, noise {im['noise_sigma']:g} grey levels, "
             f"dots of {im['dot_radius'] * 1e3:g} mm; the backward-Euler derivative of the "
             "noisy pose, times Ka = 10, dominates phi and makes the SMC dither." + ens),
            (P + "smc-acc-pinv-noise-free", "11.2-positioning-goal-noise-free",
             "11.2 / Fig. 14 (sensitivity)", "(the same claim, our run without pixel noise)",
             " Shows how much of the positioning error is image noise." + ens_nf)):
        eT, eR = steady(key)
        rows.append(Claim(
            cid, sec, paper,
            [Number("steady max |e_T,i|, smc-acc-pinv", eT, "mm", 1e3, ".2f"),
             Number("steady max |e_R,i|", eR, "rad", 1.0, ".4f"),
             Number("true steady max |e_T,i|",
                    X(key, lambda s: s["true"]["steady_max_abs_translation_component"]),
                    "mm", 1e3, ".2f"),
             Number("true steady max |e_R,i|",
                    X(key, lambda s: s["true"]["steady_max_abs_rotation_component"]),
                    "rad", 1.0, ".4f"),
             Number("steady max |phi_i|", X(key, lambda s: s["phi_band"]), fmt=".3f")],
            f"each member: status ok and max |e_i| over the last {STEADY_WINDOW:g} s below "
            "5 mm and 0.002 rad (strict: the paper's bounds)",
            judged(key, lambda s: s["steady_max_abs_translation_component"] < 5e-3
                   and s["steady_max_abs_rotation_component"] < 2e-3),
            f"Ts u+ = {nom['chattering_band_eq41']:.3f}." + extra + qnote))
    eT, eR = steady(P + "continuous-vel")
    rows.append(Claim(
        "11.2-positioning-continuous", "11.2",
        "(not stated for the continuous law in positioning)",
        [Number("steady max |e_T,i|, continuous-vel", eT, "mm", 1e3, ".2f"),
         Number("steady max |e_R,i|", eR, "rad", 1.0, ".4f")], "", None, "reported." + ens))
    dev = X(P + "smc-acc-pinv", lambda s: s["path_deviation"])
    goal = [m[P + "smc-acc-pinv"][1]["goal_distance"] for m in members]
    rows.append(Claim(
        "11.2-positioning-straight", "11.2 / Fig. 15",
        "the 3D camera trajectory is very similar to the ideal trajectory, i.e. for PBVS a "
        "straight line from the initial C to the goal C*",
        [Number("largest distance from the straight segment / distance C(0)-C*",
                [d / g for d, g in zip(dev, goal)], "%", 100.0, ".2f"),
         Number("largest distance from the straight segment", dev, "mm", 1e3, ".2f"),
         Number("C(0) to C*", goal, "mm", 1e3, ".0f")],
        "each member: deviation < 10 % of the distance C(0)-C*",
        None if quick else [d < 0.1 * g for d, g in zip(dev, goal)], ens.strip() + qnote))
    # --- 11.2 tracking
    key = T + "smc-acc-pinv"
    mT = X(key, lambda s: s["max_abs_translation_component"])
    mR = X(key, lambda s: s["max_abs_rotation_component"])
    rows.append(Claim(
        "11.2-tracking-below-1cm", "11.2 / Fig. 16",
        "the tracking errors are relatively small: below 0.01 m or radians",
        [Number("max |e_T,i|, smc-acc-pinv", mT, "mm", 1e3, ".2f"),
         Number("max |e_R,i|", mR, "rad", 1.0, ".4f"),
         Number("true max |e_T,i|", X(key, lambda s: s["true"]["max_abs_translation_component"]),
                "mm", 1e3, ".2f"),
         Number("true max |e_R,i|", X(key, lambda s: s["true"]["max_abs_rotation_component"]),
                "rad", 1.0, ".4f")],
        "each member: status ok, max |e_T,i| < 0.01 m and max |e_R,i| < 0.01 rad over the run",
        [_ok(s) and s["max_abs_translation_component"] < 0.01
         and s["max_abs_rotation_component"] < 0.01 for s in S(key)],
        f"measured (filtered) error components over the whole run ({nom['simulated_time']:.0f}"
        " s for the nominal run)." + ens))
    rows.append(Claim(
        "11.2-tracking-circle", "11.2 / Fig. 17",
        "circular 3D camera trajectory for a reference given by an almost closed circle "
        "(radius 8.5 cm)",
        [Number("mean distance of the camera path to its centroid",
                [m[key][1]["circle_radius"] for m in members], "mm", 1e3, ".1f"),
         Number("max distance to the desired camera path",
                [m[key][1]["max_path_error"] for m in members], "mm", 1e3, ".2f")], "", None,
        "reported; the circle is closed to 0.1 rad/s x the run length." + ens))
    # --- 11.3 Jacobian error
    mx = lambda key: (X(key, lambda s: s["max_abs_translation_component"]),
                      X(key, lambda s: s["max_abs_rotation_component"]), X(key, _ok))
    sT0, sR0, ok0 = mx(T + "smc-acc-pinv")
    sT1, sR1, ok1 = mx(T + "smc-acc-pinv+jacobian")
    rows.append(Claim(
        "11.3-smc-robust", "11.3 / Fig. 18",
        "with a 30 % signed error in the Jacobian the SMC tracking errors are not significantly "
        "modified: always below 0.010 m and 0.020 rad",
        [Number("j_e = 30 %: max |e_T,i|, smc-acc-pinv", sT1, "mm", 1e3, ".2f"),
         Number("j_e = 30 %: max |e_R,i|", sR1, "rad", 1.0, ".4f"),
         Number("no error: max |e_T,i|", sT0, "mm", 1e3, ".2f"),
         Number("no error: max |e_R,i|", sR0, "rad", 1.0, ".4f")],
        "each member: with the error, both runs ok and below 0.010 m and 0.020 rad",
        [a and b and t < 0.010 and r < 0.020 for a, b, t, r in zip(ok0, ok1, sT1, sR1)],
        "Jacobian error J + j_e P o |J| with P = p p^T (our choice of the signed pattern: the "
        "paper's formula is missing)." + ens))
    for variant, label in (("continuous-vel", "eq. 44 estimate of de/dt from measured e' and q'"),
                           ("continuous-vel-feedforward",
                            "feed-forward of the displayed target's known motion")):
        cT0, cR0, c0 = mx(T + variant)
        cT1, cR1, c1 = mx(T + variant + "+jacobian")
        rT = [b / a for a, b in zip(cT0, cT1)]
        rR = [b / a for a, b in zip(cR0, cR1)]
        rows.append(Claim(
            f"11.3-{variant}-grows", "11.3 / Fig. 18",
            "for the continuous equivalent, position errors are approximately doubled when the "
            "error is introduced (up to 0.015 m) and orientation errors drastically increase "
            "(up to 0.047 rad)",
            [Number(f"max |e_T,i| with / without j_e = 30 %, {variant}", rT, fmt=".2f"),
             Number("max |e_R,i| with / without", rR, fmt=".2f"),
             Number("j_e = 30 %: max |e_T,i|", cT1, "mm", 1e3, ".2f"),
             Number("j_e = 30 %: max |e_R,i|", cR1, "rad", 1.0, ".4f")],
            "each member: both runs ok, translation x1.5 or more and rotation x2 or more",
            [a and b and t >= 1.5 and r >= 2.0 for a, b, t, r in zip(c0, c1, rT, rR)],
            f"target-motion term: {label}." + ens))
        rows.append(Claim(
            f"11.3-smc-vs-{variant}", "11.3 / Fig. 18",
            "with the Jacobian error the SMC keeps smaller tracking errors than the continuous "
            "equivalent (SMC < 0.010 m / 0.020 rad, continuous up to 0.015 m / 0.047 rad)",
            [Number(f"j_e = 30 %: max |e_T,i| smc-acc-pinv / {variant}",
                    [a / b for a, b in zip(sT1, cT1)], fmt=".2f"),
             Number("max |e_R,i| smc-acc-pinv / continuous", [a / b for a, b in zip(sR1, cR1)],
                    fmt=".2f")],
            "each member: both runs ok and both ratios < 1",
            [a and b and st < ct and sr < cr
             for a, b, st, ct, sr, cr in zip(ok1, c1, sT1, cT1, sR1, cR1)],
            f"target-motion term of the continuous law: {label}." + ens))
    for ctrl in ("smc-acc-pinv", "continuous-vel"):
        a0, a1 = steady(P + ctrl)
        b0, b1 = steady(P + ctrl + "+jacobian")
        rows.append(Claim(
            f"11.3-positioning-jacobian-{ctrl}", "11.3 (not in the paper)",
            "(the paper shows the Jacobian error on the tracking task only)",
            [Number(f"no error: steady max |e_T,i|, {ctrl} positioning", a0, "mm", 1e3, ".2f"),
             Number("no error: steady max |e_R,i|", a1, "rad", 1.0, ".4f"),
             Number("j_e = 30 %: steady max |e_T,i|", b0, "mm", 1e3, ".2f"),
             Number("j_e = 30 %: steady max |e_R,i|", b1, "rad", 1.0, ".4f")], "", None,
            "reported." + ens + qnote))
    # --- IBVS and eye-to-hand
    for key, cid, section, what in (
            ("ibvs-positioning/smc-acc-pinv", "6.1-ibvs-converges", "6.1 / 9.1",
             "the proposed SMC is valid if the feature vector is defined in the PBVS or IBVS "
             "domain"),
            ("eye-to-hand-positioning/smc-acc-pinv", "8-eye-to-hand-converges", "2, 8",
             "the method can also be used for the eye-to-hand configuration")):
        ratio = X(key, lambda s: s["final_error_norm"] / s["initial_error_norm"])
        x = members[0][key][0]
        rows.append(Claim(
            cid, section, what,
            [Number(f"final / initial ||e||, smc-acc-pinv positioning ({x['task']})", ratio,
                    fmt=".2e", rtol=1.0, atol=1e-4)],
            "each member: status ok and final ||e|| < 1 % of the initial one",
            None if quick else [_ok(s) and r < 1e-2 for s, r in zip(S(key), ratio)],
            f"Sec. 9.1 conditions, exact vision; nominal run ||e|| "
            f"{x['initial_error_norm']:.3g} -> {x['final_error_norm']:.3g} in "
            f"{x['simulated_time']:.1f} s, status {x['status']}." + ens_nf + qnote))
    return rows


def _maxnorm(d) -> float:
    return float(np.linalg.norm(d, axis=1).max()) if len(d) else math.nan


def figures(out: Path, sig: dict, S: dict):
    """Figs. 14-18 equivalents (and the IBVS / eye-to-hand runs) into ``out/figures``."""
    from ..plots import experiment as P  # plots read recorded arrays only
    fig = out / "figures"
    P.run_figure(sig["experiment-positioning/smc-acc-pinv"],
                 "Fig. 14 - positioning experiment (twin): smc-acc-pinv",
                 fig / "fig14_positioning_smc.png")
    P.paths_figure(sig["experiment-positioning/smc-acc-pinv"],
                   "Fig. 15 - positioning experiment (twin): smc-acc-pinv",
                   fig / "fig15_positioning_paths.png", width=S["experiment-positioning/"
                   "smc-acc-pinv"]["image"]["width"],
                   height=S["experiment-positioning/smc-acc-pinv"]["image"]["height"])
    P.run_figure(sig["experiment-tracking/smc-acc-pinv"],
                 "Fig. 16 - tracking experiment (twin): smc-acc-pinv",
                 fig / "fig16_tracking_smc.png")
    P.path3d_figure(sig["experiment-tracking/smc-acc-pinv"],
                    "Fig. 17 - tracking experiment (twin): 3D camera path",
                    fig / "fig17_tracking_path.png")
    P.comparison_figure({
        "SMC": sig["experiment-tracking/smc-acc-pinv"],
        "SMC, j_e = 30 %": sig["experiment-tracking/smc-acc-pinv+jacobian"],
        "continuous (eq. 44)": sig["experiment-tracking/continuous-vel"],
        "continuous (eq. 44), j_e = 30 %": sig["experiment-tracking/continuous-vel+jacobian"],
        "continuous (feed-forward)": sig["experiment-tracking/continuous-vel-feedforward"],
        "continuous (feed-forward), j_e = 30 %":
            sig["experiment-tracking/continuous-vel-feedforward+jacobian"],
    }, "Fig. 18 - tracking experiment (twin) with a 30 % signed Jacobian error",
        fig / "fig18_tracking_jacobian_error.png")
    for key, name in (("ibvs-positioning/smc-acc-pinv", "ibvs_positioning"),
                      ("eye-to-hand-positioning/smc-acc-pinv", "eye_to_hand_positioning")):
        P.run_figure(sig[key], f"{key}", fig / f"{name}_smc.png")
        P.paths_figure(sig[key], f"{key}", fig / f"{name}_paths.png",
                       width=S[key]["image"]["width"], height=S[key]["image"]["height"])


def reproduce_experiments(out, quick: bool = False, workers: int | None = None,
                          log=None, members: int | None = None,
                          vision: str | None = None) -> list:
    """Run the twin's reproduction into ``out``; return the claims rows (Secs. 11.2-11.3).

    Writes ``out/runs/<scenario>/<controller>[+jacobian]/`` (one directory a run),
    ``out/figures/fig14..fig18*.png`` and ``out/experiment_summaries.json``.

    Parameters
    ----------
    out : str or Path
        The reproduction's output directory (created if absent).
    quick : bool
        Shorten the runs to :data:`QUICK_OVERRIDES` (for tests); the claims that need
        converged runs are then reported, not judged.
    workers : int, optional
        Parallel processes; default one a core.
    log : callable, optional
        ``log(message)``, called with a progress line as each run finishes; default a line
        on stderr.
    members : int, optional
        Ensemble size (:mod:`smcvs.study.claims`): every run of :data:`EXPERIMENT_RUNS` is
        repeated with pixel-noise seed ``k`` and q(0) perturbed at the 1e-9 rad level for
        member ``k`` (member 0 the nominal run, the only one stored); default
        :data:`~smcvs.study.claims.ENSEMBLE` (``QUICK_ENSEMBLE`` when ``quick``).
    vision : {'centroids', 'image'}, optional
        Vision mode of the runs whose scenario renders images (the Sec. 11 twin); default
        :data:`REPRODUCTION_VISION`. The exact-vision runs (IBVS, eye-to-hand) keep theirs.

    Returns
    -------
    list of Claim
        The claims (:class:`smcvs.study.claims.Claim`) of Secs. 11.2-11.3 and of the IBVS and
        eye-to-hand runs.
    """
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    from .claims import ENSEMBLE, QUICK_ENSEMBLE, perturbations
    members = members or (QUICK_ENSEMBLE if quick else ENSEMBLE)
    vision = choice("vision", vision or REPRODUCTION_VISION, ("centroids", "image"))
    deltas = perturbations(members)
    jobs = []
    for m in range(members):
        for label, scen, ctrl, errs, over in EXPERIMENT_RUNS:
            over = dict(over)
            if quick:
                over.update(QUICK_OVERRIDES[scen])
            if get_experiment(scen).vision == "image":
                over["vision"] = vision
            if m:  # member 0 is the nominal run: seed 0, q(0) as given
                q0 = np.array(get_experiment(scen).q0) + deltas[m]
                over.update({"seed": m, "q0": tuple(float(x) for x in q0)})
            jobs.append((label, m, scen, ctrl, errs, over, out / "runs" / label if m == 0
                         else None))
    # the nominal runs first (their figures and folders), the slow 1 kHz runs first in each
    jobs.sort(key=lambda j: (j[1] > 0, not j[2].startswith(("ibvs", "eye-to-hand"))))
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    res = [{} for _ in range(members)]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for i, (label, m, s, paths) in enumerate(pool.map(_one, jobs), 1):
            res[m][label] = (s, paths)
            el = time.perf_counter() - start
            log(f"[{i}/{len(jobs)}] member {m} {label:<52} {s['status']:<6} "
                f"max|e|={s['max_error_norm']:.3e} final|e|={s['final_error_norm']:.3e} "
                f"({el:.0f} s elapsed)")
    S = {label: res[0][label][0] for label, *_ in EXPERIMENT_RUNS}
    sig = {label: load_experiment_signals(out / "runs" / label) for label in S}
    rows = claims(res, quick)
    figures(out, sig, S)
    write_text(out / "experiment_summaries.json",
               json.dumps({"quick": quick, "wall_time": time.perf_counter() - start,
                           "members": members, "runs": S}, indent=2, default=jsonable) + "\n")
    return rows
