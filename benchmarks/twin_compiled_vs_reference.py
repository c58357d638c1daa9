"""The ``beyond`` study's twin numbers on the compiled twin against the reference loop.

For a subset of the study's twin jobs (:func:`smcvs.study.beyond._twin_job`: ``--seeds`` seeds
x every law x every estimator x ``--sigma`` px, tracking and positioning, optionally with the
30 % Jacobian error on tracking), one run with ``run_experiment(engine='reference')`` (the loop
of main before the compiled twin) and one with ``engine='fast'``, in the same process; per
metric of :func:`smcvs.study.beyond.run_metrics` (``e_T``, ``e_R``, ``e_Ti``, ``e_Ri``,
``tv_per_s``, ``tilt_noise``) the ratio fast / reference, its median and range over the jobs,
and the statuses. Sliding-mode runs amplify the pose's 1e-7 rounding-level differences
(``sign(phi)``), so single runs drift apart over 60 s: the ratios are the measure.

Usage::

    python benchmarks/twin_compiled_vs_reference.py [--seeds 2] [--sigma 0.25] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from smcvs.study import beyond
from smcvs.study.experiment import run_experiment

HERE = Path(__file__).resolve().parent
METRICS = ("e_T", "e_R", "e_Ti", "e_Ri", "tv_per_s", "tilt_noise")


def _job(job, engine):
    over = {"vision": "exact", "centroid_noise": job["sigma"], "seed": job["seed"],
            "derivative": job["estimator"]}
    if job["duration"] is not None:
        over["duration"] = job["duration"]
    errors = {"jacobian": beyond.JACOBIAN_ERROR} if job["jacobian"] else None
    t0 = time.perf_counter()
    summary, res = run_experiment(job["scenario"], job["law"], errors=errors, overrides=over,
                                  figures=False, engine=engine)
    wall = time.perf_counter() - t0
    m = beyond.run_metrics(res.t, res.extra["e_true"], res.command,
                           beyond.STEADY_FROM[job["scenario"]], res.e)
    pe = np.asarray(res.extra["pose_error"], dtype=float)
    m["tilt_noise"] = float(np.sqrt(np.mean(pe[:, 1] ** 2) / 2.0)) if len(pe) else 0.0
    return m, summary["status"], summary["engine"], wall


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--sigma", type=float, default=0.25)
    ap.add_argument("--duration", type=float, default=None, help="s (default: the 60 s runs)")
    ap.add_argument("--jacobian", action="store_true", help="also tracking with j_e = 30 %")
    ap.add_argument("--out", default=str(HERE / "measured" / "twin_compiled_vs_reference.json"))
    a = ap.parse_args(argv)
    jobs = [{"scenario": s, "law": law, "estimator": est, "sigma": a.sigma, "seed": seed,
             "duration": a.duration, "jacobian": j}
            for s in beyond.TWIN_SCENARIOS for law in beyond.TWIN_LAWS
            for est in beyond.ESTIMATOR_NAMES for seed in range(a.seeds)
            for j in ((False, True) if a.jacobian and s == "experiment-tracking" else (False,))]
    _job(dict(jobs[0], duration=1.0), "fast")  # compile / load the kernels
    rows = []
    for job in jobs:
        mr, sr, er, wr = _job(job, "reference")
        mf, sf, ef, wf = _job(job, "fast")
        ratio = {k: (mf[k] / mr[k] if mr[k] else (1.0 if mf[k] == mr[k] else float("inf")))
                 for k in METRICS}
        rows.append({**job, "status_reference": sr, "status_fast": sf, "engine_fast": ef,
                     "wall_reference": wr, "wall_fast": wf, "ratio": ratio,
                     "reference": {k: mr[k] for k in METRICS},
                     "fast": {k: mf[k] for k in METRICS}})
        worst = max(abs(r - 1.0) for r in ratio.values())
        print(f"{job['scenario']:24s} {job['law']:13s} {job['estimator']:15s} seed {job['seed']}"
              f"{' +J' if job['jacobian'] else '   '} {sr}/{sf} {ef:9s} max|ratio-1| "
              f"{worst:.2e}  {wr:.2f} s / {wf:.3f} s", flush=True)
    summary = {k: {"median": statistics.median(r["ratio"][k] for r in rows),
                   "min": min(r["ratio"][k] for r in rows),
                   "max": max(r["ratio"][k] for r in rows)} for k in METRICS}
    result = {"what": "beyond twin metrics, compiled twin / reference loop, same jobs",
              "jobs": len(rows), "sigma": a.sigma, "seeds": a.seeds,
              "statuses_equal": sum(r["status_reference"] == r["status_fast"] for r in rows),
              "all_fast": all(r["engine_fast"] == "fast" for r in rows),
              "ratios": summary,
              "wall_median": {"reference": statistics.median(r["wall_reference"] for r in rows),
                              "fast": statistics.median(r["wall_fast"] for r in rows)},
              "rows": rows}
    for k, v in summary.items():
        print(f"{k:12s} ratio median {v['median']:.5f}  range [{v['min']:.4f}, {v['max']:.4f}]")
    print(f"statuses equal {result['statuses_equal']}/{len(rows)}; run wall medians "
          f"{result['wall_median']['reference']:.3f} s / {result['wall_median']['fast']:.4f} s")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
