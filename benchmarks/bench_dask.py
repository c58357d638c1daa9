"""Scale-out of a sweep through Dask (issue 17 item 5): throughput and efficiency, 1 and 2 workers.

    .venv/bin/python benchmarks/bench_dask.py [--runs 10000] [--workers 1,2] [--out FILE]

One seeded Monte Carlo spec (``--runs`` random draws of the printed low-level error
``c_e`` in [0, 0.3] on the positioning task with ``smc-acc-pinv``, ``--duration`` s each on the
fast path) is run by ``smcvs sweep`` three ways for each worker count ``k``:

* ``dask``: a ``distributed.LocalCluster`` of ``k`` worker processes, one thread each, started
  by this script, and ``smcvs sweep --scheduler tcp://...`` (what a multi-machine cluster runs,
  with the scheduler and workers on one machine);
* ``local``: ``smcvs sweep --workers k`` (the embedded process pool), the reference.

Each is timed end to end (the CLI's start, every run stored in ``runs.sqlite``, ``results.csv``
and the figures) and checked: the same number of stored runs and the same ``results.csv`` for
every backend and worker count (a run's result depends only on its parameters). Reported:
runs per second, and the efficiency ``throughput(k) / (k * throughput(1))`` of each backend.
On a 2-core machine the client (the sweep's own process: expansion, the SQLite store) shares
the cores with the workers. Results go to ``--out`` (JSON) with the machine's description.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

SPEC = """[sweep]
scenarios = ["positioning"]
controllers = ["smc-acc-pinv"]
duration = {duration}
[random]
samples = {runs}
seed = 17
[random.errors]
low-level = {{uniform = [0.0, 0.3]}}
"""


def _sweep(spec: Path, out: Path, extra: list[str]) -> float:
    cmd = [sys.executable, "-m", "smcvs", "sweep", str(spec), "--out", str(out),
           "--no-progress", *extra]
    w0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - w0
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-2000:]}")
    return wall


def _digest(out: Path) -> str:
    return hashlib.sha256((out / "results.csv").read_bytes()).hexdigest()


def _rows(out: Path) -> int:
    return sum(1 for _ in (out / "results.csv").open()) - 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10_000, help="runs in the sweep (default 10000)")
    ap.add_argument("--duration", type=float, default=0.1, help="simulated s a run (0.1)")
    ap.add_argument("--workers", default="1,2", help="worker counts, comma separated (1,2)")
    ap.add_argument("--out", default=str(HERE / "measured" / "dask_sweep.json"))
    args = ap.parse_args(argv)
    from distributed import LocalCluster

    counts = [int(k) for k in args.workers.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "spec.toml"
        spec.write_text(SPEC.format(runs=args.runs, duration=args.duration))
        digests = set()
        for k in counts:
            for backend in ("dask", "local"):
                out = Path(tmp) / f"{backend}-{k}"
                print(f"{backend}, {k} worker(s): {args.runs} runs ...", file=sys.stderr,
                      flush=True)
                if backend == "dask":
                    with LocalCluster(n_workers=k, threads_per_worker=1, processes=True,
                                      dashboard_address=None) as cluster:
                        wall = _sweep(spec, out, ["--scheduler", cluster.scheduler_address])
                else:
                    wall = _sweep(spec, out, ["--workers", str(k)])
                n = _rows(out)
                digests.add(_digest(out))
                rows.append({"backend": backend, "workers": k, "runs": n, "wall_s": wall,
                             "runs_per_s": n / wall})
                print(f"  {wall:.1f} s, {n / wall:.1f} runs/s", file=sys.stderr, flush=True)
    for r in rows:
        one = next(x for x in rows if x["backend"] == r["backend"] and x["workers"] == 1) \
            if 1 in counts else None
        r["efficiency"] = r["runs_per_s"] / (r["workers"] * one["runs_per_s"]) if one else None
    result = {"meta": {"date": time.strftime("%Y-%m-%d %H:%M:%S"), "cores": os.cpu_count(),
                       "python": platform.python_version(),
                       "load_after": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
                       "runs": args.runs, "duration_s": args.duration,
                       "same_results_everywhere": len(digests) == 1},
              "rows": rows}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=1) + "\n")
    for r in rows:
        eff = f"{100 * r['efficiency']:.0f} %" if r["efficiency"] is not None else "n/a"
        print(f"{r['backend']:>5} x{r['workers']}: {r['runs']} runs in {r['wall_s']:.1f} s = "
              f"{r['runs_per_s']:.1f} runs/s, efficiency {eff}")
    print(f"same results.csv for every backend and worker count: "
          f"{result['meta']['same_results_everywhere']}; -> {args.out}")
    return 0 if result["meta"]["same_results_everywhere"] else 1


if __name__ == "__main__":
    sys.exit(main())
