"""Benchmarks of the fast path (issue 7): one command, a printed table, ``results.json``.

    .venv/bin/python benchmarks/run.py [--quick] [--no-reproduce] [--steps-only] [--out FILE]
    python3 dev.py bench [--quick]

Measured, in one run (medians over repeats):

1. the cost of one control step of each controller on the fast path at Ts = 1 ms (the whole
   loop step: oracle, singularity check, belief, law, low-level loop, record, Euler), and of the
   control law alone (``phi``, the inverse, the command): the paper's cost claim, J^T vs J^+ vs
   the continuous law; every kinematic controller, the higher-order laws of eqs. H1-H2
   included (issue 17 item 4: <= 1 us a step for each; ``--steps-only`` measures just this
   and the NumPy loop);
2. simulated seconds per wall second of single runs (end to end, ``simulate_fast``) for each
   scenario and controller at Ts = 1 ms and 0.1 ms;
3. batch throughput (``simulate_batch``, arm-steps per second) on a Monte Carlo of perturbed
   tracking runs (random modelling errors, gains, controllers);
4. reference points: a straightforward NumPy loop (``baseline_numpy.py``), the reference path
   (``smcvs.sim.loop.simulate``), Pinocchio's and the Robotics Toolbox's Jacobians (when
   installed), the fast path's own Jacobian;
5. issue 17's user-facing times: ``smcvs run tracking --controller smc-acc-pinv`` in a new
   process, warm (the kernels in Numba's on-disk cache) and, unless ``--quick``, the first ever
   (an empty ``NUMBA_CACHE_DIR``); ``smcvs reproduce --quick`` and, unless ``--quick``, the full
   ``smcvs reproduce``, with the per-part times it writes (skipped by ``--no-reproduce``);

and the pass/fail of each "must hold" line of the issue. Per-step costs are CPU time of the
calling thread (``time.thread_time``): on a shared machine wall time also counts the time the
thread waits for a core; wall-clock medians are reported beside them. Throughputs of parallel
runs are wall time. Nothing in the environment is changed (``OPENBLAS_CORETYPE`` is only read).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import baseline_numpy  # noqa: E402
from numba import njit  # noqa: E402

from smcvs.control.laws import CONTROLLERS  # noqa: E402
from smcvs.scenarios.paper import build_run, get_scenario, scenario_from_dict  # noqa: E402
from smcvs.sim import _fast_kernels as K  # noqa: E402
from smcvs.sim import fast  # noqa: E402
from smcvs.sim.model_errors import ModelErrors  # noqa: E402

SCENARIOS = ("positioning", "tracking")
SMCS = [c for c in CONTROLLERS if c.startswith("smc")]


def _timed(f, repeats):
    """``(median CPU s, median wall s, min CPU s, value)`` of ``repeats`` calls of ``f``."""
    cpu, wall, val = [], [], None
    for _ in range(repeats):
        c0, w0 = time.thread_time(), time.perf_counter()
        val = f()
        cpu.append(time.thread_time() - c0)
        wall.append(time.perf_counter() - w0)
    return statistics.median(cpu), statistics.median(wall), min(cpu), val


# --------------------------------------------------------------------------------------------
# 1. cost of a step and of the law
# --------------------------------------------------------------------------------------------
@njit(cache=False)  # it links K.control etc.: a cached copy would go stale with them
def _law_loop(ip, fp, DH, mats, cve, vecs, jepp, n):
    """The control law alone (``K.control``: phi, inverse, command) ``n`` times at the initial
    sample (its ``e`` nudged by 1e-18 each time so that nothing is hoisted)."""
    M3, M4, M6, V = K.new_workspace(mats, cve, jepp, vecs)
    K.oracle_eval(0.0, ip, fp, DH, M3, M4, M6, V)
    K.singular_configuration(ip, fp, M6, V)  # as in the step: its bounds certify J_s^-1
    K.belief_eval(ip, fp, DH, M3, M4, M6, V)
    acc = 0.0
    for i in range(n):
        V[K.V_S, 0] += 1e-18
        K.control(ip, fp, M6, V)
        acc += V[K.V_U, 0]
    return acc


@njit(cache=False)  # it links K.control etc.: a cached copy would go stale with them
def _jacobian_loop(ip, fp, DH, mats, cve, vecs, jepp, n, task):
    """``eJe`` (FK + geometric Jacobian), or with ``task`` the PBVS task Jacobian ``J_s``
    (FK, feature, ``L_s``, eq. 3), ``n`` times at joints nudged by 1e-12."""
    M3, M4, M6, V = K.new_workspace(mats, cve, jepp, vecs)
    K.oracle_eval(0.0, ip, fp, DH, M3, M4, M6, V)
    acc = 0.0
    for i in range(n):
        V[K.V_Q, 0] += 1e-12
        if task:
            K.jacobian_at(V, K.V_Q, K.M4_INV, ip, fp, DH, K.DH_TRUE, K.M6_CVE, M3, M4, M6, K.M6_J)
        else:
            K.kinematics(V, K.V_Q, DH, K.DH_TRUE, M4, M6, K.M4_FMC, K.M6_EJE, False, True)
        acc += M6[K.M6_J, 0, 0] + M6[K.M6_EJE, 0, 0]
    return acc


def bench_steps(quick):
    """Per-step cost on the fast path, Ts = 1 ms: whole-run CPU time / steps.

    The rows are measured in interleaved rounds (each round runs every scenario x controller
    once, in a shuffled order), and each row's figure is its median over the rounds: a slow
    spell of the host (another tenant, a frequency change) then costs every row one round
    instead of costing a few rows all their repeats, as back-to-back repeats did.
    """
    dur = {"positioning": 3.0, "tracking": 3.0} if quick else {"positioning": 10.0, "tracking": 10.0}
    rounds = 3 if quick else 9
    keys = [(name, c) for name in SCENARIOS for c in CONTROLLERS]
    scen = {name: scenario_from_dict(get_scenario(name), {"duration": dur[name], "ts": 1e-3})
            for name in SCENARIOS}
    for name, c in keys:  # warm: loaded from the cache, first call done
        fast.simulate_fast(build_run(scen[name], c), duration=0.01)
    cpu = {k: [] for k in keys}
    wall = {k: [] for k in keys}
    last = {}
    order = np.random.default_rng(0)
    for _ in range(rounds):
        for i in order.permutation(len(keys)):
            name, c = keys[i]
            setup = build_run(scen[name], c)
            c0, w0 = time.thread_time(), time.perf_counter()
            res = fast.simulate_fast(setup)
            cpu[keys[i]].append(time.thread_time() - c0)
            wall[keys[i]].append(time.perf_counter() - w0)
            last[keys[i]] = res
    rows = []
    for k in keys:
        res, n = last[k], len(last[k].t)
        med = statistics.median(cpu[k])
        rows.append({"scenario": k[0], "controller": k[1], "ts": 1e-3, "steps": n,
                     "status": res.status, "us_per_step": 1e6 * med / n,
                     "us_per_step_wall": 1e6 * statistics.median(wall[k]) / n,
                     "us_per_step_min": 1e6 * min(cpu[k]) / n,
                     "us_per_step_max": 1e6 * max(cpu[k]) / n, "rounds": rounds,
                     "realtime_factor": 1e-3 / (med / n)})
    return rows


def bench_laws(quick):
    """Cost of the control law alone (the paper's claim: J^T needs no inversion)."""
    n = 20_000 if quick else 100_000
    reps = 3 if quick else 7
    rows = []
    for name in SCENARIOS:
        for c in CONTROLLERS:
            m = fast.fast_model(build_run(get_scenario(name), c), 1e-3)
            args = (m.ip, m.fp, m.dh, m.mats, m.cve, m.vecs, m.jepp)
            _law_loop(*args, 10)
            cpu, wall, cmin, _ = _timed(lambda: _law_loop(*args, n), reps)
            rows.append({"scenario": name, "controller": c, "ns_per_law": 1e9 * cpu / n,
                         "ns_per_law_wall": 1e9 * wall / n, "ns_per_law_min": 1e9 * cmin / n})
    return rows


# --------------------------------------------------------------------------------------------
# 2. simulated seconds per wall second
# --------------------------------------------------------------------------------------------
def bench_realtime(quick):
    rows = []
    reps = 1 if quick else 3
    for ts in (1e-3, 1e-4):
        for name in SCENARIOS:
            full = get_scenario(name).duration
            dur = min(full, 2.0 if quick else full)
            sc = scenario_from_dict(get_scenario(name), {"ts": ts, "duration": dur})
            for c in CONTROLLERS:
                setups = [build_run(sc, c) for _ in range(reps)]
                it = iter(setups)
                cpu, wall, _, res = _timed(lambda: fast.simulate_fast(next(it)), reps)
                rows.append({"scenario": name, "controller": c, "ts": ts, "duration": dur,
                             "status": res.status, "steps": len(res.t),
                             "sim_s_per_wall_s": dur / wall, "sim_s_per_cpu_s": dur / cpu})
    return rows


# --------------------------------------------------------------------------------------------
# 3. batch throughput
# --------------------------------------------------------------------------------------------
def monte_carlo_setups(n_runs, duration, seed=0):
    """Tracking runs with random modelling errors (up to Fig. 12's magnitudes), switching gains
    and Ka within +-20 %, and the eight controllers in turn."""
    rng = np.random.default_rng(seed)
    base = get_scenario("tracking")
    names = list(CONTROLLERS)
    setups = []
    for r in range(n_runs):
        g = rng.uniform(0.8, 1.2, 3)
        sc = scenario_from_dict(base, {"duration": duration, "u_plus_pinv": base.u_plus_pinv * g[0],
                                       "u_plus_transpose": base.u_plus_transpose * g[1],
                                       "Ka": base.Ka * g[2]})
        err = ModelErrors(low_level=rng.uniform(0, 0.2), target_motion=rng.uniform(0, 0.2),
                          camera_translation=rng.uniform(-0.02, 0.02),
                          camera_rotation=rng.uniform(-0.2, 0.2), dh=rng.uniform(0, 0.1),
                          joint=rng.uniform(-0.1, 0.1))
        setups.append(build_run(sc, names[r % len(names)], errors=err))
    return setups


def bench_batch(quick):
    n_runs, duration = (32, 1.0) if quick else (128, 3.0)
    reps = 2 if quick else 3
    t0 = time.perf_counter()
    setups = monte_carlo_setups(n_runs, duration)
    build = (time.perf_counter() - t0) / n_runs
    fast.simulate_batch(setups[:2], duration=0.01)  # warm (compiled and cached)
    walls, steps = [], 0
    for _ in range(reps):
        w0 = time.perf_counter()
        out = fast.simulate_batch(setups, reduce=lambda res, s: (len(res.t), res.status))
        walls.append(time.perf_counter() - w0)
        steps = sum(n for n, _ in out)
    wall = statistics.median(walls)
    import numba
    return {"runs": n_runs, "duration": duration, "arm_steps": steps, "threads":
            numba.config.NUMBA_NUM_THREADS, "wall_s": wall, "arm_steps_per_s": steps / wall,
            "statuses": {s: sum(1 for _, x in out if x == s) for s in {x for _, x in out}},
            "build_run_s_per_run": build,
            "note": "end to end: model arrays, records, SimResult assembly; setups built before"}


# --------------------------------------------------------------------------------------------
# 4. reference points
# --------------------------------------------------------------------------------------------
def bench_baselines(quick):
    out = {}
    n = 100 if quick else 300
    cpu, wall, cmin, _ = _timed(lambda: baseline_numpy.run(n), 3 if quick else 5)
    out["numpy_step_us"] = 1e6 * cpu / n
    out["numpy_step_us_wall"] = 1e6 * wall / n
    # the reference path (readable specification), same task and law
    from smcvs.sim.loop import simulate
    sc = scenario_from_dict(get_scenario("positioning"), {"duration": n * 1e-3})
    setups = [build_run(sc, "smc-acc-pinv") for _ in range(3)]
    it = iter(setups)

    def ref():
        s = next(it)
        return simulate(s.controller, s.oracle, s.plant, sc.ts, sc.duration, belief=s.belief)
    cpu, wall, _, _ = _timed(ref, 3)
    out["reference_step_us"] = 1e6 * cpu / n
    out["reference_step_us_wall"] = 1e6 * wall / n
    # Jacobians
    s = build_run(get_scenario("positioning"), "smc-acc-pinv")
    robot, q = s.oracle.task.robot, s.plant.q.copy()
    m = fast.fast_model(s, 1e-3)
    args = (m.ip, m.fp, m.dh, m.mats, m.cve, m.vecs, m.jepp)
    N = 100_000 if not quick else 20_000
    for task, key in ((False, "fast_eJe_ns"), (True, "fast_task_jacobian_ns")):
        _jacobian_loop(*args, 10, task)
        cpu, _, _, _ = _timed(lambda: _jacobian_loop(*args, N, task), 5)
        out[key] = 1e9 * cpu / N
    cpu, _, _, _ = _timed(lambda: [robot.jacobe(q) for _ in range(2000)], 3)
    out["reference_jacobe_us"] = 1e6 * cpu / 2000
    try:
        import pinocchio as pin
        from smcvs.robot.dynamics import build_pinocchio_model, load_parameters
        model, tool = build_pinocchio_model(robot, load_parameters())
        data = model.createData()
        assert np.allclose(pin.computeFrameJacobian(model, data, q, tool, pin.LOCAL),
                           robot.jacobe(q), atol=1e-12)
        cpu, _, _, _ = _timed(lambda: [pin.computeFrameJacobian(model, data, q, tool, pin.LOCAL)
                                       for _ in range(N // 5)], 5)
        out["pinocchio_frame_jacobian_us"] = 1e6 * cpu / (N // 5)
    except ImportError as exc:
        out["pinocchio_frame_jacobian_us"] = None
        out["pinocchio_note"] = f"not installed: {exc}"
    try:
        import roboticstoolbox as rtb
        from spatialmath import SE3
        R = rtb.DHRobot([rtb.RevoluteDH(d=robot.d[i], a=robot.a[i], alpha=robot.alpha[i],
                                        offset=robot.offset[i]) for i in range(robot.n)],
                        base=SE3(robot.base))
        assert np.allclose(R.jacob0(q), robot.jacob0(q), atol=1e-12)
        cpu, _, _, _ = _timed(lambda: [R.jacob0(q) for _ in range(300)], 3)
        out["rtb_jacob0_us"] = 1e6 * cpu / 300
    except ImportError as exc:
        out["rtb_jacob0_us"] = None
        out["rtb_note"] = f"not installed: {exc}"
    return out


RUN_CMD = ["run", "tracking", "--controller", "smc-acc-pinv"]  # issue 17's first-run command


def _wall(cmd, env=None):
    w0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    return time.perf_counter() - w0


def bench_startup(quick):
    """Wall time of ``smcvs run tracking --controller smc-acc-pinv`` in a new process.

    ``warm_s``: the median of new processes after the first ever (the Numba kernels are in the
    on-disk cache); ``cold_s`` (not with ``quick``): the first ever, with an empty
    ``NUMBA_CACHE_DIR`` (every kernel compiled), and ``after_cold_s`` the next process with that
    cache. Each run is the default 15 s simulation at 1 kHz with its figure and files.
    """
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "smcvs", *RUN_CMD, "--out", str(Path(tmp) / "run")]
        if not quick:
            env = {**os.environ, "NUMBA_CACHE_DIR": str(Path(tmp) / "numba-cache")}
            out["cold_s"] = _wall(cmd, env)
            out["after_cold_s"] = _wall(cmd, env)
        _wall(cmd)  # the package's own cache, warm
        walls = [_wall(cmd) for _ in range(3 if quick else 7)]
        out["warm_s"] = statistics.median(walls)
        out["warm_range_s"] = [min(walls), max(walls)]
        fast_cmd = [sys.executable, "-m", "smcvs", "run", "positioning", "--controller",
                    "smc-acc-pinv", "--duration", "0.05", "--out", str(Path(tmp) / "short")]
        out["smcvs_run_50ms_s"] = statistics.median(_wall(fast_cmd) for _ in range(3))
    return out


def bench_reproduce(quick):
    """Wall time of ``smcvs reproduce --quick`` (and, unless ``quick``, the full one), per part.

    The parts' times are those the reproduction itself writes (``timing.json``).
    """
    out = {}
    for kind in (("quick",) if quick else ("quick", "full")):
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "smcvs", "reproduce", "--out", tmp]
            if kind == "quick":
                cmd.append("--quick")
            w0 = time.perf_counter()
            p = subprocess.run(cmd, capture_output=True, text=True)
            whole = time.perf_counter() - w0
            timing = {}
            if p.returncode == 0 and (Path(tmp) / "timing.json").exists():
                timing = json.loads((Path(tmp) / "timing.json").read_text())
        out[kind] = {"whole_s": whole, "returncode": p.returncode,
                     "part_times_s": timing.get("part_times", {}),
                     "stderr_tail": p.stderr[-500:] if p.returncode else ""}
    return out


# --------------------------------------------------------------------------------------------
# report
# --------------------------------------------------------------------------------------------
def must_hold(R):
    rows = []
    steps = {(r["scenario"], r["controller"]): r for r in R["step_cost"]}
    laws = {(r["scenario"], r["controller"]): r for r in R["law_cost"]}
    smc = [(k, v["us_per_step"]) for k, v in steps.items() if k[1].startswith("smc")]
    worst = max(smc, key=lambda kv: kv[1])
    rows.append({"claim": "<= 3 us per control step of the 6-DOF SMC at 1 kHz (every SMC, both "
                          "tasks)", "measured": f"worst {worst[1]:.2f} us ({worst[0][1]}, "
                          f"{worst[0][0]}); smc-acc-pinv positioning "
                          f"{steps[('positioning', 'smc-acc-pinv')]['us_per_step']:.2f} us",
                 "holds": worst[1] <= 3.0})
    rows.append(item4_row(R))
    rt = min(1e-3 / (v * 1e-6) for _, v in smc)
    rows.append({"claim": ">= 300x real time for one run (SMC, 1 kHz)",
                 "measured": f"slowest SMC {rt:.0f}x", "holds": rt >= 300})
    base = R["baselines"]["numpy_step_us"]
    mine = steps[("positioning", "smc-acc-pinv")]["us_per_step"]
    rows.append({"claim": ">= 50x faster than the straightforward NumPy loop (same run)",
                 "measured": f"{base:.0f} us / {mine:.2f} us = {base / mine:.0f}x "
                             "(positioning, smc-acc-pinv, whole loop step)",
                 "holds": base / mine >= 50})
    b = R["batch"]["arm_steps_per_s"]
    rows.append({"claim": ">= 300,000 arm-steps per second in batch (2 cores)",
                 "measured": f"{b:,.0f} arm-steps/s ({R['batch']['threads']} threads)",
                 "holds": b >= 3e5})
    rep = R.get("reproduce") or {}
    for kind, limit in (("full", 90.0), ("quick", 30.0)):
        r = rep.get(kind)
        claim = f"smcvs reproduce{' --quick' if kind == 'quick' else ''} <= {limit:.0f} s"
        if not r:
            rows.append({"claim": claim, "measured": "not measured", "holds": None})
            continue
        parts = ", ".join(f"{k} {v:.0f} s" for k, v in r["part_times_s"].items())
        rows.append({"claim": claim, "measured": f"{r['whole_s']:.0f} s (exit "
                     f"{r['returncode']}; {parts})",
                     "holds": r["returncode"] == 0 and r["whole_s"] <= limit})
    st = R["startup"]
    rows.append({"claim": "first `smcvs run tracking --controller smc-acc-pinv` in a new process "
                          "after the first ever < 2 s",
                 "measured": f"median {st['warm_s']:.2f} s (range {st['warm_range_s'][0]:.2f}-"
                             f"{st['warm_range_s'][1]:.2f} s)"
                             + (f"; the first ever {st['cold_s']:.0f} s (compiles), the next "
                                f"{st['after_cold_s']:.2f} s" if "cold_s" in st else ""),
                 "holds": st["warm_s"] < 2.0})
    for order, (t, p, c) in {"acc": ("smc-acc-transpose", "smc-acc-pinv", "continuous-vel"),
                             "jerk": ("smc-jerk-transpose", "smc-jerk-pinv",
                                      "continuous-acc")}.items():
        for name in SCENARIOS:
            lt, lp, lc = (laws[(name, x)]["ns_per_law"] for x in (t, p, c))
            st, sp, sc_ = (steps[(name, x)]["us_per_step"] for x in (t, p, c))
            law_ok = lt < lp and lt < lc
            step_ok = st < sp and st < sc_
            why = ""
            if not step_ok:
                why = ("the whole step is dominated by what every law shares (kinematics, "
                       "feature, J_s, the singularity check, the record and, for the "
                       "second-order laws, the closed forms of J_s' q' and de'/dt); the laws "
                       "alone differ by about 70 ns, within the machine's step-to-step noise")
            if not law_ok:
                why = "the law alone is not cheaper: see the law costs"
            rows.append({"claim": f"transpose SMC cheaper than pinv SMC and continuous law "
                                  f"({order}, {name})",
                         "measured": f"law {lt:.0f} / {lp:.0f} / {lc:.0f} ns; whole step "
                                     f"{st:.2f} / {sp:.2f} / {sc_:.2f} us ({t} / {p} / {c})",
                         "holds": law_ok and step_ok, "law_cheaper": law_ok,
                         "step_cheaper": step_ok, "note": why})
    return rows


def item4_row(R):
    """Issue 17 item 4: the control step at or below 1 us for every controller on the fast
    path (the paper's eight and the higher-order laws of eqs. H1-H2), beside the NumPy loop."""
    steps = {(r["scenario"], r["controller"]): r["us_per_step"] for r in R["step_cost"]}
    worst = max(steps.items(), key=lambda kv: kv[1])
    best = min(steps.items(), key=lambda kv: kv[1])
    over = sum(v > 1.0 for v in steps.values())
    base = R["baselines"]["numpy_step_us"]
    return {"claim": "<= 1 us per control step for every controller on the fast path (issue 17 "
                     "item 4; both tasks)",
            "measured": f"worst {worst[1]:.2f} us ({worst[0][1]}, {worst[0][0]}), best "
                        f"{best[1]:.2f} us ({best[0][1]}, {best[0][0]}); {over} of "
                        f"{len(steps)} above 1 us; the NumPy loop {base:.0f} us",
            "holds": worst[1] <= 1.0}


def _table(rows, cols, fmt):
    head = " | ".join(f"{c:>{w}}" for c, w in cols)
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(" | ".join(f"{fmt(c, r):>{w}}" for c, w in cols))
    return "\n".join(lines)


def report(R, sections=(1, 2, 3, 4, 5)):
    out = []
    m = R["meta"]
    out.append(f"smcvs fast-path benchmarks ({'quick' if m['quick'] else 'full'}) on {m['cpu']}, "
               f"{m['cores']} cores, load average {m['load_before']} -> {m['load_after']}; "
               f"numba {m['numba']}, numpy {m['numpy']}; OPENBLAS_CORETYPE="
               f"{m['openblas_coretype']!r}; BLAS rounding emulated: {m['blas_compatible']}")
    out.append("\n1. cost per control step on the fast path, Ts = 1 ms (CPU us; wall median; law "
               "alone in CPU ns)")
    laws = {(r["scenario"], r["controller"]): r for r in R["law_cost"]}
    rows = [dict(r, law=laws[(r["scenario"], r["controller"])]["ns_per_law"])
            for r in R["step_cost"]]
    out.append(_table(rows, [("scenario", 11), ("controller", 18), ("us/step", 8),
                             ("wall us", 8), ("x real time", 11), ("law ns", 7)],
                      lambda c, r: {"scenario": r["scenario"], "controller": r["controller"],
                                    "us/step": f"{r['us_per_step']:.2f}",
                                    "wall us": f"{r['us_per_step_wall']:.2f}",
                                    "x real time": f"{r['realtime_factor']:.0f}",
                                    "law ns": f"{r['law']:.0f}"}[c]))
    if sections == (1,):
        out.append(f"\nthe straightforward NumPy loop (baseline_numpy.py): "
                   f"{R['baselines']['numpy_step_us']:.0f} us a step; the reference path "
                   f"{R['baselines']['reference_step_us']:.0f} us")
        return "\n".join(out + ["\nmust hold:"] + [
            f"  [{'PASS' if r['holds'] else 'FAIL'}] {r['claim']}: {r['measured']}"
            for r in R["must_hold"]])
    out.append("\n2. simulated seconds per wall second, single runs end to end")
    rt = {}
    for r in R["realtime"]:
        rt.setdefault((r["scenario"], r["controller"]), {})[r["ts"]] = r
    rows = [{"scenario": k[0], "controller": k[1], "by_ts": v} for k, v in rt.items()]
    out.append(_table(rows, [("scenario", 11), ("controller", 18), ("Ts 1 ms", 9),
                             ("Ts 0.1 ms", 9)],
                      lambda c, r: {"scenario": r["scenario"], "controller": r["controller"],
                                    "Ts 1 ms": f"{r['by_ts'][1e-3]['sim_s_per_wall_s']:.0f}",
                                    "Ts 0.1 ms": f"{r['by_ts'][1e-4]['sim_s_per_wall_s']:.0f}"}[c]))
    b = R["batch"]
    out.append(f"\n3. batch: {b['runs']} perturbed tracking runs x {b['duration']} s at 1 ms, "
               f"{b['threads']} threads: {b['arm_steps_per_s']:,.0f} arm-steps/s "
               f"({b['wall_s']:.2f} s; statuses {b['statuses']}; build_run "
               f"{1e3 * b['build_run_s_per_run']:.1f} ms per run, not counted)")
    B = R["baselines"]
    fs = {(r["scenario"], r["controller"]): r for r in R["step_cost"]}[
        ("positioning", "smc-acc-pinv")]["us_per_step"]
    out.append("\n4. reference points (same run)")
    lines = [("straightforward NumPy step + Euler (baseline_numpy.py)", B["numpy_step_us"], "us",
              B["numpy_step_us"] / fs),
             ("reference path step (smcvs.sim.loop.simulate)", B["reference_step_us"], "us",
              B["reference_step_us"] / fs),
             ("fast path step (positioning, smc-acc-pinv)", fs, "us", 1.0),
             ("fast path eJe (FK + Jacobian), compiled loop", B["fast_eJe_ns"] / 1e3, "us", None),
             ("fast path J_s (FK, feature, L_s, eq. 3)", B["fast_task_jacobian_ns"] / 1e3, "us",
              None),
             ("reference DHRobot.jacobe", B["reference_jacobe_us"], "us", None)]
    if B.get("pinocchio_frame_jacobian_us") is not None:
        lines.append(("Pinocchio computeFrameJacobian (from Python)",
                      B["pinocchio_frame_jacobian_us"], "us", None))
    if B.get("rtb_jacob0_us") is not None:
        lines.append(("Robotics Toolbox DHRobot.jacob0", B["rtb_jacob0_us"], "us", None))
    for name, v, unit, ratio in lines:
        out.append(f"  {name:<55} {v:10.3f} {unit}" + (f"   ({ratio:.0f}x the fast step)"
                                                        if ratio and ratio != 1.0 else ""))
    S = R["startup"]
    out.append(f"  `smcvs {' '.join(RUN_CMD)}` in a new process: warm {S['warm_s']:.2f} s"
               + (f", first ever {S['cold_s']:.0f} s" if "cold_s" in S else "")
               + f"; a 50 ms run {S['smcvs_run_50ms_s']:.2f} s")
    for kind, rp in (R.get("reproduce") or {}).items():
        parts = ", ".join(f"{k} {v:.0f} s" for k, v in rp["part_times_s"].items())
        out.append(f"  smcvs reproduce ({kind}): {rp['whole_s']:.0f} s (exit {rp['returncode']}"
                   f"){': ' + parts if parts else ''}")
    out.append("\nmust hold:")
    mark = {True: "PASS", False: "FAIL", None: "n/a "}
    for r in R["must_hold"]:
        out.append(f"  [{mark[r['holds']]}] {r['claim']}: {r['measured']}")
        if r.get("note"):
            out.append(f"         why: {r['note']}")
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs, fewer repeats")
    ap.add_argument("--no-reproduce", action="store_true", help="skip timing smcvs reproduce")
    ap.add_argument("--out", default=str(HERE / "results.json"), help="JSON results file")
    ap.add_argument("--steps-only", action="store_true",
                    help="only 1. (step and law cost of every controller) and the NumPy loop, "
                         "with issue 17 item 4's must-hold")
    args = ap.parse_args(argv)
    import numba
    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    fast.simulate_fast(build_run(get_scenario("positioning"), "smc-acc-pinv"), duration=0.01)
    R = {"meta": {"quick": args.quick, "date": time.strftime("%Y-%m-%d %H:%M:%S"),
                  "python": platform.python_version(), "numpy": np.__version__,
                  "numba": numba.__version__, "cores": os.cpu_count(),
                  "cpu": platform.processor() or platform.machine(),
                  "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE"),
                  "blas_compatible": fast.blas_compatible(),
                  "timing": "per-step: median thread CPU time over repeats; batch and real-time "
                            "factors: wall time"}}
    try:
        with open("/proc/cpuinfo") as f:
            R["meta"]["cpu"] = next(line.split(":", 1)[1].strip() for line in f
                                    if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    steps = [("step_cost", bench_steps), ("law_cost", bench_laws), ("realtime", bench_realtime),
             ("batch", bench_batch), ("baselines", bench_baselines)]
    if args.steps_only:
        steps = [x for x in steps if x[0] in ("step_cost", "law_cost", "baselines")]
    for key, f in steps:
        print(f"running {key} ...", file=sys.stderr, flush=True)
        R[key] = f(args.quick)
    if args.steps_only:
        R["meta"]["load_after"] = round(os.getloadavg()[0], 2)
        R["meta"]["load_before"] = round(load0, 2) if load0 is not None else None
        R["must_hold"] = [item4_row(R)]
        text = report(R, sections=(1,))
        print(text)
        Path(args.out).write_text(json.dumps(R, indent=1, default=float) + "\n")
        print(f"\nresults -> {args.out}")
        return 0
    print("running startup ...", file=sys.stderr, flush=True)
    R["startup"] = bench_startup(args.quick)
    if not args.no_reproduce:
        print("running smcvs reproduce ...", file=sys.stderr, flush=True)
        R["reproduce"] = bench_reproduce(args.quick)
    R["meta"]["load_before"] = round(load0, 2) if load0 is not None else None
    R["meta"]["load_after"] = round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else None
    R["must_hold"] = must_hold(R)
    text = report(R)
    print(text)
    Path(args.out).write_text(json.dumps(R, indent=1, default=float) + "\n")
    print(f"\nresults -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
