"""`smcvs reproduce --quick`: the fast version of the paper's reproduction that CI runs.

The full reproduction (`smcvs reproduce`, marked slow here) is the same code with the paper's
run lengths; its claims are checked in `test_full_reproduction_claims`.
"""

import json

import pytest

from smcvs.cli import main


def _claims(out):
    return {c["id"]: c for c in json.loads((out / "claims.json").read_text())["claims"]}


@pytest.fixture
def quick(quick_reproduction):
    return quick_reproduction  # conftest.py: one quick reproduction per session


def test_quick_reproduction_writes_figures_and_claims(quick):
    figs = {p.name for p in (quick / "figures").iterdir()}
    for n in ("02", "03", "04", "05", "06", "07", "08", "09", "10", "11", "12"):
        assert any(f.startswith(f"fig{n}") for f in figs), n
    text = (quick / "claims.md").read_text()
    assert "| 10.2-below-0.7mm |" in text and "| 10.3-ts-smc-smc-jerk-pinv |" in text
    runs = quick / "runs" / "tracking" / "smc-acc-pinv"
    assert (runs / "summary.json").exists() and (runs / "signals.npz").exists()


def test_quick_reproduction_holds_the_issue_lines(quick):
    c = _claims(quick)
    # Sec. 10.2: J+ SMCs below 0.7 mm; Sec. 10.3: continuous-vel >= 2 orders under each
    # error, the J+ SMCs within a small factor, Ts/10 reduces the jerk J+ error >= 5x and
    # leaves the continuous acceleration law within 2x.
    for cid in ("10.2-below-0.7mm", "10.3-continuous-orders-continuous-vel",
                "10.3-smc-pinv-same-smc-acc-pinv", "10.3-smc-pinv-same-smc-jerk-pinv",
                "10.3-ts-smc-smc-jerk-pinv", "10.3-ts-continuous-continuous-acc",
                "9.2-straight-line", "10.1-on-surface"):
        assert c[cid]["holds"] is True, (cid, c[cid]["ours"])
    assert c["9.2-converges"]["holds"] is None  # not judged on shortened runs


@pytest.mark.slow
def test_full_reproduction_claims(tmp_path):
    assert main(["reproduce", "--out", str(tmp_path)]) == 0
    c = _claims(tmp_path)
    for cid in ("9.2-converges", "9.2-straight-line", "10.2-below-0.7mm",
                "10.3-continuous-orders-continuous-vel", "10.3-ts-smc-smc-jerk-pinv"):
        assert c[cid]["holds"] is True, (cid, c[cid]["ours"])
