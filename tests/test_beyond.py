"""The beyond-the-paper study's metrics and must-hold judgement (smcvs.study.beyond), on
synthetic signals with known answers; the full study is a slow run (``@pytest.mark.slow``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smcvs.errors import ParameterError
from smcvs.study.beyond import beyond_study, must_hold_rows, run_metrics


def test_run_metrics_on_known_signals():
    t = np.arange(0.0, 20.0, 0.1)
    e = np.zeros((len(t), 6))
    e[:, 0] = np.where(t < 5.0, 0.1 * (5.0 - t), 0.001)       # reaches 1 mm at 5 s
    e[:, 4] = 0.002
    u = np.zeros((len(t), 6))
    u[::2, 1] = 1.0                                           # a switching command: |du| = 1
    m = run_metrics(t, e, u, steady_from=10.0)
    assert m["e_T"] == pytest.approx(0.001) and m["e_R"] == pytest.approx(0.002)
    assert m["e_T_all"] == pytest.approx(0.5)
    assert m["tv_per_s"] == pytest.approx((len(t) - 1) / (t[-1] - t[0]))
    assert 4.8 <= m["reaching_time"] <= 5.1
    last = run_metrics(t, e, u, steady_from=-5.0)            # the last 5 s
    assert last["e_T"] == pytest.approx(0.001)
    early = run_metrics(t, e, u, steady_from=-16.95)         # from t = 2.95 s: still reaching
    assert early["e_T"] == pytest.approx(0.1 * (5.0 - 3.0))


def _sec10(tv, eT, status="ok"):
    return {"tv_per_s": tv, "e_T_all": eT, "status": status}


def test_must_hold_judges_each_pair_with_its_numbers():
    sec10 = {"smc-vel-pinv": _sec10(100.0, 1e-3), "sta-vel-pinv": _sec10(5.0, 1.4e-3),
             "smc-acc-pinv": _sec10(100.0, 1e-3), "sta-acc-pinv": _sec10(11.0, 1e-4),
             "qc2-acc-pinv": _sec10(5.0, 2e-3)}
    twin = {"experiment-tracking|smc-acc-pinv|model|0.25":
            {"tv_per_s": [2.0, 1, 3], "e_T": [0.01, 0, 1], "statuses": ["ok"]},
            "experiment-tracking|sta-acc-pinv|model|0.25":
            {"tv_per_s": [0.1, 0, 1], "e_T": [0.02, 0, 1], "statuses": ["ok"]}}
    rows = {(r["task"], r["law"], r["estimator"]): r for r in must_hold_rows(sec10, twin)}
    assert rows[("sec10-tracking", "sta-vel-pinv", "exact")]["holds"]          # 20x, 1.4x
    assert not rows[("sec10-tracking", "sta-acc-pinv", "exact")]["holds"]      # 9.1x only
    assert not rows[("sec10-tracking", "qc2-acc-pinv", "exact")]["holds"]      # 2x less accurate
    r = rows[("twin-tracking", "sta-acc-pinv", "model")]
    assert r["tv_ratio"] == pytest.approx(20.0) and r["eT_ratio"] == pytest.approx(2.0)
    assert not r["holds"]


@pytest.mark.parametrize("kwargs,param", [({"seeds": 0}, "seeds"), ({"workers": 0}, "workers"),
                                          ({"noise": (-0.1,)}, "noise"),
                                          ({"twin_scenarios": ("x",)}, "twin_scenarios")])
def test_bad_input(kwargs, param, tmp_path):
    with pytest.raises(ParameterError) as info:
        beyond_study(tmp_path, **kwargs)
    assert info.value.name == param


@pytest.mark.slow
def test_quick_study_writes_its_json(tmp_path):
    res = beyond_study(tmp_path, quick=True)
    saved = json.loads((tmp_path / "beyond.json").read_text())
    assert saved["holds_somewhere"] == res["holds_somewhere"]
    assert {"sec10", "twin", "must_hold"} <= set(saved)


def test_robustness_rows_apply_the_x3_rule():
    from smcvs.study.beyond import robustness_rows
    res = [{"law": "a", "case": "ideal", "status": "ok", "max_error_norm": 1e-3},
           {"law": "a", "case": "dh", "status": "ok", "max_error_norm": 2.9e-3},
           {"law": "a", "case": "joint", "status": "ok", "max_error_norm": 3.1e-3},
           {"law": "a", "case": "camera", "status": "left-workspace", "max_error_norm": 1e-3}]
    rows = {r["case"]: r for r in robustness_rows(res)}
    assert rows["dh"]["holds"] and not rows["joint"]["holds"] and not rows["camera"]["holds"]
    assert rows["joint"]["ratio"] == pytest.approx(3.1)
