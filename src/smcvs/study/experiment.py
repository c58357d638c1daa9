"""The digital twin of the paper's experiments (Sec. 11): runs, figures, claims.

``run_experiment(name, controller, errors=None, overrides=None, out=None)`` runs one multi-rate
scenario of :mod:`smcvs.scenarios.experiment` and returns ``(summary, result)``; the summary has
the fields of :func:`smcvs.study.metrics.summarize` (computed on the error the controller saw,
the measured and filtered one, as the paper's figures show) plus the twin's own fields (the
true error, per-component steady errors, pose-estimation noise, timing). With ``out`` it writes
``summary.json``, ``signals.npz`` (the :class:`~smcvs.sim.loop.SimResult` arrays plus the twin's
extra arrays) and the run's figures.

``reproduce_experiments(out, quick=False)`` runs positioning and tracking x {smc-acc-pinv,
continuous-vel} x {no error, jacobian=0.3}, the continuous law also with the feed-forward of the
known target motion on the tracking task, the SMC positioning without pixel noise (a
sensitivity run), and the IBVS and eye-to-hand positioning runs; it
draws the equivalents of Figs. 14-18 into ``out/figures/`` and returns the claims rows of
Secs. 11.2-11.3 in the format of :mod:`smcvs.study.reproduce`. Claims are judged on our numbers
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
from ..errors import ParameterError
from ..robot import KukaKR6R900
from ..scenarios.experiment import build_experiment, experiment_from_dict, get_experiment
from ..sim.model_errors import ModelErrors
from ..sim.multirate import simulate_multirate
from .metrics import summarize

__all__ = ["run_experiment", "reproduce_experiments", "EXPERIMENT_RUNS", "QUICK_OVERRIDES",
           "load_experiment_signals"]

#: Shortened conditions of ``quick=True`` (the claims that need converged runs are not judged).
QUICK_OVERRIDES = {
    "experiment-positioning": {"duration": 8.0},
    "experiment-tracking": {"duration": 8.0},
    "ibvs-positioning": {"duration": 3.0},
    "eye-to-hand-positioning": {"duration": 3.0},
}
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
                   out=None, progress=None, robot=None, figures: bool = True):
    """Run one scenario of the twin; return ``(summary, result)``.

    Parameters
    ----------
    name : str
        ``experiment-positioning``, ``experiment-tracking``, ``ibvs-positioning`` or
        ``eye-to-hand-positioning``.
    controller : str
        A controller name (DESIGN.md sec. 3); the paper's experiments use ``smc-acc-pinv`` and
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
    result = simulate_multirate(setup.controller, setup.task, setup.q0, sc.duration,
                                setup.timing, setup.vision, setup.errors, sc.filter_pole,
                                progress=progress, qd0=setup.qd0, derivative=sc.derivative,
                                derivative_options=sc.derivative_kwargs())
    summary = summarize_experiment(result, setup, robot)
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


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x)}")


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
    label, scen, ctrl, errs, over, out = job
    summary, _ = run_experiment(scen, ctrl, errors=errs, overrides=over, out=out, figures=False)
    return label, {k: v for k, v in summary.items() if k != "parameters"}


def _claim(cid, section, paper, ours, holds, note=""):
    # the row format of smcvs.study.reproduce._claim
    return {"id": cid, "section": section, "paper": paper, "ours": ours,
            "holds": None if holds is None else bool(holds), "note": note}


def _ok(s) -> bool:
    return s["status"] == "ok"


