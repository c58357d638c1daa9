"""Where one control step of the fast path spends its time (issue 17 item 4).

For each task x controller, one compiled run (``_fast_kernels.run_one``, Ts = 1 ms) records the
joint state ``q, q', q''`` of every sample. Compiled replay loops then go over the recorded
samples, set the state of sample ``k`` and call the parts of the step cumulatively:

======  ===============================================================================
loop    what it runs at each recorded sample
======  ===============================================================================
state   the state only (the loops' own cost, subtracted from the next)
target  + the desired pose ``F_M_C*(t)`` (and a moving target's twist) and its inverse
kinem   + the arm's kinematics (frames, camera pose, ``eJe``)
feature + the feature ``s`` (eq. 58: ``C*_M_C``, its ``thetau``)
jacob   + ``L_s`` and ``J_s = L_s cVe eJe`` (eq. 3)
oracle  the state + the whole ``oracle_eval`` (the four above, then the rates ``J_s' q'``,
        ``de/dt``, ``de'/dt`` and ``e'``, ``e''``: ``oracle - jacob``)
check   + the singularity check
belief  + the controller's belief
law     + the control law
camera  + the record's camera ``thetau`` (the near-pi branch: the camera looks down)
step    the state + the whole ``step`` (the four parts again, hold, record, forward Euler)
======  ===============================================================================

A part's cost is the difference of two loops' per-sample medians (``target - state``, ...,
``check - oracle``, ..., ``camera - law`` for the record's ``thetau`` and ``step - law`` for the step's
own work: state checks, hold, the whole record, Euler). The loops of all rows run in interleaved
rounds (thread CPU time), so that a slow spell of the host costs every loop one round. The
whole run's ``run_one`` per step is timed in the same rounds, for comparison with ``step``, and
so is the straightforward NumPy step of ``baseline_numpy.py`` (the bench's yardstick: how fast
the host was).

Usage::

    python benchmarks/step_anatomy.py [--rows all | tracking:smc-jerk-pinv,positioning:...]
        [--rounds 7] [--duration 10] [--out FILE]

The first call compiles the replay loops (about 20 s; then Numba's cache).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np
from numba import njit

import baseline_numpy

from smcvs.control.laws import CONTROLLERS
from smcvs.scenarios.paper import build_run, get_scenario, scenario_from_dict
from smcvs.sim import _fast_kernels as K
from smcvs.sim import fast

LOOPS = ("state", "target", "kinem", "feature", "jacob", "oracle", "check", "belief", "law",
         "camera", "step")
NUMPY_STEPS = 200
DEFAULT_ROWS = ("tracking:smc-jerk-pinv", "tracking:continuous-acc", "tracking:smc-acc-transpose",
                "positioning:smc-jerk-pinv", "positioning:sta-vel-transpose")


@njit(cache=True)
def replay(ip, fp, DH, mats, cve, vecs, jepp, q, qd, qdd, upto):
    """Loop ``upto`` of :data:`LOOPS` over the recorded samples; returns a checksum (so that
    nothing is optimised away)."""
    M3, M4, M6, V = K.new_workspace(mats, cve, jepp, vecs)
    n = q.shape[0]
    scratch = np.empty(n * K.N_REC)  # the run's record size: the same memory traffic
    ts = fp[K.F_TS]
    acc = 0.0
    for k in range(n):
        for i in range(6):
            V[K.V_Q, i] = q[k, i]
            V[K.V_QD, i] = qd[k, i]
            V[K.V_QDD, i] = qdd[k, i]
        if upto == 10:
            K.step(k, ip, fp, DH, M3, M4, M6, V, scratch)
            acc += scratch[n * K.R_CAM + 6 * k + 3]
            continue
        if 1 <= upto <= 4:  # oracle_eval's parts, in its order
            K.oracle_target(ip, k * ts, M3, M4, V, K.M4_FMCS)
            K.inv_transform(M4, K.M4_FMCS, K.M4_INV)
        if 2 <= upto <= 4:
            K.kinematics(V, K.V_Q, DH, K.DH_TRUE, M4, M6, K.M4_FMC, K.M6_EJE, True, True)
        if 3 <= upto <= 4:
            K.feature(M4, K.M4_INV, K.M4_FMC, fp[K.F_TWO], M3, V, K.V_S)
        if upto == 4:
            K.interaction(M4, V, K.V_S, M3, M6, K.M6_LT)
            K.task_jacobian(M6, K.M6_LT, K.M6_CVE, K.M6_EJE, K.M6_J, ip[K.I_CVE_UR0] != 0)
        if upto >= 5:
            K.oracle_eval(k * ts, ip, fp, DH, M3, M4, M6, V)
        if upto >= 6:
            acc += K.singular_configuration(ip, fp, M6, V)
        if upto >= 7:
            K.belief_eval(ip, fp, DH, M3, M4, M6, V)
        if upto >= 8:
            K.control(ip, fp, M6, V)
        if upto >= 9:
            a, b, c = K.thetau(M4, K.M4_FMC, fp[K.F_TWO], M3)
            acc += a + b + c
        acc += V[K.V_U, 0] + V[K.V_S, 0]
    return acc


def _row(spec, duration):
    task, ctrl = spec.split(":")
    sc = scenario_from_dict(get_scenario(task), {"duration": duration, "ts": 1e-3})
    m = fast.fast_model(build_run(sc, ctrl), 1e-3)
    n = fast._n_steps(1e-3, duration)
    rec, out = np.empty(n * K.N_REC), np.zeros(K.N_OUT)
    args = (m.ip, m.fp, m.dh, m.mats, m.cve, m.vecs, m.jepp)
    status, k = K.run_one(*args, n, rec, out)
    if status != K.ST_OK:
        raise SystemExit(f"{spec}: the run stopped at sample {k} (status {status})")
    return args, n, rec, out, inputs(fast.record_columns(rec, n), m.ip, m.vecs)


def inputs(cols, ip, vecs):
    """The joint state ``q, q', q''`` each sample of a run starts from, from its record.

    The record keeps the state after the hold: the command of a velocity-level law is the
    recorded ``q'`` of its own sample (an acceleration-level one's, ``q''``), so that sample
    started from the previous sample's (the initial state at sample 0)."""
    q, qd, qdd = (np.array(cols[c]) for c in ("q", "qd", "qdd"))
    held = {K.VEL: (qd, K.V_QD0), K.ACC: (qdd, K.V_QDD0)}.get(int(ip[K.I_ORDER]))
    if held is not None:
        x, init = held
        x[1:] = x[:-1].copy()
        x[0] = vecs[init]
    return q, qd, qdd


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", default=",".join(DEFAULT_ROWS),
                    help="comma-separated task:controller rows, or 'all' (the bench's 36)")
    ap.add_argument("--rounds", type=int, default=7, help="interleaved rounds (default 7)")
    ap.add_argument("--duration", type=float, default=10.0, help="run length (s), default 10")
    ap.add_argument("--out", default=None, help="JSON results file (default: print only)")
    a = ap.parse_args(argv)
    specs = ([f"{t}:{c}" for t in ("positioning", "tracking") for c in CONTROLLERS]
             if a.rows == "all" else a.rows.split(","))
    rows = {spec: _row(spec, a.duration) for spec in specs}
    for args, n, rec, out, (q, qd, qdd) in rows.values():  # compile or load, warm
        for upto in range(len(LOOPS)):
            replay(*args, q[:10], qd[:10], qdd[:10], upto)
    cpu = {(spec, name): [] for spec in rows for name in LOOPS + ("run_one",)}
    numpy_step = []
    order = np.random.default_rng(0)
    for r in range(a.rounds):
        jobs = [(spec, u) for spec in rows for u in range(len(LOOPS) + 1)]
        for i in order.permutation(len(jobs)):
            spec, u = jobs[i]
            args, n, rec, out, (q, qd, qdd) = rows[spec]
            c0 = time.thread_time()
            if u == len(LOOPS):
                K.run_one(*args, n, rec, out)
            else:
                replay(*args, q, qd, qdd, u)
            cpu[(spec, (LOOPS + ("run_one",))[u])].append((time.thread_time() - c0) / n)
        c0 = time.thread_time()
        baseline_numpy.run(NUMPY_STEPS)
        numpy_step.append((time.thread_time() - c0) / NUMPY_STEPS)
        print(f"round {r + 1}/{a.rounds}", file=sys.stderr)
    results = []
    for spec in rows:
        ns = {name: 1e9 * statistics.median(cpu[(spec, name)]) for name in LOOPS + ("run_one",)}
        parts = {"target": ns["target"] - ns["state"], "kinematics": ns["kinem"] - ns["target"],
                 "feature": ns["feature"] - ns["kinem"], "jacobian": ns["jacob"] - ns["feature"],
                 "rates": ns["oracle"] - ns["jacob"],
                 "oracle": ns["oracle"] - ns["state"], "check": ns["check"] - ns["oracle"],
                 "belief": ns["belief"] - ns["check"], "law": ns["law"] - ns["belief"],
                 "camera_thetau": ns["camera"] - ns["law"],
                 "step_own": ns["step"] - ns["law"], "step": ns["step"] - ns["state"]}
        results.append({"row": spec, "loops_ns": ns, "parts_ns": parts,
                        "run_one_ns": ns["run_one"]})
        print(f"{spec}: run_one {ns['run_one']:.0f} ns/step; replayed step {parts['step']:.0f} ="
              f" oracle {parts['oracle']:.0f} (target {parts['target']:.0f}, kinematics"
              f" {parts['kinematics']:.0f}, feature {parts['feature']:.0f}, L_s and J_s"
              f" {parts['jacobian']:.0f}, rates {parts['rates']:.0f}) + check {parts['check']:.0f} + belief"
              f" {parts['belief']:.0f} + law {parts['law']:.0f} + the step's own"
              f" {parts['step_own']:.0f} (of it the camera thetau {parts['camera_thetau']:.0f})")
    base = 1e6 * statistics.median(numpy_step)
    print(f"the straightforward NumPy step (baseline_numpy.py), same rounds: {base:.0f} us")
    if a.out:
        with open(a.out, "w") as fh:
            json.dump({"rounds": a.rounds, "duration": a.duration, "ts": 1e-3,
                       "date": time.strftime("%Y-%m-%d"), "numpy_step_us": base,
                       "rows": results}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
