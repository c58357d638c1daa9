"""The exact-vision 1 kHz runs of the reproduction (IBVS, eye-to-hand) on the compiled path
(:mod:`smcvs.sim.fast_multirate`) against the reference multi-rate loop, in one process.

For each such run of ``smcvs.study.experiment.EXPERIMENT_RUNS``, ``--repeats`` rounds of one run
of ``--duration`` simulated seconds with each engine, interleaved (reference, fast, reference,
...) so that both meet the same machine load. Per run it records the CPU time of this thread
(``time.thread_time``); the table gives the CPU medians per step and their ratio. With
``--full``, one full-length run (the scenario's duration) with each engine and their claim
metrics (max / final ``||e||``, final / initial ratio, ``phi`` band, status).

Usage::

    python benchmarks/bench_camera_tasks.py [--duration 3] [--repeats 3] [--full] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

from smcvs.scenarios.experiment import get_experiment
from smcvs.study.experiment import EXPERIMENT_RUNS, run_experiment

HERE = Path(__file__).resolve().parent
METRICS = ("status", "max_error_norm", "final_error_norm", "initial_error_norm", "phi_band",
           "max_joint_speed")


def _one(scen, ctrl, errs, over, engine):
    c0 = time.thread_time()
    s, _ = run_experiment(scen, ctrl, errors=errs, overrides=over, figures=False, engine=engine)
    return time.thread_time() - c0, s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3.0, help="simulated s of each timed run")
    ap.add_argument("--repeats", type=int, default=3, help="rounds of every run per engine")
    ap.add_argument("--full", action="store_true", help="also one full-length run per engine")
    ap.add_argument("--out", default=str(HERE / "measured" / "camera_tasks.json"))
    a = ap.parse_args(argv)
    load0 = os.getloadavg()
    jobs = [j for j in EXPERIMENT_RUNS if get_experiment(j[1]).vision == "exact"]
    for _, scen, ctrl, errs, over in jobs:  # imports, the kernels' cache, first-call costs
        _one(scen, ctrl, errs, dict(over, duration=0.05), "fast")
    rows = []
    for label, scen, ctrl, errs, over in jobs:
        steps = int(round(a.duration / get_experiment(scen).ts))
        cpu = {"reference": [], "fast": []}
        for _ in range(a.repeats):
            for engine in cpu:
                c, s = _one(scen, ctrl, errs, dict(over, duration=a.duration), engine)
                assert s["engine"] == engine, s["engine"]
                cpu[engine].append(c)
        med = {e: 1e6 * statistics.median(v) / steps for e, v in cpu.items()}
        row = {"run": label, "steps": steps, "reference_cpu_us_per_step": med["reference"],
               "fast_cpu_us_per_step": med["fast"],
               "reference_cpu_us_range": [1e6 * min(cpu["reference"]) / steps,
                                          1e6 * max(cpu["reference"]) / steps],
               "fast_cpu_us_range": [1e6 * min(cpu["fast"]) / steps,
                                     1e6 * max(cpu["fast"]) / steps],
               "speedup_cpu": med["reference"] / med["fast"]}
        print(f"{label:42s} reference {med['reference']:6.1f} us/step  fast "
              f"{med['fast']:5.2f} us/step  x{row['speedup_cpu']:.0f}", flush=True)
        if a.full:
            full = {}
            for engine in ("reference", "fast"):
                c, s = _one(scen, ctrl, errs, dict(over), engine)
                full[engine] = {k: s[k] for k in METRICS}
                full[engine]["final_over_initial"] = s["final_error_norm"] / \
                    s["initial_error_norm"]
                full[engine]["cpu_s"] = c
                print(f"    full length, {engine:9s}: " + ", ".join(
                    f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                    for k, v in full[engine].items()), flush=True)
            row["full_length"] = full
        rows.append(row)
    result = {
        "what": "exact-vision 1 kHz runs (IBVS, eye-to-hand) of the reproduction: reference "
                "multi-rate loop vs the compiled path, CPU medians of interleaved runs",
        "duration": a.duration, "repeats": a.repeats, "runs": rows,
        "machine": {"python": platform.python_version(), "cpu": platform.processor(),
                    "cores": os.cpu_count(), "load_before": load0,
                    "load_after": os.getloadavg()},
    }
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
