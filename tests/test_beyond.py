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
    # steady window t >= 10 s: the steps between two samples both at t >= 10 s, over 9.9 s
    sel = t >= 10.0
    assert m["tv_steady_per_s"] == pytest.approx((sel.sum() - 1) / (t[-1] - t[sel][0]))
    u2 = np.zeros((len(t), 6))
    u2[:, 2] = np.where(t < 10.0, t, 10.0)                  # a smooth approach, then still
    m2 = run_metrics(t, e, u2, steady_from=10.0)
    assert m2["tv_per_s"] == pytest.approx(10.0 / (t[-1] - t[0]))   # the approach counts
    assert m2["tv_steady_per_s"] == 0.0                              # no chattering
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
    # the steady window's TV, judged beside the whole run's; absent: NaN, not held
    sec10["smc-vel-pinv"]["tv_steady_per_s"], sec10["sta-vel-pinv"]["tv_steady_per_s"] = 90, 9
    rows = {(r["task"], r["law"]): r for r in must_hold_rows(sec10, twin)}
    r = rows[("sec10-tracking", "sta-vel-pinv")]
    assert r["tv_steady_ratio"] == pytest.approx(10.0) and r["holds_steady"] and r["holds"]
    r = rows[("sec10-tracking", "sta-acc-pinv")]
    assert np.isnan(r["tv_steady_ratio"]) and not r["holds_steady"]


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
    assert saved["must_hold"] == json.loads(json.dumps(res["must_hold"]))
    assert {"sec10", "sec9", "twin", "must_hold", "robustness"} <= set(saved)
    assert all(len(v["values"]["e_T"]) == len(v["seeds"]) for v in saved["twin"].values())


def test_robustness_rows_apply_the_x3_rule_member_by_member():
    from smcvs.study.beyond import robustness_rows
    res = [{"law": "a", "case": "ideal", "member": 0, "status": "ok", "max_error_norm": 1e-3},
           {"law": "a", "case": "ideal", "member": 1, "status": "ok", "max_error_norm": 2e-3},
           {"law": "a", "case": "dh", "member": 1, "status": "ok", "max_error_norm": 6.2e-3},
           {"law": "a", "case": "dh", "member": 0, "status": "ok", "max_error_norm": 2.9e-3},
           {"law": "a", "case": "joint", "member": 0, "status": "ok", "max_error_norm": 3.1e-3},
           {"law": "a", "case": "camera", "member": 0, "status": "left-workspace",
            "max_error_norm": 1e-3},
           {"law": "a", "case": "camera", "member": 5, "status": "ok",  # no ideal member 5
            "max_error_norm": 1e-3}]
    rows = {r["case"]: r for r in robustness_rows(res)}
    # each member against its own error-free run (member 1: 6.2 / 2.0, not 6.2 / 1.0)
    assert rows["dh"]["members"] == [0, 1]
    assert rows["dh"]["ratio"] == pytest.approx([2.9, 3.1])
    assert rows["dh"]["holds"] == [True, False]
    assert rows["joint"]["holds"] == [False] and rows["joint"]["ratio"] == pytest.approx([3.1])
    assert rows["camera"]["members"] == [0] and rows["camera"]["holds"] == [False]


