"""merge_claims and ``smcvs report DIR --merge-into REF``: a part added to a reference, or re-run,
without re-running the others."""

from __future__ import annotations

import json

import pytest

from smcvs.cli import main
from smcvs.errors import ParameterError
from smcvs.study.claims import compare, load_claims, merge_claims


def _row(cid, part, verdict="holds"):
    return {"id": cid, "section": "x", "paper": "p", "ours": "o", "verdict": verdict,
            "criterion": "c", "members": 1, "passing": int(verdict == "holds"),
            "passes": [verdict == "holds"], "note": "", "part": part, "numbers": []}


def _table(parts, rows, quick=True):
    return {"meta": {"quick": quick, "version": "0", "parts": parts}, "claims": rows}


def test_merge_replaces_the_parts_that_ran_and_keeps_the_others():
    ref = _table(["simulation", "robustness"], [_row("a", "simulation"), _row("b", "robustness"),
                                                _row("c", "robustness")])
    new = _table(["robustness", "beyond"], [_row("b", "robustness", "does not"),
                                            _row("z", "beyond")])
    got = merge_claims(ref, new)
    assert got["meta"]["parts"] == ["simulation", "robustness", "beyond"]
    assert [(r["id"], r["verdict"]) for r in got["claims"]] == [
        ("a", "holds"), ("b", "does not"), ("z", "holds")]
    # a full reproduction compared with the merged reference sees every part
    full = _table(["simulation", "robustness", "beyond"], got["claims"])
    assert compare(full, got)["verdicts"] == [] and compare(full, got)["compared"] == 3
    with pytest.raises(ParameterError, match="quick"):
        merge_claims(ref, _table(["beyond"], [], quick=False))


def test_report_merge_into_writes_the_reference_folder(tmp_path, capsys):
    ref, new = tmp_path / "ref", tmp_path / "new"
    ref.mkdir(), new.mkdir()
    (ref / "claims.json").write_text(json.dumps(_table(["simulation"], [_row("a", "simulation")])))
    (ref / "timing.json").write_text(json.dumps({"wall_time": 5.0, "part_times":
                                                 {"simulation": 5.0}, "machine": {"cores": 2}}))
    (new / "claims.json").write_text(json.dumps(_table(["beyond"], [_row("z", "beyond")])))
    (new / "timing.json").write_text(json.dumps({"wall_time": 2.0, "part_times": {"beyond": 2.0}}))
    assert main(["report", str(new), "--merge-into", str(ref)]) == 0
    assert "2 claims (2 holds" in capsys.readouterr().out  # the counts of the merged table
    merged = load_claims(ref)
    assert [r["id"] for r in merged["claims"]] == ["a", "z"]
    timing = json.loads((ref / "timing.json").read_text())
    assert timing["part_times"] == {"simulation": 5.0, "beyond": 2.0}
    assert timing["wall_time"] == 7.0 and timing["machine"] == {"cores": 2}
