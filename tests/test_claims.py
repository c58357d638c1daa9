"""The claims table: ensemble verdicts, the comparison with a reference, the generated results
page and the committed references (docs/reference/)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from smcvs.cli import main
from smcvs.errors import ParameterError
from smcvs.study.claims import (ENSEMBLE, QUICK_ENSEMBLE, Claim, Number, compare, count_verdicts,
                                judge, load_claims, perturbations)
from smcvs.study.report import results_markdown

ROOT = Path(__file__).resolve().parents[1]
REF = ROOT / "docs" / "reference"


def test_verdict_of_an_ensemble():
    assert judge([True] * 8) == "holds"
    assert judge([False] * 8) == "does not"
    assert judge([True] * 7 + [False]) == "mixed"
    assert judge(None) == judge([]) == "reported"


def test_perturbations_are_deterministic_and_at_the_stated_level():
    d = perturbations(8)
    assert d.shape == (8, 6) and not d[0].any()
    assert np.all(np.abs(d[1:]) <= 1e-9) and np.all(np.abs(d[1:]).max(axis=1) > 1e-10)
    assert np.array_equal(d, perturbations(8))
    assert len({tuple(r) for r in d}) == 8
    assert ENSEMBLE >= 8 and QUICK_ENSEMBLE >= 8


def test_number_reports_median_and_range():
    n = Number("max ||e_T||", [3e-4, 1e-4, 2e-4, 5e-4], "mm", 1e3, ".2f")
    assert (n.median, n.min, n.max) == (2.5e-4, 1e-4, 5e-4)
    assert n.text() == "max ||e_T|| 0.25 [0.10, 0.50] mm"
    d = n.to_dict()
    assert d["values"] == [3e-4, 1e-4, 2e-4, 5e-4] and d["median"] == 2.5e-4
    assert Number("x", [float("inf")]).to_dict()["median"] is None  # JSON has no inf


def test_claim_row_carries_every_member():
    c = Claim("a", "9.2", "p", [Number("x", [1.0, 2.0, 3.0])], "each member: x < 2.5",
              [True, True, False], "n", "simulation")
    row = c.to_dict()
    assert row["verdict"] == "mixed" and row["passing"] == 2 and row["members"] == 3
    assert row["ours"] == "x 2 [1, 3]" and row["criterion"] == "each member: x < 2.5"
    assert count_verdicts([row, c, {"holds": None}]) == {"holds": 0, "does not": 0,
                                                         "mixed": 2, "reported": 1}


def _table(values, verdict="holds", rtol=0.25):
    n = Number("x", values, rtol=rtol).to_dict()
    return {"meta": {"quick": True, "parts": ["simulation"]},
            "claims": [{"id": "a", "verdict": verdict, "numbers": [n], "part": "simulation"}]}


def test_compare_reports_moved_numbers_and_changed_verdicts():
    ref = _table([1.0, 1.1, 0.9])
    assert compare(_table([1.2, 1.1, 1.2]), ref)["numbers"] == []        # within 25 %
    moved = compare(_table([1.4, 1.3, 1.3]), ref)
    assert moved["numbers"] == [("a", "x", 1.0, 1.3, 0.25, 0.0)] and moved["verdicts"] == []
    changed = compare(_table([1.0, 1.1, 0.9], "mixed"), ref)
    assert changed["verdicts"] == [("a", "holds", "mixed")]
    gone = _table([1.0])
    gone["claims"] = []
    assert compare(gone, ref)["verdicts"] == [("a", "holds", "absent")]
    full = _table([1.0])
    full["meta"]["quick"] = False
    assert "full" in compare(full, ref)["warnings"][0]


def test_bad_references_are_refused(tmp_path):
    with pytest.raises(ParameterError, match="no such reference"):
        load_claims(tmp_path / "missing.json")
    (tmp_path / "claims.json").write_text("{broken")
    with pytest.raises(ParameterError, match="unreadable"):
        load_claims(tmp_path)
    (tmp_path / "claims.json").write_text(json.dumps({"claims": [{"id": "a",
                                                                  "verdict": "maybe"}]}))
    with pytest.raises(ParameterError, match="not a claims table"):
        load_claims(tmp_path)


def test_report_compare_exits_1_on_a_changed_verdict_and_2_on_a_bad_reference(tmp_path, capsys):
    ref = load_claims(REF / "quick")
    (tmp_path / "same").mkdir()
    (tmp_path / "same" / "claims.json").write_text(json.dumps(ref))
    assert main(["report", str(tmp_path / "same"), "--markdown", str(tmp_path / "r.md"),
                 "--compare", str(REF / "quick")]) == 0
    assert "0 verdicts changed, 0 numbers moved" in capsys.readouterr().out
    changed = copy.deepcopy(ref)
    row = next(r for r in changed["claims"] if r["verdict"] == "holds")
    row["verdict"] = "does not"
    row["numbers"][0]["median"] = (row["numbers"][0]["median"] or 1.0) * 10
    (tmp_path / "changed").mkdir()
    (tmp_path / "changed" / "claims.json").write_text(json.dumps(changed))
    assert main(["report", str(tmp_path / "changed"), "--markdown", str(tmp_path / "c.md"),
                 "--compare", str(REF / "quick" / "claims.json")]) == 1
    out = capsys.readouterr().out
    assert f"verdict changed: {row['id']}: holds -> does not" in out
    assert f"number moved: {row['id']}: {row['numbers'][0]['name']}" in out
    assert main(["report", str(tmp_path / "same"), "--compare", str(tmp_path / "nowhere")]) == 2
    assert "no such reference" in capsys.readouterr().err
    assert main(["reproduce", "--quick", "--out", str(tmp_path / "x"), "--compare",
                 str(tmp_path / "nowhere")]) == 2  # refused before anything runs
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("kind", ["quick", "full"])
def test_committed_references_are_whole_and_ensembles(kind):
    ref = load_claims(REF / kind)
    meta = ref["meta"]
    assert meta["quick"] is (kind == "quick")
    assert meta["ensemble"]["members"] >= 8
    assert "numpy" in meta["environment"]["packages"]
    assert "wall_time" not in meta and "part_times" not in meta  # timing.json holds them
    ids = [r["id"] for r in ref["claims"]]
    assert len(ids) == len(set(ids))
    # no case left out: one row per controller and per error (both readings of eq. 59)
    for c in ("smc-acc-pinv", "smc-acc-transpose", "continuous-vel", "smc-jerk-pinv",
              "smc-jerk-transpose", "continuous-acc"):
        assert f"10.2-below-0.7mm-{c}" in ids
    for c in ("smc-acc-pinv", "smc-jerk-pinv"):
        for e in ("low-level", "low-level-gain", "target-motion", "camera", "dh", "joint"):
            assert f"10.3-smc-pinv-same-{c}-{e}" in ids
    for r in ref["claims"]:
        if r["passes"] is not None:
            assert r["criterion"] and len(r["passes"]) == r["members"]
            assert r["verdict"] == judge(r["passes"])


def test_results_page_is_generated_from_the_full_reference():
    stored = load_claims(REF / "full")
    page = results_markdown(stored, "docs/reference/full")
    assert (ROOT / "docs" / "results.md").read_text() == page, \
        "regenerate: smcvs report docs/reference/full --markdown docs/results.md"
    n = count_verdicts(stored["claims"])
    assert f"{n['holds']} hold, {n['does not']} do not, {n['mixed']} mixed" in page


def test_readme_counts_match_the_full_reference():
    n = count_verdicts(load_claims(REF / "full")["claims"])
    text = (ROOT / "README.md").read_text()
    assert (f"{n['holds']} hold, {n['does not']} do not, {n['mixed']} mixed, "
            f"{n['reported']} reported") in text