def _fake_result(quick=False, exact=False):
    """A beyond_study result with known numbers: only qc2-acc-pinv + model meets the claims;
    with ``exact``, also noise-free twin runs where only ista-acc-pinv cuts the TV x10."""
    from smcvs.study.beyond import TWIN_LAWS, twin_key
    ests, n = ["backward-euler", "model"], 2
    twin = {}

    def entry(eTi, eRi, tv, tilt=5e-3, status="ok"):
        vals = {"e_T": [eTi] * n, "e_R": [eRi] * n, "e_Ti": [eTi] * n, "e_Ri": [eRi] * n,
                "e_Ti_all": [eTi] * n, "e_Ri_all": [eRi] * n, "e_Ti_meas": [2 * eTi] * n,
                "e_Ri_meas": [2 * eRi] * n, "tv_per_s": [tv] * n, "tilt_noise": [tilt] * n,
                "pose_rotation_std": [0.7 * tilt] * n}
        return {"values": vals, "status_each": [status] * n, "statuses": [status],
                **{k: [v[0], v[0], v[0]] for k, v in vals.items()}}
    for scen in ("experiment-tracking", "experiment-positioning"):
        for s in (0.25, 0.5):
            for law in TWIN_LAWS:
                for est in ests:
                    good = law == "qc2-acc-pinv" and est == "model" and s == 0.25
                    e = 1e-3 if good else 0.03
                    twin[twin_key(scen, law, est, s)] = entry(e, e, 0.1 if good else 2.0)
                    if scen == "experiment-tracking" and s == 0.25:
                        twin[twin_key(scen, law, est, s, True)] = entry(e, e, 2.0)
                    if exact and s == 0.25:
                        tv0 = {"smc-acc-pinv": 1.2, "ista-acc-pinv": 0.01}.get(law, 1.0)
                        twin[twin_key(scen, law, est, 0.0)] = entry(1e-3, 1e-3, tv0)
    sec = lambda tv, eT: {"values": {"tv_per_s": [tv] * n, "e_T_all": [eT] * n},
                          "status_each": ["ok"] * n}
    return {"quick": quick, "seeds": n, "estimators": ests,
            "noise_px": [0.0, 0.25, 0.5] if exact else [0.25, 0.5],
            "twin_scenarios": ["experiment-tracking", "experiment-positioning"],
            "pairs": [["sta-acc-pinv", "smc-acc-pinv"], ["qc2-acc-pinv", "smc-acc-pinv"]],
            "sec10": {"sta-acc-pinv": sec(10.0, 1e-4), "smc-acc-pinv": sec(1000.0, 1e-4),
                      "qc2-acc-pinv": sec(300.0, 1e-5)},
            "twin": twin, "conditions": {"sec10": "x"},
            "sec9": {law: {"tv_per_s": tv, "reaching_time": 3.0, "e_T": 1e-4, "status": "ok"}
                     for law, tv in (("sta-acc-pinv", 2.0), ("smc-acc-pinv", 50.0))},
            "robustness": [{"law": "sta-acc-pinv", "case": "dh", "members": [0, 1],
                            "ratio": [1.2, 1.3], "max_error_norm": [1.2e-5, 1.3e-5],
                            "ideal": [1e-5, 1e-5], "status": ["ok", "ok"],
                            "holds": [True, True]},
                           {"law": "qc2-acc-pinv", "case": "dh", "members": [0, 1],
                            "ratio": [1.2, 4.0], "max_error_norm": [1.2e-5, 4e-5],
                            "ideal": [1e-5, 1e-5], "status": ["ok", "ok"],
                            "holds": [True, False]}]}


