"""Tests of the sweep engine (spec, store, executors, figure, CLI) with the toy run function
of ``tests/sweep_toy.py``."""

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from smcvs.cli.sweep import main
from smcvs.errors import ParameterError
from smcvs.study.spec import (DEFAULT_REGISTRY, load_spec, parse_spec, register_run_function,
                              run_id)
from smcvs.study.store import Store
from smcvs.study.sweep import STORE_NAME, TABLE_NAME, run_spec
from smcvs.study.worker import execute

TESTS = Path(__file__).parent
register_run_function("sweep_toy:run_one")  # the specs below name it (a spec names code)

SPEC = """
[sweep]
scenarios = ["tracking"]
controllers = ["smc-acc-pinv", "smc-acc-transpose", "continuous-acc"]
ts = [0.001, 0.0001]
duration = 2.0
run_function = "sweep_toy:run_one"
[sweep.errors]
low-level = {start = 0, stop = 0.5, num = 6}
"""
N_RUNS, N_FAILED = 36, 2  # continuous-acc at low-level 0.5 leaves the workspace, for both ts


@pytest.fixture(scope="module")
def spec_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "spec.toml"
    path.write_text(SPEC)
    return path


@pytest.fixture(scope="module")
def reference(spec_path, tmp_path_factory):
    """An uninterrupted sweep through the CLI: its directory and the bytes of its table."""
    out = tmp_path_factory.mktemp("reference")
    assert main([str(spec_path), "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    return out, (out / TABLE_NAME).read_bytes()


def _stored(out: Path) -> list:
    """Run ids in the store of ``out`` (read-only; empty while the store is being created)."""
    if not (out / STORE_NAME).exists():
        return []
    db = sqlite3.connect(f"file:{out / STORE_NAME}?mode=ro", uri=True)
    try:
        return [r[0] for r in db.execute("SELECT run_id FROM runs")]
    except sqlite3.OperationalError:  # no table yet
        return []
    finally:
        db.close()


# --- spec ----------------------------------------------------------------------------------

BASE = '[sweep]\nscenarios = ["tracking"]\ncontrollers = ["smc-acc-pinv"]\n'


@pytest.mark.parametrize("text, key", [
    ('[sweeep]\nscenarios = ["tracking"]\n', "sweeep"),
    (BASE + "controlers = []\n", "sweep.controlers"),
    ('[sweep]\nscenarios = ["tracking"]\ncontrollers = ["smc-acc-pseudo"]\n', "sweep.controllers"),
    ('[sweep]\ncontrollers = ["smc-acc-pinv"]\n', "sweep.scenarios"),
    (BASE + "[sweep.errors]\nlow-levl = [0.1]\n", "sweep.errors.low-levl"),
    (BASE + "[sweep.errors]\nlow-level = {start = 0, stop = 0.5, num = 0}\n",
     "sweep.errors.low-level.num"),
    (BASE + "[sweep.errors]\nlow-level = {start = 0, stop = 0.5, n = 3}\n",
     "sweep.errors.low-level.n"),
    (BASE + "[sweep.gains]\nu_plus = []\n", "sweep.gains.u_plus"),
    (BASE + "[sweep.gains]\nKb = [1]\n", "sweep.gains.Kb"),
    (BASE + "ts = [0.001, -1]\n", "sweep.ts"),
    (BASE + "ts = [0.001, 0.001]\n", "sweep.ts"),
    (BASE + 'combine_errors = "both"\n', "sweep.combine_errors"),
    (BASE + 'run_function = "sweep_toy.run_one"\n', "sweep.run_function"),
    (BASE + "[random]\nsamples = 0\nseed = 1\n[random.errors]\ndh = {uniform = [0, 1]}\n",
     "random.samples"),
    (BASE + "[random]\nsamples = 3\nseed = 1\n[random.errors]\ndh = {uniform = [0.2, 0.2]}\n",
     "random.errors.dh.uniform"),
    (BASE + "[random]\nsamples = 3\nseed = 1\n[random.gains]\nu_plus = {normal = [1, 2]}\n",
     "random.gains.u_plus"),
    (BASE + "[random]\nsamples = 3\nseed = 1\nsed = 2\n", "random.sed"),
    (BASE + "ts = [0.001\n", "spec"),
])
def test_malformed_spec_is_rejected_naming_the_key(text, key):
    with pytest.raises(ParameterError) as info:
        parse_spec(text, DEFAULT_REGISTRY)
    assert info.value.name == key


def test_unimportable_run_function_is_rejected_before_any_run():
    with pytest.raises(ParameterError) as info:
        parse_spec(BASE, run_function="no_such_module:run_one")
    assert info.value.name == "run_function"
    with pytest.raises(ParameterError) as info:  # from a spec: not even imported
        parse_spec(BASE + 'run_function = "no_such_module:run_one"\n', trust_run_function=True)
    assert info.value.name == "run_function"


def test_run_list_is_deterministic_with_stable_ids(spec_path):
    a, b = load_spec(spec_path), load_spec(spec_path)
    assert a == b and len(a.runs) == N_RUNS and a.run_function == "sweep_toy:run_one"
    first = a.runs[0]
    assert first.params == {"scenario": "tracking", "controller": "smc-acc-pinv", "ts": 0.001,
                            "duration": 2.0, "seed": 0, "errors": {}, "gains": {}}
    # the id is a hash of the canonical parameters: pinned so that stores stay resumable
    assert first.run_id == run_id(first.params) == "ece497a8a0bc1eff"
    assert [r.params["errors"].get("low-level", 0.0) for r in a.runs[:6]] == \
        [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]  # ranges are tidy: 0.3, not 0.30000000000000004
    assert len({r.run_id for r in a.runs}) == N_RUNS


def test_separate_errors_share_the_error_free_run_and_random_samples_repeat():
    text = BASE + ('combine_errors = "separate"\n[sweep.errors]\ndh = [0, 0.1, 0.2]\n'
                   "joint = [0, 0.1]\n")
    runs = parse_spec(text, DEFAULT_REGISTRY).runs
    assert [r.params["errors"] for r in runs] == [{}, {"dh": 0.1}, {"dh": 0.2}, {"joint": 0.1}]

    rand = BASE + ("[sweep.gains]\nu_plus = [1, 3]\n[random]\nsamples = 4\nseed = {}\n"
                   "[random.errors]\ndh = {{uniform = [0, 0.2]}}\n")
    one, again = (parse_spec(rand.format(7), DEFAULT_REGISTRY).runs for _ in range(2))
    other = parse_spec(rand.format(8), DEFAULT_REGISTRY).runs
    assert one == again and one != other
    assert len(one) == 8  # 4 samples x the 2 grid values of the gain that is not randomised
    assert all(0 <= r.params["errors"]["dh"] <= 0.2 for r in one)


# --- worker and store ----------------------------------------------------------------------

def test_worker_turns_exceptions_and_bad_results_into_failed_runs():
    params = load_spec_params(controller="continuous-acc", errors={"low-level": 0.5})
    out = execute("sweep_toy:run_one", params)
    assert out["status"] == "failed" and out["reason"].startswith("SimulationError: left the")
    assert execute("builtins:len", params)["reason"].startswith("TypeError: run function")
    with pytest.raises(ModuleNotFoundError):  # a broken installation is not a result
        execute("no_such_module:run_one", params)


def load_spec_params(**overrides):
    params = {"scenario": "tracking", "controller": "smc-acc-pinv", "ts": 0.001,
              "duration": 2.0, "seed": 0, "errors": {}, "gains": {}}
    return {**params, **overrides}


def test_store_keeps_one_row_per_run_and_refuses_another_run_function(tmp_path):
    with Store(tmp_path / "s.sqlite") as store:
        store.claim("sweep_toy:run_one")
        store.claim("sweep_toy:run_one")
        p = load_spec_params()
        assert store.record("a", p, {"status": "failed", "reason": "X: y", "metrics": {}})
        assert store.record("a", p, {"status": "ok", "reason": None, "metrics": {"e": 1.0}})
        assert not store.record("a", p, {"status": "ok", "reason": None, "metrics": {"e": 2.0}})
        assert store.statuses() == {"a": "ok"}
        assert store.records()[0]["metrics"] == {"e": 1.0}
        with pytest.raises(ParameterError) as info:
            store.claim("other:run_one")
        assert info.value.name == "run_function"


# --- sweeps --------------------------------------------------------------------------------

def test_local_sweep_records_failed_runs_and_goes_on(reference):
    out, table = reference
    lines = table.decode().splitlines()
    assert lines[0].startswith("run_id,status,reason,scenario,controller,ts,duration,seed,"
                               "error.low-level,")
    assert len(lines) == 1 + N_RUNS
    failed = [line for line in lines if ",failed," in line]
    assert len(failed) == N_FAILED
    assert all("SimulationError: left the workspace" in line for line in failed)
    assert (out / "robustness_e_max.png").stat().st_size > 0


def test_rerun_skips_what_is_done_and_gives_the_same_table(spec_path, reference):
    out, table = reference
    report = run_spec(load_spec(spec_path), out, workers=2, progress=False)
    assert (report.total, report.skipped, report.ok, report.failed) == \
        (N_RUNS, N_RUNS, N_RUNS - N_FAILED, N_FAILED)
    assert (out / TABLE_NAME).read_bytes() == table


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "kill-9"])
def test_interrupted_then_resumed_equals_uninterrupted(sig, spec_path, reference, tmp_path):
    out = tmp_path / "out"
    env = {**os.environ, "SWEEP_TOY_SLEEP": "0.1",
           "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-m", "smcvs.cli.sweep", str(spec_path), "--out",
                             str(out), "--workers", "2", "--no-progress",
                             "--trust-run-function"], env=env,
                            stderr=subprocess.PIPE, text=True)
    # wait for the sixth stored run, however long a loaded machine takes to get there (the
    # deadline only guards against a hang; the sweep ending first fails the assertion below)
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline and proc.poll() is None:
        if len(_stored(out)) >= 6:
            break
        time.sleep(0.05)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    done = _stored(out)
    assert 6 <= len(done) < N_RUNS, "the sweep was not interrupted mid-way"
    if sig == signal.SIGINT:
        assert proc.returncode == 130 and "rerun the same command" in err
        assert "Traceback" not in err

    report = run_spec(load_spec(spec_path), out, workers=2, progress=False)
    assert report.skipped == len(done)
    assert (out / TABLE_NAME).read_bytes() == reference[1]


