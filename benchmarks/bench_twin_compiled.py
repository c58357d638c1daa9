"""The ``beyond`` study's twin runs: the compiled twin (``engine='fast'``) against the Python loop.

For each law of the study's twin (``smcvs.study.beyond.TWIN_LAWS``) x estimator
(``ESTIMATOR_NAMES``), one twin job as :func:`smcvs.study.beyond._twin_job` runs it
(``run_experiment`` plus ``run_metrics``: the whole per-run cost the study pays), at
``--sigma`` px on ``--scenario``, ``--duration`` s, on both engines, interleaved (reference,
fast, reference, fast, ...) so that both meet the same machine load; ``--repeats`` rounds.
Per job it records this thread's CPU time (``time.thread_time``) and the wall time; the table
gives the medians per run and the ratio reference / fast of the CPU medians (the speed-up per
run measured here), and, for the pose alone, OpenCV's ``estimate_pose`` against the compiled
``estimate_square`` per call (microseconds). ``--part experiment`` times instead the twin runs of
the experiment part (``smcvs.study.experiment.EXPERIMENT_RUNS`` whose scenario renders images,
in the reproduction's vision ``REPRODUCTION_VISION = 'centroids'``).

Usage::

    python benchmarks/bench_twin_compiled.py [--part beyond|experiment] [--duration 60]
        [--repeats 3] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from smcvs.study import beyond
from smcvs.study.experiment import run_experiment

HERE = Path(__file__).resolve().parent


def _job(scen, law, est, sigma, duration, engine):
    over = {"vision": "exact", "centroid_noise": sigma, "seed": 0, "derivative": est,
            "duration": duration}
    c0, w0 = time.thread_time(), time.perf_counter()
    summary, res = run_experiment(scen, law, overrides=over, figures=False, engine=engine)
    beyond.run_metrics(res.t, res.extra["e_true"], res.command, beyond.STEADY_FROM[scen], res.e)
    return time.thread_time() - c0, time.perf_counter() - w0, summary


def _experiment_jobs(duration):
    """``(label, run)`` of the experiment part's twin runs; ``run(engine)`` times one."""
    from smcvs.scenarios.experiment import get_experiment
    from smcvs.study.experiment import EXPERIMENT_RUNS, REPRODUCTION_VISION
    out = []
    for label, scen, ctrl, errs, over in EXPERIMENT_RUNS:
        if get_experiment(scen).vision != "image":
            continue
        over = {**over, "vision": REPRODUCTION_VISION, "duration": duration}

        def run(engine, scen=scen, ctrl=ctrl, errs=errs, over=over):
            c0, w0 = time.thread_time(), time.perf_counter()
            summary, _ = run_experiment(scen, ctrl, errors=errs, overrides=over, figures=False,
                                        engine=engine)
            return time.thread_time() - c0, time.perf_counter() - w0, summary
        out.append((label, run))
    return out


