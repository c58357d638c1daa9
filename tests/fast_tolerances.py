"""Measure the numbers behind tests/test_fast.py's tolerances (not a test module).

    python3 tests/fast_tolerances.py short   # max |fast - reference| of every 300-sample case,
                                             # and the reference against itself, q(0) moved
    python3 tests/fast_tolerances.py full    # relative spread of each summary metric of the
                                             # FULL runs under q(0) + 1e-15/1e-12/1e-9 rad

Run it with the project's environment (``.venv/bin/python``); ``full`` takes about 40 full
reference runs (two worker processes: roughly 10 minutes on an idle 2-core machine, much more
under load). It prints the dictionaries that test_fast.py's ``SPREAD`` holds.
"""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import test_fast as T  # noqa: E402
from smcvs.control.laws import PAPER_CONTROLLERS as CONTROLLERS  # noqa: E402
from smcvs.robot import KukaKR6R900  # noqa: E402
from smcvs.scenarios.paper import get_scenario  # noqa: E402
from smcvs.study.metrics import summarize  # noqa: E402

MOVES = [0.0] + [1e-15] * 3 + [1e-12] * 3 + [1e-9] * 3


def _first_sign_difference(a, b):
    n = min(len(a.t), len(b.t))
    d = np.flatnonzero(np.any(np.sign(a.phi[:n]) != np.sign(b.phi[:n]), axis=1))
    return int(d[0]) if len(d) else n


def short():
    for scenario in ("positioning", "tracking"):
        sc = T._short(scenario)
        for controller in CONTROLLERS:
            worst = {}
            for errors in T.ERROR_CASES:
                ref, _ = T._reference(sc, controller, errors)
                for pinv in ("lu", "lapack"):
                    got, _ = T._fast(sc, controller, errors, pinv=pinv)
                    k = _first_sign_difference(got, ref)
                    for s in T.SIGNALS:
                        d = np.abs(getattr(got, s)[:k] - getattr(ref, s)[:k])
                        worst[s] = max(worst.get(s, 0.0), float(np.nanmax(d, initial=0.0)))
            moved = {}
            for errors in ({}, T.COMBINED):
                ref, _ = T._reference(sc, controller, errors)
                for d0 in (1e-15, 1e-12, 1e-9):
                    m, _ = T._reference(sc, controller, errors, dq0=d0 * T._unit(0))
                    k = _first_sign_difference(m, ref)
                    n = min(len(m.t), len(ref.t))
                    for s in ("q", "e"):
                        gap = np.abs(getattr(m, s)[k:n] - getattr(ref, s)[k:n])
                        moved[s] = max(moved.get(s, 0.0), float(np.nanmax(gap, initial=0.0)))
            print(scenario, controller, "fast-reference before k*:",
                  {s: f"{v:.1e}" for s, v in worst.items() if v > 0},
                  "| reference moved, after k*:", {s: f"{v:.1e}" for s, v in moved.items()},
                  flush=True)


def _run(job):
    case, d0, seed = job
    name, controller, errors = case
    ref, setup = T._reference(get_scenario(name), controller, errors,
                              dq0=None if d0 == 0.0 else d0 * T._unit(seed))
    s = summarize(ref, setup, KukaKR6R900())
    return {k: s[k] for k in T.METRICS + ("status", "steps")}


def full():
    jobs = [(case, d0, seed) for case in T.FULL for seed, d0 in enumerate(MOVES)]
    with ProcessPoolExecutor(max_workers=2) as pool:
        rows = list(pool.map(_run, jobs))
    out = {}
    for i, (name, controller, _) in enumerate(T.FULL):
        ens = rows[i * len(MOVES):(i + 1) * len(MOVES)]
        assert len({(r["status"], r["steps"]) for r in ens}) == 1, ens
        out[f"{name} {controller}"] = {
            k: float((max(r[k] for r in ens) - min(r[k] for r in ens)) / abs(ens[0][k]))
            for k in T.METRICS}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    {"short": short, "full": full}[sys.argv[1] if len(sys.argv) > 1 else "short"]()
