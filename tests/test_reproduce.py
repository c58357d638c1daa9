"""`smcvs reproduce --quick`: the fast version of the paper's reproduction that CI runs.

The full reproduction (`smcvs reproduce`, marked slow here) is the same code with the paper's
run lengths; its claims are checked in `test_full_reproduction_claims`. Both are compared with
the committed references (docs/reference/quick, docs/reference/full) by verdict, with each
number's tolerance: not bit for bit, so that they hold on another CPU.
"""

import json
from pathlib import Path

import pytest

from smcvs.cli import main
from smcvs.study.claims import compare, format_comparison, load_claims

REF = Path(__file__).resolve().parents[1] / "docs" / "reference"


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
    assert "| 10.2-below-0.7mm-smc-acc-pinv |" in text and "| 10.3-ts-smc-smc-jerk-pinv |" in text
    runs = quick / "runs" / "tracking" / "smc-acc-pinv"
    assert (runs / "summary.json").exists() and (runs / "signals.npz").exists()
    timing = json.loads((quick / "timing.json").read_text())
    assert timing["wall_time"] > 0 and set(timing["part_times"]) == {
        "simulation", "robustness", "experiment", "torque", "adaptive", "beyond"}


def test_quick_reproduction_holds_the_issue_lines(quick):
    c = _claims(quick)
    # Sec. 10.2: J+ SMCs below 0.7 mm; Sec. 10.3: continuous-vel >= 2 orders under each
    # error, the J+ SMCs within a small factor, Ts/10 reduces the J+ errors >= 5x and
    # leaves the continuous acceleration law within 2x; every member of the ensemble.
    for cid in ("10.2-below-0.7mm-smc-acc-pinv", "10.2-below-0.7mm-smc-jerk-pinv",
                "10.3-continuous-orders-continuous-vel-dh",
                "10.3-smc-pinv-same-smc-acc-pinv-dh", "10.3-smc-pinv-same-smc-jerk-pinv-joint",
                "10.3-ts-smc-smc-jerk-pinv", "10.3-ts-continuous-continuous-acc",
                "9.2-straight-line-smc-acc-pinv", "10.1-on-surface"):
        assert c[cid]["verdict"] == "holds", (cid, c[cid]["ours"])
        assert c[cid]["passing"] == c[cid]["members"]
    assert c["9.2-converges-smc-acc-pinv"]["verdict"] == "reported"  # not judged on short runs
    # the J^T SMCs exceed 0.7 mm: their rows say so (the paper's sentence covers them)
    assert c["10.2-below-0.7mm-smc-acc-transpose"]["verdict"] == "does not"
    assert c["10.3-ts-smc-smc-jerk-pinv"]["members"] >= 8


def test_quick_reproduction_matches_the_committed_reference(quick):
    """No verdict differs from docs/reference/quick (numbers within their tolerances are
    printed, not failed: another CPU rounds otherwise)."""
    ref = load_claims(REF / "quick")
    got = load_claims(quick)
    result = compare(got, ref)
    assert result["verdicts"] == [], "\n".join(format_comparison(result, "docs/reference/quick"))
    assert result["compared"] == len(ref["claims"])


def test_claims_json_holds_nothing_machine_dependent(quick):
    meta = json.loads((quick / "claims.json").read_text())["meta"]
    assert set(meta) == {"quick", "version", "parts", "ensemble", "durations", "environment"}
    assert set(meta["environment"]) == {"python", "lock", "packages"}


@pytest.mark.slow
def test_full_reproduction_claims(tmp_path):
    assert main(["reproduce", "--out", str(tmp_path), "--compare", str(REF / "full")]) == 0
    c = _claims(tmp_path)
    for cid in ("9.2-converges-smc-acc-pinv", "9.2-straight-line-smc-acc-pinv",
                "10.2-below-0.7mm-smc-acc-pinv", "10.3-ts-smc-smc-jerk-pinv"):
        assert c[cid]["verdict"] == "holds", (cid, c[cid]["ours"])


@pytest.mark.slow
def test_two_reproductions_give_byte_identical_claims(quick, tmp_path):
    """The must-hold of issue 12: no timing, machine or ordering in claims.json."""
    assert main(["reproduce", "--quick", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "claims.json").read_bytes() == (quick / "claims.json").read_bytes()


def _has_avx512() -> bool:
    try:
        return "avx512f" in Path("/proc/cpuinfo").read_text()
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.skipif(not _has_avx512(), reason="needs a CPU with AVX-512 to run OpenBLAS's "
                    "SkylakeX kernels")
def test_another_cpus_blas_kernels_give_the_same_verdicts(tmp_path):
    """OpenBLAS picks its kernels per CPU; SkylakeX's stand for an AVX-512 Intel Xeon. The
    start on the surface no longer goes through LAPACK (smcvs.scenarios._exact_solve), so no
    verdict may change (with np.linalg.pinv three of the full reference's did)."""
    import os
    import subprocess
    import sys
    env = {**os.environ, "OPENBLAS_CORETYPE": "SkylakeX"}
    run = subprocess.run([sys.executable, "-m", "smcvs", "reproduce", "--quick", "--out",
                          str(tmp_path / "r"), "--compare", str(REF / "quick")], env=env,
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    assert "0 verdicts changed" in run.stdout


@pytest.mark.parametrize("lanes", [1, 2])
def test_parts_run_on_a_frozen_heap_and_the_caller_gets_it_back(tmp_path, monkeypatch, lanes):
    """The parts (in-process or forked) see the heap frozen out of the cyclic GC and Numba's
    target context initialised; the caller's process is unfrozen afterwards, also on error."""
    import gc

    from smcvs.study import reproduce as R
    monkeypatch.setattr(R, "PART_ORDER", ("a", "b"))

    def fake(name, out, quick, workers, log):
        from numba.core.registry import cpu_target
        assert gc.get_freeze_count() > 0
        assert cpu_target.target_context._registries, "target context not initialised"
        if name == "b" and quick:
            raise ValueError("part b failed")
        return [name], 0.0, {}

    monkeypatch.setattr(R, "_timed_part", fake)
    done = R._run_parts(tmp_path, False, 1, lambda m: None, ("a", "b"), lanes)
    assert sorted(done) == ["a", "b"] and done["a"][0] == ["a"]
    assert gc.get_freeze_count() == 0
    with pytest.raises(ValueError, match="part b failed"):
        R._run_parts(tmp_path, True, 1, lambda m: None, ("a", "b"), lanes)
    assert gc.get_freeze_count() == 0