def _pose_us(n=2000):
    """Microseconds per pose: ``estimate_pose`` (OpenCV) and the compiled ``estimate_square``,
    on one noisy view of the tracking twin."""
    from smcvs.scenarios.experiment import build_experiment, experiment_from_dict, get_experiment
    from smcvs.sim import _fast_pose as FP
    from smcvs.vision.pose import IPPE_ORDER, estimate_pose
    sc = experiment_from_dict(get_experiment("experiment-tracking"), {"vision": "exact"})
    st = build_experiment(sc, "smc-acc-pinv")
    cam, mk = st.vision.camera, st.vision.markers
    cMo = st.task.cMo(st.q0, 0.0)
    cP = mk.points @ cMo[:3, :3].T + cMo[:3, 3]
    uv = np.column_stack((cam.u0 + cam.px * cP[:, 0] / cP[:, 2],
                          cam.v0 + cam.py * cP[:, 1] / cP[:, 2]))
    uv = uv + 0.25 * np.random.default_rng(0).standard_normal((4, 2))
    obj = np.ascontiguousarray(mk.points[list(IPPE_ORDER)])
    camv = np.array([cam.px, cam.py, cam.u0, cam.v0])
    half = 0.5 * float(np.hypot(*(obj[1, :2] - obj[0, :2])))
    out = np.empty((4, 4))
    FP.estimate_square(uv, obj, camv, half, cMo, True, True, out)
    t0 = time.thread_time()
    for _ in range(n):
        estimate_pose(uv, cam, mk, guess=cMo, centroid_correction=False)
    t1 = time.thread_time()
    for _ in range(n):
        FP.estimate_square(uv, obj, camv, half, cMo, True, True, out)
    t2 = time.thread_time()
    return 1e6 * (t1 - t0) / n, 1e6 * (t2 - t1) / n


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="experiment-tracking", choices=beyond.TWIN_SCENARIOS)
    ap.add_argument("--duration", type=float, default=60.0, help="simulated s of each run")
    ap.add_argument("--sigma", type=float, default=0.25, help="centroid noise (px)")
    ap.add_argument("--repeats", type=int, default=3, help="rounds of every job on each engine")
    ap.add_argument("--part", default="beyond", choices=("beyond", "experiment"),
                    help="the beyond study's twin jobs, or the experiment part's twin runs")
    ap.add_argument("--out", default=None,
                    help="default measured/twin_compiled[_experiment].json")
    a = ap.parse_args(argv)
    a.out = a.out or str(HERE / "measured" / ("twin_compiled.json" if a.part == "beyond"
                                              else "twin_compiled_experiment.json"))
    load0 = os.getloadavg()
    for engine in ("reference", "fast"):  # imports, kernel loading, first-call costs
        _job(a.scenario, "smc-acc-pinv", "backward-euler", a.sigma, 1.0, engine)
    rows = []
    tot = {"reference": [0.0] * a.repeats, "fast": [0.0] * a.repeats}
    if a.part == "beyond":
        jobs = [(f"{law} {est}", law, est,
                 lambda engine, law=law, est=est: _job(a.scenario, law, est, a.sigma,
                                                       a.duration, engine))
                for law in beyond.TWIN_LAWS for est in beyond.ESTIMATOR_NAMES]
    else:
        jobs = [(label, label, "", run) for label, run in _experiment_jobs(a.duration)]
    for label, law, est, run in jobs:
        cpu = {"reference": [], "fast": []}
        wall = {"reference": [], "fast": []}
        status = {}
        for r in range(a.repeats):
            for engine in ("reference", "fast"):
                c, w, s = run(engine)
                cpu[engine].append(c)
                wall[engine].append(w)
                tot[engine][r] += c
                status[engine] = (s["status"], s["engine"], s["simulated_time"])
        med = {k: statistics.median(v) for k, v in cpu.items()}
        rows.append({"law": law, "estimator": est, "status": status["fast"][0],
                     "engine_fast": status["fast"][1],
                     "simulated_s": status["fast"][2],
                     "reference_cpu_s": med["reference"], "fast_cpu_s": med["fast"],
                     "reference_wall_s": statistics.median(wall["reference"]),
                     "fast_wall_s": statistics.median(wall["fast"]),
                     "speedup_cpu": med["reference"] / med["fast"]})
        print(f"{label:58s} {rows[-1]['status']:14s} ({rows[-1]['simulated_s']:5.1f} s) "
              f"reference {med['reference']:.3f} s  fast {med['fast']:.4f} s CPU  "
              f"x{rows[-1]['speedup_cpu']:.1f}", flush=True)
    pose = _pose_us()
    total = {k: statistics.median(v) for k, v in tot.items()}
    full = [r for r in rows if r["status"] == "ok"]
    result = {
        "what": ("beyond twin jobs (run_experiment + run_metrics)" if a.part == "beyond" else
                 "the experiment part's twin runs (run_experiment, vision 'centroids')")
        + ", Python loop vs compiled twin, CPU medians of interleaved runs in one process",
        "part": a.part, "scenario": a.scenario if a.part == "beyond" else None,
        "duration": a.duration, "sigma": a.sigma,
        "repeats": a.repeats, "rows": rows,
        "speedup_cpu_median_full_runs": statistics.median(r["speedup_cpu"] for r in full)
        if full else None,
        "all_jobs_cpu_s": total, "all_jobs_speedup_cpu": total["reference"] / total["fast"],
        "pose_us": {"opencv": pose[0], "compiled": pose[1], "speedup": pose[0] / pose[1]},
        "machine": {"python": platform.python_version(), "cpu": platform.processor(),
                    "cores": os.cpu_count(), "load_before": load0,
                    "load_after": os.getloadavg()},
    }
    print(f"all jobs: reference {total['reference']:.2f} s CPU, fast {total['fast']:.3f} s CPU:"
          f" x{result['all_jobs_speedup_cpu']:.1f}; full-length runs median "
          f"x{result['speedup_cpu_median_full_runs']:.1f}; pose {pose[0]:.0f} us -> "
          f"{pose[1]:.1f} us (load {load0[0]:.1f} -> {os.getloadavg()[0]:.1f})")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
