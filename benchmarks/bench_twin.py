"""The Sec. 11 twin: the fast vision mode (``'centroids'``) against the image path, in one run.

For each image run of the reproduction (``smcvs.study.experiment.EXPERIMENT_RUNS`` whose
scenario renders images: positioning and tracking, SMC and continuous law, with and without
the Jacobian error, the noise-free sensitivity run), one run of ``--duration`` simulated seconds
in each vision mode, interleaved (image, centroids, image, centroids, ...) so that both meet
the same machine load; ``--repeats`` rounds. Per run it records the CPU time of this thread
(``time.thread_time``) and the wall time; the table gives the medians per vision frame and the
ratio image / centroids of the CPU medians (the speed-up of the fast twin, measured in this
run), and the exact-vision 1 kHz runs (IBVS, eye-to-hand), which neither mode changes, for
the share of the experiment part they keep.

Usage::

    python benchmarks/bench_twin.py [--duration 10] [--repeats 3] [--out FILE]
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


def _one(scen, ctrl, errs, over):
    c0, w0 = time.thread_time(), time.perf_counter()
    s, _ = run_experiment(scen, ctrl, errors=errs, overrides=over, figures=False)
    return time.thread_time() - c0, time.perf_counter() - w0, s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated s of each run")
    ap.add_argument("--repeats", type=int, default=3, help="rounds of every run in each mode")
    ap.add_argument("--exact-duration", type=float, default=1.5,
                    help="simulated s of the 1 kHz exact-vision runs (0: skip them)")
    ap.add_argument("--out", default=str(HERE / "measured" / "twin.json"))
    a = ap.parse_args(argv)
    load0 = os.getloadavg()
    run_experiment("experiment-tracking", "smc-acc-pinv", overrides={"duration": 0.3},
                   figures=False)  # imports, first-call costs
    rows, tot = [], {"image": [0.0] * a.repeats, "centroids": [0.0] * a.repeats}
    for label, scen, ctrl, errs, over in EXPERIMENT_RUNS:
        if get_experiment(scen).vision != "image":
            continue
        cpu = {"image": [], "centroids": []}
        wall = {"image": [], "centroids": []}
        frames = 0
        for r in range(a.repeats):
            for mode in ("image", "centroids"):
                c, w, s = _one(scen, ctrl, errs, dict(over, duration=a.duration, vision=mode))
                cpu[mode].append(c)
                wall[mode].append(w)
                tot[mode][r] += c
                frames = s["vision_frames"]
        med = {m: statistics.median(v) for m, v in cpu.items()}
        rows.append({"run": label, "frames": frames,
                     "image_cpu_ms_per_frame": 1e3 * med["image"] / frames,
                     "centroids_cpu_ms_per_frame": 1e3 * med["centroids"] / frames,
                     "image_wall_s": statistics.median(wall["image"]),
                     "centroids_wall_s": statistics.median(wall["centroids"]),
                     "speedup_cpu": med["image"] / med["centroids"]})
        print(f"{label:58s} image {rows[-1]['image_cpu_ms_per_frame']:6.2f} ms/frame  "
              f"centroids {rows[-1]['centroids_cpu_ms_per_frame']:5.2f} ms/frame  "
              f"x{rows[-1]['speedup_cpu']:.1f}", flush=True)
    exact = []
    if a.exact_duration > 0:
        for label, scen, ctrl, errs, over in EXPERIMENT_RUNS:
            if get_experiment(scen).vision == "image":
                continue
            cs = [_one(scen, ctrl, errs, dict(over, duration=a.exact_duration))[0]
                  for _ in range(a.repeats)]
            steps = int(round(a.exact_duration / get_experiment(scen).ts))
            exact.append({"run": label, "steps": steps,
                          "cpu_us_per_step": 1e6 * statistics.median(cs) / steps})
            print(f"{label:58s} exact vision {exact[-1]['cpu_us_per_step']:6.1f} us/step "
                  "(either mode)", flush=True)
    total = {m: statistics.median(v) for m, v in tot.items()}
    result = {
        "what": "Sec. 11 twin, image path vs fast twin (vision='centroids'), CPU medians of "
                "interleaved runs in one process",
        "duration": a.duration, "repeats": a.repeats, "runs": rows, "exact_vision": exact,
        "image_runs_cpu_s": total,
        "image_runs_speedup_cpu": total["image"] / total["centroids"],
        "machine": {"python": platform.python_version(), "cpu": platform.processor(),
                    "cores": os.cpu_count(), "load_before": load0,
                    "load_after": os.getloadavg()},
    }
    print(f"all image runs: image {total['image']:.2f} s CPU, centroids "
          f"{total['centroids']:.2f} s CPU: x{result['image_runs_speedup_cpu']:.1f} "
          f"(load {load0[0]:.1f} -> {os.getloadavg()[0]:.1f})")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