def test_beyond_claims_judge_each_must_hold_case_per_member():
    from smcvs.study.beyond_claims import beyond_claims
    rows = {c.id: c for c in beyond_claims(_fake_result())}
    assert rows["beyond-tilt-noise-0.25px"].verdict == "holds"          # 5 mrad against 5
    assert rows["beyond-tilt-noise-0.5px"].verdict == "does not"        # 5 mrad against 11
    for task in ("11.2-positioning", "11.2-tracking", "11.3-jacobian"):
        assert rows[f"beyond-{task}-qc2-acc-pinv-model"].verdict == "holds"
        assert rows[f"beyond-{task}-smc-acc-pinv-backward-euler"].verdict == "does not"
    one = rows["beyond-0.25px-one-configuration"]
    assert one.verdict == "holds" and "qc2-acc-pinv + model" in one.numbers[0].name
    assert "smc-acc-pinv + backward-euler 0/2" in one.note
    assert rows["beyond-degrade-0.5px-qc2-acc-pinv-model"].verdict == "does not"
    tv = rows["beyond-tv-sec10-sta-acc-pinv"]
    assert tv.verdict == "holds" and tv.numbers[0].values == [100.0, 100.0]
    assert rows["beyond-tv-sec10-qc2-acc-pinv"].verdict == "does not"   # x3.3 only
    assert rows["beyond-tv-twin-tracking-qc2-acc-pinv-model"].verdict == "holds"  # x20, e 1/30
    assert rows["beyond-tv-twin-tracking-sta-acc-pinv-model"].verdict == "does not"
    assert rows["beyond-robust-sta-acc-pinv-dh"].verdict == "holds"
    assert rows["beyond-robust-qc2-acc-pinv-dh"].verdict == "mixed"  # one member of two
    sec9 = rows["beyond-tv-sec9-sta-acc-pinv"]
    assert sec9.verdict == "reported" and sec9.numbers[0].values == [25.0]
    assert "beyond-tv-sec9-qc2-acc-pinv" not in rows  # no Sec. 9 run of it
    for c in rows.values():  # one pass per member, as the committed references require
        assert c.passes is None or len(c.passes) == c.members
    quick = {c.id: c for c in beyond_claims(_fake_result(quick=True))}
    assert quick["beyond-11.2-positioning-qc2-acc-pinv-model"].verdict == "reported"
    assert quick["beyond-tv-twin-positioning-qc2-acc-pinv-model"].verdict == "reported"
    assert "beyond-0.25px-one-configuration" not in quick


def test_noise_figures_are_drawn_from_the_stored_table(tmp_path):
    from smcvs.plots.beyond import noise_chattering_figure, noise_error_figure
    twin = _fake_result()["twin"]
    for fn, name in ((noise_error_figure, "e.png"), (noise_chattering_figure, "c.png")):
        p = fn(twin, tmp_path / name)
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def test_noise_free_twin_rows_are_split_from_the_noisy_ones():
    """The TV row of the twin is judged at 0.25 px and, as its own row, without noise: a law
    that holds only without noise says so in two rows, not one softened row."""
    from smcvs.study.beyond_claims import beyond_claims
    rows = {c.id: c for c in beyond_claims(_fake_result(exact=True))}
    for task in ("tracking", "positioning"):
        assert rows[f"beyond-tv-twin-exact-{task}-ista-acc-pinv-model"].verdict == "holds"
        assert rows[f"beyond-tv-twin-exact-{task}-sta-acc-pinv-model"].verdict == "does not"
        assert rows[f"beyond-tv-twin-{task}-ista-acc-pinv-model"].verdict == "does not"
    assert not any(k.startswith("beyond-tv-twin-exact") for k in
                   (c.id for c in beyond_claims(_fake_result())))


def test_steady_window_tv_rows_stand_beside_the_whole_run_ones():
    """The steady-window TV has rows of its own; the whole-run rows keep their verdicts. A law
    whose whole-run TV is its smooth reaching motion (x4) but that does not chatter in the
    steady window (x120) fails the whole-run row and holds the steady one."""
    from smcvs.study.beyond import twin_key
    from smcvs.study.beyond_claims import beyond_claims
    res = _fake_result(exact=True)
    for k, v in list(res["twin"].items()) + list(res["sec10"].items()):
        v["values"]["tv_steady_per_s"] = list(v["values"]["tv_per_s"])
    ista = res["twin"][twin_key("experiment-positioning", "ista-acc-pinv", "model", 0.0)]
    ista["values"]["tv_per_s"] = [0.3] * 2                   # smc: 1.2
    ista["values"]["tv_steady_per_s"] = [0.01] * 2
    rows = {c.id: c for c in beyond_claims(res)}
    whole = rows["beyond-tv-twin-exact-positioning-ista-acc-pinv-model"]
    steady = rows["beyond-tv-steady-twin-exact-positioning-ista-acc-pinv-model"]
    assert whole.verdict == "does not" and whole.numbers[0].values == pytest.approx([4.0, 4.0])
    assert steady.verdict == "holds" and steady.numbers[0].values == pytest.approx([120, 120])
    assert "steady window" in steady.numbers[0].name and "steady" not in whole.numbers[0].name
    assert rows["beyond-tv-steady-sec10-sta-acc-pinv"].verdict == "holds"      # x100
    assert rows["beyond-tv-steady-twin-tracking-qc2-acc-pinv-model"].verdict == "holds"
    # a beyond.json without the steady metric: no steady rows, the others unchanged
    old = {c.id: c.verdict for c in beyond_claims(_fake_result(exact=True))}
    assert not any("tv-steady" in k for k in old)
    assert all(rows[k].verdict == v for k, v in old.items() if "exact-positioning-ista" not in k)


