"""How steady is this machine's speed? The control step beside two fixed probes, over minutes.

Issue 17 item 4 asks for <= 1 us a control step; on the shared 2-core machines the same
compiled step measures 0.6-0.9 us in one minute and 1.1-1.6 us in another. This script shows
which resource the slow spells take away: it repeats, in one process, for ``--seconds``,

* ``alu``: a dependent floating-point chain (no memory traffic): the core's own speed
  (frequency, a sibling hyper-thread);
* ``mem``: strided read-modify-writes over a 32 MiB array (past the caches): the memory
  system shared with other tenants;
* ``step``: one compiled run (``smcvs.sim.fast.simulate_fast``, tracking, ``smc-jerk-pinv``,
  5 s at Ts = 1 ms: the slowest row of the bench), thread CPU time per step;

and prints each one's median, 5th and 95th percentiles and max/min, and the step's
correlation with each probe over the samples.

    python benchmarks/host_spells.py [--seconds 150] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from numba import njit

from smcvs.scenarios.paper import build_run, get_scenario, scenario_from_dict
from smcvs.sim import fast


@njit(cache=True)
def alu(n):
    """A dependent multiply-add chain of ``n`` steps (registers only)."""
    x, y = 1.0, 0.5
    for _ in range(n):
        x = x * 0.9999999 + y
        y = y * 1.0000001 - 1e-9 * x
    return x + y


@njit(cache=True)
def mem(a, n):
    """``n`` strided read-modify-writes of ``a`` (stride 4099 elements: a new line each)."""
    s, j, m = 0.0, 0, a.size
    for _ in range(n):
        j = (j + 4099) % m
        s += a[j]
        a[j] = s * 1e-12
    return s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=150.0, help="how long (default 150 s)")
    ap.add_argument("--out", default=None, help="JSON results file (default: print only)")
    args = ap.parse_args(argv)
    if not args.seconds > 0:
        ap.error(f"--seconds must be positive, got {args.seconds}")
    sc = scenario_from_dict(get_scenario("tracking"), {"duration": 5.0, "ts": 1e-3})
    setup = build_run(sc, "smc-jerk-pinv")
    fast.simulate_fast(setup, duration=0.01)
    a = np.ones(4 << 20)
    alu(10)
    mem(a, 10)
    n_alu, n_mem = 2_000_000, 1_000_000
    rows = []
    end = time.monotonic() + args.seconds
    while time.monotonic() < end:
        c = time.thread_time()
        alu(n_alu)
        t_alu = (time.thread_time() - c) / n_alu * 1e9
        c = time.thread_time()
        mem(a, n_mem)
        t_mem = (time.thread_time() - c) / n_mem * 1e9
        c = time.thread_time()
        res = fast.simulate_fast(setup)
        t_step = (time.thread_time() - c) / len(res.t) * 1e6
        rows.append((t_alu, t_mem, t_step))
    R = np.array(rows)
    out = {"seconds": args.seconds, "samples": len(R), "probes": {}}
    for k, name in enumerate(("alu_ns_per_iteration", "mem_ns_per_access", "step_us")):
        v = R[:, k]
        out["probes"][name] = {"median": float(np.median(v)), "p5": float(np.percentile(v, 5)),
                               "p95": float(np.percentile(v, 95)),
                               "max_over_min": float(v.max() / v.min())}
        print(f"{name:22s} median {np.median(v):7.3f}  p5 {np.percentile(v, 5):7.3f}  "
              f"p95 {np.percentile(v, 95):7.3f}  max/min {v.max() / v.min():5.2f}")
    if len(R) < 3:  # too few samples for a correlation: say so rather than print NaN
        out["corr_step_alu"] = out["corr_step_mem"] = None
        print(f"{len(R)} sample(s) over {args.seconds:g} s: too few for correlations")
    else:
        out["corr_step_alu"] = float(np.corrcoef(R[:, 2], R[:, 0])[0, 1])
        out["corr_step_mem"] = float(np.corrcoef(R[:, 2], R[:, 1])[0, 1])
        print(f"{len(R)} samples over {args.seconds:g} s; correlation of the step with alu "
              f"{out['corr_step_alu']:.2f}, with mem {out['corr_step_mem']:.2f}")
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=1)
    return out


if __name__ == "__main__":
    main()
