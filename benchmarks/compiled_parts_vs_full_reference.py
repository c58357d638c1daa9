"""Member 0 of the full torque (Sec. 7.4) and adaptive (Sec. 7.3) parts on the compiled engines,
against the committed full reference (``docs/reference/full/claims.json``).

Runs the nominal member of every case at full length (15 s, Ts = 1 ms) in this one process,
rebuilds the claim rows from them (``smcvs.study.torque._rows``, ``smcvs.study.adaptive._rows``)
and prints, for every number, the new value beside the reference's member 0 and its 8-member
range, and whether member 0's pass/fail is the reference's. About 5 s here (the committed
reference took 1448 s and 535 s for the two parts with 8 members on the Python loops).

    python benchmarks/compiled_parts_vs_full_reference.py
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    import numpy as np

    from smcvs.scenarios.paper import get_scenario
    from smcvs.study import adaptive as A, torque as T
    from smcvs.study.claims import perturbations
    from smcvs.study.reproduce import member_scenario

    ref = {c["id"]: c for c in
           json.loads((ROOT / "docs/reference/full/claims.json").read_text())["claims"]}
    sc = member_scenario(get_scenario("tracking"), perturbations(1)[0])
    t0 = time.perf_counter()
    res = {}
    for name, c, opts in T.CASES + (("kinematic-smc-acc-pinv", "kinematic", {}),):
        n, s, a = T._job((sc, name, c, opts, None))
        res[n] = (s, a)
    rows = T._rows([res], sc, False)
    t1 = time.perf_counter()
    ares = {}
    for name, c, law, params in A._cases():
        _, n, s, a = A._job((0, sc, name, c, law, params, None))
        ares[n] = (s, a)
    rows += A._rows([ares], sc, False)
    t2 = time.perf_counter()
    inside = total = same = judged = 0
    for r in rows:
        R = ref[r.id]
        rn = {x["name"]: x for x in R["numbers"]}
        for num in r.numbers:
            x = rn[num.name]
            v, v0 = num.values[0], x["values"][0]
            lo, hi = min(x["values"]), max(x["values"])
            ok = lo - 0.25 * abs(lo) <= v <= hi + 0.25 * abs(hi)
            rel = abs(v - v0) / abs(v0) if v0 else abs(v)
            inside += ok
            total += 1
            print(f"{r.id:32s} {num.name[:48]:48s} {v:10.4g}  ref m0 {v0:10.4g} "
                  f"[{lo:.4g}, {hi:.4g}]  rel {rel:.1e} {'ok' if ok else 'OUTSIDE'}")
        if R.get("passes"):            # the reported rows have no pass/fail
            judged += 1
            same += r.passes[0] == R["passes"][0]
    print(f"torque member 0: {t1 - t0:.1f} s, adaptive member 0: {t2 - t1:.1f} s (one process)")
    print(f"{inside}/{total} numbers inside the reference's 8-member range +- 25 %; member 0's "
          f"pass/fail equal to the reference's on {same}/{judged} judged rows")
    return 0 if inside == total and same == judged else 1


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "src"))
    sys.exit(main())