def claims(S: dict, sig: dict, quick: bool) -> list[dict]:
    """Rows for Secs. 11.2-11.3 and the IBVS / eye-to-hand runs from the summaries ``S``."""
    rows = []
    qnote = " (not judged: quick runs are too short)" if quick else ""
    P = "experiment-positioning/"
    T = "experiment-tracking/"
    # --- 11.2 positioning
    s = S[P + "smc-acc-pinv"]
    eT, eR = s["steady_max_abs_translation_component"], s["steady_max_abs_rotation_component"]
    tT, tR = (s["true"]["steady_max_abs_translation_component"],
              s["true"]["steady_max_abs_rotation_component"])
    fin = s["final_abs_error_components"]
    pe = s["pose_estimation_error"]
    rows.append(_claim(
        "11.2-positioning-goal", "11.2 / Fig. 14",
        "even with noisy signals and a sampling period of 0.1 s, the robot goal position is "
        "reached with e_T,i < 5 mm and e_R,i < 0.002 rad",
        f"smc-acc-pinv, max |e_i| over the last {STEADY_WINDOW:g} s of {s['duration']:g} s: "
        f"e_T {eT * 1e3:.2f} mm, e_R {eR:.4f} rad (true pose: {tT * 1e3:.2f} mm, {tR:.4f} rad); "
        f"final |e_T,i| max {max(fin[:3]) * 1e3:.2f} mm, |e_R,i| max {max(fin[3:]):.4f} rad",
        None if quick or not _ok(s) else (eT < 5e-3 and eR < 2e-3),
        "criterion: both steady maxima below the bounds; measured (filtered) error, as the "
        "paper's figure; pose-estimation noise "
        f"{pe['translation_std'] * 1e3:.3f} mm / {pe['rotation_std'] * 1e3:.2f} mrad (std of "
        f"the error norm) with {s['image']['width']}x{s['image']['height']} images, noise "
        f"{s['image']['noise_sigma']:g} grey levels, dots of {s['image']['dot_radius'] * 1e3:g} "
        f"mm; steady max |phi_i| {s['phi_band']:.3f} against Ts u+ = "
        f"{s['chattering_band_eq41']:.3f}: the backward-Euler derivative of the noisy pose, "
        "times Ka = 10, dominates phi and makes the SMC dither" + qnote
        + ("" if _ok(s) else f"; run stopped: {s['message']}")))
    nf = S[P + "smc-acc-pinv-noise-free"]
    rows.append(_claim(
        "11.2-positioning-goal-noise-free", "11.2 / Fig. 14 (sensitivity)",
        "(the same claim, our run without pixel noise)",
        f"smc-acc-pinv, no pixel noise, max |e_i| over the last {STEADY_WINDOW:g} s: e_T "
        f"{nf['steady_max_abs_translation_component'] * 1e3:.2f} mm, e_R "
        f"{nf['steady_max_abs_rotation_component']:.4f} rad; steady max |phi_i| "
        f"{nf['phi_band']:.3f}",
        None if quick or not _ok(nf) else (nf["steady_max_abs_translation_component"] < 5e-3
                                           and nf["steady_max_abs_rotation_component"] < 2e-3),
        "same criterion; shows how much of the positioning error is image noise" + qnote))
    c = S[P + "continuous-vel"]
    rows.append(_claim(
        "11.2-positioning-continuous", "11.2",
        "(not stated for the continuous law in positioning)",
        "continuous-vel: steady max |e_i| e_T "
        f"{c['steady_max_abs_translation_component'] * 1e3:.2f} mm, e_R "
        f"{c['steady_max_abs_rotation_component']:.4f} rad", None, "reported" + qnote))
    sp = sig[P + "smc-acc-pinv"]
    cam = sp["camera"][:, :3]
    dist = float(np.linalg.norm(cam[-1] - cam[0])) if len(cam) else math.nan
    goal = float(np.linalg.norm(sp["target"][-1] - cam[0])) if len(cam) else math.nan
    dev = s["path_deviation"]
    rows.append(_claim(
        "11.2-positioning-straight", "11.2 / Fig. 15",
        "the 3D camera trajectory is very similar to the ideal trajectory, i.e. for PBVS a "
        "straight line from the initial C to the goal C*",
        f"smc-acc-pinv: largest distance from the straight segment {dev * 1e3:.2f} mm over a "
        f"path of {dist * 1e3:.0f} mm (C(0) to C* {goal * 1e3:.0f} mm)",
        None if quick else dev < 0.1 * goal,
        "criterion: deviation < 10 % of the distance C(0)-C*" + qnote))
    # --- 11.2 tracking
    s = S[T + "smc-acc-pinv"]
    rows.append(_claim(
        "11.2-tracking-below-1cm", "11.2 / Fig. 16",
        "the tracking errors are relatively small: below 0.01 m or radians",
        f"smc-acc-pinv: max |e_T,i| {s['max_abs_translation_component'] * 1e3:.2f} mm, max "
        f"|e_R,i| {s['max_abs_rotation_component']:.4f} rad over {s['simulated_time']:.0f} s "
        f"(true: {s['true']['max_abs_translation_component'] * 1e3:.2f} mm, "
        f"{s['true']['max_abs_rotation_component']:.4f} rad)",
        _ok(s) and s["max_abs_translation_component"] < 0.01
        and s["max_abs_rotation_component"] < 0.01,
        "measured (filtered) error components over the whole run"
        + ("" if _ok(s) else f"; run stopped: {s['message']}")))
    st = sig[T + "smc-acc-pinv"]
    rad = float(np.linalg.norm(st["camera"][:, :3] - st["camera"][:, :3].mean(axis=0),
                               axis=1).mean()) if len(st["t"]) else math.nan
    rows.append(_claim(
        "11.2-tracking-circle", "11.2 / Fig. 17",
        "circular 3D camera trajectory for a reference given by an almost closed circle "
        "(radius 8.5 cm)",
        f"smc-acc-pinv: camera path {s['simulated_time']:.0f} s long, mean distance to its "
        f"centroid {rad * 1e3:.1f} mm, max distance to the desired camera path "
        f"{_maxnorm(st['camera'][:, :3] - st['target']) * 1e3:.2f} mm", None,
        "reported; the circle is closed to 0.1 rad/s x the run length"))
    # --- 11.3 Jacobian error
    def mx(key):
        x = S[key]
        return x["max_abs_translation_component"], x["max_abs_rotation_component"], _ok(x)
    sT0, sR0, ok0 = mx(T + "smc-acc-pinv")
    sT1, sR1, ok1 = mx(T + "smc-acc-pinv+jacobian")
    rows.append(_claim(
        "11.3-smc-robust", "11.3 / Fig. 18",
        "with a 30 % signed error in the Jacobian the SMC tracking errors are not significantly "
        "modified: always below 0.010 m and 0.020 rad",
        f"smc-acc-pinv tracking max |e_T,i| / |e_R,i|: no error {sT0 * 1e3:.2f} mm / {sR0:.4f} "
        f"rad; j_e = 30 % {sT1 * 1e3:.2f} mm / {sR1:.4f} rad",
        ok0 and ok1 and sT1 < 0.010 and sR1 < 0.020,
        "criterion: with the error, below 0.010 m and 0.020 rad; Jacobian error J + j_e P o |J| "
        "with P = p p^T (our choice of the signed pattern: the paper's formula is missing)"))
    for variant, label in (("continuous-vel", "eq. 44 estimate of de/dt from measured e' and q'"),
                           ("continuous-vel-feedforward",
                            "feed-forward of the displayed target's known motion")):
        cT0, cR0, c0 = mx(T + variant)
        cT1, cR1, c1 = mx(T + variant + "+jacobian")
        rT, rR = cT1 / cT0, cR1 / cR0
        rows.append(_claim(
            f"11.3-{variant}-grows", "11.3 / Fig. 18",
            "for the continuous equivalent, position errors are approximately doubled when the "
            "error is introduced (up to 0.015 m) and orientation errors drastically increase "
            "(up to 0.047 rad)",
            f"{variant} tracking max |e_T,i| / |e_R,i|: no error {cT0 * 1e3:.2f} mm / "
            f"{cR0:.4f} rad; j_e = 30 % {cT1 * 1e3:.2f} mm / {cR1:.4f} rad (x{rT:.2f} / "
            f"x{rR:.2f})",
            c0 and c1 and rT >= 1.5 and rR >= 2.0,
            f"target-motion term: {label}; criterion: translation x1.5 or more and rotation "
            "x2 or more"))
        rows.append(_claim(
            f"11.3-smc-vs-{variant}", "11.3 / Fig. 18",
            "with the Jacobian error the SMC keeps smaller tracking errors than the continuous "
            "equivalent (SMC < 0.010 m / 0.020 rad, continuous up to 0.015 m / 0.047 rad)",
            f"j_e = 30 %: smc-acc-pinv {sT1 * 1e3:.2f} mm / {sR1:.4f} rad vs {variant} "
            f"{cT1 * 1e3:.2f} mm / {cR1:.4f} rad",
            ok1 and c1 and sT1 < cT1 and sR1 < cR1,
            f"target-motion term of the continuous law: {label}"))
    for ctrl in ("smc-acc-pinv", "continuous-vel"):
        a, b = S[P + ctrl], S[P + ctrl + "+jacobian"]
        rows.append(_claim(
            f"11.3-positioning-jacobian-{ctrl}", "11.3 (not in the paper)",
            "(the paper shows the Jacobian error on the tracking task only)",
            f"{ctrl} positioning, steady max |e_T,i| / |e_R,i|: no error "
            f"{a['steady_max_abs_translation_component'] * 1e3:.2f} mm / "
            f"{a['steady_max_abs_rotation_component']:.4f} rad; j_e = 30 % "
            f"{b['steady_max_abs_translation_component'] * 1e3:.2f} mm / "
            f"{b['steady_max_abs_rotation_component']:.4f} rad", None, "reported" + qnote))
    # --- IBVS and eye-to-hand
    for key, cid, section, what in (
            ("ibvs-positioning/smc-acc-pinv", "6.1-ibvs-converges", "6.1 / 9.1",
             "the proposed SMC is valid if the feature vector is defined in the PBVS or IBVS "
             "domain"),
            ("eye-to-hand-positioning/smc-acc-pinv", "8-eye-to-hand-converges", "2, 8",
             "the method can also be used for the eye-to-hand configuration")):
        x = S[key]
        ratio = x["final_error_norm"] / x["initial_error_norm"]
        rows.append(_claim(
            cid, section, what,
            f"smc-acc-pinv positioning ({x['task']}, Sec. 9.1 conditions, exact vision): "
            f"||e|| {x['initial_error_norm']:.3g} -> {x['final_error_norm']:.3g} "
            f"(ratio {ratio:.2e}) in {x['simulated_time']:.1f} s, status {x['status']}",
            None if quick else (_ok(x) and ratio < 1e-2),
            "criterion: final ||e|| < 1 % of the initial one" + qnote))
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
                          log=None) -> list[dict]:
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
        Parallel processes; default one a core, at most one a run of
        :data:`EXPERIMENT_RUNS`.
    log : callable, optional
        ``log(message)``, called with a progress line as each run finishes; default a line
        on stderr.

    Returns
    -------
    list of dict
        The claims-table rows (``id``, ``section``, ``paper``, ``ours``, ``holds``,
        ``note``) of Secs. 11.2-11.3 and of the IBVS and eye-to-hand runs, in the format of
        :mod:`smcvs.study.reproduce`.
    """
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    jobs = []
    for label, scen, ctrl, errs, over in EXPERIMENT_RUNS:
        over = dict(over)
        if quick:
            over.update(QUICK_OVERRIDES[scen])
        jobs.append((label, scen, ctrl, errs, over, out / "runs" / label))
    # the slow 1 kHz runs first, so that the pool stays busy
    jobs.sort(key=lambda j: not j[1].startswith(("ibvs", "eye-to-hand")))
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    S = {}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for i, (label, s) in enumerate(pool.map(_one, jobs), 1):
            S[label] = s
            el = time.perf_counter() - start
            log(f"[{i}/{len(jobs)}] {label:<52} {s['status']:<6} "
                f"max|e|={s['max_error_norm']:.3e} final|e|={s['final_error_norm']:.3e} "
                f"({el:.0f} s elapsed)")
    sig = {label: load_experiment_signals(out / "runs" / label) for label in S}
    rows = claims(S, sig, quick)
    figures(out, sig, S)
    write_text(out / "experiment_summaries.json",
               json.dumps({"quick": quick, "wall_time": time.perf_counter() - start, "runs": S},
                          indent=2, default=_jsonable) + "\n")
    return rows
