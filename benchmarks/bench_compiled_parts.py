"""Compiled vs Python reference for the torque-level (Sec. 7.4), adaptive-gain (Sec. 7.3) and
higher-order sliding-mode (eqs. H1-H2, the beyond part) runs of the reproduction (issue 17
item 1), all measured in this one run.

For every case of ``smcvs.study.torque.CASES``, of ``smcvs.study.adaptive._cases()`` and every
law of ``smcvs.control.hosm.HOSM_CONTROLLERS`` (``smcvs.study.runner.run(..., engine=...)``, what
the beyond study's ``_paper_job`` calls) one tracking run of ``--duration`` seconds (Ts = 1 ms) is timed ``--repeats`` times with each engine
(``run_torque(..., engine=...)``, ``run_adaptive(..., engine=...)``: setup, loop and summary,
what the study calls); the table gives the medians (wall and thread CPU time), the per-step cost
and the ratio reference / compiled, and the script projects the parts of the full reproduction
(8 members x 15 s runs; the higher-order laws: 8 Sec. 10 members and 6 Sec. 10.3 robustness
cases of 15 s each) from the compiled medians. The compiled kernels are loaded (or compiled
once) before any timing.

Usage::

    python benchmarks/bench_compiled_parts.py [--duration 1.0] [--repeats 3] [--out FILE]
        [--parts torque,adaptive,hosm]

On a shared machine the wall times include waiting for a core; the CPU times do not.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _timed(f, repeats):
    wall, cpu = [], []
    for _ in range(repeats):
        c0, w0 = time.thread_time(), time.perf_counter()
        f()
        cpu.append(time.thread_time() - c0)
        wall.append(time.perf_counter() - w0)
    return statistics.median(wall), statistics.median(cpu)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=1.0, help="run length (s), default 1")
    ap.add_argument("--repeats", type=int, default=3, help="timed repeats per engine")
    ap.add_argument("--out", default=None, help="JSON results file (default: print only)")
    ap.add_argument("--parts", default="torque,adaptive,hosm",
                    help="comma-separated parts to measure (default: all three)")
    args = ap.parse_args(argv)
    parts = set(args.parts.split(","))

    from smcvs.scenarios.paper import get_scenario, scenario_from_dict
    from smcvs.control.hosm import HOSM_CONTROLLERS
    from smcvs.study import adaptive as A, torque as T
    from smcvs.study.runner import run as run_law

    sc = scenario_from_dict(get_scenario("tracking"), {"duration": args.duration})
    steps = int(round(args.duration / sc.ts))
    load0 = os.getloadavg()[0]
    jobs = []
    for name, controller, options in T.CASES:
        opts = dict(options)
        mass = opts.pop("mass_error", 0.0)
        jobs.append(("torque", name, lambda e, c=controller, m=mass, o=opts:
                     T.run_torque(sc, c, mass_error=m, engine=e, **o)))
    for name, controller, law, params in A._cases():
        def run(e, c=controller, law=law, p=params):
            gain = None
            if law is not None:
                q = dict(p)
                u0 = q.pop("u_plus0", sc.u_plus(c))
                gain = A.make_adaptive_gain(law, ts=sc.ts, u_plus0=u0,
                                            **{**A.ADAPTIVE_PARAMS, **q})
            return A.run_adaptive(sc, c, gain, engine=e)
        jobs.append(("adaptive", name, run))
    for c in sorted(HOSM_CONTROLLERS):
        jobs.append(("hosm", c, lambda e, c=c: run_law(sc, c, engine=e)))
    jobs = [j for j in jobs if j[0] in parts]
    for _, _, f in jobs:        # load (or compile) the kernels before timing
        f("fast")
    rows = []
    for part, name, f in jobs:
        fw, fc = _timed(lambda: f("fast"), args.repeats)
        rw, rc = _timed(lambda: f("reference"), args.repeats)
        rows.append({"part": part, "case": name, "fast_wall_s": fw, "fast_cpu_s": fc,
                     "reference_wall_s": rw, "reference_cpu_s": rc,
                     "fast_us_per_step": 1e6 * fc / steps,
                     "reference_us_per_step": 1e6 * rc / steps, "ratio_cpu": rc / fc,
                     "ratio_wall": rw / fw})
        print(f"{part:8s} {name:32s} compiled {1e6 * fc / steps:7.1f} us/step  reference "
              f"{1e6 * rc / steps:8.1f} us/step  ratio {rc / fc:6.1f} (wall {rw / fw:5.1f})",
              flush=True)
    out = {"meta": {"duration_s": args.duration, "repeats": args.repeats, "steps": steps,
                    "python": platform.python_version(), "cores": os.cpu_count(),
                    "load_before": round(load0, 2), "load_after": round(os.getloadavg()[0], 2),
                    "date": time.strftime("%Y-%m-%d %H:%M:%S")}, "rows": rows}
    for part, n_cases, runs in (("torque", len(T.CASES), 8), ("adaptive", len(A._cases()), 8),
                                ("hosm", len(HOSM_CONTROLLERS), 8 + 6)):
        r = [x for x in rows if x["part"] == part]
        if not r:
            continue
        fast_cpu = sum(x["fast_cpu_s"] for x in r)
        ref_cpu = sum(x["reference_cpu_s"] for x in r)
        # the full reproduction: 8 members x 15 s of each case (the torque part's kinematic
        # comparison runs are not counted; the higher-order laws: 8 Sec. 10 members and the 6
        # robustness cases, the Sec. 9 runs not counted), on 2 worker processes
        scale = runs * 15.0 / args.duration
        out[part] = {"ratio_cpu": ref_cpu / fast_cpu, "cases": n_cases,
                     "full_part_cpu_s_compiled": fast_cpu * scale,
                     "full_part_cpu_s_reference": ref_cpu * scale}
        print(f"{part}: reference / compiled CPU {ref_cpu / fast_cpu:.1f}x; projected full part "
              f"({runs} x 15 s, loop + summary only) {fast_cpu * scale:.0f} CPU s compiled vs "
              f"{ref_cpu * scale:.0f} CPU s reference (about half that on 2 workers)")
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
        print(f"results -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(HERE.parent / "src"))
    sys.exit(main())