def test_local_sweep_survives_a_killed_worker(spec_path, reference, tmp_path, monkeypatch):
    flag = tmp_path / "killed"
    monkeypatch.setenv("SWEEP_TOY_KILL_FLAG", str(flag))  # inherited by the spawned workers
    report = run_spec(load_spec(spec_path), tmp_path / "out", workers=2, progress=False)
    assert flag.exists(), "no worker was killed"
    assert (report.ok, report.failed) == (N_RUNS - N_FAILED, N_FAILED)
    assert sorted(_stored(tmp_path / "out")) == sorted(r.run_id for r in load_spec(spec_path).runs)
    assert (tmp_path / "out" / TABLE_NAME).read_bytes() == reference[1]


def test_dask_cluster_sweep_survives_a_killed_worker(spec_path, reference, tmp_path,
                                                     monkeypatch):
    distributed = pytest.importorskip("distributed")
    flag = tmp_path / "killed"
    monkeypatch.setenv("SWEEP_TOY_KILL_FLAG", str(flag))  # set before the workers start
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        report = run_spec(load_spec(spec_path), tmp_path / "out", progress=False,
                          scheduler=cluster.scheduler_address)
    assert flag.exists(), "no worker was killed"
    assert (report.ok, report.failed) == (N_RUNS - N_FAILED, N_FAILED)
    stored = _stored(tmp_path / "out")
    assert len(stored) == N_RUNS and set(stored) == {r.run_id for r in load_spec(spec_path).runs}
    assert (tmp_path / "out" / TABLE_NAME).read_bytes() == reference[1]


