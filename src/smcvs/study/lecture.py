"""Runs of the Lecture 6 sliding-mode examples and their summary numbers.

Each example of :mod:`smcvs.scenarios.lecture` and :mod:`smcvs.scenarios.lecture_arms` has a
``run_*`` function that simulates it and returns a
:class:`~smcvs.study.lecture_result.LectureResult` (parameters, summary numbers, arrays);
:data:`EXAMPLES` lists them (``smcvs lecture --list``) and :func:`run_example` runs one by name
with ``KEY=VALUE`` overrides. Nothing here draws (:mod:`smcvs.plots.lecture` does).

Integration
-----------
All simulations use **fixed-step classical Runge-Kutta 4** (:mod:`smcvs.sim.integrators`; the
KR6 R900 example the semi-implicit :class:`~smcvs.sim.dynamic_plant.DynamicPlant`), with the
controller sampled once per step and held (zero-order hold); phase portraits
(:mod:`smcvs.sim.phase_portrait`) integrate the closed-loop field directly.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np

from .. import _validate as v
from ..control.inverse_dynamics import RobustInverseDynamics, sliding_requirement
from ..control.switching import sliding_gain_bound
from ..scenarios.lecture import (GainBoundParams, RotationParams, SecondOrderParams,
                                 UnderwaterParams, rotation_field, second_order_controller,
                                 second_order_plant, sine_trajectory, underwater_bounds,
                                 underwater_controller, underwater_plant, underwater_terms)
from ..scenarios.lecture_arms import KR6Params, TwoLinkParams
from ..sim.integrators import INTEGRATOR_NOTE, closed_loop, simulate_controller
from ..sim.phase_portrait import phase_portrait
from .lecture_result import LectureResult, store_portrait

__all__ = ["sign_changes", "run_rotation", "run_second_order", "run_underwater",
           "run_gain_bound", "run_two_link", "run_kr6", "Example", "EXAMPLES", "run_example"]


def sign_changes(z) -> int:
    """Number of strict sign changes of the sequence ``z`` (zeros are skipped).

    Used as a count of chattering switches of a sampled switching term.

    Parameters
    ----------
    z : array_like
        The samples; flattened first.

    Returns
    -------
    int
        How many times consecutive non-zero samples differ in sign.
    """
    sg = np.sign(np.asarray(z, dtype=float).ravel())
    sg = sg[sg != 0]
    return int(np.count_nonzero(sg[1:] != sg[:-1]))



def _reaching_index(s) -> int | None:
    """First sample where ``s`` changes sign or is zero (the surface is reached)."""
    s = np.asarray(s)
    idx = np.nonzero(np.sign(s) != np.sign(s[0]))[0]
    if s[0] == 0:
        return 0
    return int(idx[0]) if idx.size else None



def run_rotation(p: RotationParams | None = None) -> LectureResult:
    """Phase portraits of phi'' = -sign(k phi + phi') + delta for each ``p.deltas``.

    Parameters
    ----------
    p : RotationParams, optional
        The parameters; default ``RotationParams()`` (the lecture's values).

    Returns
    -------
    LectureResult
        Named ``"rotation"``; ``summary["cases"]`` holds, for each delta, the number of
        converged trajectories and the sliding segment of phi'; the arrays hold each portrait
        under the prefix ``"d<i>_"`` (see :meth:`LectureResult.portrait`).
    """
    p = p or RotationParams()
    arrays, cases = {"deltas": np.array(p.deltas)}, []
    for i, delta in enumerate(p.deltas):
        pp = phase_portrait(rotation_field(p.k, delta), p.x_range, n_grid=int(p.n_grid),
                            tf=p.tf, dt=p.dt, n_per_side=int(p.n_per_side))
        fin = pp.final_norms()
        conv = fin < p.tol
        lo, hi = -(1.0 + delta) / p.k, (1.0 - delta) / p.k
        cases.append({
            "delta": float(delta),
            "n_trajectories": int(fin.size),
            "n_converged": int(conv.sum()),
            "all_converged": bool(conv.all()),
            "max_final_norm": float(np.max(fin)),
            "min_final_norm": float(np.min(fin)),
            "min_final_dphi": float(np.nanmin(pp.trajectories[:, -1, 1])),
            "sliding_segment_dphi": [lo, hi] if hi > lo else None,
            "origin_in_sliding_segment": bool(lo < 0.0 < hi),
        })
        store_portrait(arrays, f"d{i}_", pp)
    summary = {"cases": cases, "tol": p.tol,
               "note": "converged = final-state norm < tol at tf; for delta >= 1 the sliding "
                       "segment excludes the origin and phi' never decreases"}
    return LectureResult("rotation", p.to_dict(), summary, arrays)



def run_second_order(p: SecondOrderParams | None = None) -> LectureResult:
    """Phase portrait (a = a_true) and trajectories (a = a_true and time-varying a(t)).

    Parameters
    ----------
    p : SecondOrderParams, optional
        The parameters; default ``SecondOrderParams()`` (the lecture's values).

    Returns
    -------
    LectureResult
        Named ``"second-order"``; ``summary["portrait"]`` counts converged and escaped
        trajectories, ``summary["trajectory"]`` gives for the ``constant`` and ``varying``
        cases the reaching time and its bound ``|s(0)|/eta``. The arrays hold the portrait
        (prefix ``"portrait_"``) and each case's ``t``, ``x``, ``u`` and ``s``.
    """
    p = p or SecondOrderParams()
    ctrl = second_order_controller(p)
    arrays: dict = {}
    pp = phase_portrait(closed_loop(second_order_plant(p.a_true), ctrl), p.x_range,
                        tf=p.portrait_tf, dt=p.portrait_dt)
    store_portrait(arrays, "portrait_", pp)
    fin = pp.final_norms()
    # where the sliding condition is guaranteed along the box: k >= F + eta
    ok = p.k >= p.F(pp.initial_conditions[:, 0], pp.initial_conditions[:, 1]) + p.eta
    portrait_summary = {
        "a": p.a_true, "n_trajectories": int(fin.size),
        "n_converged": int((fin < p.tol).sum()),
        "n_escaped": int(np.isinf(fin).sum()),
        "n_start_where_sliding_condition_guaranteed": int(ok.sum()),
        # F <= half y'^2 (|cos 3y| <= 1): the condition holds for any y when |y'| <= this
        "dy_limit_for_guarantee": math.sqrt((p.k - p.eta)
                                            / max(p.a_max - p.a_hat, p.a_hat - p.a_min)),
    }
    runs = {}
    cases = {"constant": p.a_true,
             "varying": lambda t: p.a_hat + p.a_amp * np.sin(p.a_freq * t)}
    for name, a in cases.items():
        sim = simulate_controller(second_order_plant(a), ctrl, [[p.y0, p.dy0]], p.tf, p.dt)
        y, dy = sim.x[0, :, 0], sim.x[0, :, 1]
        s = dy + p.lam * y
        ir = _reaching_index(s)
        eta_margin = p.k - p.F(y, dy)          # guaranteed reaching rate along the path
        pre = slice(0, (ir or len(s)) + 1)
        eta_min = float(np.min(eta_margin[pre]))
        runs[name] = {
            "t_reach": None if ir is None else float(sim.t[ir]),
            "t_reach_bound": abs(s[0]) / eta_min if eta_min > 0 else None,
            "min_guaranteed_eta_before_reach": eta_min,
            "final_abs_y": float(abs(y[-1])), "final_abs_dy": float(abs(dy[-1])),
            "max_abs_s_after_reach": None if ir is None else float(np.max(np.abs(s[ir:]))),
        }
        arrays[f"{name}_t"] = sim.t
        arrays[f"{name}_x"] = sim.x[0]
        arrays[f"{name}_u"] = sim.u[0]
        arrays[f"{name}_s"] = s
    summary = {"portrait": portrait_summary, "trajectory": runs,
               "F": "F = 0.5 y'^2 |cos 3y|; sliding condition guaranteed where k >= F + eta",
               "integrator": INTEGRATOR_NOTE}
    return LectureResult("second-order", p.to_dict(), summary, arrays)



def _run_underwater_sim(p: UnderwaterParams, Phi):
    sim = simulate_controller(underwater_plant(p), underwater_controller(p, Phi),
                              [[p.y0, p.dy0]], p.tf, p.dt)
    x, t = sim.x[0], sim.t
    s, u_hat, _, h_hat = underwater_terms(p, x.T, t)
    yd, dyd, _ = sine_trajectory(t)
    return {"t": t, "x": x, "u": sim.u[0], "s": s, "u_hat": u_hat,
            "u_s": sim.u[0] - u_hat, "e": yd - x[:, 0], "de": dyd - x[:, 1]}



def _tracking_summary(p: UnderwaterParams, r: dict, Phi) -> dict:
    t, s, e, de = r["t"], r["s"], r["e"], r["de"]
    if Phi is None:
        ir = _reaching_index(s)
    else:
        inside = np.nonzero(np.abs(s) <= Phi)[0]
        ir = int(inside[0]) if inside.size else None
    out = {"t_reach": None if ir is None else float(t[ir]),
           "t_reach_bound": float(abs(s[0]) / p.eta)}
    if ir is None:
        return out
    after = slice(ir, None)
    settled = t >= t[ir] + p.settle / p.lam
    out.update({
        "max_abs_s_after_reach": float(np.max(np.abs(s[after]))),
        "max_abs_e_after_reach": float(np.max(np.abs(e[after]))),
        "max_abs_e_settled": float(np.max(np.abs(e[settled]))) if settled.any() else None,
        "rms_e_settled": float(np.sqrt(np.mean(e[settled] ** 2))) if settled.any() else None,
        "max_abs_de_settled": float(np.max(np.abs(de[settled]))) if settled.any() else None,
        "t_settled_from": float(t[ir] + p.settle / p.lam),
        "switching_sign_changes_after_reach": sign_changes(r["u_s"][after]),
        "u_total_variation_per_s": float(np.sum(np.abs(np.diff(r["u"][after])))
                                         / max(t[-1] - t[ir], 1e-12)),
        "max_abs_u": float(np.max(np.abs(r["u"]))),
    })
    if Phi is not None:
        # |y~| <= Phi/lam^(n-1) once in the layer: the exact envelope of y~' + lam y~ = s, |s|<=Phi
        dt_r = t[after] - t[ir]
        decay = np.exp(-p.lam * dt_r)
        env = decay * abs(e[ir]) + Phi / p.lam * (1.0 - decay)
        eps = Phi / p.lam                              # n = 2
        out.update({
            "epsilon": eps, "epsilon_dot_bound": 2.0 * p.lam * eps,
            "layer_invariant": bool(np.all(np.abs(s[after]) <= Phi * (1 + 1e-9))),
            "envelope_holds": bool(np.all(np.abs(e[after]) <= env + 1e-9)),
            "max_excess_over_envelope": float(np.max(np.abs(e[after]) - env)),
            "abs_e_at_reach": float(abs(e[ir])),
            "precision_holds_settled": bool(settled.any()
                                            and np.max(np.abs(e[settled])) <= eps),
            "derivative_bound_holds_settled": bool(settled.any() and np.max(
                np.abs(de[settled])) <= 2.0 * p.lam * eps),
        })
    return out



def run_underwater(p: UnderwaterParams | None = None) -> LectureResult:
    """Switching and boundary-layer controllers on the underwater vehicle, precision check.

    Runs ``u_hat_form`` as given, plus the other form for comparison (only its numbers).

    Parameters
    ----------
    p : UnderwaterParams, optional
        The parameters; default ``UnderwaterParams()`` (the lecture's values).

    Returns
    -------
    LectureResult
        Named ``"underwater"``; ``summary["switching"]`` and ``summary["boundary_layer"]``
        give the reaching time, the settled tracking error and the sign changes of the
        switching term, plus for the boundary layer the precision epsilon = Phi/lambda and
        whether ``|y~| <= epsilon`` holds. The arrays hold each run's ``t``, ``x``, ``u``, ``s``,
        ``e`` (prefixes ``"switching_"`` and ``"boundary_"``).
    """
    p = p or UnderwaterParams()
    sw, bl = _run_underwater_sim(p, None), _run_underwater_sim(p, p.Phi)
    other = "lecture-code" if p.u_hat_form == "consistent" else "consistent"
    q = UnderwaterParams(**{**asdict(p), "u_hat_form": other})
    summary = {
        "switching": _tracking_summary(p, sw, None),
        "boundary_layer": _tracking_summary(p, bl, p.Phi),
        f"other_u_hat_form_{other}": {
            "switching": _tracking_summary(q, _run_underwater_sim(q, None), None),
            "boundary_layer": _tracking_summary(q, _run_underwater_sim(q, p.Phi), p.Phi)},
        "precision_claim": "|y~| <= Phi/lam^(n-1) (n = 2) after the reaching phase; checked "
                           "as the exact envelope after |s| first enters the layer and as "
                           "max |y~| after settle/lam more seconds",
        "integrator": INTEGRATOR_NOTE,
    }
    arrays = {f"{pre}_{k}": val for pre, r in (("switching", sw), ("boundary", bl))
              for k, val in r.items()}
    return LectureResult("underwater", p.to_dict(), summary, arrays)



def run_gain_bound(p: UnderwaterParams | None = None) -> LectureResult:
    """Sliding-gain bounds along the switching underwater trajectory against the chosen ``k``.

    Along the trajectory of the switching controller it evaluates

    * ``k_printed = (H/h_min)(eta + F + H|u^|)`` (the lecture's boxed formula),
    * ``k_derived = (h^/h_min)(eta + F + H|u^|)`` (its worst case as derived),
    * ``k_true = (h^/h)(eta + |f~| + |h~||u^|)`` with the true parameters at that time
      (the lecture's ``k_min`` line), and
    * ``k_exact = (h^/h)(eta + |f~ + h~ u^|)``, the smallest k for which the sliding condition
      holds at that state whatever the sign of s (no triangle inequality).

    Parameters
    ----------
    p : UnderwaterParams, optional
        The parameters; default ``GainBoundParams()`` (the lecture's values, k = 15).

    Returns
    -------
    LectureResult
        Named ``"gain-bound"``; the summary gives min, max, mean and the fraction of time
        ``k`` satisfies each bound; the arrays hold the bounds along the trajectory.
    """
    p = p or GainBoundParams()
    r = _run_underwater_sim(p, None)
    t, x, u_hat = r["t"], r["x"], r["u_hat"]
    dy = x[:, 1]
    bnd = underwater_bounds(p, dy)
    k_pr = sliding_gain_bound(p.eta, bnd["F"], bnd["H"], u_hat, bnd["h_min"], form="printed")
    k_de = sliding_gain_bound(p.eta, bnd["F"], bnd["H"], u_hat, bnd["h_min"],
                              h_hat=bnd["h_hat"], form="derived")
    m, b, c = p.true_params(t)
    f = (-b * dy * np.abs(dy) - c * p.g) / m
    h = 1.0 / m
    _, _, f_hat, h_hat = underwater_terms(p, x.T, t)
    f_t, h_t = f_hat - f, h_hat - h
    k_true = h_hat / h * (p.eta + np.abs(f_t) + np.abs(h_t) * np.abs(u_hat))
    k_exact = h_hat / h * (p.eta + np.abs(f_t + h_t * u_hat))

    def stats(z):
        return {"min": float(np.min(z)), "max": float(np.max(z)), "mean": float(np.mean(z)),
                "fraction_of_time_k_satisfies": float(np.mean(p.k >= z))}
    summary = {
        "k": p.k, "H": bnd["H"], "h_min": bnd["h_min"], "h_max": bnd["h_max"],
        "h_hat": bnd["h_hat"], "F_max": float(np.max(bnd["F"])), "F_min": float(np.min(bnd["F"])),
        "abs_u_hat_max": float(np.max(np.abs(u_hat))),
        "k_printed": stats(k_pr), "k_derived": stats(k_de), "k_true": stats(k_true),
        "k_exact": stats(k_exact),
        "note": "k_printed uses the lecture's boxed H/h_min, k_derived the derived h_hat/h_min; "
                "k_true/k_exact use the true parameters along the trajectory",
        "integrator": INTEGRATOR_NOTE,
    }
    arrays = {"t": t, "x": x, "u_hat": u_hat, "F": bnd["F"], "k_printed": k_pr,
              "k_derived": k_de, "k_true": k_true, "k_exact": k_exact}
    return LectureResult("gain-bound", p.to_dict(), summary, arrays)



def _rid_stats(t, e, s, u, rho: float, eps: float):
    """Key numbers of a robust-inverse-dynamics run (errors and ``s`` over the last second,
    reaching time, chattering of ``s`` and ``u``); returns ``(info, ||e||, last-second mask)``."""
    en, sn = np.linalg.norm(e, axis=1), np.linalg.norm(s, axis=1)
    last = t >= t[-1] - 1.0
    below = np.nonzero(en < 1e-2)[0]
    ir = np.nonzero(sn <= max(eps, 0.0) + 1e-12)[0] if eps > 0 else \
        np.nonzero(np.any(np.sign(s) != np.sign(s[0]), axis=1))[0]
    info = {
        "rho": rho, "epsilon": eps,
        "max_err_norm_last_1s": float(np.max(en[last])),
        "max_abs_err_last_1s": [float(z) for z in np.max(np.abs(e[last]), axis=0)],
        "t_err_below_1e-2": float(t[below[0]]) if below.size else None,
        "t_reach": float(t[ir[0]]) if ir.size else None,
        "max_s_norm_last_1s": float(np.max(sn[last])),
        "sign_changes_s_last_1s": [sign_changes(s[last, i]) for i in range(s.shape[1])],
        "u_total_variation_per_s_last_1s": float(np.sum(np.abs(np.diff(u[last], axis=0)))
                                                 / 1.0),
        "max_abs_u": [float(z) for z in np.max(np.abs(u), axis=0)],
    }
    return info, en, last



def _run_arm(name: str, p, arm) -> LectureResult:
    """Switching, smoothed and computed-torque robust inverse dynamics on ``arm``
    (an :class:`~smcvs.scenarios.lecture_arms.ArmSetup` of ``p``)."""
    traj, plant = arm.trajectory, arm.plant
    variants = {"switching": (p.rho, 0.0, None), "smoothed": (p.rho, p.epsilon, None),
                "computed-torque": (0.0, 0.0, p.lam)}
    arrays, summary = {}, {"err_bound": p.epsilon / min(p.lam)}
    for variant, (rho, eps, K) in variants.items():
        ctrl = RobustInverseDynamics(arm.model, traj, p.lam, rho, eps, K)
        sim = arm.simulate(ctrl)
        x, t, u = sim.x[0], sim.t, sim.u[0]
        n = x.shape[1] // 2
        qd_all = np.array([traj(tj)[0] for tj in t])
        dqd_all = np.array([traj(tj)[1] for tj in t])
        e = qd_all - x[:, :n]
        s = dqd_all - x[:, n:] + e @ ctrl.Lambda.T
        info, en, last = _rid_stats(t, e, s, u, rho, eps)
        if K is not None:
            info["K"] = list(K)
        if variant == "smoothed":
            stride = max(1, len(t) // 500)
            rho_req, w_norm, lam_b = sliding_requirement(plant, ctrl, x[::stride], t[::stride],
                                                         p.eta)
            info.update({"rho_required_max": float(np.max(rho_req)),
                         "w_norm_max": float(np.max(w_norm)),
                         "lambda_min_symB_min": float(np.min(lam_b)),
                         "rho_satisfies_requirement_fraction": float(np.mean(rho >= rho_req)),
                         "err_within_bound_last_1s": bool(np.max(en[last])
                                                          <= p.epsilon / min(p.lam))})
            arrays["rho_required"], arrays["rho_required_t"] = rho_req, t[::stride]
        summary[variant] = info
        for key, val in (("t", t), ("x", x), ("u", u), ("e", e), ("s", s)):
            arrays[f"{variant.replace('-', '_')}_{key}"] = val
    arrays["q_desired"] = qd_all
    summary["arm"] = arm.arm
    summary["model"] = arm.model_record
    summary["integrator"] = arm.integrator
    return LectureResult(name, p.to_dict(), summary, arrays)


def run_two_link(p: TwoLinkParams | None = None) -> "LectureResult":
    """Robust inverse dynamics on the two-link arm: switching, smoothed, computed torque.

    The baseline ``computed-torque`` is the same inverse dynamics with rho = 0 and K = Lambda
    (Kp = Lambda^2, Kd = 2 Lambda). Precision of the smoothed law once ``||s|| <= epsilon``:
    ``|q~_i| <= epsilon/lambda_i``, so ``||q~|| <= epsilon/min(lam)`` (``err_bound``).

    Parameters
    ----------
    p : TwoLinkParams, optional
        The parameters; default ``TwoLinkParams()``.

    Returns
    -------
    LectureResult
        Named ``"two-link"``; the summary has, for ``switching``, ``smoothed`` and
        ``computed-torque``, the error over the last second, the reaching time and the
        chattering of s and u (for ``smoothed`` also the gain requirement of
        :func:`sliding_requirement`); the arrays hold each variant's ``t``, ``x``, ``u``,
        ``e`` and ``s`` and the desired positions ``q_desired``.
    """
    p = p or TwoLinkParams()
    return _run_arm("two-link", p, p.setup())


def run_kr6(p: KR6Params | None = None) -> "LectureResult":
    """Robust inverse dynamics on the KR6 R900 model: switching, smoothed, computed torque.

    As :func:`run_two_link` (same controller, same summary keys, ``computed-torque`` the
    rho = 0, K = Lambda baseline) with six joints, a wrong inertial model, unknown payload and
    friction, and the disturbance delta.

    Parameters
    ----------
    p : KR6Params, optional
        The parameters; default ``KR6Params()``.

    Returns
    -------
    LectureResult
        Named ``"kr6"``, with the summary keys and arrays of :func:`run_two_link`.

    Raises
    ------
    ParameterError
        If ``q_center`` does not have one value a joint.
    """
    p = p or KR6Params()
    return _run_arm("kr6", p, p.setup())


@dataclass(frozen=True)
class Example:
    """A lecture example: its parameter class, its runner and a one-line description.

    Parameters
    ----------
    name : str
        The example's name, its ``EXAMPLES`` key and ``smcvs lecture`` argument.
    params : type
        Its parameter dataclass (e.g.
        :class:`~smcvs.scenarios.lecture.RotationParams`), built by
        ``params.from_overrides(overrides)``.
    run : callable
        Its runner, ``run(params) -> LectureResult``.
    description : str
        One line shown by ``smcvs lecture --list``.
    """

    name: str
    params: type
    run: Callable
    description: str



EXAMPLES: dict[str, Example] = {e.name: e for e in (
    Example("rotation", RotationParams, run_rotation,
            "phase portraits of phi'' = -sign(k phi + phi') + delta, delta = 0, 0.2, 1.1"),
    Example("second-order", SecondOrderParams, run_second_order,
            "y'' + a(t) y'^2 cos 3y = u, 1 <= a <= 2: sliding controller, portrait, trajectory"),
    Example("gain-bound", GainBoundParams, run_gain_bound,
            "k >= (H/h_min)(eta + F + H|u^|) along the underwater trajectory vs k = 15"),
    Example("underwater", UnderwaterParams, run_underwater,
            "underwater vehicle tracking sin t: switching, chattering, boundary layer Phi=0.05"),
    Example("two-link", TwoLinkParams, run_two_link,
            "robust inverse dynamics (s = q~' + Lambda q~, rho s/||s||) on a two-link arm"),
    Example("kr6", KR6Params, run_kr6,
            "the same robust inverse dynamics on the KR6 R900 model (6 joints, wrong inertias, "
            "payload and friction unknown, disturbance)"),
)}



def run_example(name: str, overrides: dict[str, str] | None = None) -> LectureResult:
    """Run the example ``name`` with its default parameters updated by ``overrides``.

    Parameters
    ----------
    name : str
        An ``EXAMPLES`` key: ``"rotation"``, ``"second-order"``, ``"gain-bound"``,
        ``"underwater"``, ``"two-link"`` or ``"kr6"``.
    overrides : dict of str to str, optional
        ``{field: text}`` parsed as by ``smcvs lecture --set`` (numbers, tuples as
        comma-separated numbers), e.g. ``{"k": "20"}``; default none.

    Returns
    -------
    LectureResult
        What the example's runner returns.

    Raises
    ------
    ParameterError
        On an unknown example or a bad parameter.
    """
    v.choice("example", name, set(EXAMPLES))
    ex = EXAMPLES[name]
    return ex.run(ex.params.from_overrides(overrides))
