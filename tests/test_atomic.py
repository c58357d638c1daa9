"""Crash-safe outputs (smcvs._io): atomic files, folders written as a whole, loaders that check.

The crash tests stop a commit at every one of its file-system steps in turn (the step raises,
as if the process died there) and check that the folder then reads as its previous complete
content or its new complete content, never a mix; a subprocess test kills a writer with
SIGKILL at random moments.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from smcvs import _atomic_files, _io
from smcvs.errors import ParameterError
from smcvs.runfiles import load_run, load_signals, load_summary, save_run


class Crash(BaseException):
    """Stands for the process dying at this point (not an Exception: nothing catches it)."""


# two versions of a folder with nested folders; B drops and adds files and folders
A = {"claims.json": b'{"v": "A"}', "figures/a.png": b"\x89PNG\r\n\x1a\nA" * 50,
     "only_a.txt": b"a" * 3000,
     "runs/r1": {"summary.json": b'{"r": 1}', "signals.npz": b"A1" * 500},
     "runs/r2": {"summary.json": b'{"r": 2}', "extra.gif": b"GIF89a"}}
B = {"claims.json": b'{"v": "B", "more": true}', "figures/a.png": b"\x89PNG\r\n\x1a\nB" * 70,
     "figures/b.png": b"\x89PNG\r\n\x1a\nBB", "only_b.txt": b"b" * 10,
     "runs/r1": {"summary.json": b'{"r": 1, "b": 1}', "signals.npz": b"B1" * 900},
     "runs/r3": {"summary.json": b'{"r": 3}'}}


def _write(target, content, kind="reproduction"):
    """Write ``content`` (nested dicts are nested folders, each its own transaction)."""
    with _io.folder_transaction(target, kind) as stage:
        for rel, data in content.items():
            if isinstance(data, dict):
                _write(stage / rel, data, "run")
            else:
                _io.write_bytes(stage / rel, data)


def _state(target) -> dict:
    """The folder as a loader sees it: every listed file, checked, as the nested dicts."""
    m = _io.verify_folder(target)
    got = _io.read_files(target, list(m["files"]))
    out = {rel: got[rel] for rel in m["files"]}
    for sub in m["folders"]:
        out[sub] = _state(Path(target) / sub)
    return out


def _files_on_disk(target) -> set:
    """Every regular file below ``target`` that is not smcvs's own bookkeeping."""
    found = set()
    for p in Path(target).rglob("*"):
        rel = p.relative_to(target).as_posix()
        if p.is_file() and not any(part.startswith(".smcvs-") for part in p.relative_to(
                target).parts) and p.name != _io.MANIFEST:
            found.add(rel)
    return found


def _expected_files(content, prefix="") -> set:
    out = set()
    for rel, data in content.items():
        out |= _expected_files(data, f"{prefix}{rel}/") if isinstance(data, dict) \
            else {prefix + rel}
    return out


# --- atomic files ----------------------------------------------------------------------------

def test_atomic_file_is_old_or_new_and_leaves_no_temporary(tmp_path):
    p = tmp_path / "x.json"
    _io.write_json(p, {"a": np.arange(3), "b": np.float64(1.5)})
    assert json.loads(p.read_text()) == {"a": [0, 1, 2], "b": 1.5}

    class Boom(Exception):
        pass

    with pytest.raises(Boom):
        with _io._atomic(p) as fh:
            fh.write(b"half a")
            raise Boom
    assert json.loads(p.read_text()) == {"a": [0, 1, 2], "b": 1.5}  # the old file, whole
    assert sorted(q.name for q in tmp_path.iterdir()) == ["x.json"]  # no temporary left
    assert oct(p.stat().st_mode & 0o777) == oct(0o666 & ~_io._umask())