def test_held_out_seeds_judge_the_chosen_configuration_again():
    """The configuration chosen on the study's seeds is judged again on fresh seeds; one
    held-out seed failing the Jacobian bound makes the row mixed, and says which claim."""
    from smcvs.study.beyond import all_three, best_configuration, twin_key
    from smcvs.study.beyond_claims import beyond_claims
    res = _fake_result()
    assert best_configuration(res["twin"], ["smc-acc-pinv", "sta-acc-pinv", "qc2-acc-pinv"],
                              res["estimators"]) == ("qc2-acc-pinv", "model")
    ho = {}
    for scen, jac in (("experiment-tracking", False), ("experiment-tracking", True),
                      ("experiment-positioning", False)):
        e = res["twin"][twin_key(scen, "qc2-acc-pinv", "model", 0.25, jac)]
        ho[twin_key(scen, "qc2-acc-pinv", "model", 0.25, jac)] = {
            **e, "values": {k: list(v) for k, v in e["values"].items()}}
    ho[twin_key("experiment-tracking", "qc2-acc-pinv", "model", 0.25, True)]["values"][
        "e_Ri_all"][1] = 0.025                                  # one seed above 20 mrad
    res["held_out"] = {"configuration": ["qc2-acc-pinv", "model"], "seeds": [2, 3], "twin": ho}
    assert all_three(ho, "qc2-acc-pinv", "model")["all"] == [True, False]
    row = {c.id: c for c in beyond_claims(res)}["beyond-0.25px-one-configuration-held-out"]
    assert row.verdict == "mixed" and "jacobian 1 (3)" in row.note and "seeds 2-3" in row.note
    assert "tracking 0," in row.note  # no seed list when none failed


@pytest.mark.parametrize("law", ["smc-vel-pinv", "ista-vel-pinv"])
def test_a_velocity_laws_model_run_is_its_backward_euler_run(law):
    # the study runs it once (beyond._stands_for): phi_v = e reads only the filtered e, the
    # same IIR sample with both estimators, noise and target motion included
    from smcvs.study.beyond import ESTIMATOR_NAMES, _stands_for, _twin_job
    assert _stands_for(law, "model", ESTIMATOR_NAMES) == "backward-euler"
    assert _stands_for("ista-acc-pinv", "model", ESTIMATOR_NAMES) == "model"
    assert _stands_for(law, "model", ("model", "observer")) == "model"
    assert _stands_for(law, "observer", ESTIMATOR_NAMES) == "observer"
    job = {"scenario": "experiment-tracking", "law": law, "sigma": 0.25, "seed": 3,
           "duration": 4.0, "jacobian": False}
    be = _twin_job({**job, "estimator": "backward-euler"})
    mo = _twin_job({**job, "estimator": "model"})
    keys = [k for k in be if k not in ("estimator",)]
    assert {k: be[k] for k in keys} == {k: mo[k] for k in keys}
    # while an acceleration law's phi_a = e + Ka e' takes the model's J_s q' (+ target part)
    acc = {**job, "law": "smc-acc-pinv"}
    assert _twin_job({**acc, "estimator": "model"})["e_T_all"] != \
        _twin_job({**acc, "estimator": "backward-euler"})["e_T_all"]