# --- CLI and figure ------------------------------------------------------------------------

def test_cli_rejects_a_bad_spec_with_exit_2_naming_the_key(tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text(SPEC.replace('"continuous-acc"', '"continuous-jerk"'))
    assert main([str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "sweep.controllers" in err and "continuous-jerk" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_cli_register_adds_the_sweep_subcommand():
    import argparse

    from smcvs.cli.sweep import handle, register

    parser = argparse.ArgumentParser(prog="smcvs")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["sweep", "s.toml", "--out", "d", "--scheduler", "tcp://h:8786"])
    assert (args.spec, args.out, args.scheduler, args.workers, args.func) == \
        ("s.toml", "d", "tcp://h:8786", None, handle)


def test_robustness_map_has_a_panel_per_varied_error(tmp_path):
    from smcvs.plots.sweep import robustness_map

    def row(ctrl, dh, joint, status="ok", e=""):
        return {"run_id": "x", "status": status, "reason": "", "scenario": "tracking",
                "controller": ctrl, "ts": "0.001", "duration": "", "seed": "0",
                "error.dh": str(dh), "error.joint": str(joint), "metric.e_max": str(e)}

    rows = [row(c, dh, 0.0, e=1e-4 * (1 + dh)) for c in ("smc-acc-pinv", "continuous-acc")
            for dh in (0.0, 0.1, 0.2)]
    rows += [row("smc-acc-pinv", 0.0, 0.1, e=2e-4), row("continuous-acc", 0.0, 0.1, "failed")]
    fig = robustness_map(rows, "e_max", tmp_path / "map.png")
    assert len(fig.axes) == 2 and (tmp_path / "map.png").exists()
    assert [ax.get_xlabel() for ax in fig.axes] == ["dh error magnitude",
                                                    "joint error magnitude"]
    assert fig.axes[0].get_yscale() == "log"
    with pytest.raises(KeyError):
        robustness_map(rows, "e_rms")


def test_retry_failed_runs_only_the_failed_runs_again(spec_path, reference, tmp_path):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(reference[0], out)
    report = run_spec(load_spec(spec_path), out, workers=1, retry_failed=True, progress=False)
    assert (report.skipped, report.failed) == (N_RUNS - N_FAILED, N_FAILED)
    assert (out / TABLE_NAME).read_bytes() == reference[1]


def test_progress_line_counts_done_failed_remaining_and_eta():
    import io

    from smcvs.study.progress import Progress

    stream = io.StringIO()
    bar = Progress(10, ok=2, failed=1, stream=stream, interval=0.0)
    assert bar.line().endswith("3/10 done (2 ok, 1 failed), 7 left, ETA --")
    bar.add("ok")
    bar.add("failed")
    assert "5/10 done (3 ok, 2 failed), 5 left, ETA" in stream.getvalue()
    assert bar.eta() is not None and bar.remaining == 5


def test_registry_check_rejects_values_before_any_run():
    from smcvs.study.spec import Registry

    def check(params):
        if params["errors"].get("dh", 0.0) < 0:
            raise ParameterError("dh", params["errors"]["dh"], "must be >= 0")

    registry = Registry(DEFAULT_REGISTRY.scenarios, DEFAULT_REGISTRY.controllers,
                        DEFAULT_REGISTRY.errors, DEFAULT_REGISTRY.gains, check=check)
    with pytest.raises(ParameterError) as info:
        parse_spec(BASE + "[sweep.errors]\ndh = [0.1, -0.1]\n", registry)
    assert info.value.name == "dh"


def test_cli_rejects_a_missing_run_function_before_touching_the_output(spec_path, tmp_path,
                                                                       capsys):
    out = tmp_path / "out"
    assert main([str(spec_path), "--out", str(out), "--run-function", "sweep_toy:run_two"]) == 2
    assert "run_function" in capsys.readouterr().err and not out.exists()
