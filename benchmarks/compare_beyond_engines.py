"""The beyond study's Secs. 9-10 numbers from two source trees: do they move? (issue 17 item 1)

Runs, with whatever ``smcvs`` is importable (set ``PYTHONPATH`` to a tree's ``src``), the jobs
of :func:`smcvs.study.beyond._paper_job` for the higher-order laws of ``SEC10_PAIRS`` and their
paired sign laws: the Sec. 10 tracking runs (members 0-1, full length) and the Sec. 10.3
robustness runs of the higher-order laws, and writes their rows (``e_T``, ``tv_per_s``,
``max_error_norm``, ``status``, ``engine``) to a JSON file; ``compare`` prints the ratios of two
such files (B / A) row by row and their range by family::

    PYTHONPATH=/path/to/main/src python benchmarks/compare_beyond_engines.py run main.json
    PYTHONPATH=$PWD/src python benchmarks/compare_beyond_engines.py run branch.json
    python benchmarks/compare_beyond_engines.py compare main.json branch.json
"""

from __future__ import annotations

import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor

METRICS = ("e_T", "tv_per_s", "max_error_norm")


def run(out: str, workers: int = 2) -> None:
    from smcvs.study.beyond import SEC10_PAIRS, _paper_job
    from smcvs.study.robustness import CASES
    laws = sorted({x for p in SEC10_PAIRS for x in p})
    hosm = [p[0] for p in SEC10_PAIRS]
    jobs = [{"kind": "sec10", "task": "tracking", "law": law, "member": k, "duration": None,
             "case": "ideal", "errors": {}} for law in laws for k in range(2)]
    jobs += [{"kind": "robust", "task": "tracking", "law": law, "member": 0, "duration": None,
              "case": c, "errors": e} for law in hosm for c, e in CASES.items() if c != "ideal"]
    jobs.sort(key=lambda j: j["law"].startswith("smc"))
    t0 = time.perf_counter()
    with ProcessPoolExecutor(workers) as pool:
        rows = list(pool.map(_paper_job, jobs))
    wall = time.perf_counter() - t0
    with open(out, "w") as f:
        json.dump({"wall_s": wall, "rows": rows}, f, indent=1, default=float)
    print(f"{out}: {len(rows)} runs in {wall:.0f} s, engines {sorted({r['engine'] for r in rows})}")


def compare(a_path: str, b_path: str) -> None:
    with open(a_path) as f:
        a = json.load(f)
    with open(b_path) as f:
        b = json.load(f)

    def key(r):
        return r["kind"], r["law"], r["member"], r["case"]
    A, B = {key(r): r for r in a["rows"]}, {key(r): r for r in b["rows"]}
    print(f"A {a_path}: {a['wall_s']:.0f} s; B {b_path}: {b['wall_s']:.0f} s")
    print(f"{'kind':6s} {'law':18s} m {'case':14s} {'engine A -> B':20s} "
          + " ".join(f"{m + ' B/A':>16s}" for m in METRICS) + "  status")
    ranges: dict = {}
    for k in sorted(set(A) & set(B)):
        x, y = A[k], B[k]
        ratios = []
        for m in METRICS:
            r = y[m] / x[m] if x[m] else (1.0 if y[m] == x[m] else math.inf)
            ratios.append(r)
            fam = k[1].split("-")[0] + ("-robust" if k[0] == "robust" else "")
            ranges.setdefault((fam, m), []).append(r)
        print(f"{k[0]:6s} {k[1]:18s} {k[2]} {k[3]:14s} {x['engine'] + ' -> ' + y['engine']:20s} "
              + " ".join(f"{r:16.4g}" for r in ratios) + f"  {x['status']}/{y['status']}")
    print("\nB/A by family and metric (min .. max):")
    for (fam, m), v in sorted(ranges.items()):
        print(f"  {fam:14s} {m:15s} {min(v):.4g} .. {max(v):.4g}")


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "run":
        run(sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else 2)
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        compare(sys.argv[2], sys.argv[3])
    else:
        sys.exit(__doc__)