def test_npz_and_figure_are_written_whole(tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    _io.write_npz(tmp_path / "s.npz", {"t": np.linspace(0, 1, 5)})
    with np.load(tmp_path / "s.npz") as z:
        assert list(z["t"]) == [0, 0.25, 0.5, 0.75, 1]
    fig = Figure()
    fig.subplots().plot([0, 1])
    _io.save_figure(fig, tmp_path / "f.png", dpi=30)
    assert (tmp_path / "f.png").read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    _io.save_figure(fig, tmp_path / "f.svg")
    assert b"<svg" in (tmp_path / "f.svg").read_bytes()[:500]


# --- folders ---------------------------------------------------------------------------------

def test_folder_is_replaced_as_a_whole_and_says_what_it_removed(tmp_path):
    target = tmp_path / "out"
    _write(target, A)
    assert _state(target) == A and _files_on_disk(target) == _expected_files(A)
    (target / "notes.txt").write_text("mine")  # not smcvs's: kept, and named
    txn = _io.folder_transaction(target, "reproduction")
    with txn as stage:
        for rel, data in B.items():
            if isinstance(data, dict):
                _write(stage / rel, data, "run")
            else:
                _io.write_bytes(stage / rel, data)
    assert _state(target) == B
    assert _files_on_disk(target) == _expected_files(B) | {"notes.txt"}
    assert set(txn.removed) == {"only_a.txt", "runs/r2/summary.json", "runs/r2/extra.gif"}
    assert any("removed 3 file(s)" in n for n in txn.notes)
    assert any("kept 1 file(s)" in n and "notes.txt" in n for n in txn.notes)
    assert not (target / "runs" / "r2").exists()  # an emptied folder goes too


def test_an_exception_leaves_the_folder_as_it_was(tmp_path):
    target = tmp_path / "out"
    _write(target, A)
    with pytest.raises(ValueError):
        with _io.folder_transaction(target) as stage:
            _io.write_bytes(stage / "claims.json", b"new")
            raise ValueError("the run failed")
    assert _state(target) == A
    assert not [p for p in target.iterdir() if p.name.startswith(".smcvs-stage")]
    fresh = tmp_path / "fresh" / "deep"
    with pytest.raises(ValueError):
        with _io.folder_transaction(fresh) as stage:
            raise ValueError
    assert not fresh.exists()  # a folder made for nothing is removed again


def test_update_keeps_the_rest_and_refuses_a_folder_changed_meanwhile(tmp_path):
    target = tmp_path / "out"
    _write(target, A)
    _io.write_folder(target, {"report.html": "<p>r</p>"}, update=True)
    assert _state(target) == {**A, "report.html": b"<p>r</p>"}
    with pytest.raises(ParameterError, match="changed while this command ran"):
        with _io.folder_transaction(target, update=True) as stage:
            _io.write_bytes(stage / "report.html", b"late")
            subprocess.run([sys.executable, "-c", "import sys; sys.path.insert(0, sys.argv[1]); "
                            "from test_atomic import B, _write; _write(sys.argv[2], B)",
                            str(Path(__file__).parent), str(target)], check=True)
            # (another process replaced the folder meanwhile)
    assert _state(target) == B
    plain = tmp_path / "plain"  # a folder without a manifest stays without one
    plain.mkdir()
    _io.write_folder(plain, {"report.html": "x"}, update=True)
    assert (plain / "report.html").read_text() == "x" and not (plain / _io.MANIFEST).exists()


def test_nested_transaction_on_the_same_folder_joins(tmp_path):
    target = tmp_path / "run"
    with _io.folder_transaction(target, "run") as stage:
        with _io.folder_transaction(target, "run") as inner:
            assert inner == stage
            _io.write_bytes(inner / "a", b"1")
        assert not (target / "a").exists()  # nothing is committed before the outer block ends
        with _io.folder_transaction(stage, "run") as inner:  # by its staging path too
            assert inner == stage
        _io.write_bytes(stage / "b", b"2")
    assert _state(target) == {"a": b"1", "b": b"2"}


def test_loaders_refuse_a_changed_incomplete_or_foreign_folder(tmp_path):
    target = tmp_path / "out"
    _write(target, A)
    (target / "claims.json").write_bytes(b'{"v": "X"}')
    with pytest.raises(ParameterError, match="inconsistent: claims.json"):
        _io.read_files(target, ["claims.json"])
    with pytest.raises(ParameterError, match="is not part of"):
        _io.read_files(target, ["nope.txt"])
    (target / "claims.json").write_bytes(A["claims.json"])
    assert _state(target) == A
    os.unlink(target / "only_a.txt")
    with pytest.raises(ParameterError, match="has no only_a.txt"):
        _io.verify_folder(target)
    bare = tmp_path / "bare"
    bare.mkdir()
    (bare / "summary.json").write_text("{}")
    with pytest.raises(ParameterError, match="has no manifest.json"):
        _io.read_files(bare, ["summary.json"])
    assert _io.read_files(bare, ["summary.json"], require_manifest=False)["summary.json"] == b"{}"
    (bare / _io.MANIFEST).write_text("[1, 2]")
    with pytest.raises(ParameterError, match="not an smcvs manifest"):
        _io.read_files(bare, ["summary.json"])
    (bare / _io.MANIFEST).write_bytes(b"\xff\xfe")
    with pytest.raises(ParameterError, match="unreadable manifest.json"):
        _io.read_files(bare, ["summary.json"])
    evil = {"format": "smcvs-folder", "version": 1, "kind": "run", "files": {
        "../outside": {"bytes": 1, "sha256": "0" * 64}}, "folders": []}
    (bare / _io.MANIFEST).write_text(json.dumps(evil))
    with pytest.raises(ParameterError, match="not an smcvs manifest"):
        _io.read_files(bare, ["../outside"])


def test_a_symbolic_link_is_not_read_in_place_of_a_file(tmp_path):
    target = tmp_path / "out"
    _io.write_folder(target, {"summary.json": "{}"}, kind="run")
    secret = tmp_path / "secret"
    secret.write_text("{}")
    os.unlink(target / "summary.json")
    os.symlink(secret, target / "summary.json")
    with pytest.raises(ParameterError, match="symbolic link"):
        _io.read_files(target, ["summary.json"])


def test_out_is_checked_before_any_work(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(ParameterError, match="existing file"):
        _io.check_out_dir(tmp_path / "file")
    with pytest.raises(ParameterError, match="is a file, not a folder"):
        _io.check_out_dir(tmp_path / "file" / "sub")
    assert _io.check_out_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    with pytest.raises(ParameterError, match="is a folder"):
        _io.check_out_file(tmp_path)
    assert _io.display_path(tmp_path / ".smcvs-stage-1-ab" / "x") == tmp_path / "x"


# --- crashes at every step -------------------------------------------------------------------

@pytest.fixture
def no_fsync(monkeypatch):
    """A process that dies keeps what it wrote in the page cache: fsync (power cuts) does not
    change what these tests see, and costs them most of their time."""
    monkeypatch.setattr(_atomic_files, "FSYNC", False)

_STEPS = ("replace", "rename", "unlink", "rmdir")


def _crashing(monkeypatch, at: int):
    """Make the ``at``-th call of os.replace/rename/unlink/rmdir raise Crash; return a counter."""
    calls = {"n": 0}
    for name in _STEPS:
        real = getattr(os, name)

        def step(*a, _real=real, **k):
            calls["n"] += 1
            if calls["n"] == at:
                raise Crash
            return _real(*a, **k)
        monkeypatch.setattr(os, name, step)
    return calls


@pytest.mark.parametrize("first", [None, "A"], ids=["first-write", "rewrite"])
def test_a_crash_at_any_step_leaves_the_old_or_the_new_content(tmp_path, monkeypatch, first,
                                                                no_fsync):
    """Crash the writer of B at its k-th file-system step, for every k: the next reader finds
    A (or nothing, for a first write) or B, complete; the next writer cleans up after it."""
    target = tmp_path / "out"
    with monkeypatch.context() as m:  # count the steps of one whole rewrite
        if first:
            _write(target, A)
        calls = _crashing(m, at=0)
        _write(target, B)
        total = calls["n"]
    assert total > 20
    outcomes = {"old": 0, "new": 0}
    for k in range(1, total + 1):
        case = tmp_path / f"k{k}"
        if first:
            _write(case, A)
        with monkeypatch.context() as m:
            _crashing(m, at=k)
            with pytest.raises(Crash):
                _write(case, B)
        try:
            state = _state(case)
        except ParameterError as exc:  # only a first write may leave nothing to read
            assert first is None and "has no manifest.json" in str(exc), (k, exc)
            state = None
        assert state in ([None] if first is None else [A]) + [B], k
        outcomes["new" if state == B else "old"] += 1
        on_disk = _files_on_disk(case)
        assert on_disk == _expected_files(B if state == B else (A if state else {})), k
        _write(case, A)  # a later writer cleans up after the dead one
        assert _state(case) == A and _files_on_disk(case) == _expected_files(A)
        assert not [p for p in case.rglob(".smcvs-stage*")], k
    assert outcomes["old"] > 0 and outcomes["new"] > 0


def test_a_crash_while_finishing_a_crashed_commit_is_finished_later(tmp_path, monkeypatch,
                                                                     no_fsync):
    target = tmp_path / "out"
    _write(target, A)
    with monkeypatch.context() as m:
        calls = _crashing(m, at=0)
        _write(target, B)
        total = calls["n"]
    for k in range(total - 12, total, 3):  # crashes after the commit point
        case = tmp_path / f"k{k}"
        _write(case, A)
        with monkeypatch.context() as m:
            _crashing(m, at=k)
            with pytest.raises(Crash):
                _write(case, B)
        if not (case / _io._COMMIT).exists():
            continue
        for j in (1, 2, 3):  # the recovery itself dies, once, twice, three times
            with monkeypatch.context() as m:
                _crashing(m, at=j)
                with pytest.raises(Crash):
                    _io.recover(case)
        assert _state(case) == B


# --- SIGKILL of a writer ---------------------------------------------------------------------

_WRITER = textwrap.dedent("""
    import sys, json
    from pathlib import Path
    sys.path.insert(0, {tests!r})
    from test_atomic import A, B, _write
    target = Path(sys.argv[1])
    i = 0
    print("ready", flush=True)
    while True:
        _write(target, A if i % 2 else B)
        i += 1
        print("committed", i, flush=True)
""")


def test_sigkill_of_a_writer_at_random_moments(tmp_path):
    """A process rewrites a folder (A, B, A, ...) in a loop and is killed with SIGKILL at a
    random moment, 8 times: every time the folder reads as A or B, complete, and only its
    files are on disk.

    The kill comes after the writer reported its k-th commit (k = 1, 2, 3, ...: the folder
    holds B after an odd count, A after an even one) and a random delay of up to 50 ms, so
    that it lands anywhere in the next rewrite however slow the machine is, and both states
    are seen whatever the machine's load."""
    rng = random.Random(13)
    code = _WRITER.format(tests=str(Path(__file__).parent))
    seen = set()
    for trial in range(8):
        target = tmp_path / f"t{trial}"
        _write(target, A)
        proc = subprocess.Popen([sys.executable, "-c", code, str(target)],
                                stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "ready"
        for _ in range(trial % 4 + 1):
            assert proc.stdout.readline().startswith("committed")
        time.sleep(rng.uniform(0.0, 0.05))
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        state = _state(target)
        assert state in (A, B), trial
        assert _files_on_disk(target) == _expected_files(state)
        seen.add("A" if state == A else "B")
    assert seen == {"A", "B"}


# --- run folders -----------------------------------------------------------------------------

class _Result:
    def __init__(self, n):
        self.t = np.arange(n) * 0.1

    def arrays(self):
        return {"t": self.t, "q": np.zeros((len(self.t), 6))}


def test_run_folder_loaders_check_the_files_and_refuse_damage(tmp_path):
    out = tmp_path / "run"
    save_run(out, {"status": "ok", "x": np.float64(2.0)}, _Result(4))
    summary, sig = load_run(out)
    assert summary == {"status": "ok", "x": 2.0} and list(sig["t"]) == [0, 0.1, 0.2, 0.30000000000000004]
    assert load_summary(out) == summary and set(load_signals(out)) == {"t", "q"}
    for damage in (b"", b"PK\x03\x04 truncated", os.urandom(2000)):
        bad = tmp_path / f"bad{len(damage)}"
        save_run(bad, {"status": "ok"}, _Result(3))
        (bad / "signals.npz").write_bytes(damage)
        with pytest.raises(ParameterError, match="inconsistent: signals.npz"):
            load_signals(bad)
    # a file changed *with* a matching manifest (say a hand-made folder) still cannot fool
    # the parser: damaged archives and non-object summaries are refused by name
    for name, data, needle in (("signals.npz", b"", "signals.npz"),
                               ("signals.npz", os.urandom(500), "signals.npz"),
                               ("summary.json", b"[1, 2]", "must hold a JSON object"),
                               ("summary.json", b"\xff", "not UTF-8 JSON")):
        odd = tmp_path / f"odd{abs(hash((name, data))) % 10**6}"
        files = {"summary.json": b"{}", "signals.npz": (out / "signals.npz").read_bytes()}
        files[name] = data
        _io.write_folder(odd, files, kind="run")
        with pytest.raises(ParameterError, match=needle):
            load_run(odd)
