"""benchmarks/step_anatomy.py: its premise and a short run (no timing is asserted).

The script times the parts of a control step by replaying a recorded run: it sets the joint
state of sample k and calls the kernels. That is only the run's own work if a step of a
stateless law is a function of the joint state and t alone, which the first test checks bit for
bit against the run's record.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from smcvs.scenarios.paper import build_run, get_scenario, scenario_from_dict
from smcvs.sim import _fast_kernels as K
from smcvs.sim import fast

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture(scope="module")
def step_anatomy():
    sys.path.insert(0, str(BENCH))
    try:
        import step_anatomy
    finally:
        sys.path.remove(str(BENCH))
    return step_anatomy


@pytest.mark.parametrize("task,ctrl", [("tracking", "smc-jerk-pinv"),
                                       ("positioning", "continuous-vel"),
                                       ("tracking", "smc-vel-pinv"),
                                       ("tracking", "continuous-acc"),
                                       ("tracking", "smc-acc-transpose")])
def test_a_step_is_replayed_from_the_recorded_joint_state(step_anatomy, task, ctrl):
    sc = scenario_from_dict(get_scenario(task), {"duration": 0.3, "ts": 1e-3})
    m = fast.fast_model(build_run(sc, ctrl), 1e-3)
    n = fast._n_steps(1e-3, 0.3)
    rec, out = np.empty(n * K.N_REC), np.zeros(K.N_OUT)
    args = (m.ip, m.fp, m.dh, m.mats, m.cve, m.vecs, m.jepp)
    assert K.run_one(*args, n, rec, out) == (K.ST_OK, n)
    cols = fast.record_columns(rec, n)
    q, qd, qdd = step_anatomy.inputs(cols, m.ip, m.vecs)
    M3, M4, M6, V = K.new_workspace(m.mats, m.cve, m.jepp, m.vecs)
    one = np.full(n * K.N_REC, np.nan)
    for k in (0, 1, 57, n - 1):
        V[K.V_Q], V[K.V_QD], V[K.V_QDD] = q[k], qd[k], qdd[k]
        assert K.step(k, m.ip, m.fp, m.dh, M3, M4, M6, V, one) == K.ST_OK
        replayed = fast.record_columns(one, n)
        for name, sig in cols.items():
            np.testing.assert_array_equal(replayed[name][k], sig[k], err_msg=f"{name}, k={k}")
        if k < n - 1:  # and its Euler step lands on the next sample's state
            for row, x in ((K.V_Q, q), (K.V_QD, qd), (K.V_QDD, qdd)):
                np.testing.assert_array_equal(V[row], x[k + 1])


def test_the_script_reports_every_part(step_anatomy, tmp_path):
    out = tmp_path / "anatomy.json"
    assert step_anatomy.main(["--rows", "tracking:smc-jerk-pinv", "--rounds", "1",
                              "--duration", "0.05", "--out", str(out)]) == 0
    res = json.loads(out.read_text())
    (row,) = res["rows"]
    assert row["row"] == "tracking:smc-jerk-pinv"
    assert set(row["loops_ns"]) == set(step_anatomy.LOOPS) | {"run_one"}
    parts = row["parts_ns"]
    assert {"target", "kinematics", "feature", "jacobian", "rates", "check", "belief", "law",
            "camera_thetau", "step_own", "step"} <= set(parts)
    assert all(np.isfinite(v) for v in parts.values())
    assert res["numpy_step_us"] > 0 and row["run_one_ns"] > 0 and parts["step"] == pytest.approx(
        row["loops_ns"]["step"] - row["loops_ns"]["state"])


def test_the_host_spell_probe_reports_its_three_probes(tmp_path):
    sys.path.insert(0, str(BENCH))
    try:
        import host_spells
    finally:
        sys.path.remove(str(BENCH))
    out = tmp_path / "spells.json"
    res = host_spells.main(["--seconds", "0.5", "--out", str(out)])
    assert json.loads(out.read_text()) == res and res["samples"] >= 1
    assert set(res["probes"]) == {"alu_ns_per_iteration", "mem_ns_per_access", "step_us"}
    for p in res["probes"].values():
        assert 0 < p["p5"] <= p["median"] <= p["p95"] and p["max_over_min"] >= 1.0
