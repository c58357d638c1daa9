"""The bad inputs of issue 13, one by one: each ends with exit status 2 and a message that
names the thing (no traceback), before anything runs or is written; and a reused ``--out``
does not keep the stale files of an earlier run."""

from __future__ import annotations

import json
import os
import sqlite3

import pytest

from smcvs.cli import main

TINY = ["--duration", "0.02"]
RUN = ["run", "tracking", "--controller", "smc-acc-pinv"]


def _fails(capsys, argv, *needles, code=2):
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse refuses an option's value itself (exit 2)
        status = exc.code
    assert status == code
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, err
    return err


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    out = tmp_path_factory.mktemp("stored") / "run"
    assert main([*RUN, *TINY, "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("args, needles", [
    (["--duration", "1e9"], ["invalid duration=1000000000.0", "over the limit of 2 GiB",
                              "--max-memory"]),
    (["--ts", "1e-12"], ["invalid ts=1e-12", "PiB of recorded signals"]),
    (["--duration", "0.02", "--error", "dh=0.1", "--error", "dh=0.2"], ["repeats dh"]),
    (["--duration", "0.02", "--error", "dh=\uff11"], ["must be ASCII"]),
])
def test_run_refuses_before_anything_runs(tmp_path, capsys, args, needles):
    out = tmp_path / "out"
    _fails(capsys, [*RUN, *args, "--out", str(out)], *needles)
    assert not out.exists()


def test_max_memory_raises_the_limit_and_is_checked(tmp_path, capsys):
    _fails(capsys, [*RUN, *TINY, "--max-memory", "1K", "--out", str(tmp_path / "a")],
           "over the limit of 1 KiB")
    _fails(capsys, [*RUN, *TINY, "--max-memory", "lots", "--out", str(tmp_path / "a")],
           "--max-memory", "must be a size")


@pytest.mark.parametrize("body, needles", [
    (b"ts = true\n", ["invalid ts=True: must be a number"]),
    (b'ts = "0.001"\n', ["invalid ts='0.001': must be a number"]),
    (b"q0 = [0, 0.17, -1.22, 0, -3.0, -1.57]\n", ["invalid q0=", "joint 5 = -3 rad",
                                                   "outside the KR6 R900's limits"]),
    (b"q0 = [0, true, -1.22, 0, -0.5, -1.57]\n", ["invalid q0=", "must hold numbers only"]),
    (b"Ka = 5\n# caf\xe9\n", ["invalid --config=", "is not UTF-8 text"]),
    (b"name = 5\n", ["invalid name=5: must be a string"]),
])
def test_config_values_are_checked_strictly(tmp_path, capsys, body, needles):
    cfg = tmp_path / "c.toml"
    cfg.write_bytes(body)
    _fails(capsys, [*RUN, *TINY, "--config", str(cfg), "--out", str(tmp_path / "out")], *needles)
    assert not (tmp_path / "out").exists()


