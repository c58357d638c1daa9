"""SIGKILL at random moments of ``smcvs run``, ``smcvs sweep`` and ``smcvs reproduce --quick``:
every output folder keeps its previous complete content or holds the new complete content,
and every loader says so (it reads the folder, checked against its manifest, or refuses it).

Each trial starts from a folder holding a complete earlier output (with files the new one does
not have, so that a mix would show), starts the command into it and kills it with SIGKILL at a
moment drawn uniformly over the command's measured length (a reference run in the same test:
on a loaded machine the moments stretch with it). The default run makes a few trials of each
command (about a minute on an idle 2-core machine); ``-m slow`` runs more, with the full
``reproduce --quick``. Which of the two contents a trial finds depends on the moment (and on
the machine's load): the tests print the outcomes and do not require both; the crash tests
of ``test_atomic.py`` stop a commit at each of its steps and see both, deterministically.
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from smcvs import _io
from smcvs.errors import ParameterError

TESTS = Path(__file__).parent
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])}
SMCVS = [sys.executable, "-m", "smcvs.cli"]
RUN = ["run", "tracking", "--controller", "smc-acc-pinv", "--duration", "0.3"]
SPEC = """
[sweep]
scenarios = ["tracking"]
controllers = ["smc-acc-pinv", "smc-acc-transpose", "continuous-acc"]
duration = 2.0
[sweep.errors]
low-level = [0.0, 0.2, 0.5]
"""


def _snapshot(folder: Path) -> dict:
    """Every file below ``folder`` (smcvs's own bookkeeping aside) -> its SHA-256."""
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = p.relative_to(folder)
        if p.is_file() and not any(part.startswith(".smcvs-") for part in rel.parts):
            out[rel.as_posix()] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _timed(cmd, cwd) -> float:
    t0 = time.monotonic()
    res = subprocess.run(cmd, cwd=cwd, env=ENV, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return time.monotonic() - t0


def _kill_at(cmd, cwd, delay: float) -> int | None:
    """Start ``cmd``, SIGKILL it after ``delay`` s; its exit status if it ended before."""
    proc = subprocess.Popen(cmd, cwd=cwd, env=ENV, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        proc.wait(timeout=delay)
        return proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the command and its worker processes
        proc.wait(timeout=60)
        return None


def _listed(folder: Path, prefix: str = "") -> set:
    """The files the manifests of ``folder`` (and of its nested folders) list, themselves too."""
    m = _io.read_manifest(folder)
    out = {f"{prefix}{_io.MANIFEST}"} | {prefix + f for f in m["files"]}
    for sub in m["folders"]:
        out |= _listed(folder / sub, f"{prefix}{sub}/")
    return out


def _judge(folder: Path, before: dict, new_files, load) -> str:
    """'old' or 'new': the folder is one of the two, whole, and ``load`` reads it. The new
    content is the expected file set (``new_files``, or when None: exactly the files its
    manifests list, nothing left over from the old one)."""
    manifest = _io.verify_folder(folder)  # finishes an interrupted commit first
    load(folder)

    def managed(snap):  # a sweep's store is its own journal, outside the manifest
        return {f: h for f, h in snap.items() if not f.startswith(("runs.sqlite", ".lock"))}
    now = managed(_snapshot(folder))
    if now == managed(before):
        return "old"
    expected = _listed(folder) if new_files is None else new_files
    assert set(now) == expected, (sorted(set(now) ^ expected)[:10], manifest.get("kind"))
    return "new"


def _trials(name, n, make_previous, cmd, new_files, load, duration, cwd, seed):
    rng = random.Random(seed)
    outcomes = []
    for i in range(n):
        folder = cwd / f"{name}-{i}"
        make_previous(folder)
        before = _snapshot(folder)
        delay = rng.uniform(0.0, duration)
        code = _kill_at([*cmd, "--out", str(folder)], cwd, delay)
        outcome = _judge(folder, before, new_files, load)
        if code is not None:  # it finished before the kill: the new content, or it failed
            assert code == 0 and outcome == "new", (name, code, outcome)
        outcomes.append((round(delay, 1), "finished" if code is not None else "killed", outcome))
        shutil.rmtree(folder)
    print(f"{name}: {outcomes}")
    return outcomes


# --- run -------------------------------------------------------------------------------------

def _load_run(folder):
    from smcvs.plots.animation import load_scene
    from smcvs.runfiles import load_run
    summary, sig = load_run(folder)
    assert summary["steps"] == len(sig["t"]) > 0  # the summary and the signals of one run
    load_scene(folder)  # smcvs animate's loader


@pytest.fixture(scope="module")
def run_reference(tmp_path_factory):
    """An earlier complete run (positioning, with an animation) and the run's length (s)."""
    cwd = tmp_path_factory.mktemp("kill-run")
    prev = cwd / "previous"
    from smcvs.cli import main
    assert main(["run", "positioning", "--controller", "smc-vel-pinv", "--duration", "0.2",
                 "--out", str(prev)]) == 0
    assert main(["animate", str(prev), "--frames", "2", "--size", "64x48"]) == 0
    assert (prev / "animation.gif").is_file()
    length = _timed([*SMCVS, *RUN, "--out", str(cwd / "reference")], cwd)
    return cwd, prev, length


def _run_trials(run_reference, n, seed):
    cwd, prev, length = run_reference
    outcomes = _trials("run", n, lambda f: shutil.copytree(prev, f), [*SMCVS, *RUN],
                       {"summary.json", "signals.npz", "run.png", "manifest.json"}, _load_run,
                       length * 1.1,
                       cwd, seed)
    return outcomes


def test_sigkill_of_smcvs_run(run_reference):
    _run_trials(run_reference, 3, seed=1)


@pytest.mark.slow
def test_sigkill_of_smcvs_run_many(run_reference):
    _run_trials(run_reference, 12, seed=2)


# --- sweep -----------------------------------------------------------------------------------

def _load_sweep(folder):
    from smcvs.plots.sweep import read_table
    from smcvs.study.store import Store
    got = _io.read_files(folder, ["results.csv"], kinds=("sweep",))
    tmp = folder.parent / f".{folder.name}-check.csv"
    tmp.write_bytes(got["results.csv"])
    try:
        assert len(read_table(tmp)) == 9  # the old sweep and the new one both have 9 runs
    finally:
        tmp.unlink()
    with Store(folder / "runs.sqlite") as store:  # its own journal: readable after any kill
        store.records()


@pytest.fixture(scope="module")
def sweep_reference(tmp_path_factory):
    cwd = tmp_path_factory.mktemp("kill-sweep")
    (cwd / "spec.toml").write_text(SPEC)
    (cwd / "old.toml").write_text(SPEC.replace("0.5]", "0.4]"))
    sweep = [*SMCVS, "sweep", "--run-function", "sweep_toy:run_one", "--workers", "2",
             "--no-progress"]
    prev = cwd / "previous"
    subprocess.run([*sweep, str(cwd / "old.toml"), "--out", str(prev), "--metric", "e_final"],
                   env=ENV, check=True, capture_output=True, cwd=cwd)
    length = _timed([*sweep, str(cwd / "spec.toml"), "--out", str(cwd / "reference")], cwd)
    new = set(_snapshot(cwd / "reference")) - {"runs.sqlite", ".lock"}
    assert "robustness_e_max.png" in new and "robustness_e_max.png" not in _snapshot(prev)
    return cwd, prev, length, [*sweep, str(cwd / "spec.toml")], new


def _sweep_trials(sweep_reference, n, seed):
    cwd, prev, length, cmd, new = sweep_reference
    return _trials("sweep", n, lambda f: shutil.copytree(prev, f), cmd, new, _load_sweep,
                   length * 1.1, cwd, seed)


def test_sigkill_of_smcvs_sweep(sweep_reference):
    _sweep_trials(sweep_reference, 2, seed=3)


@pytest.mark.slow
def test_sigkill_of_smcvs_sweep_many(sweep_reference):
    _sweep_trials(sweep_reference, 8, seed=4)


# --- reproduce -------------------------------------------------------------------------------

def _loader(parts):
    def load(folder):
        from smcvs.study.report import _load
        from smcvs.runfiles import load_run
        rows, meta, figures, manifest, skipped = _load(folder)  # smcvs report's loader
        assert rows and figures and manifest is not None and not skipped
        assert meta["parts"] in (parts, list(PARTS))  # the new content or the old one
        for sub in manifest["folders"]:
            load_run(folder / sub)
    from smcvs.study.reproduce import PARTS
    return load


def _reproduce_trials(quick_reproduction, tmp_path, parts, n, seed):
    """Trials into copies of the session's whole quick reproduction; the kill moments span
    the parts' times as that reproduction measured them, plus start-up and report."""
    timing = json.loads((quick_reproduction / "timing.json").read_text())  # not in claims.json
    length = 10.0 + sum(timing["part_times"][p] for p in parts)
    cmd = [*SMCVS, "reproduce", "--quick", "--parts", ",".join(parts)]
    return _trials("reproduce", n, lambda f: shutil.copytree(quick_reproduction, f), cmd,
                   None, _loader(list(parts)), length * 1.2, tmp_path, seed)


def test_sigkill_of_smcvs_reproduce_quick(quick_reproduction, tmp_path):
    """One trial of ``reproduce --quick --parts simulation`` into a copy of a whole quick
    reproduction (whose other parts the new content does not have)."""
    _reproduce_trials(quick_reproduction, tmp_path, ["simulation"], 1, seed=5)


@pytest.mark.slow
def test_sigkill_of_smcvs_reproduce_quick_many(quick_reproduction, tmp_path):
    from smcvs.study.reproduce import PARTS
    _reproduce_trials(quick_reproduction, tmp_path, list(PARTS), 3, 6)
    _reproduce_trials(quick_reproduction, tmp_path, ["simulation"], 3, 7)


def test_an_interrupted_first_write_leaves_nothing_a_loader_accepts(run_reference):
    """Killed before its first commit, a run leaves no output: the loaders refuse the folder
    by name (exit 2), and the next run into it succeeds."""
    cwd, _, length = run_reference
    folder = cwd / "first"
    code = _kill_at([*SMCVS, *RUN, "--out", str(folder)], cwd, 0.3 * length)
    if code is None and folder.exists() and not (folder / _io.MANIFEST).exists():
        with pytest.raises(ParameterError, match="has no manifest.json"):
            _load_run(folder)
        res = subprocess.run([*SMCVS, "animate", str(folder)], env=ENV, capture_output=True,
                             text=True)
        assert res.returncode == 2 and "Traceback" not in res.stderr
    subprocess.run([*SMCVS, *RUN, "--out", str(folder)], env=ENV, check=True,
                   capture_output=True)
    _load_run(folder)
    assert not list(folder.glob(".smcvs-stage*"))  # the dead run's staging folder is gone