def test_out_is_checked_before_the_run(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    _fails(capsys, [*RUN, "--out", str(tmp_path / "file")], "is an existing file")
    _fails(capsys, [*RUN, "--out", str(tmp_path / "file" / "sub")], "is a file, not a folder")
    _fails(capsys, ["reproduce", "--quick", "--out", str(tmp_path / "file")],
           "is an existing file")
    _fails(capsys, ["lecture", "rotation", "--out", str(tmp_path / "file")], "existing file")


def test_a_reused_out_loses_the_stale_files_and_says_so(stored, tmp_path, capsys):
    import shutil
    out = tmp_path / "run"
    shutil.copytree(stored, out)
    assert main(["animate", str(out), "--frames", "2", "--size", "64x48"]) == 0
    assert json.loads((out / "manifest.json").read_text())["files"]["animation.gif"]
    (out / "mine.txt").write_text("kept")
    capsys.readouterr()
    assert main([*RUN, *TINY, "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "removed 1 file(s)" in err and "animation.gif" in err
    assert "kept 1 file(s)" in err and "mine.txt" in err
    assert not (out / "animation.gif").exists() and (out / "mine.txt").exists()


@pytest.mark.parametrize("damage, needle", [
    ("empty", "inconsistent: signals.npz"), ("truncated", "inconsistent: signals.npz"),
    ("summary-list", "inconsistent: summary.json"), ("no-manifest", "has no manifest.json")])
def test_animate_refuses_damaged_runs(stored, tmp_path, capsys, damage, needle):
    import shutil
    run = tmp_path / "run"
    shutil.copytree(stored, run)
    if damage == "empty":
        (run / "signals.npz").write_bytes(b"")
    elif damage == "truncated":
        (run / "signals.npz").write_bytes((stored / "signals.npz").read_bytes()[:300])
    elif damage == "summary-list":
        (run / "summary.json").write_text("[1, 2]")
    else:
        (run / "manifest.json").unlink()
    _fails(capsys, ["animate", str(run)], "invalid run_dir=", needle)
    assert not (run / "animation.gif").exists()


def _claims(rows, meta=None):
    return json.dumps({"meta": meta or {"quick": True, "parts": ["simulation"]},
                       "claims": rows})


ROW = {"id": "a", "section": "9", "paper": "p", "ours": "o", "holds": True, "note": "",
       "part": "simulation"}


@pytest.mark.parametrize("text, needle", [
    (_claims([{**ROW, "holds": "yes"}]), "claims[0].holds='yes'"),
    (_claims([{k: v for k, v in ROW.items() if k != "id"}]), "claims[0].id=None"),
    (_claims([ROW, ROW]), "must be a unique"),
    (_claims([{**ROW, "section": []}]), "claims[0].section=[]"),
    (_claims([ROW], {"wall_time": "long"}), "meta.wall_time='long'"),
    (json.dumps([ROW]), "must be an object with claims and meta"),
])
def test_report_refuses_claims_of_the_wrong_shape(tmp_path, capsys, text, needle):
    (tmp_path / "claims.json").write_text(text)
    _fails(capsys, ["report", str(tmp_path)], "invalid claims.json", needle)


def test_report_refuses_non_utf8_and_a_summary_that_is_a_list(tmp_path, capsys):
    (tmp_path / "claims.json").write_bytes(b'{"meta": {}, "claims": [], "x": "\xff"}')
    _fails(capsys, ["report", str(tmp_path)], "unreadable claims.json", "utf-8")
    (tmp_path / "claims.json").write_text(_claims([ROW]))
    (tmp_path / "runs" / "tracking" / "x").mkdir(parents=True)
    (tmp_path / "runs" / "tracking" / "x" / "summary.json").write_text("[1, 2]")
    _fails(capsys, ["report", str(tmp_path)], "runs/tracking/x/summary.json",
           "must hold a JSON object")


def test_report_embeds_only_png_files_inside_the_folder(tmp_path, capsys):
    (tmp_path / "claims.json").write_text(_claims([ROW]))
    figs = tmp_path / "figures"
    figs.mkdir()
    secret = tmp_path.parent / f"{tmp_path.name}-secret.png"
    secret.write_bytes(b"\x89PNG\r\n\x1a\nSECRET")
    os.symlink(secret, figs / "fig02_positioning_path.png")
    (figs / "fig03_positioning_smc-acc-pinv.png").write_bytes(b"GIF89a not a png")
    (figs / "fig05_positioning_differences.png").write_bytes(b"\x89PNG\r\n\x1a\nREAL")
    assert main(["report", str(tmp_path)]) == 0
    page = (tmp_path / "report.html").read_text()
    import base64
    assert base64.b64encode(b"\x89PNG\r\n\x1a\nREAL").decode() in page
    assert base64.b64encode(b"\x89PNG\r\n\x1a\nSECRET").decode() not in page
    assert page.count("data:image/png;base64,") == 1
    assert "fig02_positioning_path.png (a symbolic link" in page and "(not a PNG image)" in page
    import shutil
    shutil.rmtree(figs)  # now figures/ itself is a link out of the folder
    outside = tmp_path.parent / f"{tmp_path.name}-figs"
    outside.mkdir()
    (outside / "fig02_positioning_path.png").write_bytes(b"\x89PNG\r\n\x1a\nOUT")
    os.symlink(outside, tmp_path / "figures")
    assert main(["report", str(tmp_path)]) == 0
    assert "data:image/png;base64," not in (tmp_path / "report.html").read_text()


SPEC = '[sweep]\nscenarios = ["tracking"]\ncontrollers = ["smc-acc-pinv"]\nduration = 0.02\n'


@pytest.mark.parametrize("body, needles", [
    (SPEC.encode() + b"# \xff\n", ["invalid spec=", "is not UTF-8 text"]),
    (SPEC.encode() + b'run_function = "builtins:print"\n',
     ["invalid sweep.run_function='builtins:print'", "not a registered run function"]),
    (SPEC.encode() + b"[sweep.errors]\ndh = {start = 0, stop = 0.1, num = 10000000}\n",
     ["invalid sweep.errors.dh.num=10000000", "limit of 100,000"]),
    (SPEC.encode() + b"[sweep.errors]\ndh = {start = 0, stop = 0.1, num = 400}\n"
     b"joint = {start = 0, stop = 0.1, num = 400}\n", ["160,000 runs", "--max-runs"]),
    (SPEC.encode() + b"[random]\nsamples = 10000000000\nseed = 1\n[random.errors]\n"
     b"dh = {uniform = [0, 0.1]}\n", ["invalid random.samples=10000000000"]),
    (SPEC.replace("0.02", "1e9").encode(), ["invalid duration=1000000000.0"]),
])
def test_sweep_specs_are_counted_and_checked_before_any_run(tmp_path, capsys, body, needles):
    (tmp_path / "s.toml").write_bytes(body)
    _fails(capsys, ["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")],
           *needles)
    assert not (tmp_path / "out").exists()


def test_builtins_print_runs_only_when_asked_on_the_command_line(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(SPEC + 'run_function = "builtins:print"\n')
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                 "--trust-run-function", "--dry-run"]) == 0
    assert "1 runs of builtins:print" in capsys.readouterr().out


@pytest.mark.parametrize("address", ["not a url", "tcp://", "http://h:1", "tcp://h",
                                     "tcp://h:99999"])
def test_a_bad_scheduler_address_is_refused_at_once(tmp_path, capsys, address):
    (tmp_path / "s.toml").write_text(SPEC)
    _fails(capsys, ["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                    "--scheduler", address], "invalid --scheduler=")
    assert not (tmp_path / "o").exists()


def test_an_unreachable_scheduler_fails_fast_with_exit_1(tmp_path, capsys):
    import socket
    import time
    with socket.socket() as s:  # a free port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    (tmp_path / "s.toml").write_text(SPEC)
    t0 = time.monotonic()
    _fails(capsys, ["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                    "--scheduler", f"tcp://127.0.0.1:{port}", "--connect-timeout", "2"],
           "cannot reach the Dask scheduler", code=1)
    assert time.monotonic() - t0 < 30


def test_a_damaged_store_is_refused_by_name(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(SPEC)
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "runs.sqlite").write_bytes(os.urandom(8192))
    _fails(capsys, ["sweep", str(tmp_path / "s.toml"), "--out", str(bad)],
           "runs.sqlite", "is not a readable smcvs results store")
    good = tmp_path / "good"
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(good), "--workers", "1",
                 "--no-progress"]) == 0
    db = sqlite3.connect(good / "runs.sqlite")
    db.execute("UPDATE runs SET metrics = '{not json'")
    db.commit()
    db.close()
    _fails(capsys, ["sweep", str(tmp_path / "s.toml"), "--out", str(good), "--no-progress"],
           "metrics='{not json'", "is not a valid JSON record")


def test_the_sec11_twin_refuses_a_q0_outside_the_joint_limits():
    """As the paper's scenarios do: Table I's limits, named joint and value."""
    from smcvs.errors import ParameterError
    from smcvs.scenarios.experiment import experiment_from_dict, get_experiment

    base = get_experiment("experiment-positioning")
    with pytest.raises(ParameterError, match=r"q0=.*joint 5 = -3 rad.*outside the KR6 R900"):
        experiment_from_dict(base, {"q0": [2.67, -1.80, 2.14, 0.79, -3.0, -0.97]})
    assert experiment_from_dict(base, {"q0": list(base.q0)}).q0 == base.q0
